//! The exported FMI 2.0 C API (common and co-simulation functions).
//!
//! Every instance-bound function goes through [`call`]: it looks the component up in
//! the handle table (`handles.rs`; NULL, freed and foreign values are refused there,
//! never dereferenced), traces the call under logCalls, checks the state machine table of
//! `states.rs` (one line per function), runs the body inside `catch_unwind`, and turns a
//! failure into one log line plus fmi2Error (the instance enters the error state, as FMI
//! 2.0 prescribes after fmi2Error) or a panic into fmi2Fatal. A status query the FMU
//! cannot answer is not a failure: one line and fmi2Discard, the state unchanged. Pointers from the master
//! are checked for NULL before any read or write; arrays are read through slices of the
//! length the master gives.

// The safety contract of every `unsafe extern "C"` function here is the FMI 2.0
// standard itself (valid pointers of the documented lengths for the arrays, strings
// and out-parameters); misuse that can be detected (NULL, foreign or freed handles,
// wrong state) is rejected at run time. Handles (fmi2Component, fmi2FMUstate) are
// never dereferenced, so any value is safe there.
#![allow(clippy::missing_safety_doc)]
// Argument names are those of fmi2Functions.h, so the code reads against the standard.
#![allow(non_snake_case)]

use std::any::Any;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi2::*;

use crate::handles::{self, handle_of, pointer_of, Handle};
use crate::instance::{Instance, SlaveState};
use crate::logger::{Category, Logger};
use crate::model_description::GUID;
use crate::snapshot;
use crate::states::{is_allowed, Func, State};

const OK: fmi2Status = fmi2Status_fmi2OK;
const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2Status_fmi2Fatal;

type Outcome = Result<fmi2Status, String>;

fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_owned()
    }
}

/// Records an error on the instance: one log line, and the error state (fatal stays).
fn fail(inst: &mut Instance, message: &str) {
    inst.logger.log(ERROR, Category::StatusError, message);
    if inst.slave_state.state != State::Fatal {
        inst.slave_state.state = State::Error;
    }
}

/// The frame of every instance-bound entry point (see the module doc).
unsafe fn call(
    c: fmi2Component,
    func: Func,
    name: &str,
    trace: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance) -> Outcome,
) -> fmi2Status {
    // An unknown handle (NULL, freed, foreign, an FMU state) or an instance already in
    // a call has no logger we may use: fmi2Error, nothing logged (docs/fmu.md).
    handles::with_instance(handle_of(c), |inst| run(inst, func, name, trace, body)).unwrap_or(ERROR)
}

/// The part of [`call`] that runs with the instance locked.
fn run(
    inst: &mut Instance,
    func: Func,
    name: &str,
    trace: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance) -> Outcome,
) -> fmi2Status {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if inst.logger.enabled(Category::Calls) {
            inst.logger
                .log(OK, Category::Calls, &format!("{name}({})", trace()));
        }
        let state = inst.slave_state.state;
        if !is_allowed(func, state) {
            return Err(format!("not allowed in state {state}"));
        }
        body(inst)
    }));
    match result {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            // Nothing may unwind into the master, not even from formatting or logging.
            if catch_unwind(AssertUnwindSafe(|| {
                fail(inst, &format!("{name}: {message}"))
            }))
            .is_err()
            {
                inst.slave_state.state = State::Fatal;
                return FATAL;
            }
            ERROR
        }
        Err(payload) => {
            inst.slave_state.state = State::Fatal;
            let text = format!(
                "{name}: internal error (panic): {}",
                panic_text(payload.as_ref())
            );
            // Logging itself must not unwind into the master.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.logger.log(FATAL, Category::StatusError, &text)
            }));
            FATAL
        }
    }
}

/// A master string, or an error naming the argument.
unsafe fn string_arg<'a>(p: fmi2String, what: &str) -> Result<std::borrow::Cow<'a, str>, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: non-NULL, and FMI strings are NUL-terminated.
    Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy())
}

/// A master array of `n` elements as a slice (empty for n = 0 whatever the pointer).
unsafe fn slice_arg<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but n = {n}"));
    }
    // SAFETY: non-NULL; the master guarantees n valid elements.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn slice_arg_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but n = {n}"));
    }
    // SAFETY: as in `slice_arg`, and the master gives us the array to write.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn event(inst: &Instance, message: &str) {
    if inst.logger.enabled(Category::Events) {
        inst.logger.log(OK, Category::Events, message);
    }
}

// ---------------------------------------------------------------------------------
// Common functions
// ---------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SetDebugLogging,
            "fmi2SetDebugLogging",
            || format!("loggingOn={loggingOn}, nCategories={nCategories}"),
            |inst| {
                let pointers = slice_arg(categories, nCategories, "categories")?;
                let mut names = Vec::with_capacity(pointers.len());
                for (i, &p) in pointers.iter().enumerate() {
                    names.push(string_arg(p, &format!("categories[{i}]"))?);
                }
                let names: Vec<&str> = names.iter().map(|n| n.as_ref()).collect();
                inst.logger.set_debug_logging(loggingOn != 0, &names)?;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL; the master's callback struct outlives the instance (FMI 2.0).
        let functions = unsafe { &*functions };
        let name = if instanceName.is_null() {
            String::new()
        } else {
            // SAFETY: non-NULL, NUL-terminated.
            unsafe { CStr::from_ptr(instanceName) }
                .to_string_lossy()
                .into_owned()
        };
        let logger = Logger::new(
            functions.logger,
            functions.componentEnvironment,
            &name,
            loggingOn != 0,
        );
        let refuse = |message: String| {
            logger.log(
                ERROR,
                Category::StatusError,
                &format!("fmi2Instantiate: {message}"),
            );
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        if fmuType != fmi2Type_fmi2CoSimulation {
            return refuse(format!(
                "fmuType = {fmuType}: this FMU supports co-simulation only"
            ));
        }
        // SAFETY: string_arg checks NULL.
        match unsafe { string_arg(fmuGUID, "fmuGUID") } {
            Err(e) => return refuse(e),
            Ok(guid) if guid != GUID => {
                return refuse(format!("fmuGUID = {guid} does not match this FMU's {GUID}"));
            }
            Ok(_) => {}
        }
        if logger.enabled(Category::Calls) {
            logger.log(
                OK,
                Category::Calls,
                &format!("fmi2Instantiate(instanceName={name}, loggingOn={loggingOn})"),
            );
        }
        // The master gets a handle from the table, not the instance's address.
        let instance = Instance::new(logger);
        match handles::insert_instance(instance) {
            Some(h) => pointer_of(h),
            None => std::ptr::null_mut(),
        }
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// Frees a live instance and the FMU states it owns; any other value (NULL, freed,
/// foreign) is a no-op: the function returns nothing, and an unknown handle has no
/// logger to report through.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(|| {
        // In use only if a call on it is running (another thread, or its own logger
        // callback): then nothing is logged, and that call drops it when it returns.
        if let Some(handles::Removed::Idle(inst)) = handles::remove_instance(handle_of(c)) {
            if inst.logger.enabled(Category::Calls) {
                inst.logger.log(OK, Category::Calls, "fmi2FreeInstance()");
            }
        }
    });
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SetupExperiment,
            "fmi2SetupExperiment",
            || {
                format!(
                    "toleranceDefined={toleranceDefined}, tolerance={tolerance}, startTime={startTime}, \
                     stopTimeDefined={stopTimeDefined}, stopTime={stopTime}"
                )
            },
            |inst| {
                // The tolerance is not used: the controller's accuracy is set by
                // max_internal_step and its filters are discretized exactly.
                inst.slave_state
                    .setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))?;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::EnterInitializationMode,
            "fmi2EnterInitializationMode",
            String::new,
            |inst| {
                inst.slave_state.enter_initialization_mode();
                event(inst, "entered initialization mode");
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::ExitInitializationMode,
            "fmi2ExitInitializationMode",
            String::new,
            |inst| {
                inst.slave_state.exit_initialization_mode()?;
                event(
                    inst,
                    &format!("initialized at t = {}; stepComplete", inst.slave_state.time),
                );
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, Func::Terminate, "fmi2Terminate", String::new, |inst| {
            inst.slave_state.state = State::Terminated;
            event(
                inst,
                &format!("terminated at t = {}", inst.slave_state.time),
            );
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, Func::Reset, "fmi2Reset", String::new, |inst| {
            inst.slave_state = SlaveState::new();
            event(inst, "reset to the start values; instantiated");
            Ok(OK)
        })
    }
}

// ---------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetValues,
            "fmi2GetReal",
            || format!("nvr={nvr}"),
            |inst| {
                let vrs = slice_arg(vr, nvr, "vr")?;
                let values = slice_arg_mut(value, nvr, "value")?;
                inst.slave_state.get_reals(vrs, values)?;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SetValues,
            "fmi2SetReal",
            || {
                // Only formatted under logCalls; bad pointers are reported by the body.
                match (slice_arg(vr, nvr, "vr"), slice_arg(value, nvr, "value")) {
                    (Ok(v), Ok(x)) => format!("vr={v:?}, value={x:?}"),
                    _ => format!("nvr={nvr}"),
                }
            },
            |inst| {
                let vrs = slice_arg(vr, nvr, "vr")?;
                let values = slice_arg(value, nvr, "value")?;
                inst.slave_state.set_reals(vrs, values)?;
                Ok(OK)
            },
        )
    }
}

/// Integer, Boolean and String access: this FMU has no such variables, so any value
/// reference is unknown; an empty request succeeds.
unsafe fn no_variables_of_type(
    c: fmi2Component,
    func: Func,
    name: &str,
    vr: *const fmi2ValueReference,
    nvr: usize,
) -> fmi2Status {
    unsafe {
        call(
            c,
            func,
            name,
            || format!("nvr={nvr}"),
            |_| {
                let vrs = slice_arg(vr, nvr, "vr")?;
                match vrs.first() {
                    None => Ok(OK),
                    Some(v) => Err(format!(
                        "unknown value reference {v} (this FMU has Real variables only)"
                    )),
                }
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::GetValues, "fmi2GetInteger", vr, nvr) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::GetValues, "fmi2GetBoolean", vr, nvr) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::GetValues, "fmi2GetString", vr, nvr) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Integer,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::SetValues, "fmi2SetInteger", vr, nvr) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::SetValues, "fmi2SetBoolean", vr, nvr) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2String,
) -> fmi2Status {
    unsafe { no_variables_of_type(c, Func::SetValues, "fmi2SetString", vr, nvr) }
}

// ---------------------------------------------------------------------------------
// FMU state: get, set, free, serialize
// ---------------------------------------------------------------------------------

/// Stores `slave_state` in `*slot`: under the FMU state already there (FMI 2.0 allows
/// the master to pass a previous state back for reuse), or under a new handle; the
/// state then belongs to instance `owner`.
unsafe fn store_snapshot(
    slot: *mut fmi2FMUstate,
    owner: Handle,
    slave_state: SlaveState,
) -> Result<(), String> {
    if slot.is_null() {
        return Err("FMUstate is NULL".into());
    }
    // SAFETY: non-NULL pointer to the master's fmi2FMUstate variable (FMI 2.0).
    let current = unsafe { *slot };
    if current.is_null() {
        let h = handles::insert_state(owner, slave_state).ok_or("no FMU state handle left")?;
        // SAFETY: as above.
        unsafe { *slot = pointer_of(h) };
        return Ok(());
    }
    if handles::replace_state(handle_of(current), owner, slave_state) {
        Ok(())
    } else {
        Err("*FMUstate is neither NULL nor an FMU state of this FMU (unknown or freed)".into())
    }
}

/// The live FMU state behind `s`.
fn live_state(s: fmi2FMUstate) -> Result<std::sync::Arc<SlaveState>, String> {
    handles::state(handle_of(s))
        .ok_or_else(|| "FMUstate is NULL or not an FMU state of this FMU (unknown or freed)".into())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    let owner = handle_of(c);
    unsafe {
        call(
            c,
            Func::GetFmuState,
            "fmi2GetFMUstate",
            String::new,
            |inst| {
                store_snapshot(FMUstate, owner, inst.slave_state.clone())?;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SetFmuState,
            "fmi2SetFMUstate",
            String::new,
            |inst| {
                let state = live_state(FMUstate)?;
                inst.slave_state = SlaveState::clone(&state);
                event(
                    inst,
                    &format!(
                        "FMU state restored: t = {}, state {}",
                        inst.slave_state.time, inst.slave_state.state
                    ),
                );
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::FreeFmuState,
            "fmi2FreeFMUstate",
            String::new,
            |_| {
                if FMUstate.is_null() {
                    return Err("FMUstate is NULL".into());
                }
                let current = *FMUstate;
                if current.is_null() {
                    return Ok(OK); // nothing to free
                }
                if !handles::remove_state(handle_of(current)) {
                    return Err(
                        "*FMUstate is not an FMU state of this FMU (unknown or freed)".into(),
                    );
                }
                *FMUstate = std::ptr::null_mut();
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SerializedFmuStateSize,
            "fmi2SerializedFMUstateSize",
            String::new,
            |_| {
                let state = live_state(FMUstate)?;
                if size.is_null() {
                    return Err("size is NULL".into());
                }
                *size = snapshot::encoded_len(&state);
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::SerializeFmuState,
            "fmi2SerializeFMUstate",
            || format!("size={size}"),
            |_| {
                let state = live_state(FMUstate)?;
                let bytes = snapshot::encode(&state);
                if size < bytes.len() {
                    return Err(format!(
                        "buffer of {size} bytes is too small: the state needs {}",
                        bytes.len()
                    ));
                }
                let out =
                    slice_arg_mut(serializedState as *mut u8, bytes.len(), "serializedState")?;
                out.copy_from_slice(&bytes);
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    let owner = handle_of(c);
    unsafe {
        call(
            c,
            Func::DeSerializeFmuState,
            "fmi2DeSerializeFMUstate",
            || format!("size={size}"),
            |inst| {
                let bytes = slice_arg(serializedState as *const u8, size, "serializedState")?;
                let slave_state = snapshot::decode(bytes)
                    .map_err(|e| format!("serialized state rejected: {e}"))?;
                store_snapshot(FMUstate, owner, slave_state)?;
                event(inst, &format!("FMU state deserialized ({size} bytes)"));
                Ok(OK)
            },
        )
    }
}

// ---------------------------------------------------------------------------------
// Capabilities not offered (not declared in modelDescription.xml)
// ---------------------------------------------------------------------------------

unsafe fn unsupported(c: fmi2Component, func: Func, name: &str, why: &'static str) -> fmi2Status {
    unsafe {
        call(c, func, name, String::new, |_| {
            Err(format!("not supported: {why}"))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        unsupported(
            c,
            Func::GetDirectionalDerivative,
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative is false",
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        unsupported(
            c,
            Func::SetRealInputDerivatives,
            "fmi2SetRealInputDerivatives",
            "canInterpolateInputs is false (inputs are held over a step)",
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        unsupported(
            c,
            Func::GetRealOutputDerivatives,
            "fmi2GetRealOutputDerivatives",
            "maxOutputDerivativeOrder is 0",
        )
    }
}

// ---------------------------------------------------------------------------------
// Co-simulation
// ---------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::DoStep,
            "fmi2DoStep",
            || {
                format!(
                    "currentCommunicationPoint={currentCommunicationPoint}, communicationStepSize={communicationStepSize}, \
                     noSetFMUStatePriorToCurrentPoint={noSetFMUStatePriorToCurrentPoint}"
                )
            },
            |inst| {
                inst.slave_state
                    .do_step(currentCommunicationPoint, communicationStepSize)?;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe {
        unsupported(
            c,
            Func::CancelStep,
            "fmi2CancelStep",
            "fmi2DoStep is synchronous, there is no step to cancel",
        )
    }
}

/// The status kinds of FMI 2.0 (fmi2StatusKind), by name, for messages.
fn status_kind_name(s: fmi2StatusKind) -> Option<&'static str> {
    #[allow(non_upper_case_globals)]
    match s {
        fmi2StatusKind_fmi2DoStepStatus => Some("fmi2DoStepStatus"),
        fmi2StatusKind_fmi2PendingStatus => Some("fmi2PendingStatus"),
        fmi2StatusKind_fmi2LastSuccessfulTime => Some("fmi2LastSuccessfulTime"),
        fmi2StatusKind_fmi2Terminated => Some("fmi2Terminated"),
        _ => None,
    }
}

/// A status query this FMU cannot answer. A slave that cannot give the requested
/// status returns fmi2Discard (FMI 2.0 §2.1.3 and the status functions of §4.2.3,
/// as the Reference FMUs do); the instance stays usable (no state change), and one
/// line says why. A value that is no fmi2StatusKind at all is an invalid argument
/// (fmi2Error).
fn cannot_give(inst: &Instance, func: &str, s: fmi2StatusKind, why: &str) -> Outcome {
    let Some(kind) = status_kind_name(s) else {
        return Err(format!("{s} is not an fmi2StatusKind (0..=3)"));
    };
    inst.logger.log(
        DISCARD,
        Category::StatusDiscard,
        &format!("{func}: {kind} cannot be given: {why}"),
    );
    Ok(DISCARD)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetStatus,
            "fmi2GetStatus",
            || format!("s={s}"),
            |inst| {
                cannot_give(
                    inst,
                    "fmi2GetStatus",
                    s,
                    "fmi2DoStep is synchronous and never returns fmi2Pending",
                )
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetStatus,
            "fmi2GetRealStatus",
            || format!("s={s}"),
            |inst| {
                if s != fmi2StatusKind_fmi2LastSuccessfulTime {
                    return cannot_give(
                        inst,
                        "fmi2GetRealStatus",
                        s,
                        "the only real status is fmi2LastSuccessfulTime",
                    );
                }
                if value.is_null() {
                    return Err("value is NULL".into());
                }
                *value = inst.slave_state.time;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetStatus,
            "fmi2GetIntegerStatus",
            || format!("s={s}"),
            |inst| {
                cannot_give(
                    inst,
                    "fmi2GetIntegerStatus",
                    s,
                    "FMI 2.0 defines no integer status",
                )
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetStatus,
            "fmi2GetBooleanStatus",
            || format!("s={s}"),
            |inst| {
                if s != fmi2StatusKind_fmi2Terminated {
                    return cannot_give(
                        inst,
                        "fmi2GetBooleanStatus",
                        s,
                        "the only boolean status is fmi2Terminated",
                    );
                }
                if value.is_null() {
                    return Err("value is NULL".into());
                }
                // The FMU never asks the master to end the simulation.
                *value = fmi2False as fmi2Boolean;
                Ok(OK)
            },
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(
            c,
            Func::GetStatus,
            "fmi2GetStringStatus",
            || format!("s={s}"),
            |inst| {
                cannot_give(
                    inst,
                    "fmi2GetStringStatus",
                    s,
                    "fmi2DoStep is synchronous and never returns fmi2Pending",
                )
            },
        )
    }
}

// Compile-time proof that every export has the type of the official header (via
// fmi-sys/bindgen): a signature drift is a build error, not a crash in a master.
const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: fmi2TerminateTYPE = Some(fmi2Terminate);
const _: fmi2ResetTYPE = Some(fmi2Reset);
const _: fmi2GetRealTYPE = Some(fmi2GetReal);
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: fmi2GetStringTYPE = Some(fmi2GetString);
const _: fmi2SetRealTYPE = Some(fmi2SetReal);
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: fmi2SetStringTYPE = Some(fmi2SetString);
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: fmi2DoStepTYPE = Some(fmi2DoStep);
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_description::Var;

    fn callbacks() -> fmi2CallbackFunctions {
        // No logger: a Rust test cannot define the variadic C logger (c_variadic is
        // unstable); logging is covered by tests/python/test_misuse.py.
        fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }

    fn instantiate(guid: &CStr, functions: &fmi2CallbackFunctions) -> fmi2Component {
        unsafe {
            fmi2Instantiate(
                c"test".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                functions,
                0,
                0,
            )
        }
    }

    fn state_of(c: fmi2Component) -> State {
        handles::with_instance(handle_of(c), |i| i.slave_state.state).expect("live instance")
    }

    #[test]
    fn instantiate_checks_guid_type_and_arguments() {
        let f = callbacks();
        let guid = std::ffi::CString::new(GUID).expect("no NUL");
        assert!(instantiate(c"{wrong}", &f).is_null());
        unsafe {
            assert!(fmi2Instantiate(
                c"x".as_ptr(),
                fmi2Type_fmi2ModelExchange,
                guid.as_ptr(),
                std::ptr::null(),
                &f,
                0,
                0
            )
            .is_null());
            assert!(fmi2Instantiate(
                std::ptr::null(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &f,
                0,
                0
            )
            .is_null());
            assert!(fmi2Instantiate(
                c"x".as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                std::ptr::null(),
                0,
                0
            )
            .is_null());
        }
        let c = instantiate(&guid, &f);
        assert!(!c.is_null());
        assert_eq!(state_of(c), State::Instantiated);
        unsafe { fmi2FreeInstance(c) };
    }

    /// The whole life cycle through the C ABI, values read back as set.
    #[test]
    fn life_cycle_through_the_c_abi() {
        let f = callbacks();
        let guid = std::ffi::CString::new(GUID).expect("no NUL");
        let c = instantiate(&guid, &f);
        let vr_angle = Var::ElbowAngle.info().value_reference;
        let vr_flex = Var::FlexorActivation.info().value_reference;
        unsafe {
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(fmi2SetReal(c, &vr_angle, 1, &1.4), OK);
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            assert_eq!(state_of(c), State::StepComplete);
            for k in 0..100 {
                assert_eq!(fmi2DoStep(c, k as f64 * 1e-3, 1e-3, 1), OK);
            }
            let mut a = f64::NAN;
            assert_eq!(fmi2GetReal(c, &vr_flex, 1, &mut a), OK);
            // The angle (1.4 rad) is below the reference (88 deg): the flexors work.
            assert!(a > Params::default().c_f, "{a}");
            let mut t = f64::NAN;
            assert_eq!(
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t),
                OK
            );
            assert!((t - 0.1).abs() < 1e-12);
            assert_eq!(fmi2Terminate(c), OK);
            assert_eq!(fmi2Reset(c), OK);
            assert_eq!(state_of(c), State::Instantiated);
            fmi2FreeInstance(c);
        }
    }

    use controller::Params;

    /// A panic inside an entry point is caught: fmi2Fatal, the instance is fatal, only
    /// fmi2FreeInstance is still accepted, the test process lives on.
    #[test]
    fn panic_becomes_fatal() {
        let f = callbacks();
        let guid = std::ffi::CString::new(GUID).expect("no NUL");
        let c = instantiate(&guid, &f);
        let status = unsafe {
            call(c, Func::Reset, "fmi2Test", String::new, |_| {
                panic!("deliberate test panic")
            })
        };
        assert_eq!(status, FATAL);
        assert_eq!(state_of(c), State::Fatal);
        unsafe {
            assert_eq!(fmi2Reset(c), ERROR);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), ERROR);
            assert_eq!(state_of(c), State::Fatal, "an error does not lift fatal");
            fmi2FreeInstance(c);
        }
    }

    /// A pointer that is not a live instance is refused without being used as one.
    #[test]
    fn foreign_and_freed_pointers_are_refused() {
        let f = callbacks();
        let guid = std::ffi::CString::new(GUID).expect("no NUL");
        let c = instantiate(&guid, &f);
        let mut snap: fmi2FMUstate = std::ptr::null_mut();
        unsafe {
            assert_eq!(fmi2GetFMUstate(c, &mut snap), OK);
            // The FMU state passed as a component, and the component as an FMU state.
            assert_eq!(fmi2Reset(snap as fmi2Component), ERROR);
            assert_eq!(fmi2SetFMUstate(c, c as fmi2FMUstate), ERROR);
            assert_eq!(state_of(c), State::Error);
            assert_eq!(fmi2Reset(c), OK);
            assert_eq!(fmi2FreeFMUstate(c, &mut snap), OK);
            assert!(snap.is_null(), "freed state pointer is cleared");
            assert_eq!(
                fmi2FreeFMUstate(c, &mut snap),
                OK,
                "freeing NULL is a no-op"
            );
            let mut odd = [0u64; 3];
            let misaligned = (odd.as_mut_ptr() as *mut u8).add(1) as fmi2Component;
            assert_eq!(fmi2Reset(misaligned), ERROR);
            // A buffer that starts like an instance of the old layout (a tag word) is
            // still foreign: nothing is read through it.
            let mut fake = [0x4e4d_4349_4e53_5421u64, 0, 0, 0];
            let fake_c = fake.as_mut_ptr() as fmi2Component;
            assert_eq!(fmi2Reset(fake_c), ERROR);
            fmi2FreeInstance(fake_c);
            fmi2FreeInstance(misaligned);
            assert_eq!(fake, [0x4e4d_4349_4e53_5421u64, 0, 0, 0], "untouched");
            fmi2FreeInstance(c);
            // Freed: refused, and freeing again is a no-op.
            assert_eq!(fmi2Reset(c), ERROR);
            fmi2FreeInstance(c);
        }
    }

    /// fmi2FreeInstance frees the FMU states the instance owns: their handles are
    /// unknown afterwards, also to another instance.
    #[test]
    fn freeing_an_instance_frees_its_states() {
        let f = callbacks();
        let guid = std::ffi::CString::new(GUID).expect("no NUL");
        let a = instantiate(&guid, &f);
        let b = instantiate(&guid, &f);
        let mut snap: fmi2FMUstate = std::ptr::null_mut();
        unsafe {
            assert_eq!(fmi2GetFMUstate(a, &mut snap), OK);
            // A live state of another instance is a value any instance can restore.
            assert_eq!(fmi2SetFMUstate(b, snap), OK);
            fmi2FreeInstance(a);
            assert_eq!(fmi2SetFMUstate(b, snap), ERROR);
            assert_eq!(fmi2Reset(b), OK);
            assert_eq!(fmi2FreeFMUstate(b, &mut snap), ERROR, "already freed");
            fmi2FreeInstance(b);
        }
    }
}
