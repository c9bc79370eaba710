//! The kernel's vector operations, for each vector unit: written out portably
//! (the baseline build) and with AVX intrinsics (the AVX2 build).
//!
//! * Sums over the eight nodes, Σ_I a_I b_I, four at a time. The compiler's own
//!   vectorization of 30 such eight-term dot products was poor (shuffles,
//!   gathers, spills).
//! * Four-lane vectors [`Sums::V`] for the 3 × 3 algebra (`mat3.rs`): a padded
//!   column [x, y, z, 0] is one register. On plain arrays the compiler split the
//!   columns into scalars and re-vectorized two lanes at a time with blends and
//!   spills.
//!
//! The intrinsics do the same operations in the same order — so the same bits —
//! as the portable form (tested below). The two vector units are `lanes.rs`'s
//! types, whose lane arithmetic this builds on.

#[cfg(target_arch = "x86_64")]
pub(super) use super::lanes::Avx2;
use super::lanes::Lanes;
pub(super) use super::lanes::Portable;

/// The kernel's vector operations (see the module docs), beyond the lane
/// arithmetic of [`Lanes`] (load, store, splat, +, −, ×, ÷), on the same two
/// vector units. Lanes are numbered 0–3; the 3 × 3 algebra keeps lane 3 at 0.
pub(super) trait Sums: Lanes {
    /// [a₀·b₀, a₁·b₁, a₂·b₂, a₃·b₃], each summed as [`super::dot8`] does.
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4];
    /// [`Self::dot8x4`] as a vector.
    fn dot8x4v(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> Self::V;
    /// Lane i of v in every lane (i < 3).
    fn broadcast<const I: usize>(v: Self::V) -> Self::V;
    /// [v₁, v₂, v₀, v₃].
    fn yzx(v: Self::V) -> Self::V;
    /// [v₂, v₀, v₁, v₃].
    fn zxy(v: Self::V) -> Self::V;
    /// (v₀ + v₁) + v₂.
    fn sum3(v: Self::V) -> f64;
    /// The 3 × 3 transpose of three padded columns (lane 3 of the result 0): the
    /// 4 × 4 transpose with a fourth column of zeros.
    #[inline(always)]
    fn transpose3(m: [Self::V; 3]) -> [Self::V; 3] {
        let [x, y, z, _] = Self::transpose([m[0], m[1], m[2], Self::splat(0.0)]);
        [x, y, z]
    }
}

impl Sums for Portable {
    #[inline(always)]
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
        let mut r = [0.0; 4];
        for d in 0..4 {
            r[d] = super::dot8(a[d], b[d]);
        }
        r
    }
    #[inline(always)]
    fn dot8x4v(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
        Self::dot8x4(a, b)
    }
    #[inline(always)]
    fn broadcast<const I: usize>(v: [f64; 4]) -> [f64; 4] {
        [v[I]; 4]
    }
    #[inline(always)]
    fn yzx(v: [f64; 4]) -> [f64; 4] {
        [v[1], v[2], v[0], v[3]]
    }
    #[inline(always)]
    fn zxy(v: [f64; 4]) -> [f64; 4] {
        [v[2], v[0], v[1], v[3]]
    }
    #[inline(always)]
    fn sum3(v: [f64; 4]) -> f64 {
        v[0] + v[1] + v[2]
    }
}

// SAFETY (every `unsafe` block below): `Avx2` is only used on processors with
// AVX2 (see the type), and the loads and stores are of four or eight f64.
#[cfg(target_arch = "x86_64")]
impl Sums for Avx2 {
    #[inline(always)]
    fn dot8x4(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> [f64; 4] {
        Self::store(Self::dot8x4v(a, b))
    }
    #[inline(always)]
    fn dot8x4v(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> Self::V {
        unsafe { dot8x4_avx(a, b) }
    }
    #[inline(always)]
    fn broadcast<const I: usize>(v: Self::V) -> Self::V {
        use std::arch::x86_64::*;
        unsafe {
            match I {
                0 => _mm256_permute4x64_pd::<0x00>(v),
                1 => _mm256_permute4x64_pd::<0x55>(v),
                _ => _mm256_permute4x64_pd::<0xAA>(v),
            }
        }
    }
    #[inline(always)]
    fn yzx(v: Self::V) -> Self::V {
        // Lanes [1, 2, 0, 3].
        unsafe { std::arch::x86_64::_mm256_permute4x64_pd::<0b11_00_10_01>(v) }
    }
    #[inline(always)]
    fn zxy(v: Self::V) -> Self::V {
        // Lanes [2, 0, 1, 3].
        unsafe { std::arch::x86_64::_mm256_permute4x64_pd::<0b11_01_00_10>(v) }
    }
    #[inline(always)]
    fn sum3(v: Self::V) -> f64 {
        use std::arch::x86_64::*;
        unsafe {
            let low = _mm256_castpd256_pd128(v);
            let high = _mm256_extractf128_pd::<1>(v);
            let s01 = _mm_add_sd(low, _mm_unpackhi_pd(low, low));
            _mm_cvtsd_f64(_mm_add_sd(s01, high))
        }
    }
}

/// p = a ⊙ b as two halves, s = p[0..4] + p[4..8] (one add), then for the four
/// products at once (s₀ + s₂) + (s₁ + s₃): lanes 2–3 of A and C brought under
/// lanes 0–1 and added, then one horizontal add of the pairs with B and D —
/// exactly [`super::sum8`]'s order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn dot8x4_avx(a: [&[f64; 8]; 4], b: [&[f64; 8]; 4]) -> std::arch::x86_64::__m256d {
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
    _mm256_hadd_pd(ac, bd)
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
