//! A step's work in row bands ([`Chunk`]): the bulk spans and wall spans of each band as
//! [`Run`]s of the bulk kernel in the storage of the backend's layout, and the boundary
//! nodes left for the per-node pass.

use super::fields::Stored;
use super::plan::{self, BNode, Part, Span};
use super::stream::offsets;
use crate::lattice::{Real, OPP, Q};

/// A run of nodes of one row the bulk kernel steps: storage span, per-direction pull
/// offsets in storage, the lattice row (for its force extent) and the lattice x of
/// its first node.
pub(super) struct Run {
    pub(super) span: Span,
    pub(super) off: [usize; Q],
    pub(super) row: usize,
    pub(super) x: usize,
}

/// The lattice x range `lo..hi` of one row's non-zero marker force (empty: none).
/// Only these nodes of a row take the field kernel: three capsules in the 1500 x 500
/// expansion put force in 54 rows, and 13 150 of those rows' 81 000 nodes lie
/// within the extents; the rest need not read the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Extent {
    pub(super) lo: u32,
    pub(super) hi: u32,
}

impl Extent {
    /// No force in the row.
    pub(super) const NONE: Extent = Extent {
        lo: u32::MAX,
        hi: 0,
    };

    /// Whether the row holds force.
    pub(super) fn any(self) -> bool {
        self.lo < self.hi
    }

    /// Widened to hold node `x`.
    pub(super) fn add(&mut self, x: u32) {
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x + 1);
    }
}

impl Run {
    /// The run's non-empty pieces before, within and after its row's force extent
    /// among `rows` (`None`: no force field), each with whether it is within.
    pub(super) fn pieces(&self, rows: Option<&[Extent]>) -> impl Iterator<Item = (Span, bool)> {
        let e = rows.map_or(Extent::NONE, |r| r[self.row]);
        let (a, b) = (self.x, self.x + self.span.len);
        let lo = (e.lo as usize).clamp(a, b);
        let hi = (e.hi as usize).clamp(lo, b);
        let at = |x0: usize, x1: usize| Span {
            start: self.span.start + (x0 - a),
            len: x1 - x0,
        };
        [(at(a, lo), false), (at(lo, hi), true), (at(hi, b), false)]
            .into_iter()
            .filter(|(s, _)| s.len > 0)
    }
}

/// One row band of a step's work: its bulk spans, then its wall spans, as runs, and
/// the boundary nodes left for the per-node pass (storage indices).
///
/// Wall spans are runs of boundary nodes of one row that only pull from in-lattice
/// neighbours or bounce back off a wall or solid (no open edge, no moving wall, no
/// periodic wrap), each direction the same way along the run: the bulk kernel runs them
/// with per-direction offsets, a bounce direction reading plane `OPP[i]` of the node
/// itself. The loads and the collision are those of `boundary` (same bits).
pub(super) struct Chunk<R> {
    pub(super) runs: Vec<Run>,
    pub(super) bnodes: Vec<BNode<R>>,
    /// Index of each of `bnodes` among the plan's boundary nodes.
    pub(super) index: Vec<usize>,
    /// The lattice rows of the band's nodes (empty: none).
    pub(super) rows: std::ops::Range<usize>,
}

/// Row bands per thread of a step with a side job (see `CpuBackend::side_parts`).
pub(super) const SIDE_CHUNKS_PER_THREAD: usize = 16;

/// Shortest run of boundary nodes worth a wall span.
const MIN_WALL_SPAN: usize = 8;

/// The pull offsets a boundary node's resolved pulls amount to, if every direction is
/// a plain pull or a bounce without wall velocity (see [`Chunk`]).
fn wall_offsets<R: Real>(b: &BNode<R>, stride: usize, off: &[usize; Q]) -> Option<[usize; Q]> {
    if !b.open.is_empty() {
        return None;
    }
    let mut o = [0usize; Q];
    for i in 0..Q {
        let p = b.pull[i];
        if p.delta != R::from_f64(0.0) || p.at == plan::UNKNOWN {
            return None;
        }
        if p.at == (i * stride + b.node).wrapping_sub(off[i]) {
            o[i] = off[i];
        } else if p.at == OPP[i] * stride + b.node {
            o[i] = (i * stride).wrapping_sub(OPP[i] * stride);
        } else {
            return None;
        }
    }
    Some(o)
}

/// The position in a list of `c` bands of the band that ticket `k` takes: the two
/// halves interleaved (`0, h, 1, h + 1, ...`, `h = ceil(c / 2)`), so that the bands
/// that threads take at the same time lie about half the lattice apart. Two threads on
/// neighbouring bands at once pass the cache lines of their common edge back and
/// forth: in place, an edge row's nodes keep some of their nine locations in the next
/// band's first row, whose lines that band's thread writes too. The overlapped
/// coupled step's free and gated lists take this order (its 32 bands on two threads:
/// 4% less kernel time than in lattice order, alternated runs); the other steps keep
/// lattice order (the plain step's 8 bands: no gain). The order of the bands within a
/// step changes no value.
#[inline]
pub(super) fn interleaved(k: usize, c: usize) -> usize {
    let h = c.div_ceil(2);
    if k.is_multiple_of(2) {
        k / 2
    } else {
        h + k / 2
    }
}

/// The plan's row bands ([`Plan::partition`]) with their wall spans split off, in the
/// storage of `st`.
pub(super) fn chunks_of<R: Real>(st: &Stored<R>, parts: usize) -> Vec<Chunk<R>> {
    let (plan, lay, stride) = (st.plan, st.layout, st.stride);
    let off = offsets(plan.nx);
    let nx = plan.nx;
    let run = |start: usize, len: usize, o: Option<&[usize; Q]>| {
        // plain pulls move with the layout, bounces stay within the node's planes
        Run {
            span: Span {
                start: lay.at(start),
                len,
            },
            off: std::array::from_fn(|i| match o {
                Some(o) if o[i] != off[i] => (i * stride).wrapping_sub(OPP[i] * stride),
                _ => lay.pull_offset(start, i),
            }),
            row: start / nx,
            x: start % nx,
        }
    };
    plan.partition(parts)
        .into_iter()
        .map(|p: Part| {
            let bn = &plan.bnodes[p.bnodes.clone()];
            let row_of = plan.spans[p.spans.clone()]
                .iter()
                .map(|sp| sp.start / nx)
                .chain(bn.iter().map(|b| b.node / nx));
            let rows = row_of
                .fold(None, |r: Option<(usize, usize)>, y| {
                    Some(r.map_or((y, y), |(a, b)| (a.min(y), b.max(y))))
                })
                .map_or(0..0, |(a, b)| a..b + 1);
            let sig: Vec<Option<[usize; Q]>> = bn
                .iter()
                .map(|b| wall_offsets(b, plan.stride, &off))
                .collect();
            let mut runs: Vec<Run> = plan.spans[p.spans.clone()]
                .iter()
                .map(|sp| run(sp.start, sp.len, None))
                .collect();
            let mut rest = Vec::new();
            let mut index = Vec::new();
            let mut a = 0;
            while a < bn.len() {
                let mut b = a + 1;
                while b < bn.len()
                    && sig[a].is_some()
                    && sig[b] == sig[a]
                    && bn[b].node == bn[b - 1].node + 1
                    && bn[b].node / plan.nx == bn[a].node / plan.nx
                {
                    b += 1;
                }
                let k0 = p.bnodes.start + a;
                match sig[a] {
                    Some(o) if b - a >= MIN_WALL_SPAN => {
                        runs.push(run(bn[a].node, b - a, Some(&o)))
                    }
                    _ => {
                        rest.extend_from_slice(&st.bnodes[k0..k0 + b - a]);
                        index.extend(k0..k0 + b - a);
                    }
                }
                a = b;
            }
            Chunk {
                runs,
                bnodes: rest,
                index,
                rows,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::interleaved;

    /// Every band count's order takes each band once, and the first two tickets take
    /// bands half the list apart.
    #[test]
    fn interleaved_order_is_a_permutation_with_far_neighbours() {
        for c in 1..=70 {
            let mut seen = vec![false; c];
            for k in 0..c {
                let b = interleaved(k, c);
                assert!(
                    b < c && !seen[b],
                    "{c} bands: ticket {k} takes band {b} again or beyond"
                );
                seen[b] = true;
            }
            if c >= 2 {
                assert_eq!(
                    interleaved(1, c) - interleaved(0, c),
                    c.div_ceil(2),
                    "{c} bands"
                );
            }
        }
    }
}
