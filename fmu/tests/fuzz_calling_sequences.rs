//! The FMU under arbitrary calling sequences: a fuzz harness that dlopens the built
//! library (the cdylib cargo builds, the file scripts/build_fmu.sh packs; or
//! `$FMU_SHARED_LIBRARY`, e.g. the .so unpacked from dist/NeuromuscularController.fmu)
//! and drives it through its C ABI with random sequences of every FMI 2.0 common and
//! co-simulation function and random arguments: NULL pointers, NaN and ±inf, unknown
//! value references, zero and negative step sizes, wrong communication points, calls
//! after fmi2Error, freed and foreign handles, mutated serialized states.
//!
//! A reference model (`fmi2_reference/mod.rs`: the standard's table of allowed
//! functions per state, written from FMI 2.0.4 §4.2.4, plus §2.1.3 for the statuses)
//! and the argument rules below (each with its source) predict every call's status.
//! Checked at every call: the status is the predicted one; a refused call
//! (fmi2Error / fmi2Discard) logs exactly one line with that status through its own
//! instance's logger, a successful one none; a call on an unknown handle logs nothing;
//! no call takes longer than `CALL_LIMIT` (a watchdog thread aborts with the seed);
//! values read back are the values set. At the end every instance is freed and its
//! handle is unknown afterwards.
//!
//! Size and seed: `FMU_FUZZ_CALLS` (default 10 000) and `FMU_FUZZ_SEED` (default
//! fixed); a failure prints both, and the last calls. The long run:
//!
//!     FMU_FUZZ_CALLS=1000000 cargo test --release -p neuromuscular-controller-fmu \
//!         --test fuzz_calling_sequences -- --nocapture

// The functions keep the names of fmi2Functions.h, so the harness reads against the
// standard.
#![allow(non_snake_case)]

mod fmi2_reference;

use std::collections::VecDeque;
use std::ffi::{c_char, CStr, CString};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use fmi2_reference::{after_status, allowed, CsState, Expect};
use fmi_sys::fmi2::*;
use libloading::Library;

const OK: fmi2Status = fmi2Status_fmi2OK;
const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2Status_fmi2Fatal;

/// No FMI call of this FMU may take longer (the longest legitimate one, a 10 ms step
/// at the smallest internal step of the harness's parameters, takes microseconds).
const CALL_LIMIT: Duration = Duration::from_secs(10);

// ---------------------------------------------------------------------------------
// The library
// ---------------------------------------------------------------------------------

/// `$FMU_SHARED_LIBRARY`, or the cdylib cargo built for this test run: it sits next
/// to the test executable (target/<profile>/deps/, rebuilt from the current sources
/// before the tests run; `cargo build` copies the same file to target/<profile>/,
/// where scripts/build_fmu.sh takes it from).
fn library_path() -> PathBuf {
    if let Some(p) = std::env::var_os("FMU_SHARED_LIBRARY") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("test executable");
    let deps = exe.parent().expect("target/<profile>/deps");
    let beside = deps.join("libNeuromuscularController.so");
    if beside.is_file() {
        return beside;
    }
    deps.parent()
        .expect("target/<profile>")
        .join("libNeuromuscularController.so")
}

macro_rules! functions {
    ($($name:ident: $ty:ident),* $(,)?) => {
        /// Every exported FMI 2.0 function, resolved with the header's type.
        #[allow(non_snake_case)]
        struct Fmi { _lib: Library, $($name: <$ty as OptionFn>::F,)* }
        impl Fmi {
            fn load(path: &std::path::Path) -> Fmi {
                // SAFETY: our own FMU library; its initialisers do nothing unusual.
                let lib = unsafe { Library::new(path) }.unwrap_or_else(|e| {
                    panic!("cannot load {}: {e} (cargo builds it with the tests; or set FMU_SHARED_LIBRARY)", path.display())
                });
                $(
                    // SAFETY: the symbol has the header's type (checked at compile time
                    // in fmu/src/ffi.rs against the same fmi-sys types).
                    let $name: $ty = unsafe {
                        *lib.get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                            .unwrap_or_else(|e| panic!("{}: {e}", stringify!($name)))
                    };
                    let $name = $name.expect(stringify!($name));
                )*
                Fmi { _lib: lib, $($name,)* }
            }
        }
    };
}

/// The function type inside bindgen's `Option<unsafe extern "C" fn ..>` aliases.
trait OptionFn {
    type F;
}
impl<F> OptionFn for Option<F> {
    type F = F;
}

functions! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

// ---------------------------------------------------------------------------------
// The logger
// ---------------------------------------------------------------------------------

struct Line {
    env: usize,
    status: fmi2Status,
    category: String,
    message: String,
}

static LOG: Mutex<Vec<Line>> = Mutex::new(Vec::new());

fn take_log() -> Vec<Line> {
    std::mem::take(&mut *LOG.lock().unwrap_or_else(|e| e.into_inner()))
}

/// The logger, non-variadic: the FMU always calls it with the format "%s" and exactly
/// one string argument (docs/fmu.md, "Logging"), and on x86-64 System V and AAPCS64
/// (Linux) such a variadic call passes its arguments in the same registers as this
/// six-argument function receives them (stable Rust cannot define a variadic one).
/// The format is checked before the argument is read.
unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    arg: fmi2String,
) {
    let text = |p: fmi2String| {
        if p.is_null() {
            "<NULL>".to_owned()
        } else {
            // SAFETY: NUL-terminated strings of the FMU, valid during the call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let fmt = text(format);
    let message = if fmt == "%s" {
        text(arg)
    } else {
        format!("<format {fmt:?} is not \"%s\">")
    };
    LOG.lock().unwrap_or_else(|e| e.into_inner()).push(Line {
        env: env.addr(),
        status,
        category: text(category),
        message,
    });
}

fn callbacks(env: usize) -> Box<fmi2CallbackFunctions> {
    type Six = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        fmi2String,
    );
    type Variadic = <fmi2CallbackLogger as OptionFn>::F;
    // SAFETY: see `logger`; both are C function pointers of the same size.
    let variadic: Variadic = unsafe { std::mem::transmute::<Six, Variadic>(logger) };
    Box::new(fmi2CallbackFunctions {
        logger: Some(variadic),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::without_provenance_mut(env),
    })
}

// ---------------------------------------------------------------------------------
// The model description, read by a text scan (independent of fmu/build.rs)
// ---------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct Variable {
    vr: u32,
    causality: String,
    variability: String,
    start: Option<f64>,
}

fn attribute(block: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let at = block.find(&key)? + key.len();
    Some(block[at..].split('"').next()?.to_owned())
}

fn variables() -> (String, Vec<Variable>) {
    let xml = include_str!("../../modelDescription/modelDescription.xml");
    let guid = attribute(xml, "guid").expect("guid");
    let vars = xml
        .split("<ScalarVariable")
        .skip(1)
        .map(|b| Variable {
            vr: attribute(b, "valueReference")
                .expect("vr")
                .parse()
                .expect("u32"),
            causality: attribute(b, "causality").unwrap_or_else(|| "local".into()),
            variability: attribute(b, "variability").unwrap_or_else(|| "continuous".into()),
            start: attribute(b, "start").map(|s| s.parse().expect("f64")),
        })
        .collect();
    (guid, vars)
}

// ---------------------------------------------------------------------------------
// Random numbers (deterministic, no dependency)
// ---------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    /// SplitMix64.
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())]
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---------------------------------------------------------------------------------
// The model of one instance
// ---------------------------------------------------------------------------------

/// What the harness predicts from: the standard's state, and the values that decide
/// the argument rules (kept exactly as the standard and docs/fmu.md define them).
#[derive(Clone, Debug)]
struct Model {
    state: CsState,
    /// The FMU's time: startTime until the first step, then currentCommunicationPoint
    /// + communicationStepSize of the last step (FMI 2.0.4 §4.2.2).
    time: f64,
    start: f64,
    stop: Option<f64>,
    /// Whether a successful fmi2ExitInitializationMode happened since the last reset.
    initialized: bool,
    /// Values of the inputs and parameters by value reference (start values first).
    values: Vec<(u32, f64)>,
}

impl Model {
    fn fresh(vars: &[Variable]) -> Model {
        Model {
            state: CsState::Instantiated,
            time: 0.0,
            start: 0.0,
            stop: None,
            initialized: false,
            values: vars
                .iter()
                .filter(|v| v.causality == "input" || v.causality == "parameter")
                .map(|v| (v.vr, v.start.expect("start")))
                .collect(),
        }
    }
    fn value(&self, vr: u32) -> Option<f64> {
        self.values.iter().find(|(v, _)| *v == vr).map(|(_, x)| *x)
    }
    /// docs/model.md §4 and Params::validate's documented rules: every parameter must
    /// be ≥ 0 or > 0 (and c, a_min ≤ 1); the harness only sets start × {0.5, 1, 1.5}
    /// (valid: all starts are positive and c_f, c_e, a_min stay below 1) or start × -1
    /// (invalid for every parameter), so valid means "no negative parameter".
    fn params_valid(&self, vars: &[Variable]) -> bool {
        vars.iter()
            .filter(|v| v.causality == "parameter")
            .all(|v| self.value(v.vr).is_some_and(|x| x > 0.0))
    }
}

struct Instance {
    handle: fmi2Component,
    env: usize,
    model: Model,
    _callbacks: Box<fmi2CallbackFunctions>,
}

struct FmuState {
    handle: fmi2FMUstate,
    /// The instance that stored it last (freed with it: docs/fmu.md).
    owner: fmi2Component,
    model: Model,
    size: Option<usize>,
}

struct Blob {
    bytes: Vec<u8>,
    model: Model,
}

// ---------------------------------------------------------------------------------
// The harness
// ---------------------------------------------------------------------------------

/// Statuses seen, per function, and calls by kind of prediction (the figures of
/// docs/reliability.md).
#[derive(Default)]
struct Stats {
    calls: u64,
    by_status: [u64; 6],
    refused_by_table: u64,
    refused_by_argument: u64,
    unknown_handle: u64,
    instances_created: u64,
    blobs_mutated: u64,
}

struct Harness {
    fmi: Fmi,
    rng: Rng,
    seed: u64,
    guid: CString,
    vars: Vec<Variable>,
    live: Vec<Instance>,
    freed: Vec<fmi2Component>,
    states: Vec<FmuState>,
    freed_states: Vec<fmi2FMUstate>,
    blobs: Vec<Blob>,
    next_env: usize,
    /// A harness-owned buffer whose address is passed as a foreign handle; checked to
    /// be untouched at the end.
    foreign: Box<[u64; 8]>,
    history: VecDeque<String>,
    stats: Stats,
    /// The instance the next call goes to (a guided call), if chosen.
    prefer: Option<usize>,
}

/// Watchdog: the call in progress and when it started.
static CALL_STARTED_MS: AtomicU64 = AtomicU64::new(0);
static CALL_INDEX: AtomicU64 = AtomicU64::new(0);

fn now_ms(epoch: Instant) -> u64 {
    epoch.elapsed().as_millis() as u64 + 1
}

impl Harness {
    fn fail(&self, what: String) -> ! {
        let recent: Vec<&String> = self.history.iter().collect();
        panic!(
            "FMU fuzz failure (seed {}, call {}): {what}\nlast calls:\n  {}\nrerun: FMU_FUZZ_SEED={} FMU_FUZZ_CALLS={}",
            self.seed,
            self.stats.calls,
            recent.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n  "),
            self.seed,
            self.stats.calls + 1,
        );
    }

    /// Runs one FMI call under the watchdog and records its trace line.
    fn timed<R>(&mut self, epoch: Instant, label: String, f: impl FnOnce() -> R) -> R {
        if self.history.len() == 24 {
            self.history.pop_front();
        }
        self.history.push_back(label);
        self.stats.calls += 1;
        CALL_INDEX.store(self.stats.calls, Ordering::SeqCst);
        CALL_STARTED_MS.store(now_ms(epoch), Ordering::SeqCst);
        let t0 = Instant::now();
        let r = f();
        CALL_STARTED_MS.store(0, Ordering::SeqCst);
        if t0.elapsed() > CALL_LIMIT {
            self.fail(format!("call took {:?}", t0.elapsed()));
        }
        r
    }

    /// Checks a status and the log lines of the call against `expect`, for a call on
    /// live instance `who` (None: an unknown handle), and applies §2.1.3's transition.
    /// Returns whether the call succeeded.
    fn check(
        &mut self,
        who: Option<usize>,
        name: &str,
        expect: Expect,
        status: fmi2Status,
    ) -> bool {
        self.stats.by_status[(status as usize).min(5)] += 1;
        let lines = take_log();
        let env = who.map(|i| self.live[i].env);
        if let Some(line) = lines.iter().find(|l| Some(l.env) != env) {
            self.fail(format!(
                "{name}: a line through another logger (env {}): {}",
                line.env, line.message
            ));
        }
        if let Some(line) = lines.iter().find(|l| l.message.starts_with("<format")) {
            self.fail(format!("{name}: {}", line.message));
        }
        let refusals = lines
            .iter()
            .filter(|l| matches!(l.status, DISCARD | ERROR | FATAL))
            .count();
        let good = match expect {
            Expect::Ok => status == OK,
            Expect::Error | Expect::ErrorUnlogged => status == ERROR,
            Expect::OkOrDiscard => status == OK || status == DISCARD,
            Expect::Refused => status == ERROR || status == DISCARD,
        };
        if !good {
            let why: Vec<&str> = lines.iter().map(|l| l.message.as_str()).collect();
            self.fail(format!(
                "{name}: expected {expect:?}, got status {status}; log: {why:?}"
            ));
        }
        let wanted = match (expect, status) {
            (Expect::ErrorUnlogged, _) => 0,
            (_, OK) => 0,
            _ => 1,
        };
        if refusals != wanted {
            let all: Vec<String> = lines
                .iter()
                .map(|l| format!("[{} {}] {}", l.status, l.category, l.message))
                .collect();
            self.fail(format!(
                "{name}: status {status} with {refusals} refusal lines (want {wanted}): {all:?}"
            ));
        }
        if let Some(line) = lines
            .iter()
            .find(|l| matches!(l.status, DISCARD | ERROR | FATAL) && l.status != status)
        {
            self.fail(format!(
                "{name}: status {status} but a line with status {}",
                line.status
            ));
        }
        if status == FATAL {
            // Reaching fatal is itself a failure: this FMU is fatal only after a
            // caught panic. Checked last, so the log shows why.
            self.fail(format!(
                "{name}: fmi2Fatal: {:?}",
                lines.iter().map(|l| &l.message).collect::<Vec<_>>()
            ));
        }
        if let Some(i) = who {
            if let Some(next) = after_status(self.live[i].model.state, status) {
                self.live[i].model.state = next;
            }
        }
        status == OK
    }

    /// The component for the next call: mostly a live instance, sometimes NULL, a freed
    /// handle, a foreign pointer (a harness buffer), or an FMU state passed as one.
    fn component(&mut self) -> (Option<usize>, fmi2Component) {
        if let Some(i) = self.prefer.take() {
            return (Some(i), self.live[i].handle);
        }
        if !self.live.is_empty() && self.rng.chance(0.93) {
            let i = self.rng.below(self.live.len());
            return (Some(i), self.live[i].handle);
        }
        let c = match self.rng.below(4) {
            0 => std::ptr::null_mut(),
            1 if !self.freed.is_empty() => self.freed[self.rng.below(self.freed.len())],
            2 if !self.states.is_empty() => self.states[self.rng.below(self.states.len())].handle,
            _ => self.foreign.as_mut_ptr().cast(),
        };
        (None, c)
    }

    /// A value for an fmi2FMUstate argument, and the index of the live state it is.
    fn state_arg(&mut self) -> (Option<usize>, fmi2FMUstate) {
        if !self.states.is_empty() && self.rng.chance(0.8) {
            let k = self.rng.below(self.states.len());
            return (Some(k), self.states[k].handle);
        }
        let s = match self.rng.below(4) {
            0 => std::ptr::null_mut(),
            1 if !self.freed_states.is_empty() => {
                self.freed_states[self.rng.below(self.freed_states.len())]
            }
            2 if !self.live.is_empty() => self.live[self.rng.below(self.live.len())].handle,
            _ => self.foreign.as_mut_ptr().cast(),
        };
        (None, s)
    }

    /// The table's verdict for instance `who` (None: unknown handle).
    fn gate(&mut self, who: Option<usize>, name: &str) -> Option<Expect> {
        match who {
            None => {
                self.stats.unknown_handle += 1;
                Some(Expect::ErrorUnlogged)
            }
            Some(i) if !allowed(name, self.live[i].model.state) => {
                self.stats.refused_by_table += 1;
                Some(Expect::Error)
            }
            Some(_) => None,
        }
    }

    fn arg_error(&mut self) -> Expect {
        self.stats.refused_by_argument += 1;
        Expect::Error
    }

    /// The table's verdict, then the argument rule `refused` for an allowed call.
    fn expect(
        &mut self,
        who: Option<usize>,
        name: &str,
        refused: impl FnOnce(&Model, &[Variable]) -> bool,
    ) -> Expect {
        if let Some(e) = self.gate(who, name) {
            return e;
        }
        let i = who.expect("the gate passes live instances only");
        if refused(&self.live[i].model, &self.vars) {
            self.arg_error()
        } else {
            Expect::Ok
        }
    }

    fn real_value(&mut self) -> f64 {
        match self.rng.below(10) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            _ => (self.rng.unit() - 0.5) * 6.0,
        }
    }

    fn free_state_entries_of(&mut self, owner: fmi2Component) {
        let (gone, kept): (Vec<FmuState>, Vec<FmuState>) =
            self.states.drain(..).partition(|s| s.owner == owner);
        self.states = kept;
        self.freed_states.extend(gone.iter().map(|s| s.handle));
    }

    fn step(&mut self, epoch: Instant) {
        if self.live.is_empty() || (self.live.len() < 4 && self.rng.chance(0.01)) {
            return self.instantiate(epoch);
        }
        // Half of the calls are guided: a function the table allows in the state of a
        // chosen instance, so that runs get past initialization and out of the error
        // state instead of being refused from the first wrong call on.
        if self.rng.chance(0.5) {
            let i = self.rng.below(self.live.len());
            self.prefer = Some(i);
            let op = match self.live[i].model.state {
                CsState::Instantiated => self.rng.pick(&[5, 7, 16, 16, 3, 26]),
                CsState::InitializationMode => self.rng.pick(&[9, 9, 13, 16, 16, 26, 29]),
                CsState::StepComplete => self
                    .rng
                    .pick(&[20, 20, 20, 20, 20, 13, 16, 26, 27, 29, 30, 33, 11, 12]),
                CsState::Terminated => self.rng.pick(&[12, 13, 33, 26, 27]),
                CsState::Error => self.rng.pick(&[12, 27, 27, 13, 26]),
                _ => 1,
            };
            return self.op(epoch, op);
        }
        let op = self.rng.below(40);
        self.op(epoch, op)
    }

    fn op(&mut self, epoch: Instant, op: usize) {
        match op {
            0 => self.instantiate(epoch),
            1 => self.free_instance(epoch),
            2 => self.platform_and_version(epoch),
            3 | 4 => self.set_debug_logging(epoch),
            5 | 6 => self.setup_experiment(epoch),
            7 | 8 => self.simple(epoch, "fmi2EnterInitializationMode"),
            9 | 10 => self.simple(epoch, "fmi2ExitInitializationMode"),
            11 => self.simple(epoch, "fmi2Terminate"),
            12 => self.simple(epoch, "fmi2Reset"),
            13..=15 => self.get_real(epoch),
            16..=18 => self.set_real(epoch),
            19 => self.other_types(epoch),
            20..=25 => self.do_step(epoch),
            26 => self.get_fmu_state(epoch),
            27 => self.set_fmu_state(epoch),
            28 => self.free_fmu_state(epoch),
            29 => self.serialize(epoch),
            30 | 31 => self.deserialize(epoch),
            32 => self.unsupported(epoch),
            33 | 34 => self.status(epoch),
            _ => self.simple(epoch, "fmi2EnterInitializationMode"),
        }
    }

    fn instantiate(&mut self, epoch: Instant) {
        let env = self.next_env;
        self.next_env += 1;
        let cb = callbacks(env);
        let name = CString::new(format!("fuzz{env}")).expect("no NUL");
        let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").expect("no NUL");
        // docs/fmu.md: NULL for a missing name, model exchange, a wrong or NULL GUID,
        // a NULL callback struct; one log line for each but the last.
        let (name_p, ty, guid_p, funcs, valid, logged): (
            *const c_char,
            fmi2Type,
            *const c_char,
            *const fmi2CallbackFunctions,
            bool,
            bool,
        ) = match self.rng.below(8) {
            0 => (
                std::ptr::null(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                &*cb,
                false,
                true,
            ),
            1 => (
                name.as_ptr(),
                fmi2Type_fmi2ModelExchange,
                self.guid.as_ptr(),
                &*cb,
                false,
                true,
            ),
            2 => (
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                wrong.as_ptr(),
                &*cb,
                false,
                true,
            ),
            3 => (
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                std::ptr::null(),
                &*cb,
                false,
                true,
            ),
            4 => (
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                std::ptr::null(),
                false,
                false,
            ),
            _ => (
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                &*cb,
                true,
                false,
            ),
        };
        let logging_on = self.rng.below(2) as fmi2Boolean;
        let f = self.fmi.fmi2Instantiate;
        let c = self.timed(
            epoch,
            format!("fmi2Instantiate(env {env}, valid {valid})"),
            || unsafe { f(name_p, ty, guid_p, std::ptr::null(), funcs, 0, logging_on) },
        );
        let lines = take_log();
        let refusals = lines.iter().filter(|l| l.status == ERROR).count();
        if valid == c.is_null() || refusals != usize::from(logged) {
            self.fail(format!(
                "fmi2Instantiate: valid {valid} gave {c:?} with {refusals} error lines"
            ));
        }
        if !c.is_null() {
            self.stats.instances_created += 1;
            self.live.push(Instance {
                handle: c,
                env,
                model: Model::fresh(&self.vars),
                _callbacks: cb,
            });
        }
    }

    fn free_instance(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let f = self.fmi.fmi2FreeInstance;
        self.timed(epoch, format!("fmi2FreeInstance({who:?})"), || unsafe {
            f(c)
        });
        // No status; an unknown handle must be a no-op and log nothing. A live one is
        // freed in every state (the standard's table allows it everywhere but
        // stepInProgress and fatal, which this FMU handles alike: docs/fmu.md).
        let lines = take_log();
        if lines.iter().any(|l| l.status != OK) {
            self.fail("fmi2FreeInstance logged a refusal".into());
        }
        if let Some(i) = who {
            let gone = self.live.swap_remove(i);
            self.freed.push(gone.handle);
            self.free_state_entries_of(gone.handle);
        }
    }

    fn platform_and_version(&mut self, epoch: Instant) {
        let (p, v) = (self.fmi.fmi2GetTypesPlatform, self.fmi.fmi2GetVersion);
        let (tp, ver) = self.timed(epoch, "fmi2GetTypesPlatform/Version".into(), || unsafe {
            (
                CStr::from_ptr(p()).to_owned(),
                CStr::from_ptr(v()).to_owned(),
            )
        });
        // fmi2TypesPlatform.h and fmi2Functions.h: "default" and "2.0".
        if tp.as_bytes() != b"default" || ver.as_bytes() != b"2.0" {
            self.fail(format!("platform {tp:?}, version {ver:?}"));
        }
    }

    fn set_debug_logging(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let names = [
            "logStatusError",
            "logStatusDiscard",
            "logCalls",
            "logEvents",
            "logBogus",
        ];
        let n = self.rng.below(4);
        let chosen: Vec<&str> = (0..n).map(|_| self.rng.pick(&names)).collect();
        let owned: Vec<CString> = chosen
            .iter()
            .map(|s| CString::new(*s).expect("no NUL"))
            .collect();
        let mut ptrs: Vec<fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        let null_entry = n > 0 && self.rng.chance(0.1);
        if null_entry {
            ptrs[0] = std::ptr::null();
        }
        let null_list = n > 0 && self.rng.chance(0.1);
        let list = if null_list {
            std::ptr::null()
        } else {
            ptrs.as_ptr()
        };
        let on = self.rng.below(3) as fmi2Boolean;
        let name = "fmi2SetDebugLogging";
        // §2.1.5: the categories must be among the declared ones (<LogCategories>).
        let bad = null_list || null_entry || chosen.contains(&"logBogus");
        let expect = self.expect(who, name, |_, _| bad);
        let f = self.fmi.fmi2SetDebugLogging;
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, {on}, {chosen:?})"),
            || unsafe { f(c, on, n, list) },
        );
        self.check(who, name, expect, st);
    }

    fn setup_experiment(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let start = match self.rng.below(6) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            _ => (self.rng.unit() - 0.3) * 4.0,
        };
        let stop_defined = self.rng.below(3) as fmi2Boolean; // 2: also "true" in C
        let stop = match self.rng.below(6) {
            0 => f64::NAN,
            1 => start - 1.0,
            2 => start + 0.004,
            _ => start + 0.5 + self.rng.unit() * 10.0,
        };
        let tolerance = self.real_value();
        let name = "fmi2SetupExperiment";
        // §4.2.2 / docs/fmu.md: a finite startTime, and a defined stopTime is finite
        // and not before it; the tolerance is not used by this FMU.
        let stop_opt = (stop_defined != 0).then_some(stop);
        let args_ok = start.is_finite() && stop_opt.is_none_or(|s| s.is_finite() && s >= start);
        let expect = self.expect(who, name, |_, _| !args_ok);
        let f = self.fmi.fmi2SetupExperiment;
        let tol_def = self.rng.below(2) as fmi2Boolean;
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, start {start}, stop {stop_opt:?})"),
            || unsafe { f(c, tol_def, tolerance, start, stop_defined, stop) },
        );
        if self.check(who, name, expect, st) {
            let m = &mut self.live[who.expect("live")].model;
            m.start = start;
            m.time = start;
            m.stop = stop_opt;
        }
    }

    /// The functions without arguments, and their transitions (§4.2.4's state machine).
    fn simple(&mut self, epoch: Instant, name: &'static str) {
        let (who, c) = self.component();
        let f = match name {
            "fmi2EnterInitializationMode" => self.fmi.fmi2EnterInitializationMode,
            "fmi2ExitInitializationMode" => self.fmi.fmi2ExitInitializationMode,
            "fmi2Terminate" => self.fmi.fmi2Terminate,
            _ => self.fmi.fmi2Reset,
        };
        let vars = self.vars.clone();
        // Initialization fails on an invalid parameter (docs/fmu.md).
        let expect = self.expect(who, name, |m, vars| {
            name == "fmi2ExitInitializationMode" && !m.params_valid(vars)
        });
        let st = self.timed(epoch, format!("{name}({who:?})"), || unsafe { f(c) });
        if self.check(who, name, expect, st) {
            let m = &mut self.live[who.expect("live")].model;
            match name {
                "fmi2EnterInitializationMode" => {
                    m.state = CsState::InitializationMode;
                    m.time = m.start;
                }
                "fmi2ExitInitializationMode" => {
                    m.state = CsState::StepComplete;
                    m.initialized = true;
                }
                "fmi2Terminate" => m.state = CsState::Terminated,
                _ => *m = Model::fresh(&vars),
            }
        }
    }

    /// A value reference: mostly the model's, sometimes unknown ones.
    fn vr(&mut self) -> u32 {
        if self.rng.chance(0.08) {
            self.rng.pick(&[8, 99, 114, 4242, u32::MAX])
        } else {
            self.vars[self.rng.below(self.vars.len())].vr
        }
    }

    fn get_real(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let n = self.rng.below(4);
        let vrs: Vec<u32> = (0..n).map(|_| self.vr()).collect();
        let mut out = vec![f64::NAN; n];
        let null_vr = n > 0 && self.rng.chance(0.05);
        let null_out = n > 0 && self.rng.chance(0.05);
        let name = "fmi2GetReal";
        let vars = self.vars.clone();
        let known: Vec<Option<Variable>> = vrs
            .iter()
            .map(|vr| vars.iter().find(|v| v.vr == *vr).cloned())
            .collect();
        let needs_outputs = known.iter().flatten().any(|v| v.causality == "output");
        let expect = self.expect(who, name, |m, vars| {
            // Outputs before initialization are those of a controller started from
            // the current values; invalid parameters have none (docs/fmu.md).
            n > 0
                && (null_vr
                    || null_out
                    || known.iter().any(|k| k.is_none())
                    || (needs_outputs && !m.initialized && !m.params_valid(vars)))
        });
        let f = self.fmi.fmi2GetReal;
        let vp = if null_vr {
            std::ptr::null()
        } else {
            vrs.as_ptr()
        };
        let op = if null_out {
            std::ptr::null_mut()
        } else {
            out.as_mut_ptr()
        };
        let st = self.timed(epoch, format!("{name}({who:?}, {vrs:?})"), || unsafe {
            f(c, vp, n, op)
        });
        if self.check(who, name, expect, st) && n > 0 {
            let m = &self.live[who.expect("live")].model;
            for (k, v) in known.iter().flatten().enumerate() {
                match m.value(v.vr) {
                    Some(x) if x.to_bits() != out[k].to_bits() => self.fail(format!(
                        "{name}: vr {} read {} but {x} was set",
                        v.vr, out[k]
                    )),
                    None if !out[k].is_finite() => {
                        self.fail(format!("{name}: output vr {} = {}", v.vr, out[k]))
                    }
                    _ => {}
                }
            }
        }
    }

    fn set_real(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let n = 1 + self.rng.below(3);
        let vrs: Vec<u32> = (0..n).map(|_| self.vr()).collect();
        let vars = self.vars.clone();
        let values: Vec<f64> = vrs
            .iter()
            .map(|vr| {
                let v = vars.iter().find(|v| v.vr == *vr);
                match v {
                    Some(v) if v.causality == "parameter" => {
                        // Only values whose validity the model knows (Model::params_valid)
                        // or non-finite ones (refused when set).
                        if self.rng.chance(0.1) {
                            self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
                        } else {
                            v.start.expect("start") * self.rng.pick(&[0.5, 1.0, 1.5, 1.5, -1.0])
                        }
                    }
                    _ => self.real_value(),
                }
            })
            .collect();
        let null_vr = self.rng.chance(0.04);
        let null_val = self.rng.chance(0.04);
        let name = "fmi2SetReal";
        let expect = self.expect(who, name, |m, vars| {
            let before_init =
                matches!(m.state, CsState::Instantiated | CsState::InitializationMode);
            // FMI 2.0.4 §4.2.4 and the variable's causality / variability: inputs and
            // parameters before the end of initialization; afterwards inputs and
            // tunable parameters only; never outputs; finite values (docs/fmu.md), and
            // a tunable gain set while running is validated at once (must be ≥ 0).
            let bad = null_vr
                || null_val
                || vrs
                    .iter()
                    .zip(&values)
                    .any(|(vr, x)| match vars.iter().find(|v| v.vr == *vr) {
                        None => true,
                        Some(v) => {
                            !x.is_finite()
                                || match v.causality.as_str() {
                                    "input" => false,
                                    "parameter" if before_init => false,
                                    // A gain is validated where it lands: the last value given for
                                    // it in this call (an earlier one is overwritten).
                                    "parameter" => {
                                        let last = vrs.iter().zip(&values).rfind(|(r, _)| *r == vr);
                                        v.variability != "tunable"
                                            || last.is_some_and(|(_, y)| *y < 0.0)
                                    }
                                    _ => true,
                                }
                        }
                    });
            bad
        });
        let f = self.fmi.fmi2SetReal;
        let vp = if null_vr {
            std::ptr::null()
        } else {
            vrs.as_ptr()
        };
        let xp = if null_val {
            std::ptr::null()
        } else {
            values.as_ptr()
        };
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, {vrs:?}, {values:?})"),
            || unsafe { f(c, vp, n, xp) },
        );
        if self.check(who, name, expect, st) {
            let m = &mut self.live[who.expect("live")].model;
            for (vr, x) in vrs.iter().zip(&values) {
                if let Some(slot) = m.values.iter_mut().find(|(v, _)| v == vr) {
                    slot.1 = *x;
                }
            }
        }
    }

    /// Integer, Boolean, String access: the model has Real variables only, so every
    /// value reference is unknown (an empty request succeeds).
    fn other_types(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let n = self.rng.below(3);
        let vrs: Vec<u32> = (0..n).map(|_| self.vr()).collect();
        let which = self.rng.below(6);
        let name = [
            "fmi2GetInteger",
            "fmi2GetBoolean",
            "fmi2GetString",
            "fmi2SetInteger",
            "fmi2SetBoolean",
            "fmi2SetString",
        ][which];
        let expect = self.expect(who, name, |_, _| n > 0);
        let mut ints = [0i32; 4];
        let mut strs: [fmi2String; 4] = [std::ptr::null(); 4];
        let fmi = &self.fmi;
        let (gi, gb, gs, si, sb, ss) = (
            fmi.fmi2GetInteger,
            fmi.fmi2GetBoolean,
            fmi.fmi2GetString,
            fmi.fmi2SetInteger,
            fmi.fmi2SetBoolean,
            fmi.fmi2SetString,
        );
        let vp = vrs.as_ptr();
        let st = self.timed(epoch, format!("{name}({who:?}, {vrs:?})"), || unsafe {
            match which {
                0 => gi(c, vp, n, ints.as_mut_ptr()),
                1 => gb(c, vp, n, ints.as_mut_ptr()),
                2 => gs(c, vp, n, strs.as_mut_ptr()),
                3 => si(c, vp, n, ints.as_ptr()),
                4 => sb(c, vp, n, ints.as_ptr()),
                _ => ss(c, vp, n, strs.as_ptr()),
            }
        });
        self.check(who, name, expect, st);
    }

    fn do_step(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let t = who.map_or(0.0, |i| self.live[i].model.time);
        let cp = match self.rng.below(12) {
            0 => f64::NAN,
            1 => t + 1e-3,
            2 => t - 0.5,
            3 => f64::NEG_INFINITY,
            _ => t,
        };
        let h = match self.rng.below(14) {
            0 => 0.0,
            1 => -1e-3,
            2 => f64::NAN,
            3 => f64::INFINITY,
            4 => -0.0,
            5 => 1e-2,
            6 => 1e-6,
            _ => 1e-3 * (0.2 + self.rng.unit()),
        };
        let name = "fmi2DoStep";
        let expect = self.expect(who, name, |m, _| {
            // §4.2.2: h > 0 (finite); currentCommunicationPoint is the FMU's time (the
            // harness's wrong points are off by far more than docs/fmu.md's 1e-9
            // tolerance); never past a defined stopTime (docs/fmu.md: beyond
            // 1e-9·max(1, |stop|)).
            let next = cp + h;
            let past_stop = m.stop.is_some_and(|s| next > s + 1e-9 * s.abs().max(1.0));
            !(h.is_finite() && h > 0.0) || cp != m.time || past_stop
        });
        let flag = self.rng.below(2) as fmi2Boolean;
        let f = self.fmi.fmi2DoStep;
        let st = self.timed(epoch, format!("{name}({who:?}, {cp}, {h})"), || unsafe {
            f(c, cp, h, flag)
        });
        if self.check(who, name, expect, st) {
            self.live[who.expect("live")].model.time = cp + h;
        }
    }

    fn get_fmu_state(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        // *slot: NULL (a new state), a live state (reuse), or a dead one.
        let (reuse, mut slot) = match self.rng.below(5) {
            0..=2 => (None, std::ptr::null_mut()),
            3 => self.state_arg(),
            _ => (None, self.foreign.as_mut_ptr().cast()),
        };
        let null_slot = self.rng.chance(0.05);
        let name = "fmi2GetFMUstate";
        let expect = self.expect(who, name, |_, _| {
            null_slot || (reuse.is_none() && !slot.is_null())
        });
        let f = self.fmi.fmi2GetFMUstate;
        let sp: *mut fmi2FMUstate = if null_slot {
            std::ptr::null_mut()
        } else {
            &mut slot
        };
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, reuse {reuse:?})"),
            || unsafe { f(c, sp) },
        );
        if self.check(who, name, expect, st) {
            let i = who.expect("live");
            let (owner, model) = (self.live[i].handle, self.live[i].model.clone());
            match reuse {
                Some(k) => {
                    if slot != self.states[k].handle {
                        self.fail(format!("{name}: reused state moved to {slot:?}"));
                    }
                    self.states[k] = FmuState {
                        handle: slot,
                        owner,
                        model,
                        size: None,
                    };
                }
                None => {
                    if slot.is_null() || self.states.iter().any(|s| s.handle == slot) {
                        self.fail(format!("{name}: new state {slot:?}"));
                    }
                    self.states.push(FmuState {
                        handle: slot,
                        owner,
                        model,
                        size: None,
                    });
                }
            }
        }
    }

    fn set_fmu_state(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let (k, s) = self.state_arg();
        let name = "fmi2SetFMUstate";
        let expect = self.expect(who, name, |_, _| k.is_none());
        let f = self.fmi.fmi2SetFMUstate;
        let st = self.timed(epoch, format!("{name}({who:?}, {k:?})"), || unsafe {
            f(c, s)
        });
        if self.check(who, name, expect, st) {
            let restored = self.states[k.expect("live state")].model.clone();
            self.live[who.expect("live")].model = restored;
        }
    }

    fn free_fmu_state(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let (k, mut slot) = if self.rng.chance(0.1) {
            (None, std::ptr::null_mut())
        } else {
            self.state_arg()
        };
        let null_slot = self.rng.chance(0.05);
        let name = "fmi2FreeFMUstate";
        let expect = self.expect(who, name, |_, _| {
            null_slot || (k.is_none() && !slot.is_null())
        });
        let f = self.fmi.fmi2FreeFMUstate;
        let sp: *mut fmi2FMUstate = if null_slot {
            std::ptr::null_mut()
        } else {
            &mut slot
        };
        let st = self.timed(epoch, format!("{name}({who:?}, {k:?})"), || unsafe {
            f(c, sp)
        });
        if self.check(who, name, expect, st) {
            if !slot.is_null() {
                self.fail(format!("{name}: *FMUstate not cleared"));
            }
            if let Some(k) = k {
                let gone = self.states.swap_remove(k);
                self.freed_states.push(gone.handle);
            }
        }
    }

    fn serialize(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let (k, s) = self.state_arg();
        let known = k.and_then(|k| self.states[k].size);
        if known.is_none() || self.rng.chance(0.2) {
            // fmi2SerializedFMUstateSize first (also to learn the size).
            let null_size = self.rng.chance(0.05);
            let name = "fmi2SerializedFMUstateSize";
            let expect = self.expect(who, name, |_, _| k.is_none() || null_size);
            let mut size = 0usize;
            let sp: *mut usize = if null_size {
                std::ptr::null_mut()
            } else {
                &mut size
            };
            let f = self.fmi.fmi2SerializedFMUstateSize;
            let st = self.timed(epoch, format!("{name}({who:?}, {k:?})"), || unsafe {
                f(c, s, sp)
            });
            if self.check(who, name, expect, st) {
                self.states[k.expect("live")].size = Some(size);
            }
            return;
        }
        let need = known.expect("known size");
        let size = match self.rng.below(6) {
            0 => need - 1,
            1 => 0,
            2 => need + 100,
            _ => need,
        };
        let mut buf = vec![0u8; need + 100];
        let null_buf = self.rng.chance(0.05);
        let name = "fmi2SerializeFMUstate";
        let expect = self.expect(who, name, |_, _| k.is_none() || size < need || null_buf);
        let bp: *mut fmi2Byte = if null_buf {
            std::ptr::null_mut()
        } else {
            buf.as_mut_ptr().cast()
        };
        let f = self.fmi.fmi2SerializeFMUstate;
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, {k:?}, {size})"),
            || unsafe { f(c, s, bp, size) },
        );
        if self.check(who, name, expect, st) {
            if buf[need..].iter().any(|&b| b != 0) {
                self.fail(format!("{name}: wrote past the {need} bytes of the state"));
            }
            buf.truncate(need);
            let model = self.states[k.expect("live")].model.clone();
            if self.blobs.len() > 16 {
                self.blobs.swap_remove(self.rng.below(16));
            }
            self.blobs.push(Blob { bytes: buf, model });
        }
    }

    /// A blob made invalid: bytes changed (the CRC catches them), or resealed with a
    /// correct CRC but a machine state no instance can be in, another model's
    /// fingerprint or an older format version (docs/fmu.md's format).
    fn mutate(&mut self, good: &[u8]) -> Vec<u8> {
        self.stats.blobs_mutated += 1;
        let mut b = good.to_vec();
        let reseal = |b: &mut Vec<u8>| {
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
        };
        match self.rng.below(7) {
            0 => b.truncate(self.rng.below(good.len())),
            1 => {
                let i = self.rng.below(b.len());
                b[i] ^= 1 << self.rng.below(8);
            }
            2 => b.push(self.rng.next() as u8),
            3 => {
                // Machine state word (payload word 0, after the 32-byte header).
                let bad = self
                    .rng
                    .pick(&[0u64, 3, 1 << 3, 1 << 4, 1 << 5, 1 << 8, 1 << 9]);
                b[32..40].copy_from_slice(&bad.to_le_bytes());
                reseal(&mut b);
            }
            4 => {
                b[24] ^= 0x5a; // fingerprint: another model
                reseal(&mut b);
            }
            5 => {
                b[8..16].copy_from_slice(&0u64.to_le_bytes()); // version 0
                reseal(&mut b);
            }
            _ => {
                let n = self.rng.below(300);
                b = (0..n).map(|_| self.rng.next() as u8).collect();
            }
        }
        if b == good {
            b.push(0); // the mutation changed nothing: make it a padding one
        }
        b
    }

    fn deserialize(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let pick = (!self.blobs.is_empty()).then(|| self.rng.below(self.blobs.len()));
        let (bytes, model) = match pick {
            Some(j) if self.rng.chance(0.5) => (
                self.blobs[j].bytes.clone(),
                Some(self.blobs[j].model.clone()),
            ),
            Some(j) => {
                let good = self.blobs[j].bytes.clone();
                (self.mutate(&good), None)
            }
            None => {
                let n = self.rng.below(64);
                ((0..n).map(|_| self.rng.next() as u8).collect(), None)
            }
        };
        let (reuse, mut slot) = if self.rng.chance(0.8) {
            (None, std::ptr::null_mut())
        } else {
            self.state_arg()
        };
        let null_bytes = self.rng.chance(0.03);
        let null_slot = self.rng.chance(0.03);
        let name = "fmi2DeSerializeFMUstate";
        let bad =
            model.is_none() || null_bytes || null_slot || (reuse.is_none() && !slot.is_null());
        let expect = self.expect(who, name, |_, _| bad);
        let size = bytes.len();
        let bp: *const fmi2Byte = if null_bytes {
            std::ptr::null()
        } else {
            bytes.as_ptr().cast()
        };
        let sp: *mut fmi2FMUstate = if null_slot {
            std::ptr::null_mut()
        } else {
            &mut slot
        };
        let f = self.fmi.fmi2DeSerializeFMUstate;
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, {size} bytes, good {})", model.is_some()),
            || unsafe { f(c, bp, if null_bytes { size.max(1) } else { size }, sp) },
        );
        if self.check(who, name, expect, st) {
            let owner = self.live[who.expect("live")].handle;
            let entry = FmuState {
                handle: slot,
                owner,
                model: model.expect("good blob"),
                size: Some(size),
            };
            match reuse {
                Some(k) => self.states[k] = entry,
                None => self.states.push(entry),
            }
        }
    }

    /// The functions of capabilities the model description does not declare
    /// (providesDirectionalDerivative, canInterpolateInputs, maxOutputDerivativeOrder,
    /// canRunAsynchronuously all default to false / 0): refused where allowed.
    fn unsupported(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let which = self.rng.below(4);
        let name = [
            "fmi2GetDirectionalDerivative",
            "fmi2SetRealInputDerivatives",
            "fmi2GetRealOutputDerivatives",
            "fmi2CancelStep",
        ][which];
        let expect = self.expect(who, name, |_, _| true);
        let fmi = &self.fmi;
        let (dd, sid, god, cs) = (
            fmi.fmi2GetDirectionalDerivative,
            fmi.fmi2SetRealInputDerivatives,
            fmi.fmi2GetRealOutputDerivatives,
            fmi.fmi2CancelStep,
        );
        let vr = [0u32];
        let order = [1i32];
        let mut x = [0.0f64];
        let st = self.timed(epoch, format!("{name}({who:?})"), || unsafe {
            match which {
                0 => dd(
                    c,
                    vr.as_ptr(),
                    1,
                    vr.as_ptr(),
                    1,
                    x.as_ptr(),
                    x.as_mut_ptr(),
                ),
                1 => sid(c, vr.as_ptr(), 1, order.as_ptr(), x.as_ptr()),
                2 => god(c, vr.as_ptr(), 1, order.as_ptr(), x.as_mut_ptr()),
                _ => cs(c),
            }
        });
        self.check(who, name, expect, st);
    }

    /// §4.2.3's status queries. The kinds: fmi2DoStepStatus, fmi2PendingStatus,
    /// fmi2LastSuccessfulTime, fmi2Terminated (0..=3); any other value is an invalid
    /// argument. A slave that cannot give a status returns fmi2Discard (§2.1.3).
    fn status(&mut self, epoch: Instant) {
        let (who, c) = self.component();
        let which = self.rng.below(5);
        let name = [
            "fmi2GetStatus",
            "fmi2GetRealStatus",
            "fmi2GetIntegerStatus",
            "fmi2GetBooleanStatus",
            "fmi2GetStringStatus",
        ][which];
        let kind = self.rng.pick(&[0u32, 1, 2, 3, 2, 3, 7]) as fmi2StatusKind;
        let null_out = self.rng.chance(0.1);
        let expect = match self.gate(who, name) {
            Some(e) => e,
            None if kind > 3 => self.arg_error(),
            // Nowhere to put an answer: refused, with either status.
            None if null_out => Expect::Refused,
            None => Expect::OkOrDiscard,
        };
        let mut status_out: fmi2Status = 99;
        let mut real_out = f64::NAN;
        let mut int_out: i32 = -7;
        let mut str_out: fmi2String = std::ptr::null();
        let fmi = &self.fmi;
        let (gs, gr, gi, gb, gstr) = (
            fmi.fmi2GetStatus,
            fmi.fmi2GetRealStatus,
            fmi.fmi2GetIntegerStatus,
            fmi.fmi2GetBooleanStatus,
            fmi.fmi2GetStringStatus,
        );
        let st = self.timed(
            epoch,
            format!("{name}({who:?}, kind {kind}, null {null_out})"),
            || unsafe {
                match which {
                    0 => gs(
                        c,
                        kind,
                        if null_out {
                            std::ptr::null_mut()
                        } else {
                            &mut status_out
                        },
                    ),
                    1 => gr(
                        c,
                        kind,
                        if null_out {
                            std::ptr::null_mut()
                        } else {
                            &mut real_out
                        },
                    ),
                    2 => gi(
                        c,
                        kind,
                        if null_out {
                            std::ptr::null_mut()
                        } else {
                            &mut int_out
                        },
                    ),
                    3 => gb(
                        c,
                        kind,
                        if null_out {
                            std::ptr::null_mut()
                        } else {
                            &mut int_out
                        },
                    ),
                    _ => gstr(
                        c,
                        kind,
                        if null_out {
                            std::ptr::null_mut()
                        } else {
                            &mut str_out
                        },
                    ),
                }
            },
        );
        let answered = self.check(who, name, expect, st);
        if answered && !null_out {
            let m = &self.live[who.expect("live")].model;
            // The answers the standard defines: the end of the last step, and whether
            // the slave wants the simulation to end (this one never does).
            let right = match which {
                1 => {
                    kind == fmi2StatusKind_fmi2LastSuccessfulTime
                        && real_out.to_bits() == m.time.to_bits()
                }
                3 => kind == fmi2StatusKind_fmi2Terminated && int_out == 0,
                _ => true,
            };
            if !right {
                self.fail(format!(
                    "{name}: answered kind {kind}: {real_out} / {int_out}, time {}",
                    m.time
                ));
            }
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v}: not a number")),
        Err(_) => default,
    }
}

#[test]
fn random_calling_sequences() {
    let calls = env_u64("FMU_FUZZ_CALLS", 10_000);
    let seed = env_u64("FMU_FUZZ_SEED", 0x5eed_f00d);
    let (guid, vars) = variables();
    let path = library_path();
    let epoch = Instant::now();

    // Watchdog: a call running longer than the limit aborts the process with the seed
    // (a hang cannot be caught by the call itself).
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis(200));
        let started = CALL_STARTED_MS.load(Ordering::SeqCst);
        if started != 0 && now_ms(epoch).saturating_sub(started) > CALL_LIMIT.as_millis() as u64 {
            eprintln!(
                "FMU fuzz: call {} hangs (> {CALL_LIMIT:?}); seed {seed}",
                CALL_INDEX.load(Ordering::SeqCst)
            );
            std::process::abort();
        }
    });

    let mut h = Harness {
        fmi: Fmi::load(&path),
        rng: Rng(seed),
        seed,
        guid: CString::new(guid).expect("no NUL"),
        vars,
        live: Vec::new(),
        freed: Vec::new(),
        states: Vec::new(),
        freed_states: Vec::new(),
        blobs: Vec::new(),
        next_env: 1,
        foreign: Box::new([0x4e4d_4349_4e53_5421; 8]),
        history: VecDeque::new(),
        stats: Stats::default(),
        prefer: None,
    };
    while h.stats.calls < calls {
        h.step(epoch);
    }

    // Every instance can still be freed, and is unknown afterwards.
    for inst in std::mem::take(&mut h.live) {
        let (free, reset) = (h.fmi.fmi2FreeInstance, h.fmi.fmi2Reset);
        unsafe { free(inst.handle) };
        // Under logCalls the free itself is traced (status OK); nothing else may be.
        if take_log().iter().any(|l| l.status != OK) {
            panic!("seed {seed}: fmi2FreeInstance logged a refusal");
        }
        let st = unsafe { reset(inst.handle) };
        let lines = take_log();
        assert!(
            st == ERROR && lines.is_empty(),
            "seed {seed}: freed instance answered {st}"
        );
    }
    assert!(
        h.foreign.iter().all(|&w| w == 0x4e4d_4349_4e53_5421),
        "seed {seed}: the foreign buffer was written"
    );
    let s = &h.stats;
    println!(
        "FMU fuzz: seed {seed}, {} calls in {:.1} s ({} instances); statuses OK {} / Discard {} / Error {} / Fatal {}; \
         refused by the state table {}, by an argument {}, unknown handle {}; {} mutated blobs",
        s.calls,
        epoch.elapsed().as_secs_f64(),
        s.instances_created,
        s.by_status[0],
        s.by_status[2],
        s.by_status[3],
        s.by_status[4],
        s.refused_by_table,
        s.refused_by_argument,
        s.unknown_handle,
        s.blobs_mutated,
    );
    // The run must have exercised what it claims to (a generator that never reached a
    // state would make the checks vacuous).
    assert!(
        s.by_status[0] > 0
            && s.by_status[2] > 0
            && s.refused_by_table > 0
            && s.refused_by_argument > 0
    );
    assert!(s.unknown_handle > 0 && s.blobs_mutated > 0);
}
