//! Solid element throughput (docs/solid-element.md §Benchmark).
//!
//! * `hex8_compute`: one `Hex8::compute` (distorted, deformed, moving element,
//!   hourglass on) — element updates per second on one core.
//! * `hex8_evaluate`: the kernel as the engine calls it (`Hex8::evaluate`, nodes as
//!   rows of eight), and `hex8_compute_batch4`: four elements at once by the batch
//!   kernel (`Hex8::evaluate4`), the time of four element evaluations.
//! * `element_loop_10k`: the solid part of one explicit step over a 10 000-element
//!   block (25 × 20 × 20) without the engine: gather, compute, scatter, then the
//!   lumped-mass central-difference update of all nodes. `element_loop_10k_batch4`:
//!   the same with the batch kernel, four elements per call.
//! * `engine_step_10k`: `Simulation::step` of the same block built as a model
//!   (fixed face, constant tip load), everything the engine does per step.
//!
//! * `ogden_hex8_compute`: one Ogden–Prony hex8 evaluation as the engine does it
//!   (committed viscous state copied to the trial one, `Hex8::compute_with` with
//!   `OgdenPronyStep`): the arm's flesh (Ogden μ = 35 Pa, α = 20, ν = 0.49998, Prony
//!   0.8/1.8/2.2 kPa at 6/50/600 s⁻¹, ρ = 1100 kg/m³), a 10 mm cube with a small
//!   seeded random deformation, Δt = 0.1 ms.
//! * `ogden_update`: the material alone (`OgdenProny::update`) at that F.
//!
//! Short measurement (the CI does not run benches): `cargo bench -p solver --bench solid`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{Matrix3, Vector3};
use solver::fe::elements::hex8::{
    interleave, to_nodal, Hex8, Hex8Forces, Hex8Scalars, HourglassControl, Nodes4, LANES,
    NATURAL_COORDINATES,
};
use solver::fe::materials::{NeoHookean, NeoHookeanLaw, OgdenProny, OgdenPronyStep};
use solver::fe::Simulation;
use solver::fe::{cantilever, mesh};
use std::time::Duration;

fn bone() -> NeoHookean {
    NeoHookean {
        density: 2000.0,
        young: 1.8e10,
        poisson: 0.3,
    }
}

fn block_10k() -> (Vec<Vector3<f64>>, Vec<[usize; 8]>, [usize; 3]) {
    let div = [25, 20, 20];
    let (nodes, elements) = mesh::block(Vector3::zeros(), Vector3::new(0.25, 0.2, 0.2), div);
    (nodes, elements, div)
}

fn single_element(c: &mut Criterion) {
    let reference: [Vector3<f64>; 8] = NATURAL_COORDINATES.map(|n| {
        Vector3::new(
            n[0] + 0.05 * n[1] * n[2],
            n[1] - 0.04 * n[0],
            n[2] + 0.03 * n[0] * n[1],
        ) * 0.005
    });
    let hex = Hex8::new(&reference).expect("valid element");
    let f = Matrix3::new(1.01, 0.02, 0.0, -0.01, 0.99, 0.01, 0.0, 0.015, 1.005);
    let x = reference.map(|p| f * p + Vector3::new(0.0, 1e-5 * p.x, 0.0));
    let v = reference.map(|p| Vector3::new(0.1 * p.y, -0.2 * p.z, 0.05 * p.x));
    let (mat, hg) = (bone(), HourglassControl::default());
    let mut group = c.benchmark_group("solid");
    group
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(1));
    group.bench_function("hex8_compute", |b| {
        b.iter(|| {
            hex.compute(
                black_box(&x),
                black_box(&v),
                black_box(&mat),
                black_box(&hg),
            )
            .expect("valid")
        })
    });
    // The same without hourglass control: the cost of the co-rotated hourglass
    // stiffness (polar decomposition, modes, moment projection) is the difference.
    let off = HourglassControl { coefficient: 0.0 };
    group.bench_function("hex8_compute_no_hourglass", |b| {
        b.iter(|| {
            hex.compute(
                black_box(&x),
                black_box(&v),
                black_box(&mat),
                black_box(&off),
            )
            .expect("valid")
        })
    });
    // The kernel as the engine calls it (`Hex8::evaluate`: rows of eight nodes in,
    // forces written in place), one element, and four elements at once by the
    // batch kernel (`Hex8::evaluate4`; throughput in elements: divide the time by 4
    // for one element). Four slightly different copies of the element above.
    let law = NeoHookeanLaw::from(&mat);
    let (xn, vn) = (to_nodal(&x), to_nodal(&v));
    let mut forces = Hex8Forces::default();
    group.bench_function("hex8_evaluate", |b| {
        b.iter(|| {
            hex.evaluate(
                black_box(&xn),
                black_box(&vn),
                &mut black_box(law),
                black_box(&hg),
                &mut forces,
            )
            .expect("valid")
        })
    });
    let xs: [_; LANES] = std::array::from_fn(|e| {
        let s = 1.0 + 1e-3 * e as f64;
        to_nodal(&x.map(|p| p * s))
    });
    let vs: [_; LANES] = std::array::from_fn(|e| to_nodal(&v.map(|p| p * (1.0 - 0.1 * e as f64))));
    let (x4, v4) = (
        interleave([&xs[0], &xs[1], &xs[2], &xs[3]]),
        interleave([&vs[0], &vs[1], &vs[2], &vs[3]]),
    );
    let mut laws = [law; LANES];
    let mut batch = [Hex8Forces::default(); LANES];
    let mut out = [Hex8Scalars::default(); LANES];
    group.throughput(Throughput::Elements(LANES as u64));
    group.bench_function("hex8_compute_batch4", |b| {
        b.iter(|| {
            let [l0, l1, l2, l3] = &mut laws;
            let [f0, f1, f2, f3] = &mut batch;
            let [o0, o1, o2, o3] = &mut out;
            let r = Hex8::evaluate4(
                [&hex; LANES],
                Nodes4::Lanes {
                    x: black_box(&x4),
                    v: black_box(&v4),
                },
                [l0, l1, l2, l3],
                [&hg; LANES],
                [f0, f1, f2, f3],
                [o0, o1, o2, o3],
            );
            black_box(r)
        })
    });
    group.finish();
}

fn element_loop(c: &mut Criterion) {
    let (nodes, elements, _) = block_10k();
    let mat = bone();
    let hg = HourglassControl::default();
    let hexes: Vec<Hex8> = elements
        .iter()
        .map(|e| Hex8::new(&mesh::element_nodes(&nodes, e)).expect("valid"))
        .collect();
    let mut mass = vec![0.0; nodes.len()];
    for (e, h) in elements.iter().zip(&hexes) {
        for (k, m) in h.lumped_masses(mat.density).iter().enumerate() {
            mass[e[k]] += m;
        }
    }
    // A small non-uniform deformation so that every branch does real work.
    let mut x: Vec<Vector3<f64>> = nodes
        .iter()
        .map(|p| p + Vector3::new(1e-5 * p.y, 1e-5 * p.x * p.x, 0.0))
        .collect();
    let mut v = vec![Vector3::new(0.0, 1e-3, 0.0); nodes.len()];
    let mut force = vec![Vector3::zeros(); nodes.len()];
    let mut group = c.benchmark_group("solid");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(elements.len() as u64));
    group.bench_function("element_loop_10k", |b| {
        b.iter(|| {
            force.iter_mut().for_each(|f| *f = Vector3::zeros());
            let mut dt = f64::INFINITY;
            for (e, h) in elements.iter().zip(&hexes) {
                let r = h
                    .compute(
                        &mesh::element_nodes(&x, e),
                        &mesh::element_nodes(&v, e),
                        &mat,
                        &hg,
                    )
                    .expect("valid");
                dt = dt.min(r.critical_dt);
                for (k, &n) in e.iter().enumerate() {
                    force[n] += r.forces[k];
                }
            }
            let dt = 0.9 * dt;
            for i in 0..x.len() {
                v[i] -= force[i] * (dt / mass[i]);
                x[i] += v[i] * dt;
            }
            black_box(dt)
        })
    });
    // The same loop with the batch kernel, four elements per call (10 000 is a
    // multiple of 4): `Hex8::evaluate4` gathering the nodes, scatter.
    let laws: Vec<NeoHookeanLaw> = vec![NeoHookeanLaw::from(&mat); 4];
    let mut laws: [NeoHookeanLaw; LANES] = laws.try_into().unwrap();
    let mut forces = [Hex8Forces::default(); LANES];
    let mut out = [Hex8Scalars::default(); LANES];
    group.bench_function("element_loop_10k_batch4", |b| {
        b.iter(|| {
            force.iter_mut().for_each(|f| *f = Vector3::zeros());
            let mut dt = f64::INFINITY;
            for (es, hs) in elements.chunks_exact(LANES).zip(hexes.chunks_exact(LANES)) {
                let [l0, l1, l2, l3] = &mut laws;
                let [f0, f1, f2, f3] = &mut forces;
                let [o0, o1, o2, o3] = &mut out;
                let r = Hex8::evaluate4(
                    [&hs[0], &hs[1], &hs[2], &hs[3]],
                    Nodes4::Gather {
                        nodes: [&es[0], &es[1], &es[2], &es[3]],
                        x: &x,
                        v: &v,
                    },
                    [l0, l1, l2, l3],
                    [&hg; LANES],
                    [f0, f1, f2, f3],
                    [o0, o1, o2, o3],
                );
                for (((r, o), f), nodes) in r.iter().zip(&out).zip(&forces).zip(es) {
                    r.as_ref().expect("valid");
                    dt = dt.min(o.critical_dt);
                    for (i, &n) in nodes.iter().enumerate() {
                        let part = |p: &[[f64; 8]; 3]| Vector3::new(p[0][i], p[1][i], p[2][i]);
                        force[n] +=
                            part(&f.stress) + (part(&f.bulk_viscosity) + part(&f.hourglass));
                    }
                }
            }
            let dt = 0.9 * dt;
            for i in 0..x.len() {
                v[i] -= force[i] * (dt / mass[i]);
                x[i] += v[i] * dt;
            }
            black_box(dt)
        })
    });
    group.finish();
}

fn engine_step(c: &mut Criterion) {
    // The block of `element_loop_10k` as a model (`fe::cantilever`, what `armsim
    // bench --solid` times too).
    let model = cantilever::cantilever([25, 20, 20]);
    let elements = &model.elements;
    let mut sim = Simulation::new(&model).expect("valid model");
    let mut group = c.benchmark_group("solid");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(elements.len() as u64));
    group.bench_function("engine_step_10k", |b| {
        b.iter(|| sim.step().expect("stable step"))
    });
    group.finish();
}

/// VIVA+'s flesh (Naseri et al. 2018), as in `ogden_prony.rs`'s tests.
fn flesh() -> OgdenProny {
    OgdenProny::viva_plus_flesh()
}

fn ogden_element(c: &mut Criterion) {
    // A 10 mm cube, each node moved by a seeded random ~1 % of the edge.
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let reference: [Vector3<f64>; 8] =
        NATURAL_COORDINATES.map(|n| Vector3::new(n[0], n[1], n[2]) * 0.005);
    let hex = Hex8::new(&reference).expect("valid element");
    let x = reference.map(|p| p + Vector3::new(uniform(), uniform(), uniform()) * 1e-4);
    let v = reference.map(|_| Vector3::new(uniform(), uniform(), uniform()) * 1e-2);
    let mat = flesh();
    let moduli = mat.element_moduli();
    let hg = HourglassControl::default();
    let dt = 1e-4;
    // The step's Prony factors, computed once per step by the element loop.
    let factors = mat.step_factors(dt);
    // A committed state with Maxwell stresses in it (a few steps of the same motion).
    let mut committed = mat.initial_state();
    for _ in 0..5 {
        let mut law = OgdenPronyStep::new(&mat, moduli, &factors, &mut committed);
        hex.compute_with(&x, &v, &mut law, &hg).expect("valid");
    }
    let mut trial = committed.clone();
    let f = hex.deformation_gradient(&x);
    let mut group = c.benchmark_group("solid");
    group
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    group.throughput(Throughput::Elements(1));
    group.bench_function("ogden_hex8_compute", |b| {
        b.iter(|| {
            trial.clone_from(black_box(&committed));
            let mut law = OgdenPronyStep::new(&mat, moduli, black_box(&factors), &mut trial);
            let r = hex
                .compute_with(black_box(&x), black_box(&v), &mut law, black_box(&hg))
                .expect("valid");
            black_box(law.dissipated());
            r
        })
    });
    group.bench_function("ogden_update", |b| {
        b.iter(|| {
            trial.clone_from(black_box(&committed));
            mat.update(black_box(&f), black_box(dt), &mut trial)
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    single_element,
    element_loop,
    engine_step,
    ogden_element
);
criterion_main!(benches);
