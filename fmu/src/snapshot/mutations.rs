//! Property tests of `decode` on generated states and mutated bytes.
//!
//! - Every state an instance reaches through a random sequence of operations decodes,
//!   to the same bytes when encoded again (the checks refuse nothing real).
//! - Every mutation of such a state's bytes (bit flips, overwritten or deleted or
//!   inserted bytes, truncation, padding, a word replaced) is refused: the CRC-32
//!   sees it (it detects every error of up to 3 bits and every burst up to 32 bits,
//!   and misses a random error with probability 2^-32).
//! - A mutated payload sealed again (length and CRC recomputed, as an attacker or a
//!   buggy writer would) is either refused or decodes to a state that encodes back to
//!   exactly those bytes and that an instance can run from without failing in any
//!   other way than by a refusal.
//!
//! Case counts: 1024 + 4096 + 4096 + 4096 (the figures of docs/reliability.md).

use proptest::prelude::*;

use super::*;
use crate::model_description::{Var, VARIABLES};

/// What a master can do to an instance, in the vocabulary of `SlaveState`.
#[derive(Clone, Debug)]
enum Op {
    Setup {
        start: f64,
        stop: Option<f64>,
    },
    SetAngle(f64),
    SetReference(f64),
    /// A parameter (index into the parameter variables) set to start × factor.
    SetParam(usize, f64),
    EnterInit,
    ExitInit,
    /// A step of h from the FMU's time plus `offset` × the tolerance (|offset| ≤ 1.5,
    /// so some communication points are refused and the accepted ones drift the
    /// clocks as far as allowed).
    Step {
        h: f64,
        offset: f64,
    },
    Terminate,
    /// Any refused call: the error state.
    Fail,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        (-5.0..5.0f64, proptest::option::of(0.0..20.0f64)).prop_map(|(start, d)| Op::Setup {
            start,
            stop: d.map(|d| start + d)
        }),
        (-3.0..3.0f64).prop_map(Op::SetAngle),
        (-3.0..3.0f64).prop_map(Op::SetReference),
        (
            0usize..14,
            prop_oneof![Just(0.5), Just(1.0), Just(1.5), Just(-1.0)]
        )
            .prop_map(|(i, k)| Op::SetParam(i, k)),
        Just(Op::EnterInit),
        Just(Op::ExitInit),
        Just(Op::ExitInit),
        (1e-5..5e-3f64, -1.5..1.5f64).prop_map(|(h, offset)| Op::Step { h, offset }),
        (1e-5..5e-3f64, -1.5..1.5f64).prop_map(|(h, offset)| Op::Step { h, offset }),
        (1e-5..5e-3f64, -1.5..1.5f64).prop_map(|(h, offset)| Op::Step { h, offset }),
        Just(Op::Terminate),
        Just(Op::Fail),
    ]
}

/// Applies `ops` as the FFI layer would: only in the states the table allows, and a
/// failure moves to the error state.
fn run(ops: &[Op]) -> SlaveState {
    let params: Vec<_> = VARIABLES
        .iter()
        .filter(|v| v.causality == crate::model_description::Causality::Parameter)
        .collect();
    let mut s = SlaveState::new();
    for op in ops {
        use State::*;
        let st = s.state;
        let result: Result<(), String> = match op {
            Op::Setup { start, stop } if st == Instantiated => s.setup_experiment(*start, *stop),
            Op::SetAngle(y) if matches!(st, Instantiated | InitializationMode | StepComplete) => {
                s.set_reals(&[Var::ElbowAngle.info().value_reference], &[*y])
            }
            Op::SetReference(r)
                if matches!(st, Instantiated | InitializationMode | StepComplete) =>
            {
                s.set_reals(&[Var::ElbowAngleReference.info().value_reference], &[*r])
            }
            Op::SetParam(i, k)
                if matches!(st, Instantiated | InitializationMode | StepComplete) =>
            {
                let info = params[*i];
                s.set_reals(&[info.value_reference], &[info.start.unwrap_or(1.0) * k])
            }
            Op::EnterInit if st == Instantiated => {
                s.enter_initialization_mode();
                Ok(())
            }
            Op::ExitInit if st == InitializationMode => s.exit_initialization_mode(),
            Op::Step { h, offset } if st == StepComplete => {
                let cp = s.time + offset * TIME_TOLERANCE * s.time.abs().max(1.0);
                s.do_step(cp, *h)
            }
            Op::Terminate if st == StepComplete => {
                s.state = Terminated;
                Ok(())
            }
            Op::Fail => Err("refused".into()),
            _ => Err("not allowed".into()),
        };
        if result.is_err() {
            s.state = Error;
        }
    }
    s
}

/// One mutation of a byte string; `apply` returns None when it would change nothing.
#[derive(Clone, Debug)]
enum Mutation {
    FlipBits(Vec<(usize, u8)>),
    SetByte(usize, u8),
    Truncate(usize),
    Append(Vec<u8>),
    Delete(usize, usize),
    Insert(usize, Vec<u8>),
    /// An 8-byte word (index modulo the word count) replaced.
    Word(usize, u64),
}

fn special_word() -> impl Strategy<Value = u64> {
    prop_oneof![
        any::<u64>(),
        Just(f64::NAN.to_bits()),
        Just(f64::INFINITY.to_bits()),
        Just(f64::NEG_INFINITY.to_bits()),
        Just((-1.0f64).to_bits()),
        Just(0),
        Just(1),
        Just(u64::MAX),
        (0u32..9).prop_map(|k| 1u64 << k),
        Just(1e300f64.to_bits()),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        proptest::collection::vec((any::<usize>(), 0u8..8), 1..9).prop_map(Mutation::FlipBits),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::SetByte(i, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        proptest::collection::vec(any::<u8>(), 1..64).prop_map(Mutation::Append),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..64)
        )
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<usize>(), special_word()).prop_map(|(i, w)| Mutation::Word(i, w)),
    ]
}

fn apply(m: &Mutation, bytes: &[u8]) -> Option<Vec<u8>> {
    let n = bytes.len();
    let mut b = bytes.to_vec();
    match m {
        Mutation::FlipBits(flips) => {
            for &(i, bit) in flips {
                b[i % n] ^= 1 << bit;
            }
        }
        Mutation::SetByte(i, v) => b[i % n] = *v,
        Mutation::Truncate(k) => b.truncate(k % n),
        Mutation::Append(extra) => b.extend_from_slice(extra),
        Mutation::Delete(i, k) => {
            let at = i % n;
            b.drain(at..(at + k).min(n));
        }
        Mutation::Insert(i, extra) => {
            let at = i % (n + 1);
            b.splice(at..at, extra.iter().copied());
        }
        Mutation::Word(i, w) => {
            let at = 8 * (i % (n / 8));
            b[at..at + 8].copy_from_slice(&w.to_le_bytes());
        }
    }
    // Flipping a bit twice, or writing the byte that was there, changes nothing.
    (b != bytes).then_some(b)
}

/// Header and CRC recomputed around the payload of the (mutated) bytes `b`: what the
/// checksum no longer protects against.
fn reseal(b: &[u8]) -> Option<Vec<u8>> {
    let body = b.get(HEADER_LEN..b.len().checked_sub(CRC_LEN)?)?;
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&fingerprint().to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Some(out)
}

/// Runs a decoded state on: whatever it allows must either work or be refused with a
/// message (a panic fails the test).
fn exercise(mut s: SlaveState) {
    let vrs: Vec<u32> = VARIABLES.iter().map(|v| v.value_reference).collect();
    let mut values = vec![0.0; vrs.len()];
    // Values are not checked for finiteness: Params::validate accepts e.g. M_e =
    // 5e-324 (positive), with which the excitation outputs overflow to inf; such a
    // state is reachable by fmi2SetReal as well (docs/reliability.md, "Found").
    if !matches!(s.state, State::Instantiated) {
        let _ = s.get_reals(&vrs, &mut values);
    }
    if s.state == State::StepComplete {
        for _ in 0..3 {
            if s.do_step(s.time, 1e-3).is_err() {
                break;
            }
        }
    }
}

fn base_states() -> Vec<SlaveState> {
    use Op::*;
    let step = Step {
        h: 1e-3,
        offset: 0.0,
    };
    vec![
        run(&[]),
        run(&[
            Setup {
                start: 0.5,
                stop: Some(2.0),
            },
            EnterInit,
        ]),
        run(&[EnterInit, ExitInit]),
        run(&[
            EnterInit,
            ExitInit,
            step.clone(),
            step.clone(),
            step.clone(),
        ]),
        run(&[
            EnterInit,
            ExitInit,
            SetAngle(1.2),
            step.clone(),
            step.clone(),
            Fail,
        ]),
        run(&[EnterInit, ExitInit, step.clone(), Terminate]),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    /// No false refusals: every reachable state decodes, canonically.
    #[test]
    fn every_reachable_state_round_trips(ops in proptest::collection::vec(op(), 0..80)) {
        let s = run(&ops);
        let bytes = encode(&s);
        let back = decode(&bytes);
        prop_assert!(back.is_ok(), "{:?} refused: {:?}", s.state, back.err());
        prop_assert_eq!(encode(&back.expect("checked")), bytes);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4096))]

    #[test]
    fn every_mutation_is_refused(which in 0usize..6, m in mutation()) {
        let bytes = encode(&base_states()[which]);
        if let Some(mutated) = apply(&m, &bytes) {
            prop_assert!(decode(&mutated).is_err(), "{m:?} accepted");
        }
    }

    /// Past the checksum, the content checks: what they accept is canonical and runs.
    #[test]
    fn resealed_mutations_are_refused_or_canonical(which in 0usize..6, m in mutation()) {
        let bytes = encode(&base_states()[which]);
        if let Some(sealed) = apply(&m, &bytes).as_deref().and_then(reseal) {
            if let Ok(s) = decode(&sealed) {
                prop_assert_eq!(&encode(&s), &sealed, "accepted but not canonical: {:?}", m);
                prop_assert!(check_reachable(&s).is_ok());
                exercise(s);
            }
        }
    }

    /// Arbitrary bytes, also behind the right magic and version.
    #[test]
    fn random_bytes_are_refused(mut b in proptest::collection::vec(any::<u8>(), 0..2048), framed: bool) {
        if framed && b.len() >= 16 {
            b[..8].copy_from_slice(&MAGIC);
            b[8..16].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        }
        prop_assert!(decode(&b).is_err());
    }
}
