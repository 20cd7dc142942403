//! `fields` (output steps only): moments of the *streamed* populations, i.e. what the
//! next collision sees, at every fluid node: `drho`, `u = (j + F/2) / rho`; zeros on
//! solids. Uses the same pulls and open rules as the step, never updates `conv_prev`.

use super::cell::{moments, velocity};
use super::common::Forcing;
use super::in_place::Staged;
use super::layout::Layout;
use super::plan::{BNode, Plan};
use super::stream::{stream_node, stream_node_from};
use crate::domain::Fields;
use crate::lattice::{Real, OPP, Q};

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
    /// What the buffer holds.
    pub view: View<'a, R>,
}

impl<R> Stored<'_, R> {
    /// Where bulk node `n` (lattice index) finds its streamed population of each
    /// direction in the buffer: the post-collision one of neighbour `n - e_i`, or in the
    /// streamed form plane `OPP[i]` of the node itself. Along a row of bulk nodes each
    /// index grows by one per node.
    #[inline(always)]
    pub fn bulk_reads(&self, n: usize) -> [usize; Q] {
        self.bulk_reads_in_row(n, n / self.plan.nx)
    }

    /// [`Stored::bulk_reads`] of node `n` of row `y` (no division).
    #[inline(always)]
    pub fn bulk_reads_in_row(&self, n: usize, y: usize) -> [usize; Q] {
        match self.view {
            View::Post => std::array::from_fn(|i| i * self.stride + self.layout.neighbour(n, y, i)),
            View::Streamed { .. } => {
                let s = self.layout.at_in_row(n, y);
                std::array::from_fn(|i| OPP[i] * self.stride + s)
            }
        }
    }
}

/// What a population buffer holds: the post-collision state at each node's own planes
/// (the two-buffer layout), or the in-place step's streamed form
/// ([`super::in_place::Form::Streamed`]), with what reading it needs.
#[derive(Clone, Copy)]
pub enum View<'a, R> {
    /// `g[i * stride + s(n)]` = post-collision population `i` of node `n`.
    Post,
    /// `g[OPP[i] * stride + s(n)]` = streamed population `i` of node `n`.
    Streamed {
        /// The boundary nodes with their pulls in this form (plan order).
        bnodes: &'a [BNode<R>],
        /// Their open edges' scratch slots.
        open_slot: &'a [[usize; 4]],
        /// The open rules' inner reads, gathered from the buffer.
        scratch: &'a [R],
        /// Slots in `scratch`.
        slots: usize,
    },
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
        Some(k) => boundary_streamed(st, k, src, conv_prev, forcing),
        None => st.bulk_reads(n).map(|at| src[at]),
    };
    Some(g.map(|v| v.to_f64()))
}

/// The streamed populations at boundary node `k` (plan order) of the state `src`.
pub(crate) fn boundary_streamed<R: Real>(
    st: &Stored<R>,
    k: usize,
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> [R; Q] {
    match st.view {
        View::Post => stream_node(&st.bnodes[k], src, st.stride, conv_prev, forcing),
        View::Streamed {
            bnodes,
            open_slot,
            scratch,
            slots,
        } => {
            assert!(
                open_slot[k].iter().all(|&e| e == usize::MAX) || scratch.len() >= (3 + Q) * slots,
                "the inner reads of boundary node {k} were not gathered"
            );
            let from = Staged {
                buf: src.as_ptr(),
                scratch: scratch.as_ptr(),
                slots,
                slot: &open_slot[k],
            };
            stream_node_from(&bnodes[k], &from, conv_prev, forcing)
        }
    }
}

/// Macroscopic fields of the state `src` (+ `conv_prev`) on the whole lattice, buffers
/// in the plan's own layout `g[i * plan.stride + n]`.
#[cfg(test)]
pub fn fields<R: Real>(plan: &Plan<R>, src: &[R], conv_prev: &[R], forcing: &Forcing<R>) -> Fields {
    in_plan_layout(plan, |st| fields_stored(st, src, conv_prev, forcing))
}

/// `f` of the [`Stored`] view of buffers in the plan's own layout (whole rows,
/// `g[i * plan.stride + n]`), the layout of the pure kernels.
#[cfg(test)]
pub fn in_plan_layout<R: Real, T>(plan: &Plan<R>, f: impl FnOnce(&Stored<R>) -> T) -> T {
    let layout = Layout::whole(plan.nx, plan.ny);
    f(&Stored {
        plan,
        layout: &layout,
        bnodes: &plan.bnodes,
        stride: plan.stride,
        view: View::Post,
    })
}

/// [`fields`] of buffers stored as `st` says.
pub fn fields_stored<R: Real>(
    st: &Stored<R>,
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> Fields {
    let plan = st.plan;
    let mut out = Fields::zeros(plan.nx, plan.ny);
    let mut put = |n: usize, s: usize, g: &[f64; Q]| {
        let m = moments::<f64, f64>(g);
        let u = velocity(m, forcing.at(s).map(|v| v.to_f64()));
        out.drho[n] = m.drho;
        out.ux[n] = u[0];
        out.uy[n] = u[1];
    };
    for sp in &plan.spans {
        let (s0, rd) = (st.layout.at(sp.start), st.bulk_reads(sp.start));
        for k in 0..sp.len {
            let g: [f64; Q] = std::array::from_fn(|i| src[rd[i] + k].to_f64());
            put(sp.start + k, s0 + k, &g);
        }
    }
    for (k, (b, bs)) in plan.bnodes.iter().zip(st.bnodes).enumerate() {
        let g = boundary_streamed(st, k, src, conv_prev, forcing).map(|v| v.to_f64());
        put(b.node, bs.node, &g);
    }
    out
}
