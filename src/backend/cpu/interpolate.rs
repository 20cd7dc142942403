//! `interpolate`: fluid values at points (markers, probes) as `sum_k w_k q(node_k)`,
//! q the streamed moments of `fields` plus the viscous stress from the
//! non-equilibrium part, `sigma_ab = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_ia e_ib`.
//! Solid stencil nodes contribute zero. Only the stencil nodes are visited.

use super::boundary::Forcing;
use super::fields::{in_plan_layout, moments, streamed, Stored};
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
    let mut map = NodeMap::default();
    interpolate_with(
        plan, is_solid, src, conv_prev, forcing, tau, stencils, &mut map,
    )
}

/// Scratch of [`interpolate_with`]: a lattice-sized map from node to its slot among the
/// distinct stencil nodes (all `u32::MAX` between calls: only touched entries are
/// reset), the slot of every stencil entry of the last [`distinct_nodes`] call, and
/// the per-node values and flags of [`node_values`] (kept between calls, so a step
/// allocates and clears none of them).
#[derive(Debug, Default, Clone)]
pub struct NodeMap {
    slot: Vec<u32>,
    entry: Vec<u32>,
    values: Vec<[f64; 6]>,
    present: Vec<bool>,
}

impl NodeMap {
    /// The entry slots of the last [`distinct_nodes`] call, and value and flag slices
    /// for `n` nodes (contents left from earlier calls: [`node_values`] writes all).
    pub fn parts(&mut self, n: usize) -> (&[u32], &mut [[f64; 6]], &mut [bool]) {
        if self.values.len() < n {
            self.values.resize(n, [0.0; 6]);
            self.present.resize(n, false);
        }
        (&self.entry, &mut self.values[..n], &mut self.present[..n])
    }
}

/// [`interpolate`] computing each distinct stencil node's moments once: neighbouring
/// markers and probes share most of their nodes, so this visits ~4x fewer nodes. The
/// per-point sums run in the same order over the same per-node values, so the result
/// is bit-identical to evaluating every entry on its own.
#[allow(clippy::too_many_arguments)]
pub fn interpolate_with<R: Real>(
    plan: &Plan<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    stencils: &Stencils,
    map: &mut NodeMap,
) -> Vec<Probe> {
    let nodes = distinct_nodes(stencils, map, is_solid.len());
    let (entry, values, present) = map.parts(nodes.len());
    let whole = in_plan_layout(plan, |st| {
        node_values(
            st, is_solid, src, conv_prev, forcing, tau, &nodes, values, present,
        )
    });
    let mut out = vec![Probe::default(); stencils.len()];
    gather_values(
        stencils,
        entry,
        values,
        (!whole).then_some(&present[..]),
        0,
        &mut out,
    );
    out
}

/// The distinct nodes of `stencils` in order of first use; `map` then holds each
/// entry's slot among them (for [`gather_values`]) and its node map is clear again.
pub fn distinct_nodes(stencils: &Stencils, map: &mut NodeMap, lattice_nodes: usize) -> Vec<u32> {
    if map.slot.len() != lattice_nodes {
        map.slot = vec![u32::MAX; lattice_nodes];
    }
    let mut nodes: Vec<u32> = Vec::with_capacity(stencils.node.len() / 4);
    map.entry.resize(stencils.node.len(), 0);
    for (&n, e) in stencils.node.iter().zip(map.entry.iter_mut()) {
        let s = &mut map.slot[n as usize];
        if *s == u32::MAX {
            *s = nodes.len() as u32;
            nodes.push(n);
        }
        *e = *s;
    }
    for &n in &nodes {
        map.slot[n as usize] = u32::MAX;
    }
    nodes
}

/// One node's probe as `[drho, ux, uy, sxx, sxy, syy]` (the layout of the per-node
/// values the gather sums: six independent sums, one per component).
#[inline]
fn lanes(q: &Probe) -> [f64; 6] {
    [
        q.drho,
        q.u[0],
        q.u[1],
        q.stress[0],
        q.stress[1],
        q.stress[2],
    ]
}

/// Nodes ahead of the one being computed whose populations [`node_values`] asks the
/// caches for: the stencil nodes are scattered over many rows of a lattice the step has
/// just streamed through, so each of their nine loads would otherwise wait on memory.
const PREFETCH_AHEAD: usize = 8;

/// A hint to fetch the populations fluid node `n` reads if it is a bulk node (none for
/// a boundary node).
#[inline(always)]
fn prefetch_node<R: Real>(st: &Stored<R>, src: &[R], n: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if st.plan.is_bnode[n] || !st.layout.stored(n) {
            return;
        }
        let base = src.as_ptr();
        for at in st.bulk_reads(n) {
            // SAFETY: a prefetch is a hint and does not access memory architecturally
            unsafe {
                std::arch::x86_64::_mm_prefetch(
                    base.wrapping_add(at) as *const i8,
                    std::arch::x86_64::_MM_HINT_T0,
                )
            };
        }
    }
}

/// The probe of each node of `nodes` into `out` as [`lanes`], and in `present` whether
/// it has one (false: solid, its lanes zero): the part that can run on several
/// threads, each on its own slices (all three of one length). Returns whether every
/// node has one. Buffers stored as `st` says; bulk nodes pull from their
/// neighbours, boundary nodes go through [`streamed`] (same values).
#[allow(clippy::too_many_arguments)]
pub fn node_values<R: Real>(
    st: &Stored<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    nodes: &[u32],
    out: &mut [[f64; 6]],
    present: &mut [bool],
) -> bool {
    let plan = st.plan;
    let mut all = true;
    for (j, ((o, h), &n)) in out
        .iter_mut()
        .zip(present.iter_mut())
        .zip(nodes)
        .enumerate()
    {
        if let Some(&m) = nodes.get(j + PREFETCH_AHEAD) {
            if !is_solid[m as usize] {
                prefetch_node(st, src, m as usize);
            }
        }
        let n = n as usize;
        if is_solid[n] {
            (*o, *h, all) = ([0.0; 6], false, false);
            continue;
        }
        let g = if plan.is_bnode[n] {
            match streamed(st, is_solid, src, conv_prev, forcing, n) {
                Some(g) => g,
                None => {
                    (*o, *h, all) = ([0.0; 6], false, false);
                    continue;
                }
            }
        } else {
            st.bulk_reads(n).map(|at| src[at].to_f64())
        };
        let f = forcing.at(st.layout.at(n)).map(|v| v.to_f64());
        *o = lanes(&node_probe(&g, f, tau));
        *h = true;
    }
    all
}

/// Sum the node values into the points `first..first + out.len()` of `stencils` with
/// their weights (`entry`: the entry slots of the [`distinct_nodes`] call that numbered
/// `values`, [`NodeMap::parts`]); every point's sum runs over its entries in order,
/// each component on its own, skipping the nodes without a value (`present`; `None`:
/// every node has one).
pub fn gather_values(
    stencils: &Stencils,
    entry: &[u32],
    values: &[[f64; 6]],
    present: Option<&[bool]>,
    first: usize,
    out: &mut [Probe],
) {
    for (k, o) in out.iter_mut().enumerate() {
        let p = first + k;
        let (a, b) = (stencils.start[p] as usize, stencils.start[p + 1] as usize);
        let (slots, weights) = (&entry[a..b], &stencils.weight[a..b]);
        let mut acc = [0.0f64; 6];
        match present {
            // the common case (no solid node): no test per entry
            None => {
                for (s, w) in slots.iter().zip(weights) {
                    let q = &values[*s as usize];
                    for c in 0..6 {
                        acc[c] += w * q[c];
                    }
                }
            }
            Some(present) => {
                for (s, w) in slots.iter().zip(weights) {
                    if !present[*s as usize] {
                        continue;
                    }
                    let q = &values[*s as usize];
                    for c in 0..6 {
                        acc[c] += w * q[c];
                    }
                }
            }
        }
        *o = Probe {
            drho: acc[0],
            u: [acc[1], acc[2]],
            stress: [acc[3], acc[4], acc[5]],
        };
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;
    use crate::backend::Backend;
    use crate::domain::{Domain, EdgeBc};

    /// A periodic channel between walls with a patterned, non-trivial initial velocity.
    fn sheared_channel(nx: usize, ny: usize, px: usize, py: usize) -> Domain {
        let mut d = Domain::new_box(
            nx,
            ny,
            [
                EdgeBc::Periodic,
                EdgeBc::Periodic,
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            0.8,
        );
        let u = |n: usize| {
            [
                0.01 * ((n % px) as f64 - (px / 2) as f64),
                0.002 * ((n % py) as f64),
            ]
        };
        d.init_u = Some((0..nx * ny).map(u).collect());
        d
    }

    /// The deduplicating path gives the same bits as evaluating every entry alone
    /// (`interpolate` with a fresh map per point), with overlapping stencils.
    #[test]
    fn dedup_matches_per_entry_evaluation_bit_for_bit() {
        let d = sheared_channel(24, 16, 7, 5);
        let mut b = CpuBackend::<f64>::new(&d, 1);
        b.step(3);
        // 30 points whose 3x3 stencils overlap, one touching the wall row.
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        for p in 0..30u32 {
            for k in 0..9u32 {
                st.node.push((p % 5) + 3 + (k % 3) + 24 * (p / 5 + k / 3));
                st.weight.push(0.1 + 0.01 * (p + k) as f64);
            }
            st.start.push(st.node.len() as u32);
        }
        let got = b.interpolate(&st);
        for p in 0..st.len() {
            let one = Stencils {
                start: vec![0, 9],
                node: st.node[9 * p..9 * p + 9].to_vec(),
                weight: st.weight[9 * p..9 * p + 9].to_vec(),
            };
            let want = b.interpolate(&one)[0];
            assert_eq!(got[p], want, "point {p}");
        }
        // and a second call with the same scratch gives the same again
        assert_eq!(b.interpolate(&st), got);
    }

    /// The threaded path (>= 256 distinct nodes on 2 threads) gives the same bits as
    /// one thread.
    #[test]
    fn threaded_matches_one_thread() {
        let d = sheared_channel(64, 48, 11, 7);
        let mut one = CpuBackend::<f32>::new(&d, 1);
        let mut two = CpuBackend::<f32>::new(&d, 2);
        one.step(2);
        two.step(2);
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        for p in 0..400u32 {
            for k in 0..9u32 {
                st.node.push((p * 7 + k * 13) % (64 * 48));
                st.weight.push(0.05 + 0.001 * ((p + k) % 17) as f64);
            }
            st.start.push(st.node.len() as u32);
        }
        assert_eq!(one.interpolate(&st), two.interpolate(&st));
    }
}
