//! The solid element through the engine (docs/solid-element.md §Tests):
//! decks built in code from `mesh::block`, run by `Simulation`.
//!
//! * cantilever: static tip deflection vs Euler–Bernoulli P L³/(3EI), and the
//!   first bending frequency vs 1.875²/(2π) sqrt(EI/(ρA L⁴));
//! * bar: longitudinal wave speed sqrt(E/ρ) (ν = 0);
//! * patch test: a distorted block under a uniform traction reaches a uniform F;
//! * large rotation: a block turned 60° by a prescribed rotation stays unstrained;
//! * the energy balance of every run;
//! * the same bits on any number of threads.

mod ramps;

use ramps::smooth_ramp;
use std::collections::BTreeMap;
use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use solver::fe::curve::Curve;
use solver::fe::elements::hex8::{polar_rotation, Hex8};
use solver::fe::materials::NeoHookean;
use solver::fe::model::{Control, Element, Load, Material, Model, Motion, Node, RigidBody};
use solver::fe::Simulation;
use solver::fe::{cantilever, deck, mesh};

/// A model of one `mesh::block` of one Neo-Hookean material, the nodes with
/// `clamp(X)` slaved to a fixed (or prescribed) rigid body.
fn block_model(
    size: Vector3<f64>,
    divisions: [usize; 3],
    material: &NeoHookean,
    clamp: impl Fn(&Vector3<f64>) -> bool,
    motion: Motion,
) -> (Model, Vec<Vector3<f64>>, Vec<[usize; 8]>) {
    let (nodes, elements) = mesh::block(Vector3::zeros(), size, divisions);
    let model = model_from(&nodes, &elements, material, clamp, motion);
    (model, nodes, elements)
}

fn model_from(
    nodes: &[Vector3<f64>],
    elements: &[[usize; 8]],
    material: &NeoHookean,
    clamp: impl Fn(&Vector3<f64>) -> bool,
    motion: Motion,
) -> Model {
    let mut materials = BTreeMap::new();
    materials.insert(
        "solid".to_string(),
        Material::NeoHookean {
            density: material.density,
            young: material.young,
            poisson: material.poisson,
            hourglass: None,
        },
    );
    let clamped: Vec<usize> = (0..nodes.len()).filter(|&i| clamp(&nodes[i])).collect();
    Model {
        title: "solid element test".into(),
        nodes: nodes.iter().map(|p| Node::at(p.x, p.y, p.z)).collect(),
        materials,
        elements: elements
            .iter()
            .map(|e| Element::Hex8 {
                nodes: *e,
                material: "solid".into(),
                part: None,
            })
            .collect(),
        rigid_bodies: vec![RigidBody {
            name: "clamp".into(),
            nodes: clamped,
            motion,
            ..RigidBody::default()
        }],
        // The engine's own energy check is on (its default); each test also checks
        // the balance itself, more tightly, once the energies are established.
        control: Control {
            end_time: 1.0,
            ..Control::default()
        },
        ..Model::default()
    }
}

/// Nodal forces of a uniform traction `t` (per reference area) on the face
/// i = nx of a block: bilinear tributary areas (corners ¼, edges ½, inside 1 of a cell).
fn face_loads(
    divisions: [usize; 3],
    size: Vector3<f64>,
    traction: Vector3<f64>,
    curve: &Curve,
) -> Vec<Load> {
    let [nx, ny, nz] = divisions;
    let cell = size.y / ny as f64 * size.z / nz as f64;
    let w = |i: usize, n: usize| if i == 0 || i == n { 0.5 } else { 1.0 };
    let mut loads = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            loads.push(Load::NodeForce {
                node: mesh::node_index(divisions, nx, j, k),
                force: traction * (cell * w(j, ny) * w(k, nz)),
                curve: Some(curve.clone()),
            });
        }
    }
    loads
}

/// Times where `series` crosses `level` (linear interpolation between samples).
fn crossings(times: &[f64], series: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..series.len() {
        let (a, b) = (series[i - 1] - level, series[i] - level);
        if (a < 0.0) != (b < 0.0) {
            out.push(times[i - 1] + (times[i] - times[i - 1]) * a / (a - b));
        }
    }
    out
}

fn bone() -> NeoHookean {
    NeoHookean {
        density: 2000.0,
        young: 1.8e10,
        poisson: 0.3,
    }
}

/// Deformation gradient of every element at the current engine state.
fn element_gradients(
    sim: &Simulation,
    nodes: &[Vector3<f64>],
    elements: &[[usize; 8]],
) -> Vec<Matrix3<f64>> {
    elements
        .iter()
        .map(|e| {
            let hex = Hex8::new(&mesh::element_nodes(nodes, e)).expect("valid reference");
            let x = e.map(|n| sim.node_position(n).expect("node exists"));
            hex.deformation_gradient(&x)
        })
        .collect()
}

/// Cantilever L × h × h, clamped at x = 0, tip load P in −y through the tip face.
/// Statics: the load is ramped smoothly over 3 Euler–Bernoulli periods (a
/// quasi-static ramp, no damping), held, and the tip deflection is averaged over
/// the 4th period (the residual oscillation averages out). Then the load is
/// released and the free vibration gives the first bending frequency from its
/// zero crossings over 3 periods. Returns (δ / δ_EB − 1, f / f_EB − 1, energy error).
fn cantilever(divisions: [usize; 3], safety_factor: f64) -> (f64, f64, f64) {
    let mat = bone();
    let (length, h): (f64, f64) = (0.25, 0.025);
    let size = Vector3::new(length, h, h);
    let inertia = h.powi(4) / 12.0;
    let ei = mat.young * inertia;
    let delta_eb = 1e-3 * length; // small: geometric nonlinearity ~ (δ/L)² is negligible
    let load = 3.0 * ei * delta_eb / length.powi(3);
    let omega_eb = 1.875f64.powi(2) * (ei / (mat.density * h * h * length.powi(4))).sqrt();
    let period = 2.0 * PI / omega_eb;

    let (mut model, _nodes, _) = block_model(size, divisions, &mat, |p| p.x == 0.0, Motion::Fixed);
    model.control.safety_factor = safety_factor;
    let curve = smooth_ramp(3.0 * period, Some(4.0 * period));
    model.loads = face_loads(
        divisions,
        size,
        Vector3::new(0.0, -load / (h * h), 0.0),
        &curve,
    );
    let tip: Vec<usize> = (0..=divisions[2])
        .flat_map(|k| (0..=divisions[1]).map(move |j| (j, k)))
        .map(|(j, k)| mesh::node_index(divisions, divisions[0], j, k))
        .collect();
    let y0: Vec<f64> = tip.iter().map(|&n| model.nodes[n].position.y).collect();
    // Run the problem as a JSON deck, as a user would: the deck must carry the
    // whole model (mesh, material, clamp, loads, control) unchanged.
    let text = deck::to_string(&model);
    let model = deck::from_str("cantilever.json", &text).expect("the written deck reads back");
    let mut sim = Simulation::new(&model).expect("valid model");
    let (mut times, mut tip_y) = (vec![0.0], vec![0.0]);
    let mut worst_balance: f64 = 0.0;
    while sim.time() < 7.5 * period {
        sim.step().expect("stable run");
        let d: f64 = tip
            .iter()
            .zip(&y0)
            .map(|(&n, y)| sim.node_position(n).unwrap().y - y)
            .sum::<f64>()
            / tip.len() as f64;
        times.push(sim.time());
        tip_y.push(-d);
        if sim.time() > period {
            worst_balance = worst_balance.max(sim.energies().balance_error);
        }
    }
    // Static deflection: time average over [3T, 4T] (trapezoid; steps vary slightly).
    let (mut integral, mut span) = (0.0, 0.0);
    for i in 1..times.len() {
        if times[i - 1] >= 3.0 * period && times[i] <= 4.0 * period {
            let dt = times[i] - times[i - 1];
            integral += 0.5 * (tip_y[i] + tip_y[i - 1]) * dt;
            span += dt;
        }
    }
    let delta = integral / span;
    // Free vibration about 0 after the release at 4T: zero crossings are half periods.
    let start = times
        .iter()
        .position(|&t| t > 4.0 * period + 0.1 * period)
        .unwrap();
    let zeros = crossings(&times[start..], &tip_y[start..], 0.0);
    assert!(zeros.len() >= 7, "{} zero crossings", zeros.len());
    let half = (zeros[6] - zeros[0]) / 6.0;
    let f = 1.0 / (2.0 * half);
    let f_eb = omega_eb / (2.0 * PI);
    eprintln!(
        "cantilever {divisions:?}: δ = {delta:.6e} m (EB {delta_eb:.6e}, {:+.2} %), f1 = {f:.3} Hz (EB {f_eb:.3}, {:+.2} %), \
         {} steps, energy balance error {worst_balance:.2e}",
        100.0 * (delta / delta_eb - 1.0),
        100.0 * (f / f_eb - 1.0),
        sim.steps()
    );
    (delta / delta_eb - 1.0, f / f_eb - 1.0, worst_balance)
}

#[test]
// ~13 k steps: 0.3 s in release (how scripts/test.sh runs), ~160 s unoptimised;
// the 10 × 1 × 1 case below is the short version that always runs.
#[cfg_attr(debug_assertions, ignore = "slow without optimisation: run in release")]
fn cantilever_20x2x2_deflection_and_frequency() {
    // The mesh stated in the docs: 20 × 2 × 2 elements, aspect 10:1:1, ν = 0.3.
    let (d, f, e) = cantilever([20, 2, 2], 0.9);
    assert!(d.abs() < 0.02, "deflection error {:.2} %", 100.0 * d);
    assert!(f.abs() < 0.02, "frequency error {:.2} %", 100.0 * f);
    assert!(e < 0.01, "energy balance error {e}");
}

#[test]
fn cantilever_10x1x1_one_element_through_thickness() {
    // One element through the thickness: what the assumed-strain hourglass
    // stiffness is for (full 2×2×2 integration is 35 % too stiff here, see the
    // docs). With ν = 0.3 and one element through the thickness the stable step
    // is 0.81 l/c (the cross-section's breathing mode, docs §4): the engine's
    // element bound (0.73 l/c for a cube) keeps the default safety factor stable.
    let (d, f, e) = cantilever([10, 1, 1], 0.9);
    assert!(d.abs() < 0.03, "deflection error {:.2} %", 100.0 * d);
    assert!(f.abs() < 0.03, "frequency error {:.2} %", 100.0 * f);
    assert!(e < 0.01, "energy balance error {e}");
}

#[test]
#[ignore = "heavier (40 × 4 × 4, 25 k steps, 6 s in release): run with --ignored"]
fn cantilever_40x4x4_converged() {
    let (d, f, e) = cantilever([40, 4, 4], 0.9);
    assert!(d.abs() < 0.01, "deflection error {:.2} %", 100.0 * d);
    assert!(f.abs() < 0.01, "frequency error {:.2} %", 100.0 * f);
    assert!(e < 0.01, "energy balance error {e}");
}

#[test]
fn bar_longitudinal_wave_speed() {
    // Fixed–free bar, ν = 0 (λ = 0: no lateral coupling, exactly 1-D, c = sqrt(E/ρ)),
    // a step tip load: the tip displacement is a triangle wave of period 4L/c that
    // crosses its mean F L/(EA) at t = L/c, 3L/c, 5L/c, … Independent value:
    // c = sqrt(E/ρ) = 3000 m/s; measured c = 2L / (t₃ − t₁), first axial
    // frequency c/(4L).
    let mat = NeoHookean {
        density: 2000.0,
        young: 1.8e10,
        poisson: 0.0,
    };
    let c = (mat.young / mat.density).sqrt();
    let (length, h) = (0.5, 0.0125);
    let divisions = [40, 1, 1];
    let size = Vector3::new(length, h, h);
    let (mut model, _, _) = block_model(size, divisions, &mat, |p| p.x == 0.0, Motion::Fixed);
    let force = 1e-5 * mat.young * h * h; // static strain 1e-5
    model.loads = face_loads(
        divisions,
        size,
        Vector3::new(force / (h * h), 0.0, 0.0),
        &Curve::Constant { value: 1.0 },
    );
    let tip: Vec<usize> = (0..=1)
        .flat_map(|k| (0..=1).map(move |j| mesh::node_index(divisions, 40, j, k)))
        .collect();
    let mut sim = Simulation::new(&model).expect("valid model");
    let (mut times, mut u) = (vec![0.0], vec![0.0]);
    let mut worst_balance: f64 = 0.0;
    while sim.time() < 4.5 * length / c {
        sim.step().expect("stable run");
        times.push(sim.time());
        u.push(
            tip.iter()
                .map(|&n| sim.node_position(n).unwrap().x - length)
                .sum::<f64>()
                / 4.0,
        );
        if sim.time() > 0.5 * length / c {
            worst_balance = worst_balance.max(sim.energies().balance_error);
        }
    }
    let u_static = force * length / (mat.young * h * h);
    let t = crossings(&times, &u, u_static);
    assert!(t.len() >= 2, "crossings {t:?}");
    let measured = 2.0 * length / (t[1] - t[0]);
    let error = measured / c - 1.0;
    eprintln!(
        "bar: c = {measured:.2} m/s (sqrt(E/ρ) = {c:.2}, {:+.3} %), first crossing at {:.4} L/c, f1 = {:.2} Hz (c/4L = {:.2}), {} steps, energy balance error {worst_balance:.2e}",
        100.0 * error,
        t[0] * c / length,
        measured / (4.0 * length),
        c / (4.0 * length),
        sim.steps()
    );
    assert!(
        error.abs() < 0.01,
        "wave speed error {:.3} %",
        100.0 * error
    );
    assert!(
        (t[0] * c / length - 1.0).abs() < 0.02,
        "first crossing at {} L/c",
        t[0] * c / length
    );
    assert!(worst_balance < 0.01, "energy balance error {worst_balance}");
}

#[test]
fn patch_test_distorted_block_uniform_stretch() {
    // 3 × 3 × 3 block with its 8 interior nodes moved by up to 0.1 of the
    // spacing, ν = 0, face x = 0 clamped, the face x = L pulled by the dead
    // (Piola) traction P₁₁ = μ(s − 1/s) of a 20 % uniaxial stretch F = diag(1.2, 1, 1)
    // (ν = 0 ⇒ λ = 0 and P₂₂ = P₃₃ = 0: the clamp and the free sides are
    // compatible with the uniform state, which is then the exact static solution).
    // Ramped quasi-statically over ~200 axial periods; then every element must
    // have F = diag(1.2, 1, 1) (dynamic residual ~ (T/T_ramp)² ≈ 1e-5).
    let mat = NeoHookean {
        density: 1100.0,
        young: 2.0e5,
        poisson: 0.0,
    };
    let n = 3;
    let side = 0.03;
    let size = Vector3::new(side, side, side);
    let (nodes, elements) = mesh::distorted_patch(Vector3::zeros(), size);
    let mut model = model_from(&nodes, &elements, &mat, |p| p.x == 0.0, Motion::Fixed);
    let stretch = 1.2;
    let mu = mat.shear_modulus();
    let p11 = mu * (stretch - 1.0 / stretch);
    let period = 4.0 * side / (mat.young / mat.density).sqrt();
    let ramp = 200.0 * period;
    model.loads = face_loads(
        [n, n, n],
        size,
        Vector3::new(p11, 0.0, 0.0),
        &smooth_ramp(ramp, None),
    );
    let mut sim = Simulation::new(&model).expect("valid model");
    let mut worst_balance: f64 = 0.0;
    while sim.time() < ramp + 2.0 * period {
        sim.step().expect("stable run");
        if sim.time() > 0.25 * ramp {
            worst_balance = worst_balance.max(sim.energies().balance_error);
        }
    }
    let expected = Matrix3::from_diagonal(&Vector3::new(stretch, 1.0, 1.0));
    let worst = element_gradients(&sim, &nodes, &elements)
        .iter()
        .map(|f| (f - expected).abs().max())
        .fold(0.0, f64::max);
    eprintln!("patch test: max |F − diag(1.2,1,1)| = {worst:.2e} over {} elements, {} steps, energy balance error {worst_balance:.2e}", elements.len(), sim.steps());
    assert!(worst < 1e-3, "non-uniform deformation: {worst}");
    assert!(worst_balance < 0.01, "energy balance error {worst_balance}");
}

#[test]
fn large_rotation_is_strain_free() {
    // A 4 × 1 × 1 bar (ν = 0.3) whose face x = 0 is driven by a prescribed rigid
    // rotation of 60° about z through the origin, smoothly over ~60 periods of
    // its first bending mode (quasi-static): the bar turns with it, and every
    // element's stretch U (F = R U) stays the identity (independent value) up to
    // the small inertial strains of the slow turn, while R is the 60° rotation.
    let mat = NeoHookean {
        density: 1100.0,
        young: 2.0e5,
        poisson: 0.3,
    };
    let (length, h): (f64, f64) = (0.04, 0.01);
    let size = Vector3::new(length, h, h);
    let omega1 = 1.875f64.powi(2)
        * (mat.young * h.powi(4) / 12.0 / (mat.density * h * h * length.powi(4))).sqrt();
    let t_turn = 60.0 * 2.0 * PI / omega1;
    let angle = 60f64.to_radians();
    let n = 32;
    let table: Vec<[f64; 2]> = (0..=n)
        .map(|i| i as f64 / n as f64)
        .map(|s| [s * t_turn, angle * 0.5 * (1.0 - (PI * s).cos())])
        .collect();
    let motion = Motion::PrescribedRotation {
        point: Vector3::zeros(),
        axis: Vector3::new(0.0, 0.0, 1.0),
        angle: Curve::table(table),
    };
    let (model, nodes, elements) = block_model(size, [4, 1, 1], &mat, |p| p.x == 0.0, motion);
    // One element through the thickness, ν = 0.3: stable only below 0.81 l/c, which
    // the engine's element bound respects at its default safety factor.
    let mut sim = Simulation::new(&model).expect("valid model");
    let mut worst_balance: f64 = 0.0;
    while sim.time() < t_turn + 5.0 * 2.0 * PI / omega1 {
        sim.step().expect("stable run");
        if sim.time() > 0.25 * t_turn {
            worst_balance = worst_balance.max(sim.energies().balance_error);
        }
    }
    let rotation = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
    let mut worst_strain: f64 = 0.0;
    let mut worst_rotation: f64 = 0.0;
    for f in element_gradients(&sim, &nodes, &elements) {
        let r = polar_rotation(&f);
        let u = r.transpose() * f;
        worst_strain = worst_strain.max((u - Matrix3::identity()).abs().max());
        worst_rotation = worst_rotation.max((r - rotation.matrix()).abs().max());
    }
    eprintln!(
        "large rotation: max |U − I| = {worst_strain:.2e}, max |R − R(60°)| = {worst_rotation:.2e}, {} steps, energy balance error {worst_balance:.2e}",
        sim.steps()
    );
    // Gravity-free quasi-static turn: the inertial strain is ~ ρ α L²/E ≈ 1e-6.
    assert!(worst_strain < 1e-4, "spurious strain {worst_strain}");
    assert!(worst_rotation < 1e-3, "rotation off by {worst_rotation}");
    assert!(worst_balance < 0.01, "energy balance error {worst_balance}");
}

#[test]
fn json_deck_single_cube_uniaxial_stretch() {
    // tests/decks/solid_single_cube.json: one hex8 (1 cm cube, E = 200 kPa,
    // ν = 0), face x = 0 clamped, the four x = L nodes pulled by ¼ of the dead
    // Piola traction P₁₁ = μ(s − 1/s) of a 10 % stretch, ramped as (1 − cos)/2 over
    // 100 axial periods. Independent value: the exact static state F = diag(1.1, 1, 1),
    // J = 1.1; the deck path (material by name, hourglass field) is exercised.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/decks/solid_single_cube.json"
    );
    let mut sim = Simulation::from_deck(path).expect("valid deck");
    let nodes: Vec<Vector3<f64>> = sim.model().nodes.iter().map(|n| n.position).collect();
    let elements = vec![[0, 1, 2, 3, 4, 5, 6, 7]];
    let end = sim.model().control.end_time;
    let mut worst_balance: f64 = 0.0;
    while sim.time() < end {
        sim.step().expect("stable run");
        if sim.time() > 0.25 * end {
            worst_balance = worst_balance.max(sim.energies().balance_error);
        }
    }
    let f = element_gradients(&sim, &nodes, &elements)[0];
    let expected = Matrix3::from_diagonal(&Vector3::new(1.1, 1.0, 1.0));
    let error = (f - expected).abs().max();
    eprintln!("deck single cube: F = {f:.6}, max |F − diag(1.1,1,1)| = {error:.2e}, {} steps, energy balance error {worst_balance:.2e}", sim.steps());
    assert!(error < 1e-3, "F = {f}");
    assert!(worst_balance < 0.01, "energy balance error {worst_balance}");
}

#[test]
fn a_step_gives_the_same_bits_on_any_number_of_threads() {
    // 20 × 20 × 11 = 4400 hexahedra on 21 × 21 × 12 = 5292 nodes: enough that the
    // engine evaluates the elements, gathers their forces into the nodes and
    // updates the nodes on every thread (from 256 solids and 4096 nodes). Positions,
    // velocities and the energy account must be the same bits on 1, 2 and 3
    // threads (each node sums its elements' forces in element order, the energy
    // sums go by fixed chunks of nodes).
    let model = cantilever::cantilever([20, 20, 11]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Simulation::new(&model).unwrap();
            for _ in 0..30 {
                sim.step().unwrap();
            }
            let bits = |v: Vector3<f64>| [v.x, v.y, v.z].map(f64::to_bits);
            let nodes: Vec<_> = (0..model.nodes.len())
                .map(|k| {
                    (
                        bits(sim.node_position(k).unwrap()),
                        bits(sim.node_velocity(k).unwrap()),
                    )
                })
                .collect();
            let e = sim.energies();
            let energies = [e.kinetic, e.internal, e.damping, e.hourglass, e.external];
            (nodes, energies)
        })
    };
    let (nodes, energies) = run(1);
    // The run did something in every part: motion, strain, bulk viscosity, hourglass.
    assert!(energies.iter().all(|e| *e != 0.0), "{energies:?}");
    for threads in [2, 3] {
        let (n, e) = run(threads);
        assert!(
            n == nodes,
            "{threads} threads: other positions or velocities"
        );
        assert_eq!(
            e.map(f64::to_bits),
            energies.map(f64::to_bits),
            "{threads} threads"
        );
    }
}
