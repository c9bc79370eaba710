//! The model as plain data: what a deck holds, nothing computed.
//!
//! Everything is addressed by its index in its list (node `3` is `nodes[3]`, body
//! `1` is `rigid_bodies[1]`); materials are addressed by name. SI units throughout.
//! [`crate::fe::deck`] reads and writes it as JSON and validates it;
//! [`crate::fe::Simulation`] turns it into a running simulation.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::fe::curve::Curve;
use crate::fe::elements::beam::BeamSection;
use crate::fe::elements::muscle::MuscleMaterial;
pub use crate::fe::materials::{OgdenTerm, PronyTerm};

/// A whole model: mesh, materials, bodies, joints, loads, outputs and run control.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Free text shown in outputs.
    #[serde(default)]
    pub title: String,
    pub nodes: Vec<Node>,
    /// Part names; an element may name the part it belongs to.
    #[serde(default)]
    pub parts: Vec<String>,
    #[serde(default)]
    pub materials: BTreeMap<String, Material>,
    #[serde(default)]
    pub elements: Vec<Element>,
    #[serde(default)]
    pub rigid_bodies: Vec<RigidBody>,
    #[serde(default)]
    pub joints: Vec<Joint>,
    #[serde(default)]
    pub loads: Vec<Load>,
    /// Faceted surfaces, addressed by name from `contacts`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub surfaces: Vec<Surface>,
    /// Penalty contacts between nodes and surfaces (`fe/contact/`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<Contact>,
    #[serde(default)]
    pub outputs: Outputs,
    #[serde(default)]
    pub control: Control,
}

/// A node: initial position [m], initial velocity [m/s] and a lumped mass [kg] of its
/// own (element masses are added to it when the simulation is built).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Node {
    pub position: Vector3<f64>,
    #[serde(default)]
    pub velocity: Vector3<f64>,
    #[serde(default)]
    pub mass: f64,
}

impl Node {
    pub fn at(x: f64, y: f64, z: f64) -> Node {
        Node {
            position: Vector3::new(x, y, z),
            ..Node::default()
        }
    }
    pub fn with_mass(mut self, mass: f64) -> Node {
        self.mass = mass;
        self
    }
}

/// A material, looked up by name from elements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// Unknown fields are errors, as everywhere in a deck: a misspelt optional field
// would otherwise be dropped without a word.
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Material {
    /// Compressible neo-Hookean solid for `hex8` elements. `density` [kg/m³],
    /// `young` [Pa], `poisson` in (−1, 0.5); `hourglass` is the hourglass-control
    /// coefficient passed to the element (absent = the element's default,
    /// `HourglassControl::default()`).
    NeoHookean {
        density: f64,
        young: f64,
        poisson: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        hourglass: Option<f64>,
    },
    /// Hyper-viscoelastic soft tissue for `hex8` elements (`materials::ogden_prony`):
    /// compressible Ogden terms `ogden` [{`mu` [Pa], `alpha`}], `poisson` in
    /// (−1, 0.5) setting the bulk modulus from G₀ = ½ Σ μα, a Prony series in shear
    /// `prony` [{`shear_modulus` [Pa], `decay` [1/s]}] (default none), `density`
    /// [kg/m³], `hourglass` as for `neo_hookean`.
    OgdenProny {
        density: f64,
        ogden: Vec<OgdenTerm>,
        poisson: f64,
        #[serde(default)]
        prony: Vec<PronyTerm>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        hourglass: Option<f64>,
    },
    /// Hill-type muscle group parameters (docs/model.md §3, Table 2), for `muscle` elements.
    Muscle(MuscleMaterial),
}

/// A force law of one variable: linear (`{"linear": k}`) or a curve (`{"curve": {...}}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceLaw {
    /// F = coefficient · x.
    Linear(f64),
    /// F = curve(x).
    Curve(Curve),
}

/// Where a muscle's via point sits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ViaPoint {
    /// A point fixed to a rigid body, given by its global position in the initial
    /// configuration; its force goes straight to the body.
    Body { body: usize, position: Vector3<f64> },
    /// A node (free, or slaved to a rigid body).
    Node { node: usize },
}

/// An element. `part` (optional) names one of [`Model::parts`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Element {
    /// 8-node hexahedron (node order as in `mesh::block`), a `neo_hookean` or
    /// `ogden_prony` material.
    Hex8 {
        nodes: [usize; 8],
        material: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        part: Option<String>,
    },
    /// Hill-type line muscle origin → via points → insertion (docs/model.md §3).
    Muscle {
        #[serde(default)]
        name: String,
        origin: usize,
        insertion: usize,
        #[serde(default)]
        via: Vec<ViaPoint>,
        /// Name of a `muscle` material (the group: flexor, extensor, ...).
        material: String,
        /// Physiological cross-sectional area [m²].
        pcsa: f64,
        /// Optimum length [m].
        l_opt: f64,
        /// Width of the force–length curve, C_sh (Table 1).
        c_sh: f64,
        /// Element mass [kg], split equally to origin and insertion.
        #[serde(default)]
        mass: f64,
        /// Initial activation N_a in [0, 1].
        #[serde(default)]
        activation: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        part: Option<String>,
    },
    /// Discrete spring between two nodes, force = stiffness(l − rest_length)
    /// (+ optional parallel damping of dl/dt). `rest_length` defaults to the initial distance.
    Spring {
        nodes: [usize; 2],
        stiffness: ForceLaw,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        damping: Option<ForceLaw>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rest_length: Option<f64>,
        /// No force while slack (l < rest length) and never a compressive force.
        #[serde(default)]
        tension_only: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        part: Option<String>,
    },
    /// Discrete damper between two nodes, force = damping(dl/dt).
    Damper {
        nodes: [usize; 2],
        damping: ForceLaw,
        /// Never a compressive force.
        #[serde(default)]
        tension_only: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        part: Option<String>,
    },
    /// A point mass [kg] added to a node.
    PointMass { node: usize, mass: f64 },
    /// A co-rotational Euler–Bernoulli beam between two rigid bodies
    /// (`elements/beam.rs`). `ends` are the global positions of its two ends in the
    /// initial configuration, end k fixed to body `bodies[k]`; `up` (not along the
    /// beam) fixes the section axes (e₃ = e₁ × up, e₂ = e₃ × e₁). The beam is
    /// massless: the mass and inertia of what it models belong to the bodies it joins.
    Beam {
        bodies: [usize; 2],
        ends: [Vector3<f64>; 2],
        up: Vector3<f64>,
        section: BeamSectionDef,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        part: Option<String>,
    },
}

/// A beam's section and material: `{"tube": {...}}` (a circular tube of an isotropic
/// material) or `{"explicit": {...}}` (the section values themselves). SI units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum BeamSectionDef {
    /// Outer diameter and wall [m], Young's modulus [Pa], Poisson's ratio:
    /// A = π/4 (D² − d²), I₂ = I₃ = π/64 (D⁴ − d⁴), J = 2I, G = E/(2(1 + ν)), d = D − 2·wall.
    Tube {
        outer_diameter: f64,
        wall: f64,
        young: f64,
        poisson: f64,
    },
    /// E [Pa], G [Pa], A [m²], `second_moments` = [I₂, I₃] about e₂, e₃ [m⁴] and
    /// the torsion constant J [m⁴].
    Explicit {
        young: f64,
        shear_modulus: f64,
        area: f64,
        second_moments: [f64; 2],
        torsion: f64,
    },
}

impl BeamSectionDef {
    /// The element's section.
    pub fn section(&self) -> BeamSection {
        match *self {
            BeamSectionDef::Tube {
                outer_diameter,
                wall,
                young,
                poisson,
            } => BeamSection::tube(outer_diameter, wall, young, poisson),
            BeamSectionDef::Explicit {
                young,
                shear_modulus,
                area,
                second_moments,
                torsion,
            } => BeamSection {
                young,
                shear_modulus,
                area,
                i2: second_moments[0],
                i3: second_moments[1],
                torsion,
            },
        }
    }
}

/// A lump of mass added to a rigid body: `mass` [kg] at `center` with `inertia`
/// [kg m²] about `center` (global axes, initial configuration; rows of the tensor).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassLump {
    pub mass: f64,
    pub center: Vector3<f64>,
    #[serde(default)]
    pub inertia: [[f64; 3]; 3],
}

/// How a rigid body moves.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Motion {
    /// 6-DOF free motion under its forces.
    #[default]
    Free,
    /// Fixed in space.
    Fixed,
    /// Rotation about the line through `point` along `axis` (right hand), by
    /// `angle(t)` − `angle(0)` [rad]; angular velocity = angle'(t).
    PrescribedRotation {
        point: Vector3<f64>,
        axis: Vector3<f64>,
        angle: Curve,
    },
}

/// A rigid body: the listed nodes (they follow it; their masses and the point masses
/// on them make its mass and inertia) plus optional extra lumps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidBody {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub nodes: Vec<usize>,
    #[serde(default)]
    pub extra_mass: Vec<MassLump>,
    #[serde(default)]
    pub motion: Motion,
    /// Initial velocity of the centre of mass [m/s] (free bodies).
    #[serde(default)]
    pub velocity: Vector3<f64>,
    /// Initial angular velocity [rad/s] (free bodies).
    #[serde(default)]
    pub angular_velocity: Vector3<f64>,
}

/// The elastic moment law of a revolute joint, as a function of its angle θ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum JointSpring {
    /// Stiffness `stiffness` [N m/rad] between `range` = [lo, hi] [rad] and
    /// `stiffness_outside` beyond; zero moment at `neutral`; moment continuous at the stops.
    Stops {
        neutral: f64,
        range: [f64; 2],
        stiffness: f64,
        stiffness_outside: f64,
    },
    /// Resisting moment M(θ) [N m] given as a curve of θ [rad].
    Curve { moment: Curve },
}

/// A joint between `body_a` (None = ground) and `body_b`, enforced by penalty
/// springs (see docs/fe-engine.md). Positions are global, initial configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Joint {
    /// Hinge about `axis` through `point`. θ = `initial_angle` + rotation of B
    /// relative to A about `axis` (right hand). Optional elastic `spring`, linear
    /// `damping` [N m s/rad].
    Revolute {
        #[serde(default)]
        name: String,
        #[serde(default)]
        body_a: Option<usize>,
        body_b: usize,
        point: Vector3<f64>,
        axis: Vector3<f64>,
        #[serde(default)]
        initial_angle: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spring: Option<JointSpring>,
        #[serde(default)]
        damping: f64,
        /// Penalty stiffness [N/m]; default from the bodies' masses (docs). 0: no
        /// constraint at all: the joint only measures θ and applies its spring and
        /// damper (the angle sensor of a joint made of contacts and ligaments).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        penalty_stiffness: Option<f64>,
        /// A direction fixed to B (initial configuration) whose projection on the
        /// plane ⟂ `axis` measures θ; default any. On a hinge every choice gives the
        /// same θ; on a joint free to leave its plane it says whose flexion θ is.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reference: Option<Vector3<f64>>,
    },
    /// Ball joint at `point`.
    Spherical {
        #[serde(default)]
        name: String,
        #[serde(default)]
        body_a: Option<usize>,
        body_b: usize,
        point: Vector3<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        penalty_stiffness: Option<f64>,
    },
    /// All six relative motions locked at `point`.
    Locked {
        #[serde(default)]
        name: String,
        #[serde(default)]
        body_a: Option<usize>,
        body_b: usize,
        point: Vector3<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        penalty_stiffness: Option<f64>,
    },
}

/// A load. Time functions multiply a fixed vector: F(t) = vector · curve(t)
/// (no curve = 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Load {
    /// Gravity on every mass, from `start` [s] on.
    Gravity {
        acceleration: Vector3<f64>,
        #[serde(default)]
        start: f64,
    },
    /// A force [N] on a node.
    NodeForce {
        node: usize,
        force: Vector3<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        curve: Option<Curve>,
    },
    /// A force [N] on a rigid body at `point` (global, initial configuration; it moves
    /// with the body; default the centre of mass). The direction stays fixed in space.
    BodyForce {
        body: usize,
        force: Vector3<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        point: Option<Vector3<f64>>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        curve: Option<Curve>,
    },
    /// A moment [N m] on a rigid body (fixed in space).
    BodyMoment {
        body: usize,
        moment: Vector3<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        curve: Option<Curve>,
    },
}

/// A faceted surface: explicit `facets` (3 or 4 node indices each, counter-clockwise
/// seen from the side the surface faces: the outward normal by the right-hand rule)
/// and the exterior faces of the hexahedra of `parts` (their outward faces). Nodes
/// slaved to a rigid body make a rigid surface.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Surface {
    pub name: String,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub facets: Vec<Vec<usize>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<String>,
}

/// A penalty contact: the secondary nodes (`nodes`, or the nodes of surface
/// `nodes_of`) may not enter `surface` (docs/fe-engine.md §12). With `two_way` (needs
/// `nodes_of`) the nodes of `surface` may not enter `nodes_of` either: a
/// surface-to-surface contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    #[serde(default)]
    pub name: String,
    /// The main surface (its name).
    pub surface: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<Vec<usize>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes_of: Option<String>,
    #[serde(default)]
    pub two_way: bool,
    #[serde(default)]
    pub penalty: Penalty,
    /// Offset of the contact surface from the facets along their normal [m] (a
    /// cartilage layer, a shell's half thickness); default 0.
    #[serde(default)]
    pub thickness: f64,
    /// The deepest penetration tolerated [m] before the run stops naming the pair;
    /// default: the thickness if it is positive, else a quarter of the shortest
    /// facet edge of either side's surface.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_penetration: Option<f64>,
    /// Coulomb friction coefficient (default 0: frictionless).
    #[serde(default)]
    pub friction: f64,
    /// Sliding speed [m/s] below which friction is regularised (viscous); default 1 mm/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_velocity: Option<f64>,
    /// Normal damping as a fraction of each pair's critical damping (default 0).
    #[serde(default)]
    pub damping_ratio: f64,
}

/// How a contact's penalty stiffness is set (docs/fe-engine.md §12).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Penalty {
    /// The explicit codes' default: k = scale · K A²/V of the solid behind a facet
    /// (K its bulk modulus, A the facet area, V the element volume), the smaller of
    /// the main facet's and the secondary node's own faces' value where both exist.
    Segment { scale: f64 },
    /// An elastic layer (cartilage) of modulus `young` [Pa] and `thickness` [m]
    /// between the surfaces: pressure E·d/h, so k = E A/h with A the secondary
    /// node's share of its surface's area.
    Layer { young: f64, thickness: f64 },
    /// The same stiffness [N/m] for every node.
    Stiffness(f64),
}

impl Default for Penalty {
    /// LS-DYNA's default scale factor on the segment stiffness, 0.1.
    fn default() -> Penalty {
        Penalty::Segment { scale: 0.1 }
    }
}

/// Requested time histories, recorded every `interval` [s] (and at t = 0).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outputs {
    /// Recording interval [s]; `None` = record nothing automatically.
    #[serde(default)]
    pub interval: Option<f64>,
    #[serde(default)]
    pub nodes: Vec<usize>,
    #[serde(default)]
    pub bodies: Vec<usize>,
    #[serde(default)]
    pub joints: Vec<usize>,
    #[serde(default)]
    pub elements: Vec<usize>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<usize>,
    #[serde(default)]
    pub energies: bool,
}

/// Run control: the one parameters struct of the integrator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// End of the run [s] (used by `Simulation::run`).
    #[serde(default)]
    pub end_time: f64,
    /// Fraction of the estimated stable step actually used.
    #[serde(default = "default_safety_factor")]
    pub safety_factor: f64,
    /// Upper bound on the step [s] (needed when nothing else limits it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_max: Option<f64>,
    /// Force this step [s], ignoring the stability estimate (for studies and tests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_override: Option<f64>,
    /// Mass-scale solid elements whose stable step is below this [s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_scaling_dt: Option<f64>,
    /// Stop when the relative energy-balance error exceeds this (None = never).
    #[serde(default = "default_energy_threshold")]
    pub energy_error_threshold: Option<f64>,
}

fn default_safety_factor() -> f64 {
    0.9
}
fn default_energy_threshold() -> Option<f64> {
    Some(0.05)
}

impl Default for Control {
    fn default() -> Control {
        Control {
            end_time: 0.0,
            safety_factor: default_safety_factor(),
            dt_max: None,
            dt_override: None,
            mass_scaling_dt: None,
            energy_error_threshold: default_energy_threshold(),
        }
    }
}
