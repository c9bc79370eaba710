//! `armsim matrix`: several simulations in parallel, and the report with figures.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use std::path::Path;

use serde_json::Value;

use solver::arm::ArmModel;
use solver::report::{self, read_back};
use solver::scenario::{self, RunResult};

use crate::args::RunArgs;
use crate::run::check_runnable;

/// Parses `1-25`, `3`, `1,5-13,20` into ids (in order, without repeats).
fn parse_sims(spec: &str) -> Result<Vec<u32>, String> {
    let mut ids = Vec::new();
    for part in spec.split(',').map(str::trim) {
        let bad = || format!("--sims {spec:?}: {part:?} is not an id or a range like 1-25");
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let a: u32 = a.parse().map_err(|_| bad())?;
        let b: u32 = b.parse().map_err(|_| bad())?;
        if a > b {
            return Err(format!("--sims {spec:?}: range {part:?} is empty"));
        }
        for id in a..=b {
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
    }
    Ok(ids)
}

/// The finished result of simulation `id` in `dir`, if there is one that
/// `--resume` may keep: its seal (`summary.json`, written last) is there, parses,
/// says `"complete": true`, is simulation `id`'s, and was written with the options
/// `record`; its time series reads back. `Err` says why not (for the log line).
fn finished(
    arm: &ArmModel,
    id: u32,
    dir: &Path,
    record: &Value,
) -> Result<Option<RunResult>, String> {
    let Some(summary) = read_back::read_seal(dir).map_err(|e| e.to_string())? else {
        return Ok(None);
    };
    if summary.get("complete") != Some(&Value::Bool(true)) {
        return Err("its summary.json says it did not complete".into());
    }
    if summary.get("id").and_then(Value::as_u64) != Some(u64::from(id)) {
        return Err("its summary.json is of another simulation".into());
    }
    match summary.get("run_options") {
        Some(recorded) if recorded == record => {}
        Some(Value::Object(recorded)) => {
            let differ: Vec<&str> = record
                .as_object()
                .into_iter()
                .flatten()
                .filter(|(k, v)| recorded.get(*k) != Some(v))
                .map(|(k, _)| k.as_str())
                .collect();
            return Err(format!(
                "it was run with other options ({})",
                differ.join(", ")
            ));
        }
        _ => return Err("its summary.json records no run options".into()),
    }
    let kind = scenario::lookup(id)
        .map(|s| s.kind)
        .ok_or_else(|| format!("simulation {id} does not exist"))?;
    let names: Vec<String> = arm.muscles().iter().map(|m| m.name.clone()).collect();
    read_back::read_run(dir, kind, &names).map_err(|e| e.to_string())
}

pub(crate) fn cmd_matrix(
    arm: &ArmModel,
    sims: &str,
    jobs: Option<usize>,
    quiet: bool,
    resume: bool,
    args: &RunArgs,
) -> Result<(), String> {
    let ids = parse_sims(sims)?;
    for &id in &ids {
        check_runnable(id)?;
    }
    args.options()?; // checked before anything runs
    let record = args.record(arm);
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    // --resume: what is finished is read back, the rest is run.
    let mut kept = Vec::new();
    let mut ids_to_run = Vec::new();
    for &id in &ids {
        if !resume {
            ids_to_run.push(id);
            continue;
        }
        let dir = args.out.join(format!("sim{id}"));
        match finished(arm, id, &dir, &record) {
            Ok(Some(r)) => {
                eprintln!(
                    "armsim matrix: simulation {id}: finished in {}, kept (--resume)",
                    dir.display()
                );
                kept.push(r);
            }
            Ok(None) => {
                eprintln!("armsim matrix: simulation {id}: not finished (no summary.json), run");
                ids_to_run.push(id);
            }
            Err(why) => {
                eprintln!("armsim matrix: simulation {id}: run again: {why}");
                ids_to_run.push(id);
            }
        }
    }
    let ids_all = ids;
    let ids = ids_to_run;
    let threads = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, ids.len().max(1));
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(ids.len() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let failures = Mutex::new(Vec::new());
    let started = Instant::now();
    // Longest first, so the last worker is not left with a 6 s run at the end.
    let mut order = ids.clone();
    order.sort_by(|a, b| {
        let d = |id: &u32| scenario::lookup(*id).map_or(0.0, |s| s.duration_s);
        d(b).total_cmp(&d(a))
    });
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&id) = order.get(k) else { break };
                let outcome = args
                    .options_into(&args.out.join(format!("sim{id}")))
                    .and_then(|opts| scenario::run(arm, id, &opts).map_err(|e| e.to_string()))
                    .and_then(|mut r| {
                        r.summary.insert("run_options".into(), record.clone());
                        report::write_run(&args.out, &r)
                            .map(|_| r)
                            .map_err(|e| e.to_string())
                    });
                match outcome {
                    Ok(r) => {
                        if let Some(why) = &r.stopped {
                            // Written (marked incomplete) and listed among the failures.
                            let msg = format!("{why} (history up to there written)");
                            bar.println(format!("armsim: simulation {id}: {msg}"));
                            failures
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push((id, msg));
                        } else {
                            bar.set_message(format!("sim {id} done"));
                        }
                        results.lock().unwrap_or_else(|e| e.into_inner()).push(r);
                    }
                    Err(msg) => {
                        bar.println(format!("armsim: simulation {id}: {msg}"));
                        failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((id, msg));
                    }
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.extend(kept);
    results.sort_by_key(|r| r.id);
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    report::markdown::write_report(&args.out, &results, &failures, wall, threads)
        .map_err(|e| e.to_string())?;
    let simulated: f64 = results
        .iter()
        .filter_map(|r| r.summary.get("duration_s").and_then(|v| v.as_f64()))
        .sum();
    println!(
        "{} simulations ({simulated:.2} s simulated) in {wall:.2} s wall on {threads} threads; wrote {}",
        results.len(),
        args.out.join("report.md").display()
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} of {} simulations failed: {}",
            failures.len(),
            ids_all.len(),
            failures
                .iter()
                .map(|(id, _)| id.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}
