//! Joint forces at run time: each joint's penalty pair forces and spring/damper
//! couples (`joints.rs`) applied to its bodies, and its stable step.

use nalgebra::Vector3;

use crate::fe::energy::Category;
use crate::fe::forces::Forces;
use crate::fe::joints::{JointForce, JointState};
use crate::fe::rigid::Body;
use crate::fe::step::StableStep;

type V3 = Vector3<f64>;

/// Adds every joint's forces and moments to its bodies (elastic parts internal,
/// viscous parts damping; ground takes nothing) and limits the stable step.
/// `pair_forces` and `moments` are reused buffers.
pub(crate) fn add_joint_forces(
    joints: &mut [JointState],
    bodies: &[Body],
    forces: &mut Forces,
    stable: &mut StableStep,
    pair_forces: &mut Vec<JointForce>,
    moments: &mut Vec<(Option<usize>, V3, V3)>,
) {
    for (j, joint) in joints.iter_mut().enumerate() {
        pair_forces.clear();
        moments.clear();
        joint.forces(bodies, pair_forces, moments);
        for f in pair_forces.iter() {
            if let Some(b) = f.body {
                forces.apply_to_body(bodies, b, &f.point, f.elastic, Category::Internal);
                forces.apply_to_body(bodies, b, &f.point, f.damping, Category::Damping);
            }
        }
        for (body, elastic, damping) in moments.iter() {
            if let Some(b) = body {
                forces.body[*b][Category::Internal as usize].moment += elastic;
                forces.body[*b][Category::Damping as usize].moment += damping;
            }
        }
        let dt = joint.stable_dt(bodies);
        stable.limit(dt, || format!("joints[{j}] (penalty / spring)"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::joints::{JointKind, SpringLaw};
    use crate::fe::rigid::Wrench;
    use crate::fe::test_models::{evaluate_term, free_body, free_nodes};
    use nalgebra::UnitQuaternion;

    #[test]
    fn a_turned_hinge_resists_with_its_spring_and_damper_moments() {
        // A body centred on a z hinge at the origin (ground–body), θ₀ = 1, spring
        // k = 2 N m/rad about neutral 0.5, damper c = 0.3 N m s/rad. Turned by
        // α = 0.2 at ω = 0.4 rad/s about the axis: θ = 1.2, the spring moment on the
        // body is −k(θ − neutral) = −1.4 N m and the damper's −c ω = −0.12 N m, both
        // about z. Turning about its own centre on the axis opens no penalty gap, so
        // there is no force.
        let mut bodies = [free_body(V3::zeros(), 1.0, 0.01)];
        let spring = SpringLaw::Stops {
            neutral: 0.5,
            lo: -10.0,
            hi: 10.0,
            k_in: 2.0,
            k_out: 2.0,
        };
        let hinge = JointState::new(
            "hinge".into(),
            JointKind::Revolute,
            None,
            0,
            V3::zeros(),
            Some(V3::z()),
            1.0,
            spring,
            0.3,
            None,
            None,
            &bodies,
        );
        bodies[0].orientation = UnitQuaternion::from_axis_angle(&V3::z_axis(), 0.2);
        bodies[0].angular_velocity = V3::new(0.0, 0.0, 0.4);
        let mut joints = [hinge];
        let nodes = free_nodes(&[]);
        let (forces, stable) = evaluate_term(&nodes, &bodies, 0.0, |at, forces, stable| {
            let (pair_forces, moments) = (&mut Vec::new(), &mut Vec::new());
            add_joint_forces(&mut joints, at.bodies, forces, stable, pair_forces, moments);
            Ok(())
        })
        .unwrap();
        let internal: Wrench = forces.body[0][Category::Internal as usize];
        let damping: Wrench = forces.body[0][Category::Damping as usize];
        assert!(
            (internal.moment - V3::new(0.0, 0.0, -1.4)).norm() < 1e-12,
            "{internal:?}"
        );
        assert!(
            (damping.moment - V3::new(0.0, 0.0, -0.12)).norm() < 1e-12,
            "{damping:?}"
        );
        assert!(internal.force.norm() < 1e-12 && damping.force.norm() < 1e-12);
        assert!((joints[0].report.angle - 1.2).abs() < 1e-12);
        assert_eq!(
            stable.limiting.as_deref(),
            Some("joints[0] (penalty / spring)")
        );
        assert_eq!(stable.dt, joints[0].stable_dt(&bodies));
    }
}
