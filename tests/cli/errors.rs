//! The binary's contract for bad input and unstable runs: a clear message naming the
//! file, key and problem, exit code 1 (bad input) or 3 (unstable), never a panic.

use crate::support::cli;

use cli::{capflow, refused, scene, stderr, EXP};
use std::path::PathBuf;

#[test]
fn check_prints_the_unit_table() {
    let d = tmp("check");
    let p = scene(&d, EXP);
    let o = capflow(&["check", p.as_str()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    for k in [
        "nu = (tau - 1/2)/3",
        "u_max",
        "Ma = u_max / cs",
        "T = d / u_max (steps)",
        "steps to end",
        "120 x 40",
    ] {
        assert!(out.contains(k), "missing `{k}` in:\n{out}");
    }
}

#[test]
fn malformed_toml_exits_1_naming_the_file() {
    let d = tmp("malformed");
    let p = scene(&d, "[geometry\n");
    refused(&capflow(&["check", p.as_str()]), &["scene.toml"]);
}

#[test]
fn unknown_key_exits_1_naming_it() {
    let d = tmp("unknown");
    let p = scene(&d, &EXP.replace("re = 0.1", "re = 0.1\nreynolds = 3"));
    refused(&capflow(&["run", p.as_str()]), &["scene.toml", "reynolds"]);
}

#[test]
fn missing_key_exits_1_naming_it() {
    let d = tmp("missing");
    let p = scene(&d, &EXP.replace("l = 40\n", ""));
    refused(&capflow(&["check", p.as_str()]), &["scene.toml", "`l`"]);
}

#[test]
fn tau_half_exits_1() {
    let d = tmp("tau");
    let p = scene(&d, &EXP.replace("re = 0.1", "re = 0.1\ntau = 0.5"));
    refused(&capflow(&["check", p.as_str()]), &["flow.tau", "tau > 1/2"]);
}

#[test]
fn mach_limit_exits_1() {
    let d = tmp("mach");
    let p = scene(&d, &EXP.replace("re = 0.1", "re = 500.0"));
    refused(&capflow(&["check", p.as_str()]), &["flow.re", "Mach"]);
}

#[test]
fn narrow_channel_exits_1() {
    let d = tmp("narrow");
    let p = scene(&d, &EXP.replace("l = 40", "l = 20"));
    refused(
        &capflow(&["check", p.as_str()]),
        &["geometry.l", "nodes wide"],
    );
}

#[test]
fn obstacle_outside_exits_1() {
    let d = tmp("obstacle");
    let p = scene(
        &d,
        "[geometry]\ntype=\"box\"\nnx=40\nny=20\n[[geometry.obstacles]]\ntype=\"rect\"\nx0=10.0\ny0=5.0\nx1=50.0\ny1=8.0\n\
         [boundaries]\nleft={type=\"periodic\"}\nright={type=\"periodic\"}\nbottom={type=\"wall\"}\ntop={type=\"wall\"}\n\
         [flow]\nbody_force=[1e-6,0.0]\nu_ref=0.01\n[run]\nsteps=10\n",
    );
    refused(
        &capflow(&["check", p.as_str()]),
        &["geometry.obstacles[0]", "outside the domain"],
    );
}

#[test]
fn unwritable_output_folder_exits_1_before_running() {
    let d = tmp("unwritable");
    let p = scene(&d, EXP);
    let file = d.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let out = file.join("out");
    let o = capflow(&[
        "run",
        p.as_str(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&o, &["a-file"]);
}

#[test]
fn missing_scene_file_exits_1() {
    refused(
        &capflow(&["check", "/nonexistent/scene.toml"]),
        &["/nonexistent/scene.toml", "cannot read"],
    );
}

#[test]
fn f64_on_gpu_is_refused() {
    let o = capflow(&[
        "run",
        "--backend",
        "gpu",
        "--precision",
        "f64",
        "--until",
        "0",
    ]);
    cli::usage(&o, &["--precision f64", "f32"]);
}

#[test]
fn unstable_run_names_step_and_node_and_keeps_last_good_fields() {
    let d = tmp("unstable");
    // tau barely above 1/2 with a fast lid: BGK blows up within a few hundred steps.
    let p = scene(
        &d,
        "[geometry]\ntype=\"box\"\nnx=32\nny=32\n[boundaries]\nleft={type=\"wall\"}\nright={type=\"wall\"}\n\
         bottom={type=\"wall\"}\ntop={type=\"moving_wall\", speed=0.17}\n[flow]\ntau=0.5002\n\
         [run]\nsteps=20000\ncheck_every=200\nframe_every=100000\n",
    );
    let out = d.join("out");
    let o = capflow(&[
        "run",
        p.as_str(),
        "--backend",
        "cpu",
        "--precision",
        "f64",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "exit code; stderr:\n{e}");
    assert!(
        e.contains("unstable at step") && e.contains("at node ("),
        "{e}"
    );
    assert!(out.join("last_good.vti").is_file(), "last good fields kept");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"unstable\""), "{summary}");
    // The named step is exact: the state one step earlier was good.
    let step: u64 = e
        .split("unstable at step ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let good: u64 = e
        .split("last good state (step ")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(good + 1, step, "{e}");
    // no temporary files left behind
    for entry in std::fs::read_dir(&out).unwrap() {
        let n = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(".tmp") && !n.starts_with('.'), "leftover {n}");
    }
}

fn tmp(name: &str) -> PathBuf {
    cli::tmp("cli", name)
}
