//! Reading the fluid at stencil nodes ([`Reading`]): the state as the backend holds
//! it and the force it is under, and the interpolation at the points of stencils whose
//! distinct nodes [`interpolate::distinct_nodes`] numbered, on the caller alone or on
//! every thread of the pool.

use super::common::Forcing;
use super::common::Isa;
use super::fields::Stored;
use super::interpolate::{self, NodeMap};
use super::plan::Plan;
use super::{pool, probes, PanicFlag, SendPtr};
use crate::ib::{Probe, Reads, Stencils};
use crate::lattice::Real;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// The fluid's state for reading at nodes: populations `src` stored as `st` says (its
/// view reading the in-place buffer in its current form), the convective outlet's
/// previous values, the force the fluid is under, tau, and the instruction set the
/// node values are computed with.
#[derive(Clone, Copy)]
pub(super) struct Reading<'a, R> {
    pub(super) st: Stored<'a, R>,
    pub(super) solid: &'a [bool],
    pub(super) src: &'a [R],
    pub(super) conv: &'a [R],
    pub(super) forcing: Forcing<'a, R>,
    pub(super) tau: f64,
    pub(super) isa: Isa,
}

/// Whether any of `nodes` is an open-edge node (whose values read the in-place
/// scratch of the open rules' inner reads).
pub(super) fn reads_open<R: Real>(plan: &Plan<R>, nodes: &[u32]) -> bool {
    nodes.iter().any(|&n| {
        plan.find_bnode(n as usize)
            .is_some_and(|k| !plan.bnodes[k].open.is_empty())
    })
}

/// The rows of `plan`'s lattice that hold one of `nodes` (in lattice order, as
/// [`interpolate::distinct_nodes`] gives them): one division per row met, not per
/// node.
pub(super) fn rows_of<R>(plan: &Plan<R>, nodes: &[u32]) -> Vec<bool> {
    let nx = plan.nx;
    let mut rows = vec![false; plan.ny];
    // first node past the row last marked
    let mut end = 0;
    for &n in nodes {
        let n = n as usize;
        if n >= end {
            let y = n / nx;
            rows[y] = true;
            end = (y + 1) * nx;
        }
    }
    rows
}

impl<R: Real> Reading<'_, R> {
    /// The fluid at every point of `stencils` whose distinct nodes `nodes` and entry
    /// slots `map` [`interpolate::distinct_nodes`] gave: the per-node values, then the
    /// per-point sums. With a `pool` (and enough nodes to be worth it) each part runs
    /// on every thread over its own contiguous slice (one hand-over, a barrier between
    /// the two); without, on the caller alone. Same bits either way. `reads`: the
    /// values each point needs (the others zero).
    pub(super) fn interpolate(
        &self,
        stencils: &Stencils,
        nodes: &[u32],
        map: &mut NodeMap,
        pool: Option<&pool::Pool>,
        reads: Reads,
    ) -> Vec<Probe> {
        let (entry, values, present) = map.parts(nodes.len());
        let mut out = vec![Probe::default(); stencils.len()];
        // Few nodes: not worth waking the pool.
        let parts = match pool {
            Some(p) if nodes.len() >= 256 => p.threads(),
            _ => 1,
        };
        let (nv, np) = (values.len(), out.len());
        let (vchunk, pchunk) = (nv.div_ceil(parts).max(1), np.div_ceil(parts).max(1));
        let vptr = SendPtr(values.as_mut_ptr());
        let hptr = SendPtr(present.as_mut_ptr());
        let optr = SendPtr(out.as_mut_ptr());
        let (vptr, hptr, optr) = (&vptr, &hptr, &optr);
        let barrier = pool::Barrier::new(parts);
        let poison = AtomicBool::new(false);
        // some node without a value (solid): the gather then tests every entry
        let partial = AtomicBool::new(false);
        let job = |id: usize| {
            let _flag = PanicFlag(&poison);
            let (a, b) = ((id * vchunk).min(nv), ((id + 1) * vchunk).min(nv));
            // SAFETY: thread `id` alone writes values[a..b] and present[a..b] before the
            // barrier and out[c..d] after it; every thread reads `values` and `present`
            // only after the barrier. All outlive the job (pool.run returns when all are
            // done).
            let mine = unsafe { std::slice::from_raw_parts_mut(vptr.0.add(a), b - a) };
            let have = unsafe { std::slice::from_raw_parts_mut(hptr.0.add(a), b - a) };
            let all = probes::node_values(
                self.isa,
                &self.st,
                self.solid,
                self.src,
                self.conv,
                &self.forcing,
                self.tau,
                &nodes[a..b],
                mine,
                have,
            );
            if !all {
                partial.store(true, Relaxed);
            }
            if !barrier.wait_unless(&poison) {
                return;
            }
            let values = unsafe { std::slice::from_raw_parts(vptr.0 as *const _, nv) };
            let present = unsafe { std::slice::from_raw_parts(hptr.0 as *const bool, nv) };
            let present = partial.load(Relaxed).then_some(present);
            let (c, d) = ((id * pchunk).min(np), ((id + 1) * pchunk).min(np));
            let mine = unsafe { std::slice::from_raw_parts_mut(optr.0.add(c), d - c) };
            interpolate::gather_values(self.isa, stencils, entry, values, present, c, mine, reads);
        };
        match pool {
            Some(p) if parts > 1 => p.run(&job),
            _ => job(0),
        }
        out
    }
}
