//! Two runs of the same load side by side — the deformable lower arm against the
//! rigid one (33 against 32), a run with and without the elbow damper — from their
//! elbow-angle traces: each one's peak and final angle, and between them the lag
//! and the RMS difference, with an overlay plot. `armsim compare A B` reads two
//! result folders; the matrix report compares 33 with 32 when it has both.
//!
//! Definitions (docs/armsim.md, "armsim compare"):
//! * **peak**: the sample of largest |θ − θ(0)|, its angle and time;
//! * **lag**: the shift s of B against A that maximises the correlation coefficient
//!   of a_k and b_{k+s} over their overlap (each part's mean removed), over A's part
//!   from its peak to the end, for shifts within ±200 ms: the phase lag of the
//!   response after the first peak. Positive: B lags A;
//! * **rms**: √(mean (θ_B − θ_A)²) over the common samples.

use std::fmt;
use std::path::Path;

use super::plot::{self, Plot, Series};
use super::ReportError;

/// The elbow angle of one run, sampled on a uniform grid (armsim writes every 1 ms).
#[derive(Clone, Debug, PartialEq)]
pub struct AngleTrace {
    pub label: String,
    pub time: Vec<f64>,
    pub angle_deg: Vec<f64>,
    /// Why the run stopped early, if it did (its summary's `stopped_by`).
    pub stopped_by: Option<String>,
}

/// The figures of one run in a comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct RunFigures {
    pub peak_deg: f64,
    pub time_of_peak_s: f64,
    pub final_deg: f64,
}

/// Two runs compared (see the module doc for the definitions).
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub a: RunFigures,
    pub b: RunFigures,
    /// B against A [s]; positive: B lags.
    pub lag_s: f64,
    pub rms_deg: f64,
}

/// The largest shift the lag looks at [s].
pub const LAG_WINDOW_S: f64 = 0.2;

/// Index of the sample of largest |θ − θ(0)| (the first of equal ones).
fn peak_index(theta: &[f64]) -> usize {
    let size = |k: usize| (theta[k] - theta[0]).abs();
    (1..theta.len()).fold(0, |best, k| if size(k) > size(best) { k } else { best })
}

/// The shift of `b` against `a` [samples] maximising their correlation from sample
/// `start` on, within ±`window` samples: for each shift, the correlation coefficient
/// of the overlapping parts, each with its own mean removed (overlaps shorter than 10
/// samples are skipped). Normalised per shift, so a decaying response is not pulled
/// towards the shift with the longest or the earliest overlap: a delayed copy gives
/// exactly 1 at its delay.
pub fn lag_samples(a: &[f64], b: &[f64], start: usize, window: usize) -> i64 {
    let (a, b) = (&a[start..], &b[start..]);
    let (mut best, mut best_s) = (f64::NEG_INFINITY, 0i64);
    for s in -(window as i64)..=window as i64 {
        let k = s.unsigned_abs() as usize;
        if k >= a.len().min(b.len()) {
            continue;
        }
        let (x, y) = if s >= 0 {
            (&a[..a.len() - k], &b[k..])
        } else {
            (&a[k..], &b[..b.len() - k])
        };
        let m = x.len().min(y.len());
        let (x, y) = (&x[..m], &y[..m]);
        if m < 10 {
            continue;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (mx, my) = (mean(x), mean(y));
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for (p, q) in x.iter().zip(y) {
            let (p, q) = (p - mx, q - my);
            sxy += p * q;
            sxx += p * p;
            syy += q * q;
        }
        if sxx == 0.0 || syy == 0.0 {
            continue;
        }
        let r = sxy / (sxx * syy).sqrt();
        if r > best {
            (best, best_s) = (r, s);
        }
    }
    best_s
}

/// Compares two runs sampled at the same times (the shorter one sets the common
/// part, so a run that stopped early is compared up to its stop).
pub fn compare(a: &AngleTrace, b: &AngleTrace) -> Result<Comparison, String> {
    let n = a.time.len().min(b.time.len());
    if n < 2 {
        return Err(format!(
            "{} and {}: fewer than two common samples",
            a.label, b.label
        ));
    }
    let dt = a.time[1] - a.time[0];
    if let Some(k) = (0..n).find(|&k| (a.time[k] - b.time[k]).abs() > 1e-9) {
        return Err(format!(
            "{} and {} are not sampled at the same times (t = {} s against {} s)",
            a.label, b.label, a.time[k], b.time[k]
        ));
    }
    if dt.is_nan()
        || dt <= 0.0
        || (1..n).any(|k| ((a.time[k] - a.time[k - 1]) - dt).abs() > 1e-6 * dt)
    {
        return Err(format!("{}: the samples are not evenly spaced", a.label));
    }
    let (ta, xa, xb) = (&a.time[..n], &a.angle_deg[..n], &b.angle_deg[..n]);
    let figures = |theta: &[f64]| {
        let k = peak_index(theta);
        RunFigures {
            peak_deg: theta[k],
            time_of_peak_s: ta[k],
            final_deg: theta[n - 1],
        }
    };
    let start = peak_index(xa);
    let window = (LAG_WINDOW_S / dt).round() as usize;
    let rms = (xa.iter().zip(xb).map(|(p, q)| (q - p).powi(2)).sum::<f64>() / n as f64).sqrt();
    Ok(Comparison {
        a: figures(xa),
        b: figures(xb),
        lag_s: lag_samples(xa, xb, start, window) as f64 * dt,
        rms_deg: rms,
    })
}

/// The printed form: one line per run, one for the difference (B − A).
pub struct ComparisonText<'a> {
    pub a: &'a AngleTrace,
    pub b: &'a AngleTrace,
    pub c: &'a Comparison,
}

impl fmt::Display for ComparisonText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (run, fig) in [(self.a, &self.c.a), (self.b, &self.c.b)] {
            write!(
                f,
                "{}: peak {:.3}° at {:.3} s, final {:.3}°",
                run.label, fig.peak_deg, fig.time_of_peak_s, fig.final_deg
            )?;
            if let Some(why) = &run.stopped_by {
                write!(f, " (incomplete: {why})")?;
            }
            writeln!(f)?;
        }
        let c = self.c;
        write!(
            f,
            "difference ({} − {}): peak {:+.3}°, time of peak {:+.0} ms, final {:+.3}°, lag {:+.0} ms, rms {:.3}°",
            self.b.label,
            self.a.label,
            c.b.peak_deg - c.a.peak_deg,
            1e3 * (c.b.time_of_peak_s - c.a.time_of_peak_s),
            c.b.final_deg - c.a.final_deg,
            1e3 * c.lag_s,
            c.rms_deg
        )
    }
}

/// The overlay: both angle traces, and below them B − A, written atomically.
pub fn write_overlay(
    path: &Path,
    title: &str,
    a: &AngleTrace,
    b: &AngleTrace,
) -> Result<(), ReportError> {
    let n = a.time.len().min(b.time.len());
    let trace = |r: &AngleTrace| {
        Series::new(
            r.label.clone(),
            r.time
                .iter()
                .copied()
                .zip(r.angle_deg.iter().copied())
                .collect(),
        )
    };
    let difference = Series::new(
        format!("{} − {}", b.label, a.label),
        (0..n)
            .map(|k| (a.time[k], b.angle_deg[k] - a.angle_deg[k]))
            .collect(),
    );
    plot::write_png_panels(
        path,
        &[
            Plot {
                title: title.to_string(),
                x_label: "time [s]".into(),
                y_label: "elbow flexion angle [deg]".into(),
                series: vec![trace(a), trace(b)],
            },
            Plot {
                title: "difference".into(),
                x_label: "time [s]".into(),
                y_label: "angle difference [deg]".into(),
                series: vec![difference],
            },
        ],
    )
}

/// Reads the `time_s` and `elbow_angle_deg` columns of a CSV file (a
/// `timeseries.csv` of `armsim run`, or a measured trace with those two columns and
/// any others): the times and the angles [deg]. Errors name the file, and the column
/// or the row.
pub fn read_angle_csv(path: &Path) -> Result<(Vec<f64>, Vec<f64>), ReportError> {
    let data = |message: String| ReportError::Data {
        path: path.display().to_string(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| data(e.to_string()))?;
    let headers = reader.headers().map_err(|e| data(e.to_string()))?.clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| data(format!("no column {name}")))
    };
    let (ct, ca) = (column("time_s")?, column("elbow_angle_deg")?);
    let (mut time, mut angle_deg) = (Vec::new(), Vec::new());
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(|e| data(e.to_string()))?;
        let value = |c: usize, name: &str| -> Result<f64, ReportError> {
            record
                .get(c)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| data(format!("row {}: {name} is not a number", row + 1)))
        };
        time.push(value(ct, "time_s")?);
        angle_deg.push(value(ca, "elbow_angle_deg")?);
    }
    Ok((time, angle_deg))
}

/// Reads a result folder (`timeseries.csv` with `time_s` and `elbow_angle_deg`;
/// `summary.json`'s `stopped_by` if it has one), labelled `label`.
pub fn read_run_dir(dir: &Path, label: &str) -> Result<AngleTrace, ReportError> {
    let (time, angle_deg) = read_angle_csv(&dir.join("timeseries.csv"))?;
    let stopped_by = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|v| {
            v.get("stopped_by")
                .and_then(|s| s.as_str())
                .map(String::from)
        });
    Ok(AngleTrace {
        label: label.to_string(),
        time,
        angle_deg,
        stopped_by,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(label: &str, f: impl Fn(f64) -> f64, n: usize) -> AngleTrace {
        let time: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        AngleTrace {
            label: label.into(),
            angle_deg: time.iter().map(|&t| f(t)).collect(),
            time,
            stopped_by: None,
        }
    }

    #[test]
    fn a_decaying_swing_delayed_by_a_known_time_gives_that_lag() {
        // A damped swing about 88° and the same swing 37 ms later: the lag is the
        // delay (to the 1 ms sample), the peak of A is the first maximum of its
        // closed form, the RMS is the closed form's, summed here independently.
        let swing = |t: f64| {
            if t < 0.1 {
                88.0
            } else {
                88.0 + 2.0
                    * (-(t - 0.1) / 0.4).exp()
                    * (2.0 * std::f64::consts::PI * 2.5 * (t - 0.1)).sin()
            }
        };
        let delay = 0.037;
        let a = trace("a", swing, 2001);
        let b = trace("b", |t| swing(t - delay), 2001);
        let c = compare(&a, &b).unwrap();
        assert!((c.lag_s - delay).abs() < 1e-12, "{}", c.lag_s);
        // The first maximum of e^{−τ/0.4} sin(5πτ): tan(5πτ) = 5π·0.4, τ = atan(2π)/(5π).
        let tau = (2.0 * std::f64::consts::PI).atan() / (5.0 * std::f64::consts::PI);
        assert!(
            (c.a.time_of_peak_s - (0.1 + tau)).abs() <= 5e-4,
            "{}",
            c.a.time_of_peak_s
        );
        assert!((c.b.time_of_peak_s - (0.1 + tau + delay)).abs() <= 5e-4);
        let rms = (a
            .angle_deg
            .iter()
            .zip(&b.angle_deg)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            / 2001.0)
            .sqrt();
        assert_eq!(c.rms_deg, rms);
        assert_eq!(c.a.final_deg, swing(2.0));
        // And the other way round: A lags B.
        assert!((compare(&b, &a).unwrap().lag_s + delay).abs() < 1e-12);
    }

    #[test]
    fn runs_on_different_grids_are_refused_by_name() {
        let a = trace("32", |t| t, 100);
        let mut b = trace("33", |t| t, 100);
        b.time[50] += 1e-4;
        let e = compare(&a, &b).unwrap_err();
        assert!(e.contains("32 and 33") && e.contains("same times"), "{e}");
        let short = trace("x", |t| t, 1);
        assert!(compare(&a, &short).unwrap_err().contains("fewer than two"));
    }
}
