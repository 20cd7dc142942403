//! Whole runs: a small box (lid-driven cavity) and a small channel-to-expansion (solid
//! step, walls, parabolic velocity inlet, convective outlet, markers spreading a force)
//! after 2000 steps on the GPU: fields within 1e-4 relative of the CPU f32 backend;
//! the difference to CPU f64 is printed. States move between backends. (That the
//! comparison catches a perturbed kernel over a run: `backend::twins::perturbed`.)

use crate::support::gpu as support;

use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::{GpuBackend, GpuOptions};
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc};
use capflow::ib::{build_stencils, TransferKernel};
use support::*;

const STEPS: u64 = 2000;
const TOL: f64 = 1e-4;

fn lid_box() -> Domain {
    Domain::new_box(
        32,
        32,
        [
            EdgeBc::Wall,
            EdgeBc::Wall,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: 0.05 },
        ],
        0.8,
    )
}

fn ring(d: &Domain) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    // a ring of markers in the reservoir pushing outward a little (as a capsule would)
    let (cx, cy, r) = (0.6 * d.nx as f64, 0.5 * d.ny as f64 + 0.3, 4.2);
    let m = 26;
    let pts: Vec<[f64; 2]> = (0..m)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
            [cx + r * a.cos(), cy + r * a.sin()]
        })
        .collect();
    let f = (0..m)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
            [2e-5 * a.cos(), 2e-5 * a.sin()]
        })
        .collect();
    (pts, f)
}

fn run_compare(
    name: &str,
    d: &Domain,
    markers: bool,
    a: &wgpu::Adapter,
    opts: GpuOptions,
) -> Result<f64, String> {
    let mut gpu = GpuBackend::with_options(d, a, opts).unwrap();
    let mut c32 = CpuBackend::<f32>::new(d, 2);
    let mut c64 = CpuBackend::<f64>::new(d, 2);
    if markers {
        let (pts, f) = ring(d);
        let st = build_stencils(TransferKernel::Peskin4, &pts, d).unwrap();
        gpu.set_marker_forces(&st, &f);
        c32.set_marker_forces(&st, &f);
        c64.set_marker_forces(&st, &f);
    }
    let t = std::time::Instant::now();
    gpu.step(STEPS);
    let fg = gpu.fields();
    let tg = t.elapsed();
    c32.step(STEPS);
    c64.step(STEPS);
    let (f32c, f64c) = (c32.fields(), c64.fields());
    let idx = fluid(d);
    let umax = fg
        .ux
        .iter()
        .chain(&fg.uy)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        umax > 1e-4 && umax.is_finite(),
        "{name}: flow did not develop (max |u| {umax:e})"
    );
    let to64 = compare(
        &format!("{name} vs CPU f64"),
        &cat(&fg),
        &cat(&f64c),
        3,
        Some(&idx),
        &node_label(d.nx),
        f64::INFINITY,
    )
    .unwrap();
    let c32_64 = compare(
        "cpu f32 vs f64",
        &cat(&f32c),
        &cat(&f64c),
        3,
        Some(&idx),
        &node_label(d.nx),
        f64::INFINITY,
    )
    .unwrap();
    let r = compare(
        &format!("{name} (whole step, {STEPS} steps)"),
        &cat(&fg),
        &cat(&f32c),
        3,
        Some(&idx),
        &node_label(d.nx),
        TOL,
    );
    eprintln!(
        "{name} {}x{} after {STEPS} steps (GPU {:.2} s): GPU vs CPU f32 {}; GPU vs CPU f64 {:.3e} (at {}); CPU f32 vs f64 {:.3e}",
        d.nx,
        d.ny,
        tg.as_secs_f64(),
        match &r {
            Ok(x) => format!("{:.3e}", x.max_rel),
            Err(e) => e.clone(),
        },
        to64.max_rel,
        to64.at,
        c32_64.max_rel
    );
    r.map(|x| x.max_rel)
}

#[test]
fn lid_driven_box_matches_cpu_after_2000_steps() {
    let Some(a) = adapter("lid_driven_box") else {
        return;
    };
    run_compare("box", &lid_box(), false, &a, GpuOptions::default()).unwrap();
}

#[test]
fn expansion_with_markers_matches_cpu_after_2000_steps() {
    let Some(a) = adapter("expansion") else {
        return;
    };
    let d = expansion(96, 40, 16, 30, 0.05, 0.8);
    run_compare("expansion", &d, true, &a, GpuOptions::default()).unwrap();
}

/// The one-dispatch step (bulk and boundary workgroups in one dispatch) gives the same
/// run.
#[test]
fn fused_step_matches_cpu_after_2000_steps() {
    let Some(a) = adapter("fused") else { return };
    let d = expansion(96, 40, 16, 30, 0.05, 0.8);
    let opts = GpuOptions {
        fused_step: true,
        ..Default::default()
    };
    run_compare("expansion (fused step)", &d, true, &a, opts).unwrap();
}

/// A state saved by the CPU f64 backend continues on the GPU like on the CPU, and back.
#[test]
fn states_move_between_backends() {
    let Some(a) = adapter("states") else { return };
    let d = expansion(64, 32, 12, 20, 0.05, 0.8);
    let mut c = CpuBackend::<f32>::new(&d, 2);
    c.step(300);
    let s = c.save_state();
    let mut gpu = GpuBackend::new(&d, &a).unwrap();
    gpu.load_state(&s);
    assert_eq!(gpu.steps_done(), 300);
    gpu.step(300);
    c.step(300);
    let idx = fluid(&d);
    let m = compare(
        "state handover",
        &cat(&gpu.fields()),
        &cat(&c.fields()),
        3,
        Some(&idx),
        &node_label(d.nx),
        TOL,
    )
    .unwrap();
    eprintln!(
        "CPU state -> GPU, 300 more steps: max rel diff {:.3e}",
        m.max_rel
    );
    let sg = gpu.save_state();
    assert_eq!(sg.extra.len(), s.extra.len(), "State::extra layouts differ");
    let mut c2 = CpuBackend::<f32>::new(&d, 2);
    c2.load_state(&sg);
    let m = compare(
        "state back",
        &cat(&c2.fields()),
        &cat(&gpu.fields()),
        3,
        Some(&idx),
        &node_label(d.nx),
        1e-6,
    )
    .unwrap();
    eprintln!("GPU state -> CPU: max rel diff {:.3e}", m.max_rel);
}

/// The CLI entry point: `--backend gpu` builds a GPU backend, `cpu` none.
#[test]
fn open_follows_the_backend_choice() {
    use capflow::backend::{create, BackendKind, Precision};
    let Some(_a) = adapter("open") else { return };
    let d = lid_box();
    let (mut g, why) = create(BackendKind::Gpu, Precision::F32, &d, 1).unwrap();
    eprintln!("--backend gpu: {why}");
    assert_eq!(g.info().kind, "gpu", "a GPU backend");
    g.step(10);
    assert_eq!(g.steps_done(), 10);
    assert_eq!(g.info().kind, "gpu");
    let (c, why) = create(BackendKind::Cpu, Precision::F32, &d, 1).unwrap();
    eprintln!("--backend cpu: {why}");
    assert_ne!(c.info().kind, "gpu", "no GPU backend");
}
