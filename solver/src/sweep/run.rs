//! One point of a study: the scenario with the point's values set, run as
//! `armsim run` runs it, reduced to its figures of merit; and many points in
//! parallel, in point order.
//!
//! A point that fails is a result with its error, not the end of the study: a run
//! the master stopped (the angle left `max_deviation_deg`: the loop diverged; an
//! inverted element; a non-finite state) keeps the figures of the history up to
//! there with `complete` false; a run that could not be made at all (an FMU that
//! does not load) has no figures.

use rayon::prelude::*;
use serde_json::Value;

use super::stability::{self, Stability};
use super::study::Study;
use crate::arm::ArmModel;
use crate::scenario::{closed_loop, parameters};
use crate::scenario::{ClosedLoopLoad, RunResult};

/// A run's figures of merit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figures {
    /// The pulse's peak (largest angle) or, under gravity, the lowest angle [deg]:
    /// the summary's `peak_angle_deg` / `min_angle_deg`.
    pub extreme_angle_deg: f64,
    /// When it was reached [s] (`time_of_peak_s` / `time_of_min_s`).
    pub time_of_extreme_s: f64,
    /// The last sample's angle [deg] (`final_angle_deg`).
    pub final_angle_deg: f64,
    /// √(mean (θ − θ_ref)²) over every sample of the run [deg]: how far, on the
    /// whole, the arm was from the posture it holds.
    pub rms_error_deg: f64,
}

/// One point's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct PointResult {
    /// Its index in the study (0-based).
    pub point: usize,
    /// Its values, in the order of the study's parameters.
    pub values: Vec<f64>,
    /// None when the run could not be made.
    pub figures: Option<Figures>,
    /// The trace's class (None when the run could not be made).
    pub stability: Option<Stability>,
    /// The run reached its stop time.
    pub complete: bool,
    /// Why it did not, in one line.
    pub error: Option<String>,
}

/// The summary keys of the extreme angle and its time for a load.
pub fn extreme_keys(load: ClosedLoopLoad) -> (&'static str, &'static str) {
    match load {
        ClosedLoopLoad::Pulse => ("peak_angle_deg", "time_of_peak_s"),
        ClosedLoopLoad::Gravity => ("min_angle_deg", "time_of_min_s"),
    }
}

/// The figures of a run whose reference was `theta_ref` [rad] (as `run_with` set
/// it, unrounded: the summary's `reference_angle_deg` is rounded to 6 decimals).
fn figures(r: &RunResult, load: ClosedLoopLoad, theta_ref: f64) -> Figures {
    let get = |k: &str| r.summary.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let (peak, time) = extreme_keys(load);
    let n = r.trace.angle.len() as f64;
    let rms = (r
        .trace
        .angle
        .iter()
        .map(|a| (a - theta_ref).to_degrees().powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    Figures {
        extreme_angle_deg: get(peak),
        time_of_extreme_s: get(time),
        final_angle_deg: get("final_angle_deg"),
        rms_error_deg: rms,
    }
}

/// Runs point `k` of `study` (single runs; the parallelism is across points).
pub fn run_point(arm: &ArmModel, study: &Study, k: usize) -> PointResult {
    let values = study.points[k].clone();
    let mut s = study.scenario.clone();
    for (p, &v) in study.parameters.iter().zip(&values) {
        p.set_on_scenario(&mut s, v);
    }
    // σ_max lives in the arm: a copy of it for this point (a bad value fails the point).
    let own_arm = parameters::arm_with(arm, study.parameters.iter().zip(values.iter().copied()));
    let r = match &own_arm {
        Ok(own) => {
            closed_loop::run_with(own.as_ref().unwrap_or(arm), &s, &study.options, |mut c| {
                for (p, &v) in study.parameters.iter().zip(&values) {
                    p.set_on_controller(&mut c, v);
                }
                c
            })
        }
        Err(e) => Err(crate::scenario::ScenarioError::Options(e.clone())),
    };
    // The reference `run_with` holds (the same expression as there).
    let theta_ref = s.reference_deg.map_or(arm.theta0(), f64::to_radians);
    let one_line = |m: String| m.replace(['\n', '\r'], " ");
    // The trace is classified after the load: from the pulse's end, or t = 0.
    let t_load_end = match s.load {
        ClosedLoopLoad::Pulse => s.pulse_start_s + s.pulse_duration_s,
        ClosedLoopLoad::Gravity => 0.0,
    };
    match r {
        Ok(r) => PointResult {
            point: k,
            figures: Some(figures(&r, s.load, theta_ref)),
            stability: Some(stability::classify(
                &r.trace.time,
                &r.trace
                    .angle
                    .iter()
                    .map(|a| a.to_degrees())
                    .collect::<Vec<_>>(),
                t_load_end,
                r.stopped
                    .is_some()
                    .then(|| r.summary.get("stopped_at_s").and_then(Value::as_f64))
                    .map(|t| t.unwrap_or(f64::NAN)),
            )),
            complete: r.stopped.is_none(),
            error: r.stopped.map(one_line),
            values,
        },
        Err(e) => PointResult {
            point: k,
            values,
            figures: None,
            stability: None,
            complete: false,
            error: Some(one_line(e.to_string())),
        },
    }
}

/// Runs the points `which` (indices into the study) in parallel on the current
/// rayon pool, each run on one thread; the results are in the order of `which`. `on_done` is told of each
/// as it finishes (a progress bar).
pub fn run_points(
    arm: &ArmModel,
    study: &Study,
    which: &[usize],
    on_done: &(dyn Fn(&PointResult) + Sync),
) -> Vec<PointResult> {
    which
        .par_iter()
        // One point per task: a point is 0.1 s to minutes, far above rayon's
        // overhead, and a long one should not hold others back in its chunk.
        .with_max_len(1)
        .map(|&k| {
            // Each run on a pool of its own with one thread: the FE engine's
            // parallel loops (the deformable arm's solids) then stay on this
            // point's thread instead of competing with the other points for the
            // cores. The engine gives the same bits on any number of threads
            // (docs/dependencies.md, rayon), so this changes no result.
            let r = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                Ok(pool) => pool.install(|| run_point(arm, study, k)),
                Err(_) => run_point(arm, study, k),
            };
            on_done(&r);
            r
        })
        .collect()
}
