//! Dynamic tests of the explicit engine against closed-form results.
//! Each test states the analytic value it compares with.

use nalgebra::Vector3;
use solver::fe::deck;
use solver::fe::model::{
    Control, Element, ForceLaw, MassLump, Model, Motion, Node, Outputs, RigidBody,
};
use solver::fe::{SimError, Simulation};

fn deck_path(name: &str) -> String {
    format!("{}/tests/decks/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Times at which `series` crosses `level` upwards, linearly interpolated.
fn upward_crossings(time: &[f64], series: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..series.len() {
        let (a, b) = (series[i - 1] - level, series[i] - level);
        if a < 0.0 && b >= 0.0 {
            out.push(time[i - 1] + (time[i] - time[i - 1]) * (-a) / (b - a));
        }
    }
    out
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().cloned().fold(0.0, f64::max)
}

#[test]
fn mass_spring_period_and_energy() {
    // Analytic: T = 2π sqrt(m/k) = 2π sqrt(2/200) = 0.628318... s. Central
    // differences shift it by (ωΔt)²/24 ≈ 4e-8 at Δt = 1e-4; sampling every 0.5 ms
    // with linear interpolation at the zero crossing (where the curvature of the
    // sine vanishes) adds ~1e-9 s.
    let mut sim = Simulation::from_deck(deck_path("mass_spring.json")).unwrap();
    sim.run().unwrap();
    let h = sim.history();
    let t = h.series("time").unwrap();
    let x = h.series("node1.x").unwrap();
    let crossings = upward_crossings(&t, &x, 1.0);
    assert!(crossings.len() >= 3, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let analytic = 2.0 * std::f64::consts::PI * (2.0f64 / 200.0).sqrt();
    assert!(
        (period - analytic).abs() < 1e-6 * analytic,
        "T = {period}, analytic {analytic}"
    );
    // Amplitude v0/ω = 0.1/10 = 1 cm.
    let amplitude = max_of(&x.iter().map(|x| x - 1.0).collect::<Vec<_>>());
    assert!((amplitude - 0.01).abs() < 1e-6, "amplitude {amplitude}");
    // Energy: E = ½ m v0² = 0.01 J stays; balance error O((ωΔt)²/4) = 2.5e-7.
    let errors = h.series("energy.balance_error").unwrap();
    assert!(max_of(&errors) < 1e-6, "balance error {}", max_of(&errors));
    let e = sim.energies();
    assert!((e.kinetic + e.internal - 0.01).abs() < 1e-8, "{e:?}");
}

#[test]
fn advance_lands_exactly_on_the_requested_times() {
    // A step bound that does not divide 1 ms: the engine must shorten the sub-steps
    // (to 1/3 ms here, three equal ones) and land on k·1 ms exactly (bit for bit),
    // as a co-simulation master needs.
    let mut model = deck::load(deck_path("mass_spring.json")).unwrap();
    model.control.dt_max = Some(3.7e-4);
    model.outputs = Outputs::default();
    let mut sim = Simulation::new(&model).unwrap();
    for k in 1..=20 {
        let to = k as f64 * 1e-3;
        sim.advance(to).unwrap();
        assert_eq!(sim.time(), to);
        // No sliver: the sub-steps are equal.
        assert!(
            (sim.last_dt() - 1e-3 / 3.0).abs() < 1e-15,
            "{}",
            sim.last_dt()
        );
    }
    assert_eq!(sim.steps(), 20 * 3);
    // Advancing to the present is a no-op; to the past an error.
    sim.advance(0.02).unwrap();
    assert!(matches!(
        sim.advance(0.01),
        Err(SimError::TimeInPast { .. })
    ));
}

#[test]
fn too_large_a_step_stops_with_a_typed_error() {
    // The same model with Δt forced to 3× the stable step 2/ω = 0.2 s: central
    // differences amplify by |λ| ≈ 7 per step, so the energy balance breaks in a
    // few steps. Without the override the model runs (see the period test).
    let mut model = deck::load(deck_path("mass_spring.json")).unwrap();
    model.control.dt_override = Some(3.0 * 2.0 / 10.0);
    model.outputs = Outputs::default(); // output times would cap the step
    model.control.end_time = 100.0;
    let mut sim = Simulation::new(&model).unwrap();
    let err = sim.run().unwrap_err();
    // The velocity-jump energy passes the energy scale (the blow-up criterion) long
    // before anything overflows; the forced step is named as the likely cause, with
    // the stable step 2/ω = 0.2 s (ω = 10 rad/s) it exceeds.
    match &err {
        SimError::StepAboveStable {
            source, dt, stable, ..
        } => {
            assert!(
                matches!(**source, SimError::EnergyBalance { threshold, .. } if threshold == 1.0),
                "{err}"
            );
            assert!(
                (dt - 0.6).abs() < 1e-12 && (stable - 0.2).abs() < 1e-12,
                "{err}"
            );
        }
        other => panic!("{other}"),
    }
    assert!(sim.steps() <= 5, "stopped only after {} steps", sim.steps());
    assert!(
        err.to_string().starts_with("t = "),
        "the message names the time: {err}"
    );
}

fn pendulum(angle: f64) -> Model {
    let mut model = deck::load(deck_path("pendulum.json")).unwrap();
    let d = 0.5;
    model.rigid_bodies[0].extra_mass[0].center =
        Vector3::new(-d * angle.sin(), 0.0, -d * angle.cos());
    if let solver::fe::model::Joint::Revolute { initial_angle, .. } = &mut model.joints[0] {
        *initial_angle = angle;
    }
    model
}

#[test]
fn pendulum_small_angle_period() {
    // Analytic: T = 2π sqrt(I/(m g d)), I = I_c + m d² = 0.01 + 0.25 = 0.26 kg m²,
    // times the finite-amplitude factor 1 + θ0²/16 (θ0 = 0.01: 6e-6).
    // Penalty compliance (g/ω_p² ≈ 4e-7 m) and Δt ≈ 0.3 ms ((ωΔt)² ≈ 2e-6) are below the tolerance.
    let mut sim = Simulation::from_deck(deck_path("pendulum.json")).unwrap();
    sim.run().unwrap();
    let h = sim.history();
    let t = h.series("time").unwrap();
    let angle = h.series("joint0.angle").unwrap();
    let crossings = upward_crossings(&t, &angle, 0.0);
    assert!(crossings.len() >= 2, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let analytic = 2.0
        * std::f64::consts::PI
        * (0.26f64 / (1.0 * 9.81 * 0.5)).sqrt()
        * (1.0 + 0.01f64.powi(2) / 16.0);
    assert!(
        (period - analytic).abs() < 1e-4 * analytic,
        "T = {period}, analytic {analytic}"
    );
    // Energy balance after the start-up: when gravity comes on, the penalty joint
    // sags by F/k ≈ 1e-5 m and rings (ζ = 0.2) with ½F²/k ≈ 5e-5 J at ω_pΔt ≈ 1.3,
    // where the whole-step kinetic energy is only O((ω_pΔt)²/4) accurate: a few 1e-6 J
    // at most, against the swing's 3.4e-4 J, frozen once the ringing has died out.
    let start = t.iter().position(|t| *t >= 0.05).unwrap();
    let after = max_of(&errors_of(h)[start..]);
    assert!(after < 1e-2, "balance error {after}");
    let last = *errors_of(h).last().unwrap();
    let at_half = errors_of(h)[t.len() / 2];
    assert!(
        (last - at_half).abs() < 1e-4,
        "the residual drifts: {at_half} → {last}"
    );
}

fn errors_of(h: &solver::fe::output::History) -> Vec<f64> {
    h.series("energy.balance_error").unwrap()
}

#[test]
fn pendulum_at_ninety_degrees_conserves_energy() {
    // Released at 90°: gravity's work is −m g Δz (analytic) and the mechanical energy
    // K + m g Δz stays 0 but for what the penalty hinge stores or dissipates; the bob
    // swings to −90° on the other side.
    let mut model = pendulum(std::f64::consts::FRAC_PI_2);
    model.control.end_time = 3.0;
    let mut sim = Simulation::new(&model).unwrap();
    let z0 = sim.body(0).unwrap().center.z;
    let m_g_d = 1.0 * 9.81 * 0.5;
    let mut min_angle = f64::INFINITY;
    let (mut work_error, mut mechanical_error): (f64, f64) = (0.0, 0.0);
    while sim.time() < 3.0 {
        // The energies after a step belong to the time before it (energy.rs).
        let z = sim.body(0).unwrap().center.z;
        sim.step().unwrap();
        let e = sim.energies();
        let potential = 9.81 * (z - z0);
        work_error = work_error.max((e.external + potential).abs());
        mechanical_error =
            mechanical_error.max((e.kinetic + potential).abs() - (e.internal.abs() + e.damping));
        min_angle = min_angle.min(sim.joint_angle(0).unwrap());
    }
    // Gravity's work by the trapezoidal rule on a smooth path: O(Δt²) ≈ 1e-7 of m g d.
    assert!(work_error < 1e-6 * m_g_d, "W_ext vs −m g Δz: {work_error}");
    // Apart from the hinge's stored/dissipated energy, only the O(Δt²) whole-step
    // kinetic-energy error remains.
    assert!(
        mechanical_error < 1e-6 * m_g_d,
        "K + m g Δz: {mechanical_error}"
    );
    let e = sim.energies();
    assert!(e.drift < 1e-9 && e.balance_error < 1e-3, "{e:?}");
    assert!(
        e.damping < 1e-3 * m_g_d,
        "penalty damping dissipated {}",
        e.damping
    );
    assert!(
        min_angle < -std::f64::consts::FRAC_PI_2 * 0.999,
        "swung only to {min_angle}"
    );
}

#[test]
fn torque_free_spin_about_a_non_principal_axis() {
    // A free body with principal inertia (1, 2, 3) kg m² spinning about a skew axis:
    // with no moment, L is constant in space and the kinetic energy ½ ω·Iω is
    // constant (analytic), while ω itself wanders (tumbling). The midpoint rotation
    // update keeps K within O((|ω|Δt)²) without drift.
    let lump = MassLump {
        mass: 1.0,
        center: Vector3::zeros(),
        inertia: [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
    };
    let omega0 = Vector3::new(1.0, 0.2, 1.5);
    let model = Model {
        rigid_bodies: vec![RigidBody {
            extra_mass: vec![lump],
            angular_velocity: omega0,
            ..RigidBody::default()
        }],
        control: Control {
            dt_max: Some(1e-3),
            ..Control::default()
        },
        ..Model::default()
    };
    let mut sim = Simulation::new(&model).unwrap();
    let i0 = nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0));
    let l0 = i0 * omega0;
    let k0 = 0.5 * omega0.dot(&l0);
    let revolutions = 20.0;
    let end = revolutions * 2.0 * std::f64::consts::PI / omega0.norm();
    let mut max_k_error: f64 = 0.0;
    let mut omega_change: f64 = 0.0;
    let mut previous = sim.body(0).unwrap().orientation;
    while sim.time() < end {
        sim.step().unwrap();
        let b = sim.body(0).unwrap();
        // Independent of the momentum update: L and K from the reported (half-step) ω
        // and the orientation halfway through the step.
        let mid = previous.slerp(&b.orientation, 0.5);
        previous = b.orientation;
        let r = mid.to_rotation_matrix().into_inner();
        let l = r * i0 * r.transpose() * b.angular_velocity;
        assert!((l - l0).norm() < 1e-9 * l0.norm(), "L = {l} vs {l0}");
        max_k_error = max_k_error.max((0.5 * b.angular_velocity.dot(&l) - k0).abs() / k0);
        let _ = b;
        omega_change = omega_change.max((b.angular_velocity - omega0).norm());
    }
    let bound = (omega0.norm() * 1e-3).powi(2);
    assert!(
        max_k_error < bound,
        "kinetic energy error {max_k_error} > (|ω|Δt)² = {bound}"
    );
    // It really tumbles (ω moves by a sizeable fraction of itself).
    assert!(
        omega_change > 0.3 * omega0.norm(),
        "ω changed only by {omega_change}"
    );
}

fn two_node_model(element: Element, mass: f64, velocity: f64) -> Model {
    Model {
        nodes: vec![
            Node::at(0.0, 0.0, 0.0),
            Node {
                velocity: Vector3::new(velocity, 0.0, 0.0),
                ..Node::at(1.0, 0.0, 0.0).with_mass(mass)
            },
        ],
        elements: vec![element],
        rigid_bodies: vec![RigidBody {
            nodes: vec![0],
            motion: Motion::Fixed,
            ..RigidBody::default()
        }],
        outputs: Outputs {
            interval: Some(1e-3),
            elements: vec![0],
            nodes: vec![1],
            energies: true,
            ..Outputs::default()
        },
        control: Control {
            end_time: 0.5,
            dt_max: Some(1e-4),
            ..Control::default()
        },
        ..Model::default()
    }
}

#[test]
fn tension_only_spring_never_pushes() {
    // A 1 kg node moving towards the anchor at 1 m/s on a slack tension-only spring
    // feels no force: x(t) = 1 − t exactly (analytic, free flight), while the
    // same spring without the option decelerates it.
    let spring = |tension_only| Element::Spring {
        nodes: [0, 1],
        stiffness: ForceLaw::Linear(1000.0),
        damping: None,
        rest_length: None,
        tension_only,
        part: None,
    };
    let mut sim = Simulation::new(&two_node_model(spring(true), 1.0, -1.0)).unwrap();
    sim.advance(0.5).unwrap();
    assert!((sim.node_position(1).unwrap().x - 0.5).abs() < 1e-12);
    let forces = sim.history().series("element0.force").unwrap();
    assert!(forces.iter().all(|f| *f == 0.0), "{forces:?}");
    let mut plain = Simulation::new(&two_node_model(spring(false), 1.0, -1.0)).unwrap();
    plain.advance(0.01).unwrap();
    assert!(plain.element_force(0).unwrap() < -1.0);
    // Pulled the other way it acts: at +1 m/s, after 10 ms it pulls back with ≈ k·x.
    let mut taut = Simulation::new(&two_node_model(spring(true), 1.0, 1.0)).unwrap();
    taut.advance(0.01).unwrap();
    let x = taut.node_position(1).unwrap().x - 1.0;
    assert!((taut.element_force(0).unwrap() - 1000.0 * x).abs() < 1e-9);
}

#[test]
fn damper_dissipation_equals_the_reported_damping_energy() {
    // A 2 kg node at 1 m/s on a linear damper c = 4 N s/m: v(t) = v0 e^(−ct/m)
    // (analytic), so the energy dissipated by t is ½ m v0² (1 − e^(−2ct/m)).
    let damper = Element::Damper {
        nodes: [0, 1],
        damping: ForceLaw::Linear(4.0),
        tension_only: false,
        part: None,
    };
    let mut sim = Simulation::new(&two_node_model(damper, 2.0, 1.0)).unwrap();
    sim.run().unwrap();
    let e = sim.energies();
    let dissipated = 0.5 * 2.0 * (1.0 - (-2.0 * 4.0 * e.time / 2.0).exp());
    // Δt = 1e-4, c Δt / m = 2e-4: first-order lag of the damper velocity ~1e-4 relative.
    assert!(
        (e.damping - dissipated).abs() < 2e-4 * dissipated,
        "E_damp = {}, analytic {dissipated}",
        e.damping
    );
    let v = sim.node_velocity(1).unwrap().x;
    assert!((v - (-4.0 * sim.time() / 2.0f64).exp()).abs() < 1e-4);
    let errors = sim.history().series("energy.balance_error").unwrap();
    assert!(max_of(&errors) < 1e-6, "{}", max_of(&errors));
}

/// A 1 cm cube of a soft neo-Hookean solid (E = 10 kPa, ν = 0.3, ρ = 1000) in n³ elements.
fn cube(velocity_top: f64, n: usize) -> Model {
    let (nodes, elements) =
        solver::fe::mesh::block(Vector3::zeros(), Vector3::new(0.01, 0.01, 0.01), [n, n, n]);
    let mut model = Model {
        nodes: nodes
            .iter()
            .map(|p| Node {
                position: *p,
                velocity: Vector3::new(0.0, 0.0, if p.z > 0.005 { velocity_top } else { 0.0 }),
                mass: 0.0,
            })
            .collect(),
        elements: elements
            .iter()
            .map(|e| Element::Hex8 {
                nodes: *e,
                material: "soft".into(),
                part: None,
            })
            .collect(),
        control: Control {
            end_time: 0.05,
            ..Control::default()
        },
        ..Model::default()
    };
    model.materials.insert(
        "soft".into(),
        solver::fe::model::Material::NeoHookean {
            density: 1000.0,
            young: 1e4,
            poisson: 0.3,
            hourglass: None,
        },
    );
    model
}

#[test]
fn solid_in_free_fall_translates_rigidly() {
    // Gravity on an unsupported cube: every node follows z = ½ g t² (analytic), no
    // strain, and the energy balance K = W_ext holds.
    let mut model = cube(0.0, 2);
    model.loads = vec![solver::fe::model::Load::Gravity {
        acceleration: Vector3::new(0.0, 0.0, -9.81),
        start: 0.0,
    }];
    let mut sim = Simulation::new(&model).unwrap();
    let total: f64 = (0..model.nodes.len())
        .map(|k| sim.node_mass(k).unwrap())
        .sum();
    assert!(
        (total - 1000.0 * 1e-6).abs() < 1e-15,
        "lumped mass {total} vs ρV"
    );
    sim.run().unwrap();
    let t = sim.time();
    for k in 0..model.nodes.len() {
        let dz = sim.node_position(k).unwrap().z - model.nodes[k].position.z;
        assert!((dz + 0.5 * 9.81 * t * t).abs() < 1e-12, "node {k}: {dz}");
    }
    let e = sim.energies();
    assert!(
        e.internal.abs() < 1e-12 * e.kinetic && e.balance_error < 1e-9,
        "{e:?}"
    );
}

#[test]
fn inverted_solid_stops_with_the_element_named() {
    // The top face of one element driven through its bottom face at 100 m/s: a step
    // of the soft material (a/c ≈ 2.7 ms, shortened by the bulk viscosity of the
    // compressing element) moves it far more than a = 1 cm, so within the first steps
    // a force evaluation finds J ≤ 0 and the run stops naming element 0 and the time.
    let mut model = cube(-100.0, 1);
    model.control.energy_error_threshold = None;
    let mut sim = Simulation::new(&model).unwrap();
    let err = sim.run().unwrap_err();
    let SimError::InvertedElement {
        element,
        time,
        jacobian,
        ..
    } = err
    else {
        panic!("{err}")
    };
    assert_eq!(element, 0);
    assert_eq!(time, sim.time());
    assert!(sim.steps() <= 3, "{} steps", sim.steps());
    assert!(jacobian <= 0.0);
}

#[test]
fn mass_scaling_reaches_the_target_step_and_reports_the_added_mass() {
    // A free cube of edge a is limited by its uniform-dilatation mode,
    // ω = (2c/a)·sqrt((3λ + 2μ)/(λ + 2μ)) with c = sqrt((λ + 2μ)/ρ), so its stable
    // step is 2/ω = (a/c)·sqrt((λ + 2μ)/(3λ + 2μ)) (docs/solid-element.md §4; the
    // engine uses this element-eigenvalue bound, not a/c). Asking for a step
    // T > 0.9·dt_e scales its mass by f = (T/(0.9·dt_e))², i.e. adds ρa³(f − 1);
    // the used step becomes T.
    let mut model = cube(0.0, 1);
    let (e, nu, rho, a) = (1e4f64, 0.3f64, 1000.0f64, 0.01f64);
    let (lambda, mu) = (
        e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        e / (2.0 * (1.0 + nu)),
    );
    let dt_e = a / ((lambda + 2.0 * mu) / rho).sqrt()
        * ((lambda + 2.0 * mu) / (3.0 * lambda + 2.0 * mu)).sqrt();
    let target = 2.0 * 0.9 * dt_e;
    model.control.mass_scaling_dt = Some(target);
    let mut sim = Simulation::new(&model).unwrap();
    let f: f64 = (target / (0.9 * dt_e)).powi(2);
    let expected = rho * a.powi(3) * (f - 1.0);
    assert!(
        (sim.added_mass() - expected).abs() < 1e-9 * expected,
        "added {} vs {expected}",
        sim.added_mass()
    );
    let (dt, what) = sim.stable_dt().unwrap();
    assert!((0.9 * dt - target).abs() < 1e-9 * target, "{dt} ({what:?})");
}

#[test]
fn loads_half_sine_pulse_gravity_switch_and_body_wrench() {
    use solver::fe::curve::Curve;
    use solver::fe::model::Load;
    // Node 0 (3 kg, the rig's handle mass) pushed by the volunteer rig's pulse,
    // 15 N peak half sine over 80 ms: impulse 2·15·0.08/π (analytic), so v = impulse/m.
    // Node 1 (1 kg) under gravity switched on at 0.1 s: z = −½ g (t − 0.1)² after it.
    // Body 0 (sphere, m = 2 kg, I = 0.5 kg m²): constant force at its centre and
    // moment about z: v = F t/m, ω = M t/I (isotropic inertia: no gyroscopic term).
    let sphere = MassLump {
        mass: 2.0,
        center: Vector3::new(5.0, 0.0, 0.0),
        inertia: [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]],
    };
    let model = Model {
        nodes: vec![
            Node::at(0.0, 0.0, 0.0).with_mass(3.0),
            Node::at(1.0, 0.0, 0.0).with_mass(1.0),
        ],
        rigid_bodies: vec![RigidBody {
            extra_mass: vec![sphere],
            ..RigidBody::default()
        }],
        loads: vec![
            Load::NodeForce {
                node: 0,
                force: Vector3::new(1.0, 0.0, 0.0),
                curve: Some(Curve::HalfSine {
                    start: 0.02,
                    duration: 0.08,
                    peak: 15.0,
                }),
            },
            Load::Gravity {
                acceleration: Vector3::new(0.0, 0.0, -9.81),
                start: 0.1,
            },
            Load::BodyForce {
                body: 0,
                force: Vector3::new(0.0, 4.0, 0.0),
                point: None,
                curve: None,
            },
            Load::BodyMoment {
                body: 0,
                moment: Vector3::new(0.0, 0.0, 0.25),
                curve: None,
            },
        ],
        outputs: Outputs {
            interval: Some(0.01),
            ..Outputs::default()
        },
        control: Control {
            end_time: 0.3,
            dt_max: Some(1e-4),
            ..Control::default()
        },
        ..Model::default()
    };
    let mut sim = Simulation::new(&model).unwrap();
    // Before the switch-on time the second node has not moved.
    sim.advance(0.1).unwrap();
    assert_eq!(sim.node_position(1).unwrap().z, 0.0);
    sim.run().unwrap();
    let impulse = 2.0 * 15.0 * 0.08 / std::f64::consts::PI;
    let v = sim.node_velocity(0).unwrap().x;
    // The velocity update integrates the force by the midpoint rule; the pulse's slope
    // jumps by 15π/0.08 N/s at its start and end, each costing at most slope·Δt²/8.
    let dt: f64 = 1e-4;
    let tolerance = 2.0 * (15.0 * std::f64::consts::PI / 0.08) * dt * dt / 8.0 / 3.0;
    assert!(
        (v - impulse / 3.0).abs() < tolerance,
        "v = {v}, impulse/m = {}",
        impulse / 3.0
    );
    // A load switched on at t_s is sampled at the step at t_s, so it acts over that
    // step's whole velocity interval [t_s − Δt/2, t_s + Δt/2]: the discrete solution
    // carries the extra impulse g Δt/2, z = −½ g (t − t_s)² − ½ g Δt (t − t_s).
    let z = sim.node_position(1).unwrap().z;
    let expected = -0.5 * 9.81 * 0.2f64.powi(2) - 0.5 * 9.81 * dt * 0.2;
    assert!((z - expected).abs() < 1e-12, "z = {z}, expected {expected}");
    let b = sim.body(0).unwrap();
    assert!(
        (b.center.y - 0.5 * 2.0 * 0.3f64.powi(2)).abs() < 1e-12,
        "y = {}",
        b.center.y
    );
    assert!((b.orientation.angle() - 0.5 * 0.5 * 0.3f64.powi(2)).abs() < 1e-12);
    assert!(sim.energies().drift < 1e-9, "{:?}", sim.energies());
}
