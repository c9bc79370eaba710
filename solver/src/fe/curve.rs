//! Functions of one variable used by springs, joints and loads: piecewise-linear
//! tables, a half-sine pulse, a constant.
//!
//! A curve is plain data (it lives in the deck); [`Curve::value`] evaluates it and
//! [`Curve::slope`] gives its derivative (used for prescribed velocities and for
//! tangent stiffnesses in the stable time step).

use serde::{Deserialize, Serialize};

/// What a table does outside its first and last point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Extrapolation {
    /// Hold the end value (the usual choice for load tables).
    #[default]
    Constant,
    /// Continue the end segment's slope (the usual choice for stiffness curves).
    Linear,
}

/// A function of one variable (time, elongation, velocity or angle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Curve {
    /// `value` everywhere.
    Constant { value: f64 },
    /// Piecewise-linear interpolation through `points` = [[x, y], ...], x strictly increasing.
    Table {
        points: Vec<[f64; 2]>,
        #[serde(default)]
        extrapolation: Extrapolation,
    },
    /// `peak · sin(π (x − start)/duration)` for start ≤ x ≤ start + duration, 0 elsewhere.
    HalfSine {
        start: f64,
        duration: f64,
        peak: f64,
    },
}

impl Curve {
    /// A table curve, constant extrapolation.
    pub fn table(points: Vec<[f64; 2]>) -> Curve {
        Curve::Table {
            points,
            extrapolation: Extrapolation::Constant,
        }
    }

    /// Checks the curve's data; the message names the problem (the caller adds the path).
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Curve::Constant { value } => finite("value", *value),
            Curve::Table { points, .. } => {
                if points.is_empty() {
                    return Err("points: a table needs at least one point".into());
                }
                for (i, p) in points.iter().enumerate() {
                    finite(&format!("points[{i}][0]"), p[0])?;
                    finite(&format!("points[{i}][1]"), p[1])?;
                    if i > 0 && p[0] <= points[i - 1][0] {
                        return Err(format!(
                            "points[{i}][0]: {} does not increase on the previous point's {}",
                            p[0],
                            points[i - 1][0]
                        ));
                    }
                }
                Ok(())
            }
            Curve::HalfSine {
                start,
                duration,
                peak,
            } => {
                finite("start", *start)?;
                finite("peak", *peak)?;
                if !(duration.is_finite() && *duration > 0.0) {
                    return Err(format!("duration: {duration} must be positive"));
                }
                Ok(())
            }
        }
    }

    /// The curve's value at `x`.
    pub fn value(&self, x: f64) -> f64 {
        match self {
            Curve::Constant { value } => *value,
            Curve::Table {
                points,
                extrapolation,
            } => {
                let (i, j) = match segment(points, x) {
                    Segment::Single => return points[0][1],
                    Segment::Before => {
                        if *extrapolation == Extrapolation::Constant {
                            return points[0][1];
                        }
                        (0, 1)
                    }
                    Segment::After => {
                        let n = points.len();
                        if *extrapolation == Extrapolation::Constant {
                            return points[n - 1][1];
                        }
                        (n - 2, n - 1)
                    }
                    Segment::Inside(i) => (i, i + 1),
                };
                let [x0, y0] = points[i];
                let [x1, y1] = points[j];
                y0 + (y1 - y0) * (x - x0) / (x1 - x0)
            }
            Curve::HalfSine {
                start,
                duration,
                peak,
            } => {
                let s = (x - start) / duration;
                if (0.0..=1.0).contains(&s) {
                    peak * (std::f64::consts::PI * s).sin()
                } else {
                    0.0
                }
            }
        }
    }

    /// The derivative dy/dx at `x` (right-hand at a table's break points).
    pub fn slope(&self, x: f64) -> f64 {
        match self {
            Curve::Constant { .. } => 0.0,
            Curve::Table {
                points,
                extrapolation,
            } => {
                let (i, j) = match segment(points, x) {
                    Segment::Single => return 0.0,
                    Segment::Before | Segment::After
                        if *extrapolation == Extrapolation::Constant =>
                    {
                        return 0.0
                    }
                    Segment::Before => (0, 1),
                    Segment::After => (points.len() - 2, points.len() - 1),
                    Segment::Inside(i) => (i, i + 1),
                };
                (points[j][1] - points[i][1]) / (points[j][0] - points[i][0])
            }
            Curve::HalfSine {
                start,
                duration,
                peak,
            } => {
                let s = (x - start) / duration;
                if (0.0..=1.0).contains(&s) {
                    peak * std::f64::consts::PI / duration * (std::f64::consts::PI * s).cos()
                } else {
                    0.0
                }
            }
        }
    }

    /// The largest |slope| anywhere (a bound for time-step estimates).
    pub fn max_abs_slope(&self) -> f64 {
        match self {
            Curve::Constant { .. } => 0.0,
            Curve::Table { points, .. } => points
                .windows(2)
                .map(|w| ((w[1][1] - w[0][1]) / (w[1][0] - w[0][0])).abs())
                .fold(0.0, f64::max),
            Curve::HalfSine { duration, peak, .. } => {
                (peak * std::f64::consts::PI / duration).abs()
            }
        }
    }
}

enum Segment {
    Single,
    Before,
    After,
    Inside(usize),
}

/// Which segment of a table `x` falls in (binary search: tables can be long).
fn segment(points: &[[f64; 2]], x: f64) -> Segment {
    let n = points.len();
    if n < 2 {
        return Segment::Single;
    }
    if x < points[0][0] {
        return Segment::Before;
    }
    if x >= points[n - 1][0] {
        return Segment::After;
    }
    // First index whose x is > the argument, minus one.
    let k = points.partition_point(|p| p[0] <= x);
    Segment::Inside(k - 1)
}

fn finite(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{name}: {v} is not a finite number"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_extrapolates() {
        let c = Curve::table(vec![[0.0, 0.0], [1.0, 2.0], [3.0, 0.0]]);
        assert_eq!(c.value(0.5), 1.0);
        assert_eq!(c.value(2.0), 1.0);
        assert_eq!(c.value(-1.0), 0.0);
        assert_eq!(c.value(5.0), 0.0);
        assert_eq!(c.slope(0.5), 2.0);
        assert_eq!(c.slope(2.0), -1.0);
        assert_eq!(c.slope(9.0), 0.0);
        let l = Curve::Table {
            points: vec![[0.0, 0.0], [1.0, 2.0]],
            extrapolation: Extrapolation::Linear,
        };
        assert_eq!(l.value(2.0), 4.0);
        assert_eq!(l.value(-1.0), -2.0);
        assert_eq!(l.slope(-1.0), 2.0);
        assert_eq!(c.max_abs_slope(), 2.0);
    }

    #[test]
    fn half_sine_pulse() {
        let c = Curve::HalfSine {
            start: 0.1,
            duration: 0.08,
            peak: 15.0,
        };
        assert_eq!(c.value(0.0), 0.0);
        assert!((c.value(0.14) - 15.0).abs() < 1e-12);
        assert!((c.value(0.12) - 15.0 * (std::f64::consts::PI / 4.0).sin()).abs() < 1e-12);
        assert_eq!(c.value(0.2), 0.0);
        assert!(c.slope(0.14).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_problem() {
        let c = Curve::table(vec![[0.0, 0.0], [0.0, 1.0]]);
        assert!(c.validate().unwrap_err().starts_with("points[1][0]"));
        assert!(Curve::HalfSine {
            start: 0.0,
            duration: 0.0,
            peak: 1.0
        }
        .validate()
        .is_err());
        assert!(Curve::table(vec![]).validate().is_err());
    }
}
