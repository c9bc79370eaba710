//! The one error type of the FMI importer, and the values its variants report: the
//! status an FMI function returned, the messages the FMU logged, a variable's
//! causality and type.
//!
//! The bottom of the importer: this file imports nothing from its siblings, so
//! every other file (the model description reader, the logger, the instance) can
//! import it without a cycle. The values it reports are defined here for that
//! reason; the reader parses them (`model_description.rs`) and the logger makes
//! the messages (`logger.rs`).

use std::fmt;
use std::path::PathBuf;

/// Everything that can go wrong while loading, checking or calling an FMU.
///
/// Every variant names what it is about (a path, an entry, a variable, an FMI
/// function) so that its `Display` text alone is a usable one-line message.
#[derive(Debug, thiserror::Error)]
pub enum FmiError {
    /// The `.fmu` file does not exist or cannot be read.
    #[error("{}: cannot read the FMU: {source}", path.display())]
    FileUnreadable {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a zip archive, or the archive is corrupt.
    #[error("{}: not a valid FMU (zip archive): {reason}", path.display())]
    NotAZip { path: PathBuf, reason: String },
    /// A zip entry whose name would be written outside the extraction folder.
    #[error("{}: zip entry {entry:?} points outside the archive (path traversal); refused", path.display())]
    PathTraversal { path: PathBuf, entry: String },
    /// Unpacking failed (disk full, permissions of the temporary folder, ...).
    #[error("{}: cannot unpack the FMU: {reason}", path.display())]
    Unpack { path: PathBuf, reason: String },
    /// A required entry of the archive is missing.
    #[error("{}: the FMU has no {entry}", path.display())]
    MissingEntry { path: PathBuf, entry: String },
    /// `modelDescription.xml` is not well-formed or lacks something required.
    #[error("{}{}: {message}", file.display(), position.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
    Xml {
        /// The FMU and the entry, e.g. `controller.fmu!modelDescription.xml`.
        file: PathBuf,
        /// Line and column (1-based) where the problem was found, if known.
        position: Option<(usize, usize)>,
        message: String,
    },
    /// fmiVersion is not 2.0.
    #[error("{}: fmiVersion is {found:?}; only FMI 2.0 is supported", path.display())]
    UnsupportedVersion { path: PathBuf, found: String },
    /// No `<CoSimulation>` element: a model-exchange-only FMU.
    #[error("{}: the FMU does not support co-simulation (no <CoSimulation> element in modelDescription.xml)", path.display())]
    NoCoSimulation { path: PathBuf },
    /// The model description's GUID is not the one the caller expects.
    #[error("{}: GUID mismatch: expected {expected}, the FMU declares {found}", path.display())]
    GuidMismatch {
        path: PathBuf,
        expected: String,
        found: String,
    },
    /// No variable of that name.
    #[error("the FMU {model} has no variable named {name:?}")]
    UnknownVariable { model: String, name: String },
    /// The variable exists but has another causality.
    #[error(
        "variable {name:?} of {model} has causality {found}, expected {}",
        join_causalities(expected)
    )]
    WrongCausality {
        model: String,
        name: String,
        expected: Vec<Causality>,
        found: Causality,
    },
    /// The variable exists but has another type.
    #[error("variable {name:?} of {model} is of type {found}, expected {expected}")]
    WrongType {
        model: String,
        name: String,
        expected: VariableType,
        found: VariableType,
    },
    /// dlopen failed.
    #[error("{}: cannot load the FMU's library: {reason}", path.display())]
    LibraryLoad { path: PathBuf, reason: String },
    /// The library lacks an FMI function.
    #[error("{}: the FMU's library does not export {symbol}", path.display())]
    MissingSymbol { path: PathBuf, symbol: &'static str },
    /// fmi2Instantiate returned NULL.
    #[error(
        "fmi2Instantiate of {model} (instance {instance:?}) returned NULL{}",
        format_messages(messages)
    )]
    InstantiateFailed {
        model: String,
        instance: String,
        messages: Vec<LogMessage>,
    },
    /// An FMI function returned fmi2Discard, fmi2Error, fmi2Fatal or fmi2Pending.
    #[error(
        "{function} of instance {instance:?} returned {status}{}",
        format_messages(messages)
    )]
    Status {
        function: &'static str,
        instance: String,
        status: Status,
        /// Everything the FMU logged during this call.
        messages: Vec<LogMessage>,
    },
    /// A call did not return within the time limit (`InstanceOptions::call_timeout`)
    /// and was abandoned: its thread is left inside the FMU (`watchdog.rs`).
    #[error(
        "{function} of instance {instance:?} did not return within {seconds} s (the time limit of an FMU call); \
         the call is abandoned, its thread left inside the FMU{}",
        format_messages(messages)
    )]
    TimedOut {
        function: &'static str,
        instance: String,
        seconds: f64,
        messages: Vec<LogMessage>,
    },
    /// The instance cannot take this call any more (after fmi2Fatal, or freed).
    #[error("{function} of instance {instance:?}: not called, the instance is {state}")]
    InstanceUnusable {
        function: &'static str,
        instance: String,
        state: &'static str,
    },
    /// A caller error: value references and values of different lengths, a string
    /// with a NUL byte, an instance name with a NUL byte.
    #[error("{function}: {reason}")]
    InvalidArgument {
        function: &'static str,
        reason: String,
    },
}

fn join_causalities(c: &[Causality]) -> String {
    c.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(" or ")
}

fn format_messages(messages: &[LogMessage]) -> String {
    if messages.is_empty() {
        " (the FMU logged no message)".to_string()
    } else {
        let text: Vec<String> = messages.iter().map(|m| m.to_string()).collect();
        format!(": {}", text.join("; "))
    }
}

/// An `fmi2Status` value as returned by the FMU (also unknown values, kept raw).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
    Pending,
    /// A value outside the enumeration of the standard.
    Unknown(u32),
}

impl Status {
    /// From the raw C value.
    #[allow(non_upper_case_globals)] // bindgen's names of the C enumerators
    pub fn from_raw(raw: u32) -> Self {
        use fmi_sys::fmi2::*;
        match raw {
            fmi2Status_fmi2OK => Status::Ok,
            fmi2Status_fmi2Warning => Status::Warning,
            fmi2Status_fmi2Discard => Status::Discard,
            fmi2Status_fmi2Error => Status::Error,
            fmi2Status_fmi2Fatal => Status::Fatal,
            fmi2Status_fmi2Pending => Status::Pending,
            other => Status::Unknown(other),
        }
    }

    /// fmi2OK and fmi2Warning are successes; everything else is an error for us.
    pub fn is_success(self) -> bool {
        matches!(self, Status::Ok | Status::Warning)
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Status::Ok => f.write_str("fmi2OK"),
            Status::Warning => f.write_str("fmi2Warning"),
            Status::Discard => f.write_str("fmi2Discard"),
            Status::Error => f.write_str("fmi2Error"),
            Status::Fatal => f.write_str("fmi2Fatal"),
            Status::Pending => f.write_str("fmi2Pending"),
            Status::Unknown(v) => write!(f, "an unknown status ({v})"),
        }
    }
}

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogMessage {
    /// The instance name the FMU passed ("" if NULL).
    pub instance: String,
    pub status: Status,
    /// The category ("" if NULL).
    pub category: String,
    /// The formatted text ("" if NULL).
    pub text: String,
}

impl fmt::Display for LogMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] ", self.status)?;
        if !self.category.is_empty() {
            write!(f, "{}: ", self.category)?;
        }
        f.write_str(&self.text)
    }
}

/// FMI 2.0 causality of a variable (default `local`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        })
    }
}

/// The type element of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VariableType::Real => "Real",
            VariableType::Integer => "Integer",
            VariableType::Boolean => "Boolean",
            VariableType::String => "String",
            VariableType::Enumeration => "Enumeration",
        })
    }
}
