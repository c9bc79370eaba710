//! What a run records of the contact elbow, sample by sample: the motion out of
//! the flexion plane (`kinematics.rs`), how far the elbow centre moved, the two
//! contacts' forces and deepest penetration, and each ligament bundle's force;
//! and the summary's figures of them.

use nalgebra::Vector3;
use serde_json::{json, Map, Value};

use super::kinematics::decompose;
use crate::arm::fe_model::{FeArm, LOWER_ARM_BODY};
use crate::fe::{SimError, Simulation};

type V3 = Vector3<f64>;

/// Named time-history columns, each one value per sample.
pub type Columns = Vec<(String, Vec<f64>)>;

/// Samples the contact elbow of a built arm.
#[derive(Clone, Debug, PartialEq)]
pub struct ElbowRecorder {
    contacts: [usize; 2],
    flesh: Option<usize>,
    bundles: Vec<(String, Vec<usize>, Option<f64>)>,
    axis: V3,
    /// The forearm axis at the start (⟂ the elbow axis).
    forearm: V3,
    /// The elbow axis point as an offset on the ulna's body, and where it started.
    centre_offset: V3,
    centre0: V3,
    columns: Columns,
}

const KINEMATICS: [&str; 4] = [
    "out_of_plane_deg",
    "varus_valgus_deg",
    "axial_rotation_deg",
    "elbow_centre_translation_mm",
];
const CONTACTS: [&str; 5] = [
    "ulnohumeral_force_n",
    "ulnohumeral_penetration_mm",
    "radiocapitellar_force_n",
    "radiocapitellar_penetration_mm",
    "contact_energy_j",
];

impl ElbowRecorder {
    /// A recorder for `fe` at the start of `sim` (None without a contact elbow).
    pub fn new(fe: &FeArm, sim: &Simulation) -> Option<ElbowRecorder> {
        let ce = fe.contact_elbow.as_ref()?;
        let body = sim.body(LOWER_ARM_BODY)?;
        let n = fe.axis.normalize();
        // The forearm axis at the start: the angle sensor's reference direction.
        let reference = match &fe.model.joints[crate::arm::fe_model::ELBOW_JOINT] {
            crate::fe::model::Joint::Revolute {
                reference: Some(r), ..
            } => *r,
            _ => return None,
        };
        let f = (reference - n * n.dot(&reference)).normalize();
        let mut columns: Columns = KINEMATICS
            .iter()
            .chain(CONTACTS.iter())
            .map(|c| (c.to_string(), Vec::new()))
            .collect();
        if ce.flesh.is_some() {
            columns.push(("flesh_contact_force_n".into(), Vec::new()));
        }
        for (name, _, _) in &ce.bundles {
            columns.push((format!("ligament_{name}_n"), Vec::new()));
        }
        Some(ElbowRecorder {
            contacts: ce.contacts,
            flesh: ce.flesh,
            bundles: ce.bundles.clone(),
            axis: n,
            forearm: f,
            centre_offset: body.offset_of_initial(&fe.axis_point),
            centre0: fe.axis_point,
            columns,
        })
    }

    /// Appends one sample at the current state.
    pub fn record(&mut self, sim: &mut Simulation) -> Result<(), SimError> {
        let body = sim.body(LOWER_ARM_BODY).ok_or(SimError::NoSuch {
            what: "rigid body",
            index: LOWER_ARM_BODY,
        })?;
        let e = decompose(&body.orientation, &self.axis, &self.forearm);
        let centre = body.point(&self.centre_offset);
        let mut values = vec![
            e.out_of_plane.to_degrees(),
            e.varus_valgus.to_degrees(),
            e.axial_rotation.to_degrees(),
            (centre - self.centre0).norm() * 1e3,
        ];
        let uh = sim.contact_report(self.contacts[0])?;
        let rc = sim.contact_report(self.contacts[1])?;
        values.extend([
            uh.normal_force,
            uh.max_penetration * 1e3,
            rc.normal_force,
            rc.max_penetration * 1e3,
            uh.energy + rc.energy,
        ]);
        if let Some(f) = self.flesh {
            values.push(sim.contact_report(f)?.normal_force);
        }
        for (_, fibres, _) in &self.bundles {
            let mut sum = 0.0;
            for &f in fibres {
                sum += sim.element_force(f)?;
            }
            values.push(sum);
        }
        for ((_, column), v) in self.columns.iter_mut().zip(values) {
            column.push(v);
        }
        Ok(())
    }

    /// The recorded columns.
    pub fn columns(&self) -> &Columns {
        &self.columns
    }

    /// The summary's figures: the largest rotation out of the flexion plane, the
    /// varus–valgus and axial rotations at the end, the centre's largest
    /// translation, each contact's peak force and deepest penetration, each
    /// bundle's peak force and, where a source gives it, its failure load.
    pub fn summary(&self) -> Map<String, Value> {
        let col = |name: &str| {
            self.columns
                .iter()
                .find(|(n, _)| n == name)
                .map_or(&[][..], |(_, v)| v.as_slice())
        };
        let max = |name: &str| col(name).iter().cloned().fold(f64::NAN, f64::max);
        let last = |name: &str| col(name).last().copied().unwrap_or(f64::NAN);
        let r = |v: f64, d: i32| {
            let s = 10f64.powi(d);
            json!((v * s).round() / s)
        };
        // (summary key, column, its largest value or its last, decimals)
        let figures = [
            ("out_of_plane_max_deg", "out_of_plane_deg", true, 4),
            ("varus_valgus_deg", "varus_valgus_deg", false, 4),
            ("axial_rotation_deg", "axial_rotation_deg", false, 4),
            (
                "elbow_centre_translation_max_mm",
                "elbow_centre_translation_mm",
                true,
                4,
            ),
            ("ulnohumeral_force_max_n", "ulnohumeral_force_n", true, 3),
            (
                "ulnohumeral_penetration_max_mm",
                "ulnohumeral_penetration_mm",
                true,
                4,
            ),
            (
                "radiocapitellar_force_max_n",
                "radiocapitellar_force_n",
                true,
                3,
            ),
            (
                "radiocapitellar_penetration_max_mm",
                "radiocapitellar_penetration_mm",
                true,
                4,
            ),
            (
                "flesh_contact_force_max_n",
                "flesh_contact_force_n",
                true,
                3,
            ),
        ];
        let mut m = Map::new();
        for (key, column, largest, decimals) in figures {
            // The flesh contact's column is there only when the arm has it.
            if self.columns.iter().any(|(n, _)| n == column) {
                let v = if largest { max(column) } else { last(column) };
                m.insert(key.into(), r(v, decimals));
            }
        }
        let mut ligaments = Map::new();
        for (name, _, failure) in &self.bundles {
            let peak = max(&format!("ligament_{name}_n"));
            ligaments.insert(
                name.clone(),
                json!({"peak_force_n": r(peak, 3), "failure_load_n": failure}),
            );
        }
        m.insert("ligaments".into(), Value::Object(ligaments));
        m
    }
}
