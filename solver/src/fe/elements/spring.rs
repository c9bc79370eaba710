//! Discrete springs and dampers between two points (LS-DYNA's discrete elements):
//! linear or curve-defined, with a tension-only option for ligaments and cables.

use crate::fe::model::ForceLaw;

impl ForceLaw {
    /// F(x).
    pub fn force(&self, x: f64) -> f64 {
        match self {
            ForceLaw::Linear(k) => k * x,
            ForceLaw::Curve(c) => c.value(x),
        }
    }
    /// dF/dx at x (for the stable time step).
    pub fn tangent(&self, x: f64) -> f64 {
        match self {
            ForceLaw::Linear(k) => *k,
            ForceLaw::Curve(c) => c.slope(x),
        }
    }
    /// The largest tangent anywhere: a curve's steepest segment. Used for the stable
    /// step so that the step does not jump when the element reaches a steeper segment.
    pub fn max_tangent(&self) -> f64 {
        match self {
            ForceLaw::Linear(k) => k.abs(),
            ForceLaw::Curve(c) => c.max_abs_slope(),
        }
    }
    pub fn validate(&self) -> Result<(), String> {
        match self {
            ForceLaw::Linear(k) if !(k.is_finite() && *k >= 0.0) => {
                Err(format!("linear: {k} must be ≥ 0"))
            }
            ForceLaw::Linear(_) => Ok(()),
            ForceLaw::Curve(c) => c.validate().map_err(|e| format!("curve.{e}")),
        }
    }
}

/// A discrete element between two points: spring and/or damper in parallel.
#[derive(Clone, Debug, PartialEq)]
pub struct Discrete {
    pub stiffness: Option<ForceLaw>,
    pub damping: Option<ForceLaw>,
    pub rest_length: f64,
    pub tension_only: bool,
}

/// Axial force of a discrete element (tension positive) split in its elastic and
/// damping parts, and the (stiffness, damping) used for the stable step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DiscreteResponse {
    pub elastic_force: f64,
    pub damping_force: f64,
    pub stiffness: f64,
    pub damping_coefficient: f64,
}

impl Discrete {
    /// Response at length `l` and lengthening rate `rate` = dl/dt.
    ///
    /// Tension-only: a slack element (l < rest length) carries nothing, and the total
    /// is never compressive (a damper on a taut ligament may not push either); when
    /// clamped, both parts are scaled down together so energy bookkeeping stays exact.
    pub fn response(&self, l: f64, rate: f64) -> DiscreteResponse {
        let elongation = l - self.rest_length;
        let mut elastic = self.stiffness.as_ref().map_or(0.0, |s| s.force(elongation));
        let mut damping = self.damping.as_ref().map_or(0.0, |d| d.force(rate));
        let stiffness = self.stiffness.as_ref().map_or(0.0, ForceLaw::max_tangent);
        let damping_coefficient = self.damping.as_ref().map_or(0.0, ForceLaw::max_tangent);
        if self.tension_only {
            let total = elastic + damping;
            if (self.stiffness.is_some() && elongation < 0.0) || total <= 0.0 {
                elastic = 0.0;
                damping = 0.0;
            }
        }
        DiscreteResponse {
            elastic_force: elastic,
            damping_force: damping,
            stiffness,
            damping_coefficient,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::curve::Curve;

    #[test]
    fn linear_spring_pulls_and_pushes() {
        let s = Discrete {
            stiffness: Some(ForceLaw::Linear(9360.0)),
            damping: None,
            rest_length: 0.1,
            tension_only: false,
        };
        assert!((s.response(0.11, 0.0).elastic_force - 93.6).abs() < 1e-9);
        assert!((s.response(0.09, 0.0).elastic_force + 93.6).abs() < 1e-9);
    }

    #[test]
    fn tension_only_never_pushes() {
        let s = Discrete {
            stiffness: Some(ForceLaw::Linear(100.0)),
            damping: Some(ForceLaw::Linear(10.0)),
            rest_length: 1.0,
            tension_only: true,
        };
        let slack = s.response(0.9, 1.0);
        assert_eq!((slack.elastic_force, slack.damping_force), (0.0, 0.0));
        // taut but shortening fast: spring 1 N, damper −10 N → total would push → 0
        let r = s.response(1.01, -1.0);
        assert_eq!((r.elastic_force, r.damping_force), (0.0, 0.0));
        let r = s.response(1.01, 0.05);
        assert!((r.elastic_force - 1.0).abs() < 1e-12 && (r.damping_force - 0.5).abs() < 1e-12);
    }

    #[test]
    fn curve_spring() {
        let s = Discrete {
            stiffness: Some(ForceLaw::Curve(Curve::table(vec![
                [0.0, 0.0],
                [0.01, 10.0],
                [0.02, 40.0],
            ]))),
            damping: None,
            rest_length: 0.0,
            tension_only: false,
        };
        assert!((s.response(0.015, 0.0).elastic_force - 25.0).abs() < 1e-9);
        assert!((s.response(0.0, 0.0).stiffness - 3000.0).abs() < 1e-9);
    }
}
