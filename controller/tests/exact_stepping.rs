//! The exact segment stepping of `Controller::do_step` (docs/model.md §4, Numerics)
//! against an independent fine-step integration of the same law, and against the
//! analytic two-pole responses.
//!
//! The reference below is written from docs/model.md §4 alone, not from the crate:
//! the delayed angle interpolated from the recorded samples, the PID with the
//! trapezoidal integral and the exact lag for z, the split, and each activation
//! stage integrated with micro-steps of 2 µs (exponential update for the input at
//! the micro-step's midpoint; N_e clamped and the time constant T_naa / T_nad chosen
//! at every micro-step). At 2 µs its own error is far below the bound tested here
//! (the crate's former 0.1 ms sub-steps were within 1.1e-5 of 1 µs ones; the error
//! falls faster than linearly with the step).

use controller::{Controller, Inputs, Outputs, Params};

const THETA0: f64 = 88.0 * std::f64::consts::PI / 180.0;
const MICRO: f64 = 2e-6;

/// docs/model.md §4, integrated with micro-steps; inputs at the step start, held.
struct Reference {
    p: Params,
    t: f64,
    samples: Vec<(f64, f64)>,
    r: f64,
    integral: f64,
    z: f64,
    chains: [(f64, f64); 2], // (N_e, N_a) flexor, extensor
}

impl Reference {
    fn new(p: Params, y0: f64, r0: f64) -> Reference {
        let e0 = r0 - y0;
        let rest = |c: f64| {
            let n = c.clamp(p.a_min, 1.0);
            (n, n)
        };
        Reference {
            chains: [rest(p.c_f), rest(p.c_e)],
            p,
            t: 0.0,
            samples: vec![(0.0, y0)],
            r: r0,
            integral: 0.0,
            z: e0,
        }
    }

    /// y(s): linear between samples, first angle before them, newest after (§4.1).
    fn y(&self, s: f64) -> f64 {
        let first = self.samples[0];
        let last = self.samples[self.samples.len() - 1];
        if s <= first.0 {
            return first.1;
        }
        if s >= last.0 {
            return last.1;
        }
        // Searched from the newest end: queries lie T_de back, a few dozen samples.
        let i = self.samples.iter().rposition(|&(t, _)| t <= s).unwrap_or(0);
        let ((t0, y0), (t1, y1)) = (self.samples[i], self.samples[i + 1]);
        y0 + (y1 - y0) * (s - t0) / (t1 - t0)
    }

    fn e(&self, t: f64) -> f64 {
        self.r - self.y(t - self.p.t_de)
    }

    fn u(&self, e: f64) -> f64 {
        let p = &self.p;
        p.kp * e + p.ki * self.integral + p.kd * (e - self.z) / p.t_f
    }

    fn step(&mut self, y: f64, r: f64, h: f64) {
        if self.samples.last().map(|s| s.0) == Some(self.t) {
            self.samples.pop();
        }
        self.samples.push((self.t, y));
        self.r = r;
        let p = self.p.clone();
        let n = (h / MICRO).ceil().max(1.0) as usize;
        let d = h / n as f64;
        let t0 = self.t;
        for k in 0..n {
            let (ta, tb) = (t0 + k as f64 * d, t0 + (k + 1) as f64 * d);
            let (ea, eb) = (self.e(ta), self.e(tb));
            // Excitation at the micro-step's midpoint: u with the PID state advanced
            // half-way (e linear over a 2 µs micro-step: a negligible approximation).
            let u_mid = {
                let em = 0.5 * (ea + eb);
                let i_mid = self.integral + 0.25 * d * (ea + em);
                let z_mid = self.z + (em - self.z) * (1.0 - (-0.5 * d / p.t_f).exp());
                p.kp * em + p.ki * i_mid + p.kd * (em - z_mid) / p.t_f
            };
            self.integral += 0.5 * d * (ea + eb);
            // Exact first-order-hold solution of T_f·ż = e − z (e linear).
            let a = (-d / p.t_f).exp();
            let slope = (eb - ea) / d;
            self.z = eb - p.t_f * slope + (self.z - ea + p.t_f * slope) * a;
            let m = [p.c_f + u_mid / p.m_f, p.c_e - u_mid / p.m_e];
            for (chain, m) in self.chains.iter_mut().zip(m) {
                let (ne, na) = *chain;
                let ne1 = (m + (ne - m) * (-d / p.t_ne).exp()).clamp(p.a_min, 1.0);
                let target = 0.5 * (ne + ne1);
                let activating = ne > na || (ne == na && ne1 > ne);
                let t_na = if activating { p.t_naa } else { p.t_nad };
                *chain = (ne1, target + (na - target) * (-d / t_na).exp());
            }
        }
        self.t = t0 + h;
    }

    fn outputs(&self) -> (f64, f64, f64) {
        (self.u(self.e(self.t)), self.chains[0].1, self.chains[1].1)
    }
}

/// A run: elbow angle and reference as functions of time, the step sizes, and
/// optionally a gain change at a given step.
struct Case {
    name: &'static str,
    params: Params,
    y: fn(f64) -> f64,
    r: fn(f64) -> f64,
    steps: Vec<f64>,
    gains_at: Option<(usize, [f64; 3])>,
}

fn run_both(case: &Case) -> (f64, f64) {
    let (y, r) = (case.y, case.r);
    let start = Inputs {
        elbow_angle: y(0.0),
        elbow_angle_reference: r(0.0),
    };
    let mut c = Controller::new(case.params.clone(), 0.0, start).expect("valid");
    let mut reference = Reference::new(case.params.clone(), y(0.0), r(0.0));
    let (mut du, mut dn) = (0.0f64, 0.0f64);
    for (k, &h) in case.steps.iter().enumerate() {
        if let Some((at, [kp, ki, kd])) = case.gains_at {
            if k == at {
                c.set_gains(kp, ki, kd).expect("valid gains");
                reference.p.kp = kp;
                reference.p.ki = ki;
                reference.p.kd = kd;
            }
        }
        let t = c.time();
        let inputs = Inputs {
            elbow_angle: y(t),
            elbow_angle_reference: r(t),
        };
        c.do_step(inputs, h).expect("valid step");
        reference.step(inputs.elbow_angle, inputs.elbow_angle_reference, h);
        let o: Outputs = c.outputs();
        let (u, na_f, na_e) = reference.outputs();
        du = du.max((o.moment_demand - u).abs());
        dn = dn
            .max((o.flexor_activation - na_f).abs())
            .max((o.extensor_activation - na_e).abs());
    }
    (du, dn)
}

/// SplitMix64 for reproducible irregular steps.
fn irregular(seed: u64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
        })
        .collect()
}

fn rich(t: f64) -> f64 {
    use std::f64::consts::TAU;
    THETA0
        + 0.1 * (TAU * 4.0 * t + 0.3).sin()
        + 0.1 * (TAU * 1.3 * t).sin()
        + 0.08 * (TAU * 2.5 * t + 1.0).sin()
}

fn step_reference(t: f64) -> f64 {
    if t > 0.3 {
        THETA0 + 0.2
    } else {
        THETA0
    }
}

/// A reference step large enough to drive the flexor's N_e to 1 and the
/// extensor's to a_min, and to hold them there.
fn saturating_reference(t: f64) -> f64 {
    if t > 0.1 {
        THETA0 + 1.0
    } else {
        THETA0
    }
}

/// The exact stepping is within 1e-6 of a fine-step run in the activations (the
/// crate used to state 5e-5 for its 0.1 ms sub-steps, `tests/controller.rs`), and u
/// agrees to the reference's own error, over varied inputs (smooth; reference steps
/// that saturate N_e at a_min and at 1), gains (default, D-heavy, changed mid-run),
/// delays (a multiple of the step, not a multiple, none), time constants (distinct,
/// coinciding) and step sizes (1 ms, irregular 0.1–3 ms, 0.25 ms, 7 ms).
#[test]
fn matches_a_fine_step_reference() {
    let d = Params::default();
    let cases = [
        Case {
            name: "default, 1 ms",
            params: d.clone(),
            y: rich,
            r: step_reference,
            steps: vec![1e-3; 600],
            gains_at: None,
        },
        Case {
            name: "default, irregular 0.1-3 ms",
            params: d.clone(),
            y: rich,
            r: step_reference,
            steps: irregular(11, 400, 0.1e-3, 3e-3),
            gains_at: None,
        },
        Case {
            name: "T_de = 34.3 ms (kinks inside steps), D-heavy, gains changed",
            params: Params {
                t_de: 0.0343,
                kd: 4.0,
                ..d.clone()
            },
            y: rich,
            r: step_reference,
            steps: vec![1e-3; 600],
            gains_at: Some((250, [60.0, 20.0, 2.0])),
        },
        Case {
            name: "no delay, 0.25 ms",
            params: Params {
                t_de: 0.0,
                ..d.clone()
            },
            y: rich,
            r: step_reference,
            steps: vec![0.25e-3; 2000],
            gains_at: None,
        },
        Case {
            name: "default, 7 ms",
            params: d.clone(),
            y: rich,
            r: step_reference,
            steps: vec![7e-3; 90],
            gains_at: None,
        },
        Case {
            name: "T_f = T_naa, T_ne = T_nad (coinciding poles), irregular",
            params: Params {
                t_f: 0.005,
                t_ne: 0.03,
                ..d.clone()
            },
            y: rich,
            r: step_reference,
            steps: irregular(5, 400, 0.3e-3, 2.7e-3),
            gains_at: None,
        },
        Case {
            name: "saturating at 1 and a_min, irregular",
            params: d.clone(),
            y: rich,
            r: saturating_reference,
            steps: irregular(3, 300, 0.5e-3, 2e-3),
            gains_at: None,
        },
    ];
    for case in &cases {
        let (du, dn) = run_both(case);
        println!("{}: max |Δu| {du:.2e} N m, max |ΔN_a| {dn:.2e}", case.name);
        // u: the PID is exact for a piecewise-linear delayed angle in both; what is
        // left is the reference's micro-steps straddling the kinks of y_d (at the
        // sample times + T_de), an error ∝ micro-step² (measured 3e-8, 1.3e-7, 4e-7
        // at 1, 2, 4 µs on the irregular case). The former sub-steps, which also
        // straddled the kinks, were 1.7e-4 off on that case.
        assert!(du < 1e-6, "{}: u differs by {du}", case.name);
        // Measured ≤ 4.3e-8 (the saturating case; the reference's own 2 µs steps
        // are part of it). The former 0.1 ms sub-steps were 2.5e-5 to 2.1e-4 off here:
        // their error came from the sub-steps in which T_na switches or N_e meets a
        // bound, which the refinement now shrinks to pieces of 1 µs.
        assert!(dn < 1e-6, "{}: activations differ by {dn}", case.name);
    }
}

/// Unit step of the reference with k_p only: m is a step, so each chain follows the
/// analytic two-pole response (partial fractions of 1/(s(T1 s + 1)(T2 s + 1))) —
/// and the segment update is exact for it, at any step size. The former sub-steps
/// were only within ~1e-7 of it (first-order hold of the exponential N_e).
#[test]
fn reference_step_is_exact_at_any_step_size() {
    let two_pole =
        |t: f64, t1: f64, t2: f64| 1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2);
    let p = Params {
        ki: 0.0,
        kd: 0.0,
        ..Params::default()
    };
    let step = 0.05;
    let u = p.kp * step;
    let (m_f, m_e) = (p.c_f + u / p.m_f, p.c_e - u / p.m_e);
    for h in [1e-3, 7.3e-3, 0.2e-3] {
        let rest = Inputs {
            elbow_angle: THETA0,
            elbow_angle_reference: THETA0,
        };
        let mut c = Controller::new(p.clone(), 0.0, rest).expect("valid");
        while c.time() < 0.3 {
            let inputs = Inputs {
                elbow_angle_reference: THETA0 + step,
                ..rest
            };
            c.do_step(inputs, h).expect("valid step");
            let t = c.time();
            let o = c.outputs();
            let f = p.c_f + (m_f - p.c_f) * two_pole(t, p.t_ne, p.t_naa);
            let e = p.c_e + (m_e - p.c_e) * two_pole(t, p.t_ne, p.t_nad);
            assert!((o.flexor_activation - f).abs() < 1e-13, "h={h} t={t}");
            assert!((o.extensor_activation - e).abs() < 1e-13, "h={h} t={t}");
        }
    }
}
