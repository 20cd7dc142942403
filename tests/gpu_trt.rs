//! The GPU stepping kernels with the TRT pipeline constants against their CPU twin
//! (`stream_collide_trt`, `boundary_trt`, f32) on random non-zero input, one step,
//! max relative difference <= 1e-6; and the NO_FORCE specialisation: a fluid-only
//! scene steps through the pipelines without force reads or Guo term, matching the
//! CPU path, and a marker force or body force switches them off. Skips (with a
//! reason) where no adapter exists; fails instead under CI.

#[path = "support/gpu.rs"]
mod support;

use capflow::backend::cpu::boundary::boundary_trt;
use capflow::backend::cpu::stream_collide_trt::{stream_collide_trt, Trt};
use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::{GpuBackend, GpuOptions, Kernel};
use capflow::backend::plan::Plan;
use capflow::backend::{Backend, Stencils};
use capflow::domain::Domain;
use capflow::lattice::{CollisionModel, MAGIC_EXACT_WALL, Q};
use support::*;

const TOL: f64 = 1e-6;

fn domains(tau: f64) -> Vec<(&'static str, Domain)> {
    let mut e = expansion(40, 24, 10, 12, 0.05, tau);
    e.body_force = [1e-5, -2e-5];
    let mut v = vec![
        ("expansion", e),
        ("box_mixed", box_mixed(20, 16)),
        ("periodic_couette", periodic_couette(18, 12)),
    ];
    for (_, d) in v.iter_mut() {
        d.tau = tau;
        d.collision = CollisionModel::trt(MAGIC_EXACT_WALL);
    }
    v
}

/// One step of `kernel` on the GPU and on the CPU twin, compared at the nodes the
/// kernel owns. `bgk_reference` compares against the BGK CPU kernels instead (which
/// must fail: the check can tell the operators apart).
fn check(
    a: &wgpu::Adapter,
    d: &Domain,
    kernel: Kernel,
    bgk_reference: bool,
) -> Result<f64, String> {
    let mut gpu = GpuBackend::with_options(d, a, GpuOptions::default()).expect("gpu backend");
    let plan = Plan::<f32>::new(d);
    let (g, conv) = random_state(d, gpu.conv_slots(), 17);
    gpu.upload_raw(&g, &conv);
    let force = random_force(d.nx * d.ny, 18);
    gpu.upload_force_field(&force);
    gpu.run_kernel(kernel);
    let out = gpu.buffer("next");
    let nodes = d.nx * d.ny;
    let mut dst = vec![0f32; Q * nodes];
    let mut conv_dst = conv.clone();
    let t = Trt::<f32>::new(d.tau, d.collision.magic, d.body_force);
    let cp = capflow::backend::cpu::stream_collide::Collision::<f32>::new(d.tau, d.body_force);
    let which: Vec<usize> = match kernel {
        Kernel::StreamCollide => {
            if bgk_reference {
                capflow::backend::cpu::stream_collide::stream_collide(
                    &plan,
                    &g,
                    &mut dst,
                    &cp,
                    Some(&force),
                );
            } else {
                stream_collide_trt(&plan, &g, &mut dst, &t, Some(&force));
            }
            plan.spans
                .iter()
                .flat_map(|s| s.start..s.start + s.len)
                .collect()
        }
        _ => {
            if bgk_reference {
                capflow::backend::cpu::boundary::boundary(
                    &plan,
                    &g,
                    &mut dst,
                    &conv,
                    &mut conv_dst,
                    &cp,
                    Some(&force),
                );
            } else {
                boundary_trt(&plan, &g, &mut dst, &conv, &mut conv_dst, &t, Some(&force));
            }
            plan.bnodes.iter().map(|b| b.node).collect()
        }
    };
    compare(
        kernel.name(),
        &widen(&out),
        &widen(&dst),
        Q,
        Some(&which),
        &node_label(d.nx),
        TOL,
    )
    .map(|x| x.max_rel)
}

#[test]
fn trt_stream_collide_and_boundary_match_cpu() {
    let Some(a) = adapter("trt_stream_collide_and_boundary_match_cpu") else {
        return;
    };
    for tau in [0.8, 2.5] {
        for (name, d) in domains(tau) {
            for k in [Kernel::StreamCollide, Kernel::Boundary] {
                match check(&a, &d, k, false) {
                    Ok(m) => {
                        eprintln!("TRT {} [{name}, tau {tau}]: max rel diff {m:.3e}", k.name())
                    }
                    Err(e) => panic!("[{name}, tau {tau}] {e}"),
                }
                assert!(
                    check(&a, &d, k, true).is_err(),
                    "[{name}, tau {tau}] GPU TRT {} passes against the BGK twin",
                    k.name()
                );
            }
        }
    }
}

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
    // the no-force pipelines are the ones that run: breaking only their NO_FORCE branch
    // (a force appears where none should) is caught by the same comparison
    let d = fluid_only();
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
    assert!(
        gpu_vs_cpu(&mut gpu, &d, 40).is_err(),
        "a broken NO_FORCE branch was not caught: the no-force pipelines did not run"
    );
}
