//! One hand-made serialized state per reason `decode` refuses one, each checked for
//! the reason it gives. The expected reasons come from the format and the invariants
//! written down in docs/fmu.md ("FMU state and its serialization") and
//! docs/reliability.md, not from the decoder's code paths: every case is built to
//! break exactly one of them and to satisfy all the others (checksum, length and
//! fingerprint are resealed where the case is about the content).

use super::*;

/// Word indices of the payload (docs/fmu.md, "Payload words").
const W_STATE: usize = 0;
const W_COUNT: usize = 1;
const W_PARAM0: usize = 2; // kp; the 14 parameters in Params field order
const W_M_F: usize = W_PARAM0 + 8;
const W_START: usize = 18;
const W_STOP_FLAG: usize = 19;
const W_STOP: usize = 20;
const W_TIME: usize = 21;
const W_CTRL_FLAG: usize = 22;
const W_FLEX_ACT: usize = 28;
const W_HIST_LEN: usize = 31;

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

/// Header, payload and CRC around `body`, as `encode` writes them.
fn seal_with(version: u64, print: u64, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&print.to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

fn seal(body: &[u8]) -> Vec<u8> {
    seal_with(FORMAT_VERSION, fingerprint(), body)
}

/// The payload of `s` with word `i` replaced by `bytes`.
fn patched(s: &SlaveState, edits: &[(usize, u64)]) -> Vec<u8> {
    let mut body = payload(s);
    for &(i, w) in edits {
        body[8 * i..8 * i + 8].copy_from_slice(&w.to_le_bytes());
    }
    seal(&body)
}

fn f(x: f64) -> u64 {
    x.to_bits()
}

fn refused(bytes: &[u8], reason: &str) {
    match decode(bytes) {
        Ok(_) => panic!("accepted; expected a refusal naming \"{reason}\""),
        Err(e) => assert!(
            e.contains(reason),
            "refused for \"{e}\", expected \"{reason}\""
        ),
    }
}

/// A controller with the state `edit` makes of a stepped one's (not validated here
/// beyond what `Controller::from_state` checks itself).
fn with_controller_state(s: &SlaveState, edit: impl FnOnce(&mut ControllerState)) -> SlaveState {
    let mut out = s.clone();
    let c = s.controller.as_ref().expect("controller");
    let mut cs = c.state();
    edit(&mut cs);
    out.controller = Some(Controller::from_state(s.params.clone(), cs).expect("from_state"));
    out
}

/// The unchanged bytes of these states decode: the cases below fail for their edit,
/// not for their base.
#[test]
fn the_bases_decode() {
    let mut err_before = SlaveState::new();
    err_before.state = State::Error;
    let mut err_after = stepped(3);
    err_after.state = State::Error;
    let mut terminated = stepped(3);
    terminated.state = State::Terminated;
    for s in [
        SlaveState::new(),
        stepped(0),
        stepped(40),
        err_before,
        err_after,
        terminated,
    ] {
        let bytes = encode(&s);
        assert_eq!(encode(&decode(&bytes).expect("decodes")), bytes);
    }
}

#[test]
fn framing_checksum_version_and_model() {
    let s = stepped(5);
    let bytes = encode(&s);
    refused(&[], "shorter");
    refused(&bytes[..bytes.len() - 1], "truncated");
    let mut padded = bytes.clone();
    padded.push(0);
    refused(&padded, "truncated or padded");
    let mut flipped = bytes.clone();
    flipped[HEADER_LEN + 8 * W_TIME] ^= 0x10;
    refused(&flipped, "checksum");
    let mut magic = bytes.clone();
    magic[7] = b'?';
    refused(&magic, "magic");
    // An older (or a future) format, correctly sealed: the version is refused before
    // anything of the payload is read.
    refused(
        &seal_with(0, fingerprint(), &payload(&s)),
        "format version 0",
    );
    refused(
        &seal_with(2, fingerprint(), &payload(&s)),
        "format version 2",
    );
    // A state of another model (another GUID), correctly sealed.
    refused(
        &seal_with(FORMAT_VERSION, fingerprint() ^ 1, &payload(&s)),
        "another model",
    );
    // A payload longer than its words, correctly sealed.
    let mut long = payload(&s);
    long.extend_from_slice(&[0; 8]);
    refused(&seal(&long), "unexpected bytes");
}

/// The machine states no instance is in when its state is taken, and values that are
/// no state at all.
#[test]
fn machine_state() {
    let s = stepped(5);
    for st in [
        State::Fatal,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
    ] {
        refused(
            &patched(&s, &[(W_STATE, u64::from(st.bit()))]),
            &format!("machine state {st}"),
        );
    }
    for word in [0, 3, 1 << 9, u64::MAX] {
        refused(&patched(&s, &[(W_STATE, word)]), "not a state");
    }
    // A controller where there can be none, and none where there must be one.
    let mut inst = s.clone();
    inst.state = State::Instantiated;
    refused(&encode(&inst), "instantiated with a controller");
    let mut init = s.clone();
    init.state = State::InitializationMode;
    refused(&encode(&init), "initializationMode with a controller");
    let before = SlaveState::new();
    refused(
        &patched(&before, &[(W_STATE, u64::from(State::StepComplete.bit()))]),
        "stepComplete without a controller",
    );
    refused(
        &patched(&before, &[(W_STATE, u64::from(State::Terminated.bit()))]),
        "terminated without a controller",
    );
}

#[test]
fn words_and_flags() {
    let s = stepped(5);
    refused(&patched(&s, &[(W_COUNT, 13)]), "13 parameters");
    refused(&patched(&s, &[(W_PARAM0, f(f64::NAN))]), "parameter 0");
    refused(
        &patched(&s, &[(W_PARAM0 + 3, f(f64::INFINITY))]),
        "parameter 3",
    );
    refused(&patched(&s, &[(W_TIME, f(f64::NEG_INFINITY))]), "time");
    refused(&patched(&s, &[(W_STOP_FLAG, 2)]), "stop time flag = 2");
    refused(&patched(&s, &[(W_CTRL_FLAG, 7)]), "controller flag = 7");
    let unbounded = {
        let mut u = s.clone();
        u.stop_time = None;
        u
    };
    refused(
        &patched(&unbounded, &[(W_STOP, f(1.0))]),
        "no stop time is defined",
    );
    // -0.0 is not the 0 an undefined stop time is written as.
    refused(&patched(&unbounded, &[(W_STOP, f(-0.0))]), "no stop time");
}

/// Parameters are valid whenever a controller runs (Params::validate at
/// exitInitializationMode, tunable gains validated when set); before initialization
/// any finite value is a value the master may have set.
#[test]
fn parameters() {
    let s = stepped(5);
    refused(&patched(&s, &[(W_M_F, f(0.0))]), "m_f");
    refused(&patched(&s, &[(W_PARAM0, f(-1.0))]), "kp");
    let before = SlaveState::new();
    let bytes = patched(&before, &[(W_M_F, f(0.0))]);
    assert_eq!(
        decode(&bytes)
            .expect("stored, validated at initialization")
            .params
            .m_f,
        0.0
    );
}

#[test]
fn times() {
    let s = stepped(5); // start 0, stop 10, time 5 ms
    refused(&patched(&s, &[(W_STOP, f(-1.0))]), "before start_time");
    refused(
        &patched(&s, &[(W_START, f(0.0)), (W_STOP, f(0.004))]),
        "past stop_time",
    );
    // Before initialization the time is the start time.
    let before = SlaveState::new();
    refused(
        &patched(&before, &[(W_TIME, f(0.5))]),
        "differs from start_time",
    );
    // The FMU's clock and the controller's: 1e-6 s apart is far beyond what the
    // communication point checks allow (1e-9 s per step, not accumulated).
    refused(&patched(&s, &[(W_TIME, f(0.005 + 1e-6))]), "differ by");
    let early = with_controller_state(&s, |cs| {
        cs.time = -1.0;
        cs.history = vec![(-1.0, 1.5)];
    });
    refused(&encode(&early), "controller time -1");
}

#[test]
fn delay_line() {
    let s = stepped(50); // 50 ms > T_de = 34 ms, so the history has been pruned
    let cs = s.controller.as_ref().expect("controller").state();
    let before_start = with_controller_state(&s, |cs| cs.history.insert(0, (-0.5, 1.5)));
    // Inserted before the first sample, it is also an unpruned sample; the start-time
    // rule is checked first.
    refused(&encode(&before_start), "before start_time");
    let unpruned = with_controller_state(&s, |cs| {
        let (t, y) = cs.history[0];
        cs.history.insert(0, (t / 2.0, y));
    });
    assert!(cs.history[0].0 > 0.0, "the base was pruned");
    refused(&encode(&unpruned), "not a pruned history");
    // Word-level: the controller's own checks (Controller::from_state).
    let n = cs.history.len();
    let at_sample = |k: usize| W_HIST_LEN + 1 + 2 * k;
    refused(
        &patched(&s, &[(at_sample(n - 1), f(1.0))]),
        "after the state time",
    );
    refused(
        &patched(&s, &[(at_sample(1), f(cs.history[0].0))]),
        "not after the previous sample",
    );
    refused(
        &patched(&s, &[(W_HIST_LEN, 1 << 40)]),
        "more samples than bytes left",
    );
    refused(&patched(&s, &[(W_FLEX_ACT, f(7.0))]), "flexor.activation");
    // No samples at all: the payload ends at the length word.
    let mut body = payload(&s);
    body.truncate(8 * (W_HIST_LEN + 1));
    body[8 * W_HIST_LEN..].copy_from_slice(&0u64.to_le_bytes());
    refused(&seal(&body), "history is empty");
}
