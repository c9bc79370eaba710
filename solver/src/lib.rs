//! Explicit FE engine for the arm (docs/model.md §6).
//!
//! [`fe`] is a small, general explicit-dynamics engine: build a [`fe::Model`] in code
//! or read it from a JSON deck ([`fe::deck`]), make a [`fe::Simulation`], then
//! `step()` / `advance(to)`. See `docs/fe-engine.md`.

pub mod arm;
pub mod cosim;
pub mod fe;
pub mod fit;
pub mod io;
pub mod report;
pub mod scenario;
pub mod sweep;
