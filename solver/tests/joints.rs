//! Revolute joint with a stiffness curve with stops, driven by a prescribed rotation.

use nalgebra::Vector3;
use solver::fe::curve::Curve;
use solver::fe::elements::muscle::MuscleMaterial;
use solver::fe::model::{
    Control, Element, Joint, JointSpring, Load, MassLump, Material, Model, Motion, Node, Outputs,
    RigidBody,
};
use solver::fe::Simulation;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Integral of the stiffness (0.6 N m/rad inside 25°…130°, 60 N m/rad beyond,
/// zero moment at 88°), written out piece by piece (independent of the library's
/// clamp formulation).
fn elbow_moment(theta: f64) -> f64 {
    let (lo, hi, neutral) = (25.0 * DEG, 130.0 * DEG, 88.0 * DEG);
    if theta > hi {
        0.6 * (hi - neutral) + 60.0 * (theta - hi)
    } else if theta < lo {
        0.6 * (lo - neutral) + 60.0 * (theta - lo)
    } else {
        0.6 * (theta - neutral)
    }
}

fn model() -> Model {
    // Humerus fixed; forearm (1.35 kg, centre 0.14 m from the axis) driven about
    // the joint axis y through the origin: 88° → 140° in 1 s, then → 10° by t = 3 s.
    let angle = Curve::table(vec![
        [0.0, 88.0 * DEG],
        [1.0, 140.0 * DEG],
        [3.0, 10.0 * DEG],
    ]);
    let lump = MassLump {
        mass: 1.35,
        center: Vector3::new(0.14, 0.0, 0.0),
        inertia: [[1e-3, 0.0, 0.0], [0.0, 6e-3, 0.0], [0.0, 0.0, 6e-3]],
    };
    Model {
        rigid_bodies: vec![
            RigidBody {
                name: "humerus".into(),
                extra_mass: vec![MassLump {
                    mass: 2.0,
                    center: Vector3::new(0.0, 0.0, 0.15),
                    ..MassLump::default()
                }],
                motion: Motion::Fixed,
                ..RigidBody::default()
            },
            RigidBody {
                name: "forearm".into(),
                extra_mass: vec![lump],
                motion: Motion::PrescribedRotation {
                    point: Vector3::zeros(),
                    axis: Vector3::y(),
                    angle,
                },
                ..RigidBody::default()
            },
        ],
        joints: vec![Joint::Revolute {
            name: "elbow".into(),
            body_a: Some(0),
            body_b: 1,
            point: Vector3::zeros(),
            axis: Vector3::y(),
            initial_angle: 88.0 * DEG,
            spring: Some(JointSpring::Stops {
                neutral: 88.0 * DEG,
                range: [25.0 * DEG, 130.0 * DEG],
                stiffness: 0.6,
                stiffness_outside: 60.0,
            }),
            damping: 0.0,
            penalty_stiffness: None,
            reference: None,
        }],
        control: Control {
            dt_max: Some(1e-3),
            ..Control::default()
        },
        ..Model::default()
    }
}

#[test]
fn revolute_stiffness_inside_and_beyond_the_stops() {
    let mut sim = Simulation::new(&model()).unwrap();
    let elbow = sim.joint_by_name("elbow").unwrap();
    // Inside the range, past the upper stop, back inside, past the lower stop.
    for t in [0.5, 0.9, 1.0, 1.5, 2.5, 2.9] {
        sim.advance(t).unwrap();
        let expected_angle = if t <= 1.0 {
            88.0 + 52.0 * t
        } else {
            140.0 - 65.0 * (t - 1.0)
        } * DEG;
        let angle = sim.joint_angle(elbow).unwrap();
        assert!(
            (angle - expected_angle).abs() < 1e-9,
            "t = {t}: θ = {} °",
            angle / DEG
        );
        let report = sim.joint_report(elbow).unwrap();
        let expected = elbow_moment(expected_angle);
        assert!(
            (report.moment - expected).abs() < 1e-9 * expected.abs().max(1.0),
            "t = {t}: M = {} vs {expected}",
            report.moment
        );
        // The motion driver supplies that moment: the forearm's reaction about the
        // axis through the joint equals the spring moment (the angular velocity is
        // constant between the table's knots, so no inertia torque about the axis).
        let forearm = sim.body(1).unwrap();
        let driver = forearm
            .reaction_moment_about(&Vector3::zeros())
            .dot(&Vector3::y());
        let tr = forearm.reaction_time;
        let theta_r = if tr <= 1.0 {
            88.0 + 52.0 * tr
        } else {
            140.0 - 65.0 * (tr - 1.0)
        } * DEG;
        let expected_r = elbow_moment(theta_r);
        assert!(t - tr > 0.0 && t - tr <= 1e-3 + 1e-12);
        assert!(
            (driver - expected_r).abs() < 1e-6 * expected_r.abs().max(1.0),
            "t = {t}: driver {driver} vs {expected_r}"
        );
        // (The reaction belongs to the last velocity update, one step before t.)
        let _ = driver;
        // A prescribed rotation about the joint's own axis leaves the hinge closed.
        assert!(report.violation < 1e-12, "gap {}", report.violation);
    }
    // The angular velocity is readable too: −65°/s on the way down.
    let w = sim.joint_angular_velocity(elbow).unwrap();
    assert!((w + 65.0 * DEG).abs() < 1e-9, "dθ/dt = {w}");
}

#[test]
fn free_forearm_on_the_hinge_swings_about_the_axis_only() {
    // The same hinge with a free forearm under gravity along −x... released at 88°
    // with the spring: the joint keeps the centre of mass on its circle of radius
    // 0.14 m around the axis and the rotation about y only.
    let mut m = model();
    m.rigid_bodies[1].motion = Motion::Free;
    m.loads = vec![solver::fe::model::Load::Gravity {
        acceleration: Vector3::new(0.0, 0.0, -9.81),
        start: 0.0,
    }];
    m.control.end_time = 0.5;
    let mut sim = Simulation::new(&m).unwrap();
    sim.run().unwrap();
    let b = sim.body(1).unwrap();
    let radius = (b.center.x * b.center.x + b.center.z * b.center.z).sqrt();
    // Penalty sag F/k ~ 13 N / 1e6 N/m: tens of µm.
    assert!((radius - 0.14).abs() < 1e-4, "r = {radius}");
    assert!(
        b.center.y.abs() < 1e-9
            && b.angular_velocity.x.abs() < 1e-9
            && b.angular_velocity.z.abs() < 1e-9
    );
    assert!(sim.energies().balance_error < 1e-2, "{:?}", sim.energies());
    // It fell: the forearm rotated from 88° towards hanging (θ decreases for a fall to −z
    // when the centre starts at +x: rotation about +y takes +x to −z).
    assert!(sim.joint_angle(0).unwrap() > 88.0 * DEG);
}

/// An arm-like model: a fixed humerus, a free 1.35 kg forearm on the elbow hinge,
/// one flexor and one extensor line muscle (Table 2 groups), gravity on at t = 0.
fn arm_like() -> Model {
    let mut m = Model::default();
    let mat = MuscleMaterial::table2_flexor();
    m.materials
        .insert("flexor".into(), Material::Muscle(mat.clone()));
    m.materials.insert(
        "extensor".into(),
        Material::Muscle(MuscleMaterial {
            c_mvl: 1.25,
            c_pe: 3.0,
            ..mat
        }),
    );
    m.nodes = vec![
        Node::at(0.01, 0.0, 0.2),
        Node::at(0.04, 0.0, 0.0),
        Node::at(-0.02, 0.0, 0.2),
        Node::at(-0.02, 0.0, 0.0),
    ];
    m.rigid_bodies = vec![
        RigidBody {
            nodes: vec![0, 2],
            motion: Motion::Fixed,
            ..RigidBody::default()
        },
        RigidBody {
            nodes: vec![1, 3],
            extra_mass: vec![MassLump {
                mass: 1.35,
                center: Vector3::new(0.14, 0.0, 0.0),
                inertia: [[1e-3, 0.0, 0.0], [0.0, 6e-3, 0.0], [0.0, 0.0, 6e-3]],
            }],
            ..RigidBody::default()
        },
    ];
    let l_f = (Vector3::new(0.03, 0.0, -0.2f64)).norm();
    let l_e = 0.2;
    m.elements = vec![
        Element::Muscle {
            name: "f".into(),
            origin: 0,
            insertion: 1,
            via: vec![],
            material: "flexor".into(),
            pcsa: 4.6e-4,
            l_opt: l_f,
            c_sh: 0.5,
            mass: 0.0,
            activation: 0.2,
            part: None,
        },
        Element::Muscle {
            name: "e".into(),
            origin: 2,
            insertion: 3,
            via: vec![],
            material: "extensor".into(),
            pcsa: 4.6e-4,
            l_opt: l_e,
            c_sh: 0.5,
            mass: 0.0,
            activation: 0.05,
            part: None,
        },
    ];
    m.joints = vec![Joint::Revolute {
        name: "elbow".into(),
        body_a: Some(0),
        body_b: 1,
        point: Vector3::zeros(),
        axis: Vector3::new(0.0, -1.0, 0.0),
        initial_angle: 90.0 * DEG,
        spring: Some(JointSpring::Stops {
            neutral: 88.0 * DEG,
            range: [25.0 * DEG, 130.0 * DEG],
            stiffness: 0.6,
            stiffness_outside: 60.0,
        }),
        damping: 0.0,
        penalty_stiffness: None,
        reference: None,
    }];
    m.loads = vec![Load::Gravity {
        acceleration: Vector3::new(0.0, 0.0, -9.81),
        start: 0.0,
    }];
    m.outputs = Outputs {
        interval: Some(1e-3),
        joints: vec![0],
        energies: true,
        elements: vec![0, 1],
        ..Outputs::default()
    };
    m.control = Control {
        end_time: 1.0,
        ..Control::default()
    };
    m
}

#[test]
fn arm_like_startup_in_macro_steps_keeps_the_energy_balance() {
    // Gravity and full muscle forces come on at t = 0: the hinge's penalty springs
    // take the load at once and ring. Driven like a co-simulation master does (1 ms
    // macro steps, activations set in between), the run must pass the default
    // energy check and its drift must stay at round-off: with equal sub-steps the
    // scheme conserves K − J exactly for translation; the forearm's rotation adds
    // O((ωΔt)²) ≈ 1e-9 terms.
    let mut sim = Simulation::new(&arm_like()).unwrap();
    let mut max_drift: f64 = 0.0;
    for k in 1..=200 {
        sim.set_group_activation("flexor", 0.2 + 0.01 * (k as f64 * 0.05).sin())
            .unwrap();
        sim.advance(k as f64 * 1e-3).unwrap();
        max_drift = max_drift.max(sim.energies().drift);
    }
    assert!(max_drift < 1e-6, "drift {max_drift}");
    // The hinge held: the forearm's centre stays on its 0.14 m circle.
    let c = sim.body(1).unwrap().center;
    assert!(((c.x * c.x + c.z * c.z).sqrt() - 0.14).abs() < 1e-4);
}

#[test]
fn spherical_and_locked_joints() {
    // Spherical: the pendulum deck's bob on a ball joint swinging in its plane has
    // the planar period 2π sqrt(I/(m g d)) (analytic, small angle), I = 0.26 kg m².
    let deck = format!("{}/tests/decks/pendulum.json", env!("CARGO_MANIFEST_DIR"));
    let mut model = solver::fe::deck::load(deck).unwrap();
    model.joints = vec![Joint::Spherical {
        name: "ball".into(),
        body_a: None,
        body_b: 0,
        point: Vector3::zeros(),
        penalty_stiffness: None,
    }];
    model.outputs = Outputs {
        interval: Some(1e-3),
        bodies: vec![0],
        ..Outputs::default()
    };
    let mut sim = Simulation::new(&model).unwrap();
    sim.run().unwrap();
    let h = sim.history();
    let t = h.series("time").unwrap();
    let x = h.series("body0.x").unwrap();
    let mut up = Vec::new();
    for i in 1..x.len() {
        if x[i - 1] < 0.0 && x[i] >= 0.0 {
            up.push(t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]));
        }
    }
    let period = (up[up.len() - 1] - up[0]) / (up.len() - 1) as f64;
    let analytic = 2.0 * std::f64::consts::PI * (0.26f64 / (9.81 * 0.5)).sqrt();
    assert!(
        (period - analytic).abs() < 1e-4 * analytic,
        "T = {period} vs {analytic}"
    );
    assert!(
        h.series("body0.y").unwrap().iter().all(|y| y.abs() < 1e-12),
        "left its plane"
    );

    // Locked: a 2 kg body held at a point 0.3 m from its centre under gravity stays
    // put (penalty sag only) and the joint carries m g and the moment m g·0.3 (statics).
    let lump = MassLump {
        mass: 2.0,
        center: Vector3::new(0.3, 0.0, 0.0),
        inertia: [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
    };
    let model = Model {
        rigid_bodies: vec![RigidBody {
            extra_mass: vec![lump],
            ..RigidBody::default()
        }],
        joints: vec![Joint::Locked {
            name: "weld".into(),
            body_a: None,
            body_b: 0,
            point: Vector3::zeros(),
            penalty_stiffness: None,
        }],
        loads: vec![Load::Gravity {
            acceleration: Vector3::new(0.0, 0.0, -9.81),
            start: 0.0,
        }],
        control: Control {
            end_time: 1.0,
            ..Control::default()
        },
        ..Model::default()
    };
    let mut sim = Simulation::new(&model).unwrap();
    sim.run().unwrap();
    let b = sim.body(0).unwrap();
    assert!(
        (b.center - Vector3::new(0.3, 0.0, 0.0)).norm() < 1e-4,
        "moved to {}",
        b.center
    );
    let r = sim.joint_report(0).unwrap();
    // The penalty modes ring when gravity comes on; the slowest (≈ 630 rad/s, mostly
    // rotation, the least damped: it decays at ≈ 14/s) is down to ~1e-6 after 1 s.
    assert!(
        (r.reaction_force - Vector3::new(0.0, 0.0, 2.0 * 9.81)).norm() < 1e-3 * 19.62,
        "{:?}",
        r.reaction_force
    );
    // Gravity's moment about the joint point is 0.3 x̂ × (−m g ẑ) = +0.3 m g ŷ; the
    // joint's moment on the body balances it: −0.3 m g ŷ.
    assert!(
        (r.reaction_moment - Vector3::new(0.0, -2.0 * 9.81 * 0.3, 0.0)).norm() < 1e-3 * 5.9,
        "{:?}",
        r.reaction_moment
    );
}
