//! `armsim fit`: identify closed-loop parameters from a measured elbow-angle trace
//! (docs/fit.md). The parsing and checks of the arguments; the fit is
//! `solver::fit`.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

use solver::arm::ArmModel;
use solver::fit::output::{self, FitContext};
use solver::fit::{self, Bounded, FitSettings, Problem, Trace};
use solver::scenario::{ClosedLoopOptions, ClosedLoopScenario, ControllerChoice};

use crate::args::{ArmChoiceArgs, CouplingArgs};

#[derive(clap::Args, Debug)]
pub(crate) struct FitArgs {
    /// The closed-loop scenario: a Table 3 id (26–34) or a scenario JSON file.
    #[arg(value_name = "ID|FILE.json")]
    scenario: String,
    /// The measured trace: a CSV with `time_s` and `elbow_angle_deg` columns (a
    /// `timeseries.csv` of `armsim run` is one), times from the run's t = 0.
    #[arg(long, value_name = "FILE.csv")]
    trace: PathBuf,
    /// The parameters to fit, e.g. `kp,kd`: kp, ki, kd, extensor_cocontraction,
    /// elbow_damping, pulse_peak_n, pulse_duration_s, t_de, t_f, t_ne, t_naa, t_nad.
    #[arg(long, value_name = "NAMES")]
    params: String,
    /// Bounds instead of the defaults (docs/fit.md), e.g. `kp=0:60,kd=0:10`.
    #[arg(long, value_name = "NAME=LO:HI,...")]
    bounds: Option<String>,
    /// Where the simplex starts, e.g. `kp=10,kd=2` (default: the middle of the bounds).
    #[arg(long, value_name = "NAME=VALUE,...")]
    start: Option<String>,
    /// The part of the trace to fit [s] (default: all of it); the runs end at T1.
    #[arg(long, value_name = "T0:T1")]
    window: Option<String>,
    /// Output directory: fit.json, fit.png, iterations.csv.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Nelder–Mead iterations at most.
    #[arg(long, value_name = "N", default_value_t = FitSettings::default().max_iterations)]
    max_iterations: u64,
    /// Converged when the RMS errors of the simplex's vertices agree within this
    /// standard deviation [deg].
    #[arg(long, value_name = "DEG", default_value_t = FitSettings::default().tolerance_deg)]
    tolerance: f64,
    /// Upper bound of the FE step [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 1e-4)]
    dt: f64,
    #[command(flatten)]
    coupling: CouplingArgs,
    /// Link the controller crate directly instead of loading the FMU.
    #[arg(long, conflicts_with = "fmu")]
    in_process: bool,
    #[command(flatten)]
    arm: ArmChoiceArgs,
    /// Linear elbow damping [N m s/rad] instead of the scenario's (unless fitted).
    #[arg(long, value_name = "NMS_PER_RAD")]
    elbow_damping: Option<f64>,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `a:b` as two numbers.
fn parse_range(text: &str, what: &str) -> Result<(f64, f64), String> {
    let bad = || format!("{what} {text:?}: expected LO:HI (two numbers)");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let a = a.trim().parse::<f64>().map_err(|_| bad())?;
    let b = b.trim().parse::<f64>().map_err(|_| bad())?;
    Ok((a, b))
}

/// `name=value,...` into (name, value text) pairs; each name must be fitted.
fn parse_assignments<'t>(
    text: &'t str,
    option: &str,
    fitted: &[&str],
) -> Result<Vec<(&'t str, &'t str)>, String> {
    text.split(',')
        .map(|item| {
            let (name, value) = item
                .split_once('=')
                .ok_or_else(|| format!("{option} {item:?}: expected NAME=VALUE (e.g. kp=0:60)"))?;
            let name = name.trim();
            fit::lookup(name).map_err(|e| format!("{option}: {e}"))?;
            if !fitted.contains(&name) {
                return Err(format!(
                    "{option}: {name} is not among the fitted --params ({})",
                    fitted.join(",")
                ));
            }
            Ok((name, value.trim()))
        })
        .collect()
}

/// The parameters, their bounds and the start, checked.
fn parameters(args: &FitArgs) -> Result<(Vec<Bounded>, Option<Vec<f64>>), String> {
    let names: Vec<&str> = args.params.split(',').map(str::trim).collect();
    let mut bounds = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if names[..k].contains(name) {
            return Err(format!("--params: {name} is given twice"));
        }
        let param = fit::lookup(name).map_err(|e| format!("--params: {e}"))?;
        let (lo, hi) = param.default_bounds;
        bounds.push(Bounded { param, lo, hi });
    }
    if let Some(text) = &args.bounds {
        for (name, value) in parse_assignments(text, "--bounds", &names)? {
            let (lo, hi) = parse_range(value, &format!("--bounds {name}="))?;
            let b = bounds
                .iter_mut()
                .find(|b| b.param.name == name)
                .expect("a fitted name");
            b.param
                .check_bounds(lo, hi)
                .map_err(|e| format!("--bounds {e}"))?;
            (b.lo, b.hi) = (lo, hi);
        }
    }
    let start = match &args.start {
        None => None,
        Some(text) => {
            let mut x: Vec<f64> = bounds.iter().map(|b| 0.5 * (b.lo + b.hi)).collect();
            for (name, value) in parse_assignments(text, "--start", &names)? {
                let v: f64 = value
                    .parse()
                    .map_err(|_| format!("--start {name}={value}: not a number"))?;
                let i = bounds.iter().position(|b| b.param.name == name).unwrap();
                if !(bounds[i].lo..=bounds[i].hi).contains(&v) {
                    return Err(format!(
                        "--start {name}={v}: outside its bounds {}:{}",
                        bounds[i].lo, bounds[i].hi
                    ));
                }
                x[i] = v;
            }
            Some(x)
        }
    };
    Ok((bounds, start))
}

/// The scenario and a name for it.
fn scenario(text: &str) -> Result<(ClosedLoopScenario, String), String> {
    match text.parse::<u32>() {
        Ok(id) => {
            let s = ClosedLoopScenario::table3(id).map_err(|e| {
                format!("{e} (armsim fit needs a closed-loop scenario: 26–34 or a scenario file)")
            })?;
            Ok((s, format!("simulation {id}")))
        }
        Err(_) if text.ends_with(".json") => {
            let s =
                ClosedLoopScenario::from_json_file(Path::new(text)).map_err(|e| e.to_string())?;
            Ok((s, text.to_string()))
        }
        Err(_) => Err(format!(
            "{text:?} is neither a simulation number (26–34) nor a scenario file (.json)"
        )),
    }
}

pub(crate) fn cmd_fit(arm: &ArmModel, args: &FitArgs) -> Result<(), String> {
    let (bounds, start) = parameters(args)?;
    let (mut sc, scenario_name) = scenario(&args.scenario)?;
    for b in &bounds {
        b.param
            .check_applies(&sc)
            .map_err(|e| format!("--params: {e}"))?;
    }
    if !(args.dt.is_finite() && args.dt > 0.0 && args.dt <= 1e-3) {
        return Err(format!("--dt {}: must be in (0, 1e-3] s", args.dt));
    }
    if !(args.tolerance.is_finite() && args.tolerance >= 0.0) {
        return Err(format!("--tolerance {}: must be >= 0", args.tolerance));
    }
    if let Some(d) = args.elbow_damping {
        if !(d.is_finite() && d >= 0.0) {
            return Err(format!("--elbow-damping {d}: must be >= 0"));
        }
        sc.elbow_damping_nms_per_rad = d;
    }
    let trace = Trace::read_csv(&args.trace)?;
    let window = args
        .window
        .as_deref()
        .map(|w| parse_range(w, "--window"))
        .transpose()?;
    let measured = trace.window(window, bounds.len())?;
    let t_end = *measured.time.last().expect("a window has samples");
    let options = ClosedLoopOptions {
        controller: if args.in_process {
            ControllerChoice::InProcess
        } else {
            ControllerChoice::Fmu(args.coupling.fmu.clone())
        },
        macro_step: args.coupling.macro_step()?,
        fe_dt: args.dt,
        // Nothing after the window's last sample counts: the runs end there.
        stop: Some(t_end),
        lower_arm: args.arm.lower_arm(),
        elbow: args.arm.elbow(),
        ..ClosedLoopOptions::default()
    };
    let controller = match &options.controller {
        ControllerChoice::InProcess => "in-process".to_string(),
        ControllerChoice::Fmu(p) => format!("fmu {}", p.display()),
    };
    let start = start.unwrap_or_else(|| bounds.iter().map(|b| 0.5 * (b.lo + b.hi)).collect());
    let problem = Problem {
        arm,
        scenario: sc,
        options,
        bounds,
        measured,
    };
    let settings = FitSettings {
        max_iterations: args.max_iterations,
        tolerance_deg: args.tolerance,
        ..FitSettings::default()
    };
    // A bar of the simulations run, with the best RMS so far; hidden when stderr is
    // not a terminal. The count is open-ended (Nelder–Mead's is not known ahead).
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} fit: {pos} runs, {elapsed} {msg}")
            .expect("a valid template"),
    );
    let best = std::sync::Mutex::new(f64::INFINITY);
    let on_evaluation = |e: &fit::Evaluation| {
        let mut b = best.lock().expect("no panic while held");
        *b = b.min(e.rms_deg);
        bar.inc(1);
        bar.set_message(format!("best rms {:.5}° ({})", *b, e.phase.name()));
    };
    let r = fit::fit(&problem, &start, &settings, &on_evaluation)?;
    bar.finish_and_clear();
    let ctx = FitContext {
        scenario: scenario_name,
        trace: args.trace.display().to_string(),
        controller,
    };
    output::write_fit(&args.out, &r, &ctx)?;
    let values = r
        .bounds
        .iter()
        .zip(&r.x)
        .zip(&r.uncertainty.parameters)
        .map(|((b, v), u)| {
            let sd = u.sd.map_or("sd unknown".into(), |s| format!("± {s:.4}"));
            let flag = if u.identifiable {
                ""
            } else {
                " (not identifiable)"
            };
            format!("{} = {v:.5} {sd}{flag}", b.param.name)
        })
        .collect::<Vec<_>>()
        .join(", ");
    println!(
        "{}: {values}; rms {:.5}°, {} runs + {} for the uncertainty, {}",
        ctx.scenario,
        r.rms_deg,
        r.evaluations,
        r.uncertainty_evaluations,
        if r.converged {
            "converged".to_string()
        } else {
            format!("not converged: {}", r.termination)
        }
    );
    println!(
        "wrote {} (fit.json, fit.png, iterations.csv)",
        args.out.display()
    );
    Ok(())
}
