//! The study's manifest, `OUT/study.json`: which runs the study is made of, where each
//! writes, and which baseline each capsule run is compared with. The planner writes
//! it before any run starts; the report reads it (also with `--report-only`, so runs
//! made elsewhere, e.g. on a cluster, can be gathered into one report).

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// File name of the manifest inside the study's output folder.
pub const MANIFEST_FILE: &str = "study.json";

/// What a run is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The no-capsule run of one distinct fluid problem.
    Baseline,
    /// A run with capsules, compared against its baseline.
    Capsules,
}

/// One planned run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedRun {
    /// Unique name, also the folder name under `runs/` (e.g. `baseline_ld5.0`,
    /// `ld5.0_rd0.50_one`).
    pub name: String,
    /// Output folder relative to the study's output folder (`runs/NAME`): a plain
    /// `capflow run` output folder.
    pub dir: PathBuf,
    /// The scene file it runs.
    pub scene: PathBuf,
    /// Baseline or capsule run.
    pub role: Role,
    /// For a capsule run: the `name` of its baseline.
    pub baseline: Option<String>,
    /// l/d of the geometry.
    pub l_over_d: f64,
    /// r/d of the capsules (None for a baseline).
    pub r_over_d: Option<f64>,
    /// Number of capsules (0 for a baseline).
    pub capsules: usize,
    /// Channel width d in nodes, as resolved.
    #[serde(default)]
    pub d: usize,
    /// Capsule diameter in nodes (None for a baseline).
    #[serde(default)]
    pub capsule_nodes: Option<f64>,
    /// Hash of the resolved fluid problem (capsules left out): equal for runs that
    /// share a baseline.
    pub fluid_key: String,
    /// Steps to the end time.
    pub steps: u64,
    /// Fluid node updates to the end time.
    pub node_updates: f64,
    /// Estimated wall time, seconds, from the speed probe (to the end time; a run
    /// that stops at steady state takes less).
    pub estimate_s: f64,
    /// The run may stop at steady state (`capflow run --steady`); its last frame then
    /// stands for every later time.
    #[serde(default)]
    pub steady: bool,
}

impl Manifest {
    /// How the runs were resolved and changed, in words: `d = 20`, `l = 100` or each
    /// scene's own l, and the `--set` assignments.
    pub fn resolution(&self) -> String {
        let mut s = match (self.d, self.l) {
            (Some(d), _) => format!("d = {d} nodes"),
            (None, Some(l)) => format!("l = {l} nodes"),
            (None, None) => "each scene's own l".into(),
        };
        if !self.sets.is_empty() {
            s += &format!(", set {}", self.sets.join(", "));
        }
        s
    }
}

/// The whole study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Folder the scene files came from.
    pub cases: PathBuf,
    /// Domain height l the scenes were run at (None: each scene's own).
    pub l: Option<usize>,
    /// Channel width d the scenes were run at, instead of `l` (None: each scene's own).
    #[serde(default)]
    pub d: Option<usize>,
    /// Scene keys set in every scene (`--set KEY=VALUE`).
    #[serde(default)]
    pub sets: Vec<String>,
    /// End time t*.
    pub until: f64,
    /// Frame interval in t* (the paper's snapshot times are always included).
    pub frame_every: Option<f64>,
    /// Backend asked for ("auto", "cpu", "gpu").
    pub backend: String,
    /// Baselines first, then the capsule runs.
    pub runs: Vec<PlannedRun>,
}
