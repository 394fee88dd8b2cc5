//! A stream's XML meta-data (the `<desc>` of its info), read and written through liblsl's
//! element handles.
#![allow(unsafe_code)]

use super::{c_string, ffi, owned};
use std::marker::PhantomData;

/// One element of a stream info's meta-data, borrowed from that info.
#[derive(Clone, Copy)]
pub struct Element<'a> {
    ptr: ffi::XmlPtr,
    api: &'static ffi::Api,
    info: PhantomData<&'a ()>,
}

impl std::fmt::Debug for Element<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Element").finish_non_exhaustive()
    }
}

impl<'a> Element<'a> {
    pub(crate) fn new(ptr: ffi::XmlPtr, api: &'static ffi::Api) -> Element<'a> {
        Element {
            ptr,
            api,
            info: PhantomData,
        }
    }

    /// Whether this is no element (a child that is not there).
    pub fn is_empty(&self) -> bool {
        // SAFETY: liblsl's element handles are valid, possibly empty, nodes of a live info.
        self.ptr.is_null() || unsafe { (self.api.empty)(self.ptr) != 0 }
    }

    /// The first child named `name` (empty if none).
    pub fn child(&self, name: &str) -> Element<'a> {
        self.by_name(name, self.api.child)
    }

    /// The next sibling named `name` (empty if none).
    pub fn next_named(&self, name: &str) -> Element<'a> {
        self.by_name(name, self.api.next_sibling_n)
    }

    /// The element liblsl's `find` gives for `name` from this one (empty if none).
    fn by_name(
        &self,
        name: &str,
        find: unsafe extern "C" fn(ffi::XmlPtr, *const std::ffi::c_char) -> ffi::XmlPtr,
    ) -> Element<'a> {
        let Ok(name) = c_string(name) else {
            return Element::new(std::ptr::null_mut(), self.api);
        };
        if self.ptr.is_null() {
            return *self;
        }
        // SAFETY: `find` is one of liblsl's lookups by name on a node of a live info; the
        // name lives across the call.
        Element::new(unsafe { find(self.ptr, name.as_ptr()) }, self.api)
    }

    /// The children named `name`, in order.
    pub fn children(&self, name: &str) -> Vec<Element<'a>> {
        let mut all = Vec::new();
        let mut at = self.child(name);
        while !at.is_empty() {
            all.push(at);
            at = at.next_named(name);
        }
        all
    }

    /// The text of the child named `name` (empty if none).
    pub fn child_value(&self, name: &str) -> String {
        let Ok(c_name) = c_string(name) else {
            return String::new();
        };
        if self.is_empty() {
            return String::new();
        }
        // SAFETY: a node of a live info; the name lives across the call.
        owned(unsafe { (self.api.child_value_n)(self.ptr, c_name.as_ptr()) })
    }

    /// Appends a child named `name` and returns it.
    pub fn append(&mut self, name: &str) -> Element<'a> {
        let Ok(c_name) = c_string(name) else {
            return Element::new(std::ptr::null_mut(), self.api);
        };
        if self.is_empty() {
            return *self;
        }
        // SAFETY: a node of a live info; the name lives across the call (liblsl copies it).
        Element::new(
            unsafe { (self.api.append_child)(self.ptr, c_name.as_ptr()) },
            self.api,
        )
    }

    /// Appends a child `<name>value</name>`.
    pub fn append_value(&mut self, name: &str, value: &str) {
        let (Ok(c_name), Ok(c_value)) = (c_string(name), c_string(value)) else {
            return;
        };
        if self.is_empty() {
            return;
        }
        // SAFETY: a node of a live info; the strings live across the call (liblsl copies).
        unsafe { (self.api.append_child_value)(self.ptr, c_name.as_ptr(), c_value.as_ptr()) };
    }
}
