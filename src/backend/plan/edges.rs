//! Per-edge-node tables: one entry per node of each edge, in the order left (ny
//! nodes), right (ny), bottom (nx), top (nx), along each edge in increasing
//! coordinate ([`edge_index`]). The GPU keeps them in its geometry buffer with this
//! layout (`edge_base` in `shaders/common.wgsl`).
//!
//! The convective numbering follows the same order: the fluid nodes of convective
//! edges, numbered from 0 as they come. It defines the layout of `State::extra`
//! (three slots per node, see the module docs of [`super`]).

use super::resolve::incoming;
use crate::domain::{Domain, EdgeBc, Side};

/// Position of node `along` of edge `side` in the per-edge-node tables.
pub fn edge_index(d: &Domain, side: Side, along: usize) -> usize {
    let base = match side {
        Side::Left => 0,
        Side::Right => d.ny,
        Side::Bottom => 2 * d.ny,
        Side::Top => 2 * d.ny + d.nx,
    };
    base + along
}

/// The per-edge-node tables of a domain.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct EdgeTables {
    /// Prescribed inlet speed ([`Domain::inlet_speed`]; zero off velocity edges).
    pub speed: Vec<f64>,
    /// Convective node number, `None` off convective edges and on solids.
    pub conv: Vec<Option<usize>>,
    /// Per convective node: its lattice node and its three slot directions.
    pub conv_cells: Vec<(usize, [usize; 3])>,
}

impl EdgeTables {
    pub(super) fn new(d: &Domain) -> Self {
        let len = 2 * (d.nx + d.ny);
        let (mut speed, mut conv) = (Vec::with_capacity(len), Vec::with_capacity(len));
        let mut conv_cells = Vec::new();
        for side in Side::ALL {
            for a in 0..d.edge_len(side) {
                speed.push(d.inlet_speed(side, a));
                let n = d.edge_node(side, a);
                if d.edge(side) == EdgeBc::Convective && !d.solid[n] {
                    conv.push(Some(conv_cells.len()));
                    conv_cells.push((n, incoming(side.inward())));
                } else {
                    conv.push(None);
                }
            }
        }
        EdgeTables {
            speed,
            conv,
            conv_cells,
        }
    }
}
