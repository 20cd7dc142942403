//! Whole runs on the GPU with a perturbed kernel against the CPU f32 backend: the
//! run comparisons of `tests/gpu/scenes.rs` and `tests/gpu/no_force.rs` can fail. They
//! need `GpuOptions::shader_patch`, which exists only in the crate's own tests.

use super::support::*;
use crate::backend::cpu::CpuBackend;
use crate::backend::gpu::{GpuBackend, GpuOptions, Kernel};
use crate::backend::Backend;
use crate::domain::Domain;
use crate::lattice::Q;

/// The fields after `steps` whole steps, GPU vs CPU f32, within `tol` (the check of
/// `tests/gpu/scenes.rs`, without markers); the flow must have developed.
fn run_compare(d: &Domain, a: &wgpu::Adapter, opts: GpuOptions, steps: u64) -> Result<f64, String> {
    let mut gpu = GpuBackend::with_options(d, a, opts).unwrap();
    let mut c32 = CpuBackend::<f32>::new(d, 2);
    gpu.step(steps);
    c32.step(steps);
    let (fg, fc) = (gpu.fields(), c32.fields());
    let umax = fg
        .ux
        .iter()
        .chain(&fg.uy)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        umax > 1e-4 && umax.is_finite(),
        "flow did not develop (max |u| {umax:e})"
    );
    let label = format!("perturbed expansion (whole step, {steps} steps)");
    compare(
        &label,
        &cat(&fg),
        &cat(&fc),
        3,
        Some(&fluid(d)),
        &node_label(d.nx),
        1e-4,
    )
    .map(|x| x.max_rel)
}

/// The whole-run comparison can fail: the same perturbed weight (e5 off by 1e-5
/// relative) as `twins::kernels::perturbed_kernel_is_caught`, over 2000 steps.
#[test]
fn perturbed_kernel_is_caught_over_a_run() {
    let Some(a) = adapter("perturbed_run") else {
        return;
    };
    let d = expansion(96, 40, 16, 30, 0.05, 0.8);
    let w36 = format!("{:.9e}", 1.0f64 / 36.0);
    let bad = format!("{:.9e}", (1.0f64 / 36.0) * (1.0 + 1e-5));
    let opts = GpuOptions {
        shader_patch: Some(Box::new(move |k, src: String| {
            if k == Kernel::StreamCollide {
                src.replacen(&w36, &bad, 1)
            } else {
                src
            }
        })),
        ..Default::default()
    };
    match run_compare(&d, &a, opts, 2000) {
        Ok(m) => panic!("perturbed run NOT caught (max rel {m:e})"),
        Err(e) => eprintln!("perturbed run caught as expected: {e}"),
    }
}

/// The no-force pipelines are the ones a fluid-only scene runs
/// (`tests/gpu/no_force.rs`): breaking only their NO_FORCE branch (a force appears where
/// none should) is caught by the populations' comparison after 40 steps.
#[test]
fn broken_no_force_branch_is_caught() {
    let Some(a) = adapter("broken_no_force_branch_is_caught") else {
        return;
    };
    let d = expansion(48, 24, 10, 12, 0.04, 0.8);
    let needle = "if (NO_FORCE) {\n        return vec2<f32>(0.0, 0.0);";
    let opts = GpuOptions {
        shader_patch: Some(Box::new(move |_k, src: String| {
            assert!(src.contains(needle), "NO_FORCE branch text not found");
            src.replacen(
                needle,
                "if (NO_FORCE) {\n        return vec2<f32>(1e-4, 0.0);",
                1,
            )
        })),
        ..Default::default()
    };
    let mut gpu = GpuBackend::with_options(&d, &a, opts).unwrap();
    let mut cpu = CpuBackend::<f32>::new(&d, 1);
    gpu.step(40);
    cpu.step(40);
    let (sg, sc) = (gpu.save_state(), cpu.save_state());
    let r = compare(
        "step",
        &sg.g,
        &sc.g,
        Q,
        Some(&fluid(&d)),
        &node_label(d.nx),
        1e-5,
    );
    assert!(
        r.is_err(),
        "a broken NO_FORCE branch was not caught: the no-force pipelines did not run"
    );
}
