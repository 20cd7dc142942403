//! `spread`: marker forces onto the per-node force field, `force(node_k) += w_k F_p`,
//! accumulated in marker order (same input, same bits). Only the nodes of the
//! previous spread (cleared) and of the current stencils are touched.

use super::chunks::Extent;
use super::layout::Layout;
use crate::backend::Stencils;
use crate::lattice::Real;

/// Clear the nodes of the previous spread (`prev`), then accumulate `forces[p]` with the
/// weights of `stencils` point p into `force[2 n + c]`. Returns the nodes touched
/// (the next call's `prev`).
pub fn spread<R: Real>(
    force: &mut [R],
    prev: &[u32],
    stencils: &Stencils,
    forces: &[[f64; 2]],
) -> Vec<u32> {
    spread_slots(force, prev, stencils.node.clone(), stencils, forces)
}

/// [`spread`] into a field stored in another order: the entry `e` of `stencils` lands
/// on slot `slots[e]` (the CPU backend's storage index); `prev` and the result (`slots`,
/// the next call's `prev`) are slots.
pub fn spread_slots<R: Real>(
    force: &mut [R],
    prev: &[u32],
    slots: Vec<u32>,
    stencils: &Stencils,
    forces: &[[f64; 2]],
) -> Vec<u32> {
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
    let zero = R::from_f64(0.0);
    let (cells, _) = force.as_chunks_mut::<2>();
    for &n in prev {
        cells[n as usize] = [zero; 2];
    }
    for (p, fp) in forces.iter().enumerate() {
        let (a, b) = (stencils.start[p] as usize, stencils.start[p + 1] as usize);
        for (&n, &w) in slots[a..b].iter().zip(&stencils.weight[a..b]) {
            let c = &mut cells[n as usize];
            c[0] += R::from_f64(w * fp[0]);
            c[1] += R::from_f64(w * fp[1]);
        }
    }
    slots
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
