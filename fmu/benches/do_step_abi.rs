//! fmi2DoStep (1 ms, default parameters) through the C ABI of the packaged library,
//! against a direct call of `controller::Controller::do_step`: the cost of the FMI layer.
//!
//! The library is dlopen'ed from `$FMU_SHARED_LIBRARY` if set, else from
//! `$CARGO_TARGET_DIR/release/libNeuromuscularController.so` (default target dir: the
//! workspace's), the very file scripts/build_fmu.sh packs: run that script first.
//!
//!     scripts/build_fmu.sh && cargo bench -p neuromuscular-controller-fmu --bench do_step_abi

use std::hint::black_box;
use std::path::PathBuf;

use controller::{Controller, Inputs, Params};
use criterion::{criterion_group, criterion_main, Criterion};
use fmi_sys::fmi2::*;
use libloading::{Library, Symbol};

const H: f64 = 1e-3;

fn library_path() -> PathBuf {
    if let Some(p) = std::env::var_os("FMU_SHARED_LIBRARY") {
        return PathBuf::from(p);
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("target")
        });
    target.join("release").join("libNeuromuscularController.so")
}

fn theta0() -> f64 {
    88f64.to_radians()
}

fn bench_direct(c: &mut Criterion) {
    let inputs = Inputs {
        elbow_angle: theta0() - 0.01,
        elbow_angle_reference: theta0(),
    };
    let mut ctl = Controller::new(Params::default(), 0.0, inputs).expect("default controller");
    c.bench_function("Controller::do_step (direct, h = 1 ms)", |b| {
        // Exactly what fmi2DoStep does inside (the outputs are read by fmi2GetReal).
        b.iter(|| black_box(ctl.do_step(black_box(inputs), black_box(H))))
    });
}

fn bench_abi(c: &mut Criterion) {
    let path = library_path();
    // SAFETY: loading our own FMU library; its initialisers do nothing unusual.
    let lib = unsafe { Library::new(&path) }.unwrap_or_else(|e| {
        panic!(
            "cannot load {}: {e} (run scripts/build_fmu.sh)",
            path.display()
        )
    });
    unsafe {
        let instantiate: Symbol<
            unsafe extern "C" fn(
                fmi2String,
                fmi2Type,
                fmi2String,
                fmi2String,
                *const fmi2CallbackFunctions,
                fmi2Boolean,
                fmi2Boolean,
            ) -> fmi2Component,
        > = lib.get(b"fmi2Instantiate").expect("fmi2Instantiate");
        let setup: Symbol<
            unsafe extern "C" fn(
                fmi2Component,
                fmi2Boolean,
                fmi2Real,
                fmi2Real,
                fmi2Boolean,
                fmi2Real,
            ) -> fmi2Status,
        > = lib
            .get(b"fmi2SetupExperiment")
            .expect("fmi2SetupExperiment");
        let enter: Symbol<unsafe extern "C" fn(fmi2Component) -> fmi2Status> =
            lib.get(b"fmi2EnterInitializationMode").expect("enter");
        let exit: Symbol<unsafe extern "C" fn(fmi2Component) -> fmi2Status> =
            lib.get(b"fmi2ExitInitializationMode").expect("exit");
        let set_real: Symbol<
            unsafe extern "C" fn(
                fmi2Component,
                *const fmi2ValueReference,
                usize,
                *const fmi2Real,
            ) -> fmi2Status,
        > = lib.get(b"fmi2SetReal").expect("fmi2SetReal");
        let do_step: Symbol<
            unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status,
        > = lib.get(b"fmi2DoStep").expect("fmi2DoStep");
        let free: Symbol<unsafe extern "C" fn(fmi2Component)> =
            lib.get(b"fmi2FreeInstance").expect("free");

        let functions = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let guid =
            std::ffi::CString::new(NeuromuscularController::model_description::GUID).expect("GUID");
        let comp = instantiate(
            c"bench".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!comp.is_null(), "fmi2Instantiate failed");
        assert_eq!(setup(comp, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2OK);
        assert_eq!(enter(comp), fmi2Status_fmi2OK);
        let vr = NeuromuscularController::model_description::Var::ElbowAngle
            .info()
            .value_reference;
        assert_eq!(
            set_real(comp, &vr, 1, &(theta0() - 0.01)),
            fmi2Status_fmi2OK
        );
        assert_eq!(exit(comp), fmi2Status_fmi2OK);
        let mut k: u64 = 0;
        c.bench_function("fmi2DoStep (C ABI, dlopen'ed .so, h = 1 ms)", |b| {
            b.iter(|| {
                // t = k*h as a master without drift computes it (Reference-FMUs style).
                let status = do_step(comp, black_box(k as f64 * H), black_box(H), 1);
                k += 1;
                black_box(status)
            })
        });
        free(comp);
    }
}

criterion_group!(benches, bench_direct, bench_abi);
criterion_main!(benches);
