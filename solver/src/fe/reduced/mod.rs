//! The model integrated in the coordinate of its one revolute joint (reduced
//! coordinates), for the models where the FE engine's penalty joint costs more than
//! everything else: one rigid body turning on a revolute joint against fixed
//! bodies, with muscles, springs and free point masses (the arm on its hinge, the
//! volunteer rig's handle).
//!
//! The state is the joint angle θ and the free masses' positions. Every force term
//! is the engine's own law (`terms.rs`). What goes is the penalty constraint: the
//! body turns about the axis exactly, so the step is set by the physical terms
//! (muscles, joint spring, rig spring), no longer by the joint's penalty springs.
//! The step is the stable step of the coupled system × the model's
//! `control.safety_factor`, shortened to land on the requested time;
//! `control.dt_max` does not apply (it is the FE model's cap), `control.dt_override`
//! does.
//!
//! The integrator is the engine's central difference, with three changes, each
//! needed because its steps are as long as the communication step (1 ms):
//!
//! 1. The viscous terms (muscle force–velocity and damping, the joint's damper)
//!    see the velocity at t_n extrapolated from the last two half steps,
//!    v_{n−½} + ½Δt_{n−½} a_{n−1}, not v_{n−½}. With the engine's lagged rate the
//!    scheme is first order in the damping: 0.25° on simulation 26 at 1 ms
//!    (measured).
//! 2. When the activations change at t_n (the controller's new output at a
//!    communication point), the velocity update across t_n takes the forces with
//!    the old activations for the half step before it and with the new ones for
//!    the half step after (kick–drift–kick). A kick with the new ones alone
//!    applies them half a step early at every communication point: first order,
//!    0.023° on simulation 32 at 1 ms (measured).
//! 3. The energy account (`energy.rs`) takes the kinetic energy at the
//!    kick–drift–kick whole-step velocity, with the scheme's exact residual as its
//!    jump term ([`ReducedSimulation::step_within`]), so its drift is round-off.
//!    The engine's interpolated whole-step velocity accrues a drift at every change
//!    of activation: second order in the change, yet 5 % over 780 s of an
//!    activation sawtooth (measured).
//!
//! What it refuses, naming the part: contacts, solids and beams (deformable parts),
//! more or other joints, a second moving body, loads on the turning body other
//! than gravity and nodal forces. Those models need the FE engine.

mod rigid_paths;
mod terms;

use nalgebra::Vector3;

use crate::fe::assembly::{self, Slot};
use crate::fe::energy::{Energies, Energy, ALL_CATEGORIES, CATEGORIES};
use crate::fe::error::SimError;
use crate::fe::forces::PointRef;
use crate::fe::joints::JointKind;
use crate::fe::model::{Control, Joint, Load, Material, Model};
use crate::fe::rigid::BodyMotion;
use crate::fe::step::{check_energy, choose_dt, StableStep};

use rigid_paths::RigidPaths;
use terms::{
    Anchor, At, Evaluation, FreeMasses, Passive, ReducedDiscrete, ReducedJoint, ReducedMuscle,
    Scratch, Terms, TurningBody, TurningPoint,
};

type V3 = Vector3<f64>;

/// The joint's state as [`ReducedSimulation::joint_sample`] reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSample {
    /// θ [rad] and θ̇ [rad/s] (at the last half step, as the engine reports it).
    pub angle: f64,
    pub angular_velocity: f64,
    /// The resisting moments of the joint's spring, M(θ), and damper, c·θ̇ [N m]
    /// (the moment on the turning body is minus these).
    pub spring_moment: f64,
    pub damping_moment: f64,
}

#[derive(Clone, Copy, Debug)]
enum ElementSlot {
    Muscle(usize),
    Discrete(usize),
    Other,
}

/// A model in the coordinate of its revolute joint (see the module doc).
#[derive(Clone, Debug)]
pub struct ReducedSimulation {
    control: Control,
    loads: Vec<Load>,
    muscle_groups: Vec<String>,
    /// The muscles of each of `muscle_groups`.
    group_members: Vec<Vec<usize>>,
    theta0: f64,
    body: TurningBody,
    joint: ReducedJoint,
    muscles: Vec<ReducedMuscle>,
    rigid_paths: RigidPaths,
    discretes: Vec<ReducedDiscrete>,
    node_anchor: Vec<Option<Anchor>>,
    slots: Vec<ElementSlot>,
    free: FreeMasses,
    /// θ − θ₀ at t_n, θ̇ at t_{n−½} and θ̈ at t_{n−1}.
    phi: f64,
    rate: f64,
    accel: f64,
    /// Σ (Δt²/8)(m|a⁻|² − m|a⁺|²) of the steps so far, the last step's a⁻ still to
    /// come ([`Self::step_within`]).
    jump_carried: f64,
    time: f64,
    steps: u64,
    dt_prev: f64,
    /// The terms at the current state (`evaluated`), summed with the current
    /// activations (`assembled`): an activation alone changes only the sum.
    passive: Passive,
    eval: Evaluation,
    /// The same terms with the activations of the step before ([`Self::step_within`]).
    eval_before: Evaluation,
    stable: StableStep,
    evaluated: bool,
    assembled: bool,
    energy: Energy,
    scratch: Scratch,
}

/// A model value the reduced integrator cannot take.
fn refuse(path: impl Into<String>, why: impl std::fmt::Display) -> SimError {
    SimError::invalid(
        path,
        format!("{why}: the reduced-coordinate integrator takes one body on one revolute joint (use the FE integrator)"),
    )
}

impl ReducedSimulation {
    /// Builds the model at t = 0 (the same assembly as the FE engine's, then reduced),
    /// or says which part it cannot reduce.
    pub fn new(model: &Model) -> Result<ReducedSimulation, SimError> {
        let a = assembly::assemble(model)?;
        if !model.contacts.is_empty() {
            return Err(refuse("contacts[0]", "a contact"));
        }
        // Deformable parts first: they are what a user asking for this most
        // likely has to hear about (a deformable arm also has more joints).
        let mut slots = vec![ElementSlot::Other; model.elements.len()];
        for (e, slot) in a.elements.slots.iter().enumerate() {
            match slot {
                Slot::Solid(_) => return Err(refuse(format!("elements[{e}]"), "a hexahedron")),
                Slot::Beam(_) => return Err(refuse(format!("elements[{e}]"), "a beam")),
                Slot::Muscle(i) => slots[e] = ElementSlot::Muscle(*i),
                Slot::Discrete(i) => slots[e] = ElementSlot::Discrete(*i),
                Slot::PointMass => {}
            }
        }
        let [joint] = a.joints.as_slice() else {
            return Err(refuse("joints", format!("{} joints", a.joints.len())));
        };
        let Some(Joint::Revolute { point, .. }) = model.joints.first() else {
            return Err(refuse("joints[0]", "not a revolute joint"));
        };
        if joint.kind != JointKind::Revolute {
            return Err(refuse("joints[0]", "not a revolute joint"));
        }
        let turning = joint.body_b;
        for (b, body) in a.bodies.iter().enumerate() {
            let moves = body.motion != BodyMotion::Fixed;
            if b == turning && !body.is_free() {
                return Err(refuse(
                    format!("rigid_bodies[{b}]"),
                    "the joint's body is not free",
                ));
            }
            if b != turning && moves {
                return Err(refuse(format!("rigid_bodies[{b}]"), "a second moving body"));
            }
        }
        let axis = joint.axis(&a.bodies);
        let point = *point;
        let tb = &a.bodies[turning];
        let off = tb.center - point;
        let off_axis = off - axis * axis.dot(&off);
        let inertia = axis.dot(&(tb.spatial_inertia() * axis)) + tb.mass * off_axis.norm_squared();
        let body = TurningBody {
            inertia,
            inverse_inertia: 1.0 / inertia,
            mass: tb.mass,
            center: TurningPoint::new(&tb.center, &point, &axis),
        };
        let anchor_on = |b: usize, x: &V3| {
            if b == turning {
                Anchor::Turning(TurningPoint::new(x, &point, &axis))
            } else {
                Anchor::Fixed(*x)
            }
        };
        let mut free = FreeMasses::default();
        let node_anchor: Vec<Option<Anchor>> = (0..a.nodes.x.len())
            .map(|k| match a.nodes.owner[k] {
                Some(b) => Some(anchor_on(b, &a.nodes.x[k])),
                None if a.nodes.integrated[k] => {
                    free.node.push(k);
                    free.mass.push(a.nodes.mass[k]);
                    free.x.push(a.nodes.x[k]);
                    free.v.push(a.nodes.v[k]);
                    free.a.push(V3::zeros());
                    free.v_at.push(a.nodes.v[k]);
                    Some(Anchor::Free(free.node.len() - 1))
                }
                None => None,
            })
            .collect();
        let node = |k: usize, what: &str| {
            node_anchor[k].ok_or_else(|| {
                refuse(
                    what.to_string(),
                    format!("node {k} has no mass and no body"),
                )
            })
        };
        let muscle_groups: Vec<String> = model
            .materials
            .iter()
            .filter(|(_, m)| matches!(m, Material::Muscle(_)))
            .map(|(name, _)| name.clone())
            .collect();
        let muscles = a
            .elements
            .muscles
            .iter()
            .map(|m| {
                let path = m
                    .path
                    .iter()
                    .map(|p| match *p {
                        PointRef::Node(k) => node(k, &format!("elements[{}]", m.element)),
                        PointRef::Body(b, offset) => Ok(anchor_on(b, &a.bodies[b].point(&offset))),
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(ReducedMuscle {
                    element: m.element,
                    group: muscle_groups
                        .iter()
                        .position(|g| *g == m.group)
                        .expect("a muscle's material is a muscle material (assembly checks it)"),
                    path,
                    rigid_path: None,
                    geometry: m.geometry,
                    material: m.material.clone(),
                    constants: m.constants,
                    activation: m.activation,
                    activation_before: m.activation,
                    parts: Default::default(),
                    dl_dtheta: 0.0,
                    inverse_mass: 0.0,
                    free_gradients: Vec::new(),
                })
            })
            .collect::<Result<Vec<ReducedMuscle>, SimError>>()?;
        // The paths without a free mass on them are evaluated together.
        let rigid: Vec<usize> = (0..muscles.len())
            .filter(|&i| !muscles[i].path.iter().any(|a| matches!(a, Anchor::Free(_))))
            .collect();
        let paths: Vec<_> = rigid
            .iter()
            .map(|&i| {
                let m = &muscles[i];
                (m.element, m.path.as_slice(), m.constants)
            })
            .collect();
        let rigid_paths = RigidPaths::new(&paths);
        let mut muscles = muscles;
        for (p, i) in rigid.into_iter().enumerate() {
            muscles[i].rigid_path = Some(p);
        }
        let discretes = a
            .elements
            .discretes
            .iter()
            .map(|d| {
                let what = format!("elements[{}]", d.element);
                Ok(ReducedDiscrete {
                    element: d.element,
                    ends: [node(d.nodes[0], &what)?, node(d.nodes[1], &what)?],
                    law: d.law.clone(),
                    force: 0.0,
                })
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        for (i, load) in model.loads.iter().enumerate() {
            if let Load::BodyForce { body, .. } | Load::BodyMoment { body, .. } = load {
                if *body == turning {
                    return Err(refuse(format!("loads[{i}]"), "a load on the turning body"));
                }
            }
        }
        let mut sim = ReducedSimulation {
            control: Control {
                dt_max: None,
                ..model.control.clone()
            },
            loads: model.loads.clone(),
            group_members: (0..muscle_groups.len())
                .map(|g| {
                    (0..muscles.len())
                        .filter(|&m| muscles[m].group == g)
                        .collect()
                })
                .collect(),
            muscle_groups,
            theta0: joint.initial_angle,
            body,
            joint: ReducedJoint {
                spring: joint.spring.clone(),
                damping: joint.damping,
            },
            muscles,
            rigid_paths,
            discretes,
            node_anchor,
            slots,
            free,
            phi: 0.0,
            rate: tb.angular_velocity.dot(&axis),
            accel: 0.0,
            jump_carried: 0.0,
            time: 0.0,
            steps: 0,
            dt_prev: 0.0,
            passive: Passive::default(),
            eval: Evaluation::default(),
            eval_before: Evaluation::default(),
            stable: StableStep::default(),
            evaluated: false,
            assembled: false,
            energy: Energy::default(),
            scratch: Scratch::default(),
        };
        sim.ensure_forces()?;
        Ok(sim)
    }

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The last step taken [s] (0 before the first).
    pub fn last_dt(&self) -> f64 {
        self.dt_prev
    }
    /// The turning body's moment of inertia about the joint axis [kg m²].
    pub fn inertia(&self) -> f64 {
        self.body.inertia
    }
    /// The stable step at the current state, before the safety factor [s].
    pub fn stable_dt(&mut self) -> Result<f64, SimError> {
        self.ensure_forces()?;
        Ok(self.eval.stable_dt)
    }
    /// θ [rad] at the current state.
    pub fn joint_angle(&self) -> f64 {
        self.theta0 + self.phi
    }
    /// The joint's angle, rate and moments at the current state.
    pub fn joint_sample(&mut self) -> Result<JointSample, SimError> {
        self.ensure_evaluated()?;
        Ok(JointSample {
            angle: self.joint_angle(),
            angular_velocity: self.rate,
            spring_moment: self.passive.spring_moment,
            damping_moment: self.passive.damping_moment,
        })
    }
    /// Axial force [N] of a muscle or discrete element at the current state.
    pub fn element_force(&mut self, element: usize) -> Result<f64, SimError> {
        self.ensure_evaluated()?;
        self.evaluated_force(element)
    }
    /// [`Self::element_force`] of every `elements[i]`, given to `each(i, force)`,
    /// the state evaluated once.
    pub fn each_element_force(
        &mut self,
        elements: &[usize],
        each: &mut dyn FnMut(usize, f64),
    ) -> Result<(), SimError> {
        self.ensure_evaluated()?;
        for (i, &e) in elements.iter().enumerate() {
            each(i, self.evaluated_force(e)?);
        }
        Ok(())
    }

    fn evaluated_force(&self, element: usize) -> Result<f64, SimError> {
        match self.slots.get(element) {
            Some(ElementSlot::Muscle(m)) => {
                let m = &self.muscles[*m];
                Ok(m.parts.force(m.activation, &m.geometry, &m.material))
            }
            Some(ElementSlot::Discrete(d)) => Ok(self.discretes[*d].force),
            _ => Err(SimError::NoSuch {
                what: "muscle or discrete element",
                index: element,
            }),
        }
    }

    /// Position [m] of a free point mass (by model node index).
    pub fn free_position(&self, node: usize) -> Option<V3> {
        let i = self.free.node.iter().position(|&k| k == node)?;
        Some(self.free.x[i])
    }
    /// Energies at the last accounting time (one step behind, as the engine's).
    pub fn energies(&self) -> Energies {
        self.energy.current
    }

    /// The joint's damping [N m s/rad] from now on (the joint is the only one).
    pub fn set_joint_damping(&mut self, damping: f64) -> Result<(), SimError> {
        if !(damping.is_finite() && damping >= 0.0) {
            return Err(SimError::invalid(
                "damping of joints[0]",
                format!("{damping} must be >= 0"),
            ));
        }
        self.joint.damping = damping;
        self.evaluated = false;
        Ok(())
    }

    /// Sets the activation of every muscle of a muscle material (group); returns how
    /// many were set. A name that is not a muscle material is an error.
    pub fn set_group_activation(
        &mut self,
        material: &str,
        activation: f64,
    ) -> Result<usize, SimError> {
        if !(0.0..=1.0).contains(&activation) {
            return Err(SimError::invalid(
                format!("activation of group {material}"),
                format!("{activation} is outside [0, 1]"),
            ));
        }
        let Some(group) = self.muscle_groups.iter().position(|g| g == material) else {
            return Err(SimError::invalid(
                format!("activation of group {material}"),
                format!("\"{material}\" is not a muscle material of the model"),
            ));
        };
        for &m in &self.group_members[group] {
            self.muscles[m].activation = activation;
        }
        self.assembled = false;
        Ok(self.group_members[group].len())
    }

    /// Steps until exactly t = `to`, with equal stable steps.
    pub fn advance(&mut self, to: f64) -> Result<(), SimError> {
        if !to.is_finite() || to < self.time {
            return Err(SimError::TimeInPast {
                time: self.time,
                to,
            });
        }
        while self.time < to {
            self.step_within(to)?;
        }
        Ok(())
    }

    /// The terms at the current state (what queries need).
    fn ensure_evaluated(&mut self) -> Result<(), SimError> {
        if !self.evaluated {
            // The velocities at t_n (module doc); at t = 0 the initial ones.
            let half = 0.5 * self.dt_prev;
            for k in 0..self.free.v.len() {
                self.free.v_at[k] = self.free.v[k] + self.free.a[k] * half;
            }
            let at = At {
                time: self.time,
                phi: self.phi,
                theta: self.theta0 + self.phi,
                rate: self.rate + self.accel * half,
                free: &self.free,
            };
            let mut terms = Terms {
                body: &self.body,
                joint: &self.joint,
                muscles: &mut self.muscles,
                rigid_paths: &mut self.rigid_paths,
                discretes: &mut self.discretes,
                loads: &self.loads,
                node_anchor: &self.node_anchor,
            };
            terms::evaluate(&mut terms, &at, &mut self.passive, &mut self.scratch)?;
            self.evaluated = true;
            self.assembled = false;
        }
        Ok(())
    }

    /// The terms summed with the current activations (what a step needs).
    fn ensure_forces(&mut self) -> Result<(), SimError> {
        self.ensure_evaluated()?;
        if !self.assembled {
            terms::assemble(&self.muscles, &self.passive, &mut self.eval);
            self.assembled = true;
        }
        Ok(())
    }

    /// One central-difference step, landing on `limit` (`step/update.rs`'s scheme
    /// and energy account, for one angle and the free masses).
    fn step_within(&mut self, limit: f64) -> Result<(), SimError> {
        self.ensure_forces()?;
        // What limits the step, named only when it changes (no allocation per step).
        self.stable.dt = self.eval.stable_dt;
        if self.stable.limiting.as_deref() != Some(self.eval.limiting) {
            self.stable.limiting = Some(self.eval.limiting.to_string());
        }
        let (dt, landed) = choose_dt(&self.control, &self.stable, self.time, limit)?;
        let dt_before = self.dt_prev;
        let (mut before, mut after) = ([0.0; CATEGORIES], [0.0; CATEGORIES]);
        // The activations changed at t_n (a communication point): the half step
        // before t_n belongs to the old ones, the one after to the new (module doc).
        let changed = dt_before > 0.0
            && self
                .muscles
                .iter()
                .any(|m| m.activation != m.activation_before);
        if changed {
            terms::assemble_before(&self.muscles, &self.passive, &mut self.eval_before);
        }
        let (e, e0) = (
            &self.eval,
            if changed {
                &self.eval_before
            } else {
                &self.eval
            },
        );
        // Kick–drift–kick: v_n = v_{n−½} + ½Δt₋ a⁻_n, v_{n+½} = v_n + ½Δt₊ a⁺_n,
        // with a⁻ from the forces of the step before t_n and a⁺ from those after.
        // Over each step the kinetic energy at its ends minus the trapezoidal work
        // is exactly (Δt²/8)(m|a⁻_{n+1}|² − m|a⁺_n|²); `jump` carries the sum of
        // those so far, so the account's drift is round-off alone and its jump
        // term still grows without bound in an unstable run (fe::energy).
        let i = self.body.inertia;
        let total: f64 = e.moment.iter().sum();
        let total0: f64 = e0.moment.iter().sum();
        self.accel = total / i;
        let accel0 = total0 / i;
        let rate_whole = self.rate + 0.5 * dt_before * accel0;
        let rate_after = rate_whole + 0.5 * dt * self.accel;
        for c in 0..CATEGORIES {
            before[c] += e0.moment[c] * self.rate * dt_before;
            after[c] += e.moment[c] * rate_after * dt;
        }
        let mut kinetic = 0.5 * i * rate_whole * rate_whole;
        let mut jump_before = i * accel0 * accel0;
        let mut jump_after = i * self.accel * self.accel;
        for (k, f) in e.free.iter().enumerate() {
            let f0 = &e0.free[k];
            let m = self.free.mass[k];
            let v_before = self.free.v[k];
            let total: V3 = f.iter().sum();
            let total0: V3 = f0.iter().sum();
            self.free.a[k] = total / m;
            let a0 = total0 / m;
            let v_whole = v_before + a0 * (0.5 * dt_before);
            let v_after = v_whole + self.free.a[k] * (0.5 * dt);
            for c in 0..CATEGORIES {
                before[c] += f0[c].dot(&v_before) * dt_before;
                after[c] += f[c].dot(&v_after) * dt;
            }
            kinetic += 0.5 * m * v_whole.norm_squared();
            jump_before += m * a0.norm_squared();
            jump_after += m * self.free.a[k].norm_squared();
            self.free.v[k] = v_after;
            self.free.x[k] += v_after * dt;
        }
        for (c, cat) in ALL_CATEGORIES.into_iter().enumerate() {
            self.energy.add_work(cat, before[c], after[c]);
        }
        let jump = self.jump_carried + dt_before * dt_before / 8.0 * jump_before;
        self.energy.close(self.time, kinetic, jump);
        self.jump_carried = jump - dt * dt / 8.0 * jump_after;
        for m in self.muscles.iter_mut() {
            m.activation_before = m.activation;
        }
        self.rate = rate_after;
        self.phi += rate_after * dt;
        self.time = if landed { limit } else { self.time + dt };
        self.steps += 1;
        self.dt_prev = dt;
        self.evaluated = false;
        if !(self.phi.is_finite() && self.rate.is_finite()) {
            return Err(SimError::NonFinite {
                time: self.time,
                what: "the joint angle or its rate".into(),
            });
        }
        if let Some(k) = (0..self.free.x.len()).find(|&k| {
            !(self.free.x[k].iter().all(|x| x.is_finite())
                && self.free.v[k].iter().all(|v| v.is_finite()))
        }) {
            return Err(SimError::NonFinite {
                time: self.time,
                what: format!("node {}'s state", self.free.node[k]),
            });
        }
        check_energy(
            self.steps,
            &self.energy.current,
            self.control.energy_error_threshold,
        )
    }
}
