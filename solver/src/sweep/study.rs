//! The study file of `armsim sweep` (docs/sweeps.md §1): read with the failing
//! field's path in every error (`crate::io::json`), then checked field by field, so
//! a mistake is reported as `study.json: grid[1].values[2]: …` before any run.
//!
//! Relative paths in it (a scenario file, an FMU) are taken from the study file's
//! folder, so a study means the same wherever it is run from, e.g. in the working
//! directory Ray unpacks on a worker node.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::Value;

use super::design;
use crate::cosim::plant::Integrator;
use crate::scenario::closed_loop::{ClosedLoopOptions, ControllerChoice, DIVERGENCE_DEG};
use crate::scenario::parameters::{self, Parameter};
use crate::scenario::ClosedLoopScenario;

/// More points than this is a typo (a grid of 10 values on 6 axes), not a study:
/// at 0.1–0.3 s a rigid-arm run it would be days of computing.
pub const MAX_POINTS: usize = 100_000;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    /// A Table 3 id (26–34), a scenario file's path, or a scenario object.
    scenario: Value,
    #[serde(default)]
    grid: Option<Vec<GridAxis>>,
    #[serde(default)]
    latin_hypercube: Option<LatinHypercube>,
    /// End time [s] instead of the scenario's duration.
    #[serde(default)]
    stop_s: Option<f64>,
    #[serde(default)]
    controller: ControllerSpec,
    /// `armsim run`'s `--max-deviation` (20°); 0 = no divergence check.
    #[serde(default = "default_max_deviation")]
    max_deviation_deg: f64,
    #[serde(default = "default_dt")]
    dt_s: f64,
    #[serde(default = "default_macro_step")]
    macro_step_s: f64,
    /// `armsim run`'s `--integrator`: `"fe"` (default) or `"reduced"`.
    #[serde(default)]
    integrator: IntegratorSpec,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
enum IntegratorSpec {
    #[default]
    Fe,
    Reduced,
}

fn default_max_deviation() -> f64 {
    DIVERGENCE_DEG
}
// `armsim run`'s defaults (--dt, --macro-step), so a point is the run it would make.
fn default_dt() -> f64 {
    1e-4
}
fn default_macro_step() -> f64 {
    1e-3
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GridAxis {
    name: String,
    values: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LatinHypercube {
    samples: usize,
    seed: u64,
    parameters: Vec<LhsAxis>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LhsAxis {
    name: String,
    range: [f64; 2],
}

/// `"in-process"` or `{"fmu": "path"}`.
#[derive(Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
enum ControllerSpec {
    #[default]
    InProcess,
    Fmu(PathBuf),
}

/// How the points were made (the plot draws a grid as lines, a hypercube as dots).
#[derive(Clone, Debug, PartialEq)]
pub enum Design {
    /// One list of values per parameter.
    Grid(Vec<Vec<f64>>),
    LatinHypercube {
        samples: usize,
        seed: u64,
        ranges: Vec<(f64, f64)>,
    },
}

/// A checked study: the base scenario, how each point is run, and the points.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study file (for messages).
    pub path: PathBuf,
    pub scenario: ClosedLoopScenario,
    /// "simulation 32" or the scenario file's path, "inline scenario".
    pub scenario_name: String,
    pub options: ClosedLoopOptions,
    pub parameters: Vec<Parameter>,
    pub design: Design,
    /// One value per parameter, in point order.
    pub points: Vec<Vec<f64>>,
}

impl Study {
    /// Reads and checks `path`; every error names the file and the field.
    pub fn from_file(path: &Path) -> Result<Study, String> {
        let at = |m: String| format!("{}: {m}", path.display());
        let bytes = crate::io::json::read_bytes(path).map_err(at)?;
        let file: StudyFile = crate::io::json::from_slice(&bytes).map_err(|e| at(e.to_string()))?;
        let folder = path.parent().unwrap_or(Path::new(""));
        Study::check(path, folder, file).map_err(at)
    }

    fn check(path: &Path, folder: &Path, f: StudyFile) -> Result<Study, String> {
        let (scenario, scenario_name) = base_scenario(folder, &f.scenario)?;
        let (parameters, design, points) = match (f.grid, f.latin_hypercube) {
            (Some(_), Some(_)) => {
                return Err("give one design, grid or latin_hypercube, not both".into())
            }
            (None, None) => return Err("no design: give grid or latin_hypercube".into()),
            (Some(axes), None) => {
                let mut names = Vec::new();
                let mut values = Vec::new();
                for (j, a) in axes.iter().enumerate() {
                    names.push((format!("grid[{j}]"), a.name.as_str()));
                    if a.values.is_empty() {
                        return Err(format!("grid[{j}].values: no values"));
                    }
                    values.push(a.values.clone());
                }
                let params = lookup_all(&names, &scenario)?;
                for (j, (p, vs)) in params.iter().zip(&values).enumerate() {
                    for (i, &v) in vs.iter().enumerate() {
                        p.check_value(v)
                            .map_err(|e| format!("grid[{j}].values[{i}]: {e}"))?;
                    }
                }
                let count = values
                    .iter()
                    .try_fold(1usize, |n, v| n.checked_mul(v.len()))
                    .filter(|&n| n <= MAX_POINTS)
                    .ok_or_else(|| format!("grid: more than {MAX_POINTS} points"))?;
                let points = design::grid(&values);
                debug_assert_eq!(points.len(), count);
                (params, Design::Grid(values), points)
            }
            (None, Some(lhs)) => {
                if lhs.samples == 0 || lhs.samples > MAX_POINTS {
                    return Err(format!(
                        "latin_hypercube.samples: {} must be in 1..={MAX_POINTS}",
                        lhs.samples
                    ));
                }
                let names: Vec<(String, &str)> = lhs
                    .parameters
                    .iter()
                    .enumerate()
                    .map(|(j, a)| (format!("latin_hypercube.parameters[{j}]"), a.name.as_str()))
                    .collect();
                if names.is_empty() {
                    return Err("latin_hypercube.parameters: none".into());
                }
                let params = lookup_all(&names, &scenario)?;
                let ranges: Vec<(f64, f64)> = lhs
                    .parameters
                    .iter()
                    .map(|a| (a.range[0], a.range[1]))
                    .collect();
                for (j, (p, &(lo, hi))) in params.iter().zip(&ranges).enumerate() {
                    p.check_bounds(lo, hi)
                        .map_err(|e| format!("latin_hypercube.parameters[{j}].range: {e}"))?;
                }
                let points = design::latin_hypercube(&ranges, lhs.samples, lhs.seed);
                let design = Design::LatinHypercube {
                    samples: lhs.samples,
                    seed: lhs.seed,
                    ranges,
                };
                (params, design, points)
            }
        };
        if let Some(t) = f.stop_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("stop_s: {t} must be > 0"));
            }
        }
        if !(f.max_deviation_deg.is_finite() && f.max_deviation_deg >= 0.0) {
            return Err(format!(
                "max_deviation_deg: {} must be >= 0",
                f.max_deviation_deg
            ));
        }
        if !(f.dt_s.is_finite() && f.dt_s > 0.0 && f.dt_s <= 1e-3) {
            return Err(format!("dt_s: {} must be in (0, 1e-3] s", f.dt_s));
        }
        if !(f.macro_step_s.is_finite() && f.macro_step_s > 0.0) {
            return Err(format!("macro_step_s: {} must be > 0", f.macro_step_s));
        }
        let controller = match f.controller {
            ControllerSpec::InProcess => ControllerChoice::InProcess,
            ControllerSpec::Fmu(p) => ControllerChoice::Fmu(folder.join(p)),
        };
        let options = ClosedLoopOptions {
            controller,
            macro_step: f.macro_step_s,
            fe_dt: f.dt_s,
            max_deviation_deg: (f.max_deviation_deg > 0.0).then_some(f.max_deviation_deg),
            stop: Some(f.stop_s.unwrap_or(scenario.duration_s)),
            integrator: match f.integrator {
                IntegratorSpec::Fe => Integrator::Fe,
                IntegratorSpec::Reduced => Integrator::Reduced,
            },
            ..ClosedLoopOptions::default()
        };
        Ok(Study {
            path: path.to_path_buf(),
            scenario,
            scenario_name,
            options,
            parameters,
            design,
            points,
        })
    }
}

/// The parameters of `names` ((field, name) pairs), each known, given once, and
/// meaningful for the scenario.
fn lookup_all(names: &[(String, &str)], s: &ClosedLoopScenario) -> Result<Vec<Parameter>, String> {
    let mut out: Vec<Parameter> = Vec::new();
    for (field, name) in names {
        let p = parameters::lookup(name).map_err(|e| format!("{field}.name: {e}"))?;
        if out.iter().any(|q| q.name == p.name) {
            return Err(format!("{field}.name: {name} is given twice"));
        }
        p.check_applies(s)
            .map_err(|e| format!("{field}.name: {e}"))?;
        out.push(p);
    }
    Ok(out)
}

/// The base scenario of `"scenario"`: an id, a path (from the study's folder) or
/// an object.
fn base_scenario(folder: &Path, v: &Value) -> Result<(ClosedLoopScenario, String), String> {
    let closed_loop = "a sweep needs a closed-loop scenario: 26–34, a scenario file or object";
    match v {
        Value::Number(n) => {
            let id = n
                .as_u64()
                .and_then(|id| u32::try_from(id).ok())
                .ok_or_else(|| format!("scenario: {n} is not a Table 3 id"))?;
            let s = ClosedLoopScenario::table3(id)
                .map_err(|e| format!("scenario: {e} ({closed_loop})"))?;
            Ok((s, format!("simulation {id}")))
        }
        Value::String(p) => {
            let path = folder.join(p);
            // The scenario file's own errors name that file and its field.
            let s =
                ClosedLoopScenario::from_json_file(&path).map_err(|e| format!("scenario: {e}"))?;
            Ok((s, p.clone()))
        }
        Value::Object(_) => {
            let s: ClosedLoopScenario = serde_path_to_error::deserialize(v).map_err(|e| {
                let field = match e.path().to_string() {
                    top if top == "." => "scenario".to_string(),
                    path => format!("scenario.{path}"),
                };
                format!("{field}: {}", e.into_inner())
            })?;
            s.validate().map_err(|e| format!("scenario.{e}"))?;
            Ok((s, "inline scenario".into()))
        }
        _ => Err(format!("scenario: {closed_loop}, not {v}")),
    }
}
