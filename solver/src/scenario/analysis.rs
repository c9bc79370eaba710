//! The analysis of a sampled moment–angle trace: crossings, the quasi-static curve
//! of a there-and-back run, line fits, the neutral angle and stiffness, the loop
//! area. Pure functions of the samples, tested here on traces whose answer is known
//! in closed form.

use super::Trace;
use crate::arm::ArmModel;

/// Linear interpolation of `y` at the first crossing of `x = x0` by the samples
/// (`x` need not be monotonic elsewhere).
pub fn value_at_crossing(x: &[f64], y: &[f64], x0: f64) -> Option<f64> {
    (1..x.len()).find_map(|i| {
        let (a, b) = (x[i - 1] - x0, x[i] - x0);
        if a == 0.0 {
            Some(y[i - 1])
        } else if a * b <= 0.0 && a != b {
            let w = a / (a - b);
            Some(y[i - 1] + w * (y[i] - y[i - 1]))
        } else {
            None
        }
    })
}

/// Quasi-static passive moment–angle curve of a there-and-back run: on a grid of
/// whole degrees covered by both halves, the mean of the outbound and the return
/// moment. A moment that changes sign with the direction of motion (the parallel
/// damping D, where the muscle stays in tension both ways) cancels in the mean.
pub fn quasi_static_curve(tr: &Trace) -> Vec<(f64, f64, f64, f64)> {
    let Some(turn) = tr
        .angle
        .iter()
        .enumerate()
        .max_by(|a, b| {
            let da = (a.1 - tr.angle[0]).abs();
            let db = (b.1 - tr.angle[0]).abs();
            da.total_cmp(&db)
        })
        .map(|(i, _)| i)
    else {
        return Vec::new();
    };
    let deg: Vec<f64> = tr.angle.iter().map(|a| a.to_degrees()).collect();
    let (out_x, back_x) = (&deg[..=turn], &deg[turn..]);
    let (out_m, back_m) = (&tr.moment[..=turn], &tr.moment[turn..]);
    let lo = out_x
        .iter()
        .chain(back_x)
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = out_x
        .iter()
        .chain(back_x)
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut curve = Vec::new();
    let mut d = lo.ceil();
    while d <= hi.floor() {
        if let (Some(a), Some(b)) = (
            value_at_crossing(out_x, out_m, d),
            value_at_crossing(back_x, back_m, d),
        ) {
            curve.push((d, 0.5 * (a + b), a, b));
        }
        d += 1.0;
    }
    curve
}

/// Least-squares line through (x, y): (slope, intercept).
pub fn fit_line(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

/// Where a passive stiffness was measured: the neutral angle (if the curve crosses
/// zero), the stiffness −dM/dθ [N m/rad], and the window of the line fit.
#[derive(Clone, Debug, PartialEq)]
pub struct StiffnessFit {
    pub neutral_deg: Option<f64>,
    pub stiffness: f64,
    pub at_deg: f64,
    /// The angles [deg] the line was fitted over.
    pub window_deg: Vec<f64>,
}

/// Neutral angle and stiffness of a quasi-static curve [(deg, M)].
///
/// If the curve crosses zero: `neutral` is the crossing and the stiffness −dM/dθ
/// [N m/rad] is the slope of a line fitted within ±3° of it. If it does not (the
/// zero-moment angle lies outside this run's range, as for the extension runs whose
/// moment stays positive), `neutral` is `None` and the stiffness is taken at the end
/// of the curve nearest to zero moment, over its 5 nearest degrees; `at_deg` says
/// where. A fitted slope, not a point derivative: the muscles' parallel elastic
/// elements switch on at l = l_opt, which puts kinks into the curve.
pub fn neutral_and_stiffness(curve: &[(f64, f64)]) -> Option<StiffnessFit> {
    let crossing = curve.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (y0 == 0.0 || y0 * y1 < 0.0).then(|| x0 + (x1 - x0) * y0 / (y0 - y1))
    });
    let at = match crossing {
        Some(x) => x,
        None => {
            let (first, last) = (curve.first()?, curve.last()?);
            if first.1.abs() <= last.1.abs() {
                first.0
            } else {
                last.0
            }
        }
    };
    let half_width = if crossing.is_some() { 3.0 } else { 5.0 };
    let near: Vec<(f64, f64)> = curve
        .iter()
        .cloned()
        .filter(|p| (p.0 - at).abs() <= half_width)
        .collect();
    let (slope_per_deg, _) = fit_line(&near)?;
    Some(StiffnessFit {
        neutral_deg: crossing,
        stiffness: -slope_per_deg.to_degrees(),
        at_deg: at,
        window_deg: near.iter().map(|p| p.0).collect(),
    })
}

/// The area the moment–angle loop of a there-and-back run encloses [J]:
/// −∮ M dθ over the samples (trapezoids, closed from the last sample back to the
/// first), each moment paired with the angle at its own instant (`moment_angle`).
/// It is the work the drive does on the muscles and the joint over the cycle, so it
/// is positive for a dissipative loop (the parallel damping D) and zero for a purely
/// elastic one; the run must end where it started (as 1–4 do).
pub fn hysteresis_loop_area(tr: &Trace) -> f64 {
    let (m, th) = (&tr.moment, &tr.moment_angle);
    let n = m.len().min(th.len());
    if n < 2 {
        return 0.0;
    }
    (0..n)
        .map(|k| {
            let j = (k + 1) % n;
            -0.5 * (m[k] + m[j]) * (th[j] - th[k])
        })
        .sum()
}

/// Largest half-difference between the outbound and the return moment [N m]: the
/// rate-dependent (hysteresis) part of a passive run.
pub fn rate_dependent_moment(curve: &[(f64, f64, f64, f64)]) -> f64 {
    curve
        .iter()
        .map(|c| 0.5 * (c.2 - c.3).abs())
        .fold(0.0, f64::max)
}

/// Σ_i F_i(t_k)·r_i(θ_k) at every sample k: the muscles' moment about the elbow
/// from their axial forces (`muscle_force[i][k]`) and the arm model's moment arms
/// at the sampled angles [N m], flexion positive.
pub(crate) fn muscle_moment(arm: &ArmModel, muscle_force: &[Vec<f64>], angle: &[f64]) -> Vec<f64> {
    (0..angle.len())
        .map(|k| {
            muscle_force
                .iter()
                .enumerate()
                .map(|(i, f)| f[k] * arm.moment_arm(i, angle[k]))
                .sum()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A there-and-back trace sampled every `dt`: θ = θ0 + A·sin²(πt/T) (out to
    /// θ0 + A at T/2 and back), with the moment `moment(θ, θ̇)`.
    fn there_and_back(a_deg: f64, period: f64, dt: f64, moment: impl Fn(f64, f64) -> f64) -> Trace {
        let (theta0, a) = (88f64.to_radians(), a_deg.to_radians());
        let n = (period / dt).round() as usize;
        let mut tr = Trace::default();
        for k in 0..=n {
            let t = k as f64 * dt;
            let w = std::f64::consts::PI / period;
            let theta = theta0 + a * (w * t).sin().powi(2);
            let theta_dot = a * w * (2.0 * w * t).sin();
            tr.time.push(t);
            tr.angle.push(theta);
            tr.moment_angle.push(theta);
            tr.moment.push(moment(theta, theta_dot));
        }
        tr
    }

    #[test]
    fn a_line_is_fitted_exactly_and_a_vertical_set_has_no_slope() {
        let pts: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, 3.0 - 0.5 * i as f64)).collect();
        let (slope, intercept) = fit_line(&pts).unwrap();
        assert!((slope + 0.5).abs() < 1e-15 && (intercept - 3.0).abs() < 1e-14);
        assert!(fit_line(&[(1.0, 0.0), (1.0, 2.0)]).is_none());
        assert!(fit_line(&[(1.0, 0.0)]).is_none());
    }

    #[test]
    fn the_first_crossing_is_interpolated_linearly() {
        // x rises through 2.5 between samples 2 and 3, then again later: the first
        // crossing counts; y is linear in x there, so the value is exact.
        let x = [1.0, 2.0, 3.0, 1.0, 3.0];
        let y = [10.0, 20.0, 30.0, 0.0, 0.0];
        assert_eq!(value_at_crossing(&x, &y, 2.5), Some(25.0));
        assert_eq!(value_at_crossing(&x, &y, 2.0), Some(20.0));
        assert_eq!(value_at_crossing(&x, &y, 9.0), None);
    }

    #[test]
    fn the_quasi_static_curve_cancels_a_damping_moment_and_keeps_the_elastic_one() {
        // M = −k(θ − θn) − c·θ̇: the elastic part is the same both ways, the damping
        // part changes sign with θ̇ and is equal in size at one angle (θ̇ is symmetric
        // about the turn), so the mean is the elastic line; the outbound minus the
        // return is 2·c·|θ̇(θ)|.
        let (k, c, theta_n) = (0.8, 0.15, 95.4f64.to_radians());
        let tr = there_and_back(52.0, 5.0, 1e-3, |th, w| -k * (th - theta_n) - c * w);
        let curve = quasi_static_curve(&tr);
        assert!(curve.first().unwrap().0 <= 89.0 && curve.last().unwrap().0 >= 139.0);
        for &(deg, mean, out, back) in &curve {
            let elastic = -k * (deg.to_radians() - theta_n);
            // Linear interpolation between 1 ms samples of a smooth curve: ~1e-7.
            assert!((mean - elastic).abs() < 1e-6, "{deg}°: {mean} vs {elastic}");
            assert!(out <= back, "damping opposes the outbound (flexing) motion");
        }
        let fit =
            neutral_and_stiffness(&curve.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>()).unwrap();
        assert!((fit.neutral_deg.unwrap() - 95.4).abs() < 1e-4);
        assert!((fit.stiffness - k).abs() < 1e-6, "{}", fit.stiffness);
        // ±3° of 95.4° on the 1° grid.
        assert_eq!(fit.window_deg, vec![93.0, 94.0, 95.0, 96.0, 97.0, 98.0]);
        // The largest half-difference is c times the largest speed, A·π/T.
        let peak_speed = 52f64.to_radians() * std::f64::consts::PI / 5.0;
        assert!((rate_dependent_moment(&curve) - c * peak_speed).abs() < 1e-3 * c * peak_speed);
    }

    #[test]
    fn without_a_zero_crossing_the_stiffness_is_taken_at_the_end_nearest_zero() {
        // M = 2 − 0.5·θ[rad] over 30°…80°: positive throughout, smallest at 80°.
        let curve: Vec<(f64, f64)> = (30..=80)
            .map(|d| (d as f64, 2.0 - 0.5 * (d as f64).to_radians()))
            .collect();
        let fit = neutral_and_stiffness(&curve).unwrap();
        assert_eq!(fit.neutral_deg, None);
        assert_eq!(fit.at_deg, 80.0);
        assert!((fit.stiffness - 0.5).abs() < 1e-12);
        assert_eq!(fit.window_deg, vec![75.0, 76.0, 77.0, 78.0, 79.0, 80.0]);
    }

    #[test]
    fn the_loop_area_is_the_damping_work_and_zero_for_an_elastic_loop() {
        // Over the cycle −∮ M dθ = ∫ c·θ̇² dt for M = −kθ − cθ̇; with θ̇ = A(π/T)
        // sin(2πt/T) that is c·A²·(π/T)²·T/2 = c·A²·π²/(2T). The elastic part closes.
        let (k, c, a, period) = (0.8, 0.15, 52f64.to_radians(), 5.0);
        let pi = std::f64::consts::PI;
        let damped = there_and_back(52.0, period, 1e-3, |th, w| -k * th - c * w);
        let expected = c * a * a * pi * pi / (2.0 * period);
        // Trapezoids on 1 ms samples of a smooth loop: O(Δt²) relative.
        assert!((hysteresis_loop_area(&damped) - expected).abs() < 1e-6 * expected);
        let elastic = there_and_back(52.0, period, 1e-3, |th, _| -k * th + 0.3 * th * th);
        assert!(hysteresis_loop_area(&elastic).abs() < 1e-12);
        // Pairing each moment with an angle one step late turns the elastic loop into
        // one of area −δ·∫ K θ̇² dt (docs/armsim.md): the reason `moment_angle` exists.
        let mut late = there_and_back(52.0, period, 1e-3, |th, _| -k * th);
        late.moment_angle.rotate_left(1);
        let lag = -1e-3 * k * a * a * pi * pi / (2.0 * period);
        let area = hysteresis_loop_area(&late);
        assert!((area - lag).abs() < 0.01 * lag.abs(), "{area} vs {lag}");
    }
}
