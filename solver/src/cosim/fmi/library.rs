//! The dlopened FMU library and its fmi2 functions.

use std::path::{Path, PathBuf};

use fmi_sys::fmi2::*;
use libloading::Library;
use tempfile::TempDir;

use super::error::FmiError;
use super::model_description::ModelDescription;

/// The function type inside one of bindgen's `Option<unsafe extern "C" fn ..>`
/// aliases, so the table below holds non-nullable pointers of the header's types.
pub(crate) trait FnPointer {
    type F: Copy;
}
impl<T: Copy> FnPointer for Option<T> {
    type F = T;
}
type Fn<T> = <T as FnPointer>::F;

/// The fmi2 functions a co-simulation master calls.
#[derive(Clone, Copy)]
pub(crate) struct Api {
    pub(crate) instantiate: Fn<fmi2InstantiateTYPE>,
    pub(crate) free_instance: Fn<fmi2FreeInstanceTYPE>,
    pub(crate) set_debug_logging: Fn<fmi2SetDebugLoggingTYPE>,
    pub(crate) setup_experiment: Fn<fmi2SetupExperimentTYPE>,
    pub(crate) enter_initialization_mode: Fn<fmi2EnterInitializationModeTYPE>,
    pub(crate) exit_initialization_mode: Fn<fmi2ExitInitializationModeTYPE>,
    pub(crate) terminate: Fn<fmi2TerminateTYPE>,
    pub(crate) reset: Fn<fmi2ResetTYPE>,
    pub(crate) get_real: Fn<fmi2GetRealTYPE>,
    pub(crate) get_integer: Fn<fmi2GetIntegerTYPE>,
    pub(crate) get_boolean: Fn<fmi2GetBooleanTYPE>,
    pub(crate) get_string: Fn<fmi2GetStringTYPE>,
    pub(crate) set_real: Fn<fmi2SetRealTYPE>,
    pub(crate) set_integer: Fn<fmi2SetIntegerTYPE>,
    pub(crate) set_boolean: Fn<fmi2SetBooleanTYPE>,
    pub(crate) set_string: Fn<fmi2SetStringTYPE>,
    pub(crate) do_step: Fn<fmi2DoStepTYPE>,
}

/// Resolves one symbol as the Option-typed alias `T` and requires it non-NULL.
///
/// # Safety
/// `T` must be the function-pointer type of `name` in the FMI 2.0 headers.
unsafe fn symbol<T: Copy>(
    lib: &Library,
    path: &Path,
    name: &'static str,
) -> Result<Fn<Option<T>>, FmiError> {
    let missing = || FmiError::MissingSymbol {
        path: path.to_path_buf(),
        symbol: name,
    };
    let mut c_name = name.as_bytes().to_vec();
    c_name.push(0);
    // SAFETY: `Option<T>` is a nullable function pointer of the header's type
    // (caller's contract); libloading copies the symbol's address into it.
    let f: Option<T> = unsafe { lib.get::<Option<T>>(&c_name) }
        .map(|s| *s)
        .map_err(|_| missing())?;
    f.ok_or_else(missing)
}

/// Everything one load of an FMU owns. Field order is drop order: the function
/// table, then the library (dlclose), then the unpacked folder.
pub(crate) struct Loaded {
    pub(crate) api: Api,
    /// `None` only for the fake FMU of the unit tests (`fake.rs`), whose
    /// functions are Rust's.
    _library: Option<Library>,
    pub(crate) model_description: ModelDescription,
    pub(crate) fmu_path: PathBuf,
    /// `file://` URI of the `resources` folder, for fmi2Instantiate.
    pub(crate) resource_uri: String,
    pub(crate) dir: TempDir,
}

impl Loaded {
    pub(crate) fn open(
        fmu_path: &Path,
        binary: &Path,
        model_description: ModelDescription,
        dir: TempDir,
    ) -> Result<Loaded, FmiError> {
        // SAFETY: loading a library runs its initializers; an FMU's code is
        // trusted by the act of simulating it (as in every FMI master).
        let library = unsafe { Library::new(binary) }.map_err(|e| FmiError::LibraryLoad {
            path: binary.to_path_buf(),
            reason: e.to_string(),
        })?;
        macro_rules! sym {
            ($t:ty, $name:literal) => {
                // SAFETY: $t is the header's type of $name (fmi2FunctionTypes.h).
                unsafe { symbol::<Fn<$t>>(&library, binary, $name) }?
            };
        }
        let api = Api {
            instantiate: sym!(fmi2InstantiateTYPE, "fmi2Instantiate"),
            free_instance: sym!(fmi2FreeInstanceTYPE, "fmi2FreeInstance"),
            set_debug_logging: sym!(fmi2SetDebugLoggingTYPE, "fmi2SetDebugLogging"),
            setup_experiment: sym!(fmi2SetupExperimentTYPE, "fmi2SetupExperiment"),
            enter_initialization_mode: sym!(
                fmi2EnterInitializationModeTYPE,
                "fmi2EnterInitializationMode"
            ),
            exit_initialization_mode: sym!(
                fmi2ExitInitializationModeTYPE,
                "fmi2ExitInitializationMode"
            ),
            terminate: sym!(fmi2TerminateTYPE, "fmi2Terminate"),
            reset: sym!(fmi2ResetTYPE, "fmi2Reset"),
            get_real: sym!(fmi2GetRealTYPE, "fmi2GetReal"),
            get_integer: sym!(fmi2GetIntegerTYPE, "fmi2GetInteger"),
            get_boolean: sym!(fmi2GetBooleanTYPE, "fmi2GetBoolean"),
            get_string: sym!(fmi2GetStringTYPE, "fmi2GetString"),
            set_real: sym!(fmi2SetRealTYPE, "fmi2SetReal"),
            set_integer: sym!(fmi2SetIntegerTYPE, "fmi2SetInteger"),
            set_boolean: sym!(fmi2SetBooleanTYPE, "fmi2SetBoolean"),
            set_string: sym!(fmi2SetStringTYPE, "fmi2SetString"),
            do_step: sym!(fmi2DoStepTYPE, "fmi2DoStep"),
        };
        let resource_uri = file_uri(&dir.path().join("resources"));
        Ok(Loaded {
            api,
            _library: Some(library),
            model_description,
            fmu_path: fmu_path.to_path_buf(),
            resource_uri,
            dir,
        })
    }
}

#[cfg(test)]
impl Loaded {
    /// A loaded FMU whose functions are `api` (Rust functions) and whose model
    /// description is `model_description`: no library, an empty folder.
    pub(crate) fn fake(api: Api, model_description: ModelDescription) -> Loaded {
        let dir = tempfile::tempdir().expect("a temporary folder");
        Loaded {
            api,
            _library: None,
            model_description,
            fmu_path: PathBuf::from("fake.fmu"),
            resource_uri: file_uri(&dir.path().join("resources")),
            dir,
        }
    }
}

/// `file:///...` URI of an absolute path, percent-encoding all but the RFC 3986
/// unreserved characters and `/`.
pub(crate) fn file_uri(path: &Path) -> String {
    let mut uri = String::from("file://");
    let text = path.to_string_lossy();
    if !text.starts_with('/') {
        uri.push('/');
    }
    for b in text.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                uri.push(b as char)
            }
            _ => uri.push_str(&format!("%{b:02X}")),
        }
    }
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uri_encodes_what_is_not_unreserved() {
        assert_eq!(
            file_uri(Path::new("/tmp/a b/res%")),
            "file:///tmp/a%20b/res%25"
        );
        assert_eq!(file_uri(Path::new("/x/resources")), "file:///x/resources");
    }
}
