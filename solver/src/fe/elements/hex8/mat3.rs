//! The kernel's 3 × 3 algebra: F⁻ᵀ, the Newton steps of the polar iteration, the
//! frame products, F⁻ᵀ G F⁻¹, the moment projection. Small functions the compiler
//! inlines into the kernel (also into its AVX2 copy), on the vector unit's
//! registers ([`Sums::V`]) instead of nalgebra's generic operators and the stack.
//!
//! A vector is padded to four lanes, the fourth 0 (one AVX register), and a
//! matrix is three such columns, `m[j]` = column j: every operation on columns is
//! then the same operation on all four lanes. The padding lane stays 0 through
//! every operation here (0 · x and 0 ± 0, x finite). Every operation does the
//! arithmetic of the nalgebra operator it replaces in the same order (sums left
//! to right: (a₀b₀ + a₁b₁) + a₂b₂), so the results are the same bits (tested
//! below), and the portable and AVX2 builds agree (`sums.rs`).

use nalgebra::Matrix3;

use super::sums::Sums;

/// A padded 3-vector in memory: `[x, y, z, 0]`.
pub(super) type Vec3 = [f64; 4];

/// A 3 × 3 matrix as three padded columns on the vector unit.
pub(super) type Mat3<S> = [<S as super::lanes::Lanes>::V; 3];

/// A 3 × 3 matrix in memory by padded columns: `m[j][i]` = M_ij.
pub(super) type Columns = [Vec3; 3];

/// The zero vector.
pub(super) const ZERO: Vec3 = [0.0; 4];

/// A row of eight zeros: the padding lane's operand in the kernel's eight-node
/// sums, which then give a padded column.
pub(super) const ZERO8: [f64; 8] = [0.0; 8];

/// nalgebra's matrix by padded columns.
#[inline(always)]
pub(super) fn columns(m: &Matrix3<f64>) -> Columns {
    let c: [[f64; 3]; 3] = (*m).into();
    let pad = |c: [f64; 3]| [c[0], c[1], c[2], 0.0];
    [pad(c[0]), pad(c[1]), pad(c[2])]
}

/// Padded columns as nalgebra's matrix.
#[inline(always)]
pub(super) fn matrix(m: &Columns) -> Matrix3<f64> {
    Matrix3::from([
        [m[0][0], m[0][1], m[0][2]],
        [m[1][0], m[1][1], m[1][2]],
        [m[2][0], m[2][1], m[2][2]],
    ])
}

/// Padded columns into registers.
#[inline(always)]
pub(super) fn load<S: Sums>(m: &Columns) -> Mat3<S> {
    [S::load(&m[0]), S::load(&m[1]), S::load(&m[2])]
}

/// Registers into padded columns.
#[inline(always)]
pub(super) fn store<S: Sums>(m: &Mat3<S>) -> Columns {
    [S::store(m[0]), S::store(m[1]), S::store(m[2])]
}

/// a · b, as (a₀b₀ + a₁b₁) + a₂b₂.
#[inline(always)]
pub(super) fn dot<S: Sums>(a: S::V, b: S::V) -> f64 {
    S::sum3(S::mul(a, b))
}

/// a × b = a(y, z, x) ⊙ b(z, x, y) − a(z, x, y) ⊙ b(y, z, x), lane by lane.
#[inline(always)]
pub(super) fn cross<S: Sums>(a: S::V, b: S::V) -> S::V {
    S::sub(S::mul(S::yzx(a), S::zxy(b)), S::mul(S::zxy(a), S::yzx(b)))
}

/// A + B.
#[inline(always)]
pub(super) fn add<S: Sums>(a: &Mat3<S>, b: &Mat3<S>) -> Mat3<S> {
    [S::add(a[0], b[0]), S::add(a[1], b[1]), S::add(a[2], b[2])]
}

/// A − B.
#[inline(always)]
pub(super) fn sub<S: Sums>(a: &Mat3<S>, b: &Mat3<S>) -> Mat3<S> {
    [S::sub(a[0], b[0]), S::sub(a[1], b[1]), S::sub(a[2], b[2])]
}

/// s A.
#[inline(always)]
pub(super) fn scale<S: Sums>(a: &Mat3<S>, s: f64) -> Mat3<S> {
    let s = S::splat(s);
    [S::mul(a[0], s), S::mul(a[1], s), S::mul(a[2], s)]
}

/// A v = (v₀ (column 0) + v₁ (column 1)) + v₂ (column 2).
#[inline(always)]
pub(super) fn mul_vec<S: Sums>(a: &Mat3<S>, v: S::V) -> S::V {
    S::add(
        S::add(
            S::mul(a[0], S::broadcast::<0>(v)),
            S::mul(a[1], S::broadcast::<1>(v)),
        ),
        S::mul(a[2], S::broadcast::<2>(v)),
    )
}

/// A B, column by column.
#[inline(always)]
pub(super) fn mul<S: Sums>(a: &Mat3<S>, b: &Mat3<S>) -> Mat3<S> {
    [
        mul_vec::<S>(a, b[0]),
        mul_vec::<S>(a, b[1]),
        mul_vec::<S>(a, b[2]),
    ]
}

/// Aᵀ. (Aᵀ v by [`mul_vec`] is the columns' dot products with v, in the order
/// of [`dot`].)
#[inline(always)]
pub(super) fn transpose<S: Sums>(a: &Mat3<S>) -> Mat3<S> {
    S::transpose3(*a)
}

/// A : B = Σ_ij A_ij B_ij, summed column by column.
#[inline(always)]
pub(super) fn double_dot<S: Sums>(a: &Mat3<S>, b: &Mat3<S>) -> f64 {
    let p = [
        S::store(S::mul(a[0], b[0])),
        S::store(S::mul(a[1], b[1])),
        S::store(S::mul(a[2], b[2])),
    ];
    let mut s = 0.0;
    for p in p {
        s += p[0];
        s += p[1];
        s += p[2];
    }
    s
}

/// |A|² (Frobenius), the columns' squared norms summed.
#[inline(always)]
pub(super) fn norm_squared<S: Sums>(a: &Mat3<S>) -> f64 {
    dot::<S>(a[0], a[0]) + dot::<S>(a[1], a[1]) + dot::<S>(a[2], a[2])
}

/// X⁻ᵀ and det X from the columns: X⁻ᵀ = [c₁ × c₂, c₂ × c₀, c₀ × c₁] / det X
/// (each column of the cofactor matrix is the cross product of the other two
/// columns of X). None when det X = 0.
#[inline(always)]
pub(super) fn inverse_transpose<S: Sums>(x: &Mat3<S>) -> Option<(Mat3<S>, f64)> {
    let cofactors = [
        cross::<S>(x[1], x[2]),
        cross::<S>(x[2], x[0]),
        cross::<S>(x[0], x[1]),
    ];
    let det = dot::<S>(x[0], cofactors[0]);
    if det == 0.0 {
        return None;
    }
    Some((scale::<S>(&cofactors, 1.0 / det), det))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn sample(seed: f64) -> Columns {
        let mut m = [ZERO; 3];
        for (k, e) in m.iter_mut().flat_map(|c| c[..3].iter_mut()).enumerate() {
            *e = ((k as f64 + 1.0) * seed).sin() * 10f64.powi(k as i32 % 5 - 2);
        }
        m
    }

    fn vector(v: &Vec3) -> Vector3<f64> {
        Vector3::new(v[0], v[1], v[2])
    }

    fn bits(m: &Columns) -> [[u64; 4]; 3] {
        m.map(|c| c.map(f64::to_bits))
    }

    /// Every operation with the vector unit `S` against nalgebra's.
    fn check<S: Sums>() {
        // Independent value: nalgebra's operators on the same matrices; entries of
        // very different magnitudes so that another order of the sums would show.
        let (a, b) = (sample(0.7), sample(-1.3));
        let (ma, mb) = (matrix(&a), matrix(&b));
        let (ra, rb) = (load::<S>(&a), load::<S>(&b));
        let same = |x: Mat3<S>, y: Matrix3<f64>| {
            assert_eq!(bits(&store::<S>(&x)), bits(&columns(&y)));
        };
        let same_vec = |x: S::V, y: Vector3<f64>| {
            assert_eq!(
                S::store(x).map(f64::to_bits),
                [y.x, y.y, y.z, 0.0].map(f64::to_bits)
            );
        };
        same(mul::<S>(&ra, &rb), ma * mb);
        same(add::<S>(&ra, &rb), ma + mb);
        same(sub::<S>(&ra, &rb), ma - mb);
        same(scale::<S>(&ra, 0.3), ma * 0.3);
        same(transpose::<S>(&ra), ma.transpose());
        let (v, mv) = (ra[1], vector(&a[1]));
        same_vec(mul_vec::<S>(&ra, v), ma * mv);
        same_vec(mul_vec::<S>(&transpose::<S>(&ra), v), ma.tr_mul(&mv));
        same_vec(
            cross::<S>(ra[0], rb[2]),
            vector(&a[0]).cross(&vector(&b[2])),
        );
        assert_eq!(dot::<S>(ra[2], rb[1]), vector(&a[2]).dot(&vector(&b[1])));
        assert_eq!(double_dot::<S>(&ra, &rb), ma.dot(&mb));
        assert_eq!(norm_squared::<S>(&ra), ma.norm_squared());
        let (inv_t, det) = inverse_transpose::<S>(&ra).unwrap();
        let expected = ma.try_inverse().unwrap().transpose();
        assert!((matrix(&store::<S>(&inv_t)) - expected).norm() < 1e-12 * expected.norm());
        assert!((det - ma.determinant()).abs() < 1e-12 * det.abs());
        assert!(inverse_transpose::<S>(&load::<S>(&[ZERO; 3])).is_none());
    }

    #[test]
    fn the_array_algebra_is_nalgebras_to_the_bit() {
        super::super::lanes::on_every_unit!(check);
    }
}
