//! Rotation part of the polar decomposition F = R U, the hexahedron's co-rotated
//! frame for its hourglass stiffness (docs/solid-element.md §2.2).

use nalgebra::{Matrix3, Vector3};

/// Rotation part of the polar decomposition F = R U (F with det F > 0), by
/// Newton's iteration X ← ½ (X + X⁻ᵀ) (Higham), the first step scaled by
/// |det X|^(−1/3) when |det X − 1| > 0.1, so that large volume changes converge
/// as fast as small ones.
/// Quadratic convergence: 1 iteration for a pure rotation, 3–4 for strains of
/// a few %. Each iterate is equivariant (X → QX gives QX), so R(QF) = Q R(F)
/// holds to round-off whatever the number of iterations.
pub fn polar_rotation(f: &Matrix3<f64>) -> Matrix3<f64> {
    match inverse_transpose(f) {
        Some((inv_t, det)) => polar_rotation_with(f, &inv_t, det),
        None => *f,
    }
}

/// X⁻ᵀ and det X from the columns: X⁻ᵀ = [c₁ × c₂, c₂ × c₀, c₀ × c₁] / det X
/// (each column of the cofactor matrix is the cross product of the other two
/// columns of X). None when det X = 0. This is the whole cost of one Newton step
/// of [`polar_rotation`], hence written out rather than a general inverse.
#[inline(always)]
pub(super) fn inverse_transpose(x: &Matrix3<f64>) -> Option<(Matrix3<f64>, f64)> {
    let c0 = Vector3::new(x[(0, 0)], x[(1, 0)], x[(2, 0)]);
    let c1 = Vector3::new(x[(0, 1)], x[(1, 1)], x[(2, 1)]);
    let c2 = Vector3::new(x[(0, 2)], x[(1, 2)], x[(2, 2)]);
    let (a, b, c) = (c1.cross(&c2), c2.cross(&c0), c0.cross(&c1));
    let det = c0.dot(&a);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    Some((Matrix3::from_columns(&[a * inv, b * inv, c * inv]), det))
}

/// [`polar_rotation`] reusing F⁻ᵀ and det F that the caller already has.
#[inline(always)]
pub(super) fn polar_rotation_with(
    f: &Matrix3<f64>,
    f_inv_t: &Matrix3<f64>,
    det: f64,
) -> Matrix3<f64> {
    // Scaling only pays for large volume changes (cbrt is costly).
    let mut x = if (det - 1.0).abs() > 0.1 {
        let g = det.abs().cbrt().recip();
        (f * g + f_inv_t / g) * 0.5
    } else {
        (f + f_inv_t) * 0.5
    };
    // |ΔX| < 1e-8 ⇒ the new iterate is within ~1e-16 (quadratic convergence:
    // the error of ½(X + X⁻ᵀ) is about half the square of X's).
    if (x - f).norm_squared() < 1e-16 {
        return x;
    }
    for _ in 0..40 {
        let Some((inv_t, _)) = inverse_transpose(&x) else {
            break;
        };
        let next = (x + inv_t) * 0.5;
        let diff = (next - x).norm_squared();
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
    use nalgebra::Rotation3;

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
