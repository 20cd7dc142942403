//! The fluid's values at single nodes for the interpolation: density deviation,
//! velocity and viscous stress from a node's streamed populations ([`node_probe`]),
//! over a list of nodes ([`node_values`]). Runs of consecutive bulk nodes of a row are
//! computed a vector at a time, with the same bits as one by one.

use super::cell::{moments, neq_stress_closed, velocity};
use super::common::Forcing;
use super::common::Isa;
use super::fields::{streamed, Stored};
use crate::ib::Probe;
use crate::lattice::{Real, Q};

/// Density deviation, velocity and viscous stress (xx, xy, yy) at one fluid node from
/// its streamed populations `g` under total force `f`.
pub fn node_probe(g: &[f64; Q], f: [f64; 2], tau: f64) -> Probe {
    let v = node_probes::<1>(&g.map(|x| [x]), &f.map(|x| [x]), tau);
    Probe {
        drho: v[0][0],
        u: [v[1][0], v[2][0]],
        stress: [v[3][0], v[4][0], v[5][0]],
    }
}

/// [`node_probe`] of `L` nodes at once, plane-major (`g[i][k]`: population `i` of node
/// `k`), as the six lanes `[drho, ux, uy, sxx, sxy, syy]`: the cell's [`moments`],
/// [`velocity`] and [`neq_stress_closed`] (times `-(1 - 1/(2 tau))`) of each node.
/// Every node goes through the same operations in the same order, so a lane's bits do
/// not depend on `L`; the loop over nodes is what the compiler turns into vector
/// instructions.
#[inline(always)]
pub fn node_probes<const L: usize>(
    g: &[[f64; L]; Q],
    f: &[[f64; L]; 2],
    tau: f64,
) -> [[f64; L]; 6] {
    let pre = -(1.0 - 0.5 / tau);
    let mut out = [[0.0; L]; 6];
    for k in 0..L {
        let gk: [f64; Q] = std::array::from_fn(|i| g[i][k]);
        let m = moments::<f64, f64>(&gk);
        let u = velocity(m, [f[0][k], f[1][k]]);
        let s = neq_stress_closed(&gk, m, u);
        out[0][k] = m.drho;
        out[1][k] = u[0];
        out[2][k] = u[1];
        for c in 0..3 {
            out[3 + c][k] = pre * s[c];
        }
    }
    out
}

/// A node's probe as the gather sums it, eight independent sums in two halves of
/// four: `[drho, ux, uy, 0]`, what a point read for its velocity needs, and
/// `[drho, sxx, sxy, syy]`, what a point read for its traction needs
/// ([`crate::ib::Reads`]), so that such a point sums one vector of four with
/// AVX2.
pub type Lanes = [f64; 8];

/// [`Lanes`] of the six values `[drho, ux, uy, sxx, sxy, syy]`.
#[inline(always)]
fn lanes_of(v: [f64; 6]) -> Lanes {
    [v[0], v[1], v[2], 0.0, v[0], v[3], v[4], v[5]]
}

/// [`Lanes`] of a probe.
#[inline]
fn lanes(q: &Probe) -> Lanes {
    lanes_of(q.values())
}

/// Nodes computed at once where they are consecutive bulk nodes of a row: one vector
/// of f64 with AVX-512.
const LANES: usize = 8;

/// The probe of each node of `nodes` into `out` as [`lanes`], and in `present` whether
/// it has one (false: solid, its lanes zero): the part that can run on several
/// threads, each on its own slices (all three of one length). Returns whether every
/// node has one. Buffers stored as `st` says; bulk nodes pull from their
/// neighbours, boundary nodes go through [`streamed`] (same values). Compiled for the
/// best instruction set `isa` allows.
#[allow(clippy::too_many_arguments)]
pub fn node_values<R: Real>(
    isa: Isa,
    st: &Stored<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    nodes: &[u32],
    out: &mut [Lanes],
    present: &mut [bool],
) -> bool {
    let args = (st, is_solid, src, conv_prev, forcing, tau, nodes);
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: `isa` is one the running CPU supports (`Isa::detect`)
        match isa {
            Isa::Avx512 => return unsafe { values_avx512(args, out, present) },
            Isa::Avx2 => return unsafe { values_avx2(args, out, present) },
            Isa::Generic => {}
        }
    }
    let _ = isa;
    values_any::<R, false>(args, out, present)
}

/// [`node_values`]' arguments before its outputs.
type Args<'a, 'b, R> = (
    &'a Stored<'b, R>,
    &'a [bool],
    &'a [R],
    &'a [R],
    &'a Forcing<'b, R>,
    f64,
    &'a [u32],
);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn values_avx512<R: Real>(args: Args<R>, out: &mut [Lanes], present: &mut [bool]) -> bool {
    values_any::<R, true>(args, out, present)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn values_avx2<R: Real>(args: Args<R>, out: &mut [Lanes], present: &mut [bool]) -> bool {
    values_any::<R, true>(args, out, present)
}

/// The length of the run of consecutive bulk nodes of one row that starts at
/// `nodes[j]` and reads (and takes its force) at consecutive indices: node `j + k` of
/// it reads population `i` at `at[i] + k` and its force at slot `s + k`. Returns
/// `(length, at, s)`: length 0 if `nodes[j]` is no bulk node, 1 (that node alone) if
/// the run's reads were not consecutive.
#[inline(always)]
fn run_at<R>(
    st: &Stored<R>,
    is_solid: &[bool],
    nodes: &[u32],
    j: usize,
) -> (usize, [usize; Q], usize) {
    let n0 = nodes[j] as usize;
    // the row once, one division per run (a node index fits 32 bits, and so does the
    // quotient's cheaper division)
    let nx = st.plan.nx;
    let y = (nodes[j] / nx as u32) as usize;
    let row = y * nx;
    let stored = st.layout.row_extent(y);
    // (past the row's end, `n - row` is beyond its stored range)
    let bulk = |n: usize| stored.contains(&(n - row)) && !is_solid[n] && !st.plan.is_bnode[n];
    if !bulk(n0) {
        return (0, [0; Q], 0);
    }
    // the consecutive nodes, cut at the row's stored end, then at the first solid or
    // boundary node (the longest run of bulk nodes, as node by node)
    let mut r = 1;
    while nodes.get(j + r).is_some_and(|&n| n as usize == n0 + r) {
        r += 1;
    }
    r = r.min(stored.end - (n0 - row));
    let flags = is_solid[n0..n0 + r]
        .iter()
        .zip(&st.plan.is_bnode[n0..n0 + r]);
    if let Some(k) = flags.map(|(s, b)| *s | *b).position(|x| x) {
        r = k;
    }
    let (a, b) = (
        st.bulk_reads_in_row(n0, y),
        st.bulk_reads_in_row(n0 + r - 1, y),
    );
    let (s0, s1) = (
        st.layout.at_in_row(n0, y),
        st.layout.at_in_row(n0 + r - 1, y),
    );
    // a row's bulk nodes read consecutive slots; checked at the run's ends regardless
    if s1 != s0 + r - 1 || (0..Q).any(|i| b[i] != a[i] + r - 1) {
        return (1, a, s0);
    }
    (r, a, s0)
}

/// The probes of the `L` nodes `off..off + L` of a run read at `at` (+ node offset),
/// force slots from `s`, into `out[off..off + L]`.
///
/// # Safety
/// `at[i] + off + L <= src.len()` for every `i` (the loads go unchecked; the caller
/// checks once per run).
#[inline(always)]
unsafe fn run_values<R: Real, const L: usize, const AVX: bool>(
    src: &[R],
    (forcing, tau): (&Forcing<R>, f64),
    (at, s): (&[usize; Q], usize),
    off: usize,
    out: &mut [Lanes],
) {
    // one vector load per plane
    let g: [[f64; L]; Q] = std::array::from_fn(|i| {
        // SAFETY: within `src` (the caller's promise)
        let p = unsafe { &*(src.as_ptr().add(at[i] + off) as *const [R; L]) };
        p.map(R::to_f64)
    });
    // the force summed in the storage precision, as `Forcing::at` does
    let f: [[f64; L]; 2] = match forcing.field {
        Some(field) => {
            let v = &field[2 * (s + off)..2 * (s + off + L)];
            std::array::from_fn(|c| {
                std::array::from_fn(|k| (forcing.body[c] + v[2 * k + c]).to_f64())
            })
        }
        None => forcing.body.map(|b| [b.to_f64(); L]),
    };
    let v = node_probes::<L>(&g, &f, tau);
    let out = &mut out[off..off + L];
    #[cfg(target_arch = "x86_64")]
    if AVX && L.is_multiple_of(4) {
        for (b, o) in out.chunks_exact_mut(4).enumerate() {
            let q: [[f64; 4]; 6] =
                std::array::from_fn(|c| std::array::from_fn(|k| v[c][4 * b + k]));
            // SAFETY: `AVX` only in code compiled for AVX2 or AVX-512F, which runs where
            // the CPU has it; `o` is four lanes
            unsafe { lanes_avx(&q, o.try_into().expect("four nodes")) };
        }
        return;
    }
    for (k, o) in out.iter_mut().enumerate() {
        *o = lanes_of(std::array::from_fn(|c| v[c][k]));
    }
}

/// Four nodes' six values (`v[c][k]`: value `c` of node `k`) as their [`Lanes`]: two
/// 4 x 4 transposes in registers (the same values as [`lanes_of`] node by node).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn lanes_avx(v: &[[f64; 4]; 6], out: &mut [Lanes; 4]) {
    use std::arch::x86_64::*;
    /// Rows `a, b, c, d` of four as four columns.
    #[inline(always)]
    unsafe fn transpose(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> [__m256d; 4] {
        let (t0, t1) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
        let (t2, t3) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }
    // SAFETY: the loads read `v`'s rows of four, the stores write `out`'s lanes
    unsafe {
        let r: [__m256d; 6] = std::array::from_fn(|c| _mm256_loadu_pd(v[c].as_ptr()));
        let lo = transpose(r[0], r[1], r[2], _mm256_setzero_pd());
        let hi = transpose(r[0], r[3], r[4], r[5]);
        for k in 0..4 {
            _mm256_storeu_pd(out[k].as_mut_ptr(), lo[k]);
            _mm256_storeu_pd(out[k].as_mut_ptr().add(4), hi[k]);
        }
    }
}

/// [`node_values`] for any instruction set (inlined into each one's function; `AVX`:
/// it has AVX, for [`lanes_avx`]).
#[inline(always)]
fn values_any<R: Real, const AVX: bool>(
    (st, is_solid, src, conv_prev, forcing, tau, nodes): Args<R>,
    out: &mut [Lanes],
    present: &mut [bool],
) -> bool {
    let mut all = true;
    let mut j = 0;
    while j < nodes.len() {
        let (r, at, s) = run_at(st, is_solid, nodes, j);
        // every read of the run within the buffer, checked once for its vectors
        assert!(
            at.iter().all(|&a| a + r <= src.len()),
            "a run's reads beyond the buffer"
        );
        if r >= LANES / 2 {
            // vectors over the run, the last one ending at its end (overlapping the one
            // before it, which computes the same bits): of eight nodes while more than
            // four are left, then one of four (the bench's capsules read runs of 9 to
            // 17 nodes mostly)
            let run = &mut out[j..j + r];
            let mut off = 0;
            while off < r {
                if r >= LANES && r - off > LANES / 2 {
                    let o = off.min(r - LANES);
                    // SAFETY: o + LANES <= r (checked above)
                    unsafe { run_values::<R, LANES, AVX>(src, (forcing, tau), (&at, s), o, run) };
                    off += LANES;
                } else {
                    let o = off.min(r - LANES / 2);
                    // SAFETY: as above
                    unsafe {
                        run_values::<R, { LANES / 2 }, AVX>(src, (forcing, tau), (&at, s), o, run)
                    };
                    off += LANES / 2;
                }
            }
            present[j..j + r].fill(true);
            j += r;
            continue;
        }
        let n = nodes[j] as usize;
        let (o, h) = (&mut out[j], &mut present[j]);
        j += 1;
        if r > 0 {
            // SAFETY: as above (r = 1)
            unsafe {
                run_values::<R, 1, AVX>(src, (forcing, tau), (&at, s), 0, std::slice::from_mut(o))
            };
            *h = true;
            continue;
        }
        let g = if is_solid[n] {
            None
        } else {
            // a boundary node (bulk nodes all have a run)
            streamed(st, is_solid, src, conv_prev, forcing, n)
        };
        match g {
            Some(g) => {
                let f = forcing.at(st.layout.at(n)).map(|v| v.to_f64());
                *o = lanes(&node_probe(&g, f, tau));
                *h = true;
            }
            None => (*o, *h, all) = ([0.0; 8], false, false),
        }
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eight nodes computed at once give each node the bits of it computed alone
    /// (the vector loop does not change the operations), packed as the six values:
    /// random populations and forces, and a node at rest with zeros of both signs.
    #[test]
    fn node_probes_of_eight_lanes_are_each_nodes_own() {
        let mut u = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut next = || u() - 0.5;
        for case in 0..50 {
            let mut g: [[f64; 8]; Q] =
                std::array::from_fn(|_| std::array::from_fn(|_| 0.02 * next()));
            let mut f: [[f64; 8]; 2] =
                std::array::from_fn(|_| std::array::from_fn(|_| 1e-4 * next()));
            if case == 0 {
                for (i, p) in g.iter_mut().enumerate() {
                    p[3] = if i % 2 == 0 { 0.0 } else { -0.0 };
                }
                f[0][3] = -0.0;
            }
            let v = node_probes::<8>(&g, &f, 0.8);
            for k in 0..8 {
                let one = node_probe(&std::array::from_fn(|i| g[i][k]), [f[0][k], f[1][k]], 0.8);
                let want = one.values();
                for c in 0..6 {
                    assert_eq!(
                        v[c][k].to_bits(),
                        want[c].to_bits(),
                        "case {case}, node {k}, value {c}"
                    );
                }
            }
        }
    }
}
