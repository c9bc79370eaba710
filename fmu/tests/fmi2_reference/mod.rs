//! The FMI 2.0.4 co-simulation state machine as the standard writes it, for the
//! calling-sequence fuzz harness; written from the standard, not from
//! `fmu/src/states.rs`.
//!
//! Source: FMI 2.0.4, §4.2.4 "State Machine of Calling Sequence from Master to Slave",
//! the table of the functions allowed in each state (the rows below are that table's
//! rows, the columns its columns, without "start and end", where only
//! fmi2GetTypesPlatform, fmi2GetVersion and fmi2Instantiate can be called); the
//! transitions after fmi2Error and fmi2Fatal are §2.1.3 ("Status Returned by
//! Functions"). The rows were cross-checked against an independent transcription of
//! the same table (the function masks of TrickFMI's TrickFMI2ModelMasks.h, "found in
//! the state table in section 4.2.4").

/// The states of the table's columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CsState {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
}

/// Column order of [`TABLE`].
pub const COLUMNS: [CsState; 9] = [
    CsState::Instantiated,
    CsState::InitializationMode,
    CsState::StepComplete,
    CsState::StepInProgress,
    CsState::StepFailed,
    CsState::StepCanceled,
    CsState::Terminated,
    CsState::Error,
    CsState::Fatal,
];

/// One row per instance-bound function: 'x' where the standard allows the call.
/// Columns: instantiated, initializationMode, stepComplete, stepInProgress,
/// stepFailed, stepCanceled, terminated, error, fatal.
#[rustfmt::skip]
pub const TABLE: &[(&str, &str)] = &[
    //                                    I I S S S S T E F
    ("fmi2SetDebugLogging",              "xxxxxxxx."),
    ("fmi2FreeInstance",                 "xxx.xxxx."),
    ("fmi2SetupExperiment",              "x........"),
    ("fmi2EnterInitializationMode",      "x........"),
    ("fmi2ExitInitializationMode",       ".x......."),
    ("fmi2Terminate",                    "..x.x...."),
    ("fmi2Reset",                        "xxx.xxxx."),
    ("fmi2GetReal",                      ".xx.xxxx."),
    ("fmi2GetInteger",                   ".xx.xxxx."),
    ("fmi2GetBoolean",                   ".xx.xxxx."),
    ("fmi2GetString",                    ".xx.xxxx."),
    ("fmi2SetReal",                      "xxx......"),
    ("fmi2SetInteger",                   "xxx......"),
    ("fmi2SetBoolean",                   "xxx......"),
    ("fmi2SetString",                    "xxx......"),
    ("fmi2GetFMUstate",                  "xxx.xxxx."),
    ("fmi2SetFMUstate",                  "xxx.xxxx."),
    ("fmi2FreeFMUstate",                 "xxx.xxxx."),
    ("fmi2SerializedFMUstateSize",       "xxx.xxxx."),
    ("fmi2SerializeFMUstate",            "xxx.xxxx."),
    ("fmi2DeSerializeFMUstate",          "xxx.xxxx."),
    ("fmi2GetDirectionalDerivative",     ".xx.xxxx."),
    ("fmi2SetRealInputDerivatives",      "xxx......"),
    ("fmi2GetRealOutputDerivatives",     "..x.xxxx."),
    ("fmi2DoStep",                       "..x......"),
    ("fmi2CancelStep",                   "...x....."),
    ("fmi2GetStatus",                    "..xxx.x.."),
    ("fmi2GetRealStatus",                "..xxx.x.."),
    ("fmi2GetIntegerStatus",             "..xxx.x.."),
    ("fmi2GetBooleanStatus",             "..xxx.x.."),
    ("fmi2GetStringStatus",              "..xxx.x.."),
];

/// Whether the standard allows `function` in `state`.
pub fn allowed(function: &str, state: CsState) -> bool {
    let row = TABLE
        .iter()
        .find(|(f, _)| *f == function)
        .unwrap_or_else(|| panic!("{function} is not in the table"))
        .1
        .as_bytes();
    let col = COLUMNS.iter().position(|s| *s == state).expect("column");
    row[col] == b'x'
}

/// What a call must return, as far as the standard (and, where marked by the
/// harness, the FMU's documented choices) fixes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expect {
    /// fmi2OK.
    Ok,
    /// Refused with fmi2Error: a call not allowed in the state, an invalid argument.
    Error,
    /// Either answered (fmi2OK) or fmi2Discard: a status query the standard lets the
    /// slave answer or not.
    OkOrDiscard,
    /// fmi2Error or fmi2Discard: refused, the standard leaving open which (a status
    /// query with nowhere to put its answer).
    Refused,
    /// fmi2Error without a log line: the handle is no live instance, so there is no
    /// logger to report through.
    ErrorUnlogged,
}

/// The state after a call that returned `status` in `state` (§2.1.3): fmi2Error
/// leads to error, fmi2Fatal to fatal (and fatal is final); fmi2Discard from a status
/// query leaves the state as it was. `None` means "the function's own transition".
pub fn after_status(state: CsState, status: u32) -> Option<CsState> {
    const ERROR: u32 = 3;
    const FATAL: u32 = 4;
    match status {
        _ if state == CsState::Fatal => Some(CsState::Fatal),
        FATAL => Some(CsState::Fatal),
        ERROR => Some(CsState::Error),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spot checks of rows against the prose of the standard, so a typo in the table
    /// fails here rather than as a disagreement with the FMU.
    #[test]
    fn rows_match_the_prose() {
        // §4.2.3: fmi2DoStep only in stepComplete.
        assert!(allowed("fmi2DoStep", CsState::StepComplete));
        assert!(!allowed("fmi2DoStep", CsState::Error));
        // §2.1.3: after fmi2Error only restoring a state, reset or free (and reads).
        assert!(allowed("fmi2SetFMUstate", CsState::Error));
        assert!(allowed("fmi2Reset", CsState::Error));
        assert!(!allowed("fmi2SetReal", CsState::Error));
        // §2.1.3: after fmi2Fatal no function may be called.
        for (f, _) in TABLE {
            assert!(!allowed(f, CsState::Fatal), "{f}");
        }
        assert_eq!(TABLE.iter().filter(|(_, r)| r.len() != 9).count(), 0);
    }
}
