//! `armsim simulate`: an FMI 2.0 co-simulation FMU on its own (solver::cosim::simulate;
//! docs/cosim.md).

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub(crate) struct SimulateArgs {
    /// The FMI 2.0 co-simulation FMU (.fmu file).
    fmu: PathBuf,
    /// Stop time [s].
    #[arg(long, value_name = "SECONDS")]
    stop: f64,
    /// Communication step size [s].
    #[arg(long, value_name = "SECONDS")]
    step: f64,
    /// Start time [s] (default: the FMU's DefaultExperiment startTime, else 0).
    #[arg(long, value_name = "SECONDS")]
    start: Option<f64>,
    /// Input table: CSV with a header `time,<input names>`.
    #[arg(long, value_name = "CSV")]
    input: Option<PathBuf>,
    /// Set a parameter or input before initialization (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Output CSV: `time,<outputs>`, one row at the start and after every step.
    #[arg(long, value_name = "CSV")]
    out: PathBuf,
    /// Switch the FMU's debug logging on and print its messages to stderr.
    #[arg(long)]
    log: bool,
    /// Wait at most SECONDS for any one FMI call (fmi2Instantiate included); a
    /// call that does not return stops the run with no output file. Default: no
    /// limit.
    #[arg(long, value_name = "SECONDS")]
    fmu_timeout: Option<f64>,
}

pub(crate) fn cmd_simulate(args: &SimulateArgs) -> Result<(), String> {
    use solver::cosim::{fmi, simulate};
    let call_timeout = crate::args::fmu_timeout(args.fmu_timeout)?;
    let input = args
        .input
        .as_deref()
        .map(simulate::InputTable::read)
        .transpose()
        .map_err(|e| e.to_string())?;
    let fmu = fmi::Fmu::load(&args.fmu).map_err(|e| e.to_string())?;
    let options = simulate::SimulateOptions {
        start: args.start,
        stop: args.stop,
        step: args.step,
        input,
        set: args.set.clone(),
        log: args.log,
        call_timeout,
    };
    let s = simulate::simulate_to_file(&fmu, &options, &args.out).map_err(|e| e.to_string())?;
    eprintln!(
        "armsim simulate: {} from {} to {} s: {} steps, {} rows of {} outputs -> {} ({:.3} s wall, {} warnings)",
        s.model_name,
        s.start,
        s.stop,
        s.steps,
        s.rows,
        s.outputs.len(),
        args.out.display(),
        s.wall_time_s,
        s.warnings
    );
    Ok(())
}
