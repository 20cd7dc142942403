//! The driver: steps a backend through a resolved scene, checks stability, writes
//! frames and the summary. Both backends go through the same code, so the same scene
//! gives the same files whichever ran it.

mod capsules;
pub mod health;
mod sink;
pub mod steady;

pub use health::{Breach, Diagnostics};
pub use sink::Sink;

use crate::backend::{Backend, BackendInfo, State};
use crate::domain::Fields;
use crate::membrane::{CapsuleDiagnostics, CapsuleSystem, MembraneError};
use crate::scene::{Resolved, UnitTable};
use capsules::CapsuleRun;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Exit code of a run that went unstable (bad input and other errors exit with 1).
pub const EXIT_UNSTABLE: u8 = 3;

/// Options of one run that are not part of the scene.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created if missing).
    pub out: PathBuf,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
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
    /// Stopped early: the recorded quantities stopped changing (`run.stop_at_steady`).
    SteadyState,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// capflow version.
    pub version: &'static str,
    /// The scene as run (after overrides).
    pub scene: crate::scene::Scene,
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
    /// Steps done.
    pub steps: u64,
    /// t* reached.
    pub t_star: f64,
    /// Wall time of the stepping loop, seconds (outputs included).
    pub wall_s: f64,
    /// Wall time spent in backend steps only.
    pub step_s: f64,
    /// Million fluid-node updates per second of stepping.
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
    pub steady: Option<steady::SteadyReport>,
}

/// Run a resolved scene on a backend, writing into `opts.out`.
pub fn run(
    res: &Resolved,
    backend: &mut dyn Backend,
    opts: &RunOptions,
) -> Result<Summary, RunError> {
    let mut sink = Sink::new(res, &opts.out)?;
    let mut caps = CapsuleRun::new(res, &opts.out)?;
    let start = Instant::now();
    let fluid = res.domain.fluid_nodes() as f64;
    let band = res.scene.run.rho_band;
    let check_every = res.scene.run.check_every;
    let series_every = res.series_every;
    let mut bar = Progress::new(res.steps, opts.progress);

    let start_step = backend.steps_done();
    let mut fields = backend.fields();
    let mut good = Good {
        state: backend.save_state(),
        fields: fields.clone(),
        caps: caps.as_ref().map(|c| c.sys.clone()),
    };
    let mut frames = res.frame_steps.iter().copied().peekable();
    let mut step_s = 0.0;
    let mut stop: Option<Stop> = None;
    let mut steady = steady::SteadyWatch::new(res);
    loop {
        let s = backend.steps_done();
        while frames.peek().is_some_and(|f| *f < s) {
            frames.next();
        }
        let t = res.t_star(s);
        // A run stopped at steady state ends with a row and a frame of its last state.
        let at_steady = matches!(stop, Some(Stop::Steady(_)))
            && sink.frames_written().last().map(|f| f.0) != Some(s);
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
            let k = sink.frame(s, t, &fields, &outlines)?;
            if caps.is_some() {
                let path = opts.out.join(format!("fields/capsules_{k:04}.vtp"));
                crate::output::write_vtp(
                    &path,
                    &outlines,
                    Some(t),
                    crate::output::VtkEncoding::Binary,
                )?;
            }
            if frames.peek() == Some(&s) {
                frames.next();
            }
        }
        if s >= res.steps || stop.is_some() {
            break;
        }
        let next_check = (s / check_every + 1) * check_every;
        let mut target = next_check
            .min(res.steps)
            .min(frames.peek().copied().unwrap_or(u64::MAX));
        if caps.is_some() {
            target = target.min((s / series_every + 1) * series_every);
        }
        let t0 = Instant::now();
        match caps.as_mut() {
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
                }
            }
        }
        step_s += t0.elapsed().as_secs_f64();
        fields = backend.fields();
        if let Some(b) = health::check(&res.domain, &fields, band) {
            // Go back to the last good state and find the exact step that broke.
            let now = backend.steps_done();
            restore(backend, &mut caps, &good);
            let (step, b) =
                find_first_bad(backend, &mut caps, res, band, now, &mut good).unwrap_or((now, b));
            stop = Some(Stop::Fluid(step, b));
            break;
        }
        if !matches!(stop, Some(Stop::Membrane(..))) {
            good = Good {
                state: backend.save_state(),
                fields: fields.clone(),
                caps: caps.as_ref().map(|c| c.sys.clone()),
            };
        }
        if let (Some(w), None) = (steady.as_mut(), &stop) {
            let diag = caps
                .as_ref()
                .map(|c| c.sys.diagnostics())
                .unwrap_or_default();
            if let Some(r) = w.observe(res.t_star(backend.steps_done()), &fields, &diag) {
                stop = Some(Stop::Steady(r));
            }
        }
        bar.update(
            backend.steps_done(),
            res.t_star(backend.steps_done()),
            fluid * (backend.steps_done() - start_step) as f64 / step_s.max(1e-9) / 1e6,
        );
    }
    bar.finish();
    let steps = backend.steps_done();
    let (ending, breach, membrane_failure) = match &stop {
        None => (Ending::EndTime, None, None),
        Some(Stop::Outlet(_)) => (Ending::CapsuleReachedOutlet, None, None),
        Some(Stop::Fluid(_, b)) => (Ending::Unstable, Some(b.clone()), None),
        Some(Stop::Membrane(_, e)) => (Ending::MembraneFailed, None, Some(e.to_string())),
        Some(Stop::Steady(_)) => (Ending::SteadyState, None, None),
    };
    let summary = Summary {
        version: env!("CARGO_PKG_VERSION"),
        scene: res.scene.clone(),
        source: res.source.display().to_string(),
        units: res.unit_table(),
        backend: backend.info(),
        ending,
        ending_reason: match &stop {
            None => format!("reached the end time t* = {:.4}", res.t_star(res.steps)),
            Some(Stop::Outlet(k)) => format!(
                "capsule {k}'s stencil reached the outlet at t* = {:.4}",
                res.t_star(steps)
            ),
            Some(Stop::Fluid(step, b)) => format!(
                "unstable at step {step}: {} at node ({}, {})",
                b.invariant, b.x, b.y
            ),
            Some(Stop::Membrane(step, e)) => format!("membrane failed at step {step}: {e}"),
            Some(Stop::Steady(r)) => r.reason(),
        },
        steps,
        t_star: res.t_star(steps),
        wall_s: start.elapsed().as_secs_f64(),
        step_s,
        mlups: fluid * (steps - start_step) as f64 / step_s.max(1e-9) / 1e6,
        diagnostics: health::diagnostics(&res.domain, &good.fields, res.u_ref),
        breach: breach.clone(),
        membrane_failure,
        capsules: caps
            .as_ref()
            .map(|c| c.sys.diagnostics())
            .unwrap_or_default(),
        frames: sink.frames_written(),
        steady: match &stop {
            Some(Stop::Steady(r)) => Some(r.clone()),
            _ => None,
        },
    };
    let failed = matches!(stop, Some(Stop::Fluid(..) | Stop::Membrane(..)));
    if let (Some(c), true) = (&good.caps, failed) {
        crate::output::write_vtp(
            &opts.out.join("last_good_capsules.vtp"),
            &c.capsules.iter().map(|c| c.x.clone()).collect::<Vec<_>>(),
            None,
            crate::output::VtkEncoding::Binary,
        )?;
    }
    let kept = sink.finish(&summary, failed.then_some(&good.fields))?;
    if let Some(c) = caps {
        c.finish(&opts.out)?;
    }
    match stop {
        Some(Stop::Fluid(step, breach)) => Err(RunError::Unstable {
            step,
            t_star: res.t_star(step),
            breach,
            last_good_step: good.state.step,
            kept: kept.unwrap_or_default(),
        }),
        Some(Stop::Membrane(step, error)) => Err(RunError::Membrane {
            step,
            error,
            last_good_step: good.state.step,
            kept: kept.unwrap_or_default(),
        }),
        _ => Ok(summary),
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
    /// The recorded quantities stopped changing.
    Steady(steady::SteadyReport),
}

/// The last state that passed every check.
struct Good {
    state: State,
    fields: Fields,
    caps: Option<CapsuleSystem>,
}

fn restore(backend: &mut dyn Backend, caps: &mut Option<CapsuleRun>, good: &Good) {
    backend.load_state(&good.state);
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
    res: &Resolved,
    band: f64,
    until: u64,
    good: &mut Good,
) -> Option<(u64, Breach)> {
    while backend.steps_done() < until {
        match caps.as_mut() {
            Some(c) => c.step(backend).ok()?,
            None => backend.step(1),
        }
        let f = backend.fields();
        if let Some(b) = health::check(&res.domain, &f, band) {
            return Some((backend.steps_done(), b));
        }
        *good = Good {
            state: backend.save_state(),
            fields: f,
            caps: caps.as_ref().map(|c| c.sys.clone()),
        };
    }
    None
}

/// Progress with ETA: a bar on a terminal, a line every 10% otherwise (CI logs).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    on: bool,
    total: u64,
    next_line: u64,
    started: Instant,
}

impl Progress {
    fn new(total: u64, on: bool) -> Self {
        use std::io::IsTerminal;
        let bar = (on && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40.cyan/blue} {pos}/{len} steps  {msg}  ETA {eta}",
                )
                .expect("valid template"),
            );
            bar
        });
        Self {
            bar,
            on,
            total,
            next_line: total / 10,
            started: Instant::now(),
        }
    }

    fn update(&mut self, step: u64, t_star: f64, mlups: f64) {
        if let Some(bar) = &self.bar {
            bar.set_position(step);
            bar.set_message(format!("t* {t_star:.3}  {mlups:.0} MLUPs"));
        } else if self.on && step >= self.next_line && self.total > 0 {
            let frac = step as f64 / self.total as f64;
            let el = self.started.elapsed().as_secs_f64();
            let eta = el * (1.0 - frac) / frac.max(1e-9);
            eprintln!(
                "  {:>3.0}%  step {step}/{}  t* {t_star:.3}  {mlups:.0} MLUPs  ETA {eta:.0} s",
                frac * 100.0,
                self.total
            );
            self.next_line = step + (self.total / 10).max(1);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
