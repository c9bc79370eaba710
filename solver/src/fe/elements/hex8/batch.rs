//! The hexahedron's kernel for four elements at once, one element per lane of a
//! four-wide vector ([`Lanes`]): what the engine calls for each group of four
//! solids of the same law.
//!
//! **Why.** The one-element kernel (`Hex8::kernel`) runs long chains of
//! dependent operations — the polar iteration's Newton steps (a division each),
//! F⁻ᵀ, ln J, the stable step's square roots and divisions — and spends a
//! quarter of its lanes on padding and its shuffles on the 3 × 3 algebra and the
//! eight-node sums. Four elements' chains are independent: with every scalar of
//! the kernel a vector across four elements, one chain does the work of four,
//! every lane is useful and no operation needs a shuffle. Measured with AVX2:
//! 1 343 instead of 1 980 instructions per element, 100 instead of 154–169 ns
//! (docs/benchmarks.md). The baseline copy (SSE2, two registers per lane
//! vector) is slower than the one-element kernel: [`batch_pays`] tells.
//!
//! **Same bits as the one-element kernel.** Every scalar of `Hex8::kernel` is
//! computed here, lane by lane, by the same IEEE operations in the same order
//! (the comments name the scalar kernel's function each line mirrors); nothing
//! fuses a multiply and an add. The parts that are not lane arithmetic are done
//! per lane by the same scalar code: the law (`SolidLaw::stress`, with its `ln`),
//! the cube root of the polar iteration's scaled first step. The polar iteration
//! runs until every lane has converged; a converged lane keeps its iterate, so
//! each lane stops where the scalar iteration would. Checked in `tests` below on
//! seeded random elements: every output bit equal.
//!
//! **Errors.** A lane whose element is not finite, has det F = 0 or an inverted
//! corner is evaluated again by the one-element kernel, which reports the error
//! exactly as before (the value and the variant); the other lanes are unaffected.

// Index loops, not iterator adaptors: each line stays next to the scalar
// kernel's it mirrors, and nothing is handed to a library function that might not
// be inlined into the AVX2 copy.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Vector3};

use super::hourglass::FAMILIES;
use super::lanes::Lanes;
use super::{
    Hex8, Hex8Error, Hex8Forces, Hex8Scalars, HourglassControl, Nodal, BULK_VISCOSITY_LINEAR,
    BULK_VISCOSITY_QUADRATIC, CORNER_EDGES, FACES,
};
use crate::fe::materials::SolidLaw;

/// Elements per batch.
pub const LANES: usize = 4;

/// Four elements' nodal vectors lane by lane: `n[k][i][e]` is component k of
/// node i of element e (the [`Nodal`] of each element, interleaved).
pub type NodalLanes = [[[f64; LANES]; 8]; 3];

/// Element e's [`Nodal`] out of [`NodalLanes`].
pub fn lane(n: &NodalLanes, e: usize) -> Nodal {
    let mut r = [[0.0; 8]; 3];
    for k in 0..3 {
        for i in 0..8 {
            r[k][i] = n[k][i][e];
        }
    }
    r
}

/// Four [`Nodal`]s as [`NodalLanes`].
pub fn interleave(n: [&Nodal; LANES]) -> NodalLanes {
    let mut r = [[[0.0; LANES]; 8]; 3];
    for k in 0..3 {
        for i in 0..8 {
            for e in 0..LANES {
                r[k][i][e] = n[e][k][i];
            }
        }
    }
    r
}

/// `body` once for each constant: the tables the kernel's loops index (corner
/// edges, faces, hourglass families) then fold into fixed offsets instead of
/// loads and index arithmetic in a loop.
macro_rules! unroll {
    ($c:ident in [$($n:literal),*] $body:block) => {
        $({
            const $c: usize = $n;
            $body
        })*
    };
}

type V<S> = <S as Lanes>::V;
type M<S> = <S as Lanes>::M;
/// Eight nodal vectors ([`Nodal`]), one lane per element.
type NodalV<S> = [[V<S>; 8]; 3];
/// A 3-vector, one lane per element.
type Vec3<S> = [V<S>; 3];
/// A 3 × 3 matrix by columns: `m[j][i]` = M_ij.
type Mat3<S> = [Vec3<S>; 3];

/// Where [`Hex8::evaluate4`] takes the four elements' nodal positions and
/// velocities from.
#[derive(Clone, Copy, Debug)]
pub enum Nodes4<'a> {
    /// Already interleaved.
    Lanes {
        x: &'a NodalLanes,
        v: &'a NodalLanes,
    },
    /// The model's nodal vectors `x`, `v` and each element's node numbers: the
    /// kernel gathers them straight into its lanes. (Written into a
    /// [`NodalLanes`] one value at a time and read back four at a time, they
    /// would wait for the stores: a processor forwards a load from one store,
    /// not from four.)
    Gather {
        nodes: [&'a [usize; 8]; LANES],
        x: &'a [Vector3<f64>],
        v: &'a [Vector3<f64>],
    },
}

impl Nodes4<'_> {
    /// Positions and velocities as lanes.
    #[inline(always)]
    fn lanes<S: Lanes>(&self) -> (NodalV<S>, NodalV<S>) {
        let zero = S::splat(0.0);
        let (mut xl, mut vl) = ([[zero; 8]; 3], [[zero; 8]; 3]);
        match *self {
            Nodes4::Lanes { x, v } => {
                for k in 0..3 {
                    for i in 0..8 {
                        xl[k][i] = S::load(&x[k][i]);
                        vl[k][i] = S::load(&v[k][i]);
                    }
                }
            }
            Nodes4::Gather { nodes, x, v } => {
                for i in 0..8 {
                    for (all, l) in [(x, &mut xl), (v, &mut vl)] {
                        let p = [
                            &all[nodes[0][i]],
                            &all[nodes[1][i]],
                            &all[nodes[2][i]],
                            &all[nodes[3][i]],
                        ];
                        l[0][i] = scalar::<S>([p[0].x, p[1].x, p[2].x, p[3].x]);
                        l[1][i] = scalar::<S>([p[0].y, p[1].y, p[2].y, p[3].y]);
                        l[2][i] = scalar::<S>([p[0].z, p[1].z, p[2].z, p[3].z]);
                    }
                }
            }
        }
        (xl, vl)
    }

    /// Element e's positions and velocities.
    fn element(&self, e: usize) -> (Nodal, Nodal) {
        match *self {
            Nodes4::Lanes { x, v } => (lane(x, e), lane(v, e)),
            Nodes4::Gather { nodes, x, v } => {
                let mut n = ([[0.0; 8]; 3], [[0.0; 8]; 3]);
                for (i, &k) in nodes[e].iter().enumerate() {
                    for c in 0..3 {
                        n.0[c][i] = x[k][c];
                        n.1[c][i] = v[k][c];
                    }
                }
                n
            }
        }
    }
}

/// What [`Hex8::evaluate4`] returns: each element's error, if any.
pub type Errors4 = [Result<(), Hex8Error>; LANES];

impl Hex8 {
    /// [`Self::evaluate`] for four elements at once (`hexes[e]` with nodes
    /// `x[·][·][e]`, velocities `v[·][·][e]`, its law and hourglass control,
    /// writing its forces into `forces[e]` and the rest into `out[e]`; the
    /// error, if any, in its lane of the result, `forces[e]` and `out[e]` then
    /// unspecified): the same results to the bit, with AVX2 in about 60 % of the
    /// time of four `evaluate` calls (module docs; [`batch_pays`]). Any law: it is
    /// called per element, as by `evaluate`. No heap allocation.
    ///
    /// Compiled up to three times (`KernelCopy`), the fastest copy the
    /// processor can run chosen at run time; all give the same bits.
    #[inline]
    pub fn evaluate4<L: SolidLaw>(
        hexes: [&Hex8; LANES],
        nodes: Nodes4<'_>,
        laws: [&mut L; LANES],
        hg: [&HourglassControl; LANES],
        forces: [&mut Hex8Forces; LANES],
        out: [&mut Hex8Scalars; LANES],
    ) -> Errors4 {
        KernelCopy::fastest().evaluate4(hexes, nodes, laws, hg, forces, out)
    }
}

/// A copy of the batch kernel, by the instructions it is compiled for. Only
/// `KernelCopy::available` and [`KernelCopy::fastest`] make one, so a copy in
/// hand is one the processor can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct KernelCopy(Isa);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    /// The target's baseline (SSE2 on x86-64: a lane vector is two registers).
    Baseline,
    /// AVX2: a lane vector is one of 16 registers. No FMA, which would change
    /// the bits.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// The same AVX2 operations with AVX-512VL, whose encoding gives them 32
    /// registers: the kernel keeps some 70 lane vectors live and spills fewer
    /// (measured: about 10 % faster per element, docs/benchmarks.md). Only
    /// built where the compiler accepts AVX-512 target features (Rust ≥ 1.89,
    /// `build.rs`).
    #[cfg(all(target_arch = "x86_64", avx512_kernels))]
    Avx512,
}

impl KernelCopy {
    /// Every copy this processor can run, the baseline first (the tests run
    /// each).
    #[cfg(test)]
    pub(super) fn available() -> Vec<KernelCopy> {
        let mut copies = vec![KernelCopy(Isa::Baseline)];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            copies.push(KernelCopy(Isa::Avx2));
        }
        #[cfg(all(target_arch = "x86_64", avx512_kernels))]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            copies.push(KernelCopy(Isa::Avx512));
        }
        copies
    }

    /// The fastest copy this processor can run (the feature tests are cached by
    /// the standard library: a load and a bit test each).
    #[inline]
    pub(super) fn fastest() -> KernelCopy {
        #[cfg(all(target_arch = "x86_64", avx512_kernels))]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            return KernelCopy(Isa::Avx512);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return KernelCopy(Isa::Avx2);
        }
        KernelCopy(Isa::Baseline)
    }

    /// [`Hex8::evaluate4`] by this copy.
    #[inline]
    pub(super) fn evaluate4<L: SolidLaw>(
        self,
        hexes: [&Hex8; LANES],
        nodes: Nodes4<'_>,
        laws: [&mut L; LANES],
        hg: [&HourglassControl; LANES],
        forces: [&mut Hex8Forces; LANES],
        out: [&mut Hex8Scalars; LANES],
    ) -> Errors4 {
        match self.0 {
            Isa::Baseline => {
                kernel4::<L, super::lanes::Portable>(hexes, nodes, laws, hg, forces, out)
            }
            // SAFETY: a `KernelCopy` of this ISA exists only where the processor
            // has it (`available`, `fastest`).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { evaluate4_avx2(hexes, nodes, laws, hg, forces, out) },
            #[cfg(all(target_arch = "x86_64", avx512_kernels))]
            Isa::Avx512 => unsafe { evaluate4_avx512(hexes, nodes, laws, hg, forces, out) },
        }
    }
}

impl Hex8 {
    /// Asks the processor to bring what an evaluation reads of the element into
    /// the cache (its per-step data, not the reference nodes); no effect on any
    /// result. For a caller that knows which elements come next.
    #[inline]
    pub fn prefetch(&self) {
        // The per-step fields come first (`repr(C)`), `gradient_gram` last.
        const PER_STEP: usize =
            std::mem::offset_of!(Hex8, gradient_gram) + std::mem::size_of::<super::Columns>();
        prefetch_bytes(self as *const Hex8 as usize, PER_STEP);
    }
}

/// Asks the processor to bring `value`'s cache lines into the cache (a hint:
/// nothing is read, nothing can fault).
#[inline]
pub fn prefetch<T>(value: &T) {
    prefetch_bytes(value as *const T as usize, std::mem::size_of::<T>());
}

/// [`prefetch`] of the `len` bytes from address `start`.
#[inline]
fn prefetch_bytes(start: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        let end = start + len;
        let mut line = start & !63;
        while line < end {
            // SAFETY: a prefetch has no effect on memory or on the program's
            // state, whatever the address.
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    line as *const i8,
                )
            };
            line += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (start, len);
}

/// Whether [`Hex8::evaluate4`] is faster here than four [`Hex8::evaluate`]
/// calls: with AVX2 (a lane vector is one register) it takes about half their
/// time; the baseline copy (SSE2: two registers per lane vector, twice the
/// spills) was measured 1.5 times slower than the one-element kernel, so a caller
/// should evaluate one element at a time there. The results are the same bits
/// either way.
#[inline]
pub fn batch_pays() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `$name`: [`kernel4`] on the lanes `$lanes` compiled with the target
/// features `$features` (the copies differ in nothing else).
macro_rules! kernel4_compiled_for {
    ($(#[$attr:meta])* $name:ident, $features:literal, $lanes:ty) => {
        $(#[$attr])*
        #[target_feature(enable = $features)]
        unsafe fn $name<L: SolidLaw>(
            hexes: [&Hex8; LANES],
            nodes: Nodes4<'_>,
            laws: [&mut L; LANES],
            hg: [&HourglassControl; LANES],
            forces: [&mut Hex8Forces; LANES],
            out: [&mut Hex8Scalars; LANES],
        ) -> Errors4 {
            kernel4::<L, $lanes>(hexes, nodes, laws, hg, forces, out)
        }
    };
}

kernel4_compiled_for!(
    /// [`kernel4`] compiled for AVX2 (without FMA, which would change the bits).
    #[cfg(target_arch = "x86_64")]
    evaluate4_avx2,
    "avx2",
    super::lanes::Avx2
);

kernel4_compiled_for!(
    /// [`kernel4`] on the AVX2 lanes compiled with AVX-512VL ([`Isa::Avx512`]).
    #[cfg(all(target_arch = "x86_64", avx512_kernels))]
    evaluate4_avx512,
    "avx2,avx512f,avx512vl",
    super::lanes::Avx2
);

/// Eight values per element (a row of [`Nodal`]) as eight lane vectors: two
/// 4 × 4 transposes.
#[inline(always)]
fn rows8<S: Lanes>(r: [&[f64; 8]; LANES]) -> [V<S>; 8] {
    let [a, b, c, d] = S::transpose([
        S::load(r[0].first_chunk().unwrap()),
        S::load(r[1].first_chunk().unwrap()),
        S::load(r[2].first_chunk().unwrap()),
        S::load(r[3].first_chunk().unwrap()),
    ]);
    let [e, f, g, h] = S::transpose([
        S::load(r[0].last_chunk().unwrap()),
        S::load(r[1].last_chunk().unwrap()),
        S::load(r[2].last_chunk().unwrap()),
        S::load(r[3].last_chunk().unwrap()),
    ]);
    [a, b, c, d, e, f, g, h]
}

/// A padded column `[x, y, z, 0]` per element as three lane vectors.
#[inline(always)]
fn column<S: Lanes>(c: [&[f64; 4]; LANES]) -> Vec3<S> {
    let [x, y, z, _] = S::transpose([S::load(c[0]), S::load(c[1]), S::load(c[2]), S::load(c[3])]);
    [x, y, z]
}

/// The same 3 × 3 matrix (three padded columns) of four elements, column by column.
/// Written out rather than with `array::map`: its closure is not inlined into the
/// AVX2 copy of the kernel, so it would be compiled without AVX and call every
/// intrinsic out of line (measured: a quarter of the kernel's time).
#[inline(always)]
fn columns<S: Lanes>(m: [&super::Columns; LANES]) -> [Vec3<S>; 3] {
    let [a, b, c, d] = m;
    [
        column::<S>([&a[0], &b[0], &c[0], &d[0]]),
        column::<S>([&a[1], &b[1], &c[1], &d[1]]),
        column::<S>([&a[2], &b[2], &c[2], &d[2]]),
    ]
}

/// a · m for the same 3 × 3 matrix m (three padded columns) of four elements,
/// column by column.
#[inline(always)]
fn mul_columns<S: Lanes>(a: &Mat3<S>, m: [&super::Columns; LANES]) -> Mat3<S> {
    let m = columns::<S>(m);
    [
        mul_vec::<S>(a, &m[0]),
        mul_vec::<S>(a, &m[1]),
        mul_vec::<S>(a, &m[2]),
    ]
}

/// One value per element as a lane vector.
#[inline(always)]
fn scalar<S: Lanes>(s: [f64; LANES]) -> V<S> {
    S::load(&s)
}

/// Eight lane vectors (a row of four elements' [`Nodal`]s) into each element's row.
#[inline(always)]
fn store_rows8<S: Lanes>(n: &[V<S>; 8], out: [&mut [f64; 8]; LANES]) {
    let lo = S::transpose([n[0], n[1], n[2], n[3]]);
    let hi = S::transpose([n[4], n[5], n[6], n[7]]);
    for (e, out) in out.into_iter().enumerate() {
        out[..4].copy_from_slice(&S::store(lo[e]));
        out[4..].copy_from_slice(&S::store(hi[e]));
    }
}

/// `super::dot8`: products, lanes four apart, then (s₀ + s₂) + (s₁ + s₃).
#[inline(always)]
fn dot8<S: Lanes>(a: &[V<S>; 8], b: &[V<S>; 8]) -> V<S> {
    let mut s = [S::splat(0.0); 4];
    for i in 0..4 {
        s[i] = S::add(S::mul(a[i], b[i]), S::mul(a[i + 4], b[i + 4]));
    }
    S::add(S::add(s[0], s[2]), S::add(s[1], s[3]))
}

/// `super::sum8`.
#[inline(always)]
fn sum8<S: Lanes>(p: &[V<S>; 8]) -> V<S> {
    let mut s = [S::splat(0.0); 4];
    for i in 0..4 {
        s[i] = S::add(p[i], p[i + 4]);
    }
    S::add(S::add(s[0], s[2]), S::add(s[1], s[3]))
}

/// `mat3::dot`: (a₀b₀ + a₁b₁) + a₂b₂.
#[inline(always)]
fn dot3<S: Lanes>(a: &Vec3<S>, b: &Vec3<S>) -> V<S> {
    S::add(
        S::add(S::mul(a[0], b[0]), S::mul(a[1], b[1])),
        S::mul(a[2], b[2]),
    )
}

/// `mat3::cross`.
#[inline(always)]
fn cross<S: Lanes>(a: &Vec3<S>, b: &Vec3<S>) -> Vec3<S> {
    [
        S::sub(S::mul(a[1], b[2]), S::mul(a[2], b[1])),
        S::sub(S::mul(a[2], b[0]), S::mul(a[0], b[2])),
        S::sub(S::mul(a[0], b[1]), S::mul(a[1], b[0])),
    ]
}

/// `mat3::mul_vec`: (v₀ (column 0) + v₁ (column 1)) + v₂ (column 2).
#[inline(always)]
fn mul_vec<S: Lanes>(a: &Mat3<S>, v: &Vec3<S>) -> Vec3<S> {
    let mut r = [S::splat(0.0); 3];
    for i in 0..3 {
        r[i] = S::add(
            S::add(S::mul(a[0][i], v[0]), S::mul(a[1][i], v[1])),
            S::mul(a[2][i], v[2]),
        );
    }
    r
}

/// `mat3::norm_squared`: the columns' `dot3` with themselves, summed in order.
#[inline(always)]
fn norm_squared<S: Lanes>(a: &Mat3<S>) -> V<S> {
    S::add(
        S::add(dot3::<S>(&a[0], &a[0]), dot3::<S>(&a[1], &a[1])),
        dot3::<S>(&a[2], &a[2]),
    )
}

/// A − B.
#[inline(always)]
fn sub3<S: Lanes>(a: &Mat3<S>, b: &Mat3<S>) -> Mat3<S> {
    let mut r = *a;
    for j in 0..3 {
        for i in 0..3 {
            r[j][i] = S::sub(a[j][i], b[j][i]);
        }
    }
    r
}

/// (A + B) · ½, `mat3::scale(mat3::add(A, B), 0.5)`.
#[inline(always)]
fn half_sum<S: Lanes>(a: &Mat3<S>, b: &Mat3<S>) -> Mat3<S> {
    let half = S::splat(0.5);
    let mut r = *a;
    for j in 0..3 {
        for i in 0..3 {
            r[j][i] = S::mul(S::add(a[j][i], b[j][i]), half);
        }
    }
    r
}

/// `mat3::inverse_transpose` without its test: X⁻ᵀ (the cofactors × 1/det) and
/// det X; a lane with det X = 0 is the caller's to discard.
#[inline(always)]
fn inverse_transpose<S: Lanes>(x: &Mat3<S>) -> (Mat3<S>, V<S>) {
    let cofactors = [
        cross::<S>(&x[1], &x[2]),
        cross::<S>(&x[2], &x[0]),
        cross::<S>(&x[0], &x[1]),
    ];
    let det = dot3::<S>(&x[0], &cofactors[0]);
    let r = S::div(S::splat(1.0), det);
    let mut inv = cofactors;
    for j in 0..3 {
        for i in 0..3 {
            inv[j][i] = S::mul(cofactors[j][i], r);
        }
    }
    (inv, det)
}

/// `polar::polar_rotation_with` on the lanes in `active` (the others' result is
/// unspecified): every lane iterates until it has converged, then keeps its
/// iterate, so that it takes the scalar iteration's steps and no more.
#[inline(always)]
fn polar_rotation<S: Lanes>(f: &Mat3<S>, f_inv_t: &Mat3<S>, det: V<S>, active: M<S>) -> Mat3<S> {
    let mut x = half_sum::<S>(f, f_inv_t);
    // Large volume changes: the scaled first step, its cube root per lane.
    let scaled = S::and(
        active,
        S::gt(S::abs(S::sub(det, S::splat(1.0))), S::splat(0.1)),
    );
    let scaled_bits = S::bits(scaled);
    if scaled_bits != 0 {
        let d = S::store(det);
        let mut g = [1.0; LANES];
        for e in 0..LANES {
            if scaled_bits >> e & 1 != 0 {
                g[e] = d[e].abs().cbrt().recip();
            }
        }
        let (g, half) = (S::load(&g), S::splat(0.5));
        for j in 0..3 {
            for i in 0..3 {
                let s = S::mul(S::add(S::mul(f[j][i], g), S::div(f_inv_t[j][i], g)), half);
                x[j][i] = S::select(scaled, s, x[j][i]);
            }
        }
    }
    let tolerance = S::splat(1e-16);
    let mut active = S::and_not(
        active,
        S::lt(norm_squared::<S>(&sub3::<S>(&x, f)), tolerance),
    );
    for _ in 0..40 {
        if S::bits(active) == 0 {
            break;
        }
        let (inv_t, d) = inverse_transpose::<S>(&x);
        // det X = 0: the scalar iteration stops before this step.
        active = S::and_not(active, S::eq(d, S::splat(0.0)));
        let next = half_sum::<S>(&x, &inv_t);
        let diff = norm_squared::<S>(&sub3::<S>(&next, &x));
        for j in 0..3 {
            for i in 0..3 {
                x[j][i] = S::select(active, next[j][i], x[j][i]);
            }
        }
        active = S::and_not(active, S::lt(diff, tolerance));
    }
    x
}

/// Element e's lanes of a matrix as nalgebra's.
#[inline(always)]
fn matrix(m: &[[[f64; LANES]; 3]; 3], e: usize) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0][e], m[1][0][e], m[2][0][e], m[0][1][e], m[1][1][e], m[2][1][e], m[0][2][e],
        m[1][2][e], m[2][2][e],
    )
}

/// A matrix's lanes in memory.
#[inline(always)]
fn store3<S: Lanes>(m: &Mat3<S>) -> [[[f64; LANES]; 3]; 3] {
    let mut r = [[[0.0; LANES]; 3]; 3];
    for j in 0..3 {
        for i in 0..3 {
            r[j][i] = S::store(m[j][i]);
        }
    }
    r
}

/// `super::nodal_product`: (A B̄_I)_k = (A_k0 B̄_0I + A_k1 B̄_1I) + A_k2 B̄_2I.
#[inline(always)]
fn nodal_product<S: Lanes>(a: &Mat3<S>, b: &[[V<S>; 8]; 3]) -> [[V<S>; 8]; 3] {
    let mut n = [[S::splat(0.0); 8]; 3];
    for k in 0..3 {
        let (a0, a1, a2) = (a[0][k], a[1][k], a[2][k]);
        for i in 0..8 {
            n[k][i] = S::add(
                S::add(S::mul(a0, b[0][i]), S::mul(a1, b[1][i])),
                S::mul(a2, b[2][i]),
            );
        }
    }
    n
}

/// Entry (row, col) of S = A (F⁻ᵀ)ᵀ: `mat3::mul_vec(A, row col of F⁻ᵀ)`'s lane `row`.
#[inline(always)]
fn gram_entry<S: Lanes>(a: &Mat3<S>, f_inv_t: &Mat3<S>, row: usize, col: usize) -> V<S> {
    S::add(
        S::add(
            S::mul(a[0][row], f_inv_t[0][col]),
            S::mul(a[1][row], f_inv_t[1][col]),
        ),
        S::mul(a[2][row], f_inv_t[2][col]),
    )
}

/// (|p| + |q|) + |r|.
#[inline(always)]
fn abs_sum<S: Lanes>(p: V<S>, q: V<S>, r: V<S>) -> V<S> {
    S::add(S::add(S::abs(p), S::abs(q)), S::abs(r))
}

/// The batch kernel (see the module docs and [`Hex8::evaluate4`]); each step is
/// the step of `Hex8::kernel` under the same number.
#[inline(always)]
fn kernel4<L: SolidLaw, S: Lanes>(
    hexes: [&Hex8; LANES],
    nodes: Nodes4<'_>,
    laws: [&mut L; LANES],
    hg: [&HourglassControl; LANES],
    mut forces: [&mut Hex8Forces; LANES],
    mut out: [&mut Hex8Scalars; LANES],
) -> Errors4 {
    let [h0, h1, h2, h3] = hexes;
    let zero = S::splat(0.0);
    let mut b = [[zero; 8]; 3];
    for j in 0..3 {
        b[j] = rows8::<S>([&h0.b[j], &h1.b[j], &h2.b[j], &h3.b[j]]);
    }
    let (xl, vl) = nodes.lanes::<S>();

    // 1. Kinematics at the centre: F_kj = Σ_I x_kI B̄_jI, Ḟ likewise.
    let mut f = [[zero; 3]; 3];
    let mut f_dot = [[zero; 3]; 3];
    let mut finite = S::eq(zero, zero);
    for j in 0..3 {
        for k in 0..3 {
            f[j][k] = dot8::<S>(&xl[k], &b[j]);
            f_dot[j][k] = dot8::<S>(&vl[k], &b[j]);
            finite = S::and(finite, S::and(S::finite(f[j][k]), S::finite(f_dot[j][k])));
        }
    }
    let (f_inv_t, j) = inverse_transpose::<S>(&f);
    let mut valid = S::and_not(finite, S::eq(j, zero));
    // The corner volume ratios: `corner_dets`, the smallest with J by `f64::min`.
    let inv_corner_det = rows8::<S>([
        &h0.inv_corner_det,
        &h1.inv_corner_det,
        &h2.inv_corner_det,
        &h3.inv_corner_det,
    ]);
    let mut worst = j;
    unroll!(C in [0, 1, 2, 3, 4, 5, 6, 7] {
        let c = C;
        let mut e = [[zero; 3]; 3];
        for (axis, e) in e.iter_mut().enumerate() {
            let (minus, plus) = CORNER_EDGES[axis][c];
            for (k, e) in e.iter_mut().enumerate() {
                *e = S::sub(xl[k][plus], xl[k][minus]);
            }
        }
        let [[ax, ay, az], [bx, by, bz], [cx, cy, cz]] = e;
        let d = S::add(
            S::add(
                S::mul(ax, S::sub(S::mul(by, cz), S::mul(bz, cy))),
                S::mul(ay, S::sub(S::mul(bz, cx), S::mul(bx, cz))),
            ),
            S::mul(az, S::sub(S::mul(bx, cy), S::mul(by, cx))),
        );
        worst = S::min(worst, S::mul(d, inv_corner_det[c]));
    });
    // `worst.is_nan() || worst <= 0.0` fails; such lanes go to the scalar kernel.
    valid = S::and(valid, S::gt(worst, zero));
    let valid_bits = S::bits(valid);

    // The co-rotated frame (longest chain; independent work below overlaps it).
    let mut on_bits = 0;
    for e in 0..LANES {
        on_bits |= ((hg[e].coefficient > 0.0) as u32) << e;
    }
    on_bits &= valid_bits;
    let rotation = if on_bits != 0 {
        polar_rotation::<S>(&f, &f_inv_t, j, S::from_bits(on_bits))
    } else {
        f
    };

    // 2. The material's stress P(F) and stored energy density, per element.
    let (f_mem, f_inv_t_mem, j_mem) = (store3::<S>(&f), store3::<S>(&f_inv_t), S::store(j));
    let moduli = [
        laws[0].moduli(),
        laws[1].moduli(),
        laws[2].moduli(),
        laws[3].moduli(),
    ];
    for e in 0..LANES {
        let o = &mut *out[e];
        o.deformation_gradient = matrix(&f_mem, e);
        o.volume_ratio = j_mem[e];
        (o.stress, o.energy_density) = if valid_bits >> e & 1 != 0 {
            laws[e].stress(&o.deformation_gradient, &matrix(&f_inv_t_mem, e), j_mem[e])
        } else {
            (Matrix3::zeros(), 0.0)
        };
    }
    // Lanes built from scalars in memory (not one wide load of values just
    // stored one by one, which the processor cannot forward from the stores).
    let [m0, m1, m2, m3] = &moduli;
    let density = scalar::<S>([m0.density, m1.density, m2.density, m3.density]);
    let mu = scalar::<S>([m0.mu, m1.mu, m2.mu, m3.mu]);
    let c = scalar::<S>([m0.wave_speed, m1.wave_speed, m2.wave_speed, m3.wave_speed]);
    let lambda_pos = scalar::<S>([
        m0.lambda.max(0.0),
        m1.lambda.max(0.0),
        m2.lambda.max(0.0),
        m3.lambda.max(0.0),
    ]);
    let young = scalar::<S>([m0.young, m1.young, m2.young, m3.young]);
    let poisson = scalar::<S>([m0.poisson, m1.poisson, m2.poisson, m3.poisson]);
    let volume = scalar::<S>([h0.volume, h1.volume, h2.volume, h3.volume]);

    // 3. Characteristic length V / A_max (the largest squared area, one root).
    let mut max_area_sq = zero;
    unroll!(F in [0, 1, 2, 3, 4, 5] {
        let face = FACES[F];
        let mut d1 = [zero; 3];
        let mut d2 = [zero; 3];
        for k in 0..3 {
            d1[k] = S::sub(xl[k][face[2]], xl[k][face[0]]);
            d2[k] = S::sub(xl[k][face[3]], xl[k][face[1]]);
        }
        let n = cross::<S>(&d1, &d2);
        let sq = S::add(
            S::add(S::mul(n[0], n[0]), S::mul(n[1], n[1])),
            S::mul(n[2], n[2]),
        );
        max_area_sq = S::max(max_area_sq, sq);
    });
    let max_area = S::mul(S::splat(0.5), S::sqrt(max_area_sq));
    let length = S::div(S::mul(j, volume), max_area);

    // 4. Bulk viscosity on compression; ε̇ = Ḟ : F⁻ᵀ summed from 0 column by column.
    let mut vol_rate = zero;
    for jj in 0..3 {
        for i in 0..3 {
            vol_rate = S::add(vol_rate, S::mul(f_dot[jj][i], f_inv_t[jj][i]));
        }
    }
    let compressing = S::and(valid, S::lt(vol_rate, zero));
    let compressing_bits = S::bits(compressing);
    let (q_pressure, viscous_reduction) = if compressing_bits != 0 {
        let q1sq = S::splat(BULK_VISCOSITY_QUADRATIC * BULK_VISCOSITY_QUADRATIC);
        let q2c = S::mul(S::splat(BULK_VISCOSITY_LINEAR), c);
        let q1l = S::mul(q1sq, length);
        let q = S::mul(
            S::mul(density, length),
            S::sub(
                S::mul(S::mul(q1l, vol_rate), vol_rate),
                S::mul(q2c, vol_rate),
            ),
        );
        let q_dt = S::add(q2c, S::mul(q1l, S::abs(vol_rate)));
        let root = S::sqrt(S::add(S::mul(q_dt, q_dt), S::mul(c, c)));
        let reduction = S::div(c, S::add(q_dt, root));
        (
            S::select(compressing, q, zero),
            S::select(compressing, reduction, S::splat(1.0)),
        )
    } else {
        (zero, S::splat(1.0))
    };
    let critical_dt = S::mul(S::div(length, c), viscous_reduction);
    // The element eigenvalue bound: S = F⁻ᵀ G F⁻¹, its upper triangle.
    let a = mul_columns::<S>(
        &f_inv_t,
        [
            &h0.gradient_gram,
            &h1.gradient_gram,
            &h2.gradient_gram,
            &h3.gradient_gram,
        ],
    );
    // Column q of S is A (row q of F⁻ᵀ); only rows ≤ q are needed.
    let s00 = gram_entry::<S>(&a, &f_inv_t, 0, 0);
    let s11 = gram_entry::<S>(&a, &f_inv_t, 1, 1);
    let s22 = gram_entry::<S>(&a, &f_inv_t, 2, 2);
    let s01 = gram_entry::<S>(&a, &f_inv_t, 0, 1);
    let s12 = gram_entry::<S>(&a, &f_inv_t, 1, 2);
    let s02 = gram_entry::<S>(&a, &f_inv_t, 0, 2);
    let row_max = S::max(
        S::max(abs_sum::<S>(s00, s01, s02), abs_sum::<S>(s01, s11, s12)),
        abs_sum::<S>(s02, s12, s22),
    );
    let omega_sq = S::div(
        S::mul(
            S::mul(j, volume),
            S::add(
                S::mul(lambda_pos, S::add(S::add(s00, s11), s22)),
                S::mul(S::mul(S::splat(2.0), mu), row_max),
            ),
        ),
        S::mul(
            density,
            scalar::<S>([
                h0.min_mass_per_density,
                h1.min_mass_per_density,
                h2.min_mass_per_density,
                h3.min_mass_per_density,
            ]),
        ),
    );
    let critical_dt_bound = S::mul(S::div(S::splat(2.0), S::sqrt(omega_sq)), viscous_reduction);

    // 5. f_I = V₀ P B̄_I (+ the viscous pressure's −q J V₀ F⁻ᵀ B̄_I).
    let mut pv = [[zero; 3]; 3];
    for jj in 0..3 {
        for i in 0..3 {
            let p = [
                out[0].stress[(i, jj)],
                out[1].stress[(i, jj)],
                out[2].stress[(i, jj)],
                out[3].stress[(i, jj)],
            ];
            pv[jj][i] = S::mul(scalar::<S>(p), volume);
        }
    }
    let stress = nodal_product::<S>(&pv, &b);
    for k in 0..3 {
        let [f0, f1, f2, f3] = &mut forces;
        store_rows8::<S>(
            &stress[k],
            [
                &mut f0.stress[k],
                &mut f1.stress[k],
                &mut f2.stress[k],
                &mut f3.stress[k],
            ],
        );
    }
    for (e, f) in forces.iter_mut().enumerate() {
        f.compressing = compressing_bits >> e & 1 != 0;
        if !f.compressing {
            f.bulk_viscosity = [[0.0; 8]; 3];
        }
    }
    if compressing_bits != 0 {
        let s = S::mul(S::mul(S::neg(q_pressure), j), volume);
        let mut pq = f_inv_t;
        for jj in 0..3 {
            for i in 0..3 {
                pq[jj][i] = S::mul(f_inv_t[jj][i], s);
            }
        }
        let bulk = nodal_product::<S>(&pq, &b);
        for k in 0..3 {
            let [f0, f1, f2, f3] = &mut forces;
            let mut rows = [[0.0; 8]; LANES];
            let [r0, r1, r2, r3] = &mut rows;
            store_rows8::<S>(&bulk[k], [r0, r1, r2, r3]);
            for (e, f) in [f0, f1, f2, f3].into_iter().enumerate() {
                if compressing_bits >> e & 1 != 0 {
                    f.bulk_viscosity[k] = rows[e];
                }
            }
        }
    }

    // 6. Hourglass: modal amplitudes in the co-rotated box frame.
    let mut hourglass_energy = [0.0; LANES];
    if on_bits != 0 {
        let frame = mul_columns::<S>(
            &rotation,
            [
                &h0.reference_axes,
                &h1.reference_axes,
                &h2.reference_axes,
                &h3.reference_axes,
            ],
        );
        let mut gamma = [[zero; 8]; 4];
        for a in 0..4 {
            gamma[a] = rows8::<S>([&h0.gamma[a], &h1.gamma[a], &h2.gamma[a], &h3.gamma[a]]);
        }
        let mut m = [[zero; 3]; 4];
        let mut q = [[zero; 3]; 4];
        for a in 0..4 {
            for k in 0..3 {
                m[a][k] = dot8::<S>(&xl[k], &gamma[a]);
            }
            // frameᵀ m: column i of the frame with m, in `dot3`'s order.
            for i in 0..3 {
                q[a][i] = dot3::<S>(&frame[i], &m[a]);
            }
        }
        let coefficient = scalar::<S>([
            hg[0].coefficient,
            hg[1].coefficient,
            hg[2].coefficient,
            hg[3].coefficient,
        ]);
        let mut inv_half = [zero; 3];
        for k in 0..3 {
            inv_half[k] = scalar::<S>([
                h0.inv_half_lengths[k],
                h1.inv_half_lengths[k],
                h2.inv_half_lengths[k],
                h3.inv_half_lengths[k],
            ]);
        }
        let (w, g_local) = hourglass_energy_and_gradient::<S>(
            &q,
            inv_half,
            [young, mu, poisson],
            S::mul(coefficient, volume),
        );
        let g = [
            mul_vec::<S>(&frame, &g_local[0]),
            mul_vec::<S>(&frame, &g_local[1]),
            mul_vec::<S>(&frame, &g_local[2]),
            mul_vec::<S>(&frame, &g_local[3]),
        ];
        let hourglass = nodal_forces::<S>(&xl, &gamma, &m, &g);
        let on = S::from_bits(on_bits);
        let w = S::store(S::select(on, w, zero));
        for k in 0..3 {
            let mut rows = [zero; 8];
            for i in 0..8 {
                rows[i] = S::select(on, hourglass[k][i], zero);
            }
            let [f0, f1, f2, f3] = &mut forces;
            store_rows8::<S>(
                &rows,
                [
                    &mut f0.hourglass[k],
                    &mut f1.hourglass[k],
                    &mut f2.hourglass[k],
                    &mut f3.hourglass[k],
                ],
            );
        }
        hourglass_energy = w;
    } else {
        for f in forces.iter_mut() {
            f.hourglass = [[0.0; 8]; 3];
        }
    }

    let (critical_dt, critical_dt_bound) = (S::store(critical_dt), S::store(critical_dt_bound));
    let mut errors = [Ok(()), Ok(()), Ok(()), Ok(())];
    for e in 0..LANES {
        if valid_bits >> e & 1 != 0 {
            let o = &mut *out[e];
            o.critical_dt = critical_dt[e];
            o.critical_dt_bound = critical_dt_bound[e];
            o.hourglass_energy = hourglass_energy[e];
        } else {
            // Not finite, det F = 0 or inverted: the one-element kernel names it.
            let (x, v) = nodes.element(e);
            let r = hexes[e].evaluate(&x, &v, &mut *laws[e], hg[e], &mut *forces[e]);
            errors[e] = r.map(|r| *out[e] = r);
        }
    }
    errors
}

/// `hourglass::hourglass_energy_and_gradient` on the lanes, the same operations
/// in the same order (sums from 0, as its `+=` from zero); `moduli` = E, μ, ν.
#[inline(always)]
fn hourglass_energy_and_gradient<S: Lanes>(
    q: &[Vec3<S>; 4],
    inv_half: [V<S>; 3],
    moduli: [V<S>; 3],
    scale: V<S>,
) -> (V<S>, [Vec3<S>; 4]) {
    let [a, b, c] = inv_half;
    let [e, mu, nu] = moduli;
    let e_bar = S::div(e, S::sub(S::splat(1.0), S::mul(nu, nu)));
    let third = S::splat(1.0 / 3.0);
    let ninth = S::splat(1.0 / 9.0);
    let zero = S::splat(0.0);
    let mut g = [[zero; 3]; 4];
    let mut w = zero;
    let factor = [a, b, c];
    let two_nu = S::mul(S::splat(2.0), nu);
    let third_e_bar = S::mul(third, e_bar);
    let third_mu = S::mul(third, mu);
    unroll!(F in [0, 1, 2] {
        let [n1, n2, s1, s2] = FAMILIES[F];
        let (k1, k2, k3, k4) = (factor[n1.2], factor[n2.2], factor[s1.2], factor[s2.2]);
        let e1 = S::mul(k1, q[n1.0][n1.1]);
        let e2 = S::mul(k2, q[n2.0][n2.1]);
        let gamma = S::add(S::mul(k3, q[s1.0][s1.1]), S::mul(k4, q[s2.0][s2.1]));
        // third · (Ē ((e₁e₁ + e₂e₂) + 2ν e₁ e₂) + μ γ γ)
        let normal = S::add(
            S::add(S::mul(e1, e1), S::mul(e2, e2)),
            S::mul(S::mul(two_nu, e1), e2),
        );
        let shear = S::mul(S::mul(mu, gamma), gamma);
        w = S::add(w, S::mul(third, S::add(S::mul(e_bar, normal), shear)));
        let g1 = S::mul(S::mul(third_e_bar, S::add(e1, S::mul(nu, e2))), k1);
        g[n1.0][n1.1] = S::add(g[n1.0][n1.1], g1);
        let g2 = S::mul(S::mul(third_e_bar, S::add(e2, S::mul(nu, e1))), k2);
        g[n2.0][n2.1] = S::add(g[n2.0][n2.1], g2);
        let shear_g = S::mul(third_mu, gamma);
        g[s1.0][s1.1] = S::add(g[s1.0][s1.1], S::mul(shear_g, k3));
        g[s2.0][s2.1] = S::add(g[s2.0][s2.1], S::mul(shear_g, k4));
    });
    // ξηζ mode: uncoupled, E on ε_ii, μ on its two shears per component.
    let (a2, b2, c2) = (S::mul(a, a), S::mul(b, b), S::mul(c, c));
    let k3 = [
        S::mul(ninth, S::add(S::mul(e, a2), S::mul(mu, S::add(b2, c2)))),
        S::mul(ninth, S::add(S::mul(e, b2), S::mul(mu, S::add(a2, c2)))),
        S::mul(ninth, S::add(S::mul(e, c2), S::mul(mu, S::add(a2, b2)))),
    ];
    for i in 0..3 {
        w = S::add(w, S::mul(S::mul(k3[i], q[3][i]), q[3][i]));
        g[3][i] = S::add(g[3][i], S::mul(k3[i], q[3][i]));
    }
    for g in g.iter_mut() {
        for g in g.iter_mut() {
            *g = S::mul(*g, scale);
        }
    }
    (S::mul(S::mul(S::splat(0.5), scale), w), g)
}

/// `hourglass::nodal_forces` on the lanes: f_I = Σ_α γ_αI g_α, made moment-free
/// about the nodal centroid (a lane whose nodes are on one line keeps its
/// moment, as there).
#[inline(always)]
fn nodal_forces<S: Lanes>(
    x: &[[V<S>; 8]; 3],
    gamma: &[[V<S>; 8]; 4],
    m: &[Vec3<S>; 4],
    g: &[Vec3<S>; 4],
) -> [[V<S>; 8]; 3] {
    let zero = S::splat(0.0);
    let mut f = [[zero; 8]; 3];
    for k in 0..3 {
        for i in 0..8 {
            f[k][i] = S::add(
                S::add(
                    S::add(S::mul(g[0][k], gamma[0][i]), S::mul(g[1][k], gamma[1][i])),
                    S::mul(g[2][k], gamma[2][i]),
                ),
                S::mul(g[3][k], gamma[3][i]),
            );
        }
    }
    let mut c = [[zero; 3]; 4];
    for a in 0..4 {
        c[a] = cross::<S>(&m[a], &g[a]);
    }
    let mut moment = [zero; 3];
    for k in 0..3 {
        moment[k] = S::add(S::add(S::add(c[0][k], c[1][k]), c[2][k]), c[3][k]);
    }
    let mut r = [[zero; 8]; 3];
    for k in 0..3 {
        // sum8 / 8 (÷ 8 and × 0.125 round the same real number: the same bits).
        let centroid = S::mul(sum8::<S>(&x[k]), S::splat(0.125));
        for i in 0..8 {
            r[k][i] = S::sub(x[k][i], centroid);
        }
    }
    let sxx = dot8::<S>(&r[0], &r[0]);
    let syy = dot8::<S>(&r[1], &r[1]);
    let szz = dot8::<S>(&r[2], &r[2]);
    let sxy = dot8::<S>(&r[0], &r[1]);
    let syz = dot8::<S>(&r[1], &r[2]);
    let szx = dot8::<S>(&r[2], &r[0]);
    let inertia = [
        [S::add(syy, szz), S::neg(sxy), S::neg(szx)],
        [S::neg(sxy), S::add(sxx, szz), S::neg(syz)],
        [S::neg(szx), S::neg(syz), S::add(sxx, syy)],
    ];
    let (inv_t, det) = inverse_transpose::<S>(&inertia);
    let project = S::and_not(S::eq(zero, zero), S::eq(det, zero));
    let [cx, cy, cz] = mul_vec::<S>(&inv_t, &moment);
    for i in 0..8 {
        let d = [
            S::sub(S::mul(cy, r[2][i]), S::mul(cz, r[1][i])),
            S::sub(S::mul(cz, r[0][i]), S::mul(cx, r[2][i])),
            S::sub(S::mul(cx, r[1][i]), S::mul(cy, r[0][i])),
        ];
        for k in 0..3 {
            f[k][i] = S::select(project, S::sub(f[k][i], d[k]), f[k][i]);
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::super::reference::equivalence::{bad_elements, case, rng, unit_cube};
    use super::super::to_nodal;
    use super::*;
    use crate::fe::materials::{NeoHookean, NeoHookeanLaw, OgdenProny, OgdenPronyStep};
    use nalgebra::Vector3;

    /// Every float of a result, as bits (`==` would not tell 0 from −0).
    fn result_bits(r: &Result<Hex8Scalars, Hex8Error>) -> Result<Vec<u64>, Hex8Error> {
        let s = r.as_ref().map_err(Clone::clone)?;
        Ok(scalar_bits(s))
    }

    /// A batch lane's result as [`result_bits`].
    fn lane_bits(r: &Result<(), Hex8Error>, s: &Hex8Scalars) -> Result<Vec<u64>, Hex8Error> {
        r.clone().map(|()| scalar_bits(s))
    }

    fn scalar_bits(s: &Hex8Scalars) -> Vec<u64> {
        let mut b = vec![
            s.critical_dt,
            s.critical_dt_bound,
            s.volume_ratio,
            s.hourglass_energy,
            s.energy_density,
        ];
        b.extend(s.stress.iter());
        b.extend(s.deformation_gradient.iter());
        b.into_iter().map(f64::to_bits).collect()
    }

    fn force_bits(f: &Hex8Forces) -> (Vec<u64>, bool) {
        let rows = f.stress.iter().chain(&f.hourglass).chain(&f.bulk_viscosity);
        (rows.flatten().map(|x| x.to_bits()).collect(), f.compressing)
    }

    /// Hourglass coefficients per lane: all on, halved, off, and mixed.
    const CONTROLS: [[f64; LANES]; 4] = [
        [1.0; LANES],
        [0.5; LANES],
        [0.0; LANES],
        [1.0, 0.0, 0.5, 1.0],
    ];

    /// Four seeded random elements (`reference::equivalence::case`: distorted,
    /// rotated, hourglassed, moving, every fourth with a large volume change, here
    /// in a different lane each group).
    fn group(
        u: &mut impl FnMut() -> f64,
        g: usize,
    ) -> ([Hex8; LANES], [Nodal; LANES], [Nodal; LANES]) {
        let cases: [_; LANES] = std::array::from_fn(|e| case(u, 4 * g + (e + g) % 4));
        (
            cases.map(|c| Hex8::new(&c.0).unwrap()),
            cases.map(|c| to_nodal(&c.1)),
            cases.map(|c| to_nodal(&c.2)),
        )
    }

    /// The batch (`evaluate4` by every copy the processor can run: the baseline,
    /// AVX2, AVX-512VL) against `Hex8::evaluate` per element: the same bits.
    fn check_neo_hookean(
        hexes: &[Hex8; LANES],
        xs: &[Nodal; LANES],
        vs: &[Nodal; LANES],
        laws: [NeoHookeanLaw; LANES],
        hg: [HourglassControl; LANES],
        what: &str,
    ) -> Errors4 {
        let (x4, v4) = (
            interleave([&xs[0], &xs[1], &xs[2], &xs[3]]),
            interleave([&vs[0], &vs[1], &vs[2], &vs[3]]),
        );
        let hexes_ref = [&hexes[0], &hexes[1], &hexes[2], &hexes[3]];
        let hg_ref = [&hg[0], &hg[1], &hg[2], &hg[3]];
        let expected: Vec<_> = (0..LANES)
            .map(|e| {
                let mut f = Hex8Forces::default();
                let r = hexes[e].evaluate(&xs[e], &vs[e], &mut laws[e].clone(), &hg[e], &mut f);
                (r, f)
            })
            .collect();
        // The same nodes as a model's nodal arrays, numbered out of order.
        let (mut all_x, mut all_v) = (vec![Vector3::zeros(); 32], vec![Vector3::zeros(); 32]);
        let numbers: [[usize; 8]; LANES] = std::array::from_fn(|e| {
            std::array::from_fn(|i| {
                let k = (8 * e + i) * 13 % 32;
                all_x[k] = Vector3::new(xs[e][0][i], xs[e][1][i], xs[e][2][i]);
                all_v[k] = Vector3::new(vs[e][0][i], vs[e][1][i], vs[e][2][i]);
                k
            })
        });
        let mut errors = None;
        let copies = KernelCopy::available();
        let runs = copies.iter().flat_map(|&c| [(c, false), (c, true)]);
        for (copy, gather) in runs {
            let nodes = if gather {
                Nodes4::Gather {
                    nodes: [&numbers[0], &numbers[1], &numbers[2], &numbers[3]],
                    x: &all_x,
                    v: &all_v,
                }
            } else {
                Nodes4::Lanes { x: &x4, v: &v4 }
            };
            let mut l = laws;
            let mut f = [Hex8Forces::default(); LANES];
            let mut s = [Hex8Scalars::default(); LANES];
            let [l0, l1, l2, l3] = &mut l;
            let [f0, f1, f2, f3] = &mut f;
            let [s0, s1, s2, s3] = &mut s;
            let (laws, forces, out) = ([l0, l1, l2, l3], [f0, f1, f2, f3], [s0, s1, s2, s3]);
            let r = copy.evaluate4(hexes_ref, nodes, laws, hg_ref, forces, out);
            for e in 0..LANES {
                let (er, ef) = &expected[e];
                assert_eq!(
                    lane_bits(&r[e], &s[e]),
                    result_bits(er),
                    "{what}, lane {e}, {copy:?}, gather {gather}"
                );
                if er.is_ok() {
                    assert_eq!(
                        force_bits(&f[e]),
                        force_bits(ef),
                        "{what}, lane {e}, {copy:?}, gather {gather}: forces"
                    );
                }
            }
            errors = Some(r);
        }
        errors.unwrap()
    }

    #[test]
    fn the_batch_gives_the_one_element_kernels_bits() {
        // Independent value: `Hex8::evaluate`, one element at a time (itself
        // tested against the kernel before the rewrites, `reference.rs`).
        // Neo-Hookean, two materials mixed across the lanes, hourglass on,
        // halved, off and mixed.
        let mut u = rng(0x6A09_E667_F3BC_C908);
        let materials = [
            NeoHookeanLaw::from(&NeoHookean {
                density: 2000.0,
                young: 1.8e10,
                poisson: 0.3,
            }),
            NeoHookeanLaw::from(&NeoHookean {
                density: 1100.0,
                young: 2.0e5,
                poisson: 0.45,
            }),
        ];
        let (mut compressing, mut lanes) = (0, 0);
        for g in 0..150 {
            let (hexes, xs, vs) = group(&mut u, g);
            for control in CONTROLS {
                let laws = std::array::from_fn(|e| materials[(g + e / 2) % 2]);
                let hg = control.map(|coefficient| HourglassControl { coefficient });
                let _ = check_neo_hookean(
                    &hexes,
                    &xs,
                    &vs,
                    laws,
                    hg,
                    &format!("group {g}, {control:?}"),
                );
            }
            for e in 0..LANES {
                let mut f = Hex8Forces::default();
                let hg = HourglassControl::default();
                hexes[e]
                    .evaluate(&xs[e], &vs[e], &mut materials[0].clone(), &hg, &mut f)
                    .unwrap();
                compressing += f.compressing as usize;
                lanes += 1;
            }
        }
        // Both branches of the bulk viscosity, in mixed batches.
        assert!(
            compressing > lanes / 5 && compressing < lanes * 4 / 5,
            "{compressing}"
        );
    }

    #[test]
    fn the_batch_gives_the_one_element_kernels_bits_for_ogden_prony() {
        // The flesh with Maxwell stresses in its state: results, the advanced
        // viscous states and the dissipated energies the same bits as one element
        // at a time.
        let mut u = rng(0xBB67_AE85_84CA_A73B);
        let mat = OgdenProny::viva_plus_flesh();
        let moduli = mat.element_moduli();
        let factors = mat.step_factors(1e-4);
        for g in 0..50 {
            let (hexes, xs, vs) = group(&mut u, g);
            let committed: [_; LANES] = std::array::from_fn(|e| {
                let mut state = mat.initial_state();
                for _ in 0..3 {
                    let mut law = OgdenPronyStep::new(&mat, moduli, &factors, &mut state);
                    let mut f = Hex8Forces::default();
                    hexes[e]
                        .evaluate(
                            &xs[e],
                            &vs[e],
                            &mut law,
                            &HourglassControl::default(),
                            &mut f,
                        )
                        .unwrap();
                }
                state
            });
            for control in CONTROLS {
                let hg = control.map(|coefficient| HourglassControl { coefficient });
                let mut states = committed.clone();
                let mut expected = Vec::new();
                for e in 0..LANES {
                    let mut law = OgdenPronyStep::new(&mat, moduli, &factors, &mut states[e]);
                    let mut f = Hex8Forces::default();
                    let r = hexes[e].evaluate(&xs[e], &vs[e], &mut law, &hg[e], &mut f);
                    expected.push((r, f, law.dissipated()));
                }
                let mut batch_states = committed.clone();
                let [s0, s1, s2, s3] = &mut batch_states;
                let mut laws =
                    [s0, s1, s2, s3].map(|s| OgdenPronyStep::new(&mat, moduli, &factors, s));
                let mut f = [Hex8Forces::default(); LANES];
                let mut s = [Hex8Scalars::default(); LANES];
                let [l0, l1, l2, l3] = &mut laws;
                let [f0, f1, f2, f3] = &mut f;
                let [o0, o1, o2, o3] = &mut s;
                let (x4, v4) = (
                    interleave([&xs[0], &xs[1], &xs[2], &xs[3]]),
                    interleave([&vs[0], &vs[1], &vs[2], &vs[3]]),
                );
                let r = Hex8::evaluate4(
                    [&hexes[0], &hexes[1], &hexes[2], &hexes[3]],
                    Nodes4::Lanes { x: &x4, v: &v4 },
                    [l0, l1, l2, l3],
                    [&hg[0], &hg[1], &hg[2], &hg[3]],
                    [f0, f1, f2, f3],
                    [o0, o1, o2, o3],
                );
                let dissipated = laws.map(|l| l.dissipated());
                for e in 0..LANES {
                    let what = format!("group {g}, {control:?}, lane {e}");
                    let (er, ef, ed) = &expected[e];
                    assert_eq!(lane_bits(&r[e], &s[e]), result_bits(er), "{what}");
                    assert_eq!(force_bits(&f[e]), force_bits(ef), "{what}: forces");
                    assert_eq!(dissipated[e].to_bits(), ed.to_bits(), "{what}: dissipated");
                }
                assert_eq!(batch_states, states, "group {g}: viscous states");
            }
        }
    }

    #[test]
    fn a_bad_element_in_a_batch_gets_the_one_element_kernels_error() {
        // Inverted at a corner, mirrored (J < 0), flattened (J = 0), NaN and
        // infinite nodes, each beside valid elements: the same error and value as
        // `Hex8::evaluate` for it, and the others' results unchanged.
        let law = NeoHookeanLaw::from(&NeoHookean {
            density: 1000.0,
            young: 1e6,
            poisson: 0.3,
        });
        let cube = unit_cube();
        let hex = Hex8::new(&cube).unwrap();
        let bad = bad_elements();
        let good = cube.map(|p| p * 1.01 + Vector3::new(0.01 * p.y, 0.0, -0.02 * p.x));
        let rest = to_nodal(&[Vector3::zeros(); 8]);
        let mut errors = 0;
        for (b, x) in bad.iter().enumerate() {
            for lane in 0..LANES {
                let xs: [Nodal; LANES] =
                    std::array::from_fn(|e| to_nodal(if e == lane { x } else { &good }));
                let hexes = [hex.clone(), hex.clone(), hex.clone(), hex.clone()];
                let hg = std::array::from_fn(|_| HourglassControl::default());
                let r = check_neo_hookean(
                    &hexes,
                    &xs,
                    &[rest; LANES],
                    [law; LANES],
                    hg,
                    &format!("bad {b}"),
                );
                for (e, r) in r.iter().enumerate() {
                    assert_eq!(r.is_err(), e == lane, "bad {b}, lane {e}");
                    errors += r.is_err() as usize;
                }
            }
        }
        assert_eq!(errors, bad.len() * LANES);
    }
}
