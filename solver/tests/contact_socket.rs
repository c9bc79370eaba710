//! A cylinder (the journal) turning in a cylindrical socket, both faceted rigid
//! surfaces: a free journal is pressed sideways into a fixed socket by a side load
//! while a constant moment turns it about its axis, through a frictionless
//! penalty layer. Checked against closed-form values, each derived where it is used:
//!
//! 1. the journal's axis stays parallel to the socket's and its centre within the
//!    clearance + the layer's penetration under the side load + the facets' chord
//!    errors of the socket axis;
//! 2. frictionless: the turning is not resisted, Δω = M T / I within the
//!    "cogging" of the facets (both directions);
//! 3. the penetration stays below its derived value and the contact's bound, and
//!    the energy balance closes.
//!
//! Two further tests are `#[ignore]`d because the engine fails them today (see
//! their reasons): the contact must store exactly the work done on it (a
//! conservative, mirror-symmetric contact), and the stable step must bound the
//! collective contact mode of a rigid body held by many pairs.
//!
//! **Geometry.** Axis z. The socket: radius R_s = 12 mm, length 20 mm, N_s = 128
//! facets round × 2 along, nodes on the circle at angles (i + ½)·2π/N_s (so a
//! facet's middle is at the bottom, θ = 270°), facets facing the axis. The journal:
//! radius R_j = R_s − c (c = 0.05 mm clearance), length 16 mm (shorter than the
//! socket, so that its end rings never reach the socket's rims), N_j = 256 facets
//! round × 2 along (3 rings of 256 nodes), facets facing out, nodes at j·2π/N_j.
//! Its 0.1 kg and inertia (a solid cylinder: I_z = ½ m R_j², I_x = I_y =
//! m (3R_j² + L_j²)/12) come from `extra_mass`. The contact: the journal's nodes
//! against the socket's facets, `Penalty::Layer` E = 10 MPa, h = 2 mm (cartilage),
//! frictionless, undamped. The side load F = 30 N along −y at the journal's centre
//! of mass (a `BodyForce`, no tilting moment), ramped up smoothly over 20 ms; the
//! journal starts touching the bottom facet, turning at ω₀ = ±50 rad/s, with a
//! constant moment M = ±2·10⁻⁴ N m about z.

mod contact_models;

use std::f64::consts::{PI, TAU};

use contact_models::contact;
use nalgebra::Vector3;
use solver::fe::curve::Curve;
use solver::fe::model::{
    Control, Load, MassLump, Model, Motion, Node, Penalty, RigidBody, Surface,
};
use solver::fe::Simulation;

type V3 = Vector3<f64>;

const R_S: f64 = 12e-3;
const L_S: f64 = 20e-3;
const N_S: usize = 128;
const NZ_S: usize = 2;
const CLEARANCE: f64 = 50e-6;
const R_J: f64 = R_S - CLEARANCE;
const L_J: f64 = 16e-3;
const N_J: usize = 256;
const NZ_J: usize = 2;
const MASS: f64 = 0.1;
const YOUNG: f64 = 10e6;
const LAYER: f64 = 2e-3;
const SIDE_LOAD: f64 = 30.0;
const RAMP: f64 = 0.02;
const OMEGA0: f64 = 50.0;
const MOMENT: f64 = 2e-4;
const T_END: f64 = 0.3;
/// Samples of the run: every millisecond.
const SAMPLE: f64 = 1e-3;
/// The step. The engine's own estimate bounds the contact's modes (the last
/// test), not the rate at which nodes pass over facets, which sets the accuracy
/// of the spin-up. What must be resolved:
/// the collective contact mode of the loaded journal, ω_c = √(K(α + sin α cos α)/m)
/// ≈ 3.6e3 rad/s (`contact_stiffness`; 2/ω_c = 0.55 ms), and the rate at which the
/// journal's nodes pass over the socket's facets, |ω| N_j ≤ 59 · 256 ≈ 1.5e4 rad/s.
/// 20 µs makes both ω Δt ≤ 0.3 (0.07 and 0.3); halving it moved the measured
/// eccentricities, penetrations and Δω by less than 5 % of their margins.
const DT_MAX: f64 = 2e-5;

/// How far a faceted circle of radius r with n facets lies inside the circle:
/// its facets' middles are at r cos(π/n).
fn chord(r: f64, n: usize) -> f64 {
    r * (1.0 - (PI / n as f64).cos())
}

/// The journal's layer stiffness per radian of its circumference [N/m per rad].
/// The layer rule gives node i k_i = E A_i/h with A_i its share of the journal's
/// facet area; the facets (chords 2R_j sin(π/N_j) × L_j) add up to
/// A = N_j 2R_j sin(π/N_j) L_j, spread evenly round the 2π.
fn arc_stiffness() -> f64 {
    YOUNG * N_J as f64 * 2.0 * R_J * (PI / N_J as f64).sin() * L_J / (LAYER * TAU)
}

/// Half-angle α of the contact arc of a journal at eccentricity e in a smooth
/// socket of clearance c (e > c): the penetration at angle θ from the load
/// direction is d(θ) = e cos θ − c (to first order in e/R), positive for |θ| < α,
/// cos α = c/e.
fn arc(e: f64, c: f64) -> f64 {
    (c / e).clamp(-1.0, 1.0).acos()
}

/// The side load a smooth socket of clearance c carries at eccentricity e:
/// integrating the layer's pressure over the arc,
/// F = K ∫_{−α}^{α} (e cos θ − c) cos θ dθ = K e (α − sin α cos α)
/// (using c = e cos α), K = `arc_stiffness`. (c = 0: F = K e π/2.)
fn side_load(e: f64, c: f64) -> f64 {
    if e <= c {
        return 0.0;
    }
    let a = arc(e, c);
    arc_stiffness() * e * (a - a.sin() * a.cos())
}

/// The eccentricity at which a smooth socket of clearance c carries `f`
/// (F(e) increases with e: bisection).
fn eccentricity(f: f64, c: f64) -> f64 {
    let (mut lo, mut hi) = (c, c + f / arc_stiffness());
    while side_load(hi, c) < f {
        hi += f / arc_stiffness();
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if side_load(mid, c) < f {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Σ of the normal forces Σ k_i d_i = K ∫_{−α}^{α} (e cos θ − c) dθ
/// = 2K e (sin α − α cos α).
fn normal_sum(e: f64, c: f64) -> f64 {
    let a = arc(e, c);
    2.0 * arc_stiffness() * e * (a.sin() - a * a.cos())
}

/// dF/de = K(α + e dα/de − c sin α dα/de) = K(α + sin α cos α)
/// (dα/de = c/(e² sin α)): the contact's stiffness along the load.
fn contact_stiffness(e: f64, c: f64) -> f64 {
    let a = arc(e, c);
    arc_stiffness() * (a + a.sin() * a.cos())
}

/// The journal's inertia about its axis (a solid cylinder).
fn axial_inertia() -> f64 {
    0.5 * MASS * R_J * R_J
}

/// Adds a cylinder of nodes and quadrilateral facets about the z axis through
/// `center`: `n_theta` round (node i at angle (i + phase)·2π/n_theta) × `n_z`
/// along; facets counter-clockwise seen from outside (`inward` = false) or from
/// the axis. Returns the nodes.
#[allow(clippy::too_many_arguments)]
fn add_cylinder(
    model: &mut Model,
    name: &str,
    center: V3,
    radius: f64,
    length: f64,
    n_theta: usize,
    n_z: usize,
    phase: f64,
    inward: bool,
) -> Vec<usize> {
    let first = model.nodes.len();
    for j in 0..=n_z {
        let z = center.z - 0.5 * length + length * j as f64 / n_z as f64;
        for i in 0..n_theta {
            let t = TAU * (i as f64 + phase) / n_theta as f64;
            model.nodes.push(Node::at(
                center.x + radius * t.cos(),
                center.y + radius * t.sin(),
                z,
            ));
        }
    }
    let id = |i: usize, j: usize| first + j * n_theta + i % n_theta;
    let mut facets = Vec::with_capacity(n_theta * n_z);
    for j in 0..n_z {
        for i in 0..n_theta {
            // Round (e_θ) then along (e_z): e_θ × e_z = e_r, the outward normal.
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            facets.push(if inward {
                vec![a, d, c, b]
            } else {
                vec![a, b, c, d]
            });
        }
    }
    model.surfaces.push(Surface {
        name: name.into(),
        facets,
        ..Surface::default()
    });
    (first..model.nodes.len()).collect()
}

/// Where the journal starts: touching the bottom facet's middle, which is
/// chord(R_s, N_s) nearer the axis than R_s: centre at y = −(c − chord_s), no load.
fn start_offset() -> f64 {
    CLEARANCE - chord(R_S, N_S)
}

/// The model, turning in direction `sign` (±1): body 0 the socket, body 1 the journal.
fn socket_model(sign: f64, dt_max: f64) -> Model {
    let mut model = Model::default();
    let socket = add_cylinder(
        &mut model,
        "socket",
        V3::zeros(),
        R_S,
        L_S,
        N_S,
        NZ_S,
        0.5,
        true,
    );
    model.rigid_bodies.push(RigidBody {
        name: "socket".into(),
        nodes: socket,
        motion: Motion::Fixed,
        ..RigidBody::default()
    });
    let c0 = V3::new(0.0, -start_offset(), 0.0);
    let journal = add_cylinder(&mut model, "journal", c0, R_J, L_J, N_J, NZ_J, 0.0, false);
    let i_z = axial_inertia();
    let i_xy = MASS * (3.0 * R_J * R_J + L_J * L_J) / 12.0;
    model.rigid_bodies.push(RigidBody {
        name: "journal".into(),
        nodes: journal,
        extra_mass: vec![MassLump {
            mass: MASS,
            center: c0,
            inertia: [[i_xy, 0.0, 0.0], [0.0, i_xy, 0.0], [0.0, 0.0, i_z]],
        }],
        angular_velocity: V3::new(0.0, 0.0, sign * OMEGA0),
        ..RigidBody::default()
    });
    let mut c = contact("socket", "journal");
    c.name = "journal in socket".into();
    c.penalty = Penalty::Layer {
        young: YOUNG,
        thickness: LAYER,
    };
    model.contacts.push(c);
    // F(t) = F (1 − cos(π t/t_r))/2 up to t_r, then F (80 table segments): no
    // jump in the load or its rate, so the contact takes it up quasi-statically
    // (the residual vibration is estimated at the band check).
    let ramp: Vec<[f64; 2]> = (0..=80)
        .map(|k| {
            let s = k as f64 / 80.0;
            [s * RAMP, 0.5 * (1.0 - (PI * s).cos())]
        })
        .collect();
    model.loads.push(Load::BodyForce {
        body: 1,
        force: V3::new(0.0, -SIDE_LOAD, 0.0),
        point: None,
        curve: Some(Curve::table(ramp)),
    });
    model.loads.push(Load::BodyMoment {
        body: 1,
        moment: V3::new(0.0, 0.0, sign * MOMENT),
        curve: None,
    });
    model.control = Control {
        dt_max: Some(dt_max),
        ..Control::default()
    };
    model
}

/// What a run measured.
struct Outcome {
    sim: Simulation,
    /// Distances of the journal's axis from the socket's at its two ends
    /// (z = ±L_j/2), smallest and largest over the samples after the ramp, and
    /// largest over the whole run [m].
    end_min: f64,
    end_max: f64,
    end_max_all: f64,
    /// Largest |a × z| of the journal's axis a.
    tilt: f64,
    /// Deepest penetration, over the whole run and its smallest value after the ramp.
    penetration: f64,
    penetration_after: f64,
    /// Largest energy-balance error and drift over the samples.
    balance: f64,
    drift: f64,
}

fn run(sign: f64) -> Outcome {
    run_at(sign, DT_MAX)
}

fn run_at(sign: f64, dt_max: f64) -> Outcome {
    let mut sim = Simulation::new(&socket_model(sign, dt_max)).unwrap();
    let (mut end_min, mut end_max, mut end_max_all) = (f64::INFINITY, 0.0f64, 0.0f64);
    let (mut tilt, mut penetration, mut penetration_after) = (0.0f64, 0.0f64, f64::INFINITY);
    let (mut balance, mut drift) = (0.0f64, 0.0f64);
    let samples = (T_END / SAMPLE).round() as usize;
    for k in 1..=samples {
        let t = k as f64 * SAMPLE;
        sim.advance(t).unwrap();
        let r = sim.contact_report(0).unwrap();
        let b = sim.body(1).unwrap();
        let axis = b.orientation * V3::z();
        for end in [-0.5 * L_J, 0.5 * L_J] {
            let d = (b.center + axis * end).xy().norm();
            end_max_all = end_max_all.max(d);
            if t >= RAMP {
                end_min = end_min.min(d);
                end_max = end_max.max(d);
            }
        }
        tilt = tilt.max(axis.xy().norm());
        penetration = penetration.max(r.max_penetration);
        if t >= RAMP {
            penetration_after = penetration_after.min(r.max_penetration);
        }
        let e = sim.energies();
        balance = balance.max(e.balance_error);
        drift = drift.max(e.drift);
    }
    Outcome {
        sim,
        end_min,
        end_max,
        end_max_all,
        tilt,
        penetration,
        penetration_after,
        balance,
        drift,
    }
}

/// Check 2 for one direction: the spin-up Δω = ω(T) − ω₀ against M T/I.
///
/// Frictionless, the contact forces are normal to the socket's facets, which face
/// its axis; they still have a moment about the journal's axis (a facet's normal
/// passes through the socket axis only at its middle; the journal is off-centre),
/// but it derives from the penalty energy: at quasi-static equilibrium it is
/// M_c(θ) = −dV/dθ, V = U_contact − W_side load minimised over the centre's
/// position, a function of the turning angle θ only ("cogging"). A smooth socket
/// would make V independent of θ; the faceted one lies between its inscribed
/// circle (clearance c − chord_s) and its circle (clearance c), so V stays
/// between the two smooth sockets' values, which differ by
/// ΔV ≤ chord_s · ΣN (∂V/∂c = −Σ k_i d_i = −ΣN, `normal_sum`). Then, integrating
/// by parts with dt = dθ/ω, |∫ M_c dt| = |∫ V′/ω dθ| ≤ 2ΔV/|ω|_min for a |ω|
/// that only grows (from |ω₀|), so |I Δω − M T| ≤ 2ΔV/|ω₀|. Here ΔV ≈ 3.6 µm ×
/// 32 N = 1.2e-4 J: |Δω − M T/I| ≤ 0.66 rad/s against M T/I = 8.4 rad/s, the
/// effect over T = 0.3 s of a steady moment of 1.6e-5 N m: friction would show
/// from μ ≈ 4e-5 (its moment is μ ΣN R_j); μ = 1e-3 would resist with 3.9e-4 N m,
/// twice M, and stop the spin-up. (Measured: Δω falls short of M T/I by 0.005
/// rad/s either way. Before the gap was taken along the line from the closest
/// point, a node in the wedge behind an edge kept the facet it came from, and
/// that non-conservative penalty drove the turning: 0.44 rad/s over.)
fn check_spin_up(o: &Outcome, sign: f64) {
    let b = o.sim.body(1).unwrap();
    // ω is the half-step value at T − Δt/2.
    let t = o.sim.time() - 0.5 * o.sim.last_dt();
    let i_z = axial_inertia();
    let expected = sign * MOMENT * t / i_z;
    let spin_up = b.angular_velocity.z - sign * OMEGA0;
    let e_hi = eccentricity(SIDE_LOAD, CLEARANCE);
    let cogging = chord(R_S, N_S) * normal_sum(e_hi, CLEARANCE);
    let tolerance = 2.0 * cogging / (i_z * OMEGA0);
    eprintln!(
        "direction {sign}: Δω = {spin_up:.5} rad/s, M T/I = {expected:.5} rad/s, \
         difference {:.3e} (tolerance {tolerance:.3e}); ω_xy = {:.2e} rad/s",
        spin_up - expected,
        b.angular_velocity.xy().norm()
    );
    assert!(
        (spin_up - expected).abs() <= tolerance,
        "Δω = {spin_up} rad/s against M T/I = {expected} rad/s ± {tolerance}"
    );
}

#[test]
fn a_journal_turning_in_its_socket_keeps_its_axis_within_the_bound() {
    let o = run(1.0);
    let c = CLEARANCE;
    // The chord errors: chord_s = R_s(1 − cos(π/N_s)) = 3.61 µm, chord_j = 0.90 µm.
    let chord_s = chord(R_S, N_S);
    let chord_j = chord(R_J, N_J);
    // The eccentricity a smooth socket of clearance c needs to carry F = 30 N with
    // the layer: K = E R_j L_j/h = 9.56e5 N/m per rad, F = K e (α − sin α cos α),
    // cos α = c/e: e = 79.1 µm, α = 50.8°; the penetration p_F = e − c = 29.1 µm.
    let e_hi = eccentricity(SIDE_LOAD, c);
    let p_f = e_hi - c;
    // The faceted socket lies between its inscribed circle R_s cos(π/N_s) and its
    // circle R_s: its penetrations are those of a smooth socket with a clearance
    // between c − chord_s and c, so the journal sits between e(F, c − chord_s) =
    // 75.0 µm and e(F, c) = 79.1 µm.
    let e_lo = eccentricity(SIDE_LOAD, c - chord_s);
    eprintln!(
        "e(F, c) = {e_hi:.4e}, e(F, c − chord_s) = {e_lo:.4e}, p_F = {p_f:.4e}, \
         chord_s = {chord_s:.3e}, chord_j = {chord_j:.3e}, K = {:.4e}, ΣN = {:.4e}",
        arc_stiffness(),
        normal_sum(e_hi, c)
    );
    eprintln!(
        "axis ends from the socket axis: {:.4e} .. {:.4e} after the ramp, {:.4e} at most; \
         tilt {:.2e}; penetration {:.4e} at most, {:.4e} at least after the ramp; \
         balance {:.2e}, drift {:.2e}; {} steps",
        o.end_min,
        o.end_max,
        o.end_max_all,
        o.tilt,
        o.penetration,
        o.penetration_after,
        o.balance,
        o.drift,
        o.sim.steps()
    );

    // 1. The bound: clearance + penetration + chord errors. The journal's nodes
    // stay inside the faceted socket up to their penetration p, and the socket
    // lies within the circle R_s, so a node of the journal is at most
    // R_s + p/cos(2π/N_s) from the axis (a penetration is measured along a
    // facet's normal, at most 2π/N_s off the direction out of the socket). The
    // node nearest the direction of the axis's offset is at most π/N_j off it, so
    // the axis is at most R_s + p/cos(2π/N_s) − R_j cos(π/N_j)
    // = c + p/cos(2π/N_s) + chord_j from the socket's, at every cross-section,
    // its ends included. With the deepest penetration of the run this holds
    // exactly; with the derived one, p ≤ p_F + chord_s (+ chord_j of allowance,
    // check 3), it gives the a-priori bound c + (p_F + chord_s + chord_j)/cos(2π/N_s)
    // + chord_j = 84.6 µm, and (each end within it) the axis within
    // 2·84.6 µm/L_j = 1.1e-2 rad of parallel. Under load the axis is at least
    // c − chord_s from the socket's: nearer, no node would reach the socket's
    // facets (they are at least R_s cos(π/N_s) from the axis).
    let slant = (TAU / N_S as f64).cos();
    let measured = c + o.penetration / slant + chord_j;
    let bound = c + (p_f + chord_s + chord_j) / slant + chord_j;
    assert!(o.end_max_all <= measured, "{} > {measured}", o.end_max_all);
    assert!(o.end_max_all <= bound, "{} > {bound}", o.end_max_all);
    assert!(o.end_min >= c - chord_s, "{} < c − chord_s", o.end_min);
    assert!(o.tilt <= 2.0 * bound / L_J, "tilt {}", o.tilt);
    // The side load passes through the centre of mass and the moment is along the
    // axis: nothing tilts the journal, which stays parallel to round-off and the
    // rocking the facets excite (measured 2e-6 rad); 1e-4 rad is 50× that.
    assert!(o.tilt <= 1e-4, "tilt {}", o.tilt);
    // The sharper band, once the load is on: [e(F, c − chord_s), e(F, c)] widened
    // by chord_j each way, the allowance for the journal's nodes sampling its
    // circle and for what the first-order band leaves out: the O(e²/R) term of
    // the penetration (e²/(2R_j) = 0.26 µm), the facet normals' tilt from the
    // radial direction (≤ π/N_s: 3e-4 of the load) and the vibration the smooth
    // ramp leaves (2π²/(ω_c t_r)² ≈ 4e-3 of the 33 µm the journal moves: 0.1 µm).
    assert!(
        o.end_min >= e_lo - chord_j && o.end_max <= e_hi + chord_j,
        "axis ends at {} .. {} outside [{}, {}]",
        o.end_min,
        o.end_max,
        e_lo - chord_j,
        e_hi + chord_j
    );

    // 2. Frictionless: the moment spins the journal up at M/I (derivation at
    // `check_spin_up`).
    check_spin_up(&o, 1.0);

    // 3. The penetration. The deepest node is at the bottom, over the bottom
    // facet's middle (chord_s nearer the axis than R_s): p = e − c + chord_s, so
    // p ∈ [e_lo − c + chord_s, e_hi − c + chord_s] = [28.6, 32.7] µm, less by up
    // to chord_j when the journal's nearest node is π/N_j off the bottom
    // (R_j(1 − cos(π/N_j)) = chord_j), each end with chord_j of allowance more as
    // for the band. It is far inside the contact's bound (today a quarter of the
    // shortest facet edge, the journal's 2R_j sin(π/N_j) = 0.293 mm: 73 µm).
    let bound_p = o.sim.contact_bound(0).unwrap();
    assert!(
        o.penetration <= p_f + chord_s + chord_j,
        "{}",
        o.penetration
    );
    assert!(o.penetration < bound_p);
    assert!(
        o.penetration_after >= e_lo - c + chord_s - 2.0 * chord_j,
        "{}",
        o.penetration_after
    );
    // The energy balance: the run is conservative but for round-off (no damping,
    // no friction), so the drift (the integration error proper) is at round-off
    // level (measured 1e-13); the balance error adds the velocity-jump energy,
    // ≤ (ω Δt)²/4 ≈ 0.02 of the energy in the fastest modes, of which only the
    // contact's vibration (≪ its 3.9e-4 J) oscillates, against a scale of ≥ 9e-3 J
    // (the spin): ≤ 1e-3.
    assert!(o.drift < 1e-9, "drift {}", o.drift);
    assert!(o.balance < 1e-3, "balance error {}", o.balance);
}

#[test]
fn frictionless_turning_the_other_way_is_not_resisted_either() {
    // The same model turning at −50 rad/s under −M: the mirror image (x → −x maps
    // the socket's and the journal's nodes onto themselves), so the same bound.
    let o = run(-1.0);
    check_spin_up(&o, -1.0);
}

#[test]
fn the_penalty_contact_stores_the_work_done_on_it_and_favours_no_direction() {
    // A frictionless, undamped penalty contact is elastic: its force is −∇(½ k p²)
    // with p measured along the line from the closest point of the faceted
    // surface (a continuous, once differentiable function of the node's position,
    // across edges too). So the work done on it (the energy account's `contact`)
    // is the energy it stores, Σ ½ k p² (the report's `energy`), up to the
    // integration error, and the model being its own mirror image (x → −x maps a
    // run at +ω₀, +M onto the one at −ω₀, −M), the two spin-ups are opposite to
    // round-off (1e-4 of M T/I allows for its amplification over the run).
    //
    // The integration error is that of the cogging: each node passes N_s = 128
    // facets per turn, a ripple of the stored energy at ω N_s = 6400 rad/s, which
    // the 20 µs step samples at 0.13 rad per step. Central differences are second
    // order: halving the step divides the mismatch by about 4 (at least 2.5 here,
    // allowing for the ripple's higher harmonics). Measured: 1.08 % of the stored
    // energy at 20 µs, 0.36 % at 10 µs.
    let mut spin_up = [0.0; 2];
    let mut mismatch = [0.0; 2];
    for (k, (sign, dt)) in [(1.0, DT_MAX), (-1.0, DT_MAX), (1.0, 0.5 * DT_MAX)]
        .into_iter()
        .enumerate()
    {
        let mut o = run_at(sign, dt);
        let stored = o.sim.contact_report(0).unwrap().energy;
        let time = o.sim.time();
        if k < 2 {
            spin_up[k] = o.sim.body(1).unwrap().angular_velocity.z - sign * OMEGA0;
        }
        // The energies of t_n are closed by the step from t_n.
        o.sim.step().unwrap();
        let e = o.sim.energies();
        assert!((e.time - time).abs() < 1e-12, "{} vs {time}", e.time);
        let m = (stored - e.contact).abs() / stored;
        if k == 0 {
            mismatch[0] = m;
        } else if k == 2 {
            mismatch[1] = m;
        }
    }
    eprintln!("mismatch at Δt and Δt/2: {mismatch:?}; spin-ups {spin_up:?} rad/s");
    assert!(
        mismatch[1] <= mismatch[0] / 2.5,
        "the work done on the contact and its energy differ by {mismatch:?} of it at Δt, Δt/2: not integration error"
    );
    let scale = MOMENT * T_END / axial_inertia();
    assert!(
        (spin_up[0] + spin_up[1]).abs() <= 1e-4 * scale,
        "spin-ups {spin_up:?} are not opposite"
    );
}

#[test]
fn the_stable_step_bounds_the_contact_mode_of_the_loaded_journal() {
    // Loaded (after the ramp), the journal on its layer is a mass on a spring
    // along the load: k = dF/de = K(α + sin α cos α) = 1.3e6 N/m at e(F, c),
    // ω_c = √(k/m) ≈ 3.6e3 rad/s. The highest frequency of the whole model is at
    // least this one (a Rayleigh quotient), so a stable step is at most 2/ω_c =
    // 0.55 ms. The engine bounds the ~360 pairs in contact on the same body
    // together (ω² ≤ Σ k_i gᵢᵀM⁻¹gᵢ, as `forces/joint.rs` sums its penalty
    // pairs); pair by pair it estimated 5.7 ms, and at 0.9 of that the run stopped
    // at t = 10 ms with a node 0.076 mm inside the socket, past the bound.
    let mut sim = Simulation::new(&socket_model(1.0, DT_MAX)).unwrap();
    sim.advance(RAMP + 5e-3).unwrap();
    let e = eccentricity(SIDE_LOAD, CLEARANCE);
    let omega = (contact_stiffness(e, CLEARANCE) / MASS).sqrt();
    let (dt, limiting) = sim.stable_dt().unwrap();
    let limiting = limiting.map(str::to_owned);
    eprintln!(
        "stable step {dt:.3e} s ({limiting:?}); 2/ω_c = {:.3e} s",
        2.0 / omega
    );
    assert!(
        dt <= 2.0 / omega,
        "stable step {dt} s > 2/ω_c = {} s",
        2.0 / omega
    );
}
