//! The explicit FE engine (docs/model.md §6): see docs/fe-engine.md.

mod assembly;
pub mod cantilever;
pub mod contact;
pub mod curve;
pub mod deck;
pub mod elements;
pub mod energy;
pub mod error;
mod forces;
pub mod joints;
pub mod loads;
pub mod materials;
pub mod mesh;
pub mod model;
pub mod output;
pub mod reduced;
pub mod rigid;
mod simulation;
mod step;
#[cfg(test)]
pub(crate) mod test_models;

pub use contact::ContactReport;
pub use error::{DeckError, SimError};
pub use forces::beam::BeamElement;
pub use forces::muscle::Muscle;
pub use forces::solid::SolidState;
pub use forces::PointRef;
pub use model::Model;
pub use reduced::{JointSample, ReducedSimulation};
pub use simulation::Simulation;
pub use step::{PhaseTime, StepProfile, ENERGY_DRIFT_GRACE_STEPS};
