//! Output writers of `armsim`: a simulation's `timeseries.csv`, `summary.json` and
//! `plot.png` in `results/sim<id>/`, and the matrix report `results/report.md`.
//!
//! Every file is written **atomically** (`crate::io::atomic`): into a temporary file
//! in the same directory, synced, then renamed over the target. A failure leaves the
//! previous file (or none) — never a half-written one. (Named `report`, since
//! `fe::output` is the engine's history recorder.)

pub mod compare;
pub mod markdown;
pub mod mesh;
pub mod plot;
pub mod read_back;

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

pub use crate::io::csv::Table;
use crate::io::{write_atomic, WriteError};
use crate::scenario::{Kind, RunResult};

/// An output file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: plotting failed: {message}")]
    Plot { path: String, message: String },
    #[error("{path}: {message}")]
    Data { path: String, message: String },
}

impl From<WriteError> for ReportError {
    fn from(e: WriteError) -> ReportError {
        ReportError::Io {
            path: e.path.display().to_string(),
            source: e.source,
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The time series of a run as a table (docs/model.md §7: time, angle, angular velocity,
/// joint moment, each muscle's force, activations).
pub fn timeseries_table(r: &RunResult) -> Table {
    let tr = &r.trace;
    let mut t = Table::default();
    t.push("time_s", tr.time.clone());
    t.push(
        "elbow_angle_deg",
        tr.angle.iter().map(|a| a.to_degrees()).collect(),
    );
    t.push(
        "elbow_angular_velocity_rad_per_s",
        tr.angular_velocity.clone(),
    );
    // The elbow moment is measured two ways, and named for how: in the open-loop
    // runs from the drive's reaction on the lower arm (docs/armsim.md), in the
    // closed loop as the sum of the elbow's element moments (docs/closed-loop.md §5).
    let moment_name = if tr.closed_loop.is_some() {
        "elbow_element_moment_nm"
    } else {
        "drive_reaction_moment_nm"
    };
    t.push(moment_name, tr.moment.clone());
    if tr.closed_loop.is_none() && !tr.element_moment.is_empty() {
        // The open-loop runs' second measure, as the closed loop's moment is made.
        t.push("elbow_element_moment_nm", tr.element_moment.clone());
    }
    if tr.closed_loop.is_none() {
        // The drive's angle at the instant the reaction moment belongs to (one
        // step before the row's time): what the moment–angle loop pairs it with,
        // and what a report made from the files (`read_back`) needs.
        t.push(
            "moment_angle_deg",
            tr.moment_angle.iter().map(|a| a.to_degrees()).collect(),
        );
    }
    t.push("joint_spring_moment_nm", tr.joint_moment.clone());
    // The closed loop's elbow damper is the third part of the elbow moment.
    let damper = tr.closed_loop.as_ref().map(|c| c.damper_moment.clone());
    if let Some(d) = &damper {
        t.push("elbow_damper_moment_nm", d.clone());
    }
    t.push(
        "muscle_moment_nm",
        tr.moment
            .iter()
            .zip(&tr.joint_moment)
            .enumerate()
            .map(|(k, (m, j))| m - j - damper.as_ref().map_or(0.0, |d| d[k]))
            .collect(),
    );
    t.push("flexor_activation", tr.flexor_activation.clone());
    t.push("extensor_activation", tr.extensor_activation.clone());
    for (name, f) in r.muscle_names.iter().zip(&tr.muscle_force) {
        t.push(format!("force_{name}_n"), f.clone());
    }
    for (name, l) in r.muscle_names.iter().zip(&tr.muscle_length) {
        t.push(format!("length_{name}_m"), l.clone());
    }
    if let Some(cl) = &tr.closed_loop {
        t.push("moment_demand_nm", cl.moment_demand.clone());
        t.push("flexor_excitation", cl.flexor_excitation.clone());
        t.push("extensor_excitation", cl.extensor_excitation.clone());
        if let Some(f) = &cl.rig_spring_force {
            t.push("rig_spring_force_n", f.clone());
        }
    }
    for (name, column) in tr.elbow.iter().flat_map(|e| e.columns()) {
        t.push(name.clone(), column.clone());
    }
    t
}

/// Writes the summary object as pretty JSON (atomically).
pub fn write_summary(path: &Path, summary: &Map<String, Value>) -> Result<(), ReportError> {
    let mut text = serde_json::to_string_pretty(summary).map_err(|e| ReportError::Data {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    text.push('\n');
    Ok(write_atomic(path, text.as_bytes())?)
}

/// The main curves of a run, as stacked panels.
pub fn main_plot(r: &RunResult) -> Vec<plot::Plot> {
    let tr = &r.trace;
    let deg: Vec<f64> = tr.angle.iter().map(|a| a.to_degrees()).collect();
    // A scenario file has no Table 3 id (`"id": null`): its load case names it.
    let name = match r.summary.get("id") {
        Some(Value::Null) => r.load_case.clone(),
        _ => format!("sim {}: {}", r.id, r.load_case),
    };
    let title = match r.summary.get("elbow_damper").and_then(Value::as_str) {
        // The closed loop's elbow damper is not in the paper: the plot says so.
        Some("none") => format!("{name} — no elbow damper"),
        Some(label) => format!("{name} — {label}"),
        None => name,
    };
    let over_time =
        |v: &[f64]| -> Vec<(f64, f64)> { tr.time.iter().cloned().zip(v.iter().cloned()).collect() };
    if let Kind::ClosedLoop { .. } = r.kind {
        return vec![
            plot::Plot {
                title,
                x_label: "time [s]".into(),
                y_label: "elbow flexion angle [deg]".into(),
                series: vec![plot::Series::new("elbow angle", over_time(&deg))],
            },
            plot::Plot {
                title: "controller".into(),
                x_label: "time [s]".into(),
                y_label: "activation [-]".into(),
                series: vec![
                    plot::Series::new("flexor activation", over_time(&tr.flexor_activation)),
                    plot::Series::new("extensor activation", over_time(&tr.extensor_activation)),
                ],
            },
        ];
    }
    vec![match r.kind {
        Kind::Passive { .. } | Kind::Isokinetic { .. } => plot::Plot {
            title,
            x_label: "elbow flexion angle [deg]".into(),
            y_label: "elbow moment [N m] (flexion +)".into(),
            series: vec![
                plot::Series::new(
                    "elbow moment",
                    deg.iter().cloned().zip(tr.moment.iter().cloned()).collect(),
                ),
                plot::Series::new(
                    "joint spring",
                    deg.iter()
                        .cloned()
                        .zip(tr.joint_moment.iter().cloned())
                        .collect(),
                ),
            ],
        },
        _ => plot::Plot {
            title,
            x_label: "time [s]".into(),
            y_label: "elbow moment [N m] (flexion +)".into(),
            series: vec![
                plot::Series::new(
                    "elbow moment",
                    tr.time
                        .iter()
                        .cloned()
                        .zip(tr.moment.iter().cloned())
                        .collect(),
                ),
                plot::Series::new(
                    "flexor activation x 10",
                    tr.time
                        .iter()
                        .cloned()
                        .zip(tr.flexor_activation.iter().map(|a| 10.0 * a))
                        .collect(),
                ),
                plot::Series::new(
                    "extensor activation x -10",
                    tr.time
                        .iter()
                        .cloned()
                        .zip(tr.extensor_activation.iter().map(|a| -10.0 * a))
                        .collect(),
                ),
            ],
        },
    }]
}

/// Writes `timeseries.csv`, `summary.json` and `plot.png` of a run into
/// `<out>/sim<id>/` (created if needed); returns that directory.
pub fn write_run(out: &Path, r: &RunResult) -> Result<PathBuf, ReportError> {
    let dir = out.join(format!("sim{}", r.id));
    write_run_into(&dir, r)?;
    Ok(dir)
}

/// The file that seals a run's folder: written last, removed before anything
/// else of a new run is written there. Where it is, the folder's other files are
/// the same run's, whole; where it is not, the folder holds no finished result
/// (what is there is whole, each file being written atomically, but may be of two
/// runs). `armsim matrix --resume` keeps a run whose seal is there and matches.
pub const SEAL: &str = "summary.json";

/// Prepares `dir` for a new run's files: creates it, removes the temporary files
/// that killed runs left in it and in its `mesh/` folder
/// ([`crate::io::remove_stale_temporaries`]), and breaks the seal of the run that
/// was there ([`SEAL`]). Called before the first file of the run is written (the
/// mesh files, written during the run, or else the three files at its end), so a
/// run killed before its seal leaves a folder that says it is unfinished.
pub fn begin_run_dir(dir: &Path) -> Result<(), ReportError> {
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    crate::io::remove_stale_temporaries(dir)?;
    crate::io::remove_stale_temporaries(dir.join("mesh"))?;
    let seal = dir.join(SEAL);
    match fs::remove_file(&seal) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io_err(&seal)(e)),
        _ => Ok(()),
    }
}

/// Writes the three files of a run into `dir` (created if needed): the seal,
/// `summary.json`, last, after [`begin_run_dir`].
pub fn write_run_into(dir: &Path, r: &RunResult) -> Result<(), ReportError> {
    begin_run_dir(dir)?;
    timeseries_table(r).save_csv(dir.join("timeseries.csv"))?;
    plot::write_png_panels(&dir.join("plot.png"), &main_plot(r))?;
    write_summary(&dir.join(SEAL), &r.summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("armsim-report-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn summary_is_pretty_json_that_parses_back() {
        let d = tmpdir("summary");
        let mut m = Map::new();
        m.insert("steps".into(), serde_json::json!(57600));
        m.insert("wall_time_s".into(), serde_json::json!(0.25));
        let p = d.join("summary.json");
        write_summary(&p, &m).unwrap();
        let back: Map<String, Value> =
            serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap();
        assert_eq!(back, m);
        let _ = fs::remove_dir_all(&d);
    }
}
