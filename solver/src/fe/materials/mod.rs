//! Constitutive laws for the solid elements (docs/model.md §6).
//!
//! Following the fenris separation, a material is its *parameters* (what a deck
//! holds: density, E, ν) apart from its stress law P(F): the parameters are a
//! plain serde struct, the law works on precomputed constants ([`neo_hookean::Lame`])
//! so that the element loop does not recompute them per evaluation.

pub mod law;
pub mod neo_hookean;
pub mod ogden_prony;
pub mod sym_eigen3;

pub use law::{ElementModuli, NeoHookeanLaw, OgdenPronyStep, SolidLaw};
pub use neo_hookean::{Lame, MaterialError, NeoHookean};
pub use ogden_prony::{OgdenProny, OgdenTerm, PronyFactors, PronyTerm, ViscousState};
