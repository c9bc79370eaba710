//! The deformable lower arm: mesh generator and mass properties (docs/model.md §6,
//! docs/deformable-arm.md). Geometry and data only; turning a [`DeformableArm`] into a
//! [`crate::fe::Model`] is the engine wiring's job.
//!
//! * the ulna and the radius are chains of rigid slices (`bones.rs`) joined by
//!   co-rotational beams (`fe::elements::beam`), their centrelines and diameters from
//!   `arm.json` `bones` (OpenSim arm26's bone meshes);
//! * the soft tissue is a structured hexahedral mesh of an elliptical envelope from
//!   just proximal of the olecranon to the wrist (`tissue.rs`), its nodes inside a
//!   bone tied to that bone's slice;
//! * the upper-arm sleeve continues the posterior flesh round the point of the elbow
//!   and up the back of the upper arm, fixed to the humerus at its far end
//!   (`sleeve.rs`);
//! * the hand is a rigid lump on the distal radius patch (`hand.rs`);
//! * mass properties by 2 × 2 × 2 Gauss quadrature (`mass.rs`), element quality and
//!   the stable step (`quality.rs`), and the calibration of the two circumferences to
//!   the rigid lower arm's mass and inertia (`calibration.rs`).
//!
//! Everything is in the global frame of `arm.json`, in the 88° posture.
//!
//! ```
//! use solver::arm::ArmModel;
//! use solver::arm::deformable::{generate, DeformableArmParams};
//! let arm = ArmModel::bundled()?;
//! let lower = generate(&arm, &DeformableArmParams::default())?;
//! let (c, n) = arm.axis();
//! let i = lower.mass_properties(false).about_axis(&c, &n); // kg m² about the elbow axis
//! assert!((i / arm.lower_arm_inertia(false) - 1.0).abs() < 0.02);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod bones;
mod calibration;
mod fe_parts;
mod frame;
mod hand;
mod mass;
mod params;
mod quality;
mod sleeve;
mod tissue;

use std::fmt;

use nalgebra::Vector3;

use crate::fe::materials::OgdenProny;

pub use bones::{Bone, BoneBeam, BoneSlice, SliceKind};
pub use calibration::{calibrate_circumferences, CalibrationTargets};
pub use fe_parts::{
    fe_parts, FeParts, Placement, TISSUE_IN_BONE_PART, TISSUE_MATERIAL, TISSUE_PART,
};
pub use frame::ForearmFrame;
pub use hand::{HandBody, HandMassLump};
pub use mass::{MassProperties, MassSum};
pub use params::DeformableArmParams;
pub use quality::{corner_scaled_jacobians, MeshQuality};
pub use sleeve::Sleeve;
pub use tissue::{
    ellipse_perimeter, square_to_disc, Envelope, TissueGrid, TissueHex, TissuePart,
    MIN_TIED_PER_LAYER,
};

use crate::arm::ArmModel;
use crate::fe::elements::hex8::Hex8;
use params::invalid;

type V3 = Vector3<f64>;

/// Why a deformable arm could not be generated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DeformableArmError {
    /// A parameter out of range or inconsistent with the bones; names the parameter.
    #[error("deformable arm: {parameter}: {message}")]
    Parameter { parameter: String, message: String },
    /// The arm data lacks what the generator needs.
    #[error("deformable arm: {0}")]
    Data(String),
    #[error("deformable arm: calibration: {0}")]
    Calibration(String),
}

/// The generated lower arm: plain data for the engine wiring.
#[derive(Clone, Debug)]
pub struct DeformableArm {
    pub frame: ForearmFrame,
    pub envelope: Envelope,
    pub grid: TissueGrid,
    /// Tissue node positions [m] (global, θ0), numbered by `grid`.
    pub nodes: Vec<V3>,
    pub hexes: Vec<TissueHex>,
    /// The upper-arm sleeve (`sleeve.rs`), if `sleeve_length` > 0: upper-arm flesh,
    /// not part of the lower arm's mass properties.
    pub sleeve: Option<Sleeve>,
    /// The flesh's density [kg/m³]; an element's is this times its tissue fraction.
    pub tissue_density: f64,
    /// The flesh's law (its density is `tissue_density`).
    pub tissue_material: OgdenProny,
    /// Rotary inertia added to every slice about each axis [kg m²]
    /// (`DeformableArmParams::slice_added_inertia`).
    pub slice_added_inertia: f64,
    /// The bone slices: the ulna's proximal to distal, then the radius's.
    pub slices: Vec<BoneSlice>,
    pub beams: Vec<BoneBeam>,
    pub hand: HandBody,
    pub hand_mass: HandMassLump,
    /// Each bone's length, end to end: in `arm.json` and as modelled (first slice's
    /// start to last slice's end; the radius ends at the wrist plane, its styloid tip
    /// beyond is left to the rigid hand) [m].
    pub ulna_length: (f64, f64),
    pub radius_length: (f64, f64),
    /// How many interior nodes were moved onto a bone's contour to be tied.
    pub moved_nodes: usize,
    /// The tissue's instantaneous dilatational wave speed √((K + 4/3 G_inst)/ρ) [m/s],
    /// for the step estimate.
    pub wave_speed: f64,
}

/// The forearm's skin as [`generate`] would mesh it from `p`, without meshing: the
/// rigid lower arm's flexion limit takes its flesh from it.
pub fn forearm_envelope(
    arm: &ArmModel,
    p: &DeformableArmParams,
) -> Result<Envelope, DeformableArmError> {
    Ok(layout(arm, p)?.envelope)
}

/// What the engine needs to know about the layout, computed before meshing.
struct Layout {
    frame: ForearmFrame,
    slices: Vec<BoneSlice>,
    ulna_slices: usize,
    envelope: Envelope,
    ulna_length: (f64, f64),
    radius_length: (f64, f64),
}

fn layout(arm: &ArmModel, p: &DeformableArmParams) -> Result<Layout, DeformableArmError> {
    p.validate_values()?;
    let bones = arm.data().bones.as_ref().ok_or_else(|| {
        DeformableArmError::Data(
            "the arm data has no `bones` section (re-run scripts/arm_derive_geometry.py)".into(),
        )
    })?;
    let frame = ForearmFrame::new(arm);
    // The tissue ends at the wrist plane, where the rigid hand begins.
    let x_end = frame.length;
    let ulna = bones::bone_slices(Bone::Ulna, &bones.ulna, &frame, x_end, p)?;
    let radius = bones::bone_slices(Bone::Radius, &bones.radius, &frame, x_end, p)?;
    let modelled = |s: &[BoneSlice]| (s[s.len() - 1].end - s[0].start).norm();
    let ulna_length = (bones.ulna.length_m, modelled(&ulna));
    let radius_length = (bones.radius.length_m, modelled(&radius));
    let ulna_slices = ulna.len();
    let slices: Vec<BoneSlice> = ulna.into_iter().chain(radius).collect();
    let start = slices
        .iter()
        .map(|s| bones::min_along(&frame, s))
        .fold(f64::INFINITY, f64::min)
        - p.olecranon_cover;
    let envelope = Envelope {
        frame,
        start,
        end: x_end,
        elbow_circumference: p.elbow_circumference,
        wrist_circumference: p.wrist_circumference,
        elbow_aspect_ratio: p.elbow_aspect_ratio,
        wrist_aspect_ratio: p.wrist_aspect_ratio,
    };
    bones_inside_envelope(&envelope, &slices)?;
    every_slice_has_a_layer(&envelope, &slices, p.layer_spacing)?;
    Ok(Layout {
        frame,
        slices,
        ulna_slices,
        envelope,
        ulna_length,
        radius_length,
    })
}

/// Every slice's cylinder must lie inside the skin: checked on 24 points around its
/// two end circles and its middle circle (the envelope is convex between them up to
/// the small curvature of its depth profile).
fn bones_inside_envelope(env: &Envelope, slices: &[BoneSlice]) -> Result<(), DeformableArmError> {
    for s in slices {
        let e1 = s.axis.cross(&env.frame.anterior).normalize();
        let e2 = s.axis.cross(&e1);
        for t in [0.0, 0.5, 1.0] {
            for k in 0..24 {
                let phi = std::f64::consts::TAU * k as f64 / 24.0;
                let p = s.start
                    + (s.end - s.start) * t
                    + (e1 * phi.cos() + e2 * phi.sin()) * s.outer_radius();
                if env.level(&p) >= 1.0 {
                    let x = env.frame.along(&p);
                    let name = if x < 0.5 * env.frame.length {
                        "elbow_circumference"
                    } else {
                        "wrist_circumference"
                    };
                    let value = if name == "elbow_circumference" {
                        env.elbow_circumference
                    } else {
                        env.wrist_circumference
                    };
                    return Err(invalid(
                        name,
                        format!(
                            "{value} m puts the envelope inside the {} (slice {}) {:.1} mm from the \
                             elbow axis along the forearm (or raise the aspect ratios)",
                            s.bone.name(),
                            s.index_in_bone,
                            x * 1e3
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A slice no layer plane crosses would get no tied nodes.
fn every_slice_has_a_layer(
    env: &Envelope,
    slices: &[BoneSlice],
    spacing: f64,
) -> Result<(), DeformableArmError> {
    let layers = (((env.end - env.start) / spacing).round() as usize).max(1);
    let step = (env.end - env.start) / layers as f64;
    for s in slices {
        let (a, b) = (env.frame.along(&s.start), env.frame.along(&s.end));
        let (lo, hi) = (a.min(b), a.max(b));
        let first = ((lo - env.start) / step).ceil();
        if env.start + first * step > hi {
            return Err(invalid(
                "layer_spacing",
                format!(
                    "{spacing} m leaves {} slice {} ({:.1} mm long along the forearm) without \
                     a tissue layer: too few layers",
                    s.bone.name(),
                    s.index_in_bone,
                    (hi - lo) * 1e3
                ),
            ));
        }
    }
    Ok(())
}

impl DeformableArmParams {
    /// All checks, the ones against the arm's bones included: a negative or zero size,
    /// too few slices or layers, a cortex thicker than a bone's radius, an envelope
    /// that cuts into a bone, a patch too long for the ulna. The error names the
    /// parameter.
    pub fn validate(&self, arm: &ArmModel) -> Result<(), DeformableArmError> {
        layout(arm, self).map(|_| ())
    }
}

/// Generates the deformable lower arm of `arm` (which must have `bones`).
pub fn generate(
    arm: &ArmModel,
    p: &DeformableArmParams,
) -> Result<DeformableArm, DeformableArmError> {
    let Layout {
        frame,
        mut slices,
        ulna_slices,
        envelope,
        ulna_length,
        radius_length,
    } = layout(arm, p)?;
    let (mut nodes, connectivity, grid) =
        tissue::mesh_envelope(&envelope, p.cross_section_divisions, p.layer_spacing);
    let chains = vec![
        (0..ulna_slices).collect::<Vec<_>>(),
        (ulna_slices..slices.len()).collect(),
    ];
    let moved_nodes = tissue::tie_nodes(&frame, &grid, &mut nodes, &mut slices, &chains);
    let hexes = tissue::classify(&frame, &nodes, &connectivity, &slices);
    let sleeve = if p.sleeve_length > 0.0 {
        let shoulder = V3::from(arm.data().landmarks.shoulder_centre_m);
        Some(sleeve::build_sleeve(
            &envelope,
            &grid,
            &nodes,
            &sleeve::SleeveSpec {
                columns: p.sleeve_columns,
                sweep_divisions: p.sleeve_sweep_divisions,
                length: p.sleeve_length,
                layer_spacing: p.layer_spacing,
                to_shoulder: shoulder - frame.origin,
            },
        )?)
    } else {
        None
    };
    let bones = arm.data().bones.as_ref().expect("checked by layout");
    let mut beams = bones::bone_beams(
        Bone::Ulna,
        &bones.ulna,
        &slices[..ulna_slices],
        0,
        &frame,
        p,
    )?;
    beams.extend(bones::bone_beams(
        Bone::Radius,
        &bones.radius,
        &slices[ulna_slices..],
        ulna_slices,
        &frame,
        p,
    )?);
    let distal_radius = slices.len() - 1;
    Ok(DeformableArm {
        frame,
        envelope,
        grid,
        nodes,
        hexes,
        sleeve,
        tissue_density: p.tissue_density,
        tissue_material: p.tissue_material(),
        slice_added_inertia: p.slice_added_inertia,
        hand: hand::hand_body(&frame, p, distal_radius),
        hand_mass: hand::hand_mass_lump(arm, distal_radius),
        slices,
        beams,
        ulna_length,
        radius_length,
        moved_nodes,
        wave_speed: p.tissue_material().wave_speed(),
    })
}

impl DeformableArm {
    /// The slice on which the revolute elbow acts.
    pub fn proximal_ulna_patch(&self) -> usize {
        self.slices
            .iter()
            .position(|s| s.kind == SliceKind::ProximalUlnaPatch)
            .expect("every arm has one")
    }

    /// The slice the hand is part of.
    pub fn distal_radius_patch(&self) -> usize {
        self.hand.attached_to_slice
    }

    /// A hexahedron's node positions.
    pub fn hex_nodes(&self, h: &TissueHex) -> [V3; 8] {
        h.nodes.map(|i| self.nodes[i])
    }

    /// The tissue's mass properties: 2 × 2 × 2 Gauss quadrature of every element at
    /// the flesh density times its tissue fraction.
    pub fn tissue_mass_properties(&self) -> MassProperties {
        let mut sum = MassSum::new(self.frame.origin);
        for h in &self.hexes {
            sum.add_hex(&self.hex_nodes(h), self.tissue_density * h.tissue_fraction);
        }
        sum.finish()
    }

    /// Tissue mass proximal of the elbow axis (elements whose centroid has x < 0):
    /// the cover of the olecranon, in a full section.
    pub fn tissue_mass_proximal_of_axis(&self) -> f64 {
        let mut sum = MassSum::new(self.frame.origin);
        for h in &self.hexes {
            let x = self.hex_nodes(h);
            let centroid: V3 = x.iter().sum::<V3>() / 8.0;
            if self.frame.along(&centroid) < 0.0 {
                sum.add_hex(&x, self.tissue_density * h.tissue_fraction);
            }
        }
        sum.finish().mass
    }

    /// What the tissue would weigh by the centroid rule alone (elements whose
    /// centroid is in a bone weigh nothing, the others their whole volume): for
    /// comparison with the tissue fraction the model uses.
    pub fn tissue_mass_by_centroid_rule(&self) -> f64 {
        let mut sum = MassSum::new(self.frame.origin);
        for h in self.hexes.iter().filter(|h| h.part == TissuePart::Tissue) {
            sum.add_hex(&self.hex_nodes(h), self.tissue_density);
        }
        sum.finish().mass
    }

    /// The bone slices, with the rotary inertia added to each
    /// (`slice_added_inertia`): the mass properties the model moves with.
    pub fn bone_mass_properties(&self) -> MassProperties {
        let mut sum = MassSum::new(self.frame.origin);
        let added = nalgebra::Matrix3::identity() * self.slice_added_inertia;
        for s in &self.slices {
            sum.add_body(s.mass, &s.centre, &(s.inertia_about_centre + added));
        }
        sum.finish()
    }

    /// Bones, tissue and hand, and the optional hand mass.
    pub fn mass_properties(&self, with_hand_mass: bool) -> MassProperties {
        let mut sum = MassSum::new(self.frame.origin);
        sum.add(&self.tissue_mass_properties());
        sum.add(&self.bone_mass_properties());
        sum.add(&self.hand.mass_properties);
        if with_hand_mass {
            sum.add_point(self.hand_mass.mass, &self.hand_mass.position);
        }
        sum.finish()
    }

    /// Every tissue node's position, the forearm's then the sleeve's own.
    pub fn all_tissue_nodes(&self) -> Vec<V3> {
        let mut all = self.nodes.clone();
        if let Some(sl) = &self.sleeve {
            all.extend_from_slice(&sl.nodes);
        }
        all
    }

    /// Quality of the tissue elements, the sleeve's included.
    pub fn quality(&self) -> MeshQuality {
        let sleeve_hexes = self.sleeve.iter().flat_map(|sl| sl.hexes.iter().copied());
        quality::mesh_quality(
            &self.all_tissue_nodes(),
            self.hexes.iter().map(|h| h.nodes).chain(sleeve_hexes),
            self.wave_speed,
            |x| Hex8::new(x).map(|h| h.volume()).unwrap_or(0.0),
        )
    }

    /// Counts, masses and quality in one report.
    pub fn summary(&self) -> Summary {
        let (c, n) = (self.frame.origin, self.frame.axis);
        let without = self.mass_properties(false);
        let with = self.mass_properties(true);
        Summary {
            nodes: self.nodes.len(),
            hexes: self.hexes.len(),
            inside_bone_hexes: self
                .hexes
                .iter()
                .filter(|h| h.part == TissuePart::InsideBone)
                .count(),
            layers: self.grid.layers(),
            divisions: self.grid.divisions,
            slices: self.slices.len(),
            beams: self.beams.len(),
            tied_nodes: self.slices.iter().map(|s| s.tied_nodes.len()).sum(),
            moved_nodes: self.moved_nodes,
            tissue_start: self.envelope.start,
            tissue_end: self.envelope.end,
            ulna_length: self.ulna_length,
            radius_length: self.radius_length,
            tissue_mass: self.tissue_mass_properties().mass,
            tissue_mass_by_centroid_rule: self.tissue_mass_by_centroid_rule(),
            tissue_mass_proximal_of_axis: self.tissue_mass_proximal_of_axis(),
            bone_mass: self.bone_mass_properties().mass,
            hand_mass: self.hand.mass_properties.mass,
            mass: without.mass,
            com_distance: without.distance_from_axis(&c, &n),
            inertia: without.about_axis(&c, &n),
            mass_with_hand_mass: with.mass,
            inertia_with_hand_mass: with.about_axis(&c, &n),
            sleeve_nodes: self.sleeve.as_ref().map_or(0, |sl| sl.nodes.len()),
            sleeve_hexes: self.sleeve.as_ref().map_or(0, |sl| sl.hexes.len()),
            sleeve_mass: self
                .sleeve
                .as_ref()
                .map_or(0.0, |sl| sl.mass(&self.nodes, self.tissue_density)),
            quality: self.quality(),
        }
    }
}

/// The generator's report (SI units; `Display` prints it in mm, g and kg cm²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub nodes: usize,
    pub hexes: usize,
    pub inside_bone_hexes: usize,
    pub layers: usize,
    pub divisions: usize,
    pub slices: usize,
    pub beams: usize,
    pub tied_nodes: usize,
    pub moved_nodes: usize,
    pub tissue_start: f64,
    pub tissue_end: f64,
    pub ulna_length: (f64, f64),
    pub radius_length: (f64, f64),
    pub tissue_mass: f64,
    pub tissue_mass_by_centroid_rule: f64,
    pub tissue_mass_proximal_of_axis: f64,
    pub bone_mass: f64,
    pub hand_mass: f64,
    pub mass: f64,
    pub com_distance: f64,
    pub inertia: f64,
    pub mass_with_hand_mass: f64,
    pub inertia_with_hand_mass: f64,
    /// The upper-arm sleeve's own nodes, hexahedra and mass (0 without a sleeve).
    pub sleeve_nodes: usize,
    pub sleeve_hexes: usize,
    pub sleeve_mass: f64,
    pub quality: MeshQuality,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let q = &self.quality;
        writeln!(
            f,
            "tissue: {} nodes, {} hexahedra ({} × {} × {} layers, {} with the centroid in a bone), \
             from {:.1} to {:.1} mm along the forearm",
            self.nodes,
            self.hexes,
            self.divisions,
            self.divisions,
            self.layers,
            self.inside_bone_hexes,
            self.tissue_start * 1e3,
            self.tissue_end * 1e3
        )?;
        writeln!(
            f,
            "bones: {} slices, {} beams, {} tied nodes ({} moved onto a bone contour); \
             end to end: ulna {:.1} mm (modelled {:.1}), radius {:.1} mm (modelled {:.1})",
            self.slices,
            self.beams,
            self.tied_nodes,
            self.moved_nodes,
            self.ulna_length.0 * 1e3,
            self.ulna_length.1 * 1e3,
            self.radius_length.0 * 1e3,
            self.radius_length.1 * 1e3
        )?;
        writeln!(
            f,
            "mass: tissue {:.1} g (by the centroid rule {:.1} g; {:.1} g proximal of the axis), \
             bones {:.1} g, hand {:.1} g, total {:.4} kg; centre of mass {:.4} m from the elbow axis",
            self.tissue_mass * 1e3,
            self.tissue_mass_by_centroid_rule * 1e3,
            self.tissue_mass_proximal_of_axis * 1e3,
            self.bone_mass * 1e3,
            self.hand_mass * 1e3,
            self.mass,
            self.com_distance
        )?;
        writeln!(
            f,
            "inertia about the elbow axis: {:.1} kg cm² ({:.5} kg m²); with the hand mass \
             ({:.4} kg in all) {:.1} kg cm²",
            self.inertia * 1e4,
            self.inertia,
            self.mass_with_hand_mass,
            self.inertia_with_hand_mass * 1e4
        )?;
        writeln!(
            f,
            "upper-arm sleeve: {} nodes, {} hexahedra, {:.1} g (upper-arm flesh, not counted above)",
            self.sleeve_nodes,
            self.sleeve_hexes,
            self.sleeve_mass * 1e3
        )?;
        write!(
            f,
            "quality: min corner Jacobian {:.3e} m³, min scaled Jacobian {:.3}, max aspect \
             ratio {:.2}, smallest edge {:.2} mm, smallest element length {:.2} mm, \
             stable step ≈ {:.1} µs at c = {:.1} m/s",
            q.min_corner_jacobian,
            q.min_scaled_jacobian,
            q.max_aspect_ratio,
            q.smallest_edge * 1e3,
            q.smallest_length * 1e3,
            q.time_step_estimate * 1e6,
            q.wave_speed
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundled() -> (ArmModel, DeformableArm) {
        let arm = ArmModel::bundled().unwrap();
        let lower = generate(&arm, &DeformableArmParams::default()).unwrap();
        (arm, lower)
    }

    /// Ramanujan's second approximation of an ellipse's perimeter (relative error
    /// ~1e-10 for these aspect ratios): independent of the generator's AGM formula.
    fn ramanujan_perimeter(a: f64, b: f64) -> f64 {
        let h = ((a - b) / (a + b)).powi(2);
        std::f64::consts::PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()))
    }

    /// Independent integration of the shapes, written from the parameters and the
    /// slices' cylinders: the envelope as a tapered elliptical frustum (Simpson's rule
    /// over 4000 intervals along f, each section's area πwd, its centroid on the
    /// forearm line, its second moment along a πwd·d²/4), minus the bone cylinders at
    /// the tissue density, plus the bone cylinders at their densities (tube and core,
    /// the standard solid-cylinder formulas), plus the hand bones (point mass with
    /// the radii of gyration). Returns (mass, first moment along f, along a,
    /// inertia about the elbow axis), all about the frame (c; n, f, a).
    fn independent(lower: &DeformableArm, p: &DeformableArmParams) -> (f64, f64, f64, f64) {
        let fr = &lower.frame;
        let (x0, x1) = (lower.envelope.start, lower.envelope.end);
        let section = |x: f64| {
            let t = (x / fr.length).clamp(0.0, 1.0);
            let c = p.elbow_circumference + (p.wrist_circumference - p.elbow_circumference) * t;
            let q = p.elbow_aspect_ratio + (p.wrist_aspect_ratio - p.elbow_aspect_ratio) * t;
            let w = c / ramanujan_perimeter(1.0, q);
            (w, q * w)
        };
        let n = 4000;
        let h = (x1 - x0) / n as f64;
        let (mut m, mut mx, mut ma, mut i) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..=n {
            let x = x0 + h * k as f64;
            let weight = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            } * h
                / 3.0;
            let (w, d) = section(x);
            let dm = p.tissue_density * std::f64::consts::PI * w * d * weight;
            m += dm;
            mx += dm * x;
            i += dm * (x * x + d * d / 4.0);
        }
        let pi = std::f64::consts::PI;
        let mut cylinder = |rho_out: f64, rho_in: f64, s: &BoneSlice, sign: f64| {
            let (r, ri, l) = (
                s.outer_radius(),
                s.outer_radius() - s.cortex_thickness,
                s.length,
            );
            let m_out = rho_out * pi * (r * r - ri * ri) * l;
            let m_in = rho_in * pi * ri * ri * l;
            let i_ax = m_out * (r * r + ri * ri) / 2.0 + m_in * ri * ri / 2.0;
            let i_tr = m_out * (3.0 * (r * r + ri * ri) + l * l) / 12.0
                + m_in * (3.0 * ri * ri + l * l) / 12.0;
            let cos2 = s.axis.dot(&fr.axis).powi(2);
            let own = i_tr * (1.0 - cos2) + i_ax * cos2;
            let mass = m_out + m_in;
            m += sign * mass;
            mx += sign * mass * fr.along(&s.centre);
            ma += sign * mass * fr.across(&s.centre).1;
            i += sign * (own + mass * fr.distance_to_axis_squared(&s.centre));
        };
        for s in &lower.slices {
            cylinder(p.tissue_density, p.tissue_density, s, -1.0);
            let core = if s.kind.is_epiphysis() {
                p.trabecular_density
            } else {
                p.marrow_density
            };
            cylinder(p.cortical_density, core, s, 1.0);
        }
        // the rotary inertia added to each slice, the same about every axis
        i += p.slice_added_inertia * lower.slices.len() as f64;
        let (mh, dh, kn) = (
            p.hand_bones_mass,
            p.hand_bones_distance,
            p.hand_radii_of_gyration[0],
        );
        m += mh;
        mx += mh * dh;
        i += mh * (dh * dh + kn * kn);
        (m, mx, ma, i)
    }

    fn mesh_values(lower: &DeformableArm) -> (f64, f64, f64, f64) {
        let fr = &lower.frame;
        let mp = lower.mass_properties(false);
        (
            mp.mass,
            mp.mass * fr.along(&mp.com),
            mp.mass * fr.across(&mp.com).1,
            mp.about_axis(&fr.origin, &fr.axis),
        )
    }

    #[test]
    fn mass_com_and_inertia_match_an_independent_integration_of_the_shapes() {
        // Against `independent` (above). The mesh's sections are polygons inscribed in
        // the ellipses, 4n chords, whose area falls short by about (2π²/3)/(4n)²: 0.6 %
        // for n = 8 and a quarter of that for n = 16, which is the tolerance's reason.
        let arm = ArmModel::bundled().unwrap();
        for (divisions, tol) in [(8, 0.008), (16, 0.002)] {
            let p = DeformableArmParams {
                cross_section_divisions: divisions,
                ..DeformableArmParams::default()
            };
            let lower = generate(&arm, &p).unwrap();
            let (m, mx, ma, i) = mesh_values(&lower);
            let (m_ref, mx_ref, ma_ref, i_ref) = independent(&lower, &p);
            let com = (mx / m).hypot(ma / m);
            let com_ref = (mx_ref / m_ref).hypot(ma_ref / m_ref);
            println!(
                "n = {divisions}: mass {m:.5} vs {m_ref:.5} kg, COM {com:.5} vs {com_ref:.5} m, \
                 I {i:.6} vs {i_ref:.6} kg m²"
            );
            assert!((m / m_ref - 1.0).abs() < tol, "mass {m} vs {m_ref}");
            assert!((com / com_ref - 1.0).abs() < tol, "COM {com} vs {com_ref}");
            assert!((i / i_ref - 1.0).abs() < tol, "inertia {i} vs {i_ref}");
            // The bones are posterior of the forearm line, so is the COM, by a little.
            assert!(ma < 0.0 && (ma / m).abs() < 0.005, "{}", ma / m);
        }
    }

    #[test]
    fn calibration_regression_mass_and_inertia_match_the_rigid_lower_arm() {
        // Targets: arm.json's rigid lower arm, 1.3474 kg and the paper's 324 kg cm²
        // about the elbow axis (760 kg cm² with the 0.4 kg hand mass). The defaults'
        // circumferences were solved for the first two (calibration.rs); the third
        // follows. The brief's tolerance is 2 %; the calibration is far tighter.
        let (arm, lower) = bundled();
        let targets = CalibrationTargets::rigid_lower_arm(&arm);
        let (c, n) = arm.axis();
        let without = lower.mass_properties(false);
        let with = lower.mass_properties(true);
        assert!(
            (without.mass / 1.3474 - 1.0).abs() < 1e-3,
            "{}",
            without.mass
        );
        assert!((without.mass / targets.mass - 1.0).abs() < 1e-3);
        let i = without.about_axis(&c, &n);
        assert!((i / 0.0324 - 1.0).abs() < 1e-3, "{i}");
        let i_with = with.about_axis(&c, &n);
        assert!((i_with / 0.0760 - 1.0).abs() < 0.02, "{i_with}");
        assert!((i_with / arm.lower_arm_inertia(true) - 1.0).abs() < 0.02);
        // The centre of mass is not a target (calibration.rs): a tapered forearm puts
        // it near 0.43 of its length (Dempster via Winter 2009: 0.110 m here for the
        // forearm, 0.127 m with the hand bones), not at the rigid arm's 0.1397 m.
        let com = without.distance_from_axis(&c, &n);
        assert!((0.115..0.125).contains(&com), "COM {com} m");
        // Re-solving from ANSUR II's means gives the defaults back (to 0.1 mm), and
        // they stay within about 2.5 SD of those means (approximate SDs 16 and 9 mm).
        let start = DeformableArmParams {
            elbow_circumference: 0.300,
            wrist_circumference: 0.175,
            ..DeformableArmParams::default()
        };
        let (c_e, c_w) = calibrate_circumferences(&arm, &start, &targets).unwrap();
        let d = DeformableArmParams::default();
        assert!((c_e - d.elbow_circumference).abs() < 1e-4, "{c_e}");
        assert!((c_w - d.wrist_circumference).abs() < 1e-4, "{c_w}");
        assert!((c_e - 0.300).abs() < 2.5 * 0.016 && (c_w - 0.175).abs() < 2.5 * 0.009);
    }

    #[test]
    fn no_element_is_inverted_and_the_quality_is_as_reported() {
        let (_, lower) = bundled();
        for h in &lower.hexes {
            let x = lower.hex_nodes(h);
            for c in crate::fe::elements::hex8::NATURAL_COORDINATES {
                let det = crate::fe::elements::hex8::jacobian(&x, &V3::from(c)).determinant();
                assert!(det > 0.0, "element {:?}: det J = {det} at {c:?}", h.nodes);
            }
            assert!(Hex8::new(&x).is_ok());
        }
        let q = lower.quality();
        println!("{q:?}");
        // Regression values (the n × n grid's corner cells limit the scaled Jacobian,
        // tissue.rs): they must not get worse unnoticed.
        assert!(q.min_scaled_jacobian > 0.2, "{}", q.min_scaled_jacobian);
        // 3.58 with 5 slices per bone (3.4 with 10: the contours the ties move nodes
        // onto follow the slices' mean radii)
        assert!(q.max_aspect_ratio < 3.7, "{}", q.max_aspect_ratio);
        // 2.9 mm with 5 slices (3.0 with 10), a node moved onto a bone contour; the
        // element limiting the step is elsewhere (19.2 µs either way)
        assert!(q.smallest_edge > 0.0025, "{}", q.smallest_edge);
        // dt ≈ h/c with the flesh's c ≈ 89 m/s (K = 8.75 MPa, ρ = 1100 kg/m³)
        assert!((q.wave_speed - 89.19).abs() < 0.05, "{}", q.wave_speed);
        assert!((q.time_step_estimate - q.smallest_length / q.wave_speed).abs() < 1e-15);
    }

    #[test]
    fn every_tied_node_is_on_or_in_its_slice_and_every_slice_has_three_not_collinear() {
        let (_, lower) = bundled();
        let fr = &lower.frame;
        let mut owner = vec![None; lower.nodes.len()];
        for (si, s) in lower.slices.iter().enumerate() {
            let pts: Vec<V3> = s.tied_nodes.iter().map(|&t| lower.nodes[t]).collect();
            for (&t, p) in s.tied_nodes.iter().zip(&pts) {
                let d = s.distance_to_axis_segment(p);
                assert!(
                    d <= s.outer_radius() * (1.0 + 1e-9),
                    "{} slice {}: node {t} is {d} from the axis, radius {}",
                    s.bone.name(),
                    s.index_in_bone,
                    s.outer_radius()
                );
                assert!(owner[t].replace(si).is_none(), "node {t} tied twice");
            }
            // three tied nodes that span a triangle: not collinear
            let spans = (0..pts.len()).any(|a| {
                (a + 1..pts.len()).any(|b| {
                    (b + 1..pts.len()).any(|c| {
                        (pts[b] - pts[a]).cross(&(pts[c] - pts[a])).norm()
                            > 1e-3 * s.outer_radius().powi(2)
                    })
                })
            });
            assert!(
                pts.len() >= 3 && spans,
                "{} slice {}",
                s.bone.name(),
                s.index_in_bone
            );
        }
        // Every node inside a bone's contour at its layer is tied, and every layer a
        // bone crosses has at least three nodes of that bone tied.
        let per_layer = lower.grid.nodes_per_layer();
        for (k, &x) in lower.grid.layer_x.iter().enumerate() {
            for bone in [Bone::Ulna, Bone::Radius] {
                let cut = lower
                    .slices
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.bone == bone)
                    .find_map(|(si, s)| tissue::layer_cut(fr, s, x).map(|p| (si, p)));
                let Some((si, p)) = cut else { continue };
                let r = lower.slices[si].outer_radius();
                let mut tied_here = 0;
                let layer = k * per_layer..(k + 1) * per_layer;
                for (node, o) in layer.clone().zip(&owner[layer]) {
                    if (lower.nodes[node] - p).norm() < r * (1.0 - 1e-6) {
                        assert!(
                            o.is_some(),
                            "layer {k}: node {node} in the {} untied",
                            bone.name()
                        );
                    }
                    if o.is_some_and(|o| lower.slices[o].bone == bone) {
                        tied_here += 1;
                    }
                }
                assert!(
                    tied_here >= MIN_TIED_PER_LAYER,
                    "layer {k}, {}: {tied_here}",
                    bone.name()
                );
            }
        }
    }

    #[test]
    fn the_chains_patches_beams_and_hand_are_where_they_belong() {
        let (arm, lower) = bundled();
        let p = DeformableArmParams::default();
        assert_eq!(lower.slices.len(), 2 * p.slices_per_bone);
        assert_eq!(lower.beams.len(), 2 * (p.slices_per_bone - 1));
        let patch = &lower.slices[lower.proximal_ulna_patch()];
        assert_eq!((patch.bone, patch.index_in_bone), (Bone::Ulna, 0));
        assert!((patch.length - p.ulna_proximal_patch_length).abs() < 0.003);
        // the patch spans the elbow axis: from the olecranon to distal of the coronoid
        let fr = &lower.frame;
        assert!(fr.along(&patch.start) < -0.005 && fr.along(&patch.end) > 0.02);
        let distal = &lower.slices[lower.distal_radius_patch()];
        assert_eq!(distal.kind, SliceKind::DistalRadiusPatch);
        assert!(lower
            .slices
            .iter()
            .any(|s| s.kind == SliceKind::RadialHeadPatch));
        // beams: consecutive slices of one bone, centre to centre, tube section
        for b in &lower.beams {
            let (sa, sb) = (&lower.slices[b.slice_a], &lower.slices[b.slice_b]);
            assert_eq!((sa.bone, sb.bone), (b.bone, b.bone));
            assert_eq!(sb.index_in_bone, sa.index_in_bone + 1);
            assert_eq!((b.point_a, b.point_b), (sa.centre, sb.centre));
            assert_eq!(
                b.section,
                crate::fe::elements::beam::BeamSection::tube(
                    b.outer_diameter,
                    b.wall,
                    b.young,
                    b.poisson
                )
            );
            assert!(
                crate::fe::elements::beam::Beam::new(b.point_a, b.point_b, b.up, b.section)
                    .is_some()
            );
            assert!(
                (0.009..0.022).contains(&b.outer_diameter),
                "{}",
                b.outer_diameter
            );
        }
        // the hand: 0.1 kg at 0.34 m along f, on the distal radius patch; the hand mass
        // is arm.json's
        assert_eq!(lower.hand.attached_to_slice, lower.distal_radius_patch());
        let hand = &lower.hand.mass_properties;
        assert!((hand.mass - 0.1).abs() < 1e-15);
        assert!((fr.distance_to_axis_squared(&hand.com).sqrt() - 0.34).abs() < 1e-12);
        let hm = &arm.data().lower_arm.hand_mass;
        assert_eq!(
            (lower.hand_mass.mass, lower.hand_mass.position),
            (hm.mass_kg, V3::from(hm.position_m))
        );
    }

    #[test]
    fn the_envelope_tapers_from_elbow_to_wrist_and_is_wider_than_deep() {
        let (_, lower) = bundled();
        let env = &lower.envelope;
        let p = DeformableArmParams::default();
        assert!((env.circumference(-0.01) - p.elbow_circumference).abs() < 1e-15);
        assert!((env.circumference(env.end) - p.wrist_circumference).abs() < 1e-15);
        for x in [env.start, 0.0, 0.1, env.end] {
            let (w, d) = env.semi_axes(x);
            assert!(w > d);
            assert!((ellipse_perimeter(w, d) - env.circumference(x)).abs() < 1e-12);
        }
        // the skin nodes of every layer lie on the ellipse, the others inside
        let n = lower.grid.divisions;
        for k in 0..=lower.grid.layers() {
            for j in 0..=n {
                for i in 0..=n {
                    let level = env.level(&lower.nodes[lower.grid.node(i, j, k)]);
                    if lower.grid.on_skin(i, j) {
                        assert!((level - 1.0).abs() < 1e-9, "{level}");
                    } else {
                        assert!(level < 1.0);
                    }
                }
            }
        }
        // the olecranon is covered: the tissue starts proximal of every bone
        assert!(lower
            .slices
            .iter()
            .all(|s| bones::min_along(&lower.frame, s) > env.start));
    }

    #[test]
    fn validate_names_the_parameter() {
        let arm = ArmModel::bundled().unwrap();
        let d = DeformableArmParams::default;
        let name = |p: DeformableArmParams| match p.validate(&arm) {
            Err(DeformableArmError::Parameter { parameter, message }) => {
                println!("{parameter}: {message}");
                parameter
            }
            other => panic!("expected a parameter error, got {other:?}"),
        };
        assert_eq!(
            name(DeformableArmParams {
                layer_spacing: -0.01,
                ..d()
            }),
            "layer_spacing"
        );
        assert_eq!(
            name(DeformableArmParams {
                cortex_thickness: 0.0,
                ..d()
            }),
            "cortex_thickness"
        );
        assert_eq!(
            name(DeformableArmParams {
                tissue_density: f64::NAN,
                ..d()
            }),
            "tissue_density"
        );
        assert_eq!(
            name(DeformableArmParams {
                elbow_circumference: -0.3,
                ..d()
            }),
            "elbow_circumference"
        );
        // a cortex thicker than a bone's radius: the thinnest slice's radius, plus 1 %
        let (_, lower) = bundled();
        let thinnest = lower
            .slices
            .iter()
            .map(|s| s.outer_radius())
            .fold(f64::INFINITY, f64::min);
        assert_eq!(
            name(DeformableArmParams {
                cortex_thickness: 1.01 * thinnest,
                ..d()
            }),
            "cortex_thickness"
        );
        // an envelope that cuts into a bone
        assert_eq!(
            name(DeformableArmParams {
                elbow_circumference: 0.16,
                ..d()
            }),
            "elbow_circumference"
        );
        assert_eq!(
            name(DeformableArmParams {
                wrist_circumference: 0.10,
                ..d()
            }),
            "wrist_circumference"
        );
        // too few slices, too few layers
        assert_eq!(
            name(DeformableArmParams {
                slices_per_bone: 2,
                ..d()
            }),
            "slices_per_bone"
        );
        assert_eq!(
            name(DeformableArmParams {
                // longer than any slice (about 50 mm): a slice without a layer
                layer_spacing: 0.08,
                ..d()
            }),
            "layer_spacing"
        );
        assert_eq!(
            name(DeformableArmParams {
                cross_section_divisions: 1,
                ..d()
            }),
            "cross_section_divisions"
        );
        assert_eq!(
            name(DeformableArmParams {
                ulna_proximal_patch_length: 0.2,
                ..d()
            }),
            "ulna_proximal_patch_length"
        );
        assert_eq!(
            name(DeformableArmParams {
                elbow_aspect_ratio: 1.2,
                ..d()
            }),
            "elbow_aspect_ratio"
        );
        assert_eq!(
            name(DeformableArmParams {
                cortical_poisson: 0.5,
                ..d()
            }),
            "cortical_poisson"
        );
        assert_eq!(
            name(DeformableArmParams {
                hand_bones_mass: -0.1,
                ..d()
            }),
            "hand_bones_mass"
        );
        assert!(d().validate(&arm).is_ok());
        // the parameters are data: unknown fields are refused, missing ones default
        let e =
            serde_json::from_str::<DeformableArmParams>(r#"{"layer_spacin": 0.01}"#).unwrap_err();
        assert!(
            e.to_string().contains("unknown field `layer_spacin`"),
            "{e}"
        );
        let p: DeformableArmParams = serde_json::from_str(r#"{"layer_spacing": 0.012}"#).unwrap();
        assert_eq!(
            p,
            DeformableArmParams {
                layer_spacing: 0.012,
                ..d()
            }
        );
        // an arm without bones cannot be built
        let mut data = arm.data().clone();
        data.bones = None;
        let bare = ArmModel::from_data(data, "bare").unwrap();
        assert!(matches!(
            generate(&bare, &d()),
            Err(DeformableArmError::Data(_))
        ));
    }

    #[test]
    fn summary_reports_the_generated_arm() {
        // cargo test --release -p solver --lib arm::deformable -- --nocapture summary
        let (arm, lower) = bundled();
        let s = lower.summary();
        println!("{s}");
        assert_eq!(s.nodes, 81 * (s.layers + 1));
        assert_eq!(s.hexes, 64 * s.layers);
        assert!((s.mass - arm.data().lower_arm.mass_kg).abs() < 2e-3);
        assert!(s.tied_nodes >= 3 * s.slices);
        // the bones as derived (arm.json) and as modelled, end to end
        assert!(
            (s.ulna_length.0 - 0.2657).abs() < 5e-4 && (s.radius_length.0 - 0.2510).abs() < 5e-4
        );
        assert!(
            s.radius_length.1 < s.radius_length.0 && s.ulna_length.1 <= s.ulna_length.0 + 1e-12
        );
    }
}
