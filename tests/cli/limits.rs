//! Inputs that used to crash or mislead, through the binary: sizes that cannot fit are
//! refused with the number and the limit before anything is allocated, `--threads`
//! and `until` are bounded, a closed or full stdout never panics, a Mach number past
//! the scene's limit stops the run, and the small message fixes.

use crate::support::cli;

use cli::{capflow, case, refused, scene, usage, EXP};
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn boxed(nx: u64, ny: u64) -> String {
    format!(
        "[geometry]\ntype=\"box\"\nnx={nx}\nny={ny}\n[boundaries]\nleft={{type=\"periodic\"}}\nright={{type=\"periodic\"}}\n\
         bottom={{type=\"wall\"}}\ntop={{type=\"wall\"}}\n[flow]\nbody_force=[1e-6,0.0]\nu_ref=0.01\n[run]\nsteps=10\n"
    )
}

#[test]
fn sizes_that_cannot_fit_are_refused_before_allocating() {
    let d = tmp("sizes");
    let s = scene(&d, &EXP.replace("l = 40", "l = 1000000"));
    refused(&capflow(&["check", &s]), &["geometry.l", "lattice"]);
    // an --l the scene cannot take is a bad command line, named with the key it sets
    usage(
        &capflow(&["check", &case("default.toml"), "--l", "1000000"]),
        &["--l 1000000", "geometry.l", "u32 node indices"],
    );
    usage(
        &capflow(&[
            "check",
            &case("default.toml"),
            "--l",
            "18446744073709551615",
        ]),
        &["--l", "1 to 1000000"],
    );
    for (nx, ny) in [(1_000_000, 1_000_000), (100_000, 100_000), (60_000, 60_000)] {
        let s = scene(&d, &boxed(nx, ny));
        refused(&capflow(&["check", &s]), &["geometry.nx"]);
        refused(
            &capflow(&[
                "run",
                &s,
                "--backend",
                "cpu",
                "--out",
                d.join("o").to_str().unwrap(),
            ]),
            &["geometry.nx"],
        );
    }
    // 60000 x 60000 fits the node indices but not the memory: the number and the limit
    let s = scene(&d, &boxed(60_000, 60_000));
    refused(
        &capflow(&["check", &s]),
        &["of memory", "this process may use"],
    );
    let caps = EXP.to_string()
        + "[capsules]\nca = 1e-3\nnv = 100000000\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n";
    let s = scene(&d, &caps);
    refused(&capflow(&["check", &s]), &["capsules.nv", "of memory"]);
    let s = scene(&d, &(EXP.to_string() + "[output]\npng_scale = 100000\n"));
    refused(
        &capflow(&["check", &s]),
        &["output.png_scale", "pixel frames"],
    );
}

#[test]
fn threads_and_until_are_bounded() {
    let d = tmp("bounds");
    let o = d.join("o");
    let o = o.to_str().unwrap();
    for t in ["0", "1000", "100000000"] {
        usage(
            &capflow(&[
                "run",
                "--backend",
                "cpu",
                "--until",
                "0",
                "--threads",
                t,
                "--out",
                o,
            ]),
            &["--threads", "give 1 to"],
        );
    }
    usage(
        &capflow(&["check", &case("default.toml"), "--until", "1e300"]),
        &["--until", "run.until", "steps over", "hours at 1000 MLUPs"],
    );
    let s = scene(&d, &EXP.replace("until = 0.01", "until = 1e300"));
    refused(&capflow(&["check", &s]), &["run.until", "1e12 steps"]);
    let s = scene(&d, &EXP.replace("until = 0.01", "steps = 10000000000000"));
    refused(&capflow(&["check", &s]), &["run.steps"]);
}

/// Run with stdout a pipe whose reading end is closed at once.
fn closed_stdout(args: &[&str]) -> Output {
    let mut c = cli::bin()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(c.stdout.take());
    let mut e = String::new();
    c.stderr.take().unwrap().read_to_string(&mut e).unwrap();
    let status = c.wait().unwrap();
    Output {
        status,
        stdout: Vec::new(),
        stderr: e.into_bytes(),
    }
}

fn full_stdout(args: &[&str]) -> Output {
    cli::bin()
        .args(args)
        .stdout(std::fs::File::create("/dev/full").unwrap())
        .output()
        .unwrap()
}

#[test]
fn a_closed_or_full_stdout_never_panics() {
    let d = tmp("stdout");
    let out = d.join("o");
    let o = out.to_str().unwrap();
    let cavity = case("cavity.toml");
    for args in [vec!["check", cavity.as_str()], vec!["info"]] {
        let r = closed_stdout(&args);
        assert_eq!(r.status.code(), Some(0), "{args:?}: {}", cli::stderr(&r));
        assert!(!cli::stderr(&r).contains("panicked"), "{}", cli::stderr(&r));
        refused(&full_stdout(&args), &["cannot write to standard output"]);
    }
    // a run goes on and writes its files whatever happens to stdout
    let run = [
        "run",
        cavity.as_str(),
        "--backend",
        "cpu",
        "--until",
        "0.01",
        "--out",
        o,
    ];
    let r = closed_stdout(&run);
    assert_eq!(r.status.code(), Some(0), "{}", cli::stderr(&r));
    assert!(out.join("summary.json").is_file());
    let r = full_stdout(&[&run[..], &["--force"]].concat());
    refused(&r, &["cannot write to standard output"]);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"end_time\""));
    // warnings of check go to stderr (the cavity's lid is above Mach 0.1)
    let r = capflow(&["check", &case("cavity.toml")]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        stdout.contains("ok:") && !stdout.contains("warning"),
        "{stdout}"
    );
    assert!(
        cli::stderr(&r).contains("warning: boundaries.top.speed"),
        "{}",
        cli::stderr(&r)
    );
}

/// The scene: a fully periodic box accelerated by a body force far past the
/// Mach limit (the CPU path used to report success with max_mach = 34.6).
pub const MACH: &str =
    "[geometry]\ntype=\"box\"\nnx=32\nny=32\n[boundaries]\nleft={type=\"periodic\"}\n\
right={type=\"periodic\"}\nbottom={type=\"periodic\"}\ntop={type=\"periodic\"}\n[flow]\ntau=1.0\n\
body_force=[1e-2,0.0]\nu_ref=0.01\n[run]\nsteps=2000\n";

#[test]
fn a_mach_number_past_the_limit_stops_the_run_naming_step_and_node() {
    let d = tmp("mach");
    let s = scene(&d, MACH);
    let out = d.join("o");
    let r = capflow(&[
        "run",
        &s,
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = cli::stderr(&r);
    assert_eq!(r.status.code(), Some(3), "{e}");
    // u grows by 1e-2 a step: Mach 0.3 (u = 0.173) is passed at step 17
    assert!(
        e.contains("unstable at step 17") && e.contains("Mach number"),
        "{e}"
    );
    assert!(e.contains("at node ("), "{e}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"unstable\""), "{summary}");
}

#[test]
fn message_fixes() {
    let d = tmp("messages");
    // a key inside [geometry] is located at its own line
    let s = scene(
        &d,
        &EXP.replace("l_over_d = 5.0", "l_over_d = 5.0\nfoo = 3"),
    );
    refused(
        &capflow(&["check", &s]),
        &["line 5", "foo = 3", "unknown field `foo`"],
    );
    let s = scene(&d, &EXP.replace("l_over_d = 5.0", "l_over_d = \"five\""));
    refused(&capflow(&["check", &s]), &["line 4", "l_over_d = \"five\""]);
    // tau = 1e9 is blamed on tau
    let s = scene(&d, &EXP.replace("re = 0.1", "re = 0.1\ntau = 1e9"));
    refused(&capflow(&["check", &s]), &["flow.tau", "Mach"]);
    // a wrong ny is reported as ny
    let s = scene(&d, &boxed(10, 2));
    refused(&capflow(&["check", &s]), &["geometry.ny"]);
    // a negative inlet speed
    let neg = boxed(10, 10).replace(
        "left={type=\"periodic\"}\nright={type=\"periodic\"}",
        "left={type=\"velocity\", u_max=-0.01}\nright={type=\"pressure\", rho=1.0}",
    );
    let s = scene(&d, &neg);
    refused(&capflow(&["check", &s]), &["boundaries.left.u_max", ">= 0"]);
    // an I/O error prints its cause once
    let r = capflow(&["check", "/nonexistent/scene.toml"]);
    refused(&r, &["No such file"]);
    assert_eq!(
        cli::stderr(&r).matches("No such file").count(),
        1,
        "{}",
        cli::stderr(&r)
    );
    // frames after the end time are named, and a frame is written at the end
    let r = capflow(&["check", &case("default.toml"), "--until", "0.5"]);
    assert!(
        cli::stderr(&r).contains("run.frames_at") && cli::stderr(&r).contains("not written"),
        "{}",
        cli::stderr(&r)
    );
    let out = d.join("frames-out");
    let o = out.to_str().unwrap();
    let r = capflow(&[
        "run",
        "--backend",
        "cpu",
        "--until",
        "0.01",
        "--quiet",
        "--out",
        o,
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", cli::stderr(&r));
    assert!(
        out.join("frames/ux_0000.png").is_file(),
        "no frame at the end"
    );
    // bench refuses zero repetitions, NaN seconds and thread counts that cannot be
    // spawned (bad command line: 2)
    for a in [
        ["--reps", "0"],
        ["--rep-seconds", "nan"],
        ["--threads", "100000000"],
        ["--threads", "0"],
    ] {
        let r = capflow(&["bench", a[0], a[1]]);
        assert_eq!(r.status.code(), Some(2), "{}", cli::stderr(&r));
    }
}

fn tmp(name: &str) -> PathBuf {
    cli::tmp("limits", name)
}

/// The memory check is against what the process may use, not the machine's memory: a
/// scene that fits the machine is refused under `ulimit -v` (a batch job's limit),
/// naming both numbers, and accepted without it.
#[test]
fn the_memory_check_respects_the_process_limit() {
    let d = tmp("ulimit");
    // 3000 x 1000 nodes: about 1.3 GB at f32 with its fields, states and .vti writer
    let s = scene(&d, &EXP.replace("l = 40", "l = 1000"));
    let free = capflow(&["check", &s]);
    assert!(free.status.success(), "{}", cli::stderr(&free));
    let o = Command::new("sh")
        .current_dir(&d)
        .env("NODEVICE_SELECT", "1")
        .args(["-c", "ulimit -v 1000000 && exec \"$0\" check \"$1\""])
        .args([env!("CARGO_BIN_EXE_capflow"), &s])
        .output()
        .unwrap();
    refused(&o, &["of memory", "this process may use", "ulimit"]);
}
