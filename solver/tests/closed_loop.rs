//! Closed-loop simulations 26–27 and 29–32 with the controller crate linked in
//! (`tests/closed_loop_fmu.rs` runs the same through the packaged FMU).

use solver::arm::ArmModel;
use solver::scenario::closed_loop::{self, ELBOW_DAMPER_NMS_PER_RAD};
use solver::scenario::{
    ClosedLoopOptions, ClosedLoopScenario, ElbowJoint, Gains, LowerArm, RunResult,
};

fn arm() -> ArmModel {
    ArmModel::bundled().expect("bundled arm")
}

/// Table 3 row `id` on the rigid lower arm: these tests are about the loop on the
/// rigid arm (26 and 27 default to the deformable one, as in Table 3; it runs in
/// `tests/deformable_arm.rs`).
fn rigid(id: u32) -> ClosedLoopScenario {
    ClosedLoopScenario {
        lower_arm: LowerArm::Rigid,
        ..ClosedLoopScenario::table3(id).expect("runnable")
    }
}

fn run(id: u32, opts: &ClosedLoopOptions) -> RunResult {
    let s = rigid(id);
    closed_loop::run(&arm(), &s, opts).unwrap_or_else(|e| panic!("sim {id}: {e}"))
}

fn num(r: &RunResult, key: &str) -> f64 {
    r.summary
        .get(key)
        .and_then(|v| v.as_f64())
        .unwrap_or_else(|| panic!("summary key {key} missing: {:?}", r.summary))
}

fn deg(r: &RunResult) -> Vec<f64> {
    r.trace.angle.iter().map(|a| a.to_degrees()).collect()
}

#[test]
fn gravity_posture_is_held_with_sim27_gains_and_lost_without_feedback() {
    let opts = ClosedLoopOptions::default();
    let held = run(27, &opts);
    let lost = run(26, &opts);
    // Held: the sag stays a few degrees (the paper's sim 27 sags by a few degrees and
    // returns) and the integral action brings the arm back to 88°.
    let (min27, final27) = (num(&held, "min_angle_deg"), num(&held, "final_angle_deg"));
    assert!(min27 > 83.0 && min27 < 88.0, "sim 27 min {min27}");
    assert!((final27 - 88.0).abs() < 0.5, "sim 27 final {final27}");
    // At rest at the end the elbow moment of muscles, joint spring and damper
    // balances gravity: m·g × (centre of mass − axis) about the axis, from arm.json
    // (the lower arm is back at θ0 = 88°, where arm.json gives its centre of mass).
    let a = arm();
    let (p, n) = a.axis();
    let la = &a.data().lower_arm;
    let com = nalgebra::Vector3::from(la.com_m) - p;
    let gravity = nalgebra::Vector3::new(0.0, 0.0, -9.81 * la.mass_kg);
    let gravity_moment = n.dot(&com.cross(&gravity));
    let m_end = *held.trace.moment.last().unwrap();
    assert!(
        (m_end + gravity_moment).abs() < 0.01 * gravity_moment.abs(),
        "elbow moment {m_end} vs gravity {gravity_moment}"
    );
    // Lost: without feedback only co-contraction and the 0.6 N m/rad joint spring
    // resist a gravity moment of 1.6 N m (docs/closed-loop.md §2): the arm falls
    // tens of degrees.
    let min26 = num(&lost, "min_angle_deg");
    assert!(min26 < 60.0, "sim 26 min {min26}");
    // The damper belongs to the feedback loop: 26 (no feedback) runs without it and
    // says so; 27 names it as not in the paper.
    assert_eq!(num(&lost, "elbow_damping_nms_per_rad"), 0.0);
    assert_eq!(lost.summary["elbow_damper"], "none");
    assert_eq!(
        held.summary["elbow_damper"],
        "elbow damper 2.6 N m s/rad (not in the paper)"
    );
    assert_eq!(
        num(&lost, "peak_flexor_activation"),
        num(&lost, "flexor_cocontraction")
    );
    // The recorded kinds and keys.
    for r in [&held, &lost] {
        for key in [
            "min_angle_deg",
            "time_of_min_s",
            "final_angle_deg",
            "peak_flexor_activation",
            "peak_extensor_activation",
            "macro_step_s",
            "macro_steps",
            "fe_steps",
            "wall_time_s",
        ] {
            assert!(r.summary.contains_key(key), "{key}");
        }
        assert_eq!(r.summary["lower_arm"], "rigid");
        assert_eq!(r.summary["macro_steps"], 2000);
    }
}

#[test]
fn without_the_elbow_damping_sim27_oscillates_with_growing_amplitude() {
    // docs/model.md §4 note: the Hill law's eccentric branch saturates within mm/s, so the
    // muscles damp only very slow motion; with sim 27's gains and the 34 ms delay the
    // loop then has no positive phase margin. docs/closed-loop.md §3.
    let undamped = run(
        27,
        &ClosedLoopOptions {
            elbow_damping: Some(0.0),
            ..ClosedLoopOptions::default()
        },
    );
    let a = deg(&undamped);
    let swing = |from: f64, to: f64| {
        let w: Vec<f64> = undamped
            .trace
            .time
            .iter()
            .zip(&a)
            .filter(|(t, _)| **t >= from && **t < to)
            .map(|(_, d)| *d)
            .collect();
        w.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - w.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let (first, second) = (swing(0.0, 0.5), swing(0.5, 1.0));
    assert!(
        second > 1.5 * first && second > 30.0,
        "swing 0–0.5 s {first}°, 0.5–1 s {second}°"
    );
    // With it the same run settles: the last half second moves less than 0.05°.
    let damped = run(27, &ClosedLoopOptions::default());
    assert_eq!(
        damped.summary["elbow_damping_nms_per_rad"],
        ELBOW_DAMPER_NMS_PER_RAD
    );
    let d = deg(&damped);
    let tail = &d[d.len() - 500..];
    let spread = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - tail.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread < 0.05, "sim 27 last 0.5 s spread {spread}°");
}

/// Peak-to-peak swing of the angle [deg] over [from, to).
fn swing(r: &RunResult, from: f64, to: f64) -> f64 {
    let w: Vec<f64> = r
        .trace
        .time
        .iter()
        .zip(deg(r))
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(_, d)| d)
        .collect();
    w.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - w.iter().cloned().fold(f64::INFINITY, f64::min)
}

#[test]
fn the_elbow_damper_is_about_twice_the_stability_edge_of_sim27() {
    // The damper is not in the paper; its value is chosen for stability
    // (docs/closed-loop.md §3: sim 27 keeps oscillating at 1.2 N m s/rad and settles
    // at 1.3), and the constant claims a margin of about 2 over that edge. So with
    // 0.4 × the constant the loop must keep a large oscillation, and with 0.55 × it
    // must settle: the edge lies between the two, i.e. the constant is 1.8–2.5 times
    // the edge. Changing the constant without re-measuring the edge fails here.
    let at = |factor: f64| {
        run(
            27,
            &ClosedLoopOptions {
                elbow_damping: Some(factor * ELBOW_DAMPER_NMS_PER_RAD),
                ..ClosedLoopOptions::default()
            },
        )
    };
    let (below, above) = (at(0.4), at(0.55));
    let (s_below, s_above) = (swing(&below, 1.5, 2.0), swing(&above, 1.5, 2.0));
    assert!(
        s_below > 5.0,
        "{} N m s/rad: last 0.5 s swing {s_below}° (should still oscillate)",
        0.4 * ELBOW_DAMPER_NMS_PER_RAD
    );
    assert!(
        s_above < 0.05,
        "{} N m s/rad: last 0.5 s swing {s_above}° (should have settled)",
        0.55 * ELBOW_DAMPER_NMS_PER_RAD
    );
}

/// The largest distance of the angle from its start [deg].
fn largest_excursion(r: &RunResult) -> f64 {
    let d = deg(r);
    d.iter().map(|x| (x - d[0]).abs()).fold(0.0, f64::max)
}

/// A scenario file of `solver/examples/scenarios/`.
fn example_scenario(name: &str) -> ClosedLoopScenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/scenarios")
        .join(name);
    ClosedLoopScenario::from_json_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn without_the_damper_a_small_pulse_stays_bounded_and_a_large_one_needs_it() {
    // docs/closed-loop.md §3: the eccentric force–velocity branch damps small motions
    // (it is linear up to ~0.1 rad/s at the joint) but saturates beyond, where it acts
    // like friction against the 34 ms delay. So whether the loop needs the damper
    // depends on the size of the perturbation. Sim 27's gains, the volunteer rig
    // without the hand mass, no damper (the example scenario files):
    let opts = ClosedLoopOptions::default();
    let small = closed_loop::run(
        &arm(),
        &example_scenario("pulse_0.5n_no_damper.json"),
        &opts,
    )
    .expect("0.5 N");
    let large_scenario = example_scenario("pulse_2n_no_damper.json");
    let large = closed_loop::run(&arm(), &large_scenario, &opts).expect("2 N");
    assert_eq!(small.summary["elbow_damper"], "none");
    // 0.5 N: the excursion stays within ±0.25° of the start, and the swing decays.
    let off = largest_excursion(&small);
    assert!(off < 0.25, "0.5 N without the damper: {off}° off the start");
    assert!(
        swing(&small, 3.0, 4.0) < 0.7 * swing(&small, 0.0, 1.0),
        "0.5 N: swing {}° in the last second vs {}° in the first",
        swing(&small, 3.0, 4.0),
        swing(&small, 0.0, 1.0)
    );
    // 2 N: the loop falls into a large limit cycle (tens of degrees).
    assert!(
        swing(&large, 2.0, 4.0) > 20.0,
        "2 N without the damper: swing {}°",
        swing(&large, 2.0, 4.0)
    );
    // The same 2 N pulse with the damper: held within half a degree, settled by 2 s.
    let damped = closed_loop::run(
        &arm(),
        &large_scenario,
        &ClosedLoopOptions {
            elbow_damping: Some(ELBOW_DAMPER_NMS_PER_RAD),
            stop: Some(2.0),
            ..ClosedLoopOptions::default()
        },
    )
    .expect("2 N with the damper");
    let off = largest_excursion(&damped);
    assert!(off < 0.5, "2 N with the damper: {off}° off the start");
    assert!(swing(&damped, 1.5, 2.0) < 0.05);
}

#[test]
fn macro_step_convergence_is_first_order_and_is_the_hold_of_the_activations() {
    // The master holds each macro step's activations, the controller's newest output
    // a(t_k+1), over [t_k, t_k+1]: compared with a continuous coupling the muscles get
    // their activation H/2 early on average (the angle input needs no such
    // correction: the controller interpolates its delay history linearly). So a run at
    // H is, to first order, the H → 0 run with the neural delay T_de shortened by H/2,
    // and H = 1 ms differs from H = 0.25 ms like a delay shorter by
    // (1 − 0.25)/2 = 0.375 ms. The tolerance is that prediction, computed by a second
    // run at H = 0.25 ms with T_de − 0.375 ms: the measured difference must be within
    // a factor 2 of it (the hold is not exactly a delay: the first-order filters
    // smooth it). And the convergence is first order: e(1 ms)/e(0.5 ms) ≈
    // (1 − 0.25)/(0.5 − 0.25) = 3.
    for (id, stop) in [(27, 0.6), (32, 0.6)] {
        let s = rigid(id);
        let at = |h: f64, shorter_delay: f64| {
            closed_loop::run_with(
                &arm(),
                &s,
                &ClosedLoopOptions {
                    macro_step: h,
                    stop: Some(stop),
                    ..ClosedLoopOptions::default()
                },
                |p| controller::Params {
                    t_de: p.t_de - shorter_delay,
                    ..p
                },
            )
            .unwrap()
        };
        let (r1, r2, r4) = (at(1e-3, 0.0), at(5e-4, 0.0), at(2.5e-4, 0.0));
        let predicted = at(2.5e-4, 0.375e-3);
        // Compare at the 1 ms instants.
        let sample = |r: &RunResult, every: usize| -> Vec<f64> {
            r.trace.angle.iter().step_by(every).cloned().collect()
        };
        let (a1, a2, a4, ap) = (
            sample(&r1, 1),
            sample(&r2, 2),
            sample(&r4, 4),
            sample(&predicted, 4),
        );
        assert_eq!(a1.len(), a4.len());
        let max_diff = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max)
        };
        let (e1, e2, ep) = (max_diff(&a1, &a4), max_diff(&a2, &a4), max_diff(&ap, &a4));
        assert!(
            e1 > 0.5 * ep && e1 < 2.0 * ep,
            "sim {id}: |θ(1 ms) − θ(0.25 ms)| = {e1} rad, delay prediction {ep} rad"
        );
        let ratio = e1 / e2;
        assert!(
            (2.0..=4.5).contains(&ratio),
            "sim {id}: error ratio {ratio} (e1 {e1}, e2 {e2})"
        );
        // In degrees this is far below what the summaries report (0.01° steps).
        assert!(e1.to_degrees() < 0.05, "sim {id}: {}°", e1.to_degrees());
    }
}

#[test]
fn pulse_excursion_falls_as_the_gains_rise() {
    // Derivation (docs/closed-loop.md §4). The pulse pushes the elbow into flexion;
    // until the peak the angle and its velocity are ≥ their start values, so with
    // k_i = 0 the controller's demand u = −(k_p·Δθ_d + k_d·θ̇_d_filtered) is a
    // non-increasing function of k_p and of k_d at every instant before the peak
    // (the delayed, filtered signals are the same for all gains up to the first
    // instant at which the feedback acts, and the activations are monotonic in u).
    // A larger extending moment before the peak lowers the peak. So for two rows
    // whose gains are both not smaller (one larger), the peak excursion is smaller.
    // 30 vs 31 (k_p falls, k_d rises) is not ordered by this argument.
    let opts = ClosedLoopOptions {
        stop: Some(0.6),
        ..ClosedLoopOptions::default()
    };
    let ex: Vec<(u32, Gains, f64)> = [29, 30, 31, 32]
        .into_iter()
        .map(|id| {
            let r = run(id, &opts);
            let s = ClosedLoopScenario::table3(id).unwrap();
            (id, s.gains, num(&r, "peak_excursion_deg"))
        })
        .collect();
    let mut compared = 0;
    for a in &ex {
        for b in &ex {
            let (ga, gb) = (a.1, b.1);
            let dominates = gb.kp >= ga.kp && gb.kd >= ga.kd && (gb.kp > ga.kp || gb.kd > ga.kd);
            if dominates {
                compared += 1;
                assert!(
                    b.2 < a.2,
                    "sim {} ({gb:?}) excursion {}° should be below sim {} ({ga:?}) {}°",
                    b.0,
                    b.2,
                    a.0,
                    a.2
                );
            }
        }
    }
    assert_eq!(compared, 5, "29<30, 29<31, 29<32, 30<32, 31<32");
    // And every excursion is a flexion of a few degrees.
    for (id, _, e) in &ex {
        assert!(*e > 0.5 && *e < 20.0, "sim {id}: {e}°");
    }
}

#[test]
fn scenario_files_are_read_and_checked() {
    let dir = std::env::temp_dir().join(format!("armsim-cl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("pulse.json");
    std::fs::write(
        &good,
        r#"{"load_case": "pulse, my gains", "duration_s": 0.3, "load": "pulse",
            "gains": {"kp": 10, "ki": 0, "kd": 1}, "hand_mass": true}"#,
    )
    .unwrap();
    let s = ClosedLoopScenario::from_json_file(&good).unwrap();
    assert_eq!(s.elbow_damping_nms_per_rad, ELBOW_DAMPER_NMS_PER_RAD);
    let r = closed_loop::run(&arm(), &s, &ClosedLoopOptions::default()).unwrap();
    assert_eq!(r.summary["macro_steps"], 300);
    assert!(num(&r, "peak_excursion_deg") > 0.5);
    for (text, needle) in [
        (
            r#"{"load_case": "x", "duration_s": 1, "load": "pulse", "gains": {"kp": 1, "ki": 0, "kd": 0}, "colour": 1}"#,
            "colour",
        ),
        (
            r#"{"load_case": "x", "duration_s": -1, "load": "gravity", "gains": {"kp": 1, "ki": 0, "kd": 0}}"#,
            "duration_s",
        ),
        (
            r#"{"load_case": "x", "duration_s": 1, "load": "gravity", "gains": {"kp": 1, "ki": 0, "kd": 0}, "lower_arm": "soft"}"#,
            "soft",
        ),
        (
            r#"{"load_case": "x", "duration_s": 1, "load": "wind", "gains": {"kp": 1, "ki": 0, "kd": 0}}"#,
            "wind",
        ),
    ] {
        let p = dir.join("bad.json");
        std::fs::write(&p, text).unwrap();
        let e = ClosedLoopScenario::from_json_file(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains(needle), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn table3_rows_keep_the_paper_s_lower_arm_and_elbow() {
    // 28 and 34 are the contact elbow on the deformable lower arm; contact
    // parameters with the hinge are refused, naming the field.
    for id in [28, 34] {
        let s = ClosedLoopScenario::table3(id).unwrap();
        assert_eq!(
            (s.lower_arm, s.elbow_joint),
            (LowerArm::Deformable, ElbowJoint::Contact)
        );
        let hinge = ClosedLoopScenario {
            elbow_joint: ElbowJoint::Revolute,
            contact_elbow: Some(Default::default()),
            ..s
        };
        let e = hinge.validate().unwrap_err();
        assert!(
            e.starts_with("contact_elbow:") && e.contains("revolute"),
            "{e}"
        );
    }
    assert!(ClosedLoopScenario::table3(5).is_err());
    // Table 3's lower arm: 33 is 32 on the deformable lower arm; 26 and 27 are
    // deformable too, every other closed-loop row rigid.
    let s33 = ClosedLoopScenario::table3(33).unwrap();
    assert_eq!(s33.lower_arm, LowerArm::Deformable);
    let s32 = ClosedLoopScenario::table3(32).unwrap();
    assert_eq!(
        ClosedLoopScenario {
            id: s32.id,
            load_case: s32.load_case.clone(),
            lower_arm: LowerArm::Rigid,
            ..s33
        },
        s32,
        "33 differs from 32 only by its lower arm"
    );
    for (id, lower_arm) in [
        (26, LowerArm::Deformable),
        (27, LowerArm::Deformable),
        (29, LowerArm::Rigid),
        (30, LowerArm::Rigid),
        (31, LowerArm::Rigid),
    ] {
        assert_eq!(ClosedLoopScenario::table3(id).unwrap().lower_arm, lower_arm);
    }
}

#[test]
fn a_stop_time_between_macro_steps_ends_with_a_shorter_step() {
    let r = run(
        32,
        &ClosedLoopOptions {
            stop: Some(0.0105),
            ..ClosedLoopOptions::default()
        },
    );
    assert_eq!(r.summary["macro_steps"], 11);
    let t = &r.trace.time;
    assert_eq!(t.len(), 12);
    assert_eq!(t[10], 0.01);
    assert_eq!(*t.last().unwrap(), 0.0105, "lands on the stop time exactly");
    // Too short or not positive: a clear error.
    let s = ClosedLoopScenario::table3(32).unwrap();
    let e = closed_loop::run(
        &arm(),
        &s,
        &ClosedLoopOptions {
            stop: Some(1e-4),
            ..ClosedLoopOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("at least one macro step"), "{e}");
}

#[test]
fn the_damper_switches_off_when_told_and_the_moment_columns_add_up() {
    // Sim 27 on the rigid arm, the 2.6 N m s/rad damper switched off at 0.3 s, against
    // the same run with the damper throughout: identical samples up to the switch
    // (the sample at 0.3 s was taken before it), different after. The moment's
    // parts, against what each must be: the joint column is the spring alone,
    // −0.6 (θ − 88°) inside 25°–130° (docs/model.md §6); the damper column −c·θ̇ up to
    // the switch and 0 after; the elbow moment their sum with Σ F_i·r_i(θ).
    let arm = arm();
    let opts = ClosedLoopOptions {
        stop: Some(0.6),
        ..ClosedLoopOptions::default()
    };
    let on = run(27, &opts);
    let s = ClosedLoopScenario {
        elbow_damper_off_at_s: Some(0.3),
        ..rigid(27)
    };
    let off = closed_loop::run(&arm, &s, &opts).unwrap();
    assert_eq!(off.summary["elbow_damper_off_at_s"], 0.3);
    assert!(off.summary["elbow_damper"]
        .as_str()
        .unwrap()
        .contains("until 0.3 s"));
    let t = &off.trace.time;
    let k_switch = t.iter().position(|&x| (x - 0.3).abs() < 1e-9).unwrap();
    assert_eq!(off.trace.angle[..=k_switch], on.trace.angle[..=k_switch]);
    assert_ne!(
        off.trace.angle[k_switch + 1..],
        on.trace.angle[k_switch + 1..]
    );
    let damper = &off.trace.closed_loop.as_ref().unwrap().damper_moment;
    for k in 0..t.len() {
        let (th, w) = (off.trace.angle[k], off.trace.angular_velocity[k]);
        let spring = -0.6 * (th - 88f64.to_radians());
        assert!(
            (off.trace.joint_moment[k] - spring).abs() < 1e-12,
            "t {}",
            t[k]
        );
        let c = if k <= k_switch {
            ELBOW_DAMPER_NMS_PER_RAD
        } else {
            0.0
        };
        assert_eq!(damper[k], -c * w, "t {}", t[k]);
        let muscles: f64 = (0..arm.muscles().len())
            .map(|i| off.trace.muscle_force[i][k] * arm.moment_arm(i, th))
            .sum();
        let total = muscles + spring + damper[k];
        assert!((off.trace.moment[k] - total).abs() < 1e-9, "t {}", t[k]);
    }
    // A switch time without a damper is an error naming the field.
    let bad = ClosedLoopScenario {
        elbow_damping_nms_per_rad: 0.0,
        ..s
    };
    let e = closed_loop::run(&arm, &bad, &opts).unwrap_err().to_string();
    assert!(e.contains("elbow_damper_off_at_s"), "{e}");
}
