//! `armsim sweep`: a study's points run in parallel into `sweep.csv` and `sweep.png`
//! (docs/sweeps.md). The parsing of the arguments and the progress bar; the study
//! and its runs are `solver::sweep`.

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};

use solver::arm::ArmModel;
use solver::sweep::{self, output, Study};

#[derive(clap::Args, Debug)]
pub(crate) struct SweepArgs {
    /// The study file (docs/sweeps.md): the base scenario, the run options and a
    /// grid or a Latin hypercube over named parameters.
    #[arg(value_name = "STUDY.json")]
    study: PathBuf,
    /// Output directory: sweep.csv, sweep.png.
    #[arg(long, value_name = "DIR", required_unless_present = "count")]
    out: Option<PathBuf>,
    /// Run only these points (0-based indices and ranges, e.g. `3` or `0-3,7`):
    /// sweep.csv then holds their rows only (what scripts/sweep_ray.py gathers).
    #[arg(long, value_name = "LIST")]
    points: Option<String>,
    /// Print the number of points of the study and exit.
    #[arg(long, conflicts_with_all = ["out", "points"])]
    count: bool,
    /// Worker threads (default: the number of cores).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `3`, `0-3,7` into indices (in order, without repeats), each below `n`.
fn parse_points(spec: &str, n: usize) -> Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for part in spec.split(',').map(str::trim) {
        let bad = || format!("--points {spec:?}: {part:?} is not an index or a range like 0-3");
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b.trim().parse().map_err(|_| bad())?;
        if a > b {
            return Err(format!("--points {spec:?}: range {part:?} is empty"));
        }
        if b >= n {
            return Err(format!(
                "--points {spec:?}: the study has {n} points (0–{})",
                n - 1
            ));
        }
        for k in a..=b {
            if !out.contains(&k) {
                out.push(k);
            }
        }
    }
    Ok(out)
}

pub(crate) fn cmd_sweep(arm: &ArmModel, args: &SweepArgs) -> Result<(), String> {
    let study = Study::from_file(&args.study)?;
    let n = study.points.len();
    if args.count {
        println!("{n}");
        return Ok(());
    }
    let out = args
        .out
        .as_ref()
        .expect("clap requires --out without --count");
    let which = match &args.points {
        Some(spec) => parse_points(spec, n)?,
        None => (0..n).collect(),
    };
    if args.jobs == Some(0) {
        return Err("--jobs 0: must be at least 1".into());
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    solver::io::atomic::remove_stale_temporaries(out).map_err(|e| e.to_string())?;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(which.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} points {msg}")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    let on_done = |r: &sweep::PointResult| {
        if let Some(e) = &r.error {
            bar.println(format!("armsim sweep: point {}: {e}", r.point));
        }
        bar.inc(1);
    };
    let threads = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, which.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    let started = std::time::Instant::now();
    let rows = pool.install(|| sweep::run_points(arm, &study, &which, &on_done));
    bar.finish_and_clear();
    output::save_csv(out, &study, &rows)?;
    let plots = output::save_plot(out, &study, &rows)?;
    let failed = rows.iter().filter(|r| !r.complete).count();
    println!(
        "{}: {} points in {:.2} s on {threads} thread(s), {failed} failed; wrote {} ({})",
        study.scenario_name,
        rows.len(),
        started.elapsed().as_secs_f64(),
        out.display(),
        std::iter::once("sweep.csv")
            .chain(plots)
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
