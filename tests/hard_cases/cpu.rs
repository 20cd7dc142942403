//! Hard cases at reduced size, run through the phases where the paper's capsules are
//! hardest to keep (the r/d = 0.75 ejection into the reservoir, trains, soft and stiff
//! membranes, extreme tau, off-axis starts, long runs), each asserting physical bounds
//! on the invariants, or for a case known to fail, a clean stop with exit code 3 that
//! names the invariant. The CI subset stays small (l = 40, d = 8); the longer versions
//! at l = 80 are `#[ignore]`d: `cargo test --release --test hard_cases -- --ignored`.

use crate::support::hard_cases::*;
use capflow::backend::{BackendKind, Precision};

const CAPS: &str = "coupling = \"dynamic\"\nca = 1e-3\n";

/// Bounds every stable case at Ca = 1e-3 must keep: the area penalty holds the area
/// within 2 % and the perimeter within 10 %, no two edges cross, no vertex reaches a
/// wall, the fluid stays far from the |rho - 1| = 0.5 stability limit.
fn assert_sane(name: &str, o: &Outcome) {
    assert_sane_area(name, o, 0.02)
}

/// [`assert_sane`] with another area bound (the penalty's pressure p_ref = k_s falls
/// as 1/Ca, so a softer membrane gives way more under the same load).
fn assert_sane_area(name: &str, o: &Outcome, area: f64) {
    report(name, o);
    assert!(o.failure.is_none(), "{name}: {:?}", o.failure);
    assert!(
        o.area_drift < area,
        "{name}: area drift {:.3e}",
        o.area_drift
    );
    assert!(
        o.max_stretch < 0.1,
        "{name}: perimeter stretch {:.3e}",
        o.max_stretch
    );
    assert!(!o.crossed, "{name}: crossing edges");
    assert!(
        o.wall_gap > 0.0,
        "{name}: a vertex reached a wall (gap {:.2})",
        o.wall_gap
    );
    assert!(o.rho_dev < 0.05, "{name}: |rho - 1| = {:.3e}", o.rho_dev);
}

#[test]
fn rd075_through_the_ejection_to_t12() {
    let res = resolve(
        &paper("", &format!("{CAPS}{}", one(0.75, 1.0, 0.0))),
        40,
        12.0,
    );
    let o = run(&res, BackendKind::Cpu, Precision::F32, 48);
    assert_sane("r/d 0.75 to t* 12", &o);
    // through the expansion (L_c = 5 d) and into the reservoir
    assert!(o.x_cm[0] > 6.0, "x_cm/d = {}", o.x_cm[0]);
    // an on-axis capsule stays on the axis
    assert!(o.off_axis < 0.01, "off-axis drift {:.3e} d", o.off_axis);
}

#[test]
fn rd075_peskin_coupling_through_the_ejection() {
    let caps = format!("coupling = \"peskin\"\nca = 1e-3\n{}", one(0.75, 1.0, 0.0));
    let res = resolve(&paper("", &caps), 40, 12.0);
    let o = run(&res, BackendKind::Cpu, Precision::F32, 48);
    assert_sane("peskin r/d 0.75 to t* 12", &o);
    assert!(o.x_cm[0] > 6.0 && o.off_axis < 0.01);
}

#[test]
fn three_rd075_capsules_at_the_papers_spacing() {
    let caps = format!(
        "{CAPS}[[capsules.list]]\nr_over_d = 0.75\ncenter = [1.0, 0.0]\ncount = 3\nspacing = 1.0\n"
    );
    let res = resolve(&paper("", &caps), 40, 6.0);
    let o = run(&res, BackendKind::Cpu, Precision::F32, 24);
    assert_sane("three r/d 0.75 to t* 6", &o);
    // still ordered left to right (repulsion keeps them apart)
    assert!(
        o.x_cm.windows(2).all(|w| w[0] < w[1]),
        "order lost: {:?}",
        o.x_cm
    );
    assert!(o.off_axis < 0.01);
}

#[test]
fn soft_membrane_ca_1e2() {
    let caps = format!("coupling = \"dynamic\"\nca = 1e-2\n{}", one(0.5, 1.0, 0.0));
    let res = resolve(&paper("", &caps), 40, 8.0);
    let o = run(&res, BackendKind::Cpu, Precision::F32, 32);
    // measured 4.0 % at l = 40 (machine of 2026-12-15): 10x softer than the paper's
    assert_sane_area("Ca 1e-2 to t* 8", &o, 0.06);
    assert!(o.off_axis < 0.01);
}

#[test]
fn f32_and_f64_follow_the_same_trajectory() {
    let caps = format!("{CAPS}{}", one(0.5, 1.0, 0.0));
    let res = resolve(&paper("", &caps), 40, 2.0);
    let a = run(&res, BackendKind::Cpu, Precision::F32, 8);
    let b = run(&res, BackendKind::Cpu, Precision::F64, 8);
    assert_sane("f32", &a);
    assert_sane("f64", &b);
    let dx = (a.x_cm[0] - b.x_cm[0]).abs();
    assert!(dx < 1e-3, "x_cm/d differs by {dx:.3e} between f32 and f64");
}

#[test]
fn tau_051_bgk_stops_cleanly_and_trt_holds() {
    let text = paper("tau = 0.51", &format!("{CAPS}{}", one(0.5, 1.0, 0.0)));
    // BGK at tau = 0.51 blows up next to the Zou-He inlet within a few hundred steps
    // (with or without capsules): a clean stop, exit code 3, naming the invariant
    // (the Mach limit, run.mach_limit = 0.3, trips before the density band)
    let (code, err) = cli_run(&text, 40, 0.05, "tau051");
    assert_eq!(code, 3, "exit code {code}, stderr:\n{err}");
    assert!(
        err.contains("unstable at step")
            && (err.contains("Mach number") || err.contains("rho outside")),
        "{err}"
    );
    // TRT at the same tau holds
    let trt = paper(
        "tau = 0.51\ncollision = \"trt\"",
        &format!("{CAPS}{}", one(0.5, 1.0, 0.0)),
    );
    let o = run(
        &resolve(&trt, 40, 0.05),
        BackendKind::Cpu,
        Precision::F32,
        4,
    );
    // k_s grows as nu^2 at fixed Re and Ca: at tau = 0.51 it is 1/2500 of the
    // paper's, while the pressure pulse of the impulsive start scales with u_max cs;
    // measured 2.2 % at l = 40 (2026-12-15)
    assert_sane_area("TRT tau 0.51 to t* 0.05", &o, 0.05);
}

#[test]
fn tau_3_dynamic_coupling_stops_cleanly_naming_the_invariant() {
    // k_s = rho nu u_max / Ca grows as nu^2 at fixed Re and Ca: 25x the paper's at
    // tau = 3, beyond what the explicit dynamic coupling holds (docs/STABILITY.md)
    let text = paper("tau = 3.0", &format!("{CAPS}{}", one(0.5, 1.0, 0.0)));
    let (code, err) = cli_run(&text, 40, 0.1, "tau3");
    assert_eq!(code, 3, "exit code {code}, stderr:\n{err}");
    assert!(
        err.contains("membrane failure") && err.contains("invariant `"),
        "{err}"
    );
}

#[test]
fn stiff_membrane_ca_1e4_stops_cleanly_or_holds() {
    let text = paper(
        "",
        &format!("coupling = \"dynamic\"\nca = 1e-4\n{}", one(0.5, 1.0, 0.0)),
    );
    let (code, err) = cli_run(&text, 40, 1.0, "ca1e4");
    eprintln!("Ca 1e-4: exit {code}: {}", err.lines().last().unwrap_or(""));
    assert!(code == 0 || code == 3, "exit code {code}, stderr:\n{err}");
    if code == 3 {
        assert!(err.contains("invariant `"), "{err}");
    }
}

#[test]
fn capsule_started_off_axis_near_a_wall() {
    // r/d = 0.5 at 0.15 d off the axis: 1.2 dx from the channel wall at d = 12
    let caps = format!("{CAPS}{}", one(0.5, 1.0, 0.15));
    let res = resolve(&paper("", &caps), 60, 3.0);
    let o = run(&res, BackendKind::Cpu, Precision::F32, 30);
    assert_sane("off-axis near the wall to t* 3", &o);
    // it does not drift towards the wall
    assert!(
        o.off_axis < 0.16,
        "off-axis distance grew to {:.3} d",
        o.off_axis
    );
}

#[test]
fn no_area_creep_to_t20() {
    let caps = format!("{CAPS}{}", one(0.5, 1.0, 0.0));
    let res = resolve(&paper("", &caps), 40, 20.0);
    let o = run(&res, BackendKind::Cpu, Precision::F32, 40);
    assert_sane("t* 20", &o);
    // creep: the area error of the second half is no larger than 0.2 % beyond the first
    let half = |lo: f64, hi: f64| {
        o.area_series
            .iter()
            .filter(|(t, _)| *t >= lo && *t <= hi)
            .map(|(_, a)| *a)
            .fold(0.0, f64::max)
    };
    let (first, second) = (half(0.0, 10.0), half(10.0, 20.0));
    eprintln!("area drift: t* <= 10 {first:.3e}, t* 10-20 {second:.3e}");
    assert!(
        second < first + 2e-3,
        "area creeps: {first:.3e} -> {second:.3e}"
    );
}

/// The longer versions at l = 80 (d = 16): minutes each on two cores.
mod long {
    use super::*;

    #[test]
    #[ignore]
    fn rd075_through_the_ejection_l80() {
        let res = resolve(
            &paper("", &format!("{CAPS}{}", one(0.75, 1.0, 0.0))),
            80,
            12.0,
        );
        let o = run(&res, BackendKind::Cpu, Precision::F32, 48);
        assert_sane("l 80: r/d 0.75 to t* 12", &o);
        assert!(o.x_cm[0] > 6.0 && o.off_axis < 0.01);
    }

    #[test]
    #[ignore]
    fn three_rd075_capsules_to_t12_l80() {
        let caps = format!(
            "{CAPS}[[capsules.list]]\nr_over_d = 0.75\ncenter = [1.0, 0.0]\ncount = 3\nspacing = 1.0\n"
        );
        let o = run(
            &resolve(&paper("", &caps), 80, 12.0),
            BackendKind::Cpu,
            Precision::F32,
            48,
        );
        assert_sane("l 80: three r/d 0.75 to t* 12", &o);
        assert!(o.x_cm.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    #[ignore]
    fn no_area_creep_to_t20_l80() {
        let caps = format!("{CAPS}{}", one(0.5, 1.0, 0.0));
        let o = run(
            &resolve(&paper("", &caps), 80, 20.0),
            BackendKind::Cpu,
            Precision::F32,
            40,
        );
        assert_sane("l 80: t* 20", &o);
    }
}
