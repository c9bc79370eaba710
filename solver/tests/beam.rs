//! Beams between rigid bodies: a bone as a chain of rigid slices joined by
//! co-rotational Euler–Bernoulli beams, against beam theory; energy and momentum of
//! a free pair; the stable step against the exact highest frequency; deck errors.
//!
//! The bone throughout: a tube of outer diameter 13 mm and wall 2.5 mm (the ulna's
//! mid-shaft), E = 12.5 GPa, ν = 0.3, ρ = 1973 kg/m³ (cortical bone), L = 0.26 m.

use nalgebra::{DMatrix, Vector3};
use solver::fe::model::{
    BeamSectionDef, Control, Element, ForceLaw, Load, MassLump, Model, Motion, Node, RigidBody,
};
use solver::fe::{deck, DeckError, Simulation};

type V3 = Vector3<f64>;

const OUTER: f64 = 0.013;
const WALL: f64 = 0.0025;
const YOUNG: f64 = 12.5e9;
const POISSON: f64 = 0.3;
const DENSITY: f64 = 1973.0;
const LENGTH: f64 = 0.26;
const PI: f64 = std::f64::consts::PI;

fn inner() -> f64 {
    OUTER - 2.0 * WALL
}
/// A = π/4 (D² − d²) = 82.47 mm².
fn area() -> f64 {
    PI / 4.0 * (OUTER * OUTER - inner() * inner())
}
/// I = π/64 (D⁴ − d⁴) = 1201.0 mm⁴.
fn second_moment() -> f64 {
    PI / 64.0 * (OUTER.powi(4) - inner().powi(4))
}
fn ei() -> f64 {
    YOUNG * second_moment()
}
fn tube() -> BeamSectionDef {
    BeamSectionDef::Tube {
        outer_diameter: OUTER,
        wall: WALL,
        young: YOUNG,
        poisson: POISSON,
    }
}

/// Mass, axial and transverse inertia of a tube segment of length h about its
/// centre (solid-of-revolution formulas): m = ρAh, I_x = m (D² + d²)/8,
/// I_y = I_z = m ((D² + d²)/16 + h²/12).
fn segment(h: f64) -> (f64, f64, f64) {
    let m = DENSITY * area() * h;
    let dd = OUTER * OUTER + inner() * inner();
    (m, m * dd / 8.0, m * (dd / 16.0 + h * h / 12.0))
}

fn segment_lump(center: V3, h: f64) -> MassLump {
    let (m, ix, it) = segment(h);
    MassLump {
        mass: m,
        center,
        inertia: [[ix, 0.0, 0.0], [0.0, it, 0.0], [0.0, 0.0, it]],
    }
}

/// ω₁ of the Euler–Bernoulli cantilever: 1.8751² sqrt(EI / (ρ A L⁴)) (the first root
/// of cos β cosh β = −1 is β₁L = 1.875104; Timoshenko, *Vibration Problems in
/// Engineering*, §5.7) = 499.6 rad/s, 79.5 Hz.
fn omega_eb() -> f64 {
    1.875104069f64.powi(2) * (ei() / (DENSITY * area() * LENGTH.powi(4))).sqrt()
}

/// The cantilever as a chain: body 0 is the fixed clamp, bodies 1..=n the slices
/// [(k−1)h, kh] (h = L/n, centres (k − ½)h, each with its tube segment's mass and
/// inertia). Beam 0 joins the clamp at x = 0 to slice 1's centre, beam k the centres
/// of slices k and k + 1: n beams, all ends at body centres.
///
/// `damping` = ζ adds mass-proportional damping C = 2ζω₁M on the bending motion
/// (about y, in z): for each slice a damper from its centre to an anchor 100 m below
/// (c = 2ζω₁m on v_z) and one from the point 1 cm above the centre to an anchor
/// 100 m behind along −x (c = 2ζω₁I_y/s² on ω_y s, the axial motion it also damps
/// being absent in linear bending). The anchors belong to the clamp.
fn cantilever(n: usize, damping: Option<f64>) -> Model {
    let h = LENGTH / n as f64;
    let center = |k: usize| V3::new((k as f64 - 0.5) * h, 0.0, 0.0);
    let mut model = Model::default();
    let mut clamp = RigidBody {
        name: "clamp".into(),
        motion: Motion::Fixed,
        ..RigidBody::default()
    };
    let mut slices = Vec::new();
    for k in 1..=n {
        slices.push(RigidBody {
            name: format!("slice{k}"),
            extra_mass: vec![segment_lump(center(k), h)],
            ..RigidBody::default()
        });
    }
    if let Some(zeta) = damping {
        let s = 0.01;
        let (m, _, it) = segment(h);
        let c_translation = 2.0 * zeta * omega_eb() * m;
        let c_rotation = 2.0 * zeta * omega_eb() * it / (s * s);
        for k in 1..=n {
            let c = center(k);
            let far = 100.0;
            let points = [
                (c, c - V3::new(0.0, 0.0, far), c_translation),
                (
                    c + V3::new(0.0, 0.0, s),
                    c + V3::new(-far, 0.0, s),
                    c_rotation,
                ),
            ];
            for (on_slice, anchor, coefficient) in points {
                let i = model.nodes.len();
                model
                    .nodes
                    .push(Node::at(on_slice.x, on_slice.y, on_slice.z));
                model.nodes.push(Node::at(anchor.x, anchor.y, anchor.z));
                slices[k - 1].nodes.push(i);
                clamp.nodes.push(i + 1);
                model.elements.push(Element::Damper {
                    nodes: [i, i + 1],
                    damping: ForceLaw::Linear(coefficient),
                    tension_only: false,
                    part: None,
                });
            }
        }
    }
    model.rigid_bodies.push(clamp);
    model.rigid_bodies.extend(slices);
    for k in 0..n {
        let a = if k == 0 { V3::zeros() } else { center(k) };
        model.elements.push(Element::Beam {
            bodies: [k, k + 1],
            ends: [a, center(k + 1)],
            up: V3::z(),
            section: tube(),
            part: None,
        });
    }
    model
}

/// The tip point (x = L, on the last slice) at the current state.
fn tip(sim: &Simulation, n: usize) -> V3 {
    let body = sim.body(n).unwrap();
    body.point(&(V3::new(LENGTH, 0.0, 0.0) - body.center0))
}

/// Runs a damped cantilever to rest under `load` on its last slice.
fn settled(n: usize, load: Load) -> Simulation {
    let mut model = cantilever(n, Some(1.0));
    model.loads.push(load);
    let mut sim = Simulation::new(&model).unwrap();
    // Critically damped first mode and, the damping being mass-proportional, every
    // mode decaying at least as e^(−ω₁t)(1 + ω₁t): after 60 ms (ω₁t = 30) 1e-11.
    sim.advance(0.06).unwrap();
    sim
}

#[test]
fn cantilever_chain_tip_deflection_is_euler_bernoulli_and_converges_at_third_order() {
    // Tip load P at x = L. Each beam is an exact Euler–Bernoulli element for end
    // loads, so the chain's only error is geometric: the elastic line ends at the
    // last slice's centre, a = L − h/2, and the load acts through the rigid half
    // slice beyond it (arm c = h/2). Beam theory (Gere & Timoshenko, *Mechanics of
    // Materials*, cantilever with end load and end moment) gives at x = L
    //   δ = P/EI (a³/3 + c a² + c² a) = P (L³ − (h/2)³) / (3EI),
    // i.e. the relative error −(h/L)³/8 = −1/(8n³): third order, 1/8 per halving.
    // The static state: a step load with mass-proportional damping (ζ = 1 on the
    // first mode), which leaves the static solution unchanged and makes every mode
    // decay at the first mode's rate — faster than a ramp slow enough to excite
    // nothing, and what dynamic relaxation does without tuning.
    let p = 0.2;
    let exact = p * LENGTH.powi(3) / (3.0 * ei());
    let mut errors = Vec::new();
    for n in [4, 8, 16] {
        let load = Load::BodyForce {
            body: n,
            force: V3::new(0.0, 0.0, p),
            point: Some(V3::new(LENGTH, 0.0, 0.0)),
            curve: None,
        };
        let sim = settled(n, load);
        let delta = tip(&sim, n).z;
        let h = LENGTH / n as f64;
        let chain = p * (LENGTH.powi(3) - (h / 2.0).powi(3)) / (3.0 * ei());
        let error = delta / exact - 1.0;
        println!(
            "n = {n}: δ = {delta:.6e} m, P L³/(3EI) = {exact:.6e} m, error {error:.3e} (−1/(8n³) = {:.3e})",
            -1.0 / (8.0 * (n as f64).powi(3))
        );
        // The chain value to 1e-5 (geometric nonlinearity (δ/L)² ≈ 2e-8, residual
        // motion 1e-11).
        assert!(
            (delta / chain - 1.0).abs() < 1e-5,
            "n = {n}: {delta} vs {chain}"
        );
        errors.push(error);
    }
    // Third order: each halving divides the error by 8.
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((ratio - 8.0).abs() < 0.1, "ratio {ratio}");
    }
    assert!(errors[2].abs() < 5e-5);
}

#[test]
fn chain_under_a_pure_end_moment_bends_at_curvature_m_over_ei() {
    // A moment M about y on the last slice: the bending moment is M all along, so
    // the rotation grows linearly, θ(x) = M x / EI (θ about y; the clamp at x = 0),
    // at every slice centre x_k = (k − ½)h — exact for Euler–Bernoulli elements.
    // EI_eff = M x_k / θ_k must be EI at every slice.
    let n = 8;
    let m = 0.05;
    let load = Load::BodyMoment {
        body: n,
        moment: V3::new(0.0, m, 0.0),
        curve: None,
    };
    let sim = settled(n, load);
    let h = LENGTH / n as f64;
    for k in 1..=n {
        let theta = sim.body(k).unwrap().orientation.scaled_axis().y;
        let x = (k as f64 - 0.5) * h;
        let ei_eff = m * x / theta;
        assert!(
            (ei_eff / ei() - 1.0).abs() < 1e-5,
            "slice {k}: EI_eff = {ei_eff}, EI = {}",
            ei()
        );
    }
    println!(
        "EI = {:.5} N m², tip rotation {:.4e} rad",
        ei(),
        sim.body(n).unwrap().orientation.scaled_axis().y
    );
}

/// The chain's planar bending (w along z, ψ = dw/dx = −θ_y) linearised by hand:
/// the textbook 4×4 beam stiffness EI/l³ [12, 6l, −12, 6l; 6l, 4l², −6l, 2l²; …]
/// per beam (Przemieniecki, eq. 5.115), the slices' masses and transverse inertias
/// (`section_rotary` = false drops the section's share (D² + d²)/16 of it, leaving
/// the slices' own h²/12). Returns ω₁ and its mode (w_k, ψ_k), k = 1..=n.
fn planar_chain_mode(n: usize, section_rotary: bool) -> (f64, Vec<(f64, f64)>) {
    let h = LENGTH / n as f64;
    let dofs = 2 * n;
    let mut k = DMatrix::<f64>::zeros(dofs, dofs);
    for e in 0..n {
        let l = if e == 0 { h / 2.0 } else { h };
        let c = ei() / l.powi(3);
        let ke = [
            [12.0, 6.0 * l, -12.0, 6.0 * l],
            [6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l],
            [-12.0, -6.0 * l, 12.0, -6.0 * l],
            [6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l],
        ];
        // DOFs of the element's two ends; the clamp's are fixed (None).
        let index = |node: usize, j: usize| (node > 0).then(|| 2 * (node - 1) + j);
        let map = [index(e, 0), index(e, 1), index(e + 1, 0), index(e + 1, 1)];
        for a in 0..4 {
            for b in 0..4 {
                if let (Some(i), Some(j)) = (map[a], map[b]) {
                    k[(i, j)] += c * ke[a][b];
                }
            }
        }
    }
    let (m, _, it) = segment(h);
    let dd = OUTER * OUTER + inner() * inner();
    let rot = if section_rotary {
        it
    } else {
        it - m * dd / 16.0
    };
    let inv_sqrt: Vec<f64> = (0..dofs)
        .map(|i| 1.0 / if i % 2 == 0 { m } else { rot }.sqrt())
        .collect();
    let a = DMatrix::from_fn(dofs, dofs, |i, j| inv_sqrt[i] * k[(i, j)] * inv_sqrt[j]);
    let eig = a.symmetric_eigen();
    let (i_min, lambda) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .unwrap();
    let v = eig.eigenvectors.column(i_min);
    let mode = (0..n)
        .map(|s| {
            (
                v[2 * s] * inv_sqrt[2 * s],
                v[2 * s + 1] * inv_sqrt[2 * s + 1],
            )
        })
        .collect();
    (lambda.sqrt(), mode)
}

/// Rayleigh's rotary-inertia correction of the first cantilever mode: the kinetic
/// energy of the sections' rotation adds ρI∫w'² to ρA∫w², so
/// ω ≈ ω_EB / sqrt(1 + (r/L)² Q), r² = I/A, Q = ∫₀¹ φ'² / ∫₀¹ φ² of the mode
/// φ = cosh βx − cos βx − σ(sinh βx − sin βx) (Rayleigh, *Theory of Sound*, §186;
/// Simpson's rule here).
fn rayleigh_rotary_factor() -> f64 {
    let b = 1.875104069f64;
    let sigma = (b.cosh() + b.cos()) / (b.sinh() + b.sin());
    let phi = |x: f64| (b * x).cosh() - (b * x).cos() - sigma * ((b * x).sinh() - (b * x).sin());
    let dphi =
        |x: f64| b * ((b * x).sinh() + (b * x).sin() - sigma * ((b * x).cosh() - (b * x).cos()));
    let simpson = |f: &dyn Fn(f64) -> f64| {
        let n = 2000;
        let h = 1.0 / n as f64;
        (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * f(i as f64 * h)
            })
            .sum::<f64>()
            * h
            / 3.0
    };
    let q = simpson(&|x| dphi(x).powi(2)) / simpson(&|x| phi(x).powi(2));
    let r2 = second_moment() / area();
    1.0 / (1.0 + r2 / (LENGTH * LENGTH) * q).sqrt()
}

/// First bending frequency of the undamped chain set vibrating in its first mode
/// (initial velocities ∝ the hand-linearised mode), from the tip's zero crossings.
fn measured_first_frequency(n: usize) -> f64 {
    let (_, mode) = planar_chain_mode(n, true);
    let mut model = cantilever(n, None);
    // Tip velocity 0.05 m/s: an amplitude of 0.1 mm.
    let scale = 0.05 / mode[n - 1].0;
    for (k, (w, psi)) in mode.iter().enumerate() {
        let body = &mut model.rigid_bodies[k + 1];
        body.velocity = V3::new(0.0, 0.0, scale * w);
        body.angular_velocity = V3::new(0.0, -scale * psi, 0.0);
    }
    let mut sim = Simulation::new(&model).unwrap();
    let mut crossings = Vec::new();
    let (mut t_before, mut z_before) = (0.0f64, 0.0f64);
    while sim.time() < 0.09 {
        sim.step().unwrap();
        let z = sim.body(n).unwrap().center.z;
        if sim.steps() > 1 && z_before != 0.0 && z.signum() != z_before.signum() {
            crossings.push(t_before + (sim.time() - t_before) * z_before / (z_before - z));
        }
        (t_before, z_before) = (sim.time(), z);
    }
    assert!(crossings.len() > 10, "{crossings:?}");
    let half_period =
        (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    PI / half_period
}

#[test]
fn cantilever_chain_first_bending_frequency() {
    // Against ω₁ = 1.8751² sqrt(EI/(ρAL⁴)) (omega_eb). What separates the chain from
    // it: (i) the rigid slices lump the mass (the stiffness is exact), a second-order
    // error in h/L; (ii) the slices carry the sections' rotary inertia, which the
    // Euler–Bernoulli value leaves out: Rayleigh's correction, ω/ω_EB =
    // 1/sqrt(1 + (r/L)² Q) with Q ≈ 4.6 — 0.05 % at this slenderness (L/r = 68),
    // negligible next to (i) at these n but kept in the comparison. The engine must
    // reproduce the chain's own ω₁ (hand-linearised, nalgebra's eigenvalues) to the
    // period measurement and central-difference error ((ωΔt)²/24 < 1e-7): 1e-4.
    let rotary = rayleigh_rotary_factor();
    println!(
        "ω_EB = {:.3} rad/s, Rayleigh rotary factor {rotary:.6}",
        omega_eb()
    );
    assert!(rotary < 1.0 && rotary > 0.999, "{rotary}");
    let reference = omega_eb() * rotary;
    let mut errors = Vec::new();
    for n in [8, 16] {
        let (chain, _) = planar_chain_mode(n, true);
        let (chain_no_rotary, _) = planar_chain_mode(n, false);
        let measured = measured_first_frequency(n);
        let error = measured / reference - 1.0;
        println!(
            "n = {n}: measured {measured:.4} rad/s, chain {chain:.4} (without the section's rotary inertia {chain_no_rotary:.4}), \
             EB·Rayleigh {reference:.4}; error {error:.3e}"
        );
        assert!(
            (measured / chain - 1.0).abs() < 1e-4,
            "{measured} vs {chain}"
        );
        errors.push(error);
    }
    // Second order: halving h divides the error by about 4; and below 0.5 % at n = 16.
    let ratio = errors[0] / errors[1];
    assert!(
        ratio > 3.5 && ratio < 4.5,
        "ratio {ratio}, errors {errors:?}"
    );
    assert!(errors[1].abs() < 5e-3, "{errors:?}");
}

/// Two free tube segments of 5 cm, centres at x = 0 and x = 0.05, joined by a beam
/// from x = 0.01 (on body 0) to x = 0.04 (on body 1) — ends off the centres, so the
/// offsets' r × F matter.
fn free_pair() -> Model {
    let h = 0.05;
    Model {
        rigid_bodies: vec![
            RigidBody {
                extra_mass: vec![segment_lump(V3::zeros(), h)],
                ..RigidBody::default()
            },
            RigidBody {
                extra_mass: vec![segment_lump(V3::new(h, 0.0, 0.0), h)],
                velocity: V3::new(0.01, 0.02, -0.03),
                angular_velocity: V3::new(0.5, -0.3, 0.8),
                ..RigidBody::default()
            },
        ],
        elements: vec![Element::Beam {
            bodies: [0, 1],
            ends: [V3::new(0.01, 0.0, 0.0), V3::new(0.04, 0.0, 0.0)],
            up: V3::new(0.0, 1.0, 1.0),
            section: tube(),
            part: None,
        }],
        ..Model::default()
    }
}

/// Σ m v and Σ (L + c × m v) (about the origin) of all bodies.
fn momenta(sim: &Simulation) -> (V3, V3) {
    let mut p = V3::zeros();
    let mut h = V3::zeros();
    for b in sim.bodies() {
        p += b.velocity * b.mass;
        h += b.angular_momentum + b.center.cross(&(b.velocity * b.mass));
    }
    (p, h)
}

/// What a free pair run for 50 ms at `safety` keeps: (K₀, the energies at the end,
/// max drift, max balance error, max internal energy, |Δp|/|p₀|, |ΔH|/|H₀|).
fn free_pair_run(safety: f64) -> (f64, solver::fe::energy::Energies, f64, f64, f64, f64, f64) {
    let mut model = free_pair();
    model.control.safety_factor = safety;
    let mut sim = Simulation::new(&model).unwrap();
    let (p0, h0) = momenta(&sim);
    let k0 = {
        let b = &sim.bodies()[1];
        b.kinetic_energy(&b.velocity, &b.angular_velocity)
    };
    let (mut drift, mut balance, mut strain) = (0.0f64, 0.0f64, 0.0f64);
    while sim.time() < 0.05 {
        sim.step().unwrap();
        let e = sim.energies();
        drift = drift.max(e.drift);
        balance = balance.max(e.balance_error);
        strain = strain.max(e.internal);
    }
    let (p, h) = momenta(&sim);
    (
        k0,
        sim.energies(),
        drift,
        balance,
        strain,
        (p - p0).norm() / p0.norm(),
        (h - h0).norm() / h0.norm(),
    )
}

#[test]
fn free_pair_keeps_its_energy_and_momenta() {
    // No loads: K + U = K₀. The residual R of the account is J, the velocity-jump
    // energy (docs/fe-engine.md §6: O((ω_max Δt)²/4) of the energy in the fastest
    // mode, bounded while stable), plus the drift, the integration error proper:
    // at least second order in Δt, so at most a quarter when the step is halved
    // (measured: 4.1e-5 → 4.1e-6). Bounds: drift < 1e-3 at the default step and
    // falling at least as Δt² (ratio > 3.5); the balance
    // error below (0.9·2)²/4 · (ω_max/ω_bound)² = 0.81/1.73² = 0.27 (the measured
    // ratio of the bound to the exact ω_max in the stable-step test).
    // Momentum: the beam's forces are equal and opposite and its wrench has zero
    // moment about the origin (beam.rs), so Σ m v and, with central differences,
    // H = Σ (L + c_{n+1} × m v_{n+½}) are conserved to round-off.
    let mut drifts = Vec::new();
    for safety in [0.9, 0.45] {
        let (k0, e, drift, balance, strain, dp, dh) = free_pair_run(safety);
        println!(
            "safety {safety}: K₀ = {k0:.6e} J; at t = {:.4e} s K = {:.6e}, U = {:.6e} (max {strain:.3e}); \
             max balance error {balance:.3e}, max drift {drift:.3e}; |Δp|/|p₀| = {dp:.1e}, |ΔH|/|H₀| = {dh:.1e}",
            e.time, e.kinetic, e.internal
        );
        assert!(strain > 0.1 * k0, "the beam is deformed: {strain} vs {k0}");
        assert!(balance < 0.27, "{balance}");
        assert!((e.kinetic + e.internal - k0).abs() <= balance * k0.max(strain) * 1.0001);
        assert!(dp < 1e-12, "{dp}");
        assert!(dh < 1e-12, "{dh}");
        drifts.push(drift);
    }
    assert!(drifts[0] < 1e-3, "{drifts:?}");
    let ratio = drifts[0] / drifts[1];
    assert!(ratio > 3.5, "{drifts:?}");
}

#[test]
fn stable_step_bound_is_below_the_exact_limit_and_runs_are_stable() {
    // The free pair at rest: the exact highest frequency from the eigenvalues of
    // M^(−½) Tᵀ K T M^(−½), with K the textbook element stiffness at the end points,
    // T the rigid map from each body's (δc, δφ) to its end (δc + δφ × r, δφ) and M
    // the bodies' masses and (diagonal) inertias. The engine's step (before the
    // safety factor) must not exceed 2/ω_max.
    let h = 0.05;
    let mut model = free_pair();
    for b in &mut model.rigid_bodies {
        b.velocity = V3::zeros();
        b.angular_velocity = V3::zeros();
    }
    let mut sim = Simulation::new(&model).unwrap();
    let (dt, limiting) = sim.stable_dt().unwrap();
    assert_eq!(limiting, Some("elements[0] (beam)"));
    // the section's small-motion stiffness (Przemieniecki), itself checked against the
    // element's own finite-difference tangent in `fe::elements::beam`'s tests
    let k = tube().section().linear_stiffness(0.03);
    let offsets = [V3::new(0.01, 0.0, 0.0), V3::new(0.04 - h, 0.0, 0.0)];
    let mut t = DMatrix::<f64>::zeros(12, 12);
    for (e, r) in offsets.iter().enumerate() {
        let o = 6 * e;
        for i in 0..6 {
            t[(o + i, o + i)] = 1.0;
        }
        // δx_end = δc + δφ × r = δc − [r]× δφ.
        let cross = nalgebra::Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0);
        for i in 0..3 {
            for j in 0..3 {
                t[(o + i, o + 3 + j)] = -cross[(i, j)];
            }
        }
    }
    let (m, ix, it) = segment(h);
    let mass = [m, m, m, ix, it, it];
    let kb = t.transpose() * k * t;
    let a = DMatrix::from_fn(12, 12, |i, j| {
        kb[(i, j)] / (mass[i % 6] * mass[j % 6]).sqrt()
    });
    let omega_max = a.symmetric_eigenvalues().max().sqrt();
    println!(
        "two bodies: engine bound Δt = {dt:.4e} s, exact 2/ω_max = {:.4e} s (ratio {:.3})",
        2.0 / omega_max,
        2.0 / omega_max / dt
    );
    assert!(dt <= 2.0 / omega_max, "{dt} vs {}", 2.0 / omega_max);
    // Not needlessly small either: within a factor 3 of the limit.
    assert!(dt > 2.0 / omega_max / 3.0);

    // A free chain of 8 slices (each inner slice on two beams) set moving every way,
    // at the default safety factor and at 1.0: bounded (the energy check would stop
    // a blow-up within a few steps) and balanced.
    for safety in [0.9, 1.0] {
        let mut model = cantilever(8, None);
        model.rigid_bodies[0].motion = Motion::Free;
        model.rigid_bodies[0].extra_mass = vec![segment_lump(V3::zeros(), 0.01)];
        model.control = Control {
            safety_factor: safety,
            ..Control::default()
        };
        for (k, b) in model.rigid_bodies.iter_mut().enumerate() {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            b.velocity = V3::new(0.01 * s, 0.02 * s, -0.01 * s);
            b.angular_velocity = V3::new(0.3 * s, -0.5 * s, 0.4 * s);
        }
        let mut sim = Simulation::new(&model).unwrap();
        let mut worst_jump: f64 = 0.0;
        for _ in 0..5000 {
            sim.step().unwrap();
            worst_jump = worst_jump.max(sim.energies().step_jump);
        }
        let e = sim.energies();
        println!(
            "free chain at safety {safety}: step {:.3e} s, max step jump {worst_jump:.3e}, drift {:.3e}",
            sim.last_dt(),
            e.drift
        );
        assert!(worst_jump < 0.81, "{worst_jump}");
        assert!(e.drift < 1e-5, "{}", e.drift);
    }
}

/// The deck of docs/fe-engine.md §2 that has a beam: it loads, runs, and writes back
/// to the same model.
#[test]
fn the_documented_beam_deck_loads_runs_and_round_trips() {
    let doc = std::fs::read_to_string(format!(
        "{}/../docs/fe-engine.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let at = doc
        .find("a fixed clamp and two slices")
        .expect("the beam deck in the docs");
    let start = doc[..at].rfind("```json\n").unwrap() + "```json\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let model = deck::from_str("docs/fe-engine.md", &doc[start..end]).unwrap();
    assert_eq!(
        deck::from_str("again", &deck::to_string(&model)).unwrap(),
        model
    );
    let copy = format!("{}/tests/decks/beam_pair.json", env!("CARGO_MANIFEST_DIR"));
    assert_eq!(
        deck::load(copy).unwrap(),
        model,
        "the deck tests' copy is the documented deck"
    );
    let mut sim = Simulation::new(&model).unwrap();
    sim.run().unwrap();
    let row = sim.history().rows.last().unwrap();
    let columns = &sim.history().columns;
    assert!(
        columns.iter().any(|c| c == "element1.energy"),
        "{columns:?}"
    );
    assert!(row.iter().all(|v| v.is_finite()));
    assert!(sim.beam(1).unwrap().energy > 0.0);
}

#[test]
fn beam_deck_errors_name_the_field() {
    // A point mass first, so the beam is elements[1].
    let valid = || -> Model {
        let mut m = free_pair();
        m.nodes = vec![Node::at(0.0, 0.0, 0.0)];
        m.elements
            .insert(0, Element::PointMass { node: 0, mass: 0.1 });
        m
    };
    deck::validate(&valid()).unwrap();
    type Spoil = fn(&mut Element);
    let cases: [(Spoil, &str, &str); 9] = [
        (
            |e| set_bodies(e, [0, 2]),
            "elements[1].bodies[1]",
            "rigid body 2 does not exist",
        ),
        (
            |e| set_bodies(e, [1, 1]),
            "elements[1].bodies[1]",
            "same body",
        ),
        (
            |e| set_ends(e, [V3::new(0.01, 0.0, 0.0); 2]),
            "elements[1].ends[1]",
            "zero length",
        ),
        (
            |e| set_up(e, V3::new(-2.0, 0.0, 0.0)),
            "elements[1].up",
            "parallel to the beam",
        ),
        (
            |e| set_up(e, V3::zeros()),
            "elements[1].up",
            "zero or parallel",
        ),
        (
            |e| {
                set_section(
                    e,
                    BeamSectionDef::Tube {
                        outer_diameter: 0.013,
                        wall: 0.007,
                        young: YOUNG,
                        poisson: POISSON,
                    },
                )
            },
            "elements[1].section.tube.wall",
            "thicker than the radius",
        ),
        (
            |e| {
                set_section(
                    e,
                    BeamSectionDef::Tube {
                        outer_diameter: 0.013,
                        wall: 0.002,
                        young: -1.0,
                        poisson: POISSON,
                    },
                )
            },
            "elements[1].section.tube.young",
            "must be positive",
        ),
        (
            |e| set_section(e, explicit(|s| s.1 = 0.0)),
            "elements[1].section.explicit.shear_modulus",
            "must be positive",
        ),
        (
            |e| set_section(e, explicit(|s| s.3[1] = f64::NAN)),
            "elements[1].section.explicit.second_moments[1]",
            "must be positive",
        ),
    ];
    for (spoil, path, message) in cases {
        let mut model = valid();
        spoil(&mut model.elements[1]);
        match deck::validate(&model) {
            Err(DeckError::Invalid {
                path: p,
                message: m,
            }) => {
                assert_eq!(p, path);
                assert!(m.contains(message), "{p}: {m}");
            }
            other => panic!("{path}: expected an error, got {other:?}"),
        }
        // The simulation refuses it with the same error.
        assert!(Simulation::new(&model).is_err());
    }
    // An unknown field in a section is a JSON error with its line.
    let text = deck::to_string(&valid()).replace("\"wall\"", "\"wal\"");
    match deck::from_str("deck.json", &text) {
        Err(DeckError::Json { message, .. }) => assert!(message.contains("wal"), "{message}"),
        other => panic!("{other:?}"),
    }
}

/// E, G, A, [I₂, I₃], J.
type SectionValues = (f64, f64, f64, [f64; 2], f64);

/// The bone's section values, spoiled by `f`, as an explicit section.
fn explicit(f: fn(&mut SectionValues)) -> BeamSectionDef {
    let i = second_moment();
    let mut s = (YOUNG, YOUNG / 2.6, area(), [i, i], 2.0 * i);
    f(&mut s);
    BeamSectionDef::Explicit {
        young: s.0,
        shear_modulus: s.1,
        area: s.2,
        second_moments: s.3,
        torsion: s.4,
    }
}
fn set_bodies(e: &mut Element, v: [usize; 2]) {
    if let Element::Beam { bodies, .. } = e {
        *bodies = v;
    }
}
fn set_ends(e: &mut Element, v: [V3; 2]) {
    if let Element::Beam { ends, .. } = e {
        *ends = v;
    }
}
fn set_up(e: &mut Element, v: V3) {
    if let Element::Beam { up, .. } = e {
        *up = v;
    }
}
fn set_section(e: &mut Element, v: BeamSectionDef) {
    if let Element::Beam { section, .. } = e {
        *section = v;
    }
}
