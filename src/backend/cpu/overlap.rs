//! The overlapped coupled step ([`Beside::ReadFirst`] on the CPU): one
//! hand-over to the pool per coupled step. One thread reads the fluid at the
//! membrane's points, runs the membrane's host work, spreads the new marker force into
//! the spare field and runs the side job (the next step's stencils, numbered here
//! too, and the storage slots of its marker stencils); meanwhile the other threads
//! step the row bands that none of this touches, and the bands it touches wait for
//! the new force ([`Gate`]). Then the spare field becomes the lattice's. The same
//! calls on the same state as the default, one after the other, so the same bits.
//!
//! Why the bands can run before the force is known: a band that holds no node of the
//! reads, of the new spread or of the old one reads a zero force in either field, and
//! it writes only its own nodes' populations (two buffers: the other buffer; in place:
//! each node's own nine locations), which the reads do not look at.
//!
//! [`Beside::ReadFirst`]: crate::backend::Beside::ReadFirst

use super::chunks::{interleaved, Extent};
use super::interpolate::{self, NodeMap};
use super::reading::{reads_open, rows_of};
use super::spread::{self, Slots};
use super::step::{Gate, SideView, GO, STOP, WAIT};
use super::{CpuBackend, CpuReal, SendPtr};
use crate::backend::beside::{Done, ReadFirst};
use crate::ib::Stencils;
use crate::lattice::Real;
use std::sync::atomic::{AtomicU8, Ordering::Release};
use std::sync::{Arc, Mutex};

/// A marker force field with each row's extent of non-zero force and the slots its
/// last spread touched (as the backend's own).
pub(super) struct SpareField<R> {
    field: Vec<R>,
    rows: Vec<Extent>,
    prev: Slots,
}

/// Stencils to read at with their distinct nodes (the entry slots are in the
/// backend's `node_map`), the rows those lie in, and whether one is an open-edge node
/// (the nodes and rows shared with the next step's where its stencils keep the nodes).
pub(super) struct ReadPrep {
    stencils: Arc<Stencils>,
    nodes: Arc<Vec<u32>>,
    rows: Arc<Vec<bool>>,
    open: bool,
}

/// Spread stencils with the storage slot of each entry and each row's extent of them
/// ([`spread::slots_of`]), worked out by the side job that built them.
pub(super) struct SpreadPrep {
    stencils: Arc<Stencils>,
    slots: Slots,
    rows: Vec<Extent>,
}

/// [`SpreadPrep`] of `stencils` on a lattice of `ny` rows stored as `st` says.
fn prepare_spread<R>(
    st: &super::fields::Stored<R>,
    ny: usize,
    stencils: Arc<Stencils>,
) -> SpreadPrep {
    let mut rows = vec![Extent::NONE; ny];
    let slots = Arc::new(spread::slots_of(
        st.layout, st.plan.nx, &stencils, &mut rows,
    ));
    SpreadPrep {
        stencils,
        slots,
        rows,
    }
}

/// Number `stencils`' nodes into `map` for reading at them.
fn prepare<R: Real>(plan: &super::Plan<R>, stencils: Arc<Stencils>, map: &mut NodeMap) -> ReadPrep {
    let nodes = interpolate::distinct_nodes(&stencils, map, plan.nodes);
    ReadPrep {
        rows: Arc::new(rows_of(plan, &nodes)),
        open: reads_open(plan, &nodes),
        nodes: Arc::new(nodes),
        stencils,
    }
}

impl ReadPrep {
    /// These distinct nodes for `stencils`, which have the same nodes as the ones
    /// numbered here ([`Stencils::same_nodes`]): the node map's entry slots hold for
    /// them too.
    fn reused_for(&self, stencils: Stencils) -> ReadPrep {
        ReadPrep {
            stencils: Arc::new(stencils),
            nodes: self.nodes.clone(),
            rows: self.rows.clone(),
            open: self.open,
        }
    }
}

/// Lock `m`, whatever a panicking holder left (the pool re-raises its panic).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl<R: CpuReal> CpuBackend<R> {
    /// [`Beside::ReadFirst`](crate::backend::Beside::ReadFirst).
    pub(super) fn overlapped(&mut self, job: ReadFirst<'_>) -> Done {
        let (read, reads, spread) = (job.read, job.reads, job.spread);
        let (host, side) = (job.host, job.side);
        let mut map = std::mem::take(&mut self.node_map);
        // numbered by the last side job if it built these very stencils
        let prep = match self.read_prep.take() {
            Some(p) if Arc::ptr_eq(&p.stencils, read) => p,
            _ => prepare(&self.plan, read.clone(), &mut map),
        };
        let zero = R::from_f64(0.0);
        let (stored, ny) = (self.layout.nodes(), self.plan.ny);
        // the serial calls spread into the lattice's field before the step, so the
        // free bands read one (of zeros) there too
        self.force.get_or_insert_with(|| vec![zero; 2 * stored]);
        let mut spare = self.spare_force.take().unwrap_or_else(|| SpareField {
            field: vec![zero; 2 * stored],
            rows: vec![Extent::NONE; ny],
            prev: Slots::default(),
        });
        // worked out by the last side job if it built these very stencils
        let slots = match self.spread_prep.take() {
            Some(p) if Arc::ptr_eq(&p.stencils, spread) => {
                spare.rows = p.rows;
                p.slots
            }
            _ => self.spread_slots_of(spread, &mut spare.rows),
        };
        // gated: the bands holding a read node, a node of the new spread or of the
        // force now in the lattice; in place, all of them where a read node is an
        // open-edge node (its open rule reads an inner node, which need not lie in a
        // gated band, in the buffer or in a scratch gathered from it)
        let all = prep.open && self.inplace.is_some();
        let (mut free, mut gated) = (Vec::new(), Vec::new());
        for (k, c) in self.side_parts.iter().enumerate() {
            let touched = c
                .rows
                .clone()
                .any(|y| prep.rows[y] || spare.rows[y].any() || self.force_rows[y].any());
            if all || touched {
                gated.push(k);
            } else {
                free.push(k);
            }
        }
        // each list in the order of `interleaved` (bands taken at once lie apart)
        let spaced = |v: &[usize]| -> Vec<usize> {
            (0..v.len()).map(|k| v[interleaved(k, v.len())]).collect()
        };
        let mut order = spaced(&free);
        order.extend(spaced(&gated));
        let free = free.len();
        let scratch = self.gathered(prep.open);
        let state = AtomicU8::new(WAIT);
        let (field, field_len) = (SendPtr(spare.field.as_mut_ptr()), spare.field.len());
        let gate = Gate {
            scratch: &scratch,
            order: &order,
            free,
            state: &state,
            field,
            field_len,
            rows: &spare.rows,
        };
        let map = Mutex::new(map);
        let slots = Mutex::new(Some(slots));
        let prev = &spare.prev;
        let touched: Mutex<Option<Slots>> = Mutex::new(None);
        let (field, spread_rows) = (&gate.field, gate.rows);
        let next: Mutex<Option<(ReadPrep, Option<SpreadPrep>)>> = Mutex::new(None);
        let job = |v: &SideView<R>| {
            let mut m = lock(&map);
            let q = v
                .reading
                .interpolate(&prep.stencils, &prep.nodes, &mut m, None, reads);
            let Some(f) = host(q) else {
                state.store(STOP, Release);
                return;
            };
            let slots = lock(&slots).take().expect("one side job");
            // SAFETY: the spare field is written here alone, and read only by the
            // gated bands, after the Release below
            let field = unsafe { std::slice::from_raw_parts_mut(field.0, field_len) };
            *lock(&touched) = Some(spread::spread_slots(field, prev, slots, spread, &f));
            state.store(GO, Release);
            if let Some(n) = side(v.domain) {
                // numbered and slotted afresh only where some point's nodes changed
                let st = &v.reading.st;
                let read = if prep.stencils.same_nodes(&n.read) {
                    prep.reused_for(n.read)
                } else {
                    prepare(st.plan, Arc::new(n.read), &mut m)
                };
                let next_spread = n.spread.map(|sp| match &*lock(&touched) {
                    Some(slots) if spread.same_nodes(&sp) => SpreadPrep {
                        stencils: sp,
                        slots: slots.clone(),
                        rows: spread_rows.to_vec(),
                    },
                    _ => prepare_spread(st, ny, sp),
                });
                *lock(&next) = Some((read, next_spread));
            }
        };
        let stepped = self.step_with(1, Some(&job), Some(&gate));
        self.node_map = map.into_inner().unwrap_or_else(|e| e.into_inner());
        let touched = touched.into_inner().unwrap_or_else(|e| e.into_inner());
        let next = next.into_inner().unwrap_or_else(|e| e.into_inner());
        match (stepped, touched) {
            (true, Some(touched)) => {
                // the spare field is the lattice's now, and the old one the spare
                let old = self.force.replace(spare.field).expect("a field");
                spare.field = old;
                std::mem::swap(&mut self.force_rows, &mut spare.rows);
                spare.prev = std::mem::replace(&mut self.prev_spread, touched);
                self.spare_force = Some(spare);
                let (read, spread) = next.map_or((None, None), |(r, s)| (Some(r), s));
                let out = read.as_ref().map(|p| p.stencils.clone());
                self.read_prep = read;
                self.spread_prep = spread;
                Done::Stepped(out)
            }
            _ => {
                // stopped before the spread: the spare field is as it was
                self.spare_force = Some(spare);
                Done::Stopped
            }
        }
    }
}
