//! `armsim model` and the CLI's error handling, through the built binary.
//! Expected values come from the paper (Table 1, the 324 / 760 kg cm² inertias,
//! read from `solver/data/upstream/paper_tables.json`) and from docs/model.md §4.3's formula for the
//! balanced co-contraction, not from the code under test.

mod cli_helpers;
use cli_helpers::armsim;

mod upstream;

use std::path::PathBuf;
use std::process::Output;

use serde_json::Value;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn paper() -> Value {
    upstream::paper_tables()
}

fn tmp(tag: &str) -> PathBuf {
    cli_helpers::tmp("cli-model", tag)
}

#[test]
fn model_describes_the_arm_against_the_paper() {
    let o = armsim(&["model"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = serde_json::from_slice(&o.stdout).expect("model prints JSON");
    let muscles = m["muscles"].as_array().unwrap();
    let t = paper();
    let rows = t["muscles"]["rows"].as_array().unwrap();
    assert_eq!(muscles.len(), rows.len());
    for (mu, row) in muscles.iter().zip(rows) {
        // Table 1 columns: name, group, origin, insertion, pcsa_mm2, element_length_mm, l_opt_mm, c_sh.
        assert_eq!(mu["name"], row[0]);
        assert_eq!(mu["group"], row[1]);
        assert!((mu["pcsa_m2"].as_f64().unwrap() - row[4].as_f64().unwrap() * 1e-6).abs() < 1e-12);
        assert!((mu["l_opt_m"].as_f64().unwrap() - row[6].as_f64().unwrap() * 1e-3).abs() < 1e-12);
        // Regression check: each element length at 88° within 5 mm of Table 1 (the
        // derivation solved the end points for these lengths).
        let l = mu["length_at_88_deg_m"].as_f64().unwrap();
        assert!(
            (l - row[5].as_f64().unwrap() * 1e-3).abs() < 5e-3,
            "{}: {l}",
            row[0]
        );
        // Flexors have positive moment arms, extensors negative (docs/model.md §2 sign).
        let r = mu["moment_arm_at_88_deg_m"].as_f64().unwrap();
        assert_eq!(r > 0.0, row[1] == "flexor", "{}: r = {r}", row[0]);
        assert!(r.abs() > 0.005 && r.abs() < 0.1, "{}: r = {r}", row[0]);
    }
    // Regression check: the paper's inertias, which the derivation solved for.
    let la = &m["lower_arm"];
    let inertia = &t["inertia"];
    let i0 = inertia["lower_arm_about_elbow_original_kg_cm2"]
        .as_f64()
        .unwrap()
        * 1e-4;
    let i1 = inertia["lower_arm_about_elbow_with_added_mass_kg_cm2"]
        .as_f64()
        .unwrap()
        * 1e-4;
    assert!((la["inertia_about_elbow_axis_kgm2"].as_f64().unwrap() - i0).abs() < 1e-6);
    assert!(
        (la["inertia_about_elbow_axis_with_hand_mass_kgm2"]
            .as_f64()
            .unwrap()
            - i1)
            .abs()
            < 1e-6
    );
    assert_eq!(
        la["hand_mass_kg"].as_f64(),
        inertia["added_hand_mass_kg"].as_f64()
    );
    let j = &m["joint"];
    let pj = &t["elbow_revolute_joint"];
    assert_eq!(j["type"], "revolute");
    assert_eq!(
        j["stiffness_nm_per_rad"].as_f64(),
        pj["stiffness_nm_per_rad"].as_f64()
    );
    assert_eq!(
        j["stiffness_outside_range_nm_per_rad"].as_f64(),
        pj["stiffness_outside_range_nm_per_rad"].as_f64()
    );
    assert_eq!(j["range_deg"][0].as_f64(), pj["range_deg"][0].as_f64());
    assert_eq!(j["range_deg"][1].as_f64(), pj["range_deg"][1].as_f64());
    assert_eq!(
        j["neutral_angle_deg"].as_f64(),
        pj["initial_flexion_deg"].as_f64()
    );
    let c = &m["capacities"];
    let (mf, me) = (c["m_f_nm"].as_f64().unwrap(), c["m_e_nm"].as_f64().unwrap());
    // Capacities near the paper's calibration (68.8 N m peak flexion, 38.6 extension).
    assert!(
        mf > 55.0 && mf < 75.0 && me > 30.0 && me < 45.0,
        "{mf} {me}"
    );
    let (ce, cf) = (
        c["cocontraction_extensor"].as_f64().unwrap(),
        c["cocontraction_flexor_balanced"].as_f64().unwrap(),
    );
    assert_eq!(ce, 0.05);
    // docs/model.md §4 note: intrinsic damping of a few N m s/rad at the co-contraction
    // activations (≥ 3 N m s/rad needed for a positive phase margin).
    let ss = &m["small_signal_at_88_deg"];
    assert_eq!(ss["flexor_activation"].as_f64(), Some(cf));
    for k in [
        "damping_flexing_nms_per_rad",
        "damping_extending_nms_per_rad",
    ] {
        let b = ss[k].as_f64().unwrap();
        assert!(b > 1.0 && b < 20.0, "{k} = {b}");
    }
    // The paper's ≈ 0.029.
    assert!((cf - 0.029).abs() < 0.002, "{cf}");
    // The muscles' parallel damping D alone at 88°: the paper's D = 4000 N s/m² gives
    // about 0.15 N m s/rad with this arm's moment arms (docs/model.md §4, estimated
    // with a separate 12-muscle prototype): an order of magnitude below the elbow
    // damper the closed loop adds, which the model must say is not the paper's.
    let d = ss["parallel_damping_nms_per_rad"].as_f64().unwrap();
    assert!(d > 0.1 && d < 0.2, "parallel damping {d} N m s/rad");
    let damper = &m["closed_loop_elbow_damper"];
    assert_eq!(damper["in_the_paper"], false);
    assert!(damper["damping_nms_per_rad"].as_f64().unwrap() > 10.0 * d);
}

#[test]
fn help_on_every_command() {
    for args in [
        &["--help"][..],
        &["model", "--help"],
        &["run", "--help"],
        &["matrix", "--help"],
    ] {
        let o = armsim(args);
        assert!(o.status.success(), "{args:?}");
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("Usage: armsim"), "{args:?}: {out}");
    }
}

#[test]
fn bad_simulation_ids_are_clear_one_line_errors() {
    for (id, msg) in [
        (
            "99",
            "armsim: simulation 99 does not exist (Table 3 has 1–34)\n",
        ),
        (
            "0",
            "armsim: simulation 0 does not exist (Table 3 has 1–34)\n",
        ),
    ] {
        let o = armsim(&["run", id]);
        assert!(!o.status.success());
        assert_eq!(stderr(&o), msg);
    }
    // An elbow that does not exist: clap's error (exit code 2) names the choices.
    let o = armsim(&["run", "32", "--elbow", "ball"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("revolute") && stderr(&o).contains("contact"));
    // Neither a number nor a scenario file.
    let o = armsim(&["run", "ten"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("neither a simulation number"),
        "{}",
        stderr(&o)
    );
    // Matrix: the whole list is checked before anything runs.
    let d = tmp("matrix-bad");
    let out = d.join("results");
    let o = armsim(&["matrix", "--sims", "1-35", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("simulation 35"), "{}", stderr(&o));
    assert!(
        !out.exists(),
        "nothing may be written before the list is valid"
    );
    let o = armsim(&["matrix", "--sims", "5-x"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--sims"), "{}", stderr(&o));
}

#[test]
fn arm_option_loads_another_file_and_names_file_and_field_on_error() {
    let d = tmp("arm");
    let bundled = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/arm.json");
    let mut arm: Value = serde_json::from_str(&std::fs::read_to_string(&bundled).unwrap()).unwrap();
    // A valid edit is used: halve one PCSA, and `model` reports it.
    let pcsa = arm["muscles"][0]["pcsa_m2"].as_f64().unwrap();
    arm["muscles"][0]["pcsa_m2"] = Value::from(0.5 * pcsa);
    let ok = d.join("half.json");
    std::fs::write(&ok, serde_json::to_string(&arm).unwrap()).unwrap();
    let o = armsim(&["--arm", ok.to_str().unwrap(), "model"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["muscles"][0]["pcsa_m2"].as_f64(), Some(0.5 * pcsa));
    // An invalid value: the error names the file and the field.
    arm["muscles"][3]["l_opt_m"] = Value::from(-0.1);
    let bad = d.join("bad.json");
    std::fs::write(&bad, serde_json::to_string(&arm).unwrap()).unwrap();
    let o = armsim(&["model", "--arm", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("bad.json") && e.contains("muscles[3].l_opt_m"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1);
    // Malformed JSON and a missing file.
    let broken = d.join("broken.json");
    std::fs::write(&broken, "{\"format\": ").unwrap();
    let o = armsim(&["run", "1", "--arm", broken.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("broken.json"), "{}", stderr(&o));
    let o = armsim(&["model", "--arm", d.join("missing.json").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("missing.json"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn model_describes_the_deformable_lower_arm_and_its_mesh() {
    // The deformable forearm's keys. Independent values: the mesh counts follow from
    // the generator's defaults (8 × 8 cells across, 28 layers, 5 slices per bone:
    // 9·9·29 nodes, 8·8·28 hexahedra, 2·4 beams; the upper-arm sleeve's 2 columns ×
    // 8 cells across, 4 swept and 50 mm / 10 mm = 5 extruded sections: 3·9·9 nodes of
    // its own and 2·8·9 hexahedra); mass and inertia are the rigid arm's within the
    // 2 % the calibration aims for (paper: 324 / 760 kg cm²).
    let o = armsim(&["model", "--lower-arm", "deformable"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = serde_json::from_slice(&o.stdout).unwrap();
    let mesh = &m["mesh"];
    assert_eq!(mesh["sleeve_nodes"], 3 * 9 * 9);
    assert_eq!(mesh["sleeve_solid_elements"], 2 * 8 * 9);
    assert_eq!(mesh["nodes"], 9 * 9 * 29 + 3 * 9 * 9);
    assert_eq!(mesh["solid_elements"], 8 * 8 * 28 + 2 * 8 * 9);
    assert_eq!(mesh["beam_elements"], 8);
    assert_eq!(mesh["rigid_slices"], 10);
    // the 12 muscles and the 8 beams are the other elements
    assert_eq!(mesh["other_elements"], 12 + 8);
    // Regression check of the slice length chosen for it: the flesh, not a beam,
    // sets the step.
    let limiting = mesh["stable_dt_limited_by"].as_str().unwrap();
    assert!(limiting.contains("hex8"), "{limiting}");
    assert_eq!(mesh["added_mass_kg"], 0.0);
    assert!(mesh["stable_dt_s"].as_f64().unwrap() > 1e-6);
    assert!(mesh["min_scaled_jacobian"].as_f64().unwrap() > 0.0);
    // Regression check of the calibration against the paper's inertias.
    let la = &m["lower_arm"];
    let inertia = &paper()["inertia"];
    let paper_kgm2 = |k: &str| inertia[k].as_f64().unwrap() * 1e-4;
    let num = |k: &str| la[k].as_f64().unwrap();
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(rel(num("mass_kg"), 1.347) < 0.02);
    assert!(
        rel(
            num("inertia_about_elbow_axis_kgm2"),
            paper_kgm2("lower_arm_about_elbow_original_kg_cm2")
        ) < 0.02
    );
    assert!(
        rel(
            num("inertia_about_elbow_axis_with_hand_mass_kgm2"),
            paper_kgm2("lower_arm_about_elbow_with_added_mass_kg_cm2")
        ) < 0.02
    );
    let hand = inertia["added_hand_mass_kg"].as_f64().unwrap();
    assert!((num("hand_mass_kg") - hand).abs() < 1e-9);
}
