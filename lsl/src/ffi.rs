//! The part of liblsl's C API (`lsl_c.h`, stable since liblsl 1.10) the study uses, resolved
//! from the shared library when first needed.
//!
//! liblsl is loaded at run time, not linked: a build of the program needs no C++ toolchain
//! nor liblsl, a session that streams nothing through LSL never touches it, and the library
//! a lab already runs (a system install, or the one the `pylsl` wheel ships) is the one used,
//! so the program and the lab's other LSL tools speak the same protocol version.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_void};
use std::sync::OnceLock;

/// An `lsl_streaminfo`.
pub type InfoPtr = *mut c_void;
/// An `lsl_outlet`.
pub type OutletPtr = *mut c_void;
/// An `lsl_inlet`.
pub type InletPtr = *mut c_void;
/// An `lsl_xml_ptr`.
pub type XmlPtr = *mut c_void;

/// The environment variable naming the liblsl shared library to load (a path).
pub const LIBRARY_ENV: &str = "CONTINGENCY_LIBLSL";
/// pylsl's own variable for the same (honoured second, so one setting serves both).
pub const PYLSL_ENV: &str = "PYLSL_LIB";

/// The names tried, in the system's library search path, when no variable names a file.
#[cfg(target_os = "macos")]
const SYSTEM_NAMES: &[&str] = &["liblsl.dylib", "liblsl.2.dylib"];
#[cfg(not(target_os = "macos"))]
const SYSTEM_NAMES: &[&str] = &["liblsl.so.2", "liblsl.so", "liblsl.so.1"];

/// liblsl could not be loaded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "cannot load liblsl ({tried}): {reason}. Install liblsl (https://github.com/sccn/liblsl/releases) or set {LIBRARY_ENV} to its file, for instance the one pylsl ships: python3 -c 'import pylsl, os; print(os.path.dirname(pylsl.__file__))'/lib/liblsl.so"
)]
pub struct LoadError {
    /// What was tried.
    pub tried: String,
    /// What the loader said of the last try.
    pub reason: String,
}

/// The functions, and the library that holds them (kept loaded for the process's life).
pub struct Api {
    _library: libloading::Library,
    pub local_clock: unsafe extern "C" fn() -> f64,
    pub library_version: unsafe extern "C" fn() -> i32,
    pub create_streaminfo:
        unsafe extern "C" fn(*const c_char, *const c_char, i32, f64, i32, *const c_char) -> InfoPtr,
    pub destroy_streaminfo: unsafe extern "C" fn(InfoPtr),
    pub get_name: unsafe extern "C" fn(InfoPtr) -> *const c_char,
    pub get_type: unsafe extern "C" fn(InfoPtr) -> *const c_char,
    pub get_source_id: unsafe extern "C" fn(InfoPtr) -> *const c_char,
    pub get_uid: unsafe extern "C" fn(InfoPtr) -> *const c_char,
    pub get_channel_count: unsafe extern "C" fn(InfoPtr) -> i32,
    pub get_nominal_srate: unsafe extern "C" fn(InfoPtr) -> f64,
    pub get_channel_format: unsafe extern "C" fn(InfoPtr) -> i32,
    pub get_desc: unsafe extern "C" fn(InfoPtr) -> XmlPtr,
    pub resolve_byprop:
        unsafe extern "C" fn(*mut InfoPtr, u32, *const c_char, *const c_char, i32, f64) -> i32,
    pub create_outlet: unsafe extern "C" fn(InfoPtr, i32, i32) -> OutletPtr,
    pub destroy_outlet: unsafe extern "C" fn(OutletPtr),
    pub push_sample_dtp: unsafe extern "C" fn(OutletPtr, *const f64, f64, i32) -> i32,
    pub push_sample_strtp: unsafe extern "C" fn(OutletPtr, *const *const c_char, f64, i32) -> i32,
    pub have_consumers: unsafe extern "C" fn(OutletPtr) -> i32,
    pub create_inlet: unsafe extern "C" fn(InfoPtr, i32, i32, i32) -> InletPtr,
    pub destroy_inlet: unsafe extern "C" fn(InletPtr),
    pub get_fullinfo: unsafe extern "C" fn(InletPtr, f64, *mut i32) -> InfoPtr,
    pub open_stream: unsafe extern "C" fn(InletPtr, f64, *mut i32),
    pub time_correction: unsafe extern "C" fn(InletPtr, f64, *mut i32) -> f64,
    pub pull_sample_d: unsafe extern "C" fn(InletPtr, *mut f64, i32, f64, *mut i32) -> f64,
    pub child: unsafe extern "C" fn(XmlPtr, *const c_char) -> XmlPtr,
    pub next_sibling_n: unsafe extern "C" fn(XmlPtr, *const c_char) -> XmlPtr,
    pub empty: unsafe extern "C" fn(XmlPtr) -> i32,
    pub child_value_n: unsafe extern "C" fn(XmlPtr, *const c_char) -> *const c_char,
    pub append_child: unsafe extern "C" fn(XmlPtr, *const c_char) -> XmlPtr,
    pub append_child_value: unsafe extern "C" fn(XmlPtr, *const c_char, *const c_char) -> XmlPtr,
}

impl std::fmt::Debug for Api {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Api").finish_non_exhaustive()
    }
}

/// The loaded API: loaded on the first call, the same answer ever after.
pub fn api() -> Result<&'static Api, LoadError> {
    static API: OnceLock<Result<Api, LoadError>> = OnceLock::new();
    API.get_or_init(load).as_ref().map_err(Clone::clone)
}

/// The files to try: the variables' file, else the system's names.
fn candidates() -> Vec<String> {
    for var in [LIBRARY_ENV, PYLSL_ENV] {
        if let Some(path) = std::env::var_os(var).filter(|p| !p.is_empty()) {
            return vec![path.to_string_lossy().into_owned()];
        }
    }
    SYSTEM_NAMES.iter().map(|n| (*n).to_owned()).collect()
}

fn load() -> Result<Api, LoadError> {
    let tried = candidates();
    let mut reason = String::from("nothing to try");
    for name in &tried {
        // SAFETY: loading liblsl runs its static initialisers, which only set up the
        // library's own state; the file is the one the user named or the system's liblsl.
        match unsafe { libloading::Library::new(name) } {
            Ok(library) => return resolve(library).map_err(|e| failed(&tried, e)),
            Err(e) => reason = e.to_string(),
        }
    }
    Err(LoadError {
        tried: tried.join(", "),
        reason,
    })
}

fn failed(tried: &[String], e: libloading::Error) -> LoadError {
    LoadError {
        tried: tried.join(", "),
        reason: format!("not a liblsl with the functions needed: {e}"),
    }
}

/// Looks every function up by its C name.
fn resolve(library: libloading::Library) -> Result<Api, libloading::Error> {
    macro_rules! f {
        ($name:literal) => {
            // SAFETY: the symbol is liblsl's function of that name, whose C signature (in
            // lsl_c.h) is the field's type; the library stays loaded inside `Api`.
            *unsafe { library.get(concat!($name, "\0").as_bytes())? }
        };
    }
    Ok(Api {
        local_clock: f!("lsl_local_clock"),
        library_version: f!("lsl_library_version"),
        create_streaminfo: f!("lsl_create_streaminfo"),
        destroy_streaminfo: f!("lsl_destroy_streaminfo"),
        get_name: f!("lsl_get_name"),
        get_type: f!("lsl_get_type"),
        get_source_id: f!("lsl_get_source_id"),
        get_uid: f!("lsl_get_uid"),
        get_channel_count: f!("lsl_get_channel_count"),
        get_nominal_srate: f!("lsl_get_nominal_srate"),
        get_channel_format: f!("lsl_get_channel_format"),
        get_desc: f!("lsl_get_desc"),
        resolve_byprop: f!("lsl_resolve_byprop"),
        create_outlet: f!("lsl_create_outlet"),
        destroy_outlet: f!("lsl_destroy_outlet"),
        push_sample_dtp: f!("lsl_push_sample_dtp"),
        push_sample_strtp: f!("lsl_push_sample_strtp"),
        have_consumers: f!("lsl_have_consumers"),
        create_inlet: f!("lsl_create_inlet"),
        destroy_inlet: f!("lsl_destroy_inlet"),
        get_fullinfo: f!("lsl_get_fullinfo"),
        open_stream: f!("lsl_open_stream"),
        time_correction: f!("lsl_time_correction"),
        pull_sample_d: f!("lsl_pull_sample_d"),
        child: f!("lsl_child"),
        next_sibling_n: f!("lsl_next_sibling_n"),
        empty: f!("lsl_empty"),
        child_value_n: f!("lsl_child_value_n"),
        append_child: f!("lsl_append_child"),
        append_child_value: f!("lsl_append_child_value"),
        _library: library,
    })
}
