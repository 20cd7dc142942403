//! A run owns its output folder: a lock (`capflow.lock`, an advisory `flock` held
//! for the life of the run, so a killed run releases it) refuses a second run into
//! the same folder, and a new run refuses a folder holding another run's files
//! unless told to clear them. Only files capflow writes are recognised and cleared
//! (by name: `summary.json`, `checkpoint.capflow`, `frames/ux_0003.png`,
//! `fields/field_0003.vti`...); anything else in the folder stays.

use crate::output::Quantity;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// Name of the lock file.
pub const LOCK_FILE: &str = "capflow.lock";

/// Why a run cannot have its folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// Another process holds the lock.
    #[error("{} is in use by another capflow run (pid {pid}); wait for it, or choose another --out", dir.display())]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The other run's pid, as it wrote it ("unknown" when it had not yet).
        pid: String,
    },
    /// The folder holds another run's outputs.
    #[error("{} holds the files of an earlier run ({}); {hint}", dir.display(), list(files))]
    Occupied {
        /// The folder.
        dir: PathBuf,
        /// Some of its capflow files.
        files: Vec<PathBuf>,
        /// What to do.
        hint: String,
    },
    /// The folder or lock could not be created, or a file not removed.
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// Where.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

fn list(files: &[PathBuf]) -> String {
    let mut s: Vec<String> = files
        .iter()
        .take(3)
        .map(|p| p.display().to_string())
        .collect();
    if files.len() > 3 {
        s.push(format!("and {} more", files.len() - 3));
    }
    s.join(", ")
}

/// The lock on a folder; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

/// Create `dir` if needed and lock it for this process.
pub fn lock(dir: &Path) -> Result<FolderLock, FolderError> {
    std::fs::create_dir_all(dir).map_err(|source| FolderError::Io {
        action: "create the output folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(LOCK_FILE);
    let io = |action, source| FolderError::Io {
        action,
        path: path.clone(),
        source,
    };
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| io("open the lock file", e))?;
    // SAFETY: flock on a file descriptor we own.
    let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r != 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            let pid = pid.trim().to_string();
            return Err(FolderError::Locked {
                dir: dir.to_path_buf(),
                pid: if pid.is_empty() {
                    "unknown".into()
                } else {
                    pid
                },
            });
        }
        return Err(io("lock", e));
    }
    file.set_len(0).map_err(|e| io("write the lock file", e))?;
    file.rewind().map_err(|e| io("write the lock file", e))?;
    write!(file, "{}", std::process::id()).map_err(|e| io("write the lock file", e))?;
    Ok(FolderLock { _file: file })
}

fn numbered(name: &str, prefix: &str, ext: &str) -> bool {
    name.strip_prefix(prefix)
        .and_then(|r| r.strip_suffix(ext))
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

/// A temporary of the atomic writer: `.<name>.tmp-<pid>-<n>`.
fn temporary_of(name: &str) -> Option<&str> {
    let inner = name.strip_prefix('.')?;
    let at = inner.rfind(".tmp-")?;
    Some(&inner[..at])
}

fn is_top(name: &str) -> bool {
    const TOP: [&str; 9] = [
        "summary.json",
        super::checkpoint::CHECKPOINT_FILE,
        "fields.pvd",
        "capsules.csv",
        "capsules.csv.partial",
        "capsules.png",
        "last_good.vti",
        "last_good_capsules.vtp",
        ".capflow-write-test",
    ];
    TOP.contains(&name) || temporary_of(name).is_some_and(is_top)
}

fn is_frame(name: &str) -> bool {
    Quantity::ALL
        .iter()
        .any(|q| numbered(name, &format!("{}_", q.name()), ".png"))
        || temporary_of(name).is_some_and(is_frame)
}

fn is_field(name: &str) -> bool {
    numbered(name, "field_", ".vti")
        || numbered(name, "capsules_", ".vtp")
        || temporary_of(name).is_some_and(is_field)
}

/// The files capflow writes that are in `dir` (relative paths, sorted).
pub fn capflow_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut scan = |sub: &str, keep: fn(&str) -> bool| {
        let Ok(rd) = std::fs::read_dir(dir.join(sub)) else {
            return;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_file()) && keep(&name) {
                out.push(Path::new(sub).join(name));
            }
        }
    };
    scan("", is_top);
    scan("frames", is_frame);
    scan("fields", is_field);
    out.sort();
    out
}

/// Remove `files` (relative to `dir`), then `frames/` and `fields/` if left empty.
pub fn clear(dir: &Path, files: &[PathBuf]) -> Result<(), FolderError> {
    for f in files {
        let p = dir.join(f);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(FolderError::Io {
                    action: "remove the earlier run's file",
                    path: p,
                    source,
                })
            }
        }
    }
    for sub in ["frames", "fields"] {
        // fails when not empty: the user's own files stay
        let _ = std::fs::remove_dir(dir.join(sub));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_capflow_names_are_recognised() {
        assert!(is_top("summary.json") && is_top(".summary.json.tmp-12-3"));
        assert!(is_frame("ux_0003.png") && is_frame("pressure_0000.png"));
        assert!(!is_frame("ux_final.png") && !is_frame("notes.txt"));
        assert!(is_field("field_0001.vti") && is_field("capsules_0001.vtp"));
        assert!(!is_field("mesh.vtu") && !is_top("my_summary.json"));
    }
}
