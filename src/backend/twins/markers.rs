//! The marker kernels (`interpolate`, `spread`) against their CPU twins on random
//! explicit stencils, and spreading's bitwise reproducibility.

use super::support::*;
use super::{domains, setup, TOL};
use crate::backend::cpu::common::Forcing;
use crate::backend::cpu::interpolate::interpolate as cpu_interpolate;
use crate::backend::cpu::spread::spread as cpu_spread;
use crate::backend::gpu::{GpuBackend, GpuOptions};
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
fn interpolate_at_positions_weighs_whole_supports_on_the_device_and_matches_cpu() {
    let Some(a) = adapter("interpolate_at_positions_weighs_whole_supports_on_the_device") else {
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
            TOL,
        )
        .unwrap_or_else(|e| panic!("[{name}] {e}"));
        // the device's own weights: with the uploaded ones zeroed, the points whose
        // support is whole (16 or 9 entries here, no wall or solid cut) read the same
        let mut zeroed = st.clone();
        zeroed.weight.iter_mut().for_each(|w| *w = 0.0);
        let pz = s.gpu.interpolate_at(&zeroed, at);
        let mut whole = 0;
        for p in 0..st.len() {
            let n = st.start[p + 1] - st.start[p];
            let per = |c: f64| if c.fract() == 0.0 { 3 } else { 4 };
            if n == per(xy[p][0]) * per(xy[p][1]) {
                whole += 1;
                assert_eq!(
                    pz[p], pg[p],
                    "[{name}] point {p}: weights from the position"
                );
            } else {
                assert_eq!(
                    pz[p],
                    Probe::default(),
                    "[{name}] point {p}: uploaded weights"
                );
            }
        }
        assert!(
            whole > 0 && whole < st.len(),
            "[{name}] both kinds of points"
        );
        eprintln!(
            "interpolate_at [{name}, MLS at {} points, {whole} weighed on the device]: max rel diff {:.3e}",
            st.len(),
            m.max_rel
        );
    }
}
