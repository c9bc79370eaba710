//! TEST HARNESS, not the engine: a standalone lumped-mass central-difference
//! driver that reproduces the integration-scheme comparison of
//! docs/solid-element.md §5.3 (cantilever tip deflection and first bending
//! frequency against Euler–Bernoulli for three element variants):
//!
//! * full 2×2×2 Gauss integration of the same Neo-Hookean law (reference
//!   variant written here with `shape_derivatives` / `jacobian`);
//! * `Hex8` with hourglass coefficient 0.1 (a weak hourglass stiffness);
//! * `Hex8` with the physical hourglass stiffness (the chosen element).
//!
//! `#[ignore]`: it prints the table (`--ignored --nocapture`), ~40 s in release.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use solver::fe::elements::hex8::{
    jacobian, shape_derivatives, Hex8, HourglassControl, NATURAL_COORDINATES,
};
use solver::fe::materials::NeoHookean;
use solver::fe::mesh;

#[derive(Clone, Copy, Debug)]
enum Variant {
    FullIntegration,
    OnePoint(f64),
}

/// Reference gradients ∂N/∂X and weights det J at the 8 Gauss points.
fn gauss_data(x: &[Vector3<f64>; 8]) -> ([[Vector3<f64>; 8]; 8], [f64; 8]) {
    let g = 1.0 / 3f64.sqrt();
    let mut grads = [[Vector3::zeros(); 8]; 8];
    let mut dets = [0.0; 8];
    for (p, c) in NATURAL_COORDINATES.iter().enumerate() {
        let xi = Vector3::new(c[0] * g, c[1] * g, c[2] * g);
        let j = jacobian(x, &xi);
        let j_inv_t = j.try_inverse().expect("valid element").transpose();
        grads[p] = shape_derivatives(&xi).map(|d| j_inv_t * d);
        dets[p] = j.determinant();
    }
    (grads, dets)
}

/// Returns (tip deflection error, first frequency error) of a 1 × 0.1 × 0.1
/// cantilever with `divisions`, tip load for δ_EB = L/1000.
fn cantilever(divisions: [usize; 3], variant: Variant) -> (f64, f64) {
    let mat = NeoHookean {
        density: 1000.0,
        young: 1.0e6,
        poisson: 0.3,
    };
    let (length, h) = (1.0f64, 0.1f64);
    let (nodes, elements) = mesh::block(Vector3::zeros(), Vector3::new(length, h, h), divisions);
    let hexes: Vec<Hex8> = elements
        .iter()
        .map(|e| Hex8::new(&mesh::element_nodes(&nodes, e)).unwrap())
        .collect();
    let gauss: Vec<_> = elements
        .iter()
        .map(|e| gauss_data(&mesh::element_nodes(&nodes, e)))
        .collect();
    let n = nodes.len();
    let mut mass = vec![0.0; n];
    for (e, hex) in elements.iter().zip(&hexes) {
        for (k, m) in hex.lumped_masses(mat.density).iter().enumerate() {
            mass[e[k]] += m;
        }
    }
    let fixed: Vec<bool> = nodes.iter().map(|p| p.x == 0.0).collect();
    let ei = mat.young * h.powi(4) / 12.0;
    let delta_eb = 1e-3 * length;
    let load = 3.0 * ei * delta_eb / length.powi(3);
    let [nx, ny, nz] = divisions;
    let tip: Vec<usize> = (0..=nz)
        .flat_map(|k| (0..=ny).map(move |j| (j, k)))
        .map(|(j, k)| mesh::node_index(divisions, nx, j, k))
        .collect();
    let mut f_ext = vec![Vector3::zeros(); n];
    let w = |i: usize, m: usize| if i == 0 || i == m { 0.5 } else { 1.0 };
    for k in 0..=nz {
        for j in 0..=ny {
            f_ext[mesh::node_index(divisions, nx, j, k)].y =
                -load * w(j, ny) * w(k, nz) / (ny * nz) as f64;
        }
    }
    let omega_eb = 1.875f64.powi(2) * (ei / (mat.density * h * h * length.powi(4))).sqrt();
    let period = 2.0 * PI / omega_eb;
    let (mut x, mut v) = (nodes.clone(), vec![Vector3::zeros(); n]);
    let mut f_int = vec![Vector3::zeros(); n];
    let mut tip_history: Vec<(f64, f64)> = Vec::new();
    let mut delta = 0.0;
    // Phase 1: dynamic relaxation (mass-proportional damping 2ω₁) under the load;
    // phase 2: free, undamped vibration after removing it.
    for (damping, load_factor, duration) in [
        (2.0 * omega_eb, 1.0, 6.0 * period),
        (0.0, 0.0, 4.0 * period),
    ] {
        let mut t = 0.0;
        tip_history.clear();
        while t < duration {
            f_int.iter_mut().for_each(|f| *f = Vector3::zeros());
            let mut dt = f64::INFINITY;
            for (idx, (e, hex)) in elements.iter().zip(&hexes).enumerate() {
                let xe = mesh::element_nodes(&x, e);
                // The one-point element also gives the step (and, coefficient 0, only that).
                let coefficient = match variant {
                    Variant::OnePoint(c) => c,
                    Variant::FullIntegration => 0.0,
                };
                let r = hex
                    .compute(
                        &xe,
                        &mesh::element_nodes(&v, e),
                        &mat,
                        &HourglassControl { coefficient },
                    )
                    .expect("stable");
                dt = dt.min(r.critical_dt);
                let forces = match variant {
                    Variant::OnePoint(_) => r.forces,
                    Variant::FullIntegration => {
                        let (grads, dets) = &gauss[idx];
                        let mut fe = [Vector3::zeros(); 8];
                        for p in 0..8 {
                            let mut f = Matrix3::zeros();
                            for k in 0..8 {
                                f += xe[k] * grads[p][k].transpose();
                            }
                            let piola = mat.first_piola(&f);
                            for k in 0..8 {
                                fe[k] += piola * grads[p][k] * dets[p];
                            }
                        }
                        fe
                    }
                };
                for (k, &node) in e.iter().enumerate() {
                    f_int[node] += forces[k];
                }
            }
            // 0.7: below the one-element-thick limit 0.81 l/c (docs §4).
            let dt = 0.7 * dt;
            for i in (0..n).filter(|&i| !fixed[i]) {
                let a = (f_ext[i] * load_factor - f_int[i]) / mass[i] - v[i] * damping;
                v[i] += a * dt;
                x[i] += v[i] * dt;
            }
            t += dt;
            let d = tip.iter().map(|&i| x[i].y - nodes[i].y).sum::<f64>() / tip.len() as f64;
            tip_history.push((t, d));
        }
        if load_factor > 0.0 {
            delta = -tip_history.last().unwrap().1;
        }
    }
    let ups: Vec<f64> = tip_history
        .windows(2)
        .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1))
        .collect();
    let f = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
    (delta / delta_eb - 1.0, f / (omega_eb / (2.0 * PI)) - 1.0)
}

#[test]
#[ignore = "prints the integration-choice table of docs/solid-element.md §5.3 (~40 s in release)"]
fn integration_choice_table() {
    for divisions in [[10, 1, 1], [20, 2, 2], [40, 4, 4]] {
        let full = cantilever(divisions, Variant::FullIntegration);
        let weak = cantilever(divisions, Variant::OnePoint(0.1));
        let chosen = cantilever(divisions, Variant::OnePoint(1.0));
        eprintln!(
            "{divisions:?}: full 2×2×2 {:+.1} % / {:+.1} %, hourglass 0.1 {:+.1} % / {:+.1} %, chosen {:+.2} % / {:+.2} %",
            100.0 * full.0,
            100.0 * full.1,
            100.0 * weak.0,
            100.0 * weak.1,
            100.0 * chosen.0,
            100.0 * chosen.1
        );
        // What the choice rests on: full integration locks (too stiff) on the
        // coarse meshes, the chosen element is within 1 %.
        if divisions[1] <= 2 {
            assert!(full.0 < -0.1, "{divisions:?}: full integration {full:?}");
        }
        assert!(
            chosen.0.abs() < 0.01 && chosen.1.abs() < 0.01,
            "{divisions:?}: chosen {chosen:?}"
        );
    }
}
