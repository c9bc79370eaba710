//! The contact elbow (docs/contact-elbow.md) against what its structure implies:
//! driven through a flexion sweep it turns about the hinge's axis, within what the
//! cartilage's compression allows; its ligaments stay below failure; it holds a
//! posture under co-contraction and gravity with the forces balanced.

use nalgebra::{UnitQuaternion, Vector3};
use solver::arm::contact_elbow::LIGAMENT_PART;
use solver::arm::fe_model::{
    build, ElbowDrive, ElbowModel, FeArm, FeArmOptions, LowerArmModel, LOWER_ARM_BODY,
};
use solver::arm::ArmModel;
use solver::fe::curve::Curve;
use solver::fe::model::{Joint, JointSpring, Motion, RigidBody};
use solver::fe::Simulation;

type V3 = Vector3<f64>;

/// The rigid lower arm on the contact elbow, starting at `theta_deg`, with the
/// muscles at the activation `a` and gravity `gravity`.
fn arm_on_contact_elbow(theta_deg: f64, a: f64, gravity: bool) -> FeArm {
    let arm = ArmModel::bundled().unwrap();
    build(
        &arm,
        &FeArmOptions {
            drive: ElbowDrive::Free {
                initial_angle: theta_deg.to_radians(),
            },
            gravity,
            flexor_activation: a,
            extensor_activation: a,
            lower_arm: LowerArmModel::Rigid,
            elbow: ElbowModel::Contact(Box::default()),
            ..FeArmOptions::default()
        },
    )
    .unwrap()
}

/// The finite helical axis of the motion from pose 1 to pose 2 of a body (centre
/// and orientation): unit direction u, rotation φ about it, and its point nearest
/// the origin s, from x ↦ R x + t with R = R₂R₁ᵀ, t = c₂ − R c₁:
/// s = ½ (t⊥ + cot(φ/2) u × t) (Rodrigues; checked below against (I − R)s + (u·t)u = t).
fn helical_axis(c1: V3, q1: UnitQuaternion<f64>, c2: V3, q2: UnitQuaternion<f64>) -> (V3, f64, V3) {
    let r = q2 * q1.inverse();
    let (axis, phi) = r.axis_angle().expect("a rotation");
    let u = axis.into_inner();
    let t = c2 - r * c1;
    let t_perp = t - u * u.dot(&t);
    let s = (t_perp + u.cross(&t) / (0.5 * phi).tan()) * 0.5;
    let check = (s - r * s) + u * u.dot(&t) - t;
    assert!(
        check.norm() < 1e-9 * (1.0 + t.norm()),
        "helical axis point: {check:?}"
    );
    (u, phi, s)
}

#[test]
fn a_flexion_sweep_turns_about_the_hinge_axis_within_what_the_cartilage_allows() {
    // The lower arm is turned from 25° to 130° in 1 s by a driver body turning
    // about the elbow axis and a torsional spring of 20 N m/rad to the ulna (a
    // revolute joint without constraint: a pure moment about the axis, no force),
    // with the muscles at 1 % and no gravity. Nothing prescribes where the ulna
    // goes: the notch rides on the trochlea, the ligaments hold it.
    //
    // What the structure allows: the notch can only tilt against the trochlea by
    // compressing the cartilage unevenly across its width w = 20 mm, so by at most
    // 2 p_max/w (p_max the deepest penetration of the run), and its axis can only
    // leave the trochlea's by p_max (plus the facets' chord sag, r(1 − cos(π/48)) =
    // 0.02 mm, and the capitulum's, 0.01 mm). The finite helical axis of the whole
    // sweep must be within those of the elbow axis: its direction within
    // atan(2 p_max/w) of n (a tilt that changes over the sweep turns the axis by
    // less than the tilt itself), and it must pass within p_max + 0.03 mm of the
    // elbow axis point.
    let theta_start = 25.0;
    let mut fe = arm_on_contact_elbow(theta_start, 0.01, false);
    let (c, n) = (fe.axis_point, fe.axis);
    let sweep = 105f64.to_radians();
    let duration = 1.0;
    let points: Vec<[f64; 2]> = (0..=200)
        .map(|k| {
            let t = duration * k as f64 / 200.0;
            [
                t,
                0.5 * sweep * (1.0 - (std::f64::consts::PI * t / duration).cos()),
            ]
        })
        .collect();
    fe.model.rigid_bodies.push(RigidBody {
        name: "driver".into(),
        motion: Motion::PrescribedRotation {
            point: c,
            axis: n,
            angle: Curve::table(points),
        },
        ..RigidBody::default()
    });
    let driver = fe.model.rigid_bodies.len() - 1;
    fe.model.joints.push(Joint::Revolute {
        name: "drive".into(),
        body_a: Some(driver),
        body_b: LOWER_ARM_BODY,
        point: c,
        axis: n,
        initial_angle: 0.0,
        spring: Some(JointSpring::Stops {
            neutral: 0.0,
            range: [-10.0, 10.0],
            stiffness: 20.0,
            stiffness_outside: 20.0,
        }),
        damping: 0.5,
        penalty_stiffness: Some(0.0),
        reference: None,
    });
    let mut sim = Simulation::new(&fe.model).unwrap();
    let ce = fe.contact_elbow.clone().unwrap();
    let pose = |sim: &Simulation| {
        let b = sim.body(LOWER_ARM_BODY).unwrap();
        (b.center, b.orientation)
    };
    let (c1, q1) = pose(&sim);
    let mut p_max: f64 = 0.0;
    let mut ligament_peak = vec![0.0f64; ce.bundles.len()];
    for k in 1..=100 {
        sim.advance(duration * k as f64 / 100.0).unwrap();
        for contact in ce.contacts {
            p_max = p_max.max(sim.contact_report(contact).unwrap().max_penetration);
        }
        for (b, (_, fibres, _)) in ce.bundles.iter().enumerate() {
            let f: f64 = fibres.iter().map(|&e| sim.element_force(e).unwrap()).sum();
            ligament_peak[b] = ligament_peak[b].max(f);
        }
    }
    let (c2, q2) = pose(&sim);
    let angle = sim.joint_angle(0).unwrap().to_degrees();
    // The torsional spring lags the driver by the moment it has to apply (the
    // passive muscles' and ligaments' resistance): a few degrees short of 130°.
    assert!(angle > 120.0 && angle < 131.0, "reached {angle}°");
    let (u, phi, s) = helical_axis(c1, q1, c2, q2);
    let tilt = u.dot(&n).abs().min(1.0).acos();
    let tilt_bound = (2.0 * p_max / 0.020).atan();
    let d = (c - s) - u * u.dot(&(c - s));
    eprintln!(
        "turned {:.2}°, p_max {:.4} mm, axis {:.4}° off n (bound {:.4}°), passes {:.4} mm from c (bound {:.4} mm), ligaments {:?} N",
        phi.to_degrees(),
        p_max * 1e3,
        tilt.to_degrees(),
        tilt_bound.to_degrees(),
        d.norm() * 1e3,
        (p_max + 3e-5) * 1e3,
        ligament_peak
    );
    assert!(
        tilt <= tilt_bound,
        "axis {tilt} rad off n, bound {tilt_bound}"
    );
    assert!(d.norm() <= p_max + 3e-5, "axis {} m from c", d.norm());
    // Penetration within the contacts' bound (the cartilage's 2 mm), ligaments
    // below failure: the anterior medial collateral's 260 N (Regan et al. 1991),
    // the strongest bundle, bounds the others too.
    assert!(p_max < 2e-3);
    for ((name, _, failure), peak) in ce.bundles.iter().zip(&ligament_peak) {
        assert!(*peak < failure.unwrap_or(260.0), "{name}: {peak} N");
    }
    assert!(fe.model.parts.iter().any(|p| p == LIGAMENT_PART));
}

#[test]
fn simulation_28_holds_the_posture_with_its_energy_balanced_and_reports_the_elbow() {
    // Simulation 28 (gravity on the deformable lower arm on the contact elbow,
    // gains 20/10/1) over its first 0.12 s, the controller in process. The
    // engine's energy balance error stays within 1 % (the bound asked of 28);
    // the run completes; the summary and the time history carry the elbow's
    // out-of-plane motion, contacts and ligaments; the penetration stays within
    // the cartilage (2 mm).
    use solver::report::timeseries_table;
    use solver::scenario::{closed_loop, ClosedLoopOptions, ClosedLoopScenario, ElbowJoint};
    let arm = ArmModel::bundled().unwrap();
    let s = ClosedLoopScenario::table3(28).unwrap();
    assert_eq!(s.elbow_joint, ElbowJoint::Contact);
    let r = closed_loop::run(
        &arm,
        &s,
        &ClosedLoopOptions {
            stop: Some(0.12),
            ..ClosedLoopOptions::default()
        },
    )
    .unwrap();
    let m = &r.summary;
    let num = |k: &str| {
        m.get(k)
            .and_then(|v| v.as_f64())
            .unwrap_or_else(|| panic!("{k}: {m:?}"))
    };
    assert_eq!(m["complete"], true);
    assert!(num("energy_balance_error_max") < 0.01, "{m:?}");
    for k in [
        "out_of_plane_max_deg",
        "varus_valgus_deg",
        "axial_rotation_deg",
        "elbow_centre_translation_max_mm",
        "ulnohumeral_force_max_n",
    ] {
        assert!(num(k).is_finite(), "{k}");
    }
    assert!(num("ulnohumeral_penetration_max_mm") < 2.0);
    assert!(num("ulnohumeral_force_max_n") > 0.0);
    assert!(m["ligaments"]["ucl_anterior"]["failure_load_n"] == 260.0);
    let table = timeseries_table(&r);
    let header = table.columns.join(",");
    for c in [
        "out_of_plane_deg",
        "varus_valgus_deg",
        "elbow_centre_translation_mm",
        "ulnohumeral_force_n",
        "ligament_ucl_anterior_n",
    ] {
        assert!(header.split(',').any(|h| h == c), "{c} not in {header}");
    }
    // The posture holds over the first 0.12 s: gravity starts at t = 0, the loop
    // answers 34 ms later; the sag so far is a fraction of a degree to a few.
    let last = r.trace.angle.last().unwrap().to_degrees();
    assert!((last - 88.0).abs() < 5.0, "{last}");
}

#[test]
fn a_contact_that_gives_way_stops_the_run_naming_the_pair_and_keeps_the_history() {
    // Cartilage a five-hundredth as stiff as the default (2e4 Pa: 0.04 N/m per
    // notch node) cannot hold the joint's compression: the notch goes through the
    // 2 mm layer within milliseconds. The run stops with one line naming the
    // contact, the node and the time, exit code 1, and the history up to there
    // with "complete": false.
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("soft.json");
    std::fs::write(
        &scenario,
        r#"{"load_case": "soft cartilage", "duration_s": 0.3, "load": "gravity",
            "gains": {"kp": 20, "ki": 10, "kd": 1}, "lower_arm": "rigid",
            "elbow_joint": "contact", "contact_elbow": {"cartilage_young": 2e4}}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_armsim"))
        .args(["run", scenario.to_str().unwrap(), "--in-process", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("contact ulnohumeral") && err.contains("past the contact's bound"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soft/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["complete"], false);
    let t = summary["stopped_at_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 0.1, "{t}");
    let csv = std::fs::read_to_string(out.join("soft/timeseries.csv")).unwrap();
    assert!(csv.lines().count() > 2);
}

#[test]
fn the_flexion_limit_s_fleshes_are_clear_at_88_degrees_and_meet_by_128_on_either_lower_arm() {
    // The flexion limit (docs/contact-elbow.md §2.1): the upper arm's anterior
    // flesh, a band of the cylinder of radius R = 40 mm about the humerus from
    // 60 mm up it, against the forearm's anterior skin (its anterior semi-axis
    // d ≈ 37 mm near the elbow). With β = 180° − θ between forearm and humerus, a
    // skin point x along the forearm lies s = x cos β + d sin β up the humerus and
    // r = x sin β − d cos β from its axis.
    // * At 88° (β = 92°, cos β < 0) s ≤ d < 60 mm: no skin point reaches the
    //   band, so no node is active.
    // * At 128° (β = 52°) the skin from x = 50 mm (s = 60) to x = 80 mm (r = 40) is
    //   inside the cylinder, by up to 23 mm: far more than the facets' chord error
    //   (R (1 − cos 10°) = 0.6 mm) or the nodes' 14 mm spacing can hide.
    // The same on both lower arms: the bands ride with the bones.
    let arm = ArmModel::bundled().unwrap();
    for lower_arm in [
        LowerArmModel::Rigid,
        LowerArmModel::Deformable(Box::default()),
    ] {
        let at = |deg: f64| {
            let fe = build(
                &arm,
                &FeArmOptions {
                    drive: ElbowDrive::Free {
                        initial_angle: deg.to_radians(),
                    },
                    lower_arm: lower_arm.clone(),
                    elbow: ElbowModel::Contact(Box::default()),
                    ..FeArmOptions::default()
                },
            )
            .unwrap();
            let flesh = fe.contact_elbow.as_ref().unwrap().flesh.unwrap();
            let mut sim = Simulation::new(&fe.model).unwrap();
            sim.contact_report(flesh).unwrap()
        };
        assert_eq!(at(88.0).active, 0, "{lower_arm:?}");
        let r = at(128.0);
        assert!(r.active > 0 && r.normal_force > 0.0, "{lower_arm:?}: {r:?}");
        // The deepest overlap is the 23 mm of the estimate above within the
        // envelope's taper (d shrinks along the forearm) and the band's ±60°.
        assert!(
            r.max_penetration > 0.010 && r.max_penetration < 0.030,
            "{r:?}"
        );
    }
}
