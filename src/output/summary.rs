//! `summary.json`: any `serde::Serialize` value (the run's parameters in lattice and
//! physical units, MLUPs, diagnostics...), pretty-printed with a trailing newline and
//! written atomically, so a reader never sees half a summary.

use std::path::Path;

use serde::Serialize;

use super::atomic::write_bytes_atomic;
use super::{OutputError, Result};

/// Serialise `value` as pretty JSON to `path`, atomically. Non-finite floats, which
/// JSON cannot hold, are written as `null` by serde_json.
pub fn write_summary<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| OutputError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    bytes.push(b'\n');
    write_bytes_atomic(path, &bytes)
}
