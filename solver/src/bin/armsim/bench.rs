//! `armsim bench`: times a closed-loop simulation through the FMU and in-process, and
//! splits the FE step by phase.

use solver::arm::ArmModel;
use solver::scenario::{self, ClosedLoopOptions, ClosedLoopScenario, ControllerChoice};

use crate::args::{ArmChoiceArgs, CouplingArgs};
use crate::bench_solid::{cmd_bench_solid, SolidBenchArgs};

#[derive(clap::Args, Debug)]
pub(crate) struct BenchArgs {
    /// The closed-loop simulation to time (26–34; default 32).
    #[arg(value_name = "ID", conflicts_with = "sim")]
    id: Option<u32>,
    /// The same as ID.
    #[arg(long, value_name = "ID")]
    sim: Option<u32>,
    /// Runs per controller; the table shows the median.
    #[arg(long, value_name = "N", default_value_t = 5)]
    repeat: usize,
    /// End time [s] instead of the scenario's duration (a shortened run of the
    /// deformable arm).
    #[arg(long, value_name = "SECONDS")]
    stop: Option<f64>,
    #[command(flatten)]
    arm: ArmChoiceArgs,
    /// Time the in-process controller only (not the FMU).
    #[arg(long)]
    in_process: bool,
    #[command(flatten)]
    coupling: CouplingArgs,
    #[command(flatten)]
    solid: SolidBenchArgs,
}

/// `armsim bench`: a markdown table on stdout (`--solid`: one JSON line).
pub(crate) fn cmd_bench(arm: &ArmModel, args: &BenchArgs) -> Result<(), String> {
    if args.solid.solid {
        return cmd_bench_solid(&args.solid);
    }
    if args.repeat == 0 {
        return Err("--repeat 0: must be at least 1".into());
    }
    if let Some(t) = args.stop {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!("--stop {t}: must be > 0"));
        }
    }
    let macro_step = args.coupling.macro_step()?;
    let fmu_timeout = args.coupling.fmu_timeout()?;
    let id = args.id.or(args.sim).unwrap_or(32);
    let scenario = ClosedLoopScenario::table3(id).map_err(|e| e.to_string())?;
    let (lower_arm, elbow) = (args.arm.lower_arm(), args.arm.elbow());
    let duration = args.stop.unwrap_or(scenario.duration_s);
    println!(
        "simulation {id} ({}, {} lower arm, {} elbow), {duration} s simulated, H = {} ms, median of {} runs\n",
        scenario.load_case,
        lower_arm.unwrap_or(scenario.lower_arm).name(),
        elbow.unwrap_or(scenario.elbow_joint).name(),
        macro_step * 1e3,
        args.repeat
    );
    println!("| controller | wall (s) | real-time factor | FE steps | macro steps | FE (s) | controller calls (s) | output (s) | rest (s) | controller share |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let options = |controller, profile| ClosedLoopOptions {
        controller,
        macro_step,
        stop: args.stop,
        lower_arm,
        elbow,
        profile,
        fmu_timeout,
        ..ClosedLoopOptions::default()
    };
    let run =
        |opts: &ClosedLoopOptions| -> Result<serde_json::Map<String, serde_json::Value>, String> {
            let r = scenario::closed_loop::run(arm, &scenario, opts).map_err(|e| e.to_string())?;
            Ok(r.summary)
        };
    let mut controllers = vec![("in-process", ControllerChoice::InProcess)];
    if !args.in_process {
        controllers.insert(0, ("FMU", ControllerChoice::Fmu(args.coupling.fmu.clone())));
    }
    for (name, choice) in controllers {
        let opts = options(choice, false);
        let mut runs = Vec::new();
        for _ in 0..args.repeat {
            let summary = run(&opts)?;
            let get = |k: &str| summary.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            runs.push([
                get("wall_time_s"),
                get("fe_time_s"),
                get("controller_time_s"),
                get("fe_steps"),
                get("macro_steps"),
                get("output_time_s"),
            ]);
        }
        runs.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let m = runs[runs.len() / 2];
        println!(
            "| {name} | {:.4} | {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.1} % |",
            m[0],
            real_time_factor(duration / m[0]),
            m[3],
            m[4],
            m[1],
            m[2],
            m[5],
            m[0] - m[1] - m[2] - m[5],
            100.0 * m[2] / m[0]
        );
    }
    // One more in-process run with the FE step's phases timed (apart from the runs
    // above: reading the clock per phase costs a few per cent of a rigid-arm step).
    let summary = run(&options(ControllerChoice::InProcess, true))?;
    let profile: solver::fe::StepProfile = summary
        .get("fe_profile")
        .cloned()
        .and_then(|v| serde_json::from_value(v).ok())
        .ok_or("the profiled run gave no fe_profile")?;
    print_step_split(&profile, rayon::current_num_threads());
    Ok(())
}

/// A real-time factor to three significant digits (the deformable arm runs at a few
/// thousandths of real time, the rigid one at tens).
fn real_time_factor(x: f64) -> String {
    if x >= 100.0 {
        format!("{x:.0}")
    } else if x >= 1.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.3e}")
    }
}

/// The FE step's split by phase and the cost per element cycle of each kind.
fn print_step_split(p: &solver::fe::StepProfile, threads: usize) {
    let total = p.total_seconds();
    println!(
        "\nFE step, by phase (one profiled in-process run, {threads} threads): {} force evaluations, {} steps\n",
        p.force_evaluations, p.update.cycles
    );
    println!("| phase | wall (s) | share of FE | element cycles | ns per element cycle |");
    println!("|---|---|---|---|---|");
    let rows = [
        ("hexahedra", &p.solids),
        ("muscles", &p.muscles),
        ("springs and dampers", &p.discretes),
        ("beams", &p.beams),
        ("joints", &p.joints),
        (
            "contacts: search and forces (per contact node)",
            &p.contacts,
        ),
        ("loads", &p.loads),
        ("update: nodes, rigid bodies, checks (per step)", &p.update),
        ("engine output history (per row)", &p.output),
    ];
    for (name, phase) in rows {
        if phase.cycles == 0 {
            continue;
        }
        println!(
            "| {name} | {:.4} | {:.1} % | {} | {:.1} |",
            phase.seconds,
            100.0 * phase.seconds / total.max(1e-300),
            phase.cycles,
            phase.ns_per_cycle()
        );
    }
    let element_cycles = p.solids.cycles + p.muscles.cycles + p.discretes.cycles + p.beams.cycles;
    println!(
        "\nelement cycles per second: {:.3} million (all elements), {:.3} million (hexahedra)",
        element_cycles as f64 / total.max(1e-300) / 1e6,
        p.solids.cycles as f64 / total.max(1e-300) / 1e6
    );
    if p.contacts.cycles > 0 {
        println!(
            "contacts: {:.1} % of the FE step, {:.0} ns per contact node",
            100.0 * p.contacts.seconds / total.max(1e-300),
            p.contacts.ns_per_cycle()
        );
    }
}
