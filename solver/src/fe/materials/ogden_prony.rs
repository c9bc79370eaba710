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

use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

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
/// Piola–Kirchhoff, reference frame) and the deviatoric Green strain they last saw.
#[derive(Clone, Debug, PartialEq)]
pub struct ViscousState {
    pub maxwell: Vec<Matrix3<f64>>,
    pub dev_green: Matrix3<f64>,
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
        }
    }

    /// Elastic strain energy W(F) per unit reference volume [J/m³]; NaN for J ≤ 0.
    pub fn strain_energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let Some((stretches, _, j)) = principal_stretches(f) else {
            return f64::NAN;
        };
        let iso = j.powf(-1.0 / 3.0);
        let deviatoric: f64 = self
            .ogden
            .iter()
            .map(|t| {
                t.mu / t.alpha
                    * stretches
                        .iter()
                        .map(|l| (iso * l).powf(t.alpha) - 1.0)
                        .sum::<f64>()
            })
            .sum();
        deviatoric + self.bulk_modulus() * (j - 1.0 - j.ln())
    }

    /// Elastic first Piola–Kirchhoff stress P = τ F⁻ᵀ [Pa]; NaN for J ≤ 0.
    pub fn elastic_first_piola(&self, f: &Matrix3<f64>) -> Matrix3<f64> {
        let Some((stretches, directions, j)) = principal_stretches(f) else {
            return Matrix3::from_element(f64::NAN);
        };
        let Some(f_inv) = f.try_inverse() else {
            return Matrix3::from_element(f64::NAN);
        };
        let iso = j.powf(-1.0 / 3.0);
        let volumetric = self.bulk_modulus() * (j - 1.0);
        let mut tau = [volumetric; 3];
        for t in &self.ogden {
            let powers = stretches.map(|l| (iso * l).powf(t.alpha));
            let mean = (powers[0] + powers[1] + powers[2]) / 3.0;
            for (tau_i, power) in tau.iter_mut().zip(powers) {
                *tau_i += t.mu * (power - mean);
            }
        }
        let mut kirchhoff = Matrix3::zeros();
        for (n, tau_i) in directions.column_iter().zip(tau) {
            kirchhoff += n * n.transpose() * tau_i;
        }
        kirchhoff * f_inv.transpose()
    }

    /// One evaluation at the end of a step of length `dt` [s] that took the point to
    /// F: advances `state` (the Maxwell stresses) and returns the total stress and the
    /// stored energy. `dt = 0` leaves the Maxwell stresses as they are (an evaluation
    /// without time passing, e.g. at the start).
    pub fn update(&self, f: &Matrix3<f64>, dt: f64, state: &mut ViscousState) -> OgdenResponse {
        let elastic = self.elastic_first_piola(f);
        let w = self.strain_energy_density(f);
        let dev_green = deviator(&(0.5 * (f.transpose() * f - Matrix3::identity())));
        let delta = dev_green - state.dev_green;
        let mut viscous = Matrix3::zeros();
        let mut stored = w;
        let mut dissipated = 0.0;
        for (h, p) in state.maxwell.iter_mut().zip(&self.prony) {
            if dt > 0.0 {
                let x = p.decay * dt;
                let decay = (-x).exp();
                // (1 − e^(−x))/x, written to stay accurate for small x.
                let weight = if x > 1e-8 {
                    -(-x).exp_m1() / x
                } else {
                    1.0 - 0.5 * x
                };
                let before = *h;
                *h = *h * decay + delta * (2.0 * p.shear_modulus * weight);
                if p.shear_modulus > 0.0 {
                    // With ė = Δe/Δt constant, H(τ) = C + (H₀ − C) e^(−βτ), C = 2GΔe/x:
                    // ∫ H dτ = Δt [H₀ w + 2G Δe (1 − w)/x], w = (1 − e^(−x))/x, so the
                    // work on the term is Δe : [H₀ w + 2G Δe (1 − w)/x]; what it does not
                    // store, (|H₁|² − |H₀|²)/(4G), its dashpot dissipated
                    // (= ∫ β|H|²/(2G) dτ ≥ 0).
                    let one_minus_w_over_x = if x > 1e-3 {
                        (x + (-x).exp_m1()) / (x * x)
                    } else {
                        0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0
                    };
                    let work = delta.dot(
                        &(before * weight + delta * (2.0 * p.shear_modulus * one_minus_w_over_x)),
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

/// The deviator A − ⅓ tr(A) I.
fn deviator(a: &Matrix3<f64>) -> Matrix3<f64> {
    a - Matrix3::identity() * (a.trace() / 3.0)
}

/// Principal stretches (ascending), their directions (columns, in the current
/// configuration: eigenvectors of b = F Fᵀ) and J = det F; `None` for J ≤ 0 or a
/// non-finite F.
fn principal_stretches(f: &Matrix3<f64>) -> Option<([f64; 3], Matrix3<f64>, f64)> {
    let j = f.determinant();
    if !(j > 0.0 && j.is_finite()) {
        return None;
    }
    let b = f * f.transpose();
    let eig = SymmetricEigen::new(b);
    let stretches = [0, 1, 2].map(|i| eig.eigenvalues[i].max(0.0).sqrt());
    Some((stretches, eig.eigenvectors, j))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    /// VIVA+'s flesh (Naseri et al. 2018): μ₁ = 35 Pa, α₁ = 20, ν = 0.49998, Prony
    /// shear moduli 0.8 / 1.8 / 2.2 kPa with decay 6 / 50 / 600 s⁻¹, ρ = 1100 kg/m³.
    fn flesh() -> OgdenProny {
        OgdenProny {
            density: 1100.0,
            ogden: vec![OgdenTerm {
                mu: 35.0,
                alpha: 20.0,
            }],
            poisson: 0.49998,
            prony: [(800.0, 6.0), (1800.0, 50.0), (2200.0, 600.0)]
                .map(|(g, b)| PronyTerm {
                    shear_modulus: g,
                    decay: b,
                })
                .to_vec(),
        }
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
