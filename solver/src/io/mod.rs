//! Files the engine and the application write: atomically ([`atomic`]) and, for
//! tables, as CSV ([`csv`]); and the JSON files users write, read with the failing
//! field's path in errors ([`json`]). The bottom layer of the crate: it uses nothing of the
//! crate, so `fe` and the app (`report`, `cosim::simulate`) can both use it.

pub mod atomic;
pub mod csv;
pub mod json;

pub use atomic::{remove_stale_temporaries, write_atomic, AtomicFile, WriteError};
