//! External loads: gravity switched on at a given time, nodal forces, and forces and
//! moments on rigid bodies, each a fixed vector times a function of time.

use nalgebra::Vector3;

use crate::fe::curve::Curve;
use crate::fe::model::Load;

type V3 = Vector3<f64>;

/// Scale of a load at time t: curve(t), or 1 without a curve.
pub fn scale(curve: &Option<Curve>, t: f64) -> f64 {
    curve.as_ref().map_or(1.0, |c| c.value(t))
}

/// The gravitational acceleration acting at time t (sum of all gravity loads that
/// are switched on: t ≥ start).
pub fn gravity(loads: &[Load], t: f64) -> V3 {
    loads
        .iter()
        .map(|l| match l {
            Load::Gravity {
                acceleration,
                start,
            } if t >= *start => *acceleration,
            _ => V3::zeros(),
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_switches_on() {
        let loads = vec![Load::Gravity {
            acceleration: V3::new(0.0, 0.0, -9.81),
            start: 0.5,
        }];
        assert_eq!(gravity(&loads, 0.4), V3::zeros());
        assert_eq!(gravity(&loads, 0.5).z, -9.81);
        assert_eq!(scale(&None, 3.0), 1.0);
        assert_eq!(scale(&Some(Curve::Constant { value: 2.0 }), 3.0), 2.0);
    }
}
