//! The elbow oscillation (`solver::scenario::oscillation`) against values computed
//! without the FE engine or the crate's fit:
//!
//! * the muscle law of docs/model.md §3 written out (`muscle_law::law_force`, shared with
//!   `scenario_passive.rs`) with the arm's lengths and moment arms, the joint spring of
//!   docs/model.md §6 and the rigid lower arm's inertia (`ArmModel::lower_arm_inertia`,
//!   0.0324 kg m²), along the motion's closed form, projected on the fundamental by a
//!   quadrature of its own;
//! * the small-signal stiffness and parallel damping of `ArmModel::small_signal` at
//!   zero activation (what `armsim model` prints for its own activations);
//! * the elbow damper's coefficient;
//! * the engine's energy account (the work the drive does per cycle).

mod muscle_law;

use muscle_law::law_force;
use solver::arm::ArmModel;
use solver::scenario::oscillation::{
    run_oscillation, stiffness_and_inertia, Oscillation, OscillationOptions, OscillationRun,
};
use solver::scenario::LowerArm;

fn arm() -> ArmModel {
    ArmModel::bundled().unwrap()
}

fn rigid(f: f64, elbow_damping: f64) -> OscillationRun {
    run_oscillation(
        &arm(),
        &OscillationOptions {
            frequency_hz: f,
            cycles: 2,
            elbow_damping,
            ..OscillationOptions::default()
        },
    )
    .unwrap()
}

/// The moment the drive needs to turn the rigid lower arm at t: I·θ̈ minus the
/// muscles' moment Σ F·r, minus the joint spring's −0.6·(θ − 88°), plus the elbow
/// damper's D·θ̇. Each muscle lengthens at dl/dθ·θ̇ (a central difference of the
/// arm's length).
fn reference_drive_moment(arm: &ArmModel, m: &Oscillation, damper: f64, t: f64) -> f64 {
    let (th, w) = (m.angle(t), m.velocity(t));
    let h = 1e-6;
    let muscles: f64 = (0..arm.muscles().len())
        .map(|i| {
            let dl = (arm.muscle_length(i, th + h) - arm.muscle_length(i, th - h)) / (2.0 * h);
            law_force(arm, i, 0.0, arm.muscle_length(i, th), dl * w, true) * arm.moment_arm(i, th)
        })
        .sum();
    let spring = -0.6 * (th - 88f64.to_radians());
    arm.lower_arm_inertia(false) * m.acceleration(t) - muscles - spring + damper * w
}

/// The fundamental of the reference over `cycles` cycles after the ramp:
/// (k_dyn, c), from ∫ M sin ωt and ∫ M cos ωt (midpoint rule, 4000 points a cycle).
fn reference_fit(arm: &ArmModel, m: &Oscillation, damper: f64, cycles: usize) -> (f64, f64) {
    let n = 4000 * cycles;
    let (t0, period, w) = (m.ramp(), 1.0 / m.frequency, m.omega());
    let (mut s, mut c) = (0.0, 0.0);
    for j in 0..n {
        let t = t0 + (j as f64 + 0.5) / n as f64 * cycles as f64 * period;
        let md = reference_drive_moment(arm, m, damper, t);
        s += md * (w * t).sin();
        c += md * (w * t).cos();
    }
    // M ≈ M0 + k_dyn·A·sin ωt + c·A·ω·cos ωt.
    (
        2.0 * s / (n as f64 * m.amplitude),
        2.0 * c / (n as f64 * m.amplitude * w),
    )
}

#[test]
fn the_rigid_arm_gives_the_muscle_law_and_its_own_inertia() {
    let arm = arm();
    let i_rigid = arm.lower_arm_inertia(false);
    assert!((i_rigid - 0.0324).abs() < 5e-5, "{i_rigid}");
    let mut line = Vec::new();
    let mut line_ref = Vec::new();
    for f in [1.0, 2.0, 5.0] {
        let r = rigid(f, 0.0);
        let (k_ref, c_ref) = reference_fit(&arm, &r.motion, 0.0, 2);
        let (k, c) = (r.fit.dynamic_stiffness, r.fit.damping);
        println!(
            "{f} Hz: k_dyn {k:.5} (law {k_ref:.5}), c {c:.5} (law {c_ref:.5}), R² {:.7}",
            r.fit.r_squared
        );
        // Not 1: the muscles are not linear (the clamp at F ≥ 0 cuts the parallel
        // damping of slack muscles while they shorten, and the parallel elastic law
        // is exponential), which shows most at 1 Hz, where the moment is smallest.
        assert!(r.fit.r_squared > 0.995, "{f} Hz: R² {}", r.fit.r_squared);
        assert!(
            (k - k_ref).abs() < 0.005 * k_ref.abs() + 0.005,
            "{f} Hz: k_dyn {k} against {k_ref}"
        );
        assert!(
            (c - c_ref).abs() < 0.01 * c_ref.abs() + 1e-3,
            "{f} Hz: c {c} against {c_ref}"
        );
        line.push((r.motion.omega(), k));
        line_ref.push((r.motion.omega(), k_ref));
    }
    // Across the three frequencies: the inertia about the axis and the stiffness.
    let (k, i) = stiffness_and_inertia(&line).unwrap();
    let (k_ref, _) = stiffness_and_inertia(&line_ref).unwrap();
    println!("across frequencies: k {k:.5} (law {k_ref:.5}), I {i:.6} (arm {i_rigid:.6})");
    assert!(
        (i - i_rigid).abs() < 0.01 * i_rigid,
        "I {i} against {i_rigid}"
    );
    assert!((k - k_ref).abs() < 0.01 * k_ref, "k {k} against {k_ref}");
    // The small-signal stiffness at zero activation (passive elastic slope) plus the
    // joint spring's 0.6: the same k to within the exponential's curvature over ±2°.
    let ss = arm.small_signal(arm.theta0(), 0.0, 0.0);
    let k_ss = ss.stiffness + 0.6;
    println!(
        "small signal at zero activation: stiffness {:.5} + 0.6, parallel damping {:.5}",
        ss.stiffness,
        ss.flexor.damping_parallel + ss.extensor.damping_parallel
    );
    assert!((k - k_ss).abs() < 0.03 * k_ss, "k {k} against {k_ss}");
}

#[test]
fn the_elbow_damper_adds_its_coefficient_to_c() {
    let (off, on) = (rigid(2.0, 0.0), rigid(2.0, 1.0));
    let dc = on.fit.damping - off.fit.damping;
    let dk = on.fit.dynamic_stiffness - off.fit.dynamic_stiffness;
    println!("Δc {dc:.6}, Δk_dyn {dk:.6}");
    assert!((dc - 1.0).abs() < 0.005, "Δc {dc}");
    // The engine's damper acts with the half-step velocity, dt/2 after the reaction's
    // time: an in-phase part D·ω²·dt/2 = 0.0079 N m/rad at 2 Hz.
    let half_step = 1.0 * (4.0 * std::f64::consts::PI).powi(2) * 0.5e-4;
    assert!((dk - half_step).abs() < 0.002, "Δk_dyn {dk}");
}

#[test]
fn the_drive_does_pi_c_omega_a_squared_of_work_per_cycle() {
    // Over whole cycles of a steady oscillation the drive's work is what the dampers
    // dissipate: ∮ c·θ̇ dθ = π·c·ω·A². The engine books the work of prescribed
    // motions itself (`Energies::external`); the fit sees only the reaction.
    for (f, damper) in [(2.0, 0.0), (5.0, 1.0)] {
        let r = rigid(f, damper);
        let (engine, fit) = (r.external_work_per_cycle, r.fitted_dissipation_per_cycle());
        println!("{f} Hz, damper {damper}: engine {engine:.6e} J, π c ω A² {fit:.6e} J");
        assert!(
            (engine - fit).abs() < 0.02 * fit,
            "{f} Hz: {engine} against {fit}"
        );
    }
}

#[test]
fn a_short_oscillation_of_the_deformable_arm_books_its_fitted_dissipation() {
    // One 20 Hz cycle after the ramp (0.1 s simulated, about 30 s wall), of 0.25° so
    // that the peak acceleration Aω² is that of 2° at 5 Hz (at 2° and 20 Hz the
    // flesh's distal elements invert within the ramp): the fit of
    // the drive's reaction and the engine's energy account must agree on the work
    // per cycle, and what the engine books as damping must be a part of it.
    let arm = arm();
    let r = run_oscillation(
        &arm,
        &OscillationOptions {
            lower_arm: LowerArm::Deformable,
            frequency_hz: 20.0,
            amplitude: 0.25f64.to_radians(),
            ..OscillationOptions::default()
        },
    )
    .unwrap();
    let (engine, fit) = (r.external_work_per_cycle, r.fitted_dissipation_per_cycle());
    println!(
        "deformable 20 Hz: k_dyn {:.4}, c {:.5}, R² {:.5}, engine {engine:.5e} J, π c ω A² {fit:.5e} J, \
         damping {:.5e} J, {} steps, {:.1} s",
        r.fit.dynamic_stiffness,
        r.fit.damping,
        r.fit.r_squared,
        r.engine_damping_per_cycle,
        r.trace.steps,
        r.trace.wall_time_s
    );
    assert!(r.fit.r_squared > 0.99, "R² {}", r.fit.r_squared);
    assert!((engine - fit).abs() < 0.05 * fit, "{engine} against {fit}");
    assert!(r.engine_damping_per_cycle > 0.0 && r.engine_damping_per_cycle < engine);
}

#[test]
fn the_command_names_bad_options_and_writes_its_files() {
    let exe = env!("CARGO_BIN_EXE_armsim");
    let dir = std::env::temp_dir().join(format!("armsim-oscillate-{}", std::process::id()));
    let run = |args: &[&str]| {
        std::process::Command::new(exe)
            .arg("oscillate")
            .args(args)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap()
    };
    for (args, message) in [
        (
            &["--frequencies", "1,x"][..],
            "--frequencies \"1,x\": \"x\" is not a number of Hz",
        ),
        (&["--frequencies", "100"][..], "100 Hz must be in (0, 50]"),
        (
            &["--amplitude-deg", "0"][..],
            "--amplitude-deg 0: must be in (0, 20]",
        ),
        (&["--cycles", "0"][..], "--cycles 0: must be at least 1"),
        (
            &["--elbow-damping", "-1"][..],
            "--elbow-damping -1: must be >= 0",
        ),
    ] {
        let out = run(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {}", dir.display());
    }
    let out = run(&["--lower-arm", "rigid", "--frequencies", "2,5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("armsim oscillate: run ").count(), 2, "{err}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("oscillation.json")).unwrap())
            .unwrap();
    let runs = doc["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for key in [
        "dynamic_stiffness_nm_per_rad",
        "damping_nms_per_rad",
        "stiffness_with_rigid_inertia_nm_per_rad",
        "r_squared",
    ] {
        assert!(runs[0][key].is_f64(), "{key}");
    }
    let i = doc["across_frequencies"]["rigid"]["inertia_kgm2"]
        .as_f64()
        .unwrap();
    assert!((i - 0.0324).abs() < 0.001, "{i}");
    // Only one arm: no tissue share.
    assert_eq!(doc["tissue_share"].as_array().map(Vec::len), Some(0));
    let csv = std::fs::read_to_string(dir.join("oscillation_traces.csv")).unwrap();
    assert!(csv.starts_with("lower_arm,frequency_hz,time_s,"));
    // One ramp and one fitted cycle: 1 s at 2 Hz and 0.4 s at 5 Hz, a row a
    // millisecond, and the header.
    assert_eq!(csv.lines().count(), 1 + 1000 + 400);
    std::fs::remove_dir_all(&dir).unwrap();
}
