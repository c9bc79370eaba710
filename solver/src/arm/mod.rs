//! The arm model's data and kinematics (docs/model.md §2, §3, §6; docs/arm-model.md).
//!
//! `solver/data/arm.json` holds the right arm of Östh et al. (2012) derived from
//! MoBL-ARMS 4.1 by `scripts/arm_derive_geometry.py`: a fixed upper arm, a rigid lower
//! arm rotating about the elbow flexion axis, and the 12 line muscles of Table 1.
//! [`ArmModel`] loads and validates it and answers what the FE assembly, the
//! controller set-up and the docs need without an FE model: muscle lengths and moment
//! arms at any flexion angle θ, the isometric capacities M_f and M_e (docs/model.md §4.3), the
//! balanced co-contraction, the lower-arm inertia, and the small-signal elbow
//! stiffness and damping. The muscle law is the FE engine's
//! ([`crate::fe::elements::muscle`]); nothing here re-implements it.
//!
//! ```
//! use solver::arm::{ArmModel, MuscleGroup};
//! let arm = ArmModel::bundled()?;
//! let theta = 100f64.to_radians();
//! let biceps = arm.muscle_index("biceps_long").expect("in Table 1");
//! assert!(arm.moment_arm(biceps, theta) > 0.0); // flexors have positive moment arms
//! let flexion = arm.isometric_moment(MuscleGroup::Flexor, theta).active; // N m
//! let caps = arm.capacities(0.05); // M_f, M_e at 88° and the balanced c_f
//! assert!(flexion > caps.m_e && caps.c_f < caps.c_e);
//! # Ok::<(), solver::arm::ArmError>(())
//! ```

pub mod contact_elbow;
mod data;
pub mod deformable;
pub mod fe_model;
mod model;

pub use data::{
    ArmData, ArmError, Body, BoneGeometry, BoneStation, Bones, ElbowAxis, HandMass, Landmarks,
    LowerArm, MuscleData, MuscleGroup, MuscleMaterials, PathPoint, FORMAT,
};
pub use model::{ArmModel, Capacities, GroupMoment, GroupSmallSignal, SmallSignal};
