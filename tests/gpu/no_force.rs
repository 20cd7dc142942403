//! The NO_FORCE specialisation of the GPU stepping pipelines: a fluid-only scene (BGK
//! and TRT) steps through the pipelines without force reads or Guo term, matching the
//! CPU path, and a marker force or body force switches them off. (The TRT kernels
//! against their CPU twins, one kernel at a time: `backend::twins::trt`; a broken
//! NO_FORCE branch caught by the same comparison: `backend::twins::perturbed`.) Skips
//! (with a reason) where no adapter exists; fails instead under CI.

use crate::support::gpu as support;

use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::{GpuBackend, GpuOptions};
use capflow::backend::Backend;
use capflow::domain::Domain;
use capflow::ib::Stencils;
use capflow::lattice::{CollisionModel, MAGIC_EXACT_WALL, Q};
use support::*;

/// Fluid-only expansion, no body force.
fn fluid_only() -> Domain {
    expansion(48, 24, 10, 12, 0.04, 0.8)
}

/// Max relative difference of the populations after `steps` whole steps, GPU vs CPU f32.
fn gpu_vs_cpu(gpu: &mut GpuBackend, d: &Domain, steps: u64) -> Result<f64, String> {
    let mut cpu = CpuBackend::<f32>::new(d, 1);
    gpu.step(steps);
    cpu.step(steps);
    let (a, b) = (gpu.save_state(), cpu.save_state());
    let fluid: Vec<usize> = (0..d.nx * d.ny).filter(|n| !d.solid[*n]).collect();
    compare("step", &a.g, &b.g, Q, Some(&fluid), &node_label(d.nx), 1e-5).map(|x| x.max_rel)
}

#[test]
fn fluid_only_scene_steps_without_force_reads_and_matches_cpu() {
    let Some(a) = adapter("fluid_only_scene_steps_without_force_reads_and_matches_cpu") else {
        return;
    };
    for collision in [
        CollisionModel::default(),
        CollisionModel::trt(MAGIC_EXACT_WALL),
    ] {
        let mut d = fluid_only();
        d.collision = collision;
        let mut gpu = GpuBackend::with_options(&d, &a, GpuOptions::default()).unwrap();
        assert!(
            !gpu.step_uses_force(),
            "fluid-only scene runs the forcing pipelines"
        );
        let m = gpu_vs_cpu(&mut gpu, &d, 40).unwrap_or_else(|e| panic!("{collision:?}: {e}"));
        eprintln!(
            "no-force pipelines, {:?}: 40 steps, max rel diff to CPU {m:.3e}",
            collision.kind
        );
        // a marker force switches to the forcing pipelines
        let st = Stencils {
            start: vec![0, 1],
            node: vec![(12 * d.nx + 30) as u32],
            weight: vec![1.0],
        };
        gpu.set_marker_forces(&st, &[[1e-4, 0.0]]);
        assert!(
            gpu.step_uses_force(),
            "a marker force must use the forcing pipelines"
        );
    }
    // a body force never takes the no-force pipelines
    let mut d = fluid_only();
    d.body_force = [1e-6, 0.0];
    let gpu = GpuBackend::with_options(&d, &a, GpuOptions::default()).unwrap();
    assert!(gpu.step_uses_force());
}
