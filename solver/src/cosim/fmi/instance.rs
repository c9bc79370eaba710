//! One FMU instance (an `fmi2Component`) and the FMI calls on it.

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Arc;
use std::time::Duration;

use fmi_sys::fmi2::*;

use super::error::{FmiError, LogMessage, Status};
use super::library::Loaded;
use super::logger::{armsim_fmi2_logger, sink_message, LogEnv, LogSink};
use super::watchdog::{Unanswered, Watchdog};
use super::ValueReference;

/// Options of [`super::Fmu::instantiate`].
#[derive(Debug, Clone, Copy, Default)]
pub struct InstanceOptions {
    /// `loggingOn` of fmi2Instantiate (the FMU's debug logging).
    pub logging_on: bool,
    /// `visible` of fmi2Instantiate.
    pub visible: bool,
    /// Also print every logged message to stderr as it arrives.
    pub echo_log: bool,
    /// Wait at most this long for any one FMI call, fmi2Instantiate included
    /// (`watchdog.rs`): the calls are then made on a worker thread of the
    /// instance's own, and one that does not return in time is abandoned
    /// ([`FmiError::TimedOut`]). `None`: no limit, calls on the caller's thread.
    pub call_timeout: Option<Duration>,
}

/// The component pointer, moved to the worker thread with the call.
struct SendComponent(fmi2Component);
// SAFETY: the pointer is only used by one call at a time (the instance waits for
// each, or abandons the instance), as FMI 2.0 permits from any thread.
unsafe impl Send for SendComponent {}

/// The callback struct's address, moved to the worker thread for fmi2Instantiate.
struct SendCallbacks(*const fmi2CallbackFunctions);
// SAFETY: the struct is boxed and owned by the instance being made (or leaked if
// that call is abandoned), so it outlives the call on any thread.
unsafe impl Send for SendCallbacks {}

/// Where the instance is in the FMI 2.0 co-simulation state machine, as far as
/// the master knows (to decide what `Drop` may call).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    InitializationMode,
    Initialized,
    Terminated,
    Error,
    Fatal,
    /// A call did not return within the time limit and was abandoned: as after
    /// fmi2Fatal, nothing more is called and the memory the FMU may use is leaked.
    Hung,
}

/// One instance of an FMU; owns its `fmi2Component` and frees it on drop.
pub struct Instance {
    component: fmi2Component,
    name: String,
    phase: Phase,
    // Boxed so their addresses stay fixed while the FMU may hold them; dropped
    // after fmi2FreeInstance (Drop below runs before the fields are dropped).
    callbacks: Box<fmi2CallbackFunctions>,
    env: Box<LogEnv>,
    sink: Box<LogSink>,
    loaded: Arc<Loaded>,
    /// The worker the calls run on, with a time limit (`InstanceOptions::call_timeout`).
    watchdog: Option<Watchdog>,
}

// SAFETY: FMI 2.0 permits calling an instance from any thread as long as calls
// to one instance do not overlap; every call takes `&mut self`. The sink is a
// Mutex, so messages the FMU logs from its own threads are safe too.
unsafe impl Send for Instance {}

fn to_fmi_bool(b: bool) -> fmi2Boolean {
    if b {
        fmi2True as fmi2Boolean
    } else {
        fmi2False as fmi2Boolean
    }
}

impl Instance {
    pub(crate) fn new(
        loaded: Arc<Loaded>,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, FmiError> {
        let invalid = |reason: String| FmiError::InvalidArgument {
            function: "fmi2Instantiate",
            reason,
        };
        let c_name = CString::new(name)
            .map_err(|_| invalid(format!("instance name {name:?} contains a NUL byte")))?;
        let c_guid = CString::new(loaded.model_description.guid.as_str())
            .map_err(|_| invalid("the GUID contains a NUL byte".to_string()))?;
        let c_resources = CString::new(loaded.resource_uri.as_str())
            .map_err(|_| invalid("the resource path contains a NUL byte".to_string()))?;
        let sink = Box::new(LogSink::new(options.echo_log));
        let env = Box::new(LogEnv {
            sink_fn: sink_message,
            sink: &*sink as *const LogSink,
        });
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(armsim_fmi2_logger),
            allocateMemory: Some(calloc_cb),
            freeMemory: Some(free_cb),
            stepFinished: None,
            componentEnvironment: &*env as *const LogEnv as *mut c_void,
        });
        let mut watchdog =
            match options.call_timeout {
                Some(limit) => Some(Watchdog::new(limit, &format!("fmu {name}")).map_err(|e| {
                    invalid(format!("cannot start the thread of the FMU calls: {e}"))
                })?),
                None => None,
            };
        let visible = to_fmi_bool(options.visible);
        let logging_on = to_fmi_bool(options.logging_on);
        let instantiate = {
            let loaded = loaded.clone();
            let callbacks = SendCallbacks(&*callbacks);
            move || {
                let callbacks = callbacks;
                // SAFETY: all strings are NUL-terminated and owned by this closure
                // through the call; the callback struct, its environment and the
                // sink are boxed and owned by the Instance built below (or dropped
                // only after a NULL return, when the FMU holds no instance that
                // could use them, or leaked if the call is abandoned).
                let component = unsafe {
                    (loaded.api.instantiate)(
                        c_name.as_ptr(),
                        fmi2Type_fmi2CoSimulation,
                        c_guid.as_ptr(),
                        c_resources.as_ptr(),
                        callbacks.0,
                        visible,
                        logging_on,
                    )
                };
                SendComponent(component)
            }
        };
        let component = match watchdog.as_mut() {
            None => instantiate().0,
            Some(w) => match w.run(instantiate) {
                Ok(c) => c.0,
                Err(why) => {
                    // The FMU may still hold the callbacks and the library.
                    Box::leak(callbacks);
                    Box::leak(env);
                    let messages = sink.all();
                    Box::leak(sink);
                    std::mem::forget(loaded.clone());
                    return Err(unanswered(
                        why,
                        "fmi2Instantiate",
                        name,
                        w.limit(),
                        messages,
                    ));
                }
            },
        };
        if component.is_null() {
            return Err(FmiError::InstantiateFailed {
                model: loaded.model_description.model_name.clone(),
                instance: name.to_string(),
                messages: sink.all(),
            });
        }
        Ok(Instance {
            component,
            name: name.to_string(),
            phase: Phase::Instantiated,
            callbacks,
            env,
            sink,
            loaded,
            watchdog,
        })
    }

    /// The instance name given to fmi2Instantiate.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The model description of the FMU this is an instance of.
    pub fn model_description(&self) -> &super::ModelDescription {
        &self.loaded.model_description
    }

    /// Every message the FMU logged for this instance so far.
    pub fn messages(&self) -> Vec<LogMessage> {
        self.sink.all()
    }

    /// Refuses calls after fmi2Fatal.
    fn usable(&self, function: &'static str) -> Result<(), FmiError> {
        let state = match self.phase {
            Phase::Fatal => "in the fatal state (after fmi2Fatal)",
            Phase::Hung => "abandoned (a call did not return within the time limit)",
            _ => return Ok(()),
        };
        Err(FmiError::InstanceUnusable {
            function,
            instance: self.name.clone(),
            state,
        })
    }

    /// Runs one FMI call and turns its status into a result with the messages
    /// logged during the call. `call` gets the component.
    fn call(
        &mut self,
        function: &'static str,
        call: impl FnOnce(&Loaded, fmi2Component) -> fmi2Status + Send + 'static,
    ) -> Result<Status, FmiError> {
        self.call_with(function, move |l, c| (call(l, c), ()))
            .map(|(status, ())| status)
    }

    /// [`Self::call`] for a call that also gives values (the getters): `call`
    /// returns the raw status and what it read. Everything `call` uses is owned
    /// by it, so it can run on the watchdog's worker and be abandoned there.
    fn call_with<R: Send + 'static>(
        &mut self,
        function: &'static str,
        call: impl FnOnce(&Loaded, fmi2Component) -> (fmi2Status, R) + Send + 'static,
    ) -> Result<(Status, R), FmiError> {
        self.usable(function)?;
        let mark = self.sink.len();
        let (raw, value) = match self.watchdog.as_mut() {
            None => call(&self.loaded, self.component),
            Some(w) => {
                let loaded = self.loaded.clone();
                let component = SendComponent(self.component);
                match w.run(move || {
                    let component = component;
                    call(&loaded, component.0)
                }) {
                    Ok(answer) => answer,
                    Err(why) => {
                        self.phase = Phase::Hung;
                        let limit = w.limit();
                        return Err(unanswered(
                            why,
                            function,
                            &self.name,
                            limit,
                            self.sink.since(mark),
                        ));
                    }
                }
            }
        };
        self.finish(function, raw, mark)
            .map(|status| (status, value))
    }

    /// Runs `call` on this thread with borrowed arguments (no copy of them) when
    /// no watchdog is set; None with a watchdog, whose worker needs owned
    /// arguments ([`Self::call_with`]).
    fn call_here(
        &mut self,
        function: &'static str,
        call: impl FnOnce(&Loaded, fmi2Component) -> fmi2Status,
    ) -> Option<Result<Status, FmiError>> {
        if self.watchdog.is_some() {
            return None;
        }
        Some(self.usable(function).and_then(|()| {
            let mark = self.sink.len();
            let raw = call(&self.loaded, self.component);
            self.finish(function, raw, mark)
        }))
    }

    /// The status of a call that returned `raw`, with the messages logged since
    /// `mark` if it failed.
    fn finish(
        &mut self,
        function: &'static str,
        raw: fmi2Status,
        mark: usize,
    ) -> Result<Status, FmiError> {
        let status = Status::from_raw(raw);
        if status.is_success() {
            return Ok(status);
        }
        self.phase = match status {
            Status::Fatal => Phase::Fatal,
            _ => Phase::Error,
        };
        Err(FmiError::Status {
            function,
            instance: self.name.clone(),
            status,
            messages: self.sink.since(mark),
        })
    }

    fn check_len(function: &'static str, nvr: usize, nvalues: usize) -> Result<(), FmiError> {
        if nvr != nvalues {
            return Err(FmiError::InvalidArgument {
                function,
                reason: format!("{nvr} value references but {nvalues} values"),
            });
        }
        Ok(())
    }

    /// fmi2SetDebugLogging with the given categories (all if empty).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        let c: Vec<CString> = categories
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::InvalidArgument {
                function: "fmi2SetDebugLogging",
                reason: "a category contains a NUL byte".to_string(),
            })?;
        self.call("fmi2SetDebugLogging", move |l, comp| {
            let ptrs: Vec<fmi2String> = c.iter().map(|s| s.as_ptr()).collect();
            // SAFETY: live component; `ptrs` holds `ptrs.len()` NUL-terminated
            // strings that outlive the call.
            unsafe { (l.api.set_debug_logging)(comp, to_fmi_bool(on), ptrs.len(), ptrs.as_ptr()) }
        })
        .map(drop)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> Result<(), FmiError> {
        // SAFETY: live component, plain values.
        self.call("fmi2SetupExperiment", move |l, comp| unsafe {
            (l.api.setup_experiment)(
                comp,
                to_fmi_bool(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start,
                to_fmi_bool(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        })
        .map(drop)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        // SAFETY: live component.
        self.call("fmi2EnterInitializationMode", |l, comp| unsafe {
            (l.api.enter_initialization_mode)(comp)
        })?;
        self.phase = Phase::InitializationMode;
        Ok(())
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        // SAFETY: live component.
        self.call("fmi2ExitInitializationMode", |l, comp| unsafe {
            (l.api.exit_initialization_mode)(comp)
        })?;
        self.phase = Phase::Initialized;
        Ok(())
    }

    /// fmi2DoStep. fmi2Pending (an asynchronous step, FMI 2.0 §4.2.2) is an
    /// error like fmi2Discard and fmi2Error: armsim never polls fmi2GetStatus.
    pub fn do_step(
        &mut self,
        current_communication_point: f64,
        communication_step_size: f64,
        no_set_fmu_state_prior_to_current_point: bool,
    ) -> Result<(), FmiError> {
        // SAFETY: live component, plain values.
        self.call("fmi2DoStep", move |l, comp| unsafe {
            (l.api.do_step)(
                comp,
                current_communication_point,
                communication_step_size,
                to_fmi_bool(no_set_fmu_state_prior_to_current_point),
            )
        })
        .map(drop)
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), FmiError> {
        // SAFETY: live component.
        self.call("fmi2Terminate", |l, comp| unsafe {
            (l.api.terminate)(comp)
        })?;
        self.phase = Phase::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to the instantiated state with the start values.
    pub fn reset(&mut self) -> Result<(), FmiError> {
        // SAFETY: live component.
        self.call("fmi2Reset", |l, comp| unsafe { (l.api.reset)(comp) })?;
        self.phase = Phase::Instantiated;
        Ok(())
    }

    /// fmi2SetReal.
    pub fn set_real(&mut self, vrs: &[ValueReference], values: &[f64]) -> Result<(), FmiError> {
        Self::check_len("fmi2SetReal", vrs.len(), values.len())?;
        // SAFETY: live component; both arrays hold `vrs.len()` elements.
        let here = self.call_here("fmi2SetReal", |l, comp| unsafe {
            (l.api.set_real)(comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        });
        if let Some(done) = here {
            return done.map(drop);
        }
        let (vrs, values) = (vrs.to_vec(), values.to_vec());
        // SAFETY: live component; both arrays hold `vrs.len()` elements.
        self.call("fmi2SetReal", move |l, comp| unsafe {
            (l.api.set_real)(comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
        .map(drop)
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[ValueReference], values: &mut [f64]) -> Result<(), FmiError> {
        Self::check_len("fmi2GetReal", vrs.len(), values.len())?;
        // SAFETY: live component; both arrays hold `vrs.len()` elements and
        // `values` is writable.
        let here = self.call_here("fmi2GetReal", |l, comp| unsafe {
            (l.api.get_real)(comp, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        });
        if let Some(done) = here {
            return done.map(drop);
        }
        let vrs = vrs.to_vec();
        let (_, read) = self.call_with("fmi2GetReal", move |l, comp| {
            let mut out = vec![0.0; vrs.len()];
            // SAFETY: live component; both arrays hold `vrs.len()` elements and
            // `out` is writable.
            let status =
                unsafe { (l.api.get_real)(comp, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
            (status, out)
        })?;
        values.copy_from_slice(&read);
        Ok(())
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[ValueReference], values: &[i32]) -> Result<(), FmiError> {
        Self::check_len("fmi2SetInteger", vrs.len(), values.len())?;
        let (vrs, values) = (vrs.to_vec(), values.to_vec());
        // SAFETY: as set_real; fmi2Integer is i32.
        self.call("fmi2SetInteger", move |l, comp| unsafe {
            (l.api.set_integer)(comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
        .map(drop)
    }

    /// fmi2GetInteger.
    pub fn get_integer(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [i32],
    ) -> Result<(), FmiError> {
        Self::check_len("fmi2GetInteger", vrs.len(), values.len())?;
        let vrs = vrs.to_vec();
        let (_, read) = self.call_with("fmi2GetInteger", move |l, comp| {
            let mut out = vec![0; vrs.len()];
            // SAFETY: as get_real; fmi2Integer is i32.
            let status =
                unsafe { (l.api.get_integer)(comp, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
            (status, out)
        })?;
        values.copy_from_slice(&read);
        Ok(())
    }

    /// fmi2SetBoolean.
    pub fn set_boolean(&mut self, vrs: &[ValueReference], values: &[bool]) -> Result<(), FmiError> {
        Self::check_len("fmi2SetBoolean", vrs.len(), values.len())?;
        let raw: Vec<fmi2Boolean> = values.iter().map(|&b| to_fmi_bool(b)).collect();
        let vrs = vrs.to_vec();
        // SAFETY: live component; both arrays hold `vrs.len()` elements.
        self.call("fmi2SetBoolean", move |l, comp| unsafe {
            (l.api.set_boolean)(comp, vrs.as_ptr(), vrs.len(), raw.as_ptr())
        })
        .map(drop)
    }

    /// fmi2GetBoolean.
    pub fn get_boolean(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [bool],
    ) -> Result<(), FmiError> {
        Self::check_len("fmi2GetBoolean", vrs.len(), values.len())?;
        let vrs = vrs.to_vec();
        let (_, raw) = self.call_with("fmi2GetBoolean", move |l, comp| {
            let mut raw: Vec<fmi2Boolean> = vec![0; vrs.len()];
            // SAFETY: live component; both arrays hold `vrs.len()` elements.
            let status =
                unsafe { (l.api.get_boolean)(comp, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
            (status, raw)
        })?;
        for (v, r) in values.iter_mut().zip(raw) {
            *v = r != 0;
        }
        Ok(())
    }

    /// fmi2SetString.
    pub fn set_string(&mut self, vrs: &[ValueReference], values: &[&str]) -> Result<(), FmiError> {
        Self::check_len("fmi2SetString", vrs.len(), values.len())?;
        let c: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::InvalidArgument {
                function: "fmi2SetString",
                reason: "a value contains a NUL byte".to_string(),
            })?;
        let vrs = vrs.to_vec();
        self.call("fmi2SetString", move |l, comp| {
            let ptrs: Vec<fmi2String> = c.iter().map(|s| s.as_ptr()).collect();
            // SAFETY: live component; `ptrs` holds `vrs.len()` NUL-terminated
            // strings that outlive the call (the FMU copies them, FMI 2.0 §2.1.7).
            unsafe { (l.api.set_string)(comp, vrs.as_ptr(), vrs.len(), ptrs.as_ptr()) }
        })
        .map(drop)
    }

    /// fmi2GetString (the strings are copied out at once, as FMI 2.0 requires).
    pub fn get_string(&mut self, vrs: &[ValueReference]) -> Result<Vec<String>, FmiError> {
        let vrs = vrs.to_vec();
        self.call_with("fmi2GetString", move |l, comp| {
            let mut raw: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
            // SAFETY: live component; both arrays hold `vrs.len()` elements.
            let status =
                unsafe { (l.api.get_string)(comp, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
            let strings = raw
                .into_iter()
                .map(|p| {
                    if p.is_null() {
                        String::new()
                    } else {
                        // SAFETY: the FMU returns NUL-terminated strings valid
                        // until its next call; copied here, before any other.
                        unsafe { CStr::from_ptr(p as *const c_char) }
                            .to_string_lossy()
                            .into_owned()
                    }
                })
                .collect::<Vec<String>>();
            (status, strings)
        })
        .map(|(_, strings)| strings)
    }
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("model", &self.loaded.model_description.model_name)
            .field("phase", &self.phase)
            .finish_non_exhaustive()
    }
}

impl Instance {
    /// Leaks what the FMU may still use (its callbacks, their environment and
    /// sink, the library and folder): after fmi2Fatal or an abandoned call, when
    /// fmi2FreeInstance cannot be called.
    fn leak_for_the_fmu(&mut self) {
        let callbacks = std::mem::replace(
            &mut self.callbacks,
            Box::new(fmi2CallbackFunctions {
                logger: None,
                allocateMemory: None,
                freeMemory: None,
                stepFinished: None,
                componentEnvironment: std::ptr::null_mut(),
            }),
        );
        Box::leak(callbacks);
        let env = std::mem::replace(
            &mut self.env,
            Box::new(LogEnv {
                sink_fn: sink_message,
                sink: std::ptr::null(),
            }),
        );
        Box::leak(env);
        let sink = std::mem::replace(&mut self.sink, Box::new(LogSink::new(false)));
        Box::leak(sink);
        // The library must stay loaded too: the FMU's memory is still there.
        std::mem::forget(self.loaded.clone());
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if matches!(self.phase, Phase::Fatal | Phase::Hung) {
            // FMI 2.0 §2.1.3: after fmi2Fatal no function may be called, not even
            // fmi2FreeInstance; after an abandoned call the FMU is still busy. The
            // FMU may still hold our callback pointers, so they are leaked with
            // the component.
            self.leak_for_the_fmu();
            return;
        }
        let initialized = matches!(self.phase, Phase::Initialized);
        let loaded = self.loaded.clone();
        let component = SendComponent(self.component);
        let free = move || {
            let component = component;
            if initialized {
                // Errors are ignored here (Drop cannot report them; the messages
                // go to the sink, which is about to be dropped).
                // SAFETY: live component.
                let _ = unsafe { (loaded.api.terminate)(component.0) };
            }
            // SAFETY: the component came from fmi2Instantiate and is freed exactly
            // once; the callbacks stay alive until this returns (the fields drop
            // afterwards).
            unsafe { (loaded.api.free_instance)(component.0) };
        };
        match self.watchdog.as_mut() {
            None => free(),
            // Freeing may hang too; then it is abandoned like any call.
            Some(w) => {
                if w.run(free).is_err() {
                    self.leak_for_the_fmu();
                }
            }
        }
    }
}

/// The error of a call the watchdog gave no answer for.
fn unanswered(
    why: Unanswered,
    function: &'static str,
    instance: &str,
    limit: Duration,
    messages: Vec<LogMessage>,
) -> FmiError {
    match why {
        Unanswered::TimedOut => FmiError::TimedOut {
            function,
            instance: instance.to_string(),
            seconds: limit.as_secs_f64(),
            messages,
        },
        Unanswered::Abandoned => FmiError::InstanceUnusable {
            function,
            instance: instance.to_string(),
            state: "abandoned (a call did not return within the time limit)",
        },
        Unanswered::WorkerGone => FmiError::InvalidArgument {
            function,
            reason: "the thread of the FMU calls ended (a panic in a callback)".to_string(),
        },
    }
}

/// allocateMemory: calloc, as the standard requires (zeroed memory).
unsafe extern "C" fn calloc_cb(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc accepts any sizes and returns NULL on failure.
    unsafe { libc::calloc(nobj, size) }
}

/// freeMemory: free.
unsafe extern "C" fn free_cb(obj: *mut c_void) {
    // SAFETY: `obj` came from calloc_cb (or is NULL), per FMI 2.0 §2.1.5.
    unsafe { libc::free(obj) }
}

const _: fmi2CallbackAllocateMemory = Some(calloc_cb);
const _: fmi2CallbackFreeMemory = Some(free_cb);
