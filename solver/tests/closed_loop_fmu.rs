//! The closed loop through the packaged FMU (`dist/NeuromuscularController.fmu`, built
//! by `scripts/build_fmu.sh`, which `scripts/test.sh` runs before `cargo test`).

mod cli_helpers;
use cli_helpers::armsim;

mod common;

use std::path::PathBuf;

use common::{fmu_path, with_xml};

use solver::arm::ArmModel;
use solver::cosim::fmu_link::FmuController;
use solver::cosim::master::LinkInputs;
use solver::scenario::closed_loop;
use solver::scenario::{
    ClosedLoopOptions, ClosedLoopScenario, ControllerChoice, LowerArm, RunResult,
};

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("clfmu", tag)
}

fn run(id: u32, controller: ControllerChoice, stop: f64) -> RunResult {
    let s = ClosedLoopScenario::table3(id).unwrap();
    let opts = ClosedLoopOptions {
        controller,
        stop: Some(stop),
        // The controller does not see which lower arm the FE model has; the rigid
        // one keeps the comparison fast (27 defaults to the deformable arm).
        lower_arm: Some(LowerArm::Rigid),
        ..ClosedLoopOptions::default()
    };
    closed_loop::run(&ArmModel::bundled().unwrap(), &s, &opts)
        .unwrap_or_else(|e| panic!("sim {id}: {e}"))
}

#[test]
fn the_fmu_run_and_the_in_process_run_agree() {
    // Both call the same law with the same inputs at the same communication
    // points; the FMU only adds the C ABI. The bound asked of the two paths is 1e-9.
    for (id, stop) in [(27, 0.5), (32, 0.5)] {
        let a = run(id, ControllerChoice::Fmu(fmu_path()), stop);
        let b = run(id, ControllerChoice::InProcess, stop);
        assert!(a.summary["controller"]
            .as_str()
            .unwrap()
            .starts_with("fmu "));
        assert_eq!(b.summary["controller"], "in-process");
        let (ta, tb) = (&a.trace, &b.trace);
        assert_eq!(ta.time.len(), tb.time.len());
        let cl = |t: &solver::scenario::Trace| t.closed_loop.clone().unwrap();
        let (ca, cb) = (cl(ta), cl(tb));
        for (name, x, y) in [
            ("angle", &ta.angle, &tb.angle),
            (
                "flexor_activation",
                &ta.flexor_activation,
                &tb.flexor_activation,
            ),
            (
                "extensor_activation",
                &ta.extensor_activation,
                &tb.extensor_activation,
            ),
            ("moment_demand", &ca.moment_demand, &cb.moment_demand),
        ] {
            let d = x
                .iter()
                .zip(y.iter())
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(d <= 1e-9, "sim {id} {name}: {d}");
        }
        // And the runs are not trivial: the controller acted.
        let moved = ca.moment_demand.iter().fold(0.0f64, |m, u| m.max(u.abs()));
        assert!(moved > 0.1, "sim {id}: |u| max {moved}");
    }
}

#[test]
fn a_missing_variable_or_a_parameter_the_fmu_refuses_is_a_clear_error() {
    let d = tmp("vars");
    let renamed = with_xml(&d, "renamed.fmu", |x| {
        x.replace("name=\"moment_demand\"", "name=\"moment_request\"")
    });
    let arm = ArmModel::bundled().unwrap();
    let s = ClosedLoopScenario::table3(27).unwrap();
    let params = closed_loop::controller_params(&arm, &s);
    let inputs = LinkInputs {
        elbow_angle: arm.theta0(),
        elbow_angle_reference: arm.theta0(),
    };
    let e = FmuController::new(&renamed, &params, 0.0, 1.0, inputs)
        .err()
        .expect("the output is missing");
    assert!(e.contains("moment_demand"), "{e}");
    // The FMU itself rejects a negative delay (fmi2Error when it is set or at
    // initialization): the error carries the FMU's own logged message.
    let bad = controller::Params {
        t_de: -1.0,
        ..params.clone()
    };
    let e = FmuController::new(&fmu_path(), &bad, 0.0, 1.0, inputs)
        .err()
        .expect("the FMU refuses t_de < 0");
    assert!(e.contains("fmi2") && e.contains("t_de"), "{e}");
    // A good one still works afterwards (nothing global was left behind).
    assert!(FmuController::new(&fmu_path(), &params, 0.0, 1.0, inputs).is_ok());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn armsim_run_27_writes_the_closed_loop_results_and_fails_cleanly() {
    let d = tmp("cli");
    let out = d.join("results");
    let fmu = fmu_path();
    let o = armsim(&[
        "run",
        "27",
        "--fmu",
        fmu.to_str().unwrap(),
        "--stop",
        "0.3",
        "--lower-arm",
        "rigid",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.join("sim27");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "time_s",
        "elbow_angle_deg",
        "flexor_activation",
        "extensor_activation",
        "moment_demand_nm",
        "flexor_excitation",
        "extensor_excitation",
    ] {
        assert!(header.split(',').any(|c| c == col), "{col} in {header}");
    }
    assert_eq!(
        csv.lines().count(),
        1 + 301,
        "header + t = 0 + 300 macro steps"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["lower_arm"], "rigid");
    assert_eq!(summary["macro_steps"], 300);
    assert!(summary["controller"]
        .as_str()
        .unwrap()
        .contains("NeuromuscularController.fmu"));
    assert!(std::fs::metadata(dir.join("plot.png")).unwrap().len() > 5000);
    // Without --lower-arm, 27 runs on Table 3's deformable lower arm (10 ms here).
    let def = d.join("default");
    let o = armsim(&[
        "run",
        "27",
        "--fmu",
        fmu.to_str().unwrap(),
        "--stop",
        "0.01",
        "--mesh-every",
        "0",
        "--out",
        def.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(def.join("sim27").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["lower_arm"], "deformable");
    assert!(!def.join("sim27").join("mesh").exists(), "--mesh-every 0");

    // Failures: one line naming the problem, exit 1, nothing written.
    let nothing = d.join("nothing");
    let missing = d.join("no_such.fmu");
    let garbage = d.join("garbage.fmu");
    std::fs::write(&garbage, b"this is not a zip archive").unwrap();
    let guid = with_xml(&d, "guid.fmu", |x| {
        x.replace(
            "{5f1b8c2e-4d3a-4e9b-9a61-2c7d0e8f4a13}",
            "{00000000-0000-0000-0000-000000000000}",
        )
    });
    for (fmu, needle) in [
        (&missing, "no_such.fmu"),
        (&garbage, "garbage.fmu"),
        (&guid, "fmi2Instantiate"),
    ] {
        let o = armsim(&[
            "run",
            "27",
            "--fmu",
            fmu.to_str().unwrap(),
            "--out",
            nothing.to_str().unwrap(),
        ]);
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.starts_with("armsim: ") && e.contains(needle), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(!nothing.exists(), "no results after a failure");
    }
    let _ = std::fs::remove_dir_all(&d);
}
