//! The constitutive law as the hexahedron sees it: P(F) and the stored energy
//! density at the element's one integration point, plus the small-strain moduli
//! its wave speed, stable-step bound and hourglass stiffness are built from.
//!
//! [`SolidLaw`] is implemented by [`NeoHookeanLaw`] (elastic, no state) and by
//! [`OgdenPronyStep`] (one evaluation of the hyper-viscoelastic law over one time
//! step, advancing a [`ViscousState`] that the caller owns). `Hex8::compute_with`
//! is generic over it, so the law is resolved at compile time and nothing is
//! allocated per evaluation.

use nalgebra::Matrix3;

use super::neo_hookean::{Lame, NeoHookean};
use super::ogden_prony::{OgdenProny, PronyFactors, ViscousState};

/// Density and the small-strain moduli of a material, as the element needs them.
/// For a viscous law these are the *instantaneous* moduli (the stiffest response,
/// which a fast wave and therefore the explicit step see).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementModuli {
    /// ρ [kg/m³].
    pub density: f64,
    /// Lamé's λ [Pa]; λ + 2μ is the p-wave modulus.
    pub lambda: f64,
    /// Shear modulus μ [Pa].
    pub mu: f64,
    /// Young's modulus E [Pa] (hourglass stiffness).
    pub young: f64,
    /// Poisson's ratio ν (hourglass stiffness).
    pub poisson: f64,
    /// Dilatational wave speed c = √((λ + 2μ)/ρ) [m/s] of these moduli
    /// ([`ElementModuli::dilatational_wave_speed`]), kept so that the element's
    /// stable step does not recompute a material constant per evaluation.
    pub wave_speed: f64,
}

impl ElementModuli {
    /// c = √((λ + 2μ)/ρ) [m/s].
    pub fn dilatational_wave_speed(density: f64, lambda: f64, mu: f64) -> f64 {
        ((lambda + 2.0 * mu) / density).sqrt()
    }
}

/// A stress law for `Hex8::compute_with`.
pub trait SolidLaw {
    /// Density and the small-strain moduli (instantaneous for a viscous law).
    fn moduli(&self) -> ElementModuli;
    /// First Piola–Kirchhoff stress P [Pa] and stored energy per unit reference
    /// volume [J/m³] at F. The element passes J = det F > 0 and F⁻ᵀ, which it has
    /// already computed. `&mut self`: a viscous law advances its state here.
    fn stress(&mut self, f: &Matrix3<f64>, f_inv_t: &Matrix3<f64>, j: f64) -> (Matrix3<f64>, f64);
}

/// The compressible Neo-Hookean law with its constants precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeoHookeanLaw {
    pub lame: Lame,
    pub density: f64,
    pub young: f64,
    pub poisson: f64,
    /// √((λ + 2μ)/ρ) [m/s].
    pub wave_speed: f64,
}

impl From<&NeoHookean> for NeoHookeanLaw {
    fn from(m: &NeoHookean) -> NeoHookeanLaw {
        let lame = m.lame_constants();
        NeoHookeanLaw {
            lame,
            density: m.density,
            young: m.young,
            poisson: m.poisson,
            wave_speed: ElementModuli::dilatational_wave_speed(m.density, lame.lambda, lame.mu),
        }
    }
}

impl SolidLaw for NeoHookeanLaw {
    #[inline]
    fn moduli(&self) -> ElementModuli {
        ElementModuli {
            density: self.density,
            lambda: self.lame.lambda,
            mu: self.lame.mu,
            young: self.young,
            poisson: self.poisson,
            wave_speed: self.wave_speed,
        }
    }

    /// P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ, W = μ/2 (I₁ − 3) − μ ln J + λ/2 (ln J)².
    #[inline]
    fn stress(&mut self, f: &Matrix3<f64>, f_inv_t: &Matrix3<f64>, j: f64) -> (Matrix3<f64>, f64) {
        let Lame { lambda, mu } = self.lame;
        let ln_j = j.ln();
        let p = (f - f_inv_t) * mu + f_inv_t * (lambda * ln_j);
        let w = 0.5 * mu * (f.norm_squared() - 3.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j;
        (p, w)
    }
}

impl OgdenProny {
    /// The element moduli of the instantaneous small-strain response: K and
    /// G_inst = G₀ + Σ G_m, so λ = K − ⅔ G_inst, μ = G_inst (λ + 2μ = K + 4/3 G_inst),
    /// E = 9 K G_inst/(3K + G_inst), ν = (3K − 2G_inst)/(2(3K + G_inst)).
    pub fn element_moduli(&self) -> ElementModuli {
        let k = self.bulk_modulus();
        let g = self.instantaneous_shear_modulus();
        let lambda = k - 2.0 / 3.0 * g;
        ElementModuli {
            density: self.density,
            lambda,
            mu: g,
            young: 9.0 * k * g / (3.0 * k + g),
            poisson: (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
            wave_speed: ElementModuli::dilatational_wave_speed(self.density, lambda, g),
        }
    }
}

/// One evaluation of the Ogden–Prony law at the end of a step of length `dt`:
/// [`SolidLaw::stress`] advances `state` by `dt` (see [`OgdenProny::update`]) and
/// keeps the energy the dashpots dissipated over the step, [`Self::dissipated`].
#[derive(Debug)]
pub struct OgdenPronyStep<'a> {
    material: &'a OgdenProny,
    moduli: ElementModuli,
    factors: &'a PronyFactors,
    state: &'a mut ViscousState,
    dissipated: f64,
}

impl<'a> OgdenPronyStep<'a> {
    /// `moduli` = `material.element_moduli()` and `factors` =
    /// `material.step_factors(dt)` (both precomputed by the caller).
    pub fn new(
        material: &'a OgdenProny,
        moduli: ElementModuli,
        factors: &'a PronyFactors,
        state: &'a mut ViscousState,
    ) -> OgdenPronyStep<'a> {
        OgdenPronyStep {
            material,
            moduli,
            factors,
            state,
            dissipated: 0.0,
        }
    }

    /// Energy per unit reference volume the dashpots dissipated over the step of
    /// the last [`SolidLaw::stress`] call [J/m³] (0 before it).
    pub fn dissipated(&self) -> f64 {
        self.dissipated
    }
}

impl SolidLaw for OgdenPronyStep<'_> {
    fn moduli(&self) -> ElementModuli {
        self.moduli
    }

    fn stress(&mut self, f: &Matrix3<f64>, f_inv_t: &Matrix3<f64>, j: f64) -> (Matrix3<f64>, f64) {
        let r = self
            .material
            .update_with(f, Some(f_inv_t), j, self.factors, self.state);
        self.dissipated = r.dissipated_energy_density;
        (r.first_piola, r.stored_energy_density)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::materials::{OgdenTerm, PronyTerm};

    #[test]
    fn ogden_prony_moduli_are_the_instantaneous_ones() {
        // K = 2G₀(1+ν)/(3(1−2ν)) with G₀ = ½μα = 100 Pa, ν = 0.25: K = 2·100·1.25/1.5
        // = 166.67 Pa; G_inst = 100 + 50 = 150 Pa. Then λ + 2μ = K + 4/3 G_inst = 366.67,
        // and E, ν are the isotropic pair of (K, G_inst): E = 2G(1 + ν).
        let m = OgdenProny {
            density: 1000.0,
            ogden: vec![OgdenTerm {
                mu: 10.0,
                alpha: 20.0,
            }],
            poisson: 0.25,
            prony: vec![PronyTerm {
                shear_modulus: 50.0,
                decay: 10.0,
            }],
        };
        let e = m.element_moduli();
        let k = 2.0 * 100.0 * 1.25 / 1.5;
        assert!((e.lambda + 2.0 * e.mu - (k + 4.0 / 3.0 * 150.0)).abs() < 1e-9);
        assert!((e.mu - 150.0).abs() < 1e-12);
        assert!((e.young - 2.0 * 150.0 * (1.0 + e.poisson)).abs() < 1e-9);
        assert!((e.young / (3.0 * (1.0 - 2.0 * e.poisson)) - k).abs() < 1e-9);
    }

    #[test]
    fn neo_hookean_law_is_the_material_s_own() {
        // The law's P and W against NeoHookean::first_piola / strain_energy_density.
        let m = NeoHookean {
            density: 1000.0,
            young: 1e6,
            poisson: 0.3,
        };
        let f = Matrix3::new(1.05, 0.02, 0.0, -0.01, 0.97, 0.03, 0.0, 0.01, 1.02);
        let j = f.determinant();
        let f_inv_t = f.try_inverse().unwrap().transpose();
        let (p, w) = NeoHookeanLaw::from(&m).stress(&f, &f_inv_t, j);
        assert!((p - m.first_piola(&f)).abs().max() < 1e-9);
        assert!((w - m.strain_energy_density(&f)).abs() < 1e-9);
    }
}
