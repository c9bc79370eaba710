//! Hyper-viscoelastic soft tissue: a compressible Ogden solid with a Prony series of
//! Maxwell elements in shear (the form of LS-DYNA's `*MAT_OGDEN_RUBBER` with
//! viscoelastic terms, which the VIVA+ open human body model uses for the flesh of
//! the arm, after Naseri, Johansson & Brolin 2018).
//!
//! **Elastic part**, per unit reference volume, with the principal stretches λ_i of
//! F, J = λ₁λ₂λ₃ and the isochoric stretches λ̄_i = J^(−1/3) λ_i:
//!
//! ```text
//! W(F) = Σ_j (μ_j/α_j) Σ_i (λ̄_i^α_j − 1) + K (J − 1 − ln J)
//! τ_i  = ∂W/∂ln λ_i = Σ_j μ_j (λ̄_i^α_j − ⅓ Σ_k λ̄_k^α_j) + K (J − 1)
//! ```
//!
//! τ_i are the principal Kirchhoff stresses, τ = Σ τ_i n_i⊗n_i on the eigenvectors of
//! b = F Fᵀ, and P = τ F⁻ᵀ. The small-strain shear modulus is G₀ = ½ Σ μ_j α_j; K is
//! set from G₀ and Poisson's ratio ν as LS-DYNA does, K = 2G₀(1 + ν)/(3(1 − 2ν)).
//!
//! **Viscous part**: shear relaxation G(t) = Σ_m G_m e^(−β_m t) acting on the
//! deviatoric Green–Lagrange strain, in the reference configuration:
//!
//! ```text
//! S_v(t) = Σ_m ∫ 2 G_m e^(−β_m (t − s)) dev Ė(s) ds,    P_v = F S_v
//! ```
//!
//! carried as one symmetric internal variable H_m per term. Over a step Δt in which
//! E changes linearly the convolution is integrated exactly:
//! H_m ← e^(−β_m Δt) H_m + 2 G_m (1 − e^(−β_m Δt))/(β_m Δt) Δdev E. The factor 2
//! makes G_m a shear modulus: in small strain the instantaneous shear modulus is
//! G₀ + Σ G_m and the long-term one G₀.
//!
//! **Energy.** Each Maxwell spring stores |H_m|²/(4 G_m); the elastic part stores W.
//! The work done on the material minus these stored energies is what the dashpots
//! dissipated, which the engine books as damping in its energy balance.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use super::sym_eigen3::sym_eigen3;
use super::MaterialError;

/// One Ogden term: μ_j [Pa] and α_j (dimensionless); μ_j·α_j > 0.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OgdenTerm {
    pub mu: f64,
    pub alpha: f64,
}

/// One Prony term of the shear relaxation: G_m [Pa] ≥ 0, β_m [1/s] > 0.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PronyTerm {
    pub shear_modulus: f64,
    pub decay: f64,
}

/// Parameters of the hyper-viscoelastic solid, as a deck gives them (SI).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OgdenProny {
    /// Mass density ρ [kg/m³].
    pub density: f64,
    /// The Ogden terms (at least one).
    pub ogden: Vec<OgdenTerm>,
    /// Poisson's ratio of the small-strain limit, in (−1, 0.5): sets K from G₀.
    pub poisson: f64,
    /// The Prony terms (none: purely hyperelastic).
    #[serde(default)]
    pub prony: Vec<PronyTerm>,
}

/// The viscous state of one integration point: the Maxwell stresses H_m (second
/// Piola–Kirchhoff, reference frame) and the deviatoric Green strain they last saw,
/// plus the principal frame of b = F Fᵀ at the last evaluation.
///
/// The frame is only a starting guess: the next evaluation diagonalises b in it,
/// where b is already diagonal up to one step's change, so the Jacobi iteration
/// needs one or two sweeps instead of four to six from the identity. The stress
/// does not depend on the guess beyond round-off.
#[derive(Clone, Debug, PartialEq)]
pub struct ViscousState {
    pub maxwell: Vec<Matrix3<f64>>,
    pub dev_green: Matrix3<f64>,
    pub principal_frame: Matrix3<f64>,
}

impl ViscousState {
    /// Makes this state equal to `other` without allocating (same number of terms).
    pub fn copy_from(&mut self, other: &ViscousState) {
        self.maxwell.clone_from(&other.maxwell);
        self.dev_green = other.dev_green;
        self.principal_frame = other.principal_frame;
    }
}

/// What one evaluation gives the element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OgdenResponse {
    /// First Piola–Kirchhoff stress, elastic + viscous [Pa].
    pub first_piola: Matrix3<f64>,
    /// Stored energy per unit reference volume: W(F) + Σ |H_m|²/(4G_m) [J/m³].
    pub stored_energy_density: f64,
    /// Energy per unit reference volume the dashpots dissipated over this step
    /// [J/m³] (≥ 0; 0 for `dt = 0`): the work Σ ∫ H_m : dev Ė dt on the Maxwell terms
    /// minus the change of their stored energy, both exact for the strain linear in
    /// time over the step that the update assumes.
    pub dissipated_energy_density: f64,
}

impl OgdenProny {
    /// VIVA+'s flesh (open HBM, after Naseri et al. 2018), the arm's soft tissue:
    /// one Ogden term μ₁ = 35 Pa, α₁ = 20 (G₀ = 350 Pa), ν = 0.49998 (K = 8.75 MPa),
    /// Prony shear moduli 0.8 / 1.8 / 2.2 kPa decaying at 6 / 50 / 600 s⁻¹,
    /// ρ = 1100 kg/m³.
    pub fn viva_plus_flesh() -> OgdenProny {
        OgdenProny {
            density: 1100.0,
            ogden: vec![OgdenTerm {
                mu: 35.0,
                alpha: 20.0,
            }],
            poisson: 0.49998,
            prony: [(800.0, 6.0), (1800.0, 50.0), (2200.0, 600.0)]
                .map(|(shear_modulus, decay)| PronyTerm {
                    shear_modulus,
                    decay,
                })
                .to_vec(),
        }
    }

    /// Checks every field; the message names the first bad one.
    pub fn validate(&self) -> Result<(), MaterialError> {
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(MaterialError::NotFinite { field, value })
            }
        };
        finite("density", self.density)?;
        if self.density <= 0.0 {
            return Err(MaterialError::NotPositive {
                field: "density",
                value: self.density,
            });
        }
        if self.ogden.is_empty() {
            return Err(MaterialError::Invalid {
                field: "ogden",
                message: "needs at least one term".into(),
            });
        }
        for t in &self.ogden {
            finite("ogden[].mu", t.mu)?;
            finite("ogden[].alpha", t.alpha)?;
            // Each term must stiffen in shear (Ogden's stability condition μ·α > 0).
            if t.mu * t.alpha <= 0.0 {
                return Err(MaterialError::Invalid {
                    field: "ogden[]",
                    message: format!("mu·alpha = {}·{} must be positive", t.mu, t.alpha),
                });
            }
        }
        finite("poisson", self.poisson)?;
        if !(self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(MaterialError::PoissonOutOfRange {
                value: self.poisson,
            });
        }
        for p in &self.prony {
            finite("prony[].shear_modulus", p.shear_modulus)?;
            finite("prony[].decay", p.decay)?;
            if p.shear_modulus < 0.0 {
                return Err(MaterialError::Invalid {
                    field: "prony[].shear_modulus",
                    message: format!("{} must be >= 0", p.shear_modulus),
                });
            }
            if p.decay <= 0.0 {
                return Err(MaterialError::NotPositive {
                    field: "prony[].decay",
                    value: p.decay,
                });
            }
        }
        Ok(())
    }

    /// Long-term (elastic) small-strain shear modulus G₀ = ½ Σ μ_j α_j [Pa].
    pub fn shear_modulus(&self) -> f64 {
        0.5 * self.ogden.iter().map(|t| t.mu * t.alpha).sum::<f64>()
    }

    /// Instantaneous small-strain shear modulus G₀ + Σ G_m [Pa]: what a fast wave sees.
    pub fn instantaneous_shear_modulus(&self) -> f64 {
        self.shear_modulus() + self.prony.iter().map(|p| p.shear_modulus).sum::<f64>()
    }

    /// Bulk modulus K = 2G₀(1 + ν)/(3(1 − 2ν)) [Pa].
    pub fn bulk_modulus(&self) -> f64 {
        let nu = self.poisson;
        2.0 * self.shear_modulus() * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))
    }

    /// Dilatational wave speed of the small-strain, instantaneous response,
    /// sqrt((K + 4/3 G_inst)/ρ) [m/s]: the speed that bounds the explicit step.
    pub fn wave_speed(&self) -> f64 {
        ((self.bulk_modulus() + 4.0 / 3.0 * self.instantaneous_shear_modulus()) / self.density)
            .sqrt()
    }

    /// The state of a point at rest in the reference configuration.
    pub fn initial_state(&self) -> ViscousState {
        ViscousState {
            maxwell: vec![Matrix3::zeros(); self.prony.len()],
            dev_green: Matrix3::zeros(),
            principal_frame: Matrix3::identity(),
        }
    }

    /// Elastic strain energy W(F) per unit reference volume [J/m³]; NaN for J ≤ 0.
    pub fn strain_energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let j = f.determinant();
        self.principal_response(f, j, None)
            .map_or(f64::NAN, |r| r.1)
    }

    /// Elastic first Piola–Kirchhoff stress P = τ F⁻ᵀ [Pa]; NaN for J ≤ 0.
    pub fn elastic_first_piola(&self, f: &Matrix3<f64>) -> Matrix3<f64> {
        self.elastic(f, None, f.determinant(), None).0
    }

    /// The elastic P and W at F from one eigen-decomposition of b = F Fᵀ; `f_inv_t`
    /// is F⁻ᵀ if the caller has it, `frame` a guess of b's principal frame (updated
    /// to the new one). NaN for J ≤ 0, a non-finite or singular F.
    fn elastic(
        &self,
        f: &Matrix3<f64>,
        f_inv_t: Option<&Matrix3<f64>>,
        j: f64,
        frame: Option<&mut Matrix3<f64>>,
    ) -> (Matrix3<f64>, f64) {
        let nan = (Matrix3::from_element(f64::NAN), f64::NAN);
        let Some((kirchhoff, w)) = self.principal_response(f, j, frame) else {
            return nan;
        };
        let p = match f_inv_t {
            Some(f_inv_t) => kirchhoff * f_inv_t,
            None => match f.try_inverse() {
                Some(f_inv) => kirchhoff * f_inv.transpose(),
                None => return nan,
            },
        };
        (p, w)
    }

    /// The Kirchhoff stress τ and the energy W at F (J = det F), both from the same
    /// principal stretches: `None` for J ≤ 0 or a non-finite F.
    ///
    /// λ̄_i^α = exp(α (ln λ_i − ⅓ ln J)) with ln λ_i = ½ ln(eig_i(b)), so each
    /// stretch costs one `ln` and each Ogden term one `exp` per stretch. Repeated
    /// stretches need no special case: τ = Σ τ_i n_i⊗n_i with equal τ_i on an
    /// orthonormal basis of their eigenspace is the same tensor whichever basis
    /// (at rest b = I exactly, the decomposition returns Q = I, λ̄_i = 1 and τ = 0
    /// exactly).
    ///
    /// With a `frame` guess Q, b is diagonalised as Qᵀ b Q = V Λ Vᵀ, so b's frame is
    /// N = Q V (re-orthonormalised, so that round-off does not accumulate over the
    /// steps), which becomes the next guess.
    fn principal_response(
        &self,
        f: &Matrix3<f64>,
        j: f64,
        frame: Option<&mut Matrix3<f64>>,
    ) -> Option<(Matrix3<f64>, f64)> {
        if !(j > 0.0 && j.is_finite()) {
            return None;
        }
        let b = f * f.transpose();
        let (eig, n) = match frame {
            None => sym_eigen3(&b),
            Some(q) => {
                let (eig, v) = sym_eigen3(&(q.transpose() * b * *q));
                let n = orthonormalized(&(*q * v));
                if eig.iter().all(|e| e.is_finite()) {
                    *q = n;
                }
                (eig, n)
            }
        };
        if !eig.iter().all(|e| e.is_finite()) {
            return None;
        }
        let ln_j = j.ln();
        // ln λ̄_i = ½ ln eig_i − ⅓ ln J (eig_i clamped at 0 as the square root was).
        let ln_bar = eig.map(|e| 0.5 * e.max(0.0).ln() - ln_j / 3.0);
        let k = self.bulk_modulus();
        let mut tau = [k * (j - 1.0); 3];
        let mut w = k * (j - 1.0 - ln_j);
        for t in &self.ogden {
            let powers = ln_bar.map(|l| (t.alpha * l).exp());
            let sum = powers[0] + powers[1] + powers[2];
            let mean = sum / 3.0;
            for (tau_i, power) in tau.iter_mut().zip(powers) {
                *tau_i += t.mu * (power - mean);
            }
            w += t.mu / t.alpha * (sum - 3.0);
        }
        // τ = N diag(τ_i) Nᵀ, symmetric by construction.
        let kirchhoff = Matrix3::from_fn(|r, c| {
            n[(r, 0)] * n[(c, 0)] * tau[0]
                + n[(r, 1)] * n[(c, 1)] * tau[1]
                + n[(r, 2)] * n[(c, 2)] * tau[2]
        });
        Some((kirchhoff, w))
    }

    /// One evaluation at the end of a step of length `dt` [s] that took the point to
    /// F: advances `state` (the Maxwell stresses) and returns the total stress and the
    /// stored energy. `dt = 0` leaves the Maxwell stresses as they are (an evaluation
    /// without time passing, e.g. at the start).
    pub fn update(&self, f: &Matrix3<f64>, dt: f64, state: &mut ViscousState) -> OgdenResponse {
        self.update_with(f, None, f.determinant(), &self.step_factors(dt), state)
    }

    /// The Prony terms' exponential factors over a step of length `dt` [s]: they
    /// depend on the step only, so an element loop computes them once per step
    /// rather than once per element.
    pub fn step_factors(&self, dt: f64) -> PronyFactors {
        PronyFactors {
            dt,
            terms: self.prony.iter().map(|p| PronyStep::new(p, dt)).collect(),
        }
    }

    /// [`Self::update`] with J = det F, (if the caller has it) F⁻ᵀ and the step's
    /// factors given, as the element has them: one eigen-decomposition for the
    /// stress and the energy.
    pub(crate) fn update_with(
        &self,
        f: &Matrix3<f64>,
        f_inv_t: Option<&Matrix3<f64>>,
        j: f64,
        factors: &PronyFactors,
        state: &mut ViscousState,
    ) -> OgdenResponse {
        debug_assert_eq!(factors.terms.len(), self.prony.len());
        let dt = factors.dt;
        let (elastic, w) = self.elastic(f, f_inv_t, j, Some(&mut state.principal_frame));
        let dev_green = deviator(&(0.5 * (f.transpose() * f - Matrix3::identity())));
        let delta = dev_green - state.dev_green;
        let mut viscous = Matrix3::zeros();
        let mut stored = w;
        let mut dissipated = 0.0;
        for ((h, p), k) in state
            .maxwell
            .iter_mut()
            .zip(&self.prony)
            .zip(&factors.terms)
        {
            if dt > 0.0 {
                let before = *h;
                *h = *h * k.decay + delta * (2.0 * p.shear_modulus * k.weight);
                if p.shear_modulus > 0.0 {
                    // With ė = Δe/Δt constant, H(τ) = C + (H₀ − C) e^(−βτ), C = 2GΔe/x:
                    // ∫ H dτ = Δt [H₀ w + 2G Δe (1 − w)/x], w = (1 − e^(−x))/x, so the
                    // work on the term is Δe : [H₀ w + 2G Δe (1 − w)/x]; what it does not
                    // store, (|H₁|² − |H₀|²)/(4G), its dashpot dissipated
                    // (= ∫ β|H|²/(2G) dτ ≥ 0).
                    let work = delta.dot(
                        &(before * k.weight
                            + delta * (2.0 * p.shear_modulus * k.one_minus_w_over_x)),
                    );
                    let stored_change =
                        (h.norm_squared() - before.norm_squared()) / (4.0 * p.shear_modulus);
                    dissipated += work - stored_change;
                }
            }
            viscous += *h;
            if p.shear_modulus > 0.0 {
                stored += h.norm_squared() / (4.0 * p.shear_modulus);
            }
        }
        if dt > 0.0 {
            state.dev_green = dev_green;
        }
        OgdenResponse {
            first_piola: elastic + f * viscous,
            stored_energy_density: stored,
            dissipated_energy_density: dissipated,
        }
    }
}

/// The exponential factors of the Prony terms over one step ([`OgdenProny::step_factors`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PronyFactors {
    /// The step [s] they are for.
    pub dt: f64,
    pub terms: Vec<PronyStep>,
}

/// One Prony term over a step Δt, with x = βΔt: the decay e^(−x), the weight
/// w = (1 − e^(−x))/x of the strain increment (exact for a constant strain rate over
/// the step) and (1 − w)/x, the share of the increment the dissipated work needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PronyStep {
    pub decay: f64,
    pub weight: f64,
    pub one_minus_w_over_x: f64,
}

impl PronyStep {
    fn new(p: &PronyTerm, dt: f64) -> PronyStep {
        let x = p.decay * dt;
        PronyStep {
            decay: (-x).exp(),
            // (1 − e^(−x))/x, written to stay accurate for small x.
            weight: if x > 1e-8 {
                -(-x).exp_m1() / x
            } else {
                1.0 - 0.5 * x
            },
            one_minus_w_over_x: if x > 1e-3 {
                (x + (-x).exp_m1()) / (x * x)
            } else {
                0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0
            },
        }
    }
}

/// The nearest right-handed orthonormal frame to `q` by Gram–Schmidt on its first
/// two columns (q is orthonormal to round-off; this keeps it so).
fn orthonormalized(q: &Matrix3<f64>) -> Matrix3<f64> {
    let c0 = q.column(0).normalize();
    let c1 = q.column(1);
    let c1 = (c1 - c0 * c0.dot(&c1)).normalize();
    let c2 = c0.cross(&c1);
    Matrix3::from_columns(&[c0, c1, c2])
}

/// The deviator A − ⅓ tr(A) I.
fn deviator(a: &Matrix3<f64>) -> Matrix3<f64> {
    a - Matrix3::identity() * (a.trace() / 3.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    /// VIVA+'s flesh (Naseri et al. 2018): μ₁ = 35 Pa, α₁ = 20, ν = 0.49998, Prony
    /// shear moduli 0.8 / 1.8 / 2.2 kPa with decay 6 / 50 / 600 s⁻¹, ρ = 1100 kg/m³.
    fn flesh() -> OgdenProny {
        OgdenProny::viva_plus_flesh()
    }

    fn elastic_only() -> OgdenProny {
        OgdenProny {
            prony: Vec::new(),
            ..flesh()
        }
    }

    /// P by central differences of W: an evaluation of ∂W/∂F independent of the
    /// principal-stress formula.
    fn numerical_piola(m: &OgdenProny, f: &Matrix3<f64>) -> Matrix3<f64> {
        let h = 1e-6;
        Matrix3::from_fn(|r, c| {
            let mut plus = *f;
            let mut minus = *f;
            plus[(r, c)] += h;
            minus[(r, c)] -= h;
            (m.strain_energy_density(&plus) - m.strain_energy_density(&minus)) / (2.0 * h)
        })
    }

    /// The law as first written (nalgebra's `SymmetricEigen`, `powf`, two
    /// decompositions): the reference the fast path must equal to round-off.
    fn reference_elastic(m: &OgdenProny, f: &Matrix3<f64>) -> (Matrix3<f64>, f64) {
        let j = f.determinant();
        let eig = nalgebra::SymmetricEigen::new(f * f.transpose());
        let stretches = [0, 1, 2].map(|i| eig.eigenvalues[i].max(0.0).sqrt());
        let iso = j.powf(-1.0 / 3.0);
        let mut tau = [m.bulk_modulus() * (j - 1.0); 3];
        let mut w = m.bulk_modulus() * (j - 1.0 - j.ln());
        for t in &m.ogden {
            let powers = stretches.map(|l| (iso * l).powf(t.alpha));
            let mean = (powers[0] + powers[1] + powers[2]) / 3.0;
            for (tau_i, power) in tau.iter_mut().zip(powers) {
                *tau_i += t.mu * (power - mean);
            }
            w += t.mu / t.alpha * powers.iter().map(|p| p - 1.0).sum::<f64>();
        }
        let mut kirchhoff = Matrix3::zeros();
        for (n, tau_i) in eig.eigenvectors.column_iter().zip(tau) {
            kirchhoff += n * n.transpose() * tau_i;
        }
        (kirchhoff * f.try_inverse().unwrap().transpose(), w)
    }

    /// A seeded xorshift in [−1, 1).
    fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn two_terms() -> OgdenProny {
        OgdenProny {
            ogden: vec![
                OgdenTerm {
                    mu: 35.0,
                    alpha: 20.0,
                },
                OgdenTerm {
                    mu: -12.0,
                    alpha: -3.5,
                },
            ],
            ..elastic_only()
        }
    }

    /// The round-off of μ_j(λ̄_i^α_j − mean), ~α_j ulp of μ_j, which every form of the
    /// law has (at ε = 1e-9 that is 1e-13 Pa against a deviatoric stress of 3.5e-7 Pa).
    fn ogden_round_off(m: &OgdenProny) -> f64 {
        m.ogden
            .iter()
            .map(|t| 30.0 * (t.mu * t.alpha).abs() * f64::EPSILON)
            .sum()
    }

    #[test]
    fn stress_with_known_principal_frame_is_exact_to_round_off() {
        // F = R diag(s) with s_i = 1 + ε u_i (seeded; ε = 1e-9: nearly repeated
        // stretches): b = R diag(s²) Rᵀ, so the exact τ = R diag(τ_i(s)) Rᵀ is known
        // without any eigen-solver. The fast path is within round-off of it; the
        // former nalgebra path was 100–1000× further off (4e-10 Pa at ε = 1e-9,
        // 1e-5 Pa at ε = 0.3, against 4e-13 / 6e-9 here).
        let mut next = rng(0x1234_5678_9ABC_DEF1);
        for m in [elastic_only(), two_terms()] {
            for k in 0..5000 {
                let eps = [1e-9, 1e-6, 1e-3, 0.05, 0.3][k % 5];
                let axis = nalgebra::Unit::new_normalize(Vector3::new(next(), next(), next()));
                let r = Rotation3::from_axis_angle(&axis, 3.0 * next()).into_inner();
                let s = [0, 1, 2].map(|_| 1.0 + eps * next());
                let f = r * Matrix3::from_diagonal(&Vector3::from(s));
                let j = f.determinant();
                let iso = j.powf(-1.0 / 3.0);
                let mut tau = [m.bulk_modulus() * (j - 1.0); 3];
                for t in &m.ogden {
                    let pw = s.map(|x| (iso * x).powf(t.alpha));
                    let mean = (pw[0] + pw[1] + pw[2]) / 3.0;
                    for (tau_i, p) in tau.iter_mut().zip(pw) {
                        *tau_i += t.mu * (p - mean);
                    }
                }
                let exact = r
                    * Matrix3::from_diagonal(&Vector3::from(tau))
                    * r.transpose()
                    * f.try_inverse().unwrap().transpose();
                let p = m.elastic_first_piola(&f);
                let err = (p - exact).abs().max();
                assert!(
                    err <= 1e-13 * exact.abs().max() + ogden_round_off(&m),
                    "ε = {eps}: error {err} on {exact}"
                );
            }
        }
    }

    #[test]
    fn a_warm_started_frame_gives_the_stress_of_a_cold_start() {
        // Along a path of small steps (as in a run: F changes a little per step, with
        // a stretch that passes through repeated values and a large rotation), the
        // elastic stress from the frame kept in the state equals the one from a
        // decomposition started at the identity, to round-off; the frame stays
        // orthonormal over the 20 000 steps.
        let m = two_terms();
        let mut state = m.initial_state();
        let none = m.step_factors(0.0);
        let n = 20_000;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.5));
            let r = Rotation3::from_axis_angle(&axis, 4.0 * t).into_inner();
            // s₁ = s₂ at t = 0.5; all three equal at t = 0 and t = 1
            let a = 0.05 * (std::f64::consts::PI * t).sin();
            let s = Vector3::new(
                1.0 + a * (2.0 * t - 1.0),
                1.0 - a * (2.0 * t - 1.0),
                1.0 + 0.3 * a,
            );
            let f = r * Matrix3::from_diagonal(&s);
            let warm = m.update_with(&f, None, f.determinant(), &none, &mut state);
            let cold = m.elastic_first_piola(&f);
            let err = (warm.first_piola - cold).abs().max();
            assert!(
                err <= 1e-13 * cold.abs().max() + ogden_round_off(&m),
                "step {k}: {err} on {cold}"
            );
            let q = state.principal_frame;
            assert!((q.transpose() * q - Matrix3::identity()).abs().max() < 1e-14);
            assert!((q.determinant() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn fast_path_equals_the_former_nalgebra_law() {
        // Against the law as first written (nalgebra's SymmetricEigen, powf), at
        // random F = I + ε G: equal within the former path's own error (see the
        // test above: it is the less accurate one, to ~4e-8 of |P| at ε = 1e-9 where
        // |P| is mostly K(J − 1)), P to 1e-6 of its size + 1e-8 Pa,
        // W to 1e-11 of its size + the Ogden terms' round-off.
        let mut next = rng(0x2545_F491_4F6C_DD1D);
        for m in [elastic_only(), two_terms()] {
            for k in 0..5000 {
                let eps = [1e-9, 1e-6, 1e-3, 0.05, 0.3][k % 5];
                let f = Matrix3::identity() + Matrix3::from_fn(|_, _| next()) * eps;
                let (p_ref, w_ref) = reference_elastic(&m, &f);
                let p = m.elastic_first_piola(&f);
                let w = m.strain_energy_density(&f);
                assert!(
                    (p - p_ref).abs().max() <= 1e-6 * p_ref.abs().max() + 1e-8,
                    "ε = {eps}: {p} vs {p_ref}"
                );
                assert!(
                    (w - w_ref).abs() <= 1e-11 * w_ref.abs() + ogden_round_off(&m),
                    "ε = {eps}: {w} vs {w_ref}"
                );
            }
        }
    }

    #[test]
    fn repeated_stretches_give_exact_finite_stress() {
        // At rest (b = I exactly): P = 0 and W = 0 exactly, not round-off.
        let m = flesh();
        assert_eq!(
            m.elastic_first_piola(&Matrix3::identity()),
            Matrix3::zeros()
        );
        assert_eq!(m.strain_energy_density(&Matrix3::identity()), 0.0);
        let mut state = m.initial_state();
        let r = m.update(&Matrix3::identity(), 1e-4, &mut state);
        assert_eq!(r.first_piola, Matrix3::zeros());
        assert_eq!(r.stored_energy_density, 0.0);
        // A rotation: b = I to round-off; the stress is round-off of K's scale.
        let q = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
        let p = m.elastic_first_piola(&q);
        assert!(p.abs().max() < 1e-8, "{p}");
        // Uniform dilation (triple stretch, rotated): pure pressure K(J − 1) J^(−1/3) per
        // unit of F⁻ᵀ, i.e. P = K (J − 1) F⁻ᵀ.
        for s in [1.001, 0.97, 1.2] {
            let f = q * (Matrix3::identity() * s);
            let j: f64 = s * s * s;
            let expected = f.try_inverse().unwrap().transpose() * (m.bulk_modulus() * (j - 1.0));
            let p = m.elastic_first_piola(&f);
            assert!(p.iter().all(|x| x.is_finite()));
            assert!(
                (p - expected).abs().max() < 1e-12 * expected.abs().max(),
                "{p} vs {expected}"
            );
        }
        // Uniaxial stretch with two equal lateral stretches, in a rotated frame:
        // the same as in the principal frame, rotated.
        let d = Matrix3::from_diagonal(&Vector3::new(1.1, 0.96, 0.96));
        let p_d = m.elastic_first_piola(&d);
        let p_r = m.elastic_first_piola(&(q * d * q.transpose()));
        let expected = q * p_d * q.transpose();
        assert!((p_r - expected).abs().max() < 1e-11 * p_d.abs().max());
    }

    #[test]
    fn moduli_are_the_published_ones() {
        // G₀ = ½·35·20 = 350 Pa; K = 2·350·1.49998/(3·0.00004) = 8.7499 MPa (about
        // 8.8 MPa, as VIVA+'s documentation says); the instantaneous shear modulus
        // adds the Prony terms, 350 + 4800 = 5150 Pa.
        let m = flesh();
        m.validate().unwrap();
        assert!((m.shear_modulus() - 350.0).abs() < 1e-12);
        assert!(
            (m.bulk_modulus() - 8_749_883.333).abs() < 1.0,
            "{}",
            m.bulk_modulus()
        );
        assert!((m.instantaneous_shear_modulus() - 5150.0).abs() < 1e-9);
        // c = sqrt((K + 4/3·5150)/1100) ≈ 89.2 m/s: flesh does not limit the step.
        assert!((m.wave_speed() - 89.2).abs() < 0.1, "{}", m.wave_speed());
    }

    #[test]
    fn stress_is_the_derivative_of_the_energy_and_objective() {
        let m = elastic_only();
        let f = Matrix3::new(1.08, 0.05, -0.02, 0.01, 0.95, 0.04, -0.03, 0.02, 0.99);
        let p = m.elastic_first_piola(&f);
        let num = numerical_piola(&m, &f);
        // K·(J − 1) dominates: compare relative to the largest entry.
        let scale = p.abs().max();
        assert!((p - num).abs().max() < 1e-6 * scale, "{p} vs {num}");
        // Objectivity: P(QF) = Q P(F), W(QF) = W(F).
        let q = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.7).into_inner();
        assert!((m.elastic_first_piola(&(q * f)) - q * p).abs().max() < 1e-9 * scale);
        assert!((m.strain_energy_density(&(q * f)) - m.strain_energy_density(&f)).abs() < 1e-9);
        // The reference state is stress-free and stores nothing.
        let i = Matrix3::identity();
        assert!(m.elastic_first_piola(&i).abs().max() < 1e-9);
        assert!(m.strain_energy_density(&i).abs() < 1e-12);
        // An inverted point gives NaN, never a finite stress.
        let inverted = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
        assert!(m.elastic_first_piola(&inverted)[(0, 0)].is_nan());
    }

    #[test]
    fn uniaxial_stress_follows_the_closed_form_and_keeps_the_volume() {
        // Uniaxial stress: F = diag(λ, λ_t, λ_t) with λ_t such that σ₂₂ = 0 (found here
        // by bisection). The volumetric and mean terms cancel in τ₁ − τ₂, so with the
        // isochoric stretch λ̄ = J^(−1/3) λ (and λ̄₂ = λ̄^(−½)):
        // σ₁₁ = (τ₁ − τ₂)/J = μ (λ̄^α − λ̄^(−α/2))/J, exactly. Against the incompressible
        // formula μ(λ^α − λ^(−α/2)) it differs by the volume change, which must stay
        // within the incompressibility bound: J − 1 = p/K = σ/(3K) to first order.
        let m = elastic_only();
        let k = m.bulk_modulus();
        for stretch in [0.8, 1.05, 1.2, 1.4] {
            let lateral_stress = |lt: f64| {
                let f = Matrix3::from_diagonal(&Vector3::new(stretch, lt, lt));
                m.elastic_first_piola(&f)[(1, 1)]
            };
            let (mut lo, mut hi) = (0.5 / stretch.sqrt(), 2.0 / stretch.sqrt());
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if lateral_stress(mid) > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let lt = 0.5 * (lo + hi);
            let f = Matrix3::from_diagonal(&Vector3::new(stretch, lt, lt));
            let j = f.determinant();
            let cauchy = m.elastic_first_piola(&f)[(0, 0)] * stretch / j;
            let iso = j.powf(-1.0 / 3.0) * stretch;
            let exact = 35.0 * (iso.powf(20.0) - iso.powf(-10.0)) / j;
            assert!(
                (cauchy - exact).abs() < 1e-9 * exact.abs(),
                "λ = {stretch}: σ = {cauchy} vs {exact}"
            );
            let dv = exact / (3.0 * k);
            assert!(
                ((j - 1.0) - dv).abs() < 1e-2 * dv.abs(),
                "λ = {stretch}: J − 1 = {} vs σ/3K = {dv}",
                j - 1.0
            );
            // The incompressible closed form, within what the volume change allows:
            // λ̄^α = λ^α J^(−α/3), so |Δσ/σ| ≲ (α/3 + 1)|J − 1|.
            let incompressible = 35.0 * (stretch.powf(20.0) - stretch.powf(-10.0));
            let bound = (20.0 / 3.0 + 1.0) * (j - 1.0).abs() * 1.5;
            assert!(
                (cauchy - incompressible).abs() <= bound * incompressible.abs(),
                "λ = {stretch}: {cauchy} vs incompressible {incompressible}"
            );
        }
    }

    #[test]
    fn simple_shear_follows_the_closed_form() {
        // Simple shear F = I + γ e₁⊗e₂ is isochoric (J = 1, so λ̄ = λ and the
        // volumetric term vanishes). The in-plane principal stretches are
        // λ± = √(1 + γ²/4) ± γ/2; b = F Fᵀ has its principal directions at θ with
        // tan 2θ = 2/γ. So σ₁₂ = ½(τ₊ − τ₋) sin 2θ with τ₊ − τ₋ = μ(λ₊^α − λ₋^α) and
        // sin 2θ = 2/√(4 + γ²) = 2/(λ₊ + λ₋): σ₁₂ = μ(λ₊^α − λ₋^α)/(λ₊ + λ₋).
        let m = elastic_only();
        for gamma in [0.01, 0.1, 0.3, 0.6] {
            let f = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
            let sigma12 = m.elastic_first_piola(&f) * f.transpose(); // J = 1: σ = P Fᵀ
            let root = (1.0 + 0.25 * gamma * gamma).sqrt();
            let (up, down) = (root + 0.5 * gamma, root - 0.5 * gamma);
            let expected = 35.0 * (up.powf(20.0) - down.powf(20.0)) / (up + down);
            assert!(
                (sigma12[(0, 1)] - expected).abs() < 1e-6 * expected,
                "γ = {gamma}: {} vs {expected}",
                sigma12[(0, 1)]
            );
        }
        // Small strain: σ₁₂ → G₀ γ.
        let gamma = 1e-5;
        let f = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let s = (m.elastic_first_piola(&f) * f.transpose())[(0, 1)];
        assert!((s - 350.0 * gamma).abs() < 1e-6 * 350.0 * gamma, "{s}");
    }

    #[test]
    fn stress_relaxation_after_a_ramp_follows_the_prony_closed_form() {
        // Simple shear ramped at rate r to γ₀ over t_r, then held. The shear component
        // of dev E is γ/2, so each Maxwell term obeys Ḣ₁₂ + β H₁₂ = 2G·(r/2) = G r:
        // during the ramp H₁₂(t) = G r (1 − e^(−βt))/β, after it
        // H₁₂(t) = H₁₂(t_r) e^(−β(t − t_r)). The stress is σ₁₂ = G₀γ + Σ H₁₂ (to O(γ²)).
        // The exponential update is exact for a strain linear within each step, so the
        // only error is the O(γ²) geometry: γ₀ = 1e-4.
        let m = flesh();
        let (gamma0, t_ramp, dt): (f64, f64, f64) = (1e-4, 0.01, 1e-4);
        let rate = gamma0 / t_ramp;
        let mut state = m.initial_state();
        let closed_form = |t: f64| {
            let gamma = if t < t_ramp { rate * t } else { gamma0 };
            let visc: f64 = m
                .prony
                .iter()
                .map(|p| {
                    let b = p.decay;
                    let ramp_end = p.shear_modulus * rate * (1.0 - (-b * t.min(t_ramp)).exp()) / b;
                    if t <= t_ramp {
                        ramp_end
                    } else {
                        ramp_end * (-b * (t - t_ramp)).exp()
                    }
                })
                .sum();
            m.shear_modulus() * gamma + visc
        };
        let n = (0.5 / dt).round() as usize;
        for k in 1..=n {
            let t = k as f64 * dt;
            let gamma = if t < t_ramp { rate * t } else { gamma0 };
            let f = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
            let r = m.update(&f, dt, &mut state);
            let sigma12 = (r.first_piola * f.transpose())[(0, 1)];
            let expected = closed_form(t);
            assert!(
                (sigma12 - expected).abs() < 1e-3 * expected,
                "t = {t}: {sigma12} vs {expected}"
            );
        }
    }

    #[test]
    fn the_dashpots_dissipate_what_the_stored_energy_does_not_account_for() {
        // A shear cycle out and back (γ = 0.2 sin(πt/0.2), ending at γ = 0): the work
        // ∫ P:dF (trapezoids) done on the point minus the energy stored at the end is
        // what the dashpots dissipated. Elastic: the point ends where it started, so
        // both vanish to the quadrature error, O(Δt²) of the peak energy. Viscous:
        // positive, and no more than the work.
        for (m, viscous) in [(flesh(), true), (elastic_only(), false)] {
            let mut state = m.initial_state();
            let dt = 1e-4;
            let (mut work, mut stored, mut peak) = (0.0, 0.0, 0.0_f64);
            let mut reported = 0.0;
            let mut f_prev = Matrix3::identity();
            let mut p_prev = Matrix3::zeros();
            for k in 1..=2000 {
                let t = k as f64 * dt;
                let gamma = 0.2 * (std::f64::consts::PI * t / 0.2).sin();
                let f = Matrix3::new(1.0, gamma, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
                let r = m.update(&f, dt, &mut state);
                work += 0.5 * (r.first_piola + p_prev).dot(&(f - f_prev));
                f_prev = f;
                p_prev = r.first_piola;
                stored = r.stored_energy_density;
                reported += r.dissipated_energy_density;
                assert!(r.dissipated_energy_density >= 0.0, "step {k}");
                peak = peak.max(stored);
            }
            let dissipated = work - stored;
            // What the update reports step by step is the same dissipation, up to the
            // trapezoidal quadrature of the work here (O(Δt²)).
            assert!(
                (reported - dissipated).abs() < 1e-4 * peak,
                "reported {reported} vs work − stored {dissipated}"
            );
            if viscous {
                assert!(
                    dissipated > 0.1 * peak && dissipated <= work,
                    "{dissipated} of {work}"
                );
            } else {
                assert!(
                    dissipated.abs() < 1e-6 * peak,
                    "elastic: {dissipated} (peak {peak})"
                );
            }
        }
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let mut m = flesh();
        m.ogden[0].mu = -35.0;
        assert!(m.validate().unwrap_err().to_string().contains("ogden[]"));
        let mut m = flesh();
        m.poisson = 0.5;
        assert!(m.validate().unwrap_err().to_string().contains("poisson"));
        let mut m = flesh();
        m.prony[1].decay = 0.0;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("prony[].decay"));
        let mut m = flesh();
        m.density = f64::NAN;
        assert!(m.validate().unwrap_err().to_string().contains("density"));
        let mut m = flesh();
        m.ogden.clear();
        assert!(m.validate().unwrap_err().to_string().contains("ogden"));
    }
}
