//! The ulna and the radius as chains of rigid slices joined by beams.
//!
//! A bone's centreline is the polyline through the stations of `arm.json` `bones`,
//! straight between stations, with the section area varying linearly along it. A
//! slice is the piece of the centreline between two arc-length positions, modelled
//! as a straight cylinder on the chord: outer diameter from the mean section area over
//! the piece (so the slice has the bone's volume there), a cortical wall, and a core of
//! trabecular bone (the end slices, the epiphyses) or marrow (the shaft). Each slice
//! becomes one rigid body; consecutive slices are joined by a beam from centre to
//! centre with the cortical tube section at their shared end.

use nalgebra::{Matrix3, Vector3};

use super::frame::ForearmFrame;
use super::params::{invalid, DeformableArmParams};
use super::DeformableArmError;
use crate::arm::BoneGeometry;
use crate::fe::elements::beam::BeamSection;

type V3 = Vector3<f64>;

/// The two bones of the forearm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Bone {
    Ulna,
    Radius,
}

impl Bone {
    pub fn name(self) -> &'static str {
        match self {
            Bone::Ulna => "ulna",
            Bone::Radius => "radius",
        }
    }
}

/// What a slice is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliceKind {
    /// The first ulna slice: olecranon and trochlear notch, on which the elbow acts.
    ProximalUlnaPatch,
    /// The last ulna slice (the ulnar head).
    DistalUlna,
    /// The first radius slice: the radial head and neck.
    RadialHeadPatch,
    /// The last radius slice, to which the hand is attached.
    DistalRadiusPatch,
    /// A slice of the shaft.
    Shaft,
}

impl SliceKind {
    /// End slices are epiphyses: trabecular bone inside a cortical shell.
    pub fn is_epiphysis(self) -> bool {
        self != SliceKind::Shaft
    }
}

/// One rigid cross-section piece of a bone, in the global frame at θ0.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneSlice {
    pub bone: Bone,
    /// Position in its bone, 0 = proximal.
    pub index_in_bone: usize,
    pub kind: SliceKind,
    /// The ends of its piece of the centreline [m]; the cylinder's axis runs between them.
    pub start: V3,
    pub end: V3,
    /// The cylinder's centre, which is its centre of mass [m].
    pub centre: V3,
    /// Arc-length positions of `start` and `end` along the bone's centreline [m].
    pub arc_start: f64,
    pub arc_end: f64,
    /// Unit axis start → end.
    pub axis: V3,
    pub length: f64,
    /// Outer diameter [m] (area of the bone's mean section over the slice).
    pub outer_diameter: f64,
    /// Cortical wall [m] and the core inside it (trabecular bone or marrow) [kg/m³].
    pub cortex_thickness: f64,
    pub cortical_density: f64,
    pub core_density: f64,
    pub mass: f64,
    /// Inertia tensor about `centre`, global axes [kg m²].
    pub inertia_about_centre: Matrix3<f64>,
    /// Tissue nodes the engine slaves to this slice's rigid body (filled by the
    /// tissue generator; each lies inside or on the slice, see `tissue.rs`).
    pub tied_nodes: Vec<usize>,
}

impl BoneSlice {
    pub fn outer_radius(&self) -> f64 {
        0.5 * self.outer_diameter
    }

    /// Distance from a point to the slice's axis segment: a point is inside the slice
    /// (as the ties use it) when this is at most the outer radius.
    pub fn distance_to_axis_segment(&self, p: &V3) -> f64 {
        let t = (p - self.start).dot(&self.axis).clamp(0.0, self.length);
        (p - (self.start + self.axis * t)).norm()
    }

    /// Whether a point lies in the slice's cylinder (the volume its mass fills).
    pub fn cylinder_contains(&self, p: &V3) -> bool {
        let d = p - self.start;
        let t = d.dot(&self.axis);
        (0.0..=self.length).contains(&t)
            && (d - self.axis * t).norm_squared() <= self.outer_radius().powi(2)
    }
}

/// The beam between two consecutive slices of a bone, for
/// `fe::elements::beam::Beam::new(point_a, point_b, up, section)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoneBeam {
    pub bone: Bone,
    /// Indices into `DeformableArm::slices`.
    pub slice_a: usize,
    pub slice_b: usize,
    /// The two slices' centres [m].
    pub point_a: V3,
    pub point_b: V3,
    /// A direction ⟂ the beam that fixes its section axis e₂ (the anterior direction a).
    pub up: V3,
    /// The cortical tube at the slices' shared end: outer diameter and wall [m],
    /// E [Pa], ν, and the section they give (`BeamSection::tube`).
    pub outer_diameter: f64,
    pub wall: f64,
    pub young: f64,
    pub poisson: f64,
    pub section: BeamSection,
}

/// A bone's centreline: straight between stations, section area linear along it,
/// parametrised by arc length s from the proximal end.
#[derive(Clone, Debug)]
pub(crate) struct Centreline {
    points: Vec<V3>,
    arc: Vec<f64>,
    area: Vec<f64>,
}

impl Centreline {
    pub(crate) fn new(g: &BoneGeometry) -> Centreline {
        let points: Vec<V3> = g.stations.iter().map(|s| V3::from(s.centre_m)).collect();
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            arc.push(arc.last().copied().unwrap_or(0.0) + (w[1] - w[0]).norm());
        }
        let area = g
            .stations
            .iter()
            .map(|s| std::f64::consts::FRAC_PI_4 * s.outer_diameter_m.powi(2))
            .collect();
        Centreline { points, arc, area }
    }

    pub(crate) fn length(&self) -> f64 {
        self.arc.last().copied().unwrap_or(0.0)
    }

    /// The station interval holding s and the position in it, 0…1.
    fn locate(&self, s: f64) -> (usize, f64) {
        let k = self
            .arc
            .windows(2)
            .position(|w| s <= w[1])
            .unwrap_or(self.arc.len() - 2);
        let span = self.arc[k + 1] - self.arc[k];
        let t = if span > 0.0 {
            (s - self.arc[k]) / span
        } else {
            0.0
        };
        (k, t.clamp(0.0, 1.0))
    }

    pub(crate) fn point(&self, s: f64) -> V3 {
        let (k, t) = self.locate(s);
        self.points[k] * (1.0 - t) + self.points[k + 1] * t
    }

    pub(crate) fn area(&self, s: f64) -> f64 {
        let (k, t) = self.locate(s);
        self.area[k] * (1.0 - t) + self.area[k + 1] * t
    }

    /// Mean section area over [s0, s1]: exact for the piecewise-linear area (trapezoids
    /// between the station positions inside the interval).
    pub(crate) fn mean_area(&self, s0: f64, s1: f64) -> f64 {
        let mut cuts = vec![s0];
        cuts.extend(self.arc.iter().copied().filter(|&s| s > s0 && s < s1));
        cuts.push(s1);
        let integral: f64 = cuts
            .windows(2)
            .map(|w| 0.5 * (self.area(w[0]) + self.area(w[1])) * (w[1] - w[0]))
            .sum();
        integral / (s1 - s0)
    }
}

/// Mass and inertia about its centre of a cylinder of outer diameter `outer`, length
/// `length` and unit axis `axis`: a wall of `wall` at `shell_density` around a core at
/// `core_density`. Thin-walled or solid, the standard formulas: tube
/// I_axial = m (R² + r²)/2, I_transverse = m (3(R² + r²) + ℓ²)/12; core likewise with
/// only r.
pub(crate) fn cylinder_mass_properties(
    outer: f64,
    wall: f64,
    length: f64,
    axis: &V3,
    shell_density: f64,
    core_density: f64,
) -> (f64, Matrix3<f64>) {
    let pi = std::f64::consts::PI;
    let (r_out, r_in) = (0.5 * outer, 0.5 * outer - wall);
    let m_shell = shell_density * pi * (r_out * r_out - r_in * r_in) * length;
    let m_core = core_density * pi * r_in * r_in * length;
    let ll = length * length;
    let i_axial = 0.5 * m_shell * (r_out * r_out + r_in * r_in) + 0.5 * m_core * r_in * r_in;
    let i_trans = m_shell * (3.0 * (r_out * r_out + r_in * r_in) + ll) / 12.0
        + m_core * (3.0 * r_in * r_in + ll) / 12.0;
    let uu = axis * axis.transpose();
    (
        m_shell + m_core,
        (Matrix3::identity() - uu) * i_trans + uu * i_axial,
    )
}

/// The slices' arc-length intervals of one bone up to arc length `end`: the ulna's
/// first slice is the proximal patch of the given length, the rest of the bone is cut
/// into equal pieces.
fn intervals(bone: Bone, slices: usize, patch: f64, end: f64) -> Vec<(f64, f64)> {
    let (first, rest, from) = match bone {
        Bone::Ulna => (vec![(0.0, patch)], slices - 1, patch),
        Bone::Radius => (Vec::new(), slices, 0.0),
    };
    let step = (end - from) / rest as f64;
    first
        .into_iter()
        .chain((0..rest).map(|k| (from + step * k as f64, from + step * (k + 1) as f64)))
        .collect()
}

fn slice_kind(bone: Bone, k: usize, count: usize) -> SliceKind {
    match (bone, k) {
        (Bone::Ulna, 0) => SliceKind::ProximalUlnaPatch,
        (Bone::Radius, 0) => SliceKind::RadialHeadPatch,
        (Bone::Ulna, k) if k + 1 == count => SliceKind::DistalUlna,
        (Bone::Radius, k) if k + 1 == count => SliceKind::DistalRadiusPatch,
        _ => SliceKind::Shaft,
    }
}

fn build_slice(
    bone: Bone,
    k: usize,
    count: usize,
    line: &Centreline,
    (s0, s1): (f64, f64),
    p: &DeformableArmParams,
) -> BoneSlice {
    let (start, end) = (line.point(s0), line.point(s1));
    let axis = (end - start).normalize();
    let length = (end - start).norm();
    let outer_diameter = 2.0 * (line.mean_area(s0, s1) / std::f64::consts::PI).sqrt();
    let kind = slice_kind(bone, k, count);
    let core_density = if kind.is_epiphysis() {
        p.trabecular_density
    } else {
        p.marrow_density
    };
    let (mass, inertia) = cylinder_mass_properties(
        outer_diameter,
        p.cortex_thickness,
        length,
        &axis,
        p.cortical_density,
        core_density,
    );
    BoneSlice {
        bone,
        index_in_bone: k,
        kind,
        start,
        end,
        centre: 0.5 * (start + end),
        arc_start: s0,
        arc_end: s1,
        axis,
        length,
        outer_diameter,
        cortex_thickness: p.cortex_thickness,
        cortical_density: p.cortical_density,
        core_density,
        mass,
        inertia_about_centre: inertia,
        tied_nodes: Vec::new(),
    }
}

/// The largest coordinate along the forearm of a slice's cylinder (its end circles).
fn max_along(frame: &ForearmFrame, s: &BoneSlice) -> f64 {
    let tilt = (1.0 - s.axis.dot(&frame.forearm).powi(2)).max(0.0).sqrt();
    frame.along(&s.start).max(frame.along(&s.end)) + s.outer_radius() * tilt
}

/// The smallest coordinate along the forearm of a slice's cylinder.
pub(crate) fn min_along(frame: &ForearmFrame, s: &BoneSlice) -> f64 {
    let tilt = (1.0 - s.axis.dot(&frame.forearm).powi(2)).max(0.0).sqrt();
    frame.along(&s.start).min(frame.along(&s.end)) - s.outer_radius() * tilt
}

/// One bone's slices, ending where the tissue ends: a bone whose last slice would
/// reach past `x_end` (the wrist plane, where the rigid hand begins) is shortened
/// until it does not.
pub(crate) fn bone_slices(
    bone: Bone,
    geometry: &BoneGeometry,
    frame: &ForearmFrame,
    x_end: f64,
    p: &DeformableArmParams,
) -> Result<Vec<BoneSlice>, DeformableArmError> {
    let line = Centreline::new(geometry);
    let full = line.length();
    let patch = p.ulna_proximal_patch_length;
    let n = p.slices_per_bone;
    if bone == Bone::Ulna && patch >= 0.5 * full {
        return Err(invalid(
            "ulna_proximal_patch_length",
            format!(
                "{patch} m must be under half the ulna's {full:.4} m, to leave room for its shaft"
            ),
        ));
    }
    let build = |end: f64| -> Vec<BoneSlice> {
        intervals(bone, n, patch, end)
            .into_iter()
            .enumerate()
            .map(|(k, iv)| build_slice(bone, k, n, &line, iv, p))
            .collect()
    };
    let reach = |end: f64| {
        build(end)
            .last()
            .map(|s| max_along(frame, s))
            .unwrap_or(0.0)
    };
    let mut end = full;
    if reach(full) > x_end {
        // Bisection on the modelled length; the reach grows with it near the end.
        let (mut lo, mut hi) = (0.8 * full, full);
        if reach(lo) > x_end {
            return Err(invalid(
                "slices_per_bone",
                format!(
                    "the {} cannot be made to end inside the forearm with {n} slices",
                    bone.name()
                ),
            ));
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if reach(mid) > x_end {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        end = lo;
    }
    let slices = build(end);
    for s in &slices {
        if s.cortex_thickness >= s.outer_radius() {
            return Err(invalid(
                "cortex_thickness",
                format!(
                    "{} m is not less than the outer radius {:.5} m of {} slice {}",
                    p.cortex_thickness,
                    s.outer_radius(),
                    bone.name(),
                    s.index_in_bone
                ),
            ));
        }
    }
    Ok(slices)
}

/// The beams of one bone's chain; `first` is the index of its first slice in the
/// arm's slice list. The section is the cortical tube at the shared end of the two
/// slices (the bone's diameter there).
pub(crate) fn bone_beams(
    bone: Bone,
    geometry: &BoneGeometry,
    slices: &[BoneSlice],
    first: usize,
    frame: &ForearmFrame,
    p: &DeformableArmParams,
) -> Result<Vec<BoneBeam>, DeformableArmError> {
    let line = Centreline::new(geometry);
    let mut beams = Vec::new();
    for (k, w) in slices.windows(2).enumerate() {
        let outer = 2.0 * (line.area(w[0].arc_end) / std::f64::consts::PI).sqrt();
        if p.cortex_thickness >= 0.5 * outer {
            return Err(invalid(
                "cortex_thickness",
                format!(
                    "{} m is not less than the outer radius {:.5} m of the {} between slices {k} and {}",
                    p.cortex_thickness,
                    0.5 * outer,
                    bone.name(),
                    k + 1
                ),
            ));
        }
        beams.push(BoneBeam {
            bone,
            slice_a: first + k,
            slice_b: first + k + 1,
            point_a: w[0].centre,
            point_b: w[1].centre,
            up: frame.anterior,
            outer_diameter: outer,
            wall: p.cortex_thickness,
            young: p.cortical_young,
            poisson: p.cortical_poisson,
            section: BeamSection::tube(
                outer,
                p.cortex_thickness,
                p.cortical_young,
                p.cortical_poisson,
            ),
        });
    }
    Ok(beams)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmModel;

    fn setup() -> (ArmModel, ForearmFrame, DeformableArmParams) {
        let arm = ArmModel::bundled().unwrap();
        let frame = ForearmFrame::new(&arm);
        (arm, frame, DeformableArmParams::default())
    }

    #[test]
    fn cylinder_mass_properties_match_hand_values() {
        // Solid cylinder (wall = radius, shell density only): m = ρπR²ℓ,
        // I_axial = mR²/2, I_transverse = m(3R² + ℓ²)/12. R = 0.01, ℓ = 0.03, ρ = 1000.
        let axis = V3::new(0.0, 0.0, 1.0);
        let (m, i) = cylinder_mass_properties(0.02, 0.01, 0.03, &axis, 1000.0, 7.0);
        let m_ref = 1000.0 * std::f64::consts::PI * 1e-4 * 0.03;
        assert!((m - m_ref).abs() < 1e-15);
        assert!((i[(2, 2)] - m_ref * 1e-4 / 2.0).abs() < 1e-15);
        assert!((i[(0, 0)] - m_ref * (3e-4 + 9e-4) / 12.0).abs() < 1e-15);
        assert!(i[(0, 1)].abs() < 1e-18);
        // A tube and its core add up to the solid of the mean density when both
        // densities are equal.
        let (m2, i2) = cylinder_mass_properties(0.02, 0.003, 0.03, &axis, 1000.0, 1000.0);
        assert!((m2 - m).abs() < 1e-15 && (i2 - i).norm() < 1e-15);
    }

    #[test]
    fn bones_have_the_derived_lengths_and_slice_sizes() {
        let (arm, frame, p) = setup();
        let bones = arm.data().bones.as_ref().unwrap();
        for (bone, g) in [(Bone::Ulna, &bones.ulna), (Bone::Radius, &bones.radius)] {
            let slices = bone_slices(bone, g, &frame, frame.length, &p).unwrap();
            assert_eq!(slices.len(), p.slices_per_bone);
            // consecutive slices share their ends; the chain follows the centreline
            for w in slices.windows(2) {
                assert!((w[0].end - w[1].start).norm() < 1e-12);
            }
            let line = Centreline::new(g);
            assert!(slices[slices.len() - 1].arc_end <= line.length() + 1e-12);
            // The shaft slices split the modelled length evenly (after the ulna's
            // proximal patch): by hand, (L − patch)/(n − 1) for the ulna, L/n for the
            // radius; a slice's chord is within 2 % of its arc (the centrelines are
            // nearly straight over a slice).
            let modelled = slices[slices.len() - 1].arc_end;
            let expected = match bone {
                Bone::Ulna => {
                    (modelled - p.ulna_proximal_patch_length) / (p.slices_per_bone - 1) as f64
                }
                Bone::Radius => modelled / p.slices_per_bone as f64,
            };
            for s in &slices[1..slices.len() - 1] {
                assert!((s.arc_end - s.arc_start - expected).abs() < 1e-12);
                assert!(
                    (s.length / expected - 1.0).abs() < 0.02,
                    "{} slice {}: {} m against {expected} m",
                    bone.name(),
                    s.index_in_bone,
                    s.length
                );
            }
            // every slice ends inside the tissue's length (the wrist plane)
            assert!(slices
                .iter()
                .all(|s| max_along(&frame, s) <= frame.length + 1e-9));
        }
    }
}
