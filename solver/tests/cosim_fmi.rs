//! The FMI 2.0 importer (`solver::cosim::fmi`) on the packaged controller FMU,
//! `dist/NeuromuscularController.fmu` (built by `scripts/build_fmu.sh`), and on
//! broken copies of it made in a temporary folder.
//!
//! Expected values: the `controller` crate called directly with the same
//! parameters, inputs and step sizes (the FMU wraps it, docs/fmu.md); the error
//! messages the FMU logs are those of `fmu/src` (docs/fmu.md, "Error behaviour").

mod common;

use std::path::Path;

use common::{entries, fmu_path, with_xml, write_zip};

use solver::cosim::fmi::{
    Causality, FmiError, Fmu, InstanceOptions, LoadOptions, Status, VariableType,
};

const GUID: &str = "{5f1b8c2e-4d3a-4e9b-9a61-2c7d0e8f4a13}";
const BINARY: &str = "binaries/linux64/NeuromuscularController.so";

fn vr(fmu: &Fmu, name: &str, causality: Causality) -> u32 {
    fmu.value_reference(name, &[causality], VariableType::Real)
        .expect("variable")
}

#[test]
fn loads_the_packaged_fmu_and_describes_it() {
    let fmu = Fmu::load_with(
        fmu_path(),
        &LoadOptions {
            expected_guid: Some(GUID.to_string()),
        },
    )
    .expect("load");
    let md = fmu.model_description();
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.model_name, "NeuromuscularController");
    assert_eq!(md.guid, GUID);
    let cs = md.co_simulation.as_ref().expect("co-simulation");
    assert_eq!(cs.model_identifier, "NeuromuscularController");
    assert!(cs.can_handle_variable_communication_step_size);
    // docs/fmu.md: value references 0, 2, 100.
    assert_eq!(vr(&fmu, "elbow_angle", Causality::Input), 0);
    assert_eq!(vr(&fmu, "flexor_activation", Causality::Output), 2);
    assert_eq!(vr(&fmu, "kp", Causality::Parameter), 100);

    // The unpacked folder lives as long as the FMU or an instance of it.
    let dir = fmu.unpacked_dir().to_path_buf();
    assert!(dir.join(BINARY).is_file());
    let inst = fmu
        .instantiate("keeps-it-alive", &InstanceOptions::default())
        .expect("instantiate");
    drop(fmu);
    assert!(dir.is_dir(), "the instance keeps the library and folder");
    drop(inst);
    assert!(!dir.exists(), "{} not removed", dir.display());
}

/// Steps the FMU and `controller::Controller` side by side with irregular step
/// sizes, changing inputs and non-default gains; the outputs agree to 1e-12.
#[test]
fn outputs_equal_the_controller_crate() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let y = vr(&fmu, "elbow_angle", Causality::Input);
    let r = vr(&fmu, "elbow_angle_reference", Causality::Input);
    let gains = [
        vr(&fmu, "kp", Causality::Parameter),
        vr(&fmu, "ki", Causality::Parameter),
        vr(&fmu, "kd", Causality::Parameter),
    ];
    let outs: Vec<u32> = [
        "flexor_activation",
        "extensor_activation",
        "moment_demand",
        "flexor_excitation",
        "extensor_excitation",
        "delayed_elbow_angle",
    ]
    .iter()
    .map(|n| vr(&fmu, n, Causality::Output))
    .collect();

    let (kp, ki, kd) = (50.0, 120.0, 2.5);
    let mut params = controller::Params::default();
    params.set_gains(kp, ki, kd).expect("valid gains");
    let angle = |t: f64| 1.53588974175501 - 0.14 * (t / 0.05).min(1.0) + 0.01 * (37.0 * t).sin();
    let reference = |t: f64| if t < 0.2 { 1.53588974175501 } else { 1.45 };
    let t0 = 0.1;
    let inputs = |t: f64| controller::Inputs {
        elbow_angle: angle(t),
        elbow_angle_reference: reference(t),
    };
    let mut c = controller::Controller::new(params, t0, inputs(t0)).expect("controller");

    let mut inst = fmu
        .instantiate("equivalence", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(t0, None, None).expect("setup");
    inst.set_real(&gains, &[kp, ki, kd]).expect("gains");
    inst.enter_initialization_mode().expect("enter init");
    inst.set_real(&[y, r], &[angle(t0), reference(t0)])
        .expect("inputs");
    inst.exit_initialization_mode().expect("exit init");

    let mut got = vec![0.0; outs.len()];
    let mut t = t0;
    let steps = [1e-3, 2.5e-3, 4e-4, 1e-3, 7e-3, 1e-4];
    let mut k = 0;
    let mut moved = false;
    while t < 0.5 {
        let h = steps[k % steps.len()];
        k += 1;
        inst.set_real(&[y, r], &[angle(t), reference(t)])
            .expect("inputs");
        inst.do_step(t, h, true).expect("step");
        c.do_step(inputs(t), h).expect("controller step");
        t += h;
        inst.get_real(&outs, &mut got).expect("outputs");
        let o = c.outputs();
        let want = [
            o.flexor_activation,
            o.extensor_activation,
            o.moment_demand,
            o.flexor_excitation,
            o.extensor_excitation,
            o.delayed_elbow_angle,
        ];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= 1e-12, "t = {t}: FMU {g} vs controller {w}");
        }
        moved |= (got[0] - 0.02805232558139535).abs() > 1e-3;
    }
    assert!(k > 100 && moved, "the run must exercise the controller");
    inst.terminate().expect("terminate");
}

#[test]
fn a_missing_file_is_an_error_naming_it() {
    let e = Fmu::load("/nonexistent/dir/x.fmu").unwrap_err();
    assert!(matches!(e, FmiError::FileUnreadable { .. }), "{e:?}");
    assert!(e.to_string().contains("/nonexistent/dir/x.fmu"), "{e}");
}

#[test]
fn corrupt_archives_are_typed_errors() {
    let dir = tempfile::tempdir().expect("tempdir");

    // Random bytes (a fixed pseudo-random sequence).
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let junk: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    let p = dir.path().join("junk.fmu");
    std::fs::write(&p, junk).expect("write");
    let e = Fmu::load(&p).unwrap_err();
    assert!(matches!(e, FmiError::NotAZip { .. }), "{e:?}");
    assert!(e.to_string().contains("junk.fmu"), "{e}");

    // A truncated FMU.
    let bytes = std::fs::read(fmu_path()).expect("read FMU");
    let p = dir.path().join("truncated.fmu");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).expect("write");
    assert!(matches!(
        Fmu::load(&p).unwrap_err(),
        FmiError::NotAZip { .. }
    ));

    // No modelDescription.xml.
    let e: Vec<_> = entries()
        .into_iter()
        .filter(|(n, _)| n != "modelDescription.xml")
        .collect();
    let e = Fmu::load(write_zip(dir.path(), "noxml.fmu", &e)).unwrap_err();
    assert!(
        matches!(&e, FmiError::MissingEntry { entry, .. } if entry == "modelDescription.xml"),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("noxml.fmu: the FMU has no modelDescription.xml"),
        "{e}"
    );

    // No binary.
    let e: Vec<_> = entries().into_iter().filter(|(n, _)| n != BINARY).collect();
    let e = Fmu::load(write_zip(dir.path(), "nobinary.fmu", &e)).unwrap_err();
    assert!(
        matches!(&e, FmiError::MissingEntry { entry, .. } if entry == BINARY),
        "{e:?}"
    );
    assert!(e.to_string().contains(BINARY), "{e}");

    // A binary that is not a shared library: dlopen's own message is passed on.
    let e: Vec<_> = entries()
        .into_iter()
        .map(|(n, b)| {
            if n == BINARY {
                (n, b"not an ELF file".to_vec())
            } else {
                (n, b)
            }
        })
        .collect();
    let e = Fmu::load(write_zip(dir.path(), "badelf.fmu", &e)).unwrap_err();
    assert!(matches!(e, FmiError::LibraryLoad { .. }), "{e:?}");
    assert!(e.to_string().contains("NeuromuscularController.so"), "{e}");

    // A zip entry climbing out of the extraction folder.
    let mut e = entries();
    e.push(("../../escaped.txt".to_string(), b"x".to_vec()));
    let e = Fmu::load(write_zip(dir.path(), "traversal.fmu", &e)).unwrap_err();
    assert!(
        matches!(&e, FmiError::PathTraversal { entry, .. } if entry == "../../escaped.txt"),
        "{e:?}"
    );
    assert!(!dir.path().join("escaped.txt").exists());

    // Malformed XML: the error names the entry and a position.
    let e = Fmu::load(with_xml(dir.path(), "badxml.fmu", |t| {
        t.replace("</ModelVariables>", "")
    }))
    .unwrap_err();
    assert!(
        matches!(
            e,
            FmiError::Xml {
                position: Some(_),
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("badxml.fmu!modelDescription.xml:"),
        "{e}"
    );
}

#[test]
fn version_and_capability_checks() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = with_xml(dir.path(), "fmi1.fmu", |t| {
        t.replacen("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"", 1)
    });
    let e = Fmu::load(&p).unwrap_err();
    assert!(
        matches!(&e, FmiError::UnsupportedVersion { found, .. } if found == "1.0"),
        "{e:?}"
    );
    assert!(e.to_string().contains("fmiVersion is \"1.0\""), "{e}");

    let p = with_xml(dir.path(), "me.fmu", |t| {
        t.replacen("<CoSimulation", "<ModelExchange", 1)
    });
    let e = Fmu::load(&p).unwrap_err();
    assert!(matches!(e, FmiError::NoCoSimulation { .. }), "{e:?}");
    assert!(
        e.to_string().contains("does not support co-simulation"),
        "{e}"
    );
}

#[test]
fn guid_mismatches_are_caught_by_us_and_by_the_fmu() {
    // Our check: both GUIDs in the message.
    let e = Fmu::load_with(
        fmu_path(),
        &LoadOptions {
            expected_guid: Some("{00000000-0000-0000-0000-000000000000}".to_string()),
        },
    )
    .unwrap_err();
    assert!(matches!(e, FmiError::GuidMismatch { .. }), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains("{00000000-0000-0000-0000-000000000000}") && text.contains(GUID),
        "{text}"
    );

    // The FMU's check: a copy whose XML declares another GUID loads, but the
    // library refuses fmi2Instantiate and says why (fmu/src/ffi.rs).
    let dir = tempfile::tempdir().expect("tempdir");
    let other = "{11111111-2222-3333-4444-555555555555}";
    let p = with_xml(dir.path(), "guid.fmu", |t| t.replace(GUID, other));
    let fmu = Fmu::load(&p).expect("the XML itself is fine");
    let e = fmu
        .instantiate("wrong-guid", &InstanceOptions::default())
        .unwrap_err();
    let FmiError::InstantiateFailed { ref messages, .. } = e else {
        panic!("{e:?}")
    };
    assert!(
        messages
            .iter()
            .any(|m| m.status == Status::Error && m.text.contains(other) && m.text.contains(GUID)),
        "{messages:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("fmi2Instantiate") && text.contains("returned NULL") && text.contains(other),
        "{text}"
    );
}

#[test]
fn variable_lookup_errors_name_the_variable_and_causalities() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let e = fmu
        .value_reference("elbow_angel", &[Causality::Input], VariableType::Real)
        .unwrap_err();
    assert!(matches!(e, FmiError::UnknownVariable { .. }), "{e:?}");
    assert!(e.to_string().contains("\"elbow_angel\""), "{e}");

    let e = fmu
        .value_reference("flexor_activation", &[Causality::Input], VariableType::Real)
        .unwrap_err();
    assert!(
        matches!(
            e,
            FmiError::WrongCausality {
                found: Causality::Output,
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("\"flexor_activation\"")
            && text.contains("causality output")
            && text.contains("expected input"),
        "{text}"
    );

    let e = fmu
        .value_reference("kp", &[Causality::Parameter], VariableType::Integer)
        .unwrap_err();
    assert!(
        matches!(
            e,
            FmiError::WrongType {
                found: VariableType::Real,
                ..
            }
        ),
        "{e:?}"
    );
}

fn initialized(fmu: &Fmu, name: &str) -> solver::cosim::fmi::Instance {
    let mut inst = fmu
        .instantiate(name, &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(0.0, None, None).expect("setup");
    inst.enter_initialization_mode().expect("enter");
    inst.exit_initialization_mode().expect("exit");
    inst
}

#[test]
fn fmu_errors_carry_the_fmus_message_and_other_instances_keep_working() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let y = vr(&fmu, "elbow_angle", Causality::Input);
    let out = vr(&fmu, "flexor_activation", Causality::Output);
    let mut good = initialized(&fmu, "good");
    let mut bad = initialized(&fmu, "bad");

    // A wrong communication point: the FMU is at t = 0 (docs/fmu.md).
    let e = bad.do_step(0.5, 1e-3, true).unwrap_err();
    let FmiError::Status {
        function,
        status,
        ref messages,
        ..
    } = e
    else {
        panic!("{e:?}")
    };
    assert_eq!((function, status), ("fmi2DoStep", Status::Error));
    assert!(
        messages
            .iter()
            .any(|m| m.text.contains("currentCommunicationPoint")),
        "{messages:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("fmi2DoStep")
            && text.contains("fmi2Error")
            && text.contains("\"bad\"")
            && text.contains("currentCommunicationPoint"),
        "{text}"
    );

    // The other instance is unaffected.
    good.do_step(0.0, 1e-3, true)
        .expect("the good instance steps");
    let mut v = [0.0];
    good.get_real(&[out], &mut v).expect("read");
    assert!(v[0] > 0.0);

    // The failed one recovers with fmi2Reset and runs again.
    bad.reset().expect("reset");
    bad.setup_experiment(0.0, None, None).expect("setup");
    bad.enter_initialization_mode().expect("enter");
    bad.exit_initialization_mode().expect("exit");
    bad.do_step(0.0, 1e-3, true).expect("step after reset");

    // A non-finite input; only the messages of this call are attached.
    let e = good.set_real(&[y], &[f64::NAN]).unwrap_err();
    let FmiError::Status { ref messages, .. } = e else {
        panic!("{e:?}")
    };
    assert_eq!(messages.len(), 1, "{messages:?}");
    assert!(
        messages[0].text.contains("not a finite number"),
        "{messages:?}"
    );
    assert!(!good.messages().is_empty());
}

#[test]
fn invalid_parameters_fail_initialization_with_the_reason() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let t_ne = vr(&fmu, "t_ne", Causality::Parameter);
    let mut inst = fmu
        .instantiate("params", &InstanceOptions::default())
        .expect("instantiate");
    inst.setup_experiment(0.0, Some(1.0), None).expect("setup");
    inst.set_real(&[t_ne], &[-0.01])
        .expect("stored, checked at exit");
    inst.enter_initialization_mode().expect("enter");
    let e = inst.exit_initialization_mode().unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("fmi2ExitInitializationMode")
            && text.contains("t_ne")
            && text.contains("must be > 0"),
        "{text}"
    );
    // Dropping an instance in the error state must not call fmi2Terminate; the
    // FMU would refuse it (and nothing may panic).
    drop(inst);
}

#[test]
fn caller_errors_do_not_reach_the_fmu() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let mut inst = initialized(&fmu, "args");
    let e = inst.set_real(&[0, 1], &[1.0]).unwrap_err();
    assert!(
        matches!(
            e,
            FmiError::InvalidArgument {
                function: "fmi2SetReal",
                ..
            }
        ),
        "{e:?}"
    );
    let e = fmu
        .instantiate("nul\0name", &InstanceOptions::default())
        .unwrap_err();
    assert!(matches!(e, FmiError::InvalidArgument { .. }), "{e:?}");
    // The FMU has Real variables only: an Integer call is refused by the FMU.
    let e = inst.get_integer(&[0], &mut [0]).unwrap_err();
    assert!(
        matches!(
            e,
            FmiError::Status {
                function: "fmi2GetInteger",
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn debug_logging_messages_are_collected_per_instance() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let mut quiet = fmu
        .instantiate("quiet", &InstanceOptions::default())
        .expect("quiet");
    let mut loud = fmu
        .instantiate(
            "loud",
            &InstanceOptions {
                logging_on: true,
                ..InstanceOptions::default()
            },
        )
        .expect("loud");
    for inst in [&mut quiet, &mut loud] {
        inst.setup_experiment(0.0, None, None).expect("setup");
        inst.enter_initialization_mode().expect("enter");
        inst.exit_initialization_mode().expect("exit");
        inst.do_step(0.0, 1e-3, true).expect("step");
    }
    assert!(quiet.messages().is_empty(), "{:?}", quiet.messages());
    let m = loud.messages();
    assert!(
        m.iter()
            .any(|m| m.category == "logCalls" && m.text.contains("fmi2DoStep")),
        "{m:?}"
    );
    assert!(
        m.iter()
            .all(|m| m.instance == "loud" && m.status == Status::Ok),
        "{m:?}"
    );
    // Switching it off at run time.
    loud.set_debug_logging(false, &[]).expect("logging off");
    let n = loud.messages().len();
    loud.do_step(1e-3, 1e-3, true).expect("step");
    assert_eq!(loud.messages().len(), n);
}

#[test]
fn instances_can_move_to_other_threads() {
    let fmu = Fmu::load(fmu_path()).expect("load");
    let handles: Vec<_> = (0..3)
        .map(|i| {
            let fmu = fmu.clone();
            std::thread::spawn(move || {
                let mut inst = initialized(&fmu, &format!("thread{i}"));
                for k in 0..100 {
                    inst.do_step(k as f64 * 1e-3, 1e-3, true).expect("step");
                }
                inst.terminate().expect("terminate");
            })
        })
        .collect();
    for h in handles {
        h.join().expect("no panic");
    }
}

/// Elements and attributes our XML lacks (as other exporters write them) are
/// ignored: the copy loads and runs.
#[test]
fn extra_xml_elements_and_attributes_are_ignored() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = with_xml(dir.path(), "extra.fmu", |t| {
        t.replacen(
            "  <CoSimulation",
            "  <ModelExchange modelIdentifier=\"NeuromuscularController\" canHandleMultipleSetPerTimeInstant=\"false\"/>\n  <CoSimulation vendorFlag=\"1\"",
            1,
        )
        .replacen(
            "<ModelVariables>",
            "<VendorAnnotations><Tool name=\"other\"><Annotations/></Tool></VendorAnnotations>\n  <ModelVariables>",
            1,
        )
        .replacen(
            "</ScalarVariable>",
            "<Annotations><Tool name=\"x\"><Real start=\"9\"/></Tool></Annotations></ScalarVariable>",
            1,
        )
    });
    let fmu = Fmu::load(&p).expect("load");
    let md = fmu.model_description();
    assert!(md.has_model_exchange && md.co_simulation.is_some());
    assert_eq!(md.variables.len(), 22);
    assert_eq!(md.variables[0].start.as_deref(), Some("1.53588974175501"));
    let mut inst = initialized(&fmu, "extra");
    inst.do_step(0.0, 1e-3, true).expect("step");
}

/// `simulate_to_writer` against the controller crate driven by hand with FMPy's
/// co-simulation semantics (docs/cosim.md): the inputs at t_k, linearly
/// interpolated, the value after a discontinuity, set before the step from t_k;
/// a row at t_0 after initialization and after every step.
#[test]
fn simulate_follows_fmpy_semantics() {
    use solver::cosim::simulate::{simulate_to_writer, InputTable, SimulateOptions};
    let fmu = Fmu::load(fmu_path()).expect("load");
    // A ramp of the angle from 0.05 s to 0.15 s, then a jump at 0.2 s; the
    // reference steps at 0.25 s (all on the 1 ms grid).
    let csv = "time,elbow_angle,elbow_angle_reference\n\
               0.05,1.5,1.5\n0.15,1.4,1.5\n0.2,1.4,1.5\n0.2,1.3,1.5\n0.25,1.3,1.5\n0.25,1.3,1.45\n";
    let table = InputTable::parse(csv, Path::new("in.csv")).expect("table");
    let options = SimulateOptions {
        start: Some(0.0),
        stop: 0.4,
        step: 1e-3,
        input: Some(table),
        set: vec!["kd=2".to_string()],
        log: false,
        call_timeout: None,
    };
    let mut out = Vec::new();
    let summary = simulate_to_writer(&fmu, &options, &mut out, Path::new("mem")).expect("simulate");
    assert_eq!((summary.steps, summary.rows), (400, 401));
    let text = String::from_utf8(out).expect("utf-8");
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().expect("number")).collect())
        .collect();

    // By hand: y(t) and r(t), with right-hand values at 0.2 and 0.25.
    let y = |t: f64| {
        if t <= 0.05 {
            1.5
        } else if t < 0.15 {
            1.5 - 0.1 * (t - 0.05) / 0.1
        } else if t < 0.2 - 1e-12 {
            1.4
        } else {
            1.3
        }
    };
    let r = |t: f64| if t < 0.25 - 1e-12 { 1.5 } else { 1.45 };
    let inputs = |t: f64| controller::Inputs {
        elbow_angle: y(t),
        elbow_angle_reference: r(t),
    };
    let mut params = controller::Params::default();
    params.set_gains(params.kp, params.ki, 2.0).expect("gains");
    // At initialization FMPy applies the inputs without the after-event rule; at
    // t = 0 both rules agree (before the first row).
    let mut c = controller::Controller::new(params, 0.0, inputs(0.0)).expect("controller");
    let check = |k: usize, o: controller::Outputs, row: &[f64]| {
        let want = [
            o.flexor_activation,
            o.extensor_activation,
            o.moment_demand,
            o.flexor_excitation,
            o.extensor_excitation,
            o.delayed_elbow_angle,
        ];
        assert_eq!(row[0], k as f64 * 1e-3, "time of row {k}");
        for (g, w) in row[1..].iter().zip(want) {
            // Interpolation rounding (FMPy's weights vs the formula above) only.
            assert!((g - w).abs() <= 1e-10, "row {k}: {g} vs {w}");
        }
    };
    check(0, c.outputs(), &rows[0]);
    for k in 0..400 {
        let t = k as f64 * 1e-3;
        let h = (k + 1) as f64 * 1e-3 - t;
        c.do_step(inputs(t), h).expect("step");
        check(k + 1, c.outputs(), &rows[k + 1]);
    }
    // The run reacted to the inputs.
    assert!(rows[400][3].abs() > 1.0, "{:?}", rows[400]);
}
