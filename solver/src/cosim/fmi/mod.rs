//! A generic importer of FMI 2.0 co-simulation FMUs.
//!
//! # Lifecycle
//!
//! 1. [`Fmu::load`] (or [`Fmu::load_with`]) unpacks the `.fmu` zip into a temporary
//!    folder (entries escaping it are refused), reads `modelDescription.xml`
//!    leniently ([`ModelDescription`]), checks it (fmiVersion 2.0, a
//!    `<CoSimulation>` element, optionally the GUID), dlopens
//!    `binaries/<platform>/<modelIdentifier>.<ext>` and resolves the fmi2
//!    functions it needs. A missing symbol is an error naming it.
//! 2. [`Fmu::instantiate`] calls fmi2Instantiate and gives an [`Instance`] that
//!    holds an `Arc` of the loaded library and unpacked folder, so it can live
//!    beside (or outlive) the `Fmu` value. Any number of instances may exist.
//! 3. On the instance: `setup_experiment` → `set_*` (parameters, inputs) →
//!    `enter_initialization_mode` → `exit_initialization_mode` → repeatedly
//!    `set_*` / `do_step` / `get_*` → `terminate` (or `reset`, back to step 2's
//!    state). Dropping the instance calls fmi2Terminate if it is initialized and
//!    not yet terminated, then fmi2FreeInstance; after fmi2Fatal nothing more is
//!    called (FMI 2.0 §2.1.3: no function may be called after fmi2Fatal) and the
//!    instance's memory is deliberately leaked.
//! 4. When the last `Fmu` / `Instance` referring to the library is gone, the
//!    library is closed and then the temporary folder removed.
//!
//! With `InstanceOptions::call_timeout` every call of an instance runs on a worker
//! thread of its own and is awaited at most that long; one that does not return
//! is abandoned ([`FmiError::TimedOut`], `watchdog.rs`), and the instance's memory
//! is leaked as after fmi2Fatal.
//!
//! Every FMI call that returns fmi2Discard, fmi2Error, fmi2Fatal or fmi2Pending
//! becomes [`FmiError::Status`] carrying the function name, the status and every
//! message the FMU logged during that call; fmi2Warning is a success (its message
//! stays in [`Instance::messages`]).
//!
//! # Safety argument
//!
//! * **dlopen** (`Library::new`) runs the library's initializers: loading an FMU
//!   means trusting its code, exactly as any FMI master does.
//! * **Symbols** are resolved with the function-pointer types that bindgen
//!   generated from the official FMI 2.0 headers (`fmi-sys`), so the Rust
//!   signatures are the header's; the `Library` is kept alive (in the same `Arc`)
//!   as long as any copied function pointer may be called.
//! * **Calls** pass a component returned by fmi2Instantiate and not yet freed
//!   (the `Instance` owns it and frees it once, in `Drop`), arrays of exactly the
//!   length passed as `nvr` (checked before the call), and NUL-terminated strings
//!   that outlive the call.
//! * **Callbacks**: the `fmi2CallbackFunctions` struct, the logger environment and
//!   the message sink are boxed and owned by the instance; they stay at the same
//!   address until after fmi2FreeInstance (FMI 2.0 lets the FMU keep the
//!   pointer). The logger's Rust half catches panics, so none unwinds into C.
//! * `Instance` is `Send` but not `Sync`: FMI 2.0 allows calls from any thread as
//!   long as one instance is not called concurrently, which `&mut self` ensures.

mod archive;
mod error;
#[cfg(test)]
mod fake;
mod instance;
mod library;
mod logger;
mod model_description;
mod watchdog;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use error::{Causality, FmiError, LogMessage, Status, VariableType};
pub use instance::{Instance, InstanceOptions};
pub use model_description::{
    CoSimulation, DefaultExperiment, ModelDescription, ScalarVariable, Variability,
};
pub use watchdog::any_call_abandoned;

/// The FMI value reference of a variable.
pub type ValueReference = u32;

/// Options of [`Fmu::load_with`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// If set, the model description's GUID must be this one.
    pub expected_guid: Option<String>,
}

/// A loaded FMI 2.0 co-simulation FMU: its model description and its library.
#[derive(Clone)]
pub struct Fmu {
    inner: Arc<library::Loaded>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.inner.fmu_path)
            .field("model_name", &self.inner.model_description.model_name)
            .finish_non_exhaustive()
    }
}

/// The platform folder below `binaries/` and the library extension.
fn platform() -> (&'static str, &'static str) {
    if cfg!(target_os = "windows") {
        (
            if cfg!(target_pointer_width = "64") {
                "win64"
            } else {
                "win32"
            },
            "dll",
        )
    } else if cfg!(target_os = "macos") {
        ("darwin64", "dylib")
    } else if cfg!(target_pointer_width = "64") {
        ("linux64", "so")
    } else {
        ("linux32", "so")
    }
}

impl Fmu {
    /// Loads the FMU at `path` without a GUID check.
    pub fn load(path: impl AsRef<Path>) -> Result<Fmu, FmiError> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// Loads the FMU at `path`: unpack, read and check `modelDescription.xml`,
    /// dlopen the binary, resolve the fmi2 functions.
    pub fn load_with(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Fmu, FmiError> {
        let path = path.as_ref();
        let dir = archive::unpack(path)?;
        let xml = dir.path().join("modelDescription.xml");
        if !xml.is_file() {
            return Err(FmiError::MissingEntry {
                path: path.to_path_buf(),
                entry: "modelDescription.xml".to_string(),
            });
        }
        let text = std::fs::read(&xml).map_err(|e| FmiError::Unpack {
            path: path.to_path_buf(),
            reason: format!("modelDescription.xml: {e}"),
        })?;
        let label = PathBuf::from(format!("{}!modelDescription.xml", path.display()));
        let text = String::from_utf8(text).map_err(|e| FmiError::Xml {
            file: label.clone(),
            position: None,
            message: format!(
                "not UTF-8 (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let md = ModelDescription::parse(&text, &label)?;
        if md.fmi_version.trim() != "2.0" {
            return Err(FmiError::UnsupportedVersion {
                path: path.to_path_buf(),
                found: md.fmi_version.clone(),
            });
        }
        let Some(cs) = md.co_simulation.clone() else {
            return Err(FmiError::NoCoSimulation {
                path: path.to_path_buf(),
            });
        };
        if let Some(expected) = &options.expected_guid {
            if expected.trim() != md.guid.trim() {
                return Err(FmiError::GuidMismatch {
                    path: path.to_path_buf(),
                    expected: expected.clone(),
                    found: md.guid.clone(),
                });
            }
        }
        let (platform, ext) = platform();
        let entry = format!("binaries/{platform}/{}.{ext}", cs.model_identifier);
        let binary = dir.path().join(&entry);
        if !binary.is_file() {
            return Err(FmiError::MissingEntry {
                path: path.to_path_buf(),
                entry,
            });
        }
        let loaded = library::Loaded::open(path, &binary, md, dir)?;
        Ok(Fmu {
            inner: Arc::new(loaded),
        })
    }

    /// The model description.
    pub fn model_description(&self) -> &ModelDescription {
        &self.inner.model_description
    }

    /// The `.fmu` file this was loaded from.
    pub fn path(&self) -> &Path {
        &self.inner.fmu_path
    }

    /// The temporary folder the FMU is unpacked in (removed when the last
    /// `Fmu` / `Instance` of this load is dropped).
    pub fn unpacked_dir(&self) -> &Path {
        self.inner.dir.path()
    }

    /// The value reference of variable `name`, checked to have one of the
    /// `causalities` (any if empty) and the type `ty`.
    pub fn value_reference(
        &self,
        name: &str,
        causalities: &[Causality],
        ty: VariableType,
    ) -> Result<ValueReference, FmiError> {
        self.model_description()
            .lookup(name, causalities, Some(ty))
            .map(|v| v.value_reference)
    }

    /// Calls fmi2Instantiate (co-simulation) and returns the instance.
    pub fn instantiate(
        &self,
        instance_name: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, FmiError> {
        Instance::new(self.inner.clone(), instance_name, options)
    }
}
