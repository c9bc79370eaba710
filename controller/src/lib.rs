//! Neuromuscular elbow controller of Östh, Brolin & Happee (2012), as fixed
//! by docs/model.md §4: pure Rust, no FFI, no I/O.
//!
//! The elbow angle y passes a neural delay (§4.1); a PID with a low-passed
//! D-term on e = r − y_d gives the desired elbow moment u (§4.2); u is split
//! into flexor and extensor excitations on top of a co-contraction baseline
//! (§4.3); each group's excitation passes two first-order filters, the second
//! with separate activation and deactivation time constants (§4.4). The
//! outputs are the two activations N_a,f and N_a,e.
//!
//! [`Controller::do_step`] integrates one communication step of any size exactly
//! between the kinks of the delayed angle (each filter solved in closed form), with
//! pieces of at most [`Params::max_internal_step`]/100 only where an activation
//! switches time constant or meets a bound, so the result hardly depends on the
//! master's step (docs/model.md §4, Numerics). The dynamic
//! state is plain data ([`ControllerState`]) for FMU get/set/serialize state.
//!
//! ```
//! use controller::{Controller, Inputs, Params};
//! let theta0 = 88f64.to_radians();
//! let at_rest = Inputs { elbow_angle: theta0, elbow_angle_reference: theta0 };
//! let mut c = Controller::new(Params::default(), 0.0, at_rest)?;
//! c.do_step(Inputs { elbow_angle: theta0 - 0.01, ..at_rest }, 1e-3)?;
//! let out = c.outputs();
//! assert!(out.flexor_activation >= Params::default().a_min);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! See `README.md` beside this crate for the discretization and the parameter
//! sources.

mod activation;
mod delay;
mod engine;
mod expdd;
mod lag;
mod params;
mod pid;
mod segment;
mod split;

pub use activation::ActivationState;
pub use engine::{
    Controller, ControllerError, ControllerState, Inputs, Outputs, StateError, StepError,
    MAX_SUBSTEPS_PER_STEP,
};
pub use params::{
    balanced_flexor_cocontraction, ParamError, Parameter, Params, DEFAULT_EXTENSOR_CAPACITY,
    DEFAULT_EXTENSOR_COCONTRACTION, DEFAULT_FLEXOR_CAPACITY, PARAMETERS,
};
pub use split::split_moment_demand;
