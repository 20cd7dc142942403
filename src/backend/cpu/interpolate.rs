//! `interpolate`: fluid values at points (markers, probes) as `sum_k w_k q(node_k)`,
//! q the streamed moments of `fields` plus the viscous stress from the
//! non-equilibrium part, `sigma_ab = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_ia e_ib`.
//! Solid stencil nodes contribute zero. Only the stencil nodes are visited.

use super::boundary::Forcing;
use super::fields::{moments, streamed};
use super::plan::Plan;
use crate::backend::{Probe, Stencils};
use crate::lattice::{equilibrium_shifted, Real, E, Q};

/// Density deviation, velocity and viscous stress (xx, xy, yy) at one fluid node from
/// its streamed populations `g` under total force `f`.
pub fn node_probe(g: &[f64; Q], f: [f64; 2], tau: f64) -> Probe {
    let (drho, u) = moments(g, f);
    let eq = equilibrium_shifted(drho, u);
    let mut s = [0.0; 3];
    for i in 0..Q {
        let ne = g[i] - eq[i];
        let (ex, ey) = (E[i][0] as f64, E[i][1] as f64);
        s[0] += ne * ex * ex;
        s[1] += ne * ex * ey;
        s[2] += ne * ey * ey;
    }
    let pre = -(1.0 - 0.5 / tau);
    Probe {
        drho,
        u,
        stress: s.map(|v| pre * v),
    }
}

/// Interpolate the state `src` (+ `conv_prev`) at every point of `stencils`.
pub fn interpolate<R: Real>(
    plan: &Plan<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    stencils: &Stencils,
) -> Vec<Probe> {
    (0..stencils.len())
        .map(|p| {
            let mut acc = Probe::default();
            for (n, w) in stencils.entries(p) {
                let Some(g) = streamed(plan, is_solid, src, conv_prev, forcing, n) else {
                    continue;
                };
                let q = node_probe(&g, forcing.at(n).map(|v| v.to_f64()), tau);
                acc.drho += w * q.drho;
                acc.u[0] += w * q.u[0];
                acc.u[1] += w * q.u[1];
                for c in 0..3 {
                    acc.stress[c] += w * q.stress[c];
                }
            }
            acc
        })
        .collect()
}
