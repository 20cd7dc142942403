//! `fields` (output steps only): moments of the *streamed* populations, i.e. what the
//! next collision sees, at every fluid node: `drho`, `u = (j + F/2) / rho`; zeros on
//! solids. Uses the same pulls and open rules as the step, never updates `conv_prev`.

use super::boundary::{stream_node, Forcing};
use super::layout::Layout;
use super::plan::{BNode, Plan};
use crate::domain::Fields;
use crate::lattice::{Real, Q};

/// Populations stored in `layout`: the plan (lattice node indices), the storage map,
/// the plan's boundary nodes remapped to it (same order) and the plane stride. The
/// force field a [`Forcing`] holds is in the same storage order, `field[2 s(n) + c]`.
#[derive(Clone, Copy)]
pub struct Stored<'a, R> {
    /// Node classification, lattice indices.
    pub plan: &'a Plan<R>,
    /// Where each node's populations are.
    pub layout: &'a Layout,
    /// `plan.bnodes` in storage indices.
    pub bnodes: &'a [BNode<R>],
    /// Plane stride of the buffers.
    pub stride: usize,
}

/// The streamed (pre-collision) populations at fluid node `n` (a lattice index),
/// widened to f64; `None` for a solid node. `is_solid` is the domain's mask.
pub fn streamed<R: Real>(
    st: &Stored<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    n: usize,
) -> Option<[f64; Q]> {
    if is_solid[n] {
        return None;
    }
    let g = match st.plan.find_bnode(n) {
        Some(k) => stream_node(&st.bnodes[k], src, st.stride, conv_prev, forcing),
        None => {
            let y = n / st.plan.nx;
            std::array::from_fn(|i| src[i * st.stride + st.layout.neighbour(n, y, i)])
        }
    };
    Some(g.map(|v| v.to_f64()))
}

/// Density deviation and Guo-corrected velocity of streamed populations under force f.
#[inline]
pub fn moments(g: &[f64; Q], f: [f64; 2]) -> (f64, [f64; 2]) {
    crate::lattice::moments_shifted(g, f)
}

/// Macroscopic fields of the state `src` (+ `conv_prev`) on the whole lattice, buffers
/// in the plan's own layout `g[i * plan.stride + n]`.
pub fn fields<R: Real>(plan: &Plan<R>, src: &[R], conv_prev: &[R], forcing: &Forcing<R>) -> Fields {
    in_plan_layout(plan, |st| fields_stored(st, src, conv_prev, forcing))
}

/// `f` of the [`Stored`] view of buffers in the plan's own layout (whole rows,
/// `g[i * plan.stride + n]`), the layout of the pure kernels.
pub fn in_plan_layout<R: Real, T>(plan: &Plan<R>, f: impl FnOnce(&Stored<R>) -> T) -> T {
    let layout = Layout::whole(plan.nx, plan.ny);
    f(&Stored {
        plan,
        layout: &layout,
        bnodes: &plan.bnodes,
        stride: plan.stride,
    })
}

/// [`fields`] of buffers stored as `st` says.
pub fn fields_stored<R: Real>(
    st: &Stored<R>,
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> Fields {
    let (plan, stride) = (st.plan, st.stride);
    let mut out = Fields::zeros(plan.nx, plan.ny);
    let mut put = |n: usize, s: usize, g: &[f64; Q]| {
        let (d, u) = moments(g, forcing.at(s).map(|v| v.to_f64()));
        out.drho[n] = d;
        out.ux[n] = u[0];
        out.uy[n] = u[1];
    };
    for sp in &plan.spans {
        let (s0, off) = (st.layout.at(sp.start), st.layout.pull_offsets(sp.start));
        for k in 0..sp.len {
            let s = s0 + k;
            let g: [f64; Q] =
                std::array::from_fn(|i| src[(i * stride + s).wrapping_sub(off[i])].to_f64());
            put(sp.start + k, s, &g);
        }
    }
    for (b, bs) in plan.bnodes.iter().zip(st.bnodes) {
        let g = stream_node(bs, src, stride, conv_prev, forcing).map(|v| v.to_f64());
        put(b.node, bs.node, &g);
    }
    out
}
