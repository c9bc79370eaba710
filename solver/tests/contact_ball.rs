//! Penalty contact of a ball (the cubed-sphere mesh, `mesh::ball`) against
//! closed-form results: a frictionless elastic ball bouncing on a plane (the
//! energy books and the rebound height), and Hertz's force–indentation law for a
//! ball pressed between two plates (with the finite sphere's correction to
//! Hertz's half-space, from the exact linear-elastic solution of the sphere).
//! Each test states the value it compares with and where it comes from.

mod contact_models;

use std::f64::consts::PI;

use contact_models::{add_mesh, add_plane, contact, rubber, G};
use nalgebra::Vector3;
use solver::fe::curve::Curve;
use solver::fe::elements::hex8::{Hex8, FACES};
use solver::fe::mesh::{ball, element_nodes, node_index};
use solver::fe::model::{
    Control, Element, ForceLaw, Load, MassLump, Material, Model, Motion, Node, Penalty,
};
use solver::fe::Simulation;

type V3 = Vector3<f64>;

/// The bulk modulus K = E/(3(1 − 2ν)) [Pa].
fn bulk_modulus(young: f64, poisson: f64) -> f64 {
    young / (3.0 * (1.0 - 2.0 * poisson))
}

/// The area of a quadrilateral as its four triangles about the centroid (the
/// engine's facet area).
fn quad_area(c: [V3; 4]) -> f64 {
    let m = (c[0] + c[1] + c[2] + c[3]) * 0.25;
    (0..4)
        .map(|i| 0.5 * (c[(i + 1) % 4] - c[i]).cross(&(m - c[i])).norm())
        .sum()
}

/// The largest K A²/V over the faces of `hexes` whose four corners lie on the
/// sphere (`center`, `radius`): an upper bound on the segment stiffness (before
/// the scale factor) of any surface node of the ball.
fn largest_surface_segment_stiffness(
    nodes: &[V3],
    hexes: &[[usize; 8]],
    center: V3,
    radius: f64,
    bulk: f64,
) -> f64 {
    let on_sphere = |n: usize| ((nodes[n] - center).norm() - radius).abs() < 1e-9 * radius;
    let mut largest: f64 = 0.0;
    for h in hexes {
        let volume = Hex8::new(&element_nodes(nodes, h)).unwrap().volume();
        for f in FACES {
            let face = f.map(|i| h[i]);
            if face.iter().all(|&n| on_sphere(n)) {
                let area = quad_area(face.map(|n| nodes[n]));
                largest = largest.max(bulk * area * area / volume);
            }
        }
    }
    largest
}

#[test]
fn a_frictionless_ball_bounces_back_to_its_drop_height_less_what_it_keeps() {
    // A rubber ball (R = 10 mm, E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³; 10³ hexahedra,
    // 4.14 g) falls 5 mm under gravity onto a fixed plane, frictionless, no contact
    // damping, and flies back up. Impact at v = √(2 g h₀) = 0.31 m/s; Hertz's
    // contact time 2.87 (m²/(R E*² v))^(1/5) ≈ 3.9 ms (4.3 ms measured, the
    // penalty springs in series), about 3.5 periods of the ball's lowest mode (the
    // n = 2 spheroidal mode, ωR/c_s ≈ 2.6: 1.2 ms), so some energy stays in
    // vibration.
    //
    // The step is fixed (`dt_override`) at 0.8 of the stable step at rest, and
    // checked to stay below 0.9 of the stable step (the default safety) all along.
    let radius = 0.01;
    let drop = 0.005;
    let (young, poisson) = (1e6, 0.3);
    let scale = 2.0;
    let divisions = 10;
    let center = V3::new(0.0, 0.0, radius + drop);
    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.05);
    let (x, hexes) = ball(center, radius, divisions);
    let nodes = add_mesh(&mut model, "ball", &x, &hexes, rubber(young));
    let mut c = contact("floor", "ball");
    c.penalty = Penalty::Segment { scale };
    model.contacts.push(c);
    model.loads.push(Load::Gravity {
        acceleration: V3::new(0.0, 0.0, -G),
        start: 0.0,
    });
    model.control = Control {
        energy_error_threshold: None,
        ..Control::default()
    };
    let at_rest = Simulation::new(&model).unwrap().stable_dt().unwrap().0;
    let dt = 0.8 * at_rest;
    model.control.dt_override = Some(dt);
    let mut sim = Simulation::new(&model).unwrap();
    let bound = sim.contact_bound(0).unwrap();

    let mass: f64 = nodes.iter().map(|&n| sim.node_mass(n).unwrap()).sum();
    let centre_of_mass = |sim: &Simulation| -> (f64, f64) {
        let (mut z, mut v) = (0.0, 0.0);
        for &n in &nodes {
            let m = sim.node_mass(n).unwrap();
            z += m * sim.node_position(n).unwrap().z;
            v += m * sim.node_velocity(n).unwrap().z;
        }
        (z / mass, v / mass)
    };
    let z0 = centre_of_mass(&sim).0;
    let mgh = mass * G * drop;

    // The contact's switching error. The plane is z = 0, so a node penetrates by
    // p = −z, and while it is inside, the penalty force k p is linear in its
    // position: the trapezoidal work the engine books (energy.rs) is then exact.
    // Only the steps where a node crosses z = 0 are not: entering, from a gap g
    // to a depth p within one step (g + p = |Δz|), the books count ½ k p (g + p)
    // for a stored ½ k p², too much by ½ k p g ≤ k Δz²/8; leaving, the same with
    // the sign reversed. After the last node has left, what the books hold in
    // `contact` is this error alone: |E_contact| ≤ Σ_crossings k Δz²/8, with k at
    // most the scale times the largest K A²/V of the ball's faces (the plane is
    // rigid: the node's own value).
    let k_max = scale
        * largest_surface_segment_stiffness(
            &x,
            &hexes,
            center,
            radius,
            bulk_modulus(young, poisson),
        );
    let mut inside: Vec<bool> = nodes.iter().map(|_| false).collect();
    let mut switching_bound = 0.0;
    let mut crossings = 0;

    let mut max_penetration: f64 = 0.0;
    let mut max_drift: f64 = 0.0;
    let mut max_step_ratio: f64 = 0.0;
    let mut touched = false;
    let mut apex: Option<(f64, f64, f64, solver::fe::energy::Energies)> = None;
    let started = std::time::Instant::now();
    while sim.time() < 0.075 {
        for _ in 0..5 {
            let before: Vec<f64> = nodes
                .iter()
                .map(|&n| sim.node_position(n).unwrap().z)
                .collect();
            sim.step().unwrap();
            for (i, &n) in nodes.iter().enumerate() {
                let z = sim.node_position(n).unwrap().z;
                if (z < 0.0) != inside[i] {
                    inside[i] = z < 0.0;
                    crossings += 1;
                    switching_bound += k_max * (z - before[i]).powi(2) / 8.0;
                }
            }
        }
        max_step_ratio = max_step_ratio.max(dt / sim.stable_dt().unwrap().0);
        let report = sim.contact_report(0).unwrap();
        max_penetration = max_penetration.max(report.max_penetration);
        let e = sim.energies();
        max_drift = max_drift.max(e.drift);
        touched |= report.active > 0;
        let (z, v) = centre_of_mass(&sim);
        if touched && report.active == 0 && apex.is_none_or(|a| z > a.1) {
            apex = Some((sim.time(), z, v, e));
        }
    }
    let elapsed = started.elapsed();
    let (t_apex, z_apex, v_apex, e) = apex.expect("the ball left the floor");
    eprintln!(
        "bounce: {} steps of {dt:.3e} s in {elapsed:?}; mass {mass:.5e} kg, m g h0 = {mgh:.5e} J",
        sim.steps()
    );

    // 1. The energy books. At a constant step, central differences with
    // trapezoidal work conserve K − J exactly for translation (energy.rs), so the
    // drift is round-off: 7 000 steps of sums over 1 331 nodes, ~1e-16 each, stay
    // far below 1e-9 of the energy scale.
    assert!(
        max_step_ratio < 0.9,
        "dt / stable dt reached {max_step_ratio}"
    );
    assert!(max_drift < 1e-9, "drift {max_drift:e}");
    // The balance residual R = K + I + D + H + C − W is then J, the velocity-jump
    // energy of the last step.
    let residual = e.kinetic + e.internal + e.damping + e.hourglass + e.contact - e.external;
    eprintln!(
        "energy: max drift {max_drift:.2e}; at the apex R = {residual:.3e} J ({:.2e} of m g h0)",
        residual.abs() / mgh
    );

    // 2. The contact's net work after the bounce is its switching error alone.
    eprintln!(
        "contact: {crossings} crossings, E_contact after the bounce {:.3e} J, bound Σ k Δz²/8 = {switching_bound:.3e} J",
        e.contact
    );
    assert!(
        e.contact.abs() <= switching_bound,
        "{} > {switching_bound}",
        e.contact
    );

    // 3. The rebound. Gravity's work is m g Δz of the centre of mass, so at the
    // apex m g (z₀ − z) = K + I + H + D + C − R: what the ball did not give back
    // to its height is the energy it keeps in vibration (strain energy I and
    // hourglass H, kinetic energy K about its centre of mass: its centre of mass
    // is at rest at the apex, K = ½ m v_cm² + K_vib with v_cm ≈ 0), what bulk
    // viscosity dissipated (D; no other damping acts) and the contact's switching
    // error (C). The energies are those of the step before (energies() lags one
    // step), whence the term m g |v_cm| Δt.
    let deficit = mass * G * (z0 - z_apex);
    let kept = e.kinetic + e.internal + e.hourglass + e.damping + e.contact;
    let tolerance = residual.abs() + mass * G * (v_apex.abs() * dt + G * dt * dt);
    eprintln!(
        "apex at t = {t_apex:.4} s: rise {:.5} mm of {:.5} mm ({:.3} %); deficit {deficit:.4e} J = \
         vibration {:.3e} (strain {:.3e}, hourglass {:.3e}, kinetic {:.3e}) + bulk viscosity {:.3e} \
         + contact {:.3e}; kept {kept:.4e} J, difference {:.2e} J, tolerance {tolerance:.2e} J",
        (z_apex - radius) * 1e3,
        (z0 - radius) * 1e3,
        100.0 * (z_apex - radius) / (z0 - radius),
        e.internal + e.hourglass + e.kinetic,
        e.internal,
        e.hourglass,
        e.kinetic,
        e.damping,
        e.contact,
        deficit - kept
    );
    assert!(
        (deficit - kept).abs() <= tolerance,
        "{deficit} vs {kept} ± {tolerance}"
    );
    // How close: 1.2 % of the drop height here (0.67 % in vibration, 0.48 % to
    // bulk viscosity). A guard on the budget itself: bulk viscosity and the
    // ringing after an impact of 3.5 periods stay at a few per cent; more would
    // mean a contact or a viscosity that dissipates.
    assert!(
        deficit < 0.03 * mgh,
        "lost {:.3} % of m g h0",
        100.0 * deficit / mgh
    );

    // 4. Penetration: below the contact's bound (a quarter of the ball's shortest
    // facet edge, at the cube's corners), as the run itself enforces.
    eprintln!(
        "penetration: max {max_penetration:.3e} m, bound {bound:.3e} m ({:.2})",
        max_penetration / bound
    );
    assert!(max_penetration > 0.0 && max_penetration < bound);
}

/// The exact linear-elastic sphere, for the finite-body correction to Hertz.
///
/// A solid sphere of radius R under an axisymmetric normal traction
/// σ_rr = −Σ pₙ Pₙ(cos θ), σ_rθ = 0. Per degree n the regular displacement is a
/// combination of u¹ = ∇χ and u² = r²∇χ + α x χ with the solid harmonic
/// χ = rⁿ Pₙ(cos θ); u² solves Navier's equations for
/// α = −2(n(3 − 4ν) + 1 − 2ν)/(n + 5 − 4ν). Their tractions on r = R are
/// σ_rr = [2μ n(n−1) A Rⁿ⁻² + B Rⁿ (λ(2n + α(n+3)) + 2μ(n+1)(n+α))] Pₙ and
/// σ_rθ = [2μ(n−1) A Rⁿ⁻² + μ(2n+α) B Rⁿ] dPₙ/dθ, and u_r = [n A Rⁿ⁻¹ + (n+α) B Rⁿ⁺¹] Pₙ
/// (these were checked symbolically, Navier's equations included, for n = 2, 3, 4).
/// Zero shear fixes A/B; the normal traction then gives u_r(R) = Uₙ pₙ Pₙ.
/// For large n, Uₙ → −2(1 − ν²)R/(E(n + ½)), Boussinesq's half-space: the pole's
/// displacement is summed as that half-space part (a surface integral of p/d
/// with d the chord to the pole, done by quadrature) plus the rest, whose series
/// converges fast.
mod sphere {
    use std::f64::consts::PI;

    /// Uₙ: u_r(R) per unit pₙ (outward), n ≠ 1 (n = 1 is a rigid translation:
    /// an equilibrated load has no such term).
    pub fn radial_compliance(n: usize, radius: f64, young: f64, poisson: f64) -> f64 {
        let nu = poisson;
        let mu = young / (2.0 * (1.0 + nu));
        let lambda = young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        if n == 0 {
            return -radius / (3.0 * lambda + 2.0 * mu);
        }
        assert!(n >= 2);
        let n = n as f64;
        let alpha = -2.0 * (n * (3.0 - 4.0 * nu) + 1.0 - 2.0 * nu) / (n + 5.0 - 4.0 * nu);
        let d = -mu * n * (2.0 * n + alpha)
            + lambda * (2.0 * n + alpha * (n + 3.0))
            + 2.0 * mu * (n + 1.0) * (n + alpha);
        -(radius / d) * (n + alpha - n * (2.0 * n + alpha) / (2.0 * (n - 1.0)))
    }

    /// Boussinesq's half-space value of Uₙ.
    pub fn half_space_compliance(n: usize, radius: f64, young: f64, poisson: f64) -> f64 {
        -2.0 * (1.0 - poisson * poisson) * radius / (young * (n as f64 + 0.5))
    }

    /// Gauss–Legendre nodes and weights on [−1, 1] (Newton on the recurrence).
    fn gauss_legendre(count: usize) -> Vec<(f64, f64)> {
        (1..=count)
            .map(|i| {
                let mut x = (PI * (i as f64 - 0.25) / (count as f64 + 0.5)).cos();
                let mut dp = 1.0;
                for _ in 0..100 {
                    let (mut p0, mut p1) = (1.0, x);
                    for k in 2..=count {
                        let k = k as f64;
                        (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
                    }
                    dp = count as f64 * (x * p1 - p0) / (x * x - 1.0);
                    let step = p1 / dp;
                    x -= step;
                    if step.abs() < 1e-15 {
                        break;
                    }
                }
                (x, 2.0 / ((1.0 - x * x) * dp * dp))
            })
            .collect()
    }

    /// A sphere between two rigid plates, each pressing with `force` by Hertz's
    /// pressure p = p₀ √(1 − ρ²/a²) over its cap (ρ = R sin θ, a from Hertz:
    /// a³ = 3FR/(4E*), scaled so that its vertical resultant is `force`): the
    /// approach of each pole to the centre, and (for the checks) its self-energy
    /// ½ ∫ p (−u_r) dA over both caps.
    pub fn two_plate(force: f64, radius: f64, young: f64, poisson: f64) -> (f64, f64) {
        let estar = young / (1.0 - poisson * poisson);
        let a = (3.0 * force * radius / (4.0 * estar)).cbrt();
        let p0 = 3.0 * force / (2.0 * PI * a * a);
        let s = a / radius;
        let terms = (60.0 / s) as usize;
        let nodes = gauss_legendre(200.max((3.0 * terms as f64 * s) as usize + 50));
        // ρ = a sin φ, φ ∈ [0, π/2]: the pressure p₀ cos φ is smooth in φ.
        let points: Vec<(f64, f64, f64)> = nodes
            .iter()
            .map(|&(x, w)| {
                let phi = 0.25 * PI * (x + 1.0);
                let mu = (1.0 - (s * phi.sin()).powi(2)).sqrt();
                let dmu = s * s * phi.sin() * phi.cos() / mu * 0.25 * PI * w;
                (mu, p0 * phi.cos(), dmu)
            })
            .collect();
        let area = 2.0 * PI * radius * radius;
        let vertical: f64 = points.iter().map(|&(mu, p, dmu)| p * mu * dmu * area).sum();
        let norm = force / vertical;
        // pₙ = (2n+1)/2 ∫ p Pₙ dμ over one cap; the two caps: even n twice, odd none.
        let mut cap = vec![0.0; terms + 1];
        for &(mu, p, dmu) in &points {
            let weight = norm * p * dmu;
            let (mut p_prev, mut p_n) = (1.0, mu);
            cap[0] += weight;
            cap[1] += weight * mu;
            for (k, c) in cap.iter_mut().enumerate().skip(2) {
                let kf = k as f64;
                (p_prev, p_n) = (
                    p_n,
                    ((2.0 * kf - 1.0) * mu * p_n - (kf - 1.0) * p_prev) / kf,
                );
                *c += weight * p_n;
            }
        }
        let mut rest = 0.0;
        let mut energy = 0.0;
        for (n, c) in cap.iter().enumerate().step_by(2) {
            let p_n = (2 * n + 1) as f64 * c;
            let u = radial_compliance(n, radius, young, poisson);
            rest += (u - half_space_compliance(n, radius, young, poisson)) * p_n;
            energy -= 0.5 * u * p_n * p_n * 2.0 * area / (2 * n + 1) as f64;
        }
        // The half-space part at the pole: (1 − ν²)/(πE) ∫ p/d dA, both caps.
        let chord: f64 = points
            .iter()
            .map(|&(mu, p, dmu)| {
                let near = radius * (2.0 - 2.0 * mu).sqrt();
                let far = radius * (2.0 + 2.0 * mu).sqrt();
                norm * p * (1.0 / near + 1.0 / far) * area * dmu
            })
            .sum();
        let half_space = (1.0 - poisson * poisson) / (PI * young) * chord;
        (half_space - rest, energy)
    }

    /// The force that gives each pole the approach `delta` (secant iterations
    /// from Hertz's force).
    pub fn two_plate_force(delta: f64, radius: f64, young: f64, poisson: f64) -> f64 {
        let estar = young / (1.0 - poisson * poisson);
        let hertz = |d: f64| 4.0 / 3.0 * estar * radius.sqrt() * d.powf(1.5);
        let (mut f0, mut f1) = (hertz(delta), 1.05 * hertz(delta));
        let g = |f: f64| two_plate(f, radius, young, poisson).0 - delta;
        let (mut g0, mut g1) = (g(f0), g(f1));
        for _ in 0..30 {
            if g1 == g0 {
                break;
            }
            let f2 = f1 - g1 * (f1 - f0) / (g1 - g0);
            (f0, g0, f1) = (f1, g1, f2);
            g1 = g(f1);
            if g1.abs() < 1e-12 * delta {
                break;
            }
        }
        f1
    }
}

#[test]
fn the_sphere_solution_reduces_to_boussinesq_and_hertz() {
    // The series behind the Hertz test's reference, against what it must reduce
    // to. R = 1, E = 1, ν = 0.3.
    let (radius, young, poisson) = (1.0, 1.0, 0.3);
    let estar = young / (1.0 - poisson * poisson);
    // A uniform pressure (n = 0): u_r = −pR/(3K) = −pR(1 − 2ν)/E.
    let u0 = sphere::radial_compliance(0, radius, young, poisson);
    assert!((u0 + (1.0 - 2.0 * poisson) * radius / young).abs() < 1e-15);
    // Short waves see a half-space (Boussinesq): Uₙ(n + ½) → −2(1 − ν²)R/E, the
    // rest falling as 1/n² (measured −0.208/n²).
    for n in [100, 1000, 10_000] {
        let u = sphere::radial_compliance(n, radius, young, poisson);
        let b = sphere::half_space_compliance(n, radius, young, poisson);
        assert!(
            ((u - b) * (n * n) as f64 + 0.208).abs() < 2e-3,
            "n = {n}: {u} vs {b}"
        );
    }
    // A small contact is Hertz's: the approach of a pole to the centre tends to
    // δ_H = a²/R as a/R → 0, short of it by the rest of the sphere's compliance,
    // of order F/(ER) (−0.15 F/(ER) measured, 0.15 % of δ_H at δ/R = 1e-4).
    let hertz = |d: f64| 4.0 / 3.0 * estar * radius.sqrt() * d.powf(1.5);
    for (d, within) in [(1e-4, 3e-3), (1e-2, 0.03), (3e-2, 0.05)] {
        let (approach, _) = sphere::two_plate(hertz(d), radius, young, poisson);
        eprintln!(
            "δ_H/R = {d}: approach/δ_H = {:.5}, correction {:.4} F/(ER)",
            approach / d,
            (approach - d) / (hertz(d) / (young * radius))
        );
        assert!(
            approach < d && approach > (1.0 - within) * d,
            "{approach} vs {d}"
        );
    }
    // Hertz's pressure is not the sphere's exact contact pressure; but the
    // approach is the derivative of the least complementary energy J(F) =
    // min ½⟨p, G p⟩ + ⟨p, h⟩, and to first order J = J_H + ½⟨p_H, (G − G_hs) p_H⟩
    // (J is stationary at Hertz's pressure, which is exact for the half-space
    // part G_hs, where ½⟨p_H, G_hs p_H⟩ = ⅘·½ F δ_H per cap). The derivative of
    // that estimate agrees with the pole's approach under Hertz's pressure to
    // 0.1 %: the pressure's shape costs the reference no more than that.
    for d in [0.01, 0.02, 0.03] {
        let f = hertz(d);
        let regular = |f: f64| {
            let dh = (9.0 * f * f / (16.0 * estar * estar * radius)).cbrt();
            sphere::two_plate(f, radius, young, poisson).1 - 0.8 * f * dh
        };
        let h = 1e-3 * f;
        let stationary = d + 0.5 * (regular(f + h) - regular(f - h)) / (2.0 * h);
        let (approach, _) = sphere::two_plate(f, radius, young, poisson);
        assert!(
            (stationary - approach).abs() < 1e-3 * d,
            "{stationary} vs {approach}"
        );
    }
    // The inversion: the force for an approach.
    let f = sphere::two_plate_force(0.02, radius, young, poisson);
    let (approach, _) = sphere::two_plate(f, radius, young, poisson);
    assert!((approach - 0.02).abs() < 1e-10);
}

/// The lower half of a `ball` of `divisions` (even) about `center`, graded
/// towards its pole: the cube coordinates p of `ball`'s nodes are moved by
/// pₓ → g(pₓ), p_y → g(p_y), g(u) = u(β + (1 − β)u²), and p_z → −1 + s(β + (1 − β)s),
/// s = p_z + 1, before the radial map (β = ⅓: cells a third of the size at the
/// pole, 2⅓ times at the cube's edges). The cube's faces stay its faces, so the
/// curved surface stays on the sphere and the flat face (p_z = 0) on the
/// equatorial plane. Returns (nodes, elements, the pole node, the flat face's nodes).
fn graded_lower_hemisphere(
    center: V3,
    radius: f64,
    divisions: usize,
    beta: f64,
) -> (Vec<V3>, Vec<[usize; 8]>, usize, Vec<usize>) {
    let n = divisions;
    assert!(n % 2 == 0);
    let (x, hexes) = ball(V3::zeros(), radius, n);
    let grade = |u: f64| u * (beta + (1.0 - beta) * u * u);
    let grade_z = |z: f64| {
        let s = z + 1.0;
        -1.0 + s * (beta + (1.0 - beta) * s)
    };
    // The nodes with k ≤ n/2 come first in `ball`'s numbering.
    let count = node_index([n; 3], n, n, n / 2) + 1;
    let nodes: Vec<V3> = x[..count]
        .iter()
        .map(|&x| {
            if x.norm() == 0.0 {
                return center;
            }
            // Back to the cube: x = R p |p|∞/|p|₂ gives p = x |x|₂/(R |x|∞).
            let p = x * (x.norm() / (radius * x.amax()));
            let q = V3::new(grade(p.x), grade(p.y), grade_z(p.z));
            center + q * (radius * q.amax() / q.norm())
        })
        .collect();
    let lower: Vec<[usize; 8]> = hexes[..n * n * n / 2].to_vec();
    let flat = (node_index([n; 3], 0, 0, n / 2)..count).collect();
    (nodes, lower, node_index([n; 3], n / 2, n / 2, 0), flat)
}

/// One sample of a Hertz run.
#[derive(Clone, Copy, Debug)]
struct Sample {
    /// The floor's contact force on the ball [N].
    force: f64,
    /// The lid's [N].
    lid_force: f64,
    /// The elastic approach of each plate to the ball's centre [m] (see below).
    delta: f64,
    /// The penetration at the pole [m].
    pole_penetration: f64,
}

/// A Hertz run: a ball of R = 10 mm (E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³,
/// neo-Hookean) pressed between two frictionless rigid plates, modelled by its
/// lower half (`graded_lower_hemisphere`, `divisions` per side of the whole ball)
/// between the fixed floor and a free rigid lid on its flat face: the lid is
/// frictionless, so the flat face stays plane and free to slide, the symmetry
/// plane of the whole ball. The lid is pushed down by a force ramped linearly to
/// Hertz's force at δ/R = 0.03 over 100 R/c (c the dilatational wave speed);
/// `scale` is the segment penalty's scale factor on both contacts. Returns the
/// samples along the ramp (the lid touching its whole flat face at each) and the
/// run time.
fn press_between_plates(
    divisions: usize,
    scale: f64,
    safety: f64,
) -> (Vec<Sample>, std::time::Duration) {
    let (radius, young, poisson, density): (f64, f64, f64, f64) = (0.01, 1e6, 0.3, 1000.0);
    let estar = young / (1.0 - poisson * poisson);
    // √((λ + 2μ)/ρ) = 36.7 m/s: R/c = 0.27 ms.
    let wave =
        (young * (1.0 - poisson) / ((1.0 + poisson) * (1.0 - 2.0 * poisson)) / density).sqrt();
    let ramp = 100.0 * radius / wave;
    let delta_max = 0.03 * radius;
    let force_max = 4.0 / 3.0 * estar * radius.sqrt() * delta_max.powf(1.5);
    let ball_mass = density * 4.0 / 3.0 * PI * radius.powi(3);

    let mut model = Model::default();
    add_plane(&mut model, "floor", V3::zeros(), V3::z(), 0.05);
    let center = V3::new(0.0, 0.0, radius);
    let (x, hexes, pole, flat) = graded_lower_hemisphere(center, radius, divisions, 1.0 / 3.0);
    let material = Material::NeoHookean {
        density,
        young,
        poisson,
        hourglass: None,
    };
    let nodes = add_mesh(&mut model, "ball", &x, &hexes, material);
    let pole = nodes[pole];
    add_plane(&mut model, "lid", center, -V3::z(), 0.05);
    let lid = model.rigid_bodies.len() - 1;
    let lid_mass = 0.1 * ball_mass;
    let inertia = lid_mass * 1e-4;
    model.rigid_bodies[lid].motion = Motion::Free;
    model.rigid_bodies[lid].extra_mass = vec![MassLump {
        mass: lid_mass,
        center,
        inertia: [
            [inertia, 0.0, 0.0],
            [0.0, inertia, 0.0],
            [0.0, 0.0, inertia],
        ],
    }];
    for main in ["floor", "lid"] {
        let mut c = contact(main, "ball");
        c.penalty = Penalty::Segment { scale };
        model.contacts.push(c);
    }
    model.loads.push(Load::BodyForce {
        body: lid,
        force: V3::new(0.0, 0.0, -force_max),
        point: None,
        curve: Some(Curve::table(vec![[0.0, 0.0], [ramp, 1.0]])),
    });
    // A damper from the floor to the lid along the axis, critical for the lid
    // and the half ball on Hertz's stiffness 3F/(2δ) at the end of the ramp: it
    // damps their rigid motion (the ball's own modes, periods ≈ 4 R/c, follow a
    // ramp of 100 R/c quasi-statically). It takes a share of the applied load,
    // not of the contact force, which is what is compared.
    let below = model.nodes.len();
    model.nodes.push(Node::at(0.0, 0.0, -radius));
    model.rigid_bodies[0].nodes.push(below);
    let above = model.nodes.len();
    model.nodes.push(Node::at(0.0, 0.0, 2.0 * radius));
    model.rigid_bodies[lid].nodes.push(above);
    let stiffness = 1.5 * force_max / delta_max;
    model.elements.push(Element::Damper {
        nodes: [below, above],
        damping: ForceLaw::Linear(2.0 * (stiffness * (0.5 * ball_mass + lid_mass)).sqrt()),
        tension_only: false,
        part: None,
    });
    // Mass scaling of the cells whose stable step is below 10 µs·16/n (the small
    // graded ones at the pole and at the cube's corners; a tenth of the half
    // ball's mass is added at 16 and 24 divisions): no static state changes.
    model.control = Control {
        energy_error_threshold: None,
        mass_scaling_dt: Some(1e-5 * 16.0 / divisions as f64),
        safety_factor: safety,
        ..Control::default()
    };
    let started = std::time::Instant::now();
    let mut sim = Simulation::new(&model).unwrap();
    let lid0 = sim.body(lid).unwrap().center.z;
    let mut samples = Vec::new();
    let count = 200;
    for s in 1..=count {
        sim.advance(ramp * s as f64 / count as f64).unwrap();
        let floor = sim.contact_report(0).unwrap();
        let upper = sim.contact_report(1).unwrap();
        // The lid bears on the whole flat face: the symmetry plane holds.
        assert_eq!(upper.active, flat.len(), "the flat face lifted off the lid");
        if floor.active == 0 {
            continue;
        }
        // The elastic approach: the lid's travel less the penalty springs' share.
        // The approach is the derivative dJ/dF of the least complementary energy
        // J(F) = min ½⟨p, G p⟩ + ⟨p, h⟩; springs in series add ½⟨p, p/k⟩ = E to G's
        // term, and as J is stationary at its minimiser, to first order in their
        // compliance J grows by E evaluated at the pressure without them: the
        // springs' share of the approach is dE/dF. Hertz's E ∝ p₀²a² ∝ F^(4/3)
        // gives (4/3) E/F (half the pole's penetration: subtracting all of it, as
        // for one spring, would count the springs' stiffening of the contact as
        // the ball's), the flat face's E ∝ F² gives 2E/F.
        let travel = lid0 - sim.body(lid).unwrap().center.z;
        let delta = travel
            - 4.0 / 3.0 * floor.energy / floor.normal_force
            - 2.0 * upper.energy / upper.normal_force;
        samples.push(Sample {
            force: floor.normal_force,
            lid_force: upper.normal_force,
            delta,
            pole_penetration: -sim.node_position(pole).unwrap().z,
        });
    }
    (samples, started.elapsed())
}

const HERTZ_RADIUS: f64 = 0.01;
const HERTZ_YOUNG: f64 = 1e6;
const HERTZ_POISSON: f64 = 0.3;

/// Hertz's force for an approach δ of a ball on a rigid plane,
/// F = (4/3) E* √R δ^(3/2), E* = E/(1 − ν²).
fn hertz_force(delta: f64) -> f64 {
    let estar = HERTZ_YOUNG / (1.0 - HERTZ_POISSON * HERTZ_POISSON);
    4.0 / 3.0 * estar * HERTZ_RADIUS.sqrt() * delta.powf(1.5)
}

/// The reference: the force at approach δ of the exact linear-elastic sphere
/// between two plates (`sphere::two_plate_force`), tabulated as its ratio to
/// Hertz's over δ/R ∈ [0.009, 0.026] and interpolated (the ratio is smooth, from
/// 1.03 to 1.07; 18 points interpolate it to 1e-5).
struct Reference {
    table: Vec<(f64, f64)>,
}

impl Reference {
    fn new() -> Reference {
        let table = (0..18)
            .map(|i| {
                let d = (0.009 + 0.001 * i as f64) * HERTZ_RADIUS;
                let f = sphere::two_plate_force(d, HERTZ_RADIUS, HERTZ_YOUNG, HERTZ_POISSON);
                (d, f / hertz_force(d))
            })
            .collect();
        Reference { table }
    }
    fn force(&self, delta: f64) -> f64 {
        let i = self
            .table
            .windows(2)
            .position(|w| w[0].0 <= delta && delta <= w[1].0)
            .expect("δ within the table");
        let ((d0, r0), (d1, r1)) = (self.table[i], self.table[i + 1]);
        hertz_force(delta) * (r0 + (r1 - r0) * (delta - d0) / (d1 - d0))
    }
}

/// The δ/R at which the runs are compared point by point, and the window over
/// which they are compared on average (where the contact spans 4 to 7 pole cells
/// at 24 divisions; below, it resolves too few rings of nodes).
const TARGETS: [f64; 4] = [0.01, 0.015, 0.02, 0.025];
const WINDOW: (f64, f64) = (0.01, 0.025);

/// A run compared with the reference: at each target, (F/F_ref, F/F_H,
/// |F − F_lid|/F, pole penetration/δ); and over the window, the mean of each.
struct Compared {
    divisions: usize,
    at: Vec<[f64; 4]>,
    mean: [f64; 4],
}

fn compare(divisions: usize, samples: &[Sample], reference: &Reference) -> Compared {
    let row = |s: &Sample| {
        [
            s.force / reference.force(s.delta),
            s.force / hertz_force(s.delta),
            (s.force - s.lid_force).abs() / s.force,
            s.pole_penetration / s.delta,
        ]
    };
    let at = TARGETS
        .iter()
        .map(|&d| {
            let delta = d * HERTZ_RADIUS;
            let i = samples
                .windows(2)
                .position(|w| w[0].delta <= delta && delta <= w[1].delta)
                .expect("the target is within the run");
            let (a, b) = (samples[i], samples[i + 1]);
            let t = (delta - a.delta) / (b.delta - a.delta);
            let lerp = |u: f64, v: f64| u + t * (v - u);
            row(&Sample {
                force: lerp(a.force, b.force),
                lid_force: lerp(a.lid_force, b.lid_force),
                delta,
                pole_penetration: lerp(a.pole_penetration, b.pole_penetration),
            })
        })
        .collect();
    let window: Vec<[f64; 4]> = samples
        .iter()
        .filter(|s| s.delta >= WINDOW.0 * HERTZ_RADIUS && s.delta <= WINDOW.1 * HERTZ_RADIUS)
        .map(row)
        .collect();
    let mut mean = [0.0; 4];
    for r in &window {
        for k in 0..4 {
            mean[k] += r[k] / window.len() as f64;
        }
    }
    Compared {
        divisions,
        at,
        mean,
    }
}

/// The checks of the Hertz tests, on a finer run against a coarser one. The
/// tolerance at each δ is the sum of
/// - the discretisation error of the finer run, Richardson's estimate
///   |r_fine − r_coarse|/((n_fine/n_coarse)^p − 1) with the order `order`, taken
///   at its largest over the targets (the rings of nodes entering contact make
///   the error wiggle with δ, so a point where the two runs happen to cross says
///   nothing) — over the window, from the two means;
/// - Hertz's first neglected order, taken as δ/R: the sphere's profile beyond
///   its parabola (−0.1 δ/R on F at a given δ, by Sneddon's integrals), the
///   pressure's obliquity (order (a/R)² = δ/R) and the neo-Hookean law's
///   departure from Hooke's at strains ≈ a/R (second-order elasticity puts it
///   at order δ/R in the force; the studies of rubber indentation find a few
///   tenths of δ/R);
/// - the penalty springs' second order (their first order is taken out of δ):
///   (p/δ)²(1 + ln(δ/p)), p the pole's penetration — the first-order change
///   of the pressure carries the springs' edge effect, a logarithm;
/// - the departure from quasi-statics, |F − F_lid|/F: the half ball's inertia
///   (what its acceleration takes of the contact force).
///
/// Returns the window's tolerance.
fn check_hertz(coarse: &Compared, fine: &Compared, order: f64) -> f64 {
    let springs = |p: f64| p * p * (1.0 + (1.0 / p).ln());
    let factor = 1.0 / ((fine.divisions as f64 / coarse.divisions as f64).powf(order) - 1.0);
    let spread = fine
        .at
        .iter()
        .zip(&coarse.at)
        .map(|(f, c)| (f[0] - c[0]).abs())
        .fold(0.0, f64::max);
    for (k, &d) in TARGETS.iter().enumerate() {
        let [ratio, hertz, quasi, penalty] = fine.at[k];
        let tolerance = factor * spread + d + springs(penalty) + quasi;
        eprintln!(
            "δ/R = {d}: F/F_ref = {ratio:.4} ({} divisions: {:.4}), F/F_Hertz = {hertz:.4}, \
             tolerance {tolerance:.4} = mesh {:.4} + order {d} + penalty {:.4} + inertia {quasi:.4}",
            coarse.divisions,
            coarse.at[k][0],
            factor * spread,
            springs(penalty)
        );
        assert!(
            (ratio - 1.0).abs() <= tolerance,
            "δ/R = {d}: {ratio} ± {tolerance}"
        );
        // The penalty is stiff: its springs take a small part of the approach.
        assert!(penalty < 0.1, "pole penetration {penalty} of δ");
    }
    let [ratio, hertz, quasi, penalty] = fine.mean;
    let mean_d = 0.5 * (WINDOW.0 + WINDOW.1);
    let tolerance =
        factor * (fine.mean[0] - coarse.mean[0]).abs() + mean_d + springs(penalty) + quasi;
    eprintln!(
        "window δ/R ∈ {WINDOW:?}: mean F/F_ref = {ratio:.4} ({} divisions: {:.4}), mean F/F_Hertz \
         = {hertz:.4}, tolerance {tolerance:.4}",
        coarse.divisions, coarse.mean[0]
    );
    assert!(
        (ratio - 1.0).abs() <= tolerance,
        "window: {ratio} ± {tolerance}"
    );
    tolerance
}

#[test]
fn a_ball_between_two_plates_follows_hertz_with_the_finite_sphere_correction() {
    // Hertz's law is the small-contact limit; for a ball between two plates the
    // exact linear-elastic solution (`sphere`, the reference) puts each pole's
    // approach to the centre short of Hertz's δ_H = a²/R by the rest of the
    // sphere's compliance, −0.16 to −0.17 F/(ER) here: 2.3 % of δ at δ/R = 0.01,
    // 4 % at 0.025, so 3.5 to 6.5 % more force than Hertz's at a given approach.
    // The ball is compared with that reference at δ/R = 0.01 to 0.025 (contact
    // radius 0.1 to 0.16 R), on two meshes of 16 and 24 divisions (graded to
    // cells of R/24 and R/36 at the pole), penalty scale 3 (the pole's
    // penetration 6–8 % of δ at 24 divisions, its first order taken out of δ).
    // Richardson's estimate with order 1, the lowest a consistent method has
    // (the ignored study below measures about 3 on the window's mean).
    let reference = Reference::new();
    let mut runs = Vec::new();
    for divisions in [16, 24] {
        let (samples, took) = press_between_plates(divisions, 3.0, 0.9);
        eprintln!(
            "{divisions} divisions: {} samples in {took:?}",
            samples.len()
        );
        runs.push(compare(divisions, &samples, &reference));
    }
    check_hertz(&runs[0], &runs[1], 1.0);
}

#[test]
#[ignore = "the mesh study behind the Hertz test: one to two minutes on two cores"]
fn hertz_mesh_and_penalty_study() {
    // Three meshes (16, 24, 32 divisions) at penalty scale 3, and 24 divisions
    // at scale 10 (safety factor 0.6: see below). Measured (F/F_ref; F/F_Hertz in
    // brackets), 2 cores:
    //
    //   δ/R      16             24             32             24, scale 10
    //   0.010    0.998 (1.034)  1.005 (1.041)  1.004 (1.040)  1.006 (1.042)
    //   0.015    0.986 (1.032)  0.998 (1.044)  1.008 (1.054)  0.998 (1.045)
    //   0.020    0.987 (1.042)  1.005 (1.061)  1.004 (1.060)  1.011 (1.067)
    //   0.025    1.004 (1.069)  1.000 (1.065)  1.012 (1.077)  1.007 (1.072)
    //   window   0.988 (1.040)  1.003 (1.056)  1.007 (1.059)
    //   time     2.5–3.3 s      11–15 s        38–40 s        13–34 s
    //
    // The window's means converge with order 3.2 (1.49 % then 0.34 %), to
    // ≈ 1.009: the ball is 1 % stiffer than the linear-elastic sphere, within
    // Hertz's neglected order δ/R, and 6 % stiffer than Hertz's half-space: with
    // the measured order the tolerance of the window's mean at 32 divisions is
    // 3.3 %, which the finite sphere's reference meets (0.7 %) and Hertz's alone
    // (5.9 %) does not. The penalty's scale changes the force by < 0.7 % (its
    // second order).
    //
    // Scale 10 needs a safety factor below the default 0.9: its pairs' stable
    // step (5.94 µs) then equals the mass-scaled cells' (5.93 µs), and at 0.9 the
    // contact zone rings up until the flat face leaves the lid (0.8, 0.75, 0.68
    // and 0.6 run): a pair's step uses its node's whole mass, blind to the
    // elements' stiffness on the same node (reported, not fixed here).
    let reference = Reference::new();
    let mut runs = Vec::new();
    for divisions in [16, 24, 32] {
        let (samples, took) = press_between_plates(divisions, 3.0, 0.9);
        eprintln!("{divisions} divisions: {took:?}");
        runs.push(compare(divisions, &samples, &reference));
    }
    let (m16, m24, m32) = (runs[0].mean[0], runs[1].mean[0], runs[2].mean[0]);
    // The order from three means: (m24 − m16)/(m32 − m24) = (16^−p − 24^−p)/(24^−p − 32^−p).
    let observed = (m24 - m16) / (m32 - m24);
    let ratio_for = |p: f64| (16f64.powf(-p) - 24f64.powf(-p)) / (24f64.powf(-p) - 32f64.powf(-p));
    let (mut lo, mut hi) = (0.5, 6.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if ratio_for(mid) < observed {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let order = 0.5 * (lo + hi);
    eprintln!("window means {m16:.5} {m24:.5} {m32:.5}: order {order:.2}");
    let window = check_hertz(&runs[1], &runs[2], order);
    assert!(
        (runs[2].mean[1] - 1.0).abs() > window,
        "Hertz's half-space alone within the tolerance"
    );
    let (samples, took) = press_between_plates(24, 10.0, 0.6);
    eprintln!("24 divisions, scale 10: {took:?}");
    let stiff = compare(24, &samples, &reference);
    for (k, &d) in TARGETS.iter().enumerate() {
        let (soft, hard) = (runs[1].at[k], stiff.at[k]);
        eprintln!("δ/R = {d}: scale 3 {:.4}, scale 10 {:.4}", soft[0], hard[0]);
        // The springs' second order at scale 3 (as in check_hertz), and the two
        // runs' inertia.
        let p = soft[3];
        let bound = p * p * (1.0 + (1.0 / p).ln()) + soft[2] + hard[2];
        assert!((soft[0] - hard[0]).abs() <= bound, "δ/R = {d}");
    }
}
