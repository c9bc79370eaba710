//! The controller of docs/model.md §4 assembled: delay → PID → split → activation,
//! integrated over each communication step segment by segment (`segment.rs`).

use std::collections::VecDeque;

use crate::activation::ActivationState;
use crate::delay::History;
use crate::params::{validate_gains, ParamError, Params};
use crate::pid::{moment_demand, Pid};
use crate::segment::{advance_exact, Excitation, SegmentCoefficients, TimeConstants};
use crate::split::split_moment_demand;

/// Upper bound on h / max_internal_step for one [`Controller::do_step`] call: the
/// most pieces a refinement around an event may cut a segment into.
///
/// Guards the host against a call that would run (practically) forever, e.g.
/// h = 1e9 s; with the default internal step it allows h up to 1e4 s per call.
pub const MAX_SUBSTEPS_PER_STEP: u64 = 100_000_000;

/// Inputs at the current time \[rad\]; FMI holds them constant over a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs {
    /// y, the elbow flexion angle (docs/model.md §2).
    pub elbow_angle: f64,
    /// r, the reference angle.
    pub elbow_angle_reference: f64,
}

/// Outputs at [`Controller::time`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// N_a,f ∈ [a_min, 1] (docs/model.md §4.4).
    pub flexor_activation: f64,
    /// N_a,e ∈ [a_min, 1] (docs/model.md §4.4).
    pub extensor_activation: f64,
    /// u [N m] (docs/model.md §4.2).
    pub moment_demand: f64,
    /// m_f after the co-contraction baseline, before the N_e saturation (docs/model.md §4.3).
    pub flexor_excitation: f64,
    /// m_e after the co-contraction baseline, before the N_e saturation (docs/model.md §4.3).
    pub extensor_excitation: f64,
    /// y_d = y(t − T_de) \[rad\] (docs/model.md §4.1).
    pub delayed_elbow_angle: f64,
}

/// Why a [`Controller::do_step`] was refused; the controller is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("communication step h = {h} s: must be > 0")]
    NonPositiveStep { h: f64 },
    #[error("communication step h = {h} s: must be finite")]
    NonFiniteStep { h: f64 },
    #[error(
        "communication step h = {h} s: needs more than {max_substeps} internal steps of at most {max_internal_step} s"
    )]
    StepTooLarge {
        h: f64,
        max_internal_step: f64,
        max_substeps: u64,
    },
    #[error("input {name} = {value}: must be finite")]
    NonFiniteInput { name: &'static str, value: f64 },
    #[error("the controller state became non-finite in the step from t = {time} s; the step was not applied")]
    NonFiniteState { time: f64 },
}

/// Why a [`ControllerState`] was rejected by [`Controller::from_state`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("state field {field} = {value}: must be finite")]
    NonFinite { field: &'static str, value: f64 },
    #[error("state field {field} = {value}: must be in [{min}, {max}]")]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("state history is empty: it must hold at least the first received angle")]
    EmptyHistory,
    #[error("state history sample {index} = ({time} s, {angle} rad): must be finite")]
    NonFiniteSample { index: usize, time: f64, angle: f64 },
    #[error(
        "state history sample {index} at {time} s: not after the previous sample at {previous} s"
    )]
    HistoryNotIncreasing {
        index: usize,
        previous: f64,
        time: f64,
    },
    #[error("state history ends at {sample_time} s, after the state time {time} s")]
    HistoryAfterTime { sample_time: f64, time: f64 },
}

/// Why a [`Controller`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("invalid parameter: {0}")]
    Param(#[from] ParamError),
    #[error("input {name} = {value}: must be finite")]
    NonFiniteInput { name: &'static str, value: f64 },
    #[error("invalid controller state: {0}")]
    State(#[from] StateError),
}

/// Plain-data snapshot of the whole dynamic state (for FMU get/set/serialize).
///
/// Together with the [`Params`] it determines the future exactly: stepping a
/// controller rebuilt by [`Controller::from_state`] is bit-identical to
/// stepping the original.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerState {
    /// Current time \[s\].
    pub time: f64,
    /// ∫e dτ \[rad s\] (docs/model.md §4.2).
    pub integral: f64,
    /// z, the D-filter state (the error low-passed with T_f) \[rad\] (docs/model.md §4.2).
    pub d_filter: f64,
    /// r of the last step (or of construction) \[rad\]: the outputs at `time` use it.
    pub reference: f64,
    /// Flexor activation chain (docs/model.md §4.4).
    pub flexor: ActivationState,
    /// Extensor activation chain (docs/model.md §4.4).
    pub extensor: ActivationState,
    /// Delay history (time \[s\], elbow angle \[rad\]), strictly increasing in time,
    /// non-empty, newest sample at or before `time` (docs/model.md §4.1).
    pub history: Vec<(f64, f64)>,
}

/// The neuromuscular elbow controller of docs/model.md §4.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    params: Params,
    time: f64,
    reference: f64,
    pid: Pid,
    flexor: ActivationState,
    extensor: ActivationState,
    history: History,
    coefficients: CoefficientCache,
}

/// Breakpoints closer than this fraction of the step to a grid point of spacing
/// h·2⁻³² are moved onto it (at most h·2⁻³³ ≈ 1.2e-10·h). That merges the kinks that
/// rounding puts a few ulp inside a step (sample times + T_de that should fall on
/// the step boundary) with the boundary, and makes the segment lengths of a
/// recurring pattern bit-identical from step to step, so their coefficients are
/// found in the cache. Moving a kink by ε changes e by at most ε·|Δslope| over a
/// stretch of length ε, far below any other error of the scheme.
const BREAKPOINT_GRID: f64 = 4_294_967_296.0; // 2^32

/// The offset `tau` ∈ (0, h) (from the step start) of a breakpoint, on the grid of
/// h·2⁻³².
#[inline]
fn breakpoint_offset(tau: f64, h: f64) -> f64 {
    // Round to nearest by adding and removing 1.5·2⁵² (exact for |x| < 2⁵¹, here
    // x < 2³²): `f64::round` is a libm call on the baseline x86-64 target.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = tau / h * BREAKPOINT_GRID;
    ((x + MAGIC) - MAGIC) / BREAKPOINT_GRID * h
}

/// docs/model.md §4 over one segment where e is linear from `e.0` to `e.1`, with
/// u = `e.2` at its start: the PID exactly as before, each activation chain by the
/// exact segment update, refined around the events where that is not valid
/// ([`refine`]). Returns u at the segment end.
#[inline]
fn advance_segment(
    p: &Params,
    tc: &TimeConstants,
    cache: &mut CoefficientCache,
    (delta, e_a, e_b, u_a): (f64, f64, f64, f64),
    pid: &mut Pid,
    flexor: &mut ActivationState,
    extensor: &mut ActivationState,
) -> f64 {
    let k = cache.get(delta, tc);
    // u(τ) = u_a + a1·τ + a2·τ² + b·(e^{−τ/T_f} − 1) on the segment (segment.rs).
    let sigma = (e_b - e_a) / delta;
    let a1 = p.kp * sigma + p.ki * e_a;
    let a2 = 0.5 * p.ki * sigma;
    let b = p.kd / p.t_f * ((e_a - pid.z) - p.t_f * sigma);
    pid.advance(e_a, e_b, delta, &k.lag_f);
    let u_b = moment_demand(p.kp, p.ki, p.kd, p.t_f, e_b, pid);
    let (mf_a, me_a) = split_moment_demand(u_a, p.m_f, p.m_e, p.c_f, p.c_e);
    let (mf_b, me_b) = split_moment_demand(u_b, p.m_f, p.m_e, p.c_f, p.c_e);
    // The split is m_f = c_f + u/M_f, m_e = c_e − u/M_e for either sign of u.
    let excitation = |m0: f64, m_end: f64, s: f64| Excitation {
        m0,
        m_end,
        c1: s * a1,
        c2: s * a2,
        cf: s * b,
    };
    let m_f = excitation(mf_a, mf_b, 1.0 / p.m_f);
    let m_e = excitation(me_a, me_b, -1.0 / p.m_e);
    let exact_f = advance_exact(flexor, &m_f, k, p.a_min);
    let exact_e = advance_exact(extensor, &m_e, k, p.a_min);
    if !exact_f {
        refine(flexor, &m_f, delta, 1, cache, tc, p);
    }
    if !exact_e {
        refine(extensor, &m_e, delta, 1, cache, tc, p);
    }
    u_b
}

/// Pieces per refinement below the first level.
const REFINEMENT: u64 = 10;
/// Depth of the refinement: the shortest pieces are max_internal_step/REFINEMENT².
const REFINEMENT_LEVELS: u32 = 3;

/// One chain over a stretch of length `delta` on which the exact update failed
/// (N_e meets or leaves a bound, or N_e − N_a changes sign, so the time constant
/// switches, somewhere inside): cut it into pieces, of at most max_internal_step at
/// level 1 and a tenth of the piece above at the levels below, and apply the exact
/// update to each; only a piece of the last level that still contains the event
/// gets the first-order-hold sub-step of `ActivationState::advance` (the scheme
/// used before for every sub-step). So the approximate part of a step is at most
/// one piece of max_internal_step/100 per event.
fn refine(
    chain: &mut ActivationState,
    m: &Excitation,
    delta: f64,
    level: u32,
    cache: &mut CoefficientCache,
    tc: &TimeConstants,
    p: &Params,
) {
    let n = if level == 1 {
        // ≤ ceil(h / max_internal_step), which do_step bounds by MAX_SUBSTEPS_PER_STEP.
        ((delta / p.max_internal_step).ceil() as u64).max(2)
    } else {
        REFINEMENT
    };
    let piece = delta / n as f64;
    let decay = cache.get(piece, tc).lag_f.decay();
    let (mut m_start, mut decay_start) = (m.m0, 1.0);
    for j in 0..n {
        let tau0 = j as f64 * piece;
        let decay_end = decay_start * decay;
        let m_end = if j + 1 == n {
            m.m_end
        } else {
            m.at(tau0 + piece, decay_end)
        };
        let sub = m.shifted(tau0, decay_start, m_start, m_end);
        let k = cache.get(piece, tc);
        if !advance_exact(chain, &sub, k, p.a_min) {
            if level < REFINEMENT_LEVELS {
                refine(chain, &sub, piece, level + 1, cache, tc, p);
            } else {
                chain.advance(m_start, m_end, &k.substep_lags(tc), p.a_min);
            }
        }
        (m_start, decay_start) = (m_end, decay_end);
    }
}

/// Segment coefficients of the last few segment and piece lengths (a fixed step
/// uses one; a step with a kink inside two or three; the refinement around an event
/// one per level). Derived data, a pure function of δ and the fixed parameters: not
/// part of the state, and ignored by `==`.
#[derive(Clone, Debug, Default)]
struct CoefficientCache {
    entries: [Option<SegmentCoefficients>; 8],
    next: usize,
}

impl PartialEq for CoefficientCache {
    fn eq(&self, _: &CoefficientCache) -> bool {
        true
    }
}

impl CoefficientCache {
    #[inline]
    fn get(&mut self, delta: f64, tc: &TimeConstants) -> &mut SegmentCoefficients {
        let found = self
            .entries
            .iter()
            .position(|e| e.is_some_and(|k| k.delta.to_bits() == delta.to_bits()));
        let i = found.unwrap_or_else(|| {
            let i = self.next;
            self.next = (i + 1) % self.entries.len();
            self.entries[i] = Some(SegmentCoefficients::new(delta, tc));
            i
        });
        // Filled just above when it was not found.
        self.entries[i].get_or_insert_with(|| SegmentCoefficients::new(delta, tc))
    }
}

fn check_inputs(inputs: &Inputs) -> Result<(), (&'static str, f64)> {
    if !inputs.elbow_angle.is_finite() {
        return Err(("elbow_angle", inputs.elbow_angle));
    }
    if !inputs.elbow_angle_reference.is_finite() {
        return Err(("elbow_angle_reference", inputs.elbow_angle_reference));
    }
    Ok(())
}

impl Controller {
    /// Initial state at `start_time` (docs/model.md §4.5): history = the one sample
    /// (start_time, y0); ∫e = 0; D-filter at rest (D = 0 for the initial error);
    /// both activation chains at the steady state of their co-contraction
    /// input, N_e = N_a = clamp(c, a_min, 1). A model started at its reference
    /// therefore does not twitch.
    pub fn new(
        params: Params,
        start_time: f64,
        inputs: Inputs,
    ) -> Result<Controller, ControllerError> {
        params.validate()?;
        if !start_time.is_finite() {
            return Err(ControllerError::NonFiniteInput {
                name: "start_time",
                value: start_time,
            });
        }
        check_inputs(&inputs)
            .map_err(|(name, value)| ControllerError::NonFiniteInput { name, value })?;
        let e0 = inputs.elbow_angle_reference - inputs.elbow_angle;
        Ok(Controller {
            time: start_time,
            reference: inputs.elbow_angle_reference,
            pid: Pid::at_rest(e0),
            flexor: ActivationState::steady(params.c_f, params.a_min),
            extensor: ActivationState::steady(params.c_e, params.a_min),
            history: History::new(start_time, inputs.elbow_angle),
            coefficients: CoefficientCache::default(),
            params,
        })
    }

    /// Advances from `time()` = t to t + h with `inputs` (their values at t,
    /// held over the step).
    ///
    /// Records (t, elbow_angle) in the delay history, then integrates exactly over
    /// the segments between the kinks of the delayed angle (README, "Discretization");
    /// only around an event (T_na switching, N_e meeting or leaving a bound) does a
    /// chain use pieces bounded by max_internal_step. Any h > 0 works: steps that
    /// change size, or are not multiples of anything. On error nothing changes.
    pub fn do_step(&mut self, inputs: Inputs, h: f64) -> Result<(), StepError> {
        if !h.is_finite() {
            return Err(StepError::NonFiniteStep { h });
        }
        if h <= 0.0 {
            return Err(StepError::NonPositiveStep { h });
        }
        check_inputs(&inputs).map_err(|(name, value)| StepError::NonFiniteInput { name, value })?;
        let p = &self.params;
        let n_f = (h / p.max_internal_step).ceil();
        if n_f > MAX_SUBSTEPS_PER_STEP as f64 {
            return Err(StepError::StepTooLarge {
                h,
                max_internal_step: p.max_internal_step,
                max_substeps: MAX_SUBSTEPS_PER_STEP,
            });
        }
        let t0 = self.time;
        let recorded = self.history.record(t0, inputs.elbow_angle);
        let r = inputs.elbow_angle_reference;
        let tc = TimeConstants {
            t_f: p.t_f,
            t_ne: p.t_ne,
            t_naa: p.t_naa,
            t_nad: p.t_nad,
        };
        let mut pid = self.pid;
        let mut flexor = self.flexor;
        let mut extensor = self.extensor;

        // The step is cut where y_d has a kink: at the samples that the query
        // times t − T_de pass over, t ∈ (t0, t0 + h). Between them e is linear
        // and the segment update is exact (`segment.rs`).
        let s0 = t0 - p.t_de;
        let samples = self.history.samples();
        let mut next_sample = self.history.first_after(s0);
        let mut tau_a = 0.0;
        let mut e_a = r - self.history.at(s0);
        let mut u_a = moment_demand(p.kp, p.ki, p.kd, p.t_f, e_a, &pid);
        loop {
            let mut end = None;
            while let Some(&(t_s, y_s)) = samples.get(next_sample) {
                next_sample += 1;
                if t_s - s0 >= h {
                    break;
                }
                let tau = breakpoint_offset(t_s - s0, h);
                if tau >= h {
                    break;
                }
                if tau > tau_a {
                    end = Some((tau, r - y_s));
                    break;
                }
            }
            let last = end.is_none();
            // The last segment ends exactly at t0 + h, so masters land on their grid.
            let (tau_b, e_b) = end.unwrap_or_else(|| (h, r - self.history.delayed(t0 + h, p.t_de)));
            u_a = advance_segment(
                p,
                &tc,
                &mut self.coefficients,
                (tau_b - tau_a, e_a, e_b, u_a),
                &mut pid,
                &mut flexor,
                &mut extensor,
            );
            (tau_a, e_a) = (tau_b, e_b);
            if last {
                break;
            }
        }
        let u1 = u_a;

        let finite = [
            t0 + h,
            pid.integral,
            pid.z,
            u1,
            flexor.neural_excitation,
            flexor.activation,
            extensor.neural_excitation,
            extensor.activation,
        ]
        .iter()
        .all(|x| x.is_finite());
        if !finite {
            self.history.undo(recorded);
            return Err(StepError::NonFiniteState { time: t0 });
        }
        self.time = t0 + h;
        self.reference = r;
        self.pid = pid;
        self.flexor = flexor;
        self.extensor = extensor;
        self.history.prune(self.time, self.params.t_de);
        Ok(())
    }

    /// Current time \[s\].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Outputs at [`Controller::time`]; a pure function of the state.
    pub fn outputs(&self) -> Outputs {
        let p = &self.params;
        let y_d = self.history.delayed(self.time, p.t_de);
        let e = self.reference - y_d;
        let u = moment_demand(p.kp, p.ki, p.kd, p.t_f, e, &self.pid);
        let (m_f, m_e) = split_moment_demand(u, p.m_f, p.m_e, p.c_f, p.c_e);
        Outputs {
            flexor_activation: self.flexor.activation,
            extensor_activation: self.extensor.activation,
            moment_demand: u,
            flexor_excitation: m_f,
            extensor_excitation: m_e,
            delayed_elbow_angle: y_d,
        }
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Sets the PID gains (validated; unchanged on error). They act from the
    /// next output on, on all terms: u = k_p·e + k_i·∫e + k_d·(e − z)/T_f with
    /// the stored ∫e and z, so a change of k_i rescales the accumulated
    /// integral (the law as written, not a bumpless transfer).
    pub fn set_gains(&mut self, kp: f64, ki: f64, kd: f64) -> Result<(), ParamError> {
        validate_gains(kp, ki, kd)?;
        self.params.kp = kp;
        self.params.ki = ki;
        self.params.kd = kd;
        Ok(())
    }

    /// Number of samples in the delay history (bounded by ≈ T_de/h + 2).
    pub fn history_len(&self) -> usize {
        self.history.samples().len()
    }

    /// Snapshot of the whole dynamic state.
    pub fn state(&self) -> ControllerState {
        ControllerState {
            time: self.time,
            integral: self.pid.integral,
            d_filter: self.pid.z,
            reference: self.reference,
            flexor: self.flexor,
            extensor: self.extensor,
            history: self.history.samples().iter().copied().collect(),
        }
    }

    /// Rebuilds a controller from `params` and a snapshot, validating both.
    pub fn from_state(
        params: Params,
        state: ControllerState,
    ) -> Result<Controller, ControllerError> {
        params.validate()?;
        validate_state(&params, &state)?;
        Ok(Controller {
            time: state.time,
            reference: state.reference,
            pid: Pid {
                integral: state.integral,
                z: state.d_filter,
            },
            flexor: state.flexor,
            extensor: state.extensor,
            history: History::from_samples(VecDeque::from(state.history)),
            coefficients: CoefficientCache::default(),
            params,
        })
    }
}

fn validate_state(params: &Params, s: &ControllerState) -> Result<(), StateError> {
    let finite = |field: &'static str, value: f64| {
        if value.is_finite() {
            Ok(())
        } else {
            Err(StateError::NonFinite { field, value })
        }
    };
    finite("time", s.time)?;
    finite("integral", s.integral)?;
    finite("d_filter", s.d_filter)?;
    finite("reference", s.reference)?;
    let activations = [
        ("flexor.neural_excitation", s.flexor.neural_excitation),
        ("flexor.activation", s.flexor.activation),
        ("extensor.neural_excitation", s.extensor.neural_excitation),
        ("extensor.activation", s.extensor.activation),
    ];
    for (field, value) in activations {
        finite(field, value)?;
        if !(params.a_min..=1.0).contains(&value) {
            return Err(StateError::OutOfRange {
                field,
                value,
                min: params.a_min,
                max: 1.0,
            });
        }
    }
    let mut previous: Option<f64> = None;
    for (index, &(time, angle)) in s.history.iter().enumerate() {
        if !(time.is_finite() && angle.is_finite()) {
            return Err(StateError::NonFiniteSample { index, time, angle });
        }
        if let Some(previous) = previous {
            if time <= previous {
                return Err(StateError::HistoryNotIncreasing {
                    index,
                    previous,
                    time,
                });
            }
        }
        previous = Some(time);
    }
    match previous {
        None => Err(StateError::EmptyHistory),
        Some(sample_time) if sample_time > s.time => Err(StateError::HistoryAfterTime {
            sample_time,
            time: s.time,
        }),
        Some(_) => Ok(()),
    }
}
