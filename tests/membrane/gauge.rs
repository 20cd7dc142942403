//! The membrane's load does not depend on the pressure gauge. The paper's l/d = 5,
//! r/d = 0.5 scene (one capsule) at l = 60, f64, to t* = 1.5:
//! - with the jump traction (default), a pressure outlet at rho = 1 and at
//!   rho = 1.01 give the same trajectory, area ratio and perimeter stretch to 1e-6
//!   relative (k_s and the membrane mass follow the fluid density, so Ca and the mass
//!   ratio are the same problem); with the paper's outside traction they do not;
//! - the convective and the pressure outlet agree to what their outflows explain:
//!   the start-up sound wave, which the pressure outlet reflects (0.555 of it against
//!   the convective outlet's 0.136, `cpu_flows`), shifts the capsule by about 1e-3 d
//!   in the first t* = 0.3; after that the speeds agree to 1e-5 and the shape to 1e-8.

use crate::support::try_resolve;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::membrane::CapsuleDiagnostics;
use capflow::run::{self, Ending, RunOptions};
use capflow::scene::{self, Overrides};
use std::path::{Path, PathBuf};

const L: usize = 60;
const UNTIL: f64 = 1.5;

/// Final capsule diagnostics and the mean fluid density deviation of the scene
/// with the given outlet and traction.
fn run_scene(outlet: &str, rho: Option<f64>, traction: &str) -> (CapsuleDiagnostics, f64) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper/ld5.0_rd0.50_one.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut out_line = format!("outlet = \"{outlet}\"");
    if let Some(r) = rho {
        out_line += &format!("\noutlet_rho = {r}");
    }
    let text = text
        .replace("outlet = \"convective\"", &out_line)
        .replace(
            "kernel = \"mls\"",
            &format!("kernel = \"mls\"\ntraction = \"{traction}\""),
        )
        .replace("frames_at = [0.0, 5.0, 10.0, 20.0]", "frames_at = [0.0]");
    let sc = scene::parse(&text, &file).unwrap();
    let r = scene::resolve(
        sc,
        &file,
        &Overrides {
            l: Some(L),
            until: Some(UNTIL),
            ..Overrides::default()
        },
    )
    .unwrap();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("gauge-{outlet}-{}-{traction}", rho.unwrap_or(1.0)));
    let _ = std::fs::remove_dir_all(&out);
    let mut b = CpuBackend::<f64>::new(&r.domain, 2);
    let s = run::run(
        &r,
        &mut b,
        &RunOptions {
            out,
            progress: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(s.ending, Ending::EndTime, "{}", s.ending_reason);
    let f = b.fields();
    let fluid: Vec<f64> = f
        .drho
        .iter()
        .zip(&r.domain.solid)
        .filter(|(_, s)| !**s)
        .map(|(d, _)| *d)
        .collect();
    let mean = fluid.iter().sum::<f64>() / fluid.len() as f64;
    (s.capsules[0], mean)
}

/// Relative differences: x of the centre, A/A0, p/p0 (= 1 + perimeter stretch).
fn differ(a: &CapsuleDiagnostics, b: &CapsuleDiagnostics) -> [f64; 3] {
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    [
        rel(a.centre[0], b.centre[0]),
        rel(a.area_ratio, b.area_ratio),
        rel(1.0 + a.stretch, 1.0 + b.stretch),
    ]
}

/// Both claims in one test, so the four runs at rho = 1 serve both.
#[test]
fn the_load_is_gauge_free_under_the_jump() {
    let (j1, m1) = run_scene("pressure", None, "jump");
    let (o1, _) = run_scene("pressure", None, "outside");
    a_shift_of_the_mean_density_changes_nothing((j1, m1), o1);
    convective_and_pressure_outlets_agree((j1, m1), o1);
}

fn a_shift_of_the_mean_density_changes_nothing(
    (j1, m1): (CapsuleDiagnostics, f64),
    o1: CapsuleDiagnostics,
) {
    let (j2, m2) = run_scene("pressure", Some(1.01), "jump");
    let (o2, _) = run_scene("pressure", Some(1.01), "outside");
    let dj = differ(&j2, &j1);
    let d_o = differ(&o2, &o1);
    eprintln!("mean rho - 1: {m1:.3e} / {m2:.3e}");
    eprintln!(
        "jump    rho 1: {j1:?}\n        rho 1.01: {j2:?}\n        relative x, A/A0, p/p0: {dj:?}"
    );
    eprintln!(
        "outside rho 1: {o1:?}\n        rho 1.01: {o2:?}\n        relative x, A/A0, p/p0: {d_o:?}"
    );
    assert!((m2 - m1 - 0.01).abs() < 1e-4, "{m1} {m2}");
    assert!(dj.iter().all(|d| *d < 1e-6), "jump: {dj:?}");
    // the y of the centre and the deformation stay the same too
    assert!((j1.centre[1] - j2.centre[1]).abs() < 1e-6 && (j1.taylor - j2.taylor).abs() < 1e-6);
    // the outside traction is squeezed by the offset: 1 - A/A0 grows by ~1e-2
    assert!(d_o[1] > 1e-3 && d_o[2] > 1e-3, "outside: {d_o:?}");
}

fn convective_and_pressure_outlets_agree(
    (p, mp): (CapsuleDiagnostics, f64),
    op: CapsuleDiagnostics,
) {
    let (c, mc) = run_scene("convective", None, "jump");
    let (oc, _) = run_scene("convective", None, "outside");
    // d in nodes (l / 5; the positions are in lattice units)
    let dd = L as f64 / 5.0;
    let dx = (c.centre[0] - p.centre[0]).abs() / dd;
    let du = (c.velocity[0] - p.velocity[0]).abs() / p.velocity[0].abs();
    let dp = (c.stretch - p.stretch).abs();
    let da = (c.area_ratio - p.area_ratio).abs();
    let dp_o = (oc.stretch - op.stretch).abs();
    let da_o = (oc.area_ratio - op.area_ratio).abs();
    eprintln!(
        "mean rho - 1: convective {mc:.3e}, pressure {mp:.3e}\njump: dx {dx:.2e} d, du/u {du:.2e}, d stretch {dp:.2e}, d A/A0 {da:.2e} (stretch {:.3e} / {:.3e}, A/A0 - 1 {:.3e} / {:.3e})\noutside: d stretch {dp_o:.2e}, d A/A0 {da_o:.2e}",
        c.stretch,
        p.stretch,
        c.area_ratio - 1.0,
        p.area_ratio - 1.0
    );
    assert!(dx < 2e-3, "positions: {dx:e} d");
    assert!(du < 1e-4, "speeds: {du:e}");
    assert!(dp < 1e-7 && da < 1e-7, "shape: {dp:e} {da:e}");
    // the outside traction's outlets differ by the mean density they leave (measured
    // 5.6e-4 apart at t* = 1.5, A/A0 7.0e-4 apart)
    assert!(dp_o > 1e-4 && da_o > 1e-4, "outside: {dp_o:e} {da_o:e}");
}

const KEYS: &str = "[geometry]\ntype = \"expansion\"\nl = 100\nl_over_d = 5.0\noutlet = \"pressure\"\n[flow]\nre = 0.1\n[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n[run]\nuntil = 1.0\n";

/// The keys this needs: `capsules.traction` (default `jump`) and the pressure
/// outlet's `outlet_rho`, which also sets the starting density and the density Ca and
/// the mass ratio refer to.
#[test]
fn traction_and_outlet_density_keys() {
    use capflow::domain::{EdgeBc, Side};
    use capflow::membrane::Traction;
    let r = try_resolve(KEYS).unwrap();
    let c = r.capsules.as_ref().unwrap();
    assert_eq!(c.params.traction, Traction::Jump);
    assert_eq!(r.domain.edge(Side::Right), EdgeBc::Pressure { rho: 1.0 });
    assert!(r.domain.init_drho.is_none());
    for (v, t) in [
        ("jump", Traction::Jump),
        ("jump_at_probes", Traction::JumpAtProbes),
        ("outside", Traction::Outside),
    ] {
        let text = KEYS.replace("ca = 1e-3", &format!("ca = 1e-3\ntraction = \"{v}\""));
        assert_eq!(
            try_resolve(&text)
                .unwrap()
                .capsules
                .unwrap()
                .params
                .traction,
            t
        );
    }
    let e = try_resolve(&KEYS.replace("ca = 1e-3", "ca = 1e-3\ntraction = \"outer\""))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("outer"), "{e}");
    let shifted = try_resolve(&KEYS.replace(
        "outlet = \"pressure\"",
        "outlet = \"pressure\"\noutlet_rho = 1.01",
    ))
    .unwrap();
    assert_eq!(
        shifted.domain.edge(Side::Right),
        EdgeBc::Pressure { rho: 1.01 }
    );
    assert!(shifted
        .domain
        .init_drho
        .as_ref()
        .unwrap()
        .iter()
        .all(|d| (d - 0.01).abs() < 1e-15));
    let cs = shifted.capsules.as_ref().unwrap();
    assert!((cs.params.k_s / c.params.k_s - 1.01).abs() < 1e-12);
    assert!((cs.capsules[0].vertex_mass / c.capsules[0].vertex_mass - 1.01).abs() < 1e-12);
    for bad in [
        "outlet_rho = 1.01\noutlet = \"convective\"",
        "outlet = \"pressure\"\noutlet_rho = 2.0",
    ] {
        let e = try_resolve(&KEYS.replace("outlet = \"pressure\"", bad))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("geometry.outlet_rho"), "{e}");
    }
}

/// `capflow check` says how many nodes a capsule spans and warns below the minimum.
#[test]
fn check_reports_the_capsule_size_and_warns_when_it_is_small() {
    let r = try_resolve(&KEYS.replace("r_over_d = 0.5", "r_over_d = 0.25")).unwrap();
    let lines = r.capsules.as_ref().unwrap().resolution_report();
    assert!(lines[0].contains("5.0"), "{lines:?}");
    assert!(lines.iter().any(|l| l.starts_with("warning:")), "{lines:?}");
    // 5 nodes: the jump's inner probes (2.4 dx deep, MLS 2 dx wide) reach the far side
    assert!(lines.iter().any(|l| l.contains("far side")), "{lines:?}");
    let r = try_resolve(&KEYS.replace("r_over_d = 0.5", "r_over_d = 0.4")).unwrap();
    let lines = r.capsules.as_ref().unwrap().resolution_report();
    assert!(
        lines.iter().any(|l| l.starts_with("warning:"))
            && !lines.iter().any(|l| l.contains("far side")),
        "{lines:?}"
    );
    let r = try_resolve(&KEYS.replace("l = 100", "l = 200")).unwrap();
    let lines = r.capsules.as_ref().unwrap().resolution_report();
    assert!(lines[0].contains("20.0"), "{lines:?}");
    assert!(
        !lines.iter().any(|l| l.starts_with("warning:")),
        "{lines:?}"
    );
}
