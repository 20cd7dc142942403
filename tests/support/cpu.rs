//! Helpers of the CPU tests: seeded random states, backends holding them, test
//! domains, totals, runs to steady state and the Poiseuille profile.
#![allow(dead_code)]

use capflow::backend::cpu::{CpuBackend, CpuReal};
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Fields};
use capflow::lattice::{equilibrium, Q};
use rand::{Rng, SeedableRng};

/// A seeded generator, so failures reproduce.
pub fn rng(seed: u64) -> rand::rngs::StdRng {
    rand::rngs::StdRng::seed_from_u64(seed)
}

/// Random shifted populations near a random equilibrium at every fluid node (solid: 0).
pub fn random_state(d: &Domain, seed: u64, amp: f64) -> Vec<f64> {
    let mut r = rng(seed);
    let nodes = d.nx * d.ny;
    let mut g = vec![0.0; Q * nodes];
    for n in 0..nodes {
        if d.solid[n] {
            continue;
        }
        let eq = equilibrium(
            r.gen_range(-amp..amp),
            [r.gen_range(-amp..amp), r.gen_range(-amp..amp)],
        );
        for i in 0..Q {
            g[i * nodes + n] = eq[i] + r.gen_range(-0.1 * amp..0.1 * amp);
        }
    }
    g
}

/// A backend whose populations were replaced by `g` (f64, `g[i * nodes + n]`).
pub fn backend_with<R: CpuReal>(d: &Domain, threads: usize, g: &[f64]) -> CpuBackend<R> {
    let mut b = CpuBackend::<R>::new(d, threads);
    let mut s = b.save_state();
    s.g.copy_from_slice(g);
    b.load_state(&s);
    b
}

/// Fully periodic box.
pub fn periodic_box(nx: usize, ny: usize, tau: f64) -> Domain {
    Domain::new_box(nx, ny, [EdgeBc::Periodic; 4], tau)
}

/// Periodic in x, the given conditions at the bottom and top.
pub fn channel_x_periodic(nx: usize, ny: usize, bottom: EdgeBc, top: EdgeBc, tau: f64) -> Domain {
    Domain::new_box(
        nx,
        ny,
        [EdgeBc::Periodic, EdgeBc::Periodic, bottom, top],
        tau,
    )
}

/// Total density deviation and momentum (sum of j, from the stored post-collision
/// populations).
pub fn totals(g: &[f64], nodes: usize) -> (f64, f64, f64) {
    let (mut m, mut jx, mut jy) = (0.0, 0.0, 0.0);
    for i in 0..Q {
        let e = capflow::lattice::E[i];
        for n in 0..nodes {
            let v = g[i * nodes + n];
            m += v;
            jx += v * e[0] as f64;
            jy += v * e[1] as f64;
        }
    }
    (m, jx, jy)
}

/// Step until the velocity field changes by less than `tol` (max abs per `every`
/// steps) or `max_steps` are done; returns the fields and the steps taken.
pub fn run_to_steady<B: Backend>(b: &mut B, every: u64, tol: f64, max_steps: u64) -> (Fields, u64) {
    let mut prev = b.fields();
    let mut done = 0;
    while done < max_steps {
        b.step(every);
        done += every;
        let f = b.fields();
        let ch =
            f.ux.iter()
                .zip(&prev.ux)
                .chain(f.uy.iter().zip(&prev.uy))
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        prev = f;
        if ch < tol {
            break;
        }
    }
    (prev, done)
}

/// Plane Poiseuille with walls half a spacing beyond nodes 0 and h-1: the velocity
/// at node row `y` of a channel `h` rows wide peaking at `u_max`.
pub fn parabola(u_max: f64, h: usize, y: usize) -> f64 {
    let (s, h) = (y as f64 + 0.5, h as f64);
    4.0 * u_max * s * (h - s) / (h * h)
}
