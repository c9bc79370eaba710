//! `armsim compare`: the elbow angle of two result folders side by side, and an
//! overlay plot.

use std::path::{Path, PathBuf};

use solver::report::compare;

#[derive(clap::Args, Debug)]
pub(crate) struct CompareArgs {
    /// Result folder A (`<out>/sim<id>/`, with timeseries.csv).
    a: PathBuf,
    /// Result folder B, sampled at the same times as A.
    b: PathBuf,
    /// Names of A and B in the output, as A,B (default: the folder names).
    #[arg(long, value_name = "A,B")]
    labels: Option<String>,
    /// The overlay plot to write.
    #[arg(long, value_name = "FILE.png", default_value = "overlay.png")]
    out: PathBuf,
    /// Title of the overlay plot.
    #[arg(long)]
    title: Option<String>,
}

pub(crate) fn cmd_compare(args: &CompareArgs) -> Result<(), String> {
    let folder = |p: &Path| {
        p.file_name().map_or(p.display().to_string(), |n| {
            n.to_string_lossy().into_owned()
        })
    };
    let (la, lb) = match &args.labels {
        Some(l) => match l.split_once(',') {
            Some((a, b)) if !a.is_empty() && !b.is_empty() && !b.contains(',') => {
                (a.to_string(), b.to_string())
            }
            _ => return Err(format!("--labels {l:?}: give two names, A,B")),
        },
        None => (folder(&args.a), folder(&args.b)),
    };
    let a = compare::read_run_dir(&args.a, &la).map_err(|e| e.to_string())?;
    let b = compare::read_run_dir(&args.b, &lb).map_err(|e| e.to_string())?;
    let c = compare::compare(&a, &b)?;
    println!(
        "{}",
        compare::ComparisonText {
            a: &a,
            b: &b,
            c: &c
        }
    );
    let title = args
        .title
        .clone()
        .unwrap_or_else(|| format!("{lb} against {la}"));
    compare::write_overlay(&args.out, &title, &a, &b).map_err(|e| e.to_string())?;
    println!("wrote {}", args.out.display());
    Ok(())
}
