//! The paper's capsule scenes, run through the driver at a laptop resolution (l = 100,
//! every dimensionless group kept): they stay stable with the default coupling, the
//! capsules stay on the axis, and the outputs the paper plots come out.

use capflow::backend::cpu::CpuBackend;
use capflow::run::{self, Ending, RunOptions};
use capflow::scene::{self, Overrides};
use std::path::{Path, PathBuf};

fn run_paper(case: &str, until: f64) -> (run::Summary, PathBuf) {
    run_paper_at(case, until, 100)
}

fn run_paper_at(case: &str, until: f64, l: usize) -> (run::Summary, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases/paper")
        .join(case);
    let r = scene::load(
        &path,
        &Overrides {
            l: Some(l),
            until: Some(until),
            ..Overrides::default()
        },
    )
    .unwrap();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("paper-{l}-{case}"));
    let _ = std::fs::remove_dir_all(&out);
    let mut b = CpuBackend::<f32>::new(&r.domain, 2);
    let s = run::run(
        &r,
        &mut b,
        &RunOptions {
            out: out.clone(),
            progress: false,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{case}: {e}"));
    (s, out)
}

#[test]
fn train_of_three_keeps_its_order_and_stays_on_the_axis() {
    let (s, out) = run_paper("ld5.0_rd0.50_three.toml", 0.5);
    assert_eq!(s.ending, Ending::EndTime, "{}", s.ending_reason);
    for (k, c) in s.capsules.iter().enumerate() {
        assert!(
            (c.centre[1] - 49.5).abs() < 1e-6 * 20.0,
            "capsule {} off the axis: y = {}",
            k + 1,
            c.centre[1]
        );
    }
    let x: Vec<f64> = s.capsules.iter().map(|c| c.centre[0]).collect();
    assert!(x[0] < x[1] && x[1] < x[2], "order lost: {x:?}");
    // capsules.csv: 3 rows per sample, numbered 1..3 left to right
    let csv = std::fs::read_to_string(out.join("capsules.csv")).unwrap();
    let last: Vec<&str> = csv.lines().rev().take(3).collect();
    assert!(
        last[2].split(',').nth(1) == Some("1") && last[0].split(',').nth(1) == Some("3"),
        "{last:?}"
    );
}

/// Formerly a known issue: with the cubic-spline MLS weight, the r/d = 0.75 capsule in
/// the narrow channel (a gap of 2.5 dx to each wall at l = 100) deformed without
/// bound (Taylor D 0.36 at t* = 1) and left the axis. With the 4-point weight (see
/// `capflow::ib::mls`) it stays nearly round (D ~1.4e-4, f64) at Ca = 1e-3.
/// One run serves both this and the output checks (tests run in parallel and would
/// share the output folder).
#[test]
fn largest_single_capsule_stays_stable_round_and_on_the_axis() {
    let (s, out) = run_paper("ld5.0_rd0.75_one.toml", 1.0);
    assert_eq!(s.ending, Ending::EndTime, "{}", s.ending_reason);
    let c = &s.capsules[0];
    assert!(
        (c.area_ratio - 1.0).abs() < 0.05,
        "area ratio {}",
        c.area_ratio
    );
    // it starts at 0.5 d = 10 nodes: moved downstream by more than 5 nodes
    assert!(
        c.centre[0] > 15.0,
        "the capsule moved downstream: x = {}",
        c.centre[0]
    );
    for f in [
        "capsules.csv",
        "capsules.png",
        "capsules.svg",
        "frames/ux_0000.png",
        "fields/capsules_0000.vtp",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    assert!(c.taylor < 0.05, "Taylor deformation {}", c.taylor);
    let u = c.velocity[0] / s.units.u_ref;
    assert!(u > 0.3 && u < 1.0, "u_cm/u_max = {u}");
    assert!(
        (c.centre[1] - 49.5).abs() < 1e-3 * 20.0,
        "capsule left the axis: y = {}",
        c.centre[1]
    );
}

/// The stiffest membrane of the study in reach of a CPU test: l/d = 1, r/d = 0.75 at
/// l = 200 (d = 200, k_b = E_b k_s R^2 = 3.9). With the dynamic coupling reading the
/// previous step's half-force at the vertices (before the correction in
/// `membrane::coupling`, step 4) this went unstable at step 515, just after the inflow
/// reached the capsule; 1500 steps (t* = 6.25e-4) cover that.
#[test]
fn stiffest_capsule_at_l_200_stays_stable() {
    let (s, _) = run_paper_at("ld1.0_rd0.75_one.toml", 6.25e-4, 200);
    assert_eq!(s.ending, Ending::EndTime, "{}", s.ending_reason);
    let c = &s.capsules[0];
    assert!(c.taylor < 1e-3, "Taylor deformation {}", c.taylor);
    assert!(
        (c.area_ratio - 1.0).abs() < 0.01,
        "area ratio {}",
        c.area_ratio
    );
}
