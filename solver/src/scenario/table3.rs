//! Table 3 of Östh et al. (2012) as data: what each simulation is, and how this
//! project runs it. Ids, load cases and durations are the paper's
//! (`../shared/data/paper_tables.json`, checked by `tests/scenario_table.rs`).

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
    /// Simulations 1–4: prescribed motion to `turn_deg` and back, muscles at minimum
    /// activation; `muscle_damping` false is D = 0 (3–4).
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
    /// Simulations 26–34: closed loop with the controller FMU; not in this issue.
    ClosedLoop { issue: u32 },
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

const fn closed(id: u32, load_case: &'static str, duration_s: f64) -> Simulation {
    Simulation {
        id,
        load_case,
        duration_s,
        kind: Kind::ClosedLoop { issue: 5 },
    }
}

use Contraction::{Concentric, Eccentric};
use Direction::{Extension, Flexion};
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
    closed(26, "stepwise applied gravity", 2.0),
    closed(27, "stepwise applied gravity", 2.0),
    closed(28, "stepwise applied gravity", 5.0),
    closed(29, "volunteer exp. 1 & 2 (pulse, relax)", 2.0),
    closed(30, "volunteer exp. 3 & 4 (pulse, resist)", 2.0),
    closed(31, "volunteer exp. 5 & 6 (perturbed, relax)", 2.0),
    closed(32, "volunteer exp. 7 & 8 (perturbed, resist)", 2.0),
    closed(33, "volunteer exp. 7 & 8", 2.0),
    closed(34, "volunteer exp. 7 & 8", 2.0),
];

/// The row of Table 3 with this id, if any.
pub fn lookup(id: u32) -> Option<&'static Simulation> {
    TABLE3.iter().find(|s| s.id == id)
}
