//! Hourglass control of the one-point hexahedron: the assumed-strain energy of the
//! four modes' amplitudes (docs/solid-element.md §2.2, item 3) and the nodal forces
//! it gives, made moment-free (item 4). The modal amplitudes and the co-rotated
//! frame are measured by the element (`Hex8::evaluate`).

use super::mat3::{self, Vec3};
use super::sums::Sums;
use super::Nodal;

/// The three families of hourglass strains of [`hourglass_energy_and_gradient`]:
/// (mode, component, ∂H/∂x factor); components 0 = x, 1 = y, 2 = z.
/// Each row: normal strain e₁, normal strain e₂, the two terms of the shear.
pub(super) const FAMILIES: [[(usize, usize, usize); 4]; 3] = [
    // ζ-linear: bending in the xy plane: e₁ = a q₁ₓ, e₂ = b q₀ᵧ, γ = b q₀ₓ + a q₁ᵧ
    [(1, 0, 0), (0, 1, 1), (0, 0, 1), (1, 1, 0)],
    // η-linear: zx plane: e₁ = a q₂ₓ, e₂ = c q₀_z, γ = a q₂_z + c q₀ₓ
    [(2, 0, 0), (0, 2, 2), (2, 2, 0), (0, 0, 2)],
    // ξ-linear: yz plane: e₁ = b q₂ᵧ, e₂ = c q₁_z, γ = c q₁ᵧ + b q₂_z
    [(2, 1, 1), (1, 2, 2), (1, 1, 2), (2, 2, 1)],
];

/// Assumed-strain hourglass energy and its gradient with respect to the modal
/// amplitudes q_α (components in the element's box frame, α: ηζ, ζξ, ξη, ξηζ).
///
/// For a box with ∂ξ/∂x = a, ∂η/∂y = b, ∂ζ/∂z = c the hourglass displacement is
/// u = Σ_α H_α q_α. Its strains split into three families, each linear in one
/// natural coordinate, i.e. a plate bending about that direction:
///
/// * ζ-linear: ε_xx = a ζ q₁ₓ, ε_yy = b ζ q₀ᵧ, γ_xy = ζ (b q₀ₓ + a q₁ᵧ);
/// * η-linear: ε_xx = a η q₂ₓ, ε_zz = c η q₀_z, γ_zx = η (a q₂_z + c q₀ₓ);
/// * ξ-linear: ε_yy = b ξ q₂ᵧ, ε_zz = c ξ q₁_z, γ_yz = ξ (c q₁ᵧ + b q₂_z).
///
/// The other strains a trilinear element produces from these modes — the
/// ξ-/η-linear shears of in-plane bending (shear locking) and the normal strain
/// across the family's plate (whose true counterpart, a quadratic displacement,
/// the element cannot represent: Poisson/volumetric locking) — are assumed zero,
/// after Belytschko & Bindeman (1993). Each family is then stressed in plane
/// stress (zero stress across its plate): energy density
/// ½ [Ē (e₁² + e₂² + 2ν e₁e₂) + μ γ²], Ē = E/(1 − ν²), which is exact for
/// Euler–Bernoulli bending with free anticlastic contraction (Ē(1−ν²) = E) and
/// stays finite as ν → 0.5. The ξηζ mode (no physical counterpart) gets E on
/// its normal and μ on its shear strains. ∫ξ² dV = V/3, ∫ξ²η² dV = V/9;
/// `scale` = coefficient · V₀.
#[inline(always)]
pub(super) fn hourglass_energy_and_gradient(
    q: &[Vec3; 4],
    inv_half: [f64; 3],
    moduli: HourglassModuli,
    scale: f64,
) -> (f64, [Vec3; 4]) {
    let [a, b, c] = inv_half;
    let HourglassModuli {
        young: e,
        shear: mu,
        poisson: nu,
    } = moduli;
    let e_bar = e / (1.0 - nu * nu);
    let third = 1.0 / 3.0;
    let ninth = 1.0 / 9.0;
    let mut g = [mat3::ZERO; 4];
    let mut w = 0.0;
    let factor = [a, b, c];
    for [n1, n2, s1, s2] in FAMILIES {
        let (k1, k2, k3, k4) = (factor[n1.2], factor[n2.2], factor[s1.2], factor[s2.2]);
        let e1 = k1 * q[n1.0][n1.1];
        let e2 = k2 * q[n2.0][n2.1];
        let gamma = k3 * q[s1.0][s1.1] + k4 * q[s2.0][s2.1];
        w += third * (e_bar * (e1 * e1 + e2 * e2 + 2.0 * nu * e1 * e2) + mu * gamma * gamma);
        g[n1.0][n1.1] += third * e_bar * (e1 + nu * e2) * k1;
        g[n2.0][n2.1] += third * e_bar * (e2 + nu * e1) * k2;
        g[s1.0][s1.1] += third * mu * gamma * k3;
        g[s2.0][s2.1] += third * mu * gamma * k4;
    }
    // ξηζ mode: uncoupled, E on ε_ii, μ on its two shears per component.
    let (a2, b2, c2) = (a * a, b * b, c * c);
    let k3 = [
        ninth * (e * a2 + mu * (b2 + c2)),
        ninth * (e * b2 + mu * (a2 + c2)),
        ninth * (e * c2 + mu * (a2 + b2)),
    ];
    for i in 0..3 {
        w += k3[i] * q[3][i] * q[3][i];
        g[3][i] += k3[i] * q[3][i];
    }
    for g in g.iter_mut() {
        for g in g.iter_mut() {
            *g *= scale;
        }
    }
    (0.5 * scale * w, g)
}

/// The small-strain moduli the hourglass stiffness is scaled with.
#[derive(Clone, Copy, Debug)]
pub(super) struct HourglassModuli {
    pub young: f64,
    pub shear: f64,
    pub poisson: f64,
}

/// The hourglass forces f_I = Σ_α γ_αI g_α on the nodes (`g` the energy's gradient
/// with respect to the global modal amplitudes m_α = Σ_I γ_αI x_I), made
/// moment-free about the nodal centroid by subtracting the rigid-rotation force
/// field c × r_I with I(c) = M (the Rankin–Nour-Omid projector). The resultant
/// is unchanged (Σ c × r_I = 0), the moment becomes zero, so the forces do no
/// work in any rigid-body motion.
///
/// The moment is taken mode by mode: M = Σ_I r_I × f_I = Σ_α (Σ_I γ_αI r_I) × g_α
/// = Σ_α m_α × g_α, because Σ_I γ_αI = 0 (γ is orthogonal to constants) — four
/// cross products instead of eight, from amplitudes the element already has.
/// The inertia I = tr(S) 1 − S comes from the six sums S = Σ_I r_I r_Iᵀ.
#[inline(always)]
pub(super) fn nodal_forces<S: Sums>(
    x: &Nodal,
    gamma: &[[f64; 8]; 4],
    m: &[S::V; 4],
    g: &[S::V; 4],
) -> Nodal {
    let gs = [
        S::store(g[0]),
        S::store(g[1]),
        S::store(g[2]),
        S::store(g[3]),
    ];
    let mut f = [[0.0; 8]; 3];
    for (k, f_k) in f.iter_mut().enumerate() {
        for (i, f_ki) in f_k.iter_mut().enumerate() {
            *f_ki = gs[0][k] * gamma[0][i]
                + gs[1][k] * gamma[1][i]
                + gs[2][k] * gamma[2][i]
                + gs[3][k] * gamma[3][i];
        }
    }
    let moment = S::add(
        S::add(
            S::add(mat3::cross::<S>(m[0], g[0]), mat3::cross::<S>(m[1], g[1])),
            mat3::cross::<S>(m[2], g[2]),
        ),
        mat3::cross::<S>(m[3], g[3]),
    );
    let mut r = *x;
    for r in r.iter_mut() {
        let centroid = super::sum8(r) / 8.0;
        for r in r.iter_mut() {
            *r -= centroid;
        }
    }
    let [sxx, syy, szz, sxy] =
        S::dot8x4([&r[0], &r[1], &r[2], &r[0]], [&r[0], &r[1], &r[2], &r[1]]);
    let [syz, szx, ..] = S::dot8x4([&r[1], &r[2], &r[1], &r[2]], [&r[2], &r[0], &r[2], &r[0]]);
    // Symmetric: its rows are its columns.
    let inertia = mat3::load::<S>(&[
        [syy + szz, -sxy, -szx, 0.0],
        [-sxy, sxx + szz, -syz, 0.0],
        [-szx, -syz, sxx + syy, 0.0],
    ]);
    // Singular only for nodes on one line (then no moment can be removed).
    let Some((inv_t, _)) = mat3::inverse_transpose::<S>(&inertia) else {
        return f;
    };
    // The inertia is symmetric, so its inverse is its inverse transpose.
    let [cx, cy, cz, _] = S::store(mat3::mul_vec::<S>(&inv_t, moment));
    for i in 0..8 {
        f[0][i] -= cy * r[2][i] - cz * r[1][i];
        f[1][i] -= cz * r[0][i] - cx * r[2][i];
        f[2][i] -= cx * r[1][i] - cy * r[0][i];
    }
    f
}
