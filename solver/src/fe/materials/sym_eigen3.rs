//! Eigen-decomposition of a symmetric 3×3 matrix, specialised for the materials'
//! principal stretches (b = F Fᵀ at every evaluation of an Ogden solid).
//!
//! **Method: cyclic Jacobi rotations** on fixed-size arrays (Rutishauser's stable
//! form of the rotation). Why not the closed-form (Cardano / trigonometric)
//! eigenvalues: b is within 10⁻³ of the identity nearly everywhere in the arm at
//! small strain, and exactly I at rest, i.e. its eigenvalues are (nearly) repeated;
//! there the closed form loses about half the digits of the eigenvalue *differences*
//! and the eigenvectors built from cross products are ill-conditioned, so it would
//! need a fallback on most calls anyway. Jacobi is accurate to round-off relative to
//! ‖A‖ whatever the spacing, needs no special case for repeated eigenvalues (A = I
//! exactly: no rotation, Q = I) and converges quadratically: near I the off-diagonal
//! is gone after one or two sweeps of three rotations. Compared with nalgebra's
//! general `SymmetricEigen` (Householder tridiagonalisation + implicit QR on
//! heap-free but generic storage) it is several times faster for 3×3.
//!
//! The result is `A = Q diag(λ) Qᵀ` with Q orthonormal (columns the eigenvectors);
//! the eigenvalues are *not* sorted (the isotropic functions the materials build from
//! them do not need an order).

use nalgebra::Matrix3;

/// At most this many sweeps (each: three rotations); a symmetric 3×3 converges in
/// ≤ 6 from any start, so this only bounds a non-finite input.
const MAX_SWEEPS: usize = 32;

/// Eigenvalues `λ` and orthonormal eigenvectors (the columns of `Q`, column i for
/// λ_i) of the symmetric part of `a` (only the upper triangle is read):
/// `A = Q diag(λ) Qᵀ`. Non-finite input gives non-finite output (no panic).
pub fn sym_eigen3(a: &Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    if !a.iter().all(|x| x.is_finite()) {
        return ([f64::NAN; 3], Matrix3::from_element(f64::NAN));
    }
    let mut m = [
        [a[(0, 0)], a[(0, 1)], a[(0, 2)]],
        [a[(0, 1)], a[(1, 1)], a[(1, 2)]],
        [a[(0, 2)], a[(1, 2)], a[(2, 2)]],
    ];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..MAX_SWEEPS {
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        let diag = m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2];
        // Converged when the off-diagonal is below round-off of ‖A‖ (ε² ≈ 5e-32).
        if off <= 1e-36 * (diag + 2.0 * off) {
            break;
        }
        rotate(&mut m, &mut v, 0, 1, 2);
        rotate(&mut m, &mut v, 0, 2, 1);
        rotate(&mut m, &mut v, 1, 2, 0);
    }
    let q = Matrix3::new(
        v[0][0], v[0][1], v[0][2], v[1][0], v[1][1], v[1][2], v[2][0], v[2][1], v[2][2],
    );
    ([m[0][0], m[1][1], m[2][2]], q)
}

/// One Jacobi rotation in the (p, q) plane (r the third index) that zeroes m[p][q];
/// accumulates it into the columns p, q of `v`.
#[inline(always)]
fn rotate(m: &mut [[f64; 3]; 3], v: &mut [[f64; 3]; 3], p: usize, q: usize, r: usize) {
    let apq = m[p][q];
    if apq == 0.0 {
        return;
    }
    let theta = (m[q][q] - m[p][p]) / (2.0 * apq);
    // t = tan φ, the smaller root of t² + 2θt − 1 = 0; for huge θ, t ≈ 1/(2θ)
    // (θ² would overflow).
    let t = if theta.abs() < 1e150 {
        let t = 1.0 / (theta.abs() + (theta * theta + 1.0).sqrt());
        if theta < 0.0 {
            -t
        } else {
            t
        }
    } else {
        0.5 / theta
    };
    let c = 1.0 / (t * t + 1.0).sqrt();
    let s = t * c;
    let tau = s / (1.0 + c);
    m[p][p] -= t * apq;
    m[q][q] += t * apq;
    m[p][q] = 0.0;
    m[q][p] = 0.0;
    let (arp, arq) = (m[r][p], m[r][q]);
    let new_rp = arp - s * (arq + tau * arp);
    let new_rq = arq + s * (arp - tau * arq);
    m[r][p] = new_rp;
    m[p][r] = new_rp;
    m[r][q] = new_rq;
    m[q][r] = new_rq;
    for row in v.iter_mut() {
        let (vp, vq) = (row[p], row[q]);
        row[p] = vp - s * (vq + tau * vp);
        row[q] = vq + s * (vp - tau * vq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, SymmetricEigen, Unit, Vector3};

    /// A seeded xorshift in [−1, 1): the tests are reproducible without a crate.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        fn symmetric(&mut self, scale: f64) -> Matrix3<f64> {
            let m = Matrix3::from_fn(|_, _| self.next() * scale);
            (m + m.transpose()) * 0.5
        }
        fn rotation(&mut self) -> Matrix3<f64> {
            let axis = Unit::new_normalize(Vector3::new(self.next(), self.next(), self.next()));
            Rotation3::from_axis_angle(&axis, 3.0 * self.next()).into_inner()
        }
    }

    fn sorted(mut l: [f64; 3]) -> [f64; 3] {
        l.sort_by(|a, b| a.partial_cmp(b).unwrap());
        l
    }

    /// A = Q Λ Qᵀ to `tol` relative to ‖A‖ (absolute for A = 0), Q orthonormal to
    /// 1e-14, and the eigenvalues equal nalgebra's (sorted) to `tol` ‖A‖.
    fn check(a: &Matrix3<f64>, tol: f64) {
        let (l, q) = sym_eigen3(a);
        let scale = a.norm().max(f64::MIN_POSITIVE);
        let back = q * Matrix3::from_diagonal(&Vector3::from(l)) * q.transpose();
        assert!(
            (back - a).norm() <= tol * scale || (back - a).norm() == 0.0,
            "reconstruction {} of {a}",
            (back - a).norm() / scale
        );
        let ortho = (q.transpose() * q - Matrix3::identity()).norm();
        assert!(ortho < 1e-14, "QᵀQ − I = {ortho} for {a}");
        let reference = SymmetricEigen::new(*a).eigenvalues;
        let (ours, theirs) = (
            sorted(l),
            sorted([reference[0], reference[1], reference[2]]),
        );
        for (x, y) in ours.iter().zip(theirs) {
            assert!(
                (x - y).abs() <= tol * scale,
                "eigenvalues {ours:?} vs nalgebra {theirs:?} for {a}"
            );
        }
    }

    #[test]
    fn random_symmetric_matrices_are_decomposed_to_round_off() {
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        for k in 0..20_000 {
            // Scales from 1e-6 to 1e6: the test is relative.
            let scale = 10f64.powi(k % 13 - 6);
            check(&rng.symmetric(scale), 1e-12);
        }
    }

    #[test]
    fn repeated_and_triple_eigenvalues_in_any_frame() {
        let mut rng = Rng(7);
        for spectrum in [
            [2.0, 2.0, 5.0],
            [-1.0, 3.0, 3.0],
            [4.0, 4.0, 4.0],
            [1.0, 1.0, 1.0 + 1e-12],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0],
            [1e-300, 1.0, 1.0],
        ] {
            for _ in 0..500 {
                let r = rng.rotation();
                let a = r * Matrix3::from_diagonal(&Vector3::from(spectrum)) * r.transpose();
                check(&a, 1e-12);
                let (l, _) = sym_eigen3(&a);
                let norm = Vector3::from(spectrum).norm();
                for (x, y) in sorted(l).iter().zip(spectrum) {
                    assert!(
                        (x - y).abs() <= 1e-14 * norm.max(1.0),
                        "{l:?} vs {spectrum:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn diagonal_matrices_and_the_identity_are_exact() {
        let (l, q) = sym_eigen3(&Matrix3::identity());
        assert_eq!(l, [1.0; 3]);
        assert_eq!(q, Matrix3::identity());
        let d = Matrix3::from_diagonal(&Vector3::new(3.0, -1.0, 1e-8));
        let (l, q) = sym_eigen3(&d);
        assert_eq!(l, [3.0, -1.0, 1e-8]);
        assert_eq!(q, Matrix3::identity());
        let (l, q) = sym_eigen3(&Matrix3::zeros());
        assert_eq!(l, [0.0; 3]);
        assert_eq!(q, Matrix3::identity());
    }

    #[test]
    fn matrices_near_the_identity() {
        // b = F Fᵀ at small strain: I + 1e-9 perturbation (and 1e-15, 1e-5).
        let mut rng = Rng(99);
        for eps in [1e-15, 1e-12, 1e-9, 1e-5] {
            for _ in 0..2000 {
                let a = Matrix3::identity() + rng.symmetric(eps);
                check(&a, 1e-13);
                // The eigenvalue *differences* matter for the eigenvectors: the
                // perturbation's own eigenvalues, to round-off of ‖A‖.
                let (l, _) = sym_eigen3(&a);
                let p = SymmetricEigen::new(a - Matrix3::identity()).eigenvalues;
                let (ours, theirs) = (sorted(l.map(|x| x - 1.0)), sorted([p[0], p[1], p[2]]));
                for (x, y) in ours.iter().zip(theirs) {
                    assert!((x - y).abs() < 1e-15, "{ours:?} vs {theirs:?}");
                }
            }
        }
    }

    #[test]
    fn non_finite_input_does_not_hang_or_panic() {
        let mut a = Matrix3::identity();
        a[(0, 1)] = f64::NAN;
        a[(1, 0)] = f64::NAN;
        let (l, _) = sym_eigen3(&a);
        assert!(l.iter().any(|x| x.is_nan()));
        a[(0, 1)] = f64::INFINITY;
        let (l, _) = sym_eigen3(&a);
        assert!(l.iter().any(|x| x.is_nan()));
    }
}
