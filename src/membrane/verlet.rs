//! Time integration of the vertices: the Verlet scheme of the paper (eqs. 12-13).
//!
//! `x(t+dt) = x(t) + xdot0 dt + F/(2m) dt^2` with `xdot0` the tentative velocity (in
//! the dynamic coupling: the fluid velocity interpolated at the vertex), then
//! `u(t+dt) = (3/2 x(t+dt) - 2 x(t) + 1/2 x(t-dt)) / dt` (second-order backward
//! difference). **First step:** there is no `x(t - dt)`, so the velocity is the
//! first-order difference `u = (x(t+dt) - x(t)) / dt = xdot0 + F/(2m) dt`; eq. 13 is
//! used from the second step on. (Assuming `x(t - dt) = x(t) - xdot0 dt` instead would
//! put a spurious `xdot0/2` kick into the first velocity whenever the capsule starts
//! out of equilibrium with the fluid.)

use super::capsule::Capsule;
use super::forces::internal_forces;
use super::params::MembraneParams;

/// Advance one capsule by one Verlet step with tentative velocities `xdot0` and total
/// vertex forces `f`. Updates `x`, `v` and the history `x_prev`.
pub fn verlet_step(c: &mut Capsule, xdot0: &[[f64; 2]], f: &[[f64; 2]], dt: f64) {
    let m = c.vertex_mass;
    let n = c.nv();
    let mut x_new = Vec::with_capacity(n);
    for v in 0..n {
        let x = c.x[v];
        x_new.push([
            x[0] + xdot0[v][0] * dt + 0.5 * f[v][0] / m * dt * dt,
            x[1] + xdot0[v][1] * dt + 0.5 * f[v][1] / m * dt * dt,
        ]);
    }
    for v in 0..n {
        let (xn, x) = (x_new[v], c.x[v]);
        c.v[v] = match &c.x_prev {
            Some(xp) => [
                (1.5 * xn[0] - 2.0 * x[0] + 0.5 * xp[v][0]) / dt,
                (1.5 * xn[1] - 2.0 * x[1] + 0.5 * xp[v][1]) / dt,
            ],
            None => [(xn[0] - x[0]) / dt, (xn[1] - x[1]) / dt],
        };
    }
    let old = std::mem::replace(&mut c.x, x_new);
    c.x_prev = Some(old);
}

/// One step of membranes alone (no fluid), for relaxation and contact tests: internal
/// forces plus optional `external` vertex forces, **semi-implicit Euler with
/// damping**: `v <- (1 - damping) (v + F/m dt)`, `x <- x + v dt` (stable for
/// `omega dt < 2`). Not eqs. 12-13: driven by the vertex's own velocity as tentative
/// velocity (instead of the fluid's), that scheme is unstable for any undamped
/// spring, with a growth factor of about `1 + (omega dt)^2 / 4` per step; it is only
/// meaningful with the fluid velocity as `xdot0`. `x_prev` is updated.
pub fn free_step(
    caps: &mut [Capsule],
    params: &MembraneParams,
    external: Option<&[Vec<[f64; 2]>]>,
    damping: f64,
    dt: f64,
) {
    let mut f = internal_forces(caps, params);
    if let Some(ext) = external {
        for (fc, ec) in f.iter_mut().zip(ext) {
            for (a, b) in fc.iter_mut().zip(ec) {
                a[0] += b[0];
                a[1] += b[1];
            }
        }
    }
    for (c, fc) in caps.iter_mut().zip(&f) {
        let m = c.vertex_mass;
        let old = c.x.clone();
        for ((x, v), g) in c.x.iter_mut().zip(c.v.iter_mut()).zip(fc) {
            for k in 0..2 {
                v[k] = (1.0 - damping) * (v[k] + g[k] / m * dt);
                x[k] += v[k] * dt;
            }
        }
        c.x_prev = Some(old);
    }
}
