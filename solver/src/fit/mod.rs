//! `armsim fit`: controller (and scenario) parameters identified from a measured
//! elbow-angle response (docs/fit.md).
//!
//! The closed loop of a scenario is run through `scenario::closed_loop::run_with`
//! — the function `armsim run` uses, rigid or deformable lower arm, revolute or
//! contact elbow, FMU or in-process controller — with the parameters being fitted
//! set by name ([`crate::scenario::parameters`], shared with `armsim sweep`); the objective is the RMS angle error over a window of the
//! trace ([`objective`]), minimised by argmin's Nelder–Mead inside the bounds (a
//! reflecting transform, [`objective`]); the uncertainty of each parameter comes from
//! the curvature of the sum of squares at the optimum ([`uncertainty`]). The files
//! (`fit.json`, `fit.png`, `iterations.csv`) are written by [`output`].

pub mod objective;
pub mod output;
pub mod uncertainty;

use std::path::Path;
use std::time::Instant;

use argmin::core::{Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;

pub use crate::scenario::parameters::{lookup, Parameter, PARAMETERS};
pub use objective::{Bounded, Evaluation, Evaluator, Measured, Phase, Problem, Response};
pub use uncertainty::{ParameterUncertainty, Uncertainty, IDENTIFIABLE_RELATIVE_SD};

/// The optimizer's settings (docs/fit.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitSettings {
    /// Nelder–Mead iterations at most (each one runs 1–2 simulations, n + 1 on a
    /// shrink).
    pub max_iterations: u64,
    /// Converged when the standard deviation of the RMS errors [deg] at the
    /// simplex's vertices falls below this (argmin's `sd_tolerance`).
    pub tolerance_deg: f64,
    /// The initial simplex: the start and, per parameter, the start moved by this
    /// fraction of its bound width (towards the wider side).
    pub initial_step: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            max_iterations: 200,
            // Near the optimum rms ≈ √(σ² + d²) ≈ σ + d²/(2σ) for a model deviation d:
            // with σ = 0.1° of noise, 1e-6° of rms is a deviation d of about 0.0005°.
            tolerance_deg: 1e-6,
            initial_step: 0.25,
        }
    }
}

/// A measured trace: times [s] increasing, elbow angle [deg].
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    pub time: Vec<f64>,
    pub angle_deg: Vec<f64>,
}

impl Trace {
    /// Reads `time_s` and `elbow_angle_deg` from a CSV file (a `timeseries.csv` of
    /// `armsim run` is one). Errors name the file and the column, or the row.
    pub fn read_csv(path: &Path) -> Result<Trace, String> {
        let (time, angle_deg) =
            crate::report::compare::read_angle_csv(path).map_err(|e| e.to_string())?;
        if time.len() < 2 {
            return Err(format!("{}: fewer than two samples", path.display()));
        }
        if let Some(k) = (1..time.len()).find(|&k| time[k] <= time[k - 1]) {
            return Err(format!(
                "{}: time_s must increase (row {} at {} s follows {} s)",
                path.display(),
                k + 1,
                time[k],
                time[k - 1]
            ));
        }
        Ok(Trace { time, angle_deg })
    }

    /// The samples in `[t0, t1]` (the whole trace without a window). The window
    /// must lie inside the trace, which starts at or after the run's t = 0, and hold
    /// more samples than there are parameters.
    pub fn window(&self, window: Option<(f64, f64)>, n_params: usize) -> Result<Measured, String> {
        let (first, last) = (self.time[0], *self.time.last().expect("two samples"));
        let (t0, t1) = window.unwrap_or((first, last));
        if !(t0.is_finite() && t1.is_finite() && t0 < t1) {
            return Err(format!("--window {t0}:{t1}: must be T0:T1 with T0 < T1"));
        }
        if t0 < first || t1 > last {
            return Err(format!(
                "--window {t0}:{t1}: outside the trace, which runs from {first} to {last} s"
            ));
        }
        if first < 0.0 {
            return Err(format!(
                "the trace starts at {first} s: its times must be those of the run, from t = 0"
            ));
        }
        let (time, angle_deg): (Vec<f64>, Vec<f64>) = self
            .time
            .iter()
            .zip(&self.angle_deg)
            .filter(|(t, _)| (t0..=t1).contains(*t))
            .map(|(t, a)| (*t, *a))
            .unzip();
        if time.len() <= n_params {
            return Err(format!(
                "--window {t0}:{t1}: {} samples, not more than the {n_params} parameters",
                time.len()
            ));
        }
        Ok(Measured { time, angle_deg })
    }
}

/// A finished fit.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// The fitted parameters and their bounds, in the order given.
    pub bounds: Vec<Bounded>,
    /// Where the simplex started (physical).
    pub start: Vec<f64>,
    /// The best point found.
    pub x: Vec<f64>,
    pub rms_deg: f64,
    /// Simulations the optimizer ran (the initial simplex included).
    pub evaluations: usize,
    /// Nelder–Mead iterations.
    pub iterations: u64,
    /// The simplex's RMS errors agreed within the tolerance before the iteration
    /// limit.
    pub converged: bool,
    /// argmin's termination reason, as text.
    pub termination: String,
    pub uncertainty: Uncertainty,
    /// Simulations the uncertainty ran.
    pub uncertainty_evaluations: usize,
    /// Every simulation, in order.
    pub log: Vec<Evaluation>,
    /// The response at the optimum (the run's samples) and what it was compared with.
    pub response: Response,
    pub measured: Measured,
    pub residuals: Vec<f64>,
    pub settings: FitSettings,
    pub wall_time_s: f64,
}

/// Fits `problem`'s parameters from `start` (physical, inside the bounds).
/// `on_evaluation` is told of every simulation as it is logged (a progress bar).
pub fn fit(
    problem: &Problem,
    start: &[f64],
    settings: &FitSettings,
    on_evaluation: &(dyn Fn(&Evaluation) + Sync),
) -> Result<FitResult, String> {
    let t_wall = Instant::now();
    let n = problem.bounds.len();
    assert_eq!(start.len(), n, "one start value per parameter");
    let evaluator = Evaluator::new(problem, on_evaluation);
    let u0 = objective::to_unit(&problem.bounds, start);
    let mut simplex = vec![u0.clone()];
    for i in 0..n {
        let mut v = u0.clone();
        v[i] += if u0[i] > 0.5 {
            -settings.initial_step
        } else {
            settings.initial_step
        };
        simplex.push(v);
    }
    // The vertices are independent runs: all at once, in parallel (rayon).
    let physical: Vec<Vec<f64>> = simplex
        .iter()
        .map(|u| objective::to_physical(&problem.bounds, u))
        .collect();
    evaluator.batch(&physical, Phase::Simplex);
    // A start that cannot be run (an FMU that does not load, a scenario the arm
    // cannot build, a model that fails there) is the user's to fix, not a region for
    // the simplex to move away from.
    if let Some(why) = evaluator.log().first().and_then(|e| e.failure.clone()) {
        return Err(format!(
            "the scenario does not run with the start parameters: {why}"
        ));
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(settings.tolerance_deg)
        .map_err(|e| e.to_string())?;
    let res = Executor::new(
        objective::Cost {
            evaluator: &evaluator,
        },
        solver,
    )
    .configure(|s| s.max_iters(settings.max_iterations))
    .run()
    .map_err(|e| format!("Nelder–Mead: {e}"))?;
    let state = res.state();
    let u_best = state
        .get_best_param()
        .ok_or("Nelder–Mead returned no point")?
        .clone();
    let converged = matches!(
        state.get_termination_reason(),
        Some(TerminationReason::SolverConverged)
    );
    let termination = state
        .get_termination_reason()
        .map_or("none".into(), |r| r.text().to_string());
    let iterations = state.get_iter();
    let x = objective::to_physical(&problem.bounds, &u_best);
    let evaluations = evaluator.log().len();
    let response = problem.simulate(&x)?;
    let residuals = problem.residuals_of(&response)?;
    let rms_deg = objective::rms(&residuals);
    let uncertainty = uncertainty::estimate(&evaluator, &x, &residuals);
    let log = evaluator.log();
    Ok(FitResult {
        bounds: problem.bounds.clone(),
        start: start.to_vec(),
        x,
        rms_deg,
        evaluations,
        iterations,
        converged,
        termination,
        uncertainty,
        uncertainty_evaluations: log.len() - evaluations,
        log,
        response,
        measured: problem.measured.clone(),
        residuals,
        settings: *settings,
        wall_time_s: t_wall.elapsed().as_secs_f64(),
    })
}
