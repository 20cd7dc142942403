//! What `summary.json` holds and how a run ended.

use super::health::Diagnostics;
use crate::backend::BackendInfo;
use crate::domain::health::Breach;
use crate::membrane::CapsuleDiagnostics;
use crate::scene::UnitTable;
use serde::Serialize;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Reached the end time.
    EndTime,
    /// Stopped because the fields broke an invariant.
    Unstable,
    /// Stopped before a capsule's stencil reached the outlet.
    CapsuleReachedOutlet,
    /// Stopped because a membrane broke an invariant.
    MembraneFailed,
    /// Stopped by a signal (SIGINT, SIGTERM, SIGHUP) after writing a checkpoint:
    /// `capflow resume` continues it.
    Interrupted,
    /// Stopped early: the recorded quantities stopped changing (`run.stop_at_steady`).
    SteadyState,
}

impl Ending {
    /// Whether the run is over (anything but [`Ending::Interrupted`]).
    pub fn is_finished(self) -> bool {
        self != Ending::Interrupted
    }
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// capflow version.
    pub version: &'static str,
    /// The scene as run (after overrides).
    pub scene: crate::scene::Scene,
    /// Hash of the scene as run (16 hex digits of FNV-1a over its TOML form): two
    /// runs with the same hash ran the same problem.
    pub scene_hash: String,
    /// Scene source.
    pub source: String,
    /// Derived lattice values.
    pub units: UnitTable,
    /// Which backend ran.
    pub backend: BackendInfo,
    /// How it ended.
    pub ending: Ending,
    /// The same, in words.
    pub ending_reason: String,
    /// The signal that interrupted the run ("SIGTERM"...), when it was interrupted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub signal: Option<String>,
    /// Steps done.
    pub steps: u64,
    /// t* reached.
    pub t_star: f64,
    /// Step the last segment started from (0, or the checkpoint's step when resumed).
    pub resumed_from_step: u64,
    /// Seconds the last checkpoint of this segment took to build, write and sync.
    pub checkpoint_s: Option<f64>,
    /// Wall time of the stepping loop, seconds (outputs included; all segments of a
    /// resumed run).
    pub wall_s: f64,
    /// Wall time spent in backend steps only (all segments).
    pub step_s: f64,
    /// Million fluid-node updates per second of stepping (this segment).
    pub mlups: f64,
    /// Diagnostics of the last good fields.
    pub diagnostics: Diagnostics,
    /// The breach, when unstable.
    pub breach: Option<Breach>,
    /// The failed membrane invariant, naming the capsule.
    pub membrane_failure: Option<String>,
    /// Final diagnostics per capsule (lattice units).
    pub capsules: Vec<CapsuleDiagnostics>,
    /// Frames written (step, t*).
    pub frames: Vec<(u64, f64)>,
    /// The steady-state criterion and rates, when the run ended at steady state.
    pub steady: Option<super::steady::SteadyReport>,
}
