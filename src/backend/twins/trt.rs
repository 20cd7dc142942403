//! The stepping kernels with the TRT pipeline constants against their CPU twins
//! (`stream_collide_trt`, `boundary_trt`, f32), and against the BGK twins, which must
//! fail (the check tells the operators apart).

use super::support::*;
use super::TOL;
use crate::backend::cpu::boundary::boundary_trt;
use crate::backend::cpu::cell::Trt;
use crate::backend::cpu::stream_collide_trt::stream_collide_trt;
use crate::backend::gpu::{GpuBackend, GpuOptions, Kernel};
use crate::backend::plan::Plan;
use crate::domain::Domain;
use crate::lattice::{CollisionModel, MAGIC_EXACT_WALL, Q};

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
    let (g, conv) = random_state(d, gpu.n_conv, &mut uniform(17));
    gpu.upload_raw(&g, &conv);
    let force = random_force(d.nx * d.ny, &mut uniform(18));
    gpu.upload_force_field(&force);
    gpu.run_kernel(kernel);
    let out = gpu.buffer("next");
    let nodes = d.nx * d.ny;
    let mut dst = vec![0f32; Q * nodes];
    let mut conv_dst = conv.clone();
    let t = Trt::<f32>::new(d.tau, d.collision.magic, d.body_force);
    let cp = crate::backend::cpu::cell::Collision::<f32>::new(d.tau, d.body_force);
    let which: Vec<usize> = match kernel {
        Kernel::StreamCollide => {
            if bgk_reference {
                crate::backend::cpu::stream_collide::stream_collide(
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
                crate::backend::cpu::boundary::boundary(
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
