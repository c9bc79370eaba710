//! The explicit central-difference integrator with lumped mass: [`Simulation`].
//!
//! One step, in the order of explicit codes (OpenRadioss `resol`):
//!
//! 1. **forces** at x_n (rates from v_{n−½}): solids, muscles, discrete elements,
//!    joints, loads; each element also reports its stable step;
//! 2. **time step** Δt_{n+½} = safety · min(element steps), bounded by `dt_max`,
//!    shortened to land exactly on a requested time;
//! 3. **velocities** v_{n+½} = v_{n−½} + Δt_n M⁻¹ f_n, Δt_n = ½(Δt_{n−½} + Δt_{n+½})
//!    for free nodes; forces on slaved nodes are gathered to their rigid bodies,
//!    which update their own momenta (`rigid.rs`); constrained bodies compute
//!    their reactions;
//! 4. **energies** at t_n (`energy.rs`);
//! 5. **positions** x_{n+1} = x_n + Δt_{n+½} v_{n+½}; slaved nodes follow their bodies;
//! 6. **checks**: non-finite values, energy balance.
//!
//! The forces of step 1 are kept until something changes them (a step, a new
//! activation), so reading outputs at t_n and then stepping evaluates them once.

use nalgebra::Vector3;

use crate::fe::deck;
use crate::fe::elements::hex8::{Hex8, Hex8Error, HourglassControl};
use crate::fe::elements::muscle::{
    muscle_force, polyline, MuscleGeometry, MuscleMaterial, MuscleState, PathPoint,
};
use crate::fe::elements::spring::Discrete;
use crate::fe::energy::{Category, Energies, Energy, CATEGORIES};
use crate::fe::error::{DeckError, SimError};
use crate::fe::joints::{oscillator_dt, JointForce, JointKind, JointReport, JointState, SpringLaw};
use crate::fe::loads;
use crate::fe::materials::NeoHookean;
use crate::fe::model::{Element, Joint, Load, Material, Model, ViaPoint};
use crate::fe::output::History;
use crate::fe::rigid::{Body, Wrench};

type V3 = Vector3<f64>;

/// Steps during which the energy drift is reported but does not stop the run.
///
/// A load that starts from zero energy (a ramp, gravity switched on) makes the
/// relative residual of the first n steps O(1/n) — the trapezoidal work and the
/// central-difference kinetic energy differ by one step's worth while the energy
/// scale is still that of a few steps — without anything being wrong (a cantilever
/// under a smooth tip-load ramp shows 6 % after 3 steps, 0.003 % once loaded).
/// Blow-ups are still caught from the first step: the velocity-jump test below
/// does not wait, and an unstable step makes the jump energy grow exponentially.
pub const ENERGY_DRIFT_GRACE_STEPS: u64 = 100;

/// A point an element acts on: a node (free or slaved) or a point fixed to a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PointRef {
    Node(usize),
    /// Body index and body-frame offset from its centre of mass.
    Body(usize, V3),
}

/// A muscle element at run time.
#[derive(Clone, Debug)]
pub struct Muscle {
    /// Index in the model's element list.
    pub element: usize,
    pub name: String,
    /// Material (group) name.
    pub group: String,
    pub path: Vec<PointRef>,
    pub material: MuscleMaterial,
    pub geometry: MuscleGeometry,
    pub activation: f64,
    /// At the last force evaluation: length [m], lengthening velocity [m/s], response.
    pub length: f64,
    pub velocity: f64,
    pub state: MuscleState,
}

#[derive(Clone, Debug)]
struct DiscreteElement {
    element: usize,
    nodes: [usize; 2],
    law: Discrete,
    length: f64,
    force: f64,
}

/// Registers a spring or damper between `nodes` (its length starts at the rest length).
fn discrete_slot(
    element: usize,
    nodes: [usize; 2],
    law: Discrete,
    used: &mut [bool],
    discretes: &mut Vec<DiscreteElement>,
) -> Slot {
    used[nodes[0]] = true;
    used[nodes[1]] = true;
    let length = law.rest_length;
    discretes.push(DiscreteElement {
        element,
        nodes,
        law,
        length,
        force: 0.0,
    });
    Slot::Discrete(discretes.len() - 1)
}

#[derive(Clone, Debug)]
struct Solid {
    element: usize,
    nodes: [usize; 8],
    hex: Hex8,
    material: NeoHookean,
    hourglass: HourglassControl,
    /// Mass-scaling factor on the element's mass (1 = none).
    mass_factor: f64,
    volume_ratio: f64,
}

#[derive(Clone, Copy, Debug)]
enum Slot {
    Solid(usize),
    Muscle(usize),
    Discrete(usize),
    PointMass,
}

/// Per-category forces on nodes and directly on bodies (about their centres).
#[derive(Clone, Debug)]
struct Forces {
    nodal: [Vec<V3>; CATEGORIES],
    body: Vec<[Wrench; CATEGORIES]>,
}

impl Forces {
    fn clear(&mut self) {
        for c in &mut self.nodal {
            c.iter_mut().for_each(|f| *f = V3::zeros());
        }
        self.body
            .iter_mut()
            .for_each(|w| *w = [Wrench::default(); CATEGORIES]);
    }
    /// Adds force `f` acting at `x` on a node or (directly) on a body.
    fn apply(&mut self, bodies: &[Body], at: PointRef, x: &V3, f: V3, cat: Category) {
        match at {
            PointRef::Node(n) => self.nodal[cat as usize][n] += f,
            PointRef::Body(b, _) => self.apply_to_body(bodies, b, x, f, cat),
        }
    }
    fn apply_to_body(&mut self, bodies: &[Body], b: usize, x: &V3, f: V3, cat: Category) {
        let w = &mut self.body[b][cat as usize];
        w.force += f;
        w.moment += (x - bodies[b].center).cross(&f);
    }
}

/// A running explicit simulation of a [`Model`].
#[derive(Clone, Debug)]
pub struct Simulation {
    model: Model,
    time: f64,
    steps: u64,
    /// Δt_{n−½}: the last position step (0 before the first step).
    dt_prev: f64,
    x: Vec<V3>,
    v: Vec<V3>,
    mass: Vec<f64>,
    owner: Vec<Option<usize>>,
    /// Free nodes with mass: integrated by the nodal update.
    integrated: Vec<bool>,
    forces: Forces,
    forces_valid: bool,
    solids: Vec<Solid>,
    muscles: Vec<Muscle>,
    discretes: Vec<DiscreteElement>,
    slots: Vec<Slot>,
    bodies: Vec<Body>,
    joints: Vec<JointState>,
    energy: Energy,
    /// Stable step estimate (before the safety factor) and the element that sets it.
    stable_dt: f64,
    limiting: Option<String>,
    added_mass: f64,
    history: History,
    output_count: u64,
    scratch_points: Vec<PathPoint>,
    scratch_gradients: Vec<V3>,
    scratch_joint_forces: Vec<JointForce>,
    scratch_joint_moments: Vec<(Option<usize>, V3, V3)>,
}

fn invalid(path: String, message: impl Into<String>) -> SimError {
    SimError::Deck(DeckError::invalid(path, message))
}

impl Simulation {
    /// Reads a deck and builds its simulation.
    pub fn from_deck(path: impl AsRef<std::path::Path>) -> Result<Simulation, SimError> {
        Simulation::new(&deck::load(path)?)
    }

    /// Validates the model and builds the simulation at t = 0 (forces evaluated,
    /// first output row recorded).
    pub fn new(model: &Model) -> Result<Simulation, SimError> {
        deck::validate(model)?;
        let n = model.nodes.len();
        let x: Vec<V3> = model.nodes.iter().map(|n| n.position).collect();
        let mut v: Vec<V3> = model.nodes.iter().map(|n| n.velocity).collect();
        let mut mass: Vec<f64> = model.nodes.iter().map(|n| n.mass).collect();
        let mut used = vec![false; n];
        let mut solids = Vec::new();
        let mut muscles = Vec::new();
        let mut discretes = Vec::new();
        let mut slots = Vec::new();
        let mut added_mass = 0.0;
        let safety = model.control.safety_factor;

        for (i, e) in model.elements.iter().enumerate() {
            let slot = match e {
                Element::Hex8 {
                    nodes, material, ..
                } => {
                    let Some(Material::NeoHookean {
                        density,
                        young,
                        poisson,
                        hourglass,
                    }) = model.materials.get(material)
                    else {
                        return Err(invalid(
                            format!("elements[{i}].material"),
                            "not a neo_hookean material",
                        ));
                    };
                    let material = NeoHookean {
                        density: *density,
                        young: *young,
                        poisson: *poisson,
                    };
                    let hourglass = hourglass.map_or_else(HourglassControl::default, |c| {
                        HourglassControl { coefficient: c }
                    });
                    let reference = nodes.map(|k| x[k]);
                    let hex = Hex8::new(&reference)
                        .map_err(|e| invalid(format!("elements[{i}]"), e.to_string()))?;
                    let lumped = hex.lumped_masses(material.density);
                    let mut mass_factor = 1.0;
                    if let Some(target) = model.control.mass_scaling_dt {
                        // dt_e ∝ sqrt(element mass): scale the element's mass so that
                        // safety · dt_e reaches the target.
                        let rest = hex
                            .compute(&reference, &[V3::zeros(); 8], &material, &hourglass)
                            .map_err(|e| invalid(format!("elements[{i}]"), e.to_string()))?;
                        let f = (target / (safety * rest.critical_dt_bound)).powi(2);
                        if f > 1.0 {
                            mass_factor = f;
                        }
                    }
                    for (k, &node) in nodes.iter().enumerate() {
                        mass[node] += lumped[k] * mass_factor;
                        added_mass += lumped[k] * (mass_factor - 1.0);
                        used[node] = true;
                    }
                    solids.push(Solid {
                        element: i,
                        nodes: *nodes,
                        hex,
                        material,
                        hourglass,
                        mass_factor,
                        volume_ratio: 1.0,
                    });
                    Slot::Solid(solids.len() - 1)
                }
                Element::Muscle {
                    name,
                    origin,
                    insertion,
                    via,
                    material,
                    pcsa,
                    l_opt,
                    c_sh,
                    mass: m,
                    activation,
                    ..
                } => {
                    let Some(Material::Muscle(mat)) = model.materials.get(material) else {
                        return Err(invalid(
                            format!("elements[{i}].material"),
                            "not a muscle material",
                        ));
                    };
                    mass[*origin] += 0.5 * m;
                    mass[*insertion] += 0.5 * m;
                    let mut path = vec![PointRef::Node(*origin)];
                    for p in via {
                        path.push(match p {
                            ViaPoint::Node { node } => PointRef::Node(*node),
                            // Offsets need the bodies: resolved (from the global position) below.
                            ViaPoint::Body { body, position } => PointRef::Body(*body, *position),
                        });
                    }
                    path.push(PointRef::Node(*insertion));
                    for p in &path {
                        if let PointRef::Node(k) = p {
                            used[*k] = true;
                        }
                    }
                    muscles.push(Muscle {
                        element: i,
                        name: name.clone(),
                        group: material.clone(),
                        path,
                        material: mat.clone(),
                        geometry: MuscleGeometry {
                            pcsa: *pcsa,
                            l_opt: *l_opt,
                            c_sh: *c_sh,
                        },
                        activation: *activation,
                        length: 0.0,
                        velocity: 0.0,
                        state: MuscleState::default(),
                    });
                    Slot::Muscle(muscles.len() - 1)
                }
                Element::Spring {
                    nodes,
                    stiffness,
                    damping,
                    rest_length,
                    tension_only,
                    ..
                } => {
                    let l0 = rest_length.unwrap_or_else(|| (x[nodes[1]] - x[nodes[0]]).norm());
                    let law = Discrete {
                        stiffness: Some(stiffness.clone()),
                        damping: damping.clone(),
                        rest_length: l0,
                        tension_only: *tension_only,
                    };
                    discrete_slot(i, *nodes, law, &mut used, &mut discretes)
                }
                Element::Damper {
                    nodes,
                    damping,
                    tension_only,
                    ..
                } => {
                    let law = Discrete {
                        stiffness: None,
                        damping: Some(damping.clone()),
                        rest_length: (x[nodes[1]] - x[nodes[0]]).norm(),
                        tension_only: *tension_only,
                    };
                    discrete_slot(i, *nodes, law, &mut used, &mut discretes)
                }
                Element::PointMass { node, mass: m } => {
                    mass[*node] += m;
                    Slot::PointMass
                }
            };
            slots.push(slot);
        }

        // Rigid bodies from the final node masses.
        let mut owner = vec![None; n];
        let mut bodies = Vec::with_capacity(model.rigid_bodies.len());
        for (b, def) in model.rigid_bodies.iter().enumerate() {
            let points: Vec<(f64, V3)> = def.nodes.iter().map(|&k| (mass[k], x[k])).collect();
            let body = Body::new(def, &points).map_err(|msg| match msg.split_once(": ") {
                Some((field, m)) => invalid(format!("rigid_bodies[{b}].{field}"), m),
                None => invalid(format!("rigid_bodies[{b}]"), msg),
            })?;
            for &k in &def.nodes {
                owner[k] = Some(b);
                v[k] = body.point_velocity(&x[k]);
            }
            bodies.push(body);
        }
        for m in &mut muscles {
            for p in &mut m.path {
                if let PointRef::Body(b, position) = *p {
                    *p = PointRef::Body(b, bodies[b].offset_of_initial(&position));
                }
            }
        }
        for l in &model.loads {
            if let Load::NodeForce { node, .. } = l {
                used[*node] = true;
            }
        }
        let mut integrated = vec![false; n];
        for k in 0..n {
            if owner[k].is_none() {
                if mass[k] > 0.0 {
                    integrated[k] = true;
                } else if used[k] {
                    return Err(invalid(
                        format!("nodes[{k}].mass"),
                        "a free node that elements or loads act on needs mass (its own, a point mass or an element's)",
                    ));
                }
            }
        }

        let mut joints = Vec::with_capacity(model.joints.len());
        for j in &model.joints {
            joints.push(match j {
                Joint::Revolute {
                    name,
                    body_a,
                    body_b,
                    point,
                    axis,
                    initial_angle,
                    spring,
                    damping,
                    penalty_stiffness,
                } => JointState::new(
                    name.clone(),
                    JointKind::Revolute,
                    *body_a,
                    *body_b,
                    *point,
                    Some(*axis),
                    *initial_angle,
                    SpringLaw::from_def(spring.as_ref()),
                    *damping,
                    *penalty_stiffness,
                    &bodies,
                ),
                Joint::Spherical {
                    name,
                    body_a,
                    body_b,
                    point,
                    penalty_stiffness,
                } => JointState::new(
                    name.clone(),
                    JointKind::Spherical,
                    *body_a,
                    *body_b,
                    *point,
                    None,
                    0.0,
                    SpringLaw::None,
                    0.0,
                    *penalty_stiffness,
                    &bodies,
                ),
                Joint::Locked {
                    name,
                    body_a,
                    body_b,
                    point,
                    penalty_stiffness,
                } => JointState::new(
                    name.clone(),
                    JointKind::Locked,
                    *body_a,
                    *body_b,
                    *point,
                    None,
                    0.0,
                    SpringLaw::None,
                    0.0,
                    *penalty_stiffness,
                    &bodies,
                ),
            });
        }

        let nb = bodies.len();
        let mut sim = Simulation {
            model: model.clone(),
            time: 0.0,
            steps: 0,
            dt_prev: 0.0,
            x,
            v,
            mass,
            owner,
            integrated,
            forces: Forces {
                nodal: std::array::from_fn(|_| vec![V3::zeros(); n]),
                body: vec![[Wrench::default(); CATEGORIES]; nb],
            },
            forces_valid: false,
            solids,
            muscles,
            discretes,
            slots,
            bodies,
            joints,
            energy: Energy::default(),
            stable_dt: f64::INFINITY,
            limiting: None,
            added_mass,
            history: History::default(),
            output_count: 0,
            scratch_points: Vec::new(),
            scratch_gradients: Vec::new(),
            scratch_joint_forces: Vec::new(),
            scratch_joint_moments: Vec::new(),
        };
        sim.history.columns = sim.output_columns();
        sim.ensure_forces()?;
        if sim.model.outputs.interval.is_some() {
            sim.record()?;
        }
        Ok(sim)
    }

    // ----- queries -------------------------------------------------------------

    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The last step taken [s] (0 before the first).
    pub fn last_dt(&self) -> f64 {
        self.dt_prev
    }
    /// The stable step estimate at the current state, before the safety factor, and
    /// a description of what sets it.
    pub fn stable_dt(&mut self) -> Result<(f64, Option<&str>), SimError> {
        self.ensure_forces()?;
        Ok((self.stable_dt, self.limiting.as_deref()))
    }
    /// Mass added by mass scaling [kg].
    pub fn added_mass(&self) -> f64 {
        self.added_mass
    }
    /// Lumped mass of a node [kg] (its own + element shares + point masses + scaling).
    pub fn node_mass(&self, node: usize) -> Option<f64> {
        self.mass.get(node).copied()
    }
    pub fn node_position(&self, node: usize) -> Option<V3> {
        self.x.get(node).copied()
    }
    /// Node velocity at the last half step (whole-step value for slaved nodes' rigid motion).
    pub fn node_velocity(&self, node: usize) -> Option<V3> {
        self.v.get(node).copied()
    }
    pub fn body(&self, body: usize) -> Option<&Body> {
        self.bodies.get(body)
    }
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    pub fn joint(&self, joint: usize) -> Option<&JointState> {
        self.joints.get(joint)
    }
    /// Joint angle θ [rad] of a revolute joint at the current state.
    pub fn joint_angle(&self, joint: usize) -> Option<f64> {
        self.joints.get(joint).map(|j| j.angle(&self.bodies))
    }
    /// dθ/dt [rad/s] of a revolute joint (from the latest half-step angular velocities).
    pub fn joint_angular_velocity(&self, joint: usize) -> Option<f64> {
        self.joints
            .get(joint)
            .map(|j| j.angular_velocity(&self.bodies))
    }
    /// The joint's moment and reactions at the current state.
    pub fn joint_report(&mut self, joint: usize) -> Result<JointReport, SimError> {
        self.ensure_forces()?;
        self.joints
            .get(joint)
            .map(|j| j.report)
            .ok_or(SimError::NoSuch {
                what: "joint",
                index: joint,
            })
    }
    /// Index of the first joint with this name.
    pub fn joint_by_name(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }
    /// The muscle of model element `element` (its state at the last force evaluation).
    pub fn muscle(&self, element: usize) -> Option<&Muscle> {
        match self.slots.get(element)? {
            Slot::Muscle(m) => self.muscles.get(*m),
            _ => None,
        }
    }
    pub fn muscles(&self) -> &[Muscle] {
        &self.muscles
    }
    /// Axial force [N] of a muscle or discrete element at the current state.
    pub fn element_force(&mut self, element: usize) -> Result<f64, SimError> {
        self.ensure_forces()?;
        match self.slots.get(element) {
            Some(Slot::Muscle(m)) => Ok(self.muscles[*m].state.force),
            Some(Slot::Discrete(d)) => Ok(self.discretes[*d].force),
            _ => Err(SimError::NoSuch {
                what: "muscle or discrete element",
                index: element,
            }),
        }
    }
    /// Energies at the last accounting time (`Energies::time`: the kinetic energy at
    /// t_n needs v_{n+½}, so this is one step behind [`Self::time`]).
    pub fn energies(&self) -> Energies {
        self.energy.current
    }
    pub fn history(&self) -> &History {
        &self.history
    }

    // ----- control from outside -------------------------------------------------

    /// Sets the activation N_a ∈ [0, 1] of one muscle element (model element index).
    pub fn set_activation(&mut self, element: usize, activation: f64) -> Result<(), SimError> {
        if !(0.0..=1.0).contains(&activation) {
            return Err(invalid(
                format!("activation of elements[{element}]"),
                format!("{activation} is outside [0, 1]"),
            ));
        }
        match self.slots.get(element) {
            Some(Slot::Muscle(m)) => {
                self.muscles[*m].activation = activation;
                self.forces_valid = false;
                Ok(())
            }
            _ => Err(SimError::NoSuch {
                what: "muscle element",
                index: element,
            }),
        }
    }

    /// Sets the activation of every muscle of a muscle material (group); returns how
    /// many elements were set. A name that is not a muscle material is an error (a
    /// typo would otherwise leave a group silently at its old activation).
    pub fn set_group_activation(
        &mut self,
        material: &str,
        activation: f64,
    ) -> Result<usize, SimError> {
        if !(0.0..=1.0).contains(&activation) {
            return Err(invalid(
                format!("activation of group {material}"),
                format!("{activation} is outside [0, 1]"),
            ));
        }
        if !matches!(
            self.model.materials.get(material),
            Some(Material::Muscle(_))
        ) {
            return Err(invalid(
                format!("activation of group {material}"),
                format!("\"{material}\" is not a muscle material of the model"),
            ));
        }
        let mut count = 0;
        for m in self.muscles.iter_mut().filter(|m| m.group == material) {
            m.activation = activation;
            count += 1;
        }
        self.forces_valid = false;
        Ok(count)
    }

    // ----- stepping ---------------------------------------------------------------

    /// One explicit step (its length from the stability estimate; it also lands on
    /// the next output time if that comes first).
    pub fn step(&mut self) -> Result<(), SimError> {
        let limit = self.next_output_time().unwrap_or(f64::INFINITY);
        self.step_within(limit)
    }

    /// Steps until exactly t = `to` (the last sub-step is shortened; the one before
    /// it too if needed, so no sliver of a step remains). A co-simulation master calls
    /// this once per macro step, setting activations in between.
    pub fn advance(&mut self, to: f64) -> Result<(), SimError> {
        if !to.is_finite() || to < self.time {
            return Err(SimError::TimeInPast {
                time: self.time,
                to,
            });
        }
        while self.time < to {
            let limit = self.next_output_time().map_or(to, |o| o.min(to));
            self.step_within(limit)?;
        }
        Ok(())
    }

    /// Runs to `control.end_time`.
    pub fn run(&mut self) -> Result<(), SimError> {
        self.advance(self.model.control.end_time)
    }

    fn next_output_time(&self) -> Option<f64> {
        self.model
            .outputs
            .interval
            .map(|dt| (self.output_count as f64) * dt)
    }

    fn step_within(&mut self, limit: f64) -> Result<(), SimError> {
        self.ensure_forces()?;
        let (dt, landed) = self.choose_dt(limit)?;
        self.update_velocities(dt);
        self.update_positions(dt);
        self.time = if landed { limit } else { self.time + dt };
        self.steps += 1;
        self.dt_prev = dt;
        self.forces_valid = false;
        self.check()?;
        if landed && self.next_output_time() == Some(limit) {
            self.record()?;
        }
        Ok(())
    }

    /// Δt_{n+½}: safety · stable estimate (or the override), bounded by dt_max,
    /// then shortened so that a whole number of equal steps reaches `limit`:
    /// Δt = remaining / ceil(remaining / Δt_est). Equal sub-steps (rather than one
    /// short last step) keep Δt constant from step to step, which keeps central
    /// differences second-order and the energy balance free of step-change drift.
    /// Returns the step and whether it is the one that lands on `limit` (decided here,
    /// not by comparing times afterwards: t + (limit − t) can miss limit by an ulp).
    fn choose_dt(&self, limit: f64) -> Result<(f64, bool), SimError> {
        let c = &self.model.control;
        let dt = match c.dt_override {
            Some(dt) => dt,
            None => {
                let dt = (c.safety_factor * self.stable_dt).min(c.dt_max.unwrap_or(f64::INFINITY));
                if !dt.is_finite() {
                    return Err(SimError::UnboundedTimeStep);
                }
                dt
            }
        };
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(SimError::BadTimeStep { dt });
        }
        let remaining = limit - self.time;
        if !remaining.is_finite() {
            return Ok((dt, false));
        }
        // The ratio of two decimal times is rarely an exact integer in binary
        // (0.01/1e-4 = 100.00000000000001): allow 1e-9 of slack before adding a step.
        let steps = (remaining / dt - 1e-9).ceil().max(1.0);
        Ok((remaining / steps, steps == 1.0))
    }

    // ----- phase 1: forces ----------------------------------------------------------

    fn ensure_forces(&mut self) -> Result<(), SimError> {
        if !self.forces_valid {
            self.compute_forces()?;
            self.forces_valid = true;
        }
        Ok(())
    }

    fn compute_forces(&mut self) -> Result<(), SimError> {
        self.forces.clear();
        self.stable_dt = f64::INFINITY;
        self.limiting = None;
        self.solid_forces()?;
        self.muscle_forces()?;
        self.discrete_forces()?;
        self.joint_forces();
        self.external_forces();
        Ok(())
    }

    fn limit_dt(&mut self, dt: f64, what: impl FnOnce() -> String) {
        if dt < self.stable_dt {
            self.stable_dt = dt;
            self.limiting = Some(what());
        }
    }

    fn solid_forces(&mut self) -> Result<(), SimError> {
        for s in 0..self.solids.len() {
            let solid = &self.solids[s];
            let xs = solid.nodes.map(|k| self.x[k]);
            let vs = solid.nodes.map(|k| self.v[k]);
            let r = solid
                .hex
                .compute(&xs, &vs, &solid.material, &solid.hourglass)
                .map_err(|e| match e {
                    Hex8Error::Inverted { jacobian } => SimError::InvertedElement {
                        time: self.time,
                        element: solid.element,
                        jacobian,
                    },
                    other => SimError::Element {
                        time: self.time,
                        element: solid.element,
                        reason: other.to_string(),
                    },
                })?;
            for (i, &k) in solid.nodes.iter().enumerate() {
                let hg = r.hourglass_forces[i];
                let bulk = r.bulk_viscosity_forces[i];
                self.forces.nodal[Category::Internal as usize][k] -= r.forces[i] - hg - bulk;
                self.forces.nodal[Category::Hourglass as usize][k] -= hg;
                self.forces.nodal[Category::Damping as usize][k] -= bulk;
            }
            let element = solid.element;
            // The element-eigenvalue bound, not l/c: l/c exceeds the true limit for
            // ν ≳ 0.4 (soft tissue) and one-element-thick regions (docs/solid-element.md §4),
            // and an engine users trust must be stable at its default safety factor.
            // A mass-scaled element's step grows with the square root of its mass.
            let dt = r.critical_dt_bound * solid.mass_factor.sqrt();
            self.solids[s].volume_ratio = r.volume_ratio;
            self.limit_dt(dt, || format!("elements[{element}] (hex8)"));
        }
        Ok(())
    }

    fn point_state(&self, p: PointRef) -> PathPoint {
        match p {
            PointRef::Node(k) => PathPoint {
                position: self.x[k],
                velocity: self.v[k],
            },
            PointRef::Body(b, offset) => {
                let x = self.bodies[b].point(&offset);
                PathPoint {
                    position: x,
                    velocity: self.bodies[b].point_velocity(&x),
                }
            }
        }
    }

    /// Generalised inverse mass gᵀ M⁻¹ g of a set of points with gradients g_j
    /// (points on the same rigid body are combined into one wrench first, so that
    /// their coupling through the body counts).
    fn inverse_mass(&self, points: &[PointRef], positions: &[PathPoint], gradients: &[V3]) -> f64 {
        let mut w = 0.0;
        let mut per_body: [(usize, V3, V3); 4] = [(usize::MAX, V3::zeros(), V3::zeros()); 4];
        let mut spill = 0.0;
        for (j, p) in points.iter().enumerate() {
            let g = gradients[j];
            let body = match *p {
                PointRef::Node(k) => match self.owner[k] {
                    None => {
                        if self.mass[k] > 0.0 {
                            w += g.norm_squared() / self.mass[k];
                        }
                        continue;
                    }
                    Some(b) => b,
                },
                PointRef::Body(b, _) => b,
            };
            let body_ref = &self.bodies[body];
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
            w += self.bodies[*b].inverse_mass_of_wrench(f, m);
        }
        w + spill
    }

    fn muscle_forces(&mut self) -> Result<(), SimError> {
        let mut points = std::mem::take(&mut self.scratch_points);
        let mut gradients = std::mem::take(&mut self.scratch_gradients);
        for mi in 0..self.muscles.len() {
            let m = &self.muscles[mi];
            points.clear();
            points.extend(m.path.iter().map(|p| self.point_state(*p)));
            gradients.resize(points.len(), V3::zeros());
            let Some((length, velocity)) = polyline(&points, &mut gradients) else {
                return Err(SimError::Element {
                    time: self.time,
                    element: m.element,
                    reason: "two consecutive points of the muscle path coincide".into(),
                });
            };
            let state = muscle_force(m.activation, length, velocity, &m.geometry, &m.material);
            // Force on point j is −F ∂l/∂x_j (the muscle pulls its points together).
            for (j, p) in m.path.iter().enumerate() {
                let active = -gradients[j] * (state.force - state.damping_force);
                let damping = -gradients[j] * state.damping_force;
                self.forces.apply(
                    &self.bodies,
                    *p,
                    &points[j].position,
                    active,
                    Category::Internal,
                );
                self.forces.apply(
                    &self.bodies,
                    *p,
                    &points[j].position,
                    damping,
                    Category::Damping,
                );
            }
            let w = self.inverse_mass(&m.path, &points, &gradients);
            let dt = oscillator_dt(state.stiffness, state.damping_coefficient, w);
            let element = m.element;
            let m = &mut self.muscles[mi];
            m.length = length;
            m.velocity = velocity;
            m.state = state;
            self.limit_dt(dt, || format!("elements[{element}] (muscle)"));
        }
        self.scratch_points = points;
        self.scratch_gradients = gradients;
        Ok(())
    }

    fn discrete_forces(&mut self) -> Result<(), SimError> {
        for di in 0..self.discretes.len() {
            let d = &self.discretes[di];
            let refs = [PointRef::Node(d.nodes[0]), PointRef::Node(d.nodes[1])];
            let pts = refs.map(|p| self.point_state(p));
            let mut g = [V3::zeros(); 2];
            let Some((length, rate)) = polyline(&pts, &mut g) else {
                return Err(SimError::Element {
                    time: self.time,
                    element: d.element,
                    reason: "the two nodes coincide".into(),
                });
            };
            let r = d.law.response(length, rate);
            for j in 0..2 {
                self.forces.apply(
                    &self.bodies,
                    refs[j],
                    &pts[j].position,
                    -g[j] * r.elastic_force,
                    Category::Internal,
                );
                self.forces.apply(
                    &self.bodies,
                    refs[j],
                    &pts[j].position,
                    -g[j] * r.damping_force,
                    Category::Damping,
                );
            }
            let w = self.inverse_mass(&refs, &pts, &g);
            let dt = oscillator_dt(r.stiffness, r.damping_coefficient, w);
            let element = d.element;
            let d = &mut self.discretes[di];
            d.length = length;
            d.force = r.elastic_force + r.damping_force;
            self.limit_dt(dt, || format!("elements[{element}] (discrete)"));
        }
        Ok(())
    }

    fn joint_forces(&mut self) {
        let mut forces = std::mem::take(&mut self.scratch_joint_forces);
        let mut moments = std::mem::take(&mut self.scratch_joint_moments);
        for j in 0..self.joints.len() {
            forces.clear();
            moments.clear();
            self.joints[j].forces(&self.bodies, &mut forces, &mut moments);
            for f in &forces {
                if let Some(b) = f.body {
                    self.forces.apply_to_body(
                        &self.bodies,
                        b,
                        &f.point,
                        f.elastic,
                        Category::Internal,
                    );
                    self.forces.apply_to_body(
                        &self.bodies,
                        b,
                        &f.point,
                        f.damping,
                        Category::Damping,
                    );
                }
            }
            for (body, elastic, damping) in &moments {
                if let Some(b) = body {
                    self.forces.body[*b][Category::Internal as usize].moment += elastic;
                    self.forces.body[*b][Category::Damping as usize].moment += damping;
                }
            }
            let dt = self.joints[j].stable_dt(&self.bodies);
            self.limit_dt(dt, || format!("joints[{j}] (penalty / spring)"));
        }
        self.scratch_joint_forces = forces;
        self.scratch_joint_moments = moments;
    }

    fn external_forces(&mut self) {
        let t = self.time;
        let g = loads::gravity(&self.model.loads, t);
        let ext = Category::External as usize;
        if g != V3::zeros() {
            for k in 0..self.x.len() {
                self.forces.nodal[ext][k] += g * self.mass[k];
            }
            for (b, body) in self.bodies.iter().enumerate() {
                if body.lump_mass > 0.0 {
                    let w = &mut self.forces.body[b][ext];
                    w.force += g * body.lump_mass;
                    w.moment += (body.orientation * body.lump_offset).cross(&(g * body.lump_mass));
                }
            }
        }
        for load in &self.model.loads {
            match load {
                Load::Gravity { .. } => {}
                Load::NodeForce { node, force, curve } => {
                    self.forces.nodal[ext][*node] += force * loads::scale(curve, t);
                }
                Load::BodyForce {
                    body,
                    force,
                    point,
                    curve,
                } => {
                    let b = &self.bodies[*body];
                    let x = point.map_or(b.center, |p| b.point(&b.offset_of_initial(&p)));
                    let f = force * loads::scale(curve, t);
                    let w = &mut self.forces.body[*body][ext];
                    w.force += f;
                    w.moment += (x - b.center).cross(&f);
                }
                Load::BodyMoment {
                    body,
                    moment,
                    curve,
                } => {
                    self.forces.body[*body][ext].moment += moment * loads::scale(curve, t);
                }
            }
        }
    }

    // ----- phases 3–5: velocities, energies, positions ---------------------------

    /// Whole-step value from the half-step values around t_n, and the weight product
    /// αβ of the velocity-jump energy (`energy.rs`).
    fn whole_step(&self, before: V3, after: V3, dt: f64) -> V3 {
        let dt_before = self.dt_prev;
        if dt_before == 0.0 {
            before
        } else {
            (before * dt + after * dt_before) / (dt_before + dt)
        }
    }

    fn jump_weight(&self, dt: f64) -> f64 {
        if self.dt_prev == 0.0 {
            // First step: the jump is to the virtual v_{−½} = 2v₀ − v_{½} (energy.rs).
            return 1.0;
        }
        let s = self.dt_prev + dt;
        self.dt_prev * dt / (s * s)
    }

    fn update_velocities(&mut self, dt: f64) {
        let dt_vel = 0.5 * (self.dt_prev + dt);
        let dt_before = self.dt_prev;
        let mut before = [0.0; CATEGORIES];
        let mut after = [0.0; CATEGORIES];
        let mut kinetic = 0.0;
        let mut jump = 0.0;
        let jump_weight = self.jump_weight(dt);
        for k in 0..self.x.len() {
            if !self.integrated[k] {
                continue;
            }
            let total: V3 = (0..CATEGORIES).map(|c| self.forces.nodal[c][k]).sum();
            let v_before = self.v[k];
            let v_after = v_before + total * (dt_vel / self.mass[k]);
            for c in 0..CATEGORIES {
                let f = self.forces.nodal[c][k];
                before[c] += f.dot(&v_before) * dt_before;
                after[c] += f.dot(&v_after) * dt;
            }
            let v_whole = self.whole_step(v_before, v_after, dt);
            kinetic += 0.5 * self.mass[k] * v_whole.norm_squared();
            jump += 0.5 * self.mass[k] * jump_weight * (v_after - v_before).norm_squared();
            self.v[k] = v_after;
        }
        for b in 0..self.bodies.len() {
            // Gather: direct body wrenches plus the slaved nodes' forces, per category.
            let mut wrenches = self.forces.body[b];
            let center = self.bodies[b].center;
            for &k in &self.bodies[b].nodes {
                for (c, w) in wrenches.iter_mut().enumerate() {
                    let f = self.forces.nodal[c][k];
                    w.force += f;
                    w.moment += (self.x[k] - center).cross(&f);
                }
            }
            let mut total = Wrench::default();
            wrenches.iter().for_each(|w| total.add(w));
            let body = &mut self.bodies[b];
            let (v_before, w_before, l_before) =
                (body.velocity, body.angular_velocity, body.angular_momentum);
            body.update_velocity(&total, dt_vel, dt, self.time);
            let (v_after, w_after, l_after) =
                (body.velocity, body.angular_velocity, body.angular_momentum);
            let reaction = body.reaction;
            let power = |w: &Wrench, v: &V3, omega: &V3| w.force.dot(v) + w.moment.dot(omega);
            for c in 0..CATEGORIES {
                before[c] += power(&wrenches[c], &v_before, &w_before) * dt_before;
                after[c] += power(&wrenches[c], &v_after, &w_after) * dt;
            }
            // The constraint's work is external work (a prescribed motion drives the model).
            before[Category::External as usize] +=
                power(&reaction, &v_before, &w_before) * dt_before;
            after[Category::External as usize] += power(&reaction, &v_after, &w_after) * dt;
            let v_whole = self.whole_step(v_before, v_after, dt);
            let body = &self.bodies[b];
            let w_whole = if body.is_free() {
                body.angular_velocity_of(&self.whole_step(l_before, l_after, dt))
            } else {
                self.whole_step(w_before, w_after, dt)
            };
            kinetic += body.kinetic_energy(&v_whole, &w_whole);
            jump += jump_weight * body.kinetic_energy(&(v_after - v_before), &(w_after - w_before));
        }
        for (c, cat) in [
            Category::Internal,
            Category::Damping,
            Category::Hourglass,
            Category::External,
        ]
        .into_iter()
        .enumerate()
        {
            self.energy.add_work(cat, before[c], after[c]);
        }
        self.energy.close(self.time, kinetic, jump);
    }

    fn update_positions(&mut self, dt: f64) {
        for k in 0..self.x.len() {
            if self.integrated[k] {
                self.x[k] += self.v[k] * dt;
            }
        }
        let t_next = self.time + dt;
        for body in &mut self.bodies {
            body.update_position(dt, t_next);
            for (i, &k) in body.nodes.iter().enumerate() {
                self.x[k] = body.point(&body.offsets[i]);
                self.v[k] = body.point_velocity(&self.x[k]);
            }
        }
    }

    // ----- phase 6: checks ------------------------------------------------------------

    fn check(&self) -> Result<(), SimError> {
        let time = self.time;
        for k in 0..self.x.len() {
            if !(self.x[k].iter().all(|c| c.is_finite()) && self.v[k].iter().all(|c| c.is_finite()))
            {
                return Err(SimError::NonFinite {
                    time,
                    what: format!("node {k} position or velocity"),
                });
            }
        }
        for (b, body) in self.bodies.iter().enumerate() {
            let finite = body
                .center
                .iter()
                .chain(body.velocity.iter())
                .chain(body.angular_momentum.iter())
                .all(|c| c.is_finite())
                && body.orientation.coords.iter().all(|c| c.is_finite());
            if !finite {
                return Err(SimError::NonFinite {
                    time,
                    what: format!("rigid body {b} state"),
                });
            }
        }
        let e = &self.energy.current;
        if let Some(threshold) = self.model.control.energy_error_threshold {
            // Drift beyond the threshold, or a velocity-jump energy beyond the whole
            // energy scale (stable steps keep it below (2·safety)²/4 < 1): see energy.rs.
            let judged = self.steps > ENERGY_DRIFT_GRACE_STEPS;
            if !(e.drift.is_finite() && e.step_jump.is_finite()) || (judged && e.drift > threshold)
            {
                return Err(SimError::EnergyBalance {
                    time: e.time,
                    error: e.drift,
                    threshold,
                });
            }
            // The jump test: in a stable run J stays below the energy scale; an
            // amplifying mode keeps J above it from step to step (1.12× at 3× the stable
            // step). Not in the first two steps: from rest, the start-up half-step
            // makes J equal the scale there (1 + 2e-10 in the solid patch test).
            let jump_judged = self.steps > 2;
            let jump_limit = 1.0;
            if jump_judged && e.step_jump > jump_limit {
                return Err(SimError::EnergyBalance {
                    time: e.time,
                    error: e.step_jump,
                    threshold: jump_limit,
                });
            }
        }
        Ok(())
    }

    // ----- outputs ----------------------------------------------------------------------

    fn output_columns(&self) -> Vec<String> {
        let o = &self.model.outputs;
        let mut c = vec!["time".to_string()];
        for n in &o.nodes {
            for q in ["x", "y", "z", "vx", "vy", "vz"] {
                c.push(format!("node{n}.{q}"));
            }
        }
        for b in &o.bodies {
            for q in [
                "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "rx", "ry", "rz", "fx", "fy",
                "fz", "mx", "my", "mz",
            ] {
                c.push(format!("body{b}.{q}"));
            }
        }
        for j in &o.joints {
            for q in [
                "angle",
                "angular_velocity",
                "moment",
                "fx",
                "fy",
                "fz",
                "mx",
                "my",
                "mz",
                "violation",
            ] {
                c.push(format!("joint{j}.{q}"));
            }
        }
        for e in &o.elements {
            let qs: &[&str] = match self.slots[*e] {
                Slot::Muscle(_) => &["force", "length", "velocity", "activation"],
                Slot::Discrete(_) => &["force", "length"],
                Slot::Solid(_) => &["volume_ratio"],
                Slot::PointMass => &[],
            };
            for q in qs {
                c.push(format!("element{e}.{q}"));
            }
        }
        if o.energies {
            for q in [
                "energy_time",
                "kinetic",
                "internal",
                "damping",
                "hourglass",
                "external",
                "balance_error",
                "step_jump",
                "drift",
            ] {
                c.push(format!("energy.{q}"));
            }
        }
        c
    }

    /// Appends one row of the requested outputs at the current time (done
    /// automatically at every output interval).
    pub fn record(&mut self) -> Result<(), SimError> {
        self.ensure_forces()?;
        let o = &self.model.outputs;
        let mut row = vec![self.time];
        for &n in &o.nodes {
            row.extend(self.x[n].iter().chain(self.v[n].iter()));
        }
        for &b in &o.bodies {
            let body = &self.bodies[b];
            let rv = body.orientation.scaled_axis();
            row.extend(
                body.center
                    .iter()
                    .chain(body.velocity.iter())
                    .chain(body.angular_velocity.iter())
                    .chain(rv.iter()),
            );
            row.extend(
                body.reaction
                    .force
                    .iter()
                    .chain(body.reaction.moment.iter()),
            );
        }
        for &j in &o.joints {
            let r = &self.joints[j].report;
            row.extend([r.angle, r.angular_velocity, r.moment]);
            row.extend(r.reaction_force.iter().chain(r.reaction_moment.iter()));
            row.push(r.violation);
        }
        for &e in &o.elements {
            match self.slots[e] {
                Slot::Muscle(m) => {
                    let m = &self.muscles[m];
                    row.extend([m.state.force, m.length, m.velocity, m.activation]);
                }
                Slot::Discrete(d) => {
                    row.extend([self.discretes[d].force, self.discretes[d].length])
                }
                Slot::Solid(s) => row.push(self.solids[s].volume_ratio),
                Slot::PointMass => {}
            }
        }
        if o.energies {
            let e = self.energy.current;
            row.extend([
                e.time,
                e.kinetic,
                e.internal,
                e.damping,
                e.hourglass,
                e.external,
                e.balance_error,
                e.step_jump,
                e.drift,
            ]);
        }
        self.history.rows.push(row);
        self.output_count += 1;
        Ok(())
    }
}
