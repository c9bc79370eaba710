//! Load curves shared by the solid-element tests.

use std::f64::consts::PI;

use solver::fe::curve::Curve;

/// (1 − cos)/2 from 0 at t = 0 to 1 at `t_ramp` (sampled as a table), then held, or
/// dropped back to 0 just after `t_release`.
pub fn smooth_ramp(t_ramp: f64, t_release: Option<f64>) -> Curve {
    let n = 64;
    let mut points: Vec<[f64; 2]> = (0..=n)
        .map(|i| i as f64 / n as f64)
        .map(|s| [s * t_ramp, 0.5 * (1.0 - (PI * s).cos())])
        .collect();
    if let Some(t) = t_release {
        points.push([t, 1.0]);
        points.push([t * (1.0 + 1e-9), 0.0]);
    }
    Curve::table(points)
}
