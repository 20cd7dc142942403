//! The TRT collision on the CPU path: body-force Poiseuille between half-way
//! bounce-back walls exact to round-off at any tau for magic = 3/16 (and not for
//! another magic, nor for BGK away from its magic tau), conservation, the threaded
//! backend against the single-thread reference step, and the fused span kernel against
//! the per-cell operator of `lattice`.

use crate::support::cpu::*;
use capflow::backend::plan::Plan;
use capflow::backend::testing::{reference_step_trt, Trt};
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Profile};
use capflow::lattice::{collide_trt_shifted, CollisionModel, E, MAGIC_EXACT_WALL, Q};

/// [`crate::poiseuille::poiseuille`] on four columns.
fn poiseuille(h: usize, tau: f64, collision: CollisionModel) -> f64 {
    crate::poiseuille::poiseuille(4, h, tau, collision)
}

#[test]
fn trt_poiseuille_is_exact_at_any_tau_with_magic_three_sixteenths() {
    for tau in [0.6, 1.0, 2.0, 3.0] {
        for h in [9, 16] {
            let e = poiseuille(h, tau, CollisionModel::trt(MAGIC_EXACT_WALL));
            eprintln!("TRT magic 3/16 h={h} tau={tau}: max rel error {e:.2e}");
            assert!(e < 1e-12, "h={h} tau={tau}: error {e:.3e}, want round-off");
        }
    }
}

#[test]
fn the_wall_moves_with_tau_for_bgk_and_for_another_magic() {
    // The exactness above is a property of magic = 3/16, not of the test: BGK at
    // tau = 3 and TRT with magic = 1/4 put the wall elsewhere (errors of O(1/h^2)).
    let bgk = poiseuille(16, 3.0, CollisionModel::default());
    let quarter = poiseuille(16, 3.0, CollisionModel::trt(0.25));
    eprintln!("h=16 tau=3: BGK error {bgk:.2e}, TRT magic 1/4 error {quarter:.2e}");
    assert!(bgk > 1e-2, "BGK at tau = 3: error {bgk:.3e}");
    assert!(
        quarter > 1e-4,
        "TRT magic 1/4 at tau = 3: error {quarter:.3e}"
    );
}

/// A small domain with every edge rule the paper's scene uses, solids and a force.
fn mixed(tau: f64) -> Domain {
    let mut d = Domain::new_box(
        36,
        20,
        [
            EdgeBc::Velocity {
                u_max: 0.03,
                profile: Profile::Parabolic,
            },
            EdgeBc::Convective,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: 0.01 },
        ],
        tau,
    );
    for y in 0..6 {
        for x in 0..10 {
            d.solid[y * 36 + x] = true;
        }
    }
    d.solid[10 * 36 + 20] = true;
    d.body_force = [2e-6, -1e-6];
    d.collision = CollisionModel::trt(MAGIC_EXACT_WALL);
    d
}

#[test]
fn threaded_backend_matches_the_reference_step_and_thread_count_changes_no_bit() {
    for tau in [0.53, 2.5] {
        let d = mixed(tau);
        let g = random_state(&d, 5, 0.02);
        let mut one = backend_with::<f64>(&d, 1, &g);
        let mut three = backend_with::<f64>(&d, 3, &g);
        let s0 = one.save_state();
        // a per-node field on every node, like a spread marker force
        one.step(1);
        three.step(1);
        let (a, b) = (one.save_state(), three.save_state());
        assert_eq!(a.g, b.g, "tau {tau}: 1 and 3 threads differ");
        // reference: canonical layout, one thread
        let plan = Plan::<f64>::new(&d);
        let nodes = d.nx * d.ny;
        let mut dst = vec![0.0; Q * nodes];
        let mut conv = s0.extra.clone();
        let t = Trt::<f64>::new(d.tau, d.collision.magic, d.body_force);
        reference_step_trt(&plan, &s0.g, &mut dst, &s0.extra, &mut conv, &t, None);
        let mut worst: f64 = 0.0;
        for n in 0..nodes {
            if d.solid[n] {
                continue;
            }
            for i in 0..Q {
                worst = worst.max((dst[i * nodes + n] - a.g[i * nodes + n]).abs());
            }
        }
        assert!(worst < 1e-17, "tau {tau}: backend vs reference {worst:.3e}");
        // bulk nodes against the per-cell operator of `lattice`
        let mut cell: f64 = 0.0;
        for s in &plan.spans {
            for n in s.start..s.start + s.len {
                let (x, y) = ((n % d.nx) as i64, (n / d.nx) as i64);
                let pulled: [f64; Q] = std::array::from_fn(|i| {
                    let m = (y - E[i][1] as i64) * d.nx as i64 + x - E[i][0] as i64;
                    s0.g[i * nodes + m as usize]
                });
                let want = collide_trt_shifted(&pulled, d.tau, d.collision.magic, d.body_force);
                for (i, w) in want.iter().enumerate() {
                    cell = cell.max((w - a.g[i * nodes + n]).abs());
                }
            }
        }
        assert!(
            cell < 1e-16,
            "tau {tau}: span kernel vs lattice operator {cell:.3e}"
        );
        // and the comparison can fail: BGK on the same input is far off
        let mut bgk_d = d.clone();
        bgk_d.collision = CollisionModel::default();
        let mut bgk = backend_with::<f64>(&bgk_d, 1, &g);
        bgk.step(1);
        let off = bgk
            .save_state()
            .g
            .iter()
            .zip(&a.g)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(off > 1e-6, "tau {tau}: TRT and BGK agree to {off:.3e}");
    }
}

#[test]
fn trt_conserves_mass_and_momentum_in_a_periodic_box_in_both_precisions() {
    for tau in [0.51, 3.0] {
        let mut d = periodic_box(24, 18, tau);
        d.collision = CollisionModel::trt(MAGIC_EXACT_WALL);
        let g = random_state(&d, 9, 0.02);
        let nodes = d.nx * d.ny;
        let (m0, jx0, jy0) = totals(&g, nodes);
        let mut b64 = backend_with::<f64>(&d, 2, &g);
        let mut b32 = backend_with::<f32>(&d, 2, &g);
        b64.step(200);
        b32.step(200);
        let (m, jx, jy) = totals(&b64.save_state().g, nodes);
        assert!((m - m0).abs() < 1e-12, "f64 tau {tau}: mass {m0} -> {m}");
        assert!(
            (jx - jx0).abs() < 1e-12 && (jy - jy0).abs() < 1e-12,
            "f64 momentum"
        );
        let (m, jx, jy) = totals(&b32.save_state().g, nodes);
        assert!((m - m0).abs() < 1e-4, "f32 tau {tau}: mass {m0} -> {m}");
        assert!(
            (jx - jx0).abs() < 1e-4 && (jy - jy0).abs() < 1e-4,
            "f32 momentum"
        );
        // with a body force, the momentum grows by F per node per step exactly
        let mut df = d.clone();
        df.body_force = [1e-6, -2e-6];
        let mut bf = backend_with::<f64>(&df, 2, &g);
        bf.step(100);
        let (_, jx, jy) = totals(&bf.save_state().g, nodes);
        let n = (100 * nodes) as f64;
        assert!((jx - jx0 - 1e-6 * n).abs() < 1e-11, "forced x momentum");
        assert!((jy - jy0 + 2e-6 * n).abs() < 1e-11, "forced y momentum");
    }
}
