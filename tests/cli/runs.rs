//! Long runs on a shared machine, through the binary: SIGTERM stops a run with the
//! interrupted summary and exit code 4 and `capflow resume` finishes it; a kill -9
//! during checkpoint writes leaves a usable checkpoint; a locked folder is refused
//! with the other run's pid; a folder with an earlier run's files is refused unless
//! --force, which clears only capflow's files.

use crate::support::cli;

use cli::{bin, capflow, scene, stderr};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

fn spawn(args: &[&str]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn capflow")
}

/// Wait until `path` exists (the run has started and written its first checkpoint).
fn wait_for(path: &Path, child: &mut Child) {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "capflow ended before writing {}",
            path.display()
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "timed out");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

/// A long fluid run: 100 x 50 box, Poiseuille by a body force.
const LONG: &str = "[geometry]\ntype=\"box\"\nnx=100\nny=50\n[boundaries]\nleft={type=\"periodic\"}\n\
right={type=\"periodic\"}\nbottom={type=\"wall\"}\ntop={type=\"wall\"}\n[flow]\nbody_force=[1e-6,0.0]\nu_ref=0.01\n\
[run]\nsteps=STEPS\nframe_every=FRAMES\ncheck_every=100\n";

fn long(steps: u64, frames: u64) -> String {
    LONG.replace("STEPS", &steps.to_string())
        .replace("FRAMES", &frames.to_string())
}

#[test]
fn sigterm_writes_the_interrupted_summary_exits_4_and_resume_finishes() {
    let d = tmp("sigterm");
    let s = scene(&d, &long(4_000_000, 1_000_000));
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let mut child = spawn(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    wait_for(&out.join("checkpoint.capflow"), &mut child);
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, libc::SIGTERM);
    let r = child.wait_with_output().unwrap();
    let e = stderr(&r);
    assert_eq!(r.status.code(), Some(4), "{e}");
    assert!(
        e.contains("interrupted by SIGTERM") && e.contains("capflow resume"),
        "{e}"
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"interrupted\""), "{summary}");
    assert!(summary.contains("\"signal\": \"SIGTERM\""), "{summary}");
    assert!(summary.contains("\"scene_hash\": \""), "{summary}");
    let step: u64 = summary
        .split("\n  \"steps\": ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // the checkpoint is of the step the summary names (resuming it is tested below)
    let (ck, _) = capflow::run::load(&out).unwrap();
    assert_eq!(ck.state.step, step);
    // a second run into the folder without --force is refused and points at resume
    let r = capflow(&["run", &s, "--backend", "cpu", "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("capflow resume"), "{}", stderr(&r));
}

#[test]
fn resume_after_sigint_finishes_the_run() {
    let d = tmp("sigint");
    let s = scene(&d, &long(60_000, 20_000));
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let mut child = spawn(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    wait_for(&out.join("checkpoint.capflow"), &mut child);
    signal(&child, libc::SIGINT);
    let r = child.wait_with_output().unwrap();
    if r.status.code() == Some(0) {
        // finished before the signal came: nothing to resume (a slow machine)
        return;
    }
    assert_eq!(r.status.code(), Some(4), "{}", stderr(&r));
    let r = capflow(&["resume", o, "--quiet"]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"end_time\""), "{summary}");
    assert!(summary.contains("\"steps\": 60000"), "{summary}");
    assert!(out.join("frames/ux_0003.png").is_file());
    assert!(!out.join("checkpoint.capflow").exists());
    // resuming a finished run says so and does nothing
    let r = capflow(&["resume", o]);
    assert_eq!(r.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&r.stdout).contains("is finished"));
}

#[test]
fn kill_9_during_checkpoint_writes_leaves_a_usable_checkpoint() {
    let d = tmp("kill9");
    // 600 x 400 nodes: a 17 MB checkpoint, written after every 20 steps
    let text = long(2000, 1_000_000)
        .replace("nx=100\nny=50", "nx=600\nny=400")
        .replace("check_every=100", "check_every=20");
    let s = scene(&d, &text);
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let ck = out.join("checkpoint.capflow");
    let mut torn = 0;
    for k in 0..4u64 {
        let args = [
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            o,
            "--checkpoint-every",
            "0.00001",
        ];
        let mut child = if k == 0 {
            spawn(&[&["run", &s][..], &args[..]].concat())
        } else {
            spawn(&[&["resume", o][..], &args[1..]].concat())
        };
        wait_for(&ck, &mut child);
        std::thread::sleep(Duration::from_millis(150 + 97 * k));
        signal(&child, libc::SIGKILL);
        let _ = child.wait();
        // a temporary left behind shows the kill came during a write
        torn += std::fs::read_dir(&out)
            .unwrap()
            .filter(|e| {
                let n = e
                    .as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .into_owned();
                n.starts_with(".checkpoint.capflow.tmp-")
            })
            .count();
        let (c, _) = capflow::run::load(&out).expect("the checkpoint survives a kill -9");
        assert!(c.state.step <= 2000);
    }
    eprintln!("kills during a checkpoint write: {torn} of 4");
    let r = capflow(&["resume", o, "--quiet"]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"end_time\""), "{summary}");
}

#[test]
fn a_locked_folder_is_refused_with_the_other_runs_pid() {
    let d = tmp("lock");
    let s = scene(&d, &long(4_000_000, 1_000_000));
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let mut child = spawn(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    wait_for(&out.join("checkpoint.capflow"), &mut child);
    for args in [
        vec!["run", &s, "--backend", "cpu", "--out", o, "--force"],
        vec!["resume", o],
    ] {
        let r = capflow(&args);
        let e = stderr(&r);
        assert_eq!(r.status.code(), Some(1), "{e}");
        assert!(
            e.contains("in use by another capflow run")
                && e.contains(&format!("pid {}", child.id())),
            "{e}"
        );
    }
    signal(&child, libc::SIGKILL);
    let _ = child.wait();
    // the lock dies with its process
    let r = capflow(&[
        "run",
        &s,
        "--backend",
        "cpu",
        "--out",
        o,
        "--force",
        "--until",
        "0",
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
}

#[test]
fn an_earlier_runs_files_are_refused_and_force_clears_only_them() {
    let d = tmp("force");
    let s = scene(&d, &long(400, 100));
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let r = capflow(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    assert!(out.join("frames/ux_0004.png").is_file());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("frames/my_plot.png"), "mine").unwrap();
    let r = capflow(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    let e = stderr(&r);
    assert_eq!(r.status.code(), Some(1), "{e}");
    assert!(
        e.contains("holds the files of an earlier run") && e.contains("--force"),
        "{e}"
    );
    // a shorter run with --force: the old frames 2..4 must not stay beside the new ones
    let r = capflow(&[
        "run",
        &s,
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        o,
        "--force",
        "--until",
        "0",
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    assert!(out.join("frames/ux_0000.png").is_file());
    assert!(!out.join("frames/ux_0001.png").exists());
    assert!(!out.join("fields/field_0004.vti").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(out.join("frames/my_plot.png").is_file());
}

#[test]
fn a_second_sigint_exits_at_once() {
    let d = tmp("sigint2");
    // a large lattice: the first SIGINT is answered after a piece of steps and a
    // checkpoint, long enough for the second to come first even where the other
    // tests of this file keep both cores busy (at 1000 x 500 a piece took about 60 ms,
    // and the test thread's 20 ms sleep could outlast it)
    let text = long(4_000_000, 1_000_000).replace("nx=100\nny=50", "nx=2000\nny=1000");
    let s = scene(&d, &text);
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let mut child = spawn(&["run", &s, "--backend", "cpu", "--quiet", "--out", o]);
    wait_for(&out.join("checkpoint.capflow"), &mut child);
    signal(&child, libc::SIGINT);
    // Two SIGINTs sent while the child is not scheduled merge into one pending
    // signal (a loaded machine): send again every 20 ms until it has exited, so a
    // second one arrives after the first was handled.
    for _ in 0..200 {
        std::thread::sleep(Duration::from_millis(20));
        if child.try_wait().unwrap().is_some() {
            break;
        }
        signal(&child, libc::SIGINT);
    }
    let r = child.wait_with_output().unwrap();
    let e = stderr(&r);
    assert_eq!(r.status.code(), Some(130), "{e}");
    assert!(e.contains("second interrupt"), "{e}");
    assert!(!out.join("summary.json").exists());
}

fn tmp(name: &str) -> PathBuf {
    cli::tmp("runs", name)
}
