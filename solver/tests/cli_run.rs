//! `armsim run` and `armsim matrix` through the built binary: the files they write
//! and the summary keys of `docs/armsim.md`.

mod cli_helpers;
use cli_helpers::armsim;

use std::path::{Path, PathBuf};

use serde_json::Value;

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("cli-run", tag)
}

fn summary(dir: &Path) -> serde_json::Map<String, Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p)
        .map(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
        .unwrap_or(false)
}

#[test]
fn run_writes_timeseries_summary_and_plot() {
    let d = tmp("one");
    let out = d.join("results");
    let o = armsim(&["run", "9", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.join("sim9");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "time_s",
        "elbow_angle_deg",
        "elbow_angular_velocity_rad_per_s",
        "drive_reaction_moment_nm",
        "flexor_activation",
        "extensor_activation",
        "force_biceps_long_n",
        "force_triceps_medial_3_n",
    ] {
        assert!(header.contains(&col), "{col} missing from {header:?}");
    }
    // 0.8 s sampled every ms; every row as wide as the header, all numbers.
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 800);
    for r in &rows {
        let vals: Vec<f64> = r.split(',').map(|x| x.parse().expect("a number")).collect();
        assert_eq!(vals.len(), header.len());
    }
    let s = summary(&dir);
    for key in [
        "max_flexion_moment_nm",
        "max_extension_moment_nm",
        "wall_time_s",
        "steps",
    ] {
        assert!(s.get(key).and_then(Value::as_f64).is_some(), "{key}");
    }
    // 0.8 s at the default 0.1 ms step.
    assert_eq!(s["steps"].as_u64(), Some(8000));
    assert_eq!(s["complete"], Value::Bool(true));
    assert!(is_png(&dir.join("plot.png")));
    // No temporary files left behind.
    let tmp_left = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .any(|e| e.file_name().to_string_lossy().contains(".tmp-"));
    assert!(!tmp_left);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn summary_keys_of_each_kind() {
    let d = tmp("kinds");
    let out = d.join("results");
    // Short variants (a quarter of Table 3's durations) keep this fast.
    let o = armsim(&[
        "matrix",
        "--sims",
        "1,2,10,16,25",
        "--duration-scale",
        "0.5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for id in [1, 2] {
        let s = summary(&out.join(format!("sim{id}")));
        assert!(s.contains_key("neutral_angle_deg"), "sim {id}");
        assert!(
            s["passive_stiffness_nm_per_rad"].as_f64().is_some(),
            "sim {id}"
        );
    }
    let s = summary(&out.join("sim10"));
    assert!(s["max_flexion_moment_nm"].as_f64().unwrap() > 0.0);
    for id in [16, 25] {
        let s = summary(&out.join(format!("sim{id}")));
        assert!(s["moment_at_90_nm"].as_f64().unwrap() > 0.0, "sim {id}");
        assert!(s["ratio_to_isometric"].as_f64().unwrap() > 0.0, "sim {id}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for fig in [
        "passive_moment_angle.png",
        "isometric_moment_angle.png",
        "isokinetic_ratios.png",
    ] {
        assert!(report.contains(fig), "{fig}");
        assert!(is_png(&out.join(fig)), "{fig}");
    }
    // The passive table shows each run's figures side by side: sim 1's and sim 2's
    // loop areas, as their summaries have them, in the loop-area row (sims 3 and 4
    // were not run: their columns say so).
    let row = report
        .lines()
        .find(|l| l.starts_with("| hysteresis loop area"))
        .expect("a loop-area row");
    for id in [1, 2] {
        let area = summary(&out.join(format!("sim{id}")))["hysteresis_loop_area_j"]
            .as_f64()
            .unwrap();
        assert!(
            row.contains(&format!("{area:.3e}")),
            "{row} should show {area:.3e}"
        );
    }
    assert!(report.contains("flexion, D = 0 (not run)"), "{report}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_element_that_inverts_stops_the_run_and_keeps_the_history_so_far() {
    // A 50 kN pulse on the hand of the deformable arm (3000 times the volunteer
    // rig's 15 N) tears the flesh within a few milliseconds. The run must stop with
    // exit code 1 and one line naming the element, its part and the time, and still
    // write the three files: the history up to the last completed macro step, and a
    // summary saying it is incomplete and why.
    let d = tmp("inverted");
    let scenario = d.join("tear.json");
    std::fs::write(
        &scenario,
        r#"{"load_case": "an impossible pulse", "duration_s": 0.05, "load": "pulse",
            "gains": {"kp": 23.7, "ki": 0, "kd": 5.3}, "lower_arm": "deformable",
            "hand_mass": true, "pulse_peak_n": 50000.0, "pulse_duration_s": 0.01,
            "pulse_start_s": 0.0}"#,
    )
    .unwrap();
    let out = d.join("results");
    let o = armsim(&[
        "run",
        scenario.to_str().unwrap(),
        "--in-process",
        "--mesh-every",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for part in [
        "armsim:",
        "element ",
        "(part tissue)",
        "inverted",
        "t = ",
        "complete",
    ] {
        assert!(err.contains(part), "{part:?} missing from {err}");
    }
    let dir = out.join("tear");
    let s = summary(&dir);
    assert_eq!(s["complete"], Value::Bool(false));
    let stopped = s["stopped_at_s"].as_f64().unwrap();
    assert!(stopped > 0.0 && stopped < 0.05, "{stopped}");
    assert!(s["stopped_by"].as_str().unwrap().contains("inverted"));
    // The history: t = 0 and every completed 1 ms macro step, all before the stop.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let times: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(!times.is_empty());
    assert_eq!(
        times.len(),
        (stopped / 1e-3).floor() as usize + 1,
        "{times:?}"
    );
    assert!(*times.last().unwrap() <= stopped);
    assert!(is_png(&dir.join("plot.png")));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn unwritable_output_is_a_clear_error() {
    let d = tmp("unwritable");
    // `--out` is a file: the directory cannot be created.
    let file = d.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = armsim(&[
        "run",
        "5",
        "--out",
        file.to_str().unwrap(),
        "--duration-scale",
        "0.1",
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.starts_with("armsim: ") && e.contains("a_file"), "{e}");
    let o = armsim(&["run", "5", "--dt", "0"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dt"));
    // A duration shorter than two samples is an error, not a panic.
    let o = armsim(&[
        "run",
        "5",
        "--duration-scale",
        "0.0001",
        "--out",
        d.join("r").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("shorter than two"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_open_loop_run_the_flesh_cannot_follow_keeps_its_samples_and_mesh_files() {
    // Passive flexion (sim 1) on the deformable arm squeezed into 2 % of its time:
    // 52° out and back in 115 ms, ~900°/s at its fastest, 50 times Table 3's speed.
    // The flesh cannot follow the driven patch and an element inverts after about
    // 12 ms. The run must stop with exit code 1 and one line naming the element, its
    // part and the time, and keep what it had: the 1 ms samples before the stop,
    // a summary saying it is incomplete, and the mesh series up to there.
    let d = tmp("open_loop_tear");
    let out = d.join("results");
    let o = armsim(&[
        "run",
        "1",
        "--lower-arm",
        "deformable",
        "--duration-scale",
        "0.02",
        "--mesh-every",
        "0.005",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for part in [
        "armsim:", "element ", "(part ", "inverted", "t = ", "complete",
    ] {
        assert!(err.contains(part), "{part:?} missing from {err}");
    }
    let dir = out.join("sim1");
    let s = summary(&dir);
    assert_eq!(s["complete"], Value::Bool(false));
    assert_eq!(s["lower_arm"], "deformable");
    let stopped = s["stopped_at_s"].as_f64().unwrap();
    assert!(stopped > 0.0 && stopped < 0.115, "{stopped}");
    assert!(s["stopped_by"].as_str().unwrap().contains("inverted"));
    // Samples every 1 ms from the first (t = 1 ms), all before the stop.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let times: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.len(), (stopped / 1e-3).floor() as usize, "{times:?}");
    assert!(*times.last().unwrap() <= stopped);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .contains("elbow_element_moment_nm"));
    assert!(is_png(&dir.join("plot.png")));
    // The mesh series: t = 0 and every 5 ms reached before the stop.
    let pvd = std::fs::read_to_string(dir.join("mesh/mesh.pvd")).unwrap();
    let snapshots = pvd.matches("<DataSet").count();
    assert_eq!(snapshots, (stopped / 5e-3).floor() as usize + 1, "{pvd}");
    for k in 0..snapshots {
        assert!(dir.join(format!("mesh/mesh_{k:05}.vtu")).is_file());
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn compare_prints_the_figures_of_two_folders_and_draws_their_overlay() {
    // Two hand-made result folders: A a damped swing from 0.1 s, 88 + e^{−τ/0.2}
    // sin(4πτ) (τ = t − 0.1), B the same swing 12 ms later and 0.5° higher, whose
    // summary says it stopped early. Expected: A's peak at the closed form's first
    // maximum, tan(4πτ) = 4π·0.2, and its value there; B's 12 ms later and 0.5° up
    // (|θ − θ(0)| is measured from each run's own start); the lag +12 ms (a delayed
    // copy, offset removed with the mean); the rms of B − A summed here.
    let d = tmp("compare");
    let swing = |t: f64| {
        let tau = t - 0.1;
        if tau < 0.0 {
            88.0
        } else {
            88.0 + (-tau / 0.2).exp() * (4.0 * std::f64::consts::PI * tau).sin()
        }
    };
    let write = |name: &str, theta: &dyn Fn(f64) -> f64, stopped: bool| {
        let dir = d.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = String::from("time_s,elbow_angle_deg,other\n");
        for k in 0..=1000 {
            let t = k as f64 * 1e-3;
            csv.push_str(&format!("{t},{},0\n", theta(t)));
        }
        std::fs::write(dir.join("timeseries.csv"), csv).unwrap();
        let summary = if stopped {
            r#"{"complete": false, "stopped_by": "element 7 (part tissue): inverted"}"#
        } else {
            r#"{"complete": true}"#
        };
        std::fs::write(dir.join("summary.json"), summary).unwrap();
        dir
    };
    let delayed = |t: f64| swing(t - 0.012) + 0.5;
    let a = write("a", &swing, false);
    let b = write("b", &delayed, true);
    let png = d.join("overlay.png");
    let o = armsim(&[
        "compare",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--labels",
        "A,B",
        "--out",
        png.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{out} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    // "<label>: peak <deg>° at <s> s, final <deg>°"
    let figures = |label: &str| -> (f64, f64, f64) {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("{label}: peak ")))
            .unwrap_or_else(|| panic!("no line for {label} in {out}"));
        let nums: Vec<f64> = line
            .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
            .filter_map(|w| w.parse().ok())
            .collect();
        (nums[0], nums[1], nums[2])
    };
    let tau = (4.0 * std::f64::consts::PI * 0.2).atan() / (4.0 * std::f64::consts::PI);
    let (pa, ta, fa) = figures("A");
    assert!(
        (ta - (0.1 + tau)).abs() <= 5e-4 + 1e-9,
        "{ta} vs {}",
        0.1 + tau
    );
    assert!((pa - swing(0.1 + tau)).abs() < 2e-3, "{pa}");
    assert!((fa - swing(1.0)).abs() < 1e-3, "{fa}");
    let (pb, tb, _) = figures("B");
    assert!(
        (tb - ta - 0.012).abs() < 1e-9 && (pb - pa - 0.5).abs() < 1e-3,
        "{tb} {pb}"
    );
    assert!(out.contains("(incomplete: element 7"), "{out}");
    let rms = ((0..=1000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            (delayed(t) - swing(t)).powi(2)
        })
        .sum::<f64>()
        / 1001.0)
        .sqrt();
    assert!(
        out.contains(&format!("lag +12 ms, rms {rms:.3}°")),
        "{out} (rms {rms:.3})"
    );
    assert!(is_png(&png));
    // A folder without the angle column, and labels that are not two names.
    std::fs::write(a.join("timeseries.csv"), "time_s,x\n0,1\n").unwrap();
    let o = armsim(&["compare", a.to_str().unwrap(), b.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("timeseries.csv") && err.contains("no column elbow_angle_deg"),
        "{err}"
    );
    let o = armsim(&[
        "compare",
        b.to_str().unwrap(),
        b.to_str().unwrap(),
        "--labels",
        "one",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--labels \"one\""));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_reduced_integrator_runs_the_rigid_hinge_and_refuses_the_deformable_arm() {
    let d = tmp("reduced");
    let out = d.join("results");
    let o = armsim(&[
        "run",
        "32",
        "--integrator",
        "reduced",
        "--in-process",
        "--stop",
        "0.2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out.join("sim32"));
    assert_eq!(s["integrator"], Value::from("reduced"));
    // One step per 1 ms communication step (the FE takes ten).
    assert_eq!(s["fe_steps"].as_u64(), Some(200));
    assert_eq!(s["complete"], Value::Bool(true));
    // Simulation 33 is 32 on the deformable forearm: its hexahedra need the FE.
    let o = armsim(&[
        "run",
        "33",
        "--integrator",
        "reduced",
        "--in-process",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("a hexahedron") && err.contains("use the FE integrator"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
