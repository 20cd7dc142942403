//! Every WGSL kernel against its CPU twin (`backend::cpu::*`, f32) on random non-zero
//! input, one step: max relative difference <= 1e-6. Plus: a perturbed kernel is
//! caught by the same comparison, spreading is bit-reproducible, adapter selection.
//! Skips (with a reason) where no adapter exists; fails instead under CI.

#[path = "support/gpu.rs"]
mod support;

use capflow::backend::cpu::boundary::{boundary, Forcing};
use capflow::backend::cpu::fields::fields as cpu_fields;
use capflow::backend::cpu::interpolate::interpolate as cpu_interpolate;
use capflow::backend::cpu::spread::spread as cpu_spread;
use capflow::backend::cpu::stream_collide::{stream_collide, Collision};
use capflow::backend::gpu::{DeltaKind, GpuBackend, GpuOptions, Kernel};
use capflow::backend::plan::Plan;
use capflow::backend::{Backend, BackendKind, Probe, Stencils};
use capflow::domain::Domain;
use capflow::lattice::Q;
use rand::{Rng, SeedableRng};
use support::*;

const TOL: f64 = 1e-6;

fn domains() -> Vec<(&'static str, Domain)> {
    let mut e = expansion(40, 24, 10, 12, 0.05, 0.8);
    e.body_force = [1e-5, -2e-5];
    vec![
        ("expansion", e),
        ("box_mixed", box_mixed(20, 16)),
        ("periodic_couette", periodic_couette(18, 12)),
        ("open_corners", open_corners(16, 12)),
    ]
}

/// Open edges meeting at every corner (the corner rule's ordering of two open edges):
/// velocity left, convective right, pressure bottom, zero gradient top.
fn open_corners(nx: usize, ny: usize) -> Domain {
    use capflow::domain::{EdgeBc, Profile};
    let mut d = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Velocity {
                u_max: 0.03,
                profile: Profile::Uniform,
            },
            EdgeBc::Convective,
            EdgeBc::Pressure { rho: 0.998 },
            EdgeBc::ZeroGradient,
        ],
        0.75,
    );
    d.body_force = [1e-6, 3e-6];
    d
}

struct Setup {
    gpu: GpuBackend,
    plan: Plan<f32>,
    cp: Collision<f32>,
    g: Vec<f32>,
    conv: Vec<f32>,
    force: Option<Vec<f32>>,
}

fn setup(a: &wgpu::Adapter, d: &Domain, seed: u64, with_force: bool, opts: GpuOptions) -> Setup {
    let mut gpu = GpuBackend::with_options(d, a, opts).expect("gpu backend");
    // canonical layout g[i * nodes + n], as the GPU stores it
    let plan = Plan::<f32>::new(d);
    assert_eq!(plan.stride, d.nx * d.ny);
    assert_eq!(plan.conv_nodes, gpu.conv_slots(), "convective slot count");
    let (g, conv) = random_state(d, gpu.conv_slots(), seed);
    gpu.upload_raw(&g, &conv);
    let force = with_force.then(|| random_force(d.nx * d.ny, seed + 1));
    if let Some(f) = &force {
        gpu.upload_force_field(f);
    }
    Setup {
        gpu,
        plan,
        cp: Collision::<f32>::new(d.tau, d.body_force),
        g,
        conv,
        force,
    }
}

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
        let cat =
            |f: &capflow::domain::Fields| [f.drho.clone(), f.ux.clone(), f.uy.clone()].concat();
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

fn random_stencils(d: &Domain, points: usize, seed: u64) -> (Stencils, Vec<[f64; 2]>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut st = Stencils {
        start: vec![0],
        ..Default::default()
    };
    let mut forces = Vec::new();
    for _ in 0..points {
        let cx = rng.gen_range(1..d.nx - 2);
        let cy = rng.gen_range(1..d.ny - 2);
        for dy in 0..3 {
            for dx in 0..3 {
                st.node.push(((cy + dy - 1) * d.nx + cx + dx - 1) as u32);
                st.weight.push(rng.gen_range(0.01..0.2));
            }
        }
        st.start.push(st.node.len() as u32);
        forces.push([rng.gen_range(-1e-3..1e-3), rng.gen_range(-1e-3..1e-3)]);
    }
    (st, forces)
}

fn random_points(d: &Domain, n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                rng.gen_range(0.0..(d.nx - 1) as f64),
                rng.gen_range(0.0..(d.ny - 1) as f64),
            ]
        })
        .collect()
}

fn probes_cm(p: &[Probe]) -> Vec<f64> {
    let n = p.len();
    let mut v = vec![0.0; 6 * n];
    for (k, q) in p.iter().enumerate() {
        let c = [
            q.drho,
            q.u[0],
            q.u[1],
            q.stress[0],
            q.stress[1],
            q.stress[2],
        ];
        for j in 0..6 {
            v[j * n + k] = c[j];
        }
    }
    v
}

#[test]
fn interpolate_matches_cpu() {
    let Some(a) = adapter("interpolate_matches_cpu") else {
        return;
    };
    for (name, d) in domains() {
        let mut s = setup(&a, &d, 41, true, GpuOptions::default());
        let forcing = Forcing {
            body: s.cp.body,
            field: s.force.as_deref(),
        };
        let (st, _) = random_stencils(&d, 40, 5);
        let pg = s.gpu.interpolate(&st);
        let pc = cpu_interpolate(&s.plan, &d.solid, &s.g, &s.conv, &forcing, d.tau, &st);
        let m = compare(
            "interpolate",
            &probes_cm(&pg),
            &probes_cm(&pc),
            6,
            None,
            &|p| format!("point {p}"),
            TOL,
        )
        .unwrap_or_else(|e| panic!("[{name}] {e}"));
        eprintln!(
            "interpolate [{name}, explicit stencils]: max rel diff {:.3e}",
            m.max_rel
        );
        for kind in [DeltaKind::Peskin4, DeltaKind::Roma3] {
            let pts = random_points(&d, 40, 6);
            let pg = s.gpu.interpolate_delta(kind, &pts);
            let st = kind.stencils(d.nx, d.ny, &pts);
            let pc = cpu_interpolate(&s.plan, &d.solid, &s.g, &s.conv, &forcing, d.tau, &st);
            let m = compare(
                &format!("interpolate ({kind:?} in-kernel)"),
                &probes_cm(&pg),
                &probes_cm(&pc),
                6,
                None,
                &|p| format!("point {p}"),
                TOL,
            )
            .unwrap_or_else(|e| panic!("[{name}] {e}"));
            eprintln!(
                "interpolate [{name}, {kind:?} weights in-kernel]: max rel diff {:.3e}",
                m.max_rel
            );
        }
    }
}

#[test]
fn spread_matches_cpu_clears_previous_and_is_bitwise_deterministic() {
    let Some(a) = adapter("spread_matches_cpu") else {
        return;
    };
    let d = expansion(40, 24, 10, 12, 0.05, 0.8);
    let nodes = d.nx * d.ny;
    let mut gpu = GpuBackend::new(&d, &a).unwrap();
    let mut cpu_force = vec![0f32; 2 * nodes];
    let mut prev = Vec::new();
    let all: Vec<usize> = (0..nodes).collect();
    for round in 0..3u64 {
        let (st, forces) = random_stencils(&d, 25, 100 + round);
        gpu.set_marker_forces(&st, &forces);
        prev = cpu_spread(&mut cpu_force, &prev, &st, &forces);
        let fg = gpu.buffer("force");
        // component-major for the helper
        let cm = |f: &[f32]| -> Vec<f64> {
            (0..2)
                .flat_map(|c| (0..nodes).map(move |n| f[2 * n + c] as f64))
                .collect()
        };
        let m = compare(
            "spread",
            &cm(&fg),
            &cm(&cpu_force),
            2,
            Some(&all),
            &node_label(d.nx),
            TOL,
        )
        .unwrap_or_else(|e| panic!("round {round}: {e}"));
        eprintln!(
            "spread [round {round}, explicit stencils]: max rel diff {:.3e}",
            m.max_rel
        );
    }
    for kind in [DeltaKind::Peskin4, DeltaKind::Roma3] {
        let pts = random_points(&d, 30, 7);
        let forces: Vec<[f64; 2]> = pts
            .iter()
            .map(|p| [1e-3 * p[1].sin(), -1e-3 * p[0].cos()])
            .collect();
        gpu.set_marker_forces_delta(kind, &pts, &forces);
        let st = kind.stencils(d.nx, d.ny, &pts);
        prev = cpu_spread(&mut cpu_force, &prev, &st, &forces);
        let fg = gpu.buffer("force");
        let cm = |f: &[f32]| -> Vec<f64> {
            (0..2)
                .flat_map(|c| (0..nodes).map(move |n| f[2 * n + c] as f64))
                .collect()
        };
        let m = compare(
            &format!("spread ({kind:?} in-kernel)"),
            &cm(&fg),
            &cm(&cpu_force),
            2,
            Some(&all),
            &node_label(d.nx),
            TOL,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        eprintln!(
            "spread [{kind:?} weights in-kernel]: max rel diff {:.3e}",
            m.max_rel
        );
    }
    // Same input, same bits: twice on one backend and on a fresh one.
    let (st, forces) = random_stencils(&d, 60, 999);
    gpu.set_marker_forces(&st, &forces);
    let f1 = gpu.buffer("force");
    gpu.set_marker_forces(&st, &forces);
    let f2 = gpu.buffer("force");
    let mut fresh = GpuBackend::new(&d, &a).unwrap();
    fresh.set_marker_forces(&st, &forces);
    let f3 = fresh.buffer("force");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&f1),
        bits(&f2),
        "spread: same input twice gave different bits"
    );
    assert_eq!(
        bits(&f1),
        bits(&f3),
        "spread: same input on a fresh backend gave different bits"
    );
    assert!(f1.iter().any(|v| *v != 0.0));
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

#[test]
fn adapter_selection_rules() {
    let list = capflow::backend::gpu::list_adapters();
    for s in &list {
        eprintln!("adapter: {s}");
    }
    let auto = capflow::backend::gpu::select(BackendKind::Auto).unwrap();
    eprintln!("auto: {}", auto.reason);
    let hw = list.iter().any(|s| s.hardware && s.backend == "Vulkan");
    assert_eq!(
        auto.is_gpu(),
        hw,
        "auto takes the GPU exactly when a hardware Vulkan GPU exists"
    );
    if let Some(s) = &auto.adapter {
        assert!(
            s.hardware && s.device_type != "Cpu",
            "auto never takes a software adapter"
        );
        assert_eq!(s.backend, "Vulkan", "auto never takes the GL fallback");
    }
    let cpu = capflow::backend::gpu::select(BackendKind::Cpu).unwrap();
    assert!(!cpu.is_gpu());
    match capflow::backend::gpu::select(BackendKind::Gpu) {
        Ok(s) => {
            eprintln!("gpu: {}", s.reason);
            assert_eq!(s.adapter.as_ref().unwrap().backend, "Vulkan");
        }
        Err(e) => {
            eprintln!("gpu: {e}");
            assert!(
                !under_ci(),
                "CI is set and --backend gpu found no adapter: {e}"
            );
            assert!(list.iter().all(|s| s.backend != "Vulkan"));
        }
    }
}
