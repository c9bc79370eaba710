//! The files of a fit, each written atomically (`crate::io`): `fit.json` (the
//! parameters, the RMS error, the counts, the uncertainty), `fit.png` (the trace and
//! the fitted response overlaid, the residual below, in the style of every armsim
//! plot: `report::plot`) and `iterations.csv` (one row per simulation).

use std::path::Path;

use serde_json::{json, Map, Value};

use super::uncertainty::IDENTIFIABLE_RELATIVE_SD;
use super::FitResult;
use crate::io::csv::{CsvWriter, Field};
use crate::io::{write_atomic, AtomicFile, WriteError};
use crate::report::plot::{self, Plot, Series};

/// What the fit was of, for `fit.json` and the plot's title.
#[derive(Clone, Debug, PartialEq)]
pub struct FitContext {
    /// "simulation 32" or the scenario file.
    pub scenario: String,
    /// The trace file.
    pub trace: String,
    /// The controller that closed the loop ("in-process", "fmu <path>").
    pub controller: String,
}

/// A JSON number, or null for a non-finite value (JSON has none).
fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The content of `fit.json`.
pub fn fit_json(r: &FitResult, ctx: &FitContext) -> Value {
    let mut params = Map::new();
    let mut parameters = Map::new();
    for (i, b) in r.bounds.iter().enumerate() {
        let name = b.param.name.to_string();
        let u = &r.uncertainty.parameters[i];
        params.insert(name.clone(), num(r.x[i]));
        parameters.insert(
            name,
            json!({
                "value": num(r.x[i]),
                "unit": b.param.unit,
                "sd": u.sd.map_or(Value::Null, num),
                "relative_sd": u.relative_sd.map_or(Value::Null, num),
                "identifiable": u.identifiable,
                "curvature_deg2": num(u.curvature),
                "difference_step": num(u.step),
                "bounds": [b.lo, b.hi],
                "start": num(r.start[i]),
            }),
        );
    }
    let names: Vec<&str> = r.bounds.iter().map(|b| b.param.name).collect();
    let (t0, t1) = (
        r.measured.time[0],
        *r.measured.time.last().expect("a window has samples"),
    );
    json!({
        "scenario": ctx.scenario,
        "trace": ctx.trace,
        "controller": ctx.controller,
        "params": params,
        "parameters": parameters,
        "rms_deg": num(r.rms_deg),
        "evaluations": r.evaluations,
        "uncertainty_evaluations": r.uncertainty_evaluations,
        "iterations": r.iterations,
        "converged": r.converged,
        "termination": r.termination,
        "window_s": [t0, t1],
        "samples": r.measured.time.len(),
        "residual_sd_deg": num(r.uncertainty.sigma_deg),
        "correlation": r.uncertainty.correlation.as_ref().map_or(Value::Null, |c| json!({
            "names": names,
            "matrix": c.iter().map(|row| row.iter().map(|&v| num(v)).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })),
        "uncertainty_method": "Gauss-Newton: cov = s^2 (J^T J)^-1, J = d(residuals)/d(params) \
                               by finite differences, s^2 = sum of squares / (samples - parameters)",
        "identifiable_criterion": format!(
            "sd / max(|value|, 0.05 * (upper - lower bound)) <= {IDENTIFIABLE_RELATIVE_SD}"
        ),
        "optimizer": {
            "method": "Nelder-Mead (argmin 0.11)",
            "bounds": "reflecting transform: x = lo + (hi - lo) * fold(u), fold the triangle wave onto [0, 1]",
            "max_iterations": r.settings.max_iterations,
            "tolerance_deg": r.settings.tolerance_deg,
            "initial_step": r.settings.initial_step,
        },
        "wall_time_s": (r.wall_time_s * 1000.0).round() / 1000.0,
    })
}

/// `iterations.csv`: evaluation, phase, one column per parameter, rms_deg, failure.
pub fn write_iterations(path: &Path, r: &FitResult) -> Result<(), WriteError> {
    let mut names = vec!["evaluation".to_string(), "phase".to_string()];
    names.extend(r.bounds.iter().map(|b| b.param.name.to_string()));
    names.extend(["rms_deg".to_string(), "failure".to_string()]);
    let mut file = AtomicFile::create(path)?;
    let at = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    let mut csv = CsvWriter::new(&mut file, &names).map_err(at)?;
    for e in &r.log {
        let mut fields = vec![Field::Integer(e.index as i64), Field::Text(e.phase.name())];
        fields.extend(e.x.iter().map(|&v| Field::Real(v)));
        fields.push(Field::Real(e.rms_deg));
        fields.push(Field::Text(e.failure.as_deref().unwrap_or("")));
        csv.write_fields(fields).map_err(at)?;
    }
    csv.finish().map_err(at)?;
    file.commit()
}

/// The two panels of `fit.png`.
pub fn fit_plot(r: &FitResult, ctx: &FitContext) -> Vec<Plot> {
    let fitted = r
        .bounds
        .iter()
        .zip(&r.x)
        .map(|(b, v)| format!("{} = {v:.4}", b.param.name))
        .collect::<Vec<_>>()
        .join(", ");
    let measured = Series::new(
        "trace",
        r.measured
            .time
            .iter()
            .zip(&r.measured.angle_deg)
            .map(|(&t, &a)| (t, a))
            .collect(),
    )
    .thin();
    let (t0, t1) = (r.measured.time[0], *r.measured.time.last().unwrap_or(&0.0));
    let response = Series::new(
        format!("fit: {fitted}"),
        r.response
            .time
            .iter()
            .zip(&r.response.angle_deg)
            .filter(|(t, _)| (t0..=t1).contains(*t))
            .map(|(&t, &a)| (t, a))
            .collect(),
    );
    let residual = Series::new(
        "fit − trace",
        r.measured
            .time
            .iter()
            .zip(&r.residuals)
            .map(|(&t, &e)| (t, e))
            .collect(),
    )
    .thin();
    vec![
        Plot {
            // The trace's file name: a long path would not fit the title.
            title: format!(
                "{}: fit to {} (rms {:.4}°)",
                ctx.scenario,
                Path::new(&ctx.trace)
                    .file_name()
                    .map_or(ctx.trace.clone(), |f| f.to_string_lossy().into_owned()),
                r.rms_deg
            ),
            x_label: "time [s]".into(),
            y_label: "elbow flexion angle [deg]".into(),
            series: vec![measured, response],
        },
        Plot {
            title: "residual".into(),
            x_label: "time [s]".into(),
            y_label: "fit − trace [deg]".into(),
            series: vec![residual],
        },
    ]
}

/// Writes `fit.json`, `fit.png` and `iterations.csv` into `dir` (created if needed).
pub fn write_fit(dir: &Path, r: &FitResult, ctx: &FitContext) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let text = serde_json::to_string_pretty(&fit_json(r, ctx)).map_err(|e| e.to_string())?;
    write_atomic(dir.join("fit.json"), format!("{text}\n").as_bytes())
        .map_err(|e| e.to_string())?;
    write_iterations(&dir.join("iterations.csv"), r).map_err(|e| e.to_string())?;
    plot::write_png_panels(&dir.join("fit.png"), &fit_plot(r, ctx)).map_err(|e| e.to_string())
}
