//! The driver rows of `capflow bench --backend gpu`: what a whole `capflow run` asks
//! of the GPU queue per step (submissions, synchronous waits, dispatches, bytes each
//! way), for the bench's fluid-only scene and the same lattice with one and three
//! capsules. The run goes
//! through [`capflow::run::run`] with no frames and no timed checkpoints, so the rows
//! count the stepping, the stability checks and the last-good-state keeping (and
//! the coupling round trip with capsules) and nothing written for the user.

use capflow::backend::gpu::{select, Choice, GpuBackend, QueueStats};
use capflow::backend::{Backend, BackendKind};
use capflow::run::{self, RunError, RunOptions};
use capflow::scene::Resolved;

/// One scene's queue use over a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DriverRow {
    /// Which scene.
    pub scene: String,
    /// Steps run.
    pub steps: u64,
    /// Stability checks (chunk boundaries) in those steps.
    pub checks: u64,
    /// Totals over the run.
    pub total: QueueStats,
}

impl DriverRow {
    fn per_step(&self, v: u64) -> f64 {
        v as f64 / self.steps.max(1) as f64
    }
}

/// The driver rows.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DriverQueue {
    /// Lattice.
    pub nx: usize,
    /// Lattice.
    pub ny: usize,
    /// One per scene.
    pub rows: Vec<DriverRow>,
}

impl std::fmt::Display for DriverQueue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "run driver queue use per step ({} x {}, `capflow run` without frames or timed checkpoints):",
            self.nx, self.ny
        )?;
        writeln!(
            f,
            "{:<12} {:>6} {:>7} {:>11} {:>9} {:>11} {:>12} {:>12} {:>11} {:>12}",
            "scene",
            "steps",
            "checks",
            "submits",
            "waits",
            "dispatches",
            "B up",
            "B down",
            "overlapped",
            "built first"
        )?;
        for r in &self.rows {
            // shares of the coupled steps: the side job ran while the device stepped;
            // some read points' stencils were built before the submission (points on
            // other nodes, supports cut by a wall)
            let t = &r.total;
            let share = |v: u64| match t.coupled {
                0 => "-".to_string(),
                c => format!("{:.1}%", 100.0 * v as f64 / c as f64),
            };
            let (overlapped, rebuilt) = (share(t.overlapped), share(t.rebuilt));
            writeln!(
                f,
                "{:<12} {:>6} {:>7} {:>11.3} {:>9.3} {:>11.3} {:>12.1} {:>12.1} {overlapped:>11} {rebuilt:>12}",
                r.scene,
                r.steps,
                r.checks,
                r.per_step(r.total.submits),
                r.per_step(r.total.waits),
                r.per_step(r.total.dispatches),
                r.per_step(r.total.bytes_up),
                r.per_step(r.total.bytes_down)
            )?;
        }
        Ok(())
    }
}

/// `res` cut to `steps` steps with no frames.
fn for_steps(res: &Resolved, steps: u64) -> Resolved {
    let mut r = res.clone();
    r.steps = steps;
    r.frame_steps.clear();
    r
}

/// Chunk boundaries of a run of `res` (multiples of the check interval, and of the
/// series interval with capsules), as the driver cuts it.
fn checks(res: &Resolved) -> u64 {
    let every = res.scene.run.check_every;
    (1..=res.steps)
        .filter(|s| {
            s % every == 0
                || *s == res.steps
                || (res.capsules.is_some() && s % res.series_every == 0)
        })
        .count() as u64
}

/// Run each named scene (the same lattice: fluid only first) for `steps` steps on a
/// fresh GPU backend and count the queue use.
pub fn driver_queue(scenes: &[(&str, &Resolved)], steps: u64) -> anyhow::Result<DriverQueue> {
    let dir = std::env::temp_dir().join(format!("capflow-bench-driver-{}", std::process::id()));
    let mut rows = Vec::new();
    let fluid = scenes.first().map(|s| s.1).expect("a scene");
    for &(name, res) in scenes {
        let r = for_steps(res, steps);
        let sel = select(BackendKind::Gpu)?;
        let Choice::Gpu(adapter) = sel.choice else {
            anyhow::bail!("no GPU adapter for the driver rows");
        };
        let mut b = GpuBackend::new(&r.domain, &adapter)?;
        let opts = RunOptions {
            out: dir.clone(),
            force: true,
            checkpoint_every: None,
            ..Default::default()
        };
        let s0 = b.queue_stats();
        let done = run::run(&r, &mut b, &opts);
        let total = b.queue_stats().since(&s0);
        let _ = std::fs::remove_dir_all(&dir);
        match done {
            Ok(_) | Err(RunError::Unstable { .. } | RunError::Membrane { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        rows.push(DriverRow {
            scene: name.into(),
            steps: b.steps_done(),
            checks: checks(&r),
            total,
        });
    }
    Ok(DriverQueue {
        nx: fluid.domain.nx,
        ny: fluid.domain.ny,
        rows,
    })
}
