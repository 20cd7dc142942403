//! `report.html`: the study's report for a browser. The verdict table comes first
//! (one row per finding, the verdict cell coloured and linking to the finding's
//! checks and numbers further down), then the findings, the figures inline (PNG,
//! each linking to its SVG) with the paper's captions, the animations inline (the
//! runs' APNG files), and the table of runs. Every link is relative and the style
//! sheet is inline, so the study folder can be copied or served as it is.

use std::fmt::Write as _;
use std::path::Path;

use super::findings::{Finding, Verdict};
use super::manifest::Manifest;
use super::render::StudyRanges;
use super::report::RunRow;

/// What the page shows besides the findings and runs.
pub struct Page<'a> {
    /// The study's manifest.
    pub manifest: &'a Manifest,
    /// The findings.
    pub findings: &'a [Finding],
    /// The table of runs.
    pub rows: &'a [RunRow],
    /// Total wall time of the runs, seconds.
    pub total_s: f64,
    /// Runs missing, cut or not processed.
    pub problems: &'a [String],
    /// The colour ranges.
    pub ranges: &'a StudyRanges,
    /// Figures present: (path relative to the study folder, caption).
    pub figures: &'a [(String, String)],
    /// Animations present: (path relative to the study folder, what it shows).
    pub animations: &'a [(String, String)],
}

/// HTML-escape `s`.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A relative path as a URL: `/` separators, each part percent-escaped where needed.
pub(crate) fn href(path: &str) -> String {
    path.split(['/', '\\'])
        .map(|part| {
            part.bytes()
                .map(|b| match b {
                    b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                        (b as char).to_string()
                    }
                    b => format!("%{b:02X}"),
                })
                .collect::<String>()
        })
        .collect::<Vec<_>>()
        .join("/")
}

pub(crate) fn class(v: Verdict) -> &'static str {
    match v {
        Verdict::Reproduced => "yes",
        Verdict::NotReproduced => "no",
        Verdict::NotMeasurable => "na",
    }
}

pub(crate) const STYLE: &str = "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;max-width:1400px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.45}\
table{border-collapse:collapse;margin:0.8em 0}th,td{border:1px solid #bbb;padding:0.3em 0.6em;text-align:left;vertical-align:top}\
th{background:#eee}td.yes{background:#c8e6c9}td.no{background:#ffcdd2}td.na{background:#ececec}\
td a{color:inherit}figure{margin:1.5em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:0.95em;margin-top:0.3em}.anims{display:flex;flex-wrap:wrap;gap:1em}\
.anims figure{margin:0;max-width:680px}.muted{color:#666}";

/// The page (see the module docs).
pub fn page(p: &Page) -> String {
    let mut s = String::new();
    let m = p.manifest;
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>Study report</title><style>{STYLE}</style></head><body>\n\
         <h1>Study report: Coclite &amp; Gambaruto (2019), capsules into a reservoir</h1>\n\
         <p>Scenes from <code>{}</code>, {}, until t* = {}, frames every {} t*, backend {}; {} runs. \
         Also as <a href=\"report.md\">report.md</a> and <a href=\"report.json\">report.json</a>.</p>\n",
        esc(&m.cases.display().to_string()),
        esc(&m.resolution()),
        m.until,
        m.frame_every.map_or("-".into(), |f| f.to_string()),
        esc(&m.backend.to_string()),
        m.runs.len()
    );
    verdicts(&mut s, p.findings);
    findings(&mut s, p.findings);
    let _ = writeln!(s, "<h2 id=\"figures\">Figures</h2>");
    for (path, caption) in p.figures {
        let svg = Path::new(path).with_extension("svg");
        let _ = writeln!(
            s,
            "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{} <a href=\"{}\">SVG</a></figcaption></figure>",
            href(path),
            esc(caption),
            esc(caption),
            href(&svg.display().to_string())
        );
    }
    if !p.animations.is_empty() {
        let _ = writeln!(
            s,
            "<h2 id=\"animations\">Animations</h2>\n<div class=\"anims\">"
        );
        for (path, what) in p.animations {
            let _ = writeln!(
                s,
                "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                href(path),
                esc(what),
                esc(what)
            );
        }
        let _ = writeln!(s, "</div>");
    }
    runs(&mut s, p);
    let _ = writeln!(s, "</body></html>");
    s
}

fn verdicts(s: &mut String, findings: &[Finding]) {
    let count = |v: Verdict| findings.iter().filter(|f| f.verdict == v).count();
    let _ = writeln!(
        s,
        "<h2 id=\"verdicts\">Verdicts</h2>\n<p>{} reproduced, {} not reproduced, {} not measurable.</p>\n\
         <table id=\"verdict-table\"><thead><tr><th>finding</th><th>the paper says</th><th>verdict</th><th>checks agreeing</th></tr></thead><tbody>",
        count(Verdict::Reproduced),
        count(Verdict::NotReproduced),
        count(Verdict::NotMeasurable)
    );
    for f in findings {
        let made = f.checks.iter().filter(|c| c.pass.is_some()).count();
        let agree = f.checks.iter().filter(|c| c.pass == Some(true)).count();
        let _ = writeln!(
            s,
            "<tr><td><a href=\"#finding-{id}\">{id}</a></td><td>{}</td>\
             <td class=\"{}\"><a href=\"#finding-{id}\">{}</a></td><td>{agree} of {made} made ({} in all)</td></tr>",
            esc(f.statement),
            class(f.verdict),
            esc(f.verdict.words()),
            f.checks.len(),
            id = esc(f.id),
        );
    }
    let _ = writeln!(s, "</tbody></table>");
}

fn findings(s: &mut String, findings: &[Finding]) {
    let _ = writeln!(s, "<h2 id=\"findings\">Findings</h2>");
    for f in findings {
        let _ = writeln!(
            s,
            "<h3 id=\"finding-{id}\">{id}: {}</h3>\n<blockquote>{}</blockquote>\n\
             <table><thead><tr><th>claim</th><th>result</th><th>measured</th><th>numbers</th></tr></thead><tbody>",
            esc(f.verdict.words()),
            esc(f.statement),
            id = esc(f.id)
        );
        for c in &f.checks {
            let (cls, word, text) = match c.pass {
                Some(true) => ("yes", "agrees", &c.measured),
                Some(false) => ("no", "disagrees", &c.measured),
                None => ("na", "not measurable", &c.reason),
            };
            let numbers: Vec<String> = c
                .numbers
                .iter()
                .map(|(k, v)| format!("{} = {}", esc(k), crate::output::axis::format_value(*v)))
                .collect();
            let _ = writeln!(
                s,
                "<tr><td>{}</td><td class=\"{cls}\">{word}</td><td>{}</td><td>{}</td></tr>",
                esc(&c.claim),
                esc(text),
                numbers.join("<br>")
            );
        }
        let _ = writeln!(s, "</tbody></table>");
    }
}

fn runs(s: &mut String, p: &Page) {
    let _ = writeln!(
        s,
        "<h2 id=\"runs\">Runs</h2>\n<table id=\"run-table\"><thead><tr><th>run</th><th>scene</th><th>l</th>\
         <th>d / capsule (nodes)</th><th>steps</th><th>t*</th><th>wall (s)</th><th>MLUPs</th><th>ended</th><th>relative field</th></tr></thead><tbody>"
    );
    let opt = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
    for r in p.rows {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&r.name),
            esc(&r.scene),
            r.l.map_or("-".into(), |l| l.to_string()),
            r.nodes(),
            r.steps.map_or("-".into(), |l| l.to_string()),
            r.t_star,
            opt(r.wall_s),
            opt(r.mlups),
            esc(&r.ended),
            esc(&r.relative)
        );
    }
    let _ = writeln!(
        s,
        "</tbody></table>\n<p>Total wall time of the runs: {:.1} s ({:.2} h).</p>",
        p.total_s,
        p.total_s / 3600.0
    );
    if !p.problems.is_empty() {
        let _ = writeln!(s, "<h3>Runs missing, cut or not processed</h3><ul>");
        for q in p.problems {
            let _ = writeln!(s, "<li>{}</li>", esc(q));
        }
        let _ = writeln!(s, "</ul>");
    }
    let r = p.ranges;
    let _ = writeln!(
        s,
        "<h3>Colour ranges (every figure, sequence and animation)</h3><ul class=\"muted\">"
    );
    for (name, q) in [
        ("u_x/u_max", r.ux),
        ("u_y/u_max", r.uy),
        ("(p-p0)/(rho u_max^2)", r.pressure),
        ("(u_x-u_x,NoC)/u_max", r.dux),
    ] {
        let _ = writeln!(s, "<li>{}: [{}, {}]</li>", esc(name), q.lo, q.hi);
    }
    let _ = writeln!(s, "</ul>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_become_relative_urls_and_text_is_escaped() {
        assert_eq!(href("runs/a b/x.png"), "runs/a%20b/x.png");
        assert_eq!(href("figures\\f.png"), "figures/f.png");
        assert_eq!(esc("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }
}
