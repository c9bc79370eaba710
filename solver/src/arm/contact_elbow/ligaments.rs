//! The elbow's ligaments as tension-only non-linear springs, a few fibres per
//! bundle: each fibre's force rises quadratically over a toe region of strain
//! ε_toe and linearly beyond it, F(δ) = k δ²/(2 δ_toe) for δ ≤ δ_toe and
//! k (δ − δ_toe/2) after, δ_toe = ε_toe L₀ (the usual collagen toe-and-linear law,
//! e.g. Blankevoort & Huiskes 1991 for the knee), slack at the reference posture.
//! Attachment sites are in the forearm frame at θ0 (docs/contact-elbow.md §3).

use serde::{Deserialize, Serialize};

use crate::fe::curve::{Curve, Extrapolation};

/// Which bone a ligament end is fixed to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bone {
    Humerus,
    /// The proximal ulna patch (also what the annular ligament ring stands for).
    Ulna,
}

/// One bundle: its fibres run from `origins[i]` to `insertions[i]` (x along f,
/// lateral along n, anterior along a, from the elbow axis point, at θ0) [m].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bundle {
    pub name: String,
    pub origin_bone: Bone,
    pub insertion_bone: Bone,
    pub origins: Vec<[f64; 3]>,
    pub insertions: Vec<[f64; 3]>,
    /// The bundle's stiffness in its linear region [N/m], shared by its fibres.
    pub stiffness: f64,
    /// Strain at the end of the toe region.
    pub toe_strain: f64,
    /// The load at which the bundle fails [N], where a source gives it.
    #[serde(default)]
    pub failure_load: Option<f64>,
}

impl Bundle {
    /// Checks the values; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.origins.is_empty() || self.origins.len() != self.insertions.len() {
            return Err(format!(
                "{} origins and {} insertions: one of each per fibre, at least one",
                self.origins.len(),
                self.insertions.len()
            ));
        }
        for site in self.origins.iter().chain(&self.insertions) {
            if !site.iter().all(|v| v.is_finite()) {
                return Err(format!("a site {site:?} is not finite"));
            }
        }
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(format!("stiffness: {} must be positive", self.stiffness));
        }
        if !(self.toe_strain.is_finite() && self.toe_strain > 0.0 && self.toe_strain < 0.5) {
            return Err(format!(
                "toe_strain: {} must be in (0, 0.5)",
                self.toe_strain
            ));
        }
        if let Some(f) = self.failure_load {
            if !(f.is_finite() && f > 0.0) {
                return Err(format!("failure_load: {f} must be positive"));
            }
        }
        Ok(())
    }
}

/// The bundles: the medial (ulnar) collateral ligament's anterior and posterior
/// bundles, the radial collateral ligament and the lateral ulnar collateral
/// ligament. Sites are approximate anatomy (docs/contact-elbow.md §3): the humeral
/// origins near the flexion axis on the epicondyles, so that the anterior bundle and
/// the radial collateral stay taut through the arc (Regan et al. 1991); the
/// posterior bundle behind the axis, taut in flexion only. Stiffnesses are of the
/// order of Regan et al. 1991's bone–ligament–bone tests (approximate); the
/// anterior bundle, the strongest, fails near 260 N (ibid.).
pub fn default_bundles() -> Vec<Bundle> {
    vec![
        Bundle {
            name: "ucl_anterior".into(),
            origin_bone: Bone::Humerus,
            insertion_bone: Bone::Ulna,
            origins: vec![
                [0.002, -0.022, 0.002],
                [0.0, -0.022, 0.0],
                [-0.002, -0.022, -0.002],
            ],
            insertions: vec![
                [0.020, -0.010, -0.002],
                [0.018, -0.011, -0.005],
                [0.016, -0.012, -0.008],
            ],
            stiffness: 40e3,
            toe_strain: 0.03,
            failure_load: Some(260.0),
        },
        Bundle {
            name: "ucl_posterior".into(),
            origin_bone: Bone::Humerus,
            insertion_bone: Bone::Ulna,
            origins: vec![[-0.002, -0.021, -0.004], [-0.004, -0.020, -0.005]],
            insertions: vec![[-0.002, -0.009, -0.014], [-0.006, -0.009, -0.013]],
            stiffness: 30e3,
            toe_strain: 0.03,
            failure_load: None,
        },
        Bundle {
            name: "radial_collateral".into(),
            origin_bone: Bone::Humerus,
            insertion_bone: Bone::Ulna,
            origins: vec![[0.001, 0.030, 0.002], [-0.001, 0.030, -0.002]],
            insertions: vec![[0.012, 0.018, 0.008], [0.012, 0.018, -0.008]],
            stiffness: 20e3,
            toe_strain: 0.03,
            failure_load: None,
        },
        Bundle {
            name: "lateral_ulnar_collateral".into(),
            origin_bone: Bone::Humerus,
            insertion_bone: Bone::Ulna,
            origins: vec![[-0.001, 0.028, -0.003], [-0.003, 0.027, -0.004]],
            insertions: vec![[0.028, 0.008, -0.014], [0.026, 0.007, -0.015]],
            stiffness: 20e3,
            toe_strain: 0.03,
            failure_load: None,
        },
    ]
}

/// A fibre's force–elongation curve: stiffness `k` [N/m] in the linear region,
/// toe up to elongation `toe` [m] (tabulated at 8 points, exact at them; linear
/// extrapolation beyond the last).
pub fn fibre_law(k: f64, toe: f64) -> Curve {
    let mut points = Vec::with_capacity(10);
    for i in 0..=8 {
        let d = toe * i as f64 / 8.0;
        points.push([d, k * d * d / (2.0 * toe)]);
    }
    points.push([2.0 * toe, k * 1.5 * toe]);
    Curve::Table {
        points,
        extrapolation: Extrapolation::Linear,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fibre_law_has_a_toe_and_a_linear_region_continuous_in_slope() {
        // k = 40 N/mm over δ_toe = 0.6 mm: F(δ_toe) = k δ_toe/2 = 12 N; at
        // 2 δ_toe, k · 1.5 δ_toe = 36 N; beyond, the slope k; slack: 0.
        let law = fibre_law(40e3, 6e-4);
        assert!((law.value(6e-4) - 12.0).abs() < 1e-12);
        assert!((law.value(1.2e-3) - 36.0).abs() < 1e-12);
        assert!((law.value(2.2e-3) - 76.0).abs() < 1e-9);
        assert!((law.slope(1.0e-3) - 40e3).abs() < 1e-6);
        // Between its points the table is the parabola's chord, within
        // k h²/(8 δ_toe) of it (h = δ_toe/8 the spacing: 0.047 N).
        let mid = law.value(3e-4 + 3.75e-5);
        let exact = 40e3 * (3.375e-4f64).powi(2) / (2.0 * 6e-4);
        assert!((mid - exact).abs() < 40e3 * (7.5e-5f64).powi(2) / (8.0 * 6e-4) + 1e-12);
        assert_eq!(law.value(0.0), 0.0);
        for b in default_bundles() {
            assert_eq!(b.origins.len(), b.insertions.len(), "{}", b.name);
        }
    }
}
