//! The fluid's values at single nodes for the interpolation: density deviation,
//! velocity and viscous stress from a node's streamed populations ([`node_probe`]),
//! over a list of nodes ([`node_values`]). Runs of consecutive bulk nodes of a row are
//! computed a vector at a time, with the same bits as one by one.

use super::common::Forcing;
use super::common::Isa;
use super::fields::{streamed, Stored};
use crate::ib::Probe;
#[cfg(doc)]
use crate::lattice::{equilibrium, moments_shifted, neq_stress};
use crate::lattice::{Real, E, Q};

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
/// `k`), as the six lanes `[drho, ux, uy, sxx, sxy, syy]`. The density and velocity
/// are [`moments_shifted`]'s (its operations in its order, less the terms with a zero
/// velocity component, see [`term`]); the stress is [`neq_stress`] of
/// [`equilibrium`] with the equilibrium's second moment in closed form,
/// `sum_i e_ia e_ib g_i - drho/3 delta_ab - rho u_a u_b` (D2Q9's weights make
/// `sum_i w_i e_a e_b [drho + rho (3 e.u + 4.5 (e.u)^2 - 1.5 u.u)]` exactly that): 16
/// additions in place of nine equilibria, the same value to rounding. Every node goes
/// through the same operations in the same order, so a lane's bits do not depend on
/// `L`; the loop over nodes is what the compiler turns into vector instructions.
#[inline(always)]
pub fn node_probes<const L: usize>(
    g: &[[f64; L]; Q],
    f: &[[f64; L]; 2],
    tau: f64,
) -> [[f64; L]; 6] {
    let pre = -(1.0 - 0.5 / tau);
    let mut out = [[0.0; L]; 6];
    for k in 0..L {
        // moments_shifted
        let (mut drho, mut jx, mut jy) = (0.0, 0.0, 0.0);
        for i in 0..Q {
            drho += g[i][k];
            term(&mut jx, g[i][k], E[i][0]);
            term(&mut jy, g[i][k], E[i][1]);
        }
        let rho = 1.0 + drho;
        let u = [(jx + 0.5 * f[0][k]) / rho, (jy + 0.5 * f[1][k]) / rho];
        // the second moments, less the equilibrium's in closed form:
        // sum_i w_i e_a e_b g_i^eq = drho / 3 delta_ab + rho u_a u_b
        let mut m = [0.0; 3];
        for i in 0..Q {
            let (ex, ey) = (E[i][0], E[i][1]);
            term(&mut m[0], g[i][k], ex * ex);
            term(&mut m[1], g[i][k], ex * ey);
            term(&mut m[2], g[i][k], ey * ey);
        }
        let third = drho * (1.0 / 3.0);
        let s = [
            m[0] - third - rho * u[0] * u[0],
            m[1] - rho * u[0] * u[1],
            m[2] - third - rho * u[1] * u[1],
        ];
        out[0][k] = drho;
        out[1][k] = u[0];
        out[2][k] = u[1];
        for c in 0..3 {
            out[3 + c][k] = pre * s[c];
        }
    }
    out
}

/// `acc += x e` for a lattice velocity component (or product of two) `e` in
/// {-1, 0, 1}, without the product: `x` or `-x` is the product's exact value, and
/// where `e` is 0 the term is a zero, which leaves a sum started at +0 as it is (a
/// round-to-nearest sum that starts at +0 is never -0, and `a + (±0) = a` for every
/// other `a`). So the bits of the products written out, for finite `x`; with `e` a
/// constant the branch goes at compile time.
#[inline(always)]
fn term(acc: &mut f64, x: f64, e: i32) {
    match e {
        0 => {}
        1 => *acc += x,
        -1 => *acc -= x,
        _ => *acc += x * e as f64,
    }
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
    use crate::lattice::{equilibrium, moments_shifted, neq_stress};

    /// The probe as the reference operators give it, every product written out.
    fn reference(g: &[f64; Q], f: [f64; 2], tau: f64) -> [f64; 6] {
        let (drho, u) = moments_shifted(g, f);
        let s = neq_stress(g, &equilibrium(drho, u));
        let pre = -(1.0 - 0.5 / tau);
        [drho, u[0], u[1], pre * s[0], pre * s[1], pre * s[2]]
    }

    /// The density and velocity with the bits of the reference operators (without
    /// the zero terms and the products by one), the stress within rounding of theirs:
    /// populations of both signs, zeros of both signs, a fluid at rest (every velocity
    /// a zero, whose sign is where skipping a term could show), and flows far from
    /// rest, where the closed form's `rho u u` is most of the second moment. The
    /// bound is four roundings of the sum of the terms' sizes (the largest difference
    /// here is about 6% of it), far below the equilibrium terms the closed form stands
    /// for (one off by a relative 1e-9 fails it).
    #[test]
    fn node_probes_match_the_reference_operators() {
        let mut u = crate::test_rng::uniform(0x2545_f491_4f6c_dd1du64);
        let mut next = || u() - 0.5;
        let mut cases: Vec<([f64; Q], [f64; 2])> = (0..500)
            .map(|_| {
                let g = std::array::from_fn(|_| 0.02 * next());
                (g, [1e-4 * next(), 1e-4 * next()])
            })
            .collect();
        // a fast flow: the shifted equilibrium of drho = 0.01, u = (0.1, -0.05), plus
        // a small non-equilibrium part
        let eq = equilibrium(0.01, [0.1, -0.05]);
        cases.extend((0..100).map(|_| (eq.map(|e| e + 1e-4 * next()), [0.0; 2])));
        cases.push(([0.0; Q], [0.0; 2]));
        cases.push(([-0.0; Q], [-0.0, 0.0]));
        // opposite directions equal: no momentum, velocities zero
        let mut g = [0.01; Q];
        g[0] = -0.03;
        cases.push((g, [0.0, -0.0]));
        for (n, (g, f)) in cases.iter().enumerate() {
            let got = node_probes::<1>(&g.map(|v| [v]), &f.map(|v| [v]), 0.8);
            let want = reference(g, *f, 0.8);
            for c in 0..3 {
                assert_eq!(
                    got[c][0].to_bits(),
                    want[c].to_bits(),
                    "case {n}, value {c}"
                );
            }
            let (drho, u) = (want[0], [want[1], want[2]]);
            let rho = 1.0 + drho;
            let feq = equilibrium(drho, u);
            let scale = (0..Q).map(|i| g[i].abs() + feq[i].abs()).sum::<f64>()
                + rho.abs() * (u[0] * u[0] + u[1] * u[1])
                + drho.abs();
            let tol = 4.0 * f64::EPSILON * scale;
            for c in 3..6 {
                let d = (got[c][0] - want[c]).abs();
                assert!(
                    d <= tol,
                    "case {n}, value {c}: {} against {} (tolerance {tol:e})",
                    got[c][0],
                    want[c]
                );
            }
        }
    }
}
