//! The geometry buffer, the uniform parameters and the initial state, encoded from
//! the neutral [`Plan`] (nothing here re-derives the geometry).
//!
//! `geo` layout (u32 words; offsets in [`Params`]):
//! - `[0, nodes)`: a [`Flag`] per node;
//! - `off_bnd`: the boundary node list (the plan's boundary nodes, in node order);
//! - `off_espeed`: per edge node (the plan's edge-table order), the inlet speed (f32 bits);
//! - `off_cslot`: per edge node, its convective node number or [`NO_SLOT`];
//! - `off_tab`: per boundary node a row of [`PULL_WORDS`]: `Q` source indices into
//!   the population buffer, `Q` deltas (f32 bits, moving walls), one owner word
//!   ([`OWNER_BITS`] per direction: [`owner_code`]).

use super::params::{
    owner_code, EdgeCode, Flag, Params, NO_SLOT, OWNER_BITS, PULL_DELTA, PULL_OWNER, PULL_WORDS,
};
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
            let mut row = [0u32; PULL_WORDS as usize];
            for i in 0..Q {
                row[PULL_OWNER as usize] |= owner_code(owners[i]) << (OWNER_BITS * i as u32);
                if owners[i].is_none() {
                    let p = b.pull[i];
                    debug_assert_ne!(p.at, UNKNOWN, "an unknown without an owner");
                    row[i] = p.at as u32;
                    row[PULL_DELTA as usize + i] = p.delta.to_bits();
                }
            }
            geo.extend_from_slice(&row);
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

#[cfg(test)]
mod tests {
    use super::super::params::{OWNER_MASK, OWNER_PULL, OWNER_SIDE};
    use super::*;
    use crate::domain::{EdgeBc, Profile};

    /// The pull table holds one row of `PULL_WORDS` per boundary node, and each row
    /// decodes (with the layout constants the kernels read it with) to the plan's pull
    /// sources, deltas and open-edge owners.
    #[test]
    fn pull_table_rows_decode_to_the_plan() {
        let mut d = Domain::new_box(
            12,
            9,
            [
                EdgeBc::Velocity {
                    u_max: 0.03,
                    profile: Profile::Uniform,
                },
                EdgeBc::Convective,
                EdgeBc::Pressure { rho: 0.998 },
                EdgeBc::MovingWall { speed: 0.02 },
            ],
            0.8,
        );
        d.solid[4 * 12 + 5] = true;
        let geo = Geometry::encode(&d);
        let plan = Plan::<f32>::new(&d);
        let p = geo.params;
        assert_eq!(
            geo.words.len(),
            (p.off_tab + PULL_WORDS * p.n_bnd) as usize,
            "the table ends the buffer, one row per boundary node"
        );
        let (mut open, mut moving) = (0, 0);
        for (k, b) in plan.bnodes.iter().enumerate() {
            let row = &geo.words[(p.off_tab + PULL_WORDS * k as u32) as usize..];
            let own = row[PULL_OWNER as usize];
            let owners = b.owners();
            for i in 0..Q {
                let o = (own >> (OWNER_BITS * i as u32)) & OWNER_MASK;
                match owners[i] {
                    Some(side) => {
                        assert_eq!(o - OWNER_SIDE, side as u32, "node {} dir {i}", b.node);
                        open += 1;
                    }
                    None => {
                        assert_eq!(o, OWNER_PULL, "node {} dir {i}", b.node);
                        assert_eq!(row[i], b.pull[i].at as u32);
                        let delta = f32::from_bits(row[PULL_DELTA as usize + i]);
                        assert_eq!(delta.to_bits(), b.pull[i].delta.to_bits());
                        moving += (delta != 0.0) as usize;
                    }
                }
            }
            assert_eq!(
                own >> (OWNER_BITS * Q as u32),
                0,
                "bits beyond the directions"
            );
        }
        assert!(
            open > 0 && moving > 0,
            "the scene has open edges and a moving wall"
        );
    }
}
