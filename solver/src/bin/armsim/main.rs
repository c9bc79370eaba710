//! `armsim`: the arm model and Table 3's simulations from the command line.
//! See `docs/armsim.md`. Every error ends the process with a one-line message on
//! stderr (`armsim: ...`) and a non-zero exit code.
//!
//! One file per command: `model.rs`, `run.rs`, `matrix.rs`, `bench.rs`, `simulate.rs`,
//! `oscillate.rs`, `compare.rs`, `fit.rs`, `sweep.rs`; `args.rs` holds the argument groups they share.

mod args;
mod bench;
mod bench_solid;
mod compare;
mod fit;
mod matrix;
mod model;
mod oscillate;
mod run;
mod simulate;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use solver::arm::ArmModel;

use args::{LowerArmArg, RunArgs};
use bench::{cmd_bench, BenchArgs};
use compare::{cmd_compare, CompareArgs};
use fit::{cmd_fit, FitArgs};
use matrix::cmd_matrix;
use model::model_json;
use oscillate::{cmd_oscillate, OscillateArgs};
use run::cmd_run;
use simulate::{cmd_simulate, SimulateArgs};
use sweep::{cmd_sweep, SweepArgs};

#[derive(Parser, Debug)]
#[command(
    name = "armsim",
    version,
    about = "Active human arm model (Östh, Brolin & Happee 2012): the FE arm and Table 3's simulations",
    long_about = "Active human arm model (Östh, Brolin & Happee 2012): an explicit FE right arm with 12 \
                  Hill-type muscles. `armsim model` describes the arm; `armsim run <id>` runs one \
                  simulation of Table 3 into results/sim<id>/; `armsim matrix --sims 1-25` runs many \
                  in parallel and writes results/report.md."
)]
struct Cli {
    /// Arm geometry file to use instead of the bundled solver/data/arm.json.
    #[arg(long, global = true, value_name = "PATH")]
    arm: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a JSON description of the arm model: muscles at 88°, lower-arm mass and
    /// inertia, the elbow joint, M_f, M_e and the balanced co-contraction.
    Model {
        /// The lower arm to describe: `deformable` adds the mesh (`mesh.*`) and gives
        /// the generated forearm's mass properties as the engine assembles them.
        #[arg(long, value_enum, default_value_t = LowerArmArg::Rigid)]
        lower_arm: LowerArmArg,
    },
    /// Run one simulation of Table 3 (1–27, 29–32) or a closed-loop scenario file into
    /// <out>/sim<id>/: timeseries.csv, summary.json, plot.png. Closed-loop
    /// simulations (26–32) load the controller FMU (--fmu) unless --in-process.
    Run {
        /// Simulation number (Table 3 id), or a closed-loop scenario JSON file
        /// (docs/closed-loop.md; written to <out>/<file stem>/).
        #[arg(value_name = "ID|FILE.json")]
        id: String,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Time a closed-loop simulation through the FMU and in-process: real-time factor,
    /// FE steps, and the split of the wall time between FE and controller calls.
    Bench(BenchArgs),
    /// Run several simulations in parallel and write <out>/report.md with figures.
    Matrix {
        /// Simulations to run: a list of ids and ranges, e.g. `1-25` or `1,5-13,20`; the
        /// default is all of Table 3 (26, 27 and 33 run the deformable lower arm, 28
        /// and 34 the contact elbow on it: minutes each, 28 the longest).
        #[arg(long, value_name = "LIST", default_value = "1-34")]
        sims: String,
        /// Worker threads (default: the number of cores).
        #[arg(long, value_name = "N")]
        jobs: Option<usize>,
        /// Do not show a progress bar.
        #[arg(long)]
        quiet: bool,
        /// Continue an interrupted matrix: keep every simulation whose finished
        /// result is in <out>/sim<id>/ (its summary.json, written last, complete
        /// and with the same options) and run only the others.
        #[arg(long)]
        resume: bool,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Simulate an FMI 2.0 co-simulation FMU on its own, like `fmpy simulate`:
    /// inputs from a CSV table, outputs to a CSV file (docs/cosim.md).
    Simulate(SimulateArgs),
    /// Drive a small elbow oscillation about 88° with the muscles off and fit the
    /// drive moment: dynamic stiffness and damping per frequency and lower arm, and
    /// the tissue's share (deformable − rigid). Writes <out>/oscillation.json and
    /// <out>/oscillation_traces.csv.
    Oscillate(OscillateArgs),
    /// Compare the elbow angle of two result folders (e.g. 33 against 32): each run's
    /// peak and final angle, the lag of B behind A and the RMS difference, and an
    /// overlay plot (docs/armsim.md, "armsim compare").
    Compare(CompareArgs),
    /// Identify closed-loop parameters (gains, co-contraction, delay, time constants,
    /// the elbow damper) from a measured elbow-angle trace: Nelder–Mead on the RMS
    /// angle error over a window, with each parameter's uncertainty and whether the
    /// trace determines it. Writes <out>/fit.json, fit.png, iterations.csv
    /// (docs/fit.md).
    Fit(FitArgs),
    /// Run a closed-loop scenario at every point of a grid or a Latin hypercube over
    /// named parameters (the names of `fit`), in parallel: <out>/sweep.csv (one row
    /// per point: its values, peak, final angle, RMS error, or its error) and
    /// sweep.png (docs/sweeps.md).
    Sweep(SweepArgs),
}

fn load_arm(path: Option<&Path>) -> Result<ArmModel, String> {
    match path {
        Some(p) => ArmModel::load(p),
        None => ArmModel::bundled(),
    }
    .map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        // Any FMU on its own: no arm needed.
        Command::Simulate(args) => cmd_simulate(args),
        Command::Compare(args) => cmd_compare(args),
        command => load_arm(cli.arm.as_deref()).and_then(|arm| match command {
            Command::Model { lower_arm } => model_json(&arm, *lower_arm)
                .and_then(|v| serde_json::to_string_pretty(&v).map_err(|e| e.to_string()))
                .map(|s| println!("{s}")),
            Command::Run { id, common } => cmd_run(&arm, id, common),
            Command::Bench(args) => cmd_bench(&arm, args),
            Command::Matrix {
                sims,
                jobs,
                quiet,
                resume,
                common,
            } => cmd_matrix(&arm, sims, *jobs, *quiet, *resume, common),
            Command::Oscillate(args) => cmd_oscillate(&arm, args),
            Command::Fit(args) => cmd_fit(&arm, args),
            Command::Sweep(args) => cmd_sweep(&arm, args),
            Command::Simulate(_) | Command::Compare(_) => unreachable!("handled above"),
        }),
    };
    let code = match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            // One line: the messages of solver::arm and solver::fe have none inside.
            eprintln!("armsim: {}", msg.replace('\n', " "));
            ExitCode::FAILURE
        }
    };
    if solver::cosim::fmi::any_call_abandoned() {
        // A thread is still inside an FMU that did not return (--fmu-timeout).
        // Everything there is to write is written; end now, without the exit
        // handlers, which may wait for that thread (an embedded interpreter's
        // finalizer, a library destructor).
        use std::io::Write;
        let _ = std::io::stdout().flush();
        let _ = std::io::stderr().flush();
        let raw = if code == ExitCode::SUCCESS { 0 } else { 1 };
        // SAFETY: _exit ends the process at once; nothing runs after it.
        unsafe { libc::_exit(raw) };
    }
    code
}
