//! `capflow run` and `capflow resume`: checks before anything is allocated (threads,
//! memory), the backend, signals, and the exit code of how the run ended.

use super::args::Usage;
use super::console::{note, say, Console};
use anyhow::Context;
use capflow::backend::{BackendKind, Precision};
use capflow::run::{self, RunError, RunOptions, EXIT_INTERRUPTED, EXIT_UNSTABLE};
use capflow::scene::{self, Overrides, Resolved};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Options `run` and `resume` share.
pub(super) struct Common {
    pub backend: BackendKind,
    pub threads: Option<usize>,
    pub quiet: bool,
    pub checkpoint_every: f64,
}

fn interval(minutes: f64) -> Option<Duration> {
    (minutes > 0.0).then(|| Duration::from_secs_f64(minutes * 60.0))
}

/// `--threads` (its range checked by [`super::args::threads`]), default all cores.
fn threads(t: Option<usize>) -> usize {
    t.unwrap_or_else(capflow::backend::available_threads)
}

/// The memory the run needs, refused when the machine does not have it.
fn check_memory(r: &Resolved, precision: Precision) -> anyhow::Result<()> {
    let est = scene::memory::Estimate::of(r, precision);
    est.check(scene::memory::machine_memory())
        .map_err(|e| anyhow::anyhow!("{}: {e}", r.source.display()))
}

fn options(out: &Path, force: bool, c: &Common, signals: run::signal::Watch) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        progress: !c.quiet,
        force,
        checkpoint_every: interval(c.checkpoint_every),
        signals: Some(signals),
        interrupt_at: None,
    }
}

/// `capflow run`.
pub(super) fn run(
    con: &mut Console,
    r: &Resolved,
    precision: Precision,
    out: &Path,
    force: bool,
    c: &Common,
) -> anyhow::Result<ExitCode> {
    // Everything that can be refused without the disk is refused before the folder.
    capflow::backend::check_request(c.backend, precision)
        .map_err(|e| Usage(format!("--backend gpu --precision f64: {e}")))?;
    check_memory(r, precision)?;
    // A folder that is not one, or holds another run's files, is refused before a
    // backend is started; it is locked (and cleared with --force) only by the run.
    run::check_folder(out, force)?;
    // From here a signal stops the run cleanly (at its first step boundary if it comes
    // while the backend starts).
    let signals = run::signal::install();
    con.out(format_args!("{}", r.unit_table()));
    for w in &r.warnings {
        note!("warning: {w}");
    }
    let (mut b, why) =
        capflow::backend::create(c.backend, precision, &r.domain, threads(c.threads))
            .context("cannot start the backend")?;
    say!(con, "backend: {why}");
    let opts = options(out, force, c, signals);
    finish(con, run::run(r, b.as_mut(), &opts), out)
}

/// `capflow resume`.
pub(super) fn resume(
    con: &mut Console,
    dir: &Path,
    backend_given: bool,
    scene_file: Option<&PathBuf>,
    c: &Common,
) -> anyhow::Result<ExitCode> {
    if let Some(ending) = run::finished(dir) {
        say!(
            con,
            "the run in {} is finished (ending: {ending}); nothing to resume",
            dir.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let signals = run::signal::install();
    let (ck, r) = run::load(dir)?;
    if let Some(p) = scene_file {
        run::check_scene(&ck, &scene::load(p, &Overrides::default())?)?;
    }
    con.out(format_args!("{}", r.unit_table()));
    say!(
        con,
        "resuming {} at step {} of {} (t* = {:.4})",
        dir.display(),
        ck.state.step,
        r.steps,
        r.units.t_star(ck.state.step)
    );
    let threads = threads(c.threads);
    check_memory(&r, ck.precision)?;
    let kind = match (backend_given, ck.backend.as_str()) {
        (true, _) => c.backend,
        (false, "gpu") => BackendKind::Gpu,
        (false, _) => BackendKind::Cpu,
    };
    let (mut b, why) = capflow::backend::create(kind, ck.precision, &r.domain, threads)
        .context("cannot start the backend")?;
    say!(con, "backend: {why}");
    if let Some(note) = run::backend_fits(&ck, b.as_ref())? {
        note!("note: {note}");
    }
    let opts = options(dir, false, c, signals);
    finish(con, run::resume_on(&r, ck, b.as_mut(), &opts), dir)
}

fn finish(
    con: &mut Console,
    result: Result<run::Summary, RunError>,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    match result {
        Ok(s) => {
            say!(
                con,
                "done: {}; {} steps (t* = {:.3}) in {:.1} s, {:.0} MLUPs; outputs in {}",
                s.ending_reason,
                s.steps,
                s.t_star,
                s.wall_s,
                s.mlups,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ (RunError::Unstable { .. } | RunError::Membrane { .. })) => {
            note!("error: {e}");
            Ok(ExitCode::from(EXIT_UNSTABLE))
        }
        Err(e @ RunError::Interrupted { .. }) => {
            note!("stopped: {e}");
            Ok(ExitCode::from(EXIT_INTERRUPTED))
        }
        Err(e) => Err(e.into()),
    }
}
