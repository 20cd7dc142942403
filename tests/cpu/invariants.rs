//! Invariants of the CPU step: mass and momentum on a periodic box from random input,
//! exact momentum gain under a body force, the uniform equilibrium as a fixpoint, and
//! f32 against f64 on a short channel run.

use crate::support::cpu::*;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Profile};

#[test]
fn step_conserves_mass_and_momentum_on_a_periodic_box() {
    let d = periodic_box(40, 30, 0.6);
    let nodes = d.nx * d.ny;
    let g = random_state(&d, 20, 0.05);
    let mut b = backend_with::<f64>(&d, 2, &g);
    let t0 = totals(&g, nodes);
    b.step(100);
    let s = b.save_state();
    let t1 = totals(&s.g, nodes);
    assert!((t1.0 - t0.0).abs() < 1e-12, "mass {} -> {}", t0.0, t1.0);
    assert!(
        (t1.1 - t0.1).abs() < 1e-12,
        "momentum x {} -> {}",
        t0.1,
        t1.1
    );
    assert!(
        (t1.2 - t0.2).abs() < 1e-12,
        "momentum y {} -> {}",
        t0.2,
        t1.2
    );
    // and the state did change
    let ch =
        s.g.iter()
            .zip(&g)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    assert!(ch > 1e-3, "state hardly changed ({ch})");
}

#[test]
fn body_force_adds_exactly_f_per_node_per_step() {
    let mut d = periodic_box(24, 16, 0.9);
    d.body_force = [3e-5, -1e-5];
    let nodes = d.nx * d.ny;
    let g = random_state(&d, 21, 0.02);
    let mut b = backend_with::<f64>(&d, 1, &g);
    let t0 = totals(&g, nodes);
    b.step(50);
    let t1 = totals(&b.save_state().g, nodes);
    let want = [
        t0.1 + 50.0 * nodes as f64 * 3e-5,
        t0.2 - 50.0 * nodes as f64 * 1e-5,
    ];
    assert!((t1.0 - t0.0).abs() < 1e-12, "mass {} -> {}", t0.0, t1.0);
    assert!(
        (t1.1 - want[0]).abs() < 1e-11,
        "momentum x {} vs {}",
        t1.1,
        want[0]
    );
    assert!(
        (t1.2 - want[1]).abs() < 1e-11,
        "momentum y {} vs {}",
        t1.2,
        want[1]
    );
}

#[test]
fn uniform_equilibrium_is_a_fixpoint() {
    for edges in [
        [EdgeBc::Periodic; 4],
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::ZeroGradient,
            EdgeBc::Convective,
        ],
    ] {
        let mut d = Domain::new_box(20, 12, edges, 0.7);
        let u = [0.03, 0.01];
        d.init_u = Some(vec![u; 240]);
        d.init_drho = Some(vec![0.01; 240]);
        let mut b = CpuBackend::<f64>::new(&d, 2);
        let g0 = b.save_state().g;
        b.step(25);
        let g1 = b.save_state().g;
        let dev = g0
            .iter()
            .zip(&g1)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(dev < 1e-16, "{edges:?}: uniform equilibrium moved by {dev}");
    }
}

#[test]
fn f32_and_f64_agree_on_a_short_channel_run() {
    let mut d = Domain::channel(120, 41);
    for y in 0..12 {
        for x in 0..30 {
            d.solid[y * 120 + x] = true;
        }
    }
    d.edges[1] = EdgeBc::Convective;
    d.edges[0] = EdgeBc::Velocity {
        u_max: 0.05,
        profile: Profile::Parabolic,
    };
    let mut a = CpuBackend::<f32>::new(&d, 2);
    let mut b = CpuBackend::<f64>::new(&d, 2);
    a.step(400);
    b.step(400);
    let (fa, fb) = (a.fields(), b.fields());
    let du = fa
        .ux
        .iter()
        .zip(&fb.ux)
        .chain(fa.uy.iter().zip(&fb.uy))
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let dr = fa
        .drho
        .iter()
        .zip(&fb.drho)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let umax = fb.ux.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "f32 vs f64 after 400 steps: max |du| = {du:.2e} (u_max {umax:.3}), max |drho| = {dr:.2e}"
    );
    assert!(umax > 0.04, "the flow developed");
    assert!(du < 1e-6, "f32 and f64 velocities differ by {du}");
    assert!(dr < 1e-6, "f32 and f64 densities differ by {dr}");
}

/// At the paper's Mach numbers (u_max ~ 1.7e-4) the shifted f32 populations still
/// carry the velocity to a small relative error (measured 3.8e-6 of u_max).
#[test]
fn f32_keeps_the_velocity_at_the_papers_mach_number() {
    let mut d = Domain::channel(100, 21);
    d.tau = 1.0;
    d.edges[0] = EdgeBc::Velocity {
        u_max: 1.7e-4,
        profile: Profile::Parabolic,
    };
    d.edges[1] = EdgeBc::Convective;
    let mut a = CpuBackend::<f32>::new(&d, 1);
    let mut b = CpuBackend::<f64>::new(&d, 1);
    a.step(3000);
    b.step(3000);
    assert!(
        a.force_field().is_none(),
        "a fluid-only run has no force field"
    );
    let (fa, fb) = (a.fields(), b.fields());
    let umax = fb.ux.iter().cloned().fold(0.0, f64::max);
    let du = fa
        .ux
        .iter()
        .zip(&fb.ux)
        .chain(fa.uy.iter().zip(&fb.uy))
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "f32 vs f64 at u_max 1.7e-4 after 3000 steps: max |du| / u_max = {:.2e}",
        du / umax
    );
    assert!(umax > 1.5e-4, "the flow developed (u_max {umax:.3e})");
    assert!(
        du / umax < 1e-3,
        "f32 velocity error {:.3e} of u_max",
        du / umax
    );
}
