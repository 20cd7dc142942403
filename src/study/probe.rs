//! The speed probe: a few hundred milliseconds of stepping per run, on the backend and
//! thread count the run will get, turned into an estimated wall time.

use super::plan::Plan;
use super::StudyError;
use crate::backend::Precision;
use std::time::Instant;

/// Seconds each run is probed for (after a short warm-up).
pub const PROBE_S: f64 = 0.25;

/// Measured cost of one run's steps.
#[derive(Debug, Clone, Copy)]
pub struct Speed {
    /// Seconds per (coupled) step.
    pub step_s: f64,
    /// Million fluid-node updates per second.
    pub mlups: f64,
}

/// Probe one resolved scene: `threads` CPU threads on `kind`.
pub fn probe(
    res: &crate::scene::Resolved,
    kind: crate::backend::BackendKind,
    threads: usize,
) -> Result<Speed, StudyError> {
    let (mut b, _) = crate::backend::create(kind, Precision::F32, &res.domain, threads)
        .map_err(|e| StudyError::Probe(e.to_string()))?;
    let mut sys = res.capsules.as_ref().map(|c| c.system());
    let mut step = |b: &mut dyn crate::backend::Backend, n: u64| -> Result<(), StudyError> {
        match sys.as_mut() {
            None => b.step(n),
            Some(s) => {
                for _ in 0..n {
                    s.step(b)
                        .map_err(|e| StudyError::Probe(format!("capsule step: {e}")))?;
                }
            }
        }
        Ok(())
    };
    step(b.as_mut(), 5)?;
    let t0 = Instant::now();
    let mut n = 0u64;
    let mut chunk = 10u64;
    while t0.elapsed().as_secs_f64() < PROBE_S {
        step(b.as_mut(), chunk)?;
        n += chunk;
        chunk = (chunk * 2).min(2000);
    }
    let s = t0.elapsed().as_secs_f64() / n as f64;
    Ok(Speed {
        step_s: s,
        mlups: res.domain.fluid_nodes() as f64 / s / 1e6,
    })
}

/// Probe every run of the plan and fill in its estimate (seconds).
pub fn estimate(plan: &mut Plan) -> Result<(), StudyError> {
    let threads = plan.config.threads_per_job();
    let kind = plan.config.backend;
    for (j, run) in plan.jobs.iter_mut().zip(plan.manifest.runs.iter_mut()) {
        let sp = probe(&j.resolved, kind, threads)?;
        j.run.estimate_s = sp.step_s * super::jobs::expected_steps(j) as f64;
        run.estimate_s = j.run.estimate_s;
    }
    Ok(())
}
