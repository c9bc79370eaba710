//! Passive simulations 1–4 on the FE arm.
//!
//! References: the SPEC §6 joint spring, and the arm's static law and parallel
//! damping computed without the FE engine (`ArmModel::small_signal`).

use solver::arm::ArmModel;
use solver::scenario::{self, quasi_static_curve, Profile, RunOptions, MIN_ACTIVATION};

fn run(id: u32) -> scenario::RunResult {
    let arm = ArmModel::bundled().unwrap();
    scenario::run(&arm, id, &RunOptions::default()).unwrap()
}

#[test]
fn passive_moment_changes_sign_at_the_neutral_angle_and_rises_toward_both_stops() {
    // Sim 1 (88° → 140° → 88°) crosses the zero-moment angle; sim 2 (→ 25°) stays
    // below it. On the quasi-static curve (mean of both directions, 1° grid): positive
    // (flexing) below the neutral angle, negative above, and growing in magnitude
    // monotonically towards each stop.
    let r1 = run(1);
    let neutral = r1.summary["neutral_angle_deg"]
        .as_f64()
        .expect("sim 1 crosses zero");
    let c1 = quasi_static_curve(&r1.trace);
    assert!(c1.first().unwrap().0 <= 89.0 && c1.last().unwrap().0 >= 139.0);
    for c in &c1 {
        if c.0 < neutral - 0.5 {
            assert!(c.1 > 0.0, "sim 1 at {}°: {}", c.0, c.1);
        } else if c.0 > neutral + 0.5 {
            assert!(c.1 < 0.0, "sim 1 at {}°: {}", c.0, c.1);
        }
    }
    for w in c1.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "sim 1: not falling from {}° to {}°",
            w[0].0,
            w[1].0
        );
    }
    let r2 = run(2);
    assert_eq!(r2.summary["neutral_angle_in_range"].as_bool(), Some(false));
    let c2 = quasi_static_curve(&r2.trace);
    assert!(c2.first().unwrap().0 <= 26.0 && c2.last().unwrap().0 >= 87.0);
    assert!(
        c2.iter().all(|c| c.1 > 0.0),
        "sim 2 stays below the neutral angle"
    );
    for w in c2.windows(2) {
        assert!(
            w[0].1 > w[1].1,
            "sim 2: not rising from {}° down to {}°",
            w[1].0,
            w[0].0
        );
    }
}

#[test]
fn passive_stiffness_matches_the_static_law_and_the_stop_stiffness() {
    let arm = ArmModel::bundled().unwrap();
    let r1 = run(1);
    let k = r1.summary["passive_stiffness_nm_per_rad"].as_f64().unwrap();
    let k_static = r1.summary["passive_stiffness_arm_model_nm_per_rad"]
        .as_f64()
        .unwrap();
    // The quasi-static curve cancels only the odd (direction-reversing) part of
    // the rate response; the even part of f_V at a_min (eccentric boost up to
    // C_mvl − 1 = 0.35 against a small concentric drop) and its change with speed
    // along the profile remain, so agreement within 5 % (not round-off) is expected.
    assert!(
        (k - k_static).abs() < 0.05 * k_static,
        "FE {k} vs static law {k_static}"
    );
    // Beyond the 130° stop the joint adds 60 N m/rad (SPEC §6): the slope of the
    // curve between 132° and 139° is that plus the muscles' static stiffness.
    let c1 = quasi_static_curve(&r1.trace);
    let at = |d: f64| c1.iter().find(|c| c.0 == d).unwrap().1;
    let slope = -(at(139.0) - at(132.0)) / 7f64.to_radians();
    let muscles = arm
        .small_signal(135.5f64.to_radians(), MIN_ACTIVATION, MIN_ACTIVATION)
        .stiffness;
    let expected = 60.0 + muscles;
    assert!(
        (slope - expected).abs() < 0.02 * expected,
        "beyond the stop: {slope} vs {expected}"
    );
}

/// SPEC §3 force of one muscle at activation a, length l, lengthening velocity V,
/// without (`damping` false) or with the parallel damping, clamped at ≥ 0.
fn spec_force(arm: &ArmModel, i: usize, a: f64, l: f64, vel: f64, damping: bool) -> f64 {
    let mu = &arm.muscles()[i];
    let m = arm.material(mu.group);
    let x = l / mu.l_opt_m;
    let fl = (-((x - 1.0) / mu.c_sh).powi(2)).exp();
    let v = vel / (m.v_max_lopt_per_s * mu.l_opt_m);
    let fv = if v <= -1.0 {
        0.0
    } else if v <= 0.0 {
        (1.0 + v) / (1.0 - v / m.c_short)
    } else {
        (1.0 + v * m.c_mvl / m.c_leng) / (1.0 + v / m.c_leng)
    };
    let pe = if x > 1.0 {
        m.sigma_max / (m.c_pe.exp() - 1.0) * ((m.c_pe / m.pe_max * (x - 1.0)).exp() - 1.0)
    } else {
        0.0
    };
    let d = if damping {
        m.damping / mu.l_opt_m * vel
    } else {
        0.0
    };
    ((a * fl * fv * m.sigma_max + pe + d) * mu.pcsa_m2).max(0.0)
}

#[test]
fn muscle_damping_d_adds_its_parallel_damping_moment_where_the_muscle_stays_in_tension() {
    // Sims 1 and 3 differ only in D. With the same kinematics the f_V parts are
    // identical, so the difference of their half-hystereses at one angle is the
    // parallel damping moment — except that a muscle only pulls (SPEC §3): at a_min a
    // short, fast-shortening muscle (brachioradialis at 114°, f_L ≈ 0.37 with its
    // C_sh of 0.14) has its damped force clamped at 0. The expected value applies the
    // SPEC §3 law written out above, with ArmModel's lengths and moment arms, at
    // 114° where the outbound speed is highest.
    let arm = ArmModel::bundled().unwrap();
    let (r1, r3) = (run(1), run(3));
    assert_eq!(r3.summary["muscle_damping"].as_bool(), Some(false));
    let half = |r: &scenario::RunResult| {
        quasi_static_curve(&r.trace)
            .into_iter()
            .find(|c| c.0 == 114.0)
            .map(|c| 0.5 * (c.3 - c.2))
            .unwrap()
    };
    let profile = Profile::ThereAndBack {
        start: 88f64.to_radians(),
        turn: 140f64.to_radians(),
        duration: 5.76,
    };
    let omega = profile.velocity(0.25 * 5.76);
    assert!((profile.angle(0.25 * 5.76).to_degrees() - 114.0).abs() < 1e-9);
    let th = 114f64.to_radians();
    // ΔM(θ̇) = Σ r·(F with D − F without D), outbound θ̇ = +ω, return −ω.
    let delta = |theta_dot: f64| -> f64 {
        (0..arm.muscles().len())
            .map(|i| {
                let (l, r) = (arm.muscle_length(i, th), arm.moment_arm(i, th));
                let vel = -r * theta_dot;
                r * (spec_force(&arm, i, MIN_ACTIVATION, l, vel, true)
                    - spec_force(&arm, i, MIN_ACTIVATION, l, vel, false))
            })
            .sum()
    };
    let expected = 0.5 * (delta(-omega) - delta(omega));
    let got = half(&r1) - half(&r3);
    // Without the clamp it would be Σ (D/l_opt)·PCSA·r²·ω (ArmModel::small_signal):
    // the clamp must matter here, or this test would not test it.
    let s = arm.small_signal(th, MIN_ACTIVATION, MIN_ACTIVATION);
    let unclamped = (s.flexor.damping_parallel + s.extensor.damping_parallel) * omega;
    assert!(
        (unclamped - expected).abs() > 1e-3,
        "{unclamped} vs {expected}"
    );
    // The FE samples are 1 ms apart and interpolated onto 114°: ~1e-4 relative.
    assert!(
        (got - expected).abs() < 1e-3 * expected,
        "D's moment {got} vs {expected}"
    );
}
