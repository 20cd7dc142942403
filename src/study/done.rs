//! Is a run folder finished, cut, or something else? The completion marker is the
//! run's `summary.json` (its `ending`, anything but `interrupted`) together with the
//! hash of the scene as run; a summary without a `scene_hash` gets it from the
//! study's own marker `study_done.json`, written next to it when the study saw the run
//! finish, or from the scene the summary records (re-hashed).

use super::{io_err, StudyError};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// File name of the study's completion marker inside a run folder.
pub const MARKER_FILE: &str = "study_done.json";
/// The checkpoint a cut run leaves (see `capflow resume`).
pub use crate::run::CHECKPOINT_FILE;

/// FNV-1a (64 bit) of `bytes` as 16 hex digits (the run's own scene hash function).
pub fn fnv_hex(bytes: &[u8]) -> String {
    crate::scene::hash_hex(bytes)
}

/// Hash of a scene as run (after overrides), as `summary.json`'s `scene_hash`.
pub fn scene_hash(scene: &Scene) -> String {
    crate::scene::hash_hex(crate::scene::scene_toml(scene).as_bytes())
}

/// Where a run folder stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// Nothing there yet.
    Fresh,
    /// Finished with this ending (`end_time`, `steady_state`, `unstable`, ...).
    Finished(String),
    /// Cut: a checkpoint and no finished summary; resume it.
    Cut,
    /// Files of another scene (or a summary the study cannot vouch for): run afresh.
    Stale,
}

/// The study's marker: which scene finished, how.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Marker {
    /// Hash of the scene as run.
    pub scene_hash: String,
    /// `ending` of its summary.
    pub ending: String,
}

/// The status of `dir` for a run whose scene hashes to `hash`.
pub fn status(dir: &Path, hash: &str) -> Status {
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let cut = dir.join(CHECKPOINT_FILE).exists();
    let Some(s) = summary else {
        return if cut { Status::Cut } else { Status::Fresh };
    };
    let ending = s["ending"].as_str().unwrap_or("").to_string();
    if ending == "interrupted" || ending.is_empty() {
        return if cut { Status::Cut } else { Status::Stale };
    }
    // The summary's own hash, else the study's marker, else the hash of the scene the
    // summary says it ran (a run made by an emitted job line has no marker).
    let recorded = match s["scene_hash"].as_str() {
        Some(h) => Some(h.to_string()),
        None => read_marker(dir).map(|m| m.scene_hash).or_else(|| {
            serde_json::from_value::<Scene>(s["scene"].clone())
                .ok()
                .map(|sc| scene_hash(&sc))
        }),
    };
    match recorded {
        Some(h) if h == hash => Status::Finished(ending),
        _ => Status::Stale,
    }
}

fn read_marker(dir: &Path) -> Option<Marker> {
    let t = std::fs::read_to_string(dir.join(MARKER_FILE)).ok()?;
    serde_json::from_str(&t).ok()
}

/// Write the marker after a run ended; reads the ending from its summary.
pub fn write_marker(dir: &Path, hash: &str) -> Result<Option<String>, StudyError> {
    let path = dir.join("summary.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| StudyError::Manifest {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let ending = v["ending"].as_str().unwrap_or("").to_string();
    let m = Marker {
        scene_hash: hash.to_string(),
        ending: ending.clone(),
    };
    let p = dir.join(MARKER_FILE);
    let json = serde_json::to_string_pretty(&m).expect("marker serialises");
    crate::output::write_bytes_atomic(&p, json.as_bytes()).map_err(|e| StudyError::Io {
        path: p.clone(),
        source: std::io::Error::other(e.to_string()),
    })?;
    Ok(Some(ending))
}

/// Remove the study's marker of a stale run (`capflow run --force` clears the rest).
pub fn clear_stale(dir: &Path) -> Result<(), StudyError> {
    let p = dir.join(MARKER_FILE);
    if p.exists() {
        std::fs::remove_file(&p).map_err(io_err(&p))?;
    }
    Ok(())
}
