//! The forearm frame the deformable lower arm is built in (global frame, θ0).

use nalgebra::Vector3;

use crate::arm::ArmModel;

type V3 = Vector3<f64>;

/// c = the elbow axis point, n = the unit elbow axis (lateral for this right arm),
/// f = the unit forearm axis c → wrist centre made ⟂ n, a = n × f (anterior, volar:
/// the side the forearm moves towards in flexion). (n, f, a) is right-handed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForearmFrame {
    pub origin: V3,
    pub axis: V3,
    pub forearm: V3,
    pub anterior: V3,
    /// The wrist centre's coordinate along f [m]: the forearm length in the flexion plane.
    pub length: f64,
    /// The wrist centre's coordinate along n [m]: the carrying angle's lateral offset.
    pub wrist_lateral: f64,
}

impl ForearmFrame {
    pub fn new(arm: &ArmModel) -> ForearmFrame {
        let (c, n) = arm.axis();
        let w = V3::from(arm.data().landmarks.wrist_centre_m) - c;
        let along = w - n * n.dot(&w);
        let f = along.normalize();
        ForearmFrame {
            origin: c,
            axis: n,
            forearm: f,
            anterior: n.cross(&f),
            length: along.norm(),
            wrist_lateral: n.dot(&w),
        }
    }

    /// A point's coordinate along the forearm axis, x = (p − c)·f.
    pub fn along(&self, p: &V3) -> f64 {
        (p - self.origin).dot(&self.forearm)
    }

    /// (lateral, anterior) = ((p − c)·n, (p − c)·a).
    pub fn across(&self, p: &V3) -> (f64, f64) {
        let d = p - self.origin;
        (d.dot(&self.axis), d.dot(&self.anterior))
    }

    /// The point with coordinates (x along f, lateral along n, anterior along a).
    pub fn point(&self, x: f64, lateral: f64, anterior: f64) -> V3 {
        self.origin + self.forearm * x + self.axis * lateral + self.anterior * anterior
    }

    /// The forearm line c → wrist centre at coordinate x (extended beyond both ends).
    pub fn line(&self, x: f64) -> V3 {
        self.point(x, self.wrist_lateral * x / self.length, 0.0)
    }

    /// Squared distance of a point from the elbow axis line.
    pub fn distance_to_axis_squared(&self, p: &V3) -> f64 {
        let d = p - self.origin;
        d.norm_squared() - d.dot(&self.axis).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_right_handed_lateral_and_flexion_moves_towards_anterior() {
        let arm = ArmModel::bundled().unwrap();
        let fr = ForearmFrame::new(&arm);
        for v in [fr.axis, fr.forearm, fr.anterior] {
            assert!((v.norm() - 1.0).abs() < 1e-12);
        }
        assert!(fr.axis.dot(&fr.forearm).abs() < 1e-12);
        assert!((fr.axis.cross(&fr.forearm) - fr.anterior).norm() < 1e-12);
        // docs/model.md §2: global y is left, which is medial for this right arm, so a
        // lateral axis has a large −y component.
        assert!(fr.axis.y < -0.9, "n = {:?}", fr.axis);
        // a is where the wrist goes when the elbow flexes: turn it by +1° with the
        // rigid arm's own kinematics and compare the direction of the displacement.
        let w0 = V3::from(arm.data().landmarks.wrist_centre_m);
        let w1 = arm.lower_arm_point(&w0, arm.theta0() + 1f64.to_radians());
        let moved = (w1 - w0).normalize();
        assert!(
            moved.dot(&fr.anterior) > 0.9999,
            "{}",
            moved.dot(&fr.anterior)
        );
        // At 88° the anterior side faces the upper arm: a points up the humerus.
        let humerus = V3::from(arm.data().landmarks.shoulder_centre_m) - fr.origin;
        assert!(humerus.normalize().dot(&fr.anterior) > 0.99);
        // f is the direction to the wrist less its part along n (the carrying angle).
        let w = w0 - fr.origin;
        assert!((fr.line(fr.length) - w0).norm() < 1e-12);
        assert!((w.dot(&fr.forearm) - fr.length).abs() < 1e-12);
        let carrying = (fr.wrist_lateral / w.norm()).asin().to_degrees();
        assert!((5.0..10.0).contains(&carrying), "{carrying}°");
    }
}
