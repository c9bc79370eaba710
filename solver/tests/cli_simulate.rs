//! `armsim simulate` through the binary, on the packaged controller FMU
//! (`dist/NeuromuscularController.fmu`, built by `scripts/build_fmu.sh`).
//!
//! Expected values: the FMU's variable table (docs/fmu.md: six outputs in this
//! order) and its start values (co-contraction c_f = 0.02805232558139535, c_e =
//! 0.05 at rest); the row count follows from the FMPy loop (docs/cosim.md).

mod cli_helpers;
use cli_helpers::armsim;

mod common;

use std::path::Path;
use std::process::Output;

use common::fmu_path;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const HEADER: &str = "time,flexor_activation,extensor_activation,moment_demand,flexor_excitation,extensor_excitation,delayed_elbow_angle";

/// The input table of tests/python/test_simulate.py's scenario: at rest, then an
/// 8° extension (a discontinuity: two rows at t = 0.5).
const INPUT: &str = "time,elbow_angle,elbow_angle_reference\n\
0,1.53588974175501,1.53588974175501\n\
0.5,1.53588974175501,1.53588974175501\n\
0.5,1.3962634015954636,1.53588974175501\n\
1,1.3962634015954636,1.53588974175501\n";

#[test]
fn simulates_with_an_input_table_into_a_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.csv");
    std::fs::write(&input, INPUT).expect("write input");
    let out = dir.path().join("out.csv");
    let fmu = fmu_path();
    let o = armsim(&[
        "simulate",
        fmu.to_str().expect("utf-8 path"),
        "--stop",
        "1",
        "--step",
        "0.001",
        "--input",
        input.to_str().expect("utf-8"),
        "--set",
        "kp=40",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1000 steps"), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).expect("out.csv");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], HEADER);
    // One row at t = 0 after initialization and one after each of 1000 steps.
    assert_eq!(lines.len(), 1 + 1001);
    let rows: Vec<Vec<f64>> = lines[1..]
        .iter()
        .map(|l| l.split(',').map(|f| f.parse().expect("number")).collect())
        .collect();
    // Times start + k·h, computed (not accumulated), and exactly the stop time last.
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k as f64 * 0.001, "row {k}");
    }
    // At rest: the co-contraction baseline; 34 ms after the step extensors drop
    // and flexors rise (the controller flexes the arm back, docs/fmu.md).
    assert_eq!(rows[0][1], 0.02805232558139535);
    assert_eq!(rows[0][2], 0.05);
    assert_eq!(rows[500][3], 0.0, "no moment demand before the step");
    assert!(rows[600][1] > 0.1 && rows[600][2] < 0.05, "{:?}", rows[600]);
    assert!(!dir.path().read_dir().expect("ls").any(|e| e
        .expect("entry")
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
}

fn assert_fails_without_output(args: &[&str], out: &Path, expect: &[&str]) {
    let o = armsim(args);
    assert!(!o.status.success(), "should fail: {args:?}");
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("armsim: "), "{err}");
    for e in expect {
        assert!(err.contains(e), "{err:?} should name {e:?}");
    }
    assert!(!out.exists(), "{} must not exist", out.display());
    let dir = out.parent().expect("parent");
    let left: Vec<_> = dir
        .read_dir()
        .expect("ls")
        .map(|e| e.expect("entry").file_name())
        .filter(|n| n.to_string_lossy().contains("armsim"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

#[test]
fn errors_exit_non_zero_name_the_problem_and_leave_no_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out.csv");
    let out_s = out.to_str().expect("utf-8");
    let fmu = fmu_path();
    let fmu_s = fmu.to_str().expect("utf-8");
    let base = [
        "simulate", fmu_s, "--stop", "0.1", "--step", "0.001", "--out", out_s,
    ];

    // An unknown variable in --set.
    let mut a = base.to_vec();
    a.extend(["--set", "no_such_gain=3"]);
    assert_fails_without_output(&a, &out, &["no_such_gain"]);

    // An output in --set.
    let mut a = base.to_vec();
    a.extend(["--set", "moment_demand=3"]);
    assert_fails_without_output(&a, &out, &["moment_demand", "causality output"]);

    // A parameter the FMU rejects at initialization: the FMU's message.
    let mut a = base.to_vec();
    a.extend(["--set", "t_ne=-0.01"]);
    assert_fails_without_output(
        &a,
        &out,
        &["fmi2ExitInitializationMode", "t_ne", "must be > 0"],
    );

    // A missing FMU.
    let missing = dir.path().join("missing.fmu");
    let mut a = base.to_vec();
    a[1] = missing.to_str().expect("utf-8");
    assert_fails_without_output(&a, &out, &["missing.fmu"]);

    // An input column that is not an input.
    let input = dir.path().join("bad_in.csv");
    std::fs::write(&input, "time,kp\n0,1\n").expect("write");
    let mut a = base.to_vec();
    a.extend(["--input", input.to_str().expect("utf-8")]);
    assert_fails_without_output(&a, &out, &["bad_in.csv", "\"kp\"", "causality parameter"]);

    // An unknown input column.
    std::fs::write(&input, "time,elbow\n0,1\n").expect("write");
    assert_fails_without_output(&a, &out, &["bad_in.csv", "\"elbow\""]);

    // Time going backwards: the line is named.
    std::fs::write(&input, "time,elbow_angle\n0,1\n0.2,1\n0.1,1\n").expect("write");
    assert_fails_without_output(&a, &out, &["bad_in.csv:4", "must not decrease"]);

    // A bad step size.
    let mut a = base.to_vec();
    a[5] = "0";
    assert_fails_without_output(&a, &out, &["step size"]);
}

#[test]
fn an_existing_output_survives_a_failed_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out.csv");
    std::fs::write(&out, "previous").expect("write");
    let fmu = fmu_path();
    let o = armsim(&[
        "simulate",
        fmu.to_str().expect("utf-8"),
        "--stop",
        "0.1",
        "--step",
        "0.001",
        "--set",
        "kp=-5",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("kp"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).expect("read"), "previous");
}
