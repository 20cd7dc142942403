//! The marker kernels (`interpolate`, `spread`) against their CPU twins on random
//! explicit stencils, and spreading's bitwise reproducibility.

use super::support::*;
use super::{domains, setup, TOL};
use crate::backend::cpu::common::Forcing;
use crate::backend::cpu::interpolate::interpolate as cpu_interpolate;
use crate::backend::cpu::spread::spread as cpu_spread;
use crate::backend::gpu::{GpuBackend, GpuOptions, Kernel};
use crate::backend::Backend;
use crate::domain::Domain;
use crate::ib::{Probe, Stencils};
use rand::{Rng, SeedableRng};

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

fn probes_cm(p: &[Probe]) -> Vec<f64> {
    let n = p.len();
    let mut v = vec![0.0; 6 * n];
    for (k, q) in p.iter().enumerate() {
        let c = q.values();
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

/// Random points of `d` with their MLS stencils (points without a fluid node in
/// their support left out), some of them on lattice lines and some near edges.
fn mls_points(d: &Domain, n: usize, seed: u64) -> (Stencils, Vec<[f64; 2]>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut xy = Vec::new();
    while xy.len() < n {
        let mut p = [
            rng.gen_range(-0.5..d.nx as f64 - 0.5),
            rng.gen_range(-0.5..d.ny as f64 - 0.5),
        ];
        if xy.len() % 5 == 0 {
            p[xy.len() % 2] = p[xy.len() % 2].round();
        }
        if crate::ib::build_stencils(crate::ib::TransferKernel::Mls, &[p], d).is_ok() {
            xy.push(p);
        }
    }
    let st = crate::ib::build_stencils(crate::ib::TransferKernel::Mls, &xy, d).unwrap();
    (st, xy)
}

#[test]
fn interpolate_at_positions_weighs_every_support_on_the_device_and_matches_cpu() {
    let Some(a) = adapter("interpolate_at_positions_weighs_every_support_on_the_device") else {
        return;
    };
    for (name, d) in domains() {
        let mut s = setup(&a, &d, 41, true, GpuOptions::default());
        let forcing = Forcing {
            body: s.cp.body,
            field: s.force.as_deref(),
        };
        let (st, xy) = mls_points(&d, 60, 11);
        let at = crate::ib::ReadAt {
            xy: &xy,
            kernel: crate::ib::TransferKernel::Mls,
        };
        let pc = cpu_interpolate(&s.plan, &d.solid, &s.g, &s.conv, &forcing, d.tau, &st);
        let pg = s.gpu.interpolate_at(&st, at);
        let m = compare(
            "interpolate_at",
            &probes_cm(&pg),
            &probes_cm(&pc),
            6,
            None,
            &|p| format!("point {p} at {:?}", xy[p % xy.len()]),
            // the cut supports' weights are the device's f32 fit (MLS_TOL), not one
            // rounding of the host's
            MLS_TOL,
        )
        .unwrap_or_else(|e| panic!("[{name}] {e}"));
        // the device's own weights: with the host's zeroed, every point reads the
        // same, those whose support is whole (16 or 9 entries here) and those a wall
        // or solid cuts (the MLS fit on the device)
        let mut zeroed = st.clone();
        zeroed.weight.iter_mut().for_each(|w| *w = 0.0);
        let pz = s.gpu.interpolate_at(&zeroed, at);
        let mut whole = 0;
        for p in 0..st.len() {
            let n = st.start[p + 1] - st.start[p];
            let per = |c: f64| if c.fract() == 0.0 { 3 } else { 4 };
            whole += (n == per(xy[p][0]) * per(xy[p][1])) as usize;
            assert_eq!(
                pz[p], pg[p],
                "[{name}] point {p}: weights from the position"
            );
        }
        assert!(
            whole > 0 && whole < st.len(),
            "[{name}] both kinds of points"
        );
        eprintln!(
            "interpolate_at [{name}, MLS at {} points, {whole} whole, all weighed on the device]: max rel diff {:.3e}",
            st.len(),
            m.max_rel
        );
    }
}

/// The expansion of [`mls_cut`]: a channel 10 wide for x < 12 between solid blocks,
/// walls at the bottom and top rows' edges of the reservoir.
fn cut_domain() -> Domain {
    let mut d = expansion(40, 24, 10, 12, 0.05, 0.8);
    d.body_force = [1e-5, -2e-5];
    d
}

/// Points whose MLS supports walls or solids cut, in three kinds: next to the
/// reservoir's bottom and top walls, next to the channel's solid blocks and their
/// corner, and supports with one fluid row left (a singular moment matrix: the
/// normalised weights), and a few whole ones.
fn mls_cut(d: &Domain) -> Vec<[f64; 2]> {
    let pts = vec![
        // walls (y = 0 and y = 23 are the edge rows)
        [30.37, 0.3],
        [21.8, 0.9],
        [33.1, 22.6],
        [25.45, 0.0],
        // solids: the channel's lower and upper blocks, the step's corner
        [6.41, 7.6],
        [3.2, 16.35],
        [12.3, 5.2],
        [11.6, 18.9],
        // one fluid row (y = 7) in the support: singular, normalised weights
        [5.3, 5.1],
        [8.75, 5.4],
        // whole
        [20.3, 11.7],
        [6.05, 12.2],
    ];
    for p in &pts {
        crate::ib::build_stencils(crate::ib::TransferKernel::Mls, &[*p], d).unwrap();
    }
    pts
}

/// The f32 tolerance of the device's MLS against `ib::mls` (f64): each weight
/// carries the rounding of the weight function (a square root and a few products:
/// some ulp of 1), of the moment sums over at most 16 entries and of the 2 x 2
/// solve, about 8 ulp (1e-6) for the fits here; a value sums 16 of them, so it
/// is within 16 x 1e-6 of the f64 one relative to the field's magnitude, about
/// 2e-5. (The uploaded weights' 1e-6 is one rounding per weight.)
const MLS_TOL: f64 = 2e-5;

/// Read and spread at [`mls_cut`]'s points with the device's weights (the host's
/// zeroed: none go up) against the CPU's interpolation and spread with `ib`'s MLS
/// stencils; the largest relative differences, or the first that exceeds
/// [`MLS_TOL`]. Checks the bytes that go up on the way: none of them weights.
fn device_mls_against_ib(a: &wgpu::Adapter, opts: GpuOptions) -> Result<(f64, f64), String> {
    let d = cut_domain();
    let xy = mls_cut(&d);
    let st = crate::ib::build_stencils(crate::ib::TransferKernel::Mls, &xy, &d).unwrap();
    let np = xy.len();
    let cut = (0..np)
        .filter(|&p| st.start[p + 1] - st.start[p] != 16)
        .count();
    assert_eq!(cut, np - 2, "every point but the last two is cut");
    let mut s = setup(a, &d, 43, true, opts);
    let forcing = Forcing {
        body: s.cp.body,
        field: s.force.as_deref(),
    };
    let at = crate::ib::ReadAt {
        xy: &xy,
        kernel: crate::ib::TransferKernel::Mls,
    };
    let mut zeroed = st.clone();
    zeroed.weight.iter_mut().for_each(|w| *w = 0.0);
    let pc = cpu_interpolate(&s.plan, &d.solid, &s.g, &s.conv, &forcing, d.tau, &st);
    let pg = s.gpu.interpolate_at(&zeroed, at);
    // the same nodes again: only the offsets go up
    let q0 = s.gpu.queue_stats();
    let again = s.gpu.interpolate_at(&zeroed, at);
    let up = s.gpu.queue_stats().since(&q0).bytes_up;
    assert_eq!(up, 8 * np as u64, "read: 8 bytes a point, no weights");
    assert_eq!(again, pg);
    let read = compare(
        "interpolate at cut supports",
        &probes_cm(&pg),
        &probes_cm(&pc),
        6,
        None,
        &|p| format!("point {p} at {:?}", xy[p % np]),
        MLS_TOL,
    )?;
    // the spread: the device recovers each point from the stencil's weights
    let forces: Vec<[f64; 2]> = (0..np)
        .map(|k| [1e-4 * (k as f64 - 5.5), 2e-4 - 3e-5 * k as f64])
        .collect();
    let nodes = d.nx * d.ny;
    let mut cpu_force = vec![0f32; 2 * nodes];
    cpu_spread(&mut cpu_force, &[], &st, &forces);
    s.gpu.set_marker_forces(&st, &forces);
    let q0 = s.gpu.queue_stats();
    s.gpu.set_marker_forces(&st, &forces);
    let up = s.gpu.queue_stats().since(&q0).bytes_up;
    assert_eq!(up, 16 * np as u64, "spread: force and offset, no weights");
    let fg = s.gpu.buffer("force");
    let cm = |f: &[f32]| -> Vec<f64> {
        (0..2)
            .flat_map(|c| (0..nodes).map(move |n| f[2 * n + c] as f64))
            .collect()
    };
    let touched: Vec<usize> = st.node.iter().map(|&n| n as usize).collect();
    let spread = compare(
        "spread at cut supports",
        &cm(&fg),
        &cm(&cpu_force),
        2,
        Some(&touched),
        &node_label(d.nx),
        MLS_TOL,
    )?;
    // a coupled step at those points (read and spread, the side job's stencils the
    // same): on the same nodes, 8 bytes a read point and 16 a marker, no weights
    let side = |dom: &Domain, _: &dyn crate::backend::HostPool| {
        let read = crate::ib::build_stencils(crate::ib::TransferKernel::Mls, &xy, dom).ok()?;
        Some(crate::backend::beside::NextStencils { read, spread: None })
    };
    let step = |gpu: &mut GpuBackend| {
        use crate::backend::beside::ReadAfter;
        use crate::backend::{Beside, Done};
        let job = ReadAfter {
            spread: &st,
            forces: &forces,
            n: 1,
            at: Some(at),
            side: &side,
        };
        match gpu.step_beside(Beside::ReadAfter(job)).done {
            Done::Read(r) => r,
            other => panic!("a read after the step: {other:?}"),
        }
    };
    let _ = step(&mut s.gpu);
    let q0 = s.gpu.queue_stats();
    let (next, _) = step(&mut s.gpu).unwrap();
    let q = s.gpu.queue_stats().since(&q0);
    assert_eq!(next, st);
    // (the point on a lattice line has its stencil built first, `reads::settled`:
    // the same nodes, so nothing more goes up)
    assert_eq!((q.coupled, q.rebuilt, q.rereads), (1, 1, 0), "{q:?}");
    assert_eq!(
        q.bytes_up,
        16 * np as u64 + 8 * np as u64,
        "coupled step: {q:?}"
    );
    Ok((read.max_rel, spread.max_rel))
}

#[test]
fn device_mls_at_cut_supports_matches_ib_mls() {
    let Some(a) = adapter("device_mls_at_cut_supports_matches_ib_mls") else {
        return;
    };
    let (read, spread) =
        device_mls_against_ib(&a, GpuOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("device MLS at cut supports: read max rel diff {read:.3e}, spread {spread:.3e}");
}

/// The comparison above can fail: the fit's constant term off by 1e-3 of its
/// correction, or no fallback where the moment matrix is singular.
#[test]
fn perturbed_device_mls_is_caught() {
    let Some(a) = adapter("perturbed_device_mls_is_caught") else {
        return;
    };
    let patches = [
        ("1.0 / s0 + dot(m, g)", "1.0 / s0 + 0.999 * dot(m, g)"),
        ("abs(det) > 1e-10 * s0 * s0", "abs(det) > 0.0"),
    ];
    for (from, to) in patches {
        let opts = GpuOptions {
            shader_patch: Some(Box::new(move |k, src: String| {
                if !matches!(k, Kernel::Spread | Kernel::Interpolate) {
                    return src;
                }
                assert!(src.contains(from), "{from} not in the shader");
                src.replacen(from, to, 1)
            })),
            ..Default::default()
        };
        match device_mls_against_ib(&a, opts) {
            Ok(m) => panic!("{to}: not caught ({m:?})"),
            Err(e) => eprintln!("{to}: caught: {e}"),
        }
    }
}

/// The `peskin4` kernel's cut supports: the device normalises the 4-point weights
/// over the nodes left, as `ib` does (none go up).
#[test]
fn device_normalised_peskin4_at_cut_supports_matches_ib() {
    let Some(a) = adapter("device_normalised_peskin4_at_cut_supports_matches_ib") else {
        return;
    };
    let d = cut_domain();
    let xy = mls_cut(&d);
    let k = crate::ib::TransferKernel::Peskin4;
    let st = crate::ib::build_stencils(k, &xy, &d).unwrap();
    let mut s = setup(&a, &d, 47, true, GpuOptions::default());
    let forcing = Forcing {
        body: s.cp.body,
        field: s.force.as_deref(),
    };
    let mut zeroed = st.clone();
    zeroed.weight.iter_mut().for_each(|w| *w = 0.0);
    let pc = cpu_interpolate(&s.plan, &d.solid, &s.g, &s.conv, &forcing, d.tau, &st);
    let pg = s
        .gpu
        .interpolate_at(&zeroed, crate::ib::ReadAt { xy: &xy, kernel: k });
    let m = compare(
        "interpolate at cut supports (peskin4)",
        &probes_cm(&pg),
        &probes_cm(&pc),
        6,
        None,
        &|p| format!("point {p} at {:?}", xy[p % xy.len()]),
        // one division more than a whole support's weight: within MLS_TOL's bound
        MLS_TOL,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "device peskin4 at cut supports: max rel diff {:.3e}",
        m.max_rel
    );
}
