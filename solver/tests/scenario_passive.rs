//! Passive simulations 1–4 on the FE arm, at no muscle activation (docs/model.md §7).
//!
//! References, each computed here without the FE engine: the muscle law of
//! docs/model.md §3 written out below (`law_force`) with the arm's lengths and moment
//! arms (`ArmModel`), the revolute joint's spring of docs/model.md §6, and the
//! prescribed motion's own closed form (`Profile`).

mod muscle_law;

use muscle_law::law_force;
use solver::arm::ArmModel;
use solver::scenario::{
    self, hysteresis_loop_area, quasi_static_curve, Profile, RunOptions, NO_ACTIVATION,
};

fn run(id: u32) -> scenario::RunResult {
    let arm = ArmModel::bundled().unwrap();
    scenario::run(&arm, id, &RunOptions::default()).unwrap()
}

fn num(r: &scenario::RunResult, key: &str) -> f64 {
    r.summary[key]
        .as_f64()
        .unwrap_or_else(|| panic!("sim {}: {key} missing", r.id))
}

/// The joint spring's moment on the lower arm (docs/model.md §6): −0.6 (θ − 88°)
/// inside 25°…130°, continued with 60 N m/rad beyond (continuous at the limits).
fn spring_moment(theta: f64) -> f64 {
    let (lo, hi, t0) = (25f64.to_radians(), 130f64.to_radians(), 88f64.to_radians());
    let inside = theta.clamp(lo, hi);
    -0.6 * (inside - t0) - 60.0 * (theta - inside)
}

/// Static elbow moment with no activation and no motion: the parallel-elastic
/// moments Σ F_pe·r plus the joint spring.
fn static_passive_moment(arm: &ArmModel, theta: f64) -> f64 {
    let muscles: f64 = (0..arm.muscles().len())
        .map(|i| {
            law_force(arm, i, 0.0, arm.muscle_length(i, theta), 0.0, false)
                * arm.moment_arm(i, theta)
        })
        .sum();
    muscles + spring_moment(theta)
}

/// Root of `f` in [a, b] by bisection (f(a), f(b) of opposite signs).
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    assert!(fa * f(b) < 0.0, "no sign change in [{a}, {b}]");
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// The profiles of simulations 1 (flexion) and 2 (extension), as Table 3 times them.
fn profile(turn_deg: f64, duration: f64) -> Profile {
    Profile::ThereAndBack {
        start: 88f64.to_radians(),
        turn: turn_deg.to_radians(),
        duration,
    }
}

#[test]
fn passive_moment_changes_sign_at_the_neutral_angle_and_rises_toward_both_stops() {
    // Sim 1 (88° → 140° → 88°) crosses the zero-moment angle; sim 2 (→ 25°) stays
    // below it. On the quasi-static curve (mean of both directions, 1° grid): positive
    // (flexing) below the neutral angle, negative above, and growing in magnitude
    // monotonically towards each stop.
    let r1 = run(1);
    let neutral = num(&r1, "neutral_angle_deg");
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
fn neutral_angle_is_where_the_parallel_elastic_moments_balance_the_joint_spring() {
    let arm = ArmModel::bundled().unwrap();
    // Static law, no FE: Σ F_pe(L(θ))·r(θ) = 0.6 (θ − 88°). At 88° the flexors are
    // stretched past l_opt (Table 1) and the spring is at rest, so the root lies above.
    let expected = bisect(
        |t| static_passive_moment(&arm, t),
        88f64.to_radians(),
        100f64.to_radians(),
    )
    .to_degrees();
    // D = 0 (sim 3): every force is elastic, so outbound and return coincide and the
    // FE curve's zero is the static root, up to the linear interpolation between the
    // 1° grid points (M'' Δ²/8 / K: below 1e-3° here) and the summary's rounding.
    let r3 = run(3);
    let n3 = num(&r3, "neutral_angle_deg");
    assert!((n3 - expected).abs() < 0.005, "sim 3 {n3}° vs {expected}°");
    // With D (sim 1) the mean of the two directions cancels D's moment only where a
    // muscle stays in tension both ways; a slack muscle's damped force is clamped at
    // 0 when it shortens, which leaves at most half its D moment,
    // ½·Σ (D/l_opt)·PCSA·r²·|θ̇|, as a bias. Divided by the stiffness it bounds the
    // shift of the zero.
    let r1 = run(1);
    let n1 = num(&r1, "neutral_angle_deg");
    let th = expected.to_radians();
    let p = profile(140.0, 5.76);
    // The outbound pass crosses the neutral angle where the smoothstep gives it.
    let t_cross = bisect(|t| p.angle(t) - th, 0.0, 2.88);
    let theta_dot = p.velocity(t_cross).abs();
    let c_parallel: f64 = (0..arm.muscles().len())
        .map(|i| {
            let mu = &arm.muscles()[i];
            let m = arm.material(mu.group);
            m.damping / mu.l_opt_m * mu.pcsa_m2 * arm.moment_arm(i, th).powi(2)
        })
        .sum();
    let k = num(&r3, "passive_stiffness_nm_per_rad");
    let bound = (0.5 * c_parallel * theta_dot / k).to_degrees();
    assert!(
        (n1 - n3).abs() <= bound && n1 != n3,
        "sim 1 {n1}° vs sim 3 {n3}°: the clamp bias allows {bound}°"
    );
}

#[test]
fn passive_stiffness_matches_the_static_law_and_the_stop_stiffness() {
    let arm = ArmModel::bundled().unwrap();
    let r3 = run(3);
    let k = num(&r3, "passive_stiffness_nm_per_rad");
    let k_muscles = num(&r3, "passive_stiffness_muscles_nm_per_rad");
    // The static law's slope over the same ±3° window (least squares on the 1° grid,
    // like the summary): the elastic moment is the only moment of a D = 0 run.
    let window: Vec<f64> = r3.summary["quasi_static_curve"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["angle_deg"].as_f64().unwrap())
        .filter(|d| (d - num(&r3, "stiffness_angle_deg")).abs() <= 3.0)
        .collect();
    let pts: Vec<(f64, f64)> = window
        .iter()
        .map(|&d| (d.to_radians(), static_passive_moment(&arm, d.to_radians())))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let expected = -slope;
    // The FE curve is sampled every 1 ms and interpolated onto the grid, and the
    // summary rounds to 1e-4 N m/rad (1.2e-4 relative).
    assert!(
        (k - expected).abs() < 5e-4 * expected,
        "FE {k} vs static law {expected} N m/rad"
    );
    // The muscles' part is the total minus the joint spring's 0.6 N m/rad (inside
    // 25°–130°): what the parallel elastic elements add.
    assert!(
        (k_muscles - (expected - 0.6)).abs() < 2e-3,
        "muscles {k_muscles} vs {}",
        expected - 0.6
    );
    // Beyond the 130° stop the joint adds 60 N m/rad (docs/model.md §6): the slope
    // of the curve between 132° and 139° is that plus the muscles' static stiffness.
    let c = quasi_static_curve(&r3.trace);
    let at = |d: f64| c.iter().find(|c| c.0 == d).unwrap().1;
    let slope = -(at(139.0) - at(132.0)) / 7f64.to_radians();
    let expected = -(static_passive_moment(&arm, 139f64.to_radians())
        - static_passive_moment(&arm, 132f64.to_radians()))
        / 7f64.to_radians();
    assert!(expected > 60.0);
    assert!(
        (slope - expected).abs() < 1e-3 * expected,
        "beyond the stop: {slope} vs {expected}"
    );
}

#[test]
fn loop_area_is_the_parallel_damping_work_and_vanishes_without_it() {
    let arm = ArmModel::bundled().unwrap();
    for (with_d, without_d, turn, duration) in [(1, 3, 140.0, 5.76), (2, 4, 25.0, 6.24)] {
        let (rd, r0) = (run(with_d), run(without_d));
        let (a_d, a_0) = (
            hysteresis_loop_area(&rd.trace),
            hysteresis_loop_area(&r0.trace),
        );
        assert!(
            (num(&rd, "hysteresis_loop_area_j") - a_d).abs() < 1e-6,
            "summary"
        );
        let p = profile(turn, duration);
        // D = 0: every force is elastic, so the exact loop has no area. What a
        // sampled loop can still show: (a) the trapezoid rule across the joint stop's
        // kink, ΔK·Δθ²/8 per crossing, with Δθ = |θ̇|·1 ms the sample spacing there;
        // (b) the inertia the moment corrects for, I·θ̈ from the closed form, against
        // the engine's body, which follows secants of the drive's table: their
        // difference is ≤ I·max|θ''''|·dt²/12 over the path 2·|turn − 88°|.
        let mut kink = 0.0;
        let stop = 130f64.to_radians();
        let n = 100_000;
        let mut max_d4: f64 = 0.0;
        for k in 0..n {
            let (t0, t1) = (
                duration * k as f64 / n as f64,
                duration * (k + 1) as f64 / n as f64,
            );
            if (p.angle(t0) - stop) * (p.angle(t1) - stop) < 0.0 {
                let dtheta = p.velocity(t0).abs() * 1e-3;
                kink += (60.0 - 0.6) * dtheta * dtheta / 8.0;
            }
            // θ'''' by differences of the closed-form θ̈ (h = 1e-3 s).
            let h = 1e-3;
            let d4 = (p.acceleration(t0 + h) - 2.0 * p.acceleration(t0) + p.acceleration(t0 - h))
                / (h * h);
            max_d4 = max_d4.max(d4.abs());
        }
        let inertia = arm.lower_arm_inertia(false) * max_d4 * 1e-8 / 12.0
            * 2.0
            * (turn - 88f64).abs().to_radians();
        let bound = kink + inertia;
        assert!(
            a_0.abs() <= bound.max(1e-9),
            "sim {without_d}: loop area {a_0} J, bound {bound} J (kink {kink}, inertia {inertia})"
        );
        // With D: the work of the parallel damping along the prescribed motion, from
        // the law written out (clamp included) and the arm's lengths and moment arms:
        // −∮ ΔM dθ = −∫ Σ r·(F_with D − F_without D)·θ̇ dt, by the midpoint rule.
        let m = 20_000;
        let dt = duration / m as f64;
        let expected: f64 = (0..m)
            .map(|k| {
                let t = (k as f64 + 0.5) * dt;
                let (th, w) = (p.angle(t), p.velocity(t));
                let dm: f64 = (0..arm.muscles().len())
                    .map(|i| {
                        let (l, r) = (arm.muscle_length(i, th), arm.moment_arm(i, th));
                        let vel = -r * w;
                        r * (law_force(&arm, i, NO_ACTIVATION, l, vel, true)
                            - law_force(&arm, i, NO_ACTIVATION, l, vel, false))
                    })
                    .sum();
                -dm * w * dt
            })
            .sum();
        assert!(expected > 0.0, "damping dissipates");
        // The FE loop (trapezoids on 1 ms samples) against the midpoint quadrature
        // (0.29 ms): both O(Δt²) ≈ 1e-6 relative on this smooth motion; the D = 0
        // loop's residue (above) is taken out. 1e-4 leaves room for the clamp's kinks.
        assert!(
            (a_d - a_0 - expected).abs() < 1e-4 * expected,
            "sim {with_d}: loop area {a_d} J (D = 0: {a_0}) vs D's work {expected} J"
        );
    }
}

#[test]
fn muscle_damping_d_adds_its_parallel_damping_moment_where_the_muscle_stays_in_tension() {
    // Sims 1 and 3 differ only in D. With the same kinematics, the difference of
    // their half-hystereses at one angle is the parallel damping moment — except that
    // a muscle only pulls (docs/model.md §3): a slack or fast-shortening muscle has its
    // damped force clamped at 0. The expected value applies the law written out above,
    // with ArmModel's lengths and moment arms, at 114° where the outbound speed is
    // highest.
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
    let p = profile(140.0, 5.76);
    let omega = p.velocity(0.25 * 5.76);
    assert!((p.angle(0.25 * 5.76).to_degrees() - 114.0).abs() < 1e-9);
    let th = 114f64.to_radians();
    // ΔM(θ̇) = Σ r·(F with D − F without D), outbound θ̇ = +ω, return −ω.
    let delta = |theta_dot: f64| -> f64 {
        (0..arm.muscles().len())
            .map(|i| {
                let (l, r) = (arm.muscle_length(i, th), arm.moment_arm(i, th));
                let vel = -r * theta_dot;
                r * (law_force(&arm, i, NO_ACTIVATION, l, vel, true)
                    - law_force(&arm, i, NO_ACTIVATION, l, vel, false))
            })
            .sum()
    };
    let expected = 0.5 * (delta(-omega) - delta(omega));
    let got = half(&r1) - half(&r3);
    // Without the clamp it would be Σ (D/l_opt)·PCSA·r²·ω (ArmModel::small_signal):
    // the clamp must matter here, or this test would not test it.
    let s = arm.small_signal(th, NO_ACTIVATION, NO_ACTIVATION);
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

#[test]
fn the_drive_reaction_and_the_sum_of_the_elements_give_the_same_stiffness_on_the_rigid_arm() {
    // Two independent measures of the elbow moment: the drive's constraint reaction
    // (I·θ̈ − n·R_p, from the engine's rigid-body solve) and Σ F_i·r_i(θ) + the joint
    // spring (the FE muscle forces times the arm model's moment arms, no reaction).
    // On the rigid lower arm nothing else acts, so the two fitted stiffnesses must
    // agree; the reaction is one 0.1 ms step older than the forces, which at these
    // speeds (≤ 36°/s) shifts the moment by k·Δθ ≲ 3e-5 N m, far below the 1e-3
    // N m/rad allowed (0.1 % of k), which the summary's 4-decimal rounding fits in.
    for id in [1, 3] {
        let r = run(id);
        let drive = num(&r, "passive_stiffness_nm_per_rad");
        let elements = num(&r, "passive_stiffness_elements_nm_per_rad");
        assert!(
            (drive - elements).abs() < 1e-3,
            "sim {id}: {drive} vs {elements}"
        );
        assert!(num(&r, "passive_stiffness_drive_minus_elements_nm_per_rad").abs() < 1e-3);
        assert_eq!(r.summary["lower_arm"], "rigid");
        // The moment columns themselves, sample by sample (away from the start, where
        // the drive's acceleration and the one-step lag meet the rest state): the lag
        // is worth k·θ̇·Δt, largest near the turn, where k reaches ~50 N m/rad at θ̇ ≈
        // 0.5 rad/s: ~3e-3 N m (measured 2.7e-3).
        let tr = &r.trace;
        let worst = tr
            .moment
            .iter()
            .zip(&tr.element_moment)
            .skip(10)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-2,
            "sim {id}: largest sample difference {worst} N m"
        );
    }
}
