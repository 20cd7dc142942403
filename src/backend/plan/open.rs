//! The open edges acting on one boundary node: which unknowns each sets, by which
//! rule, from which inner pulls. Adding a boundary condition means a [`Rule`] variant
//! here (and its code in each backend's boundary pass).

use super::edges::edge_index;
use super::resolve::{dir_of, incoming, on_edge, resolve, Source};
use super::{pull_of, Pull, UNKNOWN};
use crate::domain::{Domain, EdgeBc, Side};
use crate::lattice::{Real, E, Q};

/// The rule of an open edge at one node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule<R> {
    /// Zou-He with prescribed inward normal speed `u_n`.
    Velocity {
        /// Prescribed inward normal speed at this node.
        u_n: R,
    },
    /// Zou-He with prescribed density `rho`.
    Pressure {
        /// Prescribed density.
        rho: R,
    },
    /// Unknowns copied from the pull at the inner neighbour.
    ZeroGradient,
    /// Yang's convective outflow; `k` is the node's number in `conv_prev`.
    Convective {
        /// Node number in `conv_prev` (slots `3k..3k+3`).
        k: usize,
    },
}

/// One open edge acting on one boundary node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Open<R> {
    /// The edge.
    pub side: Side,
    /// Its rule here.
    pub rule: Rule<R>,
    /// Inward unit normal.
    pub n: [i32; 2],
    /// Inner neighbour x + n.
    pub inner: usize,
    /// Directions this edge sets (the first `count` entries).
    pub unknown: [usize; 3],
    /// How many directions this edge sets (3, or fewer at a corner of two open edges).
    pub count: usize,
    /// conv_prev slot j (0..3) of each unknown.
    pub slot: [usize; 3],
    /// Tangential sign s = e_i . t of each unknown (t = n rotated +90 degrees).
    pub tsign: [i32; 3],
    /// Directions of +t and -t (Zou-He's tangential correction).
    pub tdir: [usize; 2],
    /// Zou-He's weights of the knowns: 1 where e . n = 0, 2 where e . n < 0, else 0.
    pub known_weight: [R; Q],
    /// `pull(inner, i)` of each unknown (zero gradient / convective); an unknown at the
    /// inner node too is replaced by `src_i(inner)`.
    pub inner_pull: [Pull<R>; 3],
}

/// The open edges acting at fluid node (x, y), in the order left, right, bottom, top,
/// given its resolved sources `src`, the per-edge-node tables `edge_speed` and
/// `edge_conv` (see [`super::edges`]) and the plane stride of the pulls.
pub(super) fn open_edges<R: Real>(
    d: &Domain,
    stride: usize,
    x: usize,
    y: usize,
    src: &[Source; Q],
    edge_speed: &[f64],
    edge_conv: &[Option<usize>],
) -> Vec<Open<R>> {
    let n = y * d.nx + x;
    let mut open = Vec::new();
    for side in Side::ALL {
        let bc = d.edge(side);
        if !bc.is_open() || !on_edge(d, side, x, y) {
            continue;
        }
        let nrm = side.inward();
        let (ix, iy) = (x as i64 + nrm[0] as i64, y as i64 + nrm[1] as i64);
        assert!(
            ix >= 0 && iy >= 0 && (ix as usize) < d.nx && (iy as usize) < d.ny,
            "open edge {side:?} needs at least two nodes across"
        );
        let (ix, iy) = (ix as usize, iy as usize);
        let inner = iy * d.nx + ix;
        let slots = incoming(nrm);
        let mut o = Open {
            side,
            rule: Rule::ZeroGradient,
            n: nrm,
            inner,
            unknown: [0; 3],
            count: 0,
            slot: [0; 3],
            tsign: [0; 3],
            tdir: [dir_of([-nrm[1], nrm[0]]), dir_of([nrm[1], -nrm[0]])],
            known_weight: std::array::from_fn(|i| {
                let en = E[i][0] * nrm[0] + E[i][1] * nrm[1];
                R::from_f64(match en {
                    0 => 1.0,
                    e if e < 0 => 2.0,
                    _ => 0.0,
                })
            }),
            inner_pull: [Pull {
                at: UNKNOWN,
                delta: R::from_f64(0.0),
            }; 3],
        };
        for (j, &i) in slots.iter().enumerate() {
            if src[i] != Source::Unknown(side) {
                continue;
            }
            let c = o.count;
            o.unknown[c] = i;
            o.slot[c] = j;
            o.tsign[c] = E[i][0] * -nrm[1] + E[i][1] * nrm[0];
            // the inner neighbour's pull; if solid inner, bounce from it is
            // meaningless: fall back to src_i(x) itself
            o.inner_pull[c] = if d.solid[inner] {
                pull_of(stride, n, i, Source::Node(n))
            } else {
                match resolve(d, ix, iy, i) {
                    Source::Unknown(_) => pull_of(stride, inner, i, Source::Node(inner)),
                    s => pull_of(stride, inner, i, s),
                }
            };
            o.count += 1;
        }
        let along = match side {
            Side::Left | Side::Right => y,
            _ => x,
        };
        let e = edge_index(d, side, along);
        o.rule = match bc {
            EdgeBc::Velocity { .. } => Rule::Velocity {
                u_n: R::from_f64(edge_speed[e]),
            },
            EdgeBc::Pressure { rho } => Rule::Pressure {
                rho: R::from_f64(rho),
            },
            EdgeBc::Convective => Rule::Convective {
                k: edge_conv[e].expect("a fluid node of a convective edge has a slot"),
            },
            _ => Rule::ZeroGradient,
        };
        if o.count > 0 {
            open.push(o);
        }
    }
    open
}
