//! `armsim fit` (solver::fit, docs/fit.md): gains known beforehand are recovered from
//! a noisy trace of the volunteer rig (simulations 29–32, rigid arm), a trace at
//! another rate than the macro step is fitted through the binary, a parameter the
//! trace cannot determine is reported as such, and bad arguments are refused by name.
//!
//! The truth is set by hand (Table 3 of Östh, Brolin & Happee 2012: 29 2.5/0/0,
//! 30 15/0/1.5, 31 8/0/2.5, 32 23.7/0/5.3 for kp/ki/kd), not read from
//! `scenario::table3`, and the trace it makes gets 0.1° of seeded Gaussian noise, so
//! the fit has to find the values again from data that do not contain them exactly.

mod cli_helpers;
use cli_helpers::armsim;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::Value;

use solver::arm::ArmModel;
use solver::fit::{self, Bounded, FitResult, FitSettings, Problem, Trace};
use solver::io::csv::save_rows;
use solver::scenario::closed_loop;
use solver::scenario::{ClosedLoopOptions, ClosedLoopScenario, Gains};

/// The sensor noise added to every trace [deg].
const NOISE_DEG: f64 = 0.1;
/// The fitted window [s]: the pulse (0.1–0.18 s), the peak (0.24–0.41 s) and the
/// first swings back, where kp and kd show. The runs end at its end.
const WINDOW: (f64, f64) = (0.0, 1.0);

/// Seeded standard normal numbers: splitmix64 for uniform bits, Box–Muller for the
/// normal (written out here so the noise depends on no crate's algorithm choice).
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // 53 bits in (0, 1]: never 0, so ln is finite.
        ((z >> 11) + 1) as f64 / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

fn arm() -> ArmModel {
    ArmModel::bundled().unwrap()
}

/// Simulation `id` with the gains `truth` (in-process, 1 ms macro step, to `stop`).
fn scenario(id: u32, truth: Gains) -> ClosedLoopScenario {
    ClosedLoopScenario {
        gains: truth,
        ..ClosedLoopScenario::table3(id).unwrap()
    }
}

fn options(stop: f64) -> ClosedLoopOptions {
    ClosedLoopOptions {
        stop: Some(stop),
        ..ClosedLoopOptions::default()
    }
}

/// The response to the truth, sampled at the macro steps, plus seeded noise.
fn noisy_trace(arm: &ArmModel, id: u32, truth: Gains, stop: f64, seed: u64) -> Trace {
    let r = closed_loop::run(arm, &scenario(id, truth), &options(stop)).unwrap();
    assert!(r.stopped.is_none());
    let mut g = Gaussian(seed);
    Trace {
        angle_deg: r
            .trace
            .angle
            .iter()
            .map(|a| a.to_degrees() + NOISE_DEG * g.sample())
            .collect(),
        time: r.trace.time,
    }
}

fn bounds(names_bounds: &[(&str, f64, f64)]) -> Vec<Bounded> {
    names_bounds
        .iter()
        .map(|&(name, lo, hi)| Bounded {
            param: fit::lookup(name).unwrap(),
            lo,
            hi,
        })
        .collect()
}

/// Fits kp, kd (bounds 0:60, 0:10, start at their middle, 30 and 5) to a noisy
/// trace of simulation `id` made with `truth` (ki stays at the scenario's 0).
fn fit_gains(id: u32, truth: Gains, seed: u64) -> (FitResult, f64) {
    let arm = arm();
    let trace = noisy_trace(&arm, id, truth, WINDOW.1, seed);
    let b = bounds(&[("kp", 0.0, 60.0), ("kd", 0.0, 10.0)]);
    let problem = Problem {
        arm: &arm,
        // The scenario the fit runs starts from other gains than the truth: only the
        // fitted values can bring it back.
        scenario: scenario(
            id,
            Gains {
                kp: 1.0,
                ki: 0.0,
                kd: 1.0,
            },
        ),
        options: options(WINDOW.1),
        measured: trace.window(Some(WINDOW), b.len()).unwrap(),
        bounds: b,
    };
    let t = Instant::now();
    let r = fit::fit(&problem, &[30.0, 5.0], &FitSettings::default(), &|_| {}).unwrap();
    (r, t.elapsed().as_secs_f64())
}

/// Within 5 % of the truth; a zero truth (kd of 29) within 0.05 N m s/rad, 5 % of
/// 1 N m s/rad, below the smallest non-zero kd of Table 3 (1.5) by a factor of 30.
fn assert_recovered(id: u32, name: &str, found: f64, truth: f64) {
    let tol = 0.05 * truth.abs().max(1.0);
    assert!(
        (found - truth).abs() <= tol,
        "simulation {id}: {name} = {found}, truth {truth} (tolerance {tol})"
    );
}

fn check_gain_recovery(id: u32, kp: f64, kd: f64) {
    let (r, wall) = fit_gains(id, Gains { kp, ki: 0.0, kd }, 1000 + id as u64);
    eprintln!(
        "simulation {id}: kp = {:.4} (truth {kp}), kd = {:.4} (truth {kd}), rms {:.5}°, \
         {} runs + {} for the uncertainty, {} iterations, converged {}, sd {:?}, {wall:.1} s",
        r.x[0],
        r.x[1],
        r.rms_deg,
        r.evaluations,
        r.uncertainty_evaluations,
        r.iterations,
        r.converged,
        r.uncertainty
            .parameters
            .iter()
            .map(|u| u.sd)
            .collect::<Vec<_>>(),
    );
    assert!(r.converged, "{}", r.termination);
    assert_recovered(id, "kp", r.x[0], kp);
    assert_recovered(id, "kd", r.x[1], kd);
    // At the optimum only the noise is left: the RMS error is the noise's standard
    // deviation (1001 samples: within ±10 % of 0.1° with a wide margin).
    assert!((r.rms_deg - NOISE_DEG).abs() < 0.01, "rms {}", r.rms_deg);
    // Both gains shape a 2–3° response sampled 1001 times: both identifiable, and
    // the truth within 4 sd of the estimate (a sd that is far too small fails here).
    for (i, truth) in [kp, kd].into_iter().enumerate() {
        let u = &r.uncertainty.parameters[i];
        assert!(u.identifiable, "simulation {id}: parameter {i}: {u:?}");
        let sd = u.sd.unwrap();
        assert!(
            (r.x[i] - truth).abs() <= 4.0 * sd + 1e-9 * truth.abs().max(1.0),
            "simulation {id}: parameter {i}: {} ± {sd}, truth {truth}",
            r.x[i]
        );
    }
}

// One test per row of Table 3's volunteer rig, each a few seconds (docs/fit.md
// has the figures of a run).

#[test]
fn sim29_gains_are_recovered_from_a_noisy_trace() {
    // The one with a zero kd: the start (kd = 5) is far above it.
    check_gain_recovery(29, 2.5, 0.0);
}

#[test]
fn sim30_gains_are_recovered_from_a_noisy_trace() {
    check_gain_recovery(30, 15.0, 1.5);
}

#[test]
fn sim31_gains_are_recovered_from_a_noisy_trace() {
    check_gain_recovery(31, 8.0, 2.5);
}

#[test]
fn sim32_gains_are_recovered_from_a_noisy_trace() {
    check_gain_recovery(32, 23.7, 5.3);
}

#[test]
fn a_fit_gives_the_same_bits_on_one_thread_as_on_several() {
    // The initial simplex and the differences run in parallel; each run is
    // deterministic and they are logged in a fixed order, so the number of threads
    // must not change a single bit of the result.
    let arm = arm();
    let truth = Gains {
        kp: 8.0,
        ki: 0.0,
        kd: 2.5,
    };
    let trace = noisy_trace(&arm, 31, truth, 0.5, 31);
    let b = bounds(&[("kp", 0.0, 60.0), ("kd", 0.0, 10.0)]);
    let problem = Problem {
        arm: &arm,
        scenario: scenario(31, truth),
        options: options(0.5),
        measured: trace.window(Some((0.0, 0.5)), b.len()).unwrap(),
        bounds: b,
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit::fit(&problem, &[30.0, 5.0], &FitSettings::default(), &|_| {}))
            .unwrap()
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.x, three.x);
    assert_eq!(one.rms_deg.to_bits(), three.rms_deg.to_bits());
    assert_eq!(one.log, three.log);
    assert_eq!(one.uncertainty, three.uncertainty);
}

#[test]
fn the_neural_delay_is_recovered_through_the_controllers_parameters() {
    // t_de reaches the run through the controller's parameters (the `adjust` hook
    // of closed_loop::run_with), not the scenario: the truth is Table 2's 34 ms, the
    // trace is made with a scenario whose controller is left at its defaults, and the
    // fit starts at the middle of 0:0.1 s, 50 ms.
    let arm = arm();
    let truth = Gains {
        kp: 23.7,
        ki: 0.0,
        kd: 5.3,
    };
    let trace = noisy_trace(&arm, 32, truth, WINDOW.1, 34);
    let b = bounds(&[("t_de", 0.0, 0.1)]);
    let problem = Problem {
        arm: &arm,
        scenario: scenario(32, truth),
        options: options(WINDOW.1),
        measured: trace.window(Some(WINDOW), b.len()).unwrap(),
        bounds: b,
    };
    let r = fit::fit(&problem, &[0.05], &FitSettings::default(), &|_| {}).unwrap();
    eprintln!("t_de: {:?}, {:?}", r.x, r.uncertainty.parameters);
    assert!(r.converged);
    assert!((r.x[0] - 0.034).abs() <= 0.05 * 0.034, "t_de = {}", r.x[0]);
    assert!(r.uncertainty.parameters[0].identifiable);
}

#[test]
fn ki_over_half_a_second_is_not_identifiable() {
    // Over 0.5 s, 0.4 s after the pulse's start, the integral of the deviation is
    // small (∫Δθ dt ≈ 0.02 rad s): ki's share of the moment demand stays a small
    // fraction of kp's and kd's, and the noise hides it. kp and kd stay determined.
    let arm = arm();
    let truth = Gains {
        kp: 23.7,
        ki: 0.0,
        kd: 5.3,
    };
    let window = (0.0, 0.5);
    let trace = noisy_trace(&arm, 32, truth, window.1, 7);
    let b = bounds(&[("kp", 0.0, 60.0), ("ki", 0.0, 100.0), ("kd", 0.0, 10.0)]);
    let problem = Problem {
        arm: &arm,
        scenario: scenario(32, truth),
        options: options(window.1),
        measured: trace.window(Some(window), b.len()).unwrap(),
        bounds: b,
    };
    let r = fit::fit(
        &problem,
        &[30.0, 50.0, 5.0],
        &FitSettings::default(),
        &|_| {},
    )
    .unwrap();
    let u = &r.uncertainty.parameters;
    eprintln!("ki over 0.5 s: x = {:?}, {u:?}", r.x);
    assert!(!u[1].identifiable, "ki: {:?} at {}", u[1], r.x[1]);
    assert!(u[0].identifiable && u[2].identifiable, "{u:?}");
}

// ---- through the binary -------------------------------------------------------

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("fit", tag)
}

fn write_trace(path: &Path, time: &[f64], angle_deg: &[f64]) {
    let rows: Vec<[f64; 2]> = time.iter().zip(angle_deg).map(|(&t, &a)| [t, a]).collect();
    save_rows(path, &["time_s", "elbow_angle_deg"], rows).unwrap();
}

#[test]
fn a_trace_sampled_every_0_7_ms_is_fitted_through_the_cli() {
    // Simulation 30's response at its 1 ms macro steps, linearly interpolated to a
    // 0.7 ms grid that meets the macro steps only every 7 ms, plus the noise: the
    // fit must compare at the trace's own times. (Interpolating a 1 ms sampling of a
    // 2–3 Hz, 2° swing errs by about θ''·h²/8 ≈ 1e-4°, a thousandth of the noise.)
    let arm = arm();
    let (kp, kd) = (15.0, 1.5);
    let r = closed_loop::run(
        &arm,
        &scenario(30, Gains { kp, ki: 0.0, kd }),
        &options(0.8),
    )
    .unwrap();
    let sim = fit::Response {
        time: r.trace.time.clone(),
        angle_deg: r.trace.angle.iter().map(|a| a.to_degrees()).collect(),
    };
    let mut g = Gaussian(30);
    let time: Vec<f64> = (0..=1142).map(|k| k as f64 * 7e-4).collect();
    let angle: Vec<f64> = time
        .iter()
        .map(|&t| sim.at(t).unwrap() + NOISE_DEG * g.sample())
        .collect();
    let d = tmp("rate");
    let trace = d.join("trace.csv");
    write_trace(&trace, &time, &angle);
    let out = d.join("fit");
    let o = armsim(&[
        "fit",
        "30",
        "--trace",
        trace.to_str().unwrap(),
        "--params",
        "kp,kd",
        "--bounds",
        "kp=0:60,kd=0:10",
        "--window",
        "0.05:0.7994",
        "--in-process",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let found = |name: &str| j["params"][name].as_f64().unwrap();
    assert_recovered(30, "kp", found("kp"), kp);
    assert_recovered(30, "kd", found("kd"), kd);
    assert_eq!(j["converged"], true);
    // The window's samples: 0.05 s to 0.7994 s on the 0.7 ms grid, k = 72..=1142.
    assert_eq!(j["samples"], 1142 - 72 + 1);
    for name in ["kp", "kd"] {
        assert_eq!(j["parameters"][name]["identifiable"], true, "{name}");
        assert!(j["parameters"][name]["sd"].as_f64().unwrap() > 0.0);
    }
    // One row per simulation: the optimizer's and the uncertainty's.
    let csv = std::fs::read_to_string(out.join("iterations.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "evaluation,phase,kp,kd,rms_deg,failure"
    );
    let runs = j["evaluations"].as_u64().unwrap() + j["uncertainty_evaluations"].as_u64().unwrap();
    assert_eq!(lines.count() as u64, runs);
    let png = std::fs::read(out.join("fit.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_arguments_are_refused_by_name_before_anything_runs() {
    let d = tmp("errors");
    let good = d.join("trace.csv");
    write_trace(&good, &[0.0, 0.001, 0.002, 0.003], &[88.0; 4]);
    let no_angle = d.join("no_angle.csv");
    save_rows(
        &no_angle,
        &["time_s", "angle_deg"],
        [[0.0, 88.0], [0.001, 88.0]],
    )
    .unwrap();
    let out = d.join("out");
    let run = |extra: &[&str], trace: &Path| {
        let mut args = vec![
            "fit",
            "32",
            "--in-process",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = armsim(&args);
        assert_eq!(o.status.code(), Some(1), "{extra:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run(&["--params", "kp,kq"], &good);
    assert!(
        e.contains("unknown parameter \"kq\"") && e.contains("t_de"),
        "{e}"
    );
    let e = run(&["--params", "kp", "--bounds", "kp=-5:10"], &good);
    assert!(e.contains("kp=-5:10") && e.contains(">= 0"), "{e}");
    let e = run(&["--params", "kp", "--bounds", "kp=10:5"], &good);
    assert!(e.contains("lower bound must be below"), "{e}");
    let e = run(&["--params", "kp", "--bounds", "kd=0:5"], &good);
    assert!(e.contains("kd is not among the fitted"), "{e}");
    let e = run(&["--params", "kp"], &no_angle);
    assert!(
        e.contains("no_angle.csv") && e.contains("no column elbow_angle_deg"),
        "{e}"
    );
    let e = run(&["--params", "kp", "--window", "0:5"], &good);
    assert!(
        e.contains("outside the trace") && e.contains("0.003"),
        "{e}"
    );
    let o = armsim(&[
        "fit",
        "10",
        "--trace",
        good.to_str().unwrap(),
        "--params",
        "kp",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("open loop") && e.contains("closed-loop"), "{e}");
    assert!(
        !out.exists(),
        "nothing is written when the arguments are wrong"
    );
    let _ = std::fs::remove_dir_all(&d);
}
