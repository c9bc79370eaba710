//! Passive simulations 1–4 (docs/model.md §7): the lower arm driven 88° → turn →
//! 88° with no muscle activation, and the figures of merit of the moment–angle loop
//! (definitions in `docs/armsim.md`).

use serde_json::{json, Map, Value};

use super::analysis::{
    fit_line, hysteresis_loop_area, neutral_and_stiffness, quasi_static_curve,
    rate_dependent_moment, value_at_crossing,
};
use super::prescribed::run_prescribed;
use super::{
    round, ElbowJoint, OpenLoopRun, Profile, ScenarioError, Schedule, Trace, NO_ACTIVATION,
};
use crate::arm::fe_model::{self, joint_spring_stiffness};

/// Runs passive simulation `id` (to `turn_deg` and back in `duration`, with or
/// without the parallel damping D) and writes its figures into `summary`.
pub(super) fn run(
    row: &OpenLoopRun,
    turn_deg: f64,
    muscle_damping: bool,
    summary: &mut Map<String, Value>,
) -> Result<Trace, ScenarioError> {
    let (arm, id, duration, opts) = (row.arm, row.id, row.duration, row.opts);
    let theta0 = arm.theta0();
    let profile = Profile::ThereAndBack {
        start: theta0,
        turn: turn_deg.to_radians(),
        duration,
    };
    let tr = run_prescribed(
        arm,
        &profile,
        &Schedule::Baseline {
            baseline: NO_ACTIVATION,
        },
        duration,
        muscle_damping,
        opts,
        id,
    )?;
    let curve = quasi_static_curve(&tr);
    let qs: Vec<(f64, f64)> = curve.iter().map(|c| (c.0, c.1)).collect();
    summary.insert("muscle_damping".into(), json!(muscle_damping));
    summary.insert("turn_angle_deg".into(), json!(turn_deg));
    // The same fit of the second measure, the muscles' and the joint spring's
    // moments summed: on the rigid lower arm it repeats the drive's (the two
    // measures agree); on the deformable one the difference is what the flesh adds
    // (the sleeve across the elbow, the flesh lagging the driven patch).
    let by_elements = Trace {
        moment: tr.element_moment.clone(),
        moment_angle: tr.angle.clone(),
        ..tr.clone()
    };
    let qs_elements: Vec<(f64, f64)> = quasi_static_curve(&by_elements)
        .iter()
        .map(|c| (c.0, c.1))
        .collect();
    // Fitted over the drive's window (the curves share their grid of whole degrees).
    let drive_fit = neutral_and_stiffness(&qs);
    let elements = drive_fit.as_ref().and_then(|drive| {
        let near: Vec<(f64, f64)> = qs_elements
            .iter()
            .copied()
            .filter(|p| drive.window_deg.contains(&p.0))
            .collect();
        fit_line(&near).map(|(slope_per_deg, _)| (drive, -slope_per_deg.to_degrees()))
    });
    if let Some((drive, elements)) = elements {
        summary.insert(
            "passive_stiffness_elements_nm_per_rad".into(),
            round(elements, 4),
        );
        summary.insert(
            "passive_stiffness_drive_minus_elements_nm_per_rad".into(),
            round(drive.stiffness - elements, 4),
        );
    }
    if let Some(fit) = drive_fit {
        let (neutral, k, at) = (fit.neutral_deg, fit.stiffness, fit.at_deg);
        summary.insert(
            "neutral_angle_deg".into(),
            neutral.map_or(Value::Null, |x| round(x, 3)),
        );
        summary.insert("neutral_angle_in_range".into(), json!(neutral.is_some()));
        summary.insert("passive_stiffness_nm_per_rad".into(), round(k, 4));
        // The hinge's spring is part of the total; the contact elbow has none (its
        // bones, cartilage and ligaments resist instead, and are not muscles).
        let hinge = opts.elbow.unwrap_or(ElbowJoint::Revolute) == ElbowJoint::Revolute;
        if hinge {
            summary.insert(
                "passive_stiffness_muscles_nm_per_rad".into(),
                round(k - joint_spring_stiffness(at), 4),
            );
        }
        summary.insert("stiffness_angle_deg".into(), round(at, 3));
        // Independent estimate from the arm's static law (no FE): the static
        // parallel-elastic moment (ArmModel::small_signal at activation 0)
        // fitted over the same window, plus the joint spring.
        let static_curve: Vec<(f64, f64)> = fit
            .window_deg
            .iter()
            .map(|&d| {
                let s = arm.small_signal(d.to_radians(), NO_ACTIVATION, NO_ACTIVATION);
                (d, s.moment)
            })
            .collect();
        if let Some((slope_per_deg, _)) = fit_line(&static_curve) {
            // The arm model's muscles, plus the hinge's spring where there is one.
            let spring = if hinge {
                fe_model::JOINT_STIFFNESS
            } else {
                0.0
            };
            summary.insert(
                "passive_stiffness_arm_model_nm_per_rad".into(),
                round(-slope_per_deg.to_degrees() + spring, 4),
            );
        }
    }
    summary.insert(
        "hysteresis_loop_area_j".into(),
        round(hysteresis_loop_area(&tr), 7),
    );
    summary.insert(
        "rate_dependent_moment_nm".into(),
        round(rate_dependent_moment(&curve), 5),
    );
    let turn_m = value_at_crossing(
        &tr.angle.iter().map(|a| a.to_degrees()).collect::<Vec<_>>(),
        &tr.moment,
        turn_deg - 0.01,
    );
    if let Some(m) = turn_m {
        summary.insert("moment_at_turn_nm".into(), round(m, 4));
    }
    summary.insert(
        "quasi_static_curve".into(),
        json!(curve.iter().map(|c| json!({"angle_deg": c.0, "moment_nm": (c.1 * 1e4).round() / 1e4, "outbound_nm": (c.2 * 1e4).round() / 1e4, "return_nm": (c.3 * 1e4).round() / 1e4})).collect::<Vec<_>>()),
    );
    Ok(tr)
}
