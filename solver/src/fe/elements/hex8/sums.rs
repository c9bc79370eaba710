//! The kernel's sums over the eight nodes, Σ_I a_I b_I, four at a time, for each
//! vector unit: written out portably (the baseline build) and with AVX
//! intrinsics (the AVX2 build). The compiler's own vectorization of 30 such
//! eight-term dot products was poor (shuffles, gathers, spills); the
//! intrinsics do the same operations in the same order — so the same bits — as
//! the portable form.

/// Four dot products of eight-node rows.
pub(super) trait Sums {
    /// [a₀·b₀, a₁·b₁, a₂·b₂, a₃·b₃], each summed as [`super::dot8`] does.
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4];
}

/// Plain Rust (any processor).
pub(super) struct Portable;

impl Sums for Portable {
    #[inline(always)]
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
        let mut r = [0.0; 4];
        for d in 0..4 {
            r[d] = super::dot8(a[d], b[d]);
        }
        r
    }
}

/// AVX intrinsics. Only used by `Hex8::evaluate_avx2`, which runs after the
/// processor was found to have AVX2 (hence AVX).
#[cfg(target_arch = "x86_64")]
pub(super) struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Sums for Avx2 {
    #[inline(always)]
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
        // SAFETY: `Avx2` is only used on processors with AVX2 (see the type).
        unsafe { dot8x4_avx(a, b) }
    }
}

/// p = a ⊙ b as two halves, s = p[0..4] + p[4..8] (one add), then for the four
/// products at once (s₀ + s₂) + (s₁ + s₃): lanes 2–3 of A and C brought under
/// lanes 0–1 and added, then one horizontal add of the pairs with B and D —
/// exactly [`super::sum8`]'s order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn dot8x4_avx(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let mut s = [_mm256_setzero_pd(); 4];
    for d in 0..4 {
        let (a, b) = (a[d].as_ptr(), b[d].as_ptr());
        // SAFETY: a[d] and b[d] are eight f64: two unaligned four-lane loads each.
        let lo = unsafe { _mm256_mul_pd(_mm256_loadu_pd(a), _mm256_loadu_pd(b)) };
        let hi = unsafe { _mm256_mul_pd(_mm256_loadu_pd(a.add(4)), _mm256_loadu_pd(b.add(4))) };
        s[d] = _mm256_add_pd(lo, hi);
    }
    // [A₀ + A₂, A₁ + A₃, C₀ + C₂, C₁ + C₃] and the same for B, D.
    let ac = _mm256_add_pd(
        _mm256_permute2f128_pd::<0x20>(s[0], s[2]),
        _mm256_permute2f128_pd::<0x31>(s[0], s[2]),
    );
    let bd = _mm256_add_pd(
        _mm256_permute2f128_pd::<0x20>(s[1], s[3]),
        _mm256_permute2f128_pd::<0x31>(s[1], s[3]),
    );
    // hadd(x, y) = [x₀ + x₁, y₀ + y₁, x₂ + x₃, y₂ + y₃] = [A, B, C, D].
    let mut r = [0.0; 4];
    // SAFETY: r is four f64.
    unsafe { _mm256_storeu_pd(r.as_mut_ptr(), _mm256_hadd_pd(ac, bd)) };
    r
}

#[cfg(test)]
mod tests {
    use super::super::sum8;
    use super::*;

    #[test]
    fn avx_sums_are_the_portable_ones() {
        // Independent value: the portable form (its order is `sum8`'s); values
        // of very different magnitudes so that any other order would show.
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let row = |s: f64| -> [f64; 8] {
            std::array::from_fn(|i| (s + i as f64).sin() * 10f64.powi((i as i32 * 5) % 17 - 8))
        };
        let a = [row(0.1), row(1.3), row(2.7), row(-0.4)];
        let b = [row(5.0), row(-2.2), row(0.9), row(3.3)];
        let (ar, br) = ([&a[0], &a[1], &a[2], &a[3]], [&b[0], &b[1], &b[2], &b[3]]);
        let wide = Avx2::dot8x4(ar, br);
        let portable = Portable::dot8x4(ar, br);
        assert_eq!(wide.map(f64::to_bits), portable.map(f64::to_bits));
        assert_eq!(
            portable[2],
            sum8(&std::array::from_fn(|i| a[2][i] * b[2][i]))
        );
    }
}
