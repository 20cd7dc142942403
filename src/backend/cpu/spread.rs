//! `spread`: marker forces onto the per-node force field, `force(node_k) += w_k F_p`,
//! accumulated in marker order (same input, same bits). Only the nodes of the
//! previous spread (cleared) and of the current stencils are touched.

use super::chunks::Extent;
use super::common::CpuReal;
use super::layout::Layout;
use crate::ib::Stencils;
use std::sync::Arc;

/// A spread's storage slots, one per stencil entry: shared, not copied, where the
/// next spread or the next clearing uses the same ones.
pub type Slots = Arc<Vec<u32>>;

/// Clear the nodes of the previous spread (`prev`), then accumulate `forces[p]` with the
/// weights of `stencils` point p into `force[2 n + c]`. Returns the nodes touched
/// (the next call's `prev`).
pub fn spread<R: CpuReal>(
    force: &mut [R],
    prev: &[u32],
    stencils: &Stencils,
    forces: &[[f64; 2]],
) -> Vec<u32> {
    let slots = spread_slots(
        force,
        prev,
        Arc::new(stencils.node.clone()),
        stencils,
        forces,
    );
    Arc::unwrap_or_clone(slots)
}

/// [`spread`] into a field stored in another order: the entry `e` of `stencils` lands
/// on slot `slots[e]` (the CPU backend's storage index); `prev` and the result (`slots`,
/// the next call's `prev`) are slots.
pub fn spread_slots<R: CpuReal>(
    force: &mut [R],
    prev: &[u32],
    slots: Slots,
    stencils: &Stencils,
    forces: &[[f64; 2]],
) -> Slots {
    assert_eq!(
        stencils.len(),
        forces.len(),
        "one force per stencil point ({} points, {} forces)",
        stencils.len(),
        forces.len()
    );
    assert_eq!(
        slots.len(),
        stencils.node.len(),
        "one slot per stencil entry"
    );
    let (cells, _) = force.as_chunks_mut::<2>();
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the running CPU has AVX2
        unsafe { clear_and_add_avx2(cells, prev, &slots, stencils, forces) };
        return slots;
    }
    clear_and_add::<R, false>(cells, prev, &slots, stencils, forces);
    slots
}

/// [`clear_and_add`] compiled for AVX2 (a row's four cells a vector or two).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn clear_and_add_avx2<R: CpuReal>(
    cells: &mut [[R; 2]],
    prev: &[u32],
    slots: &[u32],
    stencils: &Stencils,
    forces: &[[f64; 2]],
) {
    clear_and_add::<R, true>(cells, prev, slots, stencils, forces)
}

/// The body of [`spread_slots`]: clear the cells `prev`, then add each entry's
/// `w F` in order. A stencil's entries come in rows of four consecutive slots (whole
/// supports), which go as one block of four cells (one bounds check, and vectors
/// with `AVX`: only inlined into code compiled for AVX2); any other entry alone. Each
/// cell sees the same additions in the same order either way, so the same bits.
#[inline(always)]
fn clear_and_add<R: CpuReal, const AVX: bool>(
    cells: &mut [[R; 2]],
    prev: &[u32],
    slots: &[u32],
    stencils: &Stencils,
    forces: &[[f64; 2]],
) {
    let zero = R::from_f64(0.0);
    // the four slots `s..s + 4` if `q` is that run
    let run = |q: &[u32]| {
        (q[3] == q[0] + 3 && q[1] == q[0] + 1 && q[2] == q[0] + 2).then_some(q[0] as usize)
    };
    let mut e = 0;
    while e < prev.len() {
        match prev.get(e..e + 4).and_then(run) {
            Some(s) => {
                cells[s..s + 4].fill([zero; 2]);
                e += 4;
            }
            None => {
                cells[prev[e] as usize] = [zero; 2];
                e += 1;
            }
        }
    }
    for (p, fp) in forces.iter().enumerate() {
        let (a, b) = (stencils.start[p] as usize, stencils.start[p + 1] as usize);
        let (slot, weight) = (&slots[a..b], &stencils.weight[a..b]);
        let mut e = 0;
        while e < slot.len() {
            match slot.get(e..e + 4).and_then(run) {
                Some(s) => {
                    let row: &mut [[R; 2]; 4] = (&mut cells[s..s + 4]).try_into().expect("four");
                    let w: &[f64; 4] = weight[e..e + 4].try_into().expect("four");
                    add_row::<R, AVX>(row, w, fp);
                    e += 4;
                }
                None => {
                    let c = &mut cells[slot[e] as usize];
                    c[0] += R::from_f64(weight[e] * fp[0]);
                    c[1] += R::from_f64(weight[e] * fp[1]);
                    e += 1;
                }
            }
        }
    }
}

/// The storage slot (in `lay`, rows of `nx` nodes) of every entry of `stencils` (the
/// force field is in storage order), worked out row by row: a stencil's entries come
/// in rows, so one division per row, not per entry, and a row of four consecutive
/// nodes is one lookup. `rows` is set to each row's extent of them.
pub(super) fn slots_of(
    lay: &Layout,
    nx: usize,
    stencils: &Stencils,
    rows: &mut [Extent],
) -> Vec<u32> {
    rows.iter_mut().for_each(|r| *r = Extent::NONE);
    let node = &stencils.node;
    let mut slots = Vec::with_capacity(node.len());
    // (row start, lattice minus storage index along the row, row)
    let mut row = (usize::MAX, 0, 0);
    let mut e = 0;
    while e < node.len() {
        let n = node[e] as usize;
        if n.wrapping_sub(row.0) >= nx {
            row = (n - n % nx, n - lay.at(n), n / nx);
        }
        let s = (n - row.1) as u32;
        let x = (n - row.0) as u32;
        // four consecutive nodes within the row: one extent update, four slots
        let four = node.get(e..e + 4).is_some_and(|r| {
            r[3] as usize == n + 3 && r[1] as usize == n + 1 && r[2] as usize == n + 2
        }) && (x as usize) + 3 < nx;
        if four {
            let r = &mut rows[row.2];
            r.add(x);
            r.add(x + 3);
            slots.extend_from_slice(&[s, s + 1, s + 2, s + 3]);
            e += 4;
        } else {
            rows[row.2].add(x);
            slots.push(s);
            e += 1;
        }
    }
    slots
}

/// `c += R(w_i F)` on a row's four cells, both components (the operations of the
/// entry-by-entry loop: a product in f64, rounded to `R`, added in `R`). With `AVX`
/// (only inlined into code compiled for AVX2) as vectors ([`CpuReal::add_row_avx2`]):
/// the four products of a component one multiply, their rounding one conversion; the
/// same bits.
#[inline(always)]
fn add_row<R: CpuReal, const AVX: bool>(row: &mut [[R; 2]; 4], w: &[f64; 4], f: &[f64; 2]) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: AVX2 code (`AVX`)
        return unsafe { R::add_row_avx2(row, w, f) };
    }
    for (c, &w) in row.iter_mut().zip(w) {
        c[0] += R::from_f64(w * f[0]);
        c[1] += R::from_f64(w * f[1]);
    }
}

/// [`add_row`] for f32 as vectors.
///
/// # Safety
/// AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn add_row_f32_avx2(row: &mut [[f32; 2]; 4], w: &[f64; 4], f: &[f64; 2]) {
    use std::arch::x86_64::*;
    let wv = _mm256_loadu_pd(w.as_ptr());
    let c = row.as_mut_ptr().cast::<f32>();
    let px = _mm256_cvtpd_ps(_mm256_mul_pd(wv, _mm256_set1_pd(f[0])));
    let py = _mm256_cvtpd_ps(_mm256_mul_pd(wv, _mm256_set1_pd(f[1])));
    // [x0 y0 x1 y1] [x2 y2 x3 y3]: the cells' order
    let v = _mm256_set_m128(_mm_unpackhi_ps(px, py), _mm_unpacklo_ps(px, py));
    _mm256_storeu_ps(c, _mm256_add_ps(_mm256_loadu_ps(c), v));
}

/// [`add_row`] for f64 as vectors.
///
/// # Safety
/// AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn add_row_f64_avx2(row: &mut [[f64; 2]; 4], w: &[f64; 4], f: &[f64; 2]) {
    use std::arch::x86_64::*;
    let wv = _mm256_loadu_pd(w.as_ptr());
    let c = row.as_mut_ptr().cast::<f64>();
    let fv = _mm256_setr_pd(f[0], f[1], f[0], f[1]);
    // [w0 w0 w1 w1] and [w2 w2 w3 w3]
    let lo = _mm256_mul_pd(_mm256_permute4x64_pd::<0x50>(wv), fv);
    let hi = _mm256_mul_pd(_mm256_permute4x64_pd::<0xfa>(wv), fv);
    _mm256_storeu_pd(c, _mm256_add_pd(_mm256_loadu_pd(c), lo));
    _mm256_storeu_pd(c.add(4), _mm256_add_pd(_mm256_loadu_pd(c.add(4)), hi));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stencils of rows of four consecutive slots, rows that only look like runs
    /// (a repeat, a jump back), lone slots and a short tail, with weights and forces
    /// from a fixed sequence.
    fn stencils() -> (Stencils, Vec<u32>, Vec<[f64; 2]>) {
        let mut next = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15);
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        let mut slots = Vec::new();
        let mut forces = Vec::new();
        for p in 0..40u32 {
            let s = (p * 7) % 50;
            let entries: Vec<u32> = match p % 4 {
                0 => (0..16).map(|e| s + e % 4 + 10 * (e / 4)).collect(),
                1 => vec![s, s + 1, s + 1, s + 3, s + 4, s + 2, s],
                2 => vec![s + 3, s + 2, s + 1, s],
                _ => vec![s, s + 1, s + 2, s + 3, s + 4, s + 5],
            };
            for &e in &entries {
                slots.push(e);
                st.node.push(e);
                st.weight.push(next() - 0.25);
            }
            st.start.push(st.node.len() as u32);
            forces.push([next() * 2e-3 - 1e-3, next() * 2e-3 - 1e-3]);
        }
        (st, slots, forces)
    }

    /// The reference: every entry on its own, in order.
    fn by_entry<R: CpuReal>(cells: &mut [[R; 2]], st: &Stencils, f: &[[f64; 2]]) {
        for (p, fp) in f.iter().enumerate() {
            for e in st.start[p] as usize..st.start[p + 1] as usize {
                let c = &mut cells[st.node[e] as usize];
                c[0] += R::from_f64(st.weight[e] * fp[0]);
                c[1] += R::from_f64(st.weight[e] * fp[1]);
            }
        }
    }

    fn rows_match_entry_by_entry<R: CpuReal>(bits: fn(R) -> u64) {
        let (st, slots, forces) = stencils();
        let n = 100;
        let zero = R::from_f64(0.0);
        // a field left over from an earlier spread: the cleared cells start from zero
        let old: Vec<u32> = (0..n as u32).step_by(3).collect();
        let mut want = vec![[zero; 2]; n];
        by_entry(&mut want, &st, &forces);
        let mut dirty = vec![zero; 2 * n];
        for &c in &old {
            dirty[2 * c as usize] = R::from_f64(1.0);
            dirty[2 * c as usize + 1] = R::from_f64(-1.0);
        }
        let mut field = dirty.clone();
        let touched = spread_slots(&mut field, &old, Arc::new(slots.clone()), &st, &forces);
        assert_eq!(*touched, slots);
        let mut portable = dirty;
        {
            let (cells, _) = portable.as_chunks_mut::<2>();
            clear_and_add::<R, false>(cells, &old, &slots, &st, &forces);
        }
        for (k, w) in want.iter().flatten().enumerate() {
            let (got, port) = (field[k], portable[k]);
            assert_eq!(
                bits(got),
                bits(*w),
                "{} cell {} component {}",
                R::NAME,
                k / 2,
                k % 2
            );
            assert_eq!(
                bits(port),
                bits(*w),
                "{} portable, cell {} component {}",
                R::NAME,
                k / 2,
                k % 2
            );
        }
    }

    /// Rows of four (vectors where the CPU has AVX2) and lone entries give the bits of
    /// the entry-by-entry spread, in f32 and f64, after the old cells are cleared.
    #[test]
    fn spread_rows_match_entry_by_entry() {
        rows_match_entry_by_entry::<f32>(|x| x.to_bits() as u64);
        rows_match_entry_by_entry::<f64>(|x| x.to_bits());
    }
}
