//! Hill-type muscle line element (docs/model.md §3): contractile element with force–length
//! and force–velocity laws, parallel elastic element, parallel damping; no tendon.
//!
//! The laws are free functions of normalised quantities so that other code (the arm
//! model's moment estimates, small-signal stiffness and damping at 88°, test plants)
//! can use them without an FE model. Conventions (docs/model.md §2): lengthening velocity is
//! positive, stresses in Pa, lengths in m.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub mod batch;
mod exp;

/// Group parameters of a muscle material (docs/model.md §3, Table 2 `muscle_material`), SI units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleMaterial {
    /// Maximum isometric stress σ_max [Pa] (Table 2 gives MPa).
    pub sigma_max: f64,
    /// Concentric shape factor C_short.
    pub c_short: f64,
    /// Eccentric shape factor C_leng.
    pub c_leng: f64,
    /// Eccentric force plateau C_mvl (f_V → C_mvl for fast lengthening).
    pub c_mvl: f64,
    /// Strain of the parallel element at which it reaches σ_max, PE_max.
    pub pe_max: f64,
    /// Shape factor of the parallel element C_pe.
    pub c_pe: f64,
    /// Parallel damping D [N s/m²]; σ_d = (D / l_opt)·V.
    pub damping: f64,
    /// Maximum shortening velocity in optimum lengths per second (docs/model.md §3: 5).
    #[serde(default = "default_v_max")]
    pub v_max_lopt_per_s: f64,
}

fn default_v_max() -> f64 {
    5.0
}

impl MuscleMaterial {
    /// Table 2's flexor group in SI units (`paper_tables.json` `muscle_material`):
    /// the reference material of the engine's tests and benchmarks. The arm reads
    /// its materials from `solver/data/arm.json`.
    pub fn table2_flexor() -> MuscleMaterial {
        MuscleMaterial {
            sigma_max: 0.5e6,
            c_short: 0.3,
            c_leng: 0.005,
            c_mvl: 1.35,
            pe_max: 0.8,
            c_pe: 6.15,
            damping: 4000.0,
            v_max_lopt_per_s: 5.0,
        }
    }

    /// Checks the parameters; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("sigma_max", self.sigma_max),
            ("c_short", self.c_short),
            ("c_leng", self.c_leng),
            ("c_mvl", self.c_mvl),
            ("pe_max", self.pe_max),
            ("c_pe", self.c_pe),
            ("v_max_lopt_per_s", self.v_max_lopt_per_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name}: {v} must be positive"));
            }
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(format!("damping: {} must be ≥ 0", self.damping));
        }
        Ok(())
    }
}

// The laws below are written once, on the reciprocals and quotients of their
// constants ([`LawConstants`]): an integrator computes those once per muscle and
// evaluates the laws with multiplications; the one-off functions compute them per
// call. The two laws with an exponential take it as a type parameter: the C
// library's for one muscle at a time, `exp.rs`'s for many muscles in vector
// registers (`batch.rs`).

/// The exponential a law evaluates with.
pub(crate) trait Exponential {
    fn exp(x: f64) -> f64;
}

/// The C library's `exp` (correctly rounded in practice; a call).
pub(crate) struct LibmExp;

impl Exponential for LibmExp {
    #[inline(always)]
    fn exp(x: f64) -> f64 {
        x.exp()
    }
}

/// [`exp::exp`]: plain arithmetic the compiler vectorises, within 2 ulp of the C
/// library's.
pub(crate) struct LaneExp;

impl Exponential for LaneExp {
    #[inline(always)]
    fn exp(x: f64) -> f64 {
        exp::exp(x)
    }
}

/// Force–length relation of the contractile element (docs/model.md §3):
/// f_L = exp(−((l/l_opt − 1)/C_sh)²).
pub fn force_length(l: f64, l_opt: f64, c_sh: f64) -> f64 {
    force_length_with_slope::<LibmExp>(l, &LengthConstants::new(l_opt, c_sh)).0
}

/// d f_L / d l.
pub fn force_length_slope(l: f64, l_opt: f64, c_sh: f64) -> f64 {
    force_length_with_slope::<LibmExp>(l, &LengthConstants::new(l_opt, c_sh)).1
}

/// 1/l_opt, 1/C_sh and −2/(C_sh l_opt).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct LengthConstants {
    inv_l_opt: f64,
    inv_c_sh: f64,
    slope_scale: f64,
}

impl LengthConstants {
    fn new(l_opt: f64, c_sh: f64) -> LengthConstants {
        LengthConstants {
            inv_l_opt: 1.0 / l_opt,
            inv_c_sh: 1.0 / c_sh,
            slope_scale: -2.0 / (c_sh * l_opt),
        }
    }
}

/// (f_L, d f_L / d l) with one exponential.
#[inline(always)]
fn force_length_with_slope<E: Exponential>(l: f64, c: &LengthConstants) -> (f64, f64) {
    let s = (l * c.inv_l_opt - 1.0) * c.inv_c_sh;
    let e = E::exp(-s * s);
    (e, c.slope_scale * s * e)
}

/// Force–velocity relation (docs/model.md §3) of the normalised velocity v = V / V_max
/// (lengthening positive): 0 for v ≤ −1; (1 + v)/(1 − v/C_short) for −1 < v ≤ 0
/// (concentric); (1 + v·C_mvl/C_leng)/(1 + v/C_leng) for v > 0 (eccentric).
pub fn force_velocity(v: f64, m: &MuscleMaterial) -> f64 {
    force_velocity_with(v, &VelocityConstants::new(m))
}

/// 1/C_short, C_mvl/C_leng and 1/C_leng.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct VelocityConstants {
    inv_c_short: f64,
    mvl_per_leng: f64,
    inv_c_leng: f64,
}

impl VelocityConstants {
    fn new(m: &MuscleMaterial) -> VelocityConstants {
        VelocityConstants {
            inv_c_short: 1.0 / m.c_short,
            mvl_per_leng: m.c_mvl / m.c_leng,
            inv_c_leng: 1.0 / m.c_leng,
        }
    }
}

/// f_V with one division; the branch is a select (the lagged velocity of an
/// explicit step changes sign often, which a jump would mispredict).
#[inline]
fn force_velocity_with(v: f64, c: &VelocityConstants) -> f64 {
    let concentric = v <= 0.0;
    let num = if concentric {
        1.0 + v
    } else {
        1.0 + v * c.mvl_per_leng
    };
    let den = if concentric {
        1.0 - v * c.inv_c_short
    } else {
        1.0 + v * c.inv_c_leng
    };
    if v <= -1.0 {
        0.0
    } else {
        num / den
    }
}

/// d f_V / d v (the eccentric slope at v = 0⁺ is (C_mvl − 1)/C_leng, docs/model.md §4).
pub fn force_velocity_slope(v: f64, m: &MuscleMaterial) -> f64 {
    if v <= -1.0 {
        0.0
    } else if v <= 0.0 {
        let d = 1.0 - v / m.c_short;
        (1.0 + 1.0 / m.c_short) / (d * d)
    } else {
        let d = 1.0 + v / m.c_leng;
        (m.c_mvl - 1.0) / m.c_leng / (d * d)
    }
}

/// The largest d f_V / d v over all v: both branches peak at v = 0,
/// (1 + 1/C_short) concentric and (C_mvl − 1)/C_leng eccentric.
pub fn force_velocity_max_slope(m: &MuscleMaterial) -> f64 {
    (1.0 + 1.0 / m.c_short).max((m.c_mvl - 1.0) / m.c_leng)
}

/// Parallel elastic stress [Pa] (docs/model.md §3):
/// σ_pe = σ_max/(exp(C_pe) − 1)·(exp((C_pe/PE_max)(l/l_opt − 1)) − 1) for l > l_opt,
/// and 0 for l ≤ l_opt (the passive element does not push).
pub fn parallel_elastic(l: f64, l_opt: f64, m: &MuscleMaterial) -> f64 {
    parallel_elastic_with_slope::<LibmExp>(l, &ElasticConstants::new(l_opt, m)).0
}

/// d σ_pe / d l.
pub fn parallel_elastic_slope(l: f64, l_opt: f64, m: &MuscleMaterial) -> f64 {
    parallel_elastic_with_slope::<LibmExp>(l, &ElasticConstants::new(l_opt, m)).1
}

/// 1/l_opt, σ_max/(exp(C_pe) − 1), C_pe/PE_max and C_pe/(PE_max l_opt).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct ElasticConstants {
    inv_l_opt: f64,
    scale: f64,
    rate: f64,
    slope_rate: f64,
}

impl ElasticConstants {
    fn new(l_opt: f64, m: &MuscleMaterial) -> ElasticConstants {
        ElasticConstants {
            inv_l_opt: 1.0 / l_opt,
            scale: m.sigma_max / (m.c_pe.exp() - 1.0),
            rate: m.c_pe / m.pe_max,
            slope_rate: m.c_pe / m.pe_max / l_opt,
        }
    }
}

/// (σ_pe, d σ_pe / d l), the exponential evaluated once.
#[inline(always)]
fn parallel_elastic_with_slope<E: Exponential>(l: f64, c: &ElasticConstants) -> (f64, f64) {
    let strain = l * c.inv_l_opt - 1.0;
    if strain <= 0.0 {
        (0.0, 0.0)
    } else {
        let e = E::exp(c.rate * strain);
        (c.scale * (e - 1.0), c.scale * c.slope_rate * e)
    }
}

/// Parallel damping stress [Pa] (docs/model.md §3): σ_d = (D / l_opt)·V, V = dl/dt [m/s],
/// in lengthening and shortening alike.
pub fn parallel_damping(velocity: f64, l_opt: f64, m: &MuscleMaterial) -> f64 {
    m.damping / l_opt * velocity
}

/// Maximum contraction velocity V_max = v_max_lopt_per_s · l_opt [m/s] (docs/model.md §3).
pub fn max_velocity(l_opt: f64, m: &MuscleMaterial) -> f64 {
    m.v_max_lopt_per_s * l_opt
}

/// Contractile stress σ_c = N_a · f_L(l) · f_V(V/V_max) · σ_max [Pa] (docs/model.md §3).
pub fn contractile(
    activation: f64,
    l: f64,
    velocity: f64,
    geom: &MuscleGeometry,
    m: &MuscleMaterial,
) -> f64 {
    activation
        * force_length(l, geom.l_opt, geom.c_sh)
        * force_velocity(velocity / max_velocity(geom.l_opt, m), m)
        * m.sigma_max
}

/// The per-muscle values of Table 1 the laws need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuscleGeometry {
    /// PCSA [m²].
    pub pcsa: f64,
    /// Optimum length [m].
    pub l_opt: f64,
    /// Force–length width C_sh.
    pub c_sh: f64,
}

/// The muscle's response at one state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MuscleState {
    /// Total force [N], ≥ 0 (docs/model.md §3: a muscle only pulls).
    pub force: f64,
    /// The parallel-damping share of `force` [N] (0 when the force is clamped).
    pub damping_force: f64,
    /// |dF/dl| [N/m] of the unclamped law at this state (for the stable step).
    pub stiffness: f64,
    /// Bound on dF/dV [N s/m] for the stable step: the force–velocity slope is taken
    /// at its maximum over both branches (at v = 0: the eccentric (C_mvl − 1)/C_leng),
    /// not at the current v — the lagged velocity of an explicit step flips across
    /// v = 0, and a step sized for the gentle concentric slope would be 16× too long
    /// on the eccentric side (the nodal vibration docs/model.md §3 warns about).
    pub damping_coefficient: f64,
}

/// Total muscle force (docs/model.md §3): F = (σ_c + σ_pe + σ_d)·PCSA clamped at ≥ 0, with
/// its tangent stiffness and damping.
pub fn muscle_force(
    activation: f64,
    l: f64,
    velocity: f64,
    geom: &MuscleGeometry,
    m: &MuscleMaterial,
) -> MuscleState {
    let c = LawConstants::new(geom, m);
    muscle_parts(l, velocity, &c).state(activation, geom, m, &c)
}

/// The reciprocals and quotients of a muscle's constants that every evaluation of
/// its law needs: computed once per muscle by an integrator ([`muscle_force`]
/// computes them per call).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LawConstants {
    length: LengthConstants,
    velocity: VelocityConstants,
    elastic: ElasticConstants,
    inv_v_max: f64,
    /// max d f_V/d v / V_max.
    fv_max_slope_per_v_max: f64,
    damping_per_length: f64,
}

impl LawConstants {
    pub fn new(geom: &MuscleGeometry, m: &MuscleMaterial) -> LawConstants {
        LawConstants {
            length: LengthConstants::new(geom.l_opt, geom.c_sh),
            velocity: VelocityConstants::new(m),
            elastic: ElasticConstants::new(geom.l_opt, m),
            inv_v_max: 1.0 / max_velocity(geom.l_opt, m),
            fv_max_slope_per_v_max: force_velocity_max_slope(m) / max_velocity(geom.l_opt, m),
            damping_per_length: m.damping / geom.l_opt,
        }
    }
}

/// What the law takes from the length and the velocity, before the activation
/// scales its contractile part: a new activation at the same state needs only
/// [`MuscleParts::state`], not the exponentials again.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MuscleParts {
    pub f_l: f64,
    pub f_v: f64,
    pub f_l_slope: f64,
    pub sigma_pe: f64,
    pub sigma_pe_slope: f64,
    pub sigma_d: f64,
}

/// The activation-free parts of the law at length `l` and lengthening velocity.
#[inline]
pub fn muscle_parts(l: f64, velocity: f64, c: &LawConstants) -> MuscleParts {
    muscle_parts_with::<LibmExp>(l, velocity, c)
}

/// [`muscle_parts`] with the exponential `E`.
#[inline(always)]
fn muscle_parts_with<E: Exponential>(l: f64, velocity: f64, c: &LawConstants) -> MuscleParts {
    let (f_l, f_l_slope) = force_length_with_slope::<E>(l, &c.length);
    let (sigma_pe, sigma_pe_slope) = parallel_elastic_with_slope::<E>(l, &c.elastic);
    MuscleParts {
        f_l,
        f_v: force_velocity_with(velocity * c.inv_v_max, &c.velocity),
        f_l_slope,
        sigma_pe,
        sigma_pe_slope,
        sigma_d: c.damping_per_length * velocity,
    }
}

impl MuscleParts {
    /// The response at `activation`.
    #[inline]
    pub fn state(
        &self,
        activation: f64,
        geom: &MuscleGeometry,
        m: &MuscleMaterial,
        c: &LawConstants,
    ) -> MuscleState {
        let (force, damping_force) = self.forces(activation, geom, m);
        let stiffness = (geom.pcsa
            * (activation * m.sigma_max * self.f_v * self.f_l_slope + self.sigma_pe_slope))
            .abs();
        let damping_coefficient = geom.pcsa
            * (activation * m.sigma_max * self.f_l * c.fv_max_slope_per_v_max
                + c.damping_per_length);
        MuscleState {
            force,
            damping_force,
            stiffness,
            damping_coefficient,
        }
    }

    /// The force alone at `activation`: (σ_c + σ_pe + σ_d)·PCSA, clamped at 0.
    #[inline]
    pub fn force(&self, activation: f64, geom: &MuscleGeometry, m: &MuscleMaterial) -> f64 {
        let sigma_c = activation * self.f_l * self.f_v * m.sigma_max;
        let total = (sigma_c + self.sigma_pe + self.sigma_d) * geom.pcsa;
        if total > 0.0 {
            total
        } else {
            0.0
        }
    }

    /// The force and its parallel-damping share at `activation` (a clamped, slack
    /// muscle carries no damping either; what
    /// [`Self::state`] gives as `force` and `damping_force`, without the tangents).
    #[inline]
    pub fn forces(&self, activation: f64, geom: &MuscleGeometry, m: &MuscleMaterial) -> (f64, f64) {
        let force = self.force(activation, geom, m);
        (
            force,
            if force > 0.0 {
                self.sigma_d * geom.pcsa
            } else {
                0.0
            },
        )
    }
}

/// The points of a muscle's polyline as the integrator resolves them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

/// Length, lengthening velocity and, per path point, the gradient ∂l/∂x_j of a
/// polyline (so that the force on point j is −F·∂l/∂x_j for a tension F).
/// Writes the gradients into `gradients` (same length as `points`); returns
/// (length, velocity), or None if two consecutive points coincide.
#[inline]
pub fn polyline(points: &[PathPoint], gradients: &mut [Vector3<f64>]) -> Option<(f64, f64)> {
    let mut length = 0.0;
    let mut velocity = 0.0;
    let gradients = &mut gradients[..points.len()];
    gradients[0] = Vector3::zeros();
    for (j, pair) in points.windows(2).enumerate() {
        let d = pair[1].position - pair[0].position;
        let len = d.norm();
        if len.is_nan() || len <= 0.0 {
            return None;
        }
        // One division per segment: the unit vector by the reciprocal.
        let e = d * (1.0 / len);
        length += len;
        velocity += e.dot(&(pair[1].velocity - pair[0].velocity));
        gradients[j] -= e;
        gradients[j + 1] = e;
    }
    Some((length, velocity))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn flexor() -> MuscleMaterial {
        MuscleMaterial::table2_flexor()
    }

    #[test]
    fn force_length_by_hand() {
        assert_eq!(force_length(0.1, 0.1, 0.5), 1.0);
        // l/l_opt = 1.25, C_sh = 0.5: exp(−0.25) = 0.778800783...
        assert!((force_length(0.125, 0.1, 0.5) - 0.778_800_783_071_404_9).abs() < 1e-12);
        assert!((force_length(0.075, 0.1, 0.5) - 0.778_800_783_071_404_9).abs() < 1e-12);
    }

    #[test]
    fn force_velocity_branches_by_hand() {
        let m = flexor();
        assert_eq!(force_velocity(-1.0, &m), 0.0);
        assert_eq!(force_velocity(-3.0, &m), 0.0);
        assert_eq!(force_velocity(0.0, &m), 1.0);
        // concentric v = −0.5: 0.5 / (1 + 0.5/0.3) = 0.1875
        assert!((force_velocity(-0.5, &m) - 0.1875).abs() < 1e-12);
        // eccentric v = 0.005: (1 + 1.35)/(1 + 1) = 1.175
        assert!((force_velocity(0.005, &m) - 1.175).abs() < 1e-12);
        // plateau: v → ∞ gives C_mvl
        assert!((force_velocity(1e6, &m) - 1.35).abs() < 1e-6);
        // continuity at 0 and slope (C_mvl − 1)/C_leng = 70 on the eccentric side
        assert!((force_velocity(1e-12, &m) - 1.0).abs() < 1e-9);
        assert!((force_velocity_slope(0.0 + 1e-15, &m) - 70.0).abs() < 1e-6);
        assert!((force_velocity_max_slope(&m) - 70.0).abs() < 1e-9);
    }

    #[test]
    fn parallel_elastic_by_hand() {
        let m = flexor();
        assert_eq!(parallel_elastic(0.1, 0.1, &m), 0.0);
        assert_eq!(parallel_elastic(0.08, 0.1, &m), 0.0);
        // at strain PE_max the element carries σ_max
        assert!((parallel_elastic(0.18, 0.1, &m) - 0.5e6).abs() < 1e-6);
        // strain 0.2: 0.5e6/(e^6.15 − 1)·(e^(6.15·0.25) − 1)
        let expected = 0.5e6 / (6.15f64.exp() - 1.0) * ((6.15f64 * 0.25).exp() - 1.0);
        assert!((parallel_elastic(0.12, 0.1, &m) - expected).abs() < 1e-9);
    }

    #[test]
    fn slopes_match_finite_differences() {
        let m = flexor();
        let h = 1e-7;
        for &l in &[0.08, 0.1, 0.11, 0.13] {
            let fd = (force_length(l + h, 0.1, 0.5) - force_length(l - h, 0.1, 0.5)) / (2.0 * h);
            assert!((fd - force_length_slope(l, 0.1, 0.5)).abs() < 1e-5);
            if l > 0.1 {
                let fd = (parallel_elastic(l + h, 0.1, &m) - parallel_elastic(l - h, 0.1, &m))
                    / (2.0 * h);
                assert!((fd - parallel_elastic_slope(l, 0.1, &m)).abs() < 1e-3 * fd.abs());
            }
        }
        for &v in &[-0.7, -0.2, 0.001, 0.02, 0.5] {
            let h = 1e-8;
            let fd = (force_velocity(v + h, &m) - force_velocity(v - h, &m)) / (2.0 * h);
            assert!((fd - force_velocity_slope(v, &m)).abs() < 1e-4 * fd.abs().max(1.0));
        }
    }

    #[test]
    fn total_force_is_stress_times_pcsa_and_never_pushes() {
        let m = flexor();
        let g = MuscleGeometry {
            pcsa: 4e-4,
            l_opt: 0.1,
            c_sh: 0.5,
        };
        // isometric at l_opt, full activation: σ_max·PCSA = 200 N
        let s = muscle_force(1.0, 0.1, 0.0, &g, &m);
        assert!((s.force - 200.0).abs() < 1e-9);
        // fast shortening, no activation, l < l_opt: damping would push → clamped to 0
        let s = muscle_force(0.0, 0.09, -0.2, &g, &m);
        assert_eq!(s.force, 0.0);
        assert_eq!(s.damping_force, 0.0);
        // lengthening at 1 mm/s: σ_d = 4000/0.1·0.001 = 40 Pa
        let s = muscle_force(0.0, 0.1, 0.001, &g, &m);
        assert!((s.force - 40.0 * 4e-4).abs() < 1e-12);
        assert!((s.damping_force - s.force).abs() < 1e-15);
    }

    #[test]
    fn polyline_length_velocity_and_gradients() {
        let p = |x: f64, y: f64, vx: f64| PathPoint {
            position: Vector3::new(x, y, 0.0),
            velocity: Vector3::new(vx, 0.0, 0.0),
        };
        let pts = [p(0.0, 0.0, 0.0), p(3.0, 4.0, 0.0), p(6.0, 0.0, 1.0)];
        let mut g = [Vector3::zeros(); 3];
        let (l, v) = polyline(&pts, &mut g).unwrap();
        assert!((l - 10.0).abs() < 1e-12);
        // last point moves +x at 1: second segment direction (0.6, −0.8) → 0.6
        assert!((v - 0.6).abs() < 1e-12);
        // the via point's gradient is the difference of the two unit vectors
        assert!((g[1] - Vector3::new(0.6 - 0.6, 0.8 + 0.8, 0.0)).norm() < 1e-12);
        let coincident = [p(0.0, 0.0, 0.0), p(0.0, 0.0, 0.0)];
        assert!(polyline(&coincident, &mut g[..2]).is_none());
    }
}
