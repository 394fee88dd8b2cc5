//! The Lab Streaming Layer for the contingency study: stream infos, inlets, outlets and the
//! LSL clock, over liblsl loaded at run time ([`ffi`]: why, and where the library is found).
//!
//! Discovery is liblsl's: multicast and broadcast on the scope its `lsl_api.cfg` sets
//! (`LSLAPICFG` names one; `ResolveScope = machine` keeps every packet on this machine).
#![allow(unsafe_code)]

mod ffi;
mod xml;

pub use ffi::{LIBRARY_ENV, LoadError, PYLSL_ENV};
pub use xml::Element;

use std::ffi::{CStr, CString, c_char};

/// The nominal rate of a stream without one (markers).
pub const IRREGULAR_RATE: f64 = 0.0;

/// What went wrong in liblsl.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LslError {
    /// The library is not there.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// An operation did not finish in the time given.
    #[error("liblsl timed out")]
    Timeout,
    /// The stream's source went away (and the inlet does not recover).
    #[error("the LSL stream was lost")]
    Lost,
    /// A bad argument (liblsl says which call).
    #[error("liblsl refused an argument of {0}")]
    Argument(&'static str),
    /// liblsl failed inside.
    #[error("liblsl failed in {0}")]
    Internal(&'static str),
    /// A text with a NUL byte, which C strings cannot hold.
    #[error("{0:?} holds a NUL byte")]
    Nul(String),
}

/// liblsl's error code of `call` as an error (0 is none).
fn check(code: i32, call: &'static str) -> Result<(), LslError> {
    match code {
        0 => Ok(()),
        -1 => Err(LslError::Timeout),
        -2 => Err(LslError::Lost),
        -3 => Err(LslError::Argument(call)),
        _ => Err(LslError::Internal(call)),
    }
}

fn c_string(text: &str) -> Result<CString, LslError> {
    CString::new(text).map_err(|_| LslError::Nul(text.to_owned()))
}

/// A C string liblsl owns, copied (an absent one is empty).
fn owned(text: *const c_char) -> String {
    if text.is_null() {
        return String::new();
    }
    // SAFETY: liblsl returns NUL-terminated strings that live as long as their object,
    // which outlives this copy.
    unsafe { CStr::from_ptr(text) }
        .to_string_lossy()
        .into_owned()
}

/// The API, loading liblsl on first use.
fn api() -> Result<&'static ffi::Api, LslError> {
    Ok(ffi::api()?)
}

/// liblsl's clock now, seconds (monotonic; the clock every LSL timestamp of this machine is
/// on).
pub fn local_clock() -> Result<f64, LslError> {
    let api = api()?;
    // SAFETY: no arguments, no state.
    Ok(unsafe { (api.local_clock)() })
}

/// liblsl's version, as 100 × major + minor (118 for 1.18).
pub fn library_version() -> Result<i32, LslError> {
    let api = api()?;
    // SAFETY: no arguments, no state.
    Ok(unsafe { (api.library_version)() })
}

/// The value type of a stream's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelFormat {
    /// 32-bit floats.
    Float32,
    /// 64-bit floats.
    Double64,
    /// Text.
    String,
    /// 32-bit integers.
    Int32,
    /// 16-bit integers.
    Int16,
    /// 8-bit integers.
    Int8,
    /// 64-bit integers.
    Int64,
    /// Anything else.
    Undefined,
}

impl ChannelFormat {
    fn code(self) -> i32 {
        match self {
            ChannelFormat::Float32 => 1,
            ChannelFormat::Double64 => 2,
            ChannelFormat::String => 3,
            ChannelFormat::Int32 => 4,
            ChannelFormat::Int16 => 5,
            ChannelFormat::Int8 => 6,
            ChannelFormat::Int64 => 7,
            ChannelFormat::Undefined => 0,
        }
    }

    fn of(code: i32) -> ChannelFormat {
        [
            ChannelFormat::Float32,
            ChannelFormat::Double64,
            ChannelFormat::String,
            ChannelFormat::Int32,
            ChannelFormat::Int16,
            ChannelFormat::Int8,
            ChannelFormat::Int64,
        ]
        .into_iter()
        .find(|f| f.code() == code)
        .unwrap_or(ChannelFormat::Undefined)
    }

    /// Whether its values are numbers.
    pub fn is_numeric(self) -> bool {
        !matches!(self, ChannelFormat::String | ChannelFormat::Undefined)
    }
}

/// A stream's description: name, type, channels, rate, source, and its XML meta-data.
pub struct StreamInfo {
    ptr: ffi::InfoPtr,
    api: &'static ffi::Api,
}

// SAFETY: a streaminfo is a plain object liblsl does not share between threads by itself;
// moving the only handle to another thread is sound.
unsafe impl Send for StreamInfo {}

impl std::fmt::Debug for StreamInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamInfo")
            .field("name", &self.name())
            .field("type", &self.kind())
            .field("source_id", &self.source_id())
            .finish_non_exhaustive()
    }
}

impl Drop for StreamInfo {
    fn drop(&mut self) {
        // SAFETY: the handle is this object's own, destroyed once.
        unsafe { (self.api.destroy_streaminfo)(self.ptr) }
    }
}

impl StreamInfo {
    /// A new description for an outlet.
    pub fn new(
        name: &str,
        kind: &str,
        channels: u32,
        nominal_srate: f64,
        format: ChannelFormat,
        source_id: &str,
    ) -> Result<StreamInfo, LslError> {
        let api = api()?;
        let (name, kind, source) = (c_string(name)?, c_string(kind)?, c_string(source_id)?);
        let channels = i32::try_from(channels).map_err(|_| LslError::Argument("channels"))?;
        // SAFETY: the strings are NUL-terminated and live across the call, which copies them.
        let ptr = unsafe {
            (api.create_streaminfo)(
                name.as_ptr(),
                kind.as_ptr(),
                channels,
                nominal_srate,
                format.code(),
                source.as_ptr(),
            )
        };
        StreamInfo::own(ptr, api, "lsl_create_streaminfo")
    }

    fn own(
        ptr: ffi::InfoPtr,
        api: &'static ffi::Api,
        call: &'static str,
    ) -> Result<StreamInfo, LslError> {
        if ptr.is_null() {
            return Err(LslError::Internal(call));
        }
        Ok(StreamInfo { ptr, api })
    }

    fn text(&self, get: unsafe extern "C" fn(ffi::InfoPtr) -> *const c_char) -> String {
        // SAFETY: a getter of this live info.
        owned(unsafe { get(self.ptr) })
    }

    /// The stream's name.
    pub fn name(&self) -> String {
        self.text(self.api.get_name)
    }

    /// Its content type (`EEG`, `Markers`, `Accelerometer`, ...).
    pub fn kind(&self) -> String {
        self.text(self.api.get_type)
    }

    /// Its source's id (stable across restarts of the source, when the source sets one).
    pub fn source_id(&self) -> String {
        self.text(self.api.get_source_id)
    }

    /// The outlet's unique id (new each time an outlet is made).
    pub fn uid(&self) -> String {
        self.text(self.api.get_uid)
    }

    /// Channels per sample.
    pub fn channel_count(&self) -> u32 {
        // SAFETY: a getter of this live info.
        u32::try_from(unsafe { (self.api.get_channel_count)(self.ptr) }).unwrap_or(0)
    }

    /// Samples per second it declares ([`IRREGULAR_RATE`] if none).
    pub fn nominal_srate(&self) -> f64 {
        // SAFETY: a getter of this live info.
        unsafe { (self.api.get_nominal_srate)(self.ptr) }
    }

    /// Its channels' value type.
    pub fn channel_format(&self) -> ChannelFormat {
        // SAFETY: a getter of this live info.
        ChannelFormat::of(unsafe { (self.api.get_channel_format)(self.ptr) })
    }

    /// The `<desc>` element of its meta-data (channel labels, units, ...), to read or add to.
    pub fn desc(&mut self) -> Element<'_> {
        // SAFETY: a getter of this live info; the element lives as long as it (the borrow).
        Element::new(unsafe { (self.api.get_desc)(self.ptr) }, self.api)
    }
}

/// The streams matching `prop` = `value` (`name`, `type`, `source_id`, ...), waiting up to
/// `timeout_s` for at least one.
pub fn resolve(prop: &str, value: &str, timeout_s: f64) -> Result<Vec<StreamInfo>, LslError> {
    let api = api()?;
    let (prop, value) = (c_string(prop)?, c_string(value)?);
    let mut found = [std::ptr::null_mut(); 32];
    // SAFETY: `found` has room for the count given; the strings live across the call.
    let n = unsafe {
        (api.resolve_byprop)(
            found.as_mut_ptr(),
            found.len() as u32,
            prop.as_ptr(),
            value.as_ptr(),
            1,
            timeout_s,
        )
    };
    if n < 0 {
        check(n, "lsl_resolve_byprop")?;
    }
    let n = usize::try_from(n).unwrap_or(0).min(found.len());
    found[..n]
        .iter()
        .map(|&ptr| StreamInfo::own(ptr, api, "lsl_resolve_byprop"))
        .collect()
}

/// Receives a stream's samples.
pub struct Inlet {
    ptr: ffi::InletPtr,
    api: &'static ffi::Api,
}

// SAFETY: liblsl's inlets may be used from any thread (one at a time: `&mut self`).
unsafe impl Send for Inlet {}

impl std::fmt::Debug for Inlet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inlet").finish_non_exhaustive()
    }
}

impl Drop for Inlet {
    fn drop(&mut self) {
        // SAFETY: the handle is this object's own, destroyed once.
        unsafe { (self.api.destroy_inlet)(self.ptr) }
    }
}

impl Inlet {
    /// An inlet on the stream `info` describes, buffering up to `max_buffered_s` seconds;
    /// `recover`: reconnect by itself when the source comes back (with the same source id).
    pub fn new(info: &StreamInfo, max_buffered_s: u32, recover: bool) -> Result<Inlet, LslError> {
        let api = api()?;
        let buffered = i32::try_from(max_buffered_s).unwrap_or(i32::MAX);
        // SAFETY: `info` is live across the call, which copies it.
        let ptr = unsafe { (api.create_inlet)(info.ptr, buffered, 0, i32::from(recover)) };
        if ptr.is_null() {
            return Err(LslError::Internal("lsl_create_inlet"));
        }
        Ok(Inlet { ptr, api })
    }

    /// The stream's whole description, with its meta-data.
    pub fn full_info(&mut self, timeout_s: f64) -> Result<StreamInfo, LslError> {
        let mut ec = 0;
        // SAFETY: a live inlet; `ec` is written by the call.
        let ptr = unsafe { (self.api.get_fullinfo)(self.ptr, timeout_s, &mut ec) };
        check(ec, "lsl_get_fullinfo")?;
        StreamInfo::own(ptr, self.api, "lsl_get_fullinfo")
    }

    /// Subscribes to the samples now (else the first pull does).
    pub fn open(&mut self, timeout_s: f64) -> Result<(), LslError> {
        let mut ec = 0;
        // SAFETY: a live inlet; `ec` is written by the call.
        unsafe { (self.api.open_stream)(self.ptr, timeout_s, &mut ec) };
        check(ec, "lsl_open_stream")
    }

    /// The offset to add to the source's timestamps to put them on this machine's LSL clock,
    /// s (liblsl's latest estimate; the first call waits up to `timeout_s` for one).
    pub fn time_correction(&mut self, timeout_s: f64) -> Result<f64, LslError> {
        let mut ec = 0;
        // SAFETY: a live inlet; `ec` is written by the call.
        let offset = unsafe { (self.api.time_correction)(self.ptr, timeout_s, &mut ec) };
        check(ec, "lsl_time_correction")?;
        Ok(offset)
    }

    /// The next sample into `values` (one value per channel: liblsl refuses another length),
    /// waiting up to `timeout_s`:
    /// its timestamp on the source's clock, or `None` if none came.
    pub fn pull(&mut self, values: &mut [f64], timeout_s: f64) -> Result<Option<f64>, LslError> {
        let mut ec = 0;
        let n = i32::try_from(values.len()).map_err(|_| LslError::Argument("lsl_pull_sample_d"))?;
        // SAFETY: a live inlet; `values` has room for `n` doubles; `ec` is written.
        let t = unsafe {
            (self.api.pull_sample_d)(self.ptr, values.as_mut_ptr(), n, timeout_s, &mut ec)
        };
        check(ec, "lsl_pull_sample_d")?;
        Ok((t != 0.0).then_some(t))
    }
}

/// Sends a stream's samples.
pub struct Outlet {
    ptr: ffi::OutletPtr,
    api: &'static ffi::Api,
    channels: usize,
    format: ChannelFormat,
}

// SAFETY: liblsl's outlets may be used from any thread.
unsafe impl Send for Outlet {}

impl std::fmt::Debug for Outlet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outlet").finish_non_exhaustive()
    }
}

impl Drop for Outlet {
    fn drop(&mut self) {
        // SAFETY: the handle is this object's own, destroyed once.
        unsafe { (self.api.destroy_outlet)(self.ptr) }
    }
}

impl Outlet {
    /// Opens an outlet for the stream `info` describes (visible on the network from now),
    /// keeping up to `max_buffered_s` seconds for a slow consumer.
    pub fn new(info: &StreamInfo, max_buffered_s: u32) -> Result<Outlet, LslError> {
        let api = api()?;
        let buffered = i32::try_from(max_buffered_s).unwrap_or(i32::MAX);
        // SAFETY: `info` is live across the call, which copies it.
        let ptr = unsafe { (api.create_outlet)(info.ptr, 0, buffered) };
        if ptr.is_null() {
            return Err(LslError::Internal("lsl_create_outlet"));
        }
        Ok(Outlet {
            ptr,
            api,
            channels: info.channel_count() as usize,
            format: info.channel_format(),
        })
    }

    /// Sends one numeric sample stamped `timestamp` (LSL clock, s), at once: one value per
    /// channel.
    pub fn push(&mut self, values: &[f64], timestamp: f64) -> Result<(), LslError> {
        if values.len() != self.channels || !self.format.is_numeric() {
            return Err(LslError::Argument("lsl_push_sample_dtp"));
        }
        // SAFETY: a live outlet of numeric channels; liblsl reads one value per channel,
        // which the slice holds (checked above).
        let code = unsafe { (self.api.push_sample_dtp)(self.ptr, values.as_ptr(), timestamp, 1) };
        check(code, "lsl_push_sample_dtp")
    }

    /// Sends a one-channel text sample stamped `timestamp` (LSL clock, s), at once.
    pub fn push_text(&mut self, text: &str, timestamp: f64) -> Result<(), LslError> {
        if self.channels != 1 || self.format != ChannelFormat::String {
            return Err(LslError::Argument("lsl_push_sample_strtp"));
        }
        let text = c_string(text)?;
        let one = [text.as_ptr()];
        // SAFETY: a live outlet of one string channel; the string lives across the call.
        let code = unsafe { (self.api.push_sample_strtp)(self.ptr, one.as_ptr(), timestamp, 1) };
        check(code, "lsl_push_sample_strtp")
    }

    /// Whether some inlet is subscribed.
    pub fn has_consumers(&self) -> bool {
        // SAFETY: a live outlet.
        unsafe { (self.api.have_consumers)(self.ptr) != 0 }
    }
}
