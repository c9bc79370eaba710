//! `armsim sweep`: the designs' points, the study file's errors, and sweep.csv
//! against separate `armsim run`s of the same points.

mod cli_helpers;
use cli_helpers::armsim;

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::{json, Value};

use solver::scenario::ClosedLoopScenario;
use solver::sweep::{grid, latin_hypercube, Study};

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("sweep", tag)
}

/// `armsim sweep STUDY --out OUT --quiet`.
fn sweep(study: &Path, out: &Path) -> Output {
    armsim(&[
        "sweep",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

fn write_json(path: &Path, v: &Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// sweep.csv as a header and rows of fields (no field here holds a comma but the
/// error messages, which are last: split at most that many times).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.splitn(header.len(), ',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn a_grid_is_the_cartesian_product_last_parameter_fastest() {
    // Written out by hand: nested loops over a (outer) and b (inner).
    let points = grid(&[vec![1.0, 2.0], vec![10.0, 20.0, 30.0]]);
    let expected: Vec<Vec<f64>> = vec![
        vec![1.0, 10.0],
        vec![1.0, 20.0],
        vec![1.0, 30.0],
        vec![2.0, 10.0],
        vec![2.0, 20.0],
        vec![2.0, 30.0],
    ];
    assert_eq!(points, expected);
    // Three axes: point k = (i, j, l) with k = 6i + 3j + l... here 2·2·2, k = 4i + 2j + l.
    let p3 = grid(&[vec![0.0, 1.0], vec![0.0, 1.0], vec![0.0, 1.0]]);
    for (k, p) in p3.iter().enumerate() {
        let bits = [(k >> 2) & 1, (k >> 1) & 1, k & 1].map(|b| b as f64);
        assert_eq!(p, &bits.to_vec(), "point {k}");
    }
    // The study file's grid is that product, in that order.
    let d = tmp("grid");
    let f = d.join("study.json");
    write_json(
        &f,
        &json!({"scenario": 32, "grid": [
            {"name": "kp", "values": [1, 2]}, {"name": "kd", "values": [10, 20, 30]}]}),
    );
    let s = Study::from_file(&f).unwrap();
    assert_eq!(s.points, expected);
    assert_eq!(
        s.parameters.iter().map(|p| p.name).collect::<Vec<_>>(),
        ["kp", "kd"]
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_latin_hypercube_puts_one_point_in_each_stratum() {
    let ranges = [(0.0, 60.0), (0.5, 4.5), (-1.0, 1.0)];
    for (n, seed) in [(1, 0), (7, 1), (50, 42)] {
        let points = latin_hypercube(&ranges, n, seed);
        assert_eq!(points.len(), n);
        for (j, &(lo, hi)) in ranges.iter().enumerate() {
            // The definition: stratum s of N is [lo + s·w/N, lo + (s+1)·w/N).
            let mut strata: Vec<usize> = points
                .iter()
                .map(|p| {
                    assert!(p[j] >= lo && p[j] < hi, "{} outside [{lo}, {hi})", p[j]);
                    ((p[j] - lo) / (hi - lo) * n as f64).floor() as usize
                })
                .collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..n).collect::<Vec<_>>(), "parameter {j}, N {n}");
        }
        // Seeded: the same seed gives the same points, another seed others.
        assert_eq!(points, latin_hypercube(&ranges, n, seed));
        if n > 1 {
            assert_ne!(points, latin_hypercube(&ranges, n, seed + 1));
        }
    }
}

#[test]
fn study_file_errors_name_the_file_and_the_field() {
    let d = tmp("errors");
    let cases = [
        (
            json!({"scenario": 32, "grid": [{"name": "kp", "values": [1, "x"]}]}),
            "grid[0].values[1]: invalid type",
        ),
        (
            json!({"scenario": 32, "grid": [{"name": "kq", "values": [1]}]}),
            "grid[0].name: unknown parameter \"kq\"",
        ),
        (
            json!({"scenario": 32, "grid": [{"name": "kp", "values": [1, -2]}]}),
            "grid[0].values[1]: kp = -2: kp must be >= 0",
        ),
        (
            json!({"scenario": 27, "grid": [{"name": "pulse_peak_n", "values": [1]}]}),
            "grid[0].name: pulse_peak_n: the scenario's load is gravity",
        ),
        (
            json!({"scenario": 10, "grid": [{"name": "kp", "values": [1]}]}),
            "scenario: run options: simulation 10",
        ),
        (
            json!({"scenario": {"load_case": "x", "duration_s": 1, "load": "pulse",
                    "gains": {"kp": 1, "ki": 0, "kdd": 1}},
                   "grid": [{"name": "kp", "values": [1]}]}),
            "scenario.gains.kdd: unknown field",
        ),
        (
            json!({"scenario": 32, "latin_hypercube": {"samples": 4, "seed": 1,
                    "parameters": [{"name": "kd", "range": [5, 1]}]}}),
            "latin_hypercube.parameters[0].range: kd=5:1",
        ),
        (json!({"scenario": 32}), "no design"),
    ];
    for (i, (study, expected)) in cases.iter().enumerate() {
        let f = d.join(format!("study{i}.json"));
        write_json(&f, study);
        let o = armsim(&["sweep", f.to_str().unwrap(), "--out", d.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        let prefix = format!("armsim: {}: ", f.display());
        assert!(
            err.starts_with(&prefix) && err.contains(expected),
            "case {i}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The figures `armsim run` writes for one point: peak, its time and the final
/// angle from summary.json; the RMS error from the reference computed here from
/// timeseries.csv's angle and the summary's (6-decimal) reference.
fn run_figures(dir: &Path) -> (f64, f64, f64, f64, bool) {
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let f = |k: &str| summary[k].as_f64().unwrap();
    let reference = f("reference_angle_deg");
    let (header, rows) = read_csv(&dir.join("timeseries.csv"));
    let c = column(&header, "elbow_angle_deg");
    let sq: Vec<f64> = rows
        .iter()
        .map(|r| (r[c].parse::<f64>().unwrap() - reference).powi(2))
        .collect();
    let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    (
        f("peak_angle_deg"),
        f("time_of_peak_s"),
        f("final_angle_deg"),
        rms,
        summary["complete"].as_bool().unwrap(),
    )
}

/// summary.json's `stopped_at_s`, if the run stopped early.
fn stopped_at(dir: &Path) -> Option<f64> {
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    summary["stopped_at_s"].as_f64()
}

/// Runs `study` with `armsim sweep`, and each point with `armsim run` on a scenario
/// file made here (`base` with the point's kp and pulse_peak_n written into it,
/// run to `stop`), and checks that each row holds that run's figures. The rows.
fn check_against_runs(
    tag: &str,
    base: &ClosedLoopScenario,
    points: &[(f64, f64)],
    study: &Value,
    stop: &str,
    run_args: &[&str],
) -> Vec<Vec<String>> {
    let d = tmp(tag);
    let f = d.join("study.json");
    write_json(&f, study);
    let out = d.join("sweep");
    let o = sweep(&f, &out);
    // The study ran: a failed point is a row, not a failed command.
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("sweep.png").exists());
    let (header, rows) = read_csv(&out.join("sweep.csv"));
    assert_eq!(
        header,
        [
            "point",
            "kp",
            "pulse_peak_n",
            "peak_angle_deg",
            "time_of_peak_s",
            "final_angle_deg",
            "rms_error_deg",
            "stability",
            "amplitude_deg",
            "amplitude_ratio",
            "period_s",
            "diverged_at_s",
            "complete",
            "error"
        ]
    );
    assert_eq!(rows.len(), points.len());
    for (k, (&(kp, peak_n), row)) in points.iter().zip(&rows).enumerate() {
        assert_eq!(row[0], k.to_string());
        assert_eq!(row[1].parse::<f64>().unwrap(), kp);
        assert_eq!(row[2].parse::<f64>().unwrap(), peak_n);
        let mut sc = base.clone();
        sc.gains.kp = kp;
        sc.pulse_peak_n = peak_n;
        let name = format!("point{k}");
        let file = d.join(format!("{name}.json"));
        std::fs::write(&file, serde_json::to_string(&sc).unwrap()).unwrap();
        let runs = d.join("runs");
        let o = armsim(
            &[
                "run",
                file.to_str().unwrap(),
                "--in-process",
                "--stop",
                stop,
                "--out",
                runs.to_str().unwrap(),
            ]
            .into_iter()
            .chain(run_args.iter().copied())
            .collect::<Vec<_>>(),
        );
        let (peak, t_peak, last, rms, complete) = run_figures(&runs.join(&name));
        let stopped_at = stopped_at(&runs.join(&name));
        // A run that diverged exits non-zero and still writes its history.
        assert_eq!(o.status.success(), complete, "point {k}");
        let num = |c: usize| row[c].parse::<f64>().unwrap();
        assert_eq!(num(3), peak, "point {k} peak");
        assert_eq!(num(4), t_peak, "point {k} time of peak");
        assert_eq!(num(5), last, "point {k} final angle");
        // The reference in summary.json is rounded to 1e-6°.
        assert!(
            (num(6) - rms).abs() < 2e-6,
            "point {k} rms {} vs {rms}",
            num(6)
        );
        assert_eq!(row[12], complete.to_string(), "point {k}");
        // A run stopped early is `diverged` at the time its summary gives.
        match stopped_at {
            Some(t) => assert_eq!((row[7].as_str(), num(11)), ("diverged", t), "point {k}"),
            None => assert!(
                ["stable", "limit_cycle"].contains(&row[7].as_str()) && row[11].is_empty(),
                "point {k}: {row:?}"
            ),
        }
    }
    let _ = std::fs::remove_dir_all(&d);
    rows
}

#[test]
fn sweep_rows_equal_separate_runs_of_the_points() {
    let points = [(15.0, 5.0), (15.0, 15.0), (25.0, 5.0), (25.0, 15.0)];
    let study = json!({"scenario": 32, "stop_s": 0.4, "grid": [
        {"name": "kp", "values": [15, 25]}, {"name": "pulse_peak_n", "values": [5, 15]}]});
    let base = ClosedLoopScenario::table3(32).unwrap();
    let rows = check_against_runs("equal", &base, &points, &study, "0.4", &[]);
    for r in rows {
        assert_eq!((r[12].as_str(), r[13].as_str()), ("true", ""));
    }
}

#[test]
fn a_study_in_reduced_coordinates_equals_runs_with_that_integrator() {
    let points = [(15.0, 15.0), (25.0, 15.0)];
    let study = json!({"scenario": 32, "stop_s": 0.4, "integrator": "reduced", "grid": [
        {"name": "kp", "values": [15, 25]}, {"name": "pulse_peak_n", "values": [15]}]});
    let base = ClosedLoopScenario::table3(32).unwrap();
    let rows = check_against_runs(
        "reduced",
        &base,
        &points,
        &study,
        "0.4",
        &["--integrator", "reduced"],
    );
    assert!(rows.iter().all(|r| r[12] == "true"));
}

#[test]
fn a_failing_point_is_a_row_with_its_error() {
    // kp 1000 without kd or ki swings simulation 32 more than 20° from 88° at
    // 0.46 s (measured with `armsim run 32 --gains 1000,0,0`); kp 20 holds it. The
    // base scenario is inline: 32's row without kd and ki.
    let mut base = ClosedLoopScenario::table3(32).unwrap();
    base.gains.kd = 0.0;
    base.gains.ki = 0.0;
    base.duration_s = 0.6;
    let points = [(20.0, 15.0), (1000.0, 15.0)];
    let study = json!({"scenario": base,
        "grid": [{"name": "kp", "values": [20, 1000]}, {"name": "pulse_peak_n", "values": [15]}]});
    let rows = check_against_runs("fail", &base, &points, &study, "0.6", &[]);
    assert_eq!((rows[0][12].as_str(), rows[0][13].as_str()), ("true", ""));
    assert_eq!(rows[1][12], "false");
    assert!(
        rows[1][13].contains("the elbow angle diverged") && rows[1][13].contains("kp 1000"),
        "{}",
        rows[1][13]
    );
}

#[test]
fn a_point_that_cannot_be_run_has_its_error_and_no_figures() {
    // An FMU that is not there: no run can be made, every row says why.
    let d = tmp("nofmu");
    let f = d.join("study.json");
    write_json(
        &f,
        &json!({"scenario": 32, "stop_s": 0.05, "controller": {"fmu": "missing.fmu"},
                "grid": [{"name": "kd", "values": [1, 2]}]}),
    );
    let out = d.join("sweep");
    let o = sweep(&f, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 2);
    for r in &rows {
        // The four figures and the five of the stability class.
        assert!(r[2..11].iter().all(String::is_empty), "{r:?}");
        assert_eq!(r[11], "false");
        assert!(r[12].contains("missing.fmu"), "{r:?}");
    }
    // No point completed: no plot.
    assert!(!out.join("sweep.png").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn points_runs_only_those_rows() {
    // `--points` (what scripts/sweep_ray.py runs per task) writes exactly the rows
    // of the full sweep for those points: the same bytes, line for line.
    let d = tmp("points");
    let f = d.join("study.json");
    write_json(
        &f,
        &json!({"scenario": 32, "stop_s": 0.2, "latin_hypercube": {"samples": 3, "seed": 5,
            "parameters": [{"name": "kp", "range": [10, 30]}, {"name": "t_de", "range": [0.02, 0.05]}]}}),
    );
    let o = armsim(&["sweep", f.to_str().unwrap(), "--count"]);
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "3");
    let all = d.join("all");
    let o = armsim(&[
        "sweep",
        f.to_str().unwrap(),
        "--out",
        all.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let some = d.join("some");
    let o = armsim(&[
        "sweep",
        f.to_str().unwrap(),
        "--points",
        "2,0",
        "--out",
        some.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let all = std::fs::read_to_string(all.join("sweep.csv")).unwrap();
    let some = std::fs::read_to_string(some.join("sweep.csv")).unwrap();
    let a: Vec<&str> = all.lines().collect();
    let s: Vec<&str> = some.lines().collect();
    assert_eq!(a.len(), 4);
    assert_eq!(s, [a[0], a[3], a[1]]);
    // t_de reached the controller: the three delays give three different peaks.
    let peaks: std::collections::BTreeSet<&str> = a[1..]
        .iter()
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(peaks.len(), 3, "{all}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sigma_max_point_equals_a_run_on_an_arm_file_with_that_sigma_max() {
    // σ_max is the arm's (both groups' muscle material): a sweep point over it must
    // be the run `armsim --arm FILE run` makes on the bundled arm.json with that
    // value written into both materials — which also changes the capacities M_f,
    // M_e the controller scales by. Two values either side of the arm's 0.5 MPa.
    let d = tmp("sigma");
    let bundled: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/arm.json"))
            .unwrap(),
    )
    .unwrap();
    let values = [0.35e6, 0.8e6];
    let f = d.join("study.json");
    write_json(
        &f,
        &json!({"scenario": 32, "stop_s": 0.3,
                "grid": [{"name": "sigma_max", "values": values}]}),
    );
    let out = d.join("sweep");
    let o = sweep(&f, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&out.join("sweep.csv"));
    let (peak_c, final_c) = (
        column(&header, "peak_angle_deg"),
        column(&header, "final_angle_deg"),
    );
    let mut peaks = Vec::new();
    for (k, &sigma) in values.iter().enumerate() {
        let mut arm = bundled.clone();
        arm["muscle_material"]["flexor"]["sigma_max"] = json!(sigma);
        arm["muscle_material"]["extensor"]["sigma_max"] = json!(sigma);
        let arm_file = d.join(format!("arm{k}.json"));
        write_json(&arm_file, &arm);
        let runs = d.join(format!("runs{k}"));
        let o = armsim(&[
            "--arm",
            arm_file.to_str().unwrap(),
            "run",
            "32",
            "--in-process",
            "--stop",
            "0.3",
            "--out",
            runs.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (peak, _, last, _, _) = run_figures(&runs.join("sim32"));
        let num = |c: usize| rows[k][c].parse::<f64>().unwrap();
        assert_eq!(num(peak_c), peak, "sigma_max {sigma}");
        assert_eq!(num(final_c), last, "sigma_max {sigma}");
        peaks.push(peak);
    }
    // And σ_max did reach the run: the two points differ.
    assert_ne!(peaks[0], peaks[1]);
    let _ = std::fs::remove_dir_all(&d);
}
