//! Table 3 of Östh et al. (2012) as data: what each simulation is, and how this
//! project runs it. Ids, load cases and durations are the paper's
//! (`solver/data/upstream/paper_tables.json`, checked by `tests/scenario_table.rs`).

use crate::arm::MuscleGroup;

/// Direction of a passive motion from 88°.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// 88° → 140° → 88°.
    Flexion,
    /// 88° → 25° → 88°.
    Extension,
}

/// Concentric: the active group shortens; eccentric: it is stretched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contraction {
    Concentric,
    Eccentric,
}

/// What a simulation does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Simulations 1–4: prescribed motion to `turn_deg` and back with no muscle
    /// activation at all; `muscle_damping` false is D = 0 (3–4).
    Passive {
        direction: Direction,
        turn_deg: f64,
        muscle_damping: bool,
    },
    /// Simulations 5–13: hold `angle_deg`, full flexor then full extensor activation.
    Isometric { angle_deg: f64 },
    /// Simulations 14–25: `group` fully active, constant `speed` [rad/s] through 90°.
    Isokinetic {
        group: MuscleGroup,
        contraction: Contraction,
        speed: f64,
    },
    /// Simulations 26–34: closed loop with the controller (FMU or in-process).
    ClosedLoop {
        load: ClosedLoopLoad,
        gains: Gains,
        /// The paper's forearm and elbow for this row (Table 3).
        paper_lower_arm: LowerArm,
        paper_elbow: ElbowJoint,
        /// The paper's added hand mass [kg] (0.4 in 29–34).
        added_mass_kg: f64,
    },
}

/// The PID gains of a Table 3 row: k_p [N m/rad], k_i [N m/(rad s)], k_d [N m s/rad].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

/// What loads the arm in a closed-loop simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClosedLoopLoad {
    /// Gravity switched on at t = 0 (26–28).
    Gravity,
    /// The volunteer rig's force pulse, gravity off (29–34).
    Pulse,
}

/// The lower arm of Table 3: one rigid body or deformable solids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LowerArm {
    Rigid,
    Deformable,
}

impl ElbowJoint {
    pub fn name(self) -> &'static str {
        match self {
            ElbowJoint::Revolute => "revolute",
            ElbowJoint::Contact => "contact",
        }
    }

    /// The FE arm's elbow: the hinge, or the contact elbow with these parameters
    /// (None: the defaults).
    pub fn fe_model(
        self,
        params: Option<&crate::arm::contact_elbow::ContactElbowParams>,
    ) -> crate::arm::fe_model::ElbowModel {
        match self {
            ElbowJoint::Revolute => crate::arm::fe_model::ElbowModel::Revolute,
            ElbowJoint::Contact => crate::arm::fe_model::ElbowModel::Contact(Box::new(
                params.cloned().unwrap_or_default(),
            )),
        }
    }
}

impl LowerArm {
    /// `rigid` or `deformable` (as the CLI and scenario files spell it).
    pub fn name(self) -> &'static str {
        match self {
            LowerArm::Rigid => "rigid",
            LowerArm::Deformable => "deformable",
        }
    }

    /// The FE arm's lower arm for this choice (the deformable one with its default
    /// generator parameters).
    pub fn fe_model(self) -> crate::arm::fe_model::LowerArmModel {
        match self {
            LowerArm::Rigid => crate::arm::fe_model::LowerArmModel::Rigid,
            LowerArm::Deformable => crate::arm::fe_model::LowerArmModel::Deformable(Box::default()),
        }
    }
}

/// The elbow of Table 3: a revolute hinge or bone contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElbowJoint {
    Revolute,
    Contact,
}

/// One row of Table 3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Simulation {
    pub id: u32,
    pub load_case: &'static str,
    pub duration_s: f64,
    pub kind: Kind,
}

const fn passive(
    id: u32,
    load_case: &'static str,
    duration_s: f64,
    direction: Direction,
    muscle_damping: bool,
) -> Simulation {
    let turn_deg = match direction {
        Direction::Flexion => 140.0,
        Direction::Extension => 25.0,
    };
    Simulation {
        id,
        load_case,
        duration_s,
        kind: Kind::Passive {
            direction,
            turn_deg,
            muscle_damping,
        },
    }
}

const fn isometric(id: u32, load_case: &'static str, angle_deg: f64) -> Simulation {
    Simulation {
        id,
        load_case,
        duration_s: 0.8,
        kind: Kind::Isometric { angle_deg },
    }
}

const fn isokinetic(
    id: u32,
    load_case: &'static str,
    duration_s: f64,
    group: MuscleGroup,
    contraction: Contraction,
    speed: f64,
) -> Simulation {
    Simulation {
        id,
        load_case,
        duration_s,
        kind: Kind::Isokinetic {
            group,
            contraction,
            speed,
        },
    }
}

#[allow(clippy::too_many_arguments)]
const fn closed(
    id: u32,
    load_case: &'static str,
    duration_s: f64,
    paper_lower_arm: LowerArm,
    paper_elbow: ElbowJoint,
    added_mass_kg: f64,
    load: ClosedLoopLoad,
    (kp, ki, kd): (f64, f64, f64),
) -> Simulation {
    Simulation {
        id,
        load_case,
        duration_s,
        kind: Kind::ClosedLoop {
            load,
            gains: Gains { kp, ki, kd },
            paper_lower_arm,
            paper_elbow,
            added_mass_kg,
        },
    }
}

use ClosedLoopLoad::{Gravity, Pulse};
use Contraction::{Concentric, Eccentric};
use Direction::{Extension, Flexion};
use ElbowJoint::{Contact, Revolute};
use LowerArm::{Deformable, Rigid};
use MuscleGroup::{Extensor, Flexor};

/// Table 3, in order (`TABLE3[i].id == i + 1`).
pub const TABLE3: [Simulation; 34] = [
    passive(
        1,
        "passive flexion (88 -> 140 -> 88 deg)",
        5.76,
        Flexion,
        true,
    ),
    passive(
        2,
        "passive extension (88 -> 25 -> 88 deg)",
        6.24,
        Extension,
        true,
    ),
    passive(
        3,
        "passive flexion, muscle damping D = 0",
        5.76,
        Flexion,
        false,
    ),
    passive(
        4,
        "passive extension, muscle damping D = 0",
        6.24,
        Extension,
        false,
    ),
    isometric(5, "max isometric moment, 50 deg", 50.0),
    isometric(6, "max isometric moment, 60 deg", 60.0),
    isometric(7, "max isometric moment, 70 deg", 70.0),
    isometric(8, "max isometric moment, 80 deg", 80.0),
    isometric(9, "max isometric moment, 90 deg", 90.0),
    isometric(10, "max isometric moment, 100 deg", 100.0),
    isometric(11, "max isometric moment, 110 deg", 110.0),
    isometric(12, "max isometric moment, 120 deg", 120.0),
    isometric(13, "max isometric moment, 130 deg", 130.0),
    isokinetic(
        14,
        "concentric flexion, 0.5 rad/s",
        2.25,
        Flexor,
        Concentric,
        0.5,
    ),
    isokinetic(
        15,
        "concentric flexion, 1.5 rad/s",
        0.92,
        Flexor,
        Concentric,
        1.5,
    ),
    isokinetic(
        16,
        "concentric flexion, 2 rad/s",
        0.75,
        Flexor,
        Concentric,
        2.0,
    ),
    isokinetic(
        17,
        "eccentric flexion, 0.5 rad/s",
        2.25,
        Flexor,
        Eccentric,
        0.5,
    ),
    isokinetic(
        18,
        "eccentric flexion, 1.5 rad/s",
        0.92,
        Flexor,
        Eccentric,
        1.5,
    ),
    isokinetic(
        19,
        "eccentric flexion, 2 rad/s",
        0.75,
        Flexor,
        Eccentric,
        2.0,
    ),
    isokinetic(
        20,
        "concentric extension, 0.5 rad/s",
        2.25,
        Extensor,
        Concentric,
        0.5,
    ),
    isokinetic(
        21,
        "concentric extension, 1.5 rad/s",
        0.92,
        Extensor,
        Concentric,
        1.5,
    ),
    isokinetic(
        22,
        "concentric extension, 2 rad/s",
        0.75,
        Extensor,
        Concentric,
        2.0,
    ),
    isokinetic(
        23,
        "eccentric extension, 0.5 rad/s",
        2.25,
        Extensor,
        Eccentric,
        0.5,
    ),
    isokinetic(
        24,
        "eccentric extension, 1.5 rad/s",
        0.92,
        Extensor,
        Eccentric,
        1.5,
    ),
    isokinetic(
        25,
        "eccentric extension, 2 rad/s",
        0.75,
        Extensor,
        Eccentric,
        2.0,
    ),
    closed(
        26,
        "stepwise applied gravity",
        2.0,
        Deformable,
        Revolute,
        0.0,
        Gravity,
        (0.0, 0.0, 0.0),
    ),
    closed(
        27,
        "stepwise applied gravity",
        2.0,
        Deformable,
        Revolute,
        0.0,
        Gravity,
        (34.0, 97.0, 1.5),
    ),
    closed(
        28,
        "stepwise applied gravity",
        5.0,
        Deformable,
        Contact,
        0.0,
        Gravity,
        (20.0, 10.0, 1.0),
    ),
    closed(
        29,
        "volunteer exp. 1 & 2 (pulse, relax)",
        2.0,
        Rigid,
        Revolute,
        0.4,
        Pulse,
        (2.5, 0.0, 0.0),
    ),
    closed(
        30,
        "volunteer exp. 3 & 4 (pulse, resist)",
        2.0,
        Rigid,
        Revolute,
        0.4,
        Pulse,
        (15.0, 0.0, 1.5),
    ),
    closed(
        31,
        "volunteer exp. 5 & 6 (perturbed, relax)",
        2.0,
        Rigid,
        Revolute,
        0.4,
        Pulse,
        (8.0, 0.0, 2.5),
    ),
    closed(
        32,
        "volunteer exp. 7 & 8 (perturbed, resist)",
        2.0,
        Rigid,
        Revolute,
        0.4,
        Pulse,
        (23.7, 0.0, 5.3),
    ),
    closed(
        33,
        "volunteer exp. 7 & 8",
        2.0,
        Deformable,
        Revolute,
        0.4,
        Pulse,
        (23.7, 0.0, 5.3),
    ),
    closed(
        34,
        "volunteer exp. 7 & 8",
        2.0,
        Deformable,
        Contact,
        0.4,
        Pulse,
        (23.7, 0.0, 5.3),
    ),
];

/// The row of Table 3 with this id, if any.
pub fn lookup(id: u32) -> Option<&'static Simulation> {
    TABLE3.iter().find(|s| s.id == id)
}
