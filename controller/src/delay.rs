//! docs/model.md §4.1: the neural delay y_d(t) = y(t − T_de).

use std::collections::VecDeque;

/// Samples (time, elbow angle) at the times the master provided inputs,
/// strictly increasing in time, never empty.
///
/// Memory is bounded by the delay, not by the run length: [`History::prune`]
/// drops every sample that no future query can reach.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct History {
    samples: VecDeque<(f64, f64)>,
}

impl History {
    pub(crate) fn new(time: f64, angle: f64) -> History {
        let mut samples = VecDeque::with_capacity(64);
        samples.push_back((time, angle));
        History { samples }
    }

    /// Caller guarantees: non-empty, finite, strictly increasing in time.
    pub(crate) fn from_samples(samples: VecDeque<(f64, f64)>) -> History {
        debug_assert!(!samples.is_empty());
        History { samples }
    }

    pub(crate) fn samples(&self) -> &VecDeque<(f64, f64)> {
        &self.samples
    }

    pub(crate) fn newest(&self) -> (f64, f64) {
        // Never empty by construction (new / from_samples).
        self.samples.back().copied().unwrap_or((f64::NAN, f64::NAN))
    }

    /// Records the input given at `time` (≥ the newest sample's time).
    ///
    /// A second input at the same time replaces the first: the latest value the
    /// master set for an instant is the value of that instant, and it keeps the
    /// times strictly increasing so interpolation never divides by zero.
    /// Returns what was replaced, so a failed step can undo the record.
    pub(crate) fn record(&mut self, time: f64, angle: f64) -> Recorded {
        match self.samples.back_mut() {
            Some(last) if last.0 >= time => {
                let old = *last;
                last.1 = angle;
                Recorded::Replaced(old)
            }
            _ => {
                self.samples.push_back((time, angle));
                Recorded::Pushed
            }
        }
    }

    pub(crate) fn undo(&mut self, recorded: Recorded) {
        match recorded {
            Recorded::Pushed => {
                self.samples.pop_back();
            }
            Recorded::Replaced(old) => {
                if let Some(last) = self.samples.back_mut() {
                    *last = old;
                }
            }
        }
    }

    /// docs/model.md §4.1: y_d(t) = y(t − T_de), linear between samples.
    ///
    /// Before the first sample: the first received angle (the history does not
    /// cover t − T_de yet). After the newest sample: the newest angle, because
    /// FMI holds an input constant over the communication step.
    pub(crate) fn delayed(&self, t: f64, t_de: f64) -> f64 {
        self.at(t - t_de)
    }

    /// y(s) from the samples (see [`History::delayed`]).
    pub(crate) fn at(&self, s: f64) -> f64 {
        // NaN fails every comparison below; propagate it so the step is refused
        // as non-finite instead of indexing out of range.
        if s.is_nan() {
            return f64::NAN;
        }
        let (t_first, y_first) = self
            .samples
            .front()
            .copied()
            .unwrap_or((f64::NAN, f64::NAN));
        if s <= t_first {
            return y_first;
        }
        let (t_last, y_last) = self.newest();
        if s >= t_last {
            return y_last;
        }
        // First index with time > s; in 1..len because t_first < s < t_last.
        let i = self.first_after(s);
        let (t0, y0) = self.samples[i - 1];
        let (t1, y1) = self.samples[i];
        y0 + (y1 - y0) * ((s - t0) / (t1 - t0))
    }

    /// Index of the first sample with time > `s` (`len` if none).
    ///
    /// A linear scan from the oldest sample, not a bisection: [`History::prune`]
    /// keeps only the newest sample at or before the last step's `t − T_de`, and every
    /// query of a step lies at most one step past that, so the answer is almost
    /// always index 1 or 2 and the scan beats a bisection over the ~T_de/h samples.
    #[inline]
    pub(crate) fn first_after(&self, s: f64) -> usize {
        self.samples
            .iter()
            .position(|&(t, _)| t > s)
            .unwrap_or(self.samples.len())
    }

    /// Drops the samples before the one at or just before `t_now − T_de`: no
    /// later query (all at times ≥ t_now) reaches further back than that.
    pub(crate) fn prune(&mut self, t_now: f64, t_de: f64) {
        let cutoff = t_now - t_de;
        // Number of samples with time <= cutoff; keep the last of them.
        let n_old = self.first_after(cutoff);
        if n_old > 1 {
            self.samples.drain(..n_old - 1);
        }
    }
}

/// What [`History::record`] did.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Recorded {
    Pushed,
    Replaced((f64, f64)),
}

#[cfg(test)]
mod tests {
    use super::*;

    const T_DE: f64 = 0.034;

    /// Ramp y = a·t sampled every 1 ms from t = 0.1 s: y_d(t) = a·(t − T_de) once
    /// t − T_de ≥ 0.1 s (interpolating a line is exact), the first angle a·0.1 before.
    #[test]
    fn ramp_is_delayed_by_t_de() {
        let a = 0.7;
        let t0 = 0.1;
        let mut h = History::new(t0, a * t0);
        for k in 1..=200 {
            let t = t0 + k as f64 * 1e-3;
            h.record(t, a * t);
            // Query between samples, as a sub-step does.
            let q = t + 0.4e-3;
            let expected = if q - T_DE <= t0 {
                a * t0
            } else {
                a * (q - T_DE)
            };
            let got = h.delayed(q, T_DE);
            assert!((got - expected).abs() < 1e-14, "k={k}: {got} vs {expected}");
            h.prune(q, T_DE);
        }
    }

    /// Hand values: samples (0, 0), (1, 10), (3, 0).
    #[test]
    fn interpolation_hold_and_first_value() {
        let mut h = History::new(0.0, 0.0);
        h.record(1.0, 10.0);
        h.record(3.0, 0.0);
        assert_eq!(h.at(-5.0), 0.0); // before: first angle
        assert_eq!(h.at(0.5), 5.0);
        assert_eq!(h.at(1.0), 10.0);
        assert_eq!(h.at(2.5), 2.5);
        assert_eq!(h.at(7.0), 0.0); // after: newest held
        assert_eq!(h.delayed(1.5, 1.0), 5.0);
        assert_eq!(h.delayed(1.0, 0.0), 10.0); // T_de = 0: no delay
        assert!(h.at(f64::NAN).is_nan());
        assert!(History::new(0.0, 1.0).at(f64::NAN).is_nan());
    }

    #[test]
    fn same_time_replaces_and_undo_restores() {
        let mut h = History::new(0.0, 1.0);
        let r = h.record(0.0, 2.0);
        assert_eq!(h.samples().len(), 1);
        assert_eq!(h.at(0.0), 2.0);
        h.undo(r);
        assert_eq!(h.at(0.0), 1.0);
        let r = h.record(1.0, 3.0);
        assert_eq!(h.samples().len(), 2);
        h.undo(r);
        assert_eq!(h.samples().len(), 1);
    }

    /// After pruning at t_now the oldest kept sample is the last one at or
    /// before t_now − T_de, so the value there is unchanged.
    #[test]
    fn prune_keeps_what_queries_need() {
        let mut h = History::new(0.0, 0.0);
        for k in 1..=100 {
            h.record(k as f64 * 1e-3, (k as f64).sin());
        }
        let t_now = 0.1005;
        let before = h.delayed(t_now, T_DE);
        h.prune(t_now, T_DE);
        assert_eq!(h.delayed(t_now, T_DE), before);
        // cutoff 0.0665 → keep 0.066 .. 0.100: 35 samples.
        assert_eq!(h.samples().len(), 35);
        assert!(h.samples()[0].0 <= t_now - T_DE);
        assert!(h.samples()[1].0 > t_now - T_DE);
    }
}
