//! `armsim sweep`: a closed-loop scenario run at many points of a design over named
//! parameters (docs/sweeps.md).
//!
//! A study file ([`study`]) names the base scenario (a Table 3 row, a scenario file,
//! or a scenario inline), the run options and the design: a grid or a seeded Latin
//! hypercube ([`design`]) over the parameters of [`crate::scenario::parameters`], the
//! names `armsim fit` uses. Every point is one run of
//! `scenario::closed_loop::run_with`, the function `armsim run` calls, with the
//! point's values set the way a fit sets them ([`run`]); points run in parallel
//! (rayon) and come back in point order. `sweep.csv` and `sweep.png` are written
//! by [`output`]; each run's trace is classified for a stability map
//! ([`stability`]).

pub mod design;
pub mod output;
pub mod run;
pub mod stability;
pub mod study;

pub use design::{grid, latin_hypercube, SplitMix64};
pub use run::{run_point, run_points, Figures, PointResult};
pub use study::{Design, Study};
