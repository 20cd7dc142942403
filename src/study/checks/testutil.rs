//! Synthetic runs for the checks' unit tests: series built from u(t) (x its integral)
//! and stretch(t), in the study's geometry (L_c = 6.16 d).

use std::path::PathBuf;

use crate::study::data::{RunData, RunState, Sample, Study, SummaryInfo};
use crate::study::manifest::{Manifest, PlannedRun, Role};

/// The channel end used by the synthetic runs.
pub const LC: f64 = 6.16;
/// Sampling interval, t*.
pub const DT: f64 = 0.02;

/// One capsule: u(t, x) and stretch(t, x), starting at x0 (d), until t_end.
pub struct Cap<'a> {
    pub x0: f64,
    pub u: &'a dyn Fn(f64, f64) -> f64,
    pub stretch: &'a dyn Fn(f64, f64) -> f64,
}

pub fn series(c: &Cap, t_end: f64) -> Vec<Sample> {
    let mut s = Vec::new();
    let mut x = c.x0;
    let steps = (t_end / DT).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * DT;
        let u = (c.u)(t, x);
        s.push(Sample {
            t,
            x,
            y: 0.0,
            u,
            stretch: (c.stretch)(t, x),
        });
        x += DT * u;
    }
    s
}

/// A capsule run at (ld, rd) with these capsules (trailing first).
pub fn run(ld: f64, rd: f64, caps: &[Cap], t_end: f64) -> RunData {
    let n = caps.len();
    let word = if n == 1 { "one" } else { "three" };
    let name = format!("ld{ld:.1}_rd{rd:.2}_{word}");
    let mut r = base_run(&name, ld, Role::Capsules, t_end);
    r.plan.r_over_d = Some(rd);
    r.plan.capsules = n;
    r.series = caps.iter().map(|c| series(c, t_end)).collect();
    r
}

fn base_run(name: &str, ld: f64, role: Role, t_end: f64) -> RunData {
    RunData {
        plan: PlannedRun {
            name: name.into(),
            dir: PathBuf::from("runs").join(name),
            scene: PathBuf::from(format!("{name}.toml")),
            role,
            baseline: None,
            l_over_d: ld,
            r_over_d: None,
            capsules: 0,
            d: 20,
            capsule_nodes: None,
            fluid_key: format!("ld{ld}"),
            steps: 0,
            node_updates: 0.0,
            estimate_s: 0.0,
            steady: false,
        },
        dir: PathBuf::from("/nonexistent"),
        state: RunState::Finished("end_time".into()),
        summary: Some(SummaryInfo {
            steps: 1,
            t_star: t_end,
            wall_s: 1.0,
            mlups: 1.0,
            ending: "end_time".into(),
            ending_reason: String::new(),
            u_ref: 0.01,
            d: 20.0,
            ny: (20.0 * ld) as usize,
            backend: "cpu".into(),
            lc_over_d: (ld > 1.0).then_some(LC),
        }),
        frames: Vec::new(),
        series: Vec::new(),
        notes: Vec::new(),
    }
}

pub fn study(runs: Vec<RunData>) -> Study {
    Study {
        manifest: Manifest {
            cases: PathBuf::from("cases"),
            l: None,
            d: None,
            sets: Vec::new(),
            until: 20.0,
            frame_every: None,
            backend: "cpu".into(),
            runs: runs.iter().map(|r| r.plan.clone()).collect(),
        },
        runs,
    }
}

/// A Gaussian bump of height h at t0, width w.
pub fn bump(t: f64, t0: f64, w: f64, h: f64) -> f64 {
    h * (-((t - t0) / w).powi(2)).exp()
}

/// A deterministic noise of amplitude a (a sum of incommensurate sines).
pub fn wiggle(t: f64, a: f64) -> f64 {
    a * ((t * 37.0).sin() + (t * 53.3 + 1.0).sin()) / 2.0
}

/// A fall from a (upstream of x = at) to b (downstream), of width w in d.
pub fn fall(x: f64, at: f64, w: f64, a: f64, b: f64) -> f64 {
    b + (a - b) / (1.0 + ((x - at) / w).exp())
}

/// Channel speed of a capsule of size rd (larger capsules slower).
pub fn u_ch(rd: f64) -> f64 {
    1.05 - 0.4 * rd
}
