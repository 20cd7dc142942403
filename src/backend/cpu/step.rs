//! `step`: one hand-over of `n` steps to the pool ([`CpuBackend::step_with`]): the
//! chunks of each step by ticket to the threads, each stepped two-buffer
//! ([`super::two_buffers`]) or in place ([`super::in_place`]), with an optional side
//! job on one thread and, for the overlapped coupled step ([`super::overlap`]), a gate.

use super::cell::Collision;
use super::chunks::Extent;
use super::common::Forcing;
use super::in_place::InPlaceStep;
use super::reading::Reading;
use super::two_buffers::TwoBuffers;
use super::{pool, CpuBackend, CpuReal, PanicFlag, SendPtr};
use crate::domain::Domain;
use crate::lattice::{Real, Q};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, AtomicUsize, Ordering::*};
use std::time::Instant;

/// [`Gate::state`] before the gated chunks may run.
pub(super) const WAIT: u8 = 0;
/// [`Gate::state`]: the gated chunks' marker force is in place, they may run.
pub(super) const GO: u8 = 1;
/// [`Gate::state`]: the step is called off (the threads stop taking chunks).
pub(super) const STOP: u8 = 2;

/// The marker force the chunks of a step read: the field (empty: none), each row's
/// extent of non-zero force in it, and the boundary pass's view of it.
#[derive(Clone, Copy)]
pub(super) struct FieldView<'a, R> {
    pub(super) force: &'a [R],
    pub(super) rows: &'a [Extent],
    pub(super) forcing: Forcing<'a, R>,
}

/// What the chunks of a step share, whatever the stepper: conv_prev double-buffered
/// (`len` each: read one, write the other), the plane stride of the populations and
/// the BGK constants.
#[derive(Clone, Copy)]
pub(super) struct ChunkConv<'a, R> {
    pub(super) convs: [SendPtr<R>; 2],
    pub(super) len: usize,
    pub(super) stride: usize,
    pub(super) cp: &'a Collision<R>,
}

impl<'a, R> ChunkConv<'a, R> {
    /// The conv_prev a step from buffer `from` reads.
    ///
    /// # Safety
    /// Nobody writes it during the step.
    #[inline(always)]
    pub(super) unsafe fn read(&self, from: usize) -> &'a [R] {
        std::slice::from_raw_parts(self.convs[from].0, self.len)
    }
    /// The conv_prev a step from buffer `from` writes.
    #[inline(always)]
    pub(super) fn write(&self, from: usize) -> *mut R {
        self.convs[1 - from].0
    }
}

/// A stepper's span kernel without (`base`) and with (`field`) the marker force.
#[derive(Clone, Copy)]
pub(super) struct ByForce<F> {
    pub(super) base: F,
    pub(super) field: F,
}

impl<F: Copy> ByForce<F> {
    /// The kernel of a span inside (`field`) or outside its row's force extent.
    #[inline(always)]
    pub(super) fn pick(&self, field: bool) -> F {
        if field {
            self.field
        } else {
            self.base
        }
    }
}

/// A gated chunk's view of the marker force, once the gate says [`GO`].
fn gated_view<'a, R: Real>(g: &Gate<'a, R>, body: [R; 2]) -> FieldView<'a, R> {
    // SAFETY: the side job wrote the field before its Release of GO, which the caller
    // Acquired; nobody writes it during the rest of the step
    let f = unsafe { std::slice::from_raw_parts(g.field.0 as *const R, g.field_len) };
    FieldView {
        force: f,
        rows: g.rows,
        forcing: Forcing {
            body,
            field: Some(f),
        },
    }
}

/// What a side job is given: the domain, and the fluid's state as the step found it,
/// for reading at nodes that no chunk steps until the job is done (the gated ones).
pub(super) struct SideView<'a, R> {
    pub(super) domain: &'a Domain,
    pub(super) reading: Reading<'a, R>,
}

/// A side job: run once on one thread of a step's hand-over.
pub(super) type SideJob<'a, R> = dyn Fn(&SideView<R>) + Sync + 'a;

/// What an overlapped step ([`super::overlap`]) adds to a one-step hand-over: the
/// chunks go in `order`, whose first `free` touch neither the marker force nor the
/// nodes the side job reads; the others wait until `state` is [`GO`] and then read
/// the marker force `field` (`field_len` values, written by the side job before it
/// sets [`GO`]) with per-row extents `rows`; at [`STOP`] the threads stop taking
/// chunks.
pub(super) struct Gate<'a, R> {
    /// The in-place scratch of the open rules' inner reads for the side job's
    /// [`SideView::reading`] ([`CpuBackend::gathered`]; empty if it reads no open edge).
    pub(super) scratch: &'a [R],
    pub(super) order: &'a [usize],
    pub(super) free: usize,
    pub(super) state: &'a AtomicU8,
    pub(super) field: SendPtr<R>,
    pub(super) field_len: usize,
    pub(super) rows: &'a [Extent],
}

impl<R: CpuReal> CpuBackend<R> {
    /// `step(n)`, with `side` (if any) run once on one thread of the pool while the
    /// others start the fluid step; that thread then joins the step's work (chunks go
    /// by ticket, so the split adapts). Same bits as `side(view); step(n)`: the side job
    /// must not touch the backend's state but through the gate. With a `gate` (one
    /// step only, with a side job), the chunks go in its order and the gated ones wait
    /// for it; returns false if the gate called the step off (then nothing is counted
    /// as stepped, though the free chunks may have been).
    pub(super) fn step_with(
        &mut self,
        n: u64,
        side: Option<&SideJob<R>>,
        gate: Option<&Gate<R>>,
    ) -> bool {
        if n == 0 {
            if let Some(f) = side {
                let scratch = gate.map_or(&[][..], |g| g.scratch);
                let t = Instant::now();
                f(&SideView {
                    domain: &self.domain,
                    reading: self.reading(scratch),
                });
                self.side_time += t.elapsed();
            }
            return true;
        }
        assert!(
            gate.is_none() || (n == 1 && side.is_some()),
            "a gated hand-over is one step with a side job"
        );
        self.fields_cache = None;
        let stride = self.stride;
        let bufs = [
            SendPtr(self.buf[0].as_mut_slice().as_mut_ptr()),
            SendPtr(self.buf[1].as_mut_slice().as_mut_ptr()),
        ];
        let nt = self.nt;
        let convs = [
            SendPtr(self.conv[0].as_mut_ptr()),
            SendPtr(self.conv[1].as_mut_ptr()),
        ];
        let conv_len = self.conv[0].len();
        let base_view = FieldView {
            force: self.force.as_deref().unwrap_or(&[]),
            rows: &self.force_rows,
            forcing: Forcing {
                body: self.cp.body,
                field: self.force.as_deref(),
            },
        };
        let body = self.cp.body;
        let parts = if side.is_some() {
            &self.side_parts
        } else {
            &self.parts
        };
        let cp = &self.cp;
        let (kb, kf) = (self.kern_base, self.kern_field);
        let trt = self.trt.as_ref();
        let cur = self.cur;
        // Work is handed out in row-band chunks by ticket (a counter over all steps:
        // ticket t is chunk t % C of step t / C), and a step is over when C chunks are
        // done. A thread that gets descheduled then holds up at most one chunk instead
        // of half the lattice, which matters on a machine shared with other work.
        let c = parts.len();
        let next = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        // steps over (and the next one's gather done)
        let ready = AtomicUsize::new(0);
        let conv = ChunkConv {
            convs,
            len: conv_len,
            stride,
            cp,
        };
        let two = TwoBuffers {
            bufs,
            conv,
            kernels: ByForce {
                base: kb,
                field: kf,
            },
            trt,
            nt,
        };
        let scratch = SendPtr(self.scratch.as_mut_ptr());
        let one = self.inplace.as_ref().map(|tables| InPlaceStep {
            buf: bufs[0],
            conv,
            kernels: ByForce {
                base: self.ip_base,
                field: self.ip_field,
            },
            tables,
            scratch,
            stored_bnodes: &self.stored_bnodes,
        });
        let ip = self.inplace.as_ref();
        // a reference, so that the closures below capture the `Sync` wrapper
        let scratch = &scratch;
        let form0 = self.form;
        let form_of = |s: usize| {
            if s.is_multiple_of(2) {
                form0
            } else {
                form0.next()
            }
        };
        let gathering = ip.is_some_and(|t| t.gathers());
        let gather = |s: usize| {
            if let (Some(t), true) = (ip, gathering) {
                // SAFETY: called with no step running (before the first, or by the
                // thread that finished a step's last chunk before releasing the next)
                unsafe { t.gather(form_of(s), bufs[0].0 as *const R, scratch.0) }
            }
        };
        // a panicking thread raises `poison` so that the others stop waiting for it
        // (the pool then re-raises the panic on the caller)
        let poison = AtomicBool::new(false);
        // the side job goes to the last thread (a worker, often the last to wake up);
        // the others take the step's first chunks meanwhile
        let side_id = self.pool.threads() - 1;
        // The first step's gather is done by thread 0 inside the hand-over, so that a
        // side job on another thread runs beside it (the job reads no scratch: its
        // reading has one of its own, `Gate::scratch`); no chunk starts before it.
        let gathered = AtomicBool::new(!gathering);
        // SAFETY: the side job reads the buffer only at nodes of the gated chunks, which
        // nobody writes until it is done (ungated: it does not read it)
        let reading = Reading {
            src: unsafe { std::slice::from_raw_parts(bufs[self.pop()].0, Q * stride) },
            ..self.reading(gate.map_or(&[][..], |g| g.scratch))
        };
        let view = SideView {
            domain: &self.domain,
            reading,
        };
        let side_ns = AtomicU64::new(0);
        let job = |t: usize| {
            let _flag = PanicFlag(&poison);
            if t == side_id {
                if let Some(f) = side {
                    let t0 = Instant::now();
                    f(&view);
                    side_ns.store(t0.elapsed().as_nanos() as u64, Relaxed);
                }
            }
            if t == 0 && gathering {
                gather(0);
                gathered.store(true, Release);
            }
            let mut w = pool::Backoff::new();
            while !gathered.load(Acquire) {
                if poison.load(Relaxed) {
                    return;
                }
                w.snooze();
            }
            let mut ticket = next.fetch_add(1, Relaxed);
            for s in 0..n as usize {
                let (lo, hi) = (s * c, (s + 1) * c);
                let from = (cur + s) & 1;
                while ticket < hi {
                    let k = ticket - lo;
                    let (part, view) = match gate {
                        None => (&parts[k], base_view),
                        Some(g) if g.state.load(Relaxed) == STOP => return,
                        Some(g) if k < g.free => (&parts[g.order[k]], base_view),
                        Some(g) => {
                            let mut w = pool::Backoff::new();
                            loop {
                                match g.state.load(Acquire) {
                                    GO => break,
                                    STOP => return,
                                    _ if poison.load(Relaxed) => return,
                                    _ => w.snooze(),
                                }
                            }
                            (&parts[g.order[k]], gated_view(g, body))
                        }
                    };
                    // SAFETY: see `TwoBuffers::chunk` and `InPlaceStep::chunk`: a step's
                    // chunks are disjoint row bands, steps ordered by `done`/`ready`
                    unsafe {
                        match &one {
                            Some(one) => one.chunk(from, form_of(s), part, &view),
                            None => two.chunk(from, part, &view),
                        }
                    }
                    // the thread that finishes a step's last chunk gathers for the next
                    // one, then lets everyone go on (`done` carries the others' writes
                    // to it, `ready` its own to them)
                    if done.fetch_add(1, AcqRel) + 1 == hi {
                        if s + 1 < n as usize {
                            gather(s + 1);
                        }
                        ready.store(s + 1, Release);
                    }
                    // take a ticket of this step only: holding one of the next step
                    // while descheduled would stall everyone
                    ticket = if next.load(Relaxed) < hi {
                        next.fetch_add(1, Relaxed)
                    } else {
                        usize::MAX
                    };
                }
                let mut w = pool::Backoff::new();
                while ready.load(Acquire) < s + 1 {
                    if poison.load(Relaxed) || gate.is_some_and(|g| g.state.load(Relaxed) == STOP) {
                        return;
                    }
                    w.snooze();
                }
                if ticket == usize::MAX {
                    ticket = next.fetch_add(1, Relaxed);
                }
            }
        };
        self.pool.run(&job);
        self.side_time += std::time::Duration::from_nanos(side_ns.into_inner());
        if gate.is_some_and(|g| g.state.load(Relaxed) == STOP) {
            return false;
        }
        self.cur = (self.cur + n as usize) & 1;
        if self.inplace.is_some() && n % 2 == 1 {
            self.form = self.form.next();
        }
        self.steps += n;
        true
    }
}
