//! The parameters of the deformable lower arm, each with the source of its value.

use serde::{Deserialize, Serialize};

use super::DeformableArmError;
use crate::fe::materials::{OgdenProny, OgdenTerm, PronyTerm};

/// Everything the generator needs beyond `arm.json`. SI units. `Default` is the
/// model of `docs/deformable-arm.md`; the two circumferences are calibrated
/// (`calibration.rs`, regression test `calibration_regression_*` in `mod.rs`).
///
/// Values marked *approximate* could not be checked against their source here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeformableArmParams {
    // ------------------------------------------------------------------ bones
    /// Rigid slices per bone (ulna and radius each). 5 gives slices of about 50 mm
    /// (the ulna's proximal patch 45 mm, its shaft slices 54 mm, the radius's 48 mm),
    /// each crossed by four or more tissue layers. The step scales with the slice
    /// length (a beam's axial stiffness over a slice's mass): at 10 slices the beams
    /// set it at 8.9 µs, at 5 they allow 20 µs or more and the flesh (18–19 µs) sets
    /// it, so a run takes half the steps. A bone as stiff as cortical bone barely bends
    /// under the loads here; 4 beams per bone still give its first bending mode
    /// (docs/deformable-arm.md §4).
    pub slices_per_bone: usize,
    /// Length of the first ulna slice, the rigid proximal ulna patch on which the
    /// elbow joint acts [m]: from the olecranon tip past the coronoid process, which
    /// in arm26's ulna mesh is the section-area peak 30–37 mm from the tip (10–14 % of
    /// the ulna; `arm.json` `bones.ulna`), so the whole trochlear notch is rigid.
    pub ulna_proximal_patch_length: f64,
    /// Cortical wall thickness [m], shafts and the shell of the end slices: about
    /// 2.5 mm (VIVA+ uses 2.48 mm; approximate).
    pub cortex_thickness: f64,
    /// Cortical bone density [kg/m³]: 1973 (VIVA+'s cortical bone; approximate).
    pub cortical_density: f64,
    /// Trabecular bone density, the core of the end slices (epiphyses) [kg/m³]:
    /// 1000 (VIVA+'s trabecular bone; approximate).
    pub trabecular_density: f64,
    /// Density of the marrow in the shafts' medullary canal [kg/m³]: 1000,
    /// approximate (marrow is mostly fat and water, about 0.9–1.0 g/cm³; no source
    /// checked). The tissue elements there carry no mass, so the canal needs its own.
    pub marrow_density: f64,
    /// Young's modulus of cortical bone, for the beams [Pa]: 12.5 GPa (VIVA+'s cortical
    /// bone, as `fe::elements::beam` uses it).
    pub cortical_young: f64,
    /// Poisson's ratio of cortical bone: 0.3 (VIVA+).
    pub cortical_poisson: f64,
    /// Rotary inertia added to every bone slice about each axis [kg m²] (selective
    /// mass scaling of the slices' rotations, as explicit codes scale the rotary
    /// inertia of beams): a slice is light in rotation (a few 1e-6 kg m² at 50 mm),
    /// so the beams' bending, the muscles pulling off its axis and the elbow damper
    /// on the proximal patch (bound 2I/c) would set the step (11 µs under the
    /// closed loop's 2.6 N m s/rad). 3e-5 kg m² per slice (10 slices: 0.9 % of the
    /// lower arm's 0.0324 kg m² about the elbow) brings those bounds to the flesh's
    /// (18–19 µs). Counted in the lower arm's inertia, so in the calibration, and
    /// reported (`armsim model`: `mesh.added_rotary_inertia_kgm2`).
    pub slice_added_inertia: f64,
    // ------------------------------------------------------------------ soft tissue
    /// Soft-tissue density [kg/m³]: 1100 (VIVA+'s flesh, after Naseri et al. 2018;
    /// `fe::materials::ogden_prony`). Calibration may move it within 1050–1100.
    pub tissue_density: f64,
    /// The flesh's hyper-viscoelastic law (`fe::materials::ogden_prony`), VIVA+'s
    /// flesh after Naseri et al. (2018): one Ogden term μ₁ = 35 Pa, α₁ = 20 (long-term
    /// shear modulus G₀ = μ₁α₁/2 = 350 Pa) ...
    pub tissue_ogden: Vec<OgdenTerm>,
    /// ... Poisson's ratio 0.49998 (nearly incompressible: K = 8.75 MPa) ...
    pub tissue_poisson: f64,
    /// ... and the Prony shear terms 0.8 / 1.8 / 2.2 kPa decaying at 6 / 50 / 600 s⁻¹.
    pub tissue_prony: Vec<PronyTerm>,
    /// Circumference of the forearm at the elbow axis and proximal of it [m].
    /// CALIBRATED with the wrist circumference to the rigid lower arm's mass and
    /// inertia about the elbow axis (`calibration.rs`): 0.2659 m. Literature: ANSUR II
    /// (Gordon et al. 2014), men, forearm circumference (flexed) mean ≈ 0.300 m,
    /// SD ≈ 0.016 m (approximate), taken at the forearm's largest girth with the fist
    /// clenched, so an upper value for a relaxed forearm at the elbow; the calibrated
    /// value is about 2 SD below it.
    pub elbow_circumference: f64,
    /// Circumference at the wrist [m], reached linearly from the elbow at the wrist
    /// plane. CALIBRATED: 0.1817 m. ANSUR II (Gordon et al. 2014), men, wrist
    /// circumference mean ≈ 0.175 m, SD ≈ 0.009 m (approximate): about 1 SD above.
    pub wrist_circumference: f64,
    /// Antero-posterior depth over medio-lateral width of the cross-section at the
    /// elbow: 0.8 (approximate; the proximal forearm is nearly round).
    pub elbow_aspect_ratio: f64,
    /// The same at the wrist: 0.7 (approximate: wrist breadth about 60 mm, depth about
    /// 42 mm for men).
    pub wrist_aspect_ratio: f64,
    /// Soft tissue proximal of the olecranon tip [m]: the envelope starts this far
    /// proximal of the most proximal point of the proximal ulna patch. 5 mm (skin and
    /// bursa over the olecranon; approximate).
    pub olecranon_cover: f64,
    /// Elements across the cross-section, each way (an n × n grid of the square
    /// mapped to the ellipse): 8, cells of 8–13 mm.
    pub cross_section_divisions: usize,
    /// Target axial element length [m]: 10 mm (the layers are spread evenly).
    pub layer_spacing: f64,
    // ------------------------------------------------------------------ upper-arm sleeve
    /// Length of the upper-arm sleeve along the humerus beyond its sweep round the
    /// point of the elbow [m] (`sleeve.rs`, docs/deformable-arm.md §7): 50 mm, about a
    /// fifth of the humerus, where the skin over the triceps no longer moves with the
    /// elbow (approximate). 0 builds no sleeve.
    pub sleeve_length: f64,
    /// Element columns of the sleeve, counted from the posterior skin inward: 2 of the
    /// 8 (the posterior quarter of the section, u ≤ −0.5, the skin, fat and the
    /// superficial layer over the olecranon and triceps). More columns come closer to
    /// the sweep line, where the swept elements thin out and would set the step.
    pub sleeve_columns: usize,
    /// Sections of the sweep round the point of the elbow: 4 (about 22° each; the
    /// innermost elements are then 5 mm thick, no thinner than the forearm's).
    pub sleeve_sweep_divisions: usize,
    // ------------------------------------------------------------------ hand
    /// Mass of the hand bones carried by the rigid hand [kg]: 0.1 (docs/model.md §6:
    /// the rigid lower arm includes about 0.1 kg of hand bones).
    pub hand_bones_mass: f64,
    /// Their distance from the elbow axis along the forearm axis [m]: 0.34
    /// (docs/model.md §6, as `arm.json` `lower_arm.source` uses it).
    pub hand_bones_distance: f64,
    /// The hand's radii of gyration about its centre of mass [m], about the elbow
    /// axis direction, the anterior direction and the forearm axis: de Leva's (1996)
    /// hand, transverse, sagittal and longitudinal r (0.513, 0.628, 0.401) × its length
    /// 0.0866 m (`upstream/segment_params.json`), as if the hand were in anatomical
    /// position (arm26's supinated forearm).
    pub hand_radii_of_gyration: [f64; 3],
}

/// The largest `cross_section_divisions`: 32 (the default is 8; 16 has been run).
/// The mesh grows as its square.
pub const MAX_CROSS_SECTION_DIVISIONS: usize = 32;
/// The smallest `layer_spacing` [m]: 2 mm, about 140 layers over the forearm
/// (the default is 10 mm; 5 mm has been run). With 32 divisions: 32² × 140 ≈ 0.14
/// million hexahedra.
pub const MIN_LAYER_SPACING: f64 = 0.002;
/// The largest `slices_per_bone`: 50, slices of about 5 mm (the default is 5).
pub const MAX_SLICES_PER_BONE: usize = 50;
/// The largest `sleeve_sweep_divisions`: 32 (the default is 4).
pub const MAX_SLEEVE_SWEEP_DIVISIONS: usize = 32;

impl Default for DeformableArmParams {
    fn default() -> Self {
        let hand_length = 0.086_645_6;
        let flesh = OgdenProny::viva_plus_flesh();
        DeformableArmParams {
            slices_per_bone: 5,
            ulna_proximal_patch_length: 0.045,
            cortex_thickness: 0.0025,
            cortical_density: 1973.0,
            trabecular_density: 1000.0,
            marrow_density: 1000.0,
            cortical_young: 12.5e9,
            cortical_poisson: 0.3,
            slice_added_inertia: 3e-5,
            tissue_density: flesh.density,
            tissue_ogden: flesh.ogden,
            tissue_poisson: flesh.poisson,
            tissue_prony: flesh.prony,
            elbow_circumference: 0.265877,
            wrist_circumference: 0.181741,
            elbow_aspect_ratio: 0.8,
            wrist_aspect_ratio: 0.7,
            olecranon_cover: 0.005,
            cross_section_divisions: 8,
            layer_spacing: 0.010,
            sleeve_length: 0.05,
            sleeve_columns: 2,
            sleeve_sweep_divisions: 4,
            hand_bones_mass: 0.1,
            hand_bones_distance: 0.34,
            hand_radii_of_gyration: [0.513, 0.628, 0.401].map(|r| r * hand_length),
        }
    }
}

/// The error for one parameter.
pub(crate) fn invalid(parameter: &str, message: impl Into<String>) -> DeformableArmError {
    DeformableArmError::Parameter {
        parameter: parameter.to_string(),
        message: message.into(),
    }
}

/// `v` must be finite and above zero, or at least zero if `zero_allowed`.
fn above_zero(parameter: &str, v: f64, zero_allowed: bool) -> Result<(), DeformableArmError> {
    let (ok, bound) = if zero_allowed {
        (v >= 0.0, ">= 0")
    } else {
        (v > 0.0, "> 0")
    };
    match v.is_finite() && ok {
        true => Ok(()),
        false => Err(invalid(parameter, format!("{v} must be {bound}"))),
    }
}

impl DeformableArmParams {
    /// The flesh as the engine's material: `tissue_density` and the `tissue_*` law.
    pub fn tissue_material(&self) -> OgdenProny {
        OgdenProny {
            density: self.tissue_density,
            ogden: self.tissue_ogden.clone(),
            poisson: self.tissue_poisson,
            prony: self.tissue_prony.clone(),
        }
    }

    /// The checks that need no geometry: sizes, densities, moduli and counts. The
    /// checks against the bones (a cortex thicker than a bone's radius, an envelope
    /// inside a bone, a layer spacing that leaves a slice without a layer, a patch
    /// longer than the ulna) are in [`DeformableArmParams::validate`].
    pub fn validate_values(&self) -> Result<(), DeformableArmError> {
        if self.slices_per_bone < 3 {
            return Err(invalid(
                "slices_per_bone",
                format!(
                    "{} is too few: each bone needs its two end slices and a shaft slice",
                    self.slices_per_bone
                ),
            ));
        }
        for (name, v) in [
            (
                "ulna_proximal_patch_length",
                self.ulna_proximal_patch_length,
            ),
            ("cortex_thickness", self.cortex_thickness),
            ("cortical_density", self.cortical_density),
            ("trabecular_density", self.trabecular_density),
            ("marrow_density", self.marrow_density),
            ("cortical_young", self.cortical_young),
            ("tissue_density", self.tissue_density),
            ("elbow_circumference", self.elbow_circumference),
            ("wrist_circumference", self.wrist_circumference),
            ("elbow_aspect_ratio", self.elbow_aspect_ratio),
            ("wrist_aspect_ratio", self.wrist_aspect_ratio),
            ("layer_spacing", self.layer_spacing),
            ("hand_bones_distance", self.hand_bones_distance),
        ] {
            above_zero(name, v, false)?;
        }
        above_zero("olecranon_cover", self.olecranon_cover, true)?;
        above_zero("slice_added_inertia", self.slice_added_inertia, true)?;
        above_zero("sleeve_length", self.sleeve_length, true)?;
        above_zero("hand_bones_mass", self.hand_bones_mass, true)?;
        for r in self.hand_radii_of_gyration {
            above_zero("hand_radii_of_gyration", r, true)?;
        }
        // The terms first, by index (the material's own checks say `prony[].decay`).
        for (k, t) in self.tissue_ogden.iter().enumerate() {
            for (field, v) in [("mu", t.mu), ("alpha", t.alpha)] {
                if !v.is_finite() {
                    let name = format!("tissue_ogden[{k}].{field}");
                    return Err(invalid(&name, format!("{v} must be finite")));
                }
            }
            if t.mu * t.alpha <= 0.0 {
                return Err(invalid(
                    &format!("tissue_ogden[{k}]"),
                    format!("mu·alpha = {}·{} must be positive", t.mu, t.alpha),
                ));
            }
        }
        for (k, t) in self.tissue_prony.iter().enumerate() {
            above_zero(
                &format!("tissue_prony[{k}].shear_modulus"),
                t.shear_modulus,
                true,
            )?;
            above_zero(&format!("tissue_prony[{k}].decay"), t.decay, false)?;
        }
        // The material's own checks name its fields (`poisson: …`, `prony[1].decay: …`):
        // here they are the parameters `tissue_poisson`, `tissue_prony[1].decay`, …
        self.tissue_material().validate().map_err(|e| {
            let message = e.to_string();
            match message.split_once(": ") {
                Some((field, rest)) => invalid(&format!("tissue_{field}"), rest),
                None => invalid("tissue_material", message.clone()),
            }
        })?;
        let nu = self.cortical_poisson;
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return Err(invalid(
                "cortical_poisson",
                format!("{nu} is outside (-1, 0.5)"),
            ));
        }
        for (name, q) in [
            ("elbow_aspect_ratio", self.elbow_aspect_ratio),
            ("wrist_aspect_ratio", self.wrist_aspect_ratio),
        ] {
            // depth / width: the forearm is wider medio-laterally than it is deep
            if q > 1.0 {
                return Err(invalid(
                    name,
                    format!("{q} must be <= 1 (depth over width)"),
                ));
            }
        }
        if self.cross_section_divisions < 2 {
            return Err(invalid(
                "cross_section_divisions",
                format!("{} is too few: at least 2", self.cross_section_divisions),
            ));
        }
        // Upper bounds, checked before any mesh is allocated (docs/reliability.md):
        // each is well past the finest mesh the project has run (16 divisions,
        // 5 mm layers) and keeps the largest mesh they allow to about 0.15 million
        // hexahedra.
        let limits = [
            (
                "cross_section_divisions",
                self.cross_section_divisions,
                MAX_CROSS_SECTION_DIVISIONS,
            ),
            ("slices_per_bone", self.slices_per_bone, MAX_SLICES_PER_BONE),
            (
                "sleeve_sweep_divisions",
                self.sleeve_sweep_divisions,
                MAX_SLEEVE_SWEEP_DIVISIONS,
            ),
            (
                "sleeve_columns",
                self.sleeve_columns,
                self.cross_section_divisions,
            ),
        ];
        for (name, n, max) in limits {
            if n > max {
                return Err(invalid(name, format!("{n} is more than the {max} allowed")));
            }
        }
        if self.layer_spacing < MIN_LAYER_SPACING {
            return Err(invalid(
                "layer_spacing",
                format!(
                    "{:?} m is below the {MIN_LAYER_SPACING} m allowed",
                    self.layer_spacing
                ),
            ));
        }
        Ok(())
    }
}
