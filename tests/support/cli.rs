//! Shared helpers of the tests that drive the `capflow` binary: run it, make a
//! scratch folder and a scene file, and check a refusal (exit 1, no panic).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The built binary, with Mesa's device-select message silenced, run in a fresh empty
/// folder of its own: whatever a command writes by default (`out/NAME`) lands there,
/// never in the repository's tree.
pub fn bin() -> Command {
    static N: AtomicUsize = AtomicUsize::new(0);
    let cwd = std::env::temp_dir().join(format!(
        "capflow-cwd-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&cwd);
    std::fs::create_dir_all(&cwd).unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_capflow"));
    c.env("NODEVICE_SELECT", "1").current_dir(cwd);
    c
}

/// Run the binary to completion (in a fresh folder: see [`bin`]).
pub fn capflow(args: &[&str]) -> Output {
    bin().args(args).output().expect("run capflow")
}

/// A scene of the repository's `cases/` folder, as an absolute path (the binary does
/// not run in the repository).
pub fn case(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// Exit 2 (a bad command line), no panic, and every needle in stderr.
pub fn usage(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit code; stderr:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks `{n}`:\n{e}");
    }
}

/// A fresh, empty scratch folder unique to this test process, `group` and `name`.
pub fn tmp(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capflow-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Write `text` to `dir/scene.toml` and return its path as a string argument.
pub fn scene(dir: &Path, text: &str) -> String {
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// The run's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 1, no panic, no allocation abort, and every needle in stderr.
pub fn refused(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "exit code; stderr:\n{e}");
    assert!(
        !e.contains("panicked") && !e.contains("memory allocation"),
        "{e}"
    );
    for n in needles {
        assert!(e.contains(n), "stderr lacks `{n}`:\n{e}");
    }
}

/// A small expansion scene (l = 40) that ends at t* = 0.01.
pub const EXP: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 0.01\n";
