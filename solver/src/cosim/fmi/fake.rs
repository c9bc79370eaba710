//! A fake FMU for the unit tests of the importer's status handling and time
//! limit: its fmi2 functions are Rust functions, so it can return what pythonfmu's
//! slaves cannot (fmi2Error, fmi2Pending from fmi2DoStep) and hang on demand.
//!
//! The fault is in the instance name, `<fault>@<step>`: the do_step call number
//! `<step>` (from 0) returns that status (`discard`, `error`, `fatal`, `pending`)
//! or sleeps 30 s (`hang`); every other call returns fmi2OK, and fmi2GetReal gives
//! 1.0 for every variable.

use std::ffi::CStr;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use fmi_sys::fmi2::*;

use super::library::{Api, Loaded};
use super::{FmiError, Instance, InstanceOptions, ModelDescription, Status};

struct State {
    fault: Option<(String, usize)>,
    steps: usize,
}

unsafe extern "C" fn instantiate(
    name: fmi2String,
    _ty: fmi2Type,
    _guid: fmi2String,
    _resources: fmi2String,
    _functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    _logging: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: the importer passes a NUL-terminated name.
    let name = unsafe { CStr::from_ptr(name) }.to_string_lossy();
    let fault = name
        .split_once('@')
        .map(|(f, at)| (f.to_string(), at.parse().expect("the fault's step")));
    Box::into_raw(Box::new(State { fault, steps: 0 })) as fmi2Component
}

unsafe extern "C" fn free_instance(c: fmi2Component) {
    // SAFETY: `c` came from `instantiate` and is freed once.
    drop(unsafe { Box::from_raw(c as *mut State) });
}

unsafe extern "C" fn do_step(
    c: fmi2Component,
    _t: f64,
    _h: f64,
    _no_set: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: a live component of `instantiate`, one call at a time.
    let state = unsafe { &mut *(c as *mut State) };
    let k = state.steps;
    state.steps += 1;
    match &state.fault {
        Some((fault, at)) if *at == k => match fault.as_str() {
            "discard" => fmi2Status_fmi2Discard,
            "error" => fmi2Status_fmi2Error,
            "fatal" => fmi2Status_fmi2Fatal,
            "pending" => fmi2Status_fmi2Pending,
            "hang" => {
                std::thread::sleep(Duration::from_secs(30));
                fmi2Status_fmi2OK
            }
            other => panic!("unknown fault {other}"),
        },
        _ => fmi2Status_fmi2OK,
    }
}

unsafe extern "C" fn get_real(
    _c: fmi2Component,
    _vr: *const fmi2ValueReference,
    n: usize,
    values: *mut fmi2Real,
) -> fmi2Status {
    for i in 0..n {
        // SAFETY: the importer passes `n` writable values.
        unsafe { *values.add(i) = 1.0 };
    }
    fmi2Status_fmi2OK
}

unsafe extern "C" fn ok(_c: fmi2Component) -> fmi2Status {
    fmi2Status_fmi2OK
}
unsafe extern "C" fn ok_logging(
    _c: fmi2Component,
    _on: fmi2Boolean,
    _n: usize,
    _cat: *const fmi2String,
) -> fmi2Status {
    fmi2Status_fmi2OK
}
unsafe extern "C" fn ok_setup(
    _c: fmi2Component,
    _a: fmi2Boolean,
    _tol: f64,
    _t0: f64,
    _b: fmi2Boolean,
    _t1: f64,
) -> fmi2Status {
    fmi2Status_fmi2OK
}
unsafe extern "C" fn ok_get<T>(
    _c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _v: *mut T,
) -> fmi2Status {
    fmi2Status_fmi2OK
}
unsafe extern "C" fn ok_set<T>(
    _c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _v: *const T,
) -> fmi2Status {
    fmi2Status_fmi2OK
}

const MODEL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Fake" guid="{fake}">
  <CoSimulation modelIdentifier="fake"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
"#;

fn fake() -> Arc<Loaded> {
    let api = Api {
        instantiate,
        free_instance,
        set_debug_logging: ok_logging,
        setup_experiment: ok_setup,
        enter_initialization_mode: ok,
        exit_initialization_mode: ok,
        terminate: ok,
        reset: ok,
        get_real,
        get_integer: ok_get::<fmi2Integer>,
        get_boolean: ok_get::<fmi2Boolean>,
        get_string: ok_get::<fmi2String>,
        set_real: ok_set::<fmi2Real>,
        set_integer: ok_set::<fmi2Integer>,
        set_boolean: ok_set::<fmi2Boolean>,
        set_string: ok_set::<fmi2String>,
        do_step,
    };
    let md = ModelDescription::parse(MODEL, Path::new("fake.fmu!modelDescription.xml"))
        .expect("the fake's model description");
    Arc::new(Loaded::fake(api, md))
}

/// An initialized instance of the fake, with `fault` and the call time limit.
fn initialized(fault: &str, call_timeout: Option<Duration>) -> Instance {
    let options = InstanceOptions {
        call_timeout,
        ..InstanceOptions::default()
    };
    let mut inst = Instance::new(fake(), fault, &options).expect("instantiate");
    inst.setup_experiment(0.0, Some(1.0), None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

#[test]
fn every_failing_status_of_do_step_is_an_error_naming_function_status_and_instance() {
    // With and without the watchdog's worker: the same answers.
    for timeout in [None, Some(Duration::from_secs(10))] {
        for (fault, status, text) in [
            ("discard", Status::Discard, "fmi2Discard"),
            ("error", Status::Error, "fmi2Error"),
            ("fatal", Status::Fatal, "fmi2Fatal"),
            // An asynchronous step: armsim does not poll fmi2GetStatus.
            ("pending", Status::Pending, "fmi2Pending"),
        ] {
            let name = format!("{fault}@2");
            let mut inst = initialized(&name, timeout);
            let mut y = [0.0];
            for _ in 0..2 {
                inst.do_step(0.0, 0.1, true)
                    .expect("the steps before the fault");
                inst.get_real(&[1], &mut y).unwrap();
                assert_eq!(y, [1.0]);
            }
            let e = inst.do_step(0.2, 0.1, true).unwrap_err();
            match &e {
                FmiError::Status {
                    function,
                    instance,
                    status: s,
                    ..
                } => assert_eq!(
                    (*function, instance.as_str(), *s),
                    ("fmi2DoStep", name.as_str(), status)
                ),
                other => panic!("{fault}: {other:?}"),
            }
            let msg = e.to_string();
            assert!(
                msg.contains("fmi2DoStep") && msg.contains(text) && msg.contains(&name),
                "{msg}"
            );
            // After fmi2Fatal nothing more may be called (FMI 2.0 §2.1.3).
            if status == Status::Fatal {
                let e = inst.get_real(&[1], &mut y).unwrap_err();
                assert!(matches!(e, FmiError::InstanceUnusable { .. }), "{e:?}");
            }
        }
    }
}

#[test]
fn a_hung_do_step_is_abandoned_after_the_limit_and_the_instance_refuses_more() {
    let limit = Duration::from_millis(200);
    let mut inst = initialized("hang@1", Some(limit));
    inst.do_step(0.0, 0.1, true).unwrap();
    let started = Instant::now();
    let e = inst.do_step(0.1, 0.1, true).unwrap_err();
    let waited = started.elapsed();
    // The limit, not the fake's 30 s sleep (generous bound for a loaded machine).
    assert!(
        waited >= limit && waited < Duration::from_secs(10),
        "{waited:?}"
    );
    match &e {
        FmiError::TimedOut {
            function, seconds, ..
        } => assert_eq!((*function, *seconds), ("fmi2DoStep", 0.2)),
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("did not return within 0.2 s"), "{e}");
    // Nothing more is called: the worker is still inside the FMU.
    let e = inst.get_real(&[1], &mut [0.0]).unwrap_err();
    assert!(e.to_string().contains("abandoned"), "{e}");
    // Dropping neither waits for the worker nor frees what the FMU still holds.
    let t = Instant::now();
    drop(inst);
    assert!(t.elapsed() < Duration::from_secs(5));
    assert!(super::any_call_abandoned());
}
