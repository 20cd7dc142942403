//! The stepping loop shared by a fresh run and a resumed one.
//!
//! Per chunk of steps (up to the next stability check, frame, series row or the end):
//! step, check the fields, keep the state as the last good one. The check reduces on
//! the backend and the last good state is a [`Snapshot`] the backend keeps (device
//! buffers on the GPU), so a check reads back a few bytes; the fields are computed
//! only for a frame, the steady-state watch when it samples and the summary, and the
//! snapshot is read back only for a checkpoint (whose file is written on a thread
//! beside the next steps: `background`). At each chunk
//! boundary, in this order: the series row and frame due at this step, the end test,
//! a stop request (signal or [`RunOptions::interrupt_at`]) and the checkpoint when its
//! interval has passed. A checkpoint at step s therefore follows everything written
//! for step s, and a resumed run starts by stepping; the chunk grid (multiples of
//! `check_every`, frames, rows) does not depend on where a run was cut, so a resumed
//! run repeats the uninterrupted one bit for bit.

use super::background::{CheckpointWriter, Frames};
use super::capsules::CapsuleRun;
use super::checkpoint::{Checkpoint, CHECKPOINT_FILE};
use super::progress::Progress;
use super::{health, Ending, RunError, RunOptions, Sink, Summary};
use crate::backend::{Backend, Precision, Snapshot};
use crate::domain::health::Breach;
use crate::domain::Fields;
use crate::membrane::{CapsuleSystem, MembraneError};
use crate::scene::Resolved;
use std::sync::Arc;
use std::time::Instant;

/// Run `res` on `backend` from its start or from `from`.
pub(super) fn drive(
    res: &Resolved,
    backend: &mut dyn Backend,
    opts: &RunOptions,
    from: Option<Checkpoint>,
) -> Result<Summary, RunError> {
    let scene_toml = crate::scene::scene_toml(&res.scene);
    let scene_hash = crate::scene::hash_hex(scene_toml.as_bytes());
    let mut sink = Frames::new(Sink::new(res, &opts.out)?);
    let mut caps = CapsuleRun::new(
        res,
        &opts.out,
        from.as_ref().and_then(|c| c.capsules.as_ref()),
    )?;
    let (mut wall0, mut step_s) = (0.0, 0.0);
    if let Some(ck) = &from {
        backend.load_state(&ck.state);
        sink.sink().restore(&ck.writer)?;
        if let (Some(c), Some(st)) = (caps.as_mut(), &ck.capsules) {
            c.restore(st, backend, &opts.out)?;
        }
        wall0 = ck.wall_s;
        step_s = ck.step_s;
    }
    let start = Instant::now();
    let fluid = res.domain.fluid_nodes() as f64;
    let limits = health::Limits::of(res);
    let check_every = res.scene.run.check_every;
    let series_every = res.series_every;
    let mut bar = Progress::new(res.steps, opts.progress);

    let start_step = backend.steps_done();
    let mut seg_step_s = 0.0;
    // The fields of the current state, computed when first needed after it changed.
    let mut fields: Option<Arc<Fields>> = None;
    let mut good = Good {
        snap: backend.snapshot(),
        caps: caps.as_ref().map(|c| c.sys.clone()),
    };
    let mut frames = res.frame_steps.iter().copied().peekable();
    let mut stop: Option<Stop> = None;
    let mut last_checkpoint = Instant::now();
    let mut checkpoint_s = None;
    // checkpoints written beside the steps; the first failed write's error, reported
    // once the run's other files are written
    let mut writer = CheckpointWriter::default();
    let mut write_failed: Option<crate::output::OutputError> = None;
    let mut written = |done: Option<Result<f64, crate::output::OutputError>>| match done {
        Some(Ok(secs)) => checkpoint_s = Some(secs),
        Some(Err(e)) => {
            write_failed.get_or_insert(e);
        }
        None => {}
    };
    // A resumed run wrote this step's row and frame before its checkpoint.
    let mut resumed = from.is_some();
    // The steady-state watch (off unless asked for); a resumed run starts a new window.
    let mut steady = super::steady::SteadyWatch::new(res);
    let signalled = || opts.signals.and_then(|w| w.pending()).map(|s| s.name());
    loop {
        let s = backend.steps_done();
        while frames.peek().is_some_and(|f| *f < s) {
            frames.next();
        }
        let t = res.units.t_star(s);
        if resumed {
            if frames.peek() == Some(&s) {
                frames.next();
            }
        } else {
            // A run stopped at steady state ends with a row and a frame of its last state.
            let at_steady = matches!(stop, Some(Stop::Steady(_)))
                && sink.sink().frames_written().last().map(|f| f.0) != Some(s);
            if let Some(c) = caps.as_mut() {
                if s.is_multiple_of(series_every) || s >= res.steps || at_steady {
                    c.record(t)?;
                }
            }
            if frames.peek() == Some(&s) || at_steady {
                let outlines = caps
                    .as_ref()
                    .map(|c| c.outlines(&res.domain))
                    .unwrap_or_default();
                // (written beside the next steps: `background`)
                let f = fields.get_or_insert_with(|| Arc::new(backend.fields()));
                let vtp = caps.is_some().then(|| opts.out.clone());
                sink.frame(s, t, f.clone(), outlines, vtp);
                if frames.peek() == Some(&s) {
                    frames.next();
                }
            }
        }
        if s >= res.steps || stop.is_some() {
            break;
        }
        let asked = signalled().or_else(|| {
            (opts.interrupt_at == Some(s) && s > start_step).then(|| "interrupt_at".to_string())
        });
        let due = opts.checkpoint_every.is_some_and(|every| {
            (s == start_step && !resumed) || last_checkpoint.elapsed() >= every
        });
        if asked.is_some() || due {
            let t0 = Instant::now();
            let wall = wall0 + start.elapsed().as_secs_f64();
            let ck = checkpoint(
                res,
                &scene_toml,
                &scene_hash,
                backend,
                &good,
                &caps,
                sink.sink(),
            );
            let ck = ck?.with_times(wall, step_s);
            let read_s = t0.elapsed().as_secs_f64();
            written(writer.start(ck, opts.out.clone(), read_s));
            last_checkpoint = Instant::now();
        }
        resumed = false;
        if let Some(sig) = asked {
            stop = Some(Stop::Interrupted(sig));
            break;
        }
        let next_check = (s / check_every + 1) * check_every;
        let mut target = next_check
            .min(res.steps)
            .min(frames.peek().copied().unwrap_or(u64::MAX))
            .min(opts.interrupt_at.filter(|i| *i > s).unwrap_or(u64::MAX));
        if caps.is_some() {
            target = target.min((s / series_every + 1) * series_every);
        }
        let t0 = Instant::now();
        fields = None;
        match caps.as_mut() {
            None if opts.signals.is_some() => {
                // Pieces of ~5e7 node updates (under a second on two cores), so a
                // signal is answered soon on a large lattice too; the bits do not
                // depend on how the steps are grouped.
                let piece = (5e7 / fluid.max(1.0)).max(1.0) as u64;
                while backend.steps_done() < target {
                    backend.step((target - backend.steps_done()).min(piece));
                    if signalled().is_some() {
                        break;
                    }
                }
            }
            None => backend.step(target - s),
            Some(c) => {
                while backend.steps_done() < target {
                    if let Err(e) = c.step(backend) {
                        stop = Some(Stop::Membrane(backend.steps_done() + 1, e));
                        break;
                    }
                    if let Some(k) = c.at_outlet() {
                        stop = Some(Stop::Outlet(k));
                        break;
                    }
                    if opts.signals.is_some_and(|w| w.pending().is_some()) {
                        break;
                    }
                }
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        step_s += dt;
        seg_step_s += dt;
        // the check on the backend (a reduction on the GPU), then the state kept as the
        // last good one (a copy on the device on the GPU)
        if let Some(b) = backend.health(limits.rho_band, limits.mach) {
            // Go back to the last good state and find the exact step that broke.
            let now = backend.steps_done();
            restore(backend, &mut caps, &good);
            let (step, b) =
                find_first_bad(backend, &mut caps, &limits, now, &mut good).unwrap_or((now, b));
            stop = Some(Stop::Fluid(step, b));
            break;
        }
        if !matches!(stop, Some(Stop::Membrane(..))) {
            good.keep(backend, &caps);
        }
        // (the fields only when the watch samples: a whole-lattice readback on the GPU)
        let t_now = res.units.t_star(backend.steps_done());
        if let (Some(w), None) = (steady.as_mut().filter(|w| w.due(t_now)), &stop) {
            let diag = caps
                .as_ref()
                .map(|c| c.sys.diagnostics())
                .unwrap_or_default();
            let f = fields.get_or_insert_with(|| Arc::new(backend.fields()));
            if let Some(r) = w.observe(t_now, f, &diag) {
                stop = Some(Stop::Steady(r));
            }
        }
        bar.update(
            backend.steps_done(),
            res.units.t_star(backend.steps_done()),
            fluid * (backend.steps_done() - start_step) as f64 / seg_step_s.max(1e-9) / 1e6,
        );
    }
    bar.finish();
    written(writer.wait());
    let steps = backend.steps_done();
    let failed = matches!(stop, Some(Stop::Fluid(..) | Stop::Membrane(..)));
    // The last good state's fields: the current state's, unless a failure moved past it.
    let good_fields = if !failed && good.snap.step() == steps {
        fields
            .take()
            .map(|f| Arc::try_unwrap(f).unwrap_or_else(|f| (*f).clone()))
            .unwrap_or_else(|| backend.fields())
    } else {
        good.fields(backend)
    };
    let (ending, breach, membrane_failure) = match &stop {
        None => (Ending::EndTime, None, None),
        Some(Stop::Outlet(_)) => (Ending::CapsuleReachedOutlet, None, None),
        Some(Stop::Fluid(_, b)) => (Ending::Unstable, Some(b.clone()), None),
        Some(Stop::Membrane(_, e)) => (Ending::MembraneFailed, None, Some(e.to_string())),
        Some(Stop::Interrupted(_)) => (Ending::Interrupted, None, None),
        Some(Stop::Steady(_)) => (Ending::SteadyState, None, None),
    };
    let summary = Summary {
        version: env!("CARGO_PKG_VERSION"),
        scene: res.scene.clone(),
        scene_hash,
        source: res.source.display().to_string(),
        units: res.unit_table(),
        backend: backend.info(),
        ending,
        ending_reason: match &stop {
            None => format!("reached the end time t* = {:.4}", res.units.t_star(res.steps)),
            Some(Stop::Outlet(k)) => format!(
                "capsule {k}'s stencil reached the outlet at t* = {:.4}",
                res.units.t_star(steps)
            ),
            Some(Stop::Fluid(step, b)) => format!(
                "unstable at step {step}: {} at node ({}, {})",
                b.invariant, b.x, b.y
            ),
            Some(Stop::Membrane(step, e)) => format!("membrane failed at step {step}: {e}"),
            Some(Stop::Interrupted(sig)) => format!(
                "interrupted by {sig} at step {steps} (t* = {:.4}); `capflow resume {}` continues it",
                res.units.t_star(steps),
                opts.out.display()
            ),
            Some(Stop::Steady(r)) => r.reason(),
        },
        signal: match &stop {
            Some(Stop::Interrupted(sig)) => Some(sig.clone()),
            _ => None,
        },
        steps,
        t_star: res.units.t_star(steps),
        resumed_from_step: start_step,
        checkpoint_s,
        wall_s: wall0 + start.elapsed().as_secs_f64(),
        step_s,
        mlups: fluid * (steps - start_step) as f64 / seg_step_s.max(1e-9) / 1e6,
        diagnostics: health::diagnostics(&res.domain, &good_fields, res.units.u_ref),
        breach: breach.clone(),
        membrane_failure,
        capsules: caps
            .as_ref()
            .map(|c| c.sys.diagnostics())
            .unwrap_or_default(),
        frames: sink.sink().frames_written(),
        steady: match &stop {
            Some(Stop::Steady(r)) => Some(r.clone()),
            _ => None,
        },
    };
    if let Some(Stop::Interrupted(signal)) = stop {
        sink.sink().write_summary(&summary)?;
        if let Some(c) = caps {
            c.suspend()?;
        }
        if let Some(e) = write_failed.or_else(|| sink.failed()) {
            return Err(e.into());
        }
        return Err(RunError::Interrupted {
            signal,
            step: steps,
            checkpoint: opts.out.join(CHECKPOINT_FILE),
        });
    }
    if let (Some(c), true) = (&good.caps, failed) {
        crate::output::write_vtp(
            &opts.out.join("last_good_capsules.vtp"),
            &c.capsules.iter().map(|c| c.x.clone()).collect::<Vec<_>>(),
            None,
            crate::output::VtkEncoding::Binary,
        )?;
    }
    let kept = match sink.sink().finish(&summary, failed.then_some(&good_fields)) {
        Ok(k) => k,
        // (a frame that failed to write stops the animation: report the frame)
        Err(e) => return Err(write_failed.or_else(|| sink.failed()).unwrap_or(e).into()),
    };
    if let Some(c) = caps {
        c.finish(&opts.out)?;
    }
    // The run is over: its checkpoint would only resume a finished run.
    let _ = std::fs::remove_file(opts.out.join(CHECKPOINT_FILE));
    if let Some(e) = write_failed.or_else(|| sink.failed()) {
        return Err(e.into());
    }
    match stop {
        Some(Stop::Fluid(step, breach)) => Err(RunError::Unstable {
            step,
            t_star: res.units.t_star(step),
            breach,
            last_good_step: good.snap.step(),
            kept: kept.unwrap_or_default(),
        }),
        Some(Stop::Membrane(step, error)) => Err(RunError::Membrane {
            step,
            error,
            last_good_step: good.snap.step(),
            kept: kept.unwrap_or_default(),
        }),
        _ => Ok(summary),
    }
}

/// The checkpoint of the last good state (the current one at a chunk boundary).
fn checkpoint(
    res: &Resolved,
    scene_toml: &str,
    scene_hash: &str,
    backend: &mut dyn Backend,
    good: &Good,
    caps: &Option<CapsuleRun>,
    sink: &Sink,
) -> Result<Checkpoint, RunError> {
    let info = backend.info();
    Ok(Checkpoint {
        version: env!("CARGO_PKG_VERSION").into(),
        scene_hash: scene_hash.into(),
        scene_toml: scene_toml.into(),
        source: res.source.display().to_string(),
        precision: if info.precision == "f64" {
            Precision::F64
        } else {
            Precision::F32
        },
        backend: info.kind,
        state: backend.snapshot_state(&good.snap),
        capsules: caps.as_ref().map(|c| c.state()).transpose()?,
        writer: sink.state(),
        wall_s: 0.0,
        step_s: 0.0,
    })
}

impl Checkpoint {
    fn with_times(mut self, wall_s: f64, step_s: f64) -> Self {
        self.wall_s = wall_s;
        self.step_s = step_s;
        self
    }
}

/// Why the loop stopped before the end time.
enum Stop {
    /// A capsule (numbered from 1) reached the outlet.
    Outlet(usize),
    /// The fluid broke an invariant at this step.
    Fluid(u64, Breach),
    /// A membrane check failed on this step (the fluid was not stepped).
    Membrane(u64, MembraneError),
    /// A signal (by name) asked to stop; the checkpoint is written.
    Interrupted(String),
    /// The recorded quantities stopped changing (`run.stop_at_steady`).
    Steady(super::steady::SteadyReport),
}

/// The last state that passed every check.
struct Good {
    /// The fluid, kept by the backend.
    snap: Snapshot,
    /// The capsules at the same step.
    caps: Option<CapsuleSystem>,
}

impl Good {
    /// Keep the current state (the backend's snapshot storage is reused).
    fn keep(&mut self, backend: &mut dyn Backend, caps: &Option<CapsuleRun>) {
        backend.snapshot_into(&mut self.snap);
        self.caps = caps.as_ref().map(|c| c.sys.clone());
    }

    /// The fields of this state: the backend is put back to it (populations and the
    /// marker force field it carried, which the velocities include) and read. The
    /// capsules of the run are left as they are.
    fn fields(&self, backend: &mut dyn Backend) -> Fields {
        backend.restore(&self.snap);
        if let Some(g) = &self.caps {
            g.restore_marker_forces(backend);
        }
        backend.fields()
    }
}

fn restore(backend: &mut dyn Backend, caps: &mut Option<CapsuleRun>, good: &Good) {
    backend.restore(&good.snap);
    if let (Some(c), Some(g)) = (caps.as_mut(), &good.caps) {
        c.sys = g.clone();
        // the marker force field is not part of the saved state
        c.sys.restore_marker_forces(backend);
    }
}

/// Re-run one step at a time from the last good state up to `until`, returning the
/// first bad step and its breach; `good` is advanced to the step before it.
fn find_first_bad(
    backend: &mut dyn Backend,
    caps: &mut Option<CapsuleRun>,
    limits: &health::Limits,
    until: u64,
    good: &mut Good,
) -> Option<(u64, Breach)> {
    while backend.steps_done() < until {
        match caps.as_mut() {
            Some(c) => c.step(backend).ok()?,
            None => backend.step(1),
        }
        if let Some(b) = backend.health(limits.rho_band, limits.mach) {
            return Some((backend.steps_done(), b));
        }
        good.keep(backend, caps);
    }
    None
}
