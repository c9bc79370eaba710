//! Verification of the deformable lower arm (docs/deformable-arm.md §11.5): each
//! result against a value derived independently of the engine — round-off bounds and
//! an inertial bound for a rigid rotation, the energy balance of simulation 26 with
//! its two largest terms recomputed from positions and velocities, the elbow angle on
//! a mesh twice as fine, and the generated ulna alone as a cantilever against a
//! direct-stiffness solution, Euler–Bernoulli and Rayleigh.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Unit, Vector3};
use solver::arm::deformable::{Bone, DeformableArmParams};
use solver::arm::fe_model::{self, ElbowDrive, FeArm, FeArmOptions, LowerArmModel};
use solver::arm::ArmModel;
use solver::fe::curve::Curve;
use solver::fe::elements::beam::{Beam, BeamEnd};
use solver::fe::elements::hex8::{Hex8, HourglassControl};
use solver::fe::materials::OgdenPronyStep;
use solver::fe::model::{
    BeamSectionDef, Control, Element, Load, MassLump, Model, Motion, RigidBody,
};
use solver::fe::Simulation;
use solver::scenario::{self, ClosedLoopOptions, ClosedLoopScenario, LowerArm, RunOptions};

type V3 = Vector3<f64>;

const EPS: f64 = f64::EPSILON;

fn build(arm: &ArmModel, params: DeformableArmParams, opts: FeArmOptions) -> FeArm {
    fe_model::build(
        arm,
        &FeArmOptions {
            lower_arm: LowerArmModel::Deformable(Box::new(params)),
            ..opts
        },
    )
    .unwrap()
}

/// The inertia about the elbow axis [kg m²] of the forearm's flesh nodes no body
/// carries (the free flesh, which can lag the bones; the sleeve's own nodes are
/// upper-arm flesh and not counted).
fn free_flesh_inertia(fe: &FeArm, sim: &Simulation) -> f64 {
    let (c, n) = (fe.axis_point, fe.axis);
    let mut slaved = vec![false; fe.model.nodes.len()];
    for b in sim.bodies() {
        for &k in &b.nodes {
            slaved[k] = true;
        }
    }
    let d = fe.deformable.as_ref().unwrap();
    d.tissue_nodes
        .clone()
        .filter(|&k| !slaved[k] && !d.sleeve_nodes.contains(&k))
        .map(|k| {
            let r = sim.node_position(k).unwrap() - c;
            sim.node_mass(k).unwrap() * (r.norm_squared() - r.dot(&n).powi(2))
        })
        .sum()
}

/// The hexahedra of the flesh: (model nodes, reference element).
fn tissue_hexes(fe: &FeArm) -> Vec<([usize; 8], Hex8)> {
    let d = fe.deformable.as_ref().unwrap();
    d.tissue_elements
        .clone()
        .map(|e| match &fe.model.elements[e] {
            Element::Hex8 { nodes, .. } => {
                let x = nodes.map(|k| fe.model.nodes[k].position);
                (*nodes, Hex8::new(&x).unwrap())
            }
            other => panic!("element {e} is not a hexahedron: {other:?}"),
        })
        .collect()
}

// ------------------------------------------------------------------ 1. rigid rotation

#[test]
fn a_rigid_rotation_about_the_elbow_stores_no_energy_in_the_flesh_or_the_bones() {
    // Every tissue hexahedron and every bone beam of the arm (in the model's 88°
    // posture) turned rigidly about the elbow axis by 30° and 60°, with the rigid
    // spin's velocity field ω n × (x − c) (ω = 10 rad/s), the Prony state advanced
    // along the rotation in ten steps of 1 ms. Objectivity: W(RF) = W(F), the
    // hourglass forces act on the co-rotated hourglass modes, the spin has no rate of
    // deformation (no bulk viscosity, no Maxwell flow), the co-rotational beam sees
    // no deformation. What is left is round-off, bounded as follows.
    //
    // Coordinates: x = c + R(X − c) carries an error of ~4ε|x| per node, and
    // F = Σ x_I ⊗ B̄_I adds as much by cancellation (Σ B̄_I = 0); so |F − R| ≤
    // δ = 64 ε |x|_max |B̄|_max (a factor 4 spare). The energy density is then
    // ½ (K + 4/3 G) (3δ)² (small strain, K = 8.75 MPa) plus the round-off of
    // evaluating W itself at the identity: a few tens of operations (eigenvalues,
    // 20th powers of the stretches, the Maxwell springs) on terms of size G, taken as
    // 100 ε G_inst. Forces: |f_I| ≤ |P| |B̄_I| V with |P| ≤ (K + 4/3 G) 3δ + 100 ε G.
    // The contrast: a law that read the rotation as strain would store
    // ≈ ½ K (2(1 − cos θ))² ≈ 3·10⁵ J/m³ at 30°, 10²⁰ times the bound.
    let arm = ArmModel::bundled().unwrap();
    let fe = build(
        &arm,
        DeformableArmParams::default(),
        FeArmOptions::default(),
    );
    let d = fe.deformable.as_ref().unwrap();
    let material = d.mesh.tissue_material.clone();
    let moduli = material.element_moduli();
    let (k_bulk, g_inst) = (
        material.bulk_modulus(),
        material.instantaneous_shear_modulus(),
    );
    let hg = HourglassControl::default();
    let (c, n) = (fe.axis_point, fe.axis);
    let hexes = tissue_hexes(&fe);
    let x_max = fe
        .model
        .nodes
        .iter()
        .map(|p| p.position.norm())
        .fold(0.0, f64::max);
    let b_max = hexes
        .iter()
        .flat_map(|(_, h)| h.gradient().iter().map(|b| b.norm()))
        .fold(0.0, f64::max);
    let delta = 64.0 * EPS * x_max * b_max;
    let modulus = k_bulk + 4.0 / 3.0 * g_inst;
    let w_bound = 0.5 * modulus * (3.0 * delta).powi(2) + 100.0 * EPS * g_inst;
    let p_bound = modulus * 3.0 * delta + 100.0 * EPS * g_inst;
    let volume: f64 = hexes.iter().map(|(_, h)| h.volume()).sum();
    let f_bound = hexes
        .iter()
        .map(|(_, h)| p_bound * b_max * h.volume())
        .fold(0.0, f64::max);
    let omega = 10.0;
    let dt = 1e-3;
    let factors = material.step_factors(dt);
    for deg in [30.0f64, 60.0] {
        let (mut energy, mut hourglass, mut force) = (0.0, 0.0, 0.0f64);
        for (nodes, hex) in &hexes {
            let x0 = nodes.map(|k| fe.model.nodes[k].position);
            let mut state = material.initial_state();
            let mut last = None;
            for step in 1..=10 {
                let rot = Rotation3::from_axis_angle(
                    &Unit::new_normalize(n),
                    (deg * step as f64 / 10.0).to_radians(),
                );
                let x = x0.map(|p| c + rot * (p - c));
                let v = x.map(|p| (n * omega).cross(&(p - c)));
                let mut law = OgdenPronyStep::new(&material, moduli, &factors, &mut state);
                last = Some(hex.compute_with(&x, &v, &mut law, &hg).unwrap());
            }
            let r = last.unwrap();
            energy += r.strain_energy.abs();
            hourglass += r.hourglass_energy.abs();
            for f in r.forces {
                force = force.max(f.norm());
            }
        }
        println!(
            "flesh turned {deg}°: |strain energy| {energy:.3e} J (hourglass {hourglass:.3e}), \
             bound {:.3e} J; max nodal force {force:.3e} N, bound {f_bound:.3e} N",
            w_bound * volume
        );
        assert!(
            energy <= w_bound * volume,
            "{energy} > {}",
            w_bound * volume
        );
        assert!(force <= f_bound, "{force} > {f_bound}");

        // The beams: δl ≤ 16 ε |x| at each end, the end rotations exact to ~4ε;
        // energy ≤ ½ (EA/L) (32 ε |x|)² + ½ (4EI/L) (8ε)² · 3, force ≤ 2 (EA/L) 32 ε |x|.
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(n), deg.to_radians());
        for e in d.beam_elements.clone() {
            let Element::Beam {
                ends, up, section, ..
            } = &fe.model.elements[e]
            else {
                panic!("element {e} is not a beam")
            };
            let s = section.section();
            let beam = Beam::new(ends[0], ends[1], *up, s).unwrap();
            let l = beam.length;
            let end = |p: &V3| BeamEnd {
                position: c + rot * (p - c),
                rotation: rot,
            };
            let r = beam.response(&end(&ends[0]), &end(&ends[1]));
            let (ea, ei) = (s.young * s.area / l, s.young * s.i2.max(s.i3));
            let e_bound =
                0.5 * ea * (32.0 * EPS * x_max).powi(2) + 1.5 * 4.0 * ei / l * (8.0 * EPS).powi(2);
            let f_beam = 2.0 * ea * 32.0 * EPS * x_max;
            let f = r.force_a.norm().max(r.force_b.norm());
            println!(
                "beam {e} turned {deg}°: energy {:.3e} J (bound {e_bound:.3e}), force {f:.3e} N \
                 (bound {f_beam:.3e})",
                r.energy
            );
            assert!(r.energy.abs() <= e_bound, "beam {e}: {}", r.energy);
            assert!(f <= f_beam, "beam {e}: {f}");
        }
    }
}

#[test]
fn the_arm_spun_about_the_elbow_stores_no_more_than_its_centripetal_load_explains() {
    // The whole lower arm starts in the rigid spin ω n × (x − c) about the elbow axis
    // (every tissue node, every slice), ω = 5 rad/s, the proximal ulna patch driven at
    // that rate, gravity off, the muscles removed (their passive forces are not what
    // is tested), for 15° (52 ms, ~3000 steps: longer runs cost ~6 ms a step). An objective model keeps rigid except for what the
    // centripetal acceleration a = ω² r needs: the flesh, held by the bones, carries
    // its own body force ρ a. Bound: a layer of thickness h tied at the bone under a
    // uniform body force b along it stores b² h³/(6G) per unit area (τ = b (h − y)),
    // ≤ b² h²/(6G) per unit volume; with a ≤ ω² r_max, h ≤ h_max (the largest
    // distance from a free tissue node to the nearest tied one), the long-term G∞
    // = 350 Pa (the softest) and the whole flesh volume, times 4 for a load that is
    // there from t = 0 (a step load peaks at twice the static displacement):
    // U ≤ 4 ρ² (ω² r_max)² h_max² V / (6 G∞). A rotation read as strain would store
    // ~10⁵ J/m³ (test above) — many orders above it.
    let arm = ArmModel::bundled().unwrap();
    let omega = 5.0;
    let theta0 = 88f64.to_radians();
    let fe = build(
        &arm,
        // Without the upper-arm sleeve: it is fixed to the humerus, so a spin of the
        // lower arm stretches it by design (its own strain is not an objectivity
        // error; with it the peak is about twice as large, still far under the bound).
        DeformableArmParams {
            sleeve_length: 0.0,
            ..DeformableArmParams::default()
        },
        FeArmOptions {
            drive: ElbowDrive::Prescribed {
                angle: Curve::table(vec![[0.0, theta0], [1.0, theta0 + omega]]),
            },
            energy_error_threshold: None,
            ..FeArmOptions::default()
        },
    );
    let d = fe.deformable.as_ref().unwrap();
    let (c, n) = (fe.axis_point, fe.axis);
    let muscles = fe.muscle_elements.len();
    assert_eq!(fe.muscle_elements, (0..muscles).collect::<Vec<_>>());
    let mut model = fe.model.clone();
    model
        .elements
        .retain(|e| !matches!(e, Element::Muscle { .. }));
    let tissue = d.tissue_elements.start - muscles..d.tissue_elements.end - muscles;
    let spin = |x: &V3| (n * omega).cross(&(x - c));
    for k in d.tissue_nodes.clone() {
        model.nodes[k].velocity = spin(&model.nodes[k].position);
    }
    let centres: Vec<V3> = Simulation::new(&model)
        .unwrap()
        .bodies()
        .iter()
        .map(|b| b.center)
        .collect();
    for (b, body) in model.rigid_bodies.iter_mut().enumerate() {
        if matches!(body.motion, Motion::Free) {
            body.velocity = spin(&centres[b]);
            body.angular_velocity = n * omega;
        }
    }
    let mut sim = Simulation::new(&model).unwrap();
    // the bound's ingredients, from the mesh
    let m = d.mesh.tissue_material.clone();
    let mut tied = vec![false; model.nodes.len()];
    for b in sim.bodies() {
        for &k in &b.nodes {
            tied[k] = true;
        }
    }
    let pos = |k: usize| model.nodes[k].position;
    let tied_nodes: Vec<V3> = d
        .tissue_nodes
        .clone()
        .filter(|&k| tied[k])
        .map(pos)
        .collect();
    let h_max = d
        .tissue_nodes
        .clone()
        .filter(|&k| !tied[k])
        .map(|k| {
            tied_nodes
                .iter()
                .map(|t| (t - pos(k)).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let r_max = d
        .tissue_nodes
        .clone()
        .map(|k| {
            let r = pos(k) - c;
            (r - n * n.dot(&r)).norm()
        })
        .fold(0.0, f64::max);
    let hexes: Vec<(usize, f64)> = tissue
        .clone()
        .map(|e| match &model.elements[e] {
            Element::Hex8 { nodes, .. } => (e, Hex8::new(&nodes.map(pos)).unwrap().volume()),
            _ => unreachable!(),
        })
        .collect();
    let volume: f64 = hexes.iter().map(|h| h.1).sum();
    let b = m.density * omega * omega * r_max;
    let bound = 4.0 * b * b * h_max * h_max * volume / (6.0 * m.shear_modulus());
    let kinetic = 0.5 * fe.inertia_about_axis * omega * omega;
    let end = 15f64.to_radians() / omega;
    let mut peak = 0.0f64;
    let mut t = 0.0;
    while t < end {
        t = (t + 5e-3).min(end);
        sim.advance(t).unwrap();
        let strain: f64 = hexes
            .iter()
            .map(|&(e, v)| sim.solid_state(e).unwrap().strain_energy_density * v)
            .sum();
        let stored = strain + sim.energies().hourglass.abs() + sim.beam_energy().unwrap();
        peak = peak.max(stored);
    }
    let turned = (sim.bodies()[fe_model::LOWER_ARM_BODY].orientation.angle()).to_degrees();
    println!(
        "spun 15° at {omega} rad/s ({turned:.2}° turned, {} steps): peak stored energy \
         {peak:.3e} J, bound {bound:.3e} J (r_max {r_max:.3} m, h_max {h_max:.4} m, \
         V {volume:.3e} m³); kinetic energy ½Iω² {kinetic:.3e} J",
        sim.steps()
    );
    assert!((turned - 15.0).abs() < 0.1, "{turned}");
    assert!(peak <= bound, "{peak} > {bound}");
}

// ------------------------------------------------------------------ 2 & 3. simulation 26

/// Simulation 26 (gravity, no feedback) as an open FE model: the controller's
/// constant initial activations and the scenario's elbow damping, read from a 1 ms
/// run of the scenario on the rigid arm (the controller does not depend on the arm).
fn options_26(arm: &ArmModel) -> FeArmOptions {
    let s = ClosedLoopScenario::table3(26).unwrap();
    let r = scenario::run(
        arm,
        26,
        &RunOptions {
            closed_loop: ClosedLoopOptions {
                stop: Some(1e-3),
                lower_arm: Some(LowerArm::Rigid),
                ..ClosedLoopOptions::default()
            },
            ..RunOptions::default()
        },
    )
    .unwrap();
    FeArmOptions {
        gravity: true,
        hand_mass: s.hand_mass,
        flexor_activation: r.trace.flexor_activation[0],
        extensor_activation: r.trace.extensor_activation[0],
        elbow_damping: s.elbow_damping_nms_per_rad,
        ..FeArmOptions::default()
    }
}

/// Kinetic energy (½ m v² of the free nodes, ½ m v_c² + ½ ω·Iω of the bodies) and the
/// potential energy m g z of free nodes and bodies.
struct Snapshot {
    time: f64,
    potential: f64,
    node_v: Vec<V3>,
    body_v: Vec<(V3, V3)>,
}

fn snapshot(sim: &Simulation, free: &[usize], g: f64) -> Snapshot {
    let mut potential = 0.0;
    for &k in free {
        potential += sim.node_mass(k).unwrap() * g * sim.node_position(k).unwrap().z;
    }
    for b in sim.bodies() {
        potential += b.mass * g * b.center.z;
    }
    Snapshot {
        time: sim.time(),
        potential,
        node_v: free
            .iter()
            .map(|&k| sim.node_velocity(k).unwrap())
            .collect(),
        body_v: sim
            .bodies()
            .iter()
            .map(|b| (b.velocity, b.angular_velocity))
            .collect(),
    }
}

#[test]
fn simulation_26_on_the_deformable_arm_balances_its_energy() {
    // 50 ms of simulation 26's FE model (its 2 s shortened, to ~4000 steps at ~6 ms
    // each; docs/deformable-arm.md §11.5 has 0.1 s; open loop as 26 is:
    // gravity, constant co-contraction). The engine's account: kinetic + internal
    // (flesh strain, beams, joint springs and penalties, minus the muscles' work)
    // + damping (Prony dissipation, muscle and joint damping) + hourglass = external
    // (gravity), within 1 % of the largest term. Two terms recomputed here from the
    // state alone: the work of gravity as the drop of m g z of every free node and
    // body (a constant force: the trapezoidal work is exact, so they agree to
    // round-off, 1e-9 relative allowed), and the kinetic energy from the whole-step
    // velocities v_n = (Δt₊ v₋ + Δt₋ v₊)/(Δt₋ + Δt₊) of nodes and bodies (the
    // engine's own definition; the bodies' inertia tensor is taken at t_{n+1}
    // instead of t_n, an O(ωΔt) ≈ 1e-4 difference: 1e-3 relative allowed).
    let arm = ArmModel::bundled().unwrap();
    let opts = FeArmOptions {
        energy_error_threshold: None,
        ..options_26(&arm)
    };
    let fe = build(&arm, DeformableArmParams::default(), opts);
    let mut sim = Simulation::new(&fe.model).unwrap();
    let g = 9.81;
    let mut slaved = vec![false; fe.model.nodes.len()];
    for b in sim.bodies() {
        for &k in &b.nodes {
            slaved[k] = true;
        }
    }
    let free: Vec<usize> = (0..fe.model.nodes.len()).filter(|&k| !slaved[k]).collect();
    let masses: Vec<f64> = free.iter().map(|&k| sim.node_mass(k).unwrap()).collect();
    let p0 = snapshot(&sim, &free, g).potential;
    let end = 0.05;
    let mut history: Vec<Snapshot> = Vec::new();
    let wall = std::time::Instant::now();
    while sim.time() < end {
        sim.step().unwrap();
        history.push(snapshot(&sim, &free, g));
        if history.len() > 3 {
            history.remove(0);
        }
    }
    let e = sim.energies();
    // history: [.., at t_n = e.time (v_{n−½}), at t_{n+1} (v_{n+½})]
    let (before, after) = (&history[history.len() - 2], &history[history.len() - 1]);
    assert_eq!(before.time, e.time);
    let dt_minus = before.time - history[history.len() - 3].time;
    let dt_plus = after.time - before.time;
    let whole = |a: &V3, b: &V3| (a * dt_plus + b * dt_minus) / (dt_minus + dt_plus);
    let mut kinetic = 0.0;
    for (i, m) in masses.iter().enumerate() {
        kinetic += 0.5 * m * whole(&before.node_v[i], &after.node_v[i]).norm_squared();
    }
    for (i, b) in sim.bodies().iter().enumerate() {
        let v = whole(&before.body_v[i].0, &after.body_v[i].0);
        let w = whole(&before.body_v[i].1, &after.body_v[i].1);
        kinetic += 0.5 * b.mass * v.norm_squared() + 0.5 * w.dot(&(b.spatial_inertia() * w));
    }
    let gravity_work = p0 - before.potential;
    let residual = e.kinetic + e.internal + e.damping + e.hourglass - e.external;
    let largest = [e.kinetic, e.internal, e.damping, e.hourglass, e.external]
        .iter()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    let d = fe.deformable.as_ref().unwrap();
    let strain: f64 = tissue_hexes(&fe)
        .iter()
        .zip(d.tissue_elements.clone())
        .map(|((_, h), el)| sim.solid_state(el).unwrap().strain_energy_density * h.volume())
        .sum();
    let beams = sim.beam_energy().unwrap();
    println!(
        "26, {end} s ({} steps, {:.1} s): kinetic {:.5} J (recomputed {kinetic:.5}), internal \
         {:.5} (flesh strain {strain:.5}, beams {beams:.3e}), damping {:.5}, hourglass {:.3e}, \
         external {:.5} (−Δ m g z {gravity_work:.5}); residual {residual:.3e} = {:.2e} of the \
         largest; elbow {:.2}°",
        sim.steps(),
        wall.elapsed().as_secs_f64(),
        e.kinetic,
        e.internal,
        e.damping,
        e.hourglass,
        e.external,
        residual.abs() / largest,
        sim.joint_angle(fe_model::ELBOW_JOINT).unwrap().to_degrees()
    );
    assert!(residual.abs() <= 0.01 * largest, "{residual} vs {largest}");
    assert!(e.balance_error <= 0.01, "{e:?}");
    assert!(
        (e.external - gravity_work).abs() <= 1e-9 * gravity_work.abs(),
        "{} vs {gravity_work}",
        e.external
    );
    assert!(
        (e.kinetic - kinetic).abs() <= 1e-3 * kinetic,
        "{} vs {kinetic}",
        e.kinetic
    );
}

#[test]
#[ignore = "about 20 minutes on 2 cores (the fine mesh: 10 820 steps at ~0.11 s)"]
fn the_elbow_angle_of_26_converges_when_the_flesh_elements_halve() {
    // 50 ms. The fine mesh's step is 4.6 µs against the default's 12.4 µs (8× the
    // elements, 2.7× the steps: ~20× the work), so 2 minutes of a test would buy
    // ~5 ms of it, where the start's transient, not the fall, sets the difference
    // (docs/deformable-arm.md §11.5: at 10 ms it is 5.5 % of the change).
    elbow_angle_on_two_meshes(0.05);
}

fn elbow_angle_on_two_meshes(run: f64) {
    // The FE model of simulation 26 (as above) on the default flesh mesh (8 × 8
    // across, 10 mm layers) and on one twice as fine each way (16 × 16, 5 mm; 8× the
    // elements; the step falls from 12.4 to 4.6 µs: ~20× the work), the elbow angle every 1 ms over the
    // first `run` seconds. Tolerance on the difference of the angle changes, as a
    // fraction of the coarse change:
    // * the rigid-body part: the early motion is driven by the gravity moment over
    //   the inertia, m g r / I; the finer mesh moves the mass properties a little
    //   (sampling of the bones' share): the relative change of m r / I, computed
    //   here from what the engine assembled;
    // * the flesh part: the one-point hexahedron converges as h² in displacement, so
    //   the fine mesh removes ¾ of the coarse error; the coarse error of the flesh's
    //   motion against the bones is about (h/R)² of it (h = 10 mm elements across
    //   R ≈ 40 mm of flesh): 6 %; it reaches the angle through the share of the
    //   inertia about the elbow carried by the free (untied) flesh nodes, f_free.
    //   Allowance ¾ (h/R)² f_free.
    // A three-level sequence (32 × 32, 2.5 mm: another ~20× again) is not
    // affordable in a test, so the order itself is not measured.
    let arm = ArmModel::bundled().unwrap();
    let opts = options_26(&arm);
    let run = |params: DeformableArmParams| {
        let fe = build(&arm, params, opts.clone());
        let mut sim = Simulation::new(&fe.model).unwrap();
        let mp = fe.lower_arm_mass_properties(&sim);
        let (c, n) = (fe.axis_point, fe.axis);
        let d = fe.deformable.as_ref().unwrap();
        let free_inertia = free_flesh_inertia(&fe, &sim);
        let wall = std::time::Instant::now();
        let mut angles = vec![sim.joint_angle(fe_model::ELBOW_JOINT).unwrap()];
        for i in 1..=(run * 1000.0).round() as usize {
            sim.advance(i as f64 * 1e-3).unwrap();
            angles.push(sim.joint_angle(fe_model::ELBOW_JOINT).unwrap());
        }
        let (mass, r, i) = (
            mp.mass,
            mp.distance_from_axis(&c, &n),
            mp.about_axis(&c, &n),
        );
        println!(
            "{} hexahedra: m {mass:.5} kg, r {r:.5} m, I {i:.6} kg m², free flesh {:.3} of I; \
             {} steps of {:.2} µs, {:.1} s; Δθ({run} s) {:.4}°",
            d.tissue_elements.len(),
            free_inertia / i,
            sim.steps(),
            sim.last_dt() * 1e6,
            wall.elapsed().as_secs_f64(),
            (angles[angles.len() - 1] - angles[0]).to_degrees()
        );
        (angles, mass, r, i, free_inertia / i)
    };
    let (coarse, m1, r1, i1, f_free) = run(DeformableArmParams::default());
    let (fine, m2, r2, i2, _) = run(DeformableArmParams {
        cross_section_divisions: 16,
        layer_spacing: 0.005,
        ..DeformableArmParams::default()
    });
    let rigid = ((m2 * r2 / i2) / (m1 * r1 / i1) - 1.0).abs();
    let tolerance = rigid + 0.75 * (0.010f64 / 0.040).powi(2) * f_free;
    let change = (coarse[coarse.len() - 1] - coarse[0]).abs();
    let worst = coarse
        .iter()
        .zip(&fine)
        .map(|(a, b)| ((a - coarse[0]) - (b - fine[0])).abs())
        .fold(0.0, f64::max);
    println!(
        "mass {:+.3} %, r {:+.3} %, I {:+.3} % (fine against coarse); largest angle \
         difference {:.4}° = {:.2} % of the change {:.4}°, tolerance {:.2} %",
        (m2 / m1 - 1.0) * 100.0,
        (r2 / r1 - 1.0) * 100.0,
        (i2 / i1 - 1.0) * 100.0,
        worst.to_degrees(),
        worst / change * 100.0,
        change.to_degrees(),
        tolerance * 100.0
    );
    assert!(
        worst <= tolerance * change,
        "{worst} > {tolerance} × {change}"
    );
}

#[test]
fn the_sag_of_27_changes_within_the_coarse_meshs_error_when_the_elements_halve() {
    // Simulation 27 itself, closed loop (controller in-process, the 2.6 N m s/rad
    // damper), over its sag (the lowest angle comes at 0.122 s; 0.15 s run), on the
    // default flesh mesh (8 × 8 across, 10 mm layers) and on one twice as coarse
    // each way (4 × 4, 20 mm; the sleeve 1 column of 4, the same band as 2 of 8).
    // The angle traces' excursions from 88° may differ by at most, as a fraction of
    // the default's largest excursion (the derivation of
    // `the_elbow_angle_of_26_converges_when_the_flesh_elements_halve`, for the
    // coarse mesh's element size h = 20 mm):
    // * the rigid-body part: the relative change of m r / I between the two meshes,
    //   computed from what the engine assembled (the coarse sections are polygons of
    //   fewer sides, so the coarse mesh is lighter, docs/deformable-arm.md §5);
    // * the flesh part: the one-point hexahedron's error goes as h², so the default
    //   mesh keeps ¼ of the coarse one's; that error is about (h/R)² (R ≈ 40 mm of
    //   flesh) of the motion of the free flesh, which carries f_free of the inertia:
    //   ¾ (h/R)² f_free.
    // The fine level (16 × 16, 5 mm) costs ~20 minutes for this run: its figures are
    // in docs/deformable-arm.md §11.5 (the three levels give the order).
    let arm = ArmModel::bundled().unwrap();
    let coarse = DeformableArmParams {
        cross_section_divisions: 4,
        layer_spacing: 0.02,
        sleeve_columns: 1,
        ..DeformableArmParams::default()
    };
    let trace = |params: &DeformableArmParams| -> Vec<f64> {
        let s = ClosedLoopScenario {
            deformable_arm: Some(params.clone()),
            ..ClosedLoopScenario::table3(27).unwrap()
        };
        let r = scenario::closed_loop::run(
            &arm,
            &s,
            &ClosedLoopOptions {
                stop: Some(0.15),
                ..ClosedLoopOptions::default()
            },
        )
        .unwrap();
        assert_eq!(r.summary["lower_arm"], "deformable");
        r.trace
            .angle
            .iter()
            .map(|a| a.to_degrees() - 88.0)
            .collect()
    };
    let properties = |params: &DeformableArmParams| {
        let fe = build(&arm, params.clone(), FeArmOptions::default());
        let sim = Simulation::new(&fe.model).unwrap();
        let mp = fe.lower_arm_mass_properties(&sim);
        let (c, n) = (fe.axis_point, fe.axis);
        let free = free_flesh_inertia(&fe, &sim);
        let i = mp.about_axis(&c, &n);
        (mp.mass * mp.distance_from_axis(&c, &n) / i, free / i)
    };
    let default = DeformableArmParams::default();
    let (a_default, a_coarse) = (trace(&default), trace(&coarse));
    let ((g_default, f_free), (g_coarse, _)) = (properties(&default), properties(&coarse));
    let tolerance = (g_coarse / g_default - 1.0).abs() + 0.75 * (0.020f64 / 0.040).powi(2) * f_free;
    let sag = a_default.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let worst = a_default
        .iter()
        .zip(&a_coarse)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let lowest = |a: &[f64]| a.iter().cloned().fold(f64::INFINITY, f64::min) + 88.0;
    println!(
        "27 over 0.15 s: lowest {:.4}° (default) and {:.4}° (coarse); largest difference \
         {worst:.4}° = {:.2} % of the sag {sag:.4}°, tolerance {:.2} % (m r / I {:+.2} %, \
         free flesh {f_free:.3} of I)",
        lowest(&a_default),
        lowest(&a_coarse),
        worst / sag * 100.0,
        tolerance * 100.0,
        (g_coarse / g_default - 1.0) * 100.0
    );
    assert!(worst <= tolerance * sag, "{worst} > {tolerance} × {sag}");
}

// ------------------------------------------------------------------ 4. the ulna alone

/// The generated ulna without flesh: its slices as rigid bodies (bone mass at the
/// slice centre, the cylinder's inertia plus the added rotary inertia), its beams, the
/// proximal patch fixed. Returns the model, the slices' masses and inertias (bodies
/// 1..), the beams as (body a, body b, a, b, up, section def).
struct Ulna {
    model: Model,
    mass: Vec<(f64, Matrix3<f64>)>,
    beams: Vec<(usize, usize, V3, V3, V3, BeamSectionDef)>,
    centres: Vec<V3>,
}

fn ulna() -> Ulna {
    let arm = ArmModel::bundled().unwrap();
    let params = DeformableArmParams::default();
    let mesh = solver::arm::deformable::generate(&arm, &params).unwrap();
    let mut slices: Vec<usize> = (0..mesh.slices.len())
        .filter(|&s| mesh.slices[s].bone == Bone::Ulna)
        .collect();
    slices.sort_by_key(|&s| mesh.slices[s].index_in_bone);
    let body_of = |s: usize| slices.iter().position(|&x| x == s).unwrap();
    let mut bodies = Vec::new();
    let mut mass = Vec::new();
    for (b, &s) in slices.iter().enumerate() {
        let sl = &mesh.slices[s];
        let inertia = sl.inertia_about_centre + Matrix3::identity() * params.slice_added_inertia;
        mass.push((sl.mass, inertia));
        bodies.push(RigidBody {
            name: format!("ulna_{b}"),
            extra_mass: vec![MassLump {
                mass: sl.mass,
                center: sl.centre,
                inertia: [0, 1, 2].map(|i| [inertia[(i, 0)], inertia[(i, 1)], inertia[(i, 2)]]),
            }],
            motion: if b == 0 { Motion::Fixed } else { Motion::Free },
            ..RigidBody::default()
        });
    }
    let beams: Vec<_> = mesh
        .beams
        .iter()
        .filter(|b| b.bone == Bone::Ulna)
        .map(|b| {
            (
                body_of(b.slice_a),
                body_of(b.slice_b),
                b.point_a,
                b.point_b,
                b.up,
                BeamSectionDef::Tube {
                    outer_diameter: b.outer_diameter,
                    wall: b.wall,
                    young: b.young,
                    poisson: b.poisson,
                },
            )
        })
        .collect();
    let elements = beams
        .iter()
        .map(|(a, b, pa, pb, up, s)| Element::Beam {
            bodies: [*a, *b],
            ends: [*pa, *pb],
            up: *up,
            section: s.clone(),
            part: None,
        })
        .collect();
    let centres = slices.iter().map(|&s| mesh.slices[s].centre).collect();
    Ulna {
        model: Model {
            title: "the generated ulna as a cantilever".into(),
            elements,
            rigid_bodies: bodies,
            control: Control {
                dt_max: Some(1e-4),
                ..Control::default()
            },
            ..Model::default()
        },
        mass,
        beams,
        centres,
    }
}

/// Linear stiffness and mass of the chain, 6 DOF per free body (bodies 1..): the
/// space-frame element in its local axes (e₁ along the beam, e₃ = e₁ × up,
/// e₂ = e₃ × e₁, as `Element::Beam` defines them) turned to global axes; the beam
/// ends are the bodies' centres, so no offsets.
fn chain_matrices(u: &Ulna) -> (DMatrix<f64>, DMatrix<f64>) {
    let free = u.mass.len() - 1;
    let mut k = DMatrix::zeros(6 * free, 6 * free);
    for (a, b, pa, pb, up, s) in &u.beams {
        let l = (pb - pa).norm();
        let e1 = (pb - pa) / l;
        let e3 = e1.cross(up).normalize();
        let e2 = e3.cross(&e1);
        let lambda = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()]);
        let mut t = DMatrix::zeros(12, 12);
        for blk in 0..4 {
            t.view_mut((3 * blk, 3 * blk), (3, 3)).copy_from(&lambda);
        }
        let kg = t.transpose() * s.section().linear_stiffness(l) * &t;
        let dof = |body: usize, i: usize| (body > 0).then(|| 6 * (body - 1) + i);
        for i in 0..12 {
            for j in 0..12 {
                let (bi, bj) = (if i < 6 { *a } else { *b }, if j < 6 { *a } else { *b });
                if let (Some(p), Some(q)) = (dof(bi, i % 6), dof(bj, j % 6)) {
                    k[(p, q)] += kg[(i, j)];
                }
            }
        }
    }
    let mut m = DMatrix::zeros(6 * free, 6 * free);
    for (body, (mass, inertia)) in u.mass.iter().enumerate().skip(1) {
        let o = 6 * (body - 1);
        for i in 0..3 {
            m[(o + i, o + i)] = *mass;
        }
        m.view_mut((o + 3, o + 3), (3, 3)).copy_from(inertia);
    }
    (k, m)
}

/// Angular frequencies and M-normalised mode shapes of K φ = ω² M φ, ascending.
fn modes(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Vec<(f64, DVector<f64>)> {
    let l = m.clone().cholesky().unwrap().l();
    let l_inv = l.clone().try_inverse().unwrap();
    let a = &l_inv * k * l_inv.transpose();
    let eig = (0.5 * (&a + a.transpose())).symmetric_eigen();
    let mut out: Vec<(f64, DVector<f64>)> = (0..a.nrows())
        .map(|i| {
            (
                eig.eigenvalues[i].max(0.0).sqrt(),
                l_inv.transpose() * eig.eigenvectors.column(i),
            )
        })
        .collect();
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
    out
}

#[test]
fn the_ulna_alone_bends_and_rings_as_euler_bernoulli_says() {
    // The generated ulna (5 slices, 4 cortical-tube beams, the generator's sections)
    // cantilevered at the proximal patch, without flesh. A transverse tip load P at
    // the distal slice (along the last beam's `up`, made ⟂ the chord), raised by a
    // (1 − cos)/2 ramp over 5 periods, held 3 periods, then released.
    //
    // Static deflection, two references:
    // * the linear direct-stiffness solution of the same chain (space-frame elements
    //   turned to each beam's axes, nalgebra): Euler–Bernoulli elements are exact for
    //   nodal loads, so this is the chain's exact small-deflection answer; the engine's
    //   (co-rotational, dynamic) mean over the last two periods of the hold differs by
    //   the ramp's residual ringing, ~1 % of δ averaged over whole periods of the
    //   (eigen-solved) first mode to ~1e-5, the higher modes' share, and (δ/L)² ≈ 1e-5:
    //   2e-3 allowed;
    // * the closed form for a straight chain, δ = Σ_k P/(EI_k) ((L − s_k)³ − (L −
    //   s_{k+1})³)/3: the generated centreline kinks by φ between beams, which changes
    //   lever arms by O(φ²): 4 φ_max² + 2e-3 allowed.
    // First bending frequency, two references:
    // * the lumped-mass eigenvalue of the same chain (slice masses and rotary inertias,
    //   Cholesky-reduced symmetric eigenproblem), the mode the load excites: the
    //   central-difference period error (ωΔt)²/24 ~ 1e-6 and the zero crossings'
    //   shift by the higher modes (a few % of the amplitude over ~10 periods): 5e-3;
    // * Rayleigh's quotient with the static deflection under the slices' own weight
    //   (loads m_i along the load direction), ω² = Σ F·u / uᵀMu: an upper bound of
    //   the first frequency (Rayleigh's theorem), checked as such with the engine's
    //   5e-3. Not as an estimate: within ~1 % for a uniform cantilever, but here the
    //   slices' rotary inertia (3e-5 kg m² added to each), which the weight shape
    //   leaves unloaded, makes the shape worse (measured: 3.3 % above the
    //   eigenvalue; 1.9 % with 1e-5 kg m² per slice).
    // The discretisation error of 4 lumped-mass beams against a continuous uniform
    // cantilever (1.8751²/(2π) √(EI/(μL⁴))) is computed for the same layout below and
    // printed: the expected error of the chain's frequency against the bone's.
    let u = ulna();
    let (k, m) = chain_matrices(&u);
    let free = u.mass.len() - 1;
    let tip = free; // body index of the distal slice
    let root = u.centres[0];
    let chord = (u.centres[tip] - root).normalize();
    let up = u.beams.last().unwrap().4;
    let dir = (up - chord * chord.dot(&up)).normalize();
    let p = 5.0; // N
    let dof = |body: usize| 6 * (body - 1);
    // direct stiffness: static
    let mut f = DVector::zeros(6 * free);
    for i in 0..3 {
        f[dof(tip) + i] = p * dir[i];
    }
    let lu = k.clone().lu();
    let u_static = lu.solve(&f).unwrap();
    let tip_u = |v: &DVector<f64>| V3::new(v[dof(tip)], v[dof(tip) + 1], v[dof(tip) + 2]);
    let delta_ds = tip_u(&u_static).dot(&dir);
    // straight-chain closed form
    let mut s = 0.0;
    let lengths: Vec<f64> = u.beams.iter().map(|b| (b.3 - b.2).norm()).collect();
    let total: f64 = lengths.iter().sum();
    let mut delta_eb = 0.0;
    for (b, l) in u.beams.iter().zip(&lengths) {
        let sec = b.5.section();
        let ei = sec.young * sec.i2;
        delta_eb += p / ei * ((total - s).powi(3) - (total - s - l).powi(3)) / 3.0;
        s += l;
    }
    let phi_max = u
        .beams
        .windows(2)
        .map(|w| {
            let (a, b) = ((w[0].3 - w[0].2).normalize(), (w[1].3 - w[1].2).normalize());
            a.dot(&b).clamp(-1.0, 1.0).acos()
        })
        .fold(0.0, f64::max);
    // eigenvalues: the mode with the largest share in the static tip deflection
    let all = modes(&k, &m);
    let (omega_1, _) = all
        .iter()
        .map(|(w, phi)| {
            let c = phi.dot(&(&m * &u_static));
            (*w, (c * tip_u(phi).dot(&dir)).abs())
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    // Rayleigh with the self-weight shape along dir
    let mut fw = DVector::zeros(6 * free);
    for body in 1..=free {
        for i in 0..3 {
            fw[dof(body) + i] = u.mass[body].0 * dir[i];
        }
    }
    let uw = lu.solve(&fw).unwrap();
    let omega_r = (uw.dot(&fw) / uw.dot(&(&m * &uw))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega_1;

    // the engine
    let (t_ramp, t_release) = (5.0 * period, 8.0 * period);
    let end = 20.0 * period;
    let mut model = u.model.clone();
    let n_ramp = 64;
    let mut points: Vec<[f64; 2]> = (0..=n_ramp)
        .map(|i| i as f64 / n_ramp as f64)
        .map(|x| [x * t_ramp, 0.5 * (1.0 - (std::f64::consts::PI * x).cos())])
        .collect();
    points.push([t_release, 1.0]);
    points.push([t_release * (1.0 + 1e-9), 0.0]);
    model.loads.push(Load::BodyForce {
        body: tip,
        force: dir * p,
        point: None,
        curve: Some(Curve::table(points)),
    });
    let mut sim = Simulation::new(&model).unwrap();
    let c0 = sim.bodies()[tip].center;
    let (mut sum, mut weight) = (0.0, 0.0);
    let mut crossings = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    while sim.time() < end {
        let t0 = sim.time();
        sim.step().unwrap();
        let (t, x) = (sim.time(), (sim.bodies()[tip].center - c0).dot(&dir));
        if t > t_release - 2.0 * period && t <= t_release {
            sum += x * (t - t0);
            weight += t - t0;
        }
        if t > t_release {
            if let Some((tp, xp)) = prev {
                if tp > t_release && (xp < 0.0) != (x < 0.0) {
                    crossings.push(tp + (t - tp) * xp / (xp - x));
                }
            }
        }
        prev = Some((t, x));
    }
    let delta = sum / weight;
    let nc = crossings.len();
    let f_engine = (nc - 1) as f64 / (2.0 * (crossings[nc - 1] - crossings[0]));
    let hz = |w: f64| w / (2.0 * std::f64::consts::PI);

    // 4 lumped-mass beams against the continuous uniform cantilever: the same chain
    // made straight and uniform (mean EI, the slices' total free mass spread as μ,
    // lumped μL/4 at the inner nodes and μL/8 at the tip, no rotary inertia but a
    // tiny one to keep M regular)
    let ei_mean = u
        .beams
        .iter()
        .map(|b| {
            let s = b.5.section();
            s.young * s.i2
        })
        .sum::<f64>()
        / u.beams.len() as f64;
    let mu = u.mass.iter().skip(1).map(|x| x.0).sum::<f64>() / total;
    let exact = 1.875_104_f64.powi(2) * (ei_mean / (mu * total.powi(4))).sqrt();
    let uniform = {
        let e1 = V3::x();
        let up = V3::y();
        let sec = u.beams[0].5.section();
        let scale = ei_mean / (sec.young * sec.i2);
        let outer = match u.beams[0].5 {
            BeamSectionDef::Tube {
                outer_diameter,
                wall,
                young,
                poisson,
            } => BeamSectionDef::Tube {
                outer_diameter,
                wall,
                young: young * scale,
                poisson,
            },
            _ => unreachable!(),
        };
        let h = total / 4.0;
        let beams = (0..4)
            .map(|i| {
                (
                    i,
                    i + 1,
                    e1 * (h * i as f64),
                    e1 * (h * (i + 1) as f64),
                    up,
                    outer.clone(),
                )
            })
            .collect();
        let mass = (0..=4)
            .map(|i| {
                let m = if i == 4 { mu * h / 2.0 } else { mu * h };
                (m, Matrix3::identity() * 1e-12)
            })
            .collect();
        let chain = Ulna {
            model: Model::default(),
            mass,
            beams,
            centres: Vec::new(),
        };
        let (k, m) = chain_matrices(&chain);
        modes(&k, &m)
            .iter()
            .find(|(w, _)| *w > 1.0)
            .map(|(w, _)| *w)
            .unwrap()
    };
    println!(
        "ulna cantilever: chord {total:.4} m, kinks up to {:.2}°, P = {p} N; static tip \
         deflection: engine {:.5} mm, direct stiffness {:.5} mm ({:+.3} %), straight \
         Euler–Bernoulli {:.5} mm ({:+.3} %)",
        phi_max.to_degrees(),
        delta * 1e3,
        delta_ds * 1e3,
        (delta / delta_ds - 1.0) * 100.0,
        delta_eb * 1e3,
        (delta / delta_eb - 1.0) * 100.0
    );
    println!(
        "first bending frequency: engine {f_engine:.3} Hz ({nc} zero crossings, {} steps), \
         eigenvalue {:.3} Hz ({:+.3} %), Rayleigh {:.3} Hz ({:+.3} %); 4 lumped beams \
         against the continuous uniform cantilever: {:.3} vs {:.3} Hz ({:+.2} %)",
        sim.steps(),
        hz(omega_1),
        (f_engine / hz(omega_1) - 1.0) * 100.0,
        hz(omega_r),
        (f_engine / hz(omega_r) - 1.0) * 100.0,
        hz(uniform),
        hz(exact),
        (uniform / exact - 1.0) * 100.0
    );
    assert!(
        (delta / delta_ds - 1.0).abs() <= 2e-3,
        "{delta} vs {delta_ds}"
    );
    let eb_tol = 4.0 * phi_max * phi_max + 2e-3;
    assert!(
        (delta / delta_eb - 1.0).abs() <= eb_tol,
        "{delta} vs {delta_eb} (tolerance {eb_tol})"
    );
    assert!(
        (f_engine / hz(omega_1) - 1.0).abs() <= 5e-3,
        "{f_engine} vs {}",
        hz(omega_1)
    );
    assert!(
        f_engine <= hz(omega_r) * (1.0 + 5e-3),
        "{f_engine} above Rayleigh's bound {}",
        hz(omega_r)
    );
}
