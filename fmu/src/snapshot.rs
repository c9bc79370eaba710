//! The byte format of FMU states (fmi2SerializeFMUstate & co.); the states themselves
//! (fmi2GetFMUstate & co.) live in the handle table (`handles.rs`).
//!
//! An FMU state is a copy of the instance's [`SlaveState`]: the FMI machine state,
//! parameter and input values, the experiment's times and the controller. It excludes
//! the logger, the instance name and the master's environment pointer, which belong to
//! the instance that restores it.
//!
//! Byte format, version 1, all integers and floats little-endian, 8 bytes each except
//! the trailing CRC:
//!
//! | offset | field |
//! |---|---|
//! | 0 | magic `NMCFMUST` (8 bytes) |
//! | 8 | format version (u64) = 1 |
//! | 16 | payload length in bytes (u64) |
//! | 24 | model fingerprint: CRC-32 of the GUID (u64) |
//! | 32 | payload: a sequence of u64 / f64 words (below) |
//! | 32 + len | CRC-32 (IEEE) of all preceding bytes (u32) |
//!
//! Payload words: machine state (u64, the state's bit); number of parameters (u64) and
//! the parameters (f64, in the order of `controller::PARAMETERS`, which is `Params`
//! field order); elbow_angle, elbow_angle_reference, start_time (f64); stop time
//! defined (u64 0/1), stop_time, time (f64); controller present (u64 0/1), and if
//! present: time, integral, d_filter, reference, the flexor's and the extensor's
//! (neural_excitation, activation) (f64), the number of history samples (u64) and the
//! samples (time, angle) (f64 pairs).
//!
//! Decoding checks every one of these (magic, version, length, fingerprint, CRC, word
//! ranges, trailing bytes) and rebuilds the controller through
//! `Controller::from_state`, which validates the dynamic state; any failure is an
//! error message, never a partly restored instance.

use controller::{ActivationState, Controller, ControllerState, Params, PARAMETERS};

use crate::instance::{SlaveState, TIME_TOLERANCE};
use crate::model_description::GUID;
use crate::states::State;

pub const MAGIC: [u8; 8] = *b"NMCFMUST";
pub const FORMAT_VERSION: u64 = 1;
const HEADER_LEN: usize = 32;
const CRC_LEN: usize = 4;
/// Parameter words of a version 1 state: those of `controller::PARAMETERS`, in its order.
const N_PARAMS: u64 = 14;
// A parameter more or fewer in the table would silently change the format: it needs a
// new format version (and this count with it).
const _: () = assert!(
    PARAMETERS.len() as u64 == N_PARAMS,
    "controller::PARAMETERS changed: serialized FMU states need a new format version"
);

fn fingerprint() -> u64 {
    u64::from(crc32fast::hash(GUID.as_bytes()))
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
}

fn payload(slave_state: &SlaveState) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(256));
    w.u64(u64::from(slave_state.state.bit()));
    w.u64(N_PARAMS);
    for parameter in &PARAMETERS {
        w.f64(parameter.get(&slave_state.params));
    }
    w.f64(slave_state.elbow_angle);
    w.f64(slave_state.elbow_angle_reference);
    w.f64(slave_state.start_time);
    w.u64(u64::from(slave_state.stop_time.is_some()));
    w.f64(slave_state.stop_time.unwrap_or(0.0));
    w.f64(slave_state.time);
    match &slave_state.controller {
        None => w.u64(0),
        Some(c) => {
            w.u64(1);
            let s = c.state();
            for x in [
                s.time,
                s.integral,
                s.d_filter,
                s.reference,
                s.flexor.neural_excitation,
                s.flexor.activation,
                s.extensor.neural_excitation,
                s.extensor.activation,
            ] {
                w.f64(x);
            }
            w.u64(s.history.len() as u64);
            for (t, y) in s.history {
                w.f64(t);
                w.f64(y);
            }
        }
    }
    w.0
}

/// The serialized form of `slave_state`.
pub fn encode(slave_state: &SlaveState) -> Vec<u8> {
    let body = payload(slave_state);
    let mut out = Vec::with_capacity(HEADER_LEN + body.len() + CRC_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&fingerprint().to_le_bytes());
    out.extend_from_slice(&body);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Length of [`encode`]'s result, without building it.
pub fn encoded_len(slave_state: &SlaveState) -> usize {
    let history = slave_state
        .controller
        .as_ref()
        .map_or(0, |c| c.history_len());
    let controller_words = if slave_state.controller.is_some() {
        8 + 1 + 2 * history
    } else {
        0
    };
    let words = 1 + 1 + N_PARAMS as usize + 3 + 3 + 1 + controller_words;
    HEADER_LEN + 8 * words + CRC_LEN
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn word(&mut self, what: &str) -> Result<[u8; 8], String> {
        let end = self.pos + 8;
        let chunk = self
            .bytes
            .get(self.pos..end)
            .ok_or_else(|| format!("payload ends at byte {} while reading {what}", self.pos))?;
        self.pos = end;
        let mut w = [0u8; 8];
        w.copy_from_slice(chunk);
        Ok(w)
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        self.word(what).map(u64::from_le_bytes)
    }
    fn f64(&mut self, what: &str) -> Result<f64, String> {
        let x = f64::from_le_bytes(self.word(what)?);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} = {x}: not finite"))
        }
    }
    fn flag(&mut self, what: &str) -> Result<bool, String> {
        match self.u64(what)? {
            0 => Ok(false),
            1 => Ok(true),
            other => Err(format!("{what} = {other}: must be 0 or 1")),
        }
    }
}

/// Parses and checks a serialized state (see the module doc for the checks).
pub fn decode(bytes: &[u8]) -> Result<SlaveState, String> {
    if bytes.len() < HEADER_LEN + CRC_LEN {
        return Err(format!(
            "{} bytes: shorter than the {}-byte header and checksum",
            bytes.len(),
            HEADER_LEN + CRC_LEN
        ));
    }
    if bytes[..8] != MAGIC {
        return Err("wrong magic bytes: not a serialized state of this FMU".into());
    }
    let header_word = |i: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&bytes[8 * i..8 * i + 8]);
        u64::from_le_bytes(w)
    };
    let version = header_word(1);
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}; this FMU reads version {FORMAT_VERSION}"
        ));
    }
    let declared = header_word(2);
    let expected_total = usize::try_from(declared)
        .ok()
        .and_then(|n| n.checked_add(HEADER_LEN + CRC_LEN))
        .ok_or_else(|| format!("payload length {declared} is impossible"))?;
    if bytes.len() != expected_total {
        return Err(format!(
            "{} bytes, but the header announces {expected_total} (truncated or padded)",
            bytes.len()
        ));
    }
    let crc_at = bytes.len() - CRC_LEN;
    let mut stored = [0u8; 4];
    stored.copy_from_slice(&bytes[crc_at..]);
    let stored = u32::from_le_bytes(stored);
    let computed = crc32fast::hash(&bytes[..crc_at]);
    if stored != computed {
        return Err(format!("checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the bytes are corrupt"));
    }
    if header_word(3) != fingerprint() {
        return Err("state of another model (GUID fingerprint differs)".into());
    }

    let mut r = Reader {
        bytes: &bytes[HEADER_LEN..crc_at],
        pos: 0,
    };
    let state_bit = r.u64("machine state")?;
    let state = u32::try_from(state_bit)
        .ok()
        .and_then(State::from_bit)
        .ok_or_else(|| format!("machine state {state_bit}: not a state"))?;
    let n_params = r.u64("parameter count")?;
    if n_params != N_PARAMS {
        return Err(format!("{n_params} parameters; expected {N_PARAMS}"));
    }
    // The table reaches every field (controller's own tests), so no default survives.
    let mut params = Params::default();
    for (i, parameter) in PARAMETERS.iter().enumerate() {
        parameter.set(&mut params, r.f64(&format!("parameter {i}"))?);
    }
    let elbow_angle = r.f64("elbow_angle")?;
    let elbow_angle_reference = r.f64("elbow_angle_reference")?;
    let start_time = r.f64("start_time")?;
    let stop_defined = r.flag("stop time flag")?;
    let stop_time = r.f64("stop_time")?;
    let time = r.f64("time")?;
    let controller = if r.flag("controller flag")? {
        let mut f = [0.0; 8];
        for (i, x) in f.iter_mut().enumerate() {
            *x = r.f64(&format!("controller word {i}"))?;
        }
        let n = r.u64("history length")?;
        // Each sample takes 16 bytes: a length beyond what is left is corrupt, and
        // checking first keeps a hostile length from reserving memory.
        let left = (r.bytes.len() - r.pos) / 16;
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n <= left)
            .ok_or_else(|| format!("history length {n}: more samples than bytes left"))?;
        let mut history = Vec::with_capacity(n);
        for i in 0..n {
            history.push((
                r.f64(&format!("history[{i}].time"))?,
                r.f64(&format!("history[{i}].angle"))?,
            ));
        }
        let state = ControllerState {
            time: f[0],
            integral: f[1],
            d_filter: f[2],
            reference: f[3],
            flexor: ActivationState {
                neural_excitation: f[4],
                activation: f[5],
            },
            extensor: ActivationState {
                neural_excitation: f[6],
                activation: f[7],
            },
            history,
        };
        Some(Controller::from_state(params.clone(), state).map_err(|e| e.to_string())?)
    } else {
        None
    };
    if r.pos != r.bytes.len() {
        return Err(format!(
            "{} unexpected bytes after the payload",
            r.bytes.len() - r.pos
        ));
    }
    // One encoding per state: an undefined stop time is written as +0.0, so any other
    // word there is not a state this FMU wrote.
    if !stop_defined && stop_time.to_bits() != 0 {
        return Err(format!(
            "stop_time = {stop_time} while no stop time is defined (written as 0)"
        ));
    }
    let slave_state = SlaveState {
        state,
        params,
        elbow_angle,
        elbow_angle_reference,
        start_time,
        stop_time: stop_defined.then_some(stop_time),
        time,
        controller,
    };
    check_reachable(&slave_state)?;
    Ok(slave_state)
}

/// The invariants every state an instance can be in satisfies (so every state that
/// fmi2GetFMUstate can capture), beyond each field being well-formed, which `decode`
/// and `Controller::from_state` check. A state that breaks one was never an instance's
/// state, whatever its checksum: restoring it would put the instance somewhere no
/// sequence of calls leads.
///
/// Each rule names where it comes from in `instance.rs` / `ffi.rs`.
pub fn check_reachable(s: &SlaveState) -> Result<(), String> {
    // The machine states an instance can be in when fmi2GetFMUstate runs: the table
    // refuses it in fatal, and stepInProgress, stepFailed, stepCanceled are never
    // entered (states.rs).
    let controller_expected = match s.state {
        State::Instantiated | State::InitializationMode => Some(false),
        State::StepComplete | State::Terminated => Some(true),
        // Error is entered from any state, before or after initialization.
        State::Error => None,
        State::StepInProgress | State::StepFailed | State::StepCanceled | State::Fatal => {
            return Err(format!(
                "machine state {}: no instance of this FMU is in it when its state is taken",
                s.state
            ));
        }
    };
    // The controller exists from a successful fmi2ExitInitializationMode until
    // fmi2Reset; stepComplete and terminated come after the first, instantiated and
    // initializationMode only before it.
    if let Some(expected) = controller_expected {
        if s.controller.is_some() != expected {
            return Err(format!(
                "machine state {} {} a controller",
                s.state,
                if expected { "without" } else { "with" }
            ));
        }
    }
    // setup_experiment: stopTime >= startTime.
    if let Some(stop) = s.stop_time {
        if stop < s.start_time {
            return Err(format!(
                "stop_time = {stop} before start_time = {}",
                s.start_time
            ));
        }
        // do_step refuses a step past the stop time beyond this tolerance.
        if s.time > stop + TIME_TOLERANCE * stop.abs().max(1.0) {
            return Err(format!("time = {} past stop_time = {stop}", s.time));
        }
    }
    let Some(c) = &s.controller else {
        // Before initialization the FMU's time is the start time (setup_experiment,
        // enter_initialization_mode), bit for bit.
        if s.time.to_bits() != s.start_time.to_bits() {
            return Err(format!(
                "time = {} differs from start_time = {} before initialization",
                s.time, s.start_time
            ));
        }
        return Ok(());
    };
    // Controller::from_state has validated the parameters (Params::validate), the
    // finiteness and ranges of the dynamic state and the order of the history; what
    // ties the controller to the rest of the slave state is checked here.
    let cs = c.state();
    // The controller starts at start_time and only moves forward (h > 0).
    if cs.time < s.start_time {
        return Err(format!(
            "controller time {} before start_time = {}",
            cs.time, s.start_time
        ));
    }
    // do_step checks the communication point against both clocks, so they differ by
    // at most one tolerance plus rounding: twice the tolerance at the largest |t| of
    // the run (times increase from start_time, so that is |start_time| or |time|).
    let scale = 1f64.max(s.start_time.abs()).max(s.time.abs());
    let drift = (s.time - cs.time).abs();
    if drift > 2.0 * TIME_TOLERANCE * scale {
        return Err(format!(
            "time = {} and controller time = {} differ by {drift:e}: more than the steps allow",
            s.time, cs.time
        ));
    }
    // The delay line: the first sample is (start_time, y0) and later ones are recorded
    // at the controller's times, so none is before start_time (nor, checked by
    // from_state, after the controller's time); pruning (controller::delay) keeps at
    // most one sample at or before time - T_de.
    if let Some(&(t0, _)) = cs.history.first() {
        if t0 < s.start_time {
            return Err(format!(
                "delay-line sample at {t0} before start_time = {}",
                s.start_time
            ));
        }
    }
    if let Some(&(t1, _)) = cs.history.get(1) {
        if t1 <= cs.time - s.params.t_de {
            return Err(format!(
                "delay line holds samples older than needed (second sample at {t1}, cutoff {}): not a pruned history",
                cs.time - s.params.t_de
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod mutations;
#[cfg(test)]
mod refusals;

#[cfg(test)]
mod tests {
    use super::*;

    fn stepped(n: usize) -> SlaveState {
        let mut c = SlaveState::new();
        c.setup_experiment(0.0, Some(10.0)).expect("setup");
        c.enter_initialization_mode();
        c.exit_initialization_mode().expect("init");
        for k in 0..n {
            c.elbow_angle = 1.5 - 0.001 * k as f64;
            c.do_step(c.time, 1e-3).expect("step");
        }
        c
    }

    fn same(a: &SlaveState, b: &SlaveState) {
        assert_eq!(a.state, b.state);
        assert_eq!(a.params, b.params);
        assert_eq!(a.elbow_angle.to_bits(), b.elbow_angle.to_bits());
        assert_eq!(a.time.to_bits(), b.time.to_bits());
        assert_eq!(a.stop_time, b.stop_time);
        assert_eq!(
            a.controller.as_ref().map(Controller::state),
            b.controller.as_ref().map(Controller::state)
        );
    }

    #[test]
    fn round_trip_before_and_after_init() {
        for slave_state in [SlaveState::new(), stepped(0), stepped(50)] {
            let bytes = encode(&slave_state);
            assert_eq!(bytes.len(), encoded_len(&slave_state));
            let back = decode(&bytes).expect("decodes");
            same(&slave_state, &back);
            // Encoding is deterministic: same state, same bytes.
            assert_eq!(encode(&back), bytes);
        }
    }

    /// The restored copy continues bit-identically.
    #[test]
    fn restored_state_continues_identically() {
        let mut a = stepped(40);
        let mut b = decode(&encode(&a)).expect("decodes");
        for k in 0..60 {
            let y = 1.4 + 0.002 * k as f64;
            a.elbow_angle = y;
            b.elbow_angle = y;
            a.do_step(a.time, 1e-3).expect("a");
            b.do_step(b.time, 1e-3).expect("b");
            let (oa, ob) = (
                a.controller.as_ref().map(|c| c.outputs()),
                b.controller.as_ref().map(|c| c.outputs()),
            );
            assert_eq!(format!("{oa:?}"), format!("{ob:?}"));
        }
    }

    #[test]
    fn every_truncation_is_rejected() {
        let bytes = encode(&stepped(10));
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "prefix of {n} bytes accepted");
        }
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let bytes = encode(&stepped(10));
        for i in 0..bytes.len() {
            for bit in [0u8, 3, 7] {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(
                    decode(&b).is_err(),
                    "flip of bit {bit} in byte {i} accepted"
                );
            }
        }
    }

    #[test]
    fn clear_messages() {
        let bytes = encode(&stepped(5));
        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(decode(&b).unwrap_err().contains("magic"));
        let mut b = bytes.clone();
        b[8] = 2;
        assert!(decode(&b).unwrap_err().contains("version"));
        let mut b = bytes.clone();
        let mid = b.len() / 2;
        b[mid] ^= 0xff;
        assert!(decode(&b).unwrap_err().contains("checksum"));
        assert!(decode(&bytes[..bytes.len() - 1])
            .unwrap_err()
            .contains("truncated"));
        assert!(decode(&[]).unwrap_err().contains("shorter"));
    }

    /// A state with a valid checksum but impossible content (here: an activation of 7)
    /// is refused by the controller's own state validation.
    #[test]
    fn semantically_invalid_payload_is_rejected() {
        let slave_state = stepped(5);
        let mut body = payload(&slave_state);
        // Offset of flexor.activation: state, count, 14 params, 6 words, flag, 5 words.
        let at = 8 * (1 + 1 + 14 + 6 + 1 + 5);
        body[at..at + 8].copy_from_slice(&7.0f64.to_le_bytes());
        let mut out = Vec::new();
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&fingerprint().to_le_bytes());
        out.extend_from_slice(&body);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        let err = decode(&out).unwrap_err();
        assert!(err.contains("flexor.activation"), "{err}");
    }

    /// Parameters with pairwise different values, so that two parameters swapped in the
    /// serialization order cannot go unnoticed (the defaults have t_naa = a_min = 0.005).
    fn distinct_params() -> Params {
        Params {
            kp: 30.0,
            ki: 90.0,
            kd: 2.0,
            t_f: 0.004,
            t_de: 0.003,
            t_ne: 0.04,
            t_naa: 0.006,
            t_nad: 0.025,
            m_f: 70.0,
            m_e: 40.0,
            c_f: 0.03,
            c_e: 0.06,
            a_min: 0.007,
            max_internal_step: 2.5e-4,
        }
    }

    /// Five 1 ms steps with [`distinct_params`] and a moving angle: a short history
    /// (T_de = 3 ms) keeps the pinned bytes below small.
    fn distinct_params_state() -> SlaveState {
        let mut c = SlaveState::new();
        c.params = distinct_params();
        c.setup_experiment(0.0, Some(1.0)).expect("setup");
        c.enter_initialization_mode();
        c.elbow_angle = 1.5;
        c.elbow_angle_reference = 1.55;
        c.exit_initialization_mode().expect("init");
        for k in 0..5 {
            c.elbow_angle = 1.5 + 0.01 * k as f64;
            c.do_step(c.time, 1e-3).expect("step");
        }
        c
    }

    /// `encode(&distinct_params_state())` as written by this module's format version 1
    /// when the parameters were still serialized by a hand-written list (kp, ki, kd, t_f,
    /// t_de, t_ne, t_naa, t_nad, m_f, m_e, c_f, c_e, a_min, max_internal_step), in hex,
    /// 32 bytes a line.
    const VERSION_1_STATE_HEX: [&str; 11] = [
        "4e4d43464d55535401000000000000003001000000000000055b6cb200000000",
        "04000000000000000e000000000000000000000000003e400000000000805640",
        "0000000000000040fca9f1d24d62703ffa7e6abc7493683f7b14ae47e17aa43f",
        "fa7e6abc7493783f9a9999999999993f00000000008051400000000000004440",
        "b81e85eb51b89e3fb81e85eb51b8ae3f79e9263108ac7c3ffca9f1d24d62303f",
        "a4703d0ad7a3f83fcdccccccccccf83f00000000000000000100000000000000",
        "000000000000f03f7b14ae47e17a743f01000000000000007b14ae47e17a743f",
        "e1e6c6f484252e3fe31aa491126ba73fcdccccccccccf83f9f5a883ac40a9e3f",
        "a8b7417fe2419f3f4b4a62e62d50af3fce171501bf98ae3f0300000000000000",
        "fca9f1d24d62603f52b81e85eb51f83ffa7e6abc7493683f7b14ae47e17af83f",
        "fca9f1d24d62703fa4703d0ad7a3f83f6ccf4c7d",
    ];

    fn version_1_state() -> Vec<u8> {
        let hex = VERSION_1_STATE_HEX.concat();
        (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex digit pair"))
            .collect()
    }

    /// States serialized before stay readable, and the same state still gives the same
    /// bytes: the format is pinned, not just self-consistent.
    ///
    /// The pinned bytes were written when the controller integrated with first-order-hold
    /// sub-steps (here of 0.25 ms, `distinct_params`); it now steps exactly
    /// (controller/README.md, "Discretization"), so the same five steps give activations
    /// that differ by the old sub-steps' error (measured 3.6e-6 in N_e: the D-term's
    /// kick, an exponential with T_f = 4 ms, was taken as linear over 0.25 ms) and an
    /// ulp-level d_filter. Everything else is the same to the bit.
    #[test]
    fn a_pinned_version_1_state_decodes_and_encodes_to_the_same_bytes() {
        let bytes = version_1_state();
        let decoded = decode(&bytes).expect("a version 1 state decodes");
        // Field by field: a parameter read into the wrong field fails here.
        assert_eq!(decoded.params, distinct_params());
        assert_eq!(encode(&decoded), bytes);

        let stepped = distinct_params_state();
        let (old, new) = match (&decoded.controller, &stepped.controller) {
            (Some(a), Some(b)) => (a.state(), b.state()),
            _ => panic!("both states hold a controller"),
        };
        let integrated = |s: &ControllerState| {
            [
                s.d_filter,
                s.flexor.neural_excitation,
                s.flexor.activation,
                s.extensor.neural_excitation,
                s.extensor.activation,
            ]
        };
        let tolerances = [1e-15, 1e-5, 1e-5, 1e-5, 1e-5];
        for ((a, b), tol) in integrated(&old)
            .iter()
            .zip(integrated(&new))
            .zip(tolerances)
        {
            assert!((a - b).abs() <= tol, "{a} vs {b}");
        }
        // The rest to the bit: with the integrated values of the new stepping put in, the
        // controller states are equal.
        let mut old_with_new_values = old.clone();
        old_with_new_values.d_filter = new.d_filter;
        old_with_new_values.flexor = new.flexor;
        old_with_new_values.extensor = new.extensor;
        assert_eq!(old_with_new_values, new);
        let mut without_controller = (decoded.clone(), stepped.clone());
        without_controller.0.controller = None;
        without_controller.1.controller = None;
        same(&without_controller.0, &without_controller.1);
    }

    /// The parameter words of the pinned bytes, read at their offsets (header, machine
    /// state, count) without the decoder: the order is the one written down in the module
    /// doc, `Params` field order.
    #[test]
    fn pinned_parameter_words_are_in_params_field_order() {
        let bytes = version_1_state();
        let word = |i: usize| {
            let at = HEADER_LEN + 8 * i;
            let mut w = [0u8; 8];
            w.copy_from_slice(&bytes[at..at + 8]);
            w
        };
        assert_eq!(u64::from_le_bytes(word(1)), 14, "parameter count");
        let p = distinct_params();
        let expected = [
            p.kp,
            p.ki,
            p.kd,
            p.t_f,
            p.t_de,
            p.t_ne,
            p.t_naa,
            p.t_nad,
            p.m_f,
            p.m_e,
            p.c_f,
            p.c_e,
            p.a_min,
            p.max_internal_step,
        ];
        for (i, x) in expected.iter().enumerate() {
            assert_eq!(
                f64::from_le_bytes(word(2 + i)).to_bits(),
                x.to_bits(),
                "parameter {i}"
            );
        }
    }
}
