//! Cost of one `Controller::do_step` with a 1 ms communication step, default
//! parameters, and a slowly varying elbow angle (0.05 rad at 1 Hz around 88°), as in
//! a co-simulation; and the same with irregular steps (0.3–2.7 ms, a new segment
//! length, so new coefficients, at every step).

use std::hint::black_box;
use std::time::Duration;

use controller::{Controller, Inputs, Params};
use criterion::{criterion_group, criterion_main, Criterion};

fn do_step_1ms(c: &mut Criterion) {
    let theta0 = 88f64.to_radians();
    let h = 1e-3;
    let start = Inputs {
        elbow_angle: theta0,
        elbow_angle_reference: theta0,
    };
    let mut ctl = match Controller::new(Params::default(), 0.0, start) {
        Ok(ctl) => ctl,
        Err(e) => panic!("default controller: {e}"),
    };
    // Warm the delay history to its steady size before measuring.
    let mut k: u64 = 0;
    let step = |ctl: &mut Controller, k: &mut u64| {
        let t = *k as f64 * h;
        let inputs = Inputs {
            elbow_angle: theta0 + 0.05 * (std::f64::consts::TAU * t).sin(),
            elbow_angle_reference: theta0,
        };
        *k += 1;
        if let Err(e) = ctl.do_step(black_box(inputs), black_box(h)) {
            panic!("do_step: {e}");
        }
    };
    for _ in 0..100 {
        step(&mut ctl, &mut k);
    }
    c.bench_function("do_step h=1ms default params", |b| {
        b.iter(|| {
            step(&mut ctl, &mut k);
            black_box(ctl.outputs())
        })
    });
}

fn do_step_irregular(c: &mut Criterion) {
    let theta0 = 88f64.to_radians();
    let start = Inputs {
        elbow_angle: theta0,
        elbow_angle_reference: theta0,
    };
    let mut ctl = match Controller::new(Params::default(), 0.0, start) {
        Ok(ctl) => ctl,
        Err(e) => panic!("default controller: {e}"),
    };
    // A fixed pseudo-random sequence of step sizes (SplitMix64), 0.3–2.7 ms.
    let mut seed: u64 = 7;
    let mut next_h = move || {
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        0.3e-3 + 2.4e-3 * ((z >> 11) as f64 / (1u64 << 53) as f64)
    };
    let mut step = move |ctl: &mut Controller| {
        let t = ctl.time();
        let inputs = Inputs {
            elbow_angle: theta0 + 0.05 * (std::f64::consts::TAU * t).sin(),
            elbow_angle_reference: theta0,
        };
        if let Err(e) = ctl.do_step(black_box(inputs), black_box(next_h())) {
            panic!("do_step: {e}");
        }
    };
    for _ in 0..100 {
        step(&mut ctl);
    }
    c.bench_function("do_step h=0.3-2.7ms irregular, default params", |b| {
        b.iter(|| {
            step(&mut ctl);
            black_box(ctl.outputs())
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50);
    targets = do_step_1ms, do_step_irregular
}
criterion_main!(benches);
