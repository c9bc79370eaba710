//! Reading and writing JSON decks, and checking that a model makes sense.
//!
//! Every error names the path of the offending value in the deck
//! (`elements[12].nodes[1]: node 9999 does not exist`); JSON errors carry the file
//! name, line and column.

use std::collections::HashSet;
use std::path::Path;

use nalgebra::Vector3;

use crate::fe::elements::beam::Beam;
use crate::fe::error::DeckError;
use crate::fe::model::{
    BeamSectionDef, Element, Joint, JointSpring, Load, Material, Model, Motion, ViaPoint,
};

/// Reads, parses and validates a deck. Every error names the file.
pub fn load(path: impl AsRef<Path>) -> Result<Model, DeckError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = crate::io::json::read_bytes(path).map_err(|message| DeckError::Io {
        file: file.clone(),
        source: std::io::Error::other(message),
    })?;
    from_slice(&file, &bytes)
}

/// Parses and validates a deck held in memory; `file` names it in errors.
pub fn from_str(file: &str, text: &str) -> Result<Model, DeckError> {
    from_slice(file, text.as_bytes())
}

/// Parses and validates a deck's bytes; `file` names it in errors. JSON errors name
/// the path of the failing value (`elements[3].nodes[1]: invalid type: ...`), and a
/// model that parses but is invalid comes back as [`DeckError::InFile`] around
/// the [`DeckError::Invalid`] that names the value.
pub fn from_slice(file: &str, bytes: &[u8]) -> Result<Model, DeckError> {
    let model: Model = crate::io::json::from_slice(bytes).map_err(|e| DeckError::Json {
        file: file.to_string(),
        line: e.line,
        column: e.column,
        message: e.to_string(),
    })?;
    validate(&model).map_err(|e| e.in_file(file))?;
    Ok(model)
}

/// Writes a model as pretty JSON, atomically (the previous file or none survives
/// a failure, never half of one).
pub fn save(model: &Model, path: impl AsRef<Path>) -> Result<(), DeckError> {
    crate::io::write_atomic(path, to_string(model).as_bytes()).map_err(|e| DeckError::Io {
        file: e.path.display().to_string(),
        source: e.source,
    })
}

/// The model as pretty JSON.
pub fn to_string(model: &Model) -> String {
    // Serializing plain data with string keys cannot fail.
    serde_json::to_string_pretty(model).unwrap_or_default()
}

fn bad(path: impl Into<String>, message: impl Into<String>) -> DeckError {
    DeckError::invalid(path, message)
}

// The checks take the value's path as a closure, called only when the check
// fails: every model built is validated, and formatting the paths of values that
// are fine was most of the cost of building a small model.

fn finite_vec(path: impl Fn() -> String, v: &Vector3<f64>) -> Result<(), DeckError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(bad(
            path(),
            format!("[{}, {}, {}] is not finite", v.x, v.y, v.z),
        ))
    }
}

fn positive(path: impl Fn() -> String, v: f64) -> Result<(), DeckError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(path(), format!("{v} must be positive")))
    }
}

fn non_negative(path: impl Fn() -> String, v: f64) -> Result<(), DeckError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(path(), format!("{v} must be ≥ 0")))
    }
}

fn unit_axis(path: impl Fn() -> String, v: &Vector3<f64>) -> Result<(), DeckError> {
    finite_vec(&path, v)?;
    if v.norm() > 0.0 {
        Ok(())
    } else {
        Err(bad(path(), "the axis has zero length"))
    }
}

struct Checker<'a> {
    model: &'a Model,
}

impl Checker<'_> {
    fn node(&self, path: impl Fn() -> String, node: usize) -> Result<(), DeckError> {
        if node < self.model.nodes.len() {
            Ok(())
        } else {
            Err(bad(
                path(),
                format!(
                    "node {node} does not exist (the deck has {} nodes)",
                    self.model.nodes.len()
                ),
            ))
        }
    }
    fn body(&self, path: String, body: usize) -> Result<(), DeckError> {
        if body < self.model.rigid_bodies.len() {
            Ok(())
        } else {
            Err(bad(
                path,
                format!(
                    "rigid body {body} does not exist (the deck has {})",
                    self.model.rigid_bodies.len()
                ),
            ))
        }
    }
    fn part(&self, path: String, part: &Option<String>) -> Result<(), DeckError> {
        match part {
            Some(p) if !self.model.parts.contains(p) => {
                Err(bad(path, format!("part \"{p}\" is not in parts")))
            }
            _ => Ok(()),
        }
    }
    fn material(&self, path: String, name: &str, want_muscle: bool) -> Result<(), DeckError> {
        match self.model.materials.get(name) {
            None => Err(bad(path, format!("material \"{name}\" does not exist"))),
            Some(Material::Muscle(_)) if !want_muscle => Err(bad(
                path,
                format!("material \"{name}\" is a muscle material, a solid material is needed"),
            )),
            Some(Material::NeoHookean { .. } | Material::OgdenProny { .. }) if want_muscle => {
                Err(bad(
                    path,
                    format!("material \"{name}\" is not a muscle material"),
                ))
            }
            Some(_) => Ok(()),
        }
    }
}

/// Checks references, ranges and shapes; the first problem found is returned.
pub fn validate(model: &Model) -> Result<(), DeckError> {
    let c = Checker { model };
    for (i, n) in model.nodes.iter().enumerate() {
        finite_vec(|| format!("nodes[{i}].position"), &n.position)?;
        finite_vec(|| format!("nodes[{i}].velocity"), &n.velocity)?;
        non_negative(|| format!("nodes[{i}].mass"), n.mass)?;
    }
    for (name, m) in &model.materials {
        let p = format!("materials.{name}");
        match m {
            Material::NeoHookean {
                density,
                young,
                poisson,
                hourglass,
            } => {
                positive(|| format!("{p}.density"), *density)?;
                positive(|| format!("{p}.young"), *young)?;
                if !(poisson.is_finite() && *poisson > -1.0 && *poisson < 0.5) {
                    return Err(bad(
                        format!("{p}.poisson"),
                        format!("{poisson} is outside (−1, 0.5)"),
                    ));
                }
                if let Some(h) = hourglass {
                    non_negative(|| format!("{p}.hourglass"), *h)?;
                }
                let nh = crate::fe::materials::neo_hookean::NeoHookean {
                    density: *density,
                    young: *young,
                    poisson: *poisson,
                };
                nh.validate().map_err(|e| bad(p.clone(), e.to_string()))?;
            }
            Material::OgdenProny {
                density,
                ogden,
                poisson,
                prony,
                hourglass,
            } => {
                positive(|| format!("{p}.density"), *density)?;
                if ogden.is_empty() {
                    return Err(bad(format!("{p}.ogden"), "needs at least one term"));
                }
                for (k, t) in ogden.iter().enumerate() {
                    let q = format!("{p}.ogden[{k}]");
                    for (field, v) in [("mu", t.mu), ("alpha", t.alpha)] {
                        if !v.is_finite() {
                            return Err(bad(format!("{q}.{field}"), format!("{v} is not finite")));
                        }
                    }
                    // Ogden's stability condition: each term stiffens in shear.
                    if t.mu * t.alpha <= 0.0 {
                        return Err(bad(
                            q,
                            format!("mu·alpha = {}·{} must be positive", t.mu, t.alpha),
                        ));
                    }
                }
                if !(poisson.is_finite() && *poisson > -1.0 && *poisson < 0.5) {
                    return Err(bad(
                        format!("{p}.poisson"),
                        format!("{poisson} is outside (−1, 0.5)"),
                    ));
                }
                for (k, t) in prony.iter().enumerate() {
                    let q = format!("{p}.prony[{k}]");
                    non_negative(|| format!("{q}.shear_modulus"), t.shear_modulus)?;
                    positive(|| format!("{q}.decay"), t.decay)?;
                }
                if let Some(h) = hourglass {
                    non_negative(|| format!("{p}.hourglass"), *h)?;
                }
                let op = crate::fe::materials::OgdenProny {
                    density: *density,
                    ogden: ogden.clone(),
                    poisson: *poisson,
                    prony: prony.clone(),
                };
                op.validate().map_err(|e| bad(p.clone(), e.to_string()))?;
            }
            Material::Muscle(mm) => mm
                .validate()
                .map_err(|e| bad(format!("{p}.{e}"), "").strip())?,
        }
    }
    for (i, e) in model.elements.iter().enumerate() {
        let p = format!("elements[{i}]");
        match e {
            Element::Hex8 {
                nodes,
                material,
                part,
            } => {
                for (k, &n) in nodes.iter().enumerate() {
                    c.node(|| format!("{p}.nodes[{k}]"), n)?;
                }
                let distinct: HashSet<_> = nodes.iter().collect();
                if distinct.len() != 8 {
                    return Err(bad(format!("{p}.nodes"), "a hex8 needs 8 distinct nodes"));
                }
                c.material(format!("{p}.material"), material, false)?;
                c.part(format!("{p}.part"), part)?;
            }
            Element::Muscle {
                origin,
                insertion,
                via,
                material,
                pcsa,
                l_opt,
                c_sh,
                mass,
                activation,
                part,
                ..
            } => {
                c.node(|| format!("{p}.origin"), *origin)?;
                c.node(|| format!("{p}.insertion"), *insertion)?;
                if origin == insertion && via.is_empty() {
                    return Err(bad(
                        format!("{p}.insertion"),
                        "origin and insertion are the same node",
                    ));
                }
                for (k, v) in via.iter().enumerate() {
                    match v {
                        ViaPoint::Node { node } => {
                            c.node(|| format!("{p}.via[{k}].node"), *node)?
                        }
                        ViaPoint::Body { body, position } => {
                            c.body(format!("{p}.via[{k}].body"), *body)?;
                            finite_vec(|| format!("{p}.via[{k}].position"), position)?;
                        }
                    }
                }
                c.material(format!("{p}.material"), material, true)?;
                positive(|| format!("{p}.pcsa"), *pcsa)?;
                positive(|| format!("{p}.l_opt"), *l_opt)?;
                positive(|| format!("{p}.c_sh"), *c_sh)?;
                non_negative(|| format!("{p}.mass"), *mass)?;
                if !(0.0..=1.0).contains(activation) {
                    return Err(bad(
                        format!("{p}.activation"),
                        format!("{activation} is outside [0, 1]"),
                    ));
                }
                c.part(format!("{p}.part"), part)?;
            }
            Element::Spring {
                nodes,
                stiffness,
                damping,
                rest_length,
                part,
                ..
            } => {
                two_nodes(&c, &p, nodes)?;
                stiffness
                    .validate()
                    .map_err(|e| bad(format!("{p}.stiffness.{e}"), "").strip())?;
                if let Some(d) = damping {
                    d.validate()
                        .map_err(|e| bad(format!("{p}.damping.{e}"), "").strip())?;
                }
                if let Some(l0) = rest_length {
                    non_negative(|| format!("{p}.rest_length"), *l0)?;
                }
                c.part(format!("{p}.part"), part)?;
            }
            Element::Damper {
                nodes,
                damping,
                part,
                ..
            } => {
                two_nodes(&c, &p, nodes)?;
                damping
                    .validate()
                    .map_err(|e| bad(format!("{p}.damping.{e}"), "").strip())?;
                c.part(format!("{p}.part"), part)?;
            }
            Element::PointMass { node, mass } => {
                c.node(|| format!("{p}.node"), *node)?;
                non_negative(|| format!("{p}.mass"), *mass)?;
            }
            Element::Beam {
                bodies,
                ends,
                up,
                section,
                part,
            } => {
                beam(&c, &p, bodies, ends, up, section)?;
                c.part(format!("{p}.part"), part)?;
            }
        }
    }
    let mut owner = vec![None; model.nodes.len()];
    for (b, body) in model.rigid_bodies.iter().enumerate() {
        let p = format!("rigid_bodies[{b}]");
        for (k, &n) in body.nodes.iter().enumerate() {
            c.node(|| format!("{p}.nodes[{k}]"), n)?;
            if let Some(other) = owner[n] {
                return Err(bad(
                    format!("{p}.nodes[{k}]"),
                    format!("node {n} already belongs to rigid body {other}"),
                ));
            }
            owner[n] = Some(b);
        }
        for (k, lump) in body.extra_mass.iter().enumerate() {
            non_negative(|| format!("{p}.extra_mass[{k}].mass"), lump.mass)?;
            finite_vec(|| format!("{p}.extra_mass[{k}].center"), &lump.center)?;
            if lump.inertia.iter().flatten().any(|v| !v.is_finite()) {
                return Err(bad(format!("{p}.extra_mass[{k}].inertia"), "not finite"));
            }
        }
        finite_vec(|| format!("{p}.velocity"), &body.velocity)?;
        finite_vec(|| format!("{p}.angular_velocity"), &body.angular_velocity)?;
        if let Motion::PrescribedRotation { point, axis, angle } = &body.motion {
            finite_vec(|| format!("{p}.motion.point"), point)?;
            unit_axis(|| format!("{p}.motion.axis"), axis)?;
            angle
                .validate()
                .map_err(|e| bad(format!("{p}.motion.angle.{e}"), "").strip())?;
        }
    }
    for (j, joint) in model.joints.iter().enumerate() {
        let p = format!("joints[{j}]");
        let (body_a, body_b, point, k) = match joint {
            Joint::Revolute {
                body_a,
                body_b,
                point,
                axis,
                spring,
                damping,
                penalty_stiffness,
                initial_angle,
                ..
            } => {
                unit_axis(|| format!("{p}.axis"), axis)?;
                non_negative(|| format!("{p}.damping"), *damping)?;
                if !initial_angle.is_finite() {
                    return Err(bad(format!("{p}.initial_angle"), "not finite"));
                }
                match spring {
                    Some(JointSpring::Stops {
                        neutral,
                        range,
                        stiffness,
                        stiffness_outside,
                    }) => {
                        non_negative(|| format!("{p}.spring.stiffness"), *stiffness)?;
                        non_negative(
                            || format!("{p}.spring.stiffness_outside"),
                            *stiffness_outside,
                        )?;
                        if !(range[0].is_finite() && range[1].is_finite() && range[0] < range[1]) {
                            return Err(bad(format!("{p}.spring.range"), "needs lo < hi"));
                        }
                        if !neutral.is_finite() {
                            return Err(bad(format!("{p}.spring.neutral"), "not finite"));
                        }
                    }
                    Some(JointSpring::Curve { moment }) => moment
                        .validate()
                        .map_err(|e| bad(format!("{p}.spring.moment.{e}"), "").strip())?,
                    None => {}
                }
                (body_a, body_b, point, penalty_stiffness)
            }
            Joint::Spherical {
                body_a,
                body_b,
                point,
                penalty_stiffness,
                ..
            }
            | Joint::Locked {
                body_a,
                body_b,
                point,
                penalty_stiffness,
                ..
            } => (body_a, body_b, point, penalty_stiffness),
        };
        if let Some(a) = body_a {
            c.body(format!("{p}.body_a"), *a)?;
            if a == body_b {
                return Err(bad(
                    format!("{p}.body_b"),
                    "a joint needs two different bodies",
                ));
            }
        }
        c.body(format!("{p}.body_b"), *body_b)?;
        finite_vec(|| format!("{p}.point"), point)?;
        if let Some(k) = k {
            // 0: no constraint, the joint only measures (a sensor on a contact joint).
            non_negative(|| format!("{p}.penalty_stiffness"), *k)?;
        }
    }
    for (l, load) in model.loads.iter().enumerate() {
        let p = format!("loads[{l}]");
        let curve = match load {
            Load::Gravity {
                acceleration,
                start,
            } => {
                finite_vec(|| format!("{p}.acceleration"), acceleration)?;
                if !start.is_finite() {
                    return Err(bad(format!("{p}.start"), "not finite"));
                }
                None
            }
            Load::NodeForce { node, force, curve } => {
                c.node(|| format!("{p}.node"), *node)?;
                finite_vec(|| format!("{p}.force"), force)?;
                curve.as_ref()
            }
            Load::BodyForce {
                body,
                force,
                point,
                curve,
            } => {
                c.body(format!("{p}.body"), *body)?;
                finite_vec(|| format!("{p}.force"), force)?;
                if let Some(pt) = point {
                    finite_vec(|| format!("{p}.point"), pt)?;
                }
                curve.as_ref()
            }
            Load::BodyMoment {
                body,
                moment,
                curve,
            } => {
                c.body(format!("{p}.body"), *body)?;
                finite_vec(|| format!("{p}.moment"), moment)?;
                curve.as_ref()
            }
        };
        if let Some(cv) = curve {
            cv.validate()
                .map_err(|e| bad(format!("{p}.curve.{e}"), "").strip())?;
        }
    }
    let o = &model.outputs;
    if let Some(dt) = o.interval {
        positive(|| "outputs.interval".into(), dt)?;
    }
    for (k, &n) in o.nodes.iter().enumerate() {
        c.node(|| format!("outputs.nodes[{k}]"), n)?;
    }
    for (k, &b) in o.bodies.iter().enumerate() {
        c.body(format!("outputs.bodies[{k}]"), b)?;
    }
    for (k, &j) in o.joints.iter().enumerate() {
        if j >= model.joints.len() {
            return Err(bad(
                format!("outputs.joints[{k}]"),
                format!("joint {j} does not exist"),
            ));
        }
    }
    for (k, &e) in o.elements.iter().enumerate() {
        if e >= model.elements.len() {
            return Err(bad(
                format!("outputs.elements[{k}]"),
                format!("element {e} does not exist"),
            ));
        }
    }
    for (k, &i) in o.contacts.iter().enumerate() {
        if i >= model.contacts.len() {
            return Err(bad(
                format!("outputs.contacts[{k}]"),
                format!("contact {i} does not exist"),
            ));
        }
    }
    // Surfaces are looked up by name: each needs one of its own. (Their facets and
    // the contacts are checked where they are built, fe/contact/.)
    for (i, s) in model.surfaces.iter().enumerate() {
        if s.name.is_empty() {
            return Err(bad(format!("surfaces[{i}].name"), "a surface needs a name"));
        }
        if model.surfaces[..i].iter().any(|t| t.name == s.name) {
            return Err(bad(
                format!("surfaces[{i}].name"),
                format!("\"{}\" names an earlier surface too", s.name),
            ));
        }
    }
    let ctl = &model.control;
    non_negative(|| "control.end_time".into(), ctl.end_time)?;
    if !(ctl.safety_factor > 0.0 && ctl.safety_factor <= 1.0) {
        return Err(bad(
            "control.safety_factor",
            format!("{} is outside (0, 1]", ctl.safety_factor),
        ));
    }
    for (name, v) in [
        ("dt_max", ctl.dt_max),
        ("dt_override", ctl.dt_override),
        ("mass_scaling_dt", ctl.mass_scaling_dt),
    ] {
        if let Some(v) = v {
            positive(|| format!("control.{name}"), v)?;
        }
    }
    if let Some(t) = ctl.energy_error_threshold {
        positive(|| "control.energy_error_threshold".into(), t)?;
    }
    Ok(())
}

/// A beam: two different bodies, two distinct ends, an `up` off the beam's line and
/// a section of positive values (a tube's wall at most its radius).
fn beam(
    c: &Checker,
    p: &str,
    bodies: &[usize; 2],
    ends: &[Vector3<f64>; 2],
    up: &Vector3<f64>,
    section: &BeamSectionDef,
) -> Result<(), DeckError> {
    c.body(format!("{p}.bodies[0]"), bodies[0])?;
    c.body(format!("{p}.bodies[1]"), bodies[1])?;
    if bodies[0] == bodies[1] {
        return Err(bad(
            format!("{p}.bodies[1]"),
            "both ends are on the same body",
        ));
    }
    finite_vec(|| format!("{p}.ends[0]"), &ends[0])?;
    finite_vec(|| format!("{p}.ends[1]"), &ends[1])?;
    finite_vec(|| format!("{p}.up"), up)?;
    let s = format!("{p}.section");
    match section {
        BeamSectionDef::Tube {
            outer_diameter,
            wall,
            young,
            poisson,
        } => {
            let s = format!("{s}.tube");
            positive(|| format!("{s}.outer_diameter"), *outer_diameter)?;
            positive(|| format!("{s}.wall"), *wall)?;
            if *wall > 0.5 * outer_diameter {
                return Err(bad(
                    format!("{s}.wall"),
                    format!("{wall} is thicker than the radius {}", 0.5 * outer_diameter),
                ));
            }
            positive(|| format!("{s}.young"), *young)?;
            if !(poisson.is_finite() && *poisson > -1.0 && *poisson <= 0.5) {
                return Err(bad(
                    format!("{s}.poisson"),
                    format!("{poisson} is outside (−1, 0.5]"),
                ));
            }
        }
        BeamSectionDef::Explicit {
            young,
            shear_modulus,
            area,
            second_moments,
            torsion,
        } => {
            let s = format!("{s}.explicit");
            positive(|| format!("{s}.young"), *young)?;
            positive(|| format!("{s}.shear_modulus"), *shear_modulus)?;
            positive(|| format!("{s}.area"), *area)?;
            positive(|| format!("{s}.second_moments[0]"), second_moments[0])?;
            positive(|| format!("{s}.second_moments[1]"), second_moments[1])?;
            positive(|| format!("{s}.torsion"), *torsion)?;
        }
    }
    let length = (ends[1] - ends[0]).norm();
    if !length.is_finite() {
        return Err(bad(format!("{p}.ends[1]"), "the length is not finite"));
    }
    if length == 0.0 {
        return Err(bad(
            format!("{p}.ends[1]"),
            "both ends are at the same point (zero length)",
        ));
    }
    if Beam::new(ends[0], ends[1], *up, section.section()).is_none() {
        return Err(bad(
            format!("{p}.up"),
            format!(
                "[{}, {}, {}] is zero or parallel to the beam",
                up.x, up.y, up.z
            ),
        ));
    }
    Ok(())
}

fn two_nodes(c: &Checker, p: &str, nodes: &[usize; 2]) -> Result<(), DeckError> {
    c.node(|| format!("{p}.nodes[0]"), nodes[0])?;
    c.node(|| format!("{p}.nodes[1]"), nodes[1])?;
    if nodes[0] == nodes[1] {
        return Err(bad(format!("{p}.nodes[1]"), "both ends are the same node"));
    }
    Ok(())
}

/// Turns `Invalid { path: "a.b: message", message: "" }` (built from a nested
/// validator's "field: message" string) into `Invalid { path: "a.b", message }`.
trait Strip {
    fn strip(self) -> DeckError;
}
impl Strip for DeckError {
    fn strip(self) -> DeckError {
        match self {
            DeckError::Invalid { path, message } if message.is_empty() => {
                match path.split_once(": ") {
                    Some((p, m)) => DeckError::Invalid {
                        path: p.to_string(),
                        message: m.to_string(),
                    },
                    None => DeckError::Invalid { path, message },
                }
            }
            other => other,
        }
    }
}
