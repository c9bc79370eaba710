//! Muscle element updates per second on one core (criterion, short measurement).
//!
//! One "update" is what the integrator does per muscle per step: resolve the
//! polyline (origin, one via point, insertion), length and velocity, the docs/model.md §3
//! law with its tangents, and the nodal force assembly. Measured two ways: the law
//! alone, and a whole explicit step of a model made of many muscles (so the
//! integrator's per-node work is included).

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Vector3;
use solver::fe::elements::muscle::batch::PartsBatch;
use solver::fe::elements::muscle::{
    muscle_force, muscle_parts, LawConstants, MuscleGeometry, MuscleMaterial,
};
use solver::fe::model::{Control, Element, Material, Model, Motion, Node, RigidBody, ViaPoint};
use solver::fe::Simulation;

fn flexor() -> MuscleMaterial {
    MuscleMaterial::table2_flexor()
}

/// `count` muscles, each from a fixed origin over a via point on the fixed body to
/// its own 0.1 kg insertion node.
fn muscle_model(count: usize) -> Model {
    let mut model = Model::default();
    model
        .materials
        .insert("flexor".into(), Material::Muscle(flexor()));
    model.nodes.push(Node::at(0.0, 0.0, 0.0));
    model.rigid_bodies.push(RigidBody {
        nodes: vec![0],
        motion: Motion::Fixed,
        ..RigidBody::default()
    });
    for i in 0..count {
        let y = i as f64 * 0.01;
        model.nodes.push(Node::at(0.0, y, 0.0));
        model.rigid_bodies[0].nodes.push(model.nodes.len() - 1);
        model.nodes.push(Node {
            velocity: Vector3::new(0.01, 0.0, 0.0),
            ..Node::at(0.12, y, 0.0).with_mass(0.1)
        });
        model.elements.push(Element::Muscle {
            name: format!("m{i}"),
            origin: model.nodes.len() - 2,
            insertion: model.nodes.len() - 1,
            via: vec![ViaPoint::Body {
                body: 0,
                position: Vector3::new(0.06, y, 0.01),
            }],
            material: "flexor".into(),
            pcsa: 4e-4,
            l_opt: 0.11,
            c_sh: 0.5,
            mass: 0.0,
            activation: 0.3,
            part: None,
        });
    }
    model.control = Control {
        dt_max: Some(1e-5),
        energy_error_threshold: None,
        ..Control::default()
    };
    model
}

fn bench(c: &mut Criterion) {
    let m = flexor();
    let g = MuscleGeometry {
        pcsa: 4e-4,
        l_opt: 0.11,
        c_sh: 0.5,
    };
    let mut group = c.benchmark_group("muscle");
    group
        .measurement_time(std::time::Duration::from_secs(3))
        .warm_up_time(std::time::Duration::from_secs(1));
    group.throughput(Throughput::Elements(1));
    group.bench_function("law", |b| {
        b.iter(|| muscle_force(black_box(0.3), black_box(0.121), black_box(0.01), &g, &m));
    });
    // The arm's twelve muscles' activation-free parts at one state: one muscle at a
    // time with the C library's exp, and four at a time (`PartsBatch`).
    let twelve: Vec<LawConstants> = (0..12)
        .map(|i| {
            let g = MuscleGeometry {
                l_opt: 0.08 + 0.01 * i as f64,
                ..g
            };
            LawConstants::new(&g, &m)
        })
        .collect();
    let state = |k: usize| (0.09 + 0.011 * k as f64, 0.02 * (k as f64 - 6.0));
    group.throughput(Throughput::Elements(twelve.len() as u64));
    group.bench_function("parts_12_one_at_a_time", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for (k, c) in twelve.iter().enumerate() {
                let (l, v) = state(k);
                let p = muscle_parts(black_box(l), black_box(v), c);
                sum += p.f_l + p.f_v + p.sigma_pe;
            }
            sum
        });
    });
    let mut batch = PartsBatch::new(&twelve);
    group.bench_function("parts_12_batch", |b| {
        b.iter(|| {
            for k in 0..twelve.len() {
                let (l, v) = state(k);
                batch.set_state(k, black_box(l), black_box(v));
            }
            batch.evaluate();
            let mut sum = 0.0;
            for k in 0..twelve.len() {
                let p = batch.parts(k);
                sum += p.f_l + p.f_v + p.sigma_pe;
            }
            sum
        });
    });
    // 4 000: above the count from which the muscles are evaluated on every core
    // (`forces/muscle.rs`), 1 000 below it.
    for count in [1000, 4000] {
        let mut sim = Simulation::new(&muscle_model(count)).expect("bench model builds");
        group.throughput(Throughput::Elements(count as u64));
        group.bench_function(format!("step_{count}_muscles"), |b| {
            b.iter(|| sim.step().expect("bench model steps"));
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
