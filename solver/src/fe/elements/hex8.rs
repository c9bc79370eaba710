//! 8-node hexahedron for bone and soft tissue (docs/model.md §6), explicit dynamics.
//!
//! Formulation (the why is in `docs/solid-element.md`):
//!
//! * **Total Lagrangian, one-point (reduced) integration with the
//!   Flanagan–Belytschko uniform gradient**: F = Σ_I x_I ⊗ B̄_I with
//!   B̄_I = (1/V₀) ∫ ∂N_I/∂X dV₀ (exact 2×2×2 quadrature, once, in the
//!   reference configuration); f_int,I = V₀ P(F) B̄_I with P = ∂W/∂F.
//!   Objective for any rotation and exact for the patch test on distorted meshes
//!   (V₀ B̄_I = ∮ N_I N dA, so interior nodes cancel and boundary nodes receive
//!   the consistent traction).
//! * **Assumed-strain, physically scaled hourglass stiffness** (after
//!   Belytschko & Bindeman 1993) in a co-rotational frame: the four
//!   Flanagan–Belytschko hourglass modes γ_α, their amplitudes measured in the
//!   element's current rotation (polar decomposition of F), an energy that
//!   treats each family of hourglass strains as a plate in plane stress and keeps
//!   only the non-locking shear terms. One element through the thickness then
//!   bends exactly like Euler–Bernoulli in pure bending, for any ν. The
//!   hourglass forces are projected to zero resultant and zero moment (Rankin &
//!   Nour-Omid), so they do no work in rigid-body motion.
//! * **Bulk viscosity** (LS-DYNA defaults Q1 = 1.5, Q2 = 0.06, compression only)
//!   uses the nodal velocities; its forces are part of `forces` and reported apart.
//!
//! Node order (standard hexahedron, natural coordinates (ξ, η, ζ)):
//! node 0 (−1,−1,−1), 1 (+1,−1,−1), 2 (+1,+1,−1), 3 (−1,+1,−1),
//! 4 (−1,−1,+1), 5 (+1,−1,+1), 6 (+1,+1,+1), 7 (−1,+1,+1):
//! the bottom face 0-1-2-3 counter-clockwise seen from +ζ, the top face 4-5-6-7
//! above it. A right-handed (positive volume) element has this order with
//! (ξ, η, ζ) along a right-handed (x, y, z).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::fe::materials::{NeoHookean, NeoHookeanLaw, SolidLaw};

/// Natural coordinates (ξ, η, ζ) of the eight nodes.
pub const NATURAL_COORDINATES: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// The six faces, each counter-clockwise seen from outside.
pub const FACES: [[usize; 4]; 6] = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 5, 4],
    [1, 2, 6, 5],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
];

/// For each corner, its neighbours along ξ, η, ζ (for the corner Jacobians).
const CORNER_NEIGHBOURS: [[usize; 3]; 8] = [
    [1, 3, 4],
    [0, 2, 5],
    [3, 1, 6],
    [2, 0, 7],
    [5, 7, 0],
    [4, 6, 1],
    [7, 5, 2],
    [6, 4, 3],
];

/// The hourglass base vectors h_α at the nodes: ηζ, ζξ, ξη, ξηζ.
const HOURGLASS_BASE: [[f64; 8]; 4] = {
    let mut h = [[0.0; 8]; 4];
    let mut i = 0;
    while i < 8 {
        let [xi, eta, zeta] = NATURAL_COORDINATES[i];
        h[0][i] = eta * zeta;
        h[1][i] = zeta * xi;
        h[2][i] = xi * eta;
        h[3][i] = xi * eta * zeta;
        i += 1;
    }
    h
};

/// Linear bulk-viscosity coefficient (LS-DYNA default Q2 = 0.06).
pub const BULK_VISCOSITY_LINEAR: f64 = 0.06;
/// Quadratic bulk-viscosity coefficient (LS-DYNA default Q1 = 1.5; enters squared).
pub const BULK_VISCOSITY_QUADRATIC: f64 = 1.5;

/// Trilinear shape functions N_I(ξ, η, ζ) = (1 + ξ_I ξ)(1 + η_I η)(1 + ζ_I ζ)/8.
pub fn shape_functions(xi: &Vector3<f64>) -> [f64; 8] {
    let mut n = [0.0; 8];
    for (n_i, c) in n.iter_mut().zip(NATURAL_COORDINATES.iter()) {
        *n_i = 0.125 * (1.0 + c[0] * xi.x) * (1.0 + c[1] * xi.y) * (1.0 + c[2] * xi.z);
    }
    n
}

/// Derivatives ∂N_I/∂ξ of the shape functions with respect to (ξ, η, ζ).
pub fn shape_derivatives(xi: &Vector3<f64>) -> [Vector3<f64>; 8] {
    let mut d = [Vector3::zeros(); 8];
    for (d_i, c) in d.iter_mut().zip(NATURAL_COORDINATES.iter()) {
        let (a, b, g) = (1.0 + c[0] * xi.x, 1.0 + c[1] * xi.y, 1.0 + c[2] * xi.z);
        *d_i = Vector3::new(c[0] * b * g, a * c[1] * g, a * b * c[2]) * 0.125;
    }
    d
}

/// Jacobian J_ij = ∂x_i/∂ξ_j = Σ_I x_I ⊗ ∂N_I/∂ξ of the trilinear map at ξ.
pub fn jacobian(nodes: &[Vector3<f64>; 8], xi: &Vector3<f64>) -> Matrix3<f64> {
    let d = shape_derivatives(xi);
    let mut j = Matrix3::zeros();
    for (x, d_i) in nodes.iter().zip(d.iter()) {
        j += x * d_i.transpose();
    }
    j
}

/// The 2×2×2 Gauss points (weights 1). Exact for ∫ ∂N/∂X dV, ∫ N dV and V of a
/// trilinear hexahedron (the integrands are at most cubic in each coordinate).
fn gauss_points() -> [Vector3<f64>; 8] {
    let g = 1.0 / 3f64.sqrt();
    NATURAL_COORDINATES.map(|c| Vector3::new(c[0] * g, c[1] * g, c[2] * g))
}

/// Hourglass control of the one-point element.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct HourglassControl {
    /// Scale on the physical (assumed-strain) hourglass stiffness. 1 is the
    /// physical value: exact pure bending of one element through the thickness
    /// (like LS-DYNA's type 6 with QM = 1). 0 switches hourglass control off.
    pub coefficient: f64,
}

impl Default for HourglassControl {
    fn default() -> Self {
        HourglassControl { coefficient: 1.0 }
    }
}

impl HourglassControl {
    /// The coefficient must be finite and ≥ 0.
    pub fn validate(&self) -> Result<(), Hex8Error> {
        if self.coefficient.is_finite() && self.coefficient >= 0.0 {
            Ok(())
        } else {
            Err(Hex8Error::InvalidHourglassCoefficient {
                value: self.coefficient,
            })
        }
    }
}

/// Why an element cannot be built or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Hex8Error {
    /// The reference geometry has zero, negative or non-finite Jacobian somewhere
    /// (collapsed, tangled or wrongly ordered nodes). `jacobian` is the smallest
    /// corner Jacobian determinant relative to the mean one (1 for a cube).
    #[error(
        "degenerate or inverted reference hexahedron: smallest relative corner Jacobian {jacobian}"
    )]
    Degenerate { jacobian: f64 },
    /// The current configuration is inverted: `jacobian` is the smallest of the
    /// centre J = det F and the corner volume ratios, ≤ 0.
    #[error("inverted element: Jacobian {jacobian} <= 0")]
    Inverted { jacobian: f64 },
    /// A node position or velocity is NaN or infinite.
    #[error("non-finite nodal position or velocity")]
    NonFinite,
    /// Hourglass coefficient negative or not finite.
    #[error("hourglass coefficient: {value} must be finite and >= 0")]
    InvalidHourglassCoefficient { value: f64 },
}

/// What one element evaluation returns to the engine.
#[derive(Clone, Debug, PartialEq)]
pub struct Hex8Response {
    /// Internal nodal forces f_int (N): stress divergence + hourglass + bulk
    /// viscosity. The integrator applies −f_int.
    pub forces: [Vector3<f64>; 8],
    /// The hourglass part of `forces` (for hourglass energy: ∫ f_hg·v dt).
    pub hourglass_forces: [Vector3<f64>; 8],
    /// The bulk-viscosity part of `forces` (dissipative; zero unless the element
    /// is being compressed).
    pub bulk_viscosity_forces: [Vector3<f64>; 8],
    /// Element stable time step (s): l / (Q + sqrt(Q² + c²)), l = current volume /
    /// largest current face area, c the dilatational wave speed, Q the bulk
    /// viscosity term (0 when not compressing, so l/c at rest).
    pub critical_dt: f64,
    /// A bound on the step below which this element alone is stable:
    /// 2/ω_max of its one-point stiffness with its own lumped masses, from
    /// ω² ≤ v (λ tr S + 2μ λ_max S) / m_min, S = Σ_I b_I b_Iᵀ (b_I = F⁻ᵀ B̄_I, the
    /// current gradients; exact for a cube). By the element eigenvalue theorem
    /// an assembled mesh is stable below the smallest of these — unlike
    /// `critical_dt`, which for ν ≳ 0.4 or one-element-thick regions exceeds the
    /// true limit (docs/solid-element.md §4). Includes the bulk-viscosity term
    /// like `critical_dt`.
    pub critical_dt_bound: f64,
    /// J = det F at the centre (current / reference volume).
    pub volume_ratio: f64,
    /// Stored energy (J): V₀ W(F) + the hourglass energy (for a viscous law W
    /// includes the energy held in its Maxwell springs).
    pub strain_energy: f64,
    /// The hourglass part of `strain_energy` (J).
    pub hourglass_energy: f64,
    /// The material's first Piola–Kirchhoff stress P(F) at the centre [Pa]: the
    /// law's stress, without the bulk viscosity's pressure ([`cauchy_stress`]
    /// turns it into σ).
    pub stress: Matrix3<f64>,
    /// The deformation gradient F at the centre.
    pub deformation_gradient: Matrix3<f64>,
    /// The material's stored energy per unit reference volume W(F) [J/m³]
    /// (without the hourglass energy; a viscous law's includes its Maxwell springs).
    pub energy_density: f64,
}

/// Cauchy (true) stress σ = P Fᵀ / J of the first Piola–Kirchhoff stress `p` at
/// the deformation gradient `f` (J = det F > 0) [Pa].
pub fn cauchy_stress(p: &Matrix3<f64>, f: &Matrix3<f64>) -> Matrix3<f64> {
    p * f.transpose() / f.determinant()
}

/// Von Mises equivalent stress √(3/2 s:s) of a stress `sigma` [Pa], s = σ − (tr σ/3) I
/// its deviator: |σ₁₁| in uniaxial stress, √3 τ in pure shear. The symmetric part
/// is used (σ is symmetric up to round-off).
pub fn von_mises(sigma: &Matrix3<f64>) -> f64 {
    let sym = (sigma + sigma.transpose()) * 0.5;
    let dev = sym - Matrix3::identity() * (sym.trace() / 3.0);
    (1.5 * dev.norm_squared()).sqrt()
}

/// One 8-node hexahedron: reference data precomputed once.
#[derive(Clone, Debug)]
pub struct Hex8 {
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
pub fn polar_rotation(f: &Matrix3<f64>) -> Matrix3<f64> {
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

impl Hex8 {
    /// Builds the element from its reference nodal positions (standard order,
    /// see the module docs). Rejects non-finite, collapsed and inverted geometry.
    pub fn new(reference: &[Vector3<f64>; 8]) -> Result<Hex8, Hex8Error> {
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
        let mut hex = Hex8 {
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
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn tissue() -> NeoHookean {
        NeoHookean {
            density: 1100.0,
            young: 2.0e5,
            poisson: 0.3,
        }
    }

    #[test]
    fn von_mises_of_uniaxial_pure_shear_and_hydrostatic_states() {
        // Uniaxial σ₁₁ with equal lateral stresses: |σ₁₁ − σ₂₂|; pure shear τ: √3 τ;
        // a hydrostatic stress has no deviator.
        let uniaxial = Matrix3::from_diagonal(&Vector3::new(7.0, 2.0, 2.0));
        assert!((von_mises(&uniaxial) - 5.0).abs() < 1e-12);
        let mut shear = Matrix3::zeros();
        shear[(0, 1)] = 3.0;
        shear[(1, 0)] = 3.0;
        assert!((von_mises(&shear) - 3.0 * 3f64.sqrt()).abs() < 1e-12);
        assert!(von_mises(&(Matrix3::identity() * -4.0)).abs() < 1e-12);
    }

    #[test]
    fn cauchy_stress_is_the_force_per_current_area() {
        // F = diag(2, 1, 1): a nominal (Piola) P₁₁ = 10 on the reference area is
        // σ₁₁ = P₁₁ F₁₁ / J = 10 on the current area (the area across x is unchanged
        // while J = 2); P₂₂ = 4 on a face twice as large now: σ₂₂ = 4 · 1/2 = 2.
        let f = Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, 1.0));
        let p = Matrix3::from_diagonal(&Vector3::new(10.0, 4.0, 0.0));
        let sigma = cauchy_stress(&p, &f);
        assert_eq!(sigma, Matrix3::from_diagonal(&Vector3::new(10.0, 2.0, 0.0)));
    }

    fn unit_cube() -> [Vector3<f64>; 8] {
        NATURAL_COORDINATES.map(|c| Vector3::new(c[0] + 1.0, c[1] + 1.0, c[2] + 1.0) * 0.5)
    }

    /// A box [0,a]×[0,b]×[0,c].
    fn brick(a: f64, b: f64, c: f64) -> [Vector3<f64>; 8] {
        NATURAL_COORDINATES.map(|n| {
            Vector3::new(
                (n[0] + 1.0) * 0.5 * a,
                (n[1] + 1.0) * 0.5 * b,
                (n[2] + 1.0) * 0.5 * c,
            )
        })
    }

    /// A general distorted hexahedron (non-planar faces, no symmetry).
    fn distorted() -> [Vector3<f64>; 8] {
        [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.1, 0.1, -0.05),
            Vector3::new(1.2, 0.9, 0.1),
            Vector3::new(-0.1, 1.0, 0.05),
            Vector3::new(0.05, -0.1, 0.9),
            Vector3::new(0.95, 0.05, 1.1),
            Vector3::new(1.15, 1.2, 1.0),
            Vector3::new(0.1, 0.95, 1.2),
        ]
    }

    fn sample_f() -> Matrix3<f64> {
        Matrix3::new(1.10, 0.20, -0.05, 0.03, 0.95, 0.15, -0.10, 0.07, 1.12)
    }

    fn at_rest() -> [Vector3<f64>; 8] {
        [Vector3::zeros(); 8]
    }

    fn map(nodes: &[Vector3<f64>; 8], f: &Matrix3<f64>, c: Vector3<f64>) -> [Vector3<f64>; 8] {
        nodes.map(|x| f * x + c)
    }

    fn max_norm(v: &[Vector3<f64>; 8]) -> f64 {
        v.iter().map(|f| f.norm()).fold(0.0, f64::max)
    }

    #[test]
    fn shape_functions_partition_unity_and_interpolate() {
        // Kronecker property at the nodes, Σ N = 1 and Σ ∂N/∂ξ = 0 anywhere,
        // and exact interpolation of a linear field (independent: the field itself).
        for (j, c) in NATURAL_COORDINATES.iter().enumerate() {
            let n = shape_functions(&Vector3::new(c[0], c[1], c[2]));
            for (i, n_i) in n.iter().enumerate() {
                assert!((n_i - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        let nodes = distorted();
        let field = |x: &Vector3<f64>| 3.0 - 2.0 * x.x + 0.5 * x.y + 4.0 * x.z;
        for p in [
            Vector3::new(0.3, -0.7, 0.2),
            Vector3::new(-0.9, 0.1, 0.95),
            Vector3::zeros(),
        ] {
            let n = shape_functions(&p);
            assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            let d: Vector3<f64> = shape_derivatives(&p).iter().sum();
            assert!(d.norm() < 1e-15);
            // The point of the distorted element at p, and the interpolated field there.
            let x: Vector3<f64> = (0..8).map(|i| nodes[i] * n[i]).sum();
            let interp: f64 = (0..8).map(|i| field(&nodes[i]) * n[i]).sum();
            assert!((interp - field(&x)).abs() < 1e-13);
        }
    }

    #[test]
    fn shape_derivatives_match_finite_differences() {
        let p = Vector3::new(0.2, -0.4, 0.7);
        let d = shape_derivatives(&p);
        let h = 1e-6;
        for k in 0..3 {
            let mut pp = p;
            let mut pm = p;
            pp[k] += h;
            pm[k] -= h;
            let (np, nm) = (shape_functions(&pp), shape_functions(&pm));
            for i in 0..8 {
                assert!(((np[i] - nm[i]) / (2.0 * h) - d[i][k]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn reference_volume_of_frustum_and_its_affine_image() {
        // Square frustum, bottom side s0 = 2 at z = 0, top side s1 = 1 at z = h = 1.5:
        // V = h/3 (s0² + s0 s1 + s1²) = 0.5 · 7 = 3.5 (independent formula; planar faces,
        // and the trilinear map of a frustum fills it exactly).
        let (s0, s1, h) = (2.0, 1.0, 1.5);
        let frustum: [Vector3<f64>; 8] = std::array::from_fn(|i| {
            let [xi, eta, zeta] = NATURAL_COORDINATES[i];
            let s = if zeta < 0.0 { s0 } else { s1 };
            Vector3::new(
                0.5 * s * xi,
                0.5 * s * eta,
                if zeta < 0.0 { 0.0 } else { h },
            )
        });
        let v = Hex8::new(&frustum).unwrap().volume();
        assert!((v - 3.5).abs() < 1e-12, "V = {v}");
        // An affine image multiplies the volume by det A (independent: det of a 3×3).
        let a = Matrix3::new(1.2, 0.3, -0.1, 0.0, 0.9, 0.25, 0.1, -0.2, 1.1);
        let v_a = Hex8::new(&map(&frustum, &a, Vector3::new(5.0, -1.0, 2.0)))
            .unwrap()
            .volume();
        assert!((v_a - 3.5 * a.determinant()).abs() < 1e-12, "V = {v_a}");
        // Box: a·b·c, and lumped masses ρV/8 each.
        let hex = Hex8::new(&brick(0.3, 0.2, 0.1)).unwrap();
        assert!((hex.volume() - 0.006).abs() < 1e-15);
        for m in hex.lumped_masses(1000.0) {
            assert!((m - 0.75).abs() < 1e-12);
        }
    }

    #[test]
    fn distorted_volume_against_tetrahedra_and_masses_sum() {
        // Independent value for warped (non-planar) faces, where a tetrahedral
        // split is not exact: V = ∫ det J dξ by a 40³-cell midpoint rule, a
        // different quadrature converging at O(h²) (≈ 1e-4 relative here).
        let nodes = distorted();
        let hex = Hex8::new(&nodes).unwrap();
        let n = 40;
        let mut v = 0.0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let c = |m: usize| -1.0 + (2.0 * m as f64 + 1.0) / n as f64;
                    v += jacobian(&nodes, &Vector3::new(c(i), c(j), c(k))).determinant();
                }
            }
        }
        v *= (2.0 / n as f64).powi(3);
        assert!(
            (hex.volume() - v).abs() < 1e-4 * v,
            "{} vs {v}",
            hex.volume()
        );
        let m: f64 = hex.lumped_masses(2.0).iter().sum();
        assert!((m - 2.0 * hex.volume()).abs() < 1e-12);
    }

    #[test]
    fn element_patch_test_reproduces_uniform_stress_and_traction() {
        // x = F X + c on a distorted element: the element sees exactly F, P(F),
        // no hourglass, and nodal forces equal the consistent traction
        // ∮ N_I P N dA (computed independently by Gauss quadrature over the six
        // bilinear faces, N dA = ∂X/∂s × ∂X/∂t ds dt).
        let mat = tissue();
        let nodes = distorted();
        let hex = Hex8::new(&nodes).unwrap();
        let f = sample_f();
        let x = map(&nodes, &f, Vector3::new(0.3, -0.2, 1.0));
        let r = hex
            .compute(&x, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        assert!((hex.deformation_gradient(&x) - f).norm() < 1e-13);
        assert!((r.volume_ratio - f.determinant()).abs() < 1e-13);
        assert!(max_norm(&r.hourglass_forces) < 1e-9 * mat.young * hex.volume());
        let p = mat.first_piola(&f);
        let g = 1.0 / 3f64.sqrt();
        let mut traction = [Vector3::zeros(); 8];
        for face in FACES {
            for (s, t) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
                // Bilinear face map: corners 0..3 at (s,t) = (−1,−1), (1,−1), (1,1), (−1,1).
                let w = [
                    (1.0 - s) * (1.0 - t),
                    (1.0 + s) * (1.0 - t),
                    (1.0 + s) * (1.0 + t),
                    (1.0 - s) * (1.0 + t),
                ]
                .map(|v| 0.25 * v);
                let ds = [-(1.0 - t), 1.0 - t, 1.0 + t, -(1.0 + t)].map(|v| 0.25 * v);
                let dt = [-(1.0 - s), -(1.0 + s), 1.0 + s, 1.0 - s].map(|v| 0.25 * v);
                let xs: Vector3<f64> = (0..4).map(|k| nodes[face[k]] * ds[k]).sum();
                let xt: Vector3<f64> = (0..4).map(|k| nodes[face[k]] * dt[k]).sum();
                let n_da = xs.cross(&xt);
                for k in 0..4 {
                    traction[face[k]] += p * n_da * w[k];
                }
            }
        }
        let scale = p.norm() * hex.volume();
        for (i, (f, t)) in r.forces.iter().zip(traction.iter()).enumerate() {
            assert!((f - t).norm() < 1e-12 * scale, "node {i}: {f} vs {t}");
        }
        let energy = mat.strain_energy_density(&f) * hex.volume();
        assert!((r.strain_energy - energy).abs() < 1e-12 * energy.abs());
    }

    #[test]
    fn multi_element_patch_with_distorted_interior_nodes() {
        // 3×3×3 block of the unit cube, the 8 interior nodes moved by up to 0.1 of
        // the spacing; x = F X. Every element reports P(F); the assembled
        // internal force vanishes at interior nodes and equals P·N·(tributary
        // area) at boundary nodes (tributary area on a face of the flat block:
        // product of h/2 at the ends and h inside, summed over the faces a node lies on).
        use crate::fe::mesh;
        let mat = tissue();
        let n = 3;
        let (nodes, elements) =
            mesh::distorted_patch(Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0));
        let h = 1.0 / n as f64;
        let f = sample_f();
        let x: Vec<Vector3<f64>> = nodes.iter().map(|p| f * p).collect();
        let p = mat.first_piola(&f);
        let mut assembled = vec![Vector3::zeros(); nodes.len()];
        for e in &elements {
            let hex = Hex8::new(&mesh::element_nodes(&nodes, e)).unwrap();
            let r = hex
                .compute(
                    &mesh::element_nodes(&x, e),
                    &at_rest(),
                    &mat,
                    &HourglassControl::default(),
                )
                .unwrap();
            assert!((hex.deformation_gradient(&mesh::element_nodes(&x, e)) - f).norm() < 1e-12);
            for (k, &node) in e.iter().enumerate() {
                assembled[node] += r.forces[k];
            }
        }
        let tributary = |i: usize| if i == 0 || i == n { 0.5 * h } else { h };
        let scale = p.norm();
        for k in 0..=n {
            for j in 0..=n {
                for i in 0..=n {
                    let idx = mesh::node_index([n, n, n], i, j, k);
                    let mut expected = Vector3::zeros();
                    let ijk = [i, j, k];
                    for axis in 0..3 {
                        for (end, sign) in [(0, -1.0), (n, 1.0)] {
                            if ijk[axis] == end {
                                let others: f64 = (0..3)
                                    .filter(|&a| a != axis)
                                    .map(|a| tributary(ijk[a]))
                                    .product();
                                let mut normal = Vector3::zeros();
                                normal[axis] = sign;
                                expected += p * normal * others;
                            }
                        }
                    }
                    assert!(
                        (assembled[idx] - expected).norm() < 1e-12 * scale,
                        "node ({i},{j},{k}): {} vs {}",
                        assembled[idx],
                        expected
                    );
                }
            }
        }
    }

    #[test]
    fn rigid_rotation_is_stress_free() {
        // 90° about a skew axis plus a translation, on a distorted element:
        // J = 1 and no force at all (independent value: zero).
        let mat = tissue();
        let nodes = distorted();
        let hex = Hex8::new(&nodes).unwrap();
        for angle in [90.0f64, 37.0, 179.0] {
            let q = Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(Vector3::new(0.3, -1.0, 0.7)),
                angle.to_radians(),
            );
            let x = map(&nodes, q.matrix(), Vector3::new(2.0, -3.0, 0.5));
            let r = hex
                .compute(&x, &at_rest(), &mat, &HourglassControl::default())
                .unwrap();
            assert!((r.volume_ratio - 1.0).abs() < 1e-13);
            assert!(
                max_norm(&r.forces) < 1e-9 * mat.young * hex.volume(),
                "{angle}°: {:?}",
                r.forces
            );
            assert!(r.strain_energy.abs() < 1e-9 * mat.young * hex.volume());
        }
    }

    /// The cube with an hourglass mode α of amplitude δ in direction `dir`.
    fn hourglassed(alpha: usize, dir: usize, delta: f64) -> [Vector3<f64>; 8] {
        let mut x = unit_cube();
        for (i, xi) in x.iter_mut().enumerate() {
            xi[dir] += delta * HOURGLASS_BASE[alpha][i];
        }
        x
    }

    #[test]
    fn every_hourglass_mode_is_resisted() {
        // The 12 hourglass patterns (4 modes × 3 directions) are zero-energy for
        // one-point integration; with control, each gets a restoring force
        // (f·Δx > 0) and f·Δx = 2 × hourglass energy (quadratic energy).
        let mat = tissue();
        let hex = Hex8::new(&unit_cube()).unwrap();
        let delta = 1e-4;
        for alpha in 0..4 {
            for dir in 0..3 {
                let x = hourglassed(alpha, dir, delta);
                let r = hex
                    .compute(&x, &at_rest(), &mat, &HourglassControl::default())
                    .unwrap();
                let work: f64 = (0..8)
                    .map(|i| r.hourglass_forces[i].dot(&(x[i] - unit_cube()[i])))
                    .sum();
                assert!(work > 0.0, "mode {alpha} dir {dir} not resisted");
                assert!(
                    (work - 2.0 * r.hourglass_energy).abs() < 1e-3 * work,
                    "mode {alpha} dir {dir}"
                );
                // The one-point part alone would not see it: F is the identity.
                assert!((hex.deformation_gradient(&x) - Matrix3::identity()).norm() < 1e-15);
                // Without control the element offers no resistance (the reason for it).
                let free = hex
                    .compute(&x, &at_rest(), &mat, &HourglassControl { coefficient: 0.0 })
                    .unwrap();
                assert!(max_norm(&free.forces) < 1e-12 * mat.young);
            }
        }
    }

    #[test]
    fn hourglass_ignores_rigid_and_linear_fields() {
        let mat = tissue();
        let nodes = distorted();
        let hex = Hex8::new(&nodes).unwrap();
        let q = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(1.0, 1.0, 0.0)),
            1.2,
        );
        for f in [
            Matrix3::identity(),
            *q.matrix(),
            sample_f(),
            q.matrix() * sample_f(),
        ] {
            let r = hex
                .compute(
                    &map(&nodes, &f, Vector3::new(1.0, 2.0, 3.0)),
                    &at_rest(),
                    &mat,
                    &HourglassControl::default(),
                )
                .unwrap();
            assert!(max_norm(&r.hourglass_forces) < 1e-10 * mat.young);
            assert!(r.hourglass_energy.abs() < 1e-15 * mat.young);
        }
    }

    #[test]
    fn hourglass_forces_do_no_work_in_rigid_motion_and_are_objective() {
        // An element carrying an hourglass deformation, then moved rigidly:
        // Σ f_hg · (v₀ + ω × x) = 0 (zero resultant and zero moment), and the
        // forces rotate with the element: f(Qx) = Q f(x).
        let mat = tissue();
        let hex = Hex8::new(&unit_cube()).unwrap();
        let mut x = hourglassed(2, 0, 0.02);
        for (i, xi) in x.iter_mut().enumerate() {
            xi[1] += 0.015 * HOURGLASS_BASE[0][i];
            xi[2] -= 0.01 * HOURGLASS_BASE[3][i];
        }
        let r = hex
            .compute(&x, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        let scale = max_norm(&r.hourglass_forces);
        assert!(scale > 0.0);
        let v0 = Vector3::new(0.3, -1.0, 2.0);
        let omega = Vector3::new(-0.7, 0.4, 1.1);
        let power: f64 = (0..8)
            .map(|i| r.hourglass_forces[i].dot(&(v0 + omega.cross(&x[i]))))
            .sum();
        assert!(power.abs() < 1e-12 * scale, "power {power}");
        let q = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.2, 0.9, -0.4)),
            1.4,
        );
        let xq = map(&x, q.matrix(), Vector3::new(0.1, 0.2, 0.3));
        let rq = hex
            .compute(&xq, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        for i in 0..8 {
            assert!((rq.forces[i] - q * r.forces[i]).norm() < 1e-9 * max_norm(&r.forces));
        }
        assert!((rq.hourglass_energy - r.hourglass_energy).abs() < 1e-12 * r.hourglass_energy);
    }

    #[test]
    fn forces_are_the_gradient_of_the_stored_energy() {
        // Independent value: central finite differences of `strain_energy`
        // (V₀ W(F) + W_hg) with respect to every nodal coordinate. A distorted
        // element, turned 60° and carrying a small general deformation with all
        // hourglass modes: the forces (stress + hourglass) must be ∂E/∂x, up to the
        // terms the co-rotated hourglass neglects (the frame's own derivative and
        // the moment projection), which are second order in the hourglass amplitude.
        let mat = tissue();
        let nodes = distorted();
        let hex = Hex8::new(&nodes).unwrap();
        let q = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.4, 0.3, -1.0)),
            60f64.to_radians(),
        );
        let small = Matrix3::new(
            1.002, 0.001, -0.0005, 0.0003, 0.999, 0.0015, -0.001, 0.0007, 1.001,
        );
        let mut x = map(&nodes, &(q.matrix() * small), Vector3::new(0.1, 0.2, 0.3));
        for (i, xi) in x.iter_mut().enumerate() {
            let h = Vector3::new(
                HOURGLASS_BASE[2][i] + 0.5 * HOURGLASS_BASE[3][i],
                HOURGLASS_BASE[0][i],
                -HOURGLASS_BASE[1][i],
            );
            *xi += q * h * 1e-4;
        }
        let hg = HourglassControl::default();
        let r = hex.compute(&x, &at_rest(), &mat, &hg).unwrap();
        assert!(r.hourglass_energy > 0.0);
        let step = 1e-7;
        let scale = max_norm(&r.forces);
        let scale_hg = max_norm(&r.hourglass_forces);
        assert!(
            scale_hg > 0.01 * scale,
            "the hourglass part must matter in this test"
        );
        for i in 0..8 {
            for k in 0..3 {
                let (mut xp, mut xm) = (x, x);
                xp[i][k] += step;
                xm[i][k] -= step;
                let rp = hex.compute(&xp, &at_rest(), &mat, &hg).unwrap();
                let rm = hex.compute(&xm, &at_rest(), &mat, &hg).unwrap();
                let fd = (rp.strain_energy - rm.strain_energy) / (2.0 * step);
                assert!(
                    (fd - r.forces[i][k]).abs() < 1e-4 * scale,
                    "node {i} dir {k}: FD {fd} vs {}",
                    r.forces[i][k]
                );
                // The hourglass part on its own, against its own energy.
                let fd_hg = (rp.hourglass_energy - rm.hourglass_energy) / (2.0 * step);
                let err_hg = (fd_hg - r.hourglass_forces[i][k]).abs();
                assert!(
                    err_hg < 1e-3 * scale_hg,
                    "node {i} dir {k}: FD {fd_hg} vs {}",
                    r.hourglass_forces[i][k]
                );
            }
        }
    }

    #[test]
    fn one_element_pure_bending_matches_euler_bernoulli() {
        // A beam segment a × b × c (length a along x, height b), nodes placed on
        // the Euler–Bernoulli pure-bending field u_x = −κ x y with its anticlastic
        // contraction u_z = ν κ y z (axes through the centre; the quadratic parts
        // of u_y are rigid at the nodes). Independent value: bending energy
        // ½ E I κ² a, I = c b³/12. Without the anticlastic term (ε_zz held at 0,
        // a plate strip) it is ½ E/(1−ν²) I κ² a. The one-point part sees F = I;
        // everything is carried by the hourglass stiffness.
        let mat = tissue();
        let nu = mat.poisson;
        let (a, b, c) = (0.4, 0.1, 0.05);
        let centre = Vector3::new(a, b, c) * 0.5;
        let nodes = brick(a, b, c);
        let hex = Hex8::new(&nodes).unwrap();
        let kappa = 1e-3;
        let eb = 0.5 * mat.young * (c * b.powi(3) / 12.0) * kappa * kappa * a;
        for (anticlastic, expected) in [(1.0, eb), (0.0, eb / (1.0 - nu * nu))] {
            let x = nodes.map(|p| {
                let r = p - centre;
                p + Vector3::new(
                    -kappa * r.x * r.y,
                    0.0,
                    anticlastic * nu * kappa * r.y * r.z,
                )
            });
            let r = hex
                .compute(&x, &at_rest(), &mat, &HourglassControl::default())
                .unwrap();
            assert!((hex.deformation_gradient(&x) - Matrix3::identity()).norm() < 1e-15);
            assert!(
                (r.strain_energy - expected).abs() < 1e-6 * expected,
                "{} vs {expected}",
                r.strain_energy
            );
            // The same beam segment meshed at an angle (reference and deformed
            // nodes rotated by Q): the element's own axes make it the same energy.
            let q = Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, -0.5)),
                0.9,
            );
            let rotated = Hex8::new(&nodes.map(|p| q * p)).unwrap();
            let rr = rotated
                .compute(
                    &x.map(|p| q * p),
                    &at_rest(),
                    &mat,
                    &HourglassControl::default(),
                )
                .unwrap();
            assert!(
                (rr.strain_energy - expected).abs() < 1e-6 * expected,
                "rotated mesh: {} vs {expected}",
                rr.strain_energy
            );
        }
    }

    #[test]
    fn inverted_and_degenerate_elements_are_rejected() {
        let mat = tissue();
        let cube = unit_cube();
        let hex = Hex8::new(&cube).unwrap();
        // Node 6 pushed through the opposite corner: inverted at that corner.
        let mut x = cube;
        x[6] = Vector3::new(-0.5, -0.5, -0.5);
        assert!(
            matches!(hex.compute(&x, &at_rest(), &mat, &HourglassControl::default()), Err(Hex8Error::Inverted { jacobian }) if jacobian <= 0.0)
        );
        // Whole element mirrored: J = −1 at the centre.
        let mirrored = cube.map(|p| Vector3::new(-p.x, p.y, p.z));
        assert!(
            matches!(hex.compute(&mirrored, &at_rest(), &mat, &HourglassControl::default()), Err(Hex8Error::Inverted { jacobian }) if jacobian < 0.0)
        );
        // Flattened to a plane: J = 0.
        let flat = cube.map(|p| Vector3::new(p.x, p.y, 0.0));
        assert!(matches!(
            hex.compute(&flat, &at_rest(), &mat, &HourglassControl::default()),
            Err(Hex8Error::Inverted { .. })
        ));
        // NaN position.
        let mut nan = cube;
        nan[3].y = f64::NAN;
        assert_eq!(
            hex.compute(&nan, &at_rest(), &mat, &HourglassControl::default()),
            Err(Hex8Error::NonFinite)
        );
        // Reference: collapsed top face, mirrored ordering, a tangled node, NaN.
        let collapsed = cube.map(|p| Vector3::new(p.x, p.y, 0.0));
        assert!(matches!(
            Hex8::new(&collapsed),
            Err(Hex8Error::Degenerate { .. })
        ));
        assert!(matches!(
            Hex8::new(&mirrored),
            Err(Hex8Error::Degenerate { .. })
        ));
        let mut tangled = cube;
        tangled[6] = Vector3::new(0.1, 0.1, 0.1);
        assert!(matches!(
            Hex8::new(&tangled),
            Err(Hex8Error::Degenerate { .. })
        ));
        assert_eq!(Hex8::new(&nan).unwrap_err(), Hex8Error::NonFinite);
        assert!(Hex8Error::Inverted { jacobian: -0.5 }
            .to_string()
            .contains("-0.5"));
    }

    #[test]
    fn critical_dt_is_length_over_wave_speed() {
        // Cube of side L: l = V/A_max = L, dt = L/c. Brick: l = abc / max face = smallest edge.
        let mat = tissue();
        let side = 0.02;
        let cube = unit_cube().map(|p| p * side);
        let r = Hex8::new(&cube)
            .unwrap()
            .compute(&cube, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        assert!((r.critical_dt - side / mat.wave_speed()).abs() < 1e-12 * r.critical_dt);
        // The bound for a free cube is its exact limit h sqrt(ρ/(3λ+2μ)) (the
        // dilatation mode, see tests/solid_stability.rs).
        let (lambda, mu) = mat.lame();
        let exact = side * (mat.density / (3.0 * lambda + 2.0 * mu)).sqrt();
        assert!(
            (r.critical_dt_bound - exact).abs() < 1e-12 * exact,
            "{} vs {exact}",
            r.critical_dt_bound
        );
        let b = brick(0.3, 0.05, 0.1);
        let rb = Hex8::new(&b)
            .unwrap()
            .compute(&b, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        assert!((rb.critical_dt - 0.05 / mat.wave_speed()).abs() < 1e-12 * rb.critical_dt);
        // Compressed to half its height the cube's step halves (current geometry).
        let squashed = cube.map(|p| Vector3::new(p.x, p.y, 0.5 * p.z));
        let rs = Hex8::new(&cube)
            .unwrap()
            .compute(&squashed, &at_rest(), &mat, &HourglassControl::default())
            .unwrap();
        assert!((rs.critical_dt - 0.5 * side / mat.wave_speed()).abs() < 1e-12 * rs.critical_dt);
    }

    #[test]
    fn bulk_viscosity_dissipates_only_in_compression() {
        let mat = tissue();
        let cube = unit_cube();
        let hex = Hex8::new(&cube).unwrap();
        // Uniform compression rate ε̇ = −10 /s along z: v_z = −10 z.
        let v = cube.map(|p| Vector3::new(0.0, 0.0, -10.0 * p.z));
        let r = hex
            .compute(&cube, &v, &mat, &HourglassControl::default())
            .unwrap();
        // Internal-force power f·v > 0: the viscous force takes energy out.
        let power: f64 = (0..8).map(|i| r.bulk_viscosity_forces[i].dot(&v[i])).sum();
        // Independent value: q = ρ l (Q1² l ε̇² + Q2 c |ε̇|), power = q |ε̇| V.
        let c = mat.wave_speed();
        let q = mat.density * (1.5 * 1.5 * 100.0 + 0.06 * c * 10.0);
        assert!((power - q * 10.0).abs() < 1e-9 * power, "{power}");
        assert!(r.critical_dt < 1.0 / c);
        // Expansion: none.
        let v_out = v.map(|w| -w);
        let r_out = hex
            .compute(&cube, &v_out, &mat, &HourglassControl::default())
            .unwrap();
        assert!(max_norm(&r_out.bulk_viscosity_forces) == 0.0);
        assert!((r_out.critical_dt - 1.0 / c).abs() < 1e-12);
    }

    #[test]
    fn hourglass_coefficient_is_validated() {
        assert!(HourglassControl::default().validate().is_ok());
        assert!(HourglassControl { coefficient: -0.1 }.validate().is_err());
        assert!(HourglassControl {
            coefficient: f64::NAN
        }
        .validate()
        .is_err());
        let s = serde_json::to_string(&HourglassControl::default()).unwrap();
        assert_eq!(s, r#"{"coefficient":1.0}"#);
    }
}
