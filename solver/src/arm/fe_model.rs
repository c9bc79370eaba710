//! The FE model of the arm (docs/model.md §6, rigid lower arm, revolute elbow), built from
//! [`ArmModel`] as a [`crate::fe::Model`].
//!
//! Layout of the model (indices are stable and exposed in [`FeArm`]):
//!
//! * body 0 `upper_arm`: humerus and shoulder girdle, **fixed**. Its slaved nodes
//!   are the muscle origins; upper-arm via points are body points on it.
//! * body 1 `lower_arm`: ulna, radius and hand as one rigid body with the mass,
//!   centre of mass and inertia of `arm.json` (`lower_arm`), plus the optional 0.4 kg
//!   hand mass as a lump. It is either driven by a prescribed rotation about the
//!   elbow axis (simulations 1–25) or free (closed-loop simulations).
//!   Its slaved nodes are the muscle insertions; lower-arm via points are body points.
//! * joint 0 `elbow`: revolute about the elbow axis of `arm.json`, with the docs/model.md §6
//!   spring: 0.6 N m/rad inside 25°…130°, 60 N m/rad beyond, zero moment at θ0 = 88°.
//! * elements 0…11: the muscles in `arm.json` order, materials `flexor` and
//!   `extensor` (Table 2), so [`crate::fe::Simulation::set_group_activation`] drives
//!   a whole group.
//!
//! The model is built in the posture θ_start (the drive's angle at t = 0): lower-arm
//! points, centre of mass and inertia tensor are rotated from θ0 to θ_start with
//! [`ArmModel::lower_arm_rotation`], and the joint's `initial_angle` is θ_start, so
//! the FE joint angle is the docs/model.md §2 flexion angle throughout.

use nalgebra::{Matrix3, Vector3};

use super::contact_elbow::{self, Bodies, ContactElbowParams, FleshSite};
use super::data::{Body as ArmBody, MuscleGroup};
use super::deformable::{
    fe_parts, forearm_envelope, generate, DeformableArm, DeformableArmParams, MassProperties,
    MassSum, Placement,
};
use super::deformable::{Bone, ForearmFrame, SliceKind};
use super::model::ArmModel;
use crate::fe::curve::Curve;
use crate::fe::model::{
    Control, Element, ForceLaw, Joint, JointSpring, Load, MassLump, Material, Model, Motion, Node,
    RigidBody, ViaPoint,
};
use crate::fe::Simulation;

/// Material name of the flexor group in the FE model.
pub const FLEXOR_MATERIAL: &str = "flexor";
/// Material name of the extensor group in the FE model.
pub const EXTENSOR_MATERIAL: &str = "extensor";
/// Index of the fixed upper-arm body.
pub const UPPER_ARM_BODY: usize = 0;
/// Index of the lower-arm body.
pub const LOWER_ARM_BODY: usize = 1;
/// Index of the elbow joint.
pub const ELBOW_JOINT: usize = 0;

/// docs/model.md §6 revolute elbow: stiffness inside the range [N m/rad].
pub const JOINT_STIFFNESS: f64 = 0.6;
/// docs/model.md §6: stiffness beyond either limit [N m/rad].
pub const JOINT_STIFFNESS_OUTSIDE: f64 = 60.0;
/// docs/model.md §6: the range of the soft stiffness [deg].
pub const JOINT_RANGE_DEG: [f64; 2] = [25.0, 130.0];

/// Stiffness of the revolute joint's spring at θ [N m/rad] (docs/model.md §6):
/// 0.6 inside 25°–130°, 60 beyond.
pub fn joint_spring_stiffness(theta_deg: f64) -> f64 {
    let [lo, hi] = JOINT_RANGE_DEG;
    if (lo..=hi).contains(&theta_deg) {
        JOINT_STIFFNESS
    } else {
        JOINT_STIFFNESS_OUTSIDE
    }
}

/// The FE material name of a group.
pub fn material_name(group: MuscleGroup) -> &'static str {
    match group {
        MuscleGroup::Flexor => FLEXOR_MATERIAL,
        MuscleGroup::Extensor => EXTENSOR_MATERIAL,
    }
}

/// How the lower arm moves.
#[derive(Clone, Debug, PartialEq)]
pub enum ElbowDrive {
    /// Prescribed rotation about the elbow axis: `angle` is θ(t) [rad] (absolute
    /// flexion angle; the body turns by θ(t) − θ(0)).
    Prescribed { angle: Curve },
    /// A free rigid body on the revolute joint, starting at rest at `initial_angle` [rad].
    Free { initial_angle: f64 },
}

impl ElbowDrive {
    /// θ at t = 0 [rad].
    pub fn initial_angle(&self) -> f64 {
        match self {
            ElbowDrive::Prescribed { angle } => angle.value(0.0),
            ElbowDrive::Free { initial_angle } => *initial_angle,
        }
    }
}

/// Options of the FE arm.
#[derive(Clone, Debug, PartialEq)]
pub struct FeArmOptions {
    pub drive: ElbowDrive,
    /// Add the 0.4 kg hand mass of `arm.json` (simulations 29–34).
    pub hand_mass: bool,
    /// Keep the muscles' parallel damping D (Table 2); `false` sets D = 0 (sims 3–4).
    pub muscle_damping: bool,
    /// Initial activation of the flexor and the extensor group.
    pub flexor_activation: f64,
    pub extensor_activation: f64,
    /// Gravity (−9.81 m/s² along z, docs/model.md §2) from t = 0.
    pub gravity: bool,
    /// Upper bound of the explicit step [s]. With the lower arm prescribed nothing in
    /// the model limits the step (every element's end points are fixed or driven), so
    /// this sets it.
    pub dt_max: f64,
    /// Muscle element mass [kg] (split to origin and insertion; both are slaved to
    /// rigid bodies here, so it only adds to the lower arm's mass when > 0).
    pub muscle_mass: f64,
    /// The engine's energy-balance check (`control.energy_error_threshold`).
    pub energy_error_threshold: Option<f64>,
    /// Linear rotational damping of the elbow joint [N m s/rad] (0 = none, docs/model.md §6's
    /// joint has none; see `docs/closed-loop.md` for when and why it is used).
    pub elbow_damping: f64,
    /// The volunteer rig of simulations 29–34 (docs/model.md §6), if any.
    pub rig: Option<VolunteerRig>,
    /// One rigid body, or the generated finite element forearm.
    pub lower_arm: LowerArmModel,
    /// A hinge, or the bones in contact held by ligaments.
    pub elbow: ElbowModel,
}

/// What the elbow is made of.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum ElbowModel {
    /// A revolute joint about the elbow axis with docs/model.md §6's spring.
    #[default]
    Revolute,
    /// The humerus and the ulna and radius in frictionless contact on their
    /// cartilage, held by the collateral ligaments (`arm::contact_elbow`,
    /// docs/contact-elbow.md); on the deformable lower arm the ulna's and radius's
    /// proximal patches carry it, on the rigid one the lower arm.
    Contact(Box<ContactElbowParams>),
}

/// What the lower arm is made of.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum LowerArmModel {
    /// One rigid body with `arm.json`'s mass, centre of mass and inertia.
    #[default]
    Rigid,
    /// Ulna, radius and flesh as a finite element mesh (`arm::deformable`,
    /// docs/deformable-arm.md) from these generator parameters.
    Deformable(Box<DeformableArmParams>),
}

/// docs/model.md §6's volunteer rig: a handle mass joined to the hand by a spring and pushed by
/// a half-sine force pulse in the direction that flexes the elbow.
///
/// Modelled as a point mass (the handle) on the line through the hand point along the
/// pulse direction, `spring_length` ahead of the hand, joined to a hand node (slaved to
/// the lower arm at the hand-mass point of `arm.json`) by an axial spring with no
/// preload. The pulse acts on the handle along that line, fixed in space. The axial
/// spring transmits only along its line, like a handle on a linear guide; as the hand
/// turns the line tilts by about (hand travel off the line) / spring_length.
#[derive(Clone, Debug, PartialEq)]
pub struct VolunteerRig {
    /// Handle mass [kg] (docs/model.md §6: 3 kg).
    pub handle_mass: f64,
    /// Hand–handle spring [N/m] (docs/model.md §6: 9.36 kN/m).
    pub spring_stiffness: f64,
    /// Rest length of the spring = initial hand–handle distance [m].
    pub spring_length: f64,
    /// Peak of the half-sine pulse [N] (docs/model.md §6: 15 N).
    pub pulse_peak: f64,
    /// Duration of the pulse [s] (docs/model.md §6: 80 ms).
    pub pulse_duration: f64,
    /// Start of the pulse [s].
    pub pulse_start: f64,
}

impl Default for VolunteerRig {
    /// docs/model.md §6 / `paper_tables.json` `volunteer_rig`; the pulse starts at 0.1 s so the
    /// time series shows the posture before it; the spring is 0.1 m long.
    fn default() -> Self {
        VolunteerRig {
            handle_mass: 3.0,
            spring_stiffness: 9360.0,
            spring_length: 0.1,
            pulse_peak: 15.0,
            pulse_duration: 0.08,
            pulse_start: 0.1,
        }
    }
}

impl Default for FeArmOptions {
    fn default() -> Self {
        FeArmOptions {
            drive: ElbowDrive::Free {
                initial_angle: 88f64.to_radians(),
            },
            hand_mass: false,
            muscle_damping: true,
            flexor_activation: 0.005,
            extensor_activation: 0.005,
            gravity: false,
            dt_max: 1e-4,
            muscle_mass: 0.0,
            energy_error_threshold: Control::default().energy_error_threshold,
            elbow_damping: 0.0,
            rig: None,
            lower_arm: LowerArmModel::Rigid,
            elbow: ElbowModel::Revolute,
        }
    }
}

/// The built model and where its parts are.
#[derive(Clone, Debug)]
pub struct FeArm {
    pub model: Model,
    /// Model element index of each muscle, in `arm.json` order.
    pub muscle_elements: Vec<usize>,
    /// Elbow axis point and unit direction (global; the upper arm is fixed, so they
    /// do not move).
    pub axis_point: Vector3<f64>,
    pub axis: Vector3<f64>,
    /// θ at t = 0 [rad].
    pub initial_angle: f64,
    /// Lower-arm moment of inertia about the elbow axis [kg m²] (with the hand mass if
    /// it was added), from [`ArmModel::lower_arm_inertia`].
    pub inertia_about_axis: f64,
    /// Where the volunteer rig is, if it was built.
    pub rig: Option<RigParts>,
    /// Where the deformable lower arm's parts are, if it is deformable.
    pub deformable: Option<DeformableLowerArm>,
    /// Where the contact elbow's parts are, if the elbow is one.
    pub contact_elbow: Option<ContactElbow>,
    /// The torsional coupling that turns a prescribed contact elbow (a joint
    /// between the driver body and the lower arm, without constraint), if any: its
    /// moment is the drive's on the lower arm.
    pub drive_joint: Option<usize>,
}

/// Torsional stiffness of the drive's coupling on the contact elbow [N m/rad].
pub const DRIVE_COUPLING_STIFFNESS: f64 = 1e4;

/// The contact elbow in the built model.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactElbow {
    /// Model contact indices of the ulnohumeral and the radiocapitellar contact.
    pub contacts: [usize; 2],
    /// The flexion limit's contact (forearm skin on upper-arm flesh), if built.
    pub flesh: Option<usize>,
    /// Per ligament bundle: its name, its fibres' model element indices, and the
    /// load at which it fails where a source gives one [N].
    pub bundles: Vec<(String, Vec<usize>, Option<f64>)>,
}

/// The deformable lower arm in the built model.
#[derive(Clone, Debug)]
pub struct DeformableLowerArm {
    /// The generated geometry (θ0 posture), for outputs and checks.
    pub mesh: DeformableArm,
    /// `slice_body[s]`: the model body of slice `s` (slice `proximal_ulna_patch` is
    /// [`LOWER_ARM_BODY`]).
    pub slice_body: Vec<usize>,
    /// Model element indices of the tissue hexahedra and of the bone beams.
    pub tissue_elements: std::ops::Range<usize>,
    pub beam_elements: std::ops::Range<usize>,
    /// Model node indices of the tissue nodes (the sleeve's own last).
    pub tissue_nodes: std::ops::Range<usize>,
    /// Model node indices of the upper-arm sleeve's own nodes, and element indices of
    /// its hexahedra (empty without a sleeve): upper-arm flesh.
    pub sleeve_nodes: std::ops::Range<usize>,
    pub sleeve_elements: std::ops::Range<usize>,
    /// Mass properties of everything the lower arm's bodies and elements carry, in
    /// the model's posture (with the hand mass if it was added).
    pub mass_properties: MassProperties,
}

impl FeArm {
    /// The elements mesh files draw as lines: every muscle (arm.json order), then
    /// the deformable lower arm's bone beams.
    pub fn drawn_lines(&self) -> Vec<usize> {
        let mut lines = self.muscle_elements.clone();
        if let Some(d) = &self.deformable {
            lines.extend(d.beam_elements.clone());
        }
        lines
    }

    /// The lower arm's mass properties as the engine assembled them (its bodies' mass
    /// and inertia, built from their nodes and lumps, plus the free nodes' lumped
    /// masses), in the current state of `sim`: an independent sum of what
    /// [`DeformableLowerArm::mass_properties`] and `arm.json` predict. The rig's
    /// handle is not part of the arm.
    pub fn lower_arm_mass_properties(&self, sim: &Simulation) -> MassProperties {
        let mut sum = MassSum::new(self.axis_point);
        let mut slaved = vec![false; sim.model().nodes.len()];
        for (b, body) in sim.bodies().iter().enumerate() {
            for &k in &body.nodes {
                slaved[k] = true;
            }
            if b != UPPER_ARM_BODY {
                sum.add_body(body.mass, &body.center, &body.spatial_inertia());
            }
        }
        let handle = self.rig.as_ref().map(|r| r.handle_node);
        // The sleeve's own nodes are upper-arm flesh (what it lumps onto the forearm's
        // nodes is counted with them).
        let sleeve = self
            .deformable
            .as_ref()
            .map_or(0..0, |d| d.sleeve_nodes.clone());
        for (k, is_slaved) in slaved.iter().enumerate() {
            if !is_slaved && Some(k) != handle && !sleeve.contains(&k) {
                if let (Some(m), Some(x)) = (sim.node_mass(k), sim.node_position(k)) {
                    sum.add_point(m, &x);
                }
            }
        }
        sum.finish()
    }
}

/// The rig's parts in the built model.
#[derive(Clone, Debug, PartialEq)]
pub struct RigParts {
    /// The handle node (free, with the handle mass).
    pub handle_node: usize,
    /// The hand node (slaved to the lower arm).
    pub hand_node: usize,
    /// Element index of the hand–handle spring.
    pub spring_element: usize,
    /// Unit direction of the pulse (global, fixed): it flexes the elbow.
    pub pulse_direction: Vector3<f64>,
}

/// Why the FE arm could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FeArmError {
    #[error("FE arm: {field}: {message}")]
    Option {
        field: &'static str,
        message: String,
    },
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// Builds the FE model of the arm.
pub fn build(arm: &ArmModel, opts: &FeArmOptions) -> Result<FeArm, FeArmError> {
    for (field, a) in [
        ("flexor_activation", opts.flexor_activation),
        ("extensor_activation", opts.extensor_activation),
    ] {
        if !(0.0..=1.0).contains(&a) {
            return Err(FeArmError::Option {
                field,
                message: format!("{a} is outside [0, 1]"),
            });
        }
    }
    if !(opts.dt_max.is_finite() && opts.dt_max > 0.0) {
        return Err(FeArmError::Option {
            field: "dt_max",
            message: format!("{} must be > 0", opts.dt_max),
        });
    }
    if !(opts.elbow_damping.is_finite() && opts.elbow_damping >= 0.0) {
        return Err(FeArmError::Option {
            field: "elbow_damping",
            message: format!("{} must be >= 0", opts.elbow_damping),
        });
    }
    if let Some(rig) = &opts.rig {
        for (field, v) in [
            ("rig.handle_mass", rig.handle_mass),
            ("rig.spring_stiffness", rig.spring_stiffness),
            ("rig.spring_length", rig.spring_length),
            ("rig.pulse_duration", rig.pulse_duration),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(FeArmError::Option {
                    field,
                    message: format!("{v} must be > 0"),
                });
            }
        }
        for (field, v) in [
            ("rig.pulse_peak", rig.pulse_peak),
            ("rig.pulse_start", rig.pulse_start),
        ] {
            if !v.is_finite() {
                return Err(FeArmError::Option {
                    field,
                    message: format!("{v} must be finite"),
                });
            }
        }
    }
    if !(opts.muscle_mass.is_finite() && opts.muscle_mass >= 0.0) {
        return Err(FeArmError::Option {
            field: "muscle_mass",
            message: format!("{} must be >= 0", opts.muscle_mass),
        });
    }
    let theta_start = opts.drive.initial_angle();
    if !(theta_start.is_finite() && theta_start > 0.0 && theta_start < std::f64::consts::PI) {
        return Err(FeArmError::Option {
            field: "drive",
            message: format!("initial angle {theta_start} rad is outside (0, π)"),
        });
    }
    let data = arm.data();
    let (axis_point, axis) = arm.axis();
    let rot = arm.lower_arm_rotation(theta_start);
    let r = rot.matrix();
    // A lower-arm point from θ0 to θ_start; upper-arm points stay.
    let place = |body: ArmBody, p: [f64; 3]| match body {
        ArmBody::UpperArm => v3(p),
        ArmBody::LowerArm => arm.lower_arm_point(&v3(p), theta_start),
    };
    // The deformable forearm's pieces (tissue nodes first, so node k of the mesh is
    // model node k; its slices are bodies 1, 2, …, the proximal ulna patch first).
    let deformable = match &opts.lower_arm {
        LowerArmModel::Rigid => None,
        LowerArmModel::Deformable(params) => {
            let mesh = generate(arm, params).map_err(|e| FeArmError::Option {
                field: "lower_arm",
                message: e.to_string(),
            })?;
            let point = |p: &Vector3<f64>| arm.lower_arm_point(p, theta_start);
            let placement = Placement {
                point: &point,
                rotation: *r,
            };
            let parts = fe_parts(&mesh, &placement, 0, LOWER_ARM_BODY, 0, opts.hand_mass);
            Some((mesh, parts))
        }
    };
    // A lower-arm point (placed) belongs to the rigid lower arm, or to the bone slice
    // whose axis is nearest: muscle insertions and via points sit on a slice, a rigid
    // patch of the bone, never on a single tissue node.
    let lower_body = |x: &Vector3<f64>| match &deformable {
        None => LOWER_ARM_BODY,
        Some((mesh, parts)) => {
            let back = arm.lower_arm_point(x, 2.0 * arm.theta0() - theta_start);
            let s = (0..mesh.slices.len())
                .min_by(|&a, &b| {
                    let d = |s: usize| mesh.slices[s].distance_to_axis_segment(&back);
                    d(a).total_cmp(&d(b))
                })
                .expect("the mesh has slices");
            parts.slice_body[s]
        }
    };
    let body_index = |body: ArmBody, x: &Vector3<f64>| match body {
        ArmBody::UpperArm => UPPER_ARM_BODY,
        ArmBody::LowerArm => lower_body(x),
    };

    let mut materials = std::collections::BTreeMap::new();
    for g in [MuscleGroup::Flexor, MuscleGroup::Extensor] {
        let mut m = arm.material(g).clone();
        if !opts.muscle_damping {
            m.damping = 0.0;
        }
        materials.insert(material_name(g).to_string(), Material::Muscle(m));
    }

    let mut nodes = deformable
        .as_ref()
        .map_or(Vec::new(), |(_, parts)| parts.nodes.clone());
    // The upper arm's nodes: the sleeve's far end (fixed to the humerus), then the
    // muscles' origins.
    let mut upper_nodes = deformable
        .as_ref()
        .map_or(Vec::new(), |(_, parts)| parts.sleeve_fixed_nodes.clone());
    // (body, node) of every node slaved to a lower-arm body
    let mut lower_nodes: Vec<(usize, usize)> = Vec::new();
    let mut elements = Vec::new();
    let mut muscle_elements = Vec::new();
    for mu in arm.muscles() {
        // Origin and insertion are nodes slaved to their bone; via points are points
        // fixed to a body (the engine's `{"body", "position"}` via points).
        let mut end_node = |p: &super::data::PathPoint| {
            let k = nodes.len();
            let x = place(p.body, p.position_m);
            nodes.push(Node {
                position: x,
                ..Node::default()
            });
            match p.body {
                ArmBody::UpperArm => upper_nodes.push(k),
                ArmBody::LowerArm => lower_nodes.push((lower_body(&x), k)),
            }
            k
        };
        let origin = end_node(&mu.origin);
        let insertion = end_node(&mu.insertion);
        let via = mu
            .via_points
            .iter()
            .map(|p| {
                let position = place(p.body, p.position_m);
                ViaPoint::Body {
                    body: body_index(p.body, &position),
                    position,
                }
            })
            .collect();
        muscle_elements.push(elements.len());
        elements.push(Element::Muscle {
            name: mu.name.clone(),
            origin,
            insertion,
            via,
            material: material_name(mu.group).to_string(),
            pcsa: mu.pcsa_m2,
            l_opt: mu.l_opt_m,
            c_sh: mu.c_sh,
            mass: opts.muscle_mass,
            activation: match mu.group {
                MuscleGroup::Flexor => opts.flexor_activation,
                MuscleGroup::Extensor => opts.extensor_activation,
            },
            part: None,
        });
    }

    let la = &data.lower_arm;
    let i_com = Matrix3::from_fn(|i, j| la.inertia_about_com_kgm2[i][j]);
    let mut lumps = vec![MassLump {
        mass: la.mass_kg,
        center: place(ArmBody::LowerArm, la.com_m),
        // Inertia tensors turn with the body: I' = R I Rᵀ.
        inertia: rows(&(r * i_com * r.transpose())),
    }];
    if deformable.is_some() {
        lumps.clear(); // the mesh's bodies carry the forearm and the hand mass
    }
    if opts.hand_mass && deformable.is_none() {
        lumps.push(MassLump {
            mass: la.hand_mass.mass_kg,
            center: place(ArmBody::LowerArm, la.hand_mass.position_m),
            inertia: [[0.0; 3]; 3],
        });
    }
    // The rig: hand node on the lower arm, handle node ahead of it on the pulse line.
    let rig = opts.rig.as_ref().map(|rig| {
        let hand = place(ArmBody::LowerArm, la.hand_mass.position_m);
        let lever = hand - axis_point;
        // A force along n × (hand − axis) has a positive moment about n: it flexes.
        let direction = axis.cross(&lever).normalize();
        let hand_node = nodes.len();
        nodes.push(Node {
            position: hand,
            ..Node::default()
        });
        lower_nodes.push((lower_body(&hand), hand_node));
        let handle_node = nodes.len();
        nodes.push(Node {
            position: hand + direction * rig.spring_length,
            mass: rig.handle_mass,
            ..Node::default()
        });
        let spring_element = elements.len();
        elements.push(Element::Spring {
            nodes: [hand_node, handle_node],
            stiffness: ForceLaw::Linear(rig.spring_stiffness),
            damping: None,
            rest_length: Some(rig.spring_length),
            tension_only: false,
            part: None,
        });
        (
            RigParts {
                handle_node,
                hand_node,
                spring_element,
                pulse_direction: direction,
            },
            rig.clone(),
        )
    });
    // The contact elbow's surfaces and ligaments: nodes on the humerus and on the
    // ulna's and radius's proximal patches.
    let mut surfaces = Vec::new();
    let mut contacts = Vec::new();
    let contact_elbow = match &opts.elbow {
        ElbowModel::Revolute => None,
        ElbowModel::Contact(params) => {
            // The radial head: the radius's proximal end (the first station of its
            // centreline). On the deformable arm the pieces sit on the ulna's and
            // radius's proximal patches, on the rigid arm both on the lower arm.
            let bones = arm
                .data()
                .bones
                .as_ref()
                .ok_or_else(|| FeArmError::Option {
                    field: "elbow",
                    message: "the contact elbow needs the arm data's `bones` (the radial head)"
                        .into(),
                })?;
            let radial_head = v3(bones.radius.stations[0].centre_m);
            let radial_head_body = match &deformable {
                None => LOWER_ARM_BODY,
                Some((mesh, parts)) => {
                    let head = mesh
                        .slices
                        .iter()
                        .position(|s| {
                            s.bone == Bone::Radius && s.kind == SliceKind::RadialHeadPatch
                        })
                        .expect("the radius has a head slice");
                    parts.slice_body[head]
                }
            };
            let point = |x: &Vector3<f64>| arm.lower_arm_point(x, theta_start);
            let pieces =
                contact_elbow::contact_elbow_parts(
                    &ForearmFrame::new(arm),
                    params,
                    &radial_head,
                    &point,
                    nodes.len(),
                    &Bodies {
                        humerus: UPPER_ARM_BODY,
                        ulna: LOWER_ARM_BODY,
                        radial_head: radial_head_body,
                    },
                    // The flexion limit's forearm flesh: the deformable arm's skin, or
                    // on the rigid arm the skin the deformable arm's defaults would give.
                    Some(&FleshSite {
                        humerus: v3(arm.data().landmarks.shoulder_centre_m) - axis_point,
                        forearm_skin: match &deformable {
                            Some((mesh, _)) => mesh.envelope,
                            None => forearm_envelope(arm, &DeformableArmParams::default())
                                .map_err(|e| FeArmError::Option {
                                    field: "elbow",
                                    message: format!("the flexion limit's forearm skin: {e}"),
                                })?,
                        },
                        theta0: arm.theta0(),
                    }),
                )
                .map_err(|e| FeArmError::Option {
                    field: "elbow",
                    message: e.to_string(),
                })?;
            nodes.extend(pieces.nodes);
            for (b, k) in pieces.slaved {
                if b == UPPER_ARM_BODY {
                    upper_nodes.push(k);
                } else {
                    lower_nodes.push((b, k));
                }
            }
            let first = elements.len();
            elements.extend(pieces.elements);
            surfaces = pieces.surfaces;
            contacts = pieces.contacts;
            let flesh = contacts.iter().position(|c| c.name == contact_elbow::FLESH);
            Some(ContactElbow {
                contacts: [0, 1],
                flesh,
                bundles: pieces
                    .bundles
                    .into_iter()
                    .map(|(name, fibres, failure)| {
                        (
                            name,
                            fibres.into_iter().map(|e| e + first).collect(),
                            failure,
                        )
                    })
                    .collect(),
            })
        }
    };
    let motion = match &opts.drive {
        ElbowDrive::Prescribed { angle } => Motion::PrescribedRotation {
            point: axis_point,
            axis,
            angle: angle.clone(),
        },
        ElbowDrive::Free { .. } => Motion::Free,
    };
    let mut rigid_bodies = vec![RigidBody {
        name: "upper_arm".into(),
        nodes: upper_nodes,
        motion: Motion::Fixed,
        ..RigidBody::default()
    }];
    match &deformable {
        None => rigid_bodies.push(RigidBody {
            name: "lower_arm".into(),
            nodes: Vec::new(),
            extra_mass: lumps,
            ..RigidBody::default()
        }),
        Some((_, parts)) => rigid_bodies.extend(parts.bodies.iter().cloned()),
    }
    // The elbow's body is driven or free; the slices beyond it follow the bone. On
    // the contact elbow a driven body would leave the contact nothing to do: a
    // driver body turns instead, and pulls the ulna round through a stiff
    // torsional coupling about the elbow axis (`drive_joint`), so the joint finds
    // its own path.
    let drive_coupling = match (&contact_elbow, motion) {
        (Some(_), Motion::PrescribedRotation { point, axis, angle }) => {
            rigid_bodies.push(RigidBody {
                name: "drive".into(),
                motion: Motion::PrescribedRotation { point, axis, angle },
                ..RigidBody::default()
            });
            rigid_bodies[LOWER_ARM_BODY].motion = Motion::Free;
            Some(rigid_bodies.len() - 1)
        }
        (_, motion) => {
            rigid_bodies[LOWER_ARM_BODY].motion = motion;
            None
        }
    };
    for (body, k) in lower_nodes {
        rigid_bodies[body].nodes.push(k);
    }
    let t0 = arm.theta0();
    let hinge_spring = JointSpring::Stops {
        neutral: t0,
        range: [
            JOINT_RANGE_DEG[0].to_radians(),
            JOINT_RANGE_DEG[1].to_radians(),
        ],
        stiffness: JOINT_STIFFNESS,
        stiffness_outside: JOINT_STIFFNESS_OUTSIDE,
    };
    // The contact elbow keeps the joint as its angle sensor only: no constraint, no
    // spring (its bones, cartilage and ligaments are the joint), the same damper;
    // θ is the flexion of the forearm's axis (docs/contact-elbow.md §4).
    let (spring, penalty_stiffness, reference) = match &contact_elbow {
        None => (Some(hinge_spring), None, None),
        Some(_) => (
            None,
            Some(0.0),
            Some(arm.lower_arm_rotation(theta_start) * ForearmFrame::new(arm).forearm),
        ),
    };
    let mut joints = vec![Joint::Revolute {
        name: "elbow".into(),
        body_a: Some(UPPER_ARM_BODY),
        body_b: LOWER_ARM_BODY,
        point: axis_point,
        axis,
        initial_angle: theta_start,
        spring,
        damping: opts.elbow_damping,
        penalty_stiffness,
        reference,
    }];
    let drive_joint = drive_coupling.map(|driver| {
        // Stiff against the moments an elbow carries (10⁴ N m/rad: 1° of lag at
        // 175 N m), damped at half of critical on the lower arm's inertia.
        let inertia = arm.lower_arm_inertia(opts.hand_mass);
        joints.push(Joint::Revolute {
            name: "drive".into(),
            body_a: Some(driver),
            body_b: LOWER_ARM_BODY,
            point: axis_point,
            axis,
            initial_angle: 0.0,
            spring: Some(JointSpring::Stops {
                neutral: 0.0,
                range: [-1.0, 1.0],
                stiffness: DRIVE_COUPLING_STIFFNESS,
                stiffness_outside: DRIVE_COUPLING_STIFFNESS,
            }),
            damping: (DRIVE_COUPLING_STIFFNESS * inertia).sqrt(),
            penalty_stiffness: Some(0.0),
            reference: None,
        });
        joints.len() - 1
    });
    let mut parts = Vec::new();
    let deformable = deformable.map(|(mesh, p)| {
        let offset = elements.len();
        elements.extend(p.elements.iter().cloned());
        joints.extend(p.joints.iter().cloned());
        materials.extend(p.materials.iter().cloned());
        parts.extend(p.parts.iter().cloned());
        let shift = |r: &std::ops::Range<usize>| r.start + offset..r.end + offset;
        DeformableLowerArm {
            tissue_nodes: 0..p.nodes.len(),
            sleeve_nodes: p.sleeve_nodes.clone(),
            sleeve_elements: shift(&p.sleeve_elements),
            tissue_elements: shift(&p.tissue_elements),
            beam_elements: shift(&p.beam_elements),
            slice_body: p.slice_body,
            mass_properties: p.mass_properties,
            mesh,
        }
    });
    let mut loads = Vec::new();
    if opts.gravity {
        loads.push(Load::Gravity {
            acceleration: Vector3::new(0.0, 0.0, -9.81),
            start: 0.0,
        });
    }
    if let Some((parts, rig)) = &rig {
        loads.push(Load::NodeForce {
            node: parts.handle_node,
            force: parts.pulse_direction,
            curve: Some(Curve::HalfSine {
                start: rig.pulse_start,
                duration: rig.pulse_duration,
                peak: rig.pulse_peak,
            }),
        });
    }
    let title = format!(
        "armsim right arm: {} lower arm, {} elbow, 12 Hill muscles",
        match deformable {
            None => "rigid",
            Some(_) => "deformable (bone slices, beams, flesh)",
        },
        match contact_elbow {
            None => "revolute",
            Some(_) => "contact (cartilage, ligaments)",
        }
    );
    if contact_elbow.is_some() {
        parts.push(contact_elbow::LIGAMENT_PART.to_string());
    }
    let model = Model {
        title,
        nodes,
        parts,
        materials,
        elements,
        rigid_bodies,
        joints,
        loads,
        surfaces,
        contacts,
        control: Control {
            dt_max: Some(opts.dt_max),
            energy_error_threshold: opts.energy_error_threshold,
            ..Control::default()
        },
        ..Model::default()
    };
    Ok(FeArm {
        model,
        muscle_elements,
        axis_point,
        axis,
        initial_angle: theta_start,
        inertia_about_axis: match &deformable {
            None => arm.lower_arm_inertia(opts.hand_mass),
            Some(d) => d.mass_properties.about_axis(&axis_point, &axis),
        },
        rig: rig.map(|(parts, _)| parts),
        deformable,
        contact_elbow,
        drive_joint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::Simulation;

    fn arm() -> ArmModel {
        ArmModel::bundled().expect("bundled arm")
    }

    #[test]
    fn muscle_lengths_of_the_fe_model_match_the_arm_kinematics() {
        // The engine measures each element's polyline from its nodes and body points;
        // ArmModel::muscle_length computes it from arm.json directly. Built at
        // several angles, the two must agree to round-off.
        let arm = arm();
        for deg in [25.0, 50.0, 88.0, 100.0, 140.0] {
            let th = f64::to_radians(deg);
            let opts = FeArmOptions {
                drive: ElbowDrive::Prescribed {
                    angle: Curve::Constant { value: th },
                },
                ..FeArmOptions::default()
            };
            let fe = build(&arm, &opts).unwrap();
            let sim = Simulation::new(&fe.model).unwrap();
            assert!((sim.joint_angle(ELBOW_JOINT).unwrap() - th).abs() < 1e-12);
            for (i, &e) in fe.muscle_elements.iter().enumerate() {
                let l_fe = sim.muscle(e).unwrap().length;
                let l_arm = arm.muscle_length(i, th);
                assert!(
                    (l_fe - l_arm).abs() < 1e-12,
                    "{} at {deg}°: FE {l_fe} vs arm {l_arm}",
                    arm.muscles()[i].name
                );
            }
        }
    }

    #[test]
    fn lower_arm_body_has_the_arm_mass_and_axis_inertia() {
        // Rigid-body mass properties from the engine vs ArmModel's parallel-axis sums
        // (which docs/arm-model.md checks against 324 and 760 kg cm²), built away from
        // θ0 so that the rotation of the inertia tensor is exercised.
        let arm = arm();
        for hand in [false, true] {
            let opts = FeArmOptions {
                drive: ElbowDrive::Free { initial_angle: 1.0 },
                hand_mass: hand,
                ..FeArmOptions::default()
            };
            let fe = build(&arm, &opts).unwrap();
            let sim = Simulation::new(&fe.model).unwrap();
            let b = sim.body(LOWER_ARM_BODY).unwrap();
            let la = &arm.data().lower_arm;
            let m = la.mass_kg + if hand { la.hand_mass.mass_kg } else { 0.0 };
            assert!((b.mass - m).abs() < 1e-12);
            let n = fe.axis;
            let d = b.center - fe.axis_point;
            let perp = d - n * n.dot(&d);
            let i_axis = n.dot(&(b.spatial_inertia() * n)) + b.mass * perp.norm_squared();
            assert!(
                (i_axis - arm.lower_arm_inertia(hand)).abs() < 1e-12,
                "hand {hand}: {i_axis}"
            );
            assert!((fe.inertia_about_axis - arm.lower_arm_inertia(hand)).abs() < 1e-15);
        }
    }

    #[test]
    fn bad_options_are_named() {
        let arm = arm();
        let opts = FeArmOptions {
            flexor_activation: 1.5,
            ..FeArmOptions::default()
        };
        let e = build(&arm, &opts).unwrap_err().to_string();
        assert!(e.contains("flexor_activation") && e.contains("1.5"), "{e}");
        let opts = FeArmOptions {
            dt_max: 0.0,
            ..FeArmOptions::default()
        };
        assert!(build(&arm, &opts)
            .unwrap_err()
            .to_string()
            .contains("dt_max"));
    }
}
