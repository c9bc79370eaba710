//! How well the trace determines each fitted parameter: the curvature of the sum of
//! squares at the optimum, in the Gauss–Newton form.
//!
//! With the residuals r(x) [deg] at the m measured samples and J = ∂r/∂x (m × n, by
//! finite differences), the Hessian of S(x) = Σ r² near the optimum is 2·JᵀJ (the
//! term with ∂²r is dropped: it is multiplied by residuals that are noise), and
//!
//! cov(x̂) = σ²·(JᵀJ)⁻¹,  σ² = S(x̂)/(m − n),
//!
//! the covariance of least squares with independent errors of equal variance. The
//! standard deviation of x̂_i is √cov_ii. Residuals that are correlated in time (a
//! model error rather than sensor noise) make this an underestimate.
//!
//! **Identifiability.** A parameter is reported `identifiable: false` when its
//! relative standard deviation sd_i / max(|x̂_i|, 5 % of its bound width) exceeds
//! [`IDENTIFIABLE_RELATIVE_SD`]: the data then cannot tell its value within ±2 sd ≈
//! ±40 % (a near-zero curvature gives a huge sd). The floor of 5 % of the bound width
//! keeps a parameter pinned near zero (kd = 0 in simulation 29) from counting as
//! undetermined only because its value is small. A JᵀJ that is not positive
//! definite (a parameter with no effect at all, or two with the same effect) or a
//! failed run in the differences gives no sd, and `identifiable: false`.
//!
//! **Steps.** h_i = max(1 % of |x̂_i|, 0.1 % of the bound width): central differences
//! where x̂_i ± h_i are inside the bounds, one-sided ones at a bound (the model is not
//! defined beyond some bounds, e.g. a negative gain).

use nalgebra::DMatrix;

use super::objective::{Evaluator, Phase};

/// The largest sd / scale of an identifiable parameter (see the module doc).
pub const IDENTIFIABLE_RELATIVE_SD: f64 = 0.2;

/// One parameter's uncertainty.
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterUncertainty {
    /// Standard deviation of the estimate, in the parameter's unit; None when JᵀJ
    /// could not be inverted.
    pub sd: Option<f64>,
    /// sd / max(|x̂|, 5 % of the bound width).
    pub relative_sd: Option<f64>,
    /// ∂²S/∂x_i² ≈ 2·(JᵀJ)_ii [deg² / unit²]: the curvature along this parameter.
    pub curvature: f64,
    /// The finite-difference step used.
    pub step: f64,
    pub identifiable: bool,
}

/// The uncertainty of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// σ = √(S/(m − n)) [deg]: the residuals' standard deviation.
    pub sigma_deg: f64,
    pub parameters: Vec<ParameterUncertainty>,
    /// The correlation matrix of the estimates, when it exists.
    pub correlation: Option<Vec<Vec<f64>>>,
}

/// The uncertainty at the optimum `x` with residuals `r` (from `ev`'s problem),
/// running the 2n (at most) shifted points in parallel through `ev`.
pub fn estimate(ev: &Evaluator, x: &[f64], r: &[f64]) -> Uncertainty {
    let bounds = &ev.problem.bounds;
    let n = x.len();
    let m = r.len();
    // Per parameter: the two points of its difference and their distance.
    let mut points: Vec<Vec<f64>> = Vec::new();
    let mut steps = Vec::new();
    for (i, b) in bounds.iter().enumerate() {
        let h = (0.01 * x[i].abs()).max(1e-3 * (b.hi - b.lo));
        let (minus, plus) = match (x[i] - h >= b.lo, x[i] + h <= b.hi) {
            (true, true) => (x[i] - h, x[i] + h),
            (false, _) => (x[i], x[i] + h),
            (true, false) => (x[i] - h, x[i]),
        };
        for v in [minus, plus] {
            let mut p = x.to_vec();
            p[i] = v;
            points.push(p);
        }
        steps.push((h, plus - minus));
    }
    // The unshifted point is already known; `batch` takes it from its cache.
    let runs = ev.batch(&points, Phase::Jacobian);
    let mut jac = DMatrix::<f64>::zeros(m, n);
    let mut column_ok = vec![true; n];
    for i in 0..n {
        let (rm, rp) = (&runs[2 * i], &runs[2 * i + 1]);
        if rm.len() != m || rp.len() != m {
            column_ok[i] = false;
            continue;
        }
        for j in 0..m {
            jac[(j, i)] = (rp[j] - rm[j]) / steps[i].1;
        }
    }
    let jtj = jac.transpose() * &jac;
    let ssr: f64 = r.iter().map(|v| v * v).sum();
    let sigma2 = ssr / (m.saturating_sub(n).max(1)) as f64;
    let cov = if column_ok.iter().all(|&ok| ok) {
        jtj.clone().cholesky().map(|c| c.inverse() * sigma2)
    } else {
        None
    };
    let parameters = (0..n)
        .map(|i| {
            let b = &bounds[i];
            let sd = cov.as_ref().map(|c| c[(i, i)].max(0.0).sqrt());
            let scale = x[i].abs().max(0.05 * (b.hi - b.lo));
            let relative_sd = sd.map(|s| s / scale);
            ParameterUncertainty {
                sd,
                relative_sd,
                curvature: 2.0 * jtj[(i, i)],
                step: steps[i].0,
                identifiable: relative_sd.is_some_and(|q| q <= IDENTIFIABLE_RELATIVE_SD),
            }
        })
        .collect();
    let correlation = cov.as_ref().map(|c| {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|k| c[(i, k)] / (c[(i, i)] * c[(k, k)]).sqrt())
                    .collect()
            })
            .collect()
    });
    Uncertainty {
        sigma_deg: sigma2.sqrt(),
        parameters,
        correlation,
    }
}
