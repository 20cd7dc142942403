//! Where the device takes each marker point's weights from (the per-point word at
//! `MarkerHeader::off_wofs`, read by `shaders/mls.wgsl`): computed there from the
//! point's offset to its first node and the nodes of its stencil (a whole support:
//! Peskin's 4-point function; a support cut by walls or solids: the MLS fit, or the
//! normalised 4-point weights of the `peskin4` kernel), or uploaded.
//!
//! A read knows its points ([`ReadAt`]): [`read_source`] from the kernel and the
//! support. A spread knows only its stencils (`Backend::set_marker_forces`, and a
//! checkpoint stores only those), so [`spread_sources`] recovers each point from its
//! weights, `X = sum_k phi_k x_k / sum_k phi_k` (exact for every kernel whose
//! weights reproduce linear fields: MLS, and Peskin's function on a whole support),
//! and keeps the device's formula only where it gives back the stencil's weights
//! there (in f64, within [`SAME_WEIGHT`]); the other points (another kernel, a
//! `peskin4` cut support, a singular fit whose point the weights do not tell)
//! upload theirs. Every spread of the same stencils makes the same choices, so a
//! spread restored from a checkpoint gives the bits of the one it replaces.

use super::params::{FIT_SLOT, NORM_SLOT, NO_SLOT};
use crate::ib::{mls, Candidate, ReadAt, Stencils, TransferKernel};

/// Largest difference between a stencil's weight and the device's formula (in f64)
/// at the recovered point for which the device computes it: the recovery rounds at
/// about 1e-15; a stencil of another kernel differs by orders more.
const SAME_WEIGHT: f64 = 1e-9;

/// Whether point `p` of `st`, at `xy`, has its whole support: as many entries as a
/// support without walls or solids has (four per axis, three where the point lies on
/// a lattice line, whose outer two nodes weigh nothing).
fn whole(st: &Stencils, p: usize, xy: [f64; 2]) -> bool {
    let per_axis = |c: f64| if c.fract() == 0.0 { 3 } else { 4 };
    let n = (st.start[p + 1] - st.start[p]) as usize;
    n == per_axis(xy[0]) * per_axis(xy[1])
}

/// The weight source of read point `p` of `st` at `at.xy[p]` (a `peskin4` or `mls`
/// read: [`ReadAt::peskin4`]): [`NO_SLOT`] for a whole support, else [`FIT_SLOT`]
/// (MLS) or [`NORM_SLOT`] (`peskin4`).
pub(super) fn read_source(st: &Stencils, p: usize, at: &ReadAt<'_>) -> u32 {
    match () {
        _ if whole(st, p, at.xy[p]) => NO_SLOT,
        _ if at.kernel == TransferKernel::Mls => FIT_SLOT,
        _ => NORM_SLOT,
    }
}

/// Offset of lattice coordinate `k` from `k0` along an axis of `len` nodes,
/// unwrapped across a periodic edge (`axis_step` in `shaders/mls.wgsl`).
fn axis_step(k: usize, k0: usize, len: usize) -> f64 {
    let mut d = k as i64 - k0 as i64;
    if d > 4 {
        d -= len as i64;
    } else if d < -4 {
        d += len as i64;
    }
    d as f64
}

/// Whether `node` is a 4 x 4 block, row by row, from its first node (`step`: a
/// node's unwrapped offset from it).
fn whole4(node: &[u32], step: &impl Fn(u32) -> [f64; 2]) -> bool {
    node.len() == 16
        && node
            .iter()
            .enumerate()
            .all(|(k, &n)| step(n) == [(k % 4) as f64, (k / 4) as f64])
}

/// What a spread pack holds besides forces and stencils when the device weighs
/// some of its points ([`spread_sources`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SpreadWeights {
    /// Per point its offset `x(node0) - X` (f32 bits, two words).
    pub d0: Vec<u32>,
    /// Per point its weight source (`MarkerHeader::off_wofs`).
    pub src: Vec<u32>,
    /// The uploaded weights (f32 bits) of the points that take them, in order.
    pub weights: Vec<u32>,
}

/// The weight sources of the spread at `st` on an `nx` x `ny` lattice (see the module
/// docs); `None` where no point is weighed on the device (every weight goes up).
pub(super) fn spread_sources(st: &Stencils, nx: usize, ny: usize) -> Option<SpreadWeights> {
    let np = st.len();
    let mut out = SpreadWeights {
        d0: Vec::with_capacity(2 * np),
        src: Vec::with_capacity(np),
        weights: Vec::new(),
    };
    let mut cand: Vec<Candidate> = Vec::with_capacity(25);
    let mut fit = Vec::with_capacity(25);
    for p in 0..np {
        let (a, b) = (st.start[p] as usize, st.start[p + 1] as usize);
        let (node, w) = (&st.node[a..b], &st.weight[a..b]);
        let n0 = node.first().map_or(0, |&n| n as usize);
        let step = |n: u32| {
            let n = n as usize;
            [
                axis_step(n % nx, n0 % nx, nx),
                axis_step(n / nx, n0 / nx, ny),
            ]
        };
        // X - x(node0) from the first moments
        let (mut s0, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for (&n, &wk) in node.iter().zip(w) {
            let s = step(n);
            s0 += wk;
            sx += wk * s[0];
            sy += wk * s[1];
        }
        let known = s0.is_finite() && s0 != 0.0;
        let d0 = if known {
            [-sx / s0, -sy / s0]
        } else {
            [0.0; 2]
        };
        let near =
            |v: &mut dyn Iterator<Item = f64>| v.zip(w).all(|(x, y)| (x - y).abs() <= SAME_WEIGHT);
        let src = if !known {
            None
        } else if whole4(node, &step) && {
            // a 4 x 4 block from the first node, row by row: the weight function
            // once per line
            let wx: [f64; 4] = std::array::from_fn(|i| mls::weight(i as f64 + d0[0]));
            let wy: [f64; 4] = std::array::from_fn(|j| mls::weight(j as f64 + d0[1]));
            near(&mut (0..16).map(|k| wx[k % 4] * wy[k / 4]))
        } {
            Some(NO_SLOT)
        } else {
            cand.clear();
            for &n in node {
                let s = step(n);
                let (dx, dy) = (s[0] + d0[0], s[1] + d0[1]);
                let wk = mls::weight(dx) * mls::weight(dy);
                cand.push(Candidate {
                    node: n,
                    dx,
                    dy,
                    w: wk,
                });
            }
            mls::shape_functions(&cand, &mut fit);
            near(&mut fit.iter().copied()).then_some(FIT_SLOT)
        };
        let src = src.unwrap_or_else(|| {
            let slot = out.weights.len() as u32;
            out.weights.extend(w.iter().map(|x| (*x as f32).to_bits()));
            slot
        });
        out.src.push(src);
        out.d0
            .extend_from_slice(&[(d0[0] as f32).to_bits(), (d0[1] as f32).to_bits()]);
    }
    let weighed = out.src.iter().any(|&s| s == NO_SLOT || s == FIT_SLOT);
    weighed.then_some(out)
}
