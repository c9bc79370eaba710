//! Typed errors: a bad deck (with the path of the offending value) and run failures
//! (with the time, the element/node/body and the reason). Nothing here panics on
//! user input; the binary turns these into messages.

use thiserror::Error;

/// A deck that cannot be read or does not describe a valid model.
#[derive(Debug, Error)]
pub enum DeckError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    /// JSON syntax or shape error, with serde_json's line and column.
    #[error("{file}:{line}:{column}: {message}")]
    Json {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A value that parses but makes no model; `path` is e.g. `elements[12].nodes[1]`.
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    /// An error of the deck in `file` (a read deck's [`DeckError::Invalid`]).
    #[error("{file}: {source}")]
    InFile {
        file: String,
        source: Box<DeckError>,
    },
}

impl DeckError {
    /// This error, naming `file` (the JSON and I/O errors name it already).
    pub fn in_file(self, file: &str) -> DeckError {
        match self {
            e @ DeckError::Invalid { .. } => DeckError::InFile {
                file: file.to_string(),
                source: Box::new(e),
            },
            other => other,
        }
    }

    /// The [`DeckError::Invalid`] inside, if this is one (in a file or not).
    pub fn invalid_value(&self) -> Option<(&str, &str)> {
        match self {
            DeckError::Invalid { path, message } => Some((path, message)),
            DeckError::InFile { source, .. } => source.invalid_value(),
            _ => None,
        }
    }

    pub(crate) fn invalid(path: impl Into<String>, message: impl Into<String>) -> DeckError {
        DeckError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Why a run stopped.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("invalid model: {0}")]
    Deck(#[from] DeckError),
    #[error(
        "t = {time:.6e} s: element {element}{}: inverted (J = {jacobian:.3e})",
        part.as_ref().map_or(String::new(), |p| format!(" (part {p})"))
    )]
    InvertedElement {
        time: f64,
        element: usize,
        /// The element's part, if the model names one.
        part: Option<String>,
        jacobian: f64,
    },
    #[error("t = {time:.6e} s: element {element}: {reason}")]
    Element {
        time: f64,
        element: usize,
        reason: String,
    },
    /// A node went deeper into a contact's surface than the contact tolerates.
    #[error(
        "t = {time:.6e} s: contact {contact}: node {node} is {:.3} mm inside facet {facet} of surface {surface}, past the contact's bound of {:.3} mm (too soft a penalty, too large a step or a load the contact cannot hold)",
        depth * 1e3,
        bound * 1e3
    )]
    Penetration {
        time: f64,
        contact: String,
        node: usize,
        surface: String,
        facet: usize,
        depth: f64,
        bound: f64,
    },
    #[error("t = {time:.6e} s: {what} is not finite")]
    NonFinite { time: f64, what: String },
    /// The energy drift exceeded `control.energy_error_threshold`, or (threshold 1)
    /// the velocity-jump energy exceeded the energy scale: a blow-up (energy.rs).
    #[error(
        "t = {time:.6e} s: energy-balance error {error:.3e} exceeds the threshold {threshold:.3e}"
    )]
    EnergyBalance {
        time: f64,
        error: f64,
        threshold: f64,
    },
    #[error(
        "nothing limits the time step (no deformable element, spring or joint): set control.dt_max"
    )]
    UnboundedTimeStep,
    #[error("the time step {dt:.3e} s is not positive and finite")]
    BadTimeStep { dt: f64 },
    /// The step came out below `fe::step::time_step::MIN_TIME_STEP`: a run that
    /// would never end.
    #[error(
        "t = {time:.6e} s: the time step {dt:.3e} s is below the shortest allowed, {min:.0e} s \
         (set by {by}: a value that makes the model too stiff or too light)"
    )]
    TimeStepTooSmall {
        time: f64,
        dt: f64,
        min: f64,
        by: String,
    },
    #[error("cannot advance to t = {to} s: the simulation is already at t = {time} s")]
    TimeInPast { time: f64, to: f64 },
    /// A run that failed with its step forced (`control.dt_override`) above the
    /// stable step the model allows: the step is the likely cause.
    #[error(
        "{source}; likely cause: the time step {dt:.3e} s is above the stable step \
         {stable:.3e} s (set by {by})"
    )]
    StepAboveStable {
        source: Box<SimError>,
        dt: f64,
        stable: f64,
        by: String,
    },
    #[error("{what}: {index} does not exist")]
    NoSuch { what: &'static str, index: usize },
    /// A failure of the model read from the deck `file` (`Simulation::from_deck`):
    /// one the checks of the deck do not catch, found building or running it.
    #[error("{file}: {source}")]
    InFile { file: String, source: Box<SimError> },
    #[error("writing {file}: {source}")]
    Output {
        file: String,
        source: std::io::Error,
    },
}

impl SimError {
    /// This error, naming `file`, the deck of the model.
    pub fn in_file(self, file: &str) -> SimError {
        match self {
            SimError::Deck(d) => SimError::Deck(d.in_file(file)),
            e @ SimError::InFile { .. } => e,
            other => SimError::InFile {
                file: file.to_string(),
                source: Box::new(other),
            },
        }
    }

    /// A model value that makes no simulation, with the path naming it.
    pub(crate) fn invalid(path: impl Into<String>, message: impl Into<String>) -> SimError {
        SimError::Deck(DeckError::invalid(path, message))
    }
}
