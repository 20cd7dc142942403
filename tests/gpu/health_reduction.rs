//! The stability check reduced on the GPU (`shaders/health.wgsl`) against its CPU twin
//! (`domain::health::check_limits` on the same backend's fields, the default
//! `Backend::health`): the same first node and invariant, for NaN, the density band,
//! the Mach limit, near misses of the Mach pre-test, and a clean state; and against
//! the CPU backend on the same populations for the clear-cut breaches. Skips where no
//! adapter exists; fails instead under CI.

use crate::support::gpu as support;

use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::{Backend, State};
use capflow::domain::health::check_limits;
use capflow::domain::Domain;
use support::*;

fn twin(gpu: &mut GpuBackend, band: f64, mach: f64) -> Option<capflow::domain::health::Breach> {
    let f = gpu.fields();
    check_limits(&gpu.domain().clone(), &f, band, mach)
}

/// Node and invariant, and the values' bits (NaN compares equal to itself here).
fn key(b: &Option<capflow::domain::health::Breach>) -> Option<(usize, usize, String, [u64; 3])> {
    b.as_ref().map(|b| {
        (
            b.x,
            b.y,
            b.invariant.clone(),
            [b.rho.to_bits(), b.u[0].to_bits(), b.u[1].to_bits()],
        )
    })
}

fn domains() -> Vec<(&'static str, Domain)> {
    vec![
        ("expansion", expansion(40, 24, 10, 12, 0.05, 0.8)),
        ("box_mixed", box_mixed(20, 16)),
    ]
}

/// A fluid bulk node at about fraction `t` of the lattice.
fn bulk_node(d: &Domain, t: f64) -> usize {
    let n0 = (t * (d.nx * d.ny) as f64) as usize;
    (n0..d.nx * d.ny)
        .find(|&n| {
            let (x, y) = (n % d.nx, n / d.nx);
            x > 1
                && y > 1
                && x + 2 < d.nx
                && y + 2 < d.ny
                && (0..9).all(|k| {
                    let (dx, dy) = (k % 3, k / 3);
                    !d.solid[(y + dy - 1) * d.nx + x + dx - 1]
                })
        })
        .expect("a bulk node")
}

#[test]
fn gpu_health_reports_the_cpu_checks_first_node() {
    let Some(a) = adapter("gpu_health_reports_the_cpu_checks_first_node") else {
        return;
    };
    for (name, d) in domains() {
        let nodes = d.nx * d.ny;
        let mut gpu = GpuBackend::new(&d, &a).unwrap();
        let conv_slots = gpu.save_state().extra.len() / 3;
        let (g, conv) = random_state(&d, conv_slots, &mut uniform(7));
        // the f32 populations as a state (exact both ways)
        let set = |gpu: &mut GpuBackend, g: &[f32]| {
            gpu.load_state(&State {
                step: 0,
                g: widen(g),
                extra: widen(&conv),
            })
        };
        let limits = [(0.1, 0.3), (0.1, f64::INFINITY), (1.0, 1.0)];
        // clean state
        set(&mut gpu, &g);
        for (band, mach) in limits {
            assert_eq!(gpu.health(band, mach), None, "[{name}] clean state flagged");
            assert_eq!(twin(&mut gpu, band, mach), None);
        }
        // a Mach breach, then a density breach, then a NaN, at increasing nodes: the
        // limits decide which comes first
        let (nm, nd, nn) = (bulk_node(&d, 0.3), bulk_node(&d, 0.5), bulk_node(&d, 0.7));
        let mut bad = g.clone();
        // e_1 from the left and e_3 from the right neighbour stream into nm: j_x + 0.3,
        // drho unchanged
        bad[nodes + nm - 1] += 0.15;
        bad[3 * nodes + nm + 1] -= 0.15;
        bad[nd] += 0.5; // rest population: drho + 0.5
        bad[nn] = f32::NAN;
        set(&mut gpu, &bad);
        let mut cpu = CpuBackend::<f32>::new(&d, 2);
        cpu.load_state(&gpu.save_state());
        for (band, mach, want) in [
            (0.1, 0.3, "Mach"),
            (0.1, f64::INFINITY, "rho outside"),
            (1.0, f64::INFINITY, "NaN"),
        ] {
            let got = gpu.health(band, mach);
            let b = got.clone().expect("breach found");
            assert!(
                b.invariant.starts_with(want),
                "[{name}] band {band} mach {mach}: {b:?}, expected {want}"
            );
            assert_eq!(
                key(&got),
                key(&twin(&mut gpu, band, mach)),
                "[{name}] GPU vs twin"
            );
            let c = cpu.health(band, mach).expect("CPU backend breach");
            assert_eq!((c.x, c.y), (b.x, b.y), "[{name}] GPU vs CPU backend node");
            assert_eq!(c.invariant, b.invariant);
        }
        // Mach near misses: just above the largest Mach number nothing breaches (the
        // f32 pre-test flags candidates that the f64 re-check clears); just below it
        // the node with the largest Mach number does
        set(&mut gpu, &g);
        let f = gpu.fields();
        let (mut mmax, mut at) = (0.0, 0);
        for n in 0..nodes {
            let m = capflow::lattice::units::Units::mach(f.ux[n].hypot(f.uy[n]));
            if !d.solid[n] && m > mmax {
                (mmax, at) = (m, n);
            }
        }
        for (lim, first) in [
            (mmax * (1.0 + 2e-6), None),
            (mmax * (1.0 - 1e-12), Some(at)),
        ] {
            let got = gpu.health(1.0, lim);
            assert_eq!(got, twin(&mut gpu, 1.0, lim), "[{name}] near miss {lim}");
            assert_eq!(got.map(|b| b.y * d.nx + b.x), first, "[{name}] limit {lim}");
        }
    }
}

#[test]
fn gpu_health_reads_back_a_few_bytes() {
    let Some(a) = adapter("gpu_health_reads_back_a_few_bytes") else {
        return;
    };
    let d = expansion(40, 24, 10, 12, 0.05, 0.8);
    let mut gpu = GpuBackend::new(&d, &a).unwrap();
    gpu.step(5);
    let s0 = gpu.queue_stats();
    assert_eq!(gpu.health(0.1, 0.3), None);
    let s = gpu.queue_stats().since(&s0);
    assert!(
        s.bytes_down <= 16,
        "health read back {} bytes",
        s.bytes_down
    );
    assert_eq!(s.submits, 1, "one submission: fields + reduction + copy");
    let s0 = gpu.queue_stats();
    let _ = gpu.fields();
    let full = gpu.queue_stats().since(&s0).bytes_down;
    assert!(
        full >= 12 * (d.nx * d.ny) as u64,
        "fields read back {full} bytes"
    );
}
