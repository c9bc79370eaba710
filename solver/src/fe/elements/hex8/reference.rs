//! The hexahedron's kernel as it was before the structure-of-arrays rewrite
//! (array-of-`Vector3` nodes, nalgebra inverses in the polar iteration, the
//! moment projection summed over the nodes), kept verbatim as an oracle for the
//! present kernel: `equivalence` below evaluates both on seeded random
//! distorted, deformed and moving elements and requires the same result to
//! round-off. Test-only; nothing here is used by the engine.

#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};

use super::{
    gauss_points, jacobian, shape_derivatives, shape_functions, Hex8Error, Hex8Response,
    HourglassControl, BULK_VISCOSITY_LINEAR, BULK_VISCOSITY_QUADRATIC, CORNER_NEIGHBOURS, FACES,
    HOURGLASS_BASE, NATURAL_COORDINATES,
};
use crate::fe::materials::{NeoHookean, NeoHookeanLaw, SolidLaw};

/// One 8-node hexahedron: reference data precomputed once.
#[derive(Clone, Debug)]
pub struct ReferenceHex8 {
    /// Reference nodal positions X_I.
    reference: [Vector3<f64>; 8],
    /// Uniform gradient B̄_I = (1/V₀) ∫ ∂N_I/∂X dV₀.
    gradient: [Vector3<f64>; 8],
    /// Reference volume V₀.
    volume: f64,
    /// Flanagan–Belytschko hourglass shape vectors γ_α (orthogonal to linear fields).
    gamma: [[f64; 8]; 4],
    /// 1 / (reference corner Jacobian determinant), for the corner volume ratios.
    inv_corner_det: [f64; 8],
    /// Rotation from the element's reference axes (ξ, η, ζ directions) to global.
    reference_axes: Matrix3<f64>,
    /// 2 / (edge length) along ξ, η, ζ: the ∂ξ/∂x of the equivalent box.
    inv_half_lengths: [f64; 3],
    /// Σ_I B̄_I B̄_Iᵀ, for the stable-step bound.
    gradient_gram: Matrix3<f64>,
    /// min_I ∫ N_I dV₀: the smallest lumped mass per unit density.
    min_mass_per_density: f64,
}

/// Determinant of the corner Jacobian (edge vectors from corner `i`), up to the
/// constant factor 1/8 which cancels in ratios.
#[inline]
fn corner_det(x: &[Vector3<f64>; 8], i: usize) -> f64 {
    let [a, b, c] = CORNER_NEIGHBOURS[i];
    let [s0, s1, s2] = NATURAL_COORDINATES[i];
    // ∂x/∂ξ at the corner = −ξ_I (x_a − x_i)/2, etc.
    let sign = -s0 * s1 * s2;
    sign * (x[a] - x[i]).dot(&(x[b] - x[i]).cross(&(x[c] - x[i])))
}

/// Rotation part of the polar decomposition F = R U (F with det F > 0), by
/// Newton's iteration X ← ½ (X + X⁻ᵀ) (Higham), the first step scaled by
/// |det X|^(−1/3) when |det X − 1| > 0.1, so that large volume changes converge
/// as fast as small ones.
/// Quadratic convergence: 1 iteration for a pure rotation, 3–4 for strains of
/// a few %. Each iterate is equivariant (X → QX gives QX), so R(QF) = Q R(F)
/// holds to round-off whatever the number of iterations.
fn polar_rotation(f: &Matrix3<f64>) -> Matrix3<f64> {
    match f.try_inverse() {
        Some(inv) => polar_rotation_with(f, &inv.transpose(), f.determinant()),
        None => *f,
    }
}

/// [`polar_rotation`] reusing F⁻ᵀ and det F that the caller already has.
#[inline]
fn polar_rotation_with(f: &Matrix3<f64>, f_inv_t: &Matrix3<f64>, det: f64) -> Matrix3<f64> {
    // Scaling only pays for large volume changes (cbrt is costly).
    let mut x = if (det - 1.0).abs() > 0.1 {
        let g = det.abs().cbrt().recip();
        (f * g + f_inv_t / g) * 0.5
    } else {
        (f + f_inv_t) * 0.5
    };
    // |ΔX| < 1e-8 ⇒ the new iterate is within ~1e-16 (quadratic convergence).
    if (x - f).norm_squared() < 1e-16 {
        return x;
    }
    for _ in 0..40 {
        let Some(inv) = x.try_inverse() else { break };
        let next = (x + inv.transpose()) * 0.5;
        let diff = (next - x).norm_squared();
        x = next;
        if diff < 1e-16 {
            break;
        }
    }
    x
}

impl ReferenceHex8 {
    /// Builds the element from its reference nodal positions (standard order,
    /// see the module docs). Rejects non-finite, collapsed and inverted geometry.
    pub fn new(reference: &[Vector3<f64>; 8]) -> Result<ReferenceHex8, Hex8Error> {
        if reference.iter().any(|x| !x.iter().all(|c| c.is_finite())) {
            return Err(Hex8Error::NonFinite);
        }
        let corner: [f64; 8] = std::array::from_fn(|i| corner_det(reference, i));
        let mean = corner.iter().sum::<f64>() / 8.0;
        let min = corner.iter().cloned().fold(f64::INFINITY, f64::min);
        // Relative test so that the unit does not matter; 1e-10 catches collapsed
        // faces/edges (a true zero up to round-off) as well as tangled elements.
        let relative = if mean > 0.0 {
            min / mean
        } else {
            min.min(mean)
        };
        if relative.is_nan() || relative <= 1e-10 {
            return Err(Hex8Error::Degenerate { jacobian: relative });
        }

        // Uniform gradient and volume by exact 2×2×2 quadrature.
        let mut volume = 0.0;
        let mut integral = [Vector3::zeros(); 8];
        for gp in gauss_points() {
            let j = jacobian(reference, &gp);
            let det = j.determinant();
            if det.is_nan() || det <= 0.0 {
                return Err(Hex8Error::Degenerate {
                    jacobian: det / mean,
                });
            }
            let j_inv_t = j
                .try_inverse()
                .ok_or(Hex8Error::Degenerate { jacobian: 0.0 })?
                .transpose();
            volume += det;
            for (acc, d) in integral.iter_mut().zip(shape_derivatives(&gp).iter()) {
                *acc += j_inv_t * d * det;
            }
        }
        let gradient = integral.map(|g| g / volume);

        // γ_α = (h_α − (h_α · X_j) B̄_j) / 8: annihilates constants and linear fields.
        let mut gamma = [[0.0; 8]; 4];
        for (g, h) in gamma.iter_mut().zip(HOURGLASS_BASE.iter()) {
            let hx: Vector3<f64> = (0..8).map(|i| reference[i] * h[i]).sum();
            for i in 0..8 {
                g[i] = 0.125 * (h[i] - hx.dot(&gradient[i]));
            }
        }

        // Equivalent box: axes from the polar decomposition of the centre
        // Jacobian, half edge lengths |∂X/∂ξ_k| at the centre.
        let j0 = jacobian(reference, &Vector3::zeros());
        let reference_axes = polar_rotation(&j0);
        let inv_half_lengths = [0, 1, 2].map(|k| 1.0 / j0.column(k).norm());

        let gradient_gram = gradient.iter().map(|b| b * b.transpose()).sum();
        let mut hex = ReferenceHex8 {
            reference: *reference,
            gradient,
            volume,
            gamma,
            inv_corner_det: corner.map(|d| 1.0 / d),
            reference_axes,
            inv_half_lengths,
            gradient_gram,
            min_mass_per_density: 0.0,
        };
        hex.min_mass_per_density = hex
            .lumped_masses(1.0)
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        Ok(hex)
    }

    /// Reference volume V₀ (m³), exact for the trilinear geometry.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The uniform gradient vectors B̄_I (1/m).
    pub fn gradient(&self) -> &[Vector3<f64>; 8] {
        &self.gradient
    }

    /// Row-sum lumped masses m_I = ρ ∫ N_I dV₀ (exact 2×2×2 quadrature); they sum
    /// to ρ V₀ and equal ρ V₀ / 8 for a parallelepiped.
    pub fn lumped_masses(&self, density: f64) -> [f64; 8] {
        let mut m = [0.0; 8];
        for gp in gauss_points() {
            let det = jacobian(&self.reference, &gp).determinant();
            for (m_i, n) in m.iter_mut().zip(shape_functions(&gp).iter()) {
                *m_i += density * n * det;
            }
        }
        m
    }

    /// Deformation gradient F = Σ_I x_I ⊗ B̄_I at the centre.
    #[inline]
    pub fn deformation_gradient(&self, x: &[Vector3<f64>; 8]) -> Matrix3<f64> {
        let mut f = Matrix3::zeros();
        for (x_i, b) in x.iter().zip(self.gradient.iter()) {
            f += x_i * b.transpose();
        }
        f
    }

    /// Internal forces, stable time step and energies at current positions `x`
    /// and velocities `v`, for the Neo-Hookean material. `mat` must have passed
    /// [`NeoHookean::validate`] (checked once by the deck layer, not per call).
    /// No heap allocation.
    pub fn compute(
        &self,
        x: &[Vector3<f64>; 8],
        v: &[Vector3<f64>; 8],
        mat: &NeoHookean,
        hg: &HourglassControl,
    ) -> Result<Hex8Response, Hex8Error> {
        self.compute_with(x, v, &mut NeoHookeanLaw::from(mat), hg)
    }

    /// [`Self::compute`] for any constitutive law: `law` gives P(F) and the stored
    /// energy density (a viscous law advances its state in that call, once per
    /// call), and the moduli for the wave speed, the stable-step bound and the
    /// hourglass stiffness (a viscous law's instantaneous ones, so that the step
    /// is stable for the stiffest response). No heap allocation.
    pub fn compute_with<L: SolidLaw>(
        &self,
        x: &[Vector3<f64>; 8],
        v: &[Vector3<f64>; 8],
        law: &mut L,
        hg: &HourglassControl,
    ) -> Result<Hex8Response, Hex8Error> {
        // 1. Kinematics at the centre.
        let mut f = Matrix3::zeros();
        let mut f_dot = Matrix3::zeros();
        for i in 0..8 {
            f += x[i] * self.gradient[i].transpose();
            f_dot += v[i] * self.gradient[i].transpose();
        }
        if !f.iter().chain(f_dot.iter()).all(|c| c.is_finite()) {
            return Err(Hex8Error::NonFinite);
        }
        let j = f.determinant();
        let mut worst = j;
        for i in 0..8 {
            worst = worst.min(corner_det(x, i) * self.inv_corner_det[i]);
        }
        // NaN counts as inverted: a NaN Jacobian must stop the run, never pass.
        if worst.is_nan() || worst <= 0.0 {
            return Err(Hex8Error::Inverted { jacobian: worst });
        }
        let f_inv = f
            .try_inverse()
            .ok_or(Hex8Error::Inverted { jacobian: 0.0 })?;
        let f_inv_t = f_inv.transpose();

        // 2. The material's stress P(F) and stored energy density.
        let moduli = law.moduli();
        let (p, energy_density) = law.stress(&f, &f_inv_t, j);

        // 3. Characteristic length from the current geometry (LS-DYNA: V / A_max).
        let mut max_area: f64 = 0.0;
        for face in FACES {
            let d1 = x[face[2]] - x[face[0]];
            let d2 = x[face[3]] - x[face[1]];
            max_area = max_area.max(0.5 * d1.cross(&d2).norm());
        }
        let length = j * self.volume / max_area;
        // c = sqrt((λ + 2μ)/ρ), as NeoHookean::wave_speed / OgdenProny::wave_speed.
        let c = ((moduli.lambda + 2.0 * moduli.mu) / moduli.density).sqrt();

        // 4. Bulk viscosity on compression: q = ρ l (Q1² l ε̇² − Q2 c ε̇), ε̇ = tr(Ḟ F⁻¹) < 0.
        let vol_rate = (f_dot * f_inv).trace();
        let (q_pressure, q_dt) = if vol_rate < 0.0 {
            let q1sq = BULK_VISCOSITY_QUADRATIC * BULK_VISCOSITY_QUADRATIC;
            let q = moduli.density
                * length
                * (q1sq * length * vol_rate * vol_rate - BULK_VISCOSITY_LINEAR * c * vol_rate);
            (
                q,
                BULK_VISCOSITY_LINEAR * c + q1sq * length * vol_rate.abs(),
            )
        } else {
            (0.0, 0.0)
        };
        let viscous_reduction = c / (q_dt + (q_dt * q_dt + c * c).sqrt());
        let critical_dt = length / c * viscous_reduction;
        // Element eigenvalue bound: uᵀKu ≤ v |u|² (λ tr S + 2μ λ_max S) by
        // Cauchy–Schwarz on tr ε and |ε|; λ_max S ≤ the largest absolute row sum
        // (Gershgorin; exact for the diagonal S of a box).
        let gram = f_inv_t * self.gradient_gram * f_inv;
        let row_max = (0..3).map(|i| gram.row(i).abs().sum()).fold(0.0, f64::max);
        let omega_sq =
            j * self.volume * (moduli.lambda.max(0.0) * gram.trace() + 2.0 * moduli.mu * row_max)
                / (moduli.density * self.min_mass_per_density);
        let critical_dt_bound = 2.0 / omega_sq.sqrt() * viscous_reduction;
        // Cauchy −q I as a Piola stress: −q J F⁻ᵀ.
        let p_visc = f_inv_t * (-q_pressure * j);

        // 5. Hourglass: modal amplitudes in the co-rotated box frame.
        let mut hourglass_forces = [Vector3::zeros(); 8];
        let mut hourglass_energy = 0.0;
        if hg.coefficient > 0.0 {
            let frame = polar_rotation_with(&f, &f_inv_t, j) * self.reference_axes;
            let mut q = [Vector3::zeros(); 4];
            for (q_a, g) in q.iter_mut().zip(self.gamma.iter()) {
                let mut m = Vector3::zeros();
                for i in 0..8 {
                    m += x[i] * g[i];
                }
                *q_a = frame.tr_mul(&m);
            }
            let hourglass_moduli = HourglassModuli {
                young: moduli.young,
                shear: moduli.mu,
                poisson: moduli.poisson,
            };
            let (w, g_local) = hourglass_energy_and_gradient(
                &q,
                self.inv_half_lengths,
                hourglass_moduli,
                hg.coefficient * self.volume,
            );
            hourglass_energy = w;
            let g_global = g_local.map(|g| frame * g);
            for (i, f_i) in hourglass_forces.iter_mut().enumerate() {
                *f_i = g_global
                    .iter()
                    .zip(self.gamma.iter())
                    .map(|(g, gamma)| g * gamma[i])
                    .sum();
            }
            remove_net_moment(x, &mut hourglass_forces);
        }

        // 6. Assemble f_I = V₀ P B̄_I + hourglass + viscosity.
        let mut forces = [Vector3::zeros(); 8];
        let mut bulk_viscosity_forces = [Vector3::zeros(); 8];
        for i in 0..8 {
            let b = self.gradient[i] * self.volume;
            bulk_viscosity_forces[i] = p_visc * b;
            forces[i] = p * b + bulk_viscosity_forces[i] + hourglass_forces[i];
        }

        Ok(Hex8Response {
            forces,
            hourglass_forces,
            bulk_viscosity_forces,
            critical_dt,
            critical_dt_bound,
            volume_ratio: j,
            strain_energy: energy_density * self.volume + hourglass_energy,
            hourglass_energy,
            stress: p,
            deformation_gradient: f,
            energy_density,
        })
    }
}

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
fn hourglass_energy_and_gradient(
    q: &[Vector3<f64>; 4],
    inv_half: [f64; 3],
    moduli: HourglassModuli,
    scale: f64,
) -> (f64, [Vector3<f64>; 4]) {
    let [a, b, c] = inv_half;
    let HourglassModuli {
        young: e,
        shear: mu,
        poisson: nu,
    } = moduli;
    let e_bar = e / (1.0 - nu * nu);
    let third = 1.0 / 3.0;
    let ninth = 1.0 / 9.0;
    let mut g = [Vector3::zeros(); 4];
    let mut w = 0.0;
    // (mode, component, ∂H/∂x factor); components 0 = x, 1 = y, 2 = z.
    // Each row: normal strain e₁, normal strain e₂, the two terms of the shear.
    const FAMILIES: [[(usize, usize, usize); 4]; 3] = [
        // ζ-linear: bending in the xy plane: e₁ = a q₁ₓ, e₂ = b q₀ᵧ, γ = b q₀ₓ + a q₁ᵧ
        [(1, 0, 0), (0, 1, 1), (0, 0, 1), (1, 1, 0)],
        // η-linear: zx plane: e₁ = a q₂ₓ, e₂ = c q₀_z, γ = a q₂_z + c q₀ₓ
        [(2, 0, 0), (0, 2, 2), (2, 2, 0), (0, 0, 2)],
        // ξ-linear: yz plane: e₁ = b q₂ᵧ, e₂ = c q₁_z, γ = c q₁ᵧ + b q₂_z
        [(2, 1, 1), (1, 2, 2), (1, 1, 2), (2, 2, 1)],
    ];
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
    (0.5 * scale * w, g.map(|g| g * scale))
}

/// The small-strain moduli the hourglass stiffness is scaled with.
#[derive(Clone, Copy, Debug)]
struct HourglassModuli {
    young: f64,
    shear: f64,
    poisson: f64,
}

/// Makes a self-equilibrated force set moment-free about the nodal centroid by
/// subtracting the rigid-rotation force field c × r_I with I(c) = M (the
/// Rankin–Nour-Omid projector). The resultant is unchanged (Σ c × r_I = 0), the
/// moment becomes zero, so the forces do no work in any rigid-body motion.
#[inline]
fn remove_net_moment(x: &[Vector3<f64>; 8], forces: &mut [Vector3<f64>; 8]) {
    let centroid: Vector3<f64> = x.iter().sum::<Vector3<f64>>() / 8.0;
    let mut moment = Vector3::zeros();
    let mut inertia = Matrix3::zeros();
    for (x_i, f_i) in x.iter().zip(forces.iter()) {
        let r = x_i - centroid;
        moment += r.cross(f_i);
        inertia += Matrix3::identity() * r.norm_squared() - r * r.transpose();
    }
    if let Some(inv) = inertia.try_inverse() {
        let c = inv * moment;
        for (x_i, f_i) in x.iter().zip(forces.iter_mut()) {
            *f_i -= c.cross(&(x_i - centroid));
        }
    }
}

#[cfg(test)]
pub(super) mod equivalence {
    //! The present kernel (`Hex8::compute_with`) against the one above, on seeded
    //! random elements: distorted references of sizes from 1 mm to 1 m away from
    //! the origin, deformed by a random stretch, a rotation of any angle and
    //! random hourglass patterns, moving (compressing or expanding), a few with
    //! large volume changes (the scaled polar step); Neo-Hookean (two Poisson's
    //! ratios) and Ogden–Prony (the arm's flesh with Maxwell stresses in its
    //! state), hourglass control on, halved and off. Everything must agree to
    //! 1e-12 of its scale: forces of the largest nodal force, energies of the
    //! stored energy, the steps, J, P and F relatively.

    use super::*;
    use crate::fe::elements::hex8::Hex8;
    use crate::fe::materials::{OgdenProny, OgdenPronyStep};
    use nalgebra::{Rotation3, Unit};

    const TOLERANCE: f64 = 1e-12;

    pub(crate) fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// The natural-coordinate cube (nodes at ±1).
    pub(crate) fn unit_cube() -> [Vector3<f64>; 8] {
        NATURAL_COORDINATES.map(|c| Vector3::new(c[0], c[1], c[2]))
    }

    /// The cube's nodes moved so that every kernel must refuse them: inverted at a
    /// corner, mirrored (J < 0), flattened (J = 0), a NaN node, an infinite node.
    pub(crate) fn bad_elements() -> [[Vector3<f64>; 8]; 5] {
        let cube = unit_cube();
        let mut corner = cube;
        corner[6] = Vector3::new(-0.8, -0.7, -0.9);
        let mut nan = cube;
        nan[2].z = f64::NAN;
        let mut far = cube;
        far[5].x = f64::INFINITY;
        [
            corner,
            cube.map(|p| Vector3::new(-p.x, p.y, p.z)),
            cube.map(|p| Vector3::new(p.x, p.y, 0.0)),
            nan,
            far,
        ]
    }

    /// One random case: reference nodes, current nodes, velocities.
    pub(crate) type Case = ([Vector3<f64>; 8], [Vector3<f64>; 8], [Vector3<f64>; 8]);

    pub(crate) fn case(u: &mut impl FnMut() -> f64, index: usize) -> Case {
        let size = 10f64.powf(-3.0 + 1.5 * (u() + 1.0));
        let offset = Vector3::new(u(), u(), u()) * 3.0 * size;
        let shape = Matrix3::identity() + Matrix3::from_fn(|_, _| 0.2 * u());
        let reference: [Vector3<f64>; 8] = std::array::from_fn(|i| {
            let n = NATURAL_COORDINATES[i];
            let p = Vector3::new(n[0], n[1], n[2]) + Vector3::new(u(), u(), u()) * 0.15;
            shape * p * (0.5 * size) + offset
        });
        // Every fourth case changes its volume by more than 10 %.
        let stretch = if index % 4 == 0 { 1.0 + 0.3 * u() } else { 1.0 };
        let f = (Matrix3::identity() + Matrix3::from_fn(|_, _| 0.05 * u())) * stretch;
        let q = Rotation3::from_axis_angle(
            &Unit::new_normalize(Vector3::new(u(), u(), u()) + Vector3::new(0.0, 0.0, 1e-3)),
            std::f64::consts::PI * u(),
        );
        let translation = Vector3::new(u(), u(), u()) * size;
        let hourglass = 0.01 * size * (u() + 1.0);
        let x = reference.map(|p| q * (f * p) + translation);
        let x: [Vector3<f64>; 8] = std::array::from_fn(|i| {
            let h = Vector3::new(
                HOURGLASS_BASE[0][i] * u() + HOURGLASS_BASE[3][i] * u(),
                HOURGLASS_BASE[1][i] * u() + HOURGLASS_BASE[2][i] * u(),
                HOURGLASS_BASE[2][i] * u() + HOURGLASS_BASE[0][i] * u(),
            );
            x[i] + q * h * hourglass
        });
        let rate = 10f64.powf(2.0 * u());
        let v = std::array::from_fn(|i| {
            (reference[i] - offset) * (rate * u()) + Vector3::new(u(), u(), u()) * (rate * size)
        });
        (reference, x, v)
    }

    fn max_norm(v: &[Vector3<f64>; 8]) -> f64 {
        v.iter().map(|f| f.norm()).fold(0.0, f64::max)
    }

    fn assert_same(new: &Hex8Response, old: &Hex8Response, what: &str) {
        let force_scale = max_norm(&old.forces).max(max_norm(&old.hourglass_forces));
        for (name, a, b) in [
            ("forces", &new.forces, &old.forces),
            ("hourglass", &new.hourglass_forces, &old.hourglass_forces),
            (
                "bulk",
                &new.bulk_viscosity_forces,
                &old.bulk_viscosity_forces,
            ),
        ] {
            for i in 0..8 {
                let d = (a[i] - b[i]).norm();
                assert!(
                    d <= TOLERANCE * force_scale,
                    "{what}: {name}[{i}] {} vs {} (scale {force_scale})",
                    a[i],
                    b[i]
                );
            }
        }
        let relative = |a: f64, b: f64, scale: f64| (a - b).abs() <= TOLERANCE * scale;
        let energy = old.strain_energy.abs().max(old.hourglass_energy.abs());
        assert!(
            relative(new.strain_energy, old.strain_energy, energy),
            "{what}: energy"
        );
        assert!(
            relative(new.hourglass_energy, old.hourglass_energy, energy),
            "{what}: hourglass energy {} vs {}",
            new.hourglass_energy,
            old.hourglass_energy
        );
        let density = old.energy_density.abs();
        assert!(
            relative(new.energy_density, old.energy_density, density),
            "{what}: W"
        );
        for (name, a, b) in [
            ("critical_dt", new.critical_dt, old.critical_dt),
            (
                "critical_dt_bound",
                new.critical_dt_bound,
                old.critical_dt_bound,
            ),
            ("volume_ratio", new.volume_ratio, old.volume_ratio),
        ] {
            assert!(relative(a, b, b.abs()), "{what}: {name} {a} vs {b}");
        }
        assert!(
            (new.stress - old.stress).norm() <= TOLERANCE * old.stress.norm(),
            "{what}: P"
        );
        let f_scale = old.deformation_gradient.norm();
        assert!(
            (new.deformation_gradient - old.deformation_gradient).norm() <= TOLERANCE * f_scale,
            "{what}: F"
        );
    }

    fn controls() -> [HourglassControl; 3] {
        [1.0, 0.5, 0.0].map(|coefficient| HourglassControl { coefficient })
    }

    #[test]
    fn neo_hookean_kernel_matches_the_previous_one() {
        let mut u = rng(0x2545_F491_4F6C_DD1D);
        let materials = [
            NeoHookean {
                density: 2000.0,
                young: 1.8e10,
                poisson: 0.3,
            },
            NeoHookean {
                density: 1100.0,
                young: 2.0e5,
                poisson: 0.45,
            },
        ];
        let mut compressing = 0;
        for index in 0..400 {
            let (reference, x, v) = case(&mut u, index);
            let new = Hex8::new(&reference).unwrap();
            let old = ReferenceHex8::new(&reference).unwrap();
            for mat in &materials {
                for hg in controls() {
                    let a = new.compute(&x, &v, mat, &hg).unwrap();
                    let b = old.compute(&x, &v, mat, &hg).unwrap();
                    if b.bulk_viscosity_forces.iter().any(|f| f.norm() > 0.0) {
                        compressing += 1;
                    }
                    assert_same(&a, &b, &format!("case {index}, ν {}, {hg:?}", mat.poisson));
                }
            }
        }
        // Both branches of the bulk viscosity were exercised.
        assert!(compressing > 400 && compressing < 2000, "{compressing}");
    }

    #[test]
    fn ogden_prony_kernel_matches_the_previous_one() {
        let mut u = rng(0x9E37_79B9_7F4A_7C15);
        let mat = OgdenProny::viva_plus_flesh();
        let moduli = mat.element_moduli();
        let dt = 1e-4;
        let factors = mat.step_factors(dt);
        let mut near_one = 0;
        for index in 0..200 {
            let (reference, x, v) = case(&mut u, index);
            let new = Hex8::new(&reference).unwrap();
            let old = ReferenceHex8::new(&reference).unwrap();
            // A committed state with Maxwell stresses in it: a few steps of the
            // reference kernel at this deformation.
            let mut committed = mat.initial_state();
            for _ in 0..3 {
                let mut law = OgdenPronyStep::new(&mat, moduli, &factors, &mut committed);
                old.compute_with(&x, &v, &mut law, &HourglassControl::default())
                    .unwrap();
            }
            for hg in controls() {
                let (mut s_new, mut s_old) = (committed.clone(), committed.clone());
                let mut law_new = OgdenPronyStep::new(&mat, moduli, &factors, &mut s_new);
                let a = new.compute_with(&x, &v, &mut law_new, &hg).unwrap();
                let d_new = law_new.dissipated();
                let mut law_old = OgdenPronyStep::new(&mat, moduli, &factors, &mut s_old);
                let b = old.compute_with(&x, &v, &mut law_old, &hg).unwrap();
                let d_old = law_old.dissipated();
                let what = format!("case {index}, {hg:?}");
                let f_scale = b.deformation_gradient.norm();
                assert!(
                    (a.deformation_gradient - b.deformation_gradient).norm() <= 1e-15 * f_scale,
                    "{what}: F"
                );
                // Near J = 1 the law's volumetric stress K(1 − 1/J) cancels: a
                // relative difference δ in F (≈ 2e-16, above) becomes δ/|J − 1| in P,
                // in either kernel. Those cases are compared on F only.
                if (b.volume_ratio - 1.0).abs() < 1e-2 {
                    near_one += 1;
                    continue;
                }
                assert_same(&a, &b, &what);
                assert!(
                    (d_new - d_old).abs() <= TOLERANCE * d_old.abs(),
                    "{what}: dissipated"
                );
            }
        }
        // Most cases were compared in full.
        assert!(near_one < 3 * 40, "{near_one} evaluations near J = 1");
    }

    #[test]
    fn the_vector_unit_copies_give_the_baseline_bits() {
        // `Hex8::evaluate` runs the kernel compiled for the widest vector unit the
        // processor has; `Hex8::kernel` here is the baseline (SSE2) build. The same
        // operations in the same order: every output equal (== on each float).
        let mut u = rng(0xD1B5_4A32_D192_ED03);
        let mat = NeoHookeanLaw::from(&NeoHookean {
            density: 1100.0,
            young: 2.0e5,
            poisson: 0.45,
        });
        for index in 0..200 {
            let (reference, x, v) = case(&mut u, index);
            let hex = Hex8::new(&reference).unwrap();
            let (x, v) = (super::super::to_nodal(&x), super::super::to_nodal(&v));
            for hg in controls() {
                let (mut wide, mut base) = Default::default();
                let a = hex.evaluate(&x, &v, &mut mat.clone(), &hg, &mut wide);
                let b = hex.kernel::<_, super::super::sums::Portable>(
                    &x,
                    &v,
                    &mut mat.clone(),
                    &hg,
                    &mut base,
                );
                assert_eq!(a, b, "case {index}");
                assert_eq!(wide, base, "case {index}");
            }
        }
    }

    #[test]
    fn both_kernels_reject_the_same_elements() {
        // Inverted at a corner, mirrored, flattened, NaN: the same error and value.
        let mat = NeoHookean {
            density: 1000.0,
            young: 1e6,
            poisson: 0.3,
        };
        let cube = unit_cube();
        let (new, old) = (
            Hex8::new(&cube).unwrap(),
            ReferenceHex8::new(&cube).unwrap(),
        );
        let rest = [Vector3::zeros(); 8];
        for x in bad_elements() {
            let hg = HourglassControl::default();
            assert_eq!(
                new.compute(&x, &rest, &mat, &hg).unwrap_err(),
                old.compute(&x, &rest, &mat, &hg).unwrap_err()
            );
        }
    }
}
