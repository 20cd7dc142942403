//! The study's report, built from whatever runs are finished in the study folder
//! (`capflow study --report-only` calls it on runs made elsewhere): per run the u_x
//! animation and, for capsule runs, the relative fields and their animation; the
//! paper's figures under `figures/` (PNG and SVG); and `report.md`, `report.html`
//! (see [`super::html`]) and `report.json` with the findings, each checked, and the
//! table of runs. A run that is missing or was cut
//! short is listed as such; what it lacks makes the findings that need it "not
//! measurable", never an error.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::animate::{self, SnapshotStats};
use super::checks;
use super::data::{RunState, Study};
use super::findings::{Finding, Verdict};
use super::manifest::{Manifest, Role};
use super::render::{self, StudyRanges};
use crate::output::{self, OutputError};

/// Why the report could not be written (a problem with one run is not an error: it
/// is noted in the report).
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A figure or the report itself could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What [`build`] produced.
#[derive(Debug, Clone)]
pub struct ReportOutcome {
    /// Every file written.
    pub written: Vec<PathBuf>,
    /// The findings with their verdicts.
    pub findings: Vec<Finding>,
    /// The colour ranges used throughout.
    pub ranges: StudyRanges,
    /// One line per run that is missing, cut, or could not be processed.
    pub problems: Vec<String>,
}

/// One row of the table of runs.
#[derive(Debug, Clone, Serialize)]
pub struct RunRow {
    /// Run name.
    pub name: String,
    /// Scene file.
    pub scene: String,
    /// Domain height l (nodes), when known.
    pub l: Option<usize>,
    /// Channel width d (nodes), as planned.
    pub d: usize,
    /// Capsule diameter (nodes), as planned (None for a baseline).
    pub capsule_nodes: Option<f64>,
    /// Steps done.
    pub steps: Option<u64>,
    /// t* reached.
    pub t_star: f64,
    /// Wall time, seconds.
    pub wall_s: Option<f64>,
    /// MLUPs.
    pub mlups: Option<f64>,
    /// How it ended.
    pub ended: String,
    /// Relative frames: how many, and where the baseline came from.
    pub relative: String,
}

impl RunRow {
    /// "d / capsule diameter" in nodes, e.g. `20 / 10.0` (`-` for a baseline's capsule).
    pub fn nodes(&self) -> String {
        let d = if self.d == 0 {
            "-".to_string()
        } else {
            self.d.to_string()
        };
        format!(
            "{d} / {}",
            self.capsule_nodes.map_or("-".into(), |n| format!("{n:.1}"))
        )
    }
}

/// `report.json`.
#[derive(Debug, Clone, Serialize)]
struct ReportJson<'a> {
    manifest: &'a Manifest,
    ranges: &'a StudyRanges,
    findings: &'a [Finding],
    runs: &'a [RunRow],
    total_wall_s: f64,
    problems: &'a [String],
    figures: Vec<String>,
}

/// Build everything from the runs in `out` (see the module docs).
pub fn build(out: &Path, manifest: &Manifest) -> Result<ReportOutcome, ReportError> {
    let study = Study::load(out, manifest);
    // what the report shows: paths relative to the repository or the study folder
    let shown = shown_manifest(manifest, out);
    let manifest = &shown;
    let base_idx = study.baseline_indices();
    let ranges = render::fit_ranges(&study.runs, &base_idx);
    let mut written = Vec::new();
    let mut problems = Vec::new();
    let mut snaps: HashMap<String, Vec<SnapshotStats>> = HashMap::new();
    let mut relative_notes: HashMap<String, String> = HashMap::new();
    for (ri, run) in study.runs.iter().enumerate() {
        let name = &run.plan.name;
        match run.state {
            RunState::Missing => problems.push(format!(
                "{name}: missing (no output in {})",
                run.dir.display()
            )),
            RunState::Cut => problems.push(format!(
                "{name}: cut short (no summary.json); using what it wrote up to t* = {:.2}",
                run.t_end()
            )),
            RunState::Finished(_) => {}
        }
        for n in &run.notes {
            problems.push(format!("{name}: {n}"));
        }
        let base = base_idx[ri].map(|b| &study.runs[b]);
        let Some(umax) = render::u_max(run, base) else {
            continue;
        };
        match animate::animate_ux(run, umax, &ranges) {
            Ok(w) => written.extend(w),
            Err(e) => problems.push(format!("{name}: u_x animation: {e}")),
        }
        if run.plan.role != Role::Capsules {
            continue;
        }
        let Some(base) = base else {
            let b = run.plan.baseline.as_deref().unwrap_or("(none named)");
            problems.push(format!(
                "{name}: baseline {b} not in the study; no relative field"
            ));
            relative_notes.insert(name.clone(), format!("no baseline ({b})"));
            continue;
        };
        match animate::animate_relative(run, base, umax, &ranges) {
            Ok(a) => {
                let mut note = if a.sources.is_empty() {
                    "no frames".to_string()
                } else {
                    format!(
                        "{} frames; {}",
                        a.sources.len(),
                        render::source_note(&a.sources)
                    )
                };
                if !a.unpaired.is_empty() {
                    let ts: Vec<String> = a.unpaired.iter().map(|t| format!("{t:.2}")).collect();
                    let _ = write!(note, "; no baseline frame at t* = {}", ts.join(", "));
                }
                relative_notes.insert(name.clone(), note);
                written.extend(a.written);
                snaps.insert(name.clone(), a.snapshots);
            }
            Err(e) => {
                problems.push(format!("{name}: relative field: {e}"));
                relative_notes.insert(name.clone(), format!("failed: {e}"));
            }
        }
    }
    let figures = super::figures::write_all(out, &study, &ranges)?;
    written.extend(figures.iter().cloned());
    let findings = checks::check_all(&study, &snaps);

    let rows: Vec<RunRow> = study
        .runs
        .iter()
        .map(|r| RunRow {
            name: r.plan.name.clone(),
            scene: shown_path(&r.plan.scene, out).display().to_string(),
            l: r.summary
                .as_ref()
                .map(|s| s.ny)
                .filter(|l| *l > 0)
                .or(manifest.l),
            d: r.plan.d,
            capsule_nodes: r.plan.capsule_nodes,
            steps: r.summary.as_ref().map(|s| s.steps),
            t_star: r.t_end(),
            wall_s: r.summary.as_ref().map(|s| s.wall_s),
            mlups: r.summary.as_ref().map(|s| s.mlups),
            ended: match (&r.state, &r.summary) {
                (_, Some(s)) if !s.ending_reason.is_empty() => s.ending_reason.clone(),
                (s, _) => s.describe(),
            },
            relative: relative_notes
                .get(&r.plan.name)
                .cloned()
                .unwrap_or_else(|| "-".into()),
        })
        .collect();
    let total: f64 = rows
        .iter()
        .filter_map(|r| r.wall_s)
        .filter(|w| w.is_finite())
        .sum();
    let fig_names: Vec<String> = figures
        .iter()
        .filter_map(|p| p.strip_prefix(out).ok().map(|p| p.display().to_string()))
        .collect();

    let md = out.join("report.md");
    output::write_bytes_atomic(
        &md,
        markdown(
            manifest, &findings, &rows, total, &problems, &ranges, &fig_names,
        )
        .as_bytes(),
    )?;
    written.push(md);
    let html = out.join("report.html");
    let figs: Vec<(String, String)> = super::figures::FIGURES
        .iter()
        .map(|(f, caption)| (format!("figures/{f}"), caption.to_string()))
        .filter(|(f, _)| out.join(f).is_file())
        .collect();
    let mut anims = Vec::new();
    for r in &study.runs {
        for (file, what) in [
            ("animation_ux.png", "u_x/u_max"),
            ("animation_relative_ux.png", "(u_x − u_x,NoC)/u_max"),
        ] {
            if r.dir.join(file).is_file() {
                anims.push((
                    format!("{}/{file}", r.plan.dir.display()),
                    format!("{}: {what}", r.plan.name),
                ));
            }
        }
    }
    let page = super::html::Page {
        manifest,
        findings: &findings,
        rows: &rows,
        total_s: total,
        problems: &problems,
        ranges: &ranges,
        figures: &figs,
        animations: &anims,
    };
    output::write_bytes_atomic(&html, super::html::page(&page).as_bytes())?;
    written.push(html);
    let json = out.join("report.json");
    output::write_summary(
        &json,
        &ReportJson {
            manifest,
            ranges: &ranges,
            findings: &findings,
            runs: &rows,
            total_wall_s: total,
            problems: &problems,
            figures: fig_names,
        },
    )?;
    written.push(json);
    Ok(ReportOutcome {
        written,
        findings,
        ranges,
        problems,
    })
}

/// `p` as the report shows it: relative to the current folder (the repository a study
/// is run from) when it lies under it, else relative to the study folder `out`, so no
/// report holds a path of the machine it was made on.
pub fn shown_path(p: &Path, out: &Path) -> PathBuf {
    if let Ok(cwd) = std::env::current_dir() {
        if let Ok(rel) = p.strip_prefix(&cwd) {
            return rel.to_path_buf();
        }
    }
    let base = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    let (a, b): (Vec<_>, Vec<_>) = (base.components().collect(), p.components().collect());
    if !p.is_absolute() {
        return p.to_path_buf();
    }
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..a.len() {
        rel.push("..");
    }
    for c in &b[common..] {
        rel.push(c);
    }
    rel
}

/// The manifest with its paths as [`shown_path`] gives them.
fn shown_manifest(m: &Manifest, out: &Path) -> Manifest {
    let mut m = m.clone();
    m.cases = shown_path(&m.cases, out);
    for r in &mut m.runs {
        r.scene = shown_path(&r.scene, out);
    }
    m
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

fn markdown(
    m: &Manifest,
    findings: &[Finding],
    rows: &[RunRow],
    total: f64,
    problems: &[String],
    r: &StudyRanges,
    figures: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Study report: Coclite & Gambaruto (2019), capsules into a reservoir\n"
    );
    let _ = writeln!(
        s,
        "Scenes from `{}`, {}, until t* = {}, frames every {} t*, backend {}; {} runs.\n",
        m.cases.display(),
        m.resolution(),
        m.until,
        opt(m.frame_every),
        m.backend,
        m.runs.len()
    );
    let count = |v: Verdict| findings.iter().filter(|f| f.verdict == v).count();
    let _ = writeln!(
        s,
        "Findings: {} reproduced, {} not reproduced, {} not measurable.\n",
        count(Verdict::Reproduced),
        count(Verdict::NotReproduced),
        count(Verdict::NotMeasurable)
    );
    let _ = writeln!(s, "## Findings\n");
    for f in findings {
        let _ = writeln!(
            s,
            "### {}: {}\n\n> {}\n",
            f.id,
            f.verdict.words(),
            f.statement
        );
        for c in &f.checks {
            match c.pass {
                Some(p) => {
                    let _ = writeln!(
                        s,
                        "- {} — **{}**. {}",
                        c.claim,
                        if p { "agrees" } else { "disagrees" },
                        c.measured
                    );
                }
                None => {
                    let _ = writeln!(s, "- {} — **not measurable**: {}", c.claim, c.reason);
                }
            }
        }
        s.push('\n');
    }
    let _ = writeln!(s, "## Runs\n");
    let _ = writeln!(
        s,
        "| run | scene | l | d / capsule (nodes) | steps | t* | wall (s) | MLUPs | ended | relative field |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} |",
            r.name,
            r.scene,
            opt(r.l),
            r.nodes(),
            opt(r.steps),
            r.t_star,
            r.wall_s.map_or("-".into(), |w| format!("{w:.1}")),
            r.mlups.map_or("-".into(), |w| format!("{w:.1}")),
            r.ended,
            r.relative
        );
    }
    let _ = writeln!(
        s,
        "\nTotal wall time of the runs: {total:.1} s ({:.2} h).\n",
        total / 3600.0
    );
    if !problems.is_empty() {
        let _ = writeln!(s, "## Runs missing, cut or not processed\n");
        for p in problems {
            let _ = writeln!(s, "- {p}");
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "## Colour ranges (every figure, sequence and animation)\n"
    );
    for (name, q) in [
        ("u_x/u_max", r.ux),
        ("u_y/u_max", r.uy),
        ("(p-p0)/(rho u_max^2)", r.pressure),
        ("(u_x-u_x,NoC)/u_max", r.dux),
    ] {
        let _ = writeln!(s, "- {name}: [{}, {}]", q.lo, q.hi);
    }
    let _ = writeln!(s, "\n## Figures\n");
    for f in figures {
        let _ = writeln!(s, "- `{f}`");
    }
    let _ = writeln!(
        s,
        "\nPer run: `runs/NAME/animation_ux.png` (u_x with the capsule outlines); per capsule run also `runs/NAME/animation_relative_ux.png` and `runs/NAME/relative/` (relative_NNNN.vti with `relative_velocity` = u - u_NoC and `velocity_noc`, relative.pvd, relative_ux_NNNN.png)."
    );
    s
}

#[cfg(test)]
mod path_tests {
    use super::*;

    #[test]
    fn shown_paths_are_never_absolute() {
        let cwd = std::env::current_dir().unwrap();
        let under = cwd.join("cases/paper/a.toml");
        assert_eq!(
            shown_path(&under, &cwd.join("out/study")),
            Path::new("cases/paper/a.toml")
        );
        let out = Path::new("/nowhere-else/studies/s1");
        let p = Path::new("/nowhere-else/cases/a.toml");
        if !p.starts_with(&cwd) {
            assert_eq!(shown_path(p, out), Path::new("../../cases/a.toml"));
        }
        assert_eq!(
            shown_path(Path::new("rel/x.toml"), out),
            Path::new("rel/x.toml")
        );
    }
}
