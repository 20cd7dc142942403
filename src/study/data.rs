//! What the report reads back from one run's output folder (a plain `capflow run`
//! folder): the summary's numbers, the frames listed in `fields.pvd`, and the capsule
//! series of `capsules.csv`. A run that is missing or was cut short loads as far as
//! its files go and says which.

use std::path::{Path, PathBuf};

use super::manifest::{PlannedRun, Role};
use crate::output::{read_csv, read_pvd};

/// How far a run got.
#[derive(Debug, Clone, PartialEq)]
pub enum RunState {
    /// No output folder, or nothing in it the report can use.
    Missing,
    /// Output without a summary (killed or still running): frames and series as far
    /// as they were written.
    Cut,
    /// Finished; the summary's `ending` (e.g. `end_time`, `unstable`).
    Finished(String),
}

impl RunState {
    /// In words, for the report.
    pub fn describe(&self) -> String {
        match self {
            RunState::Missing => "missing".into(),
            RunState::Cut => "cut (no summary.json)".into(),
            RunState::Finished(e) => e.clone(),
        }
    }
}

/// The numbers of `summary.json` the report uses.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryInfo {
    /// Steps done.
    pub steps: u64,
    /// t* reached.
    pub t_star: f64,
    /// Wall time, seconds.
    pub wall_s: f64,
    /// Million fluid-node updates per second.
    pub mlups: f64,
    /// How it ended (snake_case, as in the summary).
    pub ending: String,
    /// The same in words.
    pub ending_reason: String,
    /// u_max, lattice units.
    pub u_ref: f64,
    /// d, nodes.
    pub d: f64,
    /// Domain height l, nodes.
    pub ny: usize,
    /// Backend that ran.
    pub backend: String,
    /// L_c / d of the expansion scene (None for other geometries).
    pub lc_over_d: Option<f64>,
}

/// One capsule sample of `capsules.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// t*.
    pub t: f64,
    /// x_cm / d.
    pub x: f64,
    /// y_cm / d (from the axis).
    pub y: f64,
    /// u_cm,x / u_max.
    pub u: f64,
    /// Perimeter stretch (p - p0)/p0.
    pub stretch: f64,
}

/// Every run of a study, loaded.
#[derive(Debug, Clone)]
pub struct Study {
    /// The manifest.
    pub manifest: super::manifest::Manifest,
    /// The runs, in the manifest's order.
    pub runs: Vec<RunData>,
}

impl Study {
    /// Load every run of `manifest` from the study folder `out`.
    pub fn load(out: &Path, manifest: &super::manifest::Manifest) -> Self {
        Self {
            manifest: manifest.clone(),
            runs: manifest
                .runs
                .iter()
                .map(|p| RunData::load(out, p))
                .collect(),
        }
    }

    /// The run with this l/d, r/d (None: a baseline) and number of capsules. A
    /// baseline is found by l/d alone.
    pub fn find(&self, ld: f64, rd: Option<f64>, capsules: usize) -> Option<usize> {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
        self.runs.iter().position(|r| {
            let p = &r.plan;
            close(p.l_over_d, ld)
                && p.capsules == capsules
                && match (rd, p.r_over_d) {
                    (None, _) => capsules == 0,
                    (Some(a), Some(b)) => close(a, b),
                    (Some(_), None) => false,
                }
        })
    }

    /// The loaded run called `name`.
    pub fn by_name(&self, name: &str) -> Option<&RunData> {
        self.runs.iter().find(|r| r.plan.name == name)
    }

    /// The baseline of a capsule run.
    pub fn baseline_of(&self, run: &RunData) -> Option<&RunData> {
        self.by_name(run.plan.baseline.as_deref()?)
    }

    /// Index of each run's baseline (None for baselines and unknown names).
    pub fn baseline_indices(&self) -> Vec<Option<usize>> {
        self.runs
            .iter()
            .map(|r| {
                let b = r.plan.baseline.as_deref()?;
                self.runs.iter().position(|x| x.plan.name == b)
            })
            .collect()
    }
}

/// A run's outputs, loaded.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The plan's entry.
    pub plan: PlannedRun,
    /// Its output folder.
    pub dir: PathBuf,
    /// How far it got.
    pub state: RunState,
    /// The summary, when finished.
    pub summary: Option<SummaryInfo>,
    /// Frames (t*, .vti path), in time order.
    pub frames: Vec<(f64, PathBuf)>,
    /// Per capsule (numbered from 1 as index + 1), its samples in time order.
    pub series: Vec<Vec<Sample>>,
    /// Problems met while loading (a torn file...), for the report.
    pub notes: Vec<String>,
}

impl RunData {
    /// Load the run of `plan` from the study folder `out`.
    pub fn load(out: &Path, plan: &PlannedRun) -> Self {
        let dir = out.join(&plan.dir);
        let mut notes = Vec::new();
        let summary = read_summary(&dir.join("summary.json"), &mut notes);
        let frames = match read_pvd(&dir.join("fields.pvd")) {
            Ok(mut f) => {
                f.retain(|(_, p)| p.extension().is_some_and(|e| e == "vti") && p.exists());
                f.sort_by(|a, b| a.0.total_cmp(&b.0));
                f
            }
            Err(e) => {
                if dir.exists() {
                    notes.push(format!("no frames: {e}"));
                }
                Vec::new()
            }
        };
        let series = if plan.role == Role::Capsules && dir.exists() {
            match read_series(&dir.join("capsules.csv")) {
                Ok((s, complete)) => {
                    if !complete {
                        notes.push("capsules.csv read from its .partial file".into());
                    }
                    s
                }
                Err(e) => {
                    notes.push(format!("no capsule series: {e}"));
                    Vec::new()
                }
            }
        } else {
            Vec::new()
        };
        let state = match &summary {
            Some(s) => RunState::Finished(s.ending.clone()),
            None if frames.is_empty() && series.is_empty() => RunState::Missing,
            None => RunState::Cut,
        };
        Self {
            plan: plan.clone(),
            dir,
            state,
            summary,
            frames,
            series,
            notes,
        }
    }

    /// The last t* this run has data for (summary, frames or series).
    pub fn t_end(&self) -> f64 {
        let f = self.frames.last().map_or(0.0, |f| f.0);
        let s = self
            .series
            .iter()
            .filter_map(|s| s.last().map(|p| p.t))
            .fold(0.0, f64::max);
        self.summary
            .as_ref()
            .map_or(0.0, |s| s.t_star)
            .max(f)
            .max(s)
    }

    /// Whether the baseline reached a steady state (its summary's ending says so).
    pub fn steady(&self) -> bool {
        self.summary
            .as_ref()
            .is_some_and(|s| s.ending.contains("steady"))
    }

    /// Index of the frame at t* = t (within half the smallest frame spacing, or 1e-6).
    pub fn frame_at(&self, t: f64) -> Option<usize> {
        let tol = frame_tolerance(&self.frames);
        self.frames.iter().position(|(ft, _)| (ft - t).abs() <= tol)
    }
}

/// Half the smallest spacing of the frame times, at most 0.25 (1e-6 for fewer than
/// two frames): frames of two runs within this are taken as the same time.
pub fn frame_tolerance(frames: &[(f64, PathBuf)]) -> f64 {
    if frames.len() < 2 {
        return 1e-6;
    }
    frames
        .windows(2)
        .map(|w| 0.5 * (w[1].0 - w[0].0))
        .filter(|d| *d > 0.0)
        .fold(0.25, f64::min)
        .max(1e-6)
}

fn read_summary(path: &Path, notes: &mut Vec<String>) -> Option<SummaryInfo> {
    let text =
        crate::output::limited::read_text_limited(path, crate::output::limited::JSON_BYTES).ok()?;
    let v: serde_json::Value = match serde_json::from_str(&text) {
        Ok(v) => v,
        Err(e) => {
            notes.push(format!("{}: {e}", path.display()));
            return None;
        }
    };
    let f = |p: &str| v.pointer(p).and_then(|x| x.as_f64());
    let s = |p: &str| {
        v.pointer(p)
            .and_then(|x| x.as_str())
            .unwrap_or("")
            .to_string()
    };
    Some(SummaryInfo {
        steps: v.pointer("/steps").and_then(|x| x.as_u64()).unwrap_or(0),
        t_star: f("/t_star").unwrap_or(0.0),
        wall_s: f("/wall_s").unwrap_or(f64::NAN),
        mlups: f("/mlups").unwrap_or(f64::NAN),
        ending: s("/ending"),
        ending_reason: s("/ending_reason"),
        u_ref: f("/units/u_ref").unwrap_or(f64::NAN),
        d: f("/units/l_ref").unwrap_or(f64::NAN),
        ny: f("/units/ny").unwrap_or(0.0) as usize,
        backend: v
            .pointer("/backend")
            .map(|b| {
                b.get("name")
                    .or_else(|| b.get("kind"))
                    .and_then(|x| x.as_str())
                    .map(str::to_string)
                    .unwrap_or_else(|| b.to_string())
            })
            .unwrap_or_default(),
        lc_over_d: f("/scene/geometry/lc_over_d"),
    })
}

/// Per capsule samples of a `capsules.csv` (or its `.partial`), and whether the file
/// was complete.
pub fn read_series(path: &Path) -> Result<(Vec<Vec<Sample>>, bool), String> {
    let table = read_csv(path).map_err(|e| e.to_string())?;
    let col = |n: &str| table.column(n).ok_or(format!("no column {n}"));
    let (ct, ck, cx, cy, cu, cs) = (
        col("t_star")?,
        col("capsule")?,
        col("x_cm_over_d")?,
        col("y_cm_over_d")?,
        col("u_cm_x_over_u_max")?,
        col("perimeter_stretch")?,
    );
    let mut out: Vec<Vec<Sample>> = Vec::new();
    for r in &table.rows {
        let k = r[ck] as usize;
        if k == 0 {
            continue;
        }
        if out.len() < k {
            out.resize(k, Vec::new());
        }
        out[k - 1].push(Sample {
            t: r[ct],
            x: r[cx],
            y: r[cy],
            u: r[cu],
            stretch: r[cs],
        });
    }
    Ok((out, table.complete))
}
