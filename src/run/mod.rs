//! The driver: steps a backend through a resolved scene, checks stability, writes
//! frames, the summary and checkpoints, and resumes from a checkpoint. Both backends
//! go through the same code, so the same scene gives the same files whichever ran it.
//!
//! A run owns its output folder ([`folder`]): it locks it, and refuses one holding
//! another run's files unless [`RunOptions::force`]. It writes `checkpoint.capflow`
//! ([`checkpoint`]) at the start, every [`RunOptions::checkpoint_every`] of wall time
//! and when a signal asks it to stop ([`signal`]); [`resume`] continues it to the same
//! bits as an uninterrupted run. A finished run (any ending but
//! [`Ending::Interrupted`]) removes its checkpoint.

mod background;
mod capsules;
pub mod checkpoint;
mod driver;
pub mod folder;
pub mod health;
mod progress;
pub mod signal;
mod sink;
pub mod steady;
mod summary;

pub use checkpoint::{Checkpoint, CheckpointError, CHECKPOINT_FILE};
pub use folder::FolderError;
pub use health::{Diagnostics, Limits};
pub use sink::Sink;
pub use summary::{Ending, Summary};

use crate::backend::{Backend, BackendError, BackendKind, Precision};
use crate::domain::health::Breach;
use crate::membrane::MembraneError;
use crate::scene::{Overrides, Resolved, SceneError};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Exit code of a run that went unstable (bad input and other errors exit with 1, a
/// bad command line with 2).
pub const EXIT_UNSTABLE: u8 = 3;
/// Exit code of a run stopped by SIGINT, SIGTERM or SIGHUP after writing its
/// checkpoint and `summary.json` (`"ending": "interrupted"`): `capflow resume`
/// continues it.
pub const EXIT_INTERRUPTED: u8 = 4;

/// Default wall-clock interval between checkpoints.
pub const DEFAULT_CHECKPOINT_EVERY: Duration = Duration::from_secs(600);

/// Options of one run that are not part of the scene.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created if missing).
    pub out: PathBuf,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Clear the files of an earlier run in `out` (only capflow's) instead of
    /// refusing the folder.
    pub force: bool,
    /// Wall time between checkpoints (`None`: only at a signal).
    pub checkpoint_every: Option<Duration>,
    /// Stop at a signal (see [`signal::install`]); `None`: signals are not watched.
    pub signals: Option<signal::Watch>,
    /// Stop at this step as if a signal had come (checkpoint, summary,
    /// [`RunError::Interrupted`]): cuts a run at an exact step, for tests and scripts.
    pub interrupt_at: Option<u64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            out: PathBuf::from("out"),
            progress: false,
            force: false,
            checkpoint_every: Some(DEFAULT_CHECKPOINT_EVERY),
            signals: None,
            interrupt_at: None,
        }
    }
}

/// Why a run stopped early or could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// The output folder is locked or holds another run's files.
    #[error(transparent)]
    Folder(#[from] FolderError),
    /// The checkpoint could not be read or does not fit.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint's scene no longer resolves.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The backend to resume on could not be created.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// A signal (or [`RunOptions::interrupt_at`]) stopped the run; the checkpoint
    /// and `summary.json` are written.
    #[error("interrupted by {signal} at step {step}; checkpoint written to {}: `capflow resume {}` continues the run", checkpoint.display(), checkpoint.parent().unwrap_or(Path::new(".")).display())]
    Interrupted {
        /// "SIGTERM", "SIGINT", "SIGHUP" (or "interrupt_at").
        signal: String,
        /// Step of the checkpoint.
        step: u64,
        /// The checkpoint file.
        checkpoint: PathBuf,
    },
    /// The fields broke an invariant.
    #[error(
        "unstable at step {step} (t* = {t_star:.4}): {} at node ({}, {}) (rho = {:.6e}, u = ({:.3e}, {:.3e})); \
         the last good state (step {last_good_step}) is in {}",
        breach.invariant, breach.x, breach.y, breach.rho, breach.u[0], breach.u[1], kept.display()
    )]
    Unstable {
        /// First step whose fields break the invariant.
        step: u64,
        /// t* of that step.
        t_star: f64,
        /// Where and what.
        breach: Breach,
        /// Step of the kept state.
        last_good_step: u64,
        /// Where the last good fields were written.
        kept: PathBuf,
    },
    /// A membrane broke an invariant.
    #[error("membrane failure at step {step}: {error}; the last good state (step {last_good_step}) is in {}", kept.display())]
    Membrane {
        /// The step that failed.
        step: u64,
        /// Which capsule and invariant.
        error: MembraneError,
        /// Step of the kept state.
        last_good_step: u64,
        /// Where the last good fields were written.
        kept: PathBuf,
    },
}

/// Run a resolved scene on a backend from its start, writing into `opts.out` (locked
/// for the run; refused when it holds another run's files, unless `opts.force`).
pub fn run(
    res: &Resolved,
    backend: &mut dyn Backend,
    opts: &RunOptions,
) -> Result<Summary, RunError> {
    let _lock = claim(&opts.out, opts.force)?;
    driver::drive(res, backend, opts, None)
}

/// Take `out` for a new run: lock it, and refuse it when it holds another run's
/// files unless `force`, which removes them (only files capflow writes).
pub fn claim(out: &Path, force: bool) -> Result<folder::FolderLock, RunError> {
    let lock = folder::lock(out)?;
    check_folder(out, force)?;
    folder::clear(out, &folder::capflow_files(out))?;
    Ok(lock)
}

/// Refuse `out` for a new run, without creating or changing anything, when it is not
/// a folder or, unless `force`, holds another run's files. The CLI calls it before it
/// starts a backend; [`claim`] calls it again under the lock.
pub fn check_folder(out: &Path, force: bool) -> Result<(), RunError> {
    folder::missing_part(out)?;
    let files = folder::capflow_files(out);
    if files.is_empty() || force {
        return Ok(());
    }
    let interrupted =
        files.iter().any(|f| f == Path::new(CHECKPOINT_FILE)) && finished(out).is_none();
    let hint = if interrupted {
        format!(
            "it stopped before its end: `capflow resume {}` continues it, --force starts again",
            out.display()
        )
    } else {
        "--force clears them (only files capflow writes), or choose another --out".into()
    };
    Err(FolderError::Occupied {
        dir: out.to_path_buf(),
        files,
        hint,
    }
    .into())
}

/// How the run in `dir` ended, from its `summary.json`, when it is finished (`None`
/// when there is no summary or the run was interrupted).
pub fn finished(dir: &Path) -> Option<String> {
    let text = crate::output::limited::read_text_limited(
        &dir.join("summary.json"),
        crate::output::limited::JSON_BYTES,
    )
    .ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let ending = v.get("ending")?.as_str()?;
    (ending != "interrupted").then(|| ending.to_string())
}

/// Read the checkpoint in `dir` and resolve its scene. Refused, with the reason: a
/// damaged file, another format or capflow version, a scene that does not match its
/// hash or the run's `summary.json`.
pub fn load(dir: &Path) -> Result<(Checkpoint, Resolved), RunError> {
    let ck = Checkpoint::read(dir)?;
    let path = dir.join(CHECKPOINT_FILE);
    let mismatch = |problem: String| CheckpointError::Mismatch {
        path: path.clone(),
        problem,
    };
    let scene: crate::scene::Scene = toml::from_str(&ck.scene_toml)
        .map_err(|e| mismatch(format!("its scene does not parse: {e}")))?;
    let hash = crate::scene::scene_hash(&scene);
    if hash != ck.scene_hash {
        return Err(mismatch(format!(
            "its scene hashes to {hash}, the checkpoint says {}",
            ck.scene_hash
        ))
        .into());
    }
    if let Some(h) = summary_hash(dir) {
        if h != ck.scene_hash {
            return Err(mismatch(format!(
                "it is of another scene (hash {}) than the run in {} (summary.json: {h})",
                ck.scene_hash,
                dir.display()
            ))
            .into());
        }
    }
    let res = crate::scene::resolve(scene, Path::new(&ck.source), &Overrides::default())?;
    Ok((ck, res))
}

fn summary_hash(dir: &Path) -> Option<String> {
    let text = crate::output::limited::read_text_limited(
        &dir.join("summary.json"),
        crate::output::limited::JSON_BYTES,
    )
    .ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(v.get("scene_hash")?.as_str()?.to_string())
}

/// Refuse `scene` when it is not the checkpoint's (a scene given to `capflow resume`).
pub fn check_scene(ck: &Checkpoint, scene: &Resolved) -> Result<(), CheckpointError> {
    let h = crate::scene::scene_hash(&scene.scene);
    if h == ck.scene_hash {
        return Ok(());
    }
    Err(CheckpointError::Mismatch {
        path: PathBuf::from(CHECKPOINT_FILE),
        problem: format!(
            "it is of another scene: hash {}, {} hashes to {h}",
            ck.scene_hash,
            scene.source.display()
        ),
    })
}

/// Whether `backend` can continue `ck` exactly: the same precision is required (an
/// f64 state does not fit f32, and a run continued in another precision would not
/// be the run it was). Another backend of the same precision (cpu f32 <-> gpu) is
/// allowed: the f32 populations move bit for bit; the returned note says so.
pub fn backend_fits(ck: &Checkpoint, backend: &dyn Backend) -> Result<Option<String>, RunError> {
    let info = backend.info();
    let prec = match ck.precision {
        Precision::F32 => "f32",
        Precision::F64 => "f64",
    };
    let mismatch = |problem: String| CheckpointError::Mismatch {
        path: PathBuf::from(CHECKPOINT_FILE),
        problem,
    };
    if info.precision != prec {
        return Err(mismatch(format!(
            "it holds {prec} populations and the backend runs {}; resume with --precision {prec}",
            info.precision
        ))
        .into());
    }
    Ok((info.kind != ck.backend).then(|| {
        format!(
            "the checkpoint was written by the {} backend and continues on the {} one: the {prec} state moves exactly, \
             the steps after it round as the {} backend does (not bit-identical to an uninterrupted {} run)",
            ck.backend, info.kind, info.kind, ck.backend
        )
    }))
}

/// Continue the run of `ck` (loaded by [`load`]) on `backend` in `opts.out` to its
/// end: the same files and bits as an uninterrupted run on that backend.
pub fn resume_on(
    res: &Resolved,
    ck: Checkpoint,
    backend: &mut dyn Backend,
    opts: &RunOptions,
) -> Result<Summary, RunError> {
    backend_fits(&ck, backend)?;
    let fresh = backend.save_state();
    if fresh.g.len() != ck.state.g.len() || fresh.extra.len() != ck.state.extra.len() {
        return Err(CheckpointError::Mismatch {
            path: opts.out.join(CHECKPOINT_FILE),
            problem: format!(
                "it holds {} + {} values, the scene's lattice needs {} + {}",
                ck.state.g.len(),
                ck.state.extra.len(),
                fresh.g.len(),
                fresh.extra.len()
            ),
        }
        .into());
    }
    let _lock = folder::lock(&opts.out)?;
    driver::drive(res, backend, opts, Some(ck))
}

/// How [`resume`] continues a run.
#[derive(Debug, Clone)]
pub struct ResumeOptions {
    /// Backend (default: the one that wrote the checkpoint).
    pub backend: Option<BackendKind>,
    /// CPU threads.
    pub threads: usize,
    /// Progress bar.
    pub progress: bool,
    /// Wall time between checkpoints.
    pub checkpoint_every: Option<Duration>,
    /// Watch for signals.
    pub signals: Option<signal::Watch>,
}

/// Continue the run in `dir` from its checkpoint to its end (the library form of
/// `capflow resume DIR`).
pub fn resume(dir: &Path, ro: &ResumeOptions) -> Result<Summary, RunError> {
    let (ck, res) = load(dir)?;
    let kind = ro.backend.unwrap_or(if ck.backend == "gpu" {
        BackendKind::Gpu
    } else {
        BackendKind::Cpu
    });
    let (mut b, _) = crate::backend::create(kind, ck.precision, &res.domain, ro.threads)?;
    let opts = RunOptions {
        out: dir.to_path_buf(),
        progress: ro.progress,
        force: false,
        checkpoint_every: ro.checkpoint_every,
        signals: ro.signals,
        interrupt_at: None,
    };
    resume_on(&res, ck, b.as_mut(), &opts)
}
