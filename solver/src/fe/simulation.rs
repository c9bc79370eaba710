//! The explicit central-difference simulation with lumped mass: [`Simulation`],
//! its queries and how it is driven.
//!
//! One step, in the order of explicit codes (OpenRadioss `resol`):
//!
//! 1. **forces** at x_n (rates from v_{n−½}): solids, muscles, discrete elements,
//!    beams, joints, contacts, loads; each element also reports its stable step
//!    (`forces/`);
//! 2. **time step** Δt_{n+½} = safety · min(element steps), bounded by `dt_max`,
//!    shortened to land exactly on a requested time (`step/time_step.rs`);
//! 3. **velocities** v_{n+½} = v_{n−½} + Δt_n M⁻¹ f_n, Δt_n = ½(Δt_{n−½} + Δt_{n+½})
//!    for free nodes; forces on slaved nodes are gathered to their rigid bodies,
//!    which update their own momenta (`rigid.rs`); constrained bodies compute
//!    their reactions (`step/update.rs`);
//! 4. **energies** at t_n (`energy.rs`);
//! 5. **positions** x_{n+1} = x_n + Δt_{n+½} v_{n+½}; slaved nodes follow their bodies;
//! 6. **checks**: non-finite values, energy balance (`step/checks.rs`).
//!
//! The forces of step 1 are kept until something changes them (a step, a new
//! activation), so reading outputs at t_n and then stepping evaluates them once.

use nalgebra::Vector3;

use crate::fe::assembly::{self, Assembly, Elements, Nodes, Slot};
use crate::fe::contact::surface::SurfaceSet;
use crate::fe::contact::{ContactReport, ContactState};
use crate::fe::deck;
use crate::fe::elements::muscle::PathPoint;
use crate::fe::energy::{Energies, Energy};
use crate::fe::error::SimError;
use crate::fe::forces::beam::{add_beam_forces, BeamElement};
use crate::fe::forces::contact::add_contact_forces;
use crate::fe::forces::discrete::add_discrete_forces;
use crate::fe::forces::external::add_external_forces;
use crate::fe::forces::joint::add_joint_forces;
use crate::fe::forces::muscle::{add_muscle_forces, Muscle, MusclePath};
use crate::fe::forces::solid::{add_solid_forces, commit_viscous_states, SolidState};
use crate::fe::forces::{Forces, PointRef, State};
use crate::fe::joints::{JointForce, JointReport, JointState};
use crate::fe::model::{Material, Model};
use crate::fe::output::{self, History};
use crate::fe::rigid::Body;
use crate::fe::step::checks::{check_energy, check_finite};
use crate::fe::step::profile::Stopwatch;
use crate::fe::step::time_step::choose_dt;
use crate::fe::step::update::{update_positions, update_velocities};
use crate::fe::step::{StableStep, StepProfile};

type V3 = Vector3<f64>;

/// A running explicit simulation of a [`Model`].
#[derive(Clone, Debug)]
pub struct Simulation {
    model: Model,
    time: f64,
    steps: u64,
    /// Δt_{n−½}: the last position step (0 before the first step).
    dt_prev: f64,
    nodes: Nodes,
    forces: Forces,
    forces_valid: bool,
    elements: Elements,
    bodies: Vec<Body>,
    joints: Vec<JointState>,
    surfaces: Vec<SurfaceSet>,
    contacts: Vec<ContactState>,
    energy: Energy,
    /// Stable step estimate (before the safety factor) and the element that sets it.
    stable: StableStep,
    /// With `control.dt_override`: the stable step of the last step taken, to
    /// name a step above it as the likely cause of a failure.
    forced_step_stable: Option<StableStep>,
    added_mass: f64,
    history: History,
    output_count: u64,
    scratch_muscle_path: MusclePath,
    scratch_joint_forces: Vec<JointForce>,
    scratch_joint_moments: Vec<(Option<usize>, V3, V3)>,
    scratch_body_modes: Vec<(f64, f64)>,
    /// Where the time goes, if asked ([`Simulation::enable_profile`]).
    profile: Option<Box<StepProfile>>,
}

impl Simulation {
    /// Reads a deck and builds its simulation; a model error names the file
    /// ([`DeckError::InFile`](crate::fe::DeckError::InFile)).
    pub fn from_deck(path: impl AsRef<std::path::Path>) -> Result<Simulation, SimError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let model = deck::load(path)?;
        Simulation::new(&model).map_err(|e| e.in_file(&file))
    }

    /// [`Simulation::from_deck`] on a deck's bytes, `file` naming it in errors.
    pub fn from_deck_bytes(file: &str, bytes: &[u8]) -> Result<Simulation, SimError> {
        let model = deck::from_slice(file, bytes)?;
        Simulation::new(&model).map_err(|e| e.in_file(file))
    }

    /// Validates the model and builds the simulation at t = 0 (forces evaluated,
    /// first output row recorded).
    pub fn new(model: &Model) -> Result<Simulation, SimError> {
        let Assembly {
            nodes,
            elements,
            bodies,
            joints,
            surfaces,
            contacts,
            added_mass,
        } = assembly::assemble(model)?;
        let history = History {
            columns: output::columns(&model.outputs, &elements),
            rows: Vec::new(),
        };
        let mut sim = Simulation {
            model: model.clone(),
            time: 0.0,
            steps: 0,
            dt_prev: 0.0,
            forces: Forces::new(nodes.x.len(), bodies.len()),
            nodes,
            forces_valid: false,
            elements,
            bodies,
            joints,
            surfaces,
            contacts,
            energy: Energy::default(),
            stable: StableStep::default(),
            forced_step_stable: None,
            added_mass,
            history,
            output_count: 0,
            scratch_muscle_path: MusclePath::default(),
            scratch_joint_forces: Vec::new(),
            scratch_joint_moments: Vec::new(),
            scratch_body_modes: Vec::new(),
            profile: None,
        };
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
        Ok((self.stable.dt, self.stable.limiting.as_deref()))
    }
    /// Starts timing the phases of every step from now on (`fe::step::profile`).
    pub fn enable_profile(&mut self) {
        self.profile.get_or_insert_with(Box::default);
    }
    /// The phases' times since [`Self::enable_profile`] (`None` if it was not called).
    pub fn profile(&self) -> Option<&StepProfile> {
        self.profile.as_deref()
    }
    /// Mass added by mass scaling [kg].
    pub fn added_mass(&self) -> f64 {
        self.added_mass
    }
    /// Lumped mass of a node [kg] (its own + element shares + point masses + scaling).
    pub fn node_mass(&self, node: usize) -> Option<f64> {
        self.nodes.mass.get(node).copied()
    }
    pub fn node_position(&self, node: usize) -> Option<V3> {
        self.nodes.x.get(node).copied()
    }
    /// Node velocity at the last half step (whole-step value for slaved nodes' rigid motion).
    pub fn node_velocity(&self, node: usize) -> Option<V3> {
        self.nodes.v.get(node).copied()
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
    /// What contact `contact` carries at the current state: forces, pairs in
    /// contact, the deepest penetration, the penalty energy.
    pub fn contact_report(&mut self, contact: usize) -> Result<ContactReport, SimError> {
        self.ensure_forces()?;
        self.contacts
            .get(contact)
            .map(|c| c.report)
            .ok_or(SimError::NoSuch {
                what: "contact",
                index: contact,
            })
    }
    /// Index of the contact with this name (an unnamed one is `contacts[i]`).
    pub fn contact_by_name(&self, name: &str) -> Option<usize> {
        self.contacts.iter().position(|c| c.name == name)
    }
    /// The deepest penetration tolerated by contact `contact` [m].
    pub fn contact_bound(&self, contact: usize) -> Option<f64> {
        self.contacts.get(contact).map(|c| c.bound)
    }
    /// Index of the first joint with this name.
    pub fn joint_by_name(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }
    /// The muscle of model element `element` (its state at the last force evaluation).
    pub fn muscle(&self, element: usize) -> Option<&Muscle> {
        match self.elements.slots.get(element)? {
            Slot::Muscle(m) => self.elements.muscles.get(*m),
            _ => None,
        }
    }
    /// The beam of model element `element` (strain energy and axial force at the
    /// last force evaluation).
    pub fn beam(&self, element: usize) -> Option<&BeamElement> {
        match self.elements.slots.get(element)? {
            Slot::Beam(b) => self.elements.beams.get(*b),
            _ => None,
        }
    }
    /// The current line of a muscle (origin, via points, insertion) or a beam (its
    /// two ends on their bodies): positions and velocities, for drawing; None for
    /// other elements.
    pub fn element_path(&self, element: usize) -> Option<Vec<PathPoint>> {
        let points = match self.elements.slots.get(element)? {
            Slot::Muscle(m) => self.elements.muscles.get(*m)?.path.clone(),
            Slot::Beam(b) => {
                let beam = self.elements.beams.get(*b)?;
                vec![
                    PointRef::Body(beam.bodies[0], beam.offsets[0]),
                    PointRef::Body(beam.bodies[1], beam.offsets[1]),
                ]
            }
            _ => return None,
        };
        Some(
            points
                .into_iter()
                .map(|p| p.state(&self.nodes, &self.bodies))
                .collect(),
        )
    }
    /// The strain energy stored in all beams at the current state [J].
    pub fn beam_energy(&mut self) -> Result<f64, SimError> {
        self.ensure_forces()?;
        Ok(self.elements.beams.iter().map(|b| b.energy).sum())
    }
    pub fn muscles(&self) -> &[Muscle] {
        &self.elements.muscles
    }
    /// Axial force [N] of a muscle, discrete or beam element at the current state.
    pub fn element_force(&mut self, element: usize) -> Result<f64, SimError> {
        self.ensure_forces()?;
        match self.elements.slots.get(element) {
            Some(Slot::Muscle(m)) => Ok(self.elements.muscles[*m].state.force),
            Some(Slot::Discrete(d)) => Ok(self.elements.discretes[*d].force),
            Some(Slot::Beam(b)) => Ok(self.elements.beams[*b].axial_force),
            _ => Err(SimError::NoSuch {
                what: "muscle, discrete or beam element",
                index: element,
            }),
        }
    }
    /// The state of hex8 model element `element` at the current state (the forces
    /// are evaluated first if a step or an activation invalidated them, as every
    /// step would anyway, so asking changes no result): Cauchy and von Mises
    /// stress, strain energy density, volume ratio.
    pub fn solid_state(&mut self, element: usize) -> Result<SolidState, SimError> {
        self.ensure_forces()?;
        match self.elements.slots.get(element) {
            Some(Slot::Solid(s)) => Ok(self.elements.solids[*s].state()),
            _ => Err(SimError::NoSuch {
                what: "hex8 element",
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

    /// Sets the rotational damping [N m s/rad] of revolute joint `joint` from now on
    /// (a damper switched off after a settling phase, for instance). The stable step
    /// follows at the next step, which bounds it with the joint's damping.
    pub fn set_joint_damping(&mut self, joint: usize, damping: f64) -> Result<(), SimError> {
        if !(damping.is_finite() && damping >= 0.0) {
            return Err(SimError::invalid(
                format!("damping of joints[{joint}]"),
                format!("{damping} must be >= 0"),
            ));
        }
        let j = self.joints.get_mut(joint).ok_or(SimError::NoSuch {
            what: "joint",
            index: joint,
        })?;
        j.damping = damping;
        self.forces_valid = false;
        Ok(())
    }
    /// Sets the activation N_a ∈ [0, 1] of one muscle element (model element index).
    pub fn set_activation(&mut self, element: usize, activation: f64) -> Result<(), SimError> {
        if !(0.0..=1.0).contains(&activation) {
            return Err(SimError::invalid(
                format!("activation of elements[{element}]"),
                format!("{activation} is outside [0, 1]"),
            ));
        }
        match self.elements.slots.get(element) {
            Some(Slot::Muscle(m)) => {
                self.elements.muscles[*m].activation = activation;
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
            return Err(SimError::invalid(
                format!("activation of group {material}"),
                format!("{activation} is outside [0, 1]"),
            ));
        }
        if !matches!(
            self.model.materials.get(material),
            Some(Material::Muscle(_))
        ) {
            return Err(SimError::invalid(
                format!("activation of group {material}"),
                format!("\"{material}\" is not a muscle material of the model"),
            ));
        }
        let mut count = 0;
        for m in self
            .elements
            .muscles
            .iter_mut()
            .filter(|m| m.group == material)
        {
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

    /// Appends one row of the requested outputs at the current time (done
    /// automatically at every output interval).
    pub fn record(&mut self) -> Result<(), SimError> {
        self.ensure_forces()?;
        let row = output::row(
            &self.model.outputs,
            self.time,
            &output::RowSources {
                nodes: &self.nodes,
                bodies: &self.bodies,
                joints: &self.joints,
                elements: &self.elements,
                contacts: &self.contacts,
                energies: &self.energy.current,
            },
        );
        self.history.rows.push(row);
        self.output_count += 1;
        Ok(())
    }

    fn next_output_time(&self) -> Option<f64> {
        self.model
            .outputs
            .interval
            .map(|dt| (self.output_count as f64) * dt)
    }

    /// The phases of one step, ending at `limit` if the step reaches it.
    fn step_within(&mut self, limit: f64) -> Result<(), SimError> {
        self.step_within_unchecked(limit)
            .map_err(|e| self.with_step_cause(e))
    }

    /// A failure of a run whose step is forced (`control.dt_override`) above the
    /// stable step: that is the likely cause, and the error says so
    /// ([`SimError::StepAboveStable`]).
    fn with_step_cause(&self, e: SimError) -> SimError {
        let failed_run = matches!(
            e,
            SimError::NonFinite { .. }
                | SimError::EnergyBalance { .. }
                | SimError::InvertedElement { .. }
                | SimError::Element { .. }
                | SimError::Penetration { .. }
        );
        match (&self.forced_step_stable, self.model.control.dt_override) {
            (Some(stable), Some(dt)) if failed_run && dt > stable.dt => SimError::StepAboveStable {
                source: Box::new(e),
                dt,
                stable: stable.dt,
                by: stable
                    .limiting
                    .clone()
                    .unwrap_or_else(|| "the model".into()),
            },
            _ => e,
        }
    }

    fn step_within_unchecked(&mut self, limit: f64) -> Result<(), SimError> {
        self.ensure_forces()?;
        let mut watch = Stopwatch::start(self.profile.is_some());
        let (dt, landed) = choose_dt(&self.model.control, &self.stable, self.time, limit)?;
        if self.model.control.dt_override.is_some() {
            self.forced_step_stable = Some(self.stable.clone());
        }
        update_velocities(
            dt,
            self.dt_prev,
            self.time,
            &mut self.nodes,
            &self.forces,
            &mut self.bodies,
            &mut self.energy,
        );
        // The forces at x_n have been used: their viscous states become the
        // committed ones that the evaluation at x_{n+1} starts from (forces/solid.rs).
        commit_viscous_states(&mut self.elements.solids);
        update_positions(dt, self.time, &mut self.nodes, &mut self.bodies);
        self.time = if landed { limit } else { self.time + dt };
        self.steps += 1;
        self.dt_prev = dt;
        self.forces_valid = false;
        check_finite(self.time, &self.nodes, &self.bodies)?;
        check_energy(
            self.steps,
            &self.energy.current,
            self.model.control.energy_error_threshold,
        )?;
        watch.lap(self.profile.as_mut().map(|p| &mut p.update), 1);
        if landed && self.next_output_time() == Some(limit) {
            // The forces at the new state first (the next step needs them anyway), so
            // that the output's time is the recording alone.
            self.ensure_forces()?;
            watch.restart();
            self.record()?;
            watch.lap(self.profile.as_mut().map(|p| &mut p.output), 1);
        }
        Ok(())
    }

    fn ensure_forces(&mut self) -> Result<(), SimError> {
        if !self.forces_valid {
            self.compute_forces()?;
            self.forces_valid = true;
        }
        Ok(())
    }

    /// Phase 1: every force term at the current state, each limiting the stable step.
    fn compute_forces(&mut self) -> Result<(), SimError> {
        self.forces.clear();
        self.stable = StableStep::default();
        let at = State {
            time: self.time,
            nodes: &self.nodes,
            bodies: &self.bodies,
        };
        let e = &mut self.elements;
        let mut watch = Stopwatch::start(self.profile.is_some());
        // Solids with a viscous material evaluate Δt_{n−½} after their committed state.
        add_solid_forces(
            &mut e.solids,
            &mut e.solid_forces,
            &at,
            self.dt_prev,
            &mut self.forces,
            &mut self.stable,
        )?;
        let p = &mut self.profile;
        watch.lap(p.as_mut().map(|p| &mut p.solids), e.solids.len());
        add_muscle_forces(
            &mut e.muscles,
            &at,
            &mut self.forces,
            &mut self.stable,
            &mut self.scratch_muscle_path,
        )?;
        watch.lap(p.as_mut().map(|p| &mut p.muscles), e.muscles.len());
        add_discrete_forces(&mut e.discretes, &at, &mut self.forces, &mut self.stable)?;
        watch.lap(p.as_mut().map(|p| &mut p.discretes), e.discretes.len());
        add_beam_forces(
            &mut e.beams,
            &self.bodies,
            &mut self.forces,
            &mut self.stable,
        );
        watch.lap(p.as_mut().map(|p| &mut p.beams), e.beams.len());
        add_joint_forces(
            &mut self.joints,
            &self.bodies,
            &mut self.forces,
            &mut self.stable,
            &mut self.scratch_joint_forces,
            &mut self.scratch_joint_moments,
        );
        watch.lap(p.as_mut().map(|p| &mut p.joints), self.joints.len());
        if !self.contacts.is_empty() {
            add_contact_forces(
                &mut self.contacts,
                &self.surfaces,
                &at,
                &mut self.forces,
                &mut self.stable,
                &mut self.scratch_body_modes,
            )?;
            let nodes: usize = self
                .contacts
                .iter()
                .flat_map(|c| c.passes.iter().map(|p| p.nodes.len()))
                .sum();
            watch.lap(p.as_mut().map(|p| &mut p.contacts), nodes);
        }
        add_external_forces(&self.model.loads, &at, &mut self.forces);
        watch.lap(p.as_mut().map(|p| &mut p.loads), self.model.loads.len());
        if let Some(p) = p {
            p.force_evaluations += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::error::DeckError;
    use crate::fe::test_models::{mass_on_spring, stretching_block};

    #[test]
    fn activations_outside_the_unit_interval_or_on_no_muscle_are_refused() {
        // The mass on a spring has no muscle: element 0 is a spring, "flexor" no material.
        let mut sim = Simulation::new(&mass_on_spring(200.0, 2.0)).unwrap();
        assert!(matches!(
            sim.set_activation(0, 0.5),
            Err(SimError::NoSuch {
                what: "muscle element",
                index: 0
            })
        ));
        match sim.set_activation(0, 1.5) {
            Err(SimError::Deck(DeckError::Invalid { path, .. })) => {
                assert_eq!(path, "activation of elements[0]")
            }
            other => panic!("{other:?}"),
        }
        match sim.set_group_activation("flexor", 0.5) {
            Err(SimError::Deck(DeckError::Invalid { message, .. })) => {
                assert!(message.contains("not a muscle material"), "{message}")
            }
            other => panic!("{other:?}"),
        }
        assert!(sim.muscle(0).is_none());
    }

    #[test]
    fn the_spring_force_is_read_at_the_current_state() {
        // The mass on its spring displaced by 1 cm: F = kx = 200 · 0.01 = 2 N (tension).
        let mut model = mass_on_spring(200.0, 2.0);
        model.nodes[1].position.x = 1.01;
        if let crate::fe::model::Element::Spring { rest_length, .. } = &mut model.elements[0] {
            *rest_length = Some(1.0);
        }
        let mut sim = Simulation::new(&model).unwrap();
        assert!((sim.element_force(0).unwrap() - 2.0).abs() < 1e-12);
        assert!(matches!(
            sim.element_force(1),
            Err(SimError::NoSuch { index: 1, .. })
        ));
    }

    #[test]
    fn the_solid_state_is_read_at_the_current_positions() {
        // A free cube stretching along x at 10/s: after one step its nodes are at
        // x(1 + 10Δt) (no force at rest, so the first step keeps the stretch
        // uniform), and the state asked for after the step is that of the new
        // positions (the forces are evaluated for it): J = s and the uniaxial-stretch
        // von Mises stress μ(s² − 1)/s of the neo-Hookean law.
        let mut sim = Simulation::new(&stretching_block([1, 1, 1], 10.0)).unwrap();
        assert_eq!(sim.solid_state(0).unwrap().volume_ratio, 1.0);
        sim.step().unwrap();
        let s = sim.node_position(1).unwrap().x / 0.01;
        assert!(s > 1.0);
        let state = sim.solid_state(0).unwrap();
        assert!((state.volume_ratio - s).abs() < 1e-12);
        let mu = 1e6 / (2.0 * 1.3);
        let vm = mu * (s * s - 1.0) / s;
        assert!(
            (state.von_mises - vm).abs() < 1e-6 * vm,
            "{} vs {vm}",
            state.von_mises
        );
        assert!(matches!(
            sim.solid_state(1),
            Err(SimError::NoSuch {
                what: "hex8 element",
                index: 1
            })
        ));
    }

    #[test]
    fn time_never_goes_back() {
        let mut sim = Simulation::new(&mass_on_spring(200.0, 2.0)).unwrap();
        sim.advance(0.5).unwrap();
        assert_eq!(sim.time(), 0.5);
        assert!(matches!(
            sim.advance(0.25),
            Err(SimError::TimeInPast { time, to }) if time == 0.5 && to == 0.25
        ));
        assert!(sim.advance(f64::NAN).is_err());
    }
}
