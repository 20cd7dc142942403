//! `in_place`: the in-place stepper, the CPU step on one population buffer (the AA
//! pattern of Bailey et al. 2009, planes relabelled so that one of its two forms is
//! the two-buffer layout): its tables ([`InPlace`]) and a chunk's work in a step
//! ([`InPlaceStep`]; the bulk kernel is `stream_collide_in_place.rs`).
//!
//! Between steps the buffer holds the state in one of two [`Form`]s:
//! - [`Form::Post`]: post-collision `f*_i(x)` at plane `i` of node `x`, exactly what the
//!   two-buffer step leaves (and what `save_state` and `load_state` speak);
//! - [`Form::Streamed`]: the streamed `f_i(x)` (what the next collision sees) at plane
//!   `OPP[i]` of `x`.
//!
//! A step from `Post` pulls like the two-buffer step and writes output `o` where it
//! read input `OPP[o]` (for a plain pull that is node `x + e_o`, for a bounce the node
//! itself); a step from `Streamed` reads plane `OPP[i]` of its own node and writes
//! plane `o` of it. Either way a node writes exactly the nine locations it read and no
//! other node touches them, so the step runs in place, on any number of threads, and
//! gives the two-buffer step's bits. What it saves: one buffer instead of two, and
//! every store hits a line just loaded (no read-for-ownership). On two cores a
//! read-modify-write pass over 27 MB (the 1500 x 500 f32 lattice) ran 1.6x as fast as
//! a copy between two 27 MB buffers; the step's own rates are in BENCHMARKS.md.
//!
//! What the argument needs of the plan is checked when the backend is built
//! (`InPlace::new`; a domain that fails runs two-buffer): every pull is reversible
//! (if `x` pulls `i` from `(j, y)`, `y` pulls `OPP[j]` from `(OPP[i], x)`), no two
//! boundary nodes read one location, and none reads one a bulk node reads. The open
//! rules' reads at their inner node (zero gradient, convective) are the exception:
//! they are gathered from the state before each step into a small scratch
//! (`InPlace::gather`), since the inner node overwrites them during the step.

use super::boundary;
use super::cell::Collision;
use super::chunks::Chunk;
use super::common::Forcing;
use super::fields::Stored;
use super::plan::{BNode, Plan, Rule, UNKNOWN};
use super::step::{ByForce, ChunkConv, FieldView};
use super::stream::Source;
use super::stream_collide_in_place::{InPlaceFn, InPlaceSpan};
use super::SendPtr;
use crate::lattice::{Real, E, OPP, Q};
use std::collections::HashSet;

/// What the buffer of the in-place step holds (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// Post-collision populations at their own plane (the two-buffer layout).
    Post,
    /// Streamed populations at the opposite plane.
    Streamed,
}

impl Form {
    /// The form a step from this one leaves.
    pub fn next(self) -> Form {
        match self {
            Form::Post => Form::Streamed,
            Form::Streamed => Form::Post,
        }
    }
}

/// The boundary-node tables of the in-place step.
pub(super) struct InPlace<R> {
    /// Per boundary node (plan order): where its outputs go in a step from `Post`
    /// (output `o` where input `OPP[o]` was read).
    pub(super) write_post: Vec<[usize; Q]>,
    /// The boundary nodes with every pull reading plane `OPP[i]` of the node itself:
    /// for a step from `Streamed` and for reading that form.
    pub(super) from_streamed: Vec<super::plan::BNode<R>>,
    /// Per boundary node, per open edge: its slot in the scratch (or `usize::MAX`).
    pub(super) open_slot: Vec<[usize; 4]>,
    /// Slots (open edges that read at their inner node).
    pub(super) slots: usize,
    /// Per form: (scratch index, buffer index) of every inner read.
    gather: [Vec<(usize, usize)>; 2],
}

/// Whether an open rule reads at its inner node.
fn reads_inner<R>(rule: &Rule<R>) -> bool {
    matches!(rule, Rule::ZeroGradient | Rule::Convective { .. })
}

/// Lattice node `n + e_i`, if inside the lattice (no wrap).
fn step_to<R>(plan: &Plan<R>, n: usize, i: usize) -> Option<usize> {
    let (x, y) = (
        (n % plan.nx) as i64 + E[i][0] as i64,
        (n / plan.nx) as i64 + E[i][1] as i64,
    );
    (x >= 0 && y >= 0 && (x as usize) < plan.nx && (y as usize) < plan.ny)
        .then(|| y as usize * plan.nx + x as usize)
}

/// Why the in-place step cannot run the plan (see the module docs), if it cannot.
#[allow(clippy::needless_range_loop)]
pub(super) fn unsupported<R: Real>(plan: &Plan<R>, solid: &[bool]) -> Option<String> {
    let nodes = plan.nodes;
    let bulk = |n: usize| !solid[n] && !plan.is_bnode[n];
    let mut seen = HashSet::new();
    for b in &plan.bnodes {
        let x = b.node;
        for i in 0..Q {
            let p = b.pull[i];
            let loc = if p.at == UNKNOWN {
                OPP[i] * nodes + x
            } else {
                let (j, y) = (p.at / nodes, p.at % nodes);
                if solid[y] {
                    return Some(format!("node {x} pulls direction {i} from solid node {y}"));
                }
                let back = match plan.find_bnode(y) {
                    Some(k) => plan.bnodes[k].pull[OPP[j]].at == OPP[i] * nodes + x,
                    None => j == i && step_to(plan, y, i) == Some(x),
                };
                if !back {
                    return Some(format!(
                        "the pull of direction {i} at node {x} from node {y} is not reversible"
                    ));
                }
                p.at
            };
            if !seen.insert(loc) {
                return Some(format!(
                    "two boundary nodes read plane {} of node {}",
                    loc / nodes,
                    loc % nodes
                ));
            }
            if step_to(plan, loc % nodes, loc / nodes).is_some_and(bulk) {
                return Some(format!(
                    "node {x} reads plane {} of node {}, which a bulk node reads",
                    loc / nodes,
                    loc % nodes
                ));
            }
        }
        // a bulk neighbour x + e_i pulls direction i from x: x must pull OPP[i] from it
        for i in 1..Q {
            if let Some(z) = step_to(plan, x, i).filter(|&z| bulk(z)) {
                if b.pull[OPP[i]].at != OPP[i] * nodes + z {
                    return Some(format!(
                        "bulk node {z} pulls from node {x}, which does not pull back"
                    ));
                }
            }
        }
    }
    None
}

/// Storage index of post-collision population `j` of fluid node `y` (lattice index) in
/// the `Streamed` form: where `y` wrote it, i.e. where a step from `Post` reads input
/// `OPP[j]` of `y` (its own plane `j` if that input is set by an open rule).
pub(super) fn streamed_post_at<R: Real>(st: &Stored<R>, j: usize, y: usize) -> usize {
    match st.plan.find_bnode(y) {
        Some(k) => {
            let p = st.bnodes[k].pull[OPP[j]];
            if p.at == UNKNOWN {
                j * st.stride + st.layout.at(y)
            } else {
                p.at
            }
        }
        None => OPP[j] * st.stride + st.layout.neighbour(y, y / st.plan.nx, OPP[j]),
    }
}

impl<R: Real> InPlace<R> {
    /// The tables for the stored view `st` (its boundary nodes in storage indices);
    /// `Err` with the reason when the plan does not allow the in-place step.
    pub(super) fn new(st: &Stored<R>, solid: &[bool]) -> Result<Self, String> {
        let (plan, stride) = (st.plan, st.stride);
        if let Some(why) = unsupported(plan, solid) {
            return Err(why);
        }
        let slots: usize = plan
            .bnodes
            .iter()
            .map(|b| b.open.iter().filter(|o| reads_inner(&o.rule)).count())
            .sum();
        let moments = 3 * slots;
        let (mut gp, mut gs) = (Vec::new(), Vec::new());
        let mut open_slot = Vec::with_capacity(plan.bnodes.len());
        let mut write_post = Vec::with_capacity(plan.bnodes.len());
        let mut from_streamed = Vec::with_capacity(plan.bnodes.len());
        let mut e = 0;
        for (b, bs) in plan.bnodes.iter().zip(st.bnodes) {
            assert!(
                b.open.len() <= 4,
                "more than four open edges at node {}",
                b.node
            );
            let mut slot = [usize::MAX; 4];
            for (oi, (o, os)) in b.open.iter().zip(&bs.open).enumerate() {
                if !reads_inner(&o.rule) {
                    continue;
                }
                slot[oi] = e;
                for k in 0..o.count {
                    let p = o.inner_pull[k];
                    if p.at != UNKNOWN {
                        gp.push((3 * e + k, os.inner_pull[k].at));
                        let (j, y) = (p.at / plan.nodes, p.at % plan.nodes);
                        gs.push((3 * e + k, streamed_post_at(st, j, y)));
                    }
                }
                if matches!(o.rule, Rule::Convective { .. }) {
                    for i in 0..Q {
                        gp.push((moments + i * slots + e, i * stride + os.inner));
                        gs.push((moments + i * slots + e, streamed_post_at(st, i, o.inner)));
                    }
                }
                e += 1;
            }
            open_slot.push(slot);
            let rd: [usize; Q] = std::array::from_fn(|i| {
                let p = bs.pull[i];
                if p.at == UNKNOWN {
                    OPP[i] * stride + bs.node
                } else {
                    p.at
                }
            });
            write_post.push(std::array::from_fn(|o| rd[OPP[o]]));
            let mut f = bs.clone();
            for (i, p) in f.pull.iter_mut().enumerate() {
                if p.at != UNKNOWN {
                    p.at = OPP[i] * stride + bs.node;
                }
            }
            from_streamed.push(f);
        }
        Ok(InPlace {
            write_post,
            from_streamed,
            open_slot,
            slots,
            gather: [gp, gs],
        })
    }

    /// Scratch length: three inner pulls and nine inner moments per slot.
    pub(super) fn scratch_len(&self) -> usize {
        (3 + Q) * self.slots
    }

    /// Whether any open edge reads at its inner node (else no gather is needed).
    pub(super) fn gathers(&self) -> bool {
        self.slots > 0
    }

    /// Copy the inner reads of the state in form `form` from `buf` into `scratch`.
    ///
    /// # Safety
    /// `buf` readable at every gathered index, `scratch` writable for
    /// [`scratch_len`](Self::scratch_len), nothing writing either meanwhile.
    pub(super) unsafe fn gather(&self, form: Form, buf: *const R, scratch: *mut R) {
        let list = match form {
            Form::Post => &self.gather[0],
            Form::Streamed => &self.gather[1],
        };
        for &(e, b) in list {
            *scratch.add(e) = *buf.add(b);
        }
    }
}

/// The reads of one boundary node in an in-place step or of the `Streamed` form:
/// pulls from the buffer, inner reads from the gathered scratch.
pub(super) struct Staged<'a, R> {
    pub(super) buf: *const R,
    pub(super) scratch: *const R,
    pub(super) slots: usize,
    /// The node's open edges' slots ([`InPlace::open_slot`]).
    pub(super) slot: &'a [usize; 4],
}

impl<R: Real> Source<R> for Staged<'_, R> {
    #[inline(always)]
    fn pull(&self, at: usize) -> R {
        // SAFETY: the tables' indices lie in the buffer (checked when built)
        unsafe { *self.buf.add(at) }
    }
    #[inline(always)]
    fn inner_pull(&self, oi: usize, k: usize, _: usize) -> R {
        unsafe { *self.scratch.add(3 * self.slot[oi] + k) }
    }
    #[inline(always)]
    fn inner_post(&self, oi: usize, i: usize, _: usize) -> R {
        unsafe {
            *self
                .scratch
                .add(3 * self.slots + i * self.slots + self.slot[oi])
        }
    }
}

/// What an in-place step's chunks share: the one population buffer, the conv_prev
/// buffers, the stride and the BGK constants, the in-place span kernels, the tables
/// and the scratch of the gathered inner reads.
pub(super) struct InPlaceStep<'a, R> {
    pub(super) buf: SendPtr<R>,
    pub(super) conv: ChunkConv<'a, R>,
    pub(super) kernels: ByForce<InPlaceFn<R>>,
    pub(super) tables: &'a InPlace<R>,
    pub(super) scratch: SendPtr<R>,
    /// The plan's boundary nodes in the backend's storage.
    pub(super) stored_bnodes: &'a [BNode<R>],
}

impl<R: Real> InPlaceStep<'_, R> {
    /// One chunk of a step from form `form` (conv_prev `from`), under the marker force
    /// of `v`.
    ///
    /// # Safety
    /// Every node of the step reads and writes only its own nine locations of the
    /// buffer (checked when the tables were built), the scratch is only written
    /// between steps, no other chunk of the step writes the chunk's conv slots; the
    /// step starts only once the previous one is done.
    #[inline]
    pub(super) unsafe fn chunk(&self, from: usize, form: Form, part: &Chunk<R>, v: &FieldView<R>) {
        let (force, rows, has_field) = (v.force, v.rows, v.forcing.field.is_some());
        let (t, stride, cp) = (self.tables, self.conv.stride, self.conv.cp);
        let (csrc, cdst) = (self.conv.read(from), self.conv.write(from));
        let buf = self.buf.0;
        for run in &part.runs {
            let rd: [usize; Q] = match form {
                Form::Post => std::array::from_fn(|i| (i * stride).wrapping_sub(run.off[i])),
                Form::Streamed => std::array::from_fn(|i| OPP[i] * stride),
            };
            for (span, field) in run.pieces(has_field.then_some(rows)) {
                let a = InPlaceSpan {
                    buf,
                    buf_len: Q * stride,
                    start: span.start,
                    len: span.len,
                    rd,
                    cp,
                    force,
                };
                (self.kernels.pick(field))(&a)
            }
        }
        let source = |g: usize| Staged {
            buf: buf as *const R,
            scratch: self.scratch.0 as *const R,
            slots: t.slots,
            slot: &t.open_slot[g],
        };
        let bnodes = self.stored_bnodes;
        match form {
            Form::Post => boundary_nodes(
                part,
                |g| (&bnodes[g], source(g)),
                |g, i| buf.add(t.write_post[g][i]),
                csrc,
                cdst,
                cp,
                &v.forcing,
            ),
            Form::Streamed => boundary_nodes(
                part,
                |g| (&t.from_streamed[g], source(g)),
                |g, i| buf.add(i * stride + bnodes[g].node),
                csrc,
                cdst,
                cp,
                &v.forcing,
            ),
        }
    }
}

/// The boundary nodes of `part` in an in-place step: plan index `g` read through
/// `node(g)`, output `i` written to `write(g, i)`.
///
/// # Safety
/// As [`boundary::boundary_batches`].
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn boundary_nodes<'a, R: Real + 'a>(
    part: &Chunk<R>,
    node: impl Fn(usize) -> (&'a BNode<R>, Staged<'a, R>),
    write: impl Fn(usize, usize) -> *mut R,
    csrc: &[R],
    cdst: *mut R,
    cp: &Collision<R>,
    forcing: &Forcing<R>,
) {
    boundary::boundary_batches(
        part.index.len(),
        |k| node(part.index[k]),
        |k, i| write(part.index[k], i),
        csrc,
        cdst,
        cp,
        None,
        forcing,
    )
}

#[cfg(test)]
#[path = "in_place_tests.rs"]
mod tests;
