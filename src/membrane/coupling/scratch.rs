//! `I S F` on the CPU for the half-force change and the multi-direct forcing: spread
//! marker forces and gather them again at some points, on a compact scratch.
//!
//! Only the nodes the gather reads matter, so those alone get a slot (numbered once
//! per node set, kept while the gather's nodes stay) and each spread entry the slot
//! of its node, or a sink slot where the gather never reads it (no branch per
//! entry; the sink is never read). A dense per-node scratch
//! (16 bytes a lattice node) is touched at scattered rows each step, after the fluid
//! step swept the caches: on the 1500 x 500 bench with three capsules its spreads and
//! gather took about 50 us a step, most of it waiting on memory. The slots hold a
//! few thousand values, which stay in cache. Every slot sees the same additions in
//! the same order as the dense node would, so the same bits.

use crate::ib::Stencils;

/// No slot: the gather reads no value at this node.
const NONE: u32 = u32::MAX;

/// `c += w f`, both components (one packed multiply and add on x86-64: the bits of
/// `c[0] += w * f[0]; c[1] += w * f[1]`).
#[inline(always)]
fn add_scaled(c: &mut [f64; 2], w: f64, f: &[f64; 2]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_add_pd, _mm_loadu_pd, _mm_mul_pd, _mm_set1_pd, _mm_storeu_pd};
        // SAFETY: SSE2 is part of x86-64; both pointers are to two f64s
        unsafe {
            let p = _mm_mul_pd(_mm_set1_pd(w), _mm_loadu_pd(f.as_ptr()));
            _mm_storeu_pd(c.as_mut_ptr(), _mm_add_pd(_mm_loadu_pd(c.as_ptr()), p));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        c[0] += w * f[0];
        c[1] += w * f[1];
    }
}

/// A spread set's nodes and its entries' slots, for the numbering now in place.
#[derive(Debug, Clone, Default)]
struct SetSlots {
    start: Vec<u32>,
    node: Vec<u32>,
    slot: Vec<u32>,
}

/// The compact scratch (see the module docs); empty until first used.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    /// Per lattice node: its slot among the gather's nodes, or [`NONE`].
    slot_of: Vec<u32>,
    /// The gather entries' nodes the numbering is for, and each entry's slot.
    at_node: Vec<u32>,
    at_slot: Vec<u32>,
    /// The last spread sets' slots (a step spreads this step's markers and last
    /// step's, which were this step's the step before).
    sets: Vec<SetSlots>,
    /// One value per slot and the sink last, all zeros between calls. Every slot in
    /// `at_slot` and `sets` is below its length (`number` sets both anew).
    value: Vec<[f64; 2]>,
}

/// Spread sets whose slots are kept.
const KEPT: usize = 3;

/// The entries of a whole 4 x 4 stencil.
const WHOLE: usize = 16;

impl Scratch {
    /// Spread every `(stencils, forces)` of `parts` (in order, each force onto its
    /// point's entries) and gather the sum at the points `range` of `at`:
    /// `sum_e w_e sum_parts S F (node_e)`, with the bits of [`crate::ib::spread`] onto
    /// a dense zero field of `nodes` nodes and [`crate::ib::gather_range`] from it.
    pub fn spread_and_gather(
        &mut self,
        nodes: usize,
        parts: &[(&Stencils, &[[f64; 2]])],
        at: &Stencils,
        range: std::ops::Range<usize>,
    ) -> Vec<[f64; 2]> {
        if self.slot_of.len() != nodes {
            *self = Scratch {
                slot_of: vec![NONE; nodes],
                ..Scratch::default()
            };
        }
        let (a, b) = (at.start[range.start] as usize, at.start[range.end] as usize);
        // (numbered at least once: the sink exists)
        if self.value.is_empty() || self.at_node != at.node[a..b] {
            self.number(&at.node[a..b]);
        }
        for (st, f) in parts {
            let k = self.slots_of(st);
            // (a slice and a copy of the force: kept in registers, as no store of the
            // loop can change them)
            let (set, value) = (&self.sets[k], &mut self.value[..]);
            for (p, &f) in f.iter().enumerate().take(st.len()) {
                let (a, b) = (st.start[p] as usize, st.start[p + 1] as usize);
                let (slot, weight) = (&set.slot[a..b], &st.weight[a..b]);
                // a whole 4 x 4 stencil (the common case) as a loop of known length
                if let (Ok(slot), Ok(weight)) = (
                    <&[u32; WHOLE]>::try_from(slot),
                    <&[f64; WHOLE]>::try_from(weight),
                ) {
                    for (&s, &w) in slot.iter().zip(weight) {
                        // SAFETY: below value.len() (see `value`)
                        add_scaled(unsafe { value.get_unchecked_mut(s as usize) }, w, &f);
                    }
                    continue;
                }
                for (&s, &w) in slot.iter().zip(weight) {
                    // SAFETY: as above
                    add_scaled(unsafe { value.get_unchecked_mut(s as usize) }, w, &f);
                }
            }
        }
        let value = &self.value;
        let du = range
            .map(|p| {
                let (pa, pb) = (at.start[p] as usize - a, at.start[p + 1] as usize - a);
                let mut u = [0.0; 2];
                let (slot, weight) = (&self.at_slot[pa..pb], &at.weight[pa + a..pb + a]);
                if let (Ok(slot), Ok(weight)) = (
                    <&[u32; WHOLE]>::try_from(slot),
                    <&[f64; WHOLE]>::try_from(weight),
                ) {
                    for (&s, &w) in slot.iter().zip(weight) {
                        // SAFETY: as above
                        add_scaled(&mut u, w, unsafe { value.get_unchecked(s as usize) });
                    }
                    return u;
                }
                for (&s, &w) in slot.iter().zip(weight) {
                    // SAFETY: as above
                    add_scaled(&mut u, w, unsafe { value.get_unchecked(s as usize) });
                }
                u
            })
            .collect();
        self.value.fill([0.0; 2]);
        du
    }

    /// Number the distinct nodes of the gather entries `node` (in their order) and
    /// forget the spread sets' slots, which were for the old numbering.
    fn number(&mut self, node: &[u32]) {
        for &n in &self.at_node {
            self.slot_of[n as usize] = NONE;
        }
        let mut count = 0;
        self.at_slot.clear();
        for &n in node {
            let s = &mut self.slot_of[n as usize];
            if *s == NONE {
                *s = count;
                count += 1;
            }
            self.at_slot.push(*s);
        }
        self.at_node = node.to_vec();
        // (the sink last)
        self.value = vec![[0.0; 2]; count as usize + 1];
        self.sets.clear();
    }

    /// The index in `sets` of `st`'s entry slots, worked out here unless kept.
    fn slots_of(&mut self, st: &Stencils) -> usize {
        if let Some(k) = self
            .sets
            .iter()
            .position(|s| s.start == st.start && s.node == st.node)
        {
            return k;
        }
        if self.sets.len() == KEPT {
            self.sets.remove(0);
        }
        // the entries the gather never reads go to the sink
        let sink = self.value.len() as u32 - 1;
        let slot = st
            .node
            .iter()
            .map(|&n| match self.slot_of[n as usize] {
                NONE => sink,
                s => s,
            })
            .collect();
        self.sets.push(SetSlots {
            start: st.start.clone(),
            node: st.node.clone(),
            slot,
        });
        self.sets.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ib::{gather_range, spread};

    /// Dense reference: spread onto a fresh zero field, gather from it.
    fn dense(
        nodes: usize,
        parts: &[(&Stencils, &[[f64; 2]])],
        at: &Stencils,
        range: std::ops::Range<usize>,
    ) -> Vec<[f64; 2]> {
        let mut field = vec![[0.0; 2]; nodes];
        for (st, f) in parts {
            spread(st, f, &mut field);
        }
        gather_range(at, range, &field)
    }

    fn st(nodes: &[u32], per: usize, w: f64) -> Stencils {
        Stencils {
            start: (0..=nodes.len() as u32).step_by(per).collect(),
            node: nodes.to_vec(),
            weight: nodes
                .iter()
                .enumerate()
                .map(|(k, &n)| w + n as f64 * 1e-3 - k as f64 * 0.0625)
                .collect(),
        }
    }

    /// The compact scratch gives the dense scratch's bits over a sequence of calls in
    /// which the gather's nodes and the spread sets' nodes stay, change and come back,
    /// with spread nodes the gather never reads and gather nodes no force reaches,
    /// and a node reached by several entries of both sets.
    #[test]
    fn the_compact_scratch_gives_the_dense_scratchs_bits() {
        let a = st(&[3, 4, 10, 11, 4, 5, 11, 12], 4, 0.5);
        let a2 = st(&[3, 4, 10, 11, 4, 5, 11, 12], 4, 0.3);
        let c = st(&[5, 6, 12, 13, 17, 18, 1, 2], 4, 0.75);
        let at1 = st(&[0, 1, 2, 3, 4, 5, 10, 11, 12, 19], 5, 0.25);
        let at2 = st(&[4, 5, 6, 11, 12, 13, 3, 4, 7, 8], 5, 0.125);
        let f = [[1.0, -2.0], [0.5, 3.0]];
        let neg = [[-0.7, 1.1], [0.2, -0.4]];
        let mut s = Scratch::default();
        let calls = [
            (&a, &a2, &at1),
            (&a, &c, &at1),
            (&c, &a, &at2),
            (&a2, &a, &at2),
            (&a, &a2, &at1),
            (&c, &c, &at1),
        ];
        for (k, (p, q, at)) in calls.into_iter().enumerate() {
            let parts = [(p, &f[..]), (q, &neg[..])];
            let got = s.spread_and_gather(20, &parts, at, 0..2);
            let want = dense(20, &parts, at, 0..2);
            let bits = |v: &[[f64; 2]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "call {k}");
            assert!(
                want.iter().flatten().any(|x| *x != 0.0),
                "call {k} reads some force"
            );
            assert!(
                s.value.iter().all(|v| *v == [0.0; 2]),
                "call {k} left values"
            );
        }
        // a range that is not the whole set
        let parts = [(&a, &f[..])];
        assert_eq!(
            s.spread_and_gather(20, &parts, &at1, 1..2),
            dense(20, &parts, &at1, 1..2)
        );
    }
}
