//! Rotation part of the polar decomposition F = R U, the hexahedron's co-rotated
//! frame for its hourglass stiffness (docs/solid-element.md §2.2).

use nalgebra::Matrix3;

use super::mat3::{self, Mat3};
use super::sums::{Portable, Sums};

/// Rotation part of the polar decomposition F = R U (F with det F > 0), by
/// Newton's iteration X ← ½ (X + X⁻ᵀ) (Higham), the first step scaled by
/// |det X|^(−1/3) when |det X − 1| > 0.1, so that large volume changes converge
/// as fast as small ones.
/// Quadratic convergence: 1 iteration for a pure rotation, 3–4 for strains of
/// a few %. Each iterate is equivariant (X → QX gives QX), so R(QF) = Q R(F)
/// holds to round-off whatever the number of iterations.
pub fn polar_rotation(f: &Matrix3<f64>) -> Matrix3<f64> {
    match inverse_transpose(f) {
        Some((inv_t, det)) => {
            let (f, inv_t) = (mat3::columns(f), mat3::columns(&inv_t));
            let r = polar_rotation_with::<Portable>(
                &mat3::load::<Portable>(&f),
                &mat3::load::<Portable>(&inv_t),
                det,
            );
            mat3::matrix(&mat3::store::<Portable>(&r))
        }
        None => *f,
    }
}

/// X⁻ᵀ and det X ([`mat3::inverse_transpose`]), None when det X = 0. This is
/// the whole cost of one Newton step of [`polar_rotation`], hence written out
/// rather than a general inverse.
pub(super) fn inverse_transpose(x: &Matrix3<f64>) -> Option<(Matrix3<f64>, f64)> {
    let x = mat3::load::<Portable>(&mat3::columns(x));
    mat3::inverse_transpose::<Portable>(&x)
        .map(|(inv_t, det)| (mat3::matrix(&mat3::store::<Portable>(&inv_t)), det))
}

/// [`polar_rotation`] reusing F⁻ᵀ and det F that the caller already has.
#[inline(always)]
pub(super) fn polar_rotation_with<S: Sums>(f: &Mat3<S>, f_inv_t: &Mat3<S>, det: f64) -> Mat3<S> {
    // Scaling only pays for large volume changes (cbrt is costly).
    let mut x = if (det - 1.0).abs() > 0.1 {
        let g = det.abs().cbrt().recip();
        let (gv, half) = (S::splat(g), S::splat(0.5));
        let mut x = *f;
        for j in 0..3 {
            x[j] = S::mul(S::add(S::mul(f[j], gv), S::div(f_inv_t[j], gv)), half);
        }
        x
    } else {
        mat3::scale::<S>(&mat3::add::<S>(f, f_inv_t), 0.5)
    };
    // |ΔX| < 1e-8 ⇒ the new iterate is within ~1e-16 (quadratic convergence:
    // the error of ½(X + X⁻ᵀ) is about half the square of X's).
    if mat3::norm_squared::<S>(&mat3::sub::<S>(&x, f)) < 1e-16 {
        return x;
    }
    for _ in 0..40 {
        let Some((inv_t, _)) = mat3::inverse_transpose::<S>(&x) else {
            break;
        };
        let next = mat3::scale::<S>(&mat3::add::<S>(&x, &inv_t), 0.5);
        let diff = mat3::norm_squared::<S>(&mat3::sub::<S>(&next, &x));
        x = next;
        if diff < 1e-16 {
            break;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    #[test]
    fn inverse_transpose_is_nalgebra_s() {
        // Independent value: nalgebra's general inverse, transposed.
        let x = Matrix3::new(1.10, 0.20, -0.05, 0.03, 0.95, 0.15, -0.10, 0.07, 1.12);
        let (inv_t, det) = inverse_transpose(&x).unwrap();
        assert!((inv_t - x.try_inverse().unwrap().transpose()).norm() < 1e-15);
        assert!((det - x.determinant()).abs() < 1e-15);
        assert!(inverse_transpose(&Matrix3::zeros()).is_none());
    }

    #[test]
    fn polar_rotation_of_rotated_stretch_is_the_rotation() {
        // F = Q U with U symmetric positive definite: R = Q (independent: Q itself),
        // also for a large volume change (the scaled first step).
        let q = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.3, -1.0, 0.7)),
            1.1,
        );
        for s in [1.0, 1.5, 0.4] {
            let u = Matrix3::new(1.2, 0.1, -0.05, 0.1, 0.9, 0.2, -0.05, 0.2, 1.05) * s;
            let r = polar_rotation(&(q.matrix() * u));
            assert!((r - q.matrix()).norm() < 1e-14, "scale {s}");
        }
    }
}
