//! Behaviour of the assembled controller (docs/model.md §4) through its public API.

use controller::{
    ActivationState, Controller, ControllerError, ControllerState, Inputs, ParamError, Params,
    StateError, StepError,
};

const THETA0: f64 = 88.0 * std::f64::consts::PI / 180.0;

fn inputs(y: f64, r: f64) -> Inputs {
    Inputs {
        elbow_angle: y,
        elbow_angle_reference: r,
    }
}

fn at_rest() -> Inputs {
    inputs(THETA0, THETA0)
}

fn new(params: Params, t0: f64, i: Inputs) -> Controller {
    match Controller::new(params, t0, i) {
        Ok(c) => c,
        Err(e) => panic!("Controller::new: {e}"),
    }
}

fn step(c: &mut Controller, i: Inputs, h: f64) {
    if let Err(e) = c.do_step(i, h) {
        panic!("do_step at t = {}: {e}", c.time());
    }
}

/// Unit step response of two lags in series (partial fractions of
/// 1/(s(T1 s + 1)(T2 s + 1))).
fn two_pole(t: f64, t1: f64, t2: f64) -> f64 {
    1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2)
}

// ---------------------------------------------------------------- initial state

/// docs/model.md §4.5: started at its reference, the controller does not twitch: every
/// output stays bit-identical over 2 s of steps of mixed sizes, u = 0 and the
/// activations sit at the co-contraction shares (c_f, c_e of Params::default()).
#[test]
fn held_at_reference_does_not_twitch() {
    let p = Params::default();
    let mut c = new(p.clone(), 0.5, at_rest());
    let first = c.outputs();
    assert_eq!(first.moment_demand, 0.0);
    assert_eq!(
        (first.flexor_activation, first.extensor_activation),
        (p.c_f, p.c_e)
    );
    assert_eq!(
        (first.flexor_excitation, first.extensor_excitation),
        (p.c_f, p.c_e)
    );
    assert_eq!(first.delayed_elbow_angle, THETA0);
    let sizes = [1e-3, 0.37e-3, 2.5e-3, 1e-4, 0.123e-3];
    for k in 0..2000 {
        step(&mut c, at_rest(), sizes[k % sizes.len()]);
        assert_eq!(c.outputs(), first, "step {k}");
    }
    assert!(c.time() > 2.0);
}

/// A co-contraction share below a_min starts (and stays) at a_min: the steady
/// state of the clamped chain, N_e = N_a = clamp(c, a_min, 1).
#[test]
fn cocontraction_below_a_min_starts_at_a_min() {
    let p = Params {
        c_f: 0.001,
        ..Params::default()
    };
    let mut c = new(p.clone(), 0.0, at_rest());
    for _ in 0..500 {
        step(&mut c, at_rest(), 1e-3);
    }
    let s = c.state();
    assert_eq!(
        s.flexor,
        ActivationState {
            neural_excitation: p.a_min,
            activation: p.a_min
        }
    );
    assert_eq!(
        s.extensor,
        ActivationState {
            neural_excitation: 0.05,
            activation: 0.05
        }
    );
    assert_eq!(c.outputs().flexor_excitation, 0.001);
}

/// Off-reference start: D-term at rest (zero), integral zero, so u = k_p·e0.
#[test]
fn initial_error_gives_proportional_demand_only() {
    let c = new(Params::default(), 0.0, inputs(THETA0, THETA0 + 0.1));
    let u = c.outputs().moment_demand;
    assert!((u - 34.0 * 0.1).abs() < 1e-12, "{u}");
    assert_eq!(c.state().integral, 0.0);
}

// ---------------------------------------------------------------- delay (docs/model.md §4.1)

/// Ramp y = a·t from t0 = 0.25 s, 1 ms steps: y_d(t) = a·(t − T_de) once
/// t − T_de ≥ t0, the first angle a·t0 before (docs/model.md §4.1; a line is
/// interpolated exactly).
#[test]
fn ramp_is_delayed_by_t_de() {
    let (a, t0, h) = (0.8, 0.25, 1e-3);
    let t_de = Params::default().t_de;
    let mut c = new(Params::default(), t0, inputs(a * t0, 0.0));
    for k in 0..200 {
        let t = t0 + k as f64 * h;
        step(&mut c, inputs(a * t, 0.0), h);
        let t1 = c.time();
        let expected = if t1 - t_de <= t0 {
            a * t0
        } else {
            a * (t1 - t_de)
        };
        let got = c.outputs().delayed_elbow_angle;
        assert!(
            (got - expected).abs() < 1e-13,
            "t={t1}: {got} vs {expected}"
        );
    }
}

// ---------------------------------------------------------------- PID (docs/model.md §4.2)

/// D-term on a ramp: y = −b·t, r = 0, k_p = k_i = 0. With the delay,
/// e(t) = b·(t − T_de) for t ≥ T_de and 0 before, so
/// D(t) = k_d·b·(1 − e^{−(t − T_de)/T_f}) (inverse Laplace of k_d·b/(s(T_f s + 1))).
#[test]
fn d_term_ramp_response() {
    let p = Params {
        kp: 0.0,
        ki: 0.0,
        kd: 1.5,
        ..Params::default()
    };
    let b = 2.0;
    let mut c = new(p.clone(), 0.0, inputs(0.0, 0.0));
    for k in 0..120 {
        let t = k as f64 * 1e-3;
        step(&mut c, inputs(-b * t, 0.0), 1e-3);
        let t1 = c.time();
        let expected = if t1 <= p.t_de {
            0.0
        } else {
            p.kd * b * (1.0 - (-(t1 - p.t_de) / p.t_f).exp())
        };
        let got = c.outputs().moment_demand;
        assert!((got - expected).abs() < 1e-9, "t={t1}: {got} vs {expected}");
    }
}

/// Integral of a constant error E: k_i·E·t (k_p = k_d = 0, T_de = 0 so the
/// error is E from the first step on).
#[test]
fn integral_of_constant_error() {
    let p = Params {
        kp: 0.0,
        ki: 97.0,
        kd: 0.0,
        t_de: 0.0,
        ..Params::default()
    };
    let mut c = new(p, 0.0, at_rest());
    for _ in 0..100 {
        step(&mut c, inputs(THETA0, THETA0 + 0.01), 0.7e-3);
    }
    let expected = 97.0 * 0.01 * c.time();
    assert!((c.outputs().moment_demand - expected).abs() < 1e-12);
}

/// Gains change between steps and act at once; invalid gains are refused and
/// leave the controller unchanged.
#[test]
fn set_gains_is_validated_and_effective() {
    let mut c = new(Params::default(), 0.0, inputs(THETA0, THETA0 + 0.1));
    c.set_gains(15.0, 0.0, 0.0).expect("valid gains");
    assert!((c.outputs().moment_demand - 1.5).abs() < 1e-12);
    let before = c.clone();
    assert_eq!(
        c.set_gains(-1.0, 0.0, 0.0),
        Err(ParamError::Negative {
            name: "kp",
            value: -1.0
        })
    );
    assert!(matches!(
        c.set_gains(1.0, 0.0, f64::NAN),
        Err(ParamError::NotFinite { name: "kd", .. })
    ));
    assert_eq!(c, before);
}

// ---------------------------------------------------------------- split + activation (docs/model.md §4.3, §4.4)

/// Reference step Δ at t = 0 with only k_p (y held at θ0): u = k_p·Δ from the
/// first step on, so m_f, m_e are steps and each chain follows the analytic
/// two-pole response between its levels: the flexor rising with (T_ne, T_naa),
/// the extensor falling with (T_ne, T_nad). Tolerance 1e-7 = 2e-6 relative to the
/// ~0.04 amplitude, the sub-step first-order-hold error of the activation stage
/// (see the activation unit tests).
#[test]
fn reference_step_gives_the_two_pole_responses() {
    let p = Params {
        kp: 34.0,
        ki: 0.0,
        kd: 0.0,
        ..Params::default()
    };
    let delta = 0.05;
    let u = p.kp * delta;
    let m_f = p.c_f + u / p.m_f; // docs/model.md §4.3, u ≥ 0
    let m_e = p.c_e - u / p.m_e;
    assert!(m_e > p.a_min, "test must stay out of saturation");
    let mut c = new(p.clone(), 0.0, at_rest());
    let mut flexor_gap_to_nad: f64 = 0.0;
    for _ in 0..300 {
        step(&mut c, inputs(THETA0, THETA0 + delta), 1e-3);
        let t = c.time();
        let o = c.outputs();
        assert!((o.moment_demand - u).abs() < 1e-12);
        assert!(
            (o.flexor_excitation - m_f).abs() < 1e-15
                && (o.extensor_excitation - m_e).abs() < 1e-15
        );
        let f = p.c_f + (m_f - p.c_f) * two_pole(t, p.t_ne, p.t_naa);
        let e = p.c_e + (m_e - p.c_e) * two_pole(t, p.t_ne, p.t_nad);
        assert!(
            (o.flexor_activation - f).abs() < 1e-7,
            "t={t}: {} vs {f}",
            o.flexor_activation
        );
        assert!(
            (o.extensor_activation - e).abs() < 1e-7,
            "t={t}: {} vs {e}",
            o.extensor_activation
        );
        let f_nad = p.c_f + (m_f - p.c_f) * two_pole(t, p.t_ne, p.t_nad);
        flexor_gap_to_nad = flexor_gap_to_nad.max((o.flexor_activation - f_nad).abs());
    }
    // The rising flexor really uses T_naa: the T_nad curve is far off (≈0.14·0.0247).
    assert!(flexor_gap_to_nad > 3e-3, "{flexor_gap_to_nad}");
}

/// Large demand: the excitation outputs exceed [a_min, 1] (they are reported
/// before saturation) while N_e and N_a saturate at 1 (flexor) and a_min (extensor).
#[test]
fn large_demand_saturates() {
    let mut c = new(Params::default(), 0.0, at_rest());
    for _ in 0..1000 {
        step(&mut c, inputs(THETA0, THETA0 + 1.0), 1e-3);
        let o = c.outputs();
        assert!(o.flexor_activation <= 1.0 && o.extensor_activation >= 0.005);
    }
    let o = c.outputs();
    assert!(o.flexor_excitation > 1.0 && o.extensor_excitation < 0.0);
    let s = c.state();
    assert_eq!(s.flexor.neural_excitation, 1.0);
    // N_a approaches 1 to within the rounding floor of the lag update: the
    // correction (1 − e^{−δ/T_naa})·gap ≈ 0.02·gap drops below half an ulp at
    // a gap of ~25 ulp ≈ 3e-15.
    assert!(
        (s.flexor.activation - 1.0).abs() < 1e-14,
        "{}",
        s.flexor.activation
    );
    assert_eq!(s.extensor.neural_excitation, 0.005);
    // 1 s ≈ 33 T_nad after N_e hit a_min: the rest 0.045·e^{−33} ≈ 2e-16.
    assert!((s.extensor.activation - 0.005).abs() < 1e-15);
}

// ---------------------------------------------------------------- stepping

/// Any h > 0 works, including tiny steps and steps that are not multiples of
/// the internal step; time lands exactly on t + h.
#[test]
fn arbitrary_step_sizes() {
    let mut c = new(Params::default(), 0.0, at_rest());
    let mut t = 0.0;
    for &h in &[1e-3, 0.25e-3, 1.234e-3, 1e-9, 3.3e-3, 0.10001e-3, 0.05] {
        step(&mut c, inputs(THETA0 + 0.01, THETA0), h);
        t += h;
        assert_eq!(c.time(), t);
    }
    assert!(c.outputs().flexor_activation.is_finite());
}

/// Refused steps name the reason and change nothing.
#[test]
fn invalid_steps_are_refused_without_effect() {
    let mut c = new(Params::default(), 0.0, at_rest());
    step(&mut c, inputs(THETA0 + 0.01, THETA0), 1e-3);
    let before = c.clone();
    assert_eq!(
        c.do_step(at_rest(), 0.0),
        Err(StepError::NonPositiveStep { h: 0.0 })
    );
    assert_eq!(
        c.do_step(at_rest(), -1e-3),
        Err(StepError::NonPositiveStep { h: -1e-3 })
    );
    assert!(matches!(
        c.do_step(at_rest(), f64::NAN),
        Err(StepError::NonFiniteStep { .. })
    ));
    assert!(matches!(
        c.do_step(at_rest(), f64::INFINITY),
        Err(StepError::NonFiniteStep { .. })
    ));
    // 1e5 s at 0.1 ms would be 1e9 sub-steps, over MAX_SUBSTEPS_PER_STEP.
    assert!(matches!(
        c.do_step(at_rest(), 1e5),
        Err(StepError::StepTooLarge { .. })
    ));
    assert!(matches!(
        c.do_step(inputs(f64::NAN, THETA0), 1e-3),
        Err(StepError::NonFiniteInput {
            name: "elbow_angle",
            ..
        })
    ));
    assert!(matches!(
        c.do_step(inputs(THETA0, f64::NEG_INFINITY), 1e-3),
        Err(StepError::NonFiniteInput {
            name: "elbow_angle_reference",
            ..
        })
    ));
    // Finite but absurd input: u overflows, the step is refused and undone.
    assert_eq!(
        c.do_step(inputs(1e308, -1e308), 1e-3),
        Err(StepError::NonFiniteState {
            time: before.time()
        })
    );
    assert_eq!(c, before);
    assert_eq!(c.state(), before.state());

    // Time itself overflowing is refused too (one huge sub-step allowed by the params).
    let p = Params {
        max_internal_step: 1e308,
        ..Params::default()
    };
    let mut c = new(p, 1.5e308, at_rest());
    let before = c.clone();
    assert_eq!(
        c.do_step(at_rest(), 1e308),
        Err(StepError::NonFiniteState { time: 1.5e308 })
    );
    assert_eq!(c, before);
}

#[test]
fn invalid_construction_is_typed() {
    let bad = Params {
        t_ne: -0.01,
        ..Params::default()
    };
    let err = Controller::new(bad, 0.0, at_rest()).expect_err("negative t_ne");
    assert_eq!(
        err,
        ControllerError::Param(ParamError::NotPositive {
            name: "t_ne",
            value: -0.01
        })
    );
    assert_eq!(
        err.to_string(),
        "invalid parameter: t_ne = -0.01 s: must be > 0"
    );
    assert!(matches!(
        Controller::new(Params::default(), f64::NAN, at_rest()),
        Err(ControllerError::NonFiniteInput {
            name: "start_time",
            ..
        })
    ));
    assert!(matches!(
        Controller::new(Params::default(), 0.0, inputs(f64::INFINITY, 0.0)),
        Err(ControllerError::NonFiniteInput {
            name: "elbow_angle",
            ..
        })
    ));
}

// ---------------------------------------------------------------- memory

/// 100 s of 1 ms steps: the history holds only what the delay needs,
/// T_de/h + 1 = 35 samples (± 1 for rounding of the sample times).
#[test]
fn history_memory_is_bounded_by_the_delay() {
    let mut c = new(Params::default(), 0.0, at_rest());
    let h = 1e-3;
    for k in 0..100_000u32 {
        let t = f64::from(k) * h;
        step(&mut c, inputs(THETA0 + 0.1 * (3.0 * t).sin(), THETA0), h);
    }
    let n = c.history_len();
    assert!((34..=37).contains(&n), "history holds {n} samples");
    assert_eq!(c.state().history.len(), n);
}

// ---------------------------------------------------------------- state round trip

fn signal(t: f64) -> Inputs {
    inputs(
        THETA0 + 0.2 * (7.0 * t).sin() + 0.05 * (31.0 * t).cos(),
        THETA0 + 0.1 * (t > 0.3) as u8 as f64,
    )
}

fn bits(o: controller::Outputs) -> [u64; 6] {
    [
        o.flexor_activation.to_bits(),
        o.extensor_activation.to_bits(),
        o.moment_demand.to_bits(),
        o.flexor_excitation.to_bits(),
        o.extensor_excitation.to_bits(),
        o.delayed_elbow_angle.to_bits(),
    ]
}

/// state() → from_state() → stepping is bit-identical to the original, with
/// varying step sizes (what the FMU's get/set state and rollback rely on).
#[test]
fn state_round_trip_is_bit_identical() {
    let p = Params::default();
    let mut original = new(p.clone(), 0.0, signal(0.0));
    let sizes = [1e-3, 0.4e-3, 2.7e-3];
    for k in 0..200 {
        let t = original.time();
        step(&mut original, signal(t), sizes[k % 3]);
    }
    let snapshot = original.state();
    let mut restored = Controller::from_state(p, snapshot.clone()).expect("valid snapshot");
    assert_eq!(restored.state(), snapshot);
    assert_eq!(bits(restored.outputs()), bits(original.outputs()));
    for k in 0..300 {
        let t = original.time();
        step(&mut original, signal(t), sizes[(k + 1) % 3]);
        step(&mut restored, signal(t), sizes[(k + 1) % 3]);
        assert_eq!(original.time().to_bits(), restored.time().to_bits());
        assert_eq!(
            bits(restored.outputs()),
            bits(original.outputs()),
            "step {k}"
        );
    }
    assert_eq!(restored.state(), original.state());
}

fn valid_state() -> (Params, ControllerState) {
    let p = Params::default();
    let mut c = new(p.clone(), 0.0, signal(0.0));
    for _ in 0..50 {
        let t = c.time();
        step(&mut c, signal(t), 1e-3);
    }
    (p, c.state())
}

fn rejected(f: impl FnOnce(&mut ControllerState)) -> ControllerError {
    let (p, mut s) = valid_state();
    f(&mut s);
    Controller::from_state(p, s).expect_err("corrupt state must be rejected")
}

#[test]
fn corrupt_states_are_rejected() {
    use ControllerError::State;
    let (p, s) = valid_state();
    Controller::from_state(p.clone(), s.clone()).expect("the valid state is accepted");

    assert_eq!(
        rejected(|s| s.integral = f64::NAN).to_string(),
        "invalid controller state: state field integral = NaN: must be finite"
    );
    assert!(matches!(
        rejected(|s| s.time = f64::INFINITY),
        State(StateError::NonFinite { field: "time", .. })
    ));
    assert!(matches!(
        rejected(|s| s.d_filter = f64::NAN),
        State(StateError::NonFinite {
            field: "d_filter",
            ..
        })
    ));
    assert!(matches!(
        rejected(|s| s.reference = f64::NAN),
        State(StateError::NonFinite {
            field: "reference",
            ..
        })
    ));
    assert_eq!(
        rejected(|s| s.flexor.activation = 0.0),
        State(StateError::OutOfRange {
            field: "flexor.activation",
            value: 0.0,
            min: 0.005,
            max: 1.0
        })
    );
    assert!(matches!(
        rejected(|s| s.extensor.neural_excitation = 1.5),
        State(StateError::OutOfRange {
            field: "extensor.neural_excitation",
            ..
        })
    ));
    assert!(matches!(
        rejected(|s| s.flexor.neural_excitation = f64::NAN),
        State(StateError::NonFinite {
            field: "flexor.neural_excitation",
            ..
        })
    ));
    assert_eq!(
        rejected(|s| s.history.clear()),
        State(StateError::EmptyHistory)
    );
    assert!(matches!(
        rejected(|s| s.history.swap(0, 1)),
        State(StateError::HistoryNotIncreasing { index: 1, .. })
    ));
    assert!(matches!(
        rejected(|s| {
            let t = s.history[2].0;
            s.history[3].0 = t;
        }),
        State(StateError::HistoryNotIncreasing { index: 3, .. })
    ));
    assert!(matches!(
        rejected(|s| s.history[4].1 = f64::NAN),
        State(StateError::NonFiniteSample { index: 4, .. })
    ));
    assert!(matches!(
        rejected(|s| s.history.push((s.time + 1.0, 1.0))),
        State(StateError::HistoryAfterTime { .. })
    ));
    let bad = Params { m_f: 0.0, ..p };
    assert_eq!(
        Controller::from_state(bad, s),
        Err(ControllerError::Param(ParamError::NotPositive {
            name: "m_f",
            value: 0.0
        }))
    );
}

// ---------------------------------------------------------------- internal step

/// The default max_internal_step = 0.1 ms is converged: against 10 µs, 1 s of 1 ms
/// communication steps with a rich input (three sines up to 4 Hz, 0.28 rad, and a
/// 0.2 rad reference step that saturates the chains) gives the same u to the bit (the
/// PID never depends on it) and activations within 1e-7 (measured 2.1e-10; 2.5e-8
/// with a 1 ms bound). The bound only sizes the pieces around an event (T_na
/// switching, N_e meeting a bound) where the exact update is refined; elsewhere the
/// step is exact. (With the former first-order-hold sub-steps everywhere this was
/// 1.1e-5, and 8.5e-4 with 1 ms.)
#[test]
fn default_internal_step_is_converged() {
    let y = |t: f64| {
        use std::f64::consts::TAU;
        THETA0
            + 0.1 * (TAU * 4.0 * t + 0.3).sin()
            + 0.1 * (TAU * 1.3 * t).sin()
            + 0.08 * (TAU * 2.5 * t + 1.0).sin()
    };
    let run = |max_internal_step: f64| {
        let p = Params {
            max_internal_step,
            ..Params::default()
        };
        let mut c = new(p, 0.0, inputs(y(0.0), THETA0));
        let mut out = Vec::new();
        for k in 0..1000 {
            let t = c.time();
            let r = if t > 0.5 { THETA0 + 0.2 } else { THETA0 };
            step(&mut c, inputs(y(t), r), (k + 1) as f64 * 1e-3 - t);
            out.push(c.outputs());
        }
        out
    };
    let fine = run(1e-5);
    let default = run(Params::default().max_internal_step);
    let (mut du, mut dn) = (0.0f64, 0.0f64);
    for (a, b) in fine.iter().zip(&default) {
        du = du.max((a.moment_demand - b.moment_demand).abs());
        dn = dn
            .max((a.flexor_activation - b.flexor_activation).abs())
            .max((a.extensor_activation - b.extensor_activation).abs());
    }
    assert!(du < 1e-9, "u differs by {du}");
    assert!(dn < 1e-7, "activations differ by {dn}");
}
