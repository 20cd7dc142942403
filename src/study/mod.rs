//! The paper's study in one command: plan the runs (one baseline per distinct fluid
//! problem, then the capsule runs), run them, and build the relative fields, the
//! figures and the report of findings.
//!
//! The runs are plain `capflow run` jobs (subprocesses of the current binary), so the
//! job file `--emit-jobs` writes holds exactly the commands the study runs itself, and
//! a run made anywhere (a cluster, another machine) is a valid part of the study once
//! its folder sits under `OUT/runs/`.

pub mod animate;
pub mod checks;
pub mod data;
pub mod done;
pub mod exec;
pub mod figures;
pub mod findings;
pub mod html;
pub mod jobs;
pub mod layout;
pub mod manifest;
pub mod plan;
pub mod probe;
pub mod relative;
pub mod render;
pub mod report;
pub mod robust;
pub mod set;
pub mod traces;

pub use manifest::{Manifest, PlannedRun, Role, MANIFEST_FILE};
pub use plan::{plan, Job, Plan, StudyConfig};

use std::path::PathBuf;

/// The study's frame interval in t* unless one is given: about 20 frames through the
/// ejection (t* ~ 5-10), so that each run's animation shows the capsule leave the
/// channel; the scenes' own snapshot times (the paper's 0, 5, 10, 20) stay in.
pub const DEFAULT_FRAME_EVERY: f64 = 0.25;

/// Something the study cannot do; names the file or run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A scene of the study is invalid.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The plan cannot be made (no scenes, a name used twice, ...).
    #[error("{0}")]
    Plan(String),
    /// The speed probe could not start the backend.
    #[error("speed probe: {0}")]
    Probe(String),
    /// The manifest is missing or unreadable.
    #[error("{}: {message}", path.display())]
    Manifest {
        /// The manifest path.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    }
}
