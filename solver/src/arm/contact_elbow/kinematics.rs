//! The contact elbow's motion out of the flexion plane, from the bone frames: the
//! ulna's rotation relative to the humerus (fixed) since the start, split into a
//! twist about the elbow axis n (the flexion the controller sees, as the angle
//! sensor measures it) and a swing about an axis ⟂ n (what leaves the plane). The
//! swing's rotation vector is resolved in the current forearm frame: about the
//! anterior axis a, varus (+, the forearm turns towards the body's midline) or
//! valgus (−); about the forearm axis f, axial rotation (+: the anterior side turns
//! laterally). docs/contact-elbow.md §4.

use nalgebra::{UnitQuaternion, Vector3};

type V3 = Vector3<f64>;

/// The parts of a relative rotation [rad].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ElbowAngles {
    /// Rotation about the elbow axis (the twist).
    pub flexion: f64,
    /// The swing's angle: the rotation out of the flexion plane.
    pub out_of_plane: f64,
    /// The swing about the current anterior axis (varus +).
    pub varus_valgus: f64,
    /// The swing about the current forearm axis (anterior → lateral +).
    pub axial_rotation: f64,
}

/// Splits `rotation` (the ulna's since the start, global frame) for the elbow axis
/// `axis` and the forearm axis at the start `forearm` (⟂ `axis`, both unit):
/// rotation = swing · twist, twist about `axis`, swing about an axis ⟂ `axis`.
pub fn decompose(rotation: &UnitQuaternion<f64>, axis: &V3, forearm: &V3) -> ElbowAngles {
    let q = rotation.quaternion();
    let along = axis * q.imag().dot(axis);
    let twist_q = nalgebra::Quaternion::from_parts(q.w, along);
    let twist = if twist_q.norm() > 1e-300 {
        UnitQuaternion::from_quaternion(twist_q)
    } else {
        // A half turn about an axis ⟂ n: no twist.
        UnitQuaternion::identity()
    };
    let swing = rotation * twist.inverse();
    let flexion = {
        let v = twist.scaled_axis();
        v.dot(axis)
    };
    let s = swing.scaled_axis();
    let f = twist * forearm;
    let a = axis.cross(&f);
    ElbowAngles {
        flexion,
        out_of_plane: s.norm(),
        varus_valgus: s.dot(&a),
        axial_rotation: s.dot(&f),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pure_flexion_has_no_swing_and_a_swing_is_resolved_in_the_current_frame() {
        // n = z, f = x, a = n × f = y. A flexion of 30° about z alone: twist 30°,
        // no swing.
        let (n, f) = (V3::z(), V3::x());
        let flex = UnitQuaternion::from_axis_angle(&V3::z_axis(), 0.5);
        let e = decompose(&flex, &n, &f);
        assert!((e.flexion - 0.5).abs() < 1e-15 && e.out_of_plane < 1e-15);
        // Then 2° about the current anterior axis (y turned by 0.5 about z): varus
        // 2°, no axial rotation; the flexion stays 0.5.
        let a_now = flex * V3::y();
        let varus = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(a_now), 0.035);
        let e = decompose(&(varus * flex), &n, &f);
        assert!((e.flexion - 0.5).abs() < 1e-12, "{e:?}");
        assert!((e.varus_valgus - 0.035).abs() < 1e-12 && e.axial_rotation.abs() < 1e-12);
        assert!((e.out_of_plane - 0.035).abs() < 1e-12);
        // Varus turns the forearm axis f towards −n (medially for a lateral n):
        // f_now · n = −sin(0.035).
        let f_now = varus * flex * f;
        assert!((f_now.dot(&n) + 0.035f64.sin()).abs() < 1e-12);
        // 3° about the current forearm axis: axial rotation 3°.
        let f_axis = nalgebra::Unit::new_normalize(flex * f);
        let axial = UnitQuaternion::from_axis_angle(&f_axis, -0.05);
        let e = decompose(&(axial * flex), &n, &f);
        assert!((e.axial_rotation + 0.05).abs() < 1e-12 && e.varus_valgus.abs() < 1e-12);
    }
}
