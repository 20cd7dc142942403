//! The pull rules of docs/KERNELS.md and the corner rule of `domain.rs`, resolved per
//! (node, direction): the one implementation both backends build their tables from.

use crate::domain::{Domain, EdgeBc, Side};
use crate::lattice::{E, W};

/// Where `pull(x, i)` takes its value from (KERNELS.md, "pull").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// `src_i(node)`: an in-lattice fluid node (after periodic wrapping).
    Node(usize),
    /// Half-way bounce-back `src_opp(i)(x) + delta` (delta: moving wall, else 0).
    Bounce(f64),
    /// Set afterwards by the open edge's rule.
    Unknown(Side),
}

/// Resolve `pull(x, i)` by the rules of KERNELS.md and the corner rule of `domain.rs`.
/// The node (x, y) must be fluid.
pub fn resolve(d: &Domain, x: usize, y: usize, i: usize) -> Source {
    let (nx, ny) = (d.nx as i64, d.ny as i64);
    let mut sx = x as i64 - E[i][0] as i64;
    let mut sy = y as i64 - E[i][1] as i64;
    // (1) periodic edges wrap first
    if (sx < 0 && d.edge(Side::Left) == EdgeBc::Periodic)
        || (sx >= nx && d.edge(Side::Right) == EdgeBc::Periodic)
    {
        sx = sx.rem_euclid(nx);
    }
    if (sy < 0 && d.edge(Side::Bottom) == EdgeBc::Periodic)
        || (sy >= ny && d.edge(Side::Top) == EdgeBc::Periodic)
    {
        sy = sy.rem_euclid(ny);
    }
    if (0..nx).contains(&sx) && (0..ny).contains(&sy) {
        let s = (sy * nx + sx) as usize;
        return if d.solid[s] {
            Source::Bounce(0.0)
        } else {
            Source::Node(s)
        };
    }
    // Edges crossed, in the corner rule's order. Crossing an edge with e . n > 0 means
    // the node lies on it, so "node on an open edge with e . n > 0" is "crossed open".
    let crossed = [sx < 0, sx >= nx, sy < 0, sy >= ny];
    for (k, side) in Side::ALL.iter().enumerate() {
        if crossed[k] && d.edge(*side).is_open() {
            return Source::Unknown(*side);
        }
    }
    for (k, side) in Side::ALL.iter().enumerate() {
        if !crossed[k] {
            continue;
        }
        match d.edge(*side) {
            EdgeBc::Wall => return Source::Bounce(0.0),
            EdgeBc::MovingWall { speed } => {
                let uw = match side {
                    Side::Left | Side::Right => [0.0, speed],
                    Side::Bottom | Side::Top => [speed, 0.0],
                };
                let eu = E[i][0] as f64 * uw[0] + E[i][1] as f64 * uw[1];
                return Source::Bounce(6.0 * W[i] * eu);
            }
            _ => {}
        }
    }
    panic!("pull({x}, {y}, {i}): source outside through a periodic edge whose opposite edge is not periodic");
}

/// Directions with `e . n > 0` for an inward normal, in index order.
pub fn incoming(n: [i32; 2]) -> [usize; 3] {
    let mut out = [0; 3];
    let mut c = 0;
    for (i, e) in E.iter().enumerate() {
        if e[0] * n[0] + e[1] * n[1] > 0 {
            out[c] = i;
            c += 1;
        }
    }
    debug_assert_eq!(c, 3);
    out
}

/// Index of the lattice velocity equal to `v`.
pub fn dir_of(v: [i32; 2]) -> usize {
    E.iter().position(|e| *e == v).expect("a lattice velocity")
}

/// Whether (x, y) lies on the given edge.
pub fn on_edge(d: &Domain, side: Side, x: usize, y: usize) -> bool {
    match side {
        Side::Left => x == 0,
        Side::Right => x == d.nx - 1,
        Side::Bottom => y == 0,
        Side::Top => y == d.ny - 1,
    }
}
