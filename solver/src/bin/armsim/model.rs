//! `armsim model`: the arm model as JSON, with the deformable lower arm's mesh if
//! asked for.

use serde_json::json;

use solver::arm::fe_model::{
    self, FeArm, FeArmOptions, LowerArmModel, JOINT_RANGE_DEG, JOINT_STIFFNESS,
    JOINT_STIFFNESS_OUTSIDE,
};
use solver::arm::{ArmModel, MuscleGroup};
use solver::fe::Simulation;
use solver::scenario::closed_loop::ELBOW_DAMPER_NMS_PER_RAD;

use crate::args::LowerArmArg;

/// Extensor co-contraction share of docs/model.md §4.3 (paper_tables.json `controller`).
const CO_CONTRACTION_EXTENSOR: f64 = 0.05;

/// `armsim model`: the arm as JSON (SI units, angles in degrees where named).
pub(crate) fn model_json(
    arm: &ArmModel,
    lower_arm: LowerArmArg,
) -> Result<serde_json::Value, String> {
    let t0 = arm.theta0();
    let muscles: Vec<_> = arm
        .muscles()
        .iter()
        .enumerate()
        .map(|(i, m)| {
            json!({
                "name": m.name,
                "group": match m.group { MuscleGroup::Flexor => "flexor", MuscleGroup::Extensor => "extensor" },
                "pcsa_m2": m.pcsa_m2,
                "l_opt_m": m.l_opt_m,
                "c_sh": m.c_sh,
                "length_at_88_deg_m": arm.muscle_length(i, t0),
                "moment_arm_at_88_deg_m": arm.moment_arm(i, t0),
            })
        })
        .collect();
    let la = &arm.data().lower_arm;
    let (p, n) = arm.axis();
    let com = nalgebra::Vector3::from(la.com_m) - p;
    let caps = arm.capacities(CO_CONTRACTION_EXTENSOR);
    // docs/model.md §4 note: the elbow's intrinsic stiffness and damping at 88° with the
    // co-contraction activations, from the muscle law (no joint spring).
    let ss = arm.small_signal(t0, caps.c_f, caps.c_e);
    let mut lower_arm_json = json!({
        "body": "rigid (ulna, radius, hand)",
        "mass_kg": la.mass_kg,
        "com_distance_from_axis_m": (com - n * n.dot(&com)).norm(),
        "inertia_about_elbow_axis_kgm2": arm.lower_arm_inertia(false),
        "hand_mass_kg": la.hand_mass.mass_kg,
        "mass_with_hand_mass_kg": la.mass_kg + la.hand_mass.mass_kg,
        "inertia_about_elbow_axis_with_hand_mass_kgm2": arm.lower_arm_inertia(true),
    });
    let mut mesh_json = None;
    if lower_arm == LowerArmArg::Deformable {
        let (l, m) = deformable_lower_arm_json(arm)?;
        lower_arm_json = l;
        mesh_json = Some(m);
    }
    let mut v = json!({
        "reference_flexion_deg": t0.to_degrees(),
        "muscles": muscles,
        "lower_arm": lower_arm_json,
        "joint": {
            "type": "revolute",
            "axis_point_m": [p.x, p.y, p.z],
            "axis_direction": [n.x, n.y, n.z],
            "neutral_angle_deg": t0.to_degrees(),
            "range_deg": JOINT_RANGE_DEG,
            "stiffness_nm_per_rad": JOINT_STIFFNESS,
            "stiffness_outside_range_nm_per_rad": JOINT_STIFFNESS_OUTSIDE,
        },
        "capacities": {
            "angle_deg": caps.theta0.to_degrees(),
            "m_f_nm": caps.m_f,
            "m_e_nm": caps.m_e,
            "cocontraction_extensor": caps.c_e,
            "cocontraction_flexor_balanced": caps.c_f,
        },
        "small_signal_at_88_deg": {
            "flexor_activation": ss.flexor_activation,
            "extensor_activation": ss.extensor_activation,
            "muscle_stiffness_nm_per_rad": ss.stiffness,
            "damping_flexing_nms_per_rad": ss.damping_flexing,
            "damping_extending_nms_per_rad": ss.damping_extending,
            // The muscles' parallel damping D alone (in both directions of motion):
            // Σ D·PCSA·r²/l_opt.
            "parallel_damping_nms_per_rad": ss.flexor.damping_parallel + ss.extensor.damping_parallel,
        },
        // Not part of the muscle model: the closed loop's stand-in for the damping a
        // rigid arm lacks (docs/closed-loop.md §3).
        "closed_loop_elbow_damper": {
            "damping_nms_per_rad": ELBOW_DAMPER_NMS_PER_RAD,
            "in_the_paper": false,
            "used_in": "closed-loop runs with feedback (27, 29-32, scenario files); not in 26",
        },
    });
    if let Some(m) = mesh_json {
        v["mesh"] = m;
    }
    Ok(v)
}

/// The deformable lower arm's `lower_arm` keys (as the engine assembles the default
/// mesh, without and with the hand mass) and its `mesh` keys.
fn deformable_lower_arm_json(
    arm: &ArmModel,
) -> Result<(serde_json::Value, serde_json::Value), String> {
    let built = |hand_mass: bool| -> Result<(FeArm, Simulation), String> {
        let fe = fe_model::build(
            arm,
            &FeArmOptions {
                hand_mass,
                lower_arm: LowerArmModel::Deformable(Box::default()),
                ..FeArmOptions::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let sim = Simulation::new(&fe.model).map_err(|e| e.to_string())?;
        Ok((fe, sim))
    };
    let (fe, mut sim) = built(false)?;
    let (fe_hand, sim_hand) = built(true)?;
    let (c, n) = (fe.axis_point, fe.axis);
    let without = fe.lower_arm_mass_properties(&sim);
    let with = fe_hand.lower_arm_mass_properties(&sim_hand);
    let d = fe.deformable.as_ref().expect("built deformable");
    let (dt, limiting) = sim.stable_dt().map_err(|e| e.to_string())?;
    let limiting = limiting.map(str::to_string);
    let quality = d.mesh.quality();
    let lower = json!({
        "body": "deformable (ulna and radius as beams between rigid slices, flesh as hexahedra, rigid hand)",
        "mass_kg": without.mass,
        "com_distance_from_axis_m": without.distance_from_axis(&c, &n),
        "inertia_about_elbow_axis_kgm2": without.about_axis(&c, &n),
        "hand_mass_kg": with.mass - without.mass,
        "mass_with_hand_mass_kg": with.mass,
        "inertia_about_elbow_axis_with_hand_mass_kgm2": with.about_axis(&c, &n),
    });
    let mesh = json!({
        "nodes": d.tissue_nodes.len(),
        "solid_elements": d.tissue_elements.len(),
        "other_elements": fe.model.elements.len() - d.tissue_elements.len(),
        "beam_elements": d.beam_elements.len(),
        "rigid_slices": d.slice_body.len(),
        "added_mass_kg": sim.added_mass(),
        // Selective mass scaling of the slices' rotations, about the elbow axis.
        "added_rotary_inertia_kgm2": d.slice_body.len() as f64 * d.mesh.slice_added_inertia,
        "stable_dt_s": dt,
        "stable_dt_limited_by": limiting,
        "min_scaled_jacobian": quality.min_scaled_jacobian,
        // The upper-arm sleeve (within the counts above): upper-arm flesh, fixed to
        // the humerus at its far end, not part of lower_arm.*.
        "sleeve_nodes": d.sleeve_nodes.len(),
        "sleeve_solid_elements": d.sleeve_elements.len(),
        "sleeve_mass_kg": d.mesh.sleeve.as_ref().map_or(0.0, |sl| sl.mass(&d.mesh.nodes, d.mesh.tissue_density)),
    });
    Ok((lower, mesh))
}
