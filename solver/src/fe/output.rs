//! Requested time histories: which columns a model's `outputs` ask for, one row
//! of them from the simulation's state, and the table of rows sampled at given
//! times, written as CSV with the plain std writer (no dependency needed for this).

use std::io::Write;
use std::path::Path;

use crate::fe::assembly::{Elements, Nodes, Slot};
use crate::fe::contact::ContactState;
use crate::fe::energy::Energies;
use crate::fe::error::SimError;
use crate::fe::joints::JointState;
use crate::fe::model::Outputs;
use crate::fe::rigid::Body;

/// A time-history table: `columns[0]` is `time`; one row per sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl History {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// All samples of one column.
    pub fn series(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column(name)?;
        Some(self.rows.iter().map(|r| r[c]).collect())
    }

    /// Writes the table as CSV (header line, then one line per row; floats in
    /// Rust's shortest round-trip form).
    pub fn write_csv<W: Write>(&self, w: W) -> std::io::Result<()> {
        crate::io::csv::write_rows(w, &self.columns, &self.rows)
    }

    /// Writes the table to a CSV file, atomically (the previous file or none survives
    /// a failure, never half of one).
    pub fn save_csv(&self, path: impl AsRef<Path>) -> Result<(), SimError> {
        crate::io::csv::save_rows(path, &self.columns, &self.rows).map_err(|e| SimError::Output {
            file: e.path.display().to_string(),
            source: e.source,
        })
    }
}

/// What each requested contact records (`ContactReport`), in column order.
const CONTACT_QUANTITIES: [&str; 8] = [
    "normal_force",
    "fx",
    "fy",
    "fz",
    "friction_force",
    "active",
    "penetration",
    "energy",
];

/// The column names of the requested outputs (docs/fe-engine.md §2): `time`, then
/// per node, body, joint and element its quantities, then the energies.
pub(crate) fn columns(o: &Outputs, elements: &Elements) -> Vec<String> {
    let mut c = vec!["time".to_string()];
    for n in &o.nodes {
        for q in ["x", "y", "z", "vx", "vy", "vz"] {
            c.push(format!("node{n}.{q}"));
        }
    }
    for b in &o.bodies {
        for q in [
            "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "rx", "ry", "rz", "fx", "fy", "fz",
            "mx", "my", "mz",
        ] {
            c.push(format!("body{b}.{q}"));
        }
    }
    for j in &o.joints {
        for q in [
            "angle",
            "angular_velocity",
            "moment",
            "fx",
            "fy",
            "fz",
            "mx",
            "my",
            "mz",
            "violation",
        ] {
            c.push(format!("joint{j}.{q}"));
        }
    }
    for e in &o.elements {
        let qs: &[&str] = match elements.slots[*e] {
            Slot::Muscle(_) => &["force", "length", "velocity", "activation"],
            Slot::Discrete(_) => &["force", "length"],
            Slot::Solid(_) => &["volume_ratio"],
            Slot::Beam(_) => &["force", "energy"],
            Slot::PointMass => &[],
        };
        for q in qs {
            c.push(format!("element{e}.{q}"));
        }
    }
    for k in &o.contacts {
        for q in CONTACT_QUANTITIES {
            c.push(format!("contact{k}.{q}"));
        }
    }
    if o.energies {
        for q in [
            "energy_time",
            "kinetic",
            "internal",
            "damping",
            "hourglass",
            "external",
            "contact",
            "balance_error",
            "step_jump",
            "drift",
        ] {
            c.push(format!("energy.{q}"));
        }
    }
    c
}

/// What a row is read from: the simulation's state.
pub(crate) struct RowSources<'a> {
    pub nodes: &'a Nodes,
    pub bodies: &'a [Body],
    pub joints: &'a [JointState],
    pub elements: &'a Elements,
    pub contacts: &'a [ContactState],
    pub energies: &'a Energies,
}

/// One row of the requested outputs at `time`, in the order of [`columns`].
pub(crate) fn row(o: &Outputs, time: f64, state: &RowSources) -> Vec<f64> {
    let RowSources {
        nodes,
        bodies,
        joints,
        elements,
        contacts,
        energies,
    } = *state;
    let mut row = vec![time];
    for &n in &o.nodes {
        row.extend(nodes.x[n].iter().chain(nodes.v[n].iter()));
    }
    for &b in &o.bodies {
        let body = &bodies[b];
        let rv = body.orientation.scaled_axis();
        row.extend(
            body.center
                .iter()
                .chain(body.velocity.iter())
                .chain(body.angular_velocity.iter())
                .chain(rv.iter()),
        );
        row.extend(
            body.reaction
                .force
                .iter()
                .chain(body.reaction.moment.iter()),
        );
    }
    for &j in &o.joints {
        let r = &joints[j].report;
        row.extend([r.angle, r.angular_velocity, r.moment]);
        row.extend(r.reaction_force.iter().chain(r.reaction_moment.iter()));
        row.push(r.violation);
    }
    for &e in &o.elements {
        match elements.slots[e] {
            Slot::Muscle(m) => {
                let m = &elements.muscles[m];
                row.extend([m.state.force, m.length, m.velocity, m.activation]);
            }
            Slot::Discrete(d) => {
                let d = &elements.discretes[d];
                row.extend([d.force, d.length]);
            }
            Slot::Solid(s) => row.push(elements.solids[s].volume_ratio),
            Slot::Beam(b) => {
                let b = &elements.beams[b];
                row.extend([b.axial_force, b.energy]);
            }
            Slot::PointMass => {}
        }
    }
    for &k in &o.contacts {
        let r = &contacts[k].report;
        row.extend([
            r.normal_force,
            r.force.x,
            r.force.y,
            r.force.z,
            r.friction_force,
        ]);
        row.extend([r.active as f64, r.max_penetration, r.energy]);
    }
    if o.energies {
        let e = energies;
        row.extend([
            e.time,
            e.kinetic,
            e.internal,
            e.damping,
            e.hourglass,
            e.external,
            e.contact,
            e.balance_error,
            e.step_jump,
            e.drift,
        ]);
    }
    row
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::simulation::Simulation;
    use crate::fe::test_models::mass_on_spring;

    #[test]
    fn columns_follow_the_documented_layout() {
        // docs/fe-engine.md §2: time; 6 per node, 18 per body, 10 per joint; per
        // element 4 (muscle), 2 (discrete), 1 (hex8), 0 (point mass); 10 energies:
        // 1 + 6 + 18 + 10 + 4 + 2 + 1 + 0 + 10 = 52 columns.
        let elements = Elements {
            slots: vec![
                Slot::Muscle(0),
                Slot::Discrete(0),
                Slot::Solid(0),
                Slot::PointMass,
            ],
            ..Elements::default()
        };
        let outputs = Outputs {
            interval: Some(1e-3),
            nodes: vec![2],
            bodies: vec![0],
            joints: vec![1],
            elements: vec![0, 1, 2, 3],
            contacts: vec![],
            energies: true,
        };
        let c = columns(&outputs, &elements);
        assert_eq!(c.len(), 52);
        let at = |i: usize| c[i].as_str();
        assert_eq!(at(0), "time");
        assert_eq!((at(1), at(6)), ("node2.x", "node2.vz"));
        assert_eq!(
            (at(7), at(18), at(19), at(24)),
            ("body0.x", "body0.rz", "body0.fx", "body0.mz")
        );
        assert_eq!((at(25), at(34)), ("joint1.angle", "joint1.violation"));
        assert_eq!((at(35), at(38)), ("element0.force", "element0.activation"));
        assert_eq!((at(39), at(40)), ("element1.force", "element1.length"));
        assert_eq!(at(41), "element2.volume_ratio");
        assert_eq!((at(42), at(51)), ("energy.energy_time", "energy.drift"));
        assert_eq!(at(48), "energy.contact");
    }

    #[test]
    fn a_row_holds_each_value_under_its_column() {
        // The mass on a spring at t = 0: node 1 at x = 1 m moving at 0.1 m/s, the
        // spring at its rest length 1 m and force 0, the fixed anchor body at the
        // origin; one value per column.
        let mut model = mass_on_spring(200.0, 2.0);
        model.nodes[1].velocity.x = 0.1;
        model.outputs = Outputs {
            interval: Some(1e-3),
            nodes: vec![1],
            bodies: vec![0],
            elements: vec![0],
            energies: true,
            ..Outputs::default()
        };
        let sim = Simulation::new(&model).unwrap();
        let h = sim.history();
        assert_eq!(h.rows.len(), 1);
        assert_eq!(h.rows[0].len(), h.columns.len());
        let value = |name: &str| h.rows[0][h.column(name).unwrap()];
        assert_eq!(value("time"), 0.0);
        assert_eq!(value("node1.x"), 1.0);
        assert_eq!(value("node1.vx"), 0.1);
        assert_eq!(value("element0.length"), 1.0);
        assert_eq!(value("element0.force"), 0.0);
        assert_eq!(value("body0.x"), 0.0);
    }

    #[test]
    fn csv_layout() {
        let h = History {
            columns: vec!["time".into(), "a".into()],
            rows: vec![vec![0.0, 1.5], vec![0.1, -2.0]],
        };
        let mut out = Vec::new();
        h.write_csv(&mut out).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), "time,a\n0,1.5\n0.1,-2\n");
        assert_eq!(h.series("a").unwrap(), vec![1.5, -2.0]);
        assert!(h.series("b").is_none());
    }
}
