//! The deformable lower arm as pieces of an engine model (`crate::fe::Model`):
//! `arm::fe_model` puts them beside the upper arm, the elbow and the muscles.
//!
//! * **Bodies.** Every bone slice is a rigid body: its tied tissue nodes follow it, and
//!   it carries the bone's mass as a lump. The proximal ulna patch comes first, so it is
//!   the model's body 1, the one the revolute elbow turns (as the rigid lower arm is).
//!   The hand (and the optional hand mass) are lumps on the distal radius patch.
//! * **Bones.** Consecutive slices are joined by the cortical-tube beams of the
//!   generator (`fe::elements::beam`, massless: the mass is the slices').
//! * **Radio-ulnar joints.** The radius hangs on the ulna by two ball joints, at the
//!   radial head (proximal) and between the distal slices (distal): it can turn about
//!   the line through them (pronation–supination), which the tissue resists.
//! * **Tissue.** Every hexahedron is flesh (`fe::materials::ogden_prony`) at the full
//!   flesh density, including the few inside the bone contours: the tissue mesh is
//!   continuous through the bones and each slice's lump is the bone's mass *minus* the
//!   flesh its cylinder displaces. The total is the generator's mass (where an element's
//!   flesh mass is scaled by its share outside the bones) to the quadrature of that
//!   share, and every element keeps the full flesh mass, so no element's stable step
//!   shrinks with a small share of flesh.
//! * **Upper-arm sleeve.** Its own nodes follow the forearm's, its hexahedra the
//!   forearm's (part `sleeve`, the same flesh), and its last section's nodes are
//!   listed for the engine wiring to fix to the humerus.

use nalgebra::{Matrix3, Vector3};

use super::bones::cylinder_mass_properties;
use super::{Bone, DeformableArm, MassProperties, SliceKind, TissuePart};
use crate::fe::model::{BeamSectionDef, Element, Joint, MassLump, Material, Node, RigidBody};

type V3 = Vector3<f64>;

/// Name of the flesh material in the model.
pub const TISSUE_MATERIAL: &str = "tissue";
/// Part names of the tissue hexahedra (outside / centroid inside a bone) and of the beams.
pub const TISSUE_PART: &str = "tissue";
pub const TISSUE_IN_BONE_PART: &str = "tissue_in_bone";
pub const SLEEVE_PART: &str = "sleeve";
pub const ULNA_PART: &str = "ulna";
pub const RADIUS_PART: &str = "radius";

/// How to carry the generator's geometry (built at θ0) into the model's posture: a
/// rigid rotation about the elbow axis.
pub struct Placement<'a> {
    /// A point from θ0 to the model's posture.
    pub point: &'a dyn Fn(&V3) -> V3,
    /// The rotation itself (for directions and inertia tensors).
    pub rotation: Matrix3<f64>,
}

impl Placement<'_> {
    fn vector(&self, v: &V3) -> V3 {
        self.rotation * v
    }
    fn tensor(&self, t: &Matrix3<f64>) -> [[f64; 3]; 3] {
        let m = self.rotation * t * self.rotation.transpose();
        [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]])
    }
}

/// The lower arm's pieces, with model indices counted from `first_node`,
/// `first_body` and `first_element`.
#[derive(Clone, Debug)]
pub struct FeParts {
    pub nodes: Vec<Node>,
    pub elements: Vec<Element>,
    /// One per slice, the proximal ulna patch first.
    pub bodies: Vec<RigidBody>,
    pub joints: Vec<Joint>,
    pub materials: Vec<(String, Material)>,
    pub parts: Vec<String>,
    /// `slice_body[s]`: the model body of slice `s`.
    pub slice_body: Vec<usize>,
    /// Model element indices of the tissue hexahedra (the sleeve's last) and of the
    /// beams.
    pub tissue_elements: std::ops::Range<usize>,
    /// Model element indices of the sleeve's hexahedra (within `tissue_elements`).
    pub sleeve_elements: std::ops::Range<usize>,
    /// Model node indices of the sleeve's own nodes (after the forearm's).
    pub sleeve_nodes: std::ops::Range<usize>,
    /// Model node indices of the sleeve's last section: to be fixed to the humerus.
    pub sleeve_fixed_nodes: Vec<usize>,
    pub beam_elements: std::ops::Range<usize>,
    /// Mass, centre of mass and inertia of what the pieces carry (placed), for the
    /// check against the generator's.
    pub mass_properties: MassProperties,
}

/// Builds the pieces. `with_hand_mass` adds `arm.json`'s hand mass lump.
pub fn fe_parts(
    lower: &DeformableArm,
    placement: &Placement,
    first_node: usize,
    first_body: usize,
    first_element: usize,
    with_hand_mass: bool,
) -> FeParts {
    let place = placement.point;
    // Bodies: the proximal ulna patch first (the elbow's body), then the others in order.
    let patch = lower.proximal_ulna_patch();
    let order: Vec<usize> = std::iter::once(patch)
        .chain((0..lower.slices.len()).filter(|&s| s != patch))
        .collect();
    let mut slice_body = vec![0; lower.slices.len()];
    for (b, &s) in order.iter().enumerate() {
        slice_body[s] = first_body + b;
    }

    let nodes: Vec<Node> = lower
        .all_tissue_nodes()
        .iter()
        .map(|x| Node {
            position: place(x),
            ..Node::default()
        })
        .collect();
    let rho = lower.tissue_density;
    let bodies = order
        .iter()
        .map(|&s| {
            let slice = &lower.slices[s];
            let (flesh_mass, flesh_inertia) = cylinder_mass_properties(
                slice.outer_diameter,
                slice.outer_diameter, // all core: a solid cylinder of flesh
                slice.length,
                &slice.axis,
                rho,
                rho,
            );
            let centre = place(&slice.centre);
            // The bone's excess over the flesh it displaces (the mesh counts flesh there).
            let mut extra_mass = vec![MassLump {
                mass: slice.mass - flesh_mass,
                center: centre,
                inertia: placement.tensor(&(slice.inertia_about_centre - flesh_inertia)),
            }];
            if lower.slice_added_inertia > 0.0 {
                extra_mass.push(MassLump {
                    mass: 0.0,
                    center: centre,
                    inertia: placement.tensor(&(Matrix3::identity() * lower.slice_added_inertia)),
                });
            }
            if s == lower.hand.attached_to_slice {
                let hand = &lower.hand.mass_properties;
                extra_mass.push(MassLump {
                    mass: hand.mass,
                    center: place(&hand.com),
                    inertia: placement.tensor(&hand.inertia_about_com),
                });
            }
            if with_hand_mass && s == lower.hand_mass.attached_to_slice {
                extra_mass.push(MassLump {
                    mass: lower.hand_mass.mass,
                    center: place(&lower.hand_mass.position),
                    inertia: [[0.0; 3]; 3],
                });
            }
            RigidBody {
                name: format!("{}_{}", slice.bone.name(), slice.index_in_bone),
                nodes: slice.tied_nodes.iter().map(|k| first_node + k).collect(),
                extra_mass,
                ..RigidBody::default()
            }
        })
        .collect::<Vec<_>>();

    let mut elements: Vec<Element> = lower
        .hexes
        .iter()
        .map(|h| Element::Hex8 {
            nodes: h.nodes.map(|k| first_node + k),
            material: TISSUE_MATERIAL.to_string(),
            part: Some(
                match h.part {
                    TissuePart::Tissue => TISSUE_PART,
                    TissuePart::InsideBone => TISSUE_IN_BONE_PART,
                }
                .to_string(),
            ),
        })
        .collect();
    let sleeve_start = first_element + elements.len();
    if let Some(sl) = &lower.sleeve {
        elements.extend(sl.hexes.iter().map(|h| Element::Hex8 {
            nodes: h.map(|k| first_node + k),
            material: TISSUE_MATERIAL.to_string(),
            part: Some(SLEEVE_PART.to_string()),
        }));
    }
    let sleeve_elements = sleeve_start..first_element + elements.len();
    let tissue_elements = first_element..first_element + elements.len();
    for beam in &lower.beams {
        elements.push(Element::Beam {
            bodies: [slice_body[beam.slice_a], slice_body[beam.slice_b]],
            ends: [place(&beam.point_a), place(&beam.point_b)],
            up: placement.vector(&beam.up),
            section: BeamSectionDef::Tube {
                outer_diameter: beam.outer_diameter,
                wall: beam.wall,
                young: beam.young,
                poisson: beam.poisson,
            },
            part: Some(
                match beam.bone {
                    Bone::Ulna => ULNA_PART,
                    Bone::Radius => RADIUS_PART,
                }
                .to_string(),
            ),
        });
    }
    let beam_elements = tissue_elements.end..first_element + elements.len();

    let joints = radioulnar_joints(lower, &slice_body, place);
    let mass_properties = placed_mass_properties(lower, placement, &bodies);
    FeParts {
        nodes,
        elements,
        bodies,
        joints,
        materials: vec![(
            TISSUE_MATERIAL.to_string(),
            Material::OgdenProny {
                density: lower.tissue_material.density,
                ogden: lower.tissue_material.ogden.clone(),
                poisson: lower.tissue_material.poisson,
                prony: lower.tissue_material.prony.clone(),
                hourglass: None,
            },
        )],
        parts: [
            TISSUE_PART,
            TISSUE_IN_BONE_PART,
            SLEEVE_PART,
            ULNA_PART,
            RADIUS_PART,
        ]
        .map(String::from)
        .to_vec(),
        slice_body,
        tissue_elements,
        sleeve_elements,
        sleeve_nodes: lower.sleeve.as_ref().map_or(0..0, |sl| {
            first_node + sl.first_node..first_node + sl.first_node + sl.nodes.len()
        }),
        sleeve_fixed_nodes: lower.sleeve.as_ref().map_or(Vec::new(), |sl| {
            sl.fixed_nodes.iter().map(|k| first_node + k).collect()
        }),
        beam_elements,
        mass_properties,
    }
}

/// The two ball joints of the radius on the ulna: at the radial head's centre (on the
/// ulna's proximal patch, which holds the radial notch), and midway between the distal
/// radius patch and the ulna's last slice (the distal radio-ulnar joint).
fn radioulnar_joints(
    lower: &DeformableArm,
    slice_body: &[usize],
    place: &dyn Fn(&V3) -> V3,
) -> Vec<Joint> {
    let find = |bone: Bone, kind: SliceKind| {
        lower
            .slices
            .iter()
            .position(|s| s.bone == bone && s.kind == kind)
    };
    let head = find(Bone::Radius, SliceKind::RadialHeadPatch).expect("the radius has a head slice");
    let distal_radius = lower.distal_radius_patch();
    let last_ulna = find(Bone::Ulna, SliceKind::DistalUlna).expect("the ulna has a distal slice");
    let patch = lower.proximal_ulna_patch();
    let distal_point = 0.5 * (lower.slices[distal_radius].centre + lower.slices[last_ulna].centre);
    vec![
        Joint::Spherical {
            name: "proximal_radioulnar".into(),
            body_a: Some(slice_body[patch]),
            body_b: slice_body[head],
            point: place(&lower.slices[head].centre),
            penalty_stiffness: None,
        },
        Joint::Spherical {
            name: "distal_radioulnar".into(),
            body_a: Some(slice_body[last_ulna]),
            body_b: slice_body[distal_radius],
            point: place(&distal_point),
            penalty_stiffness: None,
        },
    ]
}

/// Mass properties of what the pieces carry, summed independently of the engine: the
/// flesh of every element at full density (2 × 2 × 2 Gauss) plus the bodies' lumps.
fn placed_mass_properties(
    lower: &DeformableArm,
    placement: &Placement,
    bodies: &[RigidBody],
) -> MassProperties {
    let place = placement.point;
    let mut sum = super::MassSum::new(place(&lower.frame.origin));
    for h in &lower.hexes {
        sum.add_hex(&lower.hex_nodes(h).map(|x| place(&x)), lower.tissue_density);
    }
    // The sleeve is upper-arm flesh, but its first ring lumps part of its mass onto
    // the forearm's proximal section, which turns with the lower arm.
    if let Some(sl) = &lower.sleeve {
        for (k, m) in sl.mass_on_shared_nodes(&lower.nodes, lower.tissue_density) {
            sum.add_point(m, &place(&lower.nodes[k]));
        }
    }
    for b in bodies {
        for l in &b.extra_mass {
            let i = Matrix3::from_fn(|r, c| l.inertia[r][c]);
            sum.add_body(l.mass, &l.center, &i);
        }
    }
    sum.finish()
}
