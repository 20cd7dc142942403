//! The set's report: each finding's verdict in every (resolution, variant), an
//! overall verdict that holds only where it holds at every resolution and in every
//! variant (otherwise it says on what it depends), and each measured number beside
//! its value at the other resolutions. Written as `OUT/report.md`, `report.html` and
//! `report.json`; each member's own report stays in its folder.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::findings::{Finding, Verdict, FINDINGS};
use super::html::esc;
use super::set::SetManifest;
use crate::output;

/// A finding's verdict over the whole set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Overall {
    /// Reproduced in every member.
    Reproduced,
    /// Not reproduced in any member.
    NotReproduced,
    /// Measured everywhere, and in some variant the verdict changes with resolution.
    DependsOnResolution,
    /// Measured everywhere, the same at every resolution within each variant, but
    /// not the same in every variant.
    DependsOnModel,
    /// Not measurable in some member: no verdict holds over the set.
    Incomplete,
    /// Not measurable in any member.
    NotMeasurable,
}

impl Overall {
    /// In words.
    pub fn words(self) -> &'static str {
        match self {
            Overall::Reproduced => "reproduced",
            Overall::NotReproduced => "not reproduced",
            Overall::DependsOnResolution => "depends on resolution",
            Overall::DependsOnModel => "depends on the model",
            Overall::Incomplete => "incomplete",
            Overall::NotMeasurable => "not measurable",
        }
    }

    fn class(self) -> &'static str {
        match self {
            Overall::Reproduced => "yes",
            Overall::NotReproduced => "no",
            _ => "na",
        }
    }
}

/// The overall verdict of one finding from its verdicts `cells[resolution][variant]`,
/// with what it depends on in words (`labels` name the resolutions and variants).
pub fn overall(cells: &[Vec<Verdict>], res: &[String], var: &[String]) -> (Overall, String) {
    let all: Vec<Verdict> = cells.iter().flatten().copied().collect();
    let where_ = |pick: &dyn Fn(Verdict) -> bool| -> String {
        let mut w = Vec::new();
        for (r, row) in cells.iter().enumerate() {
            for (v, &c) in row.iter().enumerate() {
                if pick(c) {
                    w.push(cell_name(res, var, r, v));
                }
            }
        }
        w.join("; ")
    };
    if all.iter().all(|&v| v == Verdict::NotMeasurable) {
        return (Overall::NotMeasurable, "in no run of the set".into());
    }
    if all.contains(&Verdict::NotMeasurable) {
        return (
            Overall::Incomplete,
            format!(
                "not measurable at {}",
                where_(&|v| v == Verdict::NotMeasurable)
            ),
        );
    }
    let by_res = (0..var.len()).any(|v| cells.iter().any(|row| row[v] != cells[0][v]));
    let by_model = cells.iter().any(|row| row.iter().any(|&c| c != row[0]));
    let one_res = if cells.len() < 2 {
        " (one resolution: not tested against resolution)"
    } else {
        ""
    };
    match (by_res, by_model) {
        (false, false) => {
            let o = if all[0] == Verdict::Reproduced {
                Overall::Reproduced
            } else {
                Overall::NotReproduced
            };
            (o, format!("in every run of the set{one_res}"))
        }
        (true, _) => (
            Overall::DependsOnResolution,
            format!(
                "reproduced at {}",
                or_none(where_(&|v| v == Verdict::Reproduced))
            ),
        ),
        (false, true) => {
            let yes: Vec<&str> = (0..var.len())
                .filter(|&v| cells[0][v] == Verdict::Reproduced)
                .map(|v| var[v].as_str())
                .collect();
            (
                Overall::DependsOnModel,
                format!("reproduced with {} only{one_res}", yes.join(", ")),
            )
        }
    }
}

fn or_none(s: String) -> String {
    if s.is_empty() {
        "none".into()
    } else {
        s
    }
}

fn cell_name(res: &[String], var: &[String], r: usize, v: usize) -> String {
    if var.len() == 1 {
        res[r].clone()
    } else {
        format!("{} {}", res[r], var[v])
    }
}

/// One measured number across the resolutions, within one variant.
#[derive(Debug, Clone, Serialize)]
pub struct NumberRow {
    /// Finding id.
    pub finding: String,
    /// The check's claim.
    pub check: String,
    /// The number's name.
    pub name: String,
    /// The variant.
    pub variant: String,
    /// The value at each resolution (None where the check was not made).
    pub values: Vec<Option<f64>>,
}

impl NumberRow {
    /// Last minus first resolution's value, and that relative to the first.
    pub fn change(&self) -> Option<(f64, Option<f64>)> {
        let (a, b) = (
            self.values.first()?.as_ref()?,
            self.values.last()?.as_ref()?,
        );
        let rel = (a.abs() > 1e-12).then(|| (b - a) / a.abs());
        Some((b - a, rel))
    }
}

/// One finding over the set.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Finding id.
    pub id: String,
    /// The verdicts, `[resolution][variant]`.
    pub cells: Vec<Vec<Verdict>>,
    /// The overall verdict.
    pub overall: Overall,
    /// What it depends on, or where it holds.
    pub detail: String,
}

/// `report.json` of the set.
#[derive(Debug, Clone, Serialize)]
struct SetJson<'a> {
    set: &'a SetManifest,
    findings: &'a [Row],
    numbers: &'a [NumberRow],
    problems: &'a [String],
}

/// The rows of the robustness table and the numbers, from each member's findings
/// (`findings[member]`, members in the manifest's order).
pub fn tables(set: &SetManifest, findings: &[Vec<Finding>]) -> (Vec<Row>, Vec<NumberRow>) {
    let (nr, nv) = (set.resolutions.len(), set.variants.len());
    let res: Vec<String> = set.resolutions.iter().map(|r| r.words()).collect();
    let get = |r: usize, v: usize, id: &str| findings[r * nv + v].iter().find(|f| f.id == id);
    let mut rows = Vec::new();
    let mut numbers = Vec::new();
    for (id, _) in FINDINGS {
        let cells: Vec<Vec<Verdict>> = (0..nr)
            .map(|r| {
                (0..nv)
                    .map(|v| get(r, v, id).map_or(Verdict::NotMeasurable, |f| f.verdict))
                    .collect()
            })
            .collect();
        let (overall, detail) = overall(&cells, &res, &set.variants);
        rows.push(Row {
            id: id.to_string(),
            cells,
            overall,
            detail,
        });
        for (v, variant) in set.variants.iter().enumerate() {
            // every (claim, number) any resolution measured, in first-seen order
            let mut keys: Vec<(String, String)> = Vec::new();
            for r in 0..nr {
                for c in get(r, v, id).map_or(&[][..], |f| &f.checks) {
                    for (n, _) in &c.numbers {
                        let k = (c.claim.clone(), n.clone());
                        if !keys.contains(&k) {
                            keys.push(k);
                        }
                    }
                }
            }
            for (claim, name) in keys {
                let values = (0..nr)
                    .map(|r| {
                        get(r, v, id)?
                            .checks
                            .iter()
                            .filter(|c| c.claim == claim)
                            .find_map(|c| c.numbers.iter().find(|(n, _)| *n == name))
                            .map(|(_, x)| *x)
                    })
                    .collect();
                numbers.push(NumberRow {
                    finding: id.to_string(),
                    check: claim,
                    name,
                    variant: variant.clone(),
                    values,
                });
            }
        }
    }
    (rows, numbers)
}

fn verdict_short(v: Verdict) -> &'static str {
    match v {
        Verdict::Reproduced => "reproduced",
        Verdict::NotReproduced => "not reproduced",
        Verdict::NotMeasurable => "not measurable",
    }
}

/// Four decimals, or four significant digits in exponent form below 0.01 (the
/// stretch is 1e-7 to 1e-3).
fn sig(x: f64, sign: bool) -> String {
    match (x != 0.0 && x.abs() < 1e-2, sign) {
        (true, true) => format!("{x:+.3e}"),
        (true, false) => format!("{x:.3e}"),
        (false, true) => format!("{x:+.4}"),
        (false, false) => format!("{x:.4}"),
    }
}

fn num(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| sig(x, false))
}

fn change_text(r: &NumberRow) -> String {
    match r.change() {
        None => "-".into(),
        Some((d, Some(rel))) => format!("{} ({:+.1} %)", sig(d, true), rel * 100.0),
        Some((d, None)) => sig(d, true),
    }
}

/// Column headers: one per (resolution, variant).
fn columns(set: &SetManifest) -> Vec<String> {
    let mut c = Vec::new();
    for r in &set.resolutions {
        for v in &set.variants {
            c.push(if set.variants.len() == 1 {
                r.words()
            } else {
                format!("{}, {v}", r.words())
            });
        }
    }
    c
}

fn intro(set: &SetManifest, out: &Path) -> String {
    let res: Vec<String> = set.resolutions.iter().map(|r| r.words()).collect();
    let mut s = format!(
        "Scenes from `{}` at {} (nodes), variants {}",
        super::report::shown_path(&set.cases, out).display(),
        res.join(" and "),
        set.variants.join(" and ")
    );
    if !set.sets.is_empty() {
        let _ = write!(s, "; set in every scene: {}", set.sets.join(", "));
    }
    s.push('.');
    s
}

fn markdown(
    out: &Path,
    set: &SetManifest,
    rows: &[Row],
    numbers: &[NumberRow],
    problems: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Study report: Coclite & Gambaruto (2019), verdicts against resolution and model\n"
    );
    let _ = writeln!(s, "{}\n", intro(set, out));
    let _ = writeln!(
        s,
        "A finding's overall verdict is \"reproduced\" or \"not reproduced\" only where that verdict holds at every resolution and in every variant; otherwise it depends on resolution (the verdict changes with resolution in some variant), on the model (the same at every resolution, not in every variant), or it is incomplete (not measurable somewhere).\n"
    );
    let cols = columns(set);
    let _ = writeln!(s, "## Verdicts\n");
    let _ = writeln!(s, "| finding | {} | overall |", cols.join(" | "));
    let _ = writeln!(s, "|---|{}---|", "---|".repeat(cols.len()));
    for r in rows {
        let cells: Vec<&str> = r
            .cells
            .iter()
            .flatten()
            .map(|&v| verdict_short(v))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | **{}**: {} |",
            r.id,
            cells.join(" | "),
            r.overall.words(),
            r.detail
        );
    }
    let _ = writeln!(
        s,
        "\nEach member's report, with every check and its numbers:\n"
    );
    for m in &set.members {
        let _ = writeln!(
            s,
            "- {}, {}: [`{}/report.md`]({}/report.md)",
            m.resolution.words(),
            m.variant,
            m.dir.display(),
            m.dir.display()
        );
    }
    let res: Vec<String> = set.resolutions.iter().map(|r| r.words()).collect();
    let _ = writeln!(s, "\n## Measured numbers between resolutions\n");
    let _ = writeln!(
        s,
        "| finding | check | number | variant | {} | change |",
        res.join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|---|{}---|", "---|".repeat(res.len()));
    for n in numbers {
        let vals: Vec<String> = n.values.iter().map(|&v| num(v)).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            n.finding,
            n.check.replace('|', "/"),
            n.name,
            n.variant,
            vals.join(" | "),
            change_text(n)
        );
    }
    if !problems.is_empty() {
        let _ = writeln!(s, "\n## Runs missing, cut or not processed\n");
        for p in problems {
            let _ = writeln!(s, "- {p}");
        }
    }
    s
}

fn html(
    out: &Path,
    set: &SetManifest,
    rows: &[Row],
    numbers: &[NumberRow],
    problems: &[String],
) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"/><title>capflow study: verdicts against resolution and model</title><style>{}</style></head><body>",
        super::html::STYLE
    );
    let _ = write!(
        s,
        "<h1>Coclite &amp; Gambaruto (2019): verdicts against resolution and model</h1><p>{}</p>",
        esc(&intro(set, out))
    );
    let _ = write!(s, "<h2>Verdicts</h2><table><tr><th>finding</th>");
    for c in columns(set) {
        let _ = write!(s, "<th>{}</th>", esc(&c));
    }
    let _ = write!(s, "<th>overall</th></tr>");
    for r in rows {
        let _ = write!(s, "<tr><td>{}</td>", esc(&r.id));
        for (k, &v) in r.cells.iter().flatten().enumerate() {
            let m = &set.members[k];
            let _ = write!(
                s,
                "<td class=\"{}\"><a href=\"{}/report.html#finding-{}\">{}</a></td>",
                super::html::class(v),
                super::html::href(&m.dir.display().to_string()),
                esc(&r.id),
                verdict_short(v)
            );
        }
        let _ = write!(
            s,
            "<td class=\"{}\"><b>{}</b>: {}</td></tr>",
            r.overall.class(),
            r.overall.words(),
            esc(&r.detail)
        );
    }
    let _ = write!(s, "</table><h2>Measured numbers between resolutions</h2><table><tr><th>finding</th><th>check</th><th>number</th><th>variant</th>");
    for r in &set.resolutions {
        let _ = write!(s, "<th>{}</th>", esc(&r.words()));
    }
    let _ = write!(s, "<th>change</th></tr>");
    for n in numbers {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
            esc(&n.finding),
            esc(&n.check),
            esc(&n.name),
            esc(&n.variant)
        );
        for v in &n.values {
            let _ = write!(s, "<td>{}</td>", num(*v));
        }
        let _ = write!(s, "<td>{}</td></tr>", esc(&change_text(n)));
    }
    let _ = write!(s, "</table>");
    if !problems.is_empty() {
        let _ = write!(s, "<h2>Runs missing, cut or not processed</h2><ul>");
        for p in problems {
            let _ = write!(s, "<li>{}</li>", esc(p));
        }
        let _ = write!(s, "</ul>");
    }
    s.push_str("</body></html>\n");
    s
}

/// Build every member's report and the set's (see the module docs); returns the
/// files written and the problems (prefixed with the member).
pub fn build(
    out: &Path,
    set: &SetManifest,
) -> Result<(Vec<std::path::PathBuf>, Vec<String>), super::report::ReportError> {
    let mut written = Vec::new();
    let mut problems = Vec::new();
    let mut findings = Vec::new();
    for m in &set.members {
        let dir = out.join(&m.dir);
        let path = dir.join(super::MANIFEST_FILE);
        let manifest: Option<super::Manifest> =
            output::limited::read_text_limited(&path, output::limited::JSON_BYTES)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
        let Some(manifest) = manifest else {
            problems.push(format!(
                "{}: no readable {}",
                m.dir.display(),
                path.display()
            ));
            findings.push(Vec::new());
            continue;
        };
        let r = super::report::build(&dir, &manifest)?;
        written.extend(r.written);
        problems.extend(
            r.problems
                .iter()
                .map(|p| format!("{}: {p}", m.dir.display())),
        );
        findings.push(r.findings);
    }
    let (rows, numbers) = tables(set, &findings);
    // what the report shows: the scenes' folder relative to the repository or `out`
    let mut shown = set.clone();
    shown.cases = super::report::shown_path(&set.cases, out);
    let set = &shown;
    let md = out.join("report.md");
    output::write_bytes_atomic(
        &md,
        markdown(out, set, &rows, &numbers, &problems).as_bytes(),
    )?;
    let page = out.join("report.html");
    output::write_bytes_atomic(&page, html(out, set, &rows, &numbers, &problems).as_bytes())?;
    let json = out.join("report.json");
    output::write_summary(
        &json,
        &SetJson {
            set,
            findings: &rows,
            numbers: &numbers,
            problems: &problems,
        },
    )?;
    written.extend([md, page, json]);
    Ok((written, problems))
}

#[cfg(test)]
mod tests {
    use super::*;
    use Verdict::{NotMeasurable as M, NotReproduced as N, Reproduced as R};

    fn labels() -> (Vec<String>, Vec<String>) {
        (
            vec!["d = 12".into(), "d = 20".into()],
            vec!["jump".into(), "outside".into()],
        )
    }

    #[test]
    fn overall_holds_only_where_every_member_agrees() {
        let (res, var) = labels();
        let o = |cells: [[Verdict; 2]; 2]| {
            let c: Vec<Vec<Verdict>> = cells.iter().map(|r| r.to_vec()).collect();
            overall(&c, &res, &var)
        };
        assert_eq!(o([[R, R], [R, R]]).0, Overall::Reproduced);
        assert_eq!(o([[N, N], [N, N]]).0, Overall::NotReproduced);
        // the same in each variant at both resolutions, not in both variants
        let (v, why) = o([[R, N], [R, N]]);
        assert_eq!(v, Overall::DependsOnModel);
        assert!(why.contains("jump") && !why.contains("outside"), "{why}");
        // changes with resolution in one variant
        let (v, why) = o([[N, N], [R, N]]);
        assert_eq!(v, Overall::DependsOnResolution);
        assert_eq!(why, "reproduced at d = 20 jump");
        assert_eq!(o([[R, N], [N, R]]).0, Overall::DependsOnResolution);
        let (v, why) = o([[R, R], [M, R]]);
        assert_eq!(v, Overall::Incomplete);
        assert_eq!(why, "not measurable at d = 20 jump");
        assert_eq!(o([[M, M], [M, M]]).0, Overall::NotMeasurable);
    }

    #[test]
    fn one_resolution_says_it_was_not_tested_against_resolution() {
        let (v, why) = overall(&[vec![R]], &["d = 20".into()], &["default".into()]);
        assert_eq!(v, Overall::Reproduced);
        assert!(why.contains("not tested against resolution"), "{why}");
    }

    #[test]
    fn numbers_line_up_by_check_and_name_across_resolutions() {
        use super::super::findings::Check;
        use super::super::set::{Member, Resolution};
        let set = SetManifest {
            cases: "cases".into(),
            sets: vec![],
            varies: vec![],
            resolutions: vec![Resolution::D(12), Resolution::D(20)],
            variants: vec!["default".into()],
            members: [12, 20]
                .iter()
                .map(|&d| Member {
                    dir: format!("d{d}/default").into(),
                    resolution: Resolution::D(d),
                    variant: "default".into(),
                    assignments: vec![],
                })
                .collect(),
        };
        let f = |x: f64, pass: bool| {
            vec![Finding::new(
                "stretch",
                "",
                vec![
                    Check::unmeasurable("a", "short"),
                    Check::made("b", "", vec![("s".into(), x)], pass),
                ],
            )]
        };
        let (rows, numbers) = tables(&set, &[f(2.0, false), f(2.5, false)]);
        let stretch = rows.iter().find(|r| r.id == "stretch").unwrap();
        assert_eq!(stretch.overall, Overall::NotReproduced);
        assert_eq!(
            rows.iter()
                .filter(|r| r.overall == Overall::NotMeasurable)
                .count(),
            7
        );
        assert_eq!(numbers.len(), 1);
        assert_eq!(numbers[0].values, [Some(2.0), Some(2.5)]);
        let (d, rel) = numbers[0].change().unwrap();
        assert!((d - 0.5).abs() < 1e-12 && (rel.unwrap() - 0.25).abs() < 1e-12);
        let md = markdown(Path::new("out"), &set, &rows, &numbers, &[]);
        assert!(
            md.contains("| stretch | not reproduced | not reproduced | **not reproduced**"),
            "{md}"
        );
        assert!(md.contains("+0.5000 (+25.0 %)"), "{md}");
        assert_eq!(sig(-2.5e-7, true), "-2.500e-7");
    }
}
