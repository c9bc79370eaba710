//! Four f64 lanes, one hexahedron per lane, for the batch kernel (`batch.rs`):
//! written out portably (the baseline build) and with AVX intrinsics (the AVX2
//! build).
//!
//! Every operation is the IEEE operation of the scalar kernel on each lane
//! (+, −, ×, ÷, √ are correctly rounded, so a lane gives the bits the scalar
//! kernel gives), and nothing fuses a multiply and an add. `min` and `max` are
//! `f64::min`/`f64::max` (a NaN operand gives the other one); only the sign of
//! a zero result may differ between the builds, which the kernel never lets
//! reach a result (see `batch.rs`).

/// The batch kernel's lane operations (see the module docs).
pub(super) trait Lanes {
    /// Four lanes of f64.
    type V: Copy;
    /// Four lanes of a condition.
    type M: Copy;
    fn load(a: &[f64; 4]) -> Self::V;
    fn store(v: Self::V) -> [f64; 4];
    /// x in every lane.
    fn splat(x: f64) -> Self::V;
    fn add(a: Self::V, b: Self::V) -> Self::V;
    fn sub(a: Self::V, b: Self::V) -> Self::V;
    fn mul(a: Self::V, b: Self::V) -> Self::V;
    fn div(a: Self::V, b: Self::V) -> Self::V;
    fn sqrt(a: Self::V) -> Self::V;
    /// |a| (the sign bit cleared).
    fn abs(a: Self::V) -> Self::V;
    /// −a (the sign bit flipped).
    fn neg(a: Self::V) -> Self::V;
    /// `f64::min` lane by lane.
    fn min(a: Self::V, b: Self::V) -> Self::V;
    /// `f64::max` lane by lane.
    fn max(a: Self::V, b: Self::V) -> Self::V;
    /// a < b (false if either is NaN).
    fn lt(a: Self::V, b: Self::V) -> Self::M;
    /// a > b (false if either is NaN).
    fn gt(a: Self::V, b: Self::V) -> Self::M;
    /// a == b (false if either is NaN).
    fn eq(a: Self::V, b: Self::V) -> Self::M;
    /// a is neither infinite nor NaN.
    fn finite(a: Self::V) -> Self::M;
    fn and(a: Self::M, b: Self::M) -> Self::M;
    /// a and not b.
    fn and_not(a: Self::M, b: Self::M) -> Self::M;
    /// Bit e set when lane e holds.
    fn bits(m: Self::M) -> u32;
    /// The mask of the lanes whose bit e is set in `bits`.
    fn from_bits(bits: u32) -> Self::M;
    /// a where m holds, else b.
    fn select(m: Self::M, a: Self::V, b: Self::V) -> Self::V;
    /// The 4 × 4 transpose: lane e of the result's vector c is lane c of `v[e]`
    /// (turns four elements' rows of four values into four values' lanes, and back).
    fn transpose(v: [Self::V; 4]) -> [Self::V; 4];
}

/// Plain Rust (any processor).
pub(super) struct Portable;

/// `f(a[e], b[e])` for each lane.
#[inline(always)]
fn each(a: [f64; 4], b: [f64; 4], f: fn(f64, f64) -> f64) -> [f64; 4] {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])]
}

/// `f(a[e], b[e])` for each lane, as a condition.
#[inline(always)]
fn test(a: [f64; 4], b: [f64; 4], f: fn(f64, f64) -> bool) -> [bool; 4] {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])]
}

impl Lanes for Portable {
    type V = [f64; 4];
    type M = [bool; 4];

    #[inline(always)]
    fn load(a: &[f64; 4]) -> [f64; 4] {
        *a
    }
    #[inline(always)]
    fn store(v: [f64; 4]) -> [f64; 4] {
        v
    }
    #[inline(always)]
    fn splat(x: f64) -> [f64; 4] {
        [x; 4]
    }
    #[inline(always)]
    fn add(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, |a, b| a + b)
    }
    #[inline(always)]
    fn sub(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, |a, b| a - b)
    }
    #[inline(always)]
    fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, |a, b| a * b)
    }
    #[inline(always)]
    fn div(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, |a, b| a / b)
    }
    #[inline(always)]
    fn sqrt(a: [f64; 4]) -> [f64; 4] {
        a.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(a: [f64; 4]) -> [f64; 4] {
        a.map(f64::abs)
    }
    #[inline(always)]
    fn neg(a: [f64; 4]) -> [f64; 4] {
        a.map(|a| -a)
    }
    #[inline(always)]
    fn min(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, f64::min)
    }
    #[inline(always)]
    fn max(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        each(a, b, f64::max)
    }
    #[inline(always)]
    fn lt(a: [f64; 4], b: [f64; 4]) -> [bool; 4] {
        test(a, b, |a, b| a < b)
    }
    #[inline(always)]
    fn gt(a: [f64; 4], b: [f64; 4]) -> [bool; 4] {
        test(a, b, |a, b| a > b)
    }
    #[inline(always)]
    fn eq(a: [f64; 4], b: [f64; 4]) -> [bool; 4] {
        test(a, b, |a, b| a == b)
    }
    #[inline(always)]
    fn finite(a: [f64; 4]) -> [bool; 4] {
        a.map(f64::is_finite)
    }
    #[inline(always)]
    fn and(a: [bool; 4], b: [bool; 4]) -> [bool; 4] {
        [a[0] & b[0], a[1] & b[1], a[2] & b[2], a[3] & b[3]]
    }
    #[inline(always)]
    fn and_not(a: [bool; 4], b: [bool; 4]) -> [bool; 4] {
        [a[0] & !b[0], a[1] & !b[1], a[2] & !b[2], a[3] & !b[3]]
    }
    #[inline(always)]
    fn bits(m: [bool; 4]) -> u32 {
        m[0] as u32 | (m[1] as u32) << 1 | (m[2] as u32) << 2 | (m[3] as u32) << 3
    }
    #[inline(always)]
    fn from_bits(bits: u32) -> [bool; 4] {
        [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0]
    }
    #[inline(always)]
    fn select(m: [bool; 4], a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        [
            if m[0] { a[0] } else { b[0] },
            if m[1] { a[1] } else { b[1] },
            if m[2] { a[2] } else { b[2] },
            if m[3] { a[3] } else { b[3] },
        ]
    }
    #[inline(always)]
    fn transpose(v: [[f64; 4]; 4]) -> [[f64; 4]; 4] {
        let mut t = [[0.0; 4]; 4];
        for (c, t) in t.iter_mut().enumerate() {
            for (e, t) in t.iter_mut().enumerate() {
                *t = v[e][c];
            }
        }
        t
    }
}

/// AVX intrinsics. Only used by the batch kernel's AVX2 copy, which runs after the
/// processor was found to have AVX2.
#[cfg(target_arch = "x86_64")]
pub(super) struct Avx2;

// SAFETY (every `unsafe` block below): `Avx2` is only used on processors with
// AVX2 (see the type), and the loads and stores are of four f64.
#[cfg(target_arch = "x86_64")]
impl Lanes for Avx2 {
    type V = std::arch::x86_64::__m256d;
    /// All bits set in a lane that holds (what the comparisons give).
    type M = std::arch::x86_64::__m256d;

    #[inline(always)]
    fn load(a: &[f64; 4]) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_loadu_pd(a.as_ptr()) }
    }
    #[inline(always)]
    fn store(v: Self::V) -> [f64; 4] {
        let mut r = [0.0; 4];
        unsafe { std::arch::x86_64::_mm256_storeu_pd(r.as_mut_ptr(), v) };
        r
    }
    #[inline(always)]
    fn splat(x: f64) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_set1_pd(x) }
    }
    #[inline(always)]
    fn add(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_add_pd(a, b) }
    }
    #[inline(always)]
    fn sub(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    fn mul(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn div(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_div_pd(a, b) }
    }
    #[inline(always)]
    fn sqrt(a: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_sqrt_pd(a) }
    }
    #[inline(always)]
    fn abs(a: Self::V) -> Self::V {
        use std::arch::x86_64::*;
        unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    fn neg(a: Self::V) -> Self::V {
        use std::arch::x86_64::*;
        unsafe { _mm256_xor_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    fn min(a: Self::V, b: Self::V) -> Self::V {
        use std::arch::x86_64::*;
        // vminpd(b, a) is b < a ? b : a, so a when b is NaN; then b where a is NaN.
        unsafe {
            let m = _mm256_min_pd(b, a);
            _mm256_blendv_pd(m, b, _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a))
        }
    }
    #[inline(always)]
    fn max(a: Self::V, b: Self::V) -> Self::V {
        use std::arch::x86_64::*;
        // As `min`, with vmaxpd(b, a) = b > a ? b : a.
        unsafe {
            let m = _mm256_max_pd(b, a);
            _mm256_blendv_pd(m, b, _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a))
        }
    }
    #[inline(always)]
    fn lt(a: Self::V, b: Self::V) -> Self::M {
        use std::arch::x86_64::*;
        unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(a: Self::V, b: Self::V) -> Self::M {
        use std::arch::x86_64::*;
        unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn eq(a: Self::V, b: Self::V) -> Self::M {
        use std::arch::x86_64::*;
        unsafe { _mm256_cmp_pd::<_CMP_EQ_OQ>(a, b) }
    }
    #[inline(always)]
    fn finite(a: Self::V) -> Self::M {
        // |a| < ∞ is false for ±∞ and NaN.
        Self::lt(Self::abs(a), Self::splat(f64::INFINITY))
    }
    #[inline(always)]
    fn and(a: Self::M, b: Self::M) -> Self::M {
        unsafe { std::arch::x86_64::_mm256_and_pd(a, b) }
    }
    #[inline(always)]
    fn and_not(a: Self::M, b: Self::M) -> Self::M {
        // vandnpd(b, a) = !b & a.
        unsafe { std::arch::x86_64::_mm256_andnot_pd(b, a) }
    }
    #[inline(always)]
    fn bits(m: Self::M) -> u32 {
        unsafe { std::arch::x86_64::_mm256_movemask_pd(m) as u32 }
    }
    #[inline(always)]
    fn from_bits(bits: u32) -> Self::M {
        use std::arch::x86_64::*;
        let lane = |e: u32| if bits >> e & 1 != 0 { -1 } else { 0 };
        unsafe { _mm256_castsi256_pd(_mm256_setr_epi64x(lane(0), lane(1), lane(2), lane(3))) }
    }
    #[inline(always)]
    fn select(m: Self::M, a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_blendv_pd(b, a, m) }
    }
    #[inline(always)]
    fn transpose(v: [Self::V; 4]) -> [Self::V; 4] {
        use std::arch::x86_64::*;
        let [a, b, c, d] = v;
        unsafe {
            // [a₀ b₀ a₂ b₂], [a₁ b₁ a₃ b₃], [c₀ d₀ c₂ d₂], [c₁ d₁ c₃ d₃].
            let t0 = _mm256_unpacklo_pd(a, b);
            let t1 = _mm256_unpackhi_pd(a, b);
            let t2 = _mm256_unpacklo_pd(c, d);
            let t3 = _mm256_unpackhi_pd(c, d);
            [
                _mm256_permute2f128_pd::<0x20>(t0, t2),
                _mm256_permute2f128_pd::<0x20>(t1, t3),
                _mm256_permute2f128_pd::<0x31>(t0, t2),
                _mm256_permute2f128_pd::<0x31>(t1, t3),
            ]
        }
    }
}

/// Test helper: runs the generic function `$check::<U>()` with the portable unit
/// and, where the processor has AVX2, with the AVX2 one in a function compiled for
/// it, and for AVX-512VL where it has that too (as the kernels run).
#[cfg(test)]
macro_rules! on_every_unit {
    ($check:ident) => {{
        $check::<$crate::fe::elements::hex8::lanes::Portable>();
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[target_feature(enable = "avx2")]
            unsafe fn avx2() {
                $check::<$crate::fe::elements::hex8::lanes::Avx2>();
            }
            // SAFETY: the processor has AVX2 (checked on the line above).
            unsafe { avx2() }
        }
        #[cfg(all(target_arch = "x86_64", avx512_kernels))]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            #[target_feature(enable = "avx2,avx512f,avx512vl")]
            unsafe fn avx512() {
                $check::<$crate::fe::elements::hex8::lanes::Avx2>();
            }
            // SAFETY: the processor has both (checked on the lines above).
            unsafe { avx512() }
        }
    }};
}
#[cfg(test)]
pub(super) use on_every_unit;

#[cfg(test)]
mod tests {
    use super::*;

    /// Values with NaN, infinities and both zeros in every pairing.
    fn specials() -> Vec<f64> {
        vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            1.5,
            -2.25,
            1e-310,
            f64::MAX,
        ]
    }

    fn check<S: Lanes>() {
        // Independent value: the scalar operations of `f64`, lane by lane.
        let s = specials();
        let mut pairs = Vec::new();
        for &a in &s {
            for &b in &s {
                pairs.push((a, b));
            }
        }
        let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        // The sign of a zero from min/max may differ (module docs): compared by value.
        let same_value = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
        for quad in pairs.chunks(4) {
            let mut a = [1.0; 4];
            let mut b = [1.0; 4];
            for (e, &(x, y)) in quad.iter().enumerate() {
                a[e] = x;
                b[e] = y;
            }
            let (va, vb) = (S::load(&a), S::load(&b));
            for e in 0..4 {
                let (x, y) = (a[e], b[e]);
                assert!(same(S::store(S::add(va, vb))[e], x + y));
                assert!(same(S::store(S::sub(va, vb))[e], x - y));
                assert!(same(S::store(S::mul(va, vb))[e], x * y));
                assert!(same(S::store(S::div(va, vb))[e], x / y));
                assert!(same(S::store(S::sqrt(va))[e], x.sqrt()));
                assert!(same(S::store(S::abs(va))[e], x.abs()));
                assert!(same(S::store(S::neg(va))[e], -x));
                assert!(same_value(S::store(S::min(va, vb))[e], x.min(y)));
                assert!(same_value(S::store(S::max(va, vb))[e], x.max(y)));
                let bit = |m: S::M| S::bits(m) >> e & 1 == 1;
                assert_eq!(bit(S::lt(va, vb)), x < y);
                assert_eq!(bit(S::gt(va, vb)), x > y);
                assert_eq!(bit(S::eq(va, vb)), x == y);
                assert_eq!(bit(S::finite(va)), x.is_finite());
                let (p, q) = (S::lt(va, vb), S::eq(va, vb));
                assert_eq!(bit(S::and(p, q)), x < y && x == y);
                assert_eq!(bit(S::and_not(S::finite(va), q)), x.is_finite() && x != y);
                assert!(same(
                    S::store(S::select(p, va, vb))[e],
                    if x < y { x } else { y }
                ));
            }
        }
        for bits in 0..16 {
            assert_eq!(S::bits(S::from_bits(bits)), bits);
        }
        let rows: [[f64; 4]; 4] =
            std::array::from_fn(|e| std::array::from_fn(|c| (10 * e + c) as f64));
        let t = S::transpose(rows.map(|r| S::load(&r))).map(S::store);
        for (c, t) in t.iter().enumerate() {
            for (e, t) in t.iter().enumerate() {
                assert_eq!(*t, rows[e][c]);
            }
        }
    }

    #[test]
    fn lane_operations_are_the_scalar_ones() {
        on_every_unit!(check);
    }
}
