//! Exact discretization of the first-order lag `τ·dx/dt = v − x` over one
//! internal sub-step, with the input `v` taken as linear between its values at
//! the start and the end of the sub-step (first-order hold).
//!
//! Every filter of docs/model.md §4 (the D-term low-pass of §4.2, the excitation and
//! activation stages of §4.4) is this lag, so they share one discretization.
//! "Exact" matters because docs/model.md §4 (Numerics) asks for an answer that does not
//! depend on the step size: for inputs that really are linear over the sub-step
//! the update below has no truncation error at all, and for any δ/τ it is
//! unconditionally stable (|a| < 1).

/// Coefficients of the exact first-order-hold update for one (δ, τ) pair.
///
/// All sub-steps of one `do_step` call have the same length, so these are
/// computed once per call and per time constant, keeping `exp` out of the
/// sub-step loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Lag {
    /// exp(−δ/τ): decay of the initial condition.
    a: f64,
    /// Weight of the input's change over the sub-step: 1 − (1 − a)/(δ/τ).
    g: f64,
}

impl Lag {
    /// `delta` > 0 and `tau` > 0 (both guaranteed by parameter and step validation).
    pub(crate) fn new(delta: f64, tau: f64) -> Lag {
        let r = delta / tau;
        // expm1 keeps 1 − a accurate when δ ≪ τ, where 1 − exp(−r) would lose digits.
        let one_minus_a = -(-r).exp_m1();
        // g = 1 − (1 − e^{−r})/r cancels for small r; its Taylor series
        // r/2 − r²/6 + r³/24 − r⁴/120 + r⁵/720 is then exact to < 1e-13 relative.
        let g = if r < 1e-2 {
            r * (0.5 - r * (1.0 / 6.0 - r * (1.0 / 24.0 - r * (1.0 / 120.0 - r / 720.0))))
        } else {
            1.0 - one_minus_a / r
        };
        Lag {
            a: 1.0 - one_minus_a,
            g,
        }
    }

    /// e^{−δ/τ}, the decay of the initial condition over δ.
    #[inline]
    pub(crate) fn decay(&self) -> f64 {
        self.a
    }

    /// x(δ) for x(0) = `x0` and an input going linearly from `v0` to `v1`.
    ///
    /// Written as `v0 + a·(x0 − v0) + g·(v1 − v0)` (algebraically equal to
    /// `x1 = v1 − τ·v̇ + (x0 − v0 + τ·v̇)·e^{−δ/τ}` with `v̇ = (v1 − v0)/δ`), so
    /// that a lag at rest (`x0 = v0 = v1`) stays bit-exactly at rest: a model
    /// held at its reference must not drift by rounding (docs/model.md §4.5).
    #[inline]
    pub(crate) fn step(&self, x0: f64, v0: f64, v1: f64) -> f64 {
        v0 + self.a * (x0 - v0) + self.g * (v1 - v0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Constant input: x(δ) = v + (x0 − v)·e^{−δ/τ} (closed form of the lag).
    #[test]
    fn constant_input_is_the_exponential_decay() {
        let (delta, tau) = (1e-4, 0.035);
        let lag = Lag::new(delta, tau);
        let x1 = lag.step(0.2, 1.0, 1.0);
        let expected = 1.0 + (0.2 - 1.0) * (-delta / tau).exp();
        assert!((x1 - expected).abs() < 1e-15, "{x1} vs {expected}");
    }

    /// Ramp input v = b·t from rest, x(0) = 0: x(t) = b·(t − τ·(1 − e^{−t/τ}))
    /// (solution of τ·x' = b·t − x). The FOH update must reproduce it exactly,
    /// over many sub-steps and for a large step δ/τ = 2 as well.
    #[test]
    fn ramp_input_is_reproduced_exactly() {
        for &(delta, tau) in &[(1e-4, 0.0044), (0.0088, 0.0044)] {
            let b = 3.0;
            let lag = Lag::new(delta, tau);
            let mut x = 0.0;
            for k in 0..50 {
                let t0 = k as f64 * delta;
                let t1 = (k + 1) as f64 * delta;
                x = lag.step(x, b * t0, b * t1);
                let expected = b * (t1 - tau * (1.0 - (-t1 / tau).exp()));
                assert!(
                    (x - expected).abs() < 1e-12 * (1.0 + expected.abs()),
                    "δ={delta} k={k}: {x} vs {expected}"
                );
            }
        }
    }

    /// At rest the update returns its input unchanged, to the bit (docs/model.md §4.5).
    #[test]
    fn rest_is_bit_exact() {
        let lag = Lag::new(1e-4 / 3.0, 0.005);
        let v = 0.028_052_325_581_395_35;
        assert_eq!(lag.step(v, v, v).to_bits(), v.to_bits());
    }

    /// Very small δ/τ: a and g stay accurate (g → r/2 as r → 0).
    #[test]
    fn tiny_step_coefficients() {
        let lag = Lag::new(1e-12, 1.0);
        assert!((lag.g - 0.5e-12).abs() < 1e-24, "{}", lag.g);
        // Both branches agree with a longer series (8 terms, truncation < 1e-22)
        // on either side of the switch at r = 1e-2.
        let series = |r: f64| {
            let mut term = r / 2.0;
            let mut sum = 0.0;
            for k in 2..10 {
                sum += term;
                term *= -r / (k as f64 + 1.0);
            }
            sum
        };
        for r in [0.999_999e-2, 1.000_001e-2] {
            let g = Lag::new(r, 1.0).g;
            assert!(
                (g - series(r)).abs() < 1e-13 * g,
                "r={r}: {g} vs {}",
                series(r)
            );
        }
        // a itself is stored to f64 precision near 1 (absolute error ≤ ε/2).
        assert!((1.0 - lag.a - 1e-12).abs() < 2e-16);
    }
}
