//! The FMI 2.0 co-simulation state machine (FMI 2.0.4 §4.2.4) as bit flags, and one
//! table of the states in which each function may be called. Every entry point starts
//! with a one-line guard against its row of [`allowed`].

use std::fmt;

/// A state of the FMI 2.0 co-simulation state machine, one bit each so that a set of
/// states is a plain mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum State {
    /// After fmi2Instantiate and fmi2Reset.
    Instantiated = 1 << 0,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode = 1 << 1,
    /// After a successful initialization or fmi2DoStep.
    StepComplete = 1 << 2,
    /// Asynchronous step running; never entered (this FMU steps synchronously).
    StepInProgress = 1 << 3,
    /// After fmi2DoStep returned fmi2Discard; never entered (no step is discarded).
    StepFailed = 1 << 4,
    /// After fmi2CancelStep; never entered (no asynchronous step to cancel).
    StepCanceled = 1 << 5,
    /// After fmi2Terminate.
    Terminated = 1 << 6,
    /// After any function returned fmi2Error: recover with fmi2SetFMUstate or fmi2Reset.
    Error = 1 << 7,
    /// After fmi2Fatal (a caught panic): only fmi2FreeInstance is allowed.
    Fatal = 1 << 8,
}

impl State {
    /// Every state, in bit order (used to decode serialized states).
    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub const fn bit(self) -> u32 {
        self as u32
    }

    pub fn from_bit(bit: u32) -> Option<State> {
        State::ALL.into_iter().find(|s| s.bit() == bit)
    }

    pub const fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepInProgress => "stepInProgress",
            State::StepFailed => "stepFailed",
            State::StepCanceled => "stepCanceled",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        }
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The instance-bound FMI 2.0 functions (those without a component, fmi2GetVersion,
/// fmi2GetTypesPlatform and fmi2Instantiate, need no guard).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetValues,
    SetValues,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
}

const INST: u32 = State::Instantiated.bit();
const INIT: u32 = State::InitializationMode.bit();
const DONE: u32 = State::StepComplete.bit();
const BUSY: u32 = State::StepInProgress.bit();
const FAIL: u32 = State::StepFailed.bit();
const CANC: u32 = State::StepCanceled.bit();
const TERM: u32 = State::Terminated.bit();
const ERR: u32 = State::Error.bit();
const FATAL: u32 = State::Fatal.bit();

/// The states in which `func` may be called (FMI 2.0.4, table of §4.2.4).
/// One departure from the letter of the standard, on the safe side: fmi2FreeInstance
/// (which returns no status, so there is nothing to refuse with) is accepted in every
/// state, also fatal, so that a master can always give the memory back.
/// fmi2SetDebugLogging follows the table: refused in fatal (accepting it there was a
/// departure until the calling-sequence fuzz harness compared the FMU with the table).
pub const fn allowed(func: Func) -> u32 {
    let any_but_busy = INST | INIT | DONE | FAIL | CANC | TERM | ERR;
    match func {
        Func::SetDebugLogging => any_but_busy | BUSY,
        Func::FreeInstance => any_but_busy | BUSY | FATAL,
        Func::SetupExperiment | Func::EnterInitializationMode => INST,
        Func::ExitInitializationMode => INIT,
        Func::Terminate => DONE | FAIL,
        Func::Reset => any_but_busy,
        Func::GetValues => INIT | DONE | FAIL | CANC | TERM | ERR,
        // Inputs and parameters before and during initialization; inputs and tunable
        // parameters between steps (the per-variable rule is in instance.rs).
        Func::SetValues => INST | INIT | DONE,
        Func::GetFmuState
        | Func::SetFmuState
        | Func::FreeFmuState
        | Func::SerializedFmuStateSize
        | Func::SerializeFmuState
        | Func::DeSerializeFmuState => any_but_busy,
        Func::GetDirectionalDerivative => INIT | DONE | FAIL | CANC | TERM | ERR,
        Func::SetRealInputDerivatives => INST | INIT | DONE,
        Func::GetRealOutputDerivatives => DONE | FAIL | CANC | TERM | ERR,
        Func::DoStep => DONE,
        Func::CancelStep => BUSY,
        Func::GetStatus => DONE | BUSY | FAIL | TERM,
    }
}

/// Whether `func` may be called in `state`.
pub const fn is_allowed(func: Func, state: State) -> bool {
    allowed(func) & state.bit() != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_are_distinct_and_round_trip() {
        let mut mask = 0;
        for s in State::ALL {
            assert_eq!(mask & s.bit(), 0, "{s} shares a bit");
            mask |= s.bit();
            assert_eq!(State::from_bit(s.bit()), Some(s));
        }
        assert_eq!(State::from_bit(0), None);
        assert_eq!(State::from_bit(3), None);
    }

    /// The transitions a co-simulation master walks through, row by row of the table.
    #[test]
    fn standard_call_sequence_is_allowed() {
        use State::*;
        assert!(is_allowed(Func::SetupExperiment, Instantiated));
        assert!(is_allowed(Func::SetValues, Instantiated));
        assert!(is_allowed(Func::EnterInitializationMode, Instantiated));
        assert!(is_allowed(Func::SetValues, InitializationMode));
        assert!(is_allowed(Func::GetValues, InitializationMode));
        assert!(is_allowed(Func::ExitInitializationMode, InitializationMode));
        assert!(is_allowed(Func::DoStep, StepComplete));
        assert!(is_allowed(Func::GetFmuState, StepComplete));
        assert!(is_allowed(Func::Terminate, StepComplete));
        assert!(is_allowed(Func::Reset, Terminated));
        assert!(is_allowed(Func::FreeInstance, Terminated));
    }

    #[test]
    fn misuse_is_rejected() {
        use State::*;
        assert!(!is_allowed(Func::DoStep, Instantiated));
        assert!(!is_allowed(Func::DoStep, InitializationMode));
        assert!(!is_allowed(Func::DoStep, Terminated));
        assert!(!is_allowed(Func::DoStep, Error));
        assert!(!is_allowed(Func::GetValues, Instantiated));
        assert!(!is_allowed(Func::SetValues, Terminated));
        assert!(!is_allowed(Func::SetupExperiment, StepComplete));
        assert!(!is_allowed(
            Func::EnterInitializationMode,
            InitializationMode
        ));
        assert!(!is_allowed(Func::ExitInitializationMode, StepComplete));
        assert!(!is_allowed(Func::Terminate, Instantiated));
        assert!(!is_allowed(Func::CancelStep, StepComplete));
    }

    /// Error is recoverable only by restoring a state or resetting; fatal by nothing.
    #[test]
    fn error_and_fatal_rows() {
        assert!(is_allowed(Func::SetFmuState, State::Error));
        assert!(is_allowed(Func::Reset, State::Error));
        assert!(is_allowed(Func::GetValues, State::Error));
        for f in [
            Func::Reset,
            Func::GetValues,
            Func::SetFmuState,
            Func::DoStep,
            Func::SetValues,
        ] {
            assert!(!is_allowed(f, State::Fatal), "{f:?} in fatal");
        }
        assert!(is_allowed(Func::FreeInstance, State::Fatal));
        // The standard's table has no fatal column entry for fmi2SetDebugLogging.
        assert!(!is_allowed(Func::SetDebugLogging, State::Fatal));
    }
}
