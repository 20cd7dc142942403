//! `open_edges`: the open-edge rules of a boundary node, the CPU side of
//! `shaders/open_edges.wgsl` (docs/KERNELS.md, boundary): Zou-He velocity and pressure,
//! zero gradient, Yang's convective outflow. Each sets the populations its side owns
//! (those streaming in across it) once the known ones are pulled ([`super::stream`]).
//!
//! Sign conventions (those of KERNELS.md): `n` is the inward normal, so the inner
//! neighbour of an edge node `x` is `x + n`. Zou-He's `u_n` is the inward normal
//! speed; the convective speed is the *outflow* speed `U = clamp(-u . n, 0, 1)` at
//! the inner neighbour, so that fluid leaving the domain is advected out.

use super::cell::{moments, velocity};
use super::common::Forcing;
use super::plan::{BNode, Rule};
use super::stream::Source;
use crate::lattice::{Real, OPP, Q};

#[inline(always)]
fn r<R: Real>(v: f64) -> R {
    R::from_f64(v)
}

/// Set the unknowns of node `b`'s open edges in its pulled populations `g`, edge by
/// edge in the plan's order. `conv_prev` is read for convective unknowns, never
/// written.
#[inline(always)]
pub(crate) fn apply_open<R: Real, S: Source<R>>(
    b: &BNode<R>,
    src: &S,
    g: &mut [R; Q],
    conv_prev: &[R],
    forcing: &Forcing<R>,
) {
    let zero = r::<R>(0.0);
    // Unknowns still unset read as zero (f = w), which only matters for Zou-He's
    // knowns at a corner of two open edges; each edge then overwrites its own.
    for (oi, o) in b.open.iter().enumerate() {
        match o.rule {
            Rule::Velocity { .. } | Rule::Pressure { .. } => {
                let mut s = zero;
                for (w, v) in o.known_weight.iter().zip(g.iter()) {
                    s += *w * *v;
                }
                let one = r::<R>(1.0);
                let (rho, un) = match o.rule {
                    Rule::Velocity { u_n } => ((one + s) / (one - u_n), u_n),
                    Rule::Pressure { rho } => (rho, one - (one + s) / rho),
                    _ => unreachable!(),
                };
                let dt = r::<R>(0.5) * (g[o.tdir[0]] - g[o.tdir[1]]);
                let rhou = rho * un;
                let (axis, diag) = (r::<R>(2.0 / 3.0) * rhou, r::<R>(1.0 / 6.0) * rhou);
                for k in 0..o.count {
                    let i = o.unknown[k];
                    g[i] = g[OPP[i]]
                        + match o.tsign[k] {
                            0 => axis,
                            1 => diag - dt,
                            _ => diag + dt,
                        };
                }
            }
            Rule::ZeroGradient => {
                for k in 0..o.count {
                    let p = o.inner_pull[k];
                    g[o.unknown[k]] = src.inner_pull(oi, k, p.at) + p.delta;
                }
            }
            Rule::Convective { k: kc } => {
                // outflow speed at the inner node from its post-collision moments
                // (post-collision momentum j' = j + F: u = (j' - F/2) / rho)
                let m = o.inner;
                let post: [R; Q] = std::array::from_fn(|i| src.inner_post(oi, i, m));
                let f = forcing.at(m);
                let [ux, uy] = velocity(moments::<R, R>(&post), [-f[0], -f[1]]);
                let out = -(ux * r::<R>(o.n[0] as f64) + uy * r::<R>(o.n[1] as f64));
                let u = if out < zero {
                    zero
                } else if out > r::<R>(1.0) {
                    r::<R>(1.0)
                } else {
                    out
                };
                let den = r::<R>(1.0) / (r::<R>(1.0) + u);
                for k in 0..o.count {
                    let p = o.inner_pull[k];
                    let prev = conv_prev[3 * kc + o.slot[k]];
                    g[o.unknown[k]] = (prev + u * (src.inner_pull(oi, k, p.at) + p.delta)) * den;
                }
            }
        }
    }
}

/// Call `put(slot_index, value)` for every conv_prev slot the node's convective edges
/// update, with the streamed populations `g` of [`super::stream::stream_node`].
#[inline(always)]
pub fn conv_update<R: Real>(b: &BNode<R>, g: &[R; Q], mut put: impl FnMut(usize, R)) {
    for o in &b.open {
        if let Rule::Convective { k } = o.rule {
            for j in 0..o.count {
                put(3 * k + o.slot[j], g[o.unknown[j]]);
            }
        }
    }
}
