//! A mini-study through the binary: two geometries (l/d = 2.5 and 5), one and three
//! capsules, l = 30, to t* = 1 (one run to t* = 3): plan, run with 2 jobs, kill and
//! rerun (finished runs skipped, the cut ones resumed from their checkpoints),
//! report-only, its SVGs parsed and report.html opened in headless Chromium (every
//! image loaded, a verdict row per finding, a screenshot kept in target/tmp/); and
//! the emitted job file run with GNU parallel, whose runs the study then recognises
//! as its own.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
#[cfg(unix)]
use std::time::{Duration, Instant};

#[path = "support/cli.rs"]
mod cli;

fn capflow() -> Command {
    cli::bin()
}

fn run(args: &[&str]) -> Output {
    capflow().args(args).output().expect("run capflow")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capflow-mini-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Four capsule scenes, no baseline scene (the study writes the baselines).
fn cases(dir: &Path) {
    for ld in ["2.5", "5.0"] {
        for (n, count) in [("one", 1), ("three", 3)] {
            let until = if ld == "2.5" && n == "three" {
                3.0
            } else {
                1.0
            };
            let s = format!(
                "name = \"mini l/d = {ld}, {n}\"\n[geometry]\ntype = \"expansion\"\nl = 30\n\
                 l_over_d = {ld}\nlc_over_d = 6.16\n[flow]\nre = 0.1\n[capsules]\nca = 1e-3\n\
                 [[capsules.list]]\nr_over_d = 0.5\ncenter = [0.5, 0.0]\ncount = {count}\n\
                 [run]\nuntil = {until}\nframes_at = [0.0, 0.5, 1.0]\n"
            );
            std::fs::write(dir.join(format!("ld{ld}_rd0.50_{n}.toml")), s).unwrap();
        }
    }
}

const RUNS: [&str; 6] = [
    "baseline_ld2.5",
    "baseline_ld5.0",
    "ld2.5_rd0.50_one",
    "ld2.5_rd0.50_three",
    "ld5.0_rd0.50_one",
    "ld5.0_rd0.50_three",
];

/// Runs with a summary whose ending is not `interrupted`.
fn finished(out: &Path) -> Vec<&'static str> {
    RUNS.iter()
        .copied()
        .filter(|r| {
            std::fs::read_to_string(out.join("runs").join(r).join("summary.json"))
                .is_ok_and(|t| !t.contains("\"ending\": \"interrupted\""))
        })
        .collect()
}

#[cfg(unix)] // used by plan_run_kill_rerun_report only
fn ending(out: &Path, run: &str) -> String {
    let t = std::fs::read_to_string(out.join("runs").join(run).join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&t).unwrap();
    v["ending"].as_str().unwrap().to_string()
}

#[test]
#[cfg(unix)] // a process group and SIGINT
fn plan_run_kill_rerun_report() {
    let dir = tmp("cases");
    cases(&dir);
    let out = tmp("out");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());

    let p = run(&["study", d, "--out", o, "--jobs", "2", "--plan"]);
    let t = text(&p);
    assert!(p.status.success(), "{t}");
    assert!(t.contains("6 runs (2 baselines, 4 capsule runs)"), "{t}");
    for r in RUNS {
        assert!(t.contains(r), "plan lacks {r}:\n{t}");
    }
    assert!(t.contains("total:"), "{t}");
    assert!(out.join("study.json").is_file());
    assert!(finished(&out).is_empty(), "--plan ran something");

    // Run with 2 jobs in a process group of its own, interrupt it once the first run
    // has finished, then run again.
    let mut child = {
        use std::os::unix::process::CommandExt;
        capflow()
            .args(["study", d, "--out", o, "--jobs", "2", "--no-probe"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap()
    };
    let t0 = Instant::now();
    while finished(&out).is_empty() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-s", "INT", "--", &format!("-{}", child.id())])
        .status()
        .unwrap();
    assert!(status.success());
    // The study forwards the stop to its jobs, which checkpoint; it exits with 4.
    let code = child.wait().unwrap().code();
    let before = finished(&out);
    assert!(
        !before.is_empty() && before.len() < RUNS.len(),
        "{before:?}"
    );
    assert_eq!(code, Some(4), "exit code of the interrupted study");
    let cut: Vec<&str> = RUNS
        .iter()
        .copied()
        .filter(|r| {
            out.join("runs")
                .join(r)
                .join("checkpoint.capflow")
                .is_file()
        })
        .collect();
    assert!(!cut.is_empty(), "no run was cut with a checkpoint");

    let r = run(&["study", d, "--out", o, "--jobs", "2", "--no-probe"]);
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    for b in &before {
        assert!(
            t.contains(&format!("{b}: finished already")),
            "{b} not skipped:\n{t}"
        );
    }
    for r in &cut {
        assert!(
            t.contains(&format!("{r}: resuming")),
            "{r} not resumed:\n{t}"
        );
    }
    for r in RUNS
        .iter()
        .filter(|r| !before.contains(r) && !cut.contains(r))
    {
        assert!(t.contains(&format!("{r}: started")), "{r} not run:\n{t}");
    }
    assert_eq!(finished(&out), RUNS);
    for r in RUNS {
        assert_eq!(ending(&out, r), "end_time", "{r}");
    }

    let rep = run(&["study", "--report-only", "--out", o]);
    assert!(rep.status.success(), "{}", text(&rep));
    // every paper figure written and decodable, every finding listed
    for f in [
        "fig2_flow_patterns.png",
        "fig3_one_capsule_fields.png",
        "fig4_one_capsule_traces.png",
        "fig5_three_capsule_fields.png",
        "fig6_three_capsule_traces.png",
        "figA1_flow_patterns_ld1.png",
        "figA2_three_capsules_ld1.png",
    ] {
        let p = out.join("figures").join(f);
        let (w, h, _) = capflow::output::apng::decode_apng(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(w > 200 && h > 100, "{f}: {w} x {h}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    for (id, _) in capflow::study::findings::FINDINGS {
        assert!(
            md.contains(&format!("### {id}:")),
            "{id} missing from report.md"
        );
    }
    // 7 figures and the capsules.svg of 4 capsule runs
    assert_eq!(svgs_parse(&out), 11);
    report_opens_in_a_browser(&out);
}

#[test]
fn emitted_jobs_run_with_gnu_parallel_are_the_studys_runs() {
    let have = Command::new("parallel")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "GNU parallel is missing (CI installs the Debian package `parallel`)"
        );
        eprintln!("skipped: GNU parallel is not installed");
        return;
    }
    let dir = tmp("pcases");
    cases(&dir);
    let out = tmp("pout");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    let jobs = out.join("jobs.txt");
    let slurm = out.join("study.slurm");
    let e = run(&[
        "study",
        d,
        "--out",
        o,
        "--jobs",
        "2",
        "--emit-jobs",
        jobs.to_str().unwrap(),
        "--emit-slurm",
        slurm.to_str().unwrap(),
    ]);
    assert!(e.status.success(), "{}", text(&e));
    let lines = std::fs::read_to_string(&jobs).unwrap();
    let cmds: Vec<&str> = lines.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(cmds.len(), 6, "{lines}");
    assert!(
        cmds[..2].iter().all(|l| l.contains("/baseline_ld")),
        "{lines}"
    );
    assert!(
        cmds[2..].iter().all(|l| l.contains("# needs baseline_ld")),
        "{lines}"
    );
    let bash_ok = Command::new("bash")
        .args(["-n", slurm.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(bash_ok.success(), "the Slurm script is not valid bash");

    let par = Command::new("parallel")
        .args(["-j", "2"])
        .stdin(std::fs::File::open(&jobs).unwrap())
        .output()
        .unwrap();
    assert!(par.status.success(), "{}", text(&par));
    assert_eq!(finished(&out), RUNS);
    // The study sees them as its own finished runs (same commands, same scene hashes).
    let r = run(&["study", d, "--out", o, "--jobs", "2", "--no-probe"]);
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    assert_eq!(t.matches("finished already").count(), 6, "{t}");
    let rep = run(&["study", "--report-only", "--out", o]);
    assert!(rep.status.success(), "{}", text(&rep));
}

/// A study never replaces a finished run of another scene: the second call with
/// another `--l` is refused naming the run and what changed, with every file as it
/// was; `--force` reruns it.
#[test]
fn a_finished_run_of_another_scene_is_refused_until_forced() {
    let dir = tmp("ocases");
    std::fs::write(
        dir.join("ld2.5_rd0.50_one.toml"),
        "[geometry]\ntype = \"expansion\"\nl = 30\nl_over_d = 2.5\n[flow]\nre = 0.1\n[capsules]\nca = 1e-3\n\
         [[capsules.list]]\nr_over_d = 0.5\ncenter = [0.5, 0.0]\n[run]\nuntil = 0.05\nframes_at = [0.0]\n",
    )
    .unwrap();
    let out = tmp("oout");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    let args = |l: &'static str| {
        [
            "study",
            d,
            "--out",
            o,
            "--no-probe",
            "--frame-every",
            "0",
            "--l",
            l,
        ]
    };
    let first = run(&args("30"));
    assert!(first.status.success(), "{}", text(&first));
    let summary = out.join("runs/ld2.5_rd0.50_one/summary.json");
    let before: Vec<(PathBuf, Vec<u8>, std::time::SystemTime)> = walk(&out);
    let second = run(&args("32"));
    let t = text(&second);
    assert_eq!(second.status.code(), Some(1), "{t}");
    for w in [
        "runs/ld2.5_rd0.50_one",
        "finished (end_time)",
        "geometry.l: 30 -> 32",
        "--force",
    ] {
        assert!(t.contains(w), "lacks `{w}`:\n{t}");
    }
    assert!(walk(&out) == before, "the refused study changed its folder");
    let forced = run(&[&args("32")[..], &["--force"]].concat());
    assert!(forced.status.success(), "{}", text(&forced));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["scene"]["geometry"]["l"], 32, "{s}");
}

fn walk(dir: &Path) -> Vec<(PathBuf, Vec<u8>, std::time::SystemTime)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let m = e.metadata().unwrap();
            if m.is_dir() {
                stack.push(p.clone());
            }
            let bytes = if m.is_file() {
                std::fs::read(&p).unwrap()
            } else {
                Vec::new()
            };
            out.push((p, bytes, m.modified().unwrap()));
        }
    }
    out.sort();
    out
}

/// `--d` gives every l/d the height whose channel is d nodes wide, and `--set` changes
/// every scene (the runs' summaries record both); the plan prints d, the capsule's
/// diameter in nodes and the predicted injection.
#[test]
fn d_and_set_apply_to_every_run() {
    let dir = tmp("dcases");
    cases(&dir);
    let out = tmp("dout");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    let only = ["--only", "*_one"];
    let r = run(&[
        &[
            "study",
            d,
            "--out",
            o,
            "--no-probe",
            "--frame-every",
            "0",
            "--d",
            "8",
        ][..],
        &["--set", "capsules.ca=1e-2", "--until", "0.1", "--jobs", "2"],
        &only,
    ]
    .concat());
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    assert!(t.contains("inj t*") && t.contains("caps"), "{t}");
    for (run, l) in [
        ("ld2.5_rd0.50_one", 20),
        ("ld5.0_rd0.50_one", 40),
        ("baseline_ld5.0", 40),
    ] {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("runs").join(run).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["scene"]["geometry"]["l"], l, "{run}: {s}");
        if run.ends_with("_one") {
            assert_eq!(s["scene"]["capsules"]["ca"], 1e-2, "{run}");
        }
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(m["d"], 8);
    assert_eq!(m["sets"][0], "capsules.ca=0.01");
    assert!(
        m["runs"].as_array().unwrap().iter().all(|r| r["d"] == 8),
        "{m}"
    );
}

/// Every SVG under `dir/figures` and `dir/runs/*/` parses as XML with an `<svg>` root.
#[cfg(unix)] // used by plan_run_kill_rerun_report only
fn svgs_parse(dir: &Path) -> usize {
    let mut files: Vec<PathBuf> = Vec::new();
    let mut look = |d: &Path| {
        for e in std::fs::read_dir(d).into_iter().flatten().flatten() {
            if e.path().extension().is_some_and(|x| x == "svg") {
                files.push(e.path());
            }
        }
    };
    look(&dir.join("figures"));
    for e in std::fs::read_dir(dir.join("runs")).unwrap().flatten() {
        look(&e.path());
    }
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{}: not XML: {e}", f.display()));
        assert_eq!(
            doc.root_element().tag_name().name(),
            "svg",
            "{}",
            f.display()
        );
    }
    files.len()
}

/// The Chromium binary, or None (then the browser test is skipped, except in CI).
#[cfg(unix)] // used by plan_run_kill_rerun_report only
fn chromium() -> Option<PathBuf> {
    let p = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if p.is_file() {
        return Some(p);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "chromium is missing (CI installs the Debian package `chromium`)"
    );
    eprintln!("skipped: no chromium at {}", p.display());
    None
}

/// Run headless Chromium on `url` with `extra` arguments; its stdout. Killed after
/// two minutes (a browser that hangs fails the test rather than the CI job).
#[cfg(unix)] // used by plan_run_kill_rerun_report only
fn headless(bin: &Path, profile: &Path, extra: &[&str], url: &str) -> String {
    let mut child = Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start chromium");
    let mut out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).ok();
        s
    });
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            child.kill().ok();
            panic!("chromium did not finish in two minutes on {url}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    reader.join().unwrap()
}

/// The script appended to a probe copy of report.html: once every image has loaded
/// (or failed), it writes what it saw into the page as JSON.
#[cfg(unix)] // used by plan_run_kill_rerun_report only
const PROBE: &str = r#"<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.map.call(document.images, function (i) {
    return { src: i.getAttribute('src'), complete: i.complete, width: i.naturalWidth };
  });
  var rows = document.querySelectorAll('#verdict-table tbody tr').length;
  var pre = document.createElement('pre');
  pre.id = 'probe-result';
  pre.textContent = JSON.stringify({ images: imgs, verdict_rows: rows });
  document.body.appendChild(pre);
});
</script>"#;

/// Open the report in headless Chromium: every image (figures and animations) loads,
/// the verdict table has one row per finding; a screenshot is kept under target/.
#[cfg(unix)] // used by plan_run_kill_rerun_report only
fn report_opens_in_a_browser(out: &Path) {
    let Some(bin) = chromium() else {
        return;
    };
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    let probe = out.join("report-probe.html");
    std::fs::write(&probe, html.replace("</body>", &format!("{PROBE}</body>"))).unwrap();
    let profile = tmp("chromium-profile");
    let url = format!("file://{}", probe.display());
    let dom = headless(&bin, &profile, &["--dump-dom"], &url);
    std::fs::remove_file(&probe).ok();
    let start = dom
        .find("<pre id=\"probe-result\">")
        .unwrap_or_else(|| panic!("the probe did not run; DOM:\n{dom}"));
    let body = &dom[start + "<pre id=\"probe-result\">".len()..];
    let json = body[..body.find("</pre>").unwrap()]
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    let v: serde_json::Value = serde_json::from_str(&json).expect("probe JSON");
    let imgs = v["images"].as_array().unwrap();
    let figures = imgs
        .iter()
        .filter(|i| i["src"].as_str().unwrap().starts_with("figures/"))
        .count();
    let animations = imgs
        .iter()
        .filter(|i| i["src"].as_str().unwrap().contains("animation_"))
        .count();
    assert_eq!(figures, 7, "{imgs:?}");
    assert_eq!(animations, 10, "u_x of 6 runs, relative of 4: {imgs:?}");
    for i in imgs {
        assert!(
            i["complete"].as_bool() == Some(true) && i["width"].as_u64().unwrap_or(0) > 0,
            "image did not load: {i}"
        );
    }
    assert_eq!(
        v["verdict_rows"].as_u64(),
        Some(capflow::study::findings::FINDINGS.len() as u64),
        "verdict rows"
    );
    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let arg = format!("--screenshot={}", shot.display());
    headless(
        &bin,
        &profile,
        &[&arg, "--window-size=1280,2400", "--hide-scrollbars"],
        &format!("file://{}", out.join("report.html").display()),
    );
    let (w, h, _) = capflow::output::apng::decode_apng(&shot)
        .unwrap_or_else(|e| panic!("screenshot {}: {e}", shot.display()));
    assert!(w >= 1000 && h >= 1000, "screenshot {w} x {h}");
    eprintln!("report screenshot: {}", shot.display());
}

/// The paper's own scenes (their 15 d domains at every l/d), two resolutions and two
/// membrane loads in one study: every (resolution, variant) is a study of its own
/// with the `--set` and its variant in every scene, the second variant runs on the
/// first one's baselines, and the set's report gives each finding's verdict in all
/// four with an overall verdict; `--report-only` rebuilds it.
#[test]
fn a_set_over_two_resolutions_and_two_models() {
    let dir = tmp("setcases");
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper");
    for c in ["ld1.0_rd0.50_one", "ld2.5_rd0.50_one", "ld5.0_rd0.50_three"] {
        let f = format!("{c}.toml");
        std::fs::copy(paper.join(&f), dir.join(&f)).unwrap();
    }
    let out = tmp("setout");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    let r = run(&[
        "study",
        d,
        "--out",
        o,
        "--no-probe",
        "--frame-every",
        "0",
        "--until",
        "0.5",
        "--jobs",
        "2",
        "--d",
        "6,8",
        "--vary",
        "capsules.traction=jump,outside",
        "--set",
        "capsules.ca=1e-2",
    ]);
    let t = text(&r);
    assert!(r.status.success(), "{t}");
    // 3 baselines per resolution (run once for both variants) and 3 capsule runs each
    assert!(t.contains("18 runs (6 baselines, 12 capsule runs)"), "{t}");
    let members = [
        "d6/traction=jump",
        "d6/traction=outside",
        "d8/traction=jump",
        "d8/traction=outside",
    ];
    let json = |p: PathBuf| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
        )
        .unwrap()
    };
    let set = json(out.join("set.json"));
    let dirs: Vec<&str> = set["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["dir"].as_str().unwrap())
        .collect();
    assert_eq!(dirs, members);
    for m in members {
        let (res, variant) = m.split_once('/').unwrap();
        let md = json(out.join(m).join("study.json"));
        assert_eq!(md["d"].as_u64().unwrap().to_string(), res[1..], "{m}");
        for run in ["ld1.0_rd0.50_one", "ld2.5_rd0.50_one", "ld5.0_rd0.50_three"] {
            let s = json(out.join(m).join("runs").join(run).join("summary.json"));
            let c = &s["scene"]["capsules"];
            assert_eq!(
                c["traction"],
                variant.trim_start_matches("traction="),
                "{m}/{run}"
            );
            assert_eq!(c["ca"], 1e-2, "{m}/{run}");
            assert_eq!(s["ending"], "end_time", "{m}/{run}");
            // the relative field needs the baseline, shared or not
            assert!(
                out.join(m).join("runs").join(run).join("relative").is_dir(),
                "{m}/{run}"
            );
        }
        for b in ["baseline_ld1.0", "baseline_ld2.5", "baseline_ld5.0"] {
            let own = out.join(m).join("runs").join(b);
            let entry = md["runs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["name"] == b)
                .unwrap()
                .clone();
            if variant.ends_with("outside") {
                assert!(!own.exists(), "{m}: {b} ran again");
                assert_eq!(entry["dir"], format!("../traction=jump/runs/{b}"), "{m}");
            } else {
                assert!(own.join("summary.json").is_file(), "{m}: {b}");
            }
        }
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| finding | d = 6, traction=jump | d = 6, traction=outside | d = 8, traction=jump | d = 8, traction=outside | overall |"),
        "{md}"
    );
    for (id, _) in capflow::study::findings::FINDINGS {
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {id} |")))
            .unwrap_or_else(|| panic!("{id}:\n{md}"));
        assert_eq!(row.matches(" | ").count(), 5, "{row}");
        assert!(row.contains("**"), "{row}");
    }
    assert!(!md.contains(d), "absolute path in the report:\n{md}");
    std::fs::remove_file(out.join("report.md")).unwrap();
    let rep = run(&["study", "--report-only", "--out", o]);
    assert!(rep.status.success(), "{}", text(&rep));
    assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), md);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    roxmltree::Document::parse(&html.replace("<!DOCTYPE html>", ""))
        .expect("report.html is well-formed");
}
