//! The command lines of the study's runs, the plan table, and the files for other
//! schedulers: a job file for GNU parallel (`--emit-jobs`) and a Slurm array script
//! (`--emit-slurm`). The study runs exactly these commands itself.

use super::plan::{Job, Plan};
use super::{io_err, StudyError};
use crate::backend::BackendKind;
use std::fmt::Write as _;
use std::path::Path;

/// The `capflow run ...` argument vector of a job (the binary first).
pub fn run_argv(plan: &Plan, job: &Job) -> Vec<String> {
    let cfg = &plan.config;
    let mut a = vec![
        cfg.exe.display().to_string(),
        "run".into(),
        job.scene.display().to_string(),
        "--out".into(),
        job.dir.display().to_string(),
        "--threads".into(),
        cfg.threads_per_job().to_string(),
        "--until".into(),
        format!("{}", job.until),
    ];
    if let Some(l) = job.l {
        a.extend(["--l".into(), l.to_string()]);
    }
    if let Some(d) = job.d {
        a.extend(["--d".into(), d.to_string()]);
    }
    if cfg.backend != BackendKind::Auto {
        a.extend([
            "--backend".into(),
            format!("{:?}", cfg.backend).to_lowercase(),
        ]);
    }
    if job.steady {
        a.push("--steady".into());
    }
    a.extend(frame_args(cfg.frame_every));
    a.push("--quiet".into());
    a
}

/// `--frame-every T` when the study was given a frame interval.
pub fn frame_args(every: Option<f64>) -> Vec<String> {
    match every {
        Some(t) => vec!["--frame-every".into(), format!("{t}")],
        None => Vec::new(),
    }
}

/// The `capflow resume DIR` argument vector that continues a cut job.
pub fn resume_argv(plan: &Plan, job: &Job) -> Vec<String> {
    vec![
        plan.config.exe.display().to_string(),
        "resume".into(),
        job.dir.display().to_string(),
        "--threads".into(),
        plan.config.threads_per_job().to_string(),
        "--quiet".into(),
    ]
}

/// Quote one word for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// A command line for a shell.
pub fn shell_line(argv: &[String]) -> String {
    argv.iter()
        .map(|a| shell_quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Seconds as `1h02m`, `3m05s` or `42s`.
pub fn duration(s: f64) -> String {
    hms(s)
}

/// The plan as a table: each run's steps, node updates and estimate, and the total.
pub fn plan_table(plan: &Plan) -> String {
    let cfg = &plan.config;
    let mut s = String::new();
    let nb = plan
        .jobs
        .iter()
        .filter(|j| j.run.baseline.is_none())
        .count();
    let _ = writeln!(
        s,
        "study of {}: {} runs ({} baseline{}, {} capsule runs), {} at a time with {} threads each",
        plan.manifest.cases.display(),
        plan.jobs.len(),
        nb,
        if nb == 1 { "" } else { "s" },
        plan.jobs.len() - nb,
        cfg.jobs,
        cfg.threads_per_job()
    );
    let w = plan
        .jobs
        .iter()
        .map(|j| j.run.name.len())
        .fold(20, usize::max);
    let _ = writeln!(
        s,
        "{:<w$} {:<15} {:>5} {:>4} {:>5} {:>10} {:>10} {:>7} {:>7} {:>9}  note",
        "run", "baseline", "l", "d", "caps", "steps", "updates", "inj t*", "ends t*", "estimate"
    );
    let mut total = 0.0;
    for j in &plan.jobs {
        let r = &j.run;
        total += r.estimate_s;
        let l = j.resolved.domain.ny;
        let est = if r.estimate_s > 0.0 {
            format!("{}{}", if r.steady { "<=" } else { "" }, hms(r.estimate_s))
        } else {
            "-".into()
        };
        let _ = writeln!(
            s,
            "{:<w$} {:<15} {:>5} {:>4} {:>5} {:>10} {:>10.3e} {:>7} {:>7.2} {:>9}  {}",
            r.name,
            r.baseline.as_deref().unwrap_or("-"),
            l,
            r.d,
            r.capsule_nodes.map_or("-".into(), |n| format!("{n:.1}")),
            expected_steps(j),
            expected_steps(j) as f64 * j.resolved.domain.fluid_nodes() as f64,
            j.last_injection.map_or("-".into(), |t| format!("{t:.2}")),
            j.expected_t,
            est,
            match (r.steady, j.expected_t < j.until) {
                (true, _) => "may stop at steady state",
                (false, true) => "expected to stop at the outlet",
                _ => "",
            }
        );
    }
    let updates: f64 = plan
        .jobs
        .iter()
        .map(|j| expected_steps(j) as f64 * j.resolved.domain.fluid_nodes() as f64)
        .sum();
    let _ = writeln!(
        s,
        "total: {:.3e} node updates to the predicted ends; estimated {} of run time, {} wall with {} at a time (steady stops make it shorter)",
        updates,
        hms(total),
        hms(wall_estimate(plan)),
        cfg.jobs
    );
    let short: Vec<String> = plan
        .jobs
        .iter()
        .filter_map(|j| j.phase_shortfall())
        .collect();
    if short.is_empty() {
        let _ = writeln!(
            s,
            "phases: every capsule run has its channel phase, its ejection and at least {} t* of reservoir (l/d = 1: of channel)",
            super::plan::MIN_PHASE
        );
    }
    for w in short {
        let _ = writeln!(s, "phase short: {w}");
    }
    s
}

/// Steps to the predicted end of a job (its end time or the outlet).
pub fn expected_steps(j: &Job) -> u64 {
    (j.resolved.units.steps_at(j.expected_t) as u64).min(j.run.steps)
}

/// Wall-time estimate of the whole plan: runs in order, each to the first free slot.
pub fn wall_estimate(plan: &Plan) -> f64 {
    let mut slots = vec![0.0f64; plan.config.jobs.max(1)];
    for j in &plan.jobs {
        let k = (0..slots.len())
            .min_by(|&a, &b| slots[a].total_cmp(&slots[b]))
            .unwrap_or(0);
        slots[k] += j.run.estimate_s;
    }
    slots.into_iter().fold(0.0, f64::max)
}

/// The job file: one self-contained `capflow run` per line, baselines first; each
/// capsule run's line ends with a comment naming the baseline its report needs.
pub fn jobs_file(plan: &Plan) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# capflow study: {} runs of {}; run with: parallel -j N < THIS_FILE",
        plan.jobs.len(),
        plan.manifest.cases.display()
    );
    let _ = writeln!(
        s,
        "# Runs are independent; a capsule run's report needs the baseline its comment names \
         (baselines come first). Then: capflow study --report-only --out {}",
        shell_quote(&plan.config.out.display().to_string())
    );
    for j in &plan.jobs {
        let line = shell_line(&run_argv(plan, j));
        match &j.run.baseline {
            None => {
                let _ = writeln!(s, "{line}");
            }
            Some(b) => {
                let _ = writeln!(s, "{line}  # needs {b}");
            }
        }
    }
    s
}

/// A Slurm array script, one task per run. A task whose folder holds a checkpoint
/// and no finished summary resumes it, so `--requeue` continues cut runs; a finished
/// one is left alone.
pub fn slurm_script(plan: &Plan, gpu: bool) -> String {
    let n = plan.jobs.len();
    let mut s = String::new();
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(s, "# capflow study as a Slurm array: sbatch THIS_FILE");
    let _ = writeln!(s, "#SBATCH --job-name=capflow-study");
    let _ = writeln!(s, "#SBATCH --array=0-{}", n.saturating_sub(1));
    let _ = writeln!(
        s,
        "#SBATCH --cpus-per-task={}",
        plan.config.threads_per_job()
    );
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(
        s,
        "#SBATCH --output={}/runs/slurm-%A_%a.log",
        plan.config.out.display()
    );
    if gpu {
        let _ = writeln!(s, "#SBATCH --gres=gpu:1");
    }
    let _ = writeln!(s, "set -u");
    let _ = writeln!(s, "DIRS=(");
    for j in &plan.jobs {
        let _ = writeln!(s, "  {}", shell_quote(&j.dir.display().to_string()));
    }
    let _ = writeln!(s, ")");
    let _ = writeln!(s, "CMDS=(");
    for j in &plan.jobs {
        let _ = writeln!(s, "  {}", shell_quote(&shell_line(&run_argv(plan, j))));
    }
    let _ = writeln!(s, ")");
    let _ = writeln!(s, "RESUME=(");
    for j in &plan.jobs {
        let _ = writeln!(s, "  {}", shell_quote(&shell_line(&resume_argv(plan, j))));
    }
    let _ = writeln!(s, ")");
    let _ = writeln!(s, "i=${{SLURM_ARRAY_TASK_ID:?run as a Slurm array task}}");
    let _ = writeln!(s, "dir=\"${{DIRS[$i]}}\"");
    let _ = writeln!(
        s,
        "if [ -f \"$dir/summary.json\" ] && ! grep -q '\"ending\": *\"interrupted\"' \"$dir/summary.json\"; then"
    );
    let _ = writeln!(s, "  echo \"finished already: $dir\"; exit 0");
    let _ = writeln!(s, "elif [ -f \"$dir/checkpoint.capflow\" ]; then");
    let _ = writeln!(s, "  eval \"${{RESUME[$i]}}\"");
    let _ = writeln!(s, "else");
    let _ = writeln!(
        s,
        "  # neither finished nor resumable: clear what a killed run left"
    );
    let _ = writeln!(s, "  eval \"${{CMDS[$i]}} --force\"");
    let _ = writeln!(s, "fi");
    s
}

/// Write `text` to `path` (creating its folder).
pub fn write_text(path: &Path, text: &str) -> Result<(), StudyError> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    std::fs::write(path, text).map_err(io_err(path))
}
