//! Where a step's time goes, when asked (`Simulation::enable_profile`): the wall
//! time of each force term and of the update, and how many elements each term
//! evaluated, so that a benchmark can give ns per element cycle per element kind
//! and the split of the step. Off by default: a profiled step reads the clock
//! about ten times, which is noise against a millisecond step of the deformable
//! arm but a few per cent of the rigid arm's microsecond step.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// Accumulated wall time and element evaluations of one phase of the step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTime {
    /// Wall time spent in the phase [s].
    pub seconds: f64,
    /// Element evaluations (elements × force evaluations) in the phase; for the
    /// update, steps.
    pub cycles: u64,
}

impl PhaseTime {
    fn add(&mut self, elapsed: Duration, cycles: usize) {
        self.seconds += elapsed.as_secs_f64();
        self.cycles += cycles as u64;
    }

    /// Wall time per element cycle [ns] (NaN before the first).
    pub fn ns_per_cycle(&self) -> f64 {
        if self.cycles == 0 {
            f64::NAN
        } else {
            self.seconds * 1e9 / self.cycles as f64
        }
    }
}

/// The phases of the explicit step ([`crate::fe::Simulation`]): the force terms
/// (each element kind on its own), then the update of nodes and rigid bodies with
/// the step's checks. Recording the output history is `output`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepProfile {
    /// Hexahedra (internal, hourglass and bulk-viscosity forces; the viscous state).
    pub solids: PhaseTime,
    /// Hill muscles with their via points.
    pub muscles: PhaseTime,
    /// Springs and dampers.
    pub discretes: PhaseTime,
    /// Beams between rigid bodies.
    pub beams: PhaseTime,
    /// Penalty joints.
    pub joints: PhaseTime,
    /// Contacts (search and forces); `cycles` = secondary nodes evaluated.
    #[serde(default)]
    pub contacts: PhaseTime,
    /// Loads and gravity.
    pub loads: PhaseTime,
    /// Central-difference update of nodes and rigid bodies, the commit of the viscous
    /// states and the checks (non-finite values, energy balance); `cycles` = steps.
    pub update: PhaseTime,
    /// The engine's own output history (`outputs.interval`); `cycles` = rows.
    pub output: PhaseTime,
    /// Force evaluations (each evaluates every term once).
    pub force_evaluations: u64,
}

impl StepProfile {
    /// Total time in the phases above [s].
    pub fn total_seconds(&self) -> f64 {
        [
            self.solids,
            self.muscles,
            self.discretes,
            self.beams,
            self.joints,
            self.contacts,
            self.loads,
            self.update,
            self.output,
        ]
        .iter()
        .map(|p| p.seconds)
        .sum()
    }
}

/// Times consecutive phases when profiling is on; does nothing (and reads no
/// clock) when it is off.
pub(crate) struct Stopwatch(Option<Instant>);

impl Stopwatch {
    pub(crate) fn start(on: bool) -> Stopwatch {
        Stopwatch(on.then(Instant::now))
    }

    /// Starts the next lap now (the time since the last is not counted).
    pub(crate) fn restart(&mut self) {
        if self.0.is_some() {
            self.0 = Some(Instant::now());
        }
    }

    /// Adds the time since the start or the last lap, and `cycles`, to `phase`
    /// (if profiling), and starts the next lap.
    pub(crate) fn lap(&mut self, profile: Option<&mut PhaseTime>, cycles: usize) {
        if let (Some(start), Some(phase)) = (self.0, profile) {
            let now = Instant::now();
            phase.add(now - start, cycles);
            self.0 = Some(now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_add_their_time_and_cycles_and_an_idle_stopwatch_adds_nothing() {
        let mut phase = PhaseTime::default();
        let mut on = Stopwatch::start(true);
        std::thread::sleep(Duration::from_millis(2));
        on.lap(Some(&mut phase), 10);
        assert!(phase.seconds >= 2e-3, "{phase:?}");
        assert_eq!(phase.cycles, 10);
        assert!((phase.ns_per_cycle() - phase.seconds * 1e8).abs() < 1e-6);
        let before = phase;
        let mut off = Stopwatch::start(false);
        off.lap(Some(&mut phase), 10);
        assert_eq!(phase, before);
        assert!(PhaseTime::default().ns_per_cycle().is_nan());
    }
}
