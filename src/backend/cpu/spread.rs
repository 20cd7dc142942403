//! `spread`: marker forces onto the per-node force field, `force(node_k) += w_k F_p`,
//! accumulated in marker order (same input, same bits). Only the nodes of the
//! previous spread (cleared) and of the current stencils are touched.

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
