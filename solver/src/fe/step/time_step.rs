//! Phase 2 of the step: how long it is. The stable step estimate the force terms
//! report (and what sets it), the generalised inverse mass their estimates use,
//! the step that lands on a requested time, and the mass-scaling factor of solids
//! (docs/fe-engine.md §5).

use nalgebra::Vector3;

use crate::fe::assembly::Nodes;
use crate::fe::elements::muscle::PathPoint;
use crate::fe::error::SimError;
use crate::fe::forces::PointRef;
use crate::fe::model::Control;
use crate::fe::rigid::Body;

type V3 = Vector3<f64>;

/// The smallest stable step the force terms reported (before the safety factor)
/// and a description of the element or joint that sets it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StableStep {
    pub dt: f64,
    pub limiting: Option<String>,
}

impl Default for StableStep {
    /// Nothing reported yet: unbounded.
    fn default() -> StableStep {
        StableStep {
            dt: f64::INFINITY,
            limiting: None,
        }
    }
}

impl StableStep {
    /// Takes `dt` if it is the smallest so far; `what` names it (built only then).
    pub(crate) fn limit(&mut self, dt: f64, what: impl FnOnce() -> String) {
        if dt < self.dt {
            self.dt = dt;
            self.limiting = Some(what());
        }
    }
}

/// Generalised inverse mass gᵀ M⁻¹ g of a set of points with gradients g_j
/// (points on the same rigid body are combined into one wrench first, so that
/// their coupling through the body counts). Fixed and prescribed bodies, and free
/// nodes without mass, contribute nothing.
pub(crate) fn inverse_mass(
    nodes: &Nodes,
    bodies: &[Body],
    points: &[PointRef],
    positions: &[PathPoint],
    gradients: &[V3],
) -> f64 {
    let mut w = 0.0;
    let mut per_body: [(usize, V3, V3); 4] = [(usize::MAX, V3::zeros(), V3::zeros()); 4];
    let mut spill = 0.0;
    for (j, p) in points.iter().enumerate() {
        let g = gradients[j];
        let body = match *p {
            PointRef::Node(k) => match nodes.owner[k] {
                None => {
                    if nodes.mass[k] > 0.0 {
                        w += g.norm_squared() / nodes.mass[k];
                    }
                    continue;
                }
                Some(b) => b,
            },
            PointRef::Body(b, _) => b,
        };
        let body_ref = &bodies[body];
        if !body_ref.is_free() {
            continue;
        }
        let r = positions[j].position - body_ref.center;
        match per_body
            .iter_mut()
            .find(|e| e.0 == body || e.0 == usize::MAX)
        {
            Some(e) => {
                e.0 = body;
                e.1 += g;
                e.2 += r.cross(&g);
            }
            // More than four bodies on one element: bound each point alone, ×2
            // for the neglected coupling (Cauchy–Schwarz with two terms).
            None => {
                spill +=
                    2.0 * g.norm_squared() * body_ref.inverse_mass_bound(&positions[j].position)
            }
        }
    }
    for (b, f, m) in per_body.iter().filter(|e| e.0 != usize::MAX) {
        w += bodies[*b].inverse_mass_of_wrench(f, m);
    }
    w + spill
}

/// The shortest step a run may take [s]: 10 ns, a thousand times below the
/// shortest the project's models need (the contact elbow's few µs, the deformable
/// arm's 18 µs). A step below it comes from a value that makes a model absurdly
/// stiff or light (an elbow damper of 1e12 N m s/rad, a mass of 1e-300 kg), and
/// would take billions of steps per simulated millisecond: a hang, not a run.
pub const MIN_TIME_STEP: f64 = 1e-8;

/// Δt_{n+½}: safety · stable estimate (or the override), bounded by dt_max,
/// then shortened so that a whole number of equal steps reaches `limit` from `time`:
/// Δt = remaining / ceil(remaining / Δt_est). Equal sub-steps (rather than one
/// short last step) keep Δt constant from step to step, which keeps central
/// differences second-order and the energy balance free of step-change drift.
/// Returns the step and whether it is the one that lands on `limit` (decided here,
/// not by comparing times afterwards: t + (limit − t) can miss limit by an ulp).
/// A step below [`MIN_TIME_STEP`] is an error naming what sets it (`limiting`).
pub(crate) fn choose_dt(
    control: &Control,
    stable: &StableStep,
    time: f64,
    limit: f64,
) -> Result<(f64, bool), SimError> {
    let c = control;
    let dt = match c.dt_override {
        Some(dt) => dt,
        None => {
            let dt = (c.safety_factor * stable.dt).min(c.dt_max.unwrap_or(f64::INFINITY));
            if !dt.is_finite() {
                return Err(SimError::UnboundedTimeStep);
            }
            dt
        }
    };
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(SimError::BadTimeStep { dt });
    }
    if dt < MIN_TIME_STEP {
        let by = if c.dt_override.is_none() && c.safety_factor * stable.dt <= dt {
            stable
                .limiting
                .clone()
                .unwrap_or_else(|| "the model".into())
        } else {
            "the deck's control.dt_max or control.dt_override".into()
        };
        return Err(SimError::TimeStepTooSmall {
            time,
            dt,
            min: MIN_TIME_STEP,
            by,
        });
    }
    let remaining = limit - time;
    if !remaining.is_finite() {
        return Ok((dt, false));
    }
    // The ratio of two decimal times is rarely an exact integer in binary
    // (0.01/1e-4 = 100.00000000000001): allow 1e-9 of slack before adding a step.
    let steps = (remaining / dt - 1e-9).ceil().max(1.0);
    Ok((remaining / steps, steps == 1.0))
}

/// Mass-scaling factor of a solid whose stable step (before the safety factor) is
/// `dt_bound`: Δt_e ∝ sqrt(element mass), so (target / (safety · Δt_e))² brings
/// safety · Δt_e up to `target`; 1 for an element already at or above it.
pub(crate) fn mass_scaling_factor(target: f64, safety: f64, dt_bound: f64) -> f64 {
    let f = (target / (safety * dt_bound)).powi(2);
    if f > 1.0 {
        f
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::simulation::Simulation;
    use crate::fe::test_models::{free_body, free_nodes, mass_on_spring};

    #[test]
    fn the_stable_step_of_a_mass_on_a_spring_is_two_over_omega_times_safety() {
        // m = 2 kg on k = 200 N/m (the other end fixed): ω = sqrt(k/m) = 10 rad/s, so
        // the central-difference limit is 2/ω = 0.2 s and the step taken 0.9 · 0.2 s.
        let mut sim = Simulation::new(&mass_on_spring(200.0, 2.0)).unwrap();
        let (dt, limiting) = sim.stable_dt().unwrap();
        assert!((dt - 0.2).abs() < 1e-15, "{dt}");
        assert_eq!(limiting, Some("elements[0] (discrete)"));
        sim.step().unwrap();
        assert!(
            (sim.last_dt() - 0.9 * 0.2).abs() < 1e-15,
            "{}",
            sim.last_dt()
        );
    }

    #[test]
    fn the_smallest_reported_step_wins_and_keeps_its_name() {
        let mut s = StableStep::default();
        s.limit(2.0, || "a".into());
        s.limit(1.0, || "b".into());
        s.limit(1.5, || unreachable!("a larger step is not named"));
        assert_eq!(s.dt, 1.0);
        assert_eq!(s.limiting.as_deref(), Some("b"));
    }

    /// A stable-step estimate of `dt` set by element 0.
    fn est(dt: f64) -> StableStep {
        StableStep {
            dt,
            limiting: Some("element 0".into()),
        }
    }

    #[test]
    fn a_step_below_the_floor_is_an_error_naming_what_sets_it() {
        // 0.9 · 1e-9 s, from element 0: below MIN_TIME_STEP (1e-8 s).
        match choose_dt(&Control::default(), &est(1e-9), 0.25, 1.0) {
            Err(SimError::TimeStepTooSmall { time, dt, by, .. }) => {
                assert_eq!((time, by.as_str()), (0.25, "element 0"));
                assert!((dt - 0.9e-9).abs() < 1e-24, "{dt}");
            }
            other => panic!("{other:?}"),
        }
        // A deck's own tiny bound is named as the cause instead.
        let tiny = Control {
            dt_max: Some(1e-300),
            ..Control::default()
        };
        match choose_dt(&tiny, &est(1.0), 0.0, 1.0) {
            Err(SimError::TimeStepTooSmall { by, .. }) => assert!(by.contains("dt_max"), "{by}"),
            other => panic!("{other:?}"),
        }
        // Just above the floor the step is taken (0.9 · 2e-8 s).
        assert!(choose_dt(&Control::default(), &est(2e-8), 0.0, 1.0).is_ok());
    }

    #[test]
    fn a_step_that_does_not_divide_the_interval_becomes_equal_sub_steps() {
        // 1 ms to go at 0.9 · 4e-4 = 3.6e-4 s: ceil(2.78) = 3 sub-steps of 1/3 ms;
        // with less than one step to go, the step is what remains and it lands.
        let control = Control::default();
        let (dt, landed) = choose_dt(&control, &est(4e-4), 0.5, 0.501).unwrap();
        assert!((dt - (0.501 - 0.5) / 3.0).abs() < 1e-18, "{dt}");
        assert!(!landed);
        let (dt, landed) = choose_dt(&control, &est(4e-4), 0.5, 0.5003).unwrap();
        assert_eq!(dt, 0.5003 - 0.5);
        assert!(landed);
        // No limit in sight: the step itself.
        let (dt, landed) = choose_dt(&control, &est(4e-4), 0.5, f64::INFINITY).unwrap();
        assert_eq!(dt, 0.9 * 4e-4);
        assert!(!landed);
    }

    #[test]
    fn nothing_limiting_the_step_is_an_error_unless_dt_max_bounds_it() {
        let control = Control::default();
        assert!(matches!(
            choose_dt(&control, &est(f64::INFINITY), 0.0, 1.0),
            Err(SimError::UnboundedTimeStep)
        ));
        let bounded = Control {
            dt_max: Some(0.1),
            ..Control::default()
        };
        assert_eq!(
            choose_dt(&bounded, &est(f64::INFINITY), 0.0, 1.0).unwrap(),
            (0.1, false)
        );
        let zero = Control {
            dt_override: Some(0.0),
            ..Control::default()
        };
        assert!(matches!(
            choose_dt(&zero, &est(1.0), 0.0, 1.0),
            Err(SimError::BadTimeStep { .. })
        ));
    }

    #[test]
    fn a_point_on_a_free_body_adds_translation_and_rotation_inverse_masses() {
        // Body mass M = 2 kg, inertia 0.1 kg m² about every axis, centre at the origin;
        // a unit force direction g = y at r = (0.5, 0, 0): w = |g|²/M + |r × g|²/I
        // = 1/2 + 0.25/0.1 = 3. A free 4 kg node with g = (0, 0, 2) adds |g|²/m = 1.
        let bodies = [free_body(V3::zeros(), 2.0, 0.1)];
        let nodes = free_nodes(&[(V3::zeros(), 4.0)]);
        let r = V3::new(0.5, 0.0, 0.0);
        let at = |x: V3| PathPoint {
            position: x,
            velocity: V3::zeros(),
        };
        let points = [PointRef::Body(0, r), PointRef::Node(0)];
        let positions = [at(r), at(V3::zeros())];
        let gradients = [V3::y(), V3::new(0.0, 0.0, 2.0)];
        let w = inverse_mass(&nodes, &bodies, &points, &positions, &gradients);
        assert!((w - 4.0).abs() < 1e-12, "{w}");
    }

    #[test]
    fn points_on_one_body_are_combined_before_the_inverse_mass() {
        // Two points of one body at its centre with opposite gradients (a segment
        // whose both ends ride the body): the combined wrench is zero, so nothing
        // can stretch it (w = 0), where taking them apart would give 2/M.
        let bodies = [free_body(V3::zeros(), 2.0, 0.1)];
        let nodes = free_nodes(&[]);
        let p = PathPoint {
            position: V3::zeros(),
            velocity: V3::zeros(),
        };
        let points = [PointRef::Body(0, V3::zeros()); 2];
        let w = inverse_mass(&nodes, &bodies, &points, &[p, p], &[V3::x(), -V3::x()]);
        assert_eq!(w, 0.0);
    }

    #[test]
    fn mass_scaling_brings_the_step_to_the_target_and_never_lowers_a_mass() {
        // Δt_e = 1e-6 s, safety 0.9, target 1e-5 s: (1e-5/(0.9·1e-6))² = 123.45…, after
        // which safety · Δt_e · sqrt(factor) = 1e-5 s; an element above the target: 1.
        let f = mass_scaling_factor(1e-5, 0.9, 1e-6);
        assert!((f - (1e-5 / 0.9e-6f64).powi(2)).abs() < 1e-12 * f);
        assert!((0.9 * 1e-6 * f.sqrt() - 1e-5).abs() < 1e-18);
        assert_eq!(mass_scaling_factor(1e-7, 0.9, 1e-6), 1.0);
    }
}
