//! The explicit stable step of assembled hex8 meshes against the element's
//! `critical_dt` (docs/solid-element.md §4): eigenvalues of M⁻¹K of the
//! assembled, unconstrained lumped-mass system, K by central differences of
//! `Hex8::compute`. Central differences are stable for Δt ≤ 2/ω_max.

use nalgebra::{DMatrix, Vector3};
use solver::fe::elements::hex8::{Hex8, HourglassControl};
use solver::fe::materials::NeoHookean;
use solver::fe::mesh;

/// (2/ω_max, smallest element critical_dt, smallest element critical_dt_bound)
/// for a block of cubes of side 0.1, the interior nodes optionally moved.
fn stable_step(divisions: [usize; 3], mat: &NeoHookean, hg: &HourglassControl) -> (f64, f64, f64) {
    stable_step_of(divisions, mat, hg, false)
}

fn stable_step_of(
    divisions: [usize; 3],
    mat: &NeoHookean,
    hg: &HourglassControl,
    distort: bool,
) -> (f64, f64, f64) {
    let h = 0.1;
    let size = Vector3::new(
        divisions[0] as f64,
        divisions[1] as f64,
        divisions[2] as f64,
    ) * h;
    let (mut nodes, elements) = mesh::block(Vector3::zeros(), size, divisions);
    if distort {
        // Interior nodes moved by up to 0.15 h, a fixed pseudo-random pattern.
        let [nx, ny, nz] = divisions;
        for k in 1..nz {
            for j in 1..ny {
                for i in 1..nx {
                    let t = (i * 7 + j * 13 + k * 29) as f64;
                    let shift =
                        Vector3::new((1.3 * t).sin(), (2.1 * t).cos(), (0.7 * t).sin()) * 0.15 * h;
                    nodes[mesh::node_index(divisions, i, j, k)] += shift;
                }
            }
        }
    }
    let n = nodes.len();
    let hexes: Vec<Hex8> = elements
        .iter()
        .map(|e| Hex8::new(&mesh::element_nodes(&nodes, e)).unwrap())
        .collect();
    let mut mass = vec![0.0; n];
    for (e, hex) in elements.iter().zip(&hexes) {
        for (k, m) in hex.lumped_masses(mat.density).iter().enumerate() {
            mass[e[k]] += m;
        }
    }
    let rest = [Vector3::zeros(); 8];
    let mut a = DMatrix::zeros(3 * n, 3 * n);
    let mut element_dt = f64::INFINITY;
    let mut element_bound = f64::INFINITY;
    let eps = 1e-7 * h;
    for (e, hex) in elements.iter().zip(&hexes) {
        let x0 = mesh::element_nodes(&nodes, e);
        let r0 = hex.compute(&x0, &rest, mat, hg).unwrap();
        element_dt = element_dt.min(r0.critical_dt);
        element_bound = element_bound.min(r0.critical_dt_bound);
        for j in 0..24 {
            let (mut xp, mut xm) = (x0, x0);
            xp[j / 3][j % 3] += eps;
            xm[j / 3][j % 3] -= eps;
            let fp = hex.compute(&xp, &rest, mat, hg).unwrap().forces;
            let fm = hex.compute(&xm, &rest, mat, hg).unwrap().forces;
            let col = 3 * e[j / 3] + j % 3;
            for i in 0..24 {
                let row = 3 * e[i / 3] + i % 3;
                // M^(-1/2) K M^(-1/2): same eigenvalues as M⁻¹K, symmetric.
                a[(row, col)] += (fp[i / 3][i % 3] - fm[i / 3][i % 3])
                    / (2.0 * eps)
                    / (mass[e[i / 3]] * mass[e[j / 3]]).sqrt();
            }
        }
    }
    let a = (&a + a.transpose()) * 0.5;
    let omega_max = a
        .symmetric_eigenvalues()
        .iter()
        .cloned()
        .fold(0.0, f64::max)
        .sqrt();
    (2.0 / omega_max, element_dt, element_bound)
}

fn material(poisson: f64) -> NeoHookean {
    NeoHookean {
        density: 1000.0,
        young: 1.0e6,
        poisson,
    }
}

#[test]
fn single_element_is_limited_by_its_dilatation_mode() {
    // Independent value: a free cube with ρV/8 at each corner; its stiffest mode
    // is the uniform dilatation u_I = s (ξ_I, η_I, ζ_I): ω² = 4(3λ+2μ)/(ρh²), so
    // 2/ω = h sqrt(ρ/(3λ+2μ)) = (l/c) sqrt((λ+2μ)/(3λ+2μ)) — 0.734 l/c at ν = 0.3,
    // 1 at ν = 0. The LS-DYNA l/c is not a bound for an isolated element.
    for nu in [0.0, 0.3, 0.45] {
        let mat = material(nu);
        let (lambda, mu) = mat.lame();
        let (exact, element_dt, bound) = stable_step([1, 1, 1], &mat, &HourglassControl::default());
        assert!(
            (bound / exact - 1.0).abs() < 1e-3,
            "bound {bound} vs exact {exact}"
        );
        let expected = ((lambda + 2.0 * mu) / (3.0 * lambda + 2.0 * mu)).sqrt();
        eprintln!(
            "single element ν = {nu}: 2/ω_max = {:.4} l/c (closed form {expected:.4})",
            exact / element_dt
        );
        assert!(
            (exact / element_dt - expected).abs() < 1e-3,
            "ν = {nu}: {} vs {expected}",
            exact / element_dt
        );
    }
}

#[test]
fn hourglass_stiffness_does_not_lower_the_stable_step() {
    // Meshes at least two elements thick: 2/ω_max ≥ 0.9 l/c, so the engine's
    // default safety factor 0.9 is stable; the physical hourglass stiffness
    // changes the limit by < 1 %. One element thick (10 × 1 × 1) with ν = 0.3:
    // 0.81 l/c, the reason for safety factors ≤ 0.8 there (docs §4).
    let mat = material(0.3);
    let on = HourglassControl::default();
    let off = HourglassControl { coefficient: 0.0 };
    for divisions in [[3, 3, 3], [6, 2, 2], [10, 1, 1]] {
        let (with, element_dt, _) = stable_step(divisions, &mat, &on);
        let (without, _, _) = stable_step(divisions, &mat, &off);
        eprintln!(
            "{divisions:?}, ν = 0.3: 2/ω_max = {:.3} l/c with hourglass control, {:.3} without",
            with / element_dt,
            without / element_dt
        );
        assert!(
            with >= 0.99 * without,
            "{divisions:?}: hourglass lowers the step to {with} from {without}"
        );
        if divisions[1] >= 2 {
            assert!(
                with >= 0.9 * element_dt,
                "{divisions:?}: {} l/c",
                with / element_dt
            );
        } else {
            assert!(
                with > 0.75 * element_dt && with < 0.9 * element_dt,
                "{divisions:?}: {} l/c",
                with / element_dt
            );
        }
    }
}

#[test]
fn the_bound_is_below_the_true_limit() {
    // critical_dt_bound ≤ 2/ω_max of the assembled mesh for every mesh and ν
    // tried, including those where critical_dt (l/c) is above it.
    for nu in [0.0, 0.3, 0.45, 0.49] {
        for divisions in [[1, 1, 1], [3, 3, 3], [6, 2, 2], [8, 1, 1]] {
            let (exact, element_dt, bound) =
                stable_step(divisions, &material(nu), &HourglassControl::default());
            eprintln!(
                "{divisions:?}, ν = {nu}: 2/ω_max = {:.3} l/c, critical_dt_bound = {:.3} l/c",
                exact / element_dt,
                bound / element_dt
            );
            assert!(
                bound <= exact * (1.0 + 1e-9),
                "{divisions:?} ν = {nu}: bound {bound} > exact {exact}"
            );
        }
        let (exact, element_dt, bound) =
            stable_step_of([4, 4, 4], &material(nu), &HourglassControl::default(), true);
        eprintln!(
            "distorted [4, 4, 4], ν = {nu}: 2/ω_max = {:.3} l/c, critical_dt_bound = {:.3} l/c",
            exact / element_dt,
            bound / element_dt
        );
        assert!(
            bound <= exact * (1.0 + 1e-9),
            "distorted ν = {nu}: bound {bound} > exact {exact}"
        );
    }
}
