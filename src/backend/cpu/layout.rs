//! `layout`: where the CPU backend keeps each lattice node's populations. Every row
//! stores only the nodes from its first to its last fluid node, rows back to back, so
//! that storage index `s(n) = n - shift[y]` for node `n` of row `y`. A geometry whose
//! rows start or end in solid (the expansion's step, a channel inside a larger box)
//! then streams through memory without gaps: with a 500-node solid gap per row, the
//! bulk ran 15-20% slower per node than on gap-free rows of the same length
//! (1000-node rows, 500 rows, f32, one thread), the memory behind each row's end
//! being fetched for nothing. Solids inside a row's run
//! (obstacles) keep their storage; solid nodes are never read or written.
//!
//! Pull offsets stay constant along a row: node `n - e_i` of row `y - e_iy` sits at
//! `s(n) - (s(n) - s(n - e_i))`, the difference fixed by the two rows' shifts
//! ([`Layout::pull_offsets`]). `CAPFLOW_COMPACT=0` keeps the full rows (every shift
//! zero) for comparisons.

use super::plan::{BNode, Pull, UNKNOWN};
use crate::domain::Domain;
use crate::lattice::{Real, E, Q};

/// The storage map of one domain.
///
/// Along with it the backend keeps its boundary nodes [`remap`](Layout::remap)ped (see
/// `super::fields::Stored`).
#[derive(Debug, Clone)]
pub struct Layout {
    nx: usize,
    /// Per row: lattice index minus storage index of its nodes.
    shift: Vec<usize>,
    /// Per row: the stored x range `lo..hi` (empty for a row without fluid).
    extent: Vec<(usize, usize)>,
    /// Stored nodes.
    nodes: usize,
}

impl Layout {
    /// The compact layout of `d` (`compact = false`: every row whole, the identity map).
    pub fn new(d: &Domain, compact: bool) -> Self {
        let (nx, ny) = (d.nx, d.ny);
        let mut shift = Vec::with_capacity(ny);
        let mut extent = Vec::with_capacity(ny);
        let mut next = 0;
        for y in 0..ny {
            let row = &d.solid[y * nx..(y + 1) * nx];
            let (lo, hi) = if compact {
                match row.iter().position(|s| !s) {
                    Some(lo) => (lo, nx - row.iter().rev().position(|s| !s).unwrap_or(0)),
                    None => (0, 0),
                }
            } else {
                (0, nx)
            };
            // row y's node lo lands at storage `next`
            shift.push(y * nx + lo - next);
            extent.push((lo, hi));
            next += hi - lo;
        }
        Layout {
            nx,
            shift,
            extent,
            nodes: next,
        }
    }

    /// Whole rows of an `nx` x `ny` lattice: storage index = node index.
    pub fn whole(nx: usize, ny: usize) -> Self {
        Layout {
            nx,
            shift: vec![0; ny],
            extent: vec![(0, nx); ny],
            nodes: nx * ny,
        }
    }

    /// The layout from `CAPFLOW_COMPACT` (`0`: whole rows; default compact).
    pub fn from_env(d: &Domain) -> Self {
        Self::new(d, std::env::var("CAPFLOW_COMPACT").as_deref() != Ok("0"))
    }

    /// Stored nodes (the plane length before padding).
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Whether lattice node `n` has storage.
    pub fn stored(&self, n: usize) -> bool {
        self.row_extent(n / self.nx).contains(&(n % self.nx))
    }

    /// The stored x range of row `y`.
    #[inline]
    pub fn row_extent(&self, y: usize) -> std::ops::Range<usize> {
        let (lo, hi) = self.extent[y];
        lo..hi
    }

    /// Storage index of lattice node `n` (which must be [`stored`](Self::stored)).
    #[inline]
    pub fn at(&self, n: usize) -> usize {
        self.at_in_row(n, n / self.nx)
    }
    /// [`Layout::at`] of node `n` of row `y` (no division).
    #[inline]
    pub fn at_in_row(&self, n: usize, y: usize) -> usize {
        n - self.shift[y]
    }

    /// Storage index of lattice node `n - e_i` for node `n` in row `y` (no wrap:
    /// `n - e_i` is in the lattice).
    #[inline]
    pub fn neighbour(&self, n: usize, y: usize, i: usize) -> usize {
        let m = (n as isize - E[i][0] as isize - E[i][1] as isize * self.nx as isize) as usize;
        m - self.shift[(y as isize - E[i][1] as isize) as usize]
    }

    /// `s(n) - s(n - e_i)` (wrapping) for lattice node `n` whose neighbour `n - e_i` is
    /// in the lattice: the pull offset of direction `i` along a run through `n`, the
    /// same for every node of its row.
    pub fn pull_offset(&self, n: usize, i: usize) -> usize {
        self.at(n).wrapping_sub(self.neighbour(n, n / self.nx, i))
    }

    /// [`pull_offset`](Self::pull_offset) for every direction (a bulk node).
    pub fn pull_offsets(&self, n: usize) -> [usize; Q] {
        std::array::from_fn(|i| self.pull_offset(n, i))
    }

    /// `b` with every population index moved from the canonical layout
    /// (`plane * canon + node`) to this one (`plane * stride + s(node)`), the node and
    /// the open edges' inner nodes to storage indices.
    pub fn remap<R: Real>(&self, b: &BNode<R>, canon: usize, stride: usize) -> BNode<R> {
        let pull = |p: &Pull<R>| {
            if p.at == UNKNOWN {
                return *p;
            }
            let (plane, n) = (p.at / canon, p.at % canon);
            assert!(
                self.stored(n),
                "a pull reads node {n}, which has no storage"
            );
            Pull {
                at: plane * stride + self.at(n),
                delta: p.delta,
            }
        };
        let mut r = b.clone();
        r.node = self.at(b.node);
        for p in r.pull.iter_mut() {
            *p = pull(p);
        }
        for o in r.open.iter_mut() {
            o.inner = self.at(o.inner);
            for k in 0..o.count {
                o.inner_pull[k] = pull(&o.inner_pull[k]);
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::EdgeBc;

    /// Rows keep their fluid run only, back to back; offsets along a row are constant.
    #[test]
    fn rows_back_to_back() {
        let mut d = Domain::new_box(10, 4, [EdgeBc::Periodic; 4], 1.0);
        for x in 0..3 {
            d.solid[x] = true; // row 0 starts at x = 3
            d.solid[3 * 10 + 9 - x] = true; // row 3 ends at x = 7
        }
        d.solid[10 + 5] = true; // an obstacle keeps its storage
        let l = Layout::new(&d, true);
        assert_eq!(l.nodes(), 7 + 10 + 10 + 7);
        assert_eq!(l.at(3), 0);
        assert_eq!(l.at(10), 7);
        assert_eq!(l.at(15), 12);
        assert_eq!(l.at(30), 27);
        assert!(!l.stored(0) && l.stored(15) && !l.stored(39));
        for n in [13, 14, 16, 21, 22, 25] {
            let (a, b) = (l.pull_offsets(n), l.pull_offsets(n + 1));
            assert_eq!(a, b, "offsets change along row at node {n}");
            for i in 0..Q {
                let m = (n as i32 - E[i][0] - 10 * E[i][1]) as usize;
                assert_eq!(
                    l.at(n).wrapping_sub(a[i]),
                    l.at(m),
                    "node {n} direction {i}"
                );
            }
        }
        let whole = Layout::new(&d, false);
        assert_eq!(whole.nodes(), 40);
        assert!((0..40).all(|n| whole.at(n) == n));
    }
}
