//! The objective of a fit: the RMS of the elbow angle's error over the window,
//!
//! rms(x) = √( (1/m) Σ_j (θ_sim(t_j; x) − θ_meas(t_j))² ),
//!
//! over the m measured samples t_j in the window, θ_sim linearly interpolated between
//! the run's samples at the macro steps (so a trace at any rate, not only the macro
//! step's, is compared at its own times), and the way the optimizer sees the bounds.
//!
//! **Bounds by a reflecting transform.** Nelder–Mead works on u ∈ ℝⁿ; each
//! parameter is x_i = lo_i + (hi_i − lo_i)·fold(u_i), with fold the triangle wave that
//! reflects u into [0, 1] (fold(u) = u on [0, 1], 2 − u on [1, 2], period 2). Every
//! point the simplex visits is a valid parameter set inside the bounds, the objective
//! stays continuous (no penalty cliff for the simplex to sit on), and a bound itself
//! is reachable, which matters because a true value may lie on one (ki = 0 in 29–32).
//! The unit box also scales the parameters alike: kp ~ 20 and t_de ~ 0.03 s are both
//! moved in fractions of their range.
//!
//! Every run is counted and logged ([`Evaluator`]); a run whose FE model fails (an
//! inverted element, a non-finite state) scores +∞, so the simplex moves away from it.

use std::collections::HashMap;
use std::sync::Mutex;

use rayon::prelude::*;

use crate::arm::ArmModel;
use crate::scenario::closed_loop::{self, ClosedLoopOptions, ClosedLoopScenario};
use crate::scenario::parameters::{self, Parameter};

/// A parameter with its bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounded {
    pub param: Parameter,
    pub lo: f64,
    pub hi: f64,
}

/// Reflects `u` into [0, 1] (period 2): the bounds transform of the module doc.
pub fn fold(u: f64) -> f64 {
    let m = u.rem_euclid(2.0);
    if m > 1.0 {
        2.0 - m
    } else {
        m
    }
}

/// The physical parameters of the optimizer's point `u`.
pub fn to_physical(bounds: &[Bounded], u: &[f64]) -> Vec<f64> {
    bounds
        .iter()
        .zip(u)
        .map(|(b, &u)| b.lo + (b.hi - b.lo) * fold(u))
        .collect()
}

/// The optimizer's point of the physical parameters `x` (inside the bounds).
pub fn to_unit(bounds: &[Bounded], x: &[f64]) -> Vec<f64> {
    bounds
        .iter()
        .zip(x)
        .map(|(b, &x)| (x - b.lo) / (b.hi - b.lo))
        .collect()
}

/// The measured samples the fit compares with: inside the window, times increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub time: Vec<f64>,
    pub angle_deg: Vec<f64>,
}

/// What a fit runs: the scenario and its run options (as `armsim run` would run
/// them, up to the window's end), the parameters and the measured samples.
pub struct Problem<'a> {
    pub arm: &'a ArmModel,
    pub scenario: ClosedLoopScenario,
    pub options: ClosedLoopOptions,
    pub bounds: Vec<Bounded>,
    pub measured: Measured,
}

/// One simulated response: the run's samples (at the macro steps).
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    pub time: Vec<f64>,
    pub angle_deg: Vec<f64>,
}

impl Response {
    /// θ at `t` by linear interpolation between the samples; None outside them.
    pub fn at(&self, t: f64) -> Option<f64> {
        let (ts, ys) = (&self.time, &self.angle_deg);
        let last = *ts.last()?;
        if t < ts[0] || t > last {
            return None;
        }
        // The first sample at or after t; samples are increasing.
        let k = ts.partition_point(|&s| s < t);
        if ts[k] == t || k == 0 {
            return Some(ys[k]);
        }
        let w = (t - ts[k - 1]) / (ts[k] - ts[k - 1]);
        Some(ys[k - 1] + w * (ys[k] - ys[k - 1]))
    }
}

impl Problem<'_> {
    /// Runs the closed loop with the parameters `x` (in the order of `bounds`)
    /// through `closed_loop::run_with`, the function `armsim run` calls: the scenario
    /// fields on a copy of the scenario, the controller's through its `adjust` hook.
    /// Err: the run could not be made or the FE model stopped it early.
    pub fn simulate(&self, x: &[f64]) -> Result<Response, String> {
        let mut s = self.scenario.clone();
        for (b, &v) in self.bounds.iter().zip(x) {
            b.param.set_on_scenario(&mut s, v);
        }
        // σ_max lives in the arm: a copy of it for these values.
        let own_arm = parameters::arm_with(
            self.arm,
            self.bounds.iter().map(|b| &b.param).zip(x.iter().copied()),
        )?;
        let arm = own_arm.as_ref().unwrap_or(self.arm);
        let r = closed_loop::run_with(arm, &s, &self.options, |mut c| {
            for (b, &v) in self.bounds.iter().zip(x) {
                b.param.set_on_controller(&mut c, v);
            }
            c
        })
        .map_err(|e| e.to_string())?;
        if let Some(why) = r.stopped {
            return Err(why);
        }
        Ok(Response {
            angle_deg: r.trace.angle.iter().map(|a| a.to_degrees()).collect(),
            time: r.trace.time,
        })
    }

    /// θ_sim − θ_meas at every measured sample [deg]; Err if the run failed or does
    /// not reach the window's end.
    pub fn residuals(&self, x: &[f64]) -> Result<Vec<f64>, String> {
        let sim = self.simulate(x)?;
        self.residuals_of(&sim)
    }

    /// The residuals of a response already simulated.
    pub fn residuals_of(&self, sim: &Response) -> Result<Vec<f64>, String> {
        self.measured
            .time
            .iter()
            .zip(&self.measured.angle_deg)
            .map(|(&t, &y)| {
                sim.at(t).map(|s| s - y).ok_or_else(|| {
                    format!(
                        "the run ends at {} s, before the sample at {t} s",
                        sim.time.last().copied().unwrap_or(0.0)
                    )
                })
            })
            .collect()
    }
}

/// √(mean r²).
pub fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt()
}

/// Which part of the fit asked for a run (a column of `iterations.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The start and the other vertices of the initial simplex (run in parallel).
    Simplex,
    /// Nelder–Mead's reflections, expansions, contractions and shrinks.
    NelderMead,
    /// The finite differences of the uncertainty (run in parallel).
    Jacobian,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Simplex => "simplex",
            Phase::NelderMead => "nelder_mead",
            Phase::Jacobian => "jacobian",
        }
    }
}

/// One run of the model.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// 1, 2, ... in the order logged.
    pub index: usize,
    pub phase: Phase,
    /// The physical parameters.
    pub x: Vec<f64>,
    /// +∞ when the run failed.
    pub rms_deg: f64,
    /// Why the run failed, if it did.
    pub failure: Option<String>,
}

/// Runs the model for the optimizer and the uncertainty: remembers every result
/// (Nelder–Mead asks for the initial simplex again in its `init`, after it was
/// computed in parallel here), logs each run once in a deterministic order, and tells
/// the caller after each (the progress bar).
pub struct Evaluator<'p, 'a> {
    pub problem: &'p Problem<'a>,
    cache: Mutex<HashMap<Vec<u64>, Vec<f64>>>,
    log: Mutex<Vec<Evaluation>>,
    on_evaluation: &'p (dyn Fn(&Evaluation) + Sync),
}

fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// The residuals' stand-in for a failed run: rms +∞.
const FAILED: f64 = f64::INFINITY;

impl<'p, 'a> Evaluator<'p, 'a> {
    pub fn new(problem: &'p Problem<'a>, on_evaluation: &'p (dyn Fn(&Evaluation) + Sync)) -> Self {
        Evaluator {
            problem,
            cache: Mutex::new(HashMap::new()),
            log: Mutex::new(Vec::new()),
            on_evaluation,
        }
    }

    /// The residuals at each of `xs` (physical), the new ones run in parallel (rayon;
    /// each run is deterministic, and they are logged in the order of `xs`, so the
    /// result and the log do not depend on the scheduling). A failed run's residuals
    /// are a single +∞.
    pub fn batch(&self, xs: &[Vec<f64>], phase: Phase) -> Vec<Vec<f64>> {
        let mut todo: Vec<&Vec<f64>> = Vec::new();
        {
            let cache = self.cache.lock().expect("no run panics while holding it");
            for x in xs {
                if !cache.contains_key(&key(x)) && !todo.iter().any(|t| key(t) == key(x)) {
                    todo.push(x);
                }
            }
        }
        let results: Vec<Result<Vec<f64>, String>> =
            todo.par_iter().map(|x| self.problem.residuals(x)).collect();
        {
            let mut cache = self.cache.lock().expect("no run panics while holding it");
            let mut log = self.log.lock().expect("no run panics while holding it");
            for (x, r) in todo.iter().zip(results) {
                let (res, failure) = match r {
                    Ok(res) => (res, None),
                    Err(why) => (vec![FAILED], Some(why)),
                };
                let e = Evaluation {
                    index: log.len() + 1,
                    phase,
                    x: (*x).clone(),
                    rms_deg: rms(&res),
                    failure,
                };
                (self.on_evaluation)(&e);
                log.push(e);
                cache.insert(key(x), res);
            }
        }
        let cache = self.cache.lock().expect("no run panics while holding it");
        xs.iter().map(|x| cache[&key(x)].clone()).collect()
    }

    /// The RMS error at `x` (physical).
    pub fn rms(&self, x: &[f64], phase: Phase) -> f64 {
        rms(&self.batch(std::slice::from_ref(&x.to_vec()), phase)[0])
    }

    /// Every run so far, in order.
    pub fn log(&self) -> Vec<Evaluation> {
        self.log
            .lock()
            .expect("no run panics while holding it")
            .clone()
    }
}

/// Nelder–Mead's view of the objective: the RMS error at the physical point of u.
pub struct Cost<'e, 'p, 'a> {
    pub evaluator: &'e Evaluator<'p, 'a>,
}

impl argmin::core::CostFunction for Cost<'_, '_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let x = to_physical(&self.evaluator.problem.bounds, u);
        Ok(self.evaluator.rms(&x, Phase::NelderMead))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fold_reflects_into_the_unit_interval_continuously() {
        // Values worked out by hand from the triangle wave.
        for (u, f) in [
            (0.0, 0.0),
            (0.25, 0.25),
            (1.0, 1.0),
            (1.25, 0.75),
            (2.0, 0.0),
            (-0.25, 0.25),
            (-1.5, 0.5),
            (3.5, 0.5),
        ] {
            assert!((fold(u) - f).abs() < 1e-15, "fold({u}) = {}", fold(u));
        }
    }

    #[test]
    fn interpolation_is_linear_between_samples_and_none_outside() {
        let r = Response {
            time: vec![0.0, 1e-3, 2e-3],
            angle_deg: vec![88.0, 89.0, 91.0],
        };
        assert_eq!(r.at(0.0), Some(88.0));
        assert_eq!(r.at(2e-3), Some(91.0));
        assert!((r.at(0.7e-3).unwrap() - 88.7).abs() < 1e-12);
        assert!((r.at(1.5e-3).unwrap() - 90.0).abs() < 1e-12);
        assert_eq!(r.at(2.1e-3), None);
        assert_eq!(r.at(-1e-9), None);
    }
}
