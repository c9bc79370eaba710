//! What can go wrong in `armsim simulate`: the FMU, the input table, a `--set`,
//! the experiment, the output file.

use std::io;
use std::path::PathBuf;

use crate::cosim::fmi::FmiError;
use crate::io::WriteError;

/// Errors of [`super::simulate_to_file`] and [`super::simulate_to_writer`].
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// Loading or calling the FMU failed.
    #[error(transparent)]
    Fmi(#[from] FmiError),
    /// An FMI call failed (a status other than fmi2OK or fmi2Warning, a call that
    /// timed out): the FMU and the communication point it was made at.
    #[error("{}: at t = {time} s: {source}", fmu.display())]
    Call {
        fmu: PathBuf,
        time: f64,
        #[source]
        source: FmiError,
    },
    /// A Real output read after a step (or at the start) is NaN or infinite.
    #[error("{}: at t = {time} s: output {name:?} is {value} (read by fmi2GetReal); a result must be a finite number", fmu.display())]
    NonFinite {
        fmu: PathBuf,
        time: f64,
        name: String,
        value: f64,
    },
    /// The input CSV file cannot be read.
    #[error("{}: cannot read the input file: {source}", path.display())]
    InputUnreadable {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The input CSV is malformed (header, a number, a row length, time order).
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    InputFormat {
        path: PathBuf,
        /// 1-based line of the file.
        line: Option<usize>,
        message: String,
    },
    /// A column of the input file that is not an input variable of the FMU.
    #[error("{}: column {column:?}: {reason}", path.display())]
    InputColumn {
        path: PathBuf,
        column: String,
        reason: String,
    },
    /// A `--set name=value` that cannot be applied.
    #[error("--set {assignment:?}: {reason}")]
    Set { assignment: String, reason: String },
    /// Start, stop or step size make no experiment.
    #[error("{0}")]
    Experiment(String),
    /// Writing the output failed.
    #[error("{}: cannot write the output: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

impl From<WriteError> for SimulateError {
    fn from(e: WriteError) -> SimulateError {
        SimulateError::Output {
            path: e.path,
            source: e.source,
        }
    }
}
