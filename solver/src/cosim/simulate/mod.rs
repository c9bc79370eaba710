//! Simulating one FMU on its own, like `fmpy simulate` (`armsim simulate`).
//!
//! The co-simulation loop follows FMPy 0.3.32's `simulate_fmu` for FMI 2.0
//! co-simulation (`fmpy/simulation.py`, `simulateCS`, `Input`, `Recorder`), so
//! that our CSV and FMPy's result can be compared row by row:
//!
//! * fmi2SetupExperiment(tolerance of `<DefaultExperiment>` if any, start, stop),
//!   then the `--set` values (instantiated state), fmi2EnterInitializationMode,
//!   the inputs at the start time (without the "after event" rule),
//!   fmi2ExitInitializationMode; the outputs are recorded at the start time.
//! * Each step: the next regular point is `start + (n + 1)·h` (no accumulated
//!   drift); if the FMU can handle a variable step, the step is shortened to the
//!   next input event and to the stop time; the inputs are set at the current
//!   time (right-hand values at discontinuities), fmi2DoStep(t, t_next − t,
//!   noSetFMUStatePriorToCurrentPoint = true), t = t_next, the outputs are
//!   recorded. The loop ends when t ≥ stop (with `isclose`, rel. 1e-9).
//! * Inputs: Real inputs of variability continuous are linearly interpolated
//!   (`w0 = (t1 − t)/(t1 − t0)`, `v = w0·v0 + (1 − w0)·v1`, FMPy's formula, so the
//!   same bits); other inputs (Integer, Boolean, Enumeration, Real of variability
//!   discrete) take the value of the last row at or before t; before the first row
//!   the first value and after the last row the last value are held. Two rows
//!   with the same time are a discontinuity (an input event), as are changes of a
//!   discrete input.
//!
//! One file per part: [`InputTable`] (`input_table.rs`) and its values in time
//! (`interpolation.rs`), the table bound to the FMU's inputs (`bound_inputs.rs`),
//! `--set` (`assignment.rs`), the communication points (`schedule.rs`), the
//! recorder of the outputs (`recorder.rs`), the time comparison (`isclose.rs`),
//! the errors (`error.rs`); the loop is here. See `docs/cosim.md`.

mod assignment;
mod bound_inputs;
mod error;
mod input_table;
mod interpolation;
mod isclose;
mod recorder;
mod schedule;
#[cfg(test)]
mod test_model;

use std::io::{self, Write};
use std::path::Path;
use std::time::Instant;

use super::fmi::{Fmu, InstanceOptions, Status};
use crate::io::csv::CsvWriter;
use crate::io::AtomicFile;
use assignment::Assignment;
use bound_inputs::BoundInputs;
use recorder::Recorder;
use schedule::Schedule;

pub use error::SimulateError;
pub use input_table::InputTable;
pub use interpolation::{interpolate_continuous, interpolate_discrete};
pub use isclose::isclose;

/// What to simulate.
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// Start time; `None`: the `<DefaultExperiment>` startTime, else 0 (FMPy).
    pub start: Option<f64>,
    /// Stop time.
    pub stop: f64,
    /// Communication step size h.
    pub step: f64,
    /// Input table (already parsed), if any.
    pub input: Option<InputTable>,
    /// `name=value` assignments to parameters or inputs, applied before
    /// initialization, in order.
    pub set: Vec<String>,
    /// Switch the FMU's debug logging on and print its messages to stderr.
    pub log: bool,
    /// Wait at most this long for any one FMI call (`InstanceOptions::call_timeout`).
    pub call_timeout: Option<std::time::Duration>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub model_name: String,
    pub start: f64,
    pub stop: f64,
    /// fmi2DoStep calls.
    pub steps: usize,
    /// Rows written (steps + 1).
    pub rows: usize,
    /// Names of the recorded outputs (the CSV columns after `time`).
    pub outputs: Vec<String>,
    /// Messages the FMU logged with status fmi2Warning.
    pub warnings: usize,
    pub wall_time_s: f64,
}

/// Runs the FMU per `options` and writes the CSV (header `time,<outputs>`, one
/// row at the start and one after every step) to `out`. `out_name` names the
/// destination in write errors.
pub fn simulate_to_writer(
    fmu: &Fmu,
    options: &SimulateOptions,
    out: &mut dyn Write,
    out_name: &Path,
) -> Result<Summary, SimulateError> {
    let started = Instant::now();
    let md = fmu.model_description();
    let experiment = md.default_experiment.unwrap_or_default();
    let start = options.start.or(experiment.start_time).unwrap_or(0.0);
    let (stop, h) = (options.stop, options.step);
    if !start.is_finite() || !stop.is_finite() {
        return Err(SimulateError::Experiment(format!(
            "start {start} and stop {stop} must be finite"
        )));
    }
    if stop <= start {
        return Err(SimulateError::Experiment(format!(
            "the stop time {stop} must be after the start time {start}"
        )));
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(SimulateError::Experiment(format!(
            "the step size {h} must be a positive number"
        )));
    }
    let variable_step = md
        .co_simulation
        .as_ref()
        .is_some_and(|c| c.can_handle_variable_communication_step_size);
    let assignments: Vec<Assignment> = options
        .set
        .iter()
        .map(|s| Assignment::parse(md, s))
        .collect::<Result<_, _>>()?;
    let inputs = options
        .input
        .clone()
        .map(|t| BoundInputs::bind(t, md))
        .transpose()?;
    let mut recorder = Recorder::new(md);
    // Every failing FMI call is reported with the FMU and the time it was made at.
    let at = |time: f64| {
        move |source| SimulateError::Call {
            fmu: fmu.path().to_path_buf(),
            time,
            source,
        }
    };
    // A Real output that is not a finite number stops the run: such a value is a
    // fault of the FMU, and whatever reads the CSV would take it for data.
    let finite = |recorder: &Recorder, time: f64| match recorder.non_finite() {
        None => Ok(()),
        Some((name, value)) => Err(SimulateError::NonFinite {
            fmu: fmu.path().to_path_buf(),
            time,
            name: name.to_string(),
            value,
        }),
    };
    let write_err = |source: io::Error| SimulateError::Output {
        path: out_name.to_path_buf(),
        source,
    };

    let mut inst = fmu
        .instantiate(
            &md.model_name,
            &InstanceOptions {
                logging_on: options.log,
                visible: false,
                echo_log: options.log,
                call_timeout: options.call_timeout,
            },
        )
        .map_err(at(start))?;
    inst.setup_experiment(start, Some(stop), experiment.tolerance)
        .map_err(at(start))?;
    for a in &assignments {
        a.apply(&mut inst).map_err(at(start))?;
    }
    inst.enter_initialization_mode().map_err(at(start))?;
    if let Some(inputs) = &inputs {
        inputs.apply(&mut inst, start, false).map_err(at(start))?;
    }
    inst.exit_initialization_mode().map_err(at(start))?;

    let mut csv = CsvWriter::new(out, &recorder.header()).map_err(write_err)?;
    recorder.sample(&mut inst).map_err(at(start))?;
    finite(&recorder, start)?;
    recorder.write_row(&mut csv, start).map_err(write_err)?;
    let mut rows = 1;
    let mut steps = 0;
    let mut time = start;
    let mut schedule = Schedule::new(start, stop, h, variable_step);
    loop {
        let next_event = inputs
            .as_ref()
            .map_or(f64::INFINITY, |i| i.next_event(time));
        let Some(next) = schedule.next_point(time, next_event) else {
            break;
        };
        if let Some(inputs) = &inputs {
            inputs.apply(&mut inst, time, true).map_err(at(time))?;
        }
        inst.do_step(time, next - time, true).map_err(at(time))?;
        steps += 1;
        time = next;
        schedule.arrived_at(time);
        recorder.sample(&mut inst).map_err(at(time))?;
        finite(&recorder, time)?;
        recorder.write_row(&mut csv, time).map_err(write_err)?;
        rows += 1;
    }
    inst.terminate().map_err(at(time))?;
    csv.finish().map_err(write_err)?;
    let warnings = inst
        .messages()
        .iter()
        .filter(|m| m.status == Status::Warning)
        .count();
    Ok(Summary {
        model_name: md.model_name.clone(),
        start,
        stop,
        steps,
        rows,
        outputs: recorder.names.clone(),
        warnings,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Like [`simulate_to_writer`], into the file `out`, atomically
/// (`crate::io::atomic`): the CSV goes to a temporary file in the same folder,
/// renamed to `out` only when the run has succeeded. On any error no file (and no
/// partial file) is left behind, and an existing `out` is untouched.
pub fn simulate_to_file(
    fmu: &Fmu,
    options: &SimulateOptions,
    out: &Path,
) -> Result<Summary, SimulateError> {
    // What a killed run left beside `out` (never under its name).
    let folder = out.parent().filter(|p| !p.as_os_str().is_empty());
    crate::io::remove_stale_temporaries(folder.unwrap_or(Path::new(".")))?;
    let mut file = AtomicFile::create(out)?;
    let summary = simulate_to_writer(fmu, options, &mut file, out)?;
    file.commit()?;
    Ok(summary)
}
