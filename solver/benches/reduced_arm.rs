//! One 1 ms communication step of the rigid arm of simulation 32 (12 muscles, the
//! volunteer rig's handle and spring), as the closed-loop master drives it: set the
//! two groups' activations, advance 1 ms, read the elbow and every element force
//! the trace records. In reduced coordinates (`fe::ReducedSimulation`) and with
//! the FE engine (`fe::Simulation`, its step capped at 0.1 ms as `armsim run` does).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use solver::arm::fe_model::{self, FeArmOptions, VolunteerRig};
use solver::arm::ArmModel;
use solver::cosim::plant::Plant;
use solver::fe::{ReducedSimulation, Simulation};

fn arm_32() -> fe_model::FeArm {
    let arm = ArmModel::bundled().expect("bundled arm");
    fe_model::build(
        &arm,
        &FeArmOptions {
            hand_mass: true,
            rig: Some(VolunteerRig::default()),
            elbow_damping: 2.6,
            flexor_activation: 0.03,
            extensor_activation: 0.05,
            ..FeArmOptions::default()
        },
    )
    .expect("the arm of simulation 32 builds")
}

/// One communication step; `k` moves the activations a little, as a controller does.
fn communication_step(plant: &mut dyn Plant, fe: &fe_model::FeArm, k: &mut u64) -> f64 {
    *k += 1;
    let wobble = 1e-3 * ((*k % 16) as f64);
    plant
        .set_activations(0.03 + wobble, 0.05)
        .expect("activations");
    plant.advance(*k as f64 * 1e-3).expect("advance");
    let mut sum = plant.elbow().expect("elbow").angle;
    for &e in &fe.muscle_elements {
        sum += plant.element_force(e).expect("muscle force");
    }
    sum
}

fn bench(c: &mut Criterion) {
    let fe = arm_32();
    let mut group = c.benchmark_group("rigid_arm_1ms");
    group
        .measurement_time(std::time::Duration::from_secs(3))
        .warm_up_time(std::time::Duration::from_secs(1));
    let mut reduced = ReducedSimulation::new(&fe.model).expect("reduces");
    let mut k = 0;
    group.bench_function("reduced", |b| {
        b.iter(|| black_box(communication_step(&mut reduced, &fe, &mut k)));
    });
    let mut sim = Simulation::new(&fe.model).expect("builds");
    let mut k = 0;
    group.bench_function("fe", |b| {
        b.iter(|| black_box(communication_step(&mut sim, &fe, &mut k)));
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
