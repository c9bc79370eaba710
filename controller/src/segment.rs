//! Exact update of the whole controller over one segment of a step: an interval on
//! which the delayed error e is linear (docs/model.md §4, Numerics).
//!
//! On such a segment, with local time τ ∈ [0, δ] and e = e0 + σ·τ, everything
//! downstream of e is a linear ODE with a known input, solved in closed form:
//!
//! - ∫e gains δ·(e0 + e1)/2 and z follows the first-order-hold lag (both as before);
//! - w = e − z obeys ẇ = σ − w/T_f, so the moment demand is
//!   u(τ) = u0 + a1·τ + a2·τ² + b·(e^{−τ/T_f} − 1) with a1 = k_p·σ + k_i·e0,
//!   a2 = k_i·σ/2, b = (k_d/T_f)·(w0 − T_f·σ);
//! - the split is linear in u for either sign (m_f = c_f + u/M_f, m_e = c_e − u/M_e,
//!   docs/model.md §4.3), so m(τ) = m0 + s·(a1·τ + a2·τ² + b·(e^{−τ/T_f} − 1));
//! - N_e and then N_a are lags of that input; their values at δ are the initial
//!   values plus fixed coefficients (functions of δ and the time constants only)
//!   times (m0 − N_e0), s·a1, s·a2, s·b. The coefficients are divided differences of
//!   the exponential over the poles 0, −1/T_f, −1/T_ne, −1/T_na (`expdd.rs`), so
//!   they stay exact when time constants coincide.
//!
//! The solution is written as "start value + coefficient × deviation from rest", so
//! a chain at rest (m = N_e = N_a, no slope) stays there to the bit.
//!
//! Exact as long as the chain stays linear over the segment: N_e inside [a_min, 1]
//! (or held at a bound it is pushed against) and N_e − N_a of one sign (one of
//! T_naa, T_nad). Where it does not, the caller cuts the segment into shorter
//! pieces for that group (`engine.rs`, `refine`).

use crate::activation::{ActivationLags, ActivationState};
use crate::expdd::exp_divided_differences;
use crate::lag::Lag;

/// Coefficients of N_a(δ) for one time constant T_na of the second lag.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SecondLag {
    /// 1 − e^{−δ/T_na}: weight of N_e0 − N_a0.
    q0: f64,
    /// Response at δ of the cascade (zero start) to the input 1: weight of m0 − N_e0.
    r0: f64,
    /// … to the input τ (weight s·a1).
    r1: f64,
    /// … to the input τ² (weight s·a2).
    r2: f64,
    /// … to the input e^{−τ/T_f} − 1 (weight s·b).
    rf: f64,
}

/// Everything a segment of length `delta` needs that depends only on δ and the
/// fixed parameters (not on the gains or the state): computed once per distinct δ
/// and cached by the controller.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SegmentCoefficients {
    pub(crate) delta: f64,
    /// The D-filter's first-order-hold lag over δ.
    pub(crate) lag_f: Lag,
    /// N_e(δ) coefficients (zero start): response to 1, τ, τ², e^{−τ/T_f} − 1.
    p0: f64,
    p1: f64,
    p2: f64,
    pf: f64,
    activating: SecondLag,
    deactivating: SecondLag,
    /// The first-order-hold lags of `ActivationState::advance` over δ, for the
    /// shortest pieces around an event (built on first use).
    substep_lags: Option<ActivationLags>,
}

/// Time constants the coefficients are built from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TimeConstants {
    pub(crate) t_f: f64,
    pub(crate) t_ne: f64,
    pub(crate) t_naa: f64,
    pub(crate) t_nad: f64,
}

/// The divided differences of f(x) = e^{δx} one N_a time constant needs, over the
/// poles 0 (inputs 1, τ, τ²/2), −λ = −1/T_f (the input e^{−τ/T_f}), −μ = −1/T_ne and
/// −ν = −1/T_na. Each is the inverse Laplace transform at δ of the product of its
/// simple poles.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Differences {
    /// f[0, −μ], f[0, 0, −μ], f[0, 0, 0, −μ]
    zm: [f64; 3],
    /// f[0, −μ, −ν], f[0, 0, −μ, −ν], f[0, 0, 0, −μ, −ν]
    zmn: [f64; 3],
    /// f[−λ, −μ]
    lm: f64,
    /// f[−λ, −μ, −ν]
    lmn: f64,
}

impl Differences {
    /// Opitz' theorem (`expdd.rs`): valid for any poles, coinciding ones included.
    fn by_matrix_exponential(delta: f64, lf: f64, mu: f64, nu: f64) -> Differences {
        let d = exp_divided_differences(delta, [0.0, 0.0, 0.0, -mu, -nu]);
        let x = exp_divided_differences(delta, [-lf, -mu, -nu]);
        Differences {
            zm: [d[3][2], d[3][1], d[3][0]],
            zmn: [d[4][2], d[4][1], d[4][0]],
            lm: x[1][0],
            lmn: x[2][0],
        }
    }

    /// The textbook recursion f[x0..xn] = (f[x1..xn] − f[x0..xn−1])/(xn − x0), the
    /// repeated pole 0 by its Taylor series. It divides by differences of the rates,
    /// so it is used only when λ, μ, ν are at least `SEPARATION` apart (relative);
    /// then every division is by a rate or a gap of that size, and the absolute error
    /// of each coefficient stays within a few hundred ulp (checked against Opitz in
    /// the tests). Four exponentials instead of two matrix exponentials.
    fn closed_form(delta: f64, lf: f64, mu: f64, nu: f64) -> Differences {
        // w = 1 − e^{−aδ} via expm1, accurate when aδ is small; differences of
        // exponentials are taken as differences of w (e^{−bδ} − e^{−aδ} = w_a − w_b),
        // which keeps their error relative to aδ instead of to 1.
        let decay = |a: f64| -(-a * delta).exp_m1();
        let (w_l, w_m, w_n) = (decay(lf), decay(mu), decay(nu));
        // f[0, −μ] = δφ1(z), f[0, 0, −μ] = δ²φ2(z), f[0, 0, 0, −μ] = δ³φ3(z) with
        // z = μδ and φk(z) = Σ_j (−z)^j/(j + k)!: the series below z = 1 (21 terms:
        // truncation < 1/22! relative), else the recursion (which loses at most about
        // a digit there).
        let z = mu * delta;
        let zm = if z < 1.0 {
            // Nested: φk(z) = (1/k!)·(1 − z/(k+1)·(1 − z/(k+2)·(1 − …))).
            let phi = |k: usize, inv_k_factorial: f64| {
                let mut t = 1.0;
                for j in (1..=21).rev() {
                    t = 1.0 - z * t * RECIPROCALS[k + j];
                }
                t * inv_k_factorial
            };
            [
                delta * phi(1, 1.0),
                delta * delta * phi(2, 0.5),
                delta * delta * delta * phi(3, 1.0 / 6.0),
            ]
        } else {
            let f0m = w_m / mu;
            let f00m = (delta - f0m) / mu;
            [f0m, f00m, (0.5 * delta * delta - f00m) / mu]
        };
        // f[−a, −b] = (e^{−bδ} − e^{−aδ})/(a − b) = (w_a − w_b)/(a − b).
        let pair = |wa: f64, a: f64, wb: f64, b: f64| (wa - wb) / (a - b);
        let f_mn = pair(w_m, mu, w_n, nu);
        // Appending the pole −ν to a set starting at 0: divide by ν.
        let f0mn = (zm[0] - f_mn) / nu;
        let f00mn = (zm[1] - f0mn) / nu;
        let f000mn = (zm[2] - f00mn) / nu;
        let lm = pair(w_l, lf, w_m, mu);
        // f[−λ, −μ, −ν]: symmetric in its poles; divide by the widest gap. For poles
        // −a > −b > −c (rates a < b < c): (f[−b, −c] − f[−a, −b])/(−c + a).
        let lmn = {
            let mut poles = [(lf, w_l), (mu, w_m), (nu, w_n)];
            poles.sort_by(|p, q| p.0.total_cmp(&q.0));
            let [(a, wa), (b, wb), (c, wc)] = poles;
            (pair(wa, a, wb, b) - pair(wb, b, wc, c)) / (c - a)
        };
        Differences {
            zm,
            zmn: [f0mn, f00mn, f000mn],
            lm,
            lmn,
        }
    }

    fn new(delta: f64, lf: f64, mu: f64, nu: f64) -> Differences {
        if closed_form_applies(delta, lf, mu, nu) {
            Differences::closed_form(delta, lf, mu, nu)
        } else {
            Differences::by_matrix_exponential(delta, lf, mu, nu)
        }
    }
}

/// 1/n for n = 0..=24 (entry 0 unused), for the φ series.
const RECIPROCALS: [f64; 25] = {
    let mut r = [0.0; 25];
    let mut n = 1;
    while n < 25 {
        r[n] = 1.0 / n as f64;
        n += 1;
    }
    r
};

/// Rates closer than this (relative) are handled by the matrix exponential.
const SEPARATION: f64 = 0.05;

/// Whether [`Differences::closed_form`] is accurate: the rates `SEPARATION` apart
/// (its divisions by their gaps), and δ not so short that the recursion's
/// subtractions of nearly equal terms (relative size ~ rate·δ per level) cost more
/// than a few digits: the shortest rate·δ is at least 3e-4 (10 µs at the default
/// T_ne). The short pieces of a refinement therefore use the matrix exponential,
/// whose Taylor series is short there.
fn closed_form_applies(delta: f64, lf: f64, mu: f64, nu: f64) -> bool {
    let apart = |a: f64, b: f64| (a - b).abs() >= SEPARATION * a.max(b);
    apart(lf, mu) && apart(lf, nu) && apart(mu, nu) && lf.min(mu).min(nu) * delta >= 3e-4
}

impl SegmentCoefficients {
    pub(crate) fn new(delta: f64, tc: &TimeConstants) -> SegmentCoefficients {
        let (lf, mu) = (1.0 / tc.t_f, 1.0 / tc.t_ne);
        let second = |nu: f64, d: &Differences| {
            // Lag gains μ (N_e) and ν (N_a); the input τ² = 2·(τ²/2).
            let r0 = mu * nu * d.zmn[0];
            SecondLag {
                q0: -(-nu * delta).exp_m1(),
                r0,
                r1: mu * nu * d.zmn[1],
                r2: 2.0 * mu * nu * d.zmn[2],
                rf: mu * nu * d.lmn - r0,
            }
        };
        let (nu_a, nu_d) = (1.0 / tc.t_naa, 1.0 / tc.t_nad);
        let d = Differences::new(delta, lf, mu, nu_a);
        let activating = second(nu_a, &d);
        let deactivating = second(nu_d, &Differences::new(delta, lf, mu, nu_d));
        // The N_e coefficients do not involve ν.
        let p0 = mu * d.zm[0];
        SegmentCoefficients {
            delta,
            lag_f: Lag::new(delta, tc.t_f),
            p0,
            p1: mu * d.zm[1],
            p2: 2.0 * mu * d.zm[2],
            pf: mu * d.lm - p0,
            activating,
            deactivating,
            substep_lags: None,
        }
    }

    /// The first-order-hold lags over δ (built on first use).
    pub(crate) fn substep_lags(&mut self, tc: &TimeConstants) -> ActivationLags {
        let delta = self.delta;
        *self
            .substep_lags
            .get_or_insert_with(|| ActivationLags::new(delta, tc.t_ne, tc.t_naa, tc.t_nad))
    }
}

/// The excitation of one group over a segment: m(τ) = m0 + s·(a1·τ + a2·τ² +
/// b·(e^{−τ/T_f} − 1)), and its value at the segment end.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Excitation {
    pub(crate) m0: f64,
    pub(crate) m_end: f64,
    /// s·a1, s·a2, s·b.
    pub(crate) c1: f64,
    pub(crate) c2: f64,
    pub(crate) cf: f64,
}

impl Excitation {
    /// m at τ, given e^{−τ/T_f}.
    #[inline]
    pub(crate) fn at(&self, tau: f64, decay_f: f64) -> f64 {
        self.m0 + (self.c1 * tau + self.c2 * tau * tau + self.cf * (decay_f - 1.0))
    }

    /// The same excitation seen from τ0 (with e^{−τ0/T_f} = `decay_f`) on: m(τ0 + x) =
    /// m(τ0) + (c1 + 2·c2·τ0)·x + c2·x² + cf·e^{−τ0/T_f}·(e^{−x/T_f} − 1), ending
    /// (for the callers' piece) at `m_end`.
    #[inline]
    pub(crate) fn shifted(&self, tau0: f64, decay_f: f64, m0: f64, m_end: f64) -> Excitation {
        Excitation {
            m0,
            m_end,
            c1: self.c1 + 2.0 * self.c2 * tau0,
            c2: self.c2,
            cf: self.cf * decay_f,
        }
    }
}

/// Advances one group's chain exactly over the segment; `false` (state untouched)
/// when the chain does not stay linear over it, so the caller must sub-step.
#[inline]
pub(crate) fn advance_exact(
    chain: &mut ActivationState,
    m: &Excitation,
    k: &SegmentCoefficients,
    a_min: f64,
) -> bool {
    let n0 = chain.neural_excitation;
    let a0 = chain.activation;
    // N_e pushed against a bound it sits on, at both ends: it stays there (the
    // clamped state, docs/model.md §4.4). Pushed at the start but not at the end:
    // it leaves the bound inside the segment, not linear.
    let held = if n0 >= 1.0 && m.m0 >= 1.0 {
        if m.m_end < 1.0 {
            return false;
        }
        true
    } else if n0 <= a_min && m.m0 <= a_min {
        if m.m_end > a_min {
            return false;
        }
        true
    } else {
        false
    };
    if held {
        // Constant input n0 to the second lag: an exponential approach, no crossing.
        // At a tie N_e does not move, so the deactivation constant applies (as in
        // `ActivationState::advance`).
        let second = if n0 > a0 {
            &k.activating
        } else {
            &k.deactivating
        };
        chain.activation = (a0 + (n0 - a0) * second.q0).clamp(a_min, 1.0);
        return true;
    }
    let ne1 = n0 + ((m.m0 - n0) * k.p0 + (m.c1 * k.p1 + m.c2 * k.p2 + m.cf * k.pf));
    if !(a_min..=1.0).contains(&ne1) {
        return false; // N_e reaches a bound inside the segment
    }
    let activating = n0 > a0 || (n0 == a0 && ne1 > n0);
    let second = if activating {
        &k.activating
    } else {
        &k.deactivating
    };
    let na1 = a0
        + ((n0 - a0) * second.q0
            + (m.m0 - n0) * second.r0
            + (m.c1 * second.r1 + m.c2 * second.r2 + m.cf * second.rf));
    // N_e − N_a changed sign: the time constant switches inside the segment.
    let gap = ne1 - na1;
    if (activating && gap < 0.0) || (!activating && gap > 0.0) {
        return false;
    }
    chain.neural_excitation = ne1;
    chain.activation = na1.clamp(a_min, 1.0);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    const TC: TimeConstants = TimeConstants {
        t_f: 0.0044,
        t_ne: 0.035,
        t_naa: 0.005,
        t_nad: 0.030,
    };

    /// The N_e coefficients are the lag's closed-form responses (solutions of
    /// T·x' = v − x from 0): v = 1 → 1 − e^{−δ/T}; v = τ → δ − T(1 − e^{−δ/T});
    /// v = τ² → δ² − 2Tδ + 2T²(1 − e^{−δ/T}); v = e^{−τ/T_f} − 1 →
    /// T_f·(e^{−δ/T_f} − e^{−δ/T})/(T_f − T) − (1 − e^{−δ/T}).
    #[test]
    fn first_lag_coefficients_are_the_closed_forms() {
        for &delta in &[1e-3, 0.37e-3, 3e-3, 0.05] {
            let k = SegmentCoefficients::new(delta, &TC);
            let t = TC.t_ne;
            let e = (-delta / t).exp();
            let ef = (-delta / TC.t_f).exp();
            let g0 = 1.0 - e;
            let g1 = delta - t * g0;
            let g2 = delta * delta - 2.0 * t * delta + 2.0 * t * t * g0;
            let gf = (ef - e) * TC.t_f / (TC.t_f - t) - g0;
            for (name, got, want, rel) in [
                ("p0", k.p0, g0, 1e-13),
                ("p1", k.p1, g1, 1e-10),
                ("p2", k.p2, g2, 1e-7), // the closed form itself cancels (δ/T small)
                ("pf", k.pf, gf, 1e-11),
            ] {
                assert!(
                    (got - want).abs() <= rel * want.abs(),
                    "δ={delta} {name}: {got} vs {want}"
                );
            }
        }
    }

    /// The cascade's response to a unit step of m (from rest at 0): the two-pole
    /// formula 1 − (T1·e^{−δ/T1} − T2·e^{−δ/T2})/(T1 − T2) (partial fractions).
    /// And to e^{−τ/T_f} − 1: the three-pole partial fractions.
    #[test]
    fn second_lag_coefficients_are_the_closed_forms() {
        let two_pole = |d: f64, t1: f64, t2: f64| {
            1.0 - (t1 * (-d / t1).exp() - t2 * (-d / t2).exp()) / (t1 - t2)
        };
        // Response of 1/((T1 s+1)(T2 s+1)) to e^{−t/T3}: Σ residues of
        // 1/((T1 s+1)(T2 s+1)(s+1/T3)) at the three poles.
        let three_pole = |d: f64, t1: f64, t2: f64, t3: f64| {
            let poles = [-1.0 / t1, -1.0 / t2, -1.0 / t3];
            let gain = 1.0 / (t1 * t2);
            (0..3)
                .map(|i| {
                    let mut den = 1.0;
                    for j in 0..3 {
                        if j != i {
                            den *= poles[i] - poles[j];
                        }
                    }
                    gain * (poles[i] * d).exp() / den
                })
                .sum::<f64>()
        };
        for &delta in &[1e-3, 2.7e-3, 0.05] {
            let k = SegmentCoefficients::new(delta, &TC);
            for (second, t_na) in [(k.activating, TC.t_naa), (k.deactivating, TC.t_nad)] {
                let r0 = two_pole(delta, TC.t_ne, t_na);
                assert!(
                    (second.r0 - r0).abs() < 1e-13,
                    "δ={delta} r0 {} vs {r0}",
                    second.r0
                );
                let rf = three_pole(delta, TC.t_ne, t_na, TC.t_f) - r0;
                assert!(
                    (second.rf - rf).abs() < 1e-12,
                    "δ={delta} rf {} vs {rf}",
                    second.rf
                );
                assert!((second.q0 - (1.0 - (-delta / t_na).exp())).abs() < 1e-15);
            }
        }
    }

    /// The closed-form recursion and the matrix exponential are two independent
    /// derivations of the same divided differences. They agree, relative to the
    /// coefficients' scale (1 for the weights of constants, δ and δ² for those of τ
    /// and τ²: an excitation change of 1 over the segment through any one input term),
    /// to 1e-10 for the default poles and random well-separated ones, over step lengths
    /// from 1 ns to 1 s wherever the recursion is chosen (rate·δ ≥ 3e-4; the deepest
    /// coefficient loses about a digit per factor 10 below that, measured 5e-12 at
    /// rate·δ = 4e-3). Everything but that deepest one agrees to 1e-13.
    #[test]
    fn closed_form_matches_the_matrix_exponential() {
        let mut seed: u64 = 99;
        let mut unit = move || {
            seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut sets = vec![
            (1.0 / TC.t_f, 1.0 / TC.t_ne, 1.0 / TC.t_naa),
            (1.0 / TC.t_f, 1.0 / TC.t_ne, 1.0 / TC.t_nad),
        ];
        while sets.len() < 40 {
            // Time constants 1 ms … 1 s, log-uniform.
            let mut rate = || 10f64.powf(3.0 * unit());
            let (l, m, n) = (rate(), rate(), rate());
            let apart = |a: f64, b: f64| (a - b).abs() >= SEPARATION * a.max(b);
            if apart(l, m) && apart(l, n) && apart(m, n) {
                sets.push((l, m, n));
            }
        }
        for (l, m, n) in sets {
            for delta in [1e-9, 1e-6, 1e-4, 1e-3, 3.7e-3, 0.05, 1.0] {
                if !closed_form_applies(delta, l, m, n) {
                    continue;
                }
                let a = Differences::closed_form(delta, l, m, n);
                let b = Differences::by_matrix_exponential(delta, l, m, n);
                // Scales: the N_e coefficients are μ·f, the N_a ones μν·f.
                let pairs = [
                    (m * a.zm[0], m * b.zm[0]),
                    (m * a.zm[1], m * b.zm[1]),
                    (m * a.zm[2], m * b.zm[2]),
                    (m * a.lm, m * b.lm),
                    (m * n * a.zmn[0], m * n * b.zmn[0]),
                    (m * n * a.zmn[1], m * n * b.zmn[1]),
                    (m * n * a.zmn[2], m * n * b.zmn[2]),
                    (m * n * a.lmn, m * n * b.lmn),
                ];
                for (i, (x, y)) in pairs.into_iter().enumerate() {
                    // Coefficients of τ and τ² carry units s and s²: scale by δ.
                    let scale = match i {
                        1 | 5 => delta.max(1e-300),
                        2 | 6 => (delta * delta).max(1e-300),
                        _ => 1.0,
                    };
                    let tolerance = if i == 6 { 1e-10 } else { 1e-13 };
                    assert!(
                        (x - y).abs() <= tolerance * scale.max(x.abs().max(y.abs())),
                        "poles {l} {m} {n}, δ={delta}, #{i}: {x} vs {y}"
                    );
                }
            }
        }
    }

    /// Coinciding time constants (T_f = T_naa = T_ne) are no special case: the
    /// coefficients stay finite and continuous (compare with 1e-9 apart).
    #[test]
    fn coinciding_time_constants() {
        let same = TimeConstants {
            t_f: 0.01,
            t_ne: 0.01,
            t_naa: 0.01,
            t_nad: 0.03,
        };
        let near = TimeConstants {
            t_f: 0.01 * (1.0 + 1e-9),
            t_naa: 0.01 * (1.0 - 1e-9),
            ..same
        };
        let (a, b) = (
            SegmentCoefficients::new(1e-3, &same),
            SegmentCoefficients::new(1e-3, &near),
        );
        for (x, y) in [
            (a.pf, b.pf),
            (a.activating.rf, b.activating.rf),
            (a.activating.r2, b.activating.r2),
        ] {
            assert!(
                x.is_finite() && (x - y).abs() < 1e-9 * x.abs().max(1e-12),
                "{x} vs {y}"
            );
        }
        // With T_ne = T_naa = T the step response is 1 − (1 + δ/T)e^{−δ/T} (double pole).
        let d: f64 = 1e-3 / 0.01;
        let r0 = 1.0 - (1.0 + d) * (-d).exp();
        assert!(
            (a.activating.r0 - r0).abs() < 1e-15,
            "{} vs {r0}",
            a.activating.r0
        );
    }
}
