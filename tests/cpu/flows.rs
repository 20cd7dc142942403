//! Unsteady and recirculating flows: Taylor-Green decay, a density pulse and a vortex
//! leaving through the convective outlet (against zero gradient), and the lid-driven
//! cavity at Re = 100 against Ghia et al. (1982).

use crate::support::cpu::*;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Fields};
use std::f64::consts::PI;

fn kinetic_energy(f: &Fields) -> f64 {
    f.ux.iter().zip(&f.uy).map(|(a, b)| a * a + b * b).sum()
}

/// Decay rate of the kinetic energy of a Taylor-Green vortex on an nx x ny periodic
/// box (one period each way), divided by the analytic 2 nu (kx^2 + ky^2).
fn taylor_green(nx: usize, ny: usize, tau: f64) -> f64 {
    let (kx, ky) = (2.0 * PI / nx as f64, 2.0 * PI / ny as f64);
    let u0 = 0.01;
    let (a, bb) = (u0, u0 * kx / ky);
    let mut d = periodic_box(nx, ny, tau);
    let mut u = Vec::new();
    let mut drho = Vec::new();
    for y in 0..ny {
        for x in 0..nx {
            let (x, y) = (x as f64, y as f64);
            u.push([
                a * (kx * x).cos() * (ky * y).sin(),
                -bb * (kx * x).sin() * (ky * y).cos(),
            ]);
            // incompressible pressure, so that no sound wave is launched
            let p = -0.25 * (a * a * (2.0 * kx * x).cos() + bb * bb * (2.0 * ky * y).cos());
            drho.push(3.0 * p);
        }
    }
    d.init_u = Some(u);
    d.init_drho = Some(drho);
    let nu = (tau - 0.5) / 3.0;
    let rate = 2.0 * nu * (kx * kx + ky * ky);
    let mut b = CpuBackend::<f64>::new(&d, 1);
    b.step(50); // let the non-equilibrium part settle
    let e1 = kinetic_energy(&b.fields());
    let t = (0.5 / rate) as u64;
    b.step(t);
    let e2 = kinetic_energy(&b.fields());
    (e1 / e2).ln() / t as f64 / rate
}

#[test]
fn taylor_green_decays_at_nu_k_squared() {
    for (nx, ny, tau) in [(96, 64, 0.8), (64, 96, 0.6), (80, 80, 1.2)] {
        let r = taylor_green(nx, ny, tau);
        eprintln!("Taylor-Green {nx} x {ny}, tau {tau}: decay rate / analytic = {r:.5}");
        assert!(
            (r - 1.0).abs() < 0.01,
            "{nx} x {ny} tau {tau}: decay rate off by {:.3}%",
            100.0 * (r - 1.0)
        );
    }
}

/// Amplitude reflection coefficient of a plane density pulse leaving through the right
/// edge of a uniform flow u0 (periodic in y): rms of the reflected signal over rms of
/// the outgoing one, both as the difference to the same run without the pulse.
fn pulse_reflection(outlet: EdgeBc, w: f64, u0: f64) -> f64 {
    let (nx, ny, x0, amp) = (400, 4, 300.0, 1e-3);
    let domain = |pulse: bool| {
        let mut d = Domain::new_box(
            nx,
            ny,
            [
                EdgeBc::Velocity {
                    u_max: u0,
                    profile: capflow::domain::Profile::Uniform,
                },
                outlet,
                EdgeBc::Periodic,
                EdgeBc::Periodic,
            ],
            0.6,
        );
        d.init_u = Some(vec![[u0, 0.0]; nx * ny]);
        if pulse {
            d.init_drho = Some(
                (0..nx * ny)
                    .map(|n| amp * (-((n % nx) as f64 - x0).powi(2) / (w * w)).exp())
                    .collect(),
            );
        }
        d
    };
    let mut with = CpuBackend::<f64>::new(&domain(true), 1);
    let mut base = CpuBackend::<f64>::new(&domain(false), 1);
    let rms = |a: &Fields, b: &Fields, lo: usize, hi: usize| {
        let s: f64 = (lo..hi).map(|x| (a.drho[x] - b.drho[x]).powi(2)).sum();
        (s / (hi - lo) as f64).sqrt()
    };
    // outgoing half: at t = 40 it sits near x0 + (cs + u0) 40 = 325, the other half
    // near 280; both well apart (w = 6)
    with.step(40);
    base.step(40);
    let out = rms(&with.fields(), &base.fields(), 303, nx);
    // reflected: leaves the outlet at t ~ 100 / (cs + u0) = 160 and travels back at
    // cs - u0; at t = 330 it is near x = 400 - 170 * 0.53 = 310, while the pulse
    // going upstream is near 300 - 330 * 0.53 = 126 and its inlet reflection has not
    // come back yet
    with.step(290);
    base.step(290);
    let back = rms(&with.fields(), &base.fields(), 220, nx);
    back / out
}

/// Measured (w = 6, u0 = 0.05): convective 0.1358, zero gradient 0.1358 (ratio 1.0004),
/// Zou-He pressure 0.555. The two open outlets reflect the same amplitude with opposite
/// sign at every width and speed tried (w 2..12, u0 0.02..0.1): with U = u_n << cs the
/// convective rule is a slowly relaxing Dirichlet condition on the unknowns, zero
/// gradient a Neumann one. The convective outlet is meant for convected structures
/// (capsules, vortices), not sound; it does not absorb an acoustic pulse better.
#[test]
fn convective_outlet_reflects_an_acoustic_pulse_like_zero_gradient_and_far_less_than_pressure() {
    let conv = pulse_reflection(EdgeBc::Convective, 6.0, 0.05);
    let zg = pulse_reflection(EdgeBc::ZeroGradient, 6.0, 0.05);
    let p = pulse_reflection(EdgeBc::Pressure { rho: 1.0 }, 6.0, 0.05);
    eprintln!(
        "density pulse reflection (rms amplitude): convective {conv:.4}, zero gradient {zg:.4}, ratio {:.4}; pressure outlet {p:.4}",
        conv / zg
    );
    assert!(
        (0.05..0.25).contains(&conv),
        "convective outlet reflects {conv:.4}"
    );
    assert!(
        (0.05..0.25).contains(&zg),
        "zero-gradient outlet reflects {zg:.4}"
    );
    assert!(
        conv / zg < 1.01,
        "convective reflects more than zero gradient: {conv:.4} vs {zg:.4}"
    );
    assert!(
        p > 3.0 * conv,
        "a pressure outlet ({p:.4}) should reflect far more than the convective one ({conv:.4})"
    );
}

#[test]
fn lid_driven_cavity_re_100_matches_ghia() {
    let (n, u_lid, re) = (96, 0.1, 100.0);
    let nu = u_lid * n as f64 / re;
    let d = Domain::new_box(
        n,
        n,
        [
            EdgeBc::Wall,
            EdgeBc::Wall,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: u_lid },
        ],
        3.0 * nu + 0.5,
    );
    let mut b = CpuBackend::<f64>::new(&d, 2);
    let (f, steps) = run_to_steady(&mut b, 2000, 1e-9, 200_000);
    // stream function psi(x, y) = sum_{y' <= y} u_x, minimal at the primary vortex
    let mut psi = vec![0.0; n * n];
    for x in 0..n {
        let mut s = 0.0;
        for y in 0..n {
            s += f.ux[y * n + x];
            psi[y * n + x] = s;
        }
    }
    let (k, _) = psi.iter().enumerate().fold(
        (0, f64::MAX),
        |a, (k, v)| if *v < a.1 { (k, *v) } else { a },
    );
    let (x, y) = (k % n, k / n);
    assert!(
        x > 0 && y > 0 && x < n - 1 && y < n - 1,
        "vortex on the wall at ({x},{y})"
    );
    // parabolic refinement in each direction
    let refine = |m: f64, c: f64, p: f64| 0.5 * (m - p) / (m - 2.0 * c + p);
    let dx = refine(psi[k - 1], psi[k], psi[k + 1]);
    let dy = refine(psi[k - n], psi[k], psi[k + n]);
    // psi sits at the top face of node y (cumulative sum): y + 1 is the position
    let cx = (x as f64 + 0.5 + dx) / n as f64;
    let cy = (y as f64 + 1.0 + dy) / n as f64;
    let (gx, gy) = (0.6172, 0.7344);
    eprintln!(
        "cavity Re 100, {n}^2: steady after {steps} steps, vortex centre ({cx:.4}, {cy:.4}), Ghia ({gx}, {gy}), distance {:.4}",
        ((cx - gx).powi(2) + (cy - gy).powi(2)).sqrt()
    );
    assert!(
        (cx - gx).abs() < 0.01 && (cy - gy).abs() < 0.01,
        "vortex centre ({cx:.4}, {cy:.4}) vs Ghia ({gx}, {gy})"
    );
}

/// Max velocity error (over the vortex's peak speed) left in an nx x 100 channel
/// after a vortex carried by a uniform flow has left through `outlet`, against the
/// same flow on a domain twice as long.
fn vortex_exit_error(outlet: EdgeBc) -> f64 {
    let (ny, u0, ut, rc, x0) = (100usize, 0.05, 0.005, 8.0, 140.0);
    let y0 = ny as f64 / 2.0;
    let run = |nx: usize, outlet: EdgeBc| {
        let mut d = Domain::new_box(
            nx,
            ny,
            [
                EdgeBc::Velocity {
                    u_max: u0,
                    profile: capflow::domain::Profile::Uniform,
                },
                outlet,
                EdgeBc::Periodic,
                EdgeBc::Periodic,
            ],
            0.6,
        );
        // Lamb-Oseen-like vortex, u_theta peaking at about ut, with the pressure
        // that balances it (p' = rho u_theta^2 / r), so that little sound is launched
        let k = ut / 0.638 * rc; // u_theta = k (1 - exp(-r^2/rc^2)) / r
        let uth = |r: f64| {
            if r < 1e-9 {
                0.0
            } else {
                k * (1.0 - (-(r * r) / (rc * rc)).exp()) / r
            }
        };
        let p_of = |r: f64| {
            let (mut p, mut s, ds) = (0.0, r, 0.05);
            while s < 10.0 * rc {
                let m = s + 0.5 * ds;
                p -= uth(m).powi(2) / m * ds;
                s += ds;
            }
            p
        };
        let mut u = Vec::new();
        let mut drho = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let (dx, dy) = (x as f64 - x0, y as f64 - y0);
                let r = (dx * dx + dy * dy).sqrt();
                let v = uth(r);
                let (c, s) = if r > 0.0 {
                    (dx / r, dy / r)
                } else {
                    (0.0, 0.0)
                };
                u.push([u0 - v * s, v * c]);
                drho.push(3.0 * p_of(r));
            }
        }
        d.init_u = Some(u);
        d.init_drho = Some(drho);
        let mut b = CpuBackend::<f64>::new(&d, 1);
        b.step(2600); // the centre is now at x = 270
        b.fields()
    };
    let short = run(200, outlet);
    let long = run(400, EdgeBc::ZeroGradient);
    let mut err: f64 = 0.0;
    for y in 0..ny {
        for x in 0..200 {
            let (a, b) = (y * 200 + x, y * 400 + x);
            err = err.max(
                (short.ux[a] - long.ux[b])
                    .abs()
                    .max((short.uy[a] - long.uy[b]).abs()),
            );
        }
    }
    err / ut
}

/// What the convective outlet is for: a convected structure leaving the domain.
#[test]
fn a_vortex_leaves_through_the_convective_outlet_more_cleanly_than_through_zero_gradient() {
    let conv = vortex_exit_error(EdgeBc::Convective);
    let zg = vortex_exit_error(EdgeBc::ZeroGradient);
    eprintln!("vortex exit: max velocity error / peak vortex speed: convective {conv:.4}, zero gradient {zg:.4}, ratio {:.3}", conv / zg);
    // measured: convective 0.0060, zero gradient 0.0211 (ratio 0.285)
    assert!(
        conv < 0.02,
        "convective outlet leaves {conv:.4} of the vortex speed behind"
    );
    assert!(
        conv < 0.5 * zg,
        "convective {conv:.4} not clearly better than zero gradient {zg:.4}"
    );
}
