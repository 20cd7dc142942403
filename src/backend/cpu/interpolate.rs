//! `interpolate`: fluid values at points (markers, probes) as `sum_k w_k q(node_k)`,
//! q the streamed moments of `fields` plus the viscous stress from the
//! non-equilibrium part, `sigma_ab = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_ia e_ib`.
//! Solid stencil nodes contribute zero. Only the stencil nodes are visited.

use super::common::Isa;
use super::probes::Lanes;
#[cfg(test)]
use super::{common::Forcing, fields::in_plan_layout, plan::Plan, probes::node_values};
use crate::ib::{Probe, Reads, Stencils};
#[cfg(test)]
use crate::lattice::Real;

/// Interpolate the state `src` (+ `conv_prev`) at every point of `stencils`.
#[cfg(test)]
pub fn interpolate<R: Real>(
    plan: &Plan<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    stencils: &Stencils,
) -> Vec<Probe> {
    let mut map = NodeMap::default();
    interpolate_with(
        plan, is_solid, src, conv_prev, forcing, tau, stencils, &mut map,
    )
}

/// Scratch of [`interpolate_with`]: a lattice-sized bit set of the distinct stencil
/// nodes, a bit set of its nonzero words and each such word's first slot (all clear
/// between calls: only touched words are reset), the slot of every stencil entry of
/// the last [`distinct_nodes`] call, and the per-node values and flags of
/// [`node_values`] (kept between calls, so a step allocates and clears none of them).
#[derive(Debug, Default, Clone)]
pub struct NodeMap {
    bits: Vec<u64>,
    words: Vec<u64>,
    base: Vec<u32>,
    entry: Vec<u32>,
    rows: Vec<bool>,
    values: Vec<Lanes>,
    present: Vec<bool>,
}

/// The entry slots of a [`distinct_nodes`] call, and per point whether it is a
/// whole 4 x 4 stencil whose rows are four consecutive slots each (its rows' values
/// then lie side by side).
#[derive(Debug, Clone, Copy)]
pub struct Entries<'a> {
    /// Each entry's slot among the distinct nodes.
    pub slot: &'a [u32],
    /// Per point: whole, its rows four consecutive slots each (empty: unknown, none
    /// taken as such).
    pub rows: &'a [bool],
}

impl NodeMap {
    /// The entries of the last [`distinct_nodes`] call, and value and flag slices
    /// for `n` nodes (contents left from earlier calls: [`node_values`] writes all).
    pub fn parts(&mut self, n: usize) -> (Entries<'_>, &mut [Lanes], &mut [bool]) {
        if self.values.len() < n {
            self.values.resize(n, [0.0; 8]);
            self.present.resize(n, false);
        }
        let entries = Entries {
            slot: &self.entry,
            rows: &self.rows,
        };
        (entries, &mut self.values[..n], &mut self.present[..n])
    }
}

/// [`interpolate`] computing each distinct stencil node's moments once: neighbouring
/// markers and probes share most of their nodes, so this visits ~4x fewer nodes. The
/// per-point sums run in the same order over the same per-node values, so the result
/// is bit-identical to evaluating every entry on its own.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub fn interpolate_with<R: Real>(
    plan: &Plan<R>,
    is_solid: &[bool],
    src: &[R],
    conv_prev: &[R],
    forcing: &Forcing<R>,
    tau: f64,
    stencils: &Stencils,
    map: &mut NodeMap,
) -> Vec<Probe> {
    let nodes = distinct_nodes(stencils, map, is_solid.len());
    let (entry, values, present) = map.parts(nodes.len());
    let whole = in_plan_layout(plan, |st| {
        node_values(
            Isa::detect(),
            st,
            is_solid,
            src,
            conv_prev,
            forcing,
            tau,
            &nodes,
            values,
            present,
        )
    });
    let mut out = vec![Probe::default(); stencils.len()];
    gather_values(
        Isa::detect(),
        stencils,
        entry,
        values,
        (!whole).then_some(&present[..]),
        0,
        &mut out,
        Reads::All,
    );
    out
}

/// The distinct nodes of `stencils` in lattice order (so that runs of a row come
/// together for [`node_values`]); `map` then holds each entry's slot among them (for
/// [`gather_values`]) and its bit set is clear again.
pub fn distinct_nodes(stencils: &Stencils, map: &mut NodeMap, lattice_nodes: usize) -> Vec<u32> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("popcnt") {
        // SAFETY: the running CPU has the instruction
        return unsafe { distinct_nodes_popcnt(stencils, map, lattice_nodes) };
    }
    distinct_nodes_any(stencils, map, lattice_nodes)
}

/// [`distinct_nodes`] with the population count instruction (a slot is one per entry).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
unsafe fn distinct_nodes_popcnt(
    st: &Stencils,
    map: &mut NodeMap,
    lattice_nodes: usize,
) -> Vec<u32> {
    distinct_nodes_any(st, map, lattice_nodes)
}

#[inline(always)]
fn distinct_nodes_any(stencils: &Stencils, map: &mut NodeMap, lattice_nodes: usize) -> Vec<u32> {
    let w = lattice_nodes.div_ceil(64);
    if map.bits.len() != w {
        map.bits = vec![0; w];
        map.words = vec![0; w.div_ceil(64)];
        map.base = vec![0; w];
    }
    let (bits, words, base) = (&mut map.bits, &mut map.words, &mut map.base);
    // a stencil's rows are runs of neighbours: four bits at once (spilling into the
    // next word past bit 63), and the word's bit among the marked words with them
    let node = &stencils.node;
    let mut e = 0;
    while e < node.len() {
        let n = node[e];
        let (k, b) = (n as usize / 64, n % 64);
        let run = node.get(e..e + 4).is_some_and(|r| {
            r[1] == n.wrapping_add(1) && r[2] == n.wrapping_add(2) && r[3] == n.wrapping_add(3)
        });
        if run {
            bits[k] |= 0xf << b;
            words[k / 64] |= 1 << (k % 64);
            if b > 60 {
                // the run's last nodes are stencil nodes, so within the lattice
                bits[k + 1] |= 0xf >> (64 - b);
                words[(k + 1) / 64] |= 1 << ((k + 1) % 64);
            }
            e += 4;
        } else {
            bits[k] |= 1 << b;
            words[k / 64] |= 1 << (k % 64);
            e += 1;
        }
    }
    // marked words in order: their first slots, and the nodes
    let mut nodes: Vec<u32> = Vec::with_capacity(stencils.node.len() / 4);
    for (h, word) in words.iter().enumerate() {
        let mut m = *word;
        while m != 0 {
            let k = 64 * h + m.trailing_zeros() as usize;
            m &= m - 1;
            base[k] = nodes.len() as u32;
            let mut b = bits[k];
            while b != 0 {
                nodes.push((64 * k) as u32 + b.trailing_zeros());
                b &= b - 1;
            }
        }
    }
    // entry slots; four entries of consecutive nodes (a row of a 4 x 4 stencil) have
    // consecutive slots (nodes are numbered in order)
    let (node, entry) = (&stencils.node, &mut map.entry);
    entry.resize(node.len(), 0);
    let slot = |n: u32| {
        let (k, b) = (n as usize / 64, n % 64);
        base[k] + (bits[k] & ((1u64 << b) - 1)).count_ones()
    };
    let mut e = 0;
    while e < node.len() {
        let s = slot(node[e]);
        let n = node[e];
        let run = node.get(e..e + 4).is_some_and(|r| {
            r[1] == n.wrapping_add(1) && r[2] == n.wrapping_add(2) && r[3] == n.wrapping_add(3)
        });
        if run {
            entry[e..e + 4].copy_from_slice(&[s, s + 1, s + 2, s + 3]);
            e += 4;
        } else {
            entry[e] = s;
            e += 1;
        }
    }
    rows_of(&stencils.start, entry, &mut map.rows);
    for (h, word) in words.iter_mut().enumerate() {
        let mut m = std::mem::take(word);
        while m != 0 {
            bits[64 * h + m.trailing_zeros() as usize] = 0;
            m &= m - 1;
        }
    }
    nodes
}

/// [`Entries::rows`] of the points `start` with entry slots `entry`, into `rows`.
fn rows_of(start: &[u32], entry: &[u32], rows: &mut Vec<bool>) {
    rows.clear();
    rows.extend(start.windows(2).map(|p| {
        let (a, b) = (p[0] as usize, p[1] as usize);
        b - a == BLOCK_ENTRIES
            && entry[a..b].chunks_exact(4).all(|r| {
                r[1] == r[0].wrapping_add(1)
                    && r[2] == r[0].wrapping_add(2)
                    && r[3] == r[0].wrapping_add(3)
            })
    }));
}

/// Sum the node values into the points `first..first + out.len()` of `stencils` with
/// their weights (`entries`: those of the [`distinct_nodes`] call that numbered
/// `values`, [`NodeMap::parts`]); every point's sum runs over its entries in order,
/// each component on its own, skipping the nodes without a value (`present`; `None`:
/// every node has one). A point sums only the half of a node's values that `reads`
/// says it needs (the other values zero). Compiled for AVX-512 or AVX2 where `isa` is
/// one (a node's values are one vector, or two); the same bits as without.
#[allow(clippy::too_many_arguments)]
pub fn gather_values(
    isa: Isa,
    stencils: &Stencils,
    entries: Entries,
    values: &[Lanes],
    present: Option<&[bool]>,
    first: usize,
    out: &mut [Probe],
    reads: Reads,
) {
    let args = (stencils, entries, values, present, first);
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: `isa` is one the running CPU supports (`Isa::detect`)
        return unsafe { gather_avx512(args, out, reads) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: as above
        return unsafe { gather_avx2(args, out, reads) };
    }
    let _ = isa;
    gather_any(args, out, reads, Isa::Generic)
}

/// [`gather_values`]' inputs.
type GatherArgs<'a> = (
    &'a Stencils,
    Entries<'a>,
    &'a [Lanes],
    Option<&'a [bool]>,
    usize,
);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gather_avx512(args: GatherArgs, out: &mut [Probe], reads: Reads) {
    gather_any(args, out, reads, Isa::Avx512)
}

/// [`gather_any`] compiled for AVX2 (the blocks' sums go to [`block_sums_avx`], whose
/// [`BLOCK`] points' sums stay in registers; in SSE2's registers of two values they
/// do not fit).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gather_avx2(args: GatherArgs, out: &mut [Probe], reads: Reads) {
    gather_any(args, out, reads, Isa::Avx2)
}

/// The halves of the [`Lanes`] a point sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Half {
    Both,
    /// `[drho, ux, uy, 0]`.
    Velocity,
    /// `[drho, sxx, sxy, syy]`.
    Stress,
}

impl Half {
    /// Point `p`'s under `reads`.
    #[inline(always)]
    fn of(reads: Reads, p: usize) -> Half {
        match reads {
            Reads::All => Half::Both,
            Reads::Split(n) if p < n => Half::Velocity,
            Reads::Split(_) => Half::Stress,
        }
    }

    /// The lanes it sums.
    #[inline(always)]
    fn lanes(self) -> std::ops::Range<usize> {
        match self {
            Half::Both => 0..8,
            Half::Velocity => 0..4,
            Half::Stress => 4..8,
        }
    }
}

/// Points summed side by side where they all have [`BLOCK_ENTRIES`] entries (whole
/// 4 x 4 stencils): independent sums, so that one point's additions do not wait on
/// each other's latency.
const BLOCK: usize = 4;

/// See [`BLOCK`].
const BLOCK_ENTRIES: usize = 16;

/// One entry of a point's sum: `acc += w q` over `lanes`, each value on its own (a
/// multiply, then an add: the same bits in both paths of [`gather_any`]).
#[inline(always)]
fn add_weighted(acc: &mut Lanes, w: f64, q: &Lanes, lanes: std::ops::Range<usize>) {
    for c in lanes {
        acc[c] += w * q[c];
    }
}

/// The sums of [`BLOCK`] whole stencils whose entries follow each other from `base`
/// (point `j`'s from `base + j BLOCK_ENTRIES`), over the lanes of `half` (with
/// AVX-512 all of them, one vector): the entries in order, each point's sum on its
/// own, a multiply then an add per value (as [`add_weighted`]).
/// With AVX-512 (`isa`) a node's values are one vector, with AVX2 two: one multiply
/// and one add per entry and vector.
///
/// # Safety
/// Every slot in `entry` at the blocks' entries is below `values.len()` (the vector
/// paths index without a check); with `rows`, each point's rows are four consecutive
/// slots ([`Entries::rows`]: with AVX2 a row's values are then addressed from its
/// first slot).
#[inline(always)]
unsafe fn block_sums(
    weight: &[f64],
    entry: &[u32],
    values: &[Lanes],
    (base, rows): (usize, bool),
    half: Half,
    isa: Isa,
) -> [Lanes; BLOCK] {
    let end = base + BLOCK * BLOCK_ENTRIES;
    assert!(end <= weight.len() && end <= entry.len());
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        // SAFETY: `isa` is one `Isa::detect` found; every entry index is in bounds
        // (above), and every slot (the caller's promise)
        return unsafe { block_sums_avx512(weight, entry, values, base) };
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 {
        // SAFETY: as above (AVX2 implies AVX)
        return unsafe {
            let args = (weight, entry, values, base);
            match (half, rows) {
                (Half::Both, false) => block_sums_avx::<true, true, false>(args),
                (Half::Velocity, false) => block_sums_avx::<true, false, false>(args),
                (Half::Stress, false) => block_sums_avx::<false, true, false>(args),
                (Half::Both, true) => block_sums_avx::<true, true, true>(args),
                (Half::Velocity, true) => block_sums_avx::<true, false, true>(args),
                (Half::Stress, true) => block_sums_avx::<false, true, true>(args),
            }
        };
    }
    let _ = (isa, rows);
    let mut acc = [[0.0f64; 8]; BLOCK];
    for e in 0..BLOCK_ENTRIES {
        for (j, a) in acc.iter_mut().enumerate() {
            let i = base + j * BLOCK_ENTRIES + e;
            let (w, q) = (weight[i], &values[entry[i] as usize]);
            add_weighted(a, w, q, half.lanes());
        }
    }
    acc
}

/// [`block_sums`] with AVX-512 (the same bits: lane-wise multiply, then add).
///
/// # Safety
/// `base + BLOCK BLOCK_ENTRIES` within `weight` and `entry`, their slots within
/// `values`; the CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn block_sums_avx512(
    weight: &[f64],
    entry: &[u32],
    values: &[Lanes],
    base: usize,
) -> [Lanes; BLOCK] {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_setzero_pd(); BLOCK];
    for e in 0..BLOCK_ENTRIES {
        for (j, a) in acc.iter_mut().enumerate() {
            let i = base + j * BLOCK_ENTRIES + e;
            let q: &Lanes = values.get_unchecked(*entry.get_unchecked(i) as usize);
            let w = _mm512_set1_pd(*weight.get_unchecked(i));
            *a = _mm512_add_pd(*a, _mm512_mul_pd(w, _mm512_loadu_pd(q.as_ptr())));
        }
    }
    acc.map(|a| {
        let mut o = [0.0; 8];
        _mm512_storeu_pd(o.as_mut_ptr(), a);
        o
    })
}

/// [`block_sums`] with AVX, a node's values as two vectors of four, the first summed
/// where `LO`, the second where `HI` (the same bits: lane-wise multiply, then add).
/// With `ROWS` every row of the points is four consecutive slots, and a row's values
/// are addressed from its first slot (one slot load a row, not one an entry); the
/// entries in the same order either way.
///
/// # Safety
/// `base + BLOCK BLOCK_ENTRIES` within `weight` and `entry`, their slots within
/// `values`; the CPU has AVX; with `ROWS`, the rows as said.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn block_sums_avx<const LO: bool, const HI: bool, const ROWS: bool>(
    (weight, entry, values, base): (&[f64], &[u32], &[Lanes], usize),
) -> [Lanes; BLOCK] {
    use std::arch::x86_64::*;
    let mut lo = [_mm256_setzero_pd(); BLOCK];
    let mut hi = [_mm256_setzero_pd(); BLOCK];
    for r in 0..4 {
        let mut row = [std::ptr::null::<f64>(); BLOCK];
        if ROWS {
            for (j, p) in row.iter_mut().enumerate() {
                let s = *entry.get_unchecked(base + j * BLOCK_ENTRIES + 4 * r) as usize;
                *p = values.get_unchecked(s).as_ptr();
            }
        }
        for i in 0..4 {
            for j in 0..BLOCK {
                let e = base + j * BLOCK_ENTRIES + 4 * r + i;
                // (`Lanes` of eight: a row's value i lies eight doubles on)
                let q = if ROWS {
                    row[j].add(8 * i)
                } else {
                    values
                        .get_unchecked(*entry.get_unchecked(e) as usize)
                        .as_ptr()
                };
                let w = _mm256_broadcast_sd(weight.get_unchecked(e));
                if LO {
                    lo[j] = _mm256_add_pd(lo[j], _mm256_mul_pd(w, _mm256_loadu_pd(q)));
                }
                if HI {
                    hi[j] = _mm256_add_pd(hi[j], _mm256_mul_pd(w, _mm256_loadu_pd(q.add(4))));
                }
            }
        }
    }
    std::array::from_fn(|j| {
        let mut o = [0.0; 8];
        _mm256_storeu_pd(o.as_mut_ptr(), lo[j]);
        _mm256_storeu_pd(o.as_mut_ptr().add(4), hi[j]);
        o
    })
}

/// The probe of a point's sums over `half` (zeros for the values it does not hold).
#[inline(always)]
fn probe_of(acc: &Lanes, half: Half) -> Probe {
    match half {
        Half::Both => Probe {
            drho: acc[0],
            u: [acc[1], acc[2]],
            stress: [acc[5], acc[6], acc[7]],
        },
        Half::Velocity => Probe {
            drho: acc[0],
            u: [acc[1], acc[2]],
            stress: [0.0; 3],
        },
        Half::Stress => Probe {
            drho: acc[4],
            u: [0.0; 2],
            stress: [acc[5], acc[6], acc[7]],
        },
    }
}

/// [`gather_values`] for the instruction set `isa` (inlined into each one's function).
#[inline(always)]
fn gather_any(
    (stencils, entries, values, present, first): GatherArgs,
    out: &mut [Probe],
    reads: Reads,
    isa: Isa,
) {
    let start = &stencils.start;
    let entry = entries.slot;
    // every slot is a value's (the numbering's promise), checked once here: the block
    // sums index the values without a check per entry
    let (e0, e1) = (start[first] as usize, start[first + out.len()] as usize);
    let top = entry[e0..e1]
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m as usize + 1);
    assert!(
        top <= values.len(),
        "an entry slot beyond the {} values",
        values.len()
    );
    let mut k = 0;
    while k < out.len() {
        let p = first + k;
        let half = Half::of(reads, p);
        // a block: BLOCK whole stencils (so their entries follow each other from the
        // first's) read for the same half
        let uniform = match reads {
            Reads::All => true,
            Reads::Split(n) => p + BLOCK <= n || p >= n,
        };
        if present.is_none()
            && uniform
            && k + BLOCK <= out.len()
            && start[p..=p + BLOCK]
                .windows(2)
                .all(|w| w[1] - w[0] == BLOCK_ENTRIES as u32)
        {
            let base = start[p] as usize;
            let rows = entries
                .rows
                .get(p..p + BLOCK)
                .is_some_and(|r| r.iter().all(|&w| w));
            // SAFETY: every slot is below `top` (checked above), a row's last too
            let acc =
                unsafe { block_sums(&stencils.weight, entry, values, (base, rows), half, isa) };
            for j in 0..BLOCK {
                out[k + j] = probe_of(&acc[j], half);
            }
            k += BLOCK;
            continue;
        }
        let (a, b) = (start[p] as usize, start[p + 1] as usize);
        let (slots, weights) = (&entry[a..b], &stencils.weight[a..b]);
        let mut acc = [0.0f64; 8];
        for (s, w) in slots.iter().zip(weights) {
            if present.is_some_and(|h| !h[*s as usize]) {
                continue;
            }
            add_weighted(&mut acc, *w, &values[*s as usize], half.lanes());
        }
        out[k] = probe_of(&acc, half);
        k += 1;
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;
    use crate::backend::Backend;
    use crate::domain::{Domain, EdgeBc};

    /// A periodic channel between walls with a patterned, non-trivial initial velocity.
    fn sheared_channel(nx: usize, ny: usize, px: usize, py: usize) -> Domain {
        let mut d = Domain::new_box(
            nx,
            ny,
            [
                EdgeBc::Periodic,
                EdgeBc::Periodic,
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            0.8,
        );
        let u = |n: usize| {
            [
                0.01 * ((n % px) as f64 - (px / 2) as f64),
                0.002 * ((n % py) as f64),
            ]
        };
        d.init_u = Some((0..nx * ny).map(u).collect());
        d
    }

    /// The deduplicating path gives the same bits as evaluating every entry alone
    /// (`interpolate` with a fresh map per point), with overlapping stencils: 3 x 3
    /// (point by point) and 4 x 4 (whole stencils, summed four points at a time).
    #[test]
    fn dedup_matches_per_entry_evaluation_bit_for_bit() {
        let d = sheared_channel(24, 16, 7, 5);
        for f32_ in [false, true] {
            let mut b: Box<dyn Backend> = if f32_ {
                Box::new(CpuBackend::<f32>::new(&d, 1))
            } else {
                Box::new(CpuBackend::<f64>::new(&d, 1))
            };
            b.step(3);
            for side in [3u32, 4] {
                let k = (side * side) as usize;
                // 30 points whose stencils overlap, the last of the 3 x 3 touching the
                // wall row.
                let mut st = Stencils {
                    start: vec![0],
                    ..Default::default()
                };
                for p in 0..30u32 {
                    for e in 0..side * side {
                        st.node
                            .push((p % 5) + 3 + (e % side) + 24 * (p / 5 + e / side));
                        st.weight.push(0.1 + 0.01 * (p + e) as f64);
                    }
                    st.start.push(st.node.len() as u32);
                }
                let got = b.interpolate(&st);
                for p in 0..st.len() {
                    let one = Stencils {
                        start: vec![0, k as u32],
                        node: st.node[k * p..k * (p + 1)].to_vec(),
                        weight: st.weight[k * p..k * (p + 1)].to_vec(),
                    };
                    let want = b.interpolate(&one)[0];
                    assert_eq!(got[p], want, "f32 {f32_}, {side} x {side}, point {p}");
                }
                // and a second call with the same scratch gives the same again
                assert_eq!(b.interpolate(&st), got);
            }
        }
    }

    /// Runs of every length from 1 to 40 consecutive bulk nodes of a row (vectors of
    /// eight and of four, overlapping at the run's end) give each node the bits it gets
    /// alone.
    #[test]
    fn runs_of_every_length_match_nodes_alone() {
        let d = sheared_channel(64, 16, 7, 5);
        let mut b = CpuBackend::<f32>::new(&d, 1);
        b.step(3);
        let one = |n: u32| Stencils {
            start: vec![0, 1],
            node: vec![n],
            weight: vec![1.0],
        };
        for len in 1..=40u32 {
            let row: Vec<u32> = (0..len).map(|i| 5 * 64 + 3 + i).collect();
            let st = Stencils {
                start: (0..=len).collect(),
                node: row.clone(),
                weight: vec![1.0; len as usize],
            };
            let got = b.interpolate(&st);
            for (i, &n) in row.iter().enumerate() {
                assert_eq!(got[i], b.interpolate(&one(n))[0], "run of {len}, node {i}");
            }
        }
    }

    /// Runs cut where a row ends and at solid and boundary nodes (a solid node mid-row,
    /// its fluid neighbours boundary nodes; a channel's outlet) give each node the bits
    /// it gets alone.
    #[test]
    fn runs_cut_at_solid_boundary_nodes_and_row_ends_match_nodes_alone() {
        let nx = 64;
        let mut d = sheared_channel(nx, 16, 7, 5);
        d.solid[5 * nx + 20] = true;
        let mut b = CpuBackend::<f32>::new(&d, 1);
        b.step(3);
        let one = |n: u32| Stencils {
            start: vec![0, 1],
            node: vec![n],
            weight: vec![1.0],
        };
        let row = 5 * nx as u32;
        // across the solid node, from the row's last nodes into the next row, and
        // from a bulk node into the wall's boundary row
        let runs: [Vec<u32>; 3] = [
            (row + 8..row + 33).collect(),
            (row + 50..row + 64 + 12).collect(),
            (nx as u32 + 40..2 * nx as u32 + 8)
                .map(|n| n - nx as u32)
                .collect(),
        ];
        // every node of `nodes` as one point each, against the node alone
        let alone = |b: &mut CpuBackend<f32>, nodes: &[u32], what: &str| {
            let st = Stencils {
                start: (0..=nodes.len() as u32).collect(),
                node: nodes.to_vec(),
                weight: vec![1.0; nodes.len()],
            };
            let got = b.interpolate(&st);
            for (i, &n) in nodes.iter().enumerate() {
                assert_eq!(got[i], b.interpolate(&one(n))[0], "{what} {n}");
            }
        };
        for nodes in &runs {
            alone(&mut b, nodes, "node");
        }
        // a channel's outlet node and the next row's inlet and bulk nodes, in a moving
        // fluid: an open rule gives what no bulk pull does (a run through the outlet
        // node reads wrong there)
        let mut e = Domain::channel(nx, 16);
        e.init_u = sheared_channel(nx, 16, 7, 5).init_u;
        let mut c = CpuBackend::<f32>::new(&e, 1);
        c.step(3);
        let nodes: Vec<u32> = (row + 50..row + nx as u32 + 12).collect();
        alone(&mut c, &nodes, "channel node");
    }

    /// The numbering lists every stencil node once, in lattice order, and maps each
    /// entry back to its node: runs of four within and across 64-bit words,
    /// repeats, lone nodes, the lattice's last node; twice on one scratch.
    #[test]
    fn distinct_nodes_are_sorted_and_every_entry_finds_its_node() {
        let lattice = 64 * 9 + 5;
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        let mut x = 12345u64;
        for p in 0..300u32 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let n0 = (x >> 33) as u32 % (lattice as u32 - 4);
            let len = [4, 4, 3, 1, 6][p as usize % 5];
            for k in 0..len {
                // six: a run of four, then a repeat and a jump back
                st.node.push(match k {
                    4 => n0,
                    5 => n0 / 2,
                    _ => n0 + k,
                });
                st.weight.push(1.0);
            }
            st.start.push(st.node.len() as u32);
        }
        st.node.push(lattice as u32 - 1);
        st.weight.push(1.0);
        st.start.push(st.node.len() as u32);
        let mut map = NodeMap::default();
        for round in 0..2 {
            let nodes = distinct_nodes(&st, &mut map, lattice);
            let mut want = st.node.clone();
            want.sort_unstable();
            want.dedup();
            assert_eq!(nodes, want, "round {round}");
            for (e, &n) in st.node.iter().enumerate() {
                assert_eq!(nodes[map.entry[e] as usize], n, "round {round}, entry {e}");
            }
        }
    }

    /// Points read for their velocity or their stress alone (`Reads::Split` at every
    /// cut, through blocks of whole stencils and across them, with points of nine
    /// entries between, and points whose rows are four consecutive slots, addressed
    /// by row) get the bits of reading everything, the values not asked for zero, with
    /// every instruction set this CPU has.
    #[test]
    fn split_reads_sum_the_values_asked_for_with_the_bits_of_all() {
        let mut u = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut next = || u() - 0.5;
        let values: Vec<Lanes> = (0..40)
            .map(|_| {
                let v: [f64; 6] = std::array::from_fn(|_| next());
                [v[0], v[1], v[2], 0.0, v[0], v[3], v[4], v[5]]
            })
            .collect();
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        let mut entry = Vec::new();
        for p in 0..14u32 {
            let k = if p == 9 { 9 } else { 16 };
            for e in 0..k {
                // rows of four consecutive slots but in points 2 and 6
                entry.push(if k == 16 && p != 2 && p != 6 {
                    (p * 3 + (e / 4) * 7) % 36 + e % 4
                } else {
                    (p * 3 + e * 7) % 40
                });
                st.node.push(0);
                st.weight.push(next());
            }
            st.start.push(st.node.len() as u32);
        }
        let mut rows = Vec::new();
        rows_of(&st.start, &entry, &mut rows);
        assert_eq!(rows.iter().filter(|&&r| r).count(), 11);
        let run = |isa: Isa, reads: Reads| {
            let mut out = vec![Probe::default(); st.len()];
            let entries = Entries {
                slot: &entry,
                rows: &rows,
            };
            gather_values(isa, &st, entries, &values, None, 0, &mut out, reads);
            out
        };
        let all = run(Isa::Generic, Reads::All);
        for isa in [Isa::Generic, Isa::detect()] {
            assert_eq!(run(isa, Reads::All), all, "{isa:?}");
            for n in [0, 1, 3, 4, 5, 8, 9, 10, 13, 14] {
                let got = run(isa, Reads::Split(n));
                for (p, (g, a)) in got.iter().zip(&all).enumerate() {
                    let want = if p < n {
                        Probe {
                            stress: [0.0; 3],
                            ..*a
                        }
                    } else {
                        Probe { u: [0.0; 2], ..*a }
                    };
                    let bits = |q: &Probe| q.values().map(f64::to_bits);
                    assert_eq!(bits(g), bits(&want), "{isa:?}, split {n}, point {p}");
                }
            }
        }
    }

    /// The threaded path (>= 256 distinct nodes on 2 threads) gives the same bits as
    /// one thread.
    #[test]
    fn threaded_matches_one_thread() {
        let d = sheared_channel(64, 48, 11, 7);
        let mut one = CpuBackend::<f32>::new(&d, 1);
        let mut two = CpuBackend::<f32>::new(&d, 2);
        one.step(2);
        two.step(2);
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        for p in 0..400u32 {
            for k in 0..9u32 {
                st.node.push((p * 7 + k * 13) % (64 * 48));
                st.weight.push(0.05 + 0.001 * ((p + k) % 17) as f64);
            }
            st.start.push(st.node.len() as u32);
        }
        assert_eq!(one.interpolate(&st), two.interpolate(&st));
    }
}
