//! The stepping and field kernels (`stream_collide`, `boundary`, `fields`) against
//! their CPU twins, and a perturbed kernel caught by the same comparison.

use super::support::*;
use super::{domains, setup, TOL};
use crate::backend::cpu::boundary::boundary;
use crate::backend::cpu::common::Forcing;
use crate::backend::cpu::fields::fields as cpu_fields;
use crate::backend::cpu::stream_collide::stream_collide;
use crate::backend::gpu::{GpuOptions, Kernel};
use crate::backend::plan::Plan;
use crate::backend::Backend;
use crate::domain::Domain;
use crate::lattice::Q;

fn bulk_nodes(plan: &Plan<f32>) -> Vec<usize> {
    plan.spans
        .iter()
        .flat_map(|s| s.start..s.start + s.len)
        .collect()
}

/// One stream_collide step on GPU and CPU, compared at the bulk nodes.
fn check_stream_collide(
    a: &wgpu::Adapter,
    d: &Domain,
    force: bool,
    opts: GpuOptions,
) -> Result<f64, String> {
    let mut s = setup(a, d, 11, force, opts);
    s.gpu.run_kernel(Kernel::StreamCollide);
    let out = s.gpu.buffer("next");
    let nodes = d.nx * d.ny;
    let mut dst = vec![0f32; Q * nodes];
    stream_collide(&s.plan, &s.g, &mut dst, &s.cp, s.force.as_deref());
    let bulk = bulk_nodes(&s.plan);
    compare(
        "stream_collide",
        &widen(&out),
        &widen(&dst),
        Q,
        Some(&bulk),
        &node_label(d.nx),
        TOL,
    )
    .map(|x| x.max_rel)
}

#[test]
fn stream_collide_matches_cpu() {
    let Some(a) = adapter("stream_collide_matches_cpu") else {
        return;
    };
    for (name, d) in domains() {
        for force in [false, true] {
            let r = check_stream_collide(&a, &d, force, GpuOptions::default());
            match r {
                Ok(m) => {
                    eprintln!("stream_collide [{name}, force field {force}]: max rel diff {m:.3e}")
                }
                Err(e) => panic!("[{name}, force field {force}] {e}"),
            }
        }
    }
}

#[test]
fn boundary_matches_cpu() {
    let Some(a) = adapter("boundary_matches_cpu") else {
        return;
    };
    for (name, d) in domains() {
        for force in [false, true] {
            let mut s = setup(&a, &d, 21, force, GpuOptions::default());
            s.gpu.run_kernel(Kernel::Boundary);
            let out = s.gpu.buffer("next");
            let conv_gpu = s.gpu.buffer("conv");
            let nodes = d.nx * d.ny;
            let mut dst = vec![0f32; Q * nodes];
            let mut conv_dst = s.conv.clone();
            boundary(
                &s.plan,
                &s.g,
                &mut dst,
                &s.conv,
                &mut conv_dst,
                &s.cp,
                s.force.as_deref(),
            );
            let bn: Vec<usize> = s.plan.bnodes.iter().map(|b| b.node).collect();
            let gn: Vec<usize> = s.gpu.boundary_nodes().iter().map(|n| *n as usize).collect();
            assert_eq!(bn, gn, "[{name}] boundary node lists differ");
            let m = compare(
                "boundary",
                &widen(&out),
                &widen(&dst),
                Q,
                Some(&bn),
                &node_label(d.nx),
                TOL,
            )
            .unwrap_or_else(|e| panic!("[{name}, force {force}] {e}"));
            eprintln!(
                "boundary [{name}, force field {force}]: populations max rel diff {:.3e}",
                m.max_rel
            );
            if !conv_dst.is_empty() {
                assert!(
                    conv_dst.iter().zip(&s.conv).any(|(a, b)| a != b),
                    "[{name}] the step must update conv_prev (random input gives outflow somewhere)"
                );
                let m = compare(
                    "boundary (conv_prev)",
                    &widen(&conv_gpu),
                    &widen(&conv_dst),
                    1,
                    None,
                    &|k| format!("conv slot {} (direction slot {})", k / 3, k % 3),
                    TOL,
                )
                .unwrap_or_else(|e| panic!("[{name}] {e}"));
                eprintln!(
                    "boundary [{name}]: conv_prev max rel diff {:.3e}",
                    m.max_rel
                );
            }
        }
    }
}

#[test]
fn fields_matches_cpu() {
    let Some(a) = adapter("fields_matches_cpu") else {
        return;
    };
    for (name, d) in domains() {
        let mut s = setup(&a, &d, 31, true, GpuOptions::default());
        let before = s.gpu.buffer("conv");
        let fg = s.gpu.fields();
        assert_eq!(
            before,
            s.gpu.buffer("conv"),
            "[{name}] fields must not touch conv_prev"
        );
        let forcing = Forcing {
            body: s.cp.body,
            field: s.force.as_deref(),
        };
        let fc = cpu_fields(&s.plan, &s.g, &s.conv, &forcing);
        let cat = |f: &crate::domain::Fields| [f.drho.clone(), f.ux.clone(), f.uy.clone()].concat();
        let fluid: Vec<usize> = (0..d.nx * d.ny).filter(|n| !d.solid[*n]).collect();
        let m = compare(
            "fields",
            &cat(&fg),
            &cat(&fc),
            3,
            Some(&fluid),
            &node_label(d.nx),
            TOL,
        )
        .unwrap_or_else(|e| panic!("[{name}] {e}"));
        eprintln!("fields [{name}]: max rel diff {:.3e}", m.max_rel);
        for n in 0..d.nx * d.ny {
            if d.solid[n] {
                assert!(
                    fg.drho[n] == 0.0 && fg.ux[n] == 0.0 && fg.uy[n] == 0.0,
                    "[{name}] solid {n} not zero"
                );
            }
        }
    }
}

/// The comparison can fail: a stream_collide whose diagonal weight e5 is off by 1e-5
/// (relative) must be caught by the same helper, naming kernel, node and direction.
#[test]
fn perturbed_kernel_is_caught() {
    let Some(a) = adapter("perturbed_kernel_is_caught") else {
        return;
    };
    let d = expansion(40, 24, 10, 12, 0.05, 0.8);
    let w36 = format!("{:.9e}", 1.0f64 / 36.0);
    let bad = format!("{:.9e}", (1.0f64 / 36.0) * (1.0 + 1e-5));
    let opts = GpuOptions {
        shader_patch: Some(Box::new(move |k, src: String| {
            if k == Kernel::StreamCollide {
                assert!(src.contains(&w36), "prelude weight text not found");
                src.replacen(&w36, &bad, 1)
            } else {
                src
            }
        })),
        ..Default::default()
    };
    match check_stream_collide(&a, &d, false, opts) {
        Ok(m) => panic!("perturbed stream_collide was NOT caught (max rel diff {m:e})"),
        Err(e) => {
            eprintln!("perturbed kernel caught as expected: {e}");
            assert!(
                e.contains("kernel stream_collide")
                    && e.contains("node")
                    && e.contains("direction")
            );
        }
    }
    // and the unperturbed kernel passes the same check
    check_stream_collide(&a, &d, false, GpuOptions::default()).unwrap();
}
