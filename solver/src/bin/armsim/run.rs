//! `armsim run`: one simulation of Table 3 or a closed-loop scenario file into its
//! result folder.

use std::path::Path;

use solver::arm::ArmModel;
use solver::report;
use solver::scenario::{
    self, ClosedLoopOptions, ClosedLoopScenario, Kind, RunResult, ScenarioError,
};

use crate::args::RunArgs;

/// Fails before running anything if an id does not exist or is not implemented.
pub(crate) fn check_runnable(id: u32) -> Result<(), String> {
    match scenario::lookup(id) {
        None => Err(ScenarioError::NoSuchSimulation { id }.to_string()),
        Some(s) => match s.kind {
            Kind::ClosedLoop { .. } => ClosedLoopScenario::table3(id)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            _ => Ok(()),
        },
    }
}

fn headline(r: &RunResult) -> String {
    let keys = [
        "neutral_angle_deg",
        "passive_stiffness_nm_per_rad",
        "max_flexion_moment_nm",
        "max_extension_moment_nm",
        "moment_at_90_nm",
        "ratio_to_isometric",
        "min_angle_deg",
        "time_of_min_s",
        "peak_angle_deg",
        "time_of_peak_s",
        "final_angle_deg",
        "controller",
        "wall_time_s",
        "steps",
    ];
    let mut parts: Vec<String> = keys
        .iter()
        .filter_map(|k| r.summary.get(*k).map(|v| format!("{k} = {v}")))
        .collect();
    // The closed loop's elbow damper is not in the paper: say so beside the result.
    match r.summary.get("elbow_damper").and_then(|v| v.as_str()) {
        Some("none") => parts.push("no elbow damper".into()),
        Some(label) => parts.push(label.to_string()),
        None => {}
    }
    parts.join(", ")
}

/// A scenario file, parsed and checked against the arm before anything is built:
/// every error names the file and the field (docs/reliability.md).
pub(crate) fn load_scenario(arm: &ArmModel, path: &Path) -> Result<ClosedLoopScenario, String> {
    let sc = ClosedLoopScenario::from_json_file(path).map_err(|e| e.to_string())?;
    sc.validate_on(arm).map_err(|message| {
        ScenarioError::File {
            path: path.to_path_buf(),
            message,
        }
        .to_string()
    })?;
    Ok(sc)
}

pub(crate) fn cmd_run(arm: &ArmModel, id: &str, args: &RunArgs) -> Result<(), String> {
    let (mut r, dir) = match id.parse::<u32>() {
        Ok(id) => {
            check_runnable(id)?;
            let dir = args.out.join(format!("sim{id}"));
            let mut opts = args.options_into(&dir)?;
            opts.progress = true;
            let r = scenario::run(arm, id, &opts).map_err(|e| e.to_string())?;
            (r, dir)
        }
        Err(_) if id.ends_with(".json") => {
            let path = Path::new(id);
            let sc = load_scenario(arm, path)?;
            let stem = path
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
            let dir = args.out.join(stem);
            let opts = args.options_into(&dir)?;
            let cl = ClosedLoopOptions {
                progress: true,
                mesh: opts.mesh.clone(),
                stop: opts
                    .closed_loop
                    .stop
                    .or(Some(sc.duration_s * opts.duration_scale)),
                ..opts.closed_loop.clone()
            };
            let r = scenario::closed_loop::run(arm, &sc, &cl).map_err(|e| e.to_string())?;
            (r, dir)
        }
        Err(_) => {
            return Err(format!(
                "{id:?} is neither a simulation number (1–34) nor a scenario file (.json)"
            ))
        }
    };
    r.summary.insert("run_options".into(), args.record(arm));
    report::write_run_into(&dir, &r).map_err(|e| e.to_string())?;
    let name = match r.summary.get("id") {
        Some(serde_json::Value::Null) => format!("scenario ({})", r.load_case),
        _ => format!("simulation {} ({})", r.id, r.load_case),
    };
    if let Some(why) = &r.stopped {
        return Err(format!(
            "{name} {why}; wrote the history up to there to {} (summary.json: \"complete\": false)",
            dir.display()
        ));
    }
    println!("{name}: {}", headline(&r));
    println!(
        "wrote {} (timeseries.csv, summary.json, plot.png)",
        dir.display()
    );
    Ok(())
}
