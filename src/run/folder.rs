//! A run owns its output folder: a lock (`capflow.lock`) refuses a second run into
//! the same folder, and a new run refuses a folder holding another run's files
//! unless told to clear them. Only files capflow writes are recognised and cleared
//! (by name: `summary.json`, `checkpoint.capflow`, `frames/ux_0003.png`,
//! `fields/field_0003.vti`...); anything else in the folder stays.
//!
//! How the lock is held, per platform:
//! - Unix: an advisory lock on `capflow.lock` ([`File::try_lock`], a `flock`), held
//!   for the life of the run, so a killed run releases it; the holder removes the
//!   file while it still holds the lock, and a new holder checks that the file it
//!   locked is still the one at the path (else it takes the lock again), so removing
//!   it never lets two runs in;
//! - Windows: `capflow.lock` open for writing without write sharing: the system
//!   refuses a second writer until the handle closes, which a killed run's does too;
//! - elsewhere, and with `RUSTFLAGS='--cfg capflow_force_portable'` (which builds
//!   this fallback on Linux): the file is created exclusively (`create_new`) and
//!   removed when the run ends. A killed run leaves it behind; the refusal says so.

use crate::output::Quantity;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file.
pub const LOCK_FILE: &str = "capflow.lock";

/// Why a run cannot have its folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// Another process holds the lock.
    #[error("{} is in use by another capflow run (pid {pid}){hint}; wait for it, or choose another --out", dir.display())]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The other run's pid, as it wrote it ("unknown" when it had not yet).
        pid: String,
        /// More on a lock that may be stale (empty where the system releases the
        /// lock of a killed run).
        hint: &'static str,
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

/// The lock on a folder; released when dropped (or when the process ends). Dropped,
/// it removes the lock file, `frames/` and `fields/` when they are empty, and the
/// folders it created when they are empty: a run that fails before writing anything
/// leaves nothing behind.
#[derive(Debug)]
pub struct FolderLock {
    file: Option<File>,
    /// The lock file, removed when dropped.
    path: PathBuf,
    /// The output folder.
    dir: PathBuf,
    /// The outermost folder [`lock`] created (it and those below it up to `dir` are
    /// removed when left empty).
    created: Option<PathBuf>,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Unix: removed while the lock is held (see the module doc); elsewhere the
        // handle is closed first, which the exclusive-create and share-mode locks need.
        #[cfg(all(unix, not(capflow_force_portable)))]
        let _ = std::fs::remove_file(&self.path);
        drop(self.file.take());
        #[cfg(not(all(unix, not(capflow_force_portable))))]
        let _ = std::fs::remove_file(&self.path);
        for sub in ["frames", "fields"] {
            // fails when not empty: files stay
            let _ = std::fs::remove_dir(self.dir.join(sub));
        }
        if let Some(top) = &self.created {
            let mut d = self.dir.as_path();
            while std::fs::remove_dir(d).is_ok() && d != top {
                match d.parent() {
                    Some(p) => d = p,
                    None => break,
                }
            }
        }
    }
}

/// What taking the lock found.
enum Hold {
    /// The lock is this process's: the open lock file.
    Ours(File),
    /// Another run holds it: its pid and a hint.
    Theirs(String, &'static str),
}

type Taken = Result<Hold, (&'static str, std::io::Error)>;

/// The pid a lock file holds ("unknown" when empty or unreadable).
fn pid_in(file: Option<File>) -> String {
    let mut pid = String::new();
    if let Some(f) = file {
        let _ = f.take(64).read_to_string(&mut pid);
    }
    match pid.trim() {
        "" => "unknown".into(),
        p => p.into(),
    }
}

#[cfg(all(unix, not(capflow_force_portable)))]
fn hold(path: &Path) -> Taken {
    use std::os::unix::fs::MetadataExt;
    loop {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| ("open the lock file", e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Ok(Hold::Theirs(pid_in(Some(file)), ""))
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(("lock", e)),
        }
        // The holder before us may have removed the file between our open and our
        // lock: then we hold a lock nobody else can see; take the new file's.
        let ours = file.metadata().map_err(|e| ("lock", e))?;
        match std::fs::metadata(path) {
            Ok(m) if m.dev() == ours.dev() && m.ino() == ours.ino() => return Ok(Hold::Ours(file)),
            _ => continue,
        }
    }
}

#[cfg(all(windows, not(capflow_force_portable)))]
fn hold(path: &Path) -> Taken {
    use std::os::windows::fs::OpenOptionsExt;
    const FILE_SHARE_READ: u32 = 1;
    const ERROR_SHARING_VIOLATION: i32 = 32;
    let open = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .share_mode(FILE_SHARE_READ)
        .open(path);
    match open {
        Ok(file) => Ok(Hold::Ours(file)),
        Err(e) if e.raw_os_error() == Some(ERROR_SHARING_VIOLATION) => {
            Ok(Hold::Theirs(pid_in(File::open(path).ok()), ""))
        }
        Err(e) => Err(("open the lock file", e)),
    }
}

#[cfg(any(capflow_force_portable, not(any(unix, windows))))]
fn hold(path: &Path) -> Taken {
    hold_exclusive(path)
}

/// The lock of the portable build: the lock file created exclusively, removed when
/// the lock is dropped. Compiled (and tested) everywhere.
#[cfg_attr(
    not(any(capflow_force_portable, not(any(unix, windows)))),
    allow(dead_code)
)]
fn hold_exclusive(path: &Path) -> Taken {
    match OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(path)
    {
        Ok(file) => Ok(Hold::Ours(file)),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(Hold::Theirs(
            pid_in(File::open(path).ok()),
            ", or left behind by a run that was killed: if no run uses the folder, remove capflow.lock",
        )),
        Err(e) => Err(("create the lock file", e)),
    }
}

/// The outermost folder of `dir` that does not exist yet (`None` when `dir` exists),
/// refused when something on the way is not a folder.
pub fn missing_part(dir: &Path) -> Result<Option<PathBuf>, FolderError> {
    let mut missing = None;
    for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        match std::fs::metadata(a) {
            Ok(m) if m.is_dir() => return Ok(missing),
            Ok(_) => {
                return Err(FolderError::Io {
                    action: "use as the output folder",
                    path: dir.to_path_buf(),
                    source: std::io::Error::other(format!(
                        "{} is a file, not a folder",
                        a.display()
                    )),
                })
            }
            // under a file the path is "not a directory": the walk up finds the file
            Err(e)
                if e.kind() == std::io::ErrorKind::NotFound
                    || e.kind() == std::io::ErrorKind::NotADirectory =>
            {
                missing = Some(a.to_path_buf())
            }
            Err(source) => {
                return Err(FolderError::Io {
                    action: "use as the output folder",
                    path: a.to_path_buf(),
                    source,
                })
            }
        }
    }
    Ok(missing)
}

/// Create `dir` if needed and lock it for this process.
pub fn lock(dir: &Path) -> Result<FolderLock, FolderError> {
    let created = missing_part(dir)?;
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
    let file = match hold(&path).map_err(|(action, e)| io(action, e))? {
        Hold::Ours(file) => file,
        Hold::Theirs(pid, hint) => {
            return Err(FolderError::Locked {
                dir: dir.to_path_buf(),
                pid,
                hint,
            })
        }
    };
    // From here the guard cleans up whatever fails.
    let mut lock = FolderLock {
        file: Some(file),
        path: path.clone(),
        dir: dir.to_path_buf(),
        created,
    };
    let f = lock.file.as_mut().expect("just set");
    f.set_len(0).map_err(|e| io("write the lock file", e))?;
    f.rewind().map_err(|e| io("write the lock file", e))?;
    write!(f, "{}", std::process::id()).map_err(|e| io("write the lock file", e))?;
    Ok(lock)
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

    #[test]
    fn a_lock_dropped_leaves_only_what_was_written() {
        let top = std::env::temp_dir().join(format!("capflow-lock-drop-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&top);
        let dir = top.join("a/b");
        let first = lock(&dir).unwrap();
        assert!(dir.join(LOCK_FILE).is_file());
        assert!(matches!(lock(&dir), Err(FolderError::Locked { .. })));
        std::fs::create_dir_all(dir.join("frames")).unwrap();
        drop(first);
        assert!(
            !top.exists(),
            "the folders the lock created, left empty, go with it"
        );
        let second = lock(&dir).unwrap();
        std::fs::write(dir.join("summary.json"), "{}").unwrap();
        drop(second);
        assert!(dir.join("summary.json").is_file(), "a written file stays");
        assert!(!dir.join(LOCK_FILE).exists(), "the lock file goes");
        let file = top.join("file");
        std::fs::write(&file, "").unwrap();
        let e = lock(&file.join("out")).unwrap_err().to_string();
        assert!(e.contains("is a file, not a folder"), "{e}");
        let _ = std::fs::remove_dir_all(&top);
    }

    #[test]
    fn the_exclusive_create_lock_refuses_a_second_holder_and_goes_with_the_first() {
        let dir = std::env::temp_dir().join(format!("capflow-lock-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(LOCK_FILE);
        let Ok(Hold::Ours(mut f)) = hold_exclusive(&path) else {
            panic!("the first holder should get the lock");
        };
        write!(f, "4242").unwrap();
        let first = FolderLock {
            file: Some(f),
            path: path.clone(),
            dir: dir.clone(),
            created: None,
        };
        match hold_exclusive(&path) {
            Ok(Hold::Theirs(pid, hint)) => {
                assert_eq!(pid, "4242");
                assert!(hint.contains("remove capflow.lock"), "{hint}");
            }
            _ => panic!("a second holder should be refused"),
        }
        drop(first);
        assert!(!path.exists(), "the lock file should go with the lock");
        assert!(matches!(hold_exclusive(&path), Ok(Hold::Ours(..))));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
