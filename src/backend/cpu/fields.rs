//! `fields` (output steps only): moments of the *streamed* populations, i.e. what the
//! next collision sees, at every fluid node: `drho`, `u = (j + F/2) / rho`; zeros on
//! solids. Uses the same pulls and open rules as the step, never updates `conv_prev`.

use super::boundary::{stream_node, Forcing};
use super::plan::Plan;
use super::stream_collide::offsets;
use crate::domain::Fields;
use crate::lattice::{Real, Q};

/// The streamed (pre-collision) populations at fluid node `n`, widened to f64; `None`
/// for a solid node. `is_solid` is the domain's mask.
pub fn streamed<R: Real>(
    plan: &Plan<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    n: usize,
) -> Option<[f64; Q]> {
    if is_solid[n] {
        return None;
    }
    let g = match plan.find_bnode(n) {
        Some(k) => stream_node(&plan.bnodes[k], src, plan.stride, conv_prev, forcing),
        None => {
            let off = offsets(plan.nx);
            std::array::from_fn(|i| src[(i * plan.stride + n).wrapping_sub(off[i])])
        }
    };
    Some(g.map(|v| v.to_f64()))
}

/// Density deviation and Guo-corrected velocity of streamed populations under force f.
#[inline]
pub fn moments(g: &[f64; Q], f: [f64; 2]) -> (f64, [f64; 2]) {
    crate::lattice::moments_shifted(g, f)
}

/// Macroscopic fields of the state `src` (+ `conv_prev`) on the whole lattice.
pub fn fields<R: Real>(plan: &Plan<R>, src: &[R], conv_prev: &[R], forcing: &Forcing<R>) -> Fields {
    let (nx, stride) = (plan.nx, plan.stride);
    let mut out = Fields::zeros(plan.nx, plan.ny);
    let f64f = |n: usize| forcing.at(n).map(|v| v.to_f64());
    let mut put = |n: usize, g: &[f64; Q]| {
        let (d, u) = moments(g, f64f(n));
        out.drho[n] = d;
        out.ux[n] = u[0];
        out.uy[n] = u[1];
    };
    let off = offsets(nx);
    for s in &plan.spans {
        for n in s.start..s.start + s.len {
            let g: [f64; Q] =
                std::array::from_fn(|i| src[(i * stride + n).wrapping_sub(off[i])].to_f64());
            put(n, &g);
        }
    }
    for b in &plan.bnodes {
        let g = stream_node(b, src, stride, conv_prev, forcing).map(|v| v.to_f64());
        put(b.node, &g);
    }
    out
}
