//! The hyper-viscoelastic Ogden–Prony material in the hexahedron, through the engine
//! (docs/solid-element.md §5.2): one 10 mm cube of soft tissue, models built in code
//! or from JSON and run by `Simulation`, each result against an independent value.

mod ramps;

use ramps::smooth_ramp;
use std::collections::BTreeMap;

use nalgebra::Vector3;
use solver::fe::curve::Curve;
use solver::fe::materials::OgdenProny;
use solver::fe::model::{Control, Element, Load, Material, Model, Motion, Node, RigidBody};
use solver::fe::{deck, mesh, Simulation};

type V3 = Vector3<f64>;

/// Side of the cube [m].
const SIDE: f64 = 0.01;

/// The soft tissue of the arm (VIVA+ flesh, Naseri et al. 2018): μ₁ = 35 Pa,
/// α₁ = 20, ν = 0.49998, Prony 800 / 1800 / 2200 Pa at 6 / 50 / 600 s⁻¹, ρ = 1100.
fn flesh(viscous: bool) -> Material {
    let m = OgdenProny::viva_plus_flesh();
    Material::OgdenProny {
        density: m.density,
        ogden: m.ogden,
        poisson: m.poisson,
        prony: if viscous { m.prony } else { Vec::new() },
        hourglass: None,
    }
}

/// G₀ = ½ μα, K = 2G₀(1 + ν)/(3(1 − 2ν)) (LS-DYNA's rule, materials/ogden_prony.rs).
const G0: f64 = 0.5 * 35.0 * 20.0;
fn bulk_modulus() -> f64 {
    2.0 * G0 * (1.0 + 0.49998) / (3.0 * (1.0 - 2.0 * 0.49998))
}

/// One hexahedron of `size` of `material`, free (no bodies), no loads.
fn single_element(size: V3, material: Material) -> Model {
    let (nodes, elements) = mesh::block(V3::zeros(), size, [1, 1, 1]);
    let mut materials = BTreeMap::new();
    materials.insert("tissue".to_string(), material);
    Model {
        title: "ogden_prony element test".into(),
        nodes: nodes.iter().map(|p| Node::at(p.x, p.y, p.z)).collect(),
        materials,
        elements: vec![Element::Hex8 {
            nodes: elements[0],
            material: "tissue".into(),
            part: None,
        }],
        control: Control {
            end_time: 1.0,
            ..Control::default()
        },
        ..Model::default()
    }
}

/// Equal and opposite axial forces ±`force`·curve(t) on the faces z = 0 and z = a
/// (¼ per node): uniaxial tension of a free element, lateral faces free.
fn pull_faces(model: &mut Model, force: f64, curve: &Curve) {
    for k in 0..8 {
        let sign = if k < 4 { -1.0 } else { 1.0 };
        model.loads.push(Load::NodeForce {
            node: k,
            force: V3::new(0.0, 0.0, sign * 0.25 * force),
            curve: Some(curve.clone()),
        });
    }
}

/// Axial stretch (z) and lateral stretch (mean of x and y) of the single element.
fn stretches(sim: &Simulation) -> (f64, f64) {
    let x = |k: usize| sim.node_position(k).unwrap();
    let mean = |ks: [usize; 4]| ks.iter().map(|&k| x(k)).sum::<V3>() / 4.0;
    let axial = (mean([4, 5, 6, 7]) - mean([0, 1, 2, 3])).z / SIDE;
    // mesh::block numbers node (i, j, k) as i + 2(j + 2k).
    let lx = (mean([1, 3, 5, 7]) - mean([0, 2, 4, 6])).x / SIDE;
    let ly = (mean([2, 3, 6, 7]) - mean([0, 1, 4, 5])).y / SIDE;
    (axial, 0.5 * (lx + ly))
}

#[test]
fn uniaxial_tension_matches_the_closed_form_ogden_stress() {
    // Elastic Ogden (no Prony terms), free cube pulled by ±F on its z faces, ramped
    // as (1 − cos)/2 over 0.3 s (≥ 10 periods of the axial mode), held 0.1 s; the
    // stretches are averaged over the hold. Independent value: for F = diag(λ, λt, λt)
    // the volumetric and mean terms cancel in τ₁ − τ₂, and uniaxial stress (τ₂ = 0)
    // gives the nominal stress P₁₁ = τ₁/λ = μ(λ̄^α − λ̄t^α)/λ with λ̄ = J^(−1/3) λ
    // (the closed form of materials/ogden_prony.rs's uniaxial test). The applied
    // nominal stress is F/A₀. The volume change must be the small-strain p/K.
    let force = 0.05; // N: P = 500 Pa, λ ≈ 1.15
    let mut model = single_element(V3::new(SIDE, SIDE, SIDE), flesh(false));
    pull_faces(&mut model, force, &smooth_ramp(0.3, None));
    let mut sim = Simulation::new(&model).unwrap();
    let (mut sum_axial, mut sum_lateral, mut n) = (0.0, 0.0, 0);
    while sim.time() < 0.4 {
        sim.step().unwrap();
        if sim.time() > 0.3 {
            let (a, l) = stretches(&sim);
            sum_axial += a;
            sum_lateral += l;
            n += 1;
        }
    }
    let (lambda, lateral) = (sum_axial / n as f64, sum_lateral / n as f64);
    let j = lambda * lateral * lateral;
    let iso = j.powf(-1.0 / 3.0);
    let closed_form = 35.0 * ((iso * lambda).powf(20.0) - (iso * lateral).powf(20.0)) / lambda;
    let applied = force / (SIDE * SIDE);
    let error = (applied - closed_form) / applied;
    eprintln!(
        "uniaxial: λ = {lambda:.6}, λt = {lateral:.6}, J − 1 = {:.2e}, P = {applied} vs closed form {closed_form:.3} ({error:.2e}), energy balance {:.1e}",
        j - 1.0,
        sim.energies().balance_error
    );
    assert!(lambda > 1.1, "λ = {lambda}");
    assert!(error.abs() < 1e-3, "P = {applied} vs {closed_form}");
    // J − 1 = p/K with p = σ/3, σ = P λ/J (Cauchy).
    let expected_dv = applied * lambda / j / (3.0 * bulk_modulus());
    assert!(
        ((j - 1.0) - expected_dv).abs() < 0.1 * expected_dv,
        "J − 1 = {}",
        j - 1.0
    );
}

/// The cube with its bottom face (z = 0) on a fixed body and its top face on a body
/// turned by `angle` about the z axis through (0, −R, 0): for the tiny angles used,
/// the top face translates along x by −θ(R + y) (the rotation's own shear is a/R of
/// it), so the element is in simple shear γ = −θ(R + a/2)/a, isochoric to first order.
fn simple_shear(material: Material, angle: Curve, radius: f64) -> Model {
    let mut model = single_element(V3::new(SIDE, SIDE, SIDE), material);
    model.rigid_bodies = vec![
        RigidBody {
            name: "base".into(),
            nodes: vec![0, 1, 2, 3],
            motion: Motion::Fixed,
            ..RigidBody::default()
        },
        RigidBody {
            name: "top".into(),
            nodes: vec![4, 5, 6, 7],
            motion: Motion::PrescribedRotation {
                point: V3::new(0.0, -radius, 0.0),
                axis: V3::z(),
                angle,
            },
            ..RigidBody::default()
        },
    ];
    // The element is driven kinematically (no free node); its energy is checked in
    // the release test below.
    model.control.energy_error_threshold = None;
    model
}

/// σ₁₃(t) of a small-strain shear ramp γ(t) = r t to γ₀ at t_r, then held:
/// G₀ γ + Σ H_m with Ḣ_m + β_m H_m = G_m r during the ramp (the shear component of
/// dev E is γ/2 and H_m relaxes 2G_m dev E): H_m(t_r) = G_m r (1 − e^(−β t_r))/β_m,
/// then H_m(t_r) e^(−β_m (t − t_r)). The long-term limit is G₀ γ₀, the instantaneous
/// one (t_r → 0) (G₀ + Σ G_m) γ₀: the Prony series G(t) = G₀ + Σ G_m e^(−β_m t).
fn shear_relaxation(gamma0: f64, t_ramp: f64, t: f64) -> f64 {
    let rate = gamma0 / t_ramp;
    let terms = [(800.0, 6.0), (1800.0, 50.0), (2200.0, 600.0)];
    let viscous: f64 = terms
        .iter()
        .map(|&(g, b): &(f64, f64)| {
            let at_ramp_end = g * rate * (1.0 - (-b * t.min(t_ramp)).exp()) / b;
            at_ramp_end * (-b * (t - t_ramp).max(0.0)).exp()
        })
        .sum();
    G0 * rate * t.min(t_ramp) + viscous
}

#[test]
fn stress_relaxation_after_a_quick_shear_follows_the_prony_series() {
    // A shear of γ₀ = 1e-4 in t_r = 1 ms, then held for 0.5 s. The reaction of the
    // driving body is σ₁₃ A (no inertia while it is at rest). Independent value: the
    // small-strain closed form above (O(γ₀) geometric error, and the update is exact
    // for the piecewise-linear strain the prescribed motion imposes between steps).
    let (gamma0, t_ramp, radius) = (1e-4, 1e-3, 100.0);
    let theta0 = -gamma0 * SIDE / (radius + 0.5 * SIDE);
    let angle = Curve::table(vec![[0.0, 0.0], [t_ramp, theta0]]);
    let mut sim = Simulation::new(&simple_shear(flesh(true), angle, radius)).unwrap();
    sim.advance(t_ramp).unwrap();
    let mut worst: f64 = 0.0;
    for target in [2e-3, 5e-3, 0.01, 0.03, 0.1, 0.3, 0.5] {
        sim.advance(target).unwrap();
        let top = sim.body(1).unwrap();
        let measured = top.reaction.force.x / (SIDE * SIDE);
        let expected = shear_relaxation(gamma0, t_ramp, top.reaction_time);
        let error = (measured - expected) / expected;
        eprintln!(
            "relaxation t = {:.4}: σ = {measured:.6e} vs {expected:.6e} ({error:.1e})",
            top.reaction_time
        );
        worst = worst.max(error.abs());
    }
    // The stress has relaxed from ≈ (G₀ + ΣG_m) γ₀ towards G₀ γ₀ = 0.035 Pa.
    let end = sim.body(1).unwrap().reaction.force.x / (SIDE * SIDE);
    assert!(
        end < 0.2 * shear_relaxation(gamma0, t_ramp, t_ramp),
        "{end}"
    );
    assert!(worst < 1e-5, "worst relative error {worst}");
}

#[test]
fn re_evaluating_the_forces_does_not_advance_the_viscous_state() {
    // The same shear ramp and hold twice, once plainly and once with a muscle whose
    // activation is set before every step — which invalidates the cached forces, so
    // they are evaluated twice at each state. The Maxwell stresses must advance once
    // per step, so both runs give bit-identical reactions.
    let (gamma0, t_ramp, radius) = (1e-4, 1e-3, 100.0);
    let theta0 = -gamma0 * SIDE / (radius + 0.5 * SIDE);
    let angle = Curve::table(vec![[0.0, 0.0], [t_ramp, theta0]]);
    let plain = simple_shear(flesh(true), angle, radius);
    let mut with_muscle = plain.clone();
    with_muscle.materials.insert(
        "flexor".into(),
        Material::Muscle(solver::fe::elements::muscle::MuscleMaterial::table2_flexor()),
    );
    with_muscle.elements.push(Element::Muscle {
        name: "idle".into(),
        origin: 0,
        insertion: 1,
        via: vec![],
        material: "flexor".into(),
        pcsa: 1e-6,
        l_opt: SIDE,
        c_sh: 0.5,
        mass: 0.0,
        activation: 0.0,
        part: None,
    });
    let mut a = Simulation::new(&plain).unwrap();
    let mut b = Simulation::new(&with_muscle).unwrap();
    for _ in 0..200 {
        a.step().unwrap();
        b.stable_dt().unwrap();
        b.set_group_activation("flexor", 0.0).unwrap();
        b.step().unwrap();
        assert_eq!(a.time(), b.time());
        assert_eq!(
            a.body(1).unwrap().reaction.force.x,
            b.body(1).unwrap().reaction.force.x,
            "t = {}",
            a.time()
        );
    }
}

#[test]
fn stable_step_is_the_element_bound_with_the_instantaneous_moduli() {
    // The deck names an ogden_prony material (JSON, as a user writes it).
    let deck_for = |h: f64| {
        format!(
            r#"{{
  "nodes": [
    {{"position": [0, 0, 0]}}, {{"position": [0.01, 0, 0]}}, {{"position": [0.01, 0.01, 0]}}, {{"position": [0, 0.01, 0]}},
    {{"position": [0, 0, {h}]}}, {{"position": [0.01, 0, {h}]}}, {{"position": [0.01, 0.01, {h}]}}, {{"position": [0, 0.01, {h}]}}
  ],
  "materials": {{"tissue": {{"type": "ogden_prony", "density": 1100.0,
    "ogden": [{{"mu": 35.0, "alpha": 20.0}}], "poisson": 0.49998,
    "prony": [{{"shear_modulus": 800.0, "decay": 6.0}}, {{"shear_modulus": 1800.0, "decay": 50.0}},
              {{"shear_modulus": 2200.0, "decay": 600.0}}]}}}},
  "elements": [{{"type": "hex8", "nodes": [0, 1, 2, 3, 4, 5, 6, 7], "material": "tissue"}}],
  "control": {{"end_time": 0.01}}
}}"#
        )
    };
    // Hand value. The element bound is 2/ω with ω² = V(λ tr S + 2μ λ_max S)/m_min,
    // S = Σ B̄_I B̄_Iᵀ. For a box a × b × h, B̄_I = (±1/4a, ±1/4b, ±1/4h), so
    // S = diag(1/2a², 1/2b², 1/2h²), m_min = ρV/8:
    // ω² = (4/ρ) [λ (1/a² + 1/b² + 1/h²) + 2μ/min(a, b, h)²].
    // With the instantaneous moduli λ = K − ⅔G, μ = G, G = G₀ + ΣG_m = 5150 Pa.
    let k = bulk_modulus();
    let g_inst = G0 + 800.0 + 1800.0 + 2200.0;
    let bound = |h: f64, g: f64| {
        let lambda = k - 2.0 / 3.0 * g;
        let sum = 2.0 / (SIDE * SIDE) + 1.0 / (h * h);
        let smallest = SIDE.min(h);
        let omega_sq = 4.0 / 1100.0 * (lambda * sum + 2.0 * g / (smallest * smallest));
        2.0 / omega_sq.sqrt()
    };
    // The cube: 3λ + 2μ = 3K, so Δt = a sqrt(ρ/3K) = (a/c) sqrt((K + 4/3 G)/(3K)) with
    // c = sqrt((K + 4/3 G)/ρ): the element bound is l/c times that ratio (≈ 1/√3 as
    // ν → ½), the free cube's exact dilatation limit (docs/solid-element.md §4).
    let c = ((k + 4.0 / 3.0 * g_inst) / 1100.0).sqrt();
    let by_ratio = SIDE / c * ((k + 4.0 / 3.0 * g_inst) / (3.0 * k)).sqrt();
    assert!((bound(SIDE, g_inst) - by_ratio).abs() < 1e-12 * by_ratio);
    for h in [SIDE, 0.2 * SIDE] {
        let model = deck::from_str("inline", &deck_for(h)).unwrap();
        let mut sim = Simulation::new(&model).unwrap();
        let (dt, limiting) = sim.stable_dt().unwrap();
        let (expected, long_term) = (bound(h, g_inst), bound(h, G0));
        eprintln!(
            "stable step h = {h}: {dt:.9e} vs hand {expected:.9e} (long-term moduli would give {long_term:.9e})"
        );
        assert_eq!(limiting, Some("elements[0] (hex8)"));
        assert!(
            (dt - expected).abs() < 1e-9 * expected,
            "{dt} vs {expected}"
        );
        if h < SIDE {
            // The thin brick tells the instantaneous shear modulus from the long-term one.
            assert!((dt - long_term).abs() > 1e-4 * expected);
        }
    }
}

#[test]
fn released_viscous_element_balances_its_energy_and_dissipates_the_load_work() {
    // The flesh cube pulled by ±0.01 N (ramped over 50 ms, held 10 ms), released, and left to creep back
    // for 3 s (the slowest retardation time, (G₀ + G₁)/(G₀β₁) ≈ 0.55 s, has passed
    // 5 times). Independent values: the loads stop working at release, so from then
    // on kinetic + internal + dissipated must stay equal to the work they did (the
    // balance, < 1 %); and once the element is back at rest with its Maxwell springs
    // relaxed, nothing is stored: internal → 0 and the dissipated energy (Prony
    // dashpots, from the material's own closed form per step, plus bulk viscosity)
    // is the whole load work.
    let mut model = single_element(V3::new(SIDE, SIDE, SIDE), flesh(true));
    pull_faces(&mut model, 0.01, &smooth_ramp(0.05, Some(0.06)));
    let mut sim = Simulation::new(&model).unwrap();
    let mut worst: f64 = 0.0;
    let mut peak_internal: f64 = 0.0;
    let mut work_at_release = 0.0;
    while sim.time() < 3.0 {
        sim.step().unwrap();
        let e = sim.energies();
        peak_internal = peak_internal.max(e.internal);
        if e.time > 0.07 {
            if work_at_release == 0.0 {
                work_at_release = e.external;
            }
            let residual = e.kinetic + e.internal + e.damping + e.hourglass - e.external;
            worst = worst.max(residual.abs() / e.external);
        }
    }
    let e = sim.energies();
    eprintln!("release: {e:?}, peak internal {peak_internal:.3e}, worst balance {worst:.2e}");
    assert!(e.external > 0.0);
    assert!(
        (e.external - work_at_release).abs() < 1e-12 * e.external,
        "loads worked after release"
    );
    assert!(worst < 0.01, "energy balance {worst}");
    assert!(
        e.internal.abs() < 0.01 * e.external,
        "internal {} of {}",
        e.internal,
        e.external
    );
    assert!(e.kinetic < 1e-3 * e.external);
    assert!(
        (e.damping - e.external).abs() < 0.01 * e.external,
        "dissipated {} of {}",
        e.damping,
        e.external
    );
    // During the pull the internal energy was mostly stored, not dissipated.
    assert!(peak_internal > 0.1 * e.external);
}

#[test]
fn deck_errors_name_the_ogden_prony_field() {
    let deck = |material: &str| {
        format!(
            r#"{{"nodes": [{{"position": [0, 0, 0]}}], "materials": {{"tissue": {material}}}}}"#
        )
    };
    let good = r#"{"type": "ogden_prony", "density": 1100.0, "ogden": [{"mu": 35.0, "alpha": 20.0}], "poisson": 0.49998, "prony": [{"shear_modulus": 800.0, "decay": 6.0}, {"shear_modulus": 1800.0, "decay": 50.0}]}"#;
    let model = deck::from_str("ok", &deck(good)).unwrap();
    // Round trip: what to_string writes reads back the same.
    assert_eq!(
        deck::from_str("again", &deck::to_string(&model)).unwrap(),
        model
    );
    for (bad, path) in [
        (
            good.replace(r#""decay": 50.0"#, r#""decay": 0.0"#),
            "materials.tissue.prony[1].decay",
        ),
        (
            good.replace(r#""shear_modulus": 800.0"#, r#""shear_modulus": -1.0"#),
            "materials.tissue.prony[0].shear_modulus",
        ),
        (
            good.replace(r#""mu": 35.0"#, r#""mu": -35.0"#),
            "materials.tissue.ogden[0]",
        ),
        (
            good.replace(r#"[{"mu": 35.0, "alpha": 20.0}]"#, "[]"),
            "materials.tissue.ogden",
        ),
        (good.replace("0.49998", "0.5"), "materials.tissue.poisson"),
        (good.replace("1100.0", "-1.0"), "materials.tissue.density"),
    ] {
        let err = deck::from_str("bad", &deck(&bad)).unwrap_err().to_string();
        assert!(err.contains(&format!("{path}:")), "{path}: {err}");
    }
    // A muscle cannot use it.
    let muscle = r#"{"nodes": [{"position": [0, 0, 0]}, {"position": [1, 0, 0]}],
      "materials": {"tissue": MAT},
      "elements": [{"type": "muscle", "origin": 0, "insertion": 1, "material": "tissue",
                    "pcsa": 1e-4, "l_opt": 1.0, "c_sh": 0.5, "mass": 0.0, "activation": 0.0}]}"#
        .replace("MAT", good);
    let err = deck::from_str("muscle", &muscle).unwrap_err().to_string();
    assert!(
        err.contains("elements[0].material: material \"tissue\" is not a muscle material"),
        "{err}"
    );
}
