//! Mutated input files, in-process: 14 000 valid decks, scenario files and arm data
//! files, each changed once (`mutation/mod.rs`: wrong types, extreme numbers,
//! missing and unknown fields, deep nesting, cut files, bytes that are not UTF-8),
//! go through the same parse, validation and model building as the CLI and the
//! library. Each must give either an error that names the file and a field (or,
//! for a file that is no longer JSON, the position), or a valid model that builds
//! and runs a little. A panic fails the case (caught with catch_unwind, so the
//! mutation is reported), and so does a message of more than one line (the CLI
//! prints one line).
//!
//! The expectations come from the mutation, not from the code under test: the
//! path it changed, the document before and after it, and the file name given.

mod mutation;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use serde_json::Value;

use mutation::{apply, choose, names_a_field, scenario_seeds, Mutation};
use solver::arm::ArmModel;
use solver::fe::Simulation;
use solver::scenario::closed_loop::{self, ClosedLoopOptions, ClosedLoopScenario};
use solver::scenario::{ElbowJoint, LowerArm};

/// How the outcomes fell: valid models, and errors.
#[derive(Debug, Default)]
struct Tally {
    valid: u32,
    errors: u32,
    /// Cases per mutation kind (choose()'s `kind % 8`).
    kinds: [u32; 8],
}

/// The error, if any, of one file through `check`, with a panic turned into a
/// test failure that shows the mutation.
fn run_case(
    what: &str,
    m: &Mutation,
    check: impl FnOnce() -> Result<(), String>,
) -> Result<Result<(), String>, TestCaseError> {
    catch_unwind(AssertUnwindSafe(check)).map_err(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        TestCaseError::fail(format!("{what}: panic {msg:?} on {m:?}"))
    })
}

/// Runs `cases` mutations of the seeds through `check(file, bytes)`.
fn fuzz(
    name: &str,
    seeds: &[(String, Value)],
    cases: u32,
    check: impl Fn(&str, &[u8]) -> Result<(), String>,
) -> Tally {
    let mut runner = TestRunner::new(Config {
        cases,
        // The cases are generated afresh each run; a failure prints its mutation,
        // which the regression tests below then keep.
        failure_persistence: None,
        ..Config::default()
    });
    let tally = std::cell::RefCell::new(Tally::default());
    let strategy = (0..seeds.len(), any::<u8>(), any::<usize>(), any::<usize>());
    runner
        .run(&strategy, |(s, kind, at, what)| {
            let (file, doc) = &seeds[s];
            let text_len = serde_json::to_string_pretty(doc).unwrap().len();
            let m = choose(doc, text_len, kind, at, what);
            let bytes = apply(doc, &m);
            let outcome = run_case(name, &m, || check(file, &bytes))?;
            let mut t = tally.borrow_mut();
            t.kinds[(kind % 8) as usize] += 1;
            match outcome {
                Ok(()) => t.valid += 1,
                Err(msg) => {
                    t.errors += 1;
                    let mutated: Option<Value> = serde_json::from_slice(&bytes).ok();
                    prop_assert!(
                        msg.contains(file.as_str()),
                        "{name}: the message does not name the file {file}: {msg}\n{m:?}"
                    );
                    prop_assert!(!msg.contains('\n'), "{name}: more than one line: {msg}");
                    prop_assert!(
                        names_a_field(&msg, doc, mutated.as_ref(), &m),
                        "{name}: the message names no field: {msg}\n{m:?}"
                    );
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let t = tally.into_inner();
    eprintln!("{name}: {cases} cases: {t:?}");
    // Both outcomes occur and every kind of mutation was tried: a generator that
    // only ever broke the syntax would test little.
    assert!(t.valid > 0 && t.errors > 0, "{name}: {t:?}");
    assert!(t.kinds.iter().all(|&k| k > 0), "{name}: {t:?}");
    t
}

fn manifest(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// The valid decks of tests/decks and docs/fe-engine.md's example, which has every
/// kind of deck item.
fn deck_seeds() -> Vec<(String, Value)> {
    let mut seeds: Vec<(String, Value)> = [
        "mass_spring.json",
        "pendulum.json",
        "beam_pair.json",
        "solid_single_cube.json",
    ]
    .iter()
    .map(|n| {
        let text = std::fs::read_to_string(manifest(&format!("tests/decks/{n}"))).unwrap();
        (n.to_string(), serde_json::from_str(&text).unwrap())
    })
    .collect();
    let doc = std::fs::read_to_string(manifest("../docs/fe-engine.md")).unwrap();
    let start = doc.find("```json\n").unwrap() + "```json\n".len();
    let end = start + doc[start..].find("```").unwrap();
    seeds.push((
        "fe-engine-example.json".into(),
        serde_json::from_str(&doc[start..end]).unwrap(),
    ));
    seeds
}

/// A deck: parsed, validated, built, and (if it builds) stepped a little.
fn check_deck(file: &str, bytes: &[u8]) -> Result<(), String> {
    let mut sim = Simulation::from_deck_bytes(file, bytes).map_err(|e| e.to_string())?;
    // The engine's own failures while running (a mutated mass of 1e-300 may well
    // blow up) are typed errors too; only a panic would fail here. 20 steps: the
    // step is the deck's, and a mutated end time may be anything.
    for _ in 0..20 {
        if sim.step().is_err() {
            break;
        }
    }
    Ok(())
}

/// A scenario file as `armsim run FILE.json` takes it (parse, checks, checks
/// against the arm); a valid one on the rigid arm with the hinge is then run for
/// one macro step (building the FE arm and the controller). The deformable arm
/// takes about a second to generate, too long for thousands of cases: those stop
/// after the checks, which include the size limits (docs/reliability.md), and
/// `deformable_sizes_are_refused_before_allocating` below covers their build.
fn check_scenario(arm: &ArmModel, file: &str, bytes: &[u8]) -> Result<(), String> {
    let sc =
        ClosedLoopScenario::from_json_bytes(Path::new(file), bytes).map_err(|e| e.to_string())?;
    sc.validate_on(arm).map_err(|e| format!("{file}: {e}"))?;
    if sc.lower_arm == LowerArm::Rigid && sc.elbow_joint == ElbowJoint::Revolute {
        let opts = ClosedLoopOptions {
            stop: Some(1e-3),
            ..ClosedLoopOptions::default()
        };
        // A valid file may still make a run that fails (a pulse of 1e308 N): an
        // error naming the run, which the CLI prints; only a panic fails here.
        let _ = closed_loop::run(arm, &sc, &opts);
    }
    Ok(())
}

#[test]
fn mutated_decks_give_an_error_naming_the_file_and_a_field_or_a_valid_model() {
    fuzz("deck", &deck_seeds(), 6000, check_deck);
}

#[test]
fn mutated_scenario_files_give_an_error_naming_the_file_and_a_field_or_a_valid_run() {
    let arm = ArmModel::bundled().unwrap();
    fuzz("scenario", &scenario_seeds(), 6000, |f, b| {
        check_scenario(&arm, f, b)
    });
}

#[test]
fn mutated_arm_files_give_an_error_naming_the_file_and_a_field_or_a_valid_arm() {
    let text = std::fs::read_to_string(manifest("data/arm.json")).unwrap();
    let seeds = vec![("arm.json".to_string(), serde_json::from_str(&text).unwrap())];
    fuzz("arm", &seeds, 2000, |file, bytes| {
        ArmModel::from_json_bytes(bytes, file)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
}

// ----- Regression cases: what the property tests and reading the checks found.

/// A scenario file: Table 3's row `id` on the rigid arm with `edit` applied to its
/// JSON, through the CLI's checks.
fn scenario_with(id: u32, edit: impl FnOnce(&mut Value)) -> Result<ClosedLoopScenario, String> {
    let mut s = ClosedLoopScenario::table3(id).unwrap();
    s.lower_arm = LowerArm::Rigid;
    let mut v = serde_json::to_value(&s).unwrap();
    edit(&mut v);
    let arm = ArmModel::bundled().unwrap();
    let bytes = serde_json::to_vec(&v).unwrap();
    let sc = ClosedLoopScenario::from_json_bytes(Path::new("s.json"), &bytes)
        .map_err(|e| e.to_string())?;
    sc.validate_on(&arm).map_err(|e| format!("s.json: {e}"))?;
    Ok(sc)
}

#[test]
fn a_facet_count_whose_product_overflows_is_refused() {
    // 2^32 × 2^32 wraps to 0 in a release build's usize product, which passed the
    // "at most 100 000 facets" check and left the generator 2^64 facets to make.
    let err = scenario_with(28, |v| {
        v["lower_arm"] = "deformable".into();
        v["contact_elbow"] = serde_json::json!({"trochlea_facets": [4294967296u64, 4294967296u64]});
    })
    .unwrap_err();
    assert!(
        err.starts_with("s.json: contact_elbow.trochlea_facets: [4294967296, 4294967296] must be"),
        "{err}"
    );
}

#[test]
fn deformable_sizes_are_refused_before_allocating() {
    // Each would ask the generator for a mesh of 10^12 or more elements (or
    // layers); the limits are docs/reliability.md's. The expected messages are the
    // limits' constants as written there.
    let cases: [(&str, Value, &str); 6] = [
        (
            "cross_section_divisions",
            1_000_000_000_000u64.into(),
            "1000000000000 is more than the 32 allowed",
        ),
        (
            "layer_spacing",
            1e-300.into(),
            "1e-300 m is below the 0.002 m allowed",
        ),
        (
            "slices_per_bone",
            1_000_000_000_000u64.into(),
            "1000000000000 is more than the 50 allowed",
        ),
        (
            "sleeve_sweep_divisions",
            33.into(),
            "33 is more than the 32 allowed",
        ),
        // The sleeve's columns are columns of the cross-section's grid (8 of them).
        ("sleeve_columns", 9.into(), "9 is more than the 8 allowed"),
        (
            "tissue_prony",
            serde_json::json!([{"shear_modulus": 1.0, "decay": 0.0}]),
            "",
        ),
    ];
    for (field, value, message) in cases {
        let err = scenario_with(33, |v| {
            v["lower_arm"] = "deformable".into();
            v["deformable_arm"] = serde_json::json!({ field: value });
        })
        .unwrap_err();
        if field == "tissue_prony" {
            // The term's index is in the path (it read `tissue_prony[].decay`).
            assert_eq!(
                err,
                "s.json: deformable_arm.tissue_prony[0].decay: 0 must be > 0"
            );
        } else {
            assert_eq!(
                err,
                format!("s.json: deformable_arm.{field}: {message}"),
                "{field}"
            );
        }
    }
    // The limits themselves pass the checks (32 divisions, 2 mm layers).
    scenario_with(33, |v| {
        v["lower_arm"] = "deformable".into();
        v["deformable_arm"] =
            serde_json::json!({"cross_section_divisions": 32, "layer_spacing": 0.002});
    })
    .unwrap();
}

#[test]
fn a_duration_of_a_million_seconds_is_refused() {
    let err = scenario_with(32, |v| v["duration_s"] = 1e6.into()).unwrap_err();
    assert_eq!(
        err,
        "s.json: duration_s: 1000000 s is longer than the 1000 s a run may last"
    );
}

#[test]
fn an_elbow_damper_too_stiff_to_step_stops_the_run_at_once() {
    // 1e12 N m s/rad: the damper's stable step 2I/c is about 3e-14 s, so one macro
    // step of 1 ms took 3e10 FE steps (the run hung). Now the step floor stops it
    // at t = 0, naming the joint.
    let sc = scenario_with(32, |v| v["elbow_damping_nms_per_rad"] = 1e12.into()).unwrap();
    let arm = ArmModel::bundled().unwrap();
    let opts = ClosedLoopOptions {
        stop: Some(1e-3),
        ..ClosedLoopOptions::default()
    };
    let started = std::time::Instant::now();
    let r = closed_loop::run(&arm, &sc, &opts).unwrap();
    let why = r.stopped.expect("stopped");
    assert!(
        why.contains("is below the shortest allowed, 1e-8 s"),
        "{why}"
    );
    assert!(why.contains("joints[0]"), "{why}");
    assert!(started.elapsed().as_secs() < 10);
}

#[test]
fn a_line_break_in_a_misspelt_key_stays_on_one_line() {
    // `"dura\ntion_s"`: the key holds a line break, which serde's "unknown field"
    // message repeated as it was.
    let text = br#"{"dura\ntion_s": 1}"#;
    let err = ClosedLoopScenario::from_json_bytes(Path::new("s.json"), text).unwrap_err();
    let msg = err.to_string();
    // serde_path_to_error's path ends at the unknown key itself.
    assert!(
        msg.starts_with("s.json: dura\\ntion_s: unknown field `dura\\ntion_s`"),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
}

#[test]
fn an_unknown_field_in_a_deck_element_or_material_is_refused() {
    // Elements and materials are internally tagged enums, which took unknown
    // fields silently (a misspelt "activaton" was dropped).
    let text = std::fs::read_to_string(manifest("tests/decks/mass_spring.json")).unwrap();
    let bad = text.replace("\"stiffness\"", "\"zz\": 1, \"stiffness\"");
    let err = solver::fe::deck::from_str("d.json", &bad)
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("d.json:"), "{err}");
    assert!(err.contains("elements[0]: unknown field `zz`"), "{err}");
}
