//! Joints between two rigid bodies (or a body and ground), enforced by **penalty**
//! springs between coincident point pairs, as LS-DYNA's `*CONSTRAINED_JOINT_*` do.
//!
//! Why penalty (see docs/fe-engine.md §4): it is local and explicit — no system to
//! solve, no coupling between the constraint solve and prescribed or fixed bodies,
//! deformable parts or muscles attached to the same bodies — and its cost is known:
//! its stiffness enters the stable time step (it does, through
//! [`JointState::stable_dt`]). The price, a small compliance (a few µm under the
//! arm's loads with the default stiffness), is reported through the joint's
//! constraint violation.
//!
//! * revolute: two pairs at P ± h·axis (the joint centre and the axis direction),
//!   plus the optional joint spring and damper about the axis;
//! * spherical: one pair at P;
//! * locked: four pairs at P and P + h·e_k (all six relative motions).

use nalgebra::Vector3;

use crate::fe::curve::Curve;
use crate::fe::model::JointSpring;
use crate::fe::rigid::Body;

type V3 = Vector3<f64>;

/// Angular frequency [rad/s] of the default penalty stiffness (k = m_eff ω_p² per
/// joint): about 800 Hz, a decade and more above the arm's own dynamics (a few Hz
/// to ~50 Hz) so the joint behaves as rigid, while its stable step
/// (2/ω_p ≈ 0.4 ms) stays well above what muscles and solids need anyway.
pub const DEFAULT_PENALTY_FREQUENCY: f64 = 5000.0;

/// Damping ratio of the penalty springs: damps the (unphysical) penalty vibration in
/// a few periods; it acts only on the constraint-violation velocity, which is zero
/// for an exactly satisfied joint, and costs sqrt(1+ζ²)−ζ ≈ 0.82 of the penalty step.
pub const PENALTY_DAMPING_RATIO: f64 = 0.2;

/// The kind of joint, resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum JointKind {
    Revolute,
    Spherical,
    Locked,
}

/// Elastic moment law of a revolute joint (resisting moment M(θ), tangent k(θ)).
#[derive(Clone, Debug, PartialEq)]
pub enum SpringLaw {
    None,
    Stops {
        neutral: f64,
        lo: f64,
        hi: f64,
        k_in: f64,
        k_out: f64,
    },
    Curve(Curve),
}

impl SpringLaw {
    pub fn from_def(def: Option<&JointSpring>) -> SpringLaw {
        match def {
            None => SpringLaw::None,
            Some(JointSpring::Stops {
                neutral,
                range,
                stiffness,
                stiffness_outside,
            }) => SpringLaw::Stops {
                neutral: *neutral,
                lo: range[0],
                hi: range[1],
                k_in: *stiffness,
                k_out: *stiffness_outside,
            },
            Some(JointSpring::Curve { moment }) => SpringLaw::Curve(moment.clone()),
        }
    }

    /// Resisting moment M(θ) [N m]: the joint applies −M about its axis to body B.
    /// Stops: k_in (θ − neutral) inside [lo, hi], continued with slope k_out beyond,
    /// so the moment is continuous at the stops.
    pub fn moment(&self, theta: f64) -> f64 {
        match self {
            SpringLaw::None => 0.0,
            SpringLaw::Stops {
                neutral,
                lo,
                hi,
                k_in,
                k_out,
            } => {
                let inside = theta.clamp(*lo, *hi);
                k_in * (inside - neutral) + k_out * (theta - inside)
            }
            SpringLaw::Curve(c) => c.value(theta),
        }
    }

    /// Largest tangent stiffness [N m/rad] (for the stable step).
    pub fn max_stiffness(&self) -> f64 {
        match self {
            SpringLaw::None => 0.0,
            SpringLaw::Stops { k_in, k_out, .. } => k_in.abs().max(k_out.abs()),
            SpringLaw::Curve(c) => c.max_abs_slope(),
        }
    }
}

/// One penalty point pair: body-frame offsets on A (or a ground point) and on B.
#[derive(Clone, Debug, PartialEq)]
struct Pair {
    on_a: V3,
    on_b: V3,
}

/// What a joint reports after each force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointReport {
    /// Joint angle θ [rad] (revolute; 0 otherwise).
    pub angle: f64,
    /// dθ/dt [rad/s] (revolute).
    pub angular_velocity: f64,
    /// Resisting moment of the joint spring and damper, M(θ) + c·dθ/dt [N m]
    /// (the moment on B about the axis is minus this).
    pub moment: f64,
    /// Its two parts: the spring's M(θ) and the damper's c·dθ/dt [N m].
    pub spring_moment: f64,
    pub damping_moment: f64,
    /// Constraint force on B [N] (penalty forces, summed).
    pub reaction_force: V3,
    /// Constraint moment on B about the joint point [N m] (penalty + spring + damper).
    pub reaction_moment: V3,
    /// Largest penalty-pair gap [m] (how far the constraint is violated).
    pub violation: f64,
}

/// A force the joint applies on one body at a point, split by energy category.
#[derive(Clone, Copy, Debug)]
pub struct JointForce {
    /// Body index (None = ground).
    pub body: Option<usize>,
    pub point: V3,
    pub elastic: V3,
    pub damping: V3,
}

/// A joint's data and state.
#[derive(Clone, Debug)]
pub struct JointState {
    pub name: String,
    pub kind: JointKind,
    pub body_a: Option<usize>,
    pub body_b: usize,
    pairs: Vec<Pair>,
    /// Joint point offset on B (body frame) and axis in A's and B's frames.
    point_on_b: V3,
    axis_a: V3,
    ref_a: V3,
    ref_b: V3,
    pub initial_angle: f64,
    pub spring: SpringLaw,
    pub damping: f64,
    /// Penalty stiffness [N/m] and damping [N s/m] per pair.
    pub penalty_stiffness: f64,
    pub penalty_damping: f64,
    /// Unwrapped relative rotation at the last evaluation (to keep θ continuous).
    last_rotation: f64,
    pub report: JointReport,
}

fn body_ref(bodies: &[Body], b: Option<usize>) -> Option<&Body> {
    b.map(|i| &bodies[i])
}

/// A unit vector perpendicular to `a`.
fn perpendicular(a: &V3) -> V3 {
    let trial = if a.x.abs() < 0.9 { V3::x() } else { V3::y() };
    (trial - a * a.dot(&trial)).normalize()
}

impl JointState {
    /// Builds the joint in the initial configuration (all bodies at their initial pose).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: String,
        kind: JointKind,
        body_a: Option<usize>,
        body_b: usize,
        point: V3,
        axis: Option<V3>,
        initial_angle: f64,
        spring: SpringLaw,
        damping: f64,
        penalty_stiffness: Option<f64>,
        reference: Option<V3>,
        bodies: &[Body],
    ) -> JointState {
        let b = &bodies[body_b];
        let a = body_ref(bodies, body_a);
        // h: a length of the size of the bodies, so the pairs' lever arm resists
        // tilting about as stiffly as the joint resists translation.
        let size = (b.center0 - point)
            .norm()
            .max(a.map_or(0.0, |a| (a.center0 - point).norm()));
        // Bodies centred on the joint point: their radius of gyration instead.
        let gyration = |body: &Body| {
            if body.mass > 0.0 {
                (body.inertia.trace() / (2.0 * body.mass)).sqrt()
            } else {
                0.0
            }
        };
        let size = if size > 0.0 {
            size
        } else {
            gyration(b).max(a.map_or(0.0, gyration))
        };
        // Massless bodies at the joint point (nothing to size by): a unit length.
        let h = if size > 0.0 { size } else { 1.0 };
        let axis = axis.map(|x| x.normalize()).unwrap_or_else(V3::x);
        let points: Vec<V3> = match kind {
            JointKind::Revolute => vec![point + axis * (0.5 * h), point - axis * (0.5 * h)],
            JointKind::Spherical => vec![point],
            JointKind::Locked => vec![
                point,
                point + V3::x() * h,
                point + V3::y() * h,
                point + V3::z() * h,
            ],
        };
        let offset_a = |x: &V3| a.map_or(*x, |a| a.offset_of_initial(x));
        let pairs = points
            .iter()
            .map(|x| Pair {
                on_a: offset_a(x),
                on_b: b.offset_of_initial(x),
            })
            .collect::<Vec<_>>();
        // Default stiffness: m_eff ω_p² shared among the pairs, m_eff from the
        // bodies' inverse masses at the joint point (upper bound over directions).
        let w = b.inverse_mass_bound(&point) + a.map_or(0.0, |a| a.inverse_mass_bound(&point));
        let m_eff = if w > 0.0 { 1.0 / w } else { 0.0 };
        let k = penalty_stiffness.unwrap_or(
            m_eff * DEFAULT_PENALTY_FREQUENCY * DEFAULT_PENALTY_FREQUENCY / pairs.len() as f64,
        );
        let c = 2.0 * PENALTY_DAMPING_RATIO * (k * m_eff / pairs.len() as f64).sqrt();
        let reference = reference
            .map(|r| r - axis * axis.dot(&r))
            .and_then(|r| r.try_normalize(1e-12))
            .unwrap_or_else(|| perpendicular(&axis));
        JointState {
            name,
            kind,
            body_a,
            body_b,
            pairs,
            point_on_b: b.offset_of_initial(&point),
            axis_a: axis, // body frames coincide with the global frame at t = 0
            ref_a: reference,
            ref_b: reference,
            initial_angle,
            spring,
            damping,
            penalty_stiffness: k,
            penalty_damping: c,
            last_rotation: 0.0,
            report: JointReport {
                angle: initial_angle,
                ..JointReport::default()
            },
        }
    }

    fn world(bodies: &[Body], body: Option<usize>, offset: &V3) -> V3 {
        body_ref(bodies, body).map_or(*offset, |b| b.point(offset))
    }

    fn velocity(bodies: &[Body], body: Option<usize>, x: &V3) -> V3 {
        body_ref(bodies, body).map_or(V3::zeros(), |b| b.point_velocity(x))
    }

    /// The joint axis in space (carried by body A).
    pub fn axis(&self, bodies: &[Body]) -> V3 {
        body_ref(bodies, self.body_a).map_or(self.axis_a, |a| a.orientation * self.axis_a)
    }

    /// Relative rotation of B about the axis, unwrapped near `last`.
    fn rotation_near(&self, bodies: &[Body], last: f64) -> f64 {
        let axis = self.axis(bodies);
        let ua = body_ref(bodies, self.body_a).map_or(self.ref_a, |a| a.orientation * self.ref_a);
        let ub = bodies[self.body_b].orientation * self.ref_b;
        let raw = ua.cross(&ub).dot(&axis).atan2(ua.dot(&ub));
        let turns = ((last - raw) / std::f64::consts::TAU).round();
        raw + turns * std::f64::consts::TAU
    }

    /// Joint angle θ at the bodies' current orientation (revolute joints).
    pub fn angle(&self, bodies: &[Body]) -> f64 {
        self.initial_angle + self.rotation_near(bodies, self.last_rotation)
    }

    /// dθ/dt from the bodies' latest (half-step) angular velocities.
    pub fn angular_velocity(&self, bodies: &[Body]) -> f64 {
        let wa = body_ref(bodies, self.body_a).map_or(V3::zeros(), |a| a.angular_velocity);
        (bodies[self.body_b].angular_velocity - wa).dot(&self.axis(bodies))
    }

    /// Evaluates the joint's forces at the current state: equal and opposite penalty
    /// forces per point pair into `out`, and for a revolute joint its spring and
    /// damper couple into `moments` as (body, elastic moment, damping moment), once
    /// for B and once, opposite, for A. Updates the report.
    pub fn forces(
        &mut self,
        bodies: &[Body],
        out: &mut Vec<JointForce>,
        moments: &mut Vec<(Option<usize>, V3, V3)>,
    ) {
        let mut report = JointReport::default();
        let point_b = bodies[self.body_b].point(&self.point_on_b);
        for pair in &self.pairs {
            let xa = Self::world(bodies, self.body_a, &pair.on_a);
            let xb = Self::world(bodies, Some(self.body_b), &pair.on_b);
            let gap = xb - xa;
            let rate = Self::velocity(bodies, Some(self.body_b), &xb)
                - Self::velocity(bodies, self.body_a, &xa);
            let elastic = -gap * self.penalty_stiffness;
            let damping = -rate * self.penalty_damping;
            report.violation = report.violation.max(gap.norm());
            report.reaction_force += elastic + damping;
            report.reaction_moment += (xb - point_b).cross(&(elastic + damping));
            out.push(JointForce {
                body: Some(self.body_b),
                point: xb,
                elastic,
                damping,
            });
            out.push(JointForce {
                body: self.body_a,
                point: xa,
                elastic: -elastic,
                damping: -damping,
            });
        }
        if self.kind == JointKind::Revolute {
            self.last_rotation = self.rotation_near(bodies, self.last_rotation);
            let theta = self.initial_angle + self.last_rotation;
            let rate = self.angular_velocity(bodies);
            let axis = self.axis(bodies);
            let m_spring = self.spring.moment(theta);
            let m_damp = self.damping * rate;
            report.angle = theta;
            report.angular_velocity = rate;
            report.moment = m_spring + m_damp;
            report.spring_moment = m_spring;
            report.damping_moment = m_damp;
            report.reaction_moment -= axis * (m_spring + m_damp);
            // (body, elastic moment, damping moment) on B and the opposite on A.
            moments.push((Some(self.body_b), -axis * m_spring, -axis * m_damp));
            moments.push((self.body_a, axis * m_spring, axis * m_damp));
        }
        self.report = report;
    }

    /// Stable step of the penalty pairs and the joint spring: the damped-oscillator
    /// bound 2/(ω√(1+ζ²) + ωζ) written with inverse masses. The pairs act on the same
    /// bodies, so their k·w (and c·w) are summed — an upper bound of the coupled
    /// system's highest frequency (Weyl) — rather than taken one by one, which would
    /// underestimate it by up to √(pairs) and let the penalty mode go unstable.
    pub fn stable_dt(&self, bodies: &[Body]) -> f64 {
        let b = &bodies[self.body_b];
        let a = body_ref(bodies, self.body_a);
        let w: f64 = self
            .pairs
            .iter()
            .map(|pair| {
                let x = b.point(&pair.on_b);
                b.inverse_mass_bound(&x) + a.map_or(0.0, |a| a.inverse_mass_bound(&x))
            })
            .sum();
        let mut dt = oscillator_dt(self.penalty_stiffness, self.penalty_damping, w);
        if self.kind == JointKind::Revolute {
            let axis = self.axis(bodies);
            let w =
                b.inverse_inertia_about(&axis) + a.map_or(0.0, |a| a.inverse_inertia_about(&axis));
            dt = dt.min(oscillator_dt(self.spring.max_stiffness(), self.damping, w));
        }
        dt
    }
}

/// Critical step of a spring k and damper c acting on inverse mass w (central
/// differences): Δt = 2/(c w/2 + sqrt(k w + (c w/2)²)), i.e. (2/ω)(√(1+ζ²) − ζ);
/// 2/ω without damping, 2m/c for a pure damper; ∞ when w = 0 (nothing can move).
pub fn oscillator_dt(k: f64, c: f64, w: f64) -> f64 {
    let half_cw = 0.5 * c.abs() * w;
    let denom = half_cw + (k.abs() * w + half_cw * half_cw).sqrt();
    if denom > 0.0 {
        2.0 / denom
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stops_moment_is_continuous_and_piecewise_linear() {
        let deg = std::f64::consts::PI / 180.0;
        let s = SpringLaw::Stops {
            neutral: 88.0 * deg,
            lo: 25.0 * deg,
            hi: 130.0 * deg,
            k_in: 0.6,
            k_out: 60.0,
        };
        assert_eq!(s.moment(88.0 * deg), 0.0);
        assert!((s.moment(100.0 * deg) - 0.6 * 12.0 * deg).abs() < 1e-12);
        let at_hi = 0.6 * 42.0 * deg;
        assert!((s.moment(130.0 * deg) - at_hi).abs() < 1e-12);
        assert!((s.moment(140.0 * deg) - (at_hi + 60.0 * 10.0 * deg)).abs() < 1e-12);
        let at_lo = -0.6 * 63.0 * deg;
        assert!((s.moment(20.0 * deg) - (at_lo - 60.0 * 5.0 * deg)).abs() < 1e-12);
        assert_eq!(s.max_stiffness(), 60.0);
    }

    #[test]
    fn oscillator_dt_limits() {
        // undamped: 2/ω with ω² = k w
        assert!((oscillator_dt(100.0, 0.0, 1.0) - 0.2).abs() < 1e-12);
        // pure damper: 2 m / c
        assert!((oscillator_dt(0.0, 4.0, 0.5) - 1.0).abs() < 1e-12);
        assert_eq!(oscillator_dt(100.0, 1.0, 0.0), f64::INFINITY);
    }
}
