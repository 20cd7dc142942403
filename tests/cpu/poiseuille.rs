//! Poiseuille and Couette flows against their analytic profiles: body-force driven
//! between half-way bounce-back walls (exact at tau = 1/2 + sqrt(3/16), second order
//! at tau = 1), driven by a Zou-He parabolic inlet into a convective or pressure
//! outlet, and Couette flow between moving walls.

use crate::support::cpu::*;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Profile};
use capflow::lattice::CollisionModel;

/// Max relative error of body-force Poiseuille of width h (walls half a spacing beyond
/// the first and last fluid rows) on `nx` periodic columns, at relaxation time tau
/// with `collision`, started from the analytic profile and run 4 h^2/nu steps: the
/// scheme's error decays like exp(-nu pi^2 t / h^2), so 1e-17 of it is left and what
/// remains is the scheme's own steady error.
pub(crate) fn poiseuille(nx: usize, h: usize, tau: f64, collision: CollisionModel) -> f64 {
    let nu = (tau - 0.5) / 3.0;
    let u_max = 0.01;
    let mut d = channel_x_periodic(nx, h, EdgeBc::Wall, EdgeBc::Wall, tau);
    d.collision = collision;
    d.body_force = [8.0 * nu * u_max / (h * h) as f64, 0.0];
    d.init_u = Some(
        (0..nx * h)
            .map(|n| [parabola(u_max, h, n / nx), 0.0])
            .collect(),
    );
    let mut b = CpuBackend::<f64>::new(&d, 1);
    b.step((4.0 * (h * h) as f64 / nu) as u64);
    let f = b.fields();
    let mut err: f64 = 0.0;
    for y in 0..h {
        for x in 0..nx {
            let n = y * nx + x;
            assert!(f.uy[n].abs() < 1e-15, "uy at ({x},{y}) = {}", f.uy[n]);
            err = err.max((f.ux[n] - parabola(u_max, h, y)).abs() / u_max);
        }
    }
    err
}

/// [`poiseuille`] with BGK on six columns.
fn body_force_poiseuille(h: usize, tau: f64) -> f64 {
    poiseuille(6, h, tau, CollisionModel::default())
}

#[test]
fn body_force_poiseuille_is_exact_at_the_magic_tau() {
    let tau = 0.5 + (3.0f64 / 16.0).sqrt();
    for h in [9, 16] {
        let e = body_force_poiseuille(h, tau);
        eprintln!("body-force Poiseuille h={h} tau={tau:.4}: max rel error {e:.2e}");
        assert!(
            e < 1e-12,
            "h={h}: error {e:.3e} at tau = 1/2 + sqrt(3/16), want round-off"
        );
    }
}

#[test]
fn body_force_poiseuille_is_second_order_at_tau_one() {
    let hs = [8, 16, 32, 64];
    let e: Vec<f64> = hs.iter().map(|&h| body_force_poiseuille(h, 1.0)).collect();
    for k in 0..hs.len() - 1 {
        let order = (e[k] / e[k + 1]).log2();
        eprintln!(
            "body-force Poiseuille tau=1: h={} err {:.3e}, h={} err {:.3e}, order {order:.3}",
            hs[k],
            e[k],
            hs[k + 1],
            e[k + 1]
        );
        assert!(
            (1.8..2.2).contains(&order),
            "order between h={} and h={} is {order:.3} (errors {:.3e}, {:.3e})",
            hs[k],
            hs[k + 1],
            e[k],
            e[k + 1]
        );
    }
}

/// Inlet-driven channel; returns the max relative profile error over the middle half.
fn inlet_channel(outlet: EdgeBc, tau: f64) -> f64 {
    let (nx, h, u_max) = (64, 20, 1e-3);
    let d = Domain::new_box(
        nx,
        h,
        [
            EdgeBc::Velocity {
                u_max,
                profile: Profile::Parabolic,
            },
            outlet,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        tau,
    );
    let mut b = CpuBackend::<f64>::new(&d, 1);
    let (f, steps) = run_to_steady(&mut b, 1000, 1e-13, 200_000);
    let mut err: f64 = 0.0;
    let mut worst = (0, 0);
    for x in nx / 4..3 * nx / 4 {
        for y in 0..h {
            let e = (f.ux[y * nx + x] - parabola(u_max, h, y)).abs() / u_max;
            if e > err {
                err = e;
                worst = (x, y);
            }
            assert!(f.uy[y * nx + x].abs() < 1e-3 * u_max, "uy at ({x},{y})");
        }
    }
    eprintln!(
        "inlet -> {outlet:?} tau={tau}: steady after {steps} steps, max rel profile error {err:.2e} at {worst:?}"
    );
    err
}

#[test]
fn zou_he_inlet_into_convective_outlet_keeps_the_parabola() {
    let e = inlet_channel(EdgeBc::Convective, 0.5 + (3.0f64 / 16.0).sqrt());
    assert!(e < 1e-3, "profile error {e:.3e} with a convective outlet");
}

#[test]
fn zou_he_inlet_into_pressure_outlet_keeps_the_parabola() {
    let e = inlet_channel(EdgeBc::Pressure { rho: 1.0 }, 0.5 + (3.0f64 / 16.0).sqrt());
    assert!(e < 1e-3, "profile error {e:.3e} with a pressure outlet");
    let e = inlet_channel(EdgeBc::Pressure { rho: 1.0 }, 0.8);
    assert!(e < 2e-3, "profile error {e:.3e} at tau 0.8");
}

#[test]
fn couette_flow_between_moving_walls_is_linear() {
    let (nx, h, uw) = (5, 24, 0.02);
    let d = channel_x_periodic(
        nx,
        h,
        EdgeBc::MovingWall { speed: -uw },
        EdgeBc::MovingWall { speed: uw },
        0.7,
    );
    let mut b = CpuBackend::<f64>::new(&d, 1);
    let (f, steps) = run_to_steady(&mut b, 2000, 1e-16, 400_000);
    let mut err: f64 = 0.0;
    for y in 0..h {
        let want = -uw + 2.0 * uw * (y as f64 + 0.5) / h as f64;
        for x in 0..nx {
            let e = (f.ux[y * nx + x] - want).abs();
            assert!(
                e < 1e-12,
                "Couette ux at ({x},{y}) = {} vs {want}",
                f.ux[y * nx + x]
            );
            err = err.max(e);
        }
    }
    // the viscous stress the probes see: sigma_xy = rho nu du/dy
    let st = capflow::ib::Stencils {
        start: vec![0, 1],
        node: vec![(h / 2 * nx) as u32],
        weight: vec![1.0],
    };
    let p = b.interpolate(&st);
    let want = (0.7 - 0.5) / 3.0 * 2.0 * uw / h as f64;
    eprintln!(
        "Couette: {steps} steps, max |u - linear| {err:.2e}, sigma_xy {:.6e} vs {want:.6e}",
        p[0].stress[1]
    );
    assert!(
        (p[0].stress[1] - want).abs() < 1e-6 * want,
        "sigma_xy {} vs rho nu du/dy {want}",
        p[0].stress[1]
    );
}
