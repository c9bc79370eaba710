//! The deformable lower arm as an FE model (`arm::fe_model` with
//! `LowerArmModel::Deformable`, `arm::deformable::fe_parts`): what the engine
//! assembles against what the generator computed, where the muscles insert, and a
//! shortened closed-loop run with its mesh files. The long runs (2 s) are
//! benchmarks and `armsim run 33`, not tests.

use solver::arm::deformable::{Bone, DeformableArmParams, MassSum, SliceKind};
use solver::arm::fe_model::{self, FeArm, FeArmOptions, LowerArmModel, LOWER_ARM_BODY};
use solver::arm::ArmModel;
use solver::fe::Simulation;
use solver::scenario::{self, ClosedLoopOptions, LowerArm, RunOptions};

fn deformable(hand_mass: bool) -> (ArmModel, FeArm, Simulation) {
    let arm = ArmModel::bundled().unwrap();
    let fe = fe_model::build(
        &arm,
        &FeArmOptions {
            hand_mass,
            lower_arm: LowerArmModel::Deformable(Box::default()),
            ..FeArmOptions::default()
        },
    )
    .unwrap();
    let sim = Simulation::new(&fe.model).unwrap();
    (arm, fe, sim)
}

#[test]
fn the_engine_assembles_the_mass_the_generator_computed() {
    // Two accountings of the same arm. The generator: each element's flesh at ρ times
    // its share outside the bones (6³ samples), by 2 × 2 × 2 Gauss quadrature, plus
    // the slices' cylinders. The engine: every element at full ρ lumped to its 8
    // nodes, the nodes tied to a slice summed into its body with the slice's excess
    // lump (bone − displaced flesh), the free nodes as point masses. They differ by
    // the share's sampling (mass, ~0.1 %) and by lumping: the second moment of a
    // lumped element exceeds the consistent one by about Σ m h²/12 over its size h ≈
    // 10 mm, relative to m r² at r ≈ 0.12 m: ≈ 0.6 % at most for the inertia and less
    // for the centre of mass (lumping keeps first moments exactly).
    for hand_mass in [false, true] {
        let (_, fe, sim) = deformable(hand_mass);
        let (c, n) = (fe.axis_point, fe.axis);
        let engine = fe.lower_arm_mass_properties(&sim);
        let d = fe.deformable.as_ref().unwrap();
        // The sleeve (upper-arm flesh) lumps its first ring's consistent share onto the
        // forearm's proximal section, which turns with the lower arm: add those masses
        // at their nodes to the generator's forearm.
        let mut sum = MassSum::new(d.mesh.frame.origin);
        sum.add(&d.mesh.mass_properties(hand_mass));
        let sleeve = d
            .mesh
            .sleeve
            .as_ref()
            .expect("the default arm has its sleeve");
        let shared = sleeve.mass_on_shared_nodes(&d.mesh.nodes, d.mesh.tissue_density);
        assert_eq!(shared.len(), 3 * 9, "the band's 3 rows of 9 nodes");
        for (k, m) in shared {
            sum.add_point(m, &d.mesh.nodes[k]);
        }
        let gen = sum.finish();
        // the model is built at 88° = the generator's posture: no rotation between them
        let (fr_c, fr_n) = (d.mesh.frame.origin, d.mesh.frame.axis);
        assert!((fr_c - c).norm() < 1e-12 && (fr_n - n).norm() < 1e-12);
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(
            rel(engine.mass, gen.mass) < 2e-3,
            "mass {} vs {}",
            engine.mass,
            gen.mass
        );
        assert!(
            rel(
                engine.distance_from_axis(&c, &n),
                gen.distance_from_axis(&c, &n)
            ) < 3e-3,
            "COM {} vs {}",
            engine.distance_from_axis(&c, &n),
            gen.distance_from_axis(&c, &n)
        );
        assert!(
            rel(engine.about_axis(&c, &n), gen.about_axis(&c, &n)) < 6e-3,
            "inertia {} vs {}",
            engine.about_axis(&c, &n),
            gen.about_axis(&c, &n)
        );
        // FeArm reports the pieces' own sum (full-density flesh + lumps): the engine's
        // nodal lumping of the same masses keeps the mass exactly.
        assert!(rel(engine.mass, d.mass_properties.mass) < 1e-9);
    }
}

#[test]
fn regression_the_calibrated_arm_has_the_rigid_lower_arms_mass_and_inertia() {
    // Regression of the calibration (the circumferences were solved for these): mass
    // and inertia about the elbow axis within the 2 % asked for, as the engine
    // assembles them; the centre of mass is short of the rigid arm's 0.140 m (a
    // tapered forearm cannot reach it, docs/deformable-arm.md §5).
    let arm = ArmModel::bundled().unwrap();
    for hand_mass in [false, true] {
        let (_, fe, sim) = deformable(hand_mass);
        let mp = fe.lower_arm_mass_properties(&sim);
        let (c, n) = (fe.axis_point, fe.axis);
        let la = &arm.data().lower_arm;
        let mass = la.mass_kg + if hand_mass { la.hand_mass.mass_kg } else { 0.0 };
        assert!((mp.mass / mass - 1.0).abs() < 0.02, "{} vs {mass}", mp.mass);
        let i = arm.lower_arm_inertia(hand_mass);
        assert!(
            (mp.about_axis(&c, &n) / i - 1.0).abs() < 0.02,
            "{} vs {i}",
            mp.about_axis(&c, &n)
        );
        if !hand_mass {
            let com = mp.distance_from_axis(&c, &n);
            assert!((0.115..0.123).contains(&com), "{com}");
        }
    }
}

#[test]
fn the_elbow_turns_the_proximal_ulna_patch_and_muscles_insert_on_their_bones() {
    let (_, fe, sim) = deformable(false);
    let d = fe.deformable.as_ref().unwrap();
    let slice_of_body = |b: usize| {
        let s = d.slice_body.iter().position(|&x| x == b).unwrap();
        &d.mesh.slices[s]
    };
    assert_eq!(
        slice_of_body(LOWER_ARM_BODY).kind,
        SliceKind::ProximalUlnaPatch
    );
    // Each insertion node is slaved to a slice of the bone the muscle inserts on
    // (anatomy: biceps on the radial tuberosity, brachialis on the ulnar tuberosity,
    // brachioradialis on the distal radius, pronator teres mid-radius, the triceps on
    // the olecranon, i.e. the proximal ulna patch).
    let model = sim.model();
    for (i, &e) in fe.muscle_elements.iter().enumerate() {
        let solver::fe::model::Element::Muscle {
            name, insertion, ..
        } = &model.elements[e]
        else {
            panic!("element {e} is not a muscle")
        };
        let body = sim
            .bodies()
            .iter()
            .position(|b| b.nodes.contains(insertion))
            .unwrap_or_else(|| panic!("{name}: insertion node {insertion} is not slaved"));
        let slice = slice_of_body(body);
        let expected = match name.as_str() {
            n if n.starts_with("biceps") || n == "brachioradialis" || n == "pronator_teres" => {
                Bone::Radius
            }
            n if n.starts_with("brachialis") || n.starts_with("triceps") => Bone::Ulna,
            _ => continue,
        };
        assert_eq!(slice.bone, expected, "{name} (muscle {i})");
        if name.starts_with("triceps") {
            assert_eq!(slice.kind, SliceKind::ProximalUlnaPatch, "{name}");
        }
        if name == "brachioradialis" {
            // the base of the radial styloid: the distal slice (the last fifth)
            let slices = DeformableArmParams::default().slices_per_bone;
            assert!(
                slice.index_in_bone + 1 == slices,
                "{name}: slice {}",
                slice.index_in_bone
            );
        }
    }
    // every slice body holds at least three tissue nodes (a patch, not a point)
    for &b in &d.slice_body {
        assert!(sim.bodies()[b].nodes.len() >= 3, "body {b}");
    }
}

#[test]
fn added_rotary_inertia_sets_the_step_and_is_counted() {
    // Without the slices' added rotary inertia a slice's rotation (a muscle pulling
    // off its axis, a beam bending, the elbow damper on the proximal patch: bound
    // 2I/c) sets the step, well below what the flesh allows. The flesh's own bound is
    // the step with a rotary inertia so large (1e-3 kg m² per slice) that no rotation
    // limits it: a hexahedron then sets it. With the default 3e-5 kg m² the step is
    // within 10 % of that (a regression check of the value chosen for it: 0.92 was
    // measured with the hand mass and the damper), also with the hand mass and the closed loop's
    // 2.6 N m s/rad elbow damper (simulation 33's arm). The added inertia is part of
    // the inertia the regression test above checks.
    let arm = ArmModel::bundled().unwrap();
    let dt = |added: f64, closed_loop: bool| {
        let fe = fe_model::build(
            &arm,
            &FeArmOptions {
                lower_arm: LowerArmModel::Deformable(Box::new(DeformableArmParams {
                    slice_added_inertia: added,
                    ..DeformableArmParams::default()
                })),
                flexor_activation: 0.03,
                extensor_activation: 0.05,
                hand_mass: closed_loop,
                elbow_damping: if closed_loop { 2.6 } else { 0.0 },
                ..FeArmOptions::default()
            },
        )
        .unwrap();
        let mut sim = Simulation::new(&fe.model).unwrap();
        let (dt, limiting) = sim.stable_dt().unwrap();
        (dt, limiting.unwrap_or_default().to_string())
    };
    let default = DeformableArmParams::default().slice_added_inertia;
    for closed_loop in [false, true] {
        let flesh = dt(1e-3, closed_loop);
        assert!(flesh.1.contains("hex8"), "{flesh:?}");
        let (bare, scaled) = (dt(0.0, closed_loop), dt(default, closed_loop));
        assert!(bare.0 < 0.8 * flesh.0, "{bare:?} against {flesh:?}");
        assert!(scaled.0 > 0.9 * flesh.0, "{scaled:?} against {flesh:?}");
    }
}

#[test]
fn a_short_closed_loop_run_on_the_deformable_arm_holds_and_writes_its_mesh() {
    // Simulation 27 for 20 ms on the deformable arm: gravity is on from t = 0, the
    // controller's delay is 34 ms, so the arm falls freely at first: the angle moves
    // by about ½ (g·r/(I/m))·t² — with m g r = 1.35·9.81·0.12 ≈ 1.6 N m on
    // I ≈ 0.032 kg m² resisted by the co-contraction's stiffness, well under 2° in
    // 20 ms (1.6/0.032·0.02²/2 = 0.01 rad = 0.6°). And the mesh files: a snapshot
    // at 0, 10 and 20 ms and the series listing them.
    let arm = ArmModel::bundled().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("mesh");
    let r = scenario::run(
        &arm,
        27,
        &RunOptions {
            lower_arm: Some(LowerArm::Deformable),
            closed_loop: ClosedLoopOptions {
                stop: Some(0.02),
                mesh: Some((mesh.clone(), 0.01)),
                ..ClosedLoopOptions::default()
            },
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert_eq!(r.summary["lower_arm"], "deformable");
    let angle = r.trace.angle.last().copied().unwrap().to_degrees();
    assert!((angle - 88.0).abs() < 2.0, "{angle}");
    for k in 0..3 {
        assert!(
            mesh.join(format!("mesh_{k:05}.vtu")).is_file(),
            "snapshot {k}"
        );
    }
    let pvd = std::fs::read_to_string(mesh.join("mesh.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 3, "{pvd}");
}

#[test]
fn a_scenario_file_sets_the_generators_parameters() {
    // `deformable_arm` in a scenario file reaches the generator: without the sleeve
    // (`sleeve_length` 0) and with a coarser cross-section (6 × 6 instead of 8 × 8)
    // the mesh files hold 6·6·28 hexahedra (the layers are unchanged: 28 of ≈ 9.8 mm
    // over the forearm's 275 mm) instead of the default's 8·8·28 + the sleeve's 144.
    // A parameter the generator does not know, or one given for the rigid arm, is an
    // error naming the field.
    use solver::scenario::ClosedLoopScenario;
    use vtkio::model::{CellType, DataSet, Piece, Vtk};
    let arm = ArmModel::bundled().unwrap();
    let hexes_of = |json: &str| -> Result<usize, String> {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("s.json");
        std::fs::write(&file, json).unwrap();
        let s = ClosedLoopScenario::from_json_file(&file).map_err(|e| e.to_string())?;
        let mesh = dir.path().join("mesh");
        let r = scenario::closed_loop::run(
            &arm,
            &s,
            &ClosedLoopOptions {
                stop: Some(0.002),
                mesh: Some((mesh.clone(), 0.01)),
                ..ClosedLoopOptions::default()
            },
        )
        .map_err(|e| e.to_string())?;
        assert_eq!(r.summary["lower_arm"], "deformable");
        let vtk = Vtk::import(mesh.join("mesh_00000.vtu")).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not an unstructured grid")
        };
        let Piece::Inline(piece) = &pieces[0] else {
            panic!("not inline")
        };
        Ok(piece
            .cells
            .types
            .iter()
            .filter(|&&t| t == CellType::Hexahedron)
            .count())
    };
    let base = r#"{"load_case": "gravity", "duration_s": 0.01, "load": "gravity",
        "gains": {"kp": 34, "ki": 97, "kd": 1.5}, "lower_arm": "LOWER""#;
    let file = |lower: &str, extra: &str| format!("{}{extra}}}", base.replace("LOWER", lower));
    assert_eq!(hexes_of(&file("deformable", "")).unwrap(), 8 * 8 * 28 + 144);
    let coarse = r#", "deformable_arm": {"sleeve_length": 0.0, "cross_section_divisions": 6}"#;
    assert_eq!(hexes_of(&file("deformable", coarse)).unwrap(), 6 * 6 * 28);
    let err = hexes_of(&file(
        "deformable",
        r#", "deformable_arm": {"mesh_size": 1}"#,
    ))
    .unwrap_err();
    assert!(err.contains("s.json") && err.contains("mesh_size"), "{err}");
    let err = hexes_of(&file("rigid", coarse)).unwrap_err();
    assert!(
        err.contains("deformable_arm") && err.contains("rigid"),
        "{err}"
    );
}
