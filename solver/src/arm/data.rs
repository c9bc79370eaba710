//! `solver/data/arm.json`: the arm's geometry, mass and muscle data as serde types,
//! loaded and validated with errors that name the file and the field.

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::fe::elements::muscle::MuscleMaterial;

/// The format tag this code reads.
pub const FORMAT: &str = "armsim-arm/1";

/// Why an arm file could not be used. Every variant names the file (`origin`).
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    #[error("{origin}: cannot read: {source}")]
    Io {
        origin: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed JSON or a missing / mistyped field (serde's message names it).
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside its valid range, e.g. `muscles[3].l_opt_m: -0.1 must be > 0`.
    #[error("{origin}: {field}: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
}

/// Muscle group of docs/model.md §4.3 (the two activation channels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MuscleGroup {
    Flexor,
    Extensor,
}

/// The two bodies of the arm (docs/model.md §6): the fixed upper arm (humerus and shoulder
/// girdle) and the lower arm (ulna, radius, hand) rotating about the elbow axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    UpperArm,
    LowerArm,
}

/// A muscle path point. Upper-arm points are fixed in space; lower-arm points are
/// given at the reference flexion angle θ0 and rotate with the lower arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    /// Upstream point name and what was changed (e.g. `BRD-P3 (moved)`).
    pub label: String,
    /// Anatomical bone it is fixed to (scapula, humerus, ulna, radius, hand).
    pub bone: String,
    pub body: Body,
    /// Global position [m] (lower arm: at θ0).
    pub position_m: [f64; 3],
}

/// One of Table 1's muscle elements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleData {
    pub name: String,
    pub group: MuscleGroup,
    /// The MoBL-ARMS muscle it was derived from.
    pub upstream_muscle: String,
    /// Physiological cross-sectional area [m²] (Table 1).
    pub pcsa_m2: f64,
    /// Optimum length [m] (Table 1).
    pub l_opt_m: f64,
    /// Force–length width C_sh (Table 1).
    pub c_sh: f64,
    /// Table 1's element length at θ0 [m], for reference and tests.
    pub table1_length_m: f64,
    pub origin: PathPoint,
    #[serde(default)]
    pub via_points: Vec<PathPoint>,
    pub insertion: PathPoint,
    /// What was changed from the upstream path, and why.
    #[serde(default)]
    pub changes: Vec<String>,
}

impl MuscleData {
    /// Origin, via points and insertion in path order.
    pub fn points(&self) -> impl Iterator<Item = &PathPoint> {
        std::iter::once(&self.origin)
            .chain(self.via_points.iter())
            .chain(std::iter::once(&self.insertion))
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElbowAxis {
    /// The elbow joint centre, on the flexion axis [m].
    pub point_m: [f64; 3],
    /// Axis direction; a right-handed rotation about it flexes the elbow.
    pub direction: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Landmarks {
    /// Glenohumeral joint centre [m]. (The elbow centre is `elbow_axis.point_m`.)
    pub shoulder_centre_m: [f64; 3],
    /// Wrist (radiocarpal) centre at θ0 [m]; a lower-arm point.
    pub wrist_centre_m: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandMass {
    pub mass_kg: f64,
    /// Position at θ0 [m]; a lower-arm point.
    pub position_m: [f64; 3],
    #[serde(default)]
    pub source: String,
}

/// Rigid lower arm (docs/model.md §6) at θ0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LowerArm {
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    /// Inertia tensor about the centre of mass, global axes at θ0 [kg m²].
    pub inertia_about_com_kgm2: [[f64; 3]; 3],
    #[serde(default)]
    pub source: String,
    /// The optional point mass at the hand (simulations 29–34).
    pub hand_mass: HandMass,
}

/// One station of a bone's centreline (`arm.json` `bones`): a lower-arm point at θ0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoneStation {
    /// Position along the bone from its proximal (0) to its distal (1) end.
    pub fraction: f64,
    /// Centreline point [m], global, at θ0.
    pub centre_m: [f64; 3],
    /// Diameter of the circle with the area of the bone's cross-section [m].
    pub outer_diameter_m: f64,
    /// Smallest and largest caliper width of that cross-section [m] (for reference).
    pub width_min_m: f64,
    pub width_max_m: f64,
}

/// A bone's centreline and outer diameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoneGeometry {
    /// Distance between the end stations' centres [m].
    pub length_m: f64,
    /// The bone's length along its long axis in arm26, before scaling [m].
    pub arm26_length_m: f64,
    /// Stations from fraction 0 to fraction 1, increasing.
    pub stations: Vec<BoneStation>,
}

/// The bones of the deformable lower arm, derived from OpenSim arm26's bone meshes
/// (`scripts/arm_derive_geometry.py`; provenance in `source` and `derivation`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bones {
    #[serde(default)]
    pub note: String,
    #[serde(default)]
    pub source: String,
    #[serde(default)]
    pub derivation: String,
    /// arm26's lengths along the forearm were scaled by this to ours.
    pub forearm_scale: f64,
    pub ulna: BoneGeometry,
    pub radius: BoneGeometry,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleMaterials {
    pub flexor: MuscleMaterial,
    pub extensor: MuscleMaterial,
}

/// The whole file. `source` and `posture` are provenance, kept as JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmData {
    pub format: String,
    /// θ0 [deg]: the flexion angle at which lower-arm points are given.
    pub reference_flexion_deg: f64,
    pub landmarks: Landmarks,
    pub elbow_axis: ElbowAxis,
    pub lower_arm: LowerArm,
    /// Bone centrelines for the deformable lower arm; files written before it have none
    /// (the rigid arm does not need it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bones: Option<Bones>,
    pub muscle_material: MuscleMaterials,
    pub muscles: Vec<MuscleData>,
    #[serde(default)]
    pub source: serde_json::Value,
    #[serde(default)]
    pub posture: serde_json::Value,
}

/// Collects the first validation failure with its field path.
struct Check<'a> {
    origin: &'a str,
}

impl Check<'_> {
    fn fail(&self, field: impl Into<String>, message: impl Into<String>) -> ArmError {
        ArmError::Invalid {
            origin: self.origin.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
    fn positive(&self, field: impl Into<String>, v: f64) -> Result<(), ArmError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be > 0")))
        }
    }
    fn non_negative(&self, field: impl Into<String>, v: f64) -> Result<(), ArmError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be >= 0")))
        }
    }
    fn finite3(&self, field: impl Into<String>, v: &[f64; 3]) -> Result<(), ArmError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v:?} must be finite")))
        }
    }
}

impl ArmData {
    /// Parses and validates; `origin` names the source in errors (a path or "<bundled>").
    pub fn from_json(text: &str, origin: &str) -> Result<ArmData, ArmError> {
        ArmData::from_json_bytes(text.as_bytes(), origin)
    }

    /// [`ArmData::from_json`] on bytes (a file as read: not necessarily UTF-8); a
    /// parse error names the failing field's path (`muscles[3].l_opt_m: ...`).
    pub fn from_json_bytes(bytes: &[u8], origin: &str) -> Result<ArmData, ArmError> {
        let data: ArmData = crate::io::json::from_slice(bytes).map_err(|e| ArmError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        data.validate(origin)?;
        Ok(data)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<ArmData, ArmError> {
        let origin = path.display().to_string();
        let bytes = crate::io::json::read_bytes(path).map_err(|message| ArmError::Io {
            origin: origin.clone(),
            source: std::io::Error::other(message),
        })?;
        ArmData::from_json_bytes(&bytes, &origin)
    }

    /// Range and consistency checks; the error names the field, e.g.
    /// `muscles[3].l_opt_m: -0.1 must be > 0`.
    pub fn validate(&self, origin: &str) -> Result<(), ArmError> {
        let c = Check { origin };
        if self.format != FORMAT {
            return Err(c.fail("format", format!("{:?} is not {FORMAT:?}", self.format)));
        }
        let t0 = self.reference_flexion_deg;
        if !(t0.is_finite() && t0 > 0.0 && t0 < 180.0) {
            return Err(c.fail("reference_flexion_deg", format!("{t0} must be in (0, 180)")));
        }
        c.finite3(
            "landmarks.shoulder_centre_m",
            &self.landmarks.shoulder_centre_m,
        )?;
        c.finite3("landmarks.wrist_centre_m", &self.landmarks.wrist_centre_m)?;
        c.finite3("elbow_axis.point_m", &self.elbow_axis.point_m)?;
        c.finite3("elbow_axis.direction", &self.elbow_axis.direction)?;
        let d = self.elbow_axis.direction;
        if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 1e-9 {
            return Err(c.fail("elbow_axis.direction", "must not be the zero vector"));
        }
        let la = &self.lower_arm;
        c.positive("lower_arm.mass_kg", la.mass_kg)?;
        c.finite3("lower_arm.com_m", &la.com_m)?;
        let i = &la.inertia_about_com_kgm2;
        for (r, row) in i.iter().enumerate() {
            c.finite3(format!("lower_arm.inertia_about_com_kgm2[{r}]"), row)?;
        }
        let trace = i[0][0] + i[1][1] + i[2][2];
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            if (i[a][b] - i[b][a]).abs() > 1e-9 * trace.abs().max(1e-12) {
                return Err(c.fail(
                    format!("lower_arm.inertia_about_com_kgm2[{a}][{b}]"),
                    "tensor must be symmetric",
                ));
            }
        }
        for (k, row) in i.iter().enumerate() {
            c.positive(
                format!("lower_arm.inertia_about_com_kgm2[{k}][{k}]"),
                row[k],
            )?;
        }
        c.non_negative("lower_arm.hand_mass.mass_kg", la.hand_mass.mass_kg)?;
        c.finite3("lower_arm.hand_mass.position_m", &la.hand_mass.position_m)?;
        if let Some(bones) = &self.bones {
            bones.validate(&c)?;
        }
        for (name, m) in [
            ("flexor", &self.muscle_material.flexor),
            ("extensor", &self.muscle_material.extensor),
        ] {
            m.validate()
                .map_err(|msg| c.fail(format!("muscle_material.{name}"), msg))?;
        }
        if self.muscles.is_empty() {
            return Err(c.fail("muscles", "must not be empty"));
        }
        let mut names = HashSet::new();
        for (k, m) in self.muscles.iter().enumerate() {
            let f = |s: &str| format!("muscles[{k}].{s}");
            if !names.insert(m.name.as_str()) {
                return Err(c.fail(f("name"), format!("{:?} is used twice", m.name)));
            }
            c.positive(f("pcsa_m2"), m.pcsa_m2)?;
            c.positive(f("l_opt_m"), m.l_opt_m)?;
            c.positive(f("c_sh"), m.c_sh)?;
            c.positive(f("table1_length_m"), m.table1_length_m)?;
            if m.origin.body != Body::UpperArm {
                return Err(c.fail(
                    f("origin.body"),
                    "must be upper_arm (the element must span the elbow)",
                ));
            }
            if m.insertion.body != Body::LowerArm {
                return Err(c.fail(
                    f("insertion.body"),
                    "must be lower_arm (the element must span the elbow)",
                ));
            }
            let points: Vec<&PathPoint> = m.points().collect();
            for (j, p) in points.iter().enumerate() {
                let field = match j {
                    0 => f("origin.position_m"),
                    j if j + 1 == points.len() => f("insertion.position_m"),
                    j => f(&format!("via_points[{}].position_m", j - 1)),
                };
                c.finite3(field.clone(), &p.position_m)?;
                if j > 0 {
                    // The path crosses the elbow once: upper-arm points, then lower-arm points.
                    if points[j - 1].body == Body::LowerArm && p.body == Body::UpperArm {
                        return Err(
                            c.fail(field, "an upper_arm point may not follow a lower_arm point")
                        );
                    }
                    let q = points[j - 1].position_m;
                    let gap = ((p.position_m[0] - q[0]).powi(2)
                        + (p.position_m[1] - q[1]).powi(2)
                        + (p.position_m[2] - q[2]).powi(2))
                    .sqrt();
                    if gap < 1e-6 {
                        return Err(c.fail(field, "coincides with the previous path point"));
                    }
                }
            }
        }
        for g in [MuscleGroup::Flexor, MuscleGroup::Extensor] {
            if !self.muscles.iter().any(|m| m.group == g) {
                return Err(c.fail("muscles", format!("no {g:?} muscle")));
            }
        }
        Ok(())
    }
}

impl Bones {
    fn validate(&self, c: &Check) -> Result<(), ArmError> {
        c.positive("bones.forearm_scale", self.forearm_scale)?;
        for (name, bone) in [("ulna", &self.ulna), ("radius", &self.radius)] {
            let f = |s: &str| format!("bones.{name}.{s}");
            c.positive(f("length_m"), bone.length_m)?;
            c.positive(f("arm26_length_m"), bone.arm26_length_m)?;
            let st = &bone.stations;
            if st.len() < 2 {
                return Err(c.fail(f("stations"), "needs at least the two end stations"));
            }
            for (k, s) in st.iter().enumerate() {
                let g = |x: &str| f(&format!("stations[{k}].{x}"));
                if !s.fraction.is_finite() {
                    return Err(c.fail(g("fraction"), format!("{} must be finite", s.fraction)));
                }
                let expected = match k {
                    0 => Some(0.0),
                    k if k + 1 == st.len() => Some(1.0),
                    _ => None,
                };
                if let Some(e) = expected {
                    if s.fraction != e {
                        return Err(c.fail(g("fraction"), format!("{} must be {e}", s.fraction)));
                    }
                } else if s.fraction <= st[k - 1].fraction {
                    // (finite, checked above, so this is "not increasing")
                    return Err(c.fail(
                        g("fraction"),
                        format!("{} must exceed the previous station's", s.fraction),
                    ));
                }
                c.finite3(g("centre_m"), &s.centre_m)?;
                c.positive(g("outer_diameter_m"), s.outer_diameter_m)?;
                c.positive(g("width_min_m"), s.width_min_m)?;
                c.positive(g("width_max_m"), s.width_max_m)?;
                if s.width_min_m > s.width_max_m {
                    return Err(c.fail(
                        g("width_min_m"),
                        format!("{} exceeds width_max_m {}", s.width_min_m, s.width_max_m),
                    ));
                }
            }
            // The length is the end stations' distance; the file rounds coordinates to
            // 1e-12 m, so they agree to far better than 1e-9 m.
            let (a, b) = (st[0].centre_m, st[st.len() - 1].centre_m);
            let ends =
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            if (ends - bone.length_m).abs() > 1e-9 {
                return Err(c.fail(
                    f("length_m"),
                    format!("{} is not the end stations' distance {ends}", bone.length_m),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BUNDLED: &str = include_str!("../../data/arm.json");

    fn edited(f: impl FnOnce(&mut serde_json::Value)) -> String {
        let mut v: serde_json::Value = serde_json::from_str(BUNDLED).unwrap();
        f(&mut v);
        v.to_string()
    }

    #[test]
    fn bundled_file_is_valid() {
        let d = ArmData::from_json(BUNDLED, "arm.json").unwrap();
        assert_eq!(d.muscles.len(), 12);
    }

    #[test]
    fn out_of_range_value_names_file_and_field() {
        let text = edited(|v| v["muscles"][3]["l_opt_m"] = serde_json::json!(-0.1));
        let e = ArmData::from_json(&text, "my/arm.json")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "my/arm.json: muscles[3].l_opt_m: -0.1 must be > 0");
        // JSON has no infinity, so a non-finite coordinate arrives as a type error.
        let text =
            edited(|v| v["muscles"][0]["via_points"][1]["position_m"][2] = serde_json::Value::Null);
        let e = ArmData::from_json(&text, "a.json").unwrap_err().to_string();
        // The path of the value comes first (io::json).
        assert!(
            e.starts_with("a.json: muscles[0].via_points[1].position_m[2]: invalid type: null"),
            "{e}"
        );
        let text = edited(|v| v["lower_arm"]["mass_kg"] = serde_json::json!(0.0));
        let e = ArmData::from_json(&text, "a.json").unwrap_err().to_string();
        assert_eq!(e, "a.json: lower_arm.mass_kg: 0 must be > 0");
        let text = edited(|v| v["muscle_material"]["extensor"]["c_leng"] = serde_json::json!(-1.0));
        let e = ArmData::from_json(&text, "a.json").unwrap_err().to_string();
        assert!(
            e.starts_with("a.json: muscle_material.extensor: c_leng"),
            "{e}"
        );
        let text =
            edited(|v| v["muscles"][5]["insertion"]["body"] = serde_json::json!("upper_arm"));
        let e = ArmData::from_json(&text, "a.json").unwrap_err().to_string();
        assert!(e.starts_with("a.json: muscles[5].insertion.body:"), "{e}");
        let text = edited(|v| v["elbow_axis"]["direction"] = serde_json::json!([0.0, 0.0, 0.0]));
        let e = ArmData::from_json(&text, "a.json").unwrap_err().to_string();
        assert!(e.starts_with("a.json: elbow_axis.direction:"), "{e}");
    }

    #[test]
    fn bones_are_read_and_validated_with_the_field_named() {
        let d = ArmData::from_json(BUNDLED, "arm.json").unwrap();
        let bones = d.bones.expect("the bundled file has bones");
        assert_eq!(bones.ulna.stations.len(), 13);
        let bad = |f: &dyn Fn(&mut serde_json::Value)| {
            ArmData::from_json(&edited(f), "a.json")
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            bad(&|v| v["bones"]["radius"]["stations"][4]["outer_diameter_m"] = (-0.01).into()),
            "a.json: bones.radius.stations[4].outer_diameter_m: -0.01 must be > 0"
        );
        // (field set to a value, the start of the message naming it)
        for (pointer, value, expected) in [
            (
                "/bones/ulna/stations/0/fraction",
                0.1,
                "bones.ulna.stations[0].fraction:",
            ),
            (
                "/bones/ulna/stations/5/fraction",
                0.05,
                "bones.ulna.stations[5].fraction:",
            ),
            (
                "/bones/ulna/length_m",
                0.3,
                "bones.ulna.length_m: 0.3 is not",
            ),
            (
                "/bones/radius/stations/2/width_min_m",
                1.0,
                "bones.radius.stations[2].width_min_m:",
            ),
            (
                "/bones/forearm_scale",
                0.0,
                "bones.forearm_scale: 0 must be > 0",
            ),
        ] {
            let e = bad(&|v| *v.pointer_mut(pointer).unwrap() = value.into());
            assert!(e.starts_with(&format!("a.json: {expected}")), "{e}");
        }
        let e = bad(&|v| {
            v["bones"]["radius"]["stations"]
                .as_array_mut()
                .unwrap()
                .truncate(1)
        });
        assert!(e.starts_with("a.json: bones.radius.stations: needs"), "{e}");
        let e = bad(&|v| {
            v["bones"]["ulna"]["stations"][3]
                .as_object_mut()
                .unwrap()
                .remove("centre_m");
        });
        assert!(e.contains("missing field `centre_m`"), "{e}");
        // A file without bones (the rigid arm does not need them) still loads.
        let text = edited(|v| {
            v.as_object_mut().unwrap().remove("bones");
        });
        assert!(ArmData::from_json(&text, "a.json").unwrap().bones.is_none());
    }

    #[test]
    fn missing_or_mistyped_field_is_named() {
        let text = edited(|v| {
            v["muscles"][2].as_object_mut().unwrap().remove("pcsa_m2");
        });
        let e = ArmData::from_json(&text, "x.json").unwrap_err().to_string();
        assert!(
            e.starts_with("x.json: ") && e.contains("missing field `pcsa_m2`"),
            "{e}"
        );
        let text = edited(|v| v["muscles"][0]["group"] = serde_json::json!("adductor"));
        let e = ArmData::from_json(&text, "x.json").unwrap_err().to_string();
        assert!(e.contains("adductor"), "{e}");
        let e = ArmData::from_json("{ not json", "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.json: "), "{e}");
        let e = ArmData::load(Path::new("/nonexistent/arm.json"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/nonexistent/arm.json: cannot read"), "{e}");
    }
}
