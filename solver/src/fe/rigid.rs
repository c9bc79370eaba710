//! Rigid bodies: a node set (plus optional mass lumps) merged into one 6-DOF body.
//!
//! **State.** Centre of mass c, its velocity v (at half steps, like nodal
//! velocities), orientation R (unit quaternion; body frame = global frame at t = 0),
//! and the angular momentum about c in the *spatial* frame, L (half steps).
//! The slaved nodes keep fixed body-frame offsets r_i: x_i = c + R r_i.
//!
//! **Rotational update** (free bodies). In the spatial frame dL/dt = M exactly —
//! the gyroscopic term ω × Iω is not an extra force but the change of the spatial
//! inertia I = R I_b Rᵀ as the body turns. So
//!
//! 1. L_{n+½} = L_{n−½} + Δt·M_n (exact momentum balance: torque-free L is conserved
//!    to round-off whatever the step),
//! 2. ω_{n+½} = R_mid I_b⁻¹ R_midᵀ L_{n+½} with the midpoint orientation
//!    R_mid = exp(½Δt ω_{n+½}) R_n, solved by a few fixed-point iterations
//!    (second-order accurate; the explicit choice R_mid = R_n would make the
//!    kinetic energy of a body spinning about a non-principal axis drift),
//! 3. R_{n+1} = exp(Δt ω_{n+½}) R_n (exponential map: R stays a rotation).
//!
//! **Prescribed rotation** sets c and R from the angle curve at whole steps and takes
//! the half-step velocities as the position increments over the step, so the
//! positions land exactly on the prescribed values; the reaction is the wrench the
//! constraint must add to the applied ones: m Δv/Δt − F and ΔL/Δt − M.
//! **Fixed** bodies never move; their reaction is minus the applied wrench.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::fe::curve::Curve;
use crate::fe::model::{MassLump, Motion, RigidBody as RigidBodyDef};

type V3 = Vector3<f64>;

/// How the body moves, resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum BodyMotion {
    Free,
    Fixed,
    /// Rotation about the line through `point` along the unit `axis` by angle(t) − angle(0).
    PrescribedRotation {
        point: V3,
        axis: V3,
        angle: Curve,
        angle0: f64,
    },
}

/// A force and a moment (about the body's centre of mass).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: V3,
    pub moment: V3,
}

impl Wrench {
    pub fn add(&mut self, other: &Wrench) {
        self.force += other.force;
        self.moment += other.moment;
    }
}

/// A rigid body's data and state.
#[derive(Clone, Debug)]
pub struct Body {
    pub name: String,
    pub mass: f64,
    /// Inertia about the centre of mass, body frame.
    pub inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    /// 1 / smallest principal inertia (0 if not free): bounds |r × n|² terms.
    inv_min_inertia: f64,
    pub motion: BodyMotion,
    pub center0: V3,
    pub center: V3,
    /// Velocity of the centre of mass at the last half step.
    pub velocity: V3,
    pub orientation: UnitQuaternion<f64>,
    /// Angular velocity at the last half step (spatial).
    pub angular_velocity: V3,
    /// Angular momentum about the centre of mass at the last half step (spatial).
    pub angular_momentum: V3,
    /// Slaved nodes and their body-frame offsets.
    pub nodes: Vec<usize>,
    pub offsets: Vec<V3>,
    /// Mass of the extra lumps and their centre (body frame offset), for gravity.
    pub lump_mass: f64,
    pub lump_offset: V3,
    /// Wrench the constraint (fixed / prescribed) applied at the last velocity update,
    /// about c. It belongs to `reaction_time` (the start of the last step): the
    /// constraint impulse around t_n is known only once v_{n+½} is.
    pub reaction: Wrench,
    pub reaction_time: f64,
    /// The centre of mass at `reaction_time` (the reaction moment is about it).
    pub reaction_center: V3,
}

/// Mass properties of point masses plus lumps: (mass, centre, inertia about the centre).
pub fn mass_properties(points: &[(f64, V3)], lumps: &[MassLump]) -> (f64, V3, Matrix3<f64>) {
    let mut mass = 0.0;
    let mut first = V3::zeros();
    for (m, x) in points {
        mass += m;
        first += *x * *m;
    }
    for l in lumps {
        mass += l.mass;
        first += l.center * l.mass;
    }
    let center = if mass > 0.0 {
        first / mass
    } else if let Some((_, x)) = points.first() {
        *x
    } else {
        lumps.first().map_or(V3::zeros(), |l| l.center)
    };
    // Parallel-axis: I = Σ m (|r|² 1 − r rᵀ) + Σ (I_lump + m (|r|² 1 − r rᵀ)).
    let point_inertia =
        |m: f64, r: V3| (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m;
    let mut inertia = Matrix3::zeros();
    for (m, x) in points {
        inertia += point_inertia(*m, x - center);
    }
    for l in lumps {
        inertia +=
            Matrix3::from_fn(|i, j| l.inertia[i][j]) + point_inertia(l.mass, l.center - center);
    }
    (mass, center, inertia)
}

impl Body {
    /// Builds a body from its definition and the slaved nodes' (mass, position).
    /// Errors (a message naming the field) if a free body has no mass or a
    /// singular inertia.
    pub fn new(def: &RigidBodyDef, node_points: &[(f64, V3)]) -> Result<Body, String> {
        let (mass, center, inertia) = mass_properties(node_points, &def.extra_mass);
        let motion = match &def.motion {
            Motion::Free => BodyMotion::Free,
            Motion::Fixed => BodyMotion::Fixed,
            Motion::PrescribedRotation { point, axis, angle } => BodyMotion::PrescribedRotation {
                point: *point,
                axis: axis.normalize(),
                angle: angle.clone(),
                angle0: angle.value(0.0),
            },
        };
        let (inertia_inv, inv_min_inertia) = if motion == BodyMotion::Free {
            if mass.is_nan() || mass <= 0.0 {
                return Err(
                    "nodes: a free rigid body needs mass (node masses or extra_mass)".into(),
                );
            }
            let eig = inertia.symmetric_eigenvalues();
            let (lo, hi) = (eig.min(), eig.max());
            if lo.is_nan() || lo <= 1e-12 * hi.max(f64::MIN_POSITIVE) {
                return Err(format!(
                    "nodes: the inertia tensor of a free rigid body is singular (principal values {:.3e}, {:.3e}, {:.3e}); add extra_mass inertia",
                    eig[0], eig[1], eig[2]
                ));
            }
            (
                inertia
                    .try_inverse()
                    .ok_or("nodes: singular inertia tensor")?,
                1.0 / lo,
            )
        } else {
            (Matrix3::zeros(), 0.0)
        };
        let lump_mass: f64 = def.extra_mass.iter().map(|l| l.mass).sum();
        let lump_offset = if lump_mass > 0.0 {
            def.extra_mass.iter().map(|l| l.center * l.mass).sum::<V3>() / lump_mass - center
        } else {
            V3::zeros()
        };
        let free = motion == BodyMotion::Free;
        let velocity = if free { def.velocity } else { V3::zeros() };
        let angular_velocity = if free {
            def.angular_velocity
        } else {
            V3::zeros()
        };
        let mut body = Body {
            name: def.name.clone(),
            mass,
            inertia,
            inertia_inv,
            inv_min_inertia,
            motion,
            center0: center,
            center,
            velocity,
            orientation: UnitQuaternion::identity(),
            angular_velocity,
            angular_momentum: inertia * angular_velocity,
            nodes: def.nodes.clone(),
            offsets: node_points.iter().map(|(_, x)| x - center).collect(),
            lump_mass,
            lump_offset,
            reaction: Wrench::default(),
            reaction_time: 0.0,
            reaction_center: center,
        };
        // A prescribed body starts where its curve says (angle(0) − angle(0) = 0: at rest
        // in its initial pose) with the curve's initial rate.
        if let BodyMotion::PrescribedRotation { axis, angle, .. } = &body.motion {
            body.angular_velocity = axis * angle.slope(0.0);
            body.velocity = body.angular_velocity.cross(&(body.center - body.pivot()));
            body.angular_momentum = body.inertia * body.angular_velocity;
        }
        Ok(body)
    }

    fn pivot(&self) -> V3 {
        match &self.motion {
            BodyMotion::PrescribedRotation { point, .. } => *point,
            _ => self.center,
        }
    }

    pub fn is_free(&self) -> bool {
        self.motion == BodyMotion::Free
    }

    /// Rotation matrix R (body → spatial).
    pub fn rotation(&self) -> Matrix3<f64> {
        self.orientation.to_rotation_matrix().into_inner()
    }

    /// Spatial inertia R I_b Rᵀ.
    pub fn spatial_inertia(&self) -> Matrix3<f64> {
        let r = self.rotation();
        r * self.inertia * r.transpose()
    }

    /// Current position of a point with body-frame offset `offset` from the centre.
    pub fn point(&self, offset: &V3) -> V3 {
        self.center + self.orientation * offset
    }

    /// Velocity of the material point at spatial position `x`.
    pub fn point_velocity(&self, x: &V3) -> V3 {
        self.velocity + self.angular_velocity.cross(&(x - self.center))
    }

    /// Body-frame offset of a point given at its initial global position.
    pub fn offset_of_initial(&self, x0: &V3) -> V3 {
        x0 - self.center0
    }

    /// Inverse effective mass of the material point at `x` along the unit direction
    /// `n`: 1/m + (r × n)·I⁻¹(r × n); 0 for bodies that do not respond to forces.
    pub fn inverse_mass_along(&self, x: &V3, n: &V3) -> f64 {
        if !self.is_free() {
            return 0.0;
        }
        let rn = (x - self.center).cross(n);
        let r = self.rotation();
        1.0 / self.mass + rn.dot(&(r * self.inertia_inv * r.transpose() * rn))
    }

    /// Generalised inverse mass of a wrench direction (force f, moment m about c):
    /// |f|²/m_b + m·I⁻¹m; 0 for bodies that do not respond to forces.
    pub fn inverse_mass_of_wrench(&self, force: &V3, moment: &V3) -> f64 {
        if !self.is_free() {
            return 0.0;
        }
        let r = self.rotation();
        force.norm_squared() / self.mass
            + moment.dot(&(r * self.inertia_inv * r.transpose() * moment))
    }

    /// An upper bound of [`Self::inverse_mass_along`] over all directions.
    pub fn inverse_mass_bound(&self, x: &V3) -> f64 {
        if !self.is_free() {
            return 0.0;
        }
        1.0 / self.mass + (x - self.center).norm_squared() * self.inv_min_inertia
    }

    /// Inverse rotational inertia about the unit spatial axis `a`: a·I⁻¹a (0 if not free).
    pub fn inverse_inertia_about(&self, a: &V3) -> f64 {
        if !self.is_free() {
            return 0.0;
        }
        let r = self.rotation();
        a.dot(&(r * self.inertia_inv * r.transpose() * a))
    }

    /// Angular velocity from angular momentum with the orientation `q`.
    fn omega_from_momentum(&self, q: &UnitQuaternion<f64>, l: &V3) -> V3 {
        let r = q.to_rotation_matrix().into_inner();
        r * (self.inertia_inv * (r.transpose() * l))
    }

    /// Velocity phase: from v_{n−½}, L_{n−½} to the half-step values after, given the
    /// applied wrench (about c) at t_n, the velocity step `dt_vel` = (Δt_{n−½}+Δt_{n+½})/2,
    /// the position step `dt` = Δt_{n+½} and the time t_n (prescribed motion).
    pub fn update_velocity(&mut self, applied: &Wrench, dt_vel: f64, dt: f64, time: f64) {
        self.reaction_time = time;
        self.reaction_center = self.center;
        match &self.motion {
            BodyMotion::Free => {
                self.velocity += applied.force * (dt_vel / self.mass);
                self.angular_momentum += applied.moment * dt_vel;
                // Midpoint orientation, fixed-point iterations (converges for |ω|Δt < 2;
                // a handful suffices for the |ω|Δt ≪ 1 of explicit steps).
                let mut omega = self.omega_from_momentum(&self.orientation, &self.angular_momentum);
                for _ in 0..4 {
                    let mid =
                        UnitQuaternion::from_scaled_axis(omega * (0.5 * dt)) * self.orientation;
                    omega = self.omega_from_momentum(&mid, &self.angular_momentum);
                }
                self.angular_velocity = omega;
                self.reaction = Wrench::default();
            }
            BodyMotion::Fixed => {
                self.reaction = Wrench {
                    force: -applied.force,
                    moment: -applied.moment,
                };
            }
            BodyMotion::PrescribedRotation {
                point,
                axis,
                angle,
                angle0,
            } => {
                let (point, axis) = (*point, *axis);
                let theta_now = angle.value(time) - angle0;
                let theta_next = angle.value(time + dt) - angle0;
                let omega = axis * ((theta_next - theta_now) / dt);
                let next_center = point
                    + UnitQuaternion::from_scaled_axis(axis * theta_next) * (self.center0 - point);
                let velocity = (next_center - self.center) / dt;
                let mid = UnitQuaternion::from_scaled_axis(omega * (0.5 * dt)) * self.orientation;
                let r = mid.to_rotation_matrix().into_inner();
                let momentum = r * self.inertia * r.transpose() * omega;
                self.reaction = Wrench {
                    force: (velocity - self.velocity) * (self.mass / dt_vel) - applied.force,
                    moment: (momentum - self.angular_momentum) / dt_vel - applied.moment,
                };
                self.velocity = velocity;
                self.angular_velocity = omega;
                self.angular_momentum = momentum;
            }
        }
    }

    /// Position phase: c_{n+1}, R_{n+1} from the half-step velocities.
    pub fn update_position(&mut self, dt: f64, time_next: f64) {
        match &self.motion {
            BodyMotion::Free => {
                self.center += self.velocity * dt;
                self.orientation =
                    UnitQuaternion::from_scaled_axis(self.angular_velocity * dt) * self.orientation;
            }
            BodyMotion::Fixed => {}
            BodyMotion::PrescribedRotation {
                point,
                axis,
                angle,
                angle0,
            } => {
                let rot =
                    UnitQuaternion::from_scaled_axis(*axis * (angle.value(time_next) - angle0));
                self.center = point + rot * (self.center0 - point);
                self.orientation = rot;
            }
        }
    }

    /// Kinetic energy ½ m v² + ½ ω·Iω for the given (time-centred) velocities.
    pub fn kinetic_energy(&self, velocity: &V3, angular_velocity: &V3) -> f64 {
        0.5 * self.mass * velocity.norm_squared()
            + 0.5 * angular_velocity.dot(&(self.spatial_inertia() * angular_velocity))
    }

    /// Angular velocity that goes with a (time-centred) angular momentum at the
    /// current orientation (free bodies), for the kinetic energy at whole steps.
    pub fn angular_velocity_of(&self, momentum: &V3) -> V3 {
        self.omega_from_momentum(&self.orientation, momentum)
    }

    /// The reaction moment about a point `p` instead of the centre of mass.
    pub fn reaction_moment_about(&self, p: &V3) -> V3 {
        self.reaction.moment + (self.reaction_center - p).cross(&self.reaction.force)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_properties_of_a_dumbbell_and_a_lump() {
        // Two 1 kg points at x = ±1: I_yy = I_zz = 2, I_xx = 0.
        let (m, c, i) = mass_properties(
            &[
                (1.0, V3::new(-1.0, 0.0, 0.0)),
                (1.0, V3::new(1.0, 0.0, 0.0)),
            ],
            &[],
        );
        assert_eq!(m, 2.0);
        assert_eq!(c, V3::zeros());
        assert!((i - Matrix3::from_diagonal(&V3::new(0.0, 2.0, 2.0))).norm() < 1e-12);
        // A lump of 2 kg with I = diag(1,1,1) at x = 3 added: c = (−1 + 1 + 6)/4 = 1.5.
        let lump = MassLump {
            mass: 2.0,
            center: V3::new(3.0, 0.0, 0.0),
            inertia: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        };
        let (m, c, i) = mass_properties(
            &[
                (1.0, V3::new(-1.0, 0.0, 0.0)),
                (1.0, V3::new(1.0, 0.0, 0.0)),
            ],
            &[lump],
        );
        assert_eq!(m, 4.0);
        assert!((c.x - 1.5).abs() < 1e-12);
        // I_yy = 1·2.5² + 1·0.5² + 1 + 2·1.5² = 6.25 + 0.25 + 1 + 4.5 = 12
        assert!((i[(1, 1)] - 12.0).abs() < 1e-12);
        assert!((i[(0, 0)] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn free_body_without_inertia_is_rejected() {
        let def = RigidBodyDef {
            nodes: vec![0, 1],
            ..RigidBodyDef::default()
        };
        let pts = [
            (1.0, V3::new(-1.0, 0.0, 0.0)),
            (1.0, V3::new(1.0, 0.0, 0.0)),
        ];
        assert!(Body::new(&def, &pts).unwrap_err().contains("singular"));
        let fixed = RigidBodyDef {
            motion: Motion::Fixed,
            ..def
        };
        assert!(Body::new(&fixed, &pts).is_ok());
    }

    #[test]
    fn constant_force_and_moment_on_a_sphere() {
        // Isotropic inertia: no gyroscopic coupling, so v = F t / m and ω = M t / I exactly.
        let lump = MassLump {
            mass: 2.0,
            center: V3::zeros(),
            inertia: [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]],
        };
        let def = RigidBodyDef {
            extra_mass: vec![lump],
            ..RigidBodyDef::default()
        };
        let mut b = Body::new(&def, &[]).unwrap();
        let w = Wrench {
            force: V3::new(4.0, 0.0, 0.0),
            moment: V3::new(0.0, 0.0, 1.0),
        };
        let dt = 1e-3;
        for n in 0..1000 {
            let dt_vel = if n == 0 { 0.5 * dt } else { dt };
            b.update_velocity(&w, dt_vel, dt, n as f64 * dt);
            b.update_position(dt, (n + 1) as f64 * dt);
        }
        // x = ½ a t² = ½·2·1 = 1 m; angle = ½ (M/I) t² = 1 rad about z.
        assert!((b.center.x - 1.0).abs() < 1e-9);
        assert!((b.orientation.angle() - 1.0).abs() < 1e-9);
        assert!((b.orientation.axis().unwrap().z - 1.0).abs() < 1e-12);
    }
}
