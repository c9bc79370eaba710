//! What the master advances: the arm's FE model ([`Simulation`]), or the same model
//! in the elbow's coordinate ([`ReducedSimulation`], for a rigid lower arm on the
//! revolute elbow). Both take the controller's activations, advance to the next
//! communication point and report the elbow and the element forces the trace
//! records; only the FE model has a mesh to show.

use crate::arm::fe_model::{ELBOW_JOINT, EXTENSOR_MATERIAL, FLEXOR_MATERIAL};
use crate::fe::energy::Energies;
use crate::fe::{JointSample, ReducedSimulation, SimError, Simulation};

/// How the arm is integrated between communication points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Integrator {
    /// The explicit FE engine: every body free in space, the elbow a penalty joint.
    #[default]
    Fe,
    /// The elbow angle as the one coordinate (`fe::reduced`): no penalty joint, the
    /// step set by the muscles, springs and masses. Rigid lower arm, revolute elbow.
    Reduced,
}

/// The arm as the master drives it.
pub trait Plant {
    fn time(&self) -> f64;
    /// Integration steps taken.
    fn steps(&self) -> u64;
    /// The elbow's angle, rate and joint moments at the current state.
    fn elbow(&mut self) -> Result<JointSample, SimError>;
    /// Sets the activation of every flexor and every extensor.
    fn set_activations(&mut self, flexor: f64, extensor: f64) -> Result<(), SimError>;
    /// Advances to exactly t = `to`, the activations held.
    fn advance(&mut self, to: f64) -> Result<(), SimError>;
    /// Axial force [N] of model element `element` (a muscle or a spring).
    fn element_force(&mut self, element: usize) -> Result<f64, SimError>;
    /// `each(i, force)` for every `elements[i]` (one call for the twelve muscles
    /// the master records per sample, rather than twelve).
    fn each_element_force(
        &mut self,
        elements: &[usize],
        each: &mut dyn FnMut(usize, f64),
    ) -> Result<(), SimError> {
        for (i, &e) in elements.iter().enumerate() {
            each(i, self.element_force(e)?);
        }
        Ok(())
    }
    fn energies(&self) -> Energies;
    /// The elbow's damping [N m s/rad] from now on.
    fn set_elbow_damping(&mut self, damping: f64) -> Result<(), SimError>;
    /// The FE state (for mesh files and the contact elbow's record); None when the
    /// arm is integrated in reduced coordinates.
    fn fe(&mut self) -> Option<&mut Simulation>;
}

impl Plant for Simulation {
    fn time(&self) -> f64 {
        Simulation::time(self)
    }
    fn steps(&self) -> u64 {
        Simulation::steps(self)
    }
    fn elbow(&mut self) -> Result<JointSample, SimError> {
        let j = self.joint_report(ELBOW_JOINT)?;
        Ok(JointSample {
            angle: j.angle,
            angular_velocity: j.angular_velocity,
            spring_moment: j.spring_moment,
            damping_moment: j.damping_moment,
        })
    }
    fn set_activations(&mut self, flexor: f64, extensor: f64) -> Result<(), SimError> {
        self.set_group_activation(FLEXOR_MATERIAL, flexor)?;
        self.set_group_activation(EXTENSOR_MATERIAL, extensor)?;
        Ok(())
    }
    fn advance(&mut self, to: f64) -> Result<(), SimError> {
        Simulation::advance(self, to)
    }
    fn element_force(&mut self, element: usize) -> Result<f64, SimError> {
        Simulation::element_force(self, element)
    }
    fn energies(&self) -> Energies {
        Simulation::energies(self)
    }
    fn set_elbow_damping(&mut self, damping: f64) -> Result<(), SimError> {
        self.set_joint_damping(ELBOW_JOINT, damping)
    }
    fn fe(&mut self) -> Option<&mut Simulation> {
        Some(self)
    }
}

impl Plant for ReducedSimulation {
    fn time(&self) -> f64 {
        ReducedSimulation::time(self)
    }
    fn steps(&self) -> u64 {
        ReducedSimulation::steps(self)
    }
    fn elbow(&mut self) -> Result<JointSample, SimError> {
        self.joint_sample()
    }
    fn set_activations(&mut self, flexor: f64, extensor: f64) -> Result<(), SimError> {
        self.set_group_activation(FLEXOR_MATERIAL, flexor)?;
        self.set_group_activation(EXTENSOR_MATERIAL, extensor)?;
        Ok(())
    }
    fn advance(&mut self, to: f64) -> Result<(), SimError> {
        ReducedSimulation::advance(self, to)
    }
    fn element_force(&mut self, element: usize) -> Result<f64, SimError> {
        ReducedSimulation::element_force(self, element)
    }
    fn each_element_force(
        &mut self,
        elements: &[usize],
        each: &mut dyn FnMut(usize, f64),
    ) -> Result<(), SimError> {
        ReducedSimulation::each_element_force(self, elements, each)
    }
    fn energies(&self) -> Energies {
        ReducedSimulation::energies(self)
    }
    fn set_elbow_damping(&mut self, damping: f64) -> Result<(), SimError> {
        self.set_joint_damping(damping)
    }
    fn fe(&mut self) -> Option<&mut Simulation> {
        None
    }
}
