//! Running the plan: N jobs at a time as subprocesses of the capflow binary, each into
//! its own folder with its output in `run.log`; finished runs are skipped, cut ones
//! resumed, failed ones reported without stopping the others.

use super::done::{self, Status};
use super::jobs::{duration, resume_argv, run_argv};
use super::plan::{Job, Plan};
use super::{io_err, StudyError};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Exit code of a run that went unstable.
pub const EXIT_UNSTABLE: i32 = 3;
/// Exit code of a run that was interrupted and left a checkpoint.
pub const EXIT_INTERRUPTED: i32 = 4;

/// How one run of the study went.
#[derive(Debug, Clone, PartialEq)]
pub enum Result_ {
    /// Already finished before this call (its ending).
    Skipped(String),
    /// Ran (or resumed) to its end (its ending).
    Finished(String),
    /// Interrupted again; resume on the next call.
    Interrupted,
    /// Failed (why).
    Failed(String),
}

/// One run's outcome.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Run name.
    pub name: String,
    /// What happened.
    pub result: Result_,
    /// Wall time of this call's subprocess, seconds (0 when skipped).
    pub wall_s: f64,
}

struct Running {
    idx: usize,
    child: Child,
    started: Instant,
}

/// The runs of the plan whose folders hold a finished (or resumable) run of another
/// scene, each with what would be lost and what changed: running the plan would
/// replace them, so the study refuses unless told `--force`.
pub fn conflicts(plan: &Plan) -> Vec<String> {
    plan.jobs
        .iter()
        .filter_map(|j| match done::status(&j.dir, &j.scene_hash) {
            Status::Other { kept: Some(kept) } => Some(format!(
                "{} holds a {} run of another scene ({})",
                j.run.dir.display(),
                if kept == "cut" {
                    "cut".to_string()
                } else {
                    format!("finished ({kept})")
                },
                done::changes(&j.dir, &j.resolved.scene).join("; ")
            )),
            _ => None,
        })
        .collect()
}

/// Run every job of the plan; `say` gets one line per event.
pub fn execute(plan: &Plan, say: &mut dyn FnMut(&str)) -> Result<Vec<Outcome>, StudyError> {
    let n = plan.jobs.len();
    let mut outcomes: Vec<Option<Outcome>> = vec![None; n];
    let mut queue = Vec::new();
    for (i, j) in plan.jobs.iter().enumerate() {
        match done::status(&j.dir, &j.scene_hash) {
            Status::Finished(e) => {
                say(&format!(
                    "[{}/{n}] {}: finished already ({e}), skipped",
                    i + 1,
                    j.run.name
                ));
                outcomes[i] = Some(Outcome {
                    name: j.run.name.clone(),
                    result: Result_::Skipped(e),
                    wall_s: 0.0,
                });
            }
            Status::Cut => queue.push((i, Mode::Resume)),
            // Files of another scene (refused before the study starts unless
            // --force: see `conflicts`), or of a run killed before its first
            // checkpoint: cleared by `capflow run --force`.
            Status::Other { .. } => {
                done::clear_stale(&j.dir)?;
                queue.push((i, Mode::Force));
            }
            Status::Fresh if has_run_files(&j.dir) => queue.push((i, Mode::Force)),
            Status::Fresh => queue.push((i, Mode::Run)),
        }
    }
    let slots = plan.config.jobs.max(1);
    let mut running: Vec<Running> = Vec::new();
    let mut next = 0;
    let t0 = Instant::now();
    let mut last_status = Instant::now();
    // Measured over estimated wall time of the runs finished so far.
    let (mut est_done, mut wall_done) = (0.0, 0.0);
    // A signal to the study stops it like a run: no new job starts, the running ones
    // get SIGTERM (they checkpoint and exit 4), and the next call resumes them.
    let signals = crate::run::signal::install();
    let mut forwarded = false;
    loop {
        if let (Some(sig), false) = (signals.pending(), forwarded) {
            forwarded = true;
            say(&format!(
                "{}: stopping; {} running job(s) checkpoint and are resumed on the next call",
                sig.name(),
                running.len()
            ));
            for r in &running {
                forward_stop(&r.child);
            }
        }
        while !forwarded && running.len() < slots && next < queue.len() {
            let (i, mode) = queue[next];
            next += 1;
            let j = &plan.jobs[i];
            match spawn(plan, j, mode) {
                Ok(child) => {
                    say(&format!(
                        "[{}/{n}] {}: {} (estimate {}){}",
                        i + 1,
                        j.run.name,
                        if mode == Mode::Resume {
                            "resuming"
                        } else {
                            "started"
                        },
                        duration(j.run.estimate_s),
                        eta_text(plan, &queue[next..], &running, est_done, wall_done, slots)
                    ));
                    running.push(Running {
                        idx: i,
                        child,
                        started: Instant::now(),
                    });
                }
                Err(e) => {
                    say(&format!(
                        "[{}/{n}] {}: failed to start: {e}",
                        i + 1,
                        j.run.name
                    ));
                    outcomes[i] = Some(Outcome {
                        name: j.run.name.clone(),
                        result: Result_::Failed(e.to_string()),
                        wall_s: 0.0,
                    });
                }
            }
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut k = 0;
        while k < running.len() {
            let exit = running[k].child.try_wait().map_err(|e| StudyError::Io {
                path: plan.jobs[running[k].idx].dir.clone(),
                source: e,
            })?;
            let Some(status) = exit else {
                k += 1;
                continue;
            };
            let r = running.remove(k);
            let j = &plan.jobs[r.idx];
            let wall = r.started.elapsed().as_secs_f64();
            let result = finish(j, status.code())?;
            // The speed correction learns from runs that ran to their predicted end; a
            // steady-state stop ends well before its estimate, an upper bound.
            let predicted = matches!(&result, Result_::Finished(e) if e != "steady_state");
            if predicted && j.run.estimate_s > 0.0 {
                est_done += j.run.estimate_s;
                wall_done += wall;
            }
            let what = match &result {
                Result_::Finished(e) => format!("done ({e})"),
                Result_::Interrupted => "interrupted; checkpoint kept, resumed next time".into(),
                Result_::Failed(why) => format!("FAILED: {why}"),
                Result_::Skipped(e) => format!("skipped ({e})"),
            };
            say(&format!(
                "[{}/{n}] {}: {what} in {}; {} elapsed{}",
                r.idx + 1,
                j.run.name,
                duration(wall),
                duration(t0.elapsed().as_secs_f64()),
                eta_text(plan, &queue[next..], &running, est_done, wall_done, slots)
            ));
            outcomes[r.idx] = Some(Outcome {
                name: j.run.name.clone(),
                result,
                wall_s: wall,
            });
        }
        if last_status.elapsed() > Duration::from_secs(60) && !running.is_empty() {
            last_status = Instant::now();
            let names: Vec<String> = running
                .iter()
                .map(|r| {
                    format!(
                        "{} {}",
                        plan.jobs[r.idx].run.name,
                        duration(r.started.elapsed().as_secs_f64())
                    )
                })
                .collect();
            say(&format!(
                "running: {}{}",
                names.join(", "),
                eta_text(plan, &queue[next..], &running, est_done, wall_done, slots)
            ));
        }
    }
    if forwarded {
        for &(i, _) in &queue[next..] {
            outcomes[i] = Some(Outcome {
                name: plan.jobs[i].run.name.clone(),
                result: Result_::Interrupted,
                wall_s: 0.0,
            });
        }
    }
    Ok(outcomes.into_iter().flatten().collect())
}

/// `; ETA ...` from the estimates of what is left, scaled by how the finished runs
/// compared with their estimates.
fn eta_text(
    plan: &Plan,
    waiting: &[(usize, Mode)],
    running: &[Running],
    est_done: f64,
    wall_done: f64,
    slots: usize,
) -> String {
    let scale = if est_done > 0.0 {
        wall_done / est_done
    } else {
        1.0
    };
    // Running jobs hold their slots for what is left of them; the waiting ones go,
    // in order, to the first slot free.
    let mut free: Vec<f64> = running
        .iter()
        .map(|r| {
            (plan.jobs[r.idx].run.estimate_s * scale - r.started.elapsed().as_secs_f64()).max(0.0)
        })
        .collect();
    free.resize(slots.max(free.len()), 0.0);
    for (i, _) in waiting {
        let k = (0..free.len())
            .min_by(|&a, &b| free[a].total_cmp(&free[b]))
            .unwrap_or(0);
        free[k] += plan.jobs[*i].run.estimate_s * scale;
    }
    let left = free.into_iter().fold(0.0, f64::max);
    if left <= 0.0 {
        return String::new();
    }
    format!("; overall ETA {}", duration(left))
}

/// How a queued job starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// `capflow run` into an empty folder.
    Run,
    /// `capflow run --force`: the folder holds files of a run that cannot be resumed.
    Force,
    /// `capflow resume` from the checkpoint.
    Resume,
}

/// Whether `dir` holds files a capflow run wrote.
/// Ask a running job to checkpoint and stop: SIGTERM on Unix (not SIGINT: a second
/// SIGINT would make it exit unwritten). Elsewhere nothing is sent: a job started
/// from the same console receives the same Ctrl-C itself.
#[cfg(unix)]
fn forward_stop(child: &Child) {
    // SAFETY: kill(2) on the pid of a child we spawned and have not reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

#[cfg(not(unix))]
fn forward_stop(_child: &Child) {}

fn has_run_files(dir: &std::path::Path) -> bool {
    !crate::run::folder::capflow_files(dir).is_empty()
}

fn spawn(plan: &Plan, j: &Job, mode: Mode) -> Result<Child, StudyError> {
    std::fs::create_dir_all(&j.dir).map_err(io_err(&j.dir))?;
    let log_path = j.dir.join("run.log");
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(io_err(&log_path))?;
    let err = log.try_clone().map_err(io_err(&log_path))?;
    let argv = match mode {
        Mode::Resume => resume_argv(plan, j),
        Mode::Run => run_argv(plan, j),
        Mode::Force => {
            let mut a = run_argv(plan, j);
            a.push("--force".into());
            a
        }
    };
    Command::new(&argv[0])
        .args(&argv[1..])
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .spawn()
        .map_err(io_err(&plan.config.exe))
}

fn finish(j: &Job, code: Option<i32>) -> Result<Result_, StudyError> {
    let log_tail = || {
        let t = crate::output::limited::read_text_limited(
            &j.dir.join("run.log"),
            crate::output::limited::DATA_BYTES,
        )
        .unwrap_or_default();
        t.lines()
            .rev()
            .find(|l| l.starts_with("error"))
            .unwrap_or("see run.log")
            .to_string()
    };
    Ok(match code {
        Some(0) => match done::write_marker(&j.dir, &j.scene_hash)? {
            Some(e) => Result_::Finished(e),
            None => Result_::Failed("exited 0 without summary.json".into()),
        },
        Some(EXIT_INTERRUPTED) => Result_::Interrupted,
        Some(EXIT_UNSTABLE) => {
            // A finished (failed) run: marked, so the next call does not repeat it.
            done::write_marker(&j.dir, &j.scene_hash)?;
            Result_::Failed(format!("unstable (exit 3): {}", log_tail()))
        }
        Some(c) => Result_::Failed(format!("exit {c}: {}", log_tail())),
        None => Result_::Failed("killed by a signal".into()),
    })
}
