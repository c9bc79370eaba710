//! An exponential written in plain arithmetic, so that a loop of them compiles to
//! vector instructions: the C library's `exp` is a call, which stops the compiler
//! from evaluating several muscles' laws in one register.
//!
//! The classic reduction: x = k ln 2 + r with k = round(x / ln 2) and |r| ≤ ln 2 / 2,
//! ln 2 split in two parts (Cody–Waite) so that k ln 2 is exact to 2⁻⁸⁸ relative;
//! e^r from its Taylor series to degree 13 (truncation r¹⁴/14! < 5·10⁻¹⁸, well under
//! half an ulp); 2^k put into the exponent bits. Every step is a multiply, an add,
//! a compare-and-select or an integer operation on the bits, with no branch and no
//! table, and the same operations in the same order on every lane, so the result
//! does not depend on how many lanes the processor has. Measured against the C
//! library (the test below): at most 2 ulp apart.

use std::f64::consts::LOG2_E;

/// ln 2 in two parts (fdlibm's split, 0.693147180369… and 1.90821492927…·10⁻¹⁰):
/// the high part has 32 significant bits, so k·LN2_HI is exact for |k| < 2²⁰.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5·2⁵²: adding it rounds a number of magnitude < 2⁵¹ to an integer (the
/// processor's round-to-nearest), which then sits in the low bits of the sum.
const SHIFT: f64 = 6_755_399_441_055_744.0;
/// Beyond these the result is 0 or +∞ (e^−708 is the smallest normal result
/// reached here; subnormal results are returned as 0).
const LOWEST: f64 = -708.0;
const HIGHEST: f64 = 709.0;

/// 1/n! for n = 13 down to 2.
const TAYLOR: [f64; 12] = [
    1.0 / 6_227_020_800.0,
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
];

/// e^x, within 2 ulp of the C library's; 0 below −708, +∞ above 709, NaN for NaN.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let xc = x.clamp(LOWEST, HIGHEST);
    let shifted = xc * LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // e^r = 1 + r + r²(1/2 + r(1/6 + …)), Horner from the highest power.
    let mut p = TAYLOR[0];
    for c in &TAYLOR[1..] {
        p = p * r + c;
    }
    let er = 1.0 + r + r * r * p;
    // k is the integer in the low bits of `shifted` (|k| ≤ 1023 here, so its
    // biased exponent k + 1023 is in 1..=2046): 2^k built from it.
    let k_bits = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(k_bits.wrapping_add(1023) << 52);
    let y = er * scale;
    if x < LOWEST {
        0.0
    } else if x > HIGHEST {
        f64::INFINITY
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many representable doubles lie between a and b (both finite, same sign).
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn within_two_ulp_of_the_c_library() {
        // The bound: the reduction leaves r with an error below 2⁻⁸⁸·|x|, the
        // series' truncation is < 5·10⁻¹⁸, and the thirteen Horner steps and the
        // final 1 + r + r²p round to about one ulp; the C library is within
        // one ulp of the true value: 2 ulp apart at most.
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = -700.0 + 1400.0 * i as f64 / n as f64;
            let (ours, libm) = (exp(x), x.exp());
            worst = worst.max(ulps(ours, libm));
        }
        // The range the muscle law uses, finely: −s² of the force–length width and
        // the passive element's C_pe/PE_max·strain.
        for i in 0..=n {
            let x = -40.0 + 60.0 * i as f64 / n as f64;
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 2, "{worst} ulp");
    }

    #[test]
    fn exact_values_and_edges() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(-708.5), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(709.5), f64::INFINITY);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        // Near powers of two (x = k ln 2 rounded, so e^x is 2^k to within |x|·ε
        // relative): the exponent bits are built right at both ends of the range.
        for k in [-1000, -52, -1, 1, 10, 1000] {
            let x = k as f64 * std::f64::consts::LN_2;
            let rel = (exp(x) / 2f64.powi(k) - 1.0).abs();
            assert!(rel <= (x.abs() + 2.0) * f64::EPSILON, "k = {k}: {rel}");
            assert!(ulps(exp(x), x.exp()) <= 2, "k = {k}");
        }
        // The ends of the range are normal numbers, not wrapped exponents.
        assert!(exp(LOWEST) > 0.0 && exp(LOWEST).is_normal());
        assert!(exp(HIGHEST).is_finite() && exp(HIGHEST) > 8e307);
    }
}
