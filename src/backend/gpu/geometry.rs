//! The geometry buffer, the uniform parameters and the initial state, encoded from
//! the neutral [`Plan`] (nothing here re-derives the geometry).
//!
//! `geo` layout (u32 words; offsets in [`Params`]):
//! - `[0, nodes)`: a [`Flag`] per node;
//! - `off_bnd`: the boundary node list (the plan's boundary nodes, in node order);
//! - `off_espeed`: per edge node (the plan's edge-table order), the inlet speed (f32 bits);
//! - `off_cslot`: per edge node, its convective node number or [`NO_SLOT`];
//! - `off_tab`: per boundary node 19 words: 9 source indices into the population
//!   buffer, 9 deltas (f32 bits, moving walls), one owner word (3 bits per direction:
//!   0 the pull gives it, 1 + side the open edge whose rule sets it).

use super::params::{EdgeCode, Flag, Params, NO_SLOT};
use crate::backend::plan::{Plan, UNKNOWN};
use crate::domain::Domain;
use crate::lattice::Q;

/// Everything the GPU backend uploads at construction.
pub(super) struct Geometry {
    /// The geometry buffer.
    pub words: Vec<u32>,
    /// The uniform parameters (`use_force` 0).
    pub params: Params,
    /// Number of convective nodes (the history has 3 values per node).
    pub n_conv: usize,
    /// Initial populations, `g[i * nodes + n]`.
    pub g0: Vec<f32>,
    /// Initial convective history.
    pub conv0: Vec<f32>,
}

impl Geometry {
    /// Encode `domain` (its plan in the canonical layout, stride = nodes).
    pub(super) fn encode(domain: &Domain) -> Self {
        let plan = Plan::<f32>::new(domain);
        let nodes = plan.nodes;
        let mut geo = vec![Flag::Solid as u32; nodes];
        for s in &plan.spans {
            geo[s.start..s.start + s.len].fill(Flag::Bulk as u32);
        }
        for b in &plan.bnodes {
            geo[b.node] = Flag::Boundary as u32;
        }
        let off_bnd = geo.len() as u32;
        geo.extend(plan.bnodes.iter().map(|b| b.node as u32));
        let off_espeed = geo.len() as u32;
        geo.extend(plan.edge_speed.iter().map(|v| (*v as f32).to_bits()));
        let off_cslot = geo.len() as u32;
        geo.extend(
            plan.edge_conv
                .iter()
                .map(|s| s.map_or(NO_SLOT, |k| k as u32)),
        );
        let off_tab = geo.len() as u32;
        for b in &plan.bnodes {
            let owners = b.owners();
            let mut idx = [0u32; Q];
            let mut delta = [0u32; Q];
            let mut own = 0u32;
            for i in 0..Q {
                match owners[i] {
                    Some(side) => own |= (side as u32 + 1) << (3 * i),
                    None => {
                        let p = b.pull[i];
                        debug_assert_ne!(p.at, UNKNOWN, "an unknown without an owner");
                        idx[i] = p.at as u32;
                        delta[i] = p.delta.to_bits();
                    }
                }
            }
            geo.extend_from_slice(&idx);
            geo.extend_from_slice(&delta);
            geo.push(own);
        }

        let mut edge_type = [0u32; 4];
        let mut edge_val = [0f32; 4];
        for (k, e) in domain.edges.iter().enumerate() {
            let (t, v) = EdgeCode::of(*e);
            edge_type[k] = t as u32;
            edge_val[k] = v as f32;
        }
        let params = Params {
            nx: domain.nx as u32,
            ny: domain.ny as u32,
            nodes: nodes as u32,
            n_bnd: plan.bnodes.len() as u32,
            edge_type,
            edge_val,
            omega: (1.0 / domain.tau) as f32,
            pre: (1.0 - 0.5 / domain.tau) as f32,
            fx: domain.body_force[0] as f32,
            fy: domain.body_force[1] as f32,
            off_bnd,
            off_espeed,
            off_cslot,
            use_force: 0,
            off_tab,
            ..Default::default()
        };
        let mut g0 = vec![0f32; Q * nodes];
        plan.fill_initial(domain, &mut g0);
        let conv0 = plan.conv_of(&g0);
        Geometry {
            words: geo,
            params,
            n_conv: plan.conv_nodes,
            g0,
            conv0,
        }
    }
}
