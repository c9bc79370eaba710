//! The master's side of FMI logging: a per-instance message sink.
//!
//! The FMU calls `armsim_fmi2_logger` (C, `logger_shim.c`), which formats the
//! message and calls [`sink_message`] with the `LogEnv` the instance registered as
//! its `componentEnvironment`.

use std::ffi::{c_char, c_uint, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use super::error::{LogMessage, Status};

/// Where the messages of one instance go.
#[derive(Debug, Default)]
pub(crate) struct LogSink {
    messages: Mutex<Vec<LogMessage>>,
    /// `messages.len()`, readable without the lock: the master takes a mark
    /// before every FMI call, and most calls log nothing.
    count: AtomicUsize,
    echo: bool,
}

impl LogSink {
    pub(crate) fn new(echo: bool) -> Self {
        LogSink {
            messages: Mutex::new(Vec::new()),
            count: AtomicUsize::new(0),
            echo,
        }
    }

    fn push(&self, m: LogMessage) {
        if self.echo {
            eprintln!("{}: {m}", m.instance);
        }
        let mut messages = self.messages.lock().unwrap_or_else(|e| e.into_inner());
        messages.push(m);
        // Under the lock, so a mark never counts a message `since` cannot see.
        self.count.store(messages.len(), Ordering::Release);
    }

    /// The number of messages so far (a mark for [`LogSink::since`]).
    pub(crate) fn len(&self) -> usize {
        self.count.load(Ordering::Acquire)
    }

    /// The messages logged after `mark`.
    pub(crate) fn since(&self, mark: usize) -> Vec<LogMessage> {
        let m = self.messages.lock().unwrap_or_else(|e| e.into_inner());
        m.get(mark..)
            .map(<[LogMessage]>::to_vec)
            .unwrap_or_default()
    }

    pub(crate) fn all(&self) -> Vec<LogMessage> {
        self.since(0)
    }
}

/// What `componentEnvironment` points to; layout shared with
/// `struct armsim_log_env` in `logger_shim.c`.
#[repr(C)]
pub(crate) struct LogEnv {
    pub(crate) sink_fn: SinkFn,
    pub(crate) sink: *const LogSink,
}

pub(crate) type SinkFn = unsafe extern "C" fn(
    sink: *mut c_void,
    instance: *const c_char,
    status: c_uint,
    category: *const c_char,
    text: *const c_char,
    len: usize,
);

extern "C" {
    /// The variadic logger callback, defined in `logger_shim.c`.
    pub(crate) fn armsim_fmi2_logger(
        component_environment: fmi_sys::fmi2::fmi2ComponentEnvironment,
        instance_name: fmi_sys::fmi2::fmi2String,
        status: fmi_sys::fmi2::fmi2Status,
        category: fmi_sys::fmi2::fmi2String,
        message: fmi_sys::fmi2::fmi2String,
        ...
    );
}

// The shim has exactly the type of the header's fmi2CallbackLogger.
const _: fmi_sys::fmi2::fmi2CallbackLogger = Some(armsim_fmi2_logger);

/// A NUL-terminated C string as text ("" for NULL; invalid UTF-8 replaced).
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string valid for the call.
unsafe fn c_text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: non-NULL and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C shim with the formatted message.
///
/// # Safety
/// `sink` is the `LogSink` of a live instance (the shim passes `LogEnv::sink`,
/// which the instance keeps alive until after fmi2FreeInstance); the strings are
/// NULL or NUL-terminated; `text` is NULL or valid for `len` bytes.
pub(crate) unsafe extern "C" fn sink_message(
    sink: *mut c_void,
    instance: *const c_char,
    status: c_uint,
    category: *const c_char,
    text: *const c_char,
    len: usize,
) {
    // No panic may unwind into the FMU's C code.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let sink = sink as *const LogSink;
        if sink.is_null() {
            return;
        }
        let text = if text.is_null() {
            String::new()
        } else {
            // SAFETY: the shim passes its buffer with the length vsnprintf wrote.
            let bytes = unsafe { std::slice::from_raw_parts(text as *const u8, len) };
            String::from_utf8_lossy(bytes).into_owned()
        };
        let m = LogMessage {
            // SAFETY: NULL or NUL-terminated strings from the FMU (FMI 2.0 §2.1.5).
            instance: unsafe { c_text(instance) },
            status: Status::from_raw(status),
            category: unsafe { c_text(category) },
            text,
        };
        // SAFETY: the instance owns the sink and outlives every call into the FMU.
        unsafe { &*sink }.push(m);
    }));
}

// sink_message has the type the shim expects.
const _: SinkFn = sink_message;

#[cfg(test)]
mod tests {
    use super::*;
    use std::ptr::null;

    fn env_for(sink: &LogSink) -> LogEnv {
        LogEnv {
            sink_fn: sink_message,
            sink: sink as *const LogSink,
        }
    }

    #[test]
    fn the_c_shim_formats_and_delivers_messages() {
        let sink = LogSink::new(false);
        let mut env = env_for(&sink);
        let envp = &mut env as *mut LogEnv as *mut c_void;
        // SAFETY: valid env; NUL-terminated strings; arguments match the formats.
        unsafe {
            armsim_fmi2_logger(
                envp,
                c"inst".as_ptr(),
                1,
                c"cat".as_ptr(),
                c"x = %d, %s!".as_ptr(),
                42 as std::ffi::c_int,
                c"ok".as_ptr(),
            );
            // A message longer than the shim's stack buffer goes through the heap.
            armsim_fmi2_logger(
                envp,
                c"inst".as_ptr(),
                0,
                c"cat".as_ptr(),
                c"%2000d|".as_ptr(),
                7 as std::ffi::c_int,
            );
            // NULL instance name, category and message/format.
            armsim_fmi2_logger(envp, null(), 3, null(), null());
            // A NULL string argument of %s (glibc prints "(null)").
            armsim_fmi2_logger(envp, null(), 3, null(), c"[%s]".as_ptr(), null::<c_char>());
            // A NULL environment: the message is dropped, nothing crashes.
            armsim_fmi2_logger(
                std::ptr::null_mut(),
                c"i".as_ptr(),
                0,
                c"c".as_ptr(),
                c"lost".as_ptr(),
            );
        }
        let m = sink.all();
        assert_eq!(m.len(), 4, "{m:?}");
        assert_eq!(m[0].instance, "inst");
        assert_eq!(m[0].status, Status::Warning);
        assert_eq!(m[0].category, "cat");
        assert_eq!(m[0].text, "x = 42, ok!");
        assert_eq!(m[0].to_string(), "[fmi2Warning] cat: x = 42, ok!");
        assert_eq!(m[1].text.len(), 2001);
        assert!(m[1].text.ends_with("7|"));
        assert_eq!(
            (
                m[2].instance.as_str(),
                m[2].category.as_str(),
                m[2].text.as_str()
            ),
            ("", "", "")
        );
        assert_eq!(m[2].status, Status::Error);
        assert!(m[3].text.starts_with('[') && m[3].text.ends_with(']'));
        assert_eq!(sink.since(3).len(), 1);
        assert!(sink.since(9).is_empty());
    }

    #[test]
    fn a_null_sink_is_ignored() {
        let env = LogEnv {
            sink_fn: sink_message,
            sink: null(),
        };
        // SAFETY: the sink is NULL, which sink_message checks.
        unsafe {
            armsim_fmi2_logger(
                &env as *const LogEnv as *mut c_void,
                null(),
                0,
                null(),
                c"x".as_ptr(),
            );
        }
    }
}
