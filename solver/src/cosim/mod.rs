//! Co-simulation (docs/model.md §8): the generic FMI 2.0 importer ([`fmi`]), the stand-alone
//! FMU simulation behind `armsim simulate` ([`simulate`]), and the master that
//! couples the FE arm with the controller ([`master`], the controller as an FMU in
//! [`fmu_link`], the arm as FE model or in reduced coordinates in [`plant`]). See `docs/cosim.md` and `docs/closed-loop.md`.

pub mod fmi;
pub mod fmu_link;
pub mod master;
pub mod plant;
pub mod simulate;
