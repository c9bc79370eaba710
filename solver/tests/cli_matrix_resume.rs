//! `armsim matrix --resume`: a matrix interrupted (killed, or a result lost or
//! made with other options) is continued without running again what finished,
//! and its report is the report of a matrix run in one go.
//!
//! The expectation is a fresh matrix of the same simulations and options: its
//! report.md with the wall-clock figures blanked (the only part that may differ
//! between two runs of the same work) and its figures byte for byte. "Not run
//! again" is read from the files' modification times and armsim's log lines.

mod cli_helpers;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// Three short rigid-arm runs, one of each kind that has a report section:
/// passive 1, isometric 5, closed-loop 32 (in-process, so no FMU is needed).
const SIMS: [&str; 9] = [
    "--sims",
    "1,5,32",
    "--duration-scale",
    "0.2",
    "--stop",
    "0.4",
    "--in-process",
    "--jobs",
    "1",
];

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("resume", tag)
}

fn matrix(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_armsim"));
    c.arg("matrix")
        .args(SIMS)
        .args(["--quiet", "--out"])
        .arg(out)
        .args(extra);
    c
}

fn run(out: &Path, extra: &[&str]) -> Output {
    let o = matrix(out, extra).output().expect("armsim runs");
    assert!(
        o.status.success(),
        "armsim matrix failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// report.md without its wall-clock figures: the "wall time … s" of the
/// headline, every "wall (s)" column and row.
fn masked_report(out: &Path) -> String {
    let text = std::fs::read_to_string(out.join("report.md")).unwrap();
    let mut wall_column = None;
    let mut lines = Vec::new();
    for line in text.lines() {
        if !line.starts_with('|') {
            wall_column = None;
            lines.push(match line.find("wall time ") {
                Some(at) => {
                    let rest = &line[at..];
                    let end = rest.find(" s on").expect("wall time … s on … threads");
                    format!("{}wall time …{}", &line[..at], &rest[end..])
                }
                None => line.to_string(),
            });
            continue;
        }
        let mut cells: Vec<String> = line.split('|').map(str::to_string).collect();
        if wall_column.is_none() {
            wall_column = cells.iter().position(|c| c.trim() == "wall (s)");
        }
        if cells.get(1).is_some_and(|c| c.trim() == "wall (s)") {
            // A row of figures named "wall (s)" (the passive table is transposed).
            cells.truncate(2);
            cells.push(" … |".into());
        } else if let Some(c) = wall_column.filter(|&c| c < cells.len()) {
            if !cells[c].contains("---") && cells[c].trim() != "wall (s)" {
                cells[c] = " … ".into();
            }
        }
        lines.push(cells.join("|"));
    }
    lines.join("\n")
}

/// The report's figures, by name.
fn figures(out: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p.file_name().unwrap().to_string_lossy().into_owned(), bytes)
        })
        .collect()
}

/// The modification times of a run folder's three files.
fn mtimes(dir: &Path) -> Vec<SystemTime> {
    ["timeseries.csv", "plot.png", "summary.json"]
        .iter()
        .map(|f| std::fs::metadata(dir.join(f)).unwrap().modified().unwrap())
        .collect()
}

fn sealed(out: &Path, id: u32) -> bool {
    out.join(format!("sim{id}/summary.json")).is_file()
}

#[test]
fn resume_keeps_what_finished_and_reruns_what_is_missing_or_mismatched() {
    let root = tmp("lost");
    let fresh = root.join("fresh");
    run(&fresh, &[]);
    let (expected, expected_figures) = (masked_report(&fresh), figures(&fresh));
    assert_eq!(expected_figures.len(), 4, "{:?}", expected_figures.keys());

    let out = root.join("resumed");
    run(&out, &[]);
    // Simulation 5 lost its seal (as a run killed while writing leaves it);
    // simulation 32's summary says it was run with another step.
    std::fs::remove_file(out.join("sim5/summary.json")).unwrap();
    let s32 = out.join("sim32/summary.json");
    let text = std::fs::read_to_string(&s32).unwrap();
    let edited = text.replacen("\"dt_s\": 0.0001", "\"dt_s\": 5e-5", 1);
    assert_ne!(edited, text, "summary.json records dt_s");
    std::fs::write(&s32, edited).unwrap();
    let kept = mtimes(&out.join("sim1"));

    let o = run(&out, &["--resume"]);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(log.contains("simulation 1: finished in"), "{log}");
    assert!(
        log.contains("simulation 5: not finished (no summary.json)"),
        "{log}"
    );
    assert!(
        log.contains("simulation 32: run again: it was run with other options (dt_s)"),
        "{log}"
    );
    assert_eq!(
        mtimes(&out.join("sim1")),
        kept,
        "simulation 1 was written again"
    );
    assert!(sealed(&out, 5) && sealed(&out, 32));
    assert_eq!(masked_report(&out), expected);
    assert!(
        figures(&out) == expected_figures,
        "the report's figures differ"
    );

    // Resumed once more, nothing is run: every result is kept.
    let before: Vec<_> = [1, 5, 32]
        .map(|id| mtimes(&out.join(format!("sim{id}"))))
        .into();
    let o = run(&out, &["--resume"]);
    assert_eq!(
        String::from_utf8_lossy(&o.stderr)
            .matches("kept (--resume)")
            .count(),
        3
    );
    let after: Vec<_> = [1, 5, 32]
        .map(|id| mtimes(&out.join(format!("sim{id}"))))
        .into();
    assert_eq!(before, after);
    assert_eq!(masked_report(&out), expected);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_killed_matrix_resumes_where_it_stopped() {
    let root = tmp("killed");
    let fresh = root.join("fresh");
    run(&fresh, &[]);
    let expected = masked_report(&fresh);

    // One worker runs the longest first (1, then 32, then 5): kill it as soon as
    // the first result is sealed, while the second is being simulated.
    let out = root.join("killed");
    let mut child = matrix(&out, &[])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !sealed(&out, 1) {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "simulation 1 never finished"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the matrix ended before the kill"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let finished: Vec<u32> = [1, 5, 32]
        .into_iter()
        .filter(|&id| sealed(&out, id))
        .collect();
    assert!(finished.len() < 3, "the kill came after the end");
    assert!(
        !out.join("report.md").exists(),
        "a killed matrix wrote its report"
    );
    let kept: Vec<_> = finished
        .iter()
        .map(|id| mtimes(&out.join(format!("sim{id}"))))
        .collect();

    let o = run(&out, &["--resume"]);
    let log = String::from_utf8_lossy(&o.stderr);
    for (id, t) in finished.iter().zip(&kept) {
        assert!(
            log.contains(&format!("simulation {id}: finished in")),
            "{log}"
        );
        assert_eq!(
            &mtimes(&out.join(format!("sim{id}"))),
            t,
            "simulation {id} ran again"
        );
    }
    assert_eq!(
        log.matches("kept (--resume)").count(),
        finished.len(),
        "{log}"
    );
    assert!([1, 5, 32].iter().all(|&id| sealed(&out, id)));
    assert_eq!(masked_report(&out), expected);
    let _ = std::fs::remove_dir_all(&root);
}
