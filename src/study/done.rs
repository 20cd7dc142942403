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
    /// Cut: a checkpoint of this scene and no finished summary; resume it.
    Cut,
    /// Files of another run: of another scene, or with a summary the study cannot
    /// vouch for. `kept` is what would be lost by running afresh: the ending of a
    /// finished run, or "cut" for a resumable checkpoint; `None` for the leftovers of
    /// a run killed before its first checkpoint.
    Other {
        /// The finished run's ending, or "cut".
        kept: Option<String>,
    },
}

/// The study's marker: which scene finished, how.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Marker {
    /// Hash of the scene as run.
    pub scene_hash: String,
    /// `ending` of its summary.
    pub ending: String,
}

/// A run folder's `summary.json`, parsed (`None` when missing or unreadable).
pub fn summary(dir: &Path) -> Option<serde_json::Value> {
    let limit = crate::output::limited::JSON_BYTES;
    let t = crate::output::limited::read_text_limited(&dir.join("summary.json"), limit).ok()?;
    serde_json::from_str(&t).ok()
}

/// The status of `dir` for a run whose scene hashes to `hash`.
pub fn status(dir: &Path, hash: &str) -> Status {
    let summary = summary(dir);
    // a checkpoint is this run's only when it is of the same scene
    let cut = dir.join(CHECKPOINT_FILE).exists().then(|| {
        if crate::run::Checkpoint::peek_scene_hash(dir).as_deref() == Some(hash) {
            Status::Cut
        } else {
            Status::Other {
                kept: Some("cut".into()),
            }
        }
    });
    let Some(s) = summary else {
        return cut.unwrap_or(Status::Fresh);
    };
    let ending = s["ending"].as_str().unwrap_or("").to_string();
    if ending == "interrupted" || ending.is_empty() {
        return cut.unwrap_or(Status::Other { kept: None });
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
        _ => Status::Other { kept: Some(ending) },
    }
}

/// What differs between the scene a run folder's `summary.json` records and `scene`:
/// up to five dotted keys with both values (`geometry.l: 20 -> 24`).
pub fn changes(dir: &Path, scene: &Scene) -> Vec<String> {
    let Some(old) = summary(dir)
        .map(|s| s["scene"].clone())
        .filter(|v| !v.is_null())
    else {
        return vec!["the run records no scene".into()];
    };
    let new = serde_json::to_value(scene).unwrap_or_default();
    let mut out = Vec::new();
    diff("", &old, &new, &mut out);
    if out.is_empty() {
        out.push("the same keys, another scene hash (another capflow version?)".into());
    }
    out.truncate(5);
    out
}

fn diff(key: &str, old: &serde_json::Value, new: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let sub = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                let none = Value::Null;
                diff(
                    &sub,
                    a.get(k).unwrap_or(&none),
                    b.get(k).unwrap_or(&none),
                    out,
                );
            }
        }
        (a, b) if a != b => out.push(format!("{key}: {a} -> {b}")),
        _ => {}
    }
}

fn read_marker(dir: &Path) -> Option<Marker> {
    let limit = crate::output::limited::JSON_BYTES;
    let t = crate::output::limited::read_text_limited(&dir.join(MARKER_FILE), limit).ok()?;
    serde_json::from_str(&t).ok()
}

/// Write the marker after a run ended; reads the ending from its summary.
pub fn write_marker(dir: &Path, hash: &str) -> Result<Option<String>, StudyError> {
    let path = dir.join("summary.json");
    let limit = crate::output::limited::JSON_BYTES;
    let Ok(text) = crate::output::limited::read_text_limited(&path, limit) else {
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
