//! `capflow study`: plan, run and report the paper's study (see [`capflow::study`]).

use super::args::{self, usage};
use super::console::note;
use anyhow::Context;
use capflow::backend::BackendKind;
use capflow::study::{self, exec, jobs, StudyConfig};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `capflow study`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct StudyArgs {
    /// Folder of scene files.
    #[arg(default_value = "cases/paper")]
    cases: PathBuf,
    /// Domain height l of every run, 1 to 10^6 (keeps every dimensionless group); two
    /// or more (`--l 60,100`) make a study per resolution, reported side by side.
    #[arg(long, value_delimiter = ',', value_parser = args::height)]
    l: Vec<usize>,
    /// Channel width d in nodes of every run, instead of --l: every l/d gets the height
    /// whose channel is d nodes wide, so a capsule of one r/d is resolved alike in
    /// every case. Two or more (`--d 12,20`) make a study per resolution.
    #[arg(long, value_delimiter = ',', value_parser = args::height, conflicts_with = "l")]
    d: Vec<usize>,
    /// Set a scene key in every scene, e.g. `--set capsules.traction=outside` (the
    /// paper's one-sided load) or `--set geometry.length_over_l=3` (the paper's
    /// literal 3 l domain); repeatable. VALUE is TOML (a bare word is a string).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = capflow::scene::assign::parse_assignment)]
    set: Vec<capflow::scene::assign::Assignment>,
    /// A new axis of the study: one variant per value, e.g.
    /// `--vary capsules.traction=jump,outside` (the default model and the paper's) or
    /// `--vary capsules.ca=1e-3,1e-2`; repeatable (every combination runs). Each
    /// (resolution, variant) is a study in OUT/RESOLUTION/VARIANT, and OUT/report.md
    /// gives each finding's verdict in every one with an overall verdict.
    #[arg(long, value_name = "KEY=V1,V2", value_parser = capflow::study::set::parse_vary)]
    vary: Vec<capflow::study::set::Vary>,
    /// End time t* >= 0 of every run (default: each scene's own).
    #[arg(long, value_parser = args::time)]
    until: Option<f64>,
    /// Runs at a time, 1 to --threads (the CPU threads are split between them).
    #[arg(long, default_value_t = 1, value_parser = args::count)]
    jobs: usize,
    /// CPU threads in all, 1 to the cores available (default: all of them).
    #[arg(long, value_parser = args::threads)]
    threads: Option<usize>,
    /// Output folder: study.json, runs/NAME, the report.
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    /// Backend of every run.
    #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
    backend: BackendKind,
    /// Only runs whose name matches (`*` any text), with the baselines they need.
    #[arg(long)]
    only: Option<String>,
    /// Frame interval in t* for every run; the scenes' own frame times stay in. The
    /// default gives about 20 frames through the ejection (t* ~ 5-10), enough for the
    /// animations to play; 0: only the scenes' own frame times.
    #[arg(long, default_value_t = study::DEFAULT_FRAME_EVERY, value_parser = args::frame_interval)]
    frame_every: f64,
    /// Print the plan (with the speed probe's estimates) and stop.
    #[arg(long)]
    plan: bool,
    /// Skip the speed probe (no time estimates).
    #[arg(long)]
    no_probe: bool,
    /// Write one `capflow run` command per line to FILE (for GNU parallel) and stop.
    #[arg(long)]
    emit_jobs: Option<PathBuf>,
    /// Write a Slurm array script (one task per run, requeue-safe) to FILE and stop.
    #[arg(long)]
    emit_slurm: Option<PathBuf>,
    /// With --emit-slurm: request one GPU per task.
    #[arg(long)]
    slurm_gpu: bool,
    /// Build the report from the runs finished under --out; run nothing. What it
    /// could not read is listed on stderr, and the exit code is 1 when the report is
    /// incomplete.
    #[arg(long)]
    report_only: bool,
    /// Rerun the runs whose folders hold a finished or cut run of another scene
    /// (their capflow files are cleared) instead of refusing the study.
    #[arg(long)]
    force: bool,
}

/// Run `capflow study`.
pub fn run(a: StudyArgs) -> anyhow::Result<ExitCode> {
    if a.report_only {
        return report_only(&a.out);
    }
    for (option, path) in [
        ("--emit-jobs", &a.emit_jobs),
        ("--emit-slurm", &a.emit_slurm),
    ] {
        if let Some(p) = path {
            args::created_file(option, p)?;
        }
    }
    let threads = a
        .threads
        .unwrap_or_else(capflow::backend::available_threads);
    if a.jobs > threads {
        usage!(
            "--jobs {}: give 1 to {threads} (each job needs a thread of the {threads} it shares)",
            a.jobs
        );
    }
    args::distinct("--l", &a.l)?;
    args::distinct("--d", &a.d)?;
    let keys: Vec<&str> = a
        .vary
        .iter()
        .filter_map(|v| v.values.first())
        .map(|v| v.key.as_str())
        .collect();
    args::distinct("--vary", &keys)?;
    if let Some(k) = keys.iter().find(|k| a.set.iter().any(|s| s.key == **k)) {
        usage!("--vary {k}: the key is also given to --set; give it to one of them");
    }
    let resolutions = study::set::Resolution::list(&a.l, &a.d);
    let cfg = StudyConfig {
        cases: a.cases.clone(),
        out: a.out.clone(),
        l: a.l.first().copied(),
        d: a.d.first().copied(),
        sets: a.set.clone(),
        until: a.until,
        backend: a.backend,
        jobs: a.jobs,
        threads,
        only: a.only.clone(),
        frame_every: (a.frame_every > 0.0).then_some(a.frame_every),
        exe: std::env::current_exe().context("cannot find the capflow binary")?,
    };
    let set = (resolutions.len() > 1 || !a.vary.is_empty())
        .then(|| study::set::plan_set(&cfg, &resolutions, &a.vary))
        .transpose()?;
    let mut plan = match &set {
        Some(s) => s.queue.clone(),
        None => study::plan(&cfg)?,
    };
    // Nothing is written before every run is known to be runnable and no finished run
    // of another scene would be replaced.
    capflow::run::folder::missing_part(&a.out)?;
    let conflicts = exec::conflicts(&plan);
    if !conflicts.is_empty() && !a.force {
        anyhow::bail!(
            "{} holds runs this study would replace:\n  {}\n--force reruns them (their capflow files are cleared), or choose another --out",
            a.out.display(),
            conflicts.join("\n  ")
        );
    }
    let kind = if set.is_some() {
        study::set::SET_FILE
    } else {
        study::MANIFEST_FILE
    };
    let other = a.out.join(if set.is_some() {
        study::MANIFEST_FILE
    } else {
        study::set::SET_FILE
    });
    if other.is_file() && !a.force {
        anyhow::bail!(
            "{} holds a study of another shape ({}); this one writes {kind}: --force replaces it, or choose another --out",
            a.out.display(),
            other.display()
        );
    }
    let emitting = a.emit_jobs.is_some() || a.emit_slurm.is_some();
    if !a.no_probe && !emitting {
        study::probe::estimate(&mut plan)?;
    }
    print!("{}", jobs::plan_table(&plan));
    // The manifest goes out before any run starts (also for emitted jobs, so that
    // `--report-only` finds it).
    match &set {
        Some(s) => s.write(&a.out)?,
        None => {
            plan.write_scenes()?;
            let json = serde_json::to_string_pretty(&plan.manifest)?;
            jobs::write_text(&a.out.join(study::MANIFEST_FILE), &json)?;
        }
    }
    // a --force'd study of the other shape leaves no manifest to mislead --report-only
    let _ = std::fs::remove_file(&other);
    if let Some(p) = &a.emit_jobs {
        jobs::write_text(p, &jobs::jobs_file(&plan))?;
        println!(
            "wrote {} ({} jobs); run with: parallel -j {} < {}",
            p.display(),
            plan.jobs.len(),
            cfg.jobs,
            p.display()
        );
    }
    if let Some(p) = &a.emit_slurm {
        jobs::write_text(p, &jobs::slurm_script(&plan, a.slurm_gpu))?;
        println!("wrote {}; submit with: sbatch {}", p.display(), p.display());
    }
    if a.plan || emitting {
        return Ok(ExitCode::SUCCESS);
    }
    let started = std::time::Instant::now();
    let outcomes = exec::execute(&plan, &mut |line| println!("{line}"))?;
    let failed: Vec<_> = outcomes
        .iter()
        .filter(|o| {
            matches!(
                o.result,
                exec::Result_::Failed(_) | exec::Result_::Interrupted
            )
        })
        .collect();
    println!(
        "study: {} runs, {} failed or interrupted, {} wall",
        outcomes.len(),
        failed.len(),
        jobs::duration(started.elapsed().as_secs_f64())
    );
    for o in &failed {
        println!("  {}: {:?}", o.name, o.result);
    }
    if failed
        .iter()
        .any(|o| matches!(o.result, exec::Result_::Interrupted))
    {
        println!("interrupted: run the same command again to resume");
        return Ok(ExitCode::from(capflow::run::EXIT_INTERRUPTED));
    }
    let code = match &set {
        Some(s) => set_report(&a.out, &s.manifest)?,
        None => report(&a.out, &plan.manifest)?,
    };
    Ok(if failed.is_empty() {
        code
    } else {
        ExitCode::from(1)
    })
}

/// `--report-only`: the set's report when OUT holds `set.json`, else the study's.
fn report_only(out: &std::path::Path) -> anyhow::Result<ExitCode> {
    let read = |name: &str| -> anyhow::Result<String> {
        let path = out.join(name);
        capflow::output::limited::read_text_limited(&path, capflow::output::limited::JSON_BYTES)
            .with_context(|| {
                format!(
                    "{}: cannot read the study's manifest (run `capflow study --plan` or `--emit-jobs` first)",
                    path.display()
                )
            })
    };
    if out.join(study::set::SET_FILE).is_file() {
        let text = read(study::set::SET_FILE)?;
        let m: study::set::SetManifest = serde_json::from_str(&text).with_context(|| {
            format!(
                "{}: not a study set's manifest",
                out.join(study::set::SET_FILE).display()
            )
        })?;
        return set_report(out, &m);
    }
    let text = read(study::MANIFEST_FILE)?;
    let m: study::Manifest = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a study manifest",
            out.join(study::MANIFEST_FILE).display()
        )
    })?;
    report(out, &m)
}

/// Build the report; what it could not read goes to stderr, and an incomplete report
/// exits with 1.
fn report(out: &std::path::Path, m: &study::Manifest) -> anyhow::Result<ExitCode> {
    let r = study::report::build(out, m).map_err(|e| anyhow::anyhow!("report: {e}"))?;
    finish(out, &r.written, &r.problems)
}

/// Every member's report and the set's verdicts against resolution and model.
fn set_report(out: &std::path::Path, m: &study::set::SetManifest) -> anyhow::Result<ExitCode> {
    let (written, problems) =
        study::robust::build(out, m).map_err(|e| anyhow::anyhow!("report: {e}"))?;
    finish(out, &written, &problems)
}

/// Print what was written; problems go to stderr and make the exit code 1.
fn finish(
    out: &std::path::Path,
    written: &[PathBuf],
    problems: &[String],
) -> anyhow::Result<ExitCode> {
    for p in written {
        println!("wrote {}", p.display());
    }
    if problems.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    for p in problems {
        note!("report: {p}");
    }
    note!(
        "error: the report in {} is incomplete ({} problems above)",
        out.display(),
        problems.len()
    );
    Ok(ExitCode::from(1))
}
