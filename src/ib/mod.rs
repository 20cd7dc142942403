//! Immersed-boundary transfer: interpolation/spreading stencils for a set of
//! Lagrangian points, as [`Stencils`] (node indices `y * nx + x` and
//! weights). The same stencil gathers (interpolation) and scatters (spreading), so the
//! two are adjoint by construction: `<I u, F> = <u, S F>`.
//!
//! Kernels ([`TransferKernel`]):
//! - `mls`: moving least squares (Vanella & Balaras 2009), linear basis `[1, x, y]`,
//!   tensor-product weight of half-width 2 dx (Peskin's 4-point function; see
//!   [`mls`] for why), 3x3 moment matrix solved with nalgebra. Shape functions
//!   reproduce constants and linear fields exactly, also next to walls (the basis is
//!   fitted to the fluid nodes that remain); away from walls they equal `peskin4`.
//! - `peskin4`: Peskin's classic 4-point function (support 4x4 nodes).
//! - `roma3`: Roma, Peskin & Berger's 3-point function (support 3x3 nodes).
//!
//! Lattice node (x, y) sits at coordinates (x, y) (lattice units, dx = 1). Points may
//! lie anywhere; a node index beyond a periodic edge is wrapped (the geometry used for
//! the weights stays unwrapped).
//!
//! **Nodes outside the lattice or solid** are dropped. For the delta kernels the
//! remaining weights are renormalised to sum to 1 (the first-moment condition is then
//! lost for that point: an O(dx) error next to walls, as usual for delta kernels). MLS
//! refits its basis to the remaining nodes, so it keeps linear reproduction; if the
//! remaining nodes cannot determine a linear fit (singular moment matrix) it falls
//! back to the renormalised weight function (constant reproduction only). A point with
//! no fluid node at all is an error.
//!
//! [`gather`] and [`spread`] are the reference semantics of `Backend::interpolate`
//! (velocity part) and `Backend::set_marker_forces` on a dense field.

use crate::domain::{Domain, EdgeBc, Side};
use serde::{Deserialize, Serialize};

pub mod delta;
pub mod mls;
mod stencils;
mod whole4;

pub use stencils::{Probe, ReadAt, Reads, Stencils};

/// Interpolation/spreading kernel.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum TransferKernel {
    /// Moving least squares, linear basis (the paper's choice).
    #[default]
    Mls,
    /// Peskin's 4-point regularised delta.
    Peskin4,
    /// Roma's 3-point regularised delta.
    Roma3,
}

impl TransferKernel {
    /// Half-width of the support in lattice spacings (nodes with |x_k - X| < this
    /// along both axes can carry weight).
    pub fn half_width(self) -> f64 {
        match self {
            TransferKernel::Mls => mls::SUPPORT,
            TransferKernel::Peskin4 => 2.0,
            TransferKernel::Roma3 => 1.5,
        }
    }
}

/// Errors building stencils.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IbError {
    /// The point's whole support is solid or outside the lattice.
    #[error("point {point} at ({x:.3}, {y:.3}) has no fluid node in its {kernel:?} support")]
    NoFluidNodes {
        /// Index of the point.
        point: usize,
        /// Its x coordinate.
        x: f64,
        /// Its y coordinate.
        y: f64,
        /// The kernel asked for.
        kernel: TransferKernel,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {point} has a non-finite coordinate")]
    NonFinite {
        /// Index of the point.
        point: usize,
    },
}

/// One candidate node of a point's support: lattice index, offset from the point and
/// the kernel's (tensor-product) weight function there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Candidate {
    pub node: u32,
    pub dx: f64,
    pub dy: f64,
    pub w: f64,
}

/// Maps an unwrapped integer coordinate to a lattice coordinate along an axis of `n`
/// nodes, wrapping when the axis is periodic; `None` outside a non-periodic lattice.
fn wrap(i: i64, n: usize, periodic: bool) -> Option<usize> {
    let n = n as i64;
    if (0..n).contains(&i) {
        Some(i as usize)
    } else if periodic {
        Some(i.rem_euclid(n) as usize)
    } else {
        None
    }
}

/// Most nodes per axis any kernel's support covers.
const MAX_AXIS: usize = 5;

/// `v.floor() as i64` without the libm call a generic x86-64 build makes for `floor`
/// (exact for every finite `v` within the i64 range; points are checked finite).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t - 1
    } else {
        t
    }
}

/// `v.ceil() as i64`, as [`floor_i64`].
#[inline]
fn ceil_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) < v {
        t + 1
    } else {
        t
    }
}

/// The support of a point along one axis: the lattice coordinates within `half` of
/// `c` whose 1D weight is nonzero, each with its unwrapped offset and weight.
struct Axis {
    /// (lattice coordinate, offset `x_k - X`, `phi(offset)`), `n` of them.
    at: [(usize, f64, f64); MAX_AXIS],
    n: usize,
    /// No node of nonzero weight fell outside a non-periodic lattice.
    whole: bool,
}

impl Axis {
    #[inline]
    fn new(c: f64, half: f64, len: usize, periodic: bool, phi: &impl Fn(f64) -> f64) -> Axis {
        let mut a = Axis {
            at: [(0, 0.0, 0.0); MAX_AXIS],
            n: 0,
            whole: true,
        };
        let (i0, i1) = (ceil_i64(c - half), floor_i64(c + half));
        for i in i0..=i1.min(i0 + MAX_AXIS as i64 - 1) {
            let d = i as f64 - c;
            let w = phi(d);
            if w == 0.0 {
                continue;
            }
            if let Some(x) = wrap(i, len, periodic) {
                a.at[a.n] = (x, d, w);
                a.n += 1;
            } else {
                a.whole = false;
            }
        }
        a
    }

    fn entries(&self) -> &[(usize, f64, f64)] {
        &self.at[..self.n]
    }
}

/// The fluid nodes within `half` of `p` along both axes, in row-major order
/// (deterministic), with their unwrapped offsets `x_k - X` and the weight
/// `phi(dx) phi(dy)` (the 1D function evaluated once per row and column). Returns
/// whether the support is whole: no node of nonzero weight was dropped (outside a
/// non-periodic lattice or solid). (The stencils build these only where a support is
/// not whole; the tests compare against this whole-path-free reference.)
#[cfg(test)]
pub(crate) fn candidates(
    domain: &Domain,
    p: [f64; 2],
    half: f64,
    phi: impl Fn(f64) -> f64,
    out: &mut Vec<Candidate>,
) -> bool {
    let px = domain.edge(Side::Left) == EdgeBc::Periodic;
    let py = domain.edge(Side::Bottom) == EdgeBc::Periodic;
    let ax = Axis::new(p[0], half, domain.nx, px, &phi);
    let ay = Axis::new(p[1], half, domain.ny, py, &phi);
    candidates_of(domain, &ax, &ay, out)
}

/// [`candidates`] from the two axes' supports.
fn candidates_of(domain: &Domain, ax: &Axis, ay: &Axis, out: &mut Vec<Candidate>) -> bool {
    out.clear();
    let mut whole = ax.whole && ay.whole;
    for &(y, dy, wy) in ay.entries() {
        let row = y * domain.nx;
        for &(x, dx, wx) in ax.entries() {
            let n = row + x;
            if domain.solid[n] {
                whole = false;
                continue;
            }
            out.push(Candidate {
                node: n as u32,
                dx,
                dy,
                w: wx * wy,
            });
        }
    }
    whole
}

/// The weights of a whole support without solids, `phi(dx) phi(dy)` in the order of
/// [`candidates`], into `node` / `w`; `None` (nothing to use) if the support is not
/// whole. Every kernel's weights are these there (MLS: see [`append_stencils`]).
#[inline]
fn whole_weights(
    domain: &Domain,
    ax: &Axis,
    ay: &Axis,
    node: &mut [u32; MAX_AXIS * MAX_AXIS],
    w: &mut [f64; MAX_AXIS * MAX_AXIS],
) -> Option<usize> {
    if !(ax.whole && ay.whole) {
        return None;
    }
    let mut k = 0;
    for &(y, _, wy) in ay.entries() {
        let row = y * domain.nx;
        for &(x, _, wx) in ax.entries() {
            let n = row + x;
            if domain.solid[n] {
                return None;
            }
            node[k] = n as u32;
            w[k] = wx * wy;
            k += 1;
        }
    }
    Some(k)
}

/// The supports of Peskin's 4-point function (half-width 2) at `p` along both axes of
/// an `nx` x `ny` lattice when each is four nodes `x0..x0 + 4` inside the lattice, all
/// of nonzero weight (the common case): per axis `x0` and the weights, the ones
/// [`Axis::new`] gives there (same offsets `i - c`; [`delta::peskin4_axis`] is
/// `peskin4` node for node, with one square root per axis, both in one instruction).
/// `None` otherwise (a point on a node, next to an edge: [`Axis::new`] then). The
/// portable form of [`whole4`]'s (which code compiled for AVX2 takes instead).
#[inline(always)]
fn axes4(p: [f64; 2], nx: usize, ny: usize) -> Option<[(usize, [f64; 4]); 2]> {
    // the first node and the offset to it, `i0 - c`: exact (a multiple of c's ulp,
    // below 2 in magnitude; c < 2^52), so `i0 + j - c` is `(i0 - c) + j`
    let first = |c: f64, len: usize| {
        let (i0, i1) = (ceil_i64(c - 2.0) as f64, floor_i64(c + 2.0) as f64);
        // (comparisons of integral doubles below 2^53: exact)
        let whole = i1 - i0 == 3.0 && i0 >= 0.0 && i1 < len as f64;
        // SAFETY: an integral double in 0..len, so within usize
        whole.then(|| (unsafe { i0.to_int_unchecked::<usize>() }, i0 - c))
    };
    let ((x0, rx), (y0, ry)) = (first(p[0], nx)?, first(p[1], ny)?);
    let [qx, qy] = delta::peskin4_roots([rx + 2.0, ry + 2.0]);
    let (wx, wy) = (delta::peskin4_axis(rx, qx), delta::peskin4_axis(ry, qy));
    if wx.contains(&0.0) || wy.contains(&0.0) {
        return None;
    }
    Some([(x0, wx), (y0, wy)])
}

/// MLS at a point whose supports along both axes are [`axes4`]'s: append its 16
/// entries to `st` in the order of [`candidates`], unless a node is solid (false then,
/// nothing appended). On such a whole support the weights are `phi(dx) phi(dy)` (see
/// [`append_with`]); each is a product of two nonzero 1D weights, at least 1.4e-17 in
/// magnitude (a nonzero difference of two doubles near 1, over 8), so none is zero,
/// and their sum is at least the largest, about (1/4)^2 (four weights per axis
/// summing to 1): every entry is kept and the no-fluid test cannot fire, so both
/// tests are skipped.
#[inline(always)]
fn push_whole4(
    domain: &Domain,
    (x0, wx): (usize, [f64; 4]),
    (y0, wy): (usize, [f64; 4]),
    st: &mut Stencils,
) -> bool {
    let nx = domain.nx;
    // the support's flags, four rows of four, one bounds check
    let r0 = y0 * nx + x0;
    let flags = &domain.solid[r0..r0 + 3 * nx + 4];
    // a row's four flags at once (a bool is one byte, 0 or 1)
    let mut solid = 0u32;
    for j in 0..4 {
        // SAFETY: j nx + 4 <= 3 nx + 4, the slice's length
        let row = unsafe { &*(flags.as_ptr().add(j * nx) as *const [bool; 4]) };
        solid |= u32::from_ne_bytes(row.map(u8::from));
    }
    if solid != 0 {
        return false;
    }
    let mut node = [0u32; 16];
    let mut w = [0.0f64; 16];
    for j in 0..4 {
        let r = (y0 + j) * nx + x0;
        for i in 0..4 {
            node[4 * j + i] = (r + i) as u32;
            w[4 * j + i] = wx[i] * wy[j];
        }
    }
    st.node.extend_from_slice(&node);
    st.weight.extend_from_slice(&w);
    true
}

/// MLS at a point whose supports along both axes are four nodes of nonzero weight,
/// none solid: its 16 entries appended to `st` (true), else nothing (false). With
/// `LANES` of 4 or more (code compiled for AVX2 or AVX-512F) in vector registers
/// ([`whole4`]), else through [`axes4`] and [`push_whole4`]; the same bits.
#[inline(always)]
fn push_whole<const LANES: usize>(
    p: [f64; 2],
    domain: &Domain,
    lens: [f64; 2],
    st: &mut Stencils,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if LANES >= 4 {
        // SAFETY: `LANES` of 4 or more only in code compiled for AVX2 (and AVX-512F),
        // which runs where the CPU has it; the caller checked `p` finite
        return unsafe { whole4::push_whole4(p, (domain.nx, lens), &domain.solid, st) };
    }
    let _ = lens;
    match axes4(p, domain.nx, domain.ny) {
        Some([sx, sy]) => push_whole4(domain, sx, sy, st),
        None => false,
    }
}

/// [`push_whole`] of four points (their 64 entries and four `start` values appended,
/// true) if all four qualify, in vector registers ([`whole4::push_block4`]); false
/// otherwise (nothing appended), always with `LANES` below 4.
#[inline(always)]
fn push_block<const LANES: usize>(
    p: &[[f64; 2]; 4],
    domain: &Domain,
    lens: [f64; 2],
    st: &mut Stencils,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if LANES >= 4 {
        // SAFETY: as in `push_whole`
        return unsafe { whole4::push_block4(p, (domain.nx, lens), &domain.solid, st) };
    }
    let _ = (p, domain, lens, st);
    false
}

/// Build the stencils of `points` with `kernel` on `domain` (see the module docs for
/// walls, solids and periodic edges). Entries with zero weight are left out.
pub fn build_stencils(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    domain: &Domain,
) -> Result<Stencils, IbError> {
    let mut st = Stencils {
        start: Vec::with_capacity(points.len() + 1),
        node: Vec::with_capacity(points.len() * 16),
        weight: Vec::with_capacity(points.len() * 16),
    };
    st.start.push(0);
    append_stencils(kernel, points, 0, domain, &mut st)?;
    Ok(st)
}

/// [`build_stencils`] split into `parts` contiguous blocks of points, run by `run`
/// (which calls its job once for every id in `0..parts`, typically on a thread pool)
/// and joined in order: the same stencils, bit for bit, as the serial call.
#[allow(clippy::type_complexity)] // the pool's job signature, spelled out
pub fn build_stencils_parallel(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    domain: &Domain,
    parts: usize,
    run: &dyn Fn(&(dyn Fn(usize) + Sync)),
) -> Result<Stencils, IbError> {
    // below this, waking the threads costs more than it saves
    const MIN_POINTS: usize = 256;
    if parts <= 1 || points.len() < MIN_POINTS {
        return build_stencils(kernel, points, domain);
    }
    let chunk = points.len().div_ceil(parts);
    let blocks: Vec<std::sync::Mutex<Option<Result<Stencils, IbError>>>> =
        (0..parts).map(|_| std::sync::Mutex::new(None)).collect();
    run(&|id: usize| {
        let (a, b) = (
            (id * chunk).min(points.len()),
            ((id + 1) * chunk).min(points.len()),
        );
        let mut st = Stencils {
            start: vec![0],
            node: Vec::with_capacity((b - a) * 16),
            weight: Vec::with_capacity((b - a) * 16),
        };
        let r = append_stencils(kernel, &points[a..b], a, domain, &mut st).map(|()| st);
        *blocks[id].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    });
    let mut out = Stencils {
        start: Vec::with_capacity(points.len() + 1),
        node: Vec::with_capacity(points.len() * 16),
        weight: Vec::with_capacity(points.len() * 16),
    };
    out.start.push(0);
    for b in blocks {
        let st = b
            .into_inner()
            .unwrap_or_else(|e| e.into_inner())
            .expect("every block is built")?;
        let base = out.node.len() as u32;
        out.start.extend(st.start[1..].iter().map(|s| s + base));
        out.node.extend_from_slice(&st.node);
        out.weight.extend_from_slice(&st.weight);
    }
    Ok(out)
}

/// Append the stencils of `points` (numbered from `first` in errors) to `st`, compiled
/// for the widest vectors the CPU has (floor and ceil one instruction each there, the
/// weights' arithmetic in vectors; the same bits as without).
fn append_stencils(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    first: usize,
    domain: &Domain,
    st: &mut Stencils,
) -> Result<(), IbError> {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: the running CPU has the features
        if std::is_x86_feature_detected!("avx512f") {
            return unsafe { append_avx512(kernel, points, first, domain, st) };
        }
        if std::is_x86_feature_detected!("avx2") {
            return unsafe { append_avx2(kernel, points, first, domain, st) };
        }
    }
    append_any::<1>(kernel, points, first, domain, st)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2")]
unsafe fn append_avx512(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    first: usize,
    domain: &Domain,
    st: &mut Stencils,
) -> Result<(), IbError> {
    append_any::<8>(kernel, points, first, domain, st)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn append_avx2(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    first: usize,
    domain: &Domain,
    st: &mut Stencils,
) -> Result<(), IbError> {
    append_any::<4>(kernel, points, first, domain, st)
}

/// `LANES`: the widest vector of f64 the code is compiled for (4 or more: AVX2 or
/// AVX-512F, whose whole supports take [`whole4`]; see [`push_whole`]).
#[inline(always)]
fn append_any<const LANES: usize>(
    kernel: TransferKernel,
    points: &[[f64; 2]],
    first: usize,
    domain: &Domain,
    st: &mut Stencils,
) -> Result<(), IbError> {
    match kernel {
        TransferKernel::Peskin4 => {
            append_with::<LANES>(kernel, delta::peskin4, points, first, domain, st)
        }
        TransferKernel::Roma3 => {
            append_with::<LANES>(kernel, delta::roma3, points, first, domain, st)
        }
        TransferKernel::Mls => append_with::<LANES>(kernel, mls::weight, points, first, domain, st),
    }
}

/// [`append_stencils`] with the kernel's 1D weight function `phi`.
#[inline(always)]
fn append_with<const LANES: usize>(
    kernel: TransferKernel,
    phi: impl Fn(f64) -> f64,
    points: &[[f64; 2]],
    first: usize,
    domain: &Domain,
    st: &mut Stencils,
) -> Result<(), IbError> {
    let mut cand = Vec::with_capacity(MAX_AXIS * MAX_AXIS);
    let mut wv = Vec::with_capacity(MAX_AXIS * MAX_AXIS);
    let half = kernel.half_width();
    // weighs with Peskin's 4-point function (half-width 2): `axes4`, `push_whole4`
    let mls = kernel == TransferKernel::Mls;
    let px = domain.edge(Side::Left) == EdgeBc::Periodic;
    let py = domain.edge(Side::Bottom) == EdgeBc::Periodic;
    let mut node = [0u32; MAX_AXIS * MAX_AXIS];
    let mut w = [0.0f64; MAX_AXIS * MAX_AXIS];
    let lens = [domain.nx as f64, domain.ny as f64];
    st.node.reserve(points.len() * 16);
    st.weight.reserve(points.len() * 16);
    // MLS with vectors of four: four points at a time where all four have whole
    // supports (`push_block`), else one by one; the points below `done` are
    // appended already
    let block = mls && LANES >= 4;
    let mut done = 0;
    for (k, &p) in points.iter().enumerate() {
        if block && k % 4 == 0 && k + 4 <= points.len() {
            let four: &[[f64; 2]; 4] = points[k..k + 4].try_into().expect("four");
            if push_block::<LANES>(four, domain, lens, st) {
                done = k + 4;
            }
        }
        if k < done {
            continue;
        }
        let i = first + k;
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(IbError::NonFinite { point: i });
        }
        if mls && push_whole::<LANES>(p, domain, lens, st) {
            st.start.push(st.node.len() as u32);
            continue;
        }
        let ax = Axis::new(p[0], half, domain.nx, px, &phi);
        let ay = Axis::new(p[1], half, domain.ny, py, &phi);
        // Whole support (the common case): the weights are phi(dx) phi(dy) for every
        // kernel. For MLS the weight's moments make the moment matrix's first row of
        // A^-1 exactly (1, 0, 0) there, so phi_k = W_k (no solve).
        let k = match whole_weights(domain, &ax, &ay, &mut node, &mut w) {
            Some(k) => k,
            None => {
                let whole = candidates_of(domain, &ax, &ay, &mut cand);
                wv.clear();
                if kernel == TransferKernel::Mls && !whole {
                    mls::shape_functions(&cand, &mut wv);
                } else {
                    wv.extend(cand.iter().map(|c| c.w));
                }
                for (k, (c, &wk)) in cand.iter().zip(&wv).enumerate() {
                    node[k] = c.node;
                    w[k] = wk;
                }
                cand.len()
            }
        };
        let (node, w) = (&node[..k], &w[..k]);
        let sum: f64 = w.iter().sum();
        if k == 0 || sum.abs() < 1e-12 {
            return Err(IbError::NoFluidNodes {
                point: i,
                x: p[0],
                y: p[1],
                kernel,
            });
        }
        // Delta kernels: renormalise when nodes were dropped (a no-op up to round-off
        // otherwise, but skipped then so interior weights are the kernel's own values).
        let renorm = kernel != TransferKernel::Mls && (sum - 1.0).abs() > 1e-12;
        if !renorm && w.iter().all(|&wk| wk != 0.0) {
            // the common case: every entry as it is
            st.node.extend_from_slice(node);
            st.weight.extend_from_slice(w);
        } else {
            for (&n, &wk) in node.iter().zip(w) {
                if wk != 0.0 {
                    st.node.push(n);
                    st.weight.push(if renorm { wk / sum } else { wk });
                }
            }
        }
        st.start.push(st.node.len() as u32);
    }
    Ok(())
}

/// The first `n` points of `st` as their own stencil set (used to spread on the
/// markers of a combined marker + probe set).
pub fn prefix(st: &Stencils, n: usize) -> Stencils {
    slice(st, 0..n)
}

/// The points `range` of `st` as their own stencil set.
pub fn slice(st: &Stencils, range: std::ops::Range<usize>) -> Stencils {
    let (a, b) = (st.start[range.start] as usize, st.start[range.end] as usize);
    Stencils {
        start: st.start[range.start..=range.end]
            .iter()
            .map(|s| s - a as u32)
            .collect(),
        node: st.node[a..b].to_vec(),
        weight: st.weight[a..b].to_vec(),
    }
}

/// `st` split into its first `n` points and the rest, each its own stencil set: the
/// first part keeps `st`'s buffers (truncated), only the rest is copied.
pub fn split_at(mut st: Stencils, n: usize) -> (Stencils, Stencils) {
    let a = st.start[n];
    let tail = Stencils {
        start: st.start[n..].iter().map(|s| s - a).collect(),
        node: st.node.split_off(a as usize),
        weight: st.weight.split_off(a as usize),
    };
    st.start.truncate(n + 1);
    (st, tail)
}

/// Reference interpolation of a dense per-node vector field: `sum_k w_k u(node_k)`.
pub fn gather(st: &Stencils, field: &[[f64; 2]]) -> Vec<[f64; 2]> {
    gather_range(st, 0..st.len(), field)
}

/// [`gather`] at the points `points` of `st` only.
pub fn gather_range(
    st: &Stencils,
    points: std::ops::Range<usize>,
    field: &[[f64; 2]],
) -> Vec<[f64; 2]> {
    points
        .map(|p| {
            let (a, b) = (st.start[p] as usize, st.start[p + 1] as usize);
            let mut u = [0.0; 2];
            for (&n, &w) in st.node[a..b].iter().zip(&st.weight[a..b]) {
                let q = &field[n as usize];
                u[0] += w * q[0];
                u[1] += w * q[1];
            }
            u
        })
        .collect()
}

/// Reference spreading onto a dense per-node force field: `force(node_k) += w_k F_p`,
/// accumulated in point order (deterministic bits).
pub fn spread(st: &Stencils, forces: &[[f64; 2]], field: &mut [[f64; 2]]) {
    for (p, f) in forces.iter().enumerate().take(st.len()) {
        let (a, b) = (st.start[p] as usize, st.start[p + 1] as usize);
        for (&n, &w) in st.node[a..b].iter().zip(&st.weight[a..b]) {
            let c = &mut field[n as usize];
            c[0] += w * f[0];
            c[1] += w * f[1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_at_gives_the_two_slices() {
        let st = Stencils {
            start: vec![0, 2, 3, 6],
            node: vec![1, 2, 3, 4, 5, 6],
            weight: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        };
        for n in 0..=3 {
            let (a, b) = split_at(st.clone(), n);
            assert_eq!(a, slice(&st, 0..n), "{n}");
            assert_eq!(b, slice(&st, n..3), "{n}");
        }
    }

    /// The stencils as the general path alone builds them: every point's candidates,
    /// MLS shape functions where the support is not whole, the kernel's weights
    /// elsewhere (the reference for the whole-support fast path).
    fn general_path(kernel: TransferKernel, points: &[[f64; 2]], domain: &Domain) -> Stencils {
        let phi: fn(f64) -> f64 = match kernel {
            TransferKernel::Peskin4 => delta::peskin4,
            TransferKernel::Roma3 => delta::roma3,
            TransferKernel::Mls => mls::weight,
        };
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        let (mut cand, mut w) = (Vec::new(), Vec::new());
        for &p in points {
            let whole = candidates(domain, p, kernel.half_width(), phi, &mut cand);
            w.clear();
            if kernel == TransferKernel::Mls && !whole {
                mls::shape_functions(&cand, &mut w);
            } else {
                w.extend(cand.iter().map(|c| c.w));
            }
            let sum: f64 = w.iter().sum();
            let renorm = kernel != TransferKernel::Mls && (sum - 1.0).abs() > 1e-12;
            for (c, &wk) in cand.iter().zip(&w) {
                if wk != 0.0 {
                    st.node.push(c.node);
                    st.weight.push(if renorm { wk / sum } else { wk });
                }
            }
            st.start.push(st.node.len() as u32);
        }
        st
    }

    /// The whole-support fast path gives the general path's stencils bit for bit, for
    /// every kernel, in the interior, next to walls, next to a solid block and across
    /// a periodic edge (and it is taken: most of these points have whole supports).
    #[test]
    fn fast_path_matches_the_general_path_bit_for_bit() {
        let mut d = Domain::new_box(
            40,
            24,
            [
                EdgeBc::Periodic,
                EdgeBc::Periodic,
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            0.8,
        );
        for y in 8..12 {
            for x in 20..26 {
                d.solid[y * 40 + x] = true;
            }
        }
        let mut next = crate::test_rng::uniform(0x2545_f491_4f6c_dd1d);
        let mut pts: Vec<[f64; 2]> = (0..3000)
            .map(|_| [next() * 44.0 - 2.0, 0.6 + next() * 22.8])
            .filter(|p| !(19.0..27.0).contains(&p[0]) || !(7.0..13.0).contains(&p[1]))
            .collect();
        // points on nodes and half-way between them (weights exactly 0 at |r| = 2)
        pts.extend([
            [5.0, 5.0],
            [5.5, 5.5],
            [0.0, 3.0],
            [39.5, 12.0],
            [12.0, 1.0],
        ]);
        for kernel in [
            TransferKernel::Mls,
            TransferKernel::Peskin4,
            TransferKernel::Roma3,
        ] {
            let fast = build_stencils(kernel, &pts, &d).unwrap();
            let general = general_path(kernel, &pts, &d);
            assert_eq!(fast.start, general.start, "{kernel:?}");
            assert_eq!(fast.node, general.node, "{kernel:?}");
            let (a, b): (Vec<u64>, Vec<u64>) = (
                fast.weight.iter().map(|w| w.to_bits()).collect(),
                general.weight.iter().map(|w| w.to_bits()).collect(),
            );
            assert_eq!(a, b, "{kernel:?}");
            // the portable path too (the one above is the CPU's widest)
            let mut portable = Stencils {
                start: vec![0],
                ..Default::default()
            };
            append_any::<1>(kernel, &pts, 0, &d, &mut portable).unwrap();
            assert_eq!(portable.start, general.start, "{kernel:?}, portable");
            assert_eq!(portable.node, general.node, "{kernel:?}, portable");
            let c: Vec<u64> = portable.weight.iter().map(|w| w.to_bits()).collect();
            assert_eq!(c, b, "{kernel:?}, portable");
        }
    }

    #[test]
    fn inline_floor_and_ceil_match_the_library_ones() {
        let mut v = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.0 - 1e-16,
            -2.0 + 1e-16,
            1e15 + 0.5,
        ];
        v.extend((0..2000).map(|k| (k as f64 - 1000.0) * 0.0137));
        for x in v {
            assert_eq!(floor_i64(x), x.floor() as i64, "floor {x}");
            assert_eq!(ceil_i64(x), x.ceil() as i64, "ceil {x}");
        }
    }
}
