//! Atomic file writes: the content goes to a temporary file in the destination's own
//! folder (`.<name>.tmp-<pid>-<n>`), which is renamed over the destination only once
//! it is complete. A rename within one folder is atomic on POSIX file systems, so a
//! run killed at any moment leaves either the previous file or the new one under the
//! final name, never a half-written one. A write that fails removes its temporary
//! file. (A stray temporary can only survive a kill during the write; its name starts
//! with a dot and says what it was for.)
//!
//! Frames and fields are protected against killed processes, not power loss: their
//! data is not fsync'ed, which would make writing hundreds of frames slow on some
//! file systems. [`write_durable`] (the checkpoint) also fsyncs the file before the
//! rename and the folder after it, so it survives a crash of the machine as well.
//!
//! Missing parent folders are created.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::{OutputError, Result};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary name used for `path`: same folder, hidden, unique per process and
/// call.
fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| OutputError::invalid(path, "the path does not name a file"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        n
    );
    Ok(path.with_file_name(tmp))
}

/// Create `dir` and its parents if missing, with an error naming it.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    if dir.as_os_str().is_empty() || dir.is_dir() {
        return Ok(());
    }
    fs::create_dir_all(dir).map_err(|e| OutputError::io("create folder", dir, e))
}

/// Write `path` atomically: `fill` writes the content into a buffered temporary file,
/// which is then renamed to `path`. On any error the temporary file is removed and
/// `path` is left as it was.
///
/// Errors name the file: an unwritable or impossible folder (for instance one under a
/// regular file) gives [`OutputError::Io`] with the folder or temporary path.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    if let Some(parent) = path.parent() {
        ensure_dir(parent)?;
    }
    let tmp = temp_path(path)?;
    let file =
        File::create(&tmp).map_err(|e| OutputError::io("create temporary file for", path, e))?;
    let mut w = BufWriter::new(file);
    let result = fill(&mut w).and_then(|()| {
        w.flush()
            .map_err(|e| OutputError::io("write temporary file for", path, e))
    });
    drop(w);
    let result = result
        .and_then(|()| fs::rename(&tmp, path).map_err(|e| OutputError::io("rename into", path, e)));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Like [`write_atomic`], and durable: the temporary file is fsync'ed before the
/// rename and the folder after it. Until the rename the previous `path` is untouched,
/// so a failure or a kill at any point leaves it usable.
pub fn write_durable<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    if let Some(parent) = path.parent() {
        ensure_dir(parent)?;
    }
    let tmp = temp_path(path)?;
    let file =
        File::create(&tmp).map_err(|e| OutputError::io("create temporary file for", path, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let result = fill(&mut w)
        .and_then(|()| {
            w.flush()
                .map_err(|e| OutputError::io("write temporary file for", path, e))
        })
        .and_then(|()| {
            w.get_ref()
                .sync_all()
                .map_err(|e| OutputError::io("sync temporary file for", path, e))
        });
    drop(w);
    let result = result
        .and_then(|()| fs::rename(&tmp, path).map_err(|e| OutputError::io("rename into", path, e)));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
        return result;
    }
    // The rename itself is durable once the folder is synced.
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        if let Ok(d) = File::open(parent) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Write `bytes` to `path` durably (see [`write_durable`]).
pub fn write_bytes_durable(path: &Path, bytes: &[u8]) -> Result<()> {
    write_durable(path, |w| {
        w.write_all(bytes)
            .map_err(|e| OutputError::io("write temporary file for", path, e))
    })
}

/// Write `bytes` to `path` atomically (see [`write_atomic`]).
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| {
        w.write_all(bytes)
            .map_err(|e| OutputError::io("write temporary file for", path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_is_in_the_same_folder_and_hidden() {
        let t = temp_path(Path::new("/a/b/frame.png")).unwrap();
        assert_eq!(t.parent(), Some(Path::new("/a/b")));
        assert!(t
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with(".frame.png.tmp-"));
        assert!(temp_path(Path::new("/")).is_err());
    }

    #[test]
    fn a_failed_durable_write_leaves_the_previous_file() {
        let dir = std::env::temp_dir().join(format!("capflow-atomic-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let p = dir.join("checkpoint.capflow");
        write_bytes_durable(&p, b"previous complete checkpoint").unwrap();
        // half the new content, then a failure (a full disk, say)
        let e = write_durable(&p, |w| {
            w.write_all(b"half of the new").unwrap();
            w.flush().unwrap();
            Err(OutputError::invalid(&p, "injected failure"))
        });
        assert!(e.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"previous complete checkpoint");
        // no temporary is left behind
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        write_bytes_durable(&p, b"new").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"new");
        let _ = fs::remove_dir_all(&dir);
    }
}
