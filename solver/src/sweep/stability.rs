//! A point's elbow-angle trace classified for a stability map: `stable`,
//! `limit_cycle` (with its amplitude and period) or `diverged` (with the time).
//!
//! The trace is looked at after the load: from the end of the pulse (or t = 0
//! under gravity) to the end of the run. That span is cut into two halves, and in
//! each the amplitude is half the peak-to-peak angle, a = (max θ − min θ)/2.
//!
//! - **diverged**: the run stopped early, at `diverged_at_s`. The master stops a run
//!   whose angle leaves `max_deviation_deg` from the reference (20° by default: the
//!   loop diverged), and also one whose FE model failed (an inverted element, a
//!   non-finite state), which here follows a swing that grew until the mesh gave way.
//! - **limit_cycle**: the swing does not die out. The second half's amplitude is at
//!   least [`MIN_AMPLITUDE_DEG`], at least [`SUSTAINED_RATIO`] times the first half's,
//!   and crosses its midline upward at least twice. The period is the mean time
//!   between those crossings. A swing that still grows (ratio above 1) without
//!   reaching the divergence bound is reported here too, and its `amplitude_ratio`
//!   says so.
//! - **stable**: anything else. The swing decays (ratio below 0.8), it is smaller
//!   than 0.05°, or the angle creeps back to the posture without oscillating.
//!
//! Why these thresholds: 0.05° is about 1 % of the 3–5° excursion that the 15 N pulse
//! gives on the rigid arm. It is well below the half-degree swings of the unstable
//! loops, and well above the thousandths of a degree that a settled loop keeps. A
//! ratio of 0.8 over half the span (0.9 s for simulation 32) is a damping ratio
//! below 0.02 at 2.5 Hz, which is no damping a person would show.

/// Below this amplitude [deg] the trace is at rest.
pub const MIN_AMPLITUDE_DEG: f64 = 0.05;
/// At least this ratio of the second half's amplitude to the first half's is a
/// swing that does not die out.
pub const SUSTAINED_RATIO: f64 = 0.8;

/// A trace's class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    Stable,
    LimitCycle,
    Diverged,
}

impl Class {
    pub fn name(self) -> &'static str {
        match self {
            Class::Stable => "stable",
            Class::LimitCycle => "limit_cycle",
            Class::Diverged => "diverged",
        }
    }
}

/// A trace's classification and the figures it rests on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stability {
    pub class: Class,
    /// The second half's amplitude [deg] (NaN if that half has no sample).
    pub amplitude_deg: f64,
    /// The second half's amplitude over the first half's (NaN if either is empty or the
    /// first is 0).
    pub amplitude_ratio: f64,
    /// The mean time between upward midline crossings in the second half [s], for a
    /// limit cycle.
    pub period_s: Option<f64>,
    /// When the run stopped [s], for a diverged one.
    pub diverged_at_s: Option<f64>,
}

/// (max − min)/2 of the samples, or NaN for none.
fn amplitude(angle: &[f64]) -> f64 {
    let (lo, hi) = angle
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        f64::NAN
    } else {
        0.5 * (hi - lo)
    }
}

/// Classifies the angle trace `angle_deg` at `time` [s], looked at from `t_start`
/// (the end of the load). `stopped_at` is when the run stopped early, if it did.
pub fn classify(
    time: &[f64],
    angle_deg: &[f64],
    t_start: f64,
    stopped_at: Option<f64>,
) -> Stability {
    let t_end = time.last().copied().unwrap_or(t_start);
    let t_mid = 0.5 * (t_start + t_end.max(t_start));
    let part = |a: f64, b: f64| -> (Vec<f64>, Vec<f64>) {
        time.iter()
            .zip(angle_deg)
            .filter(|(t, _)| **t >= a && **t <= b)
            .map(|(t, y)| (*t, *y))
            .unzip()
    };
    let (_, first) = part(t_start, t_mid);
    let (t2, second) = part(t_mid, t_end);
    let (a1, a2) = (amplitude(&first), amplitude(&second));
    let ratio = if a1 > 0.0 { a2 / a1 } else { f64::NAN };
    // Upward crossings of the second half's midline, at the linearly interpolated
    // time of the crossing.
    let mid = second.iter().cloned().fold(f64::INFINITY, f64::min) + a2;
    let ups: Vec<f64> = (1..second.len())
        .filter(|&k| second[k - 1] < mid && second[k] >= mid)
        .map(|k| {
            let w = (mid - second[k - 1]) / (second[k] - second[k - 1]);
            t2[k - 1] + w * (t2[k] - t2[k - 1])
        })
        .collect();
    let period = (ups.len() >= 2).then(|| (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64);
    let class = if stopped_at.is_some() {
        Class::Diverged
    } else if a2 >= MIN_AMPLITUDE_DEG && ratio >= SUSTAINED_RATIO && period.is_some() {
        Class::LimitCycle
    } else {
        Class::Stable
    };
    Stability {
        class,
        amplitude_deg: a2,
        amplitude_ratio: ratio,
        period_s: period.filter(|_| class == Class::LimitCycle),
        diverged_at_s: stopped_at,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 88° + A·e^(σt)·sin(2πft), sampled every millisecond for 2 s.
    fn trace(amp: f64, sigma: f64, f: f64) -> (Vec<f64>, Vec<f64>) {
        let time: Vec<f64> = (0..=2000).map(|k| k as f64 * 1e-3).collect();
        let angle = time
            .iter()
            .map(|t| 88.0 + amp * (sigma * t).exp() * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        (time, angle)
    }

    #[test]
    fn a_steady_sine_is_a_limit_cycle_with_its_amplitude_and_period() {
        // 0.5° at 2.5 Hz: the amplitude and the period are the sine's own.
        let (t, y) = trace(0.5, 0.0, 2.5);
        let s = classify(&t, &y, 0.2, None);
        assert_eq!(s.class, Class::LimitCycle);
        assert!((s.amplitude_deg - 0.5).abs() < 1e-4, "{s:?}");
        assert!((s.period_s.unwrap() - 0.4).abs() < 1e-6, "{s:?}");
        assert!((s.amplitude_ratio - 1.0).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn a_decaying_swing_and_a_creep_are_stable() {
        // ζ = 0.1 at 2.5 Hz: σ = −ζω ≈ −1.57/s, e^(−1.57·0.9) ≈ 0.24 per half.
        let (t, y) = trace(2.0, -1.57, 2.5);
        let s = classify(&t, &y, 0.2, None);
        assert_eq!(s.class, Class::Stable, "{s:?}");
        assert!(s.amplitude_ratio < 0.3 && s.period_s.is_none(), "{s:?}");
        // A slow return to 88° (a 1 s time constant from 90°): no oscillation.
        let y: Vec<f64> = t.iter().map(|t| 88.0 + 2.0 * (-t).exp()).collect();
        assert_eq!(classify(&t, &y, 0.2, None).class, Class::Stable);
        // A sustained swing below the threshold is rest.
        let (t, y) = trace(0.01, 0.0, 2.5);
        assert_eq!(classify(&t, &y, 0.2, None).class, Class::Stable);
    }

    #[test]
    fn a_stopped_run_is_diverged_at_its_stop() {
        let (t, y) = trace(0.5, 2.0, 2.5);
        let s = classify(&t[..800], &y[..800], 0.2, Some(0.799));
        assert_eq!(s.class, Class::Diverged);
        assert_eq!(s.diverged_at_s, Some(0.799));
        // A growing swing that did not reach the bound is a limit cycle whose ratio
        // says it grows: e^(2·0.9) ≈ 6.
        let s = classify(&t, &y, 0.2, None);
        assert_eq!(s.class, Class::LimitCycle);
        assert!(s.amplitude_ratio > 4.0, "{s:?}");
    }
}
