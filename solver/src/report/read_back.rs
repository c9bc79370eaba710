//! A finished run read back from its folder: what `armsim matrix --resume` puts in
//! the report for a simulation it does not run again. The summary comes from
//! `summary.json` as written; the trace from `timeseries.csv`, whose numbers are
//! written in Rust's shortest round-trip form, so each parses back to the value
//! written (the angles to the degrees written: θ in radians is that value's
//! `to_radians`, within an ulp of the original).

use std::path::Path;

use serde_json::{Map, Value};

use super::{ReportError, SEAL};
use crate::scenario::{ClosedLoopColumns, Kind, RunResult, Trace};

/// The summary of the run in `dir`, if its seal is there and parses as a JSON
/// object; `None` if there is no seal (the run did not finish writing).
pub fn read_seal(dir: &Path) -> Result<Option<Map<String, Value>>, ReportError> {
    let path = dir.join(SEAL);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(ReportError::Io {
                path: path.display().to_string(),
                source,
            })
        }
    };
    match serde_json::from_str::<Value>(&text) {
        Ok(Value::Object(m)) => Ok(Some(m)),
        Ok(_) => Err(ReportError::Data {
            path: path.display().to_string(),
            message: "not a JSON object".into(),
        }),
        Err(e) => Err(ReportError::Data {
            path: path.display().to_string(),
            message: e.to_string(),
        }),
    }
}

/// The columns of `timeseries.csv` by name.
struct Columns {
    names: Vec<String>,
    values: Vec<Vec<f64>>,
}

impl Columns {
    fn read(path: &Path) -> Result<Columns, ReportError> {
        let data = |message: String| ReportError::Data {
            path: path.display().to_string(),
            message,
        };
        let mut reader = csv::Reader::from_path(path).map_err(|e| data(e.to_string()))?;
        let names: Vec<String> = reader
            .headers()
            .map_err(|e| data(e.to_string()))?
            .iter()
            .map(String::from)
            .collect();
        let mut values = vec![Vec::new(); names.len()];
        for (row, record) in reader.records().enumerate() {
            let record = record.map_err(|e| data(e.to_string()))?;
            if record.len() != names.len() {
                return Err(data(format!(
                    "row {}: {} fields, the header has {}",
                    row + 1,
                    record.len(),
                    names.len()
                )));
            }
            for (c, field) in record.iter().enumerate() {
                let v = field
                    .parse::<f64>()
                    .map_err(|_| data(format!("row {}: {} is not a number", row + 1, names[c])))?;
                values[c].push(v);
            }
        }
        Ok(Columns { names, values })
    }

    fn get(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.names.iter().position(|n| n == name)?;
        Some(self.values[c].clone())
    }
}

/// The run whose files are in `dir`, with Table 3's `kind` for it and the arm's
/// muscle names: `None` if its seal is missing. Only complete runs are read back
/// (a stopped one is run again), so `stopped` is `None`.
pub fn read_run(
    dir: &Path,
    kind: Kind,
    muscle_names: &[String],
) -> Result<Option<RunResult>, ReportError> {
    let Some(summary) = read_seal(dir)? else {
        return Ok(None);
    };
    let path = dir.join("timeseries.csv");
    let cols = Columns::read(&path)?;
    let missing = |name: &str| ReportError::Data {
        path: path.display().to_string(),
        message: format!("no column {name}"),
    };
    let need = |name: &str| cols.get(name).ok_or_else(|| missing(name));
    let rad = |deg: Vec<f64>| deg.into_iter().map(f64::to_radians).collect::<Vec<_>>();
    let closed = matches!(kind, Kind::ClosedLoop { .. });
    let angle = rad(need("elbow_angle_deg")?);
    let (moment, moment_angle, element_moment) = if closed {
        // The closed loop's one measure is both (as `closed_loop::run` sets them).
        let m = need("elbow_element_moment_nm")?;
        (m.clone(), angle.clone(), m)
    } else {
        (
            need("drive_reaction_moment_nm")?,
            rad(need("moment_angle_deg")?),
            cols.get("elbow_element_moment_nm").unwrap_or_default(),
        )
    };
    let per_muscle = |pattern: &str| -> Result<Vec<Vec<f64>>, ReportError> {
        muscle_names
            .iter()
            .map(|m| {
                let name = pattern.replace("{}", m);
                cols.get(&name).ok_or_else(|| missing(&name))
            })
            .collect()
    };
    let closed_loop = if closed {
        Some(ClosedLoopColumns {
            moment_demand: need("moment_demand_nm")?,
            flexor_excitation: need("flexor_excitation")?,
            extensor_excitation: need("extensor_excitation")?,
            rig_spring_force: cols.get("rig_spring_force_n"),
            damper_moment: need("elbow_damper_moment_nm")?,
        })
    } else {
        None
    };
    let number = |key: &str| summary.get(key).and_then(Value::as_f64);
    let trace = Trace {
        time: need("time_s")?,
        angle,
        angular_velocity: need("elbow_angular_velocity_rad_per_s")?,
        moment,
        moment_angle,
        joint_moment: need("joint_spring_moment_nm")?,
        flexor_activation: need("flexor_activation")?,
        extensor_activation: need("extensor_activation")?,
        muscle_force: per_muscle("force_{}_n")?,
        muscle_length: if closed {
            Vec::new()
        } else {
            per_muscle("length_{}_m")?
        },
        steps: summary
            .get("steps")
            .or_else(|| summary.get("fe_steps"))
            .and_then(Value::as_u64)
            .unwrap_or(0),
        wall_time_s: number("wall_time_s").unwrap_or(0.0),
        max_energy_drift: number("max_energy_drift").unwrap_or(0.0),
        element_moment,
        stopped: None,
        closed_loop,
        elbow: None,
    };
    let id = summary.get("id").and_then(Value::as_u64).unwrap_or(0) as u32;
    let load_case = summary
        .get("load_case")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string();
    Ok(Some(RunResult {
        id,
        load_case,
        kind,
        muscle_names: muscle_names.to_vec(),
        trace,
        summary,
        stopped: None,
    }))
}
