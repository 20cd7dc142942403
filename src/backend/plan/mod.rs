//! The resolved per-node problem both backends run, built once per [`Domain`]: node
//! classification (bulk row spans: fluid nodes whose eight neighbours are in-lattice
//! fluid, streamed without a branch; and the boundary nodes), every boundary pull
//! resolved ([`resolve`]: the corner rule, periodic wrap, bounce-back, moving walls),
//! the open edges acting at each boundary node (`open`), the per-edge-node tables
//! and the convective numbering (`edges`) and the initial state. The CPU backend
//! runs a [`Plan`] directly; the GPU backend encodes its geometry buffer from one
//! (`backend::gpu::geometry`). Neither re-derives any of it.
//!
//! ## Layout of `conv_prev` (= `State::extra`)
//! Convective edges in the order left, right, bottom, top; along each edge the fluid
//! nodes in increasing coordinate; node number `k` counts over all of them. Slot
//! `k * 3 + j` holds direction `j` of the three with `e . n > 0` (n the inward normal),
//! in index order: left 1, 5, 8; right 3, 6, 7; bottom 2, 5, 6; top 4, 7, 8. A slot
//! whose direction an earlier open edge owns (a corner of two open edges) keeps its
//! initial value.

mod edges;
mod open;
mod resolve;

pub use edges::edge_index;
pub use open::{Open, Rule};
pub use resolve::{dir_of, incoming, on_edge, resolve, Source};

use crate::domain::{Domain, EdgeBc, Side};
use crate::lattice::{equilibrium, Real, E, OPP, Q};

/// Marker for an unknown population in [`Pull::at`].
pub const UNKNOWN: usize = usize::MAX;

/// A resolved pull: `g[at] + delta`, `at = plane * stride + node` in the source buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pull<R> {
    /// Index into the population buffer, or [`UNKNOWN`].
    pub at: usize,
    /// Added to the loaded value (moving-wall bounce-back), else zero.
    pub delta: R,
}

/// A fluid node outside the bulk, with its pulls resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct BNode<R> {
    /// Node index y * nx + x.
    pub node: usize,
    /// Per direction: where the streamed population comes from (`at == UNKNOWN`: set
    /// by an open rule).
    pub pull: [Pull<R>; Q],
    /// Open edges acting here, in the order left, right, bottom, top.
    pub open: Vec<Open<R>>,
}

impl<R> BNode<R> {
    /// Per direction, the open edge whose rule sets the population (`None`: the pull
    /// gives it).
    pub fn owners(&self) -> [Option<Side>; Q] {
        let mut own = [None; Q];
        for o in &self.open {
            for &i in &o.unknown[..o.count] {
                own[i] = Some(o.side);
            }
        }
        own
    }
}

/// A run of bulk nodes within one row: nodes `start .. start + len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// First node index.
    pub start: usize,
    /// Number of nodes.
    pub len: usize,
}

/// Everything a step needs to know about the geometry, precomputed.
#[derive(Debug, Clone)]
pub struct Plan<R> {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// nx * ny.
    pub nodes: usize,
    /// Distance between direction planes in a population buffer: `g[i * stride + n]`
    /// (`nodes` for the canonical layout of KERNELS.md; the backend pads it to a
    /// multiple of 16 so that every plane starts on a cache line).
    pub stride: usize,
    /// Bulk spans, sorted by start.
    pub spans: Vec<Span>,
    /// Boundary nodes, sorted by node.
    pub bnodes: Vec<BNode<R>>,
    /// Per lattice node: whether it is in `bnodes` (an O(1) test before the search,
    /// for the interpolation, which asks about a few thousand scattered nodes a step).
    pub is_bnode: Vec<bool>,
    /// Number of convective nodes (conv_prev has 3 * this entries).
    pub conv_nodes: usize,
    /// Per convective node k: its lattice node, and its three slot directions.
    pub conv_cells: Vec<(usize, [usize; 3])>,
    /// Per edge node ([`edge_index`] order): the prescribed inlet speed (zero off
    /// velocity edges).
    pub edge_speed: Vec<f64>,
    /// Per edge node ([`edge_index`] order): its convective node number, `None` off
    /// convective edges and on solids.
    pub edge_conv: Vec<Option<usize>>,
}

impl<R: Real> Plan<R> {
    /// Classify every node of `d`, for the canonical layout `g[i * nodes + n]`.
    pub fn new(d: &Domain) -> Self {
        Self::with_stride(d, d.nx * d.ny)
    }

    /// Classify every node of `d`, for buffers laid out as `g[i * stride + n]`.
    pub fn with_stride(d: &Domain, stride: usize) -> Self {
        let (nx, ny) = (d.nx, d.ny);
        let nodes = nx * ny;
        assert!(stride >= nodes, "plane stride {stride} below {nodes} nodes");
        assert_eq!(d.solid.len(), nodes, "solid mask length");
        assert!(nx >= 2 && ny >= 2, "lattice must be at least 2 x 2");
        for (a, b) in [(Side::Left, Side::Right), (Side::Bottom, Side::Top)] {
            assert_eq!(
                d.edge(a) == EdgeBc::Periodic,
                d.edge(b) == EdgeBc::Periodic,
                "periodic edges come in pairs ({a:?}/{b:?})"
            );
        }
        let fluid = |x: i64, y: i64| {
            x >= 0
                && y >= 0
                && (x as usize) < nx
                && (y as usize) < ny
                && !d.solid[y as usize * nx + x as usize]
        };
        let is_bulk = |x: usize, y: usize| {
            E.iter()
                .all(|e| fluid(x as i64 + e[0] as i64, y as i64 + e[1] as i64))
        };
        let edges = edges::EdgeTables::new(d);
        let mut spans = Vec::new();
        let mut bnodes = Vec::new();
        for y in 0..ny {
            let mut run: Option<usize> = None;
            for x in 0..nx {
                let n = y * nx + x;
                let bulk = !d.solid[n] && is_bulk(x, y);
                if bulk {
                    run.get_or_insert(n);
                } else {
                    if let Some(s) = run.take() {
                        spans.push(Span {
                            start: s,
                            len: n - s,
                        });
                    }
                    if !d.solid[n] {
                        bnodes.push(Self::bnode(d, stride, x, y, &edges));
                    }
                }
            }
            if let Some(s) = run {
                spans.push(Span {
                    start: s,
                    len: y * nx + nx - s,
                });
            }
        }
        let mut is_bnode = vec![false; nodes];
        for b in &bnodes {
            is_bnode[b.node] = true;
        }
        Plan {
            nx,
            ny,
            nodes,
            stride,
            spans,
            bnodes,
            is_bnode,
            conv_nodes: edges.conv_cells.len(),
            conv_cells: edges.conv_cells,
            edge_speed: edges.speed,
            edge_conv: edges.conv,
        }
    }

    fn bnode(d: &Domain, stride: usize, x: usize, y: usize, e: &edges::EdgeTables) -> BNode<R> {
        let n = y * d.nx + x;
        let src: [Source; Q] = std::array::from_fn(|i| resolve(d, x, y, i));
        BNode {
            node: n,
            pull: std::array::from_fn(|i| pull_of(stride, n, i, src[i])),
            open: open::open_edges(d, stride, x, y, &src, &e.speed, &e.conv),
        }
    }

    /// Write the initial populations into `g` (layout `g[i * stride + n]`): the
    /// equilibrium of the domain's initial fields (`init_drho`, `init_u`; else rest)
    /// at every fluid node. Solid entries are left as they are (zeros, never read).
    pub fn fill_initial(&self, d: &Domain, g: &mut [R]) {
        let stride = self.stride;
        for n in 0..self.nodes {
            if d.solid[n] {
                continue;
            }
            let drho = d.init_drho.as_ref().map_or(0.0, |v| v[n]);
            let u = d.init_u.as_ref().map_or([0.0; 2], |v| v[n]);
            let eq = equilibrium(drho, u);
            for i in 0..Q {
                g[i * stride + n] = R::from_f64(eq[i]);
            }
        }
    }

    /// The convective history of populations `g` (layout `g[i * stride + n]`): each
    /// slot's population, `conv[3 k + j] = g[dir_j * stride + node_k]`. Applied to
    /// the initial populations it gives the initial `conv_prev`.
    pub fn conv_of(&self, g: &[R]) -> Vec<R> {
        let mut conv = vec![R::from_f64(0.0); 3 * self.conv_nodes];
        for (k, (n, dirs)) in self.conv_cells.iter().enumerate() {
            for j in 0..3 {
                conv[3 * k + j] = g[dirs[j] * self.stride + n];
            }
        }
        conv
    }

    /// Index of the boundary node at lattice node `n`, if it is one.
    pub fn find_bnode(&self, n: usize) -> Option<usize> {
        if !self.is_bnode[n] {
            return None;
        }
        self.bnodes.binary_search_by_key(&n, |b| b.node).ok()
    }

    /// Split the rows into `parts` contiguous bands of about equal work (a boundary node
    /// counts as `BOUNDARY_COST` bulk nodes). Returns, per band, the ranges of
    /// `spans` and `bnodes` it owns.
    pub fn partition(&self, parts: usize) -> Vec<Part> {
        const BOUNDARY_COST: usize = 4;
        let mut row_work = vec![0usize; self.ny];
        for s in &self.spans {
            row_work[s.start / self.nx] += s.len;
        }
        for b in &self.bnodes {
            row_work[b.node / self.nx] += BOUNDARY_COST;
        }
        let total: usize = row_work.iter().sum();
        let mut cuts = vec![0usize];
        let mut acc = 0;
        for (y, w) in row_work.iter().enumerate() {
            acc += w;
            let k = cuts.len();
            if k < parts && acc * parts >= total * k && y + 1 < self.ny {
                cuts.push(y + 1);
            }
        }
        while cuts.len() < parts {
            cuts.push(self.ny);
        }
        cuts.push(self.ny);
        (0..parts)
            .map(|p| {
                let (lo, hi) = (cuts[p] * self.nx, cuts[p + 1] * self.nx);
                let s0 = self.spans.partition_point(|s| s.start < lo);
                let s1 = self.spans.partition_point(|s| s.start < hi);
                let b0 = self.bnodes.partition_point(|b| b.node < lo);
                let b1 = self.bnodes.partition_point(|b| b.node < hi);
                Part {
                    spans: s0..s1,
                    bnodes: b0..b1,
                }
            })
            .collect()
    }
}

/// The work of one thread: ranges into [`Plan::spans`] and [`Plan::bnodes`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    /// Range of spans.
    pub spans: std::ops::Range<usize>,
    /// Range of boundary nodes.
    pub bnodes: std::ops::Range<usize>,
}

/// The pull of direction `i` at node `x_node` from a resolved source, for planes
/// `stride` apart.
fn pull_of<R: Real>(stride: usize, x_node: usize, i: usize, s: Source) -> Pull<R> {
    match s {
        Source::Node(m) => Pull {
            at: i * stride + m,
            delta: R::from_f64(0.0),
        },
        Source::Bounce(dl) => Pull {
            at: OPP[i] * stride + x_node,
            delta: R::from_f64(dl),
        },
        Source::Unknown(_) => Pull {
            at: UNKNOWN,
            delta: R::from_f64(0.0),
        },
    }
}
