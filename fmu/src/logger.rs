//! Logging through the master's `fmi2CallbackLogger`, filtered by the categories of
//! `<LogCategories>` (docs/model.md §5).
//!
//! The message is always formatted in Rust and handed to the variadic C logger as the
//! argument of a constant `"%s"` format, so no text from the master (instance names,
//! variable names, ...) is ever interpreted as a printf format.

use std::ffi::{CStr, CString};

use fmi_sys::fmi2::{fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};

use crate::model_description::LOG_CATEGORIES;

/// The log categories this FMU writes to; each must be declared in the XML (tested).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// Errors: always reported, a master that switched logging off still needs the
    /// reason for an fmi2Error.
    StatusError,
    /// A query the FMU cannot answer (fmi2Discard): always reported, like errors, so
    /// that every refused call leaves its reason.
    StatusDiscard,
    /// One trace line per FMI call.
    Calls,
    /// State-machine changes (initialization, termination, reset, state restored).
    Events,
}

impl Category {
    pub const ALL: [Category; 4] = [
        Category::StatusError,
        Category::StatusDiscard,
        Category::Calls,
        Category::Events,
    ];

    pub const fn c_name(self) -> &'static CStr {
        match self {
            Category::StatusError => c"logStatusError",
            Category::StatusDiscard => c"logStatusDiscard",
            Category::Calls => c"logCalls",
            Category::Events => c"logEvents",
        }
    }

    pub fn name(self) -> &'static str {
        // The literals above are ASCII, so this cannot fail; fall back to "" regardless.
        self.c_name().to_str().unwrap_or("")
    }

    const fn index(self) -> usize {
        self as usize
    }

    fn from_name(name: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// The master's logger plus the per-instance filter. Not part of an FMU state snapshot.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: [bool; Category::ALL.len()],
}

// SAFETY: FMI 2.0 lets a master call an instance from any thread, one call at a time
// (the handle table's per-instance lock enforces that); the callback and the
// environment pointer are the master's, only handed back to the master's own logger.
unsafe impl Send for Logger {}

/// The `"%s"` format through which every message goes.
const PERCENT_S: &CStr = c"%s";

fn to_cstring(text: &str) -> CString {
    // An interior NUL would truncate the message; show it instead of losing the rest.
    CString::new(text.replace('\0', "\\0")).unwrap_or_default()
}

impl Logger {
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        let mut logger = Logger {
            callback,
            environment,
            instance_name: to_cstring(instance_name),
            enabled: [false; Category::ALL.len()],
        };
        logger.set_all(logging_on);
        logger
    }

    /// A logger that never calls anything (for tests and a master without a logger).
    pub fn silent(instance_name: &str) -> Logger {
        Logger::new(None, std::ptr::null_mut(), instance_name, false)
    }

    fn set_all(&mut self, on: bool) {
        self.enabled = [on; Category::ALL.len()];
        self.enabled[Category::StatusError.index()] = true;
        self.enabled[Category::StatusDiscard.index()] = true;
    }

    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("")
    }

    /// Whether a message of `category` reaches the master; lets callers skip formatting.
    pub fn enabled(&self, category: Category) -> bool {
        self.callback.is_some() && self.enabled[category.index()]
    }

    /// fmi2SetDebugLogging: `names` empty means every category. Unknown names are
    /// rejected before anything changes. logStatusError and logStatusDiscard stay on
    /// whatever is asked.
    pub fn set_debug_logging(&mut self, logging_on: bool, names: &[&str]) -> Result<(), String> {
        if names.is_empty() {
            self.set_all(logging_on);
            return Ok(());
        }
        let mut chosen = Vec::with_capacity(names.len());
        for name in names {
            let category = Category::from_name(name).ok_or_else(|| {
                format!(
                    "unknown log category \"{name}\" (declared: {})",
                    LOG_CATEGORIES.join(", ")
                )
            })?;
            chosen.push(category);
        }
        for category in chosen {
            self.enabled[category.index()] = logging_on;
        }
        self.enabled[Category::StatusError.index()] = true;
        self.enabled[Category::StatusDiscard.index()] = true;
        Ok(())
    }

    /// Passes `message` to the master's logger if `category` is enabled.
    pub fn log(&self, status: fmi2Status, category: Category, message: &str) {
        if !self.enabled(category) {
            return;
        }
        if let Some(callback) = self.callback {
            let message = to_cstring(message);
            // SAFETY: the callback is the master's fmi2CallbackLogger; every pointer passed
            // is a valid NUL-terminated string that outlives the call, and the only format
            // is "%s" with exactly one string argument.
            unsafe {
                callback(
                    self.environment,
                    self.instance_name.as_ptr(),
                    status,
                    category.c_name().as_ptr(),
                    PERCENT_S.as_ptr(),
                    message.as_ptr(),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_sys::fmi2::fmi2Status_fmi2Error;

    #[test]
    fn categories_match_the_model_description() {
        let mine: Vec<&str> = Category::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(mine, LOG_CATEGORIES.to_vec());
    }

    #[test]
    fn set_debug_logging_rules() {
        let mut l = Logger::silent("x");
        assert!(!l.enabled[Category::Calls.index()]);
        assert!(l.enabled[Category::StatusError.index()]);
        l.set_debug_logging(true, &[]).expect("all on");
        assert!(l.enabled.iter().all(|&e| e));
        l.set_debug_logging(false, &["logCalls"]).expect("known");
        assert!(!l.enabled[Category::Calls.index()]);
        assert!(l.enabled[Category::Events.index()]);
        // Unknown category: error, and nothing changed (logEvents stays on).
        let err = l
            .set_debug_logging(false, &["logEvents", "logBogus"])
            .unwrap_err();
        assert!(err.contains("logBogus"), "{err}");
        assert!(l.enabled[Category::Events.index()]);
        // Errors cannot be switched off.
        l.set_debug_logging(false, &[]).expect("all off");
        assert!(l.enabled[Category::StatusError.index()]);
        // Without a callback nothing is "enabled" and log() is a no-op.
        assert!(!l.enabled(Category::StatusError));
        l.log(
            fmi2Status_fmi2Error,
            Category::StatusError,
            "no callback: no-op",
        );
    }
}
