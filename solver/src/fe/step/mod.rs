//! Phases 2–6 of the explicit step, after the forces (`forces/`):
//!
//! - `time_step.rs`: the stable step estimate and the step taken (safety factor,
//!   `dt_max`, equal sub-steps landing on a requested time), mass scaling;
//! - `update.rs`: the central-difference velocity and position update and the
//!   energy account at t_n;
//! - `checks.rs`: non-finite values and the energy balance;
//! - `profile.rs`: where the step's time goes, when asked.
//!
//! `Simulation::step_within` (`simulation.rs`) calls them in that order.

pub(crate) mod checks;
pub mod profile;
pub(crate) mod time_step;
pub(crate) mod update;

pub(crate) use checks::check_energy;
pub use checks::ENERGY_DRIFT_GRACE_STEPS;
pub use profile::{PhaseTime, StepProfile};
pub(crate) use time_step::{choose_dt, inverse_mass, StableStep};
