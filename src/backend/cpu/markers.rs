//! `markers`: the CPU side of `shaders/markers.wgsl`, the markers' data as the fluid
//! step reads it: their forces spread into the per-node marker force field
//! (`CpuBackend::force`, storage order, allocated on the first spread), each row's
//! extent of non-zero force in it (the nodes the forcing kernels step), and the
//! spread's storage slots ([`super::spread`]).

use super::chunks::Extent;
use super::common::CpuReal;
use super::{spread, CpuBackend};
use crate::ib::Stencils;

impl<R: CpuReal> CpuBackend<R> {
    /// [`crate::backend::Backend::set_marker_forces`]: spread `forces` at the points of
    /// `stencils` into the marker force field, clearing the last spread's nodes.
    pub(super) fn spread_markers(&mut self, stencils: &Stencils, forces: &[[f64; 2]]) {
        if self.force.is_none() && stencils.is_empty() {
            return;
        }
        self.fields_cache = None;
        let stored = self.layout.nodes();
        let mut rows = std::mem::take(&mut self.force_rows);
        let slots = self.spread_slots_of(stencils, &mut rows);
        self.force_rows = rows;
        let field = self
            .force
            .get_or_insert_with(|| vec![R::from_f64(0.0); 2 * stored]);
        self.prev_spread = spread::spread_slots(field, &self.prev_spread, slots, stencils, forces);
    }

    /// [`spread::slots_of`] on this backend's layout (before a hand-over, with the
    /// pool waiting, unless a side job worked it out already).
    pub(super) fn spread_slots_of(
        &self,
        stencils: &Stencils,
        rows: &mut [Extent],
    ) -> spread::Slots {
        std::sync::Arc::new(spread::slots_of(&self.layout, self.plan.nx, stencils, rows))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;

    /// The spread slots, rows of four consecutive nodes taken at once, are each entry's
    /// storage index, and each row's extent runs from its first to its last entry, as
    /// entry by entry: on a compact layout whose rows start at different x, with runs
    /// of four, a run across a row's end, shorter runs, repeats and lone nodes.
    #[test]
    fn spread_slots_match_entry_by_entry() {
        let (nx, ny) = (40, 20);
        let mut d = Domain::channel(nx, ny);
        // a solid block: rows 0..8 are stored from x = 6 on (the layout shifts them)
        for y in 0..8 {
            for x in 0..6 {
                d.solid[y * nx + x] = true;
            }
        }
        let b = CpuBackend::<f32>::new(&d, 1);
        let at = |x: usize, y: usize| (y * nx + x) as u32;
        let mut st = Stencils {
            start: vec![0],
            ..Default::default()
        };
        let mut point = |nodes: &[u32]| {
            st.node.extend_from_slice(nodes);
            st.weight.extend(nodes.iter().map(|_| 0.5));
            st.start.push(st.node.len() as u32);
        };
        // a whole 4 x 4 stencil in the shifted rows and across the block's corner
        point(
            &(0..16)
                .map(|e| at(6 + e % 4, 5 + e / 4))
                .collect::<Vec<_>>(),
        );
        // a row's last two nodes and the next row's first two, consecutive indices
        point(&[at(38, 10), at(39, 10), at(0, 11), at(1, 11)]);
        // three, then a repeat, a jump back and a lone node
        point(&[
            at(20, 3),
            at(21, 3),
            at(22, 3),
            at(22, 3),
            at(9, 3),
            at(30, 15),
        ]);
        point(&[at(12, 2), at(13, 2), at(14, 2), at(15, 2), at(16, 2)]);
        let mut rows = vec![Extent::NONE; ny];
        let slots = b.spread_slots_of(&st, &mut rows);
        let mut want = vec![Extent::NONE; ny];
        for (e, &n) in st.node.iter().enumerate() {
            let n = n as usize;
            assert_eq!(slots[e] as usize, b.layout.at(n), "entry {e} (node {n})");
            want[n / nx].add((n % nx) as u32);
        }
        assert_eq!(slots.len(), st.node.len());
        assert_eq!(rows, want);
    }
}
