//! Divided differences of the exponential, the building block of the exact
//! segment update (`segment.rs`).
//!
//! The response at time δ of a cascade of first-order lags to a polynomial or
//! exponential input is the inverse Laplace transform of a product of simple
//! poles, and that is a divided difference: L⁻¹[Π 1/(s − p_i)](δ) =
//! f[p_0, …, p_n] with f(x) = e^{δx}. Written out with partial fractions this
//! divides by differences of time constants, which breaks down when two of them
//! coincide (T_f = T_naa is a legal parameter choice) or nearly do. Opitz'
//! theorem avoids that: for the lower bidiagonal matrix J with the nodes p_i on
//! the diagonal and ones below it, e^{δJ} holds every divided difference over
//! consecutive nodes, f[p_k, …, p_i] = (e^{δJ})_{ik}, repeated nodes included.
//! The matrix exponential is computed by scaling and squaring of a Taylor
//! series; the nodes here are ≤ 0, so every entry of e^{δJ} is positive and the
//! squarings add positive numbers (no cancellation).

/// e^{δJ} for the lower bidiagonal J with `nodes` on the diagonal and ones on the
/// subdiagonal: entry `[i][k]` (k ≤ i) is the divided difference of e^{δx} over
/// `nodes[k..=i]`; the upper triangle is zero.
///
/// `delta` ≥ 0 and the nodes finite (the callers pass −1/T for validated T > 0).
pub(crate) fn exp_divided_differences<const N: usize>(
    delta: f64,
    nodes: [f64; N],
) -> [[f64; N]; N] {
    let mut a = [[0.0; N]; N];
    for i in 0..N {
        a[i][i] = delta * nodes[i];
        if i > 0 {
            a[i][i - 1] = delta;
        }
    }
    // ∞-norm of δJ; scale it to ≤ 1/4, where 14 Taylor terms leave a remainder
    // below (1/4)^15/15! ≈ 8e-22 of the unit diagonal.
    let norm = (0..N)
        .map(|i| a[i].iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.25 {
        scale *= 0.5;
        squarings += 1;
    }
    for row in a.iter_mut() {
        for x in row.iter_mut() {
            *x *= scale;
        }
    }
    // Horner: X = I + A(I + A/2(I + … (I + A/K))), with the fewest terms whose
    // remainder (≤ ‖A‖^{K+1}/(K+1)!) is below 1e-20: K = 14 at ‖A‖ = 1/4, fewer for
    // the short pieces of a refinement.
    let scaled = norm * scale;
    let mut terms = 1;
    let mut remainder = scaled;
    while terms < 14 && remainder > 1e-20 {
        terms += 1;
        remainder *= scaled / terms as f64;
    }
    let mut x = identity::<N>();
    for k in (1..=terms).rev() {
        let mut ax = lower_product(&a, &x);
        let inv_k = 1.0 / k as f64;
        for (i, row) in ax.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v *= inv_k;
            }
            row[i] += 1.0;
        }
        x = ax;
    }
    for _ in 0..squarings {
        x = lower_product(&x, &x);
    }
    x
}

fn identity<const N: usize>() -> [[f64; N]; N] {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

/// Product of two lower-triangular matrices (the result is lower triangular).
fn lower_product<const N: usize>(a: &[[f64; N]; N], b: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..=i {
            let mut s = 0.0;
            for j in k..=i {
                s += a[i][j] * b[j][k];
            }
            c[i][k] = s;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
    }

    /// Distinct nodes: the textbook recursion f[x0..xn] = (f[x1..xn] − f[x0..xn−1])/(xn − x0),
    /// well conditioned for nodes this far apart.
    #[test]
    fn distinct_nodes_match_the_recursion() {
        let delta = 1e-3;
        let nodes = [-1.0 / 0.0044, -1.0 / 0.035, -1.0 / 0.005, 0.0];
        let m = exp_divided_differences(delta, nodes);
        let f = |x: f64| (delta * x).exp();
        fn dd(f: &dyn Fn(f64) -> f64, x: &[f64]) -> f64 {
            if x.len() == 1 {
                return f(x[0]);
            }
            (dd(f, &x[1..]) - dd(f, &x[..x.len() - 1])) / (x[x.len() - 1] - x[0])
        }
        for i in 0..4 {
            for k in 0..=i {
                let expected = dd(&f, &nodes[k..=i]);
                assert!(
                    close(m[i][k], expected, 1e-9),
                    "[{i}][{k}]: {} vs {expected}",
                    m[i][k]
                );
            }
            assert!(m[i][i + 1..].iter().all(|&x| x == 0.0), "upper triangle");
        }
    }

    /// Repeated nodes: f[x, x] = f'(x) = δe^{δx}, f[x, x, x] = δ²e^{δx}/2, and
    /// f[0, 0, 0, −μ] is the response of a lag 1/(s + μ) to t²/2 divided by μ:
    /// (δ²/2 − δ/μ + (1 − e^{−μδ})/μ²)/μ (closed form of the convolution).
    #[test]
    fn repeated_nodes_give_derivatives() {
        for &delta in &[1e-6, 1e-3, 0.5, 30.0] {
            let x = -1.0 / 0.005;
            let m = exp_divided_differences(delta, [x, x, x]);
            let e = (delta * x).exp();
            assert!(close(m[1][0], delta * e, 1e-12), "δ={delta}");
            assert!(close(m[2][0], delta * delta * e / 2.0, 1e-12), "δ={delta}");

            let mu = 1.0 / 0.035;
            let m = exp_divided_differences(delta, [0.0, 0.0, 0.0, -mu]);
            let g2 = (delta * delta / 2.0 - delta / mu - (-mu * delta).exp_m1() / (mu * mu)) / mu;
            // The closed form itself cancels for μδ ≪ 1; compare where it does not.
            if mu * delta > 1e-2 {
                assert!(close(m[3][0], g2, 1e-11), "δ={delta}: {} vs {g2}", m[3][0]);
            }
            // Leading term of the series for small μδ: δ³/6.
            if mu * delta < 1e-3 {
                let d3 = delta.powi(3) / 6.0;
                assert!(close(m[3][0], d3, 1e-3), "δ={delta}: {} vs {d3}", m[3][0]);
            }
        }
    }

    /// Nodes approaching each other converge to the confluent value (no blow-up).
    #[test]
    fn nearly_equal_nodes_are_stable() {
        let delta = 1e-3;
        let x = -1.0 / 0.0044;
        let confluent = exp_divided_differences(delta, [x, x])[1][0];
        for eps in [1e-3, 1e-8, 1e-13] {
            let near = exp_divided_differences(delta, [x, x * (1.0 + eps)])[1][0];
            // f[x, y] − f'(x) ≈ f''(x)(y − x)/2: relative δ·|x|·eps/2.
            assert!(
                close(near, confluent, eps),
                "eps={eps}: {near} vs {confluent}"
            );
        }
    }
}
