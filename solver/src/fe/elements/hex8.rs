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

mod batch;
mod hourglass;
mod lanes;
mod mat3;
mod polar;
#[cfg(test)]
mod reference;
mod sums;

pub use batch::{batch_pays, interleave, lane, prefetch, Errors4, NodalLanes, Nodes4, LANES};
pub use polar::polar_rotation;

use hourglass::{hourglass_energy_and_gradient, HourglassModuli};
use mat3::Columns;
use sums::Sums;

/// Eight nodal vectors as a structure of arrays: `n[k][i]` is component k
/// (x, y, z) of node i. The element's loops over its nodes then run over
/// contiguous `[f64; 8]` rows, which the compiler turns into vector instructions.
pub type Nodal = [[f64; 8]; 3];

/// `[Vector3; 8]` (one vector per node) as [`Nodal`].
#[inline]
pub fn to_nodal(v: &[Vector3<f64>; 8]) -> Nodal {
    let mut n = [[0.0; 8]; 3];
    for (i, v) in v.iter().enumerate() {
        n[0][i] = v.x;
        n[1][i] = v.y;
        n[2][i] = v.z;
    }
    n
}

/// [`Nodal`] as `[Vector3; 8]`.
#[inline]
pub fn from_nodal(n: &Nodal) -> [Vector3<f64>; 8] {
    let mut v = [Vector3::zeros(); 8];
    for (i, v) in v.iter_mut().enumerate() {
        *v = Vector3::new(n[0][i], n[1][i], n[2][i]);
    }
    v
}

// The kernel's helpers are written as plain loops over fixed-size arrays, not
// with closures (`array::from_fn`, `map`): a closure handed to a library function
// is not always inlined into the AVX2 copy of the kernel and then runs
// as an out-of-line baseline call per element.

/// Σ_i a_i b_i over the eight nodes, summed as a vector unit does (lanes four
/// apart, then two, then one), so that it stays in vector registers.
#[inline(always)]
fn dot8(a: &[f64; 8], b: &[f64; 8]) -> f64 {
    let mut p = [0.0; 8];
    for i in 0..8 {
        p[i] = a[i] * b[i];
    }
    sum8(&p)
}

/// Σ_i a_i over the eight nodes, in the order of [`dot8`].
#[inline(always)]
fn sum8(p: &[f64; 8]) -> f64 {
    let mut s4 = [0.0; 4];
    for i in 0..4 {
        s4[i] = p[i] + p[i + 4];
    }
    (s4[0] + s4[2]) + (s4[1] + s4[3])
}

/// For each corner, the nodes at the minus and plus ends of its edges along
/// ξ, η, ζ: the corner Jacobian's columns are x₊ − x₋ (up to a factor ½), the
/// same at both ends of an edge, so 8 corner determinants need 12 edge vectors.
const CORNER_EDGES: [[(usize, usize); 8]; 3] = {
    let mut e = [[(0, 0); 8]; 3];
    let mut c = 0;
    while c < 8 {
        let mut axis = 0;
        while axis < 3 {
            let n = CORNER_NEIGHBOURS[c][axis];
            e[axis][c] = if NATURAL_COORDINATES[c][axis] < 0.0 {
                (c, n)
            } else {
                (n, c)
            };
            axis += 1;
        }
        c += 1;
    }
    e
};

/// The hexahedron's forces on its eight nodes by part, as a structure of arrays
/// ([`Nodal`]): what the engine keeps of an evaluation. All three are internal
/// forces f_int (the nodes receive −f).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hex8Forces {
    /// V₀ P B̄_I: the divergence of the material's stress.
    pub stress: Nodal,
    /// The hourglass forces.
    pub hourglass: Nodal,
    /// The bulk-viscosity forces; exactly zero unless `compressing`.
    pub bulk_viscosity: Nodal,
    /// Whether the element is being compressed (the bulk viscosity acts).
    pub compressing: bool,
}

/// What an evaluation gives besides the nodal forces ([`Hex8::evaluate`]); the
/// fields are those of [`Hex8Response`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hex8Scalars {
    pub critical_dt: f64,
    pub critical_dt_bound: f64,
    pub volume_ratio: f64,
    pub hourglass_energy: f64,
    pub energy_density: f64,
    pub stress: Matrix3<f64>,
    pub deformation_gradient: Matrix3<f64>,
}

/// One 8-node hexahedron: reference data precomputed once.
///
/// Layout: what every evaluation reads comes first, node-indexed data as
/// structure of arrays (`[f64; 8]` per component or mode); the reference nodes
/// and the gradient as vectors (set-up and queries only) come last, so that an
/// evaluation touches the fewest cache lines. `repr(C)` keeps that order, so
/// that the per-step data (up to `gradient_gram`) are one range of memory, which
/// `Hex8::prefetch` asks for in one loop.
#[derive(Clone, Debug)]
#[repr(C)]
pub struct Hex8 {
    /// Uniform gradient by component: `b[j][I]` = (B̄_I)_j.
    b: [[f64; 8]; 3],
    /// Flanagan–Belytschko hourglass shape vectors γ_α (orthogonal to linear
    /// fields), by mode.
    gamma: [[f64; 8]; 4],
    /// 1 / (reference corner Jacobian determinant), for the corner volume ratios.
    inv_corner_det: [f64; 8],
    /// Reference volume V₀.
    volume: f64,
    /// min_I ∫ N_I dV₀: the smallest lumped mass per unit density.
    min_mass_per_density: f64,
    /// 2 / (edge length) along ξ, η, ζ: the ∂ξ/∂x of the equivalent box.
    inv_half_lengths: [f64; 3],
    /// Rotation from the element's reference axes (ξ, η, ζ directions) to global.
    reference_axes: Columns,
    /// Σ_I B̄_I B̄_Iᵀ, for the stable-step bound.
    gradient_gram: Columns,
    /// Reference nodal positions X_I.
    reference: [Vector3<f64>; 8],
    /// Uniform gradient B̄_I = (1/V₀) ∫ ∂N_I/∂X dV₀ (as `b`, one vector per node).
    gradient: [Vector3<f64>; 8],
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

/// The eight corner determinants of [`corner_det`] from [`Nodal`] positions, as
/// e_ξ · (e_η × e_ζ) of the corner's edges oriented from minus to plus (the
/// same value: flipping an edge and the sign of [`corner_det`] cancel).
#[inline(always)]
fn corner_dets(x: &Nodal) -> [f64; 8] {
    // e[axis][k][c]: component k of corner c's edge along `axis`.
    let mut e = [[[0.0; 8]; 3]; 3];
    for axis in 0..3 {
        for k in 0..3 {
            for c in 0..8 {
                let (minus, plus) = CORNER_EDGES[axis][c];
                e[axis][k][c] = x[k][plus] - x[k][minus];
            }
        }
    }
    let [[ax, ay, az], [bx, by, bz], [cx, cy, cz]] = e;
    let mut d = [0.0; 8];
    for i in 0..8 {
        d[i] = ax[i] * (by[i] * cz[i] - bz[i] * cy[i])
            + ay[i] * (bz[i] * cx[i] - bx[i] * cz[i])
            + az[i] * (bx[i] * cy[i] - by[i] * cx[i]);
    }
    d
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
        let reference_axes = mat3::columns(&polar_rotation(&j0));
        let inv_half_lengths = [0, 1, 2].map(|k| 1.0 / j0.column(k).norm());

        let gradient_gram = mat3::columns(&gradient.iter().map(|b| b * b.transpose()).sum());
        let mut hex = Hex8 {
            b: std::array::from_fn(|j| std::array::from_fn(|i| gradient[i][j])),
            gamma,
            inv_corner_det: corner.map(|d| 1.0 / d),
            volume,
            min_mass_per_density: 0.0,
            inv_half_lengths,
            reference_axes,
            gradient_gram,
            reference: *reference,
            gradient,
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
    #[inline]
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
    #[inline]
    pub fn compute_with<L: SolidLaw>(
        &self,
        x: &[Vector3<f64>; 8],
        v: &[Vector3<f64>; 8],
        law: &mut L,
        hg: &HourglassControl,
    ) -> Result<Hex8Response, Hex8Error> {
        let mut f = Hex8Forces::default();
        let s = self.evaluate(&to_nodal(x), &to_nodal(v), law, hg, &mut f)?;
        let mut total = f.stress;
        for (k, row) in total.iter_mut().enumerate() {
            for (i, t) in row.iter_mut().enumerate() {
                *t += f.bulk_viscosity[k][i] + f.hourglass[k][i];
            }
        }
        Ok(Hex8Response {
            forces: from_nodal(&total),
            hourglass_forces: from_nodal(&f.hourglass),
            bulk_viscosity_forces: from_nodal(&f.bulk_viscosity),
            critical_dt: s.critical_dt,
            critical_dt_bound: s.critical_dt_bound,
            volume_ratio: s.volume_ratio,
            strain_energy: s.energy_density * self.volume + s.hourglass_energy,
            hourglass_energy: s.hourglass_energy,
            stress: s.stress,
            deformation_gradient: s.deformation_gradient,
            energy_density: s.energy_density,
        })
    }

    /// The element's kernel, what [`Self::compute_with`] and the engine call:
    /// nodal positions `x` and velocities `v` as [`Nodal`], the nodal forces by
    /// part written into `forces` (in place: the engine keeps them per element, and
    /// moving them through a return value costs a copy of 600 bytes), the rest
    /// returned. On an error `forces` is unspecified. No heap allocation.
    ///
    /// On x86-64 the kernel is compiled twice — for AVX2 and for the baseline
    /// SSE2 — and the AVX2 copy runs where the processor has it: a row of eight
    /// nodes is then two registers instead of four, and the eight-node sums and the
    /// 3 × 3 algebra (`mat3.rs`: a padded column is one register) are AVX
    /// intrinsics (`sums.rs`). The two give the same results: the operations
    /// and their order are written out (the sums of [`dot8`]), and Rust never fuses
    /// a multiply and an add, so the wider unit only does the same operations
    /// several at a time. (An AVX-512 copy was slower: the compiler vectorized it
    /// with gathers.)
    #[inline]
    pub fn evaluate<L: SolidLaw>(
        &self,
        x: &Nodal,
        v: &Nodal,
        law: &mut L,
        hg: &HourglassControl,
        forces: &mut Hex8Forces,
    ) -> Result<Hex8Scalars, Hex8Error> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked on the line above).
                return unsafe { self.evaluate_avx2(x, v, law, hg, forces) };
            }
        }
        self.kernel::<L, sums::Portable>(x, v, law, hg, forces)
    }

    /// [`Self::kernel`] compiled for AVX2 (without FMA, which would change the bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2<L: SolidLaw>(
        &self,
        x: &Nodal,
        v: &Nodal,
        law: &mut L,
        hg: &HourglassControl,
        forces: &mut Hex8Forces,
    ) -> Result<Hex8Scalars, Hex8Error> {
        self.kernel::<L, sums::Avx2>(x, v, law, hg, forces)
    }

    /// The kernel itself (see [`Self::evaluate`]).
    #[inline(always)]
    fn kernel<L: SolidLaw, S: Sums>(
        &self,
        x: &Nodal,
        v: &Nodal,
        law: &mut L,
        hg: &HourglassControl,
        forces: &mut Hex8Forces,
    ) -> Result<Hex8Scalars, Hex8Error> {
        // 1. Kinematics at the centre, by padded columns (mat3): F_kj = Σ_I x_kI B̄_jI,
        // Ḟ likewise; the padding lane is Σ 0 · 0.
        let b = &self.b;
        let z = &mat3::ZERO8;
        let xs = [&x[0], &x[1], &x[2], z];
        let vs = [&v[0], &v[1], &v[2], z];
        let f = [
            S::dot8x4v(xs, [&b[0], &b[0], &b[0], z]),
            S::dot8x4v(xs, [&b[1], &b[1], &b[1], z]),
            S::dot8x4v(xs, [&b[2], &b[2], &b[2], z]),
        ];
        let f_dot = [
            S::dot8x4v(vs, [&b[0], &b[0], &b[0], z]),
            S::dot8x4v(vs, [&b[1], &b[1], &b[1], z]),
            S::dot8x4v(vs, [&b[2], &b[2], &b[2], z]),
        ];
        let (f_columns, f_dot_columns) = (mat3::store::<S>(&f), mat3::store::<S>(&f_dot));
        let mut finite = true;
        for (a, b) in f_columns.iter().zip(&f_dot_columns) {
            for k in 0..3 {
                finite &= a[k].is_finite() & b[k].is_finite();
            }
        }
        // A NaN or infinite node always reaches F or Ḟ (no B̄ row is zero).
        if !finite {
            return Err(Hex8Error::NonFinite);
        }
        let Some((f_inv_t, j)) = mat3::inverse_transpose::<S>(&f) else {
            return Err(Hex8Error::Inverted { jacobian: 0.0 });
        };
        // The co-rotated frame's polar iteration is the kernel's longest chain of
        // dependent operations (3–4 Newton steps, a division each): started first,
        // so that the processor does the independent work below (corner checks,
        // stress, stable steps, stress forces) while it runs. Same operations as
        // anywhere else, so the same results.
        let hourglass_on = hg.coefficient > 0.0;
        let rotation = if hourglass_on {
            polar::polar_rotation_with::<S>(&f, &f_inv_t, j)
        } else {
            f
        };
        let corners = corner_dets(x);
        let mut worst = j;
        for (d, inv) in corners.iter().zip(&self.inv_corner_det) {
            worst = worst.min(d * inv);
        }
        // NaN counts as inverted: a NaN Jacobian must stop the run, never pass.
        if worst.is_nan() || worst <= 0.0 {
            return Err(Hex8Error::Inverted { jacobian: worst });
        }

        // 2. The material's stress P(F) and stored energy density.
        let moduli = law.moduli();
        let f_m = mat3::matrix(&f_columns);
        let (p_m, energy_density) = law.stress(&f_m, &mat3::matrix(&mat3::store::<S>(&f_inv_t)), j);

        // 3. Characteristic length from the current geometry (LS-DYNA: V / A_max);
        // the largest area from the largest squared one (one square root: the
        // root is monotonic, so the same value).
        let mut max_area_sq: f64 = 0.0;
        for face in FACES {
            let mut d1 = [0.0; 3];
            let mut d2 = [0.0; 3];
            for k in 0..3 {
                d1[k] = x[k][face[2]] - x[k][face[0]];
                d2[k] = x[k][face[3]] - x[k][face[1]];
            }
            let n = [
                d1[1] * d2[2] - d1[2] * d2[1],
                d1[2] * d2[0] - d1[0] * d2[2],
                d1[0] * d2[1] - d1[1] * d2[0],
            ];
            max_area_sq = max_area_sq.max(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        }
        let max_area = 0.5 * max_area_sq.sqrt();
        let length = j * self.volume / max_area;
        // c = sqrt((λ + 2μ)/ρ), as NeoHookean::wave_speed / OgdenProny::wave_speed,
        // a constant of the law (not recomputed per element).
        let c = moduli.wave_speed;

        // 4. Bulk viscosity on compression: q = ρ l (Q1² l ε̇² − Q2 c ε̇),
        // ε̇ = tr(Ḟ F⁻¹) = Ḟ : F⁻ᵀ < 0.
        let vol_rate = mat3::double_dot::<S>(&f_dot, &f_inv_t);
        let compressing = vol_rate < 0.0;
        let (q_pressure, viscous_reduction) = if compressing {
            let q1sq = BULK_VISCOSITY_QUADRATIC * BULK_VISCOSITY_QUADRATIC;
            let q = moduli.density
                * length
                * (q1sq * length * vol_rate * vol_rate - BULK_VISCOSITY_LINEAR * c * vol_rate);
            let q_dt = BULK_VISCOSITY_LINEAR * c + q1sq * length * vol_rate.abs();
            (q, c / (q_dt + (q_dt * q_dt + c * c).sqrt()))
        } else {
            // c / (0 + sqrt(c²)) is exactly 1.
            (0.0, 1.0)
        };
        let critical_dt = length / c * viscous_reduction;
        // Element eigenvalue bound: uᵀKu ≤ v |u|² (λ tr S + 2μ λ_max S) by
        // Cauchy–Schwarz on tr ε and |ε|; λ_max S ≤ the largest absolute row sum
        // (Gershgorin; exact for the diagonal S of a box). S = F⁻ᵀ G F⁻¹ =
        // A (F⁻ᵀ)ᵀ with A = F⁻ᵀ G, column q of S = A (row q of F⁻ᵀ); S is symmetric,
        // its upper triangle is used.
        let a = mat3::mul::<S>(&f_inv_t, &mat3::load::<S>(&self.gradient_gram));
        let f_inv = mat3::transpose::<S>(&f_inv_t);
        let gram = [
            S::store(mat3::mul_vec::<S>(&a, f_inv[0])),
            S::store(mat3::mul_vec::<S>(&a, f_inv[1])),
            S::store(mat3::mul_vec::<S>(&a, f_inv[2])),
        ];
        let (s00, s11, s22) = (gram[0][0], gram[1][1], gram[2][2]);
        let (s01, s12, s02) = (gram[1][0], gram[2][1], gram[2][0]);
        let row_max = (s00.abs() + s01.abs() + s02.abs())
            .max(s01.abs() + s11.abs() + s12.abs())
            .max(s02.abs() + s12.abs() + s22.abs());
        let omega_sq = j
            * self.volume
            * (moduli.lambda.max(0.0) * (s00 + s11 + s22) + 2.0 * moduli.mu * row_max)
            / (moduli.density * self.min_mass_per_density);
        let critical_dt_bound = 2.0 / omega_sq.sqrt() * viscous_reduction;

        // 5. f_I = V₀ P B̄_I (+ the viscous pressure's −q J V₀ F⁻ᵀ B̄_I).
        let pv = mat3::scale::<S>(&mat3::load::<S>(&mat3::columns(&p_m)), self.volume);
        forces.stress = nodal_product(&mat3::store::<S>(&pv), &self.b);
        forces.compressing = compressing;
        forces.bulk_viscosity = if compressing {
            // Cauchy −q I as a Piola stress: −q J F⁻ᵀ.
            let pq = mat3::scale::<S>(&f_inv_t, -q_pressure * j * self.volume);
            nodal_product(&mat3::store::<S>(&pq), &self.b)
        } else {
            [[0.0; 8]; 3]
        };

        // 6. Hourglass: modal amplitudes in the co-rotated box frame.
        let mut hourglass_energy = 0.0;
        if hourglass_on {
            let frame = mat3::mul::<S>(&rotation, &mat3::load::<S>(&self.reference_axes));
            let gm = &self.gamma;
            let m = [
                S::dot8x4v(xs, [&gm[0], &gm[0], &gm[0], z]),
                S::dot8x4v(xs, [&gm[1], &gm[1], &gm[1], z]),
                S::dot8x4v(xs, [&gm[2], &gm[2], &gm[2], z]),
                S::dot8x4v(xs, [&gm[3], &gm[3], &gm[3], z]),
            ];
            // frameᵀ m: mat3::mul_vec on the transpose, the order of a dot product.
            let frame_t = mat3::transpose::<S>(&frame);
            let mut q = [mat3::ZERO; 4];
            for a in 0..4 {
                q[a] = S::store(mat3::mul_vec::<S>(&frame_t, m[a]));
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
            let g = [
                mat3::mul_vec::<S>(&frame, S::load(&g_local[0])),
                mat3::mul_vec::<S>(&frame, S::load(&g_local[1])),
                mat3::mul_vec::<S>(&frame, S::load(&g_local[2])),
                mat3::mul_vec::<S>(&frame, S::load(&g_local[3])),
            ];
            forces.hourglass = hourglass::nodal_forces::<S>(x, &self.gamma, &m, &g);
        } else {
            forces.hourglass = [[0.0; 8]; 3];
        }

        Ok(Hex8Scalars {
            critical_dt,
            critical_dt_bound,
            volume_ratio: j,
            hourglass_energy,
            energy_density,
            stress: p_m,
            deformation_gradient: f_m,
        })
    }
}

/// (A B̄_I)_k for all nodes: the nodal vectors of a matrix applied to the gradient.
#[inline(always)]
fn nodal_product(a: &Columns, b: &[[f64; 8]; 3]) -> Nodal {
    let mut n = [[0.0; 8]; 3];
    for k in 0..3 {
        let (a0, a1, a2) = (a[0][k], a[1][k], a[2][k]);
        for i in 0..8 {
            n[k][i] = a0 * b[0][i] + a1 * b[1][i] + a2 * b[2][i];
        }
    }
    n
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
