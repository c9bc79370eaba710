//! Runs that go wrong, through the release `armsim` binary on the rigid arm
//! (simulation 32, in-process controller, fractions of a second): gains far too
//! high (from a scenario file) and an FE step forced above the stable one each
//! stop with exit code 1 and one `armsim:` line naming the time, the quantity and
//! the likely cause, and leave the history up to there with `"complete": false`;
//! a normal run says `"complete": true`.

mod cli_helpers;
use cli_helpers::armsim;

use std::path::Path;
use std::process::Output;

use serde_json::Value;

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The time series as (time, elbow angle [deg]) rows.
fn angle_rows(dir: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..2], ["time_s", "elbow_angle_deg"]);
    lines
        .map(|l| {
            let mut f = l.split(',').map(|x| x.parse::<f64>().unwrap());
            (f.next().unwrap(), f.next().unwrap())
        })
        .collect()
}

/// The single stderr line of a failed run.
fn one_error_line(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].starts_with("armsim: "), "{stderr}");
    lines[0].to_string()
}

#[test]
fn gains_far_too_high_stop_when_the_elbow_angle_diverges() {
    // Simulation 32 as a scenario file with kp = 1000 N m/rad instead of 34: the
    // loop swings up (docs/closed-loop.md) and leaves the 20° band round the
    // 88° reference within half a second.
    let dir = tempfile::tempdir().unwrap();
    let mut s = solver::scenario::ClosedLoopScenario::table3(32).unwrap();
    s.gains = solver::scenario::Gains {
        kp: 1000.0,
        ki: 0.0,
        kd: 0.0,
    };
    let file = dir.path().join("high_gains.json");
    std::fs::write(&file, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    let out_dir = dir.path().join("out");
    let out = armsim(&[
        "run",
        file.to_str().unwrap(),
        "--in-process",
        "--stop",
        "0.8",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let line = one_error_line(&out);
    let run = out_dir.join("high_gains");
    let rows = angle_rows(&run);
    let (t_last, angle_last) = *rows.last().unwrap();
    // The CSV, read on its own, shows the check's definition: every sample
    // before the last within 20° of 88°, the last beyond it.
    assert!((angle_last - 88.0).abs() > 20.0, "{angle_last}");
    assert!(rows[..rows.len() - 1]
        .iter()
        .all(|r| (r.1 - 88.0).abs() <= 20.0));
    assert!(t_last < 0.8, "stopped early: {t_last}");
    // The message: the time (the last sample's), the quantity and the cause.
    assert!(line.contains(&format!("t = {t_last:.6e} s")), "{line}");
    assert!(line.contains("the elbow angle diverged"), "{line}");
    assert!(line.contains(&format!("{angle_last:.2}°")), "{line}");
    assert!(
        line.contains("likely cause: the controller gains (kp 1000, ki 0, kd 0)"),
        "{line}"
    );
    assert!(line.contains("\"complete\": false"), "{line}");
    let sm = summary(&run);
    assert_eq!(sm["complete"], false);
    assert_eq!(sm["stopped_at_s"].as_f64(), Some(t_last));
}

#[test]
fn a_time_step_forced_above_the_stable_step_stops_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let run = |dt: &str, stop: &str| {
        let o = out_dir.join(dt);
        let out = armsim(&[
            "run",
            "32",
            "--in-process",
            "--force-dt",
            dt,
            "--stop",
            stop,
            "--out",
            o.to_str().unwrap(),
        ]);
        (out, o.join("sim32"))
    };
    let (out, dir32) = run("1e-3", "0.1");
    let line = one_error_line(&out);
    assert!(
        line.contains("likely cause: the time step 1.000e-3 s is above the stable step"),
        "{line}"
    );
    // The quantity that blew up and the time.
    assert!(
        line.contains("energy-balance error") || line.contains("not finite"),
        "{line}"
    );
    assert!(line.contains("stopped early: t = "), "{line}");
    let sm = summary(&dir32);
    assert_eq!(sm["complete"], false);
    let rows = angle_rows(&dir32);
    assert!(
        !rows.is_empty() && rows.last().unwrap().0 < 0.1,
        "{}",
        rows.len()
    );
    // The stable step the message names: forcing 90 % of it instead, the same run
    // is stable and completes. That ties the figure to the model, not to the text.
    let stable: f64 = line
        .split("above the stable step ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(stable < 1e-3, "{stable}");
    let safe = format!("{:e}", 0.9 * stable);
    let (out, dir32) = run(&safe, "0.1");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary(&dir32)["complete"], true);
}

#[test]
fn a_normal_run_is_complete() {
    let dir = tempfile::tempdir().unwrap();
    let out = armsim(&[
        "run",
        "32",
        "--in-process",
        "--stop",
        "0.1",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = dir.path().join("sim32");
    assert_eq!(summary(&run)["complete"], true);
    // One sample at t = 0 and one per 1 ms macro step to 0.1 s.
    let rows = angle_rows(&run);
    assert_eq!(rows.len(), 101);
    assert!((rows[100].0 - 0.1).abs() < 1e-12);
}
