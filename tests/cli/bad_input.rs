//! Bad input on every command, refused before anything on disk is touched: one row per
//! input with the exit code (2 a bad command line, 1 bad input) and the words stderr
//! must hold. Every row runs from a tree that already holds the files of an earlier
//! run in `out/default` (where `capflow run` writes by default), and the whole tree
//! must be byte for byte and timestamp for timestamp what it was: nothing created,
//! cleared or left behind, whatever the option (`--force` included).

use crate::support::cli;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

/// Every file and folder under `dir`: relative path -> (length, modified time, bytes).
type Snapshot = BTreeMap<PathBuf, (u64, std::time::SystemTime, Vec<u8>)>;

fn snapshot(dir: &Path) -> Snapshot {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let m = e.metadata().unwrap();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            let bytes = if m.is_file() {
                std::fs::read(&p).unwrap()
            } else {
                stack.push(p.clone());
                Vec::new()
            };
            out.insert(rel, (m.len(), m.modified().unwrap(), bytes));
        }
    }
    out
}

fn differences(a: &Snapshot, b: &Snapshot) -> Vec<String> {
    let mut d = Vec::new();
    for (k, v) in a {
        match b.get(k) {
            None => d.push(format!("removed {}", k.display())),
            Some(w) if w != v => d.push(format!("changed {}", k.display())),
            _ => {}
        }
    }
    for k in b.keys().filter(|k| !a.contains_key(*k)) {
        d.push(format!("added {}", k.display()));
    }
    d
}

const SMALL: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 0.01\n";
const BOX: &str = "[geometry]\ntype=\"box\"\nnx=16\nny=8\n[boundaries]\nleft={type=\"periodic\"}\nright={type=\"periodic\"}\n\
bottom={type=\"wall\"}\ntop={type=\"wall\"}\n[flow]\nbody_force=[1e-6,0.0]\nu_ref=0.01\n[run]\nsteps=10\n";

/// The tree the rows run in: `out/default` holds a finished run of the default
/// scene; scenes, a study's cases folder, a regular file and a garbage manifest.
fn tree() -> PathBuf {
    let t = cli::tmp("bad-input", "tree");
    let o = cli::bin()
        .current_dir(&t)
        .args(["run", "--backend", "cpu", "--until", "0.01", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", cli::stderr(&o));
    assert!(t.join("out/default/summary.json").is_file());
    assert!(t.join("out/default/frames").is_dir());
    std::fs::write(t.join("small.toml"), SMALL).unwrap();
    std::fs::write(t.join("box.toml"), BOX).unwrap();
    std::fs::write(
        t.join("tau.toml"),
        SMALL.replace("re = 0.1", "re = 0.1\ntau = 0.5"),
    )
    .unwrap();
    let caps = SMALL.to_string()
        + "[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n";
    std::fs::write(t.join("caps.toml"), &caps).unwrap();
    std::fs::create_dir_all(t.join("cases")).unwrap();
    std::fs::write(t.join("cases/ld5.0_rd0.50_one.toml"), &caps).unwrap();
    std::fs::write(t.join("afile"), "a file, not a folder").unwrap();
    std::fs::create_dir_all(t.join("garbage")).unwrap();
    std::fs::write(t.join("garbage/study.json"), "{ not json").unwrap();
    t
}

/// One bad input: the arguments, the exit code, the words stderr must hold.
struct Row(&'static [&'static str], i32, &'static [&'static str]);

#[rustfmt::skip]
const ROWS: &[Row] = &[
    // run: the options, each with its range
    Row(&["run", "--backend", "gpu", "--precision", "f64", "--until", "0"], 2, &["--precision f64", "f32"]),
    Row(&["run", "--backend", "gpu", "--precision", "f64", "--force"], 2, &["f32"]),
    Row(&["run", "--threads", "0"], 2, &["--threads", "give 1 to"]),
    Row(&["run", "--threads", "100000", "--force"], 2, &["--threads"]),
    Row(&["run", "--until", "nan"], 2, &["--until", "finite"]),
    Row(&["run", "--until", "-1"], 2, &["--until"]),
    Row(&["run", "--frame-every", "-1"], 2, &["--frame-every"]),
    Row(&["run", "--frame-every", "nan"], 2, &["--frame-every"]),
    Row(&["run", "--frame-every", "1e-12", "--force"], 2, &["--frame-every 0.000000000001", "at most 100000"]),
    Row(&["run", "--l", "0"], 2, &["--l", "1 to 1000000"]),
    Row(&["run", "--l", "20", "--force"], 2, &["--l 20", "geometry.l"]),
    Row(&["run", "--checkpoint-every", "-1"], 2, &["--checkpoint-every"]),
    Row(&["run", "box.toml", "--l", "100"], 2, &["--l 100", "expansion geometry only"]),
    Row(&["run", "--out", "afile/sub"], 1, &["afile", "is a file, not a folder"]),
    // run: the scene, and the occupied folder itself
    Row(&["run", "tau.toml", "--out", "out/default", "--force"], 1, &["tau.toml", "flow.tau"]),
    Row(&["run", "/dev/zero", "--out", "out/default", "--force"], 1, &["/dev/zero", "larger than"]),
    Row(&["run", "missing.toml"], 1, &["missing.toml", "cannot read"]),
    Row(&["run"], 1, &["out/default", "earlier run", "--force"]),
    // check
    Row(&["check", "/dev/zero"], 1, &["/dev/zero", "larger than"]),
    Row(&["check", "box.toml", "--l", "50"], 2, &["--l 50"]),
    Row(&["check", "small.toml", "--until", "inf"], 2, &["--until"]),
    Row(&["check", "small.toml", "--l=-3"], 2, &["--l"]),
    // resume
    Row(&["resume", "out/default", "--threads", "0"], 2, &["--threads"]),
    Row(&["resume", "out/default", "--checkpoint-every", "nan"], 2, &["--checkpoint-every"]),
    Row(&["resume", "out/default"], 0, &[]),
    Row(&["resume", "nowhere"], 1, &["nowhere"]),
    // study
    Row(&["study", "cases", "--jobs", "0"], 2, &["--jobs"]),
    Row(&["study", "cases", "--jobs", "100000", "--out", "out/default", "--force"], 2, &["--jobs 100000"]),
    Row(&["study", "cases", "--threads", "0"], 2, &["--threads"]),
    Row(&["study", "cases", "--threads", "100000"], 2, &["--threads"]),
    Row(&["study", "cases", "--frame-every", "-1"], 2, &["--frame-every"]),
    Row(&["study", "cases", "--frame-every", "nan"], 2, &["--frame-every"]),
    Row(&["study", "cases", "--frame-every", "1e-12", "--out", "new-study"], 2, &["--frame-every", "at most 100000"]),
    Row(&["study", "cases", "--l", "0"], 2, &["--l"]),
    Row(&["study", "cases", "--until", "-1"], 2, &["--until"]),
    Row(&["study", "cases", "--out", "afile/study", "--plan", "--no-probe"], 1, &["is a file, not a folder"]),
    Row(&["study", "missing-cases", "--out", "new-study"], 1, &["missing-cases"]),
    Row(&["study", "cases", "--emit-jobs", "afile/jobs.txt", "--out", "new-study"], 2, &["--emit-jobs", "is a file, not a folder"]),
    Row(&["study", "cases", "--emit-slurm", "out", "--out", "new-study"], 2, &["--emit-slurm", "is a folder"]),
    Row(&["study", "--report-only", "--out", "out/default"], 1, &["study.json", "cannot read"]),
    Row(&["study", "--report-only", "--out", "garbage"], 1, &["study.json", "not a study manifest"]),
    // converge
    Row(&["converge", "--samples", "4000000000"], 2, &["--samples"]),
    Row(&["converge", "--samples", "0"], 2, &["--samples"]),
    Row(&["converge", "--l", "20,20"], 2, &["--l", "twice"]),
    Row(&["converge", "--l", "60", "--precision", "f64"], 2, &["at least two"]),
    Row(&["converge", "--l", "60,1000000000"], 2, &["--l"]),
    Row(&["converge", "--l", "60,100000"], 2, &["--l 100000", "u32 node indices"]),
    Row(&["converge", "--until", "0"], 2, &["--until"]),
    Row(&["converge", "--tau", "0.5"], 2, &["--tau"]),
    Row(&["converge", "--precision", "f32,f32"], 2, &["--precision", "twice"]),
    Row(&["converge", "--backend", "gpu"], 2, &["--precision f64", "f32"]),
    Row(&["converge", "--json", "afile/x.json"], 2, &["--json", "not an existing folder"]),
    Row(&["converge", "--json", "out"], 2, &["--json", "is a folder"]),
    Row(&["converge", "--plots", "afile/p"], 2, &["--plots", "is a file, not a folder"]),
    Row(&["converge", "box.toml", "--l", "40,60"], 2, &["--l", "expansion geometry only"]),
    // stability
    Row(&["stability", "caps.toml", "--steps", "0"], 2, &["--steps"]),
    Row(&["stability", "caps.toml", "--rounds", "100000"], 2, &["--rounds", "1 to 30"]),
    Row(&["stability", "caps.toml", "--json", "afile/x.json"], 2, &["--json"]),
    Row(&["stability", "caps.toml", "--coupling", "dynamic,dynamic"], 2, &["--coupling", "twice"]),
    Row(&["stability", "small.toml", "--steps", "1"], 1, &["capsules"]),
    // bench
    Row(&["bench", "--peer", "x:f32:2:nan"], 2, &["--peer", "MLUPS"]),
    Row(&["bench", "--peer", "x:f32:0:700"], 2, &["--peer", "THREADS"]),
    Row(&["bench", "--peer", "x:f16:2:700"], 2, &["--peer"]),
    Row(&["bench", "--reps", "0"], 2, &["--reps"]),
    Row(&["bench", "--capsule-steps", "0"], 2, &["--capsule-steps"]),
    Row(&["bench", "--driver-steps=-1"], 2, &["--driver-steps"]),
    Row(&["bench", "--json", "afile/x.json"], 2, &["--json"]),
];

fn check(o: &Output, row: &Row) -> Result<(), String> {
    let e = cli::stderr(o);
    if o.status.code() != Some(row.1) {
        return Err(format!(
            "exit {:?}, expected {}; stderr:\n{e}",
            o.status.code(),
            row.1
        ));
    }
    if e.contains("panicked") || e.contains("memory allocation") {
        return Err(format!("panic or abort:\n{e}"));
    }
    match row.2.iter().find(|n| !e.contains(**n)) {
        Some(n) => Err(format!("stderr lacks `{n}`:\n{e}")),
        None => Ok(()),
    }
}

#[test]
fn every_bad_input_is_refused_before_anything_is_touched() {
    let t = tree();
    let mut before = snapshot(&t);
    let mut failures = Vec::new();
    for row in ROWS {
        let o = cli::bin().current_dir(&t).args(row.0).output().unwrap();
        let mut problems: Vec<String> = check(&o, row).err().into_iter().collect();
        problems.extend(differences(&before, &snapshot(&t)));
        if !problems.is_empty() {
            failures.push(format!(
                "capflow {}:\n  {}",
                row.0.join(" "),
                problems.join("\n  ")
            ));
            // later rows start from the tree as it was
            let _ = std::fs::remove_dir_all(&t);
            let fresh = tree();
            assert_eq!(fresh, t);
            before = snapshot(&t);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rows:\n{}",
        failures.len(),
        ROWS.len(),
        failures.join("\n")
    );
}

/// The suite's own check fails where it should: a wrong exit code, missing words, a
/// touched tree.
#[test]
fn the_suite_catches_a_wrong_code_missing_words_and_a_touched_tree() {
    let t = cli::tmp("bad-input", "self");
    std::fs::write(t.join("a"), "x").unwrap();
    let o = cli::bin().args(["run", "--threads", "0"]).output().unwrap();
    assert!(check(&o, &Row(&[], 2, &["--threads"])).is_ok());
    assert!(check(&o, &Row(&[], 1, &["--threads"])).is_err());
    assert!(check(&o, &Row(&[], 2, &["not in the message"])).is_err());
    let before = snapshot(&t);
    std::thread::sleep(std::time::Duration::from_millis(20));
    std::fs::write(t.join("a"), "x").unwrap();
    std::fs::write(t.join("b"), "y").unwrap();
    let d = differences(&before, &snapshot(&t));
    assert!(
        d.iter().any(|s| s == "changed a") && d.iter().any(|s| s == "added b"),
        "{d:?}"
    );
}
