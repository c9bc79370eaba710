//! The contact elbow (docs/contact-elbow.md): no hinge; the ulna's trochlear notch
//! rides on the humeral trochlea and the radial head on the capitulum through
//! frictionless penalty contact with a cartilage layer, held by the collateral
//! ligaments. The controller still sees one angle: the ulna's flexion relative to
//! the humerus measured about the elbow axis (a revolute joint without constraint,
//! `fe_model.rs`), and the motion out of the flexion plane is reported.
//!
//! - `articular.rs`: the four surfaces;
//! - `ligaments.rs`: the bundles, their sites and their law;
//! - `kinematics.rs`: the motion out of the flexion plane from the bone frames;
//! - `record.rs`: what a run records of it (time-history columns, summary);
//! - this file: the parameters and the pieces as engine data.

pub mod articular;
pub mod kinematics;
pub mod ligaments;
pub mod record;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::arm::deformable::{Envelope, ForearmFrame};
use crate::fe::model::{Contact, Element, ForceLaw, Node, Penalty, Surface};
use articular::Spool;
use ligaments::Bone;

type V3 = Vector3<f64>;

/// The contact elbow's parameters; every length in metres. Defaults and their
/// sources: docs/contact-elbow.md §5.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactElbowParams {
    /// Radius of the trochlea at its groove's bottom.
    pub trochlea_radius: f64,
    /// Width of the trochlea along the axis.
    pub trochlea_width: f64,
    /// Profile radius of the trochlear groove (its concavity along the axis, which
    /// centres the notch and resists varus–valgus tilt).
    pub trochlea_groove_radius: f64,
    /// Lateral offset of the trochlea's centre from the elbow axis point.
    pub trochlea_lateral: f64,
    /// Sagittal radius of the capitulum (Sabo et al. 2011: 11.6 mm).
    pub capitulum_radius: f64,
    /// Articular cartilage of both sides together: thickness and modulus of the
    /// layer the penalty stands for (pressure = E · penetration / thickness).
    pub cartilage_thickness: f64,
    pub cartilage_young: f64,
    /// Damping of the contact's normal motion, a fraction of critical.
    pub cartilage_damping_ratio: f64,
    /// The arc of the trochlea the notch covers, and its centre's angle in the
    /// flexion plane from the forearm axis towards anterior (negative: posterior).
    pub notch_arc_deg: f64,
    pub notch_centre_deg: f64,
    /// Half-angle of the radial head's dish about the radius's axis.
    pub dish_half_angle_deg: f64,
    /// Facets: the trochlea all round × across, the notch over its arc × across.
    pub trochlea_facets: [usize; 2],
    pub notch_facets: [usize; 2],
    /// Multiplies every ligament's stiffness (1 = the bundles' values).
    pub ligament_stiffness_scale: f64,
    /// The ligament bundles: sites, stiffness, toe strain, failure load
    /// (`ligaments.rs`; default `default_bundles()`).
    pub ligaments: Vec<ligaments::Bundle>,
    /// The flexion limit: the two fleshes that meet in deep flexion, as bands that
    /// ride with their bones (docs/contact-elbow.md §2.1). The upper arm's
    /// anterior flesh is a band of the cylinder of radius `upper_arm_flesh_radius`
    /// about the humerus, from `upper_arm_flesh_start` to `upper_arm_flesh_end` up
    /// it from the elbow axis; the forearm's is its skin from `forearm_flesh_start`
    /// to `forearm_flesh_end` along it. Where they overlap, both tissues are
    /// compressed in series: a soft layer of modulus `flesh_young` and thickness
    /// `flesh_layer` (the two fleshes' depths together; also the deepest overlap
    /// tolerated).
    pub flesh_contact: bool,
    pub upper_arm_flesh_radius: f64,
    pub upper_arm_flesh_start: f64,
    pub upper_arm_flesh_end: f64,
    pub forearm_flesh_start: f64,
    pub forearm_flesh_end: f64,
    pub flesh_young: f64,
    pub flesh_layer: f64,
}

impl Default for ContactElbowParams {
    fn default() -> ContactElbowParams {
        ContactElbowParams {
            trochlea_radius: 0.010,
            trochlea_width: 0.020,
            trochlea_groove_radius: 0.020,
            trochlea_lateral: 0.0,
            capitulum_radius: 0.0116,
            cartilage_thickness: 0.002,
            cartilage_young: 10e6,
            cartilage_damping_ratio: 0.2,
            notch_arc_deg: 190.0,
            notch_centre_deg: -45.0,
            dish_half_angle_deg: 40.0,
            trochlea_facets: [48, 8],
            notch_facets: [24, 8],
            ligament_stiffness_scale: 1.0,
            ligaments: ligaments::default_bundles(),
            flesh_contact: true,
            upper_arm_flesh_radius: 0.040,
            upper_arm_flesh_start: 0.060,
            upper_arm_flesh_end: 0.200,
            forearm_flesh_start: 0.020,
            forearm_flesh_end: 0.160,
            flesh_young: 50e3,
            flesh_layer: 0.040,
        }
    }
}

/// A parameter out of range, named.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("contact elbow: {parameter}: {message}")]
pub struct ContactElbowError {
    pub parameter: String,
    pub message: String,
}

fn invalid(parameter: &str, message: String) -> ContactElbowError {
    ContactElbowError {
        parameter: parameter.into(),
        message,
    }
}

impl ContactElbowParams {
    pub fn validate(&self) -> Result<(), ContactElbowError> {
        for (name, v) in [
            ("trochlea_radius", self.trochlea_radius),
            ("trochlea_width", self.trochlea_width),
            ("trochlea_groove_radius", self.trochlea_groove_radius),
            ("capitulum_radius", self.capitulum_radius),
            ("cartilage_thickness", self.cartilage_thickness),
            ("cartilage_young", self.cartilage_young),
            ("notch_arc_deg", self.notch_arc_deg),
            ("dish_half_angle_deg", self.dish_half_angle_deg),
            ("ligament_stiffness_scale", self.ligament_stiffness_scale),
            ("upper_arm_flesh_radius", self.upper_arm_flesh_radius),
            ("upper_arm_flesh_start", self.upper_arm_flesh_start),
            ("forearm_flesh_start", self.forearm_flesh_start),
            ("flesh_young", self.flesh_young),
            ("flesh_layer", self.flesh_layer),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(name, format!("{v} must be positive")));
            }
        }
        for (name, v) in [
            ("trochlea_lateral", self.trochlea_lateral),
            ("notch_centre_deg", self.notch_centre_deg),
            ("cartilage_damping_ratio", self.cartilage_damping_ratio),
        ] {
            if !v.is_finite() {
                return Err(invalid(name, format!("{v} must be finite")));
            }
        }
        if self.cartilage_damping_ratio < 0.0 {
            return Err(invalid(
                "cartilage_damping_ratio",
                format!("{} must be >= 0", self.cartilage_damping_ratio),
            ));
        }
        if self.trochlea_groove_radius <= 0.5 * self.trochlea_width {
            return Err(invalid(
                "trochlea_groove_radius",
                format!(
                    "{} must exceed half the trochlea's width ({})",
                    self.trochlea_groove_radius,
                    0.5 * self.trochlea_width
                ),
            ));
        }
        for (end, start, v_end, v_start) in [
            (
                "upper_arm_flesh_end",
                "upper_arm_flesh_start",
                self.upper_arm_flesh_end,
                self.upper_arm_flesh_start,
            ),
            (
                "forearm_flesh_end",
                "forearm_flesh_start",
                self.forearm_flesh_end,
                self.forearm_flesh_start,
            ),
        ] {
            if !v_end.is_finite() || v_end <= v_start {
                return Err(invalid(
                    end,
                    format!("{v_end} must be beyond {start} ({v_start})"),
                ));
            }
        }
        if self.notch_arc_deg >= 360.0 {
            return Err(invalid(
                "notch_arc_deg",
                format!("{} must be below 360", self.notch_arc_deg),
            ));
        }
        if self.dish_half_angle_deg >= 80.0 {
            return Err(invalid(
                "dish_half_angle_deg",
                format!("{} must be below 80", self.dish_half_angle_deg),
            ));
        }
        for (name, f, min) in [
            ("trochlea_facets", self.trochlea_facets, [8, 1]),
            ("notch_facets", self.notch_facets, [2, 1]),
        ] {
            // saturating: [2^32, 2^32] must not wrap round to 0 facets.
            if f[0] < min[0] || f[1] < min[1] || f[0].saturating_mul(f[1]) > 100_000 {
                return Err(invalid(
                    name,
                    format!("{f:?} must be at least {min:?} and at most 100 000 facets"),
                ));
            }
        }
        for (i, b) in self.ligaments.iter().enumerate() {
            let name = format!("ligaments[{i}] ({})", b.name);
            b.validate().map_err(|m| invalid(&name, m))?;
            if self.ligaments[..i].iter().any(|o| o.name == b.name) {
                return Err(invalid(&name, "the name of an earlier bundle too".into()));
            }
        }
        Ok(())
    }

    fn spool(&self) -> Spool {
        Spool {
            lateral: self.trochlea_lateral,
            radius: self.trochlea_radius,
            width: self.trochlea_width,
            groove: self.trochlea_groove_radius,
        }
    }
}

/// Where the pieces go in the model.
pub struct Bodies {
    pub humerus: usize,
    pub ulna: usize,
    pub radial_head: usize,
}

/// What the flexion limit needs of the arm: the humerus's direction from the elbow
/// axis point (towards the shoulder) and the forearm's skin.
pub struct FleshSite {
    pub humerus: V3,
    pub forearm_skin: Envelope,
    /// The posture the forearm frame is given in, θ0 [rad].
    pub theta0: f64,
}

/// The contact elbow as engine data, node indices from `first_node` on.
#[derive(Clone, Debug, Default)]
pub struct ContactElbowParts {
    pub nodes: Vec<Node>,
    /// (body, node): the nodes each bone carries.
    pub slaved: Vec<(usize, usize)>,
    pub surfaces: Vec<Surface>,
    pub contacts: Vec<Contact>,
    /// The ligament fibres (tension-only springs), part `ligament`.
    pub elements: Vec<Element>,
    /// Per bundle: its name, the indices of its fibres in `elements`, its failure load.
    pub bundles: Vec<(String, Vec<usize>, Option<f64>)>,
}

/// Surface and contact names.
pub const TROCHLEA: &str = "trochlea";
pub const NOTCH: &str = "trochlear_notch";
pub const CAPITULUM: &str = "capitulum";
pub const DISH: &str = "radial_head";
pub const ULNOHUMERAL: &str = "ulnohumeral";
pub const RADIOCAPITELLAR: &str = "radiocapitellar";
pub const LIGAMENT_PART: &str = "ligament";
pub const UPPER_ARM_FLESH: &str = "upper_arm_flesh";
pub const FOREARM_FLESH: &str = "forearm_flesh";

/// Each flesh band covers ±60° about the side the other closes on. The forearm's
/// nodes are the ones pressed: 14 mm apart along it (140 mm by default), 20° of
/// the ellipse round it, less than the 40 mm layer they press, so the pressure it
/// spreads is smooth. The upper arm's facets need only follow a cylinder: exact
/// along it, 20° chords round it (0.6 mm inside the 40 mm cylinder). Few nodes
/// and facets keep the search cheap: every forearm node is within the contact's
/// reach (twice its 40 mm bound) of every facet in most postures, so each costs a
/// closest-point projection per facet.
const FLESH_HALF_ANGLE_DEG: f64 = 60.0;
const FOREARM_FLESH_FACETS: [usize; 2] = [10, 6];
const UPPER_ARM_FLESH_FACETS: [usize; 2] = [1, 6];
pub const FLESH: &str = "flesh";

/// Builds the pieces in the forearm frame at θ0; `place` carries a lower-arm point
/// from θ0 to the run's starting posture (humerus points stay). `radial_head` is the
/// centre of the radial head's proximal face at θ0: the capitulum sits on the elbow
/// axis level with it, and the dish looks from the capitulum's centre towards it.
pub fn contact_elbow_parts(
    frame: &ForearmFrame,
    p: &ContactElbowParams,
    radial_head: &V3,
    place: &dyn Fn(&V3) -> V3,
    first_node: usize,
    bodies: &Bodies,
    flesh: Option<&FleshSite>,
) -> Result<ContactElbowParts, ContactElbowError> {
    p.validate()?;
    let spool = p.spool();
    let h = p.cartilage_thickness;
    let mut out = ContactElbowParts::default();
    let add_patch = |out: &mut ContactElbowParts,
                     name: &str,
                     patch: articular::Patch,
                     body: usize,
                     moves: bool| {
        let base = first_node + out.nodes.len();
        for x in &patch.points {
            let x = if moves { place(x) } else { *x };
            out.nodes.push(Node::at(x.x, x.y, x.z));
            out.slaved.push((body, first_node + out.nodes.len() - 1));
        }
        out.surfaces.push(Surface {
            name: name.into(),
            facets: patch
                .facets
                .iter()
                .map(|f| f.iter().map(|&k| base + k).collect())
                .collect(),
            ..Surface::default()
        });
    };
    let [ta, tc] = p.trochlea_facets;
    add_patch(
        &mut out,
        TROCHLEA,
        articular::trochlea(frame, &spool, ta, tc),
        bodies.humerus,
        false,
    );
    let [na, nc] = p.notch_facets;
    add_patch(
        &mut out,
        NOTCH,
        articular::notch(
            frame,
            &spool,
            h,
            p.notch_centre_deg.to_radians(),
            p.notch_arc_deg.to_radians(),
            na,
            nc,
        ),
        bodies.ulna,
        true,
    );
    // The capitulum, level with the radial head, over the angles the head's dish
    // can reach: its direction at θ0 turned through full extension (−θ0) to 160°,
    // widened by the dish's half-angle.
    let (lateral, _) = frame.across(radial_head);
    let to_head = radial_head - (frame.origin + frame.axis * lateral);
    let psi_head = to_head
        .dot(&frame.anterior)
        .atan2(to_head.dot(&frame.forearm));
    let half = p.dish_half_angle_deg.to_radians();
    let psi = [
        psi_head - 95f64.to_radians() - half,
        psi_head + 75f64.to_radians() + half,
    ];
    add_patch(
        &mut out,
        CAPITULUM,
        articular::capitulum(frame, lateral, p.capitulum_radius, psi, half + 0.2, 36, 8),
        bodies.humerus,
        false,
    );
    add_patch(
        &mut out,
        DISH,
        articular::dish(frame, lateral, p.capitulum_radius + h, to_head, half, 6),
        bodies.radial_head,
        true,
    );
    let contact = |name: &str, nodes_of: &str, surface: &str| Contact {
        name: name.into(),
        surface: surface.into(),
        nodes: None,
        nodes_of: Some(nodes_of.into()),
        two_way: false,
        penalty: Penalty::Layer {
            young: p.cartilage_young,
            thickness: h,
        },
        thickness: h,
        max_penetration: None,
        friction: 0.0,
        friction_velocity: None,
        damping_ratio: p.cartilage_damping_ratio,
    };
    out.contacts.push(contact(ULNOHUMERAL, NOTCH, TROCHLEA));
    out.contacts.push(contact(RADIOCAPITELLAR, DISH, CAPITULUM));
    if let Some(site) = flesh.filter(|_| p.flesh_contact) {
        // The upper arm's anterior flesh: the side the forearm closes on, i.e. the
        // forearm's direction at 150° made ⟂ the humerus.
        let h = site.humerus.normalize();
        let turn = nalgebra::Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(frame.axis),
            150f64.to_radians() - site.theta0,
        );
        let f = turn * frame.forearm;
        let a_u = (f - h * h.dot(&f)).normalize();
        add_patch(
            &mut out,
            UPPER_ARM_FLESH,
            articular::upper_arm_flesh(
                frame.origin,
                h,
                a_u,
                p.upper_arm_flesh_radius,
                [p.upper_arm_flesh_start, p.upper_arm_flesh_end],
                FLESH_HALF_ANGLE_DEG.to_radians(),
                UPPER_ARM_FLESH_FACETS,
            ),
            bodies.humerus,
            false,
        );
        // The forearm's band rides with the ulna (on the deformable arm, its
        // proximal patch): the flesh mesh does not carry it, so a load on a few
        // skin nodes cannot crush the soft elements under them (docs/contact-elbow.md §2.1).
        add_patch(
            &mut out,
            FOREARM_FLESH,
            articular::forearm_flesh(
                &site.forearm_skin,
                [p.forearm_flesh_start, p.forearm_flesh_end],
                FLESH_HALF_ANGLE_DEG.to_radians(),
                FOREARM_FLESH_FACETS,
            ),
            bodies.ulna,
            true,
        );
        out.contacts.push(Contact {
            name: FLESH.into(),
            surface: UPPER_ARM_FLESH.into(),
            nodes: None,
            nodes_of: Some(FOREARM_FLESH.into()),
            two_way: false,
            penalty: Penalty::Layer {
                young: p.flesh_young,
                thickness: p.flesh_layer,
            },
            thickness: 0.0,
            max_penetration: Some(p.flesh_layer),
            friction: 0.0,
            friction_velocity: None,
            damping_ratio: p.cartilage_damping_ratio,
        });
    }
    // Ligaments: one node per fibre end on its bone, a tension-only spring between.
    for (bi, b) in p.ligaments.iter().enumerate() {
        let mut fibres = Vec::new();
        let k = p.ligament_stiffness_scale * b.stiffness / b.origins.len() as f64;
        for (fi, (o, i)) in b.origins.iter().zip(&b.insertions).enumerate() {
            let mut end = |site: &[f64; 3], bone: Bone| {
                let x0 = frame.point(site[0], site[1], site[2]);
                let (x, body) = match bone {
                    Bone::Humerus => (x0, bodies.humerus),
                    Bone::Ulna => (place(&x0), bodies.ulna),
                };
                out.nodes.push(Node::at(x.x, x.y, x.z));
                let n = first_node + out.nodes.len() - 1;
                out.slaved.push((body, n));
                (n, x)
            };
            let (a, xa) = end(o, b.origin_bone);
            let (c, xc) = end(i, b.insertion_bone);
            let length = (xc - xa).norm();
            if length.is_nan() || length <= 1e-4 {
                return Err(invalid(
                    &format!("ligaments[{bi}] ({})", b.name),
                    format!(
                        "fibre {fi} has zero length ({length} m between its origin and insertion)"
                    ),
                ));
            }
            fibres.push(out.elements.len());
            out.elements.push(Element::Spring {
                nodes: [a, c],
                stiffness: ForceLaw::Curve(ligaments::fibre_law(k, b.toe_strain * length)),
                damping: None,
                rest_length: Some(length),
                tension_only: true,
                part: Some(LIGAMENT_PART.into()),
            });
        }
        out.bundles.push((b.name.clone(), fibres, b.failure_load));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmModel;

    fn build(p: &ContactElbowParams) -> Result<ContactElbowParts, ContactElbowError> {
        let arm = ArmModel::bundled().unwrap();
        let frame = ForearmFrame::new(&arm);
        let head = frame.point(0.0113, 0.0176, 0.0);
        let bodies = Bodies {
            humerus: 0,
            ulna: 1,
            radial_head: 2,
        };
        contact_elbow_parts(&frame, p, &head, &|x| *x, 10, &bodies, None)
    }

    #[test]
    fn the_pieces_are_numbered_from_the_first_node_and_slaved_to_their_bones() {
        // Default: the trochlea 48 × 9 nodes, the notch 25 × 9, the capitulum 37 × 9,
        // the dish 7 × 7, and two nodes per fibre (3 + 2 + 2 + 2 fibres): 432 + 225 +
        // 333 + 49 + 18 = 1057 nodes from node 10 on, each slaved once.
        let parts = build(&ContactElbowParams::default()).unwrap();
        assert_eq!(parts.nodes.len(), 1057);
        assert_eq!(parts.slaved.len(), 1057);
        assert!(parts.slaved.iter().all(|&(_, n)| (10..1067).contains(&n)));
        let on = |body: usize| parts.slaved.iter().filter(|s| s.0 == body).count();
        // The humerus: trochlea, capitulum, the 9 origins; the radius: the dish.
        assert_eq!((on(0), on(1), on(2)), (432 + 333 + 9, 225 + 9, 49));
        assert_eq!(parts.elements.len(), 9);
        assert_eq!(parts.contacts.len(), 2);
        let fibres: usize = parts.bundles.iter().map(|b| b.1.len()).sum();
        assert_eq!(fibres, 9);
    }

    #[test]
    fn bad_ligaments_and_parameters_are_named() {
        // A fibre whose insertion is its origin: an error naming the bundle and fibre.
        let mut p = ContactElbowParams::default();
        let mut broken = p.ligaments[0].clone();
        broken.name = "broken".into();
        broken.insertion_bone = Bone::Humerus;
        broken.insertions = broken.origins.clone();
        p.ligaments.push(broken);
        let e = build(&p).unwrap_err().to_string();
        assert!(
            e.contains("ligaments[4] (broken)") && e.contains("fibre 0 has zero length"),
            "{e}"
        );
        // Values out of range, each named.
        type Spoil = fn(&mut ContactElbowParams);
        let cases: [(Spoil, &str); 4] = [
            (
                |p| p.ligaments[1].toe_strain = 0.0,
                "ligaments[1] (ucl_posterior): toe_strain",
            ),
            (
                |p| p.ligaments[0].insertions.pop().map(|_| ()).unwrap(),
                "ligaments[0] (ucl_anterior): 3 origins and 2 insertions",
            ),
            (
                |p| p.ligaments[2].name = "ucl_anterior".into(),
                "the name of an earlier bundle",
            ),
            (
                |p| p.trochlea_groove_radius = 0.005,
                "trochlea_groove_radius",
            ),
        ];
        for (spoil, expected) in cases {
            let mut p = ContactElbowParams::default();
            spoil(&mut p);
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(expected), "{e} (expected {expected})");
        }
        // A scenario file's form: unknown fields are refused, missing ones default.
        let p: ContactElbowParams = serde_json::from_str(r#"{"cartilage_young": 5e6}"#).unwrap();
        assert_eq!(p.cartilage_young, 5e6);
        assert_eq!(p.ligaments.len(), 4);
        assert!(serde_json::from_str::<ContactElbowParams>(r#"{"cartilage": 1}"#).is_err());
    }
}
