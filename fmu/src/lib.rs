//! FMI 2.0 co-simulation interface over the `controller` crate (docs/model.md §5).
//!
//! The cdylib `NeuromuscularController` exports every FMI 2.0 common and
//! co-simulation function (`ffi.rs`). Layout:
//! - `model_description`: variable table, GUID and log categories generated at build
//!   time from `modelDescription/modelDescription.xml`;
//! - `states`: the FMI state machine and the table of allowed states per function;
//! - `logger`: category-filtered logging through the master's callback;
//! - `instance`: one instance, its `SlaveState` (what an FMU state captures), and the
//!   variables mapped onto `controller::Controller`;
//! - `snapshot`: FMU state snapshots and their checked byte format;
//! - `handles`: the table of live instances and FMU states that every handle the master
//!   passes is looked up in (never dereferenced);
//! - `ffi`: the `extern "C"` entry points (guards, NULL checks, panics caught).
//!
//! The one global is the handle table; each instance's data is its own
//! [`instance::Instance`], so instances do not share state.
//! See `docs/fmu.md` for the behaviour a master can rely on.

// The library must be named after the modelIdentifier (FMI 2.0 §2.1.1).
#![allow(non_snake_case)]

pub mod ffi;
pub mod handles;
pub mod instance;
pub mod logger;
pub mod model_description;
pub mod snapshot;
pub mod states;
