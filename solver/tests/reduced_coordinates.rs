//! The reduced-coordinate integrator (`fe::ReducedSimulation`, `armsim run
//! --integrator reduced`): the body on its revolute joint against analytic
//! solutions, and the closed loop of simulations 26–32 against the FE path.

use nalgebra::Vector3;
use solver::arm::ArmModel;
use solver::cosim::plant::Integrator;
use solver::fe::model::{
    Control, Element, ForceLaw, Joint, JointSpring, Load, MassLump, Model, Motion, Node, RigidBody,
};
use solver::fe::{ReducedSimulation, SimError};
use solver::scenario::closed_loop;
use solver::scenario::{ClosedLoopOptions, ClosedLoopScenario, LowerArm, RunResult};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// A fixed body and a free one turning about y through the origin: a 2 kg lump
/// 0.3 m out along x with 0.01 kg m² about its own y axis (I = 2·0.3² + 0.01 =
/// 0.19 kg m² about the joint), on a linear torsional spring k about `neutral`
/// (the stops' two stiffnesses equal), starting at rest at 90°.
fn hinged_lump(k: f64, neutral: f64) -> Model {
    Model {
        nodes: vec![Node {
            position: Vector3::new(0.0, 0.0, 0.2),
            ..Node::default()
        }],
        rigid_bodies: vec![
            RigidBody {
                name: "ground".into(),
                nodes: vec![0],
                motion: Motion::Fixed,
                ..RigidBody::default()
            },
            RigidBody {
                name: "arm".into(),
                extra_mass: vec![MassLump {
                    mass: 2.0,
                    center: Vector3::new(0.3, 0.0, 0.0),
                    inertia: [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]],
                }],
                motion: Motion::Free,
                ..RigidBody::default()
            },
        ],
        joints: vec![Joint::Revolute {
            name: "hinge".into(),
            body_a: Some(0),
            body_b: 1,
            point: Vector3::zeros(),
            axis: Vector3::y(),
            initial_angle: 90.0 * DEG,
            spring: Some(JointSpring::Stops {
                neutral,
                range: [-10.0, 10.0],
                stiffness: k,
                stiffness_outside: k,
            }),
            damping: 0.0,
            penalty_stiffness: None,
            reference: None,
        }],
        control: Control::default(),
        ..Model::default()
    }
}

#[test]
fn a_hinged_mass_on_a_torsional_spring_oscillates_at_the_analytic_frequency() {
    // θ(t) = θn + (θ0 − θn) cos(ωt), ω = √(k/I) = √(7.6/0.19) = √40 rad/s, advanced
    // in 1 ms communication steps as the master does. Central differences at
    // step h shift the frequency by ω³h²/24 (the scheme's dispersion): after one
    // period 2π/ω that is a phase error of 2π(ωh)²/24 = 1.0e-5 rad, i.e. at most
    // 1.0e-5 × 0.1 rad of amplitude: the bound below is twice that.
    let (k, i, neutral, amplitude) = (7.6, 0.19, 90.0 * DEG - 0.1, 0.1);
    let mut sim = ReducedSimulation::new(&hinged_lump(k, neutral)).unwrap();
    assert!((sim.inertia() - i).abs() < 1e-12, "I = {}", sim.inertia());
    let omega = (k / i).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let mut worst: f64 = 0.0;
    let steps = (period / 1e-3).ceil() as usize;
    for n in 1..=steps {
        let t = n as f64 * 1e-3;
        sim.advance(t).unwrap();
        let exact = neutral + amplitude * (omega * t).cos();
        worst = worst.max((sim.joint_angle() - exact).abs());
    }
    assert!(worst < 2.0e-6, "largest error over a period {worst:e} rad");
    // Conservative: the energy account closes (module doc of fe::energy).
    let e = sim.energies();
    assert!(e.drift < 1e-9, "{e:?}");
    // One step per communication step: the stable step, 0.9·2/ω = 0.28 s, is far
    // above 1 ms.
    assert_eq!(sim.steps() as usize, steps);
}

#[test]
fn the_step_is_the_stable_one_when_nothing_else_bounds_it() {
    // Advanced to t = 1 s in one call, the step is safety · 2/ω (the undamped
    // oscillator's bound), shortened to whole steps that land on 1 s:
    // 2/√40 · 0.9 = 0.2846 s → 4 steps of 0.25 s.
    let mut sim = ReducedSimulation::new(&hinged_lump(7.6, 90.0 * DEG - 0.1)).unwrap();
    let stable = sim.stable_dt().unwrap();
    assert!((stable - 2.0 / 40f64.sqrt()).abs() < 1e-12, "{stable}");
    sim.advance(1.0).unwrap();
    assert_eq!(sim.steps(), 4);
    assert!((sim.last_dt() - 0.25).abs() < 1e-15);
}

#[test]
fn a_free_mass_on_a_spring_to_the_turning_body_shares_its_momentum() {
    // The lump's body without a joint spring and a 0.5 kg point mass 0.1 m
    // beyond the lump on x, joined by a 1 kN/m spring to a node slaved at
    // the lump; a 2 N force along z on the mass for 5.05 ms (ending mid-step, so
    // the steps' samples of it integrate to exactly that). Angular momentum about
    // the axis: the body gets I·θ̇ and the mass m (x × v)·y; their sum equals the
    // load's angular impulse ∫ (x × F)·y dt, here −(0.4 m)(2 N)(5.05 ms) for the
    // mass's position (x = 0.4 m, a force along +z gives −x·F_z about y).
    let mut model = hinged_lump(0.0, 90.0 * DEG);
    model.nodes.push(Node {
        position: Vector3::new(0.3, 0.0, 0.0),
        ..Node::default()
    });
    model.nodes.push(Node {
        position: Vector3::new(0.4, 0.0, 0.0),
        mass: 0.5,
        ..Node::default()
    });
    model.rigid_bodies[1].nodes.push(1);
    model.elements.push(Element::Spring {
        nodes: [1, 2],
        stiffness: ForceLaw::Linear(1000.0),
        damping: None,
        rest_length: Some(0.1),
        tension_only: false,
        part: None,
    });
    model.loads.push(Load::NodeForce {
        node: 2,
        force: Vector3::new(0.0, 0.0, 2.0),
        curve: Some(solver::fe::curve::Curve::table(vec![
            [0.0, 1.0],
            [0.00505, 1.0],
            [0.00505 + 1e-12, 0.0],
            [1.0, 0.0],
        ])),
    });
    if let Joint::Revolute { spring, .. } = &mut model.joints[0] {
        *spring = None;
    }
    let mut sim = ReducedSimulation::new(&model).unwrap();
    let mut last = (sim.joint_angle(), sim.free_position(2).unwrap());
    let h = 1e-4;
    let mut momentum = 0.0;
    for n in 1..=200 {
        sim.advance(n as f64 * h).unwrap();
        let now = (sim.joint_angle(), sim.free_position(2).unwrap());
        // Mid-step angular momentum from the position increments (the scheme's own
        // half-step velocities): I·Δθ/h + m·((x_mid) × Δx/h)·y.
        let x_mid = (now.1 + last.1) * 0.5;
        let v = (now.1 - last.1) / h;
        momentum = sim.inertia() * (now.0 - last.0) / h + 0.5 * x_mid.cross(&v).y;
        last = now;
    }
    let impulse = -0.4 * 2.0 * 0.00505;
    // The mass moves ~1e-4 m while the force acts: the lever stays 0.4 m to 1e-3.
    assert!(
        (momentum - impulse).abs() < 2e-3 * impulse.abs(),
        "L = {momentum}, ∫M dt = {impulse}"
    );
    assert!(sim.energies().drift < 1e-6, "{:?}", sim.energies());
}

#[test]
fn models_it_cannot_reduce_are_refused_naming_the_part() {
    let mut two_joints = hinged_lump(1.0, 0.0);
    two_joints.joints.push(two_joints.joints[0].clone());
    let mut moving_ground = hinged_lump(1.0, 0.0);
    moving_ground.rigid_bodies[0].motion = Motion::Free;
    moving_ground.rigid_bodies[0].extra_mass = moving_ground.rigid_bodies[1].extra_mass.clone();
    for (model, part) in [(two_joints, "joints"), (moving_ground, "rigid_bodies[0]")] {
        let e = ReducedSimulation::new(&model).expect_err("refused");
        let text = e.to_string();
        assert!(matches!(e, SimError::Deck(_)), "{e:?}");
        assert!(
            text.contains(part) && text.contains("use the FE integrator"),
            "{text}"
        );
    }
    // The deformable lower arm (hexahedra) and the contact elbow (contacts).
    let arm = ArmModel::bundled().unwrap();
    for (lower, elbow, part) in [
        (LowerArm::Deformable, None, "elements["),
        (
            LowerArm::Rigid,
            Some(solver::scenario::ElbowJoint::Contact),
            "contacts[0]",
        ),
    ] {
        let s = ClosedLoopScenario {
            lower_arm: lower,
            elbow_joint: elbow.unwrap_or(ClosedLoopScenario::table3(32).unwrap().elbow_joint),
            ..ClosedLoopScenario::table3(32).unwrap()
        };
        let opts = ClosedLoopOptions {
            integrator: Integrator::Reduced,
            stop: Some(0.01),
            ..ClosedLoopOptions::default()
        };
        let e = closed_loop::run(&arm, &s, &opts)
            .expect_err("refused")
            .to_string();
        assert!(e.contains(part) && e.contains("reduced-coordinate"), "{e}");
    }
}

fn run(id: u32, integrator: Integrator) -> RunResult {
    let s = ClosedLoopScenario {
        lower_arm: LowerArm::Rigid,
        ..ClosedLoopScenario::table3(id).unwrap()
    };
    let opts = ClosedLoopOptions {
        integrator,
        ..ClosedLoopOptions::default()
    };
    closed_loop::run(&ArmModel::bundled().unwrap(), &s, &opts)
        .unwrap_or_else(|e| panic!("sim {id} {integrator:?}: {e}"))
}

#[test]
fn the_closed_loop_on_26_to_32_matches_the_fe_path() {
    // Tolerances, each from a bound found independently of this comparison:
    //
    // * 27, 29–32 (the loop holds the posture): 0.04°, twice the coupling error
    //   of the master's 1 ms communication step (docs/closed-loop.md §1: 0.019°
    //   on simulation 32 between H = 1 ms and 0.25 ms). Measured: 0.018–0.028°,
    //   most of it the FE penalty joint settling under the muscles' pull in its
    //   first 2 ms, which a hinge in reduced coordinates does not do.
    // * 26 (no feedback: the arm falls 70° onto the stop): a difference at the
    //   start grows as cosh(λt) while the arm falls, λ = √(m g d / I) =
    //   √(1.347·9.81·0.140/0.0324) = 7.6 s⁻¹ (arm.json), so the 0.025° of the
    //   start becomes 0.025°·cosh(7.6 · 0.35) = 0.18° at the fastest point; the
    //   bound is 0.3°. Measured: 0.178°.
    for (id, tolerance_deg) in [
        (26, 0.3),
        (27, 0.04),
        (29, 0.04),
        (30, 0.04),
        (31, 0.04),
        (32, 0.04),
    ] {
        let fe = run(id, Integrator::Fe);
        let reduced = run(id, Integrator::Reduced);
        assert_eq!(fe.trace.angle.len(), reduced.trace.angle.len(), "sim {id}");
        let worst = fe
            .trace
            .angle
            .iter()
            .zip(&reduced.trace.angle)
            .map(|(a, b)| (a - b).abs().to_degrees())
            .fold(0.0, f64::max);
        assert!(worst < tolerance_deg, "sim {id}: {worst}° apart");
        // One step per communication step, against the FE's ten.
        let steps = |r: &RunResult| r.summary["fe_steps"].as_u64().unwrap();
        assert_eq!(steps(&reduced) * 10, steps(&fe), "sim {id}");
        // The account is the scheme's exact identity (module doc of fe::reduced):
        // its drift is round-off (measured 1–2.5e-15).
        let drift = reduced.summary["energy_drift_max"].as_f64().unwrap();
        assert!(drift < 1e-12, "sim {id}: energy drift {drift}");
    }
}

#[test]
fn the_reduced_step_converges_at_second_order() {
    // Simulation 32 at the reduced integrator's own step (1 ms: one per
    // communication step) and forced to 0.5 ms and 0.1 ms: second order means
    // the error at 1 ms is about 4× the error at 0.5 ms (against the 0.1 ms run).
    // Measured 4.0; first order (the lagged damping rate, or the new activation
    // kicked across the communication point) gives 2.2.
    let angles = |dt: Option<f64>| {
        let s = ClosedLoopScenario::table3(32).unwrap();
        let opts = ClosedLoopOptions {
            integrator: Integrator::Reduced,
            fe_dt_force: dt,
            ..ClosedLoopOptions::default()
        };
        closed_loop::run(&ArmModel::bundled().unwrap(), &s, &opts)
            .unwrap()
            .trace
            .angle
    };
    let (fine, half, own) = (angles(Some(1e-4)), angles(Some(5e-4)), angles(None));
    let err = |a: &[f64]| {
        a.iter()
            .zip(&fine)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let ratio = err(&own) / err(&half);
    assert!((3.0..5.5).contains(&ratio), "error ratio {ratio}");
    assert!(err(&own).to_degrees() < 0.002, "{}", err(&own).to_degrees());
}

#[test]
fn an_activation_sawtooth_over_a_hundred_seconds_keeps_the_energy_account_closed() {
    // The arm of simulation 32 with the flexors' activation ramped up by 1e-3 per
    // 1 ms communication step and dropped back every 16 steps, for 100 s: a
    // change of activation at every step, in a pattern whose second-order terms
    // do not cancel. With the engine's interpolated whole-step velocity the drift
    // grew to the 5 % threshold by 780 s (measured); with the exact account it
    // stays at round-off.
    use solver::arm::fe_model::{self, FeArmOptions, VolunteerRig};
    use solver::cosim::plant::Plant;
    let arm = ArmModel::bundled().unwrap();
    let fe = fe_model::build(
        &arm,
        &FeArmOptions {
            hand_mass: true,
            rig: Some(VolunteerRig::default()),
            elbow_damping: 2.6,
            flexor_activation: 0.03,
            extensor_activation: 0.05,
            ..FeArmOptions::default()
        },
    )
    .unwrap();
    let mut sim = ReducedSimulation::new(&fe.model).unwrap();
    for k in 1..=100_000u64 {
        let flexor = 0.03 + 1e-3 * ((k % 16) as f64);
        sim.set_activations(flexor, 0.05).unwrap();
        Plant::advance(&mut sim, k as f64 * 1e-3).unwrap();
    }
    let e = sim.energies();
    assert!(e.drift < 1e-9, "{e:?}");
}

#[test]
fn a_step_forced_above_the_stable_one_is_caught_as_a_blow_up() {
    // 2/ω = 0.316 s for the hinged lump; forced to 0.5 s (1.6×) central
    // differences amplify the oscillation by |λ| > 1 per step, and the account's
    // jump term passes the energy scale within a few steps (fe::energy).
    let mut model = hinged_lump(7.6, 90.0 * DEG - 0.1);
    model.control.dt_override = Some(0.5);
    let mut sim = ReducedSimulation::new(&model).unwrap();
    let e = sim.advance(100.0).expect_err("unstable");
    assert!(
        matches!(
            e,
            SimError::EnergyBalance { .. } | SimError::StepAboveStable { .. }
        ),
        "{e}"
    );
    assert!(sim.time() < 10.0, "caught at {} s", sim.time());
}
