//! The CPU backend: the reference implementation of docs/KERNELS.md, generic over f32
//! and f64 ([`CpuReal`]), multithreaded over a persistent pool (`pool`), over the
//! neutral [`crate::backend::plan::Plan`] (the nodes classified once, shared with the
//! GPU backend).
//!
//! One file per shader of `shaders/`, of the same name: `cell` (the per-node
//! operators: collision constants, BGK over scalars or SIMD lanes, TRT),
//! `common` (the instruction set, the precision, the forcing modes), `stream`
//! (the pull of a boundary node), `open_edges` (the open rules), `boundary`
//! (every node outside the bulk), `stream_collide` (the fused bulk pull + collision
//! over row spans, with its TRT twin `stream_collide_trt.rs` and its in-place form
//! `stream_collide_in_place.rs`), `fields`, `interpolate`, `spread`, `health.rs`
//! and `markers.rs` (the backend's side of the health check and of the marker force
//! field). The steppers: `two_buffers.rs` (read one buffer, write the other),
//! `in_place` (one buffer), `overlap.rs` (the overlapped coupled step), each a
//! chunk's work in the hand-over of `step.rs`. Storage: `layout` (where a node's
//! populations live), `buffers.rs`, `chunks.rs` (the row bands); `simd.rs` the vector
//! types (`capflow bench` measures MLUPs).
//!
//! Entry points: [`CpuBackend::new`]`(&domain, threads)`, the [`Backend`] (threads 0 =
//! all cores). The kernels are pure functions over slices, one step, crate-
//! internal: [`stream_collide::stream_collide`]`(&plan, src, dst, &cp, force)` (the
//! bulk), [`boundary::boundary`]`(&plan, src, dst, conv_src, conv_dst, &cp, force)` and
//! the per-node [`stream::stream_node`] (everything else), `fields::fields`,
//! `interpolate::interpolate`, [`spread::spread`], [`cell::collide_cell`] (the
//! per-node collision), over a [`Plan::new`]`(&domain)`; the integration tests reach
//! them through `backend::testing`, with a whole reference step.
//!
//! As docs/KERNELS.md states them: the inner neighbour of an open-edge node `x` is
//! `x + n`, n the inward normal, and the convective speed is the *outflow* speed
//! `U = clamp(-u(x + n) . n, 0, 1)` at it.
//!
//! Choices where docs/KERNELS.md is open or loose (the GPU twin must match):
//! - `conv_prev` (`State::extra`) layout: see [`crate::backend::plan`]; a slot another open edge owns
//!   keeps its initial value;
//! - at a corner of two open edges the edges act in the order left, right, bottom,
//!   top; Zou-He reads not-yet-set unknowns of a later edge as 0 (f = w);
//! - an open-edge node whose inner neighbour is solid uses `src_i(x)` for the inner
//!   pull;
//! - buffers inside the backend keep each row from its first to its last fluid node,
//!   rows back to back (`layout`; the marker force field in the same order), planes
//!   padded to 64-byte boundaries; [`Backend::save_state`] and the pure kernels with
//!   `Plan::new` use the canonical `g[i * nodes + n]`;
//! - two-buffer steps (TRT, `CAPFLOW_INPLACE=0`) write with streaming stores when both
//!   buffers exceed [`NT_THRESHOLD_BYTES`]: below it they lose (at 1500 x 500, 54 MB
//!   in f32 and 108 MB in f64, plain stores ran 1.2-1.4x faster on a quiet machine);
//!   `CAPFLOW_NT=0|1` overrides;
//!   `CAPFLOW_ISA=generic|avx2|avx512` caps the instruction set (README, "Environment
//!   variables").
//!
//! A step is one hand-over to the pool: each thread owns a band of rows and runs its
//! bulk spans and its boundary nodes (both only read the source buffer and write their
//! own nodes of the destination), then the buffers swap. With BGK the step runs in
//! place on one buffer instead (`in_place`: every node reads and writes only its own
//! nine locations; same bits, half the memory, no read-for-ownership);
//! `CAPFLOW_INPLACE=0` keeps two buffers. `step(n)` runs all n steps in
//! one hand-over with a spinning barrier between them. A coupled step
//! ([`Beside::ReadAfter`]) hands the membrane's side job (the next step's
//! stencils and internal forces) to the last thread inside the same hand-over; the
//! others start the step, in finer row bands, and that thread joins when done.

pub(crate) mod boundary;
mod buffers;
pub(crate) mod cell;
mod chunks;
pub(crate) mod common;
pub(crate) mod fields;
mod health;
pub(crate) mod in_place;
pub(crate) mod interpolate;
pub(crate) mod layout;
mod markers;
pub(crate) mod open_edges;
mod overlap;
pub(crate) mod pool;
mod probes;
mod reading;
#[cfg(target_arch = "x86_64")]
mod simd;
pub(crate) mod spread;
mod step;
pub(crate) mod stream;
pub(crate) mod stream_collide;
mod stream_collide_in_place;
pub(crate) mod stream_collide_trt;
mod two_buffers;

// (children name it `super::plan`)
use crate::backend::beside::SideStencils;
use crate::backend::plan;
use crate::backend::{Backend, BackendInfo, Beside, Besides, Done, Host, Serial, State};
use crate::domain::{Domain, Fields};
use crate::ib::{Probe, Stencils};
use crate::lattice::Q;
pub use buffers::NT_THRESHOLD_BYTES;
use buffers::{padded_stride, scatter, want_nontemporal, AlignedBuf, BUFFER_SKEW};
use cell::{Collision, Trt};
use chunks::{chunks_of, Chunk, Extent, SIDE_CHUNKS_PER_THREAD};
pub use common::{CpuReal, Isa, Storage};
use common::{Forcing, MODE_FIELD, MODE_NONE};
use fields::{Stored, View};
pub use in_place::Form;
use in_place::InPlace;
pub use layout::Layout;
use plan::{BNode, Plan};
use std::sync::atomic::{AtomicBool, Ordering::*};
use stream_collide::{span_fn, SpanFn};
use stream_collide_in_place::{in_place_fn, InPlaceFn};
use stream_collide_trt::{trt_span_fn, TrtFn};

/// The TRT collision of a backend: constants and span kernels without / with the
/// per-node force field.
struct TrtKernels<R> {
    t: Trt<R>,
    base: TrtFn<R>,
    field: TrtFn<R>,
}

/// Sets its flag when dropped during a panic.
struct PanicFlag<'a>(&'a AtomicBool);

impl Drop for PanicFlag<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Relaxed);
        }
    }
}

/// Raw pointer that may cross threads; the step's ownership rules make it sound.
#[derive(Clone, Copy)]
struct SendPtr<T>(*mut T);
unsafe impl<T> Send for SendPtr<T> {}
unsafe impl<T> Sync for SendPtr<T> {}

/// The multithreaded CPU fluid solver.
pub struct CpuBackend<R: CpuReal> {
    domain: Domain,
    /// Node classification (lattice indices, canonical stride).
    plan: Plan<R>,
    /// Where each node's populations are kept ([`layout`]).
    layout: Layout,
    /// `plan.bnodes` remapped to the storage of `layout`.
    stored_bnodes: Vec<BNode<R>>,
    /// Plane stride of the buffers: stored nodes rounded up ([`padded_stride`]).
    stride: usize,
    parts: Vec<Chunk<R>>,
    /// Finer row bands for a step with a side job ([`CpuBackend::step_with`]): the
    /// thread that comes back from it late then finds chunks small enough to even
    /// out the split.
    side_parts: Vec<Chunk<R>>,
    cp: Collision<R>,
    isa: Isa,
    /// Span kernels without / with the per-node force field.
    kern_base: SpanFn<R>,
    kern_field: SpanFn<R>,
    /// TRT constants and span kernels (base, field) when the domain asks for TRT.
    trt: Option<TrtKernels<R>>,
    /// Population buffers `g[i * stride + s(n)]` (`s`: the layout); `cur` holds the
    /// state (in-place: `buf[0]` alone, the other empty, the state in form `form`).
    buf: [AlignedBuf<R>; 2],
    /// The in-place step's tables, when the plan allows it ([`in_place`]).
    inplace: Option<InPlace<R>>,
    /// What the in-place buffer holds.
    form: Form,
    /// In-place span kernels without / with the per-node force field.
    ip_base: InPlaceFn<R>,
    ip_field: InPlaceFn<R>,
    /// The open rules' inner reads gathered before each in-place step.
    scratch: Vec<R>,
    /// Streaming stores in the bulk.
    nt: bool,
    /// conv_prev, double-buffered like the populations (read one, write the other).
    conv: [Vec<R>; 2],
    cur: usize,
    /// Marker force field `force[2 s(n) + c]` (storage order), allocated on the first
    /// spread.
    force: Option<Vec<R>>,
    /// Per row, the extent of its non-zero marker force (the nodes the field kernel
    /// steps).
    force_rows: Vec<Extent>,
    /// The slots the last spread into `force` touched (the next one clears them).
    prev_spread: spread::Slots,
    /// The second marker force field of the overlapped step, which spreads the new
    /// force there while the step's free row bands read `force` ([`overlap`]).
    spare_force: Option<overlap::SpareField<R>>,
    /// Scratch of the deduplicating interpolation.
    node_map: interpolate::NodeMap,
    /// The numbering of the stencils the last overlapped step's side job built, valid
    /// with `node_map`'s entry slots as long as nothing else numbered since.
    read_prep: Option<overlap::ReadPrep>,
    /// The storage slots and row extents of the next overlapped step's spread
    /// stencils, worked out by the last side job that built them.
    spread_prep: Option<overlap::SpreadPrep>,
    pool: pool::Pool,
    steps: u64,
    /// Wall time spent in side jobs so far ([`Besides::side_time`] takes the
    /// difference).
    side_time: std::time::Duration,
    /// The fields `health` computed, kept for the `fields` call that follows it in
    /// the driver (same step, no state change since): one pass instead of two.
    fields_cache: Option<(u64, Fields)>,
}

impl<R: CpuReal> CpuBackend<R> {
    /// Build the backend for `domain` on `threads` threads (0: one per core), at the
    /// domain's initial state (equilibrium of `init_drho` / `init_u`, else rest).
    pub fn new(domain: &Domain, threads: usize) -> Self {
        Self::with_layout(domain, threads, Layout::from_env(domain))
    }

    /// [`CpuBackend::new`] with populations stored in `layout` (a [`Layout`] of
    /// `domain`: compact or whole rows; the results are the same bits).
    pub fn with_layout(domain: &Domain, threads: usize, layout: Layout) -> Self {
        let storage = match std::env::var("CAPFLOW_INPLACE").as_deref() {
            Ok("0") => Storage::TwoBuffers,
            _ => Storage::InPlace,
        };
        Self::with_storage(domain, threads, layout, storage)
    }

    /// [`CpuBackend::with_layout`], stepping in place on one buffer with
    /// [`Storage::InPlace`] where the plan allows it (`in_place`; BGK only), else on
    /// two (the results are the same bits). `CAPFLOW_INPLACE=0` makes
    /// [`CpuBackend::new`] take two buffers.
    pub fn with_storage(domain: &Domain, threads: usize, layout: Layout, storage: Storage) -> Self {
        let in_place = storage == Storage::InPlace;
        let nodes = domain.nx * domain.ny;
        let plan = Plan::<R>::new(domain);
        let stride = padded_stride(layout.nodes(), std::mem::size_of::<R>());
        let stored_bnodes: Vec<BNode<R>> = plan
            .bnodes
            .iter()
            .map(|b| layout.remap(b, nodes, stride))
            .collect();
        let st = Stored {
            plan: &plan,
            layout: &layout,
            bnodes: &stored_bnodes,
            stride,
            view: View::Post,
        };
        let pool = pool::Pool::new(threads);
        // several chunks per thread so that a late thread delays only a small one
        let chunks = if pool.threads() == 1 {
            1
        } else {
            (4 * pool.threads()).min(plan.ny)
        };
        let parts = chunks_of(&st, chunks);
        let side_parts = if pool.threads() == 1 {
            chunks_of(&st, 1)
        } else {
            chunks_of(&st, (SIDE_CHUNKS_PER_THREAD * pool.threads()).min(plan.ny))
        };
        let cp = Collision::<R>::new(domain.tau, domain.body_force);
        let isa = Isa::detect();
        // The second buffer starts BUFFER_SKEW bytes later modulo 4 KiB, so that a
        // load from one and the store to the same node of the other never alias in
        // the low 12 address bits (4K aliasing stalls the pull loop).
        let skew = BUFFER_SKEW;
        let trt_wanted = domain.collision.kind == crate::lattice::CollisionKind::Trt;
        let inplace = (in_place && !trt_wanted)
            .then(|| InPlace::new(&st, &domain.solid).ok())
            .flatten();
        let second = if inplace.is_some() { 0 } else { Q * stride };
        let mut buf = [
            AlignedBuf::zeros(Q * stride, 0),
            AlignedBuf::zeros(second, skew),
        ];
        let mut canon = vec![R::from_f64(0.0); Q * nodes];
        plan.fill_initial(domain, &mut canon);
        let conv = plan.conv_of(&canon);
        scatter(&layout, stride, &canon, buf[0].as_mut_slice());
        drop(canon);
        if inplace.is_none() {
            let copy = buf[0].as_slice().to_vec();
            buf[1].as_mut_slice().copy_from_slice(&copy);
        }
        let nt = want_nontemporal(2 * Q * stride * std::mem::size_of::<R>());
        let scratch = vec![R::from_f64(0.0); inplace.as_ref().map_or(0, |t| t.scratch_len())];
        let trt = trt_wanted.then(|| {
            let t = Trt::<R>::new(domain.tau, domain.collision.magic, domain.body_force);
            TrtKernels {
                base: trt_span_fn::<R>(isa, t.base_mode()),
                field: trt_span_fn::<R>(isa, MODE_FIELD),
                t,
            }
        });
        CpuBackend {
            trt,
            kern_base: span_fn::<R>(isa, cp.base_mode()),
            kern_field: span_fn::<R>(isa, MODE_FIELD),
            ip_base: in_place_fn::<R>(isa, cp.base_mode()),
            ip_field: in_place_fn::<R>(isa, MODE_FIELD),
            inplace,
            form: Form::Post,
            scratch,
            domain: domain.clone(),
            layout,
            stored_bnodes,
            stride,
            parts,
            side_parts,
            cp,
            isa,
            buf,
            nt,
            conv: [conv.clone(), conv],
            cur: 0,
            force: None,
            force_rows: vec![Extent::NONE; domain.ny],
            prev_spread: spread::Slots::default(),
            spare_force: None,
            node_map: Default::default(),
            read_prep: None,
            spread_prep: None,
            plan,
            pool,
            steps: 0,
            side_time: std::time::Duration::ZERO,
            fields_cache: None,
        }
    }

    /// The node classification in use.
    pub fn plan(&self) -> &Plan<R> {
        &self.plan
    }

    /// Instruction set of the bulk kernel.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The population buffer as stored: the backend's storage order
    /// (`g[i * stride + s(n)]`, see `layout`), shifted populations, post-collision
    /// ones unless the in-place step left its streamed form ([`CpuBackend::form`]);
    /// `save_state` gives the post-collision `i * nodes + n`.
    pub fn populations(&self) -> &[R] {
        self.buf[self.pop()].as_slice()
    }

    /// How the populations are stored: in place on one buffer (`in_place`) or two.
    pub fn storage(&self) -> Storage {
        match self.inplace {
            Some(_) => Storage::InPlace,
            None => Storage::TwoBuffers,
        }
    }

    /// What the buffer holds now ([`Form::Post`] whenever the step is two-buffer).
    pub fn form(&self) -> Form {
        self.form
    }

    /// The buffer holding the state.
    fn pop(&self) -> usize {
        if self.inplace.is_some() {
            0
        } else {
            self.cur
        }
    }

    /// The in-place scratch gathered from the current state for reading the streamed
    /// form, if `needed` (else, or in the post-collision form, empty: nothing reads it).
    fn gathered(&self, needed: bool) -> Vec<R> {
        if !needed || self.form == Form::Post {
            return Vec::new();
        }
        let mut s = vec![R::from_f64(0.0); self.scratch.len()];
        if let Some(t) = &self.inplace {
            // SAFETY: the tables' indices lie in the buffer and the scratch
            unsafe { t.gather(self.form, self.buf[0].as_slice().as_ptr(), s.as_mut_ptr()) };
        }
        s
    }

    /// [`CpuBackend::stored`] reading the state as it is held, `scratch` from
    /// [`CpuBackend::gathered`].
    fn reader<'a>(&'a self, scratch: &'a [R]) -> Stored<'a, R> {
        let mut st = self.stored();
        if let (Some(t), Form::Streamed) = (&self.inplace, self.form) {
            st.view = View::Streamed {
                bnodes: &t.from_streamed,
                open_slot: &t.open_slot,
                scratch,
                slots: t.slots,
            };
        }
        st
    }

    /// Split the work of a step into `chunks` row bands handed out to the threads on
    /// demand (default: 4 per thread; 1 thread: one).
    pub fn set_chunks(&mut self, chunks: usize) {
        self.parts = chunks_of(&self.stored(), chunks.clamp(1, self.plan.ny));
    }

    /// The plan, layout and stored boundary nodes together.
    fn stored(&self) -> Stored<'_, R> {
        Stored {
            plan: &self.plan,
            layout: &self.layout,
            bnodes: &self.stored_bnodes,
            stride: self.stride,
            view: View::Post,
        }
    }

    /// Number of work chunks per step.
    pub fn chunks(&self) -> usize {
        self.parts.len()
    }

    /// Whether the bulk writes with streaming stores (never in place).
    pub fn nontemporal(&self) -> bool {
        self.nt && self.inplace.is_none()
    }

    /// Force streaming stores on or off (default: on for lattices far beyond cache).
    pub fn set_nontemporal(&mut self, on: bool) {
        self.nt = on;
    }

    /// Current conv_prev (`State::extra` layout, see [`crate::backend::plan`]).
    pub fn conv_prev(&self) -> &[R] {
        &self.conv[self.cur]
    }

    /// The marker force field (storage order, `force[2 s(n) + c]`), if any spread
    /// happened.
    pub fn force_field(&self) -> Option<&[R]> {
        self.force.as_deref()
    }

    /// Whether the next step runs a forcing kernel anywhere (false: every node takes
    /// the `MODE_NONE` span, Guo term and force reads skipped). The bulk kernel is
    /// chosen from the same base mode at construction.
    pub fn step_uses_force(&self) -> bool {
        let base = match &self.trt {
            Some(t) => t.t.base_mode(),
            None => self.cp.base_mode(),
        };
        base != MODE_NONE || self.force.is_some()
    }

    /// The state as it is held, for reading at nodes (`scratch` from
    /// [`CpuBackend::gathered`]).
    fn reading<'a>(&'a self, scratch: &'a [R]) -> reading::Reading<'a, R> {
        reading::Reading {
            st: self.reader(scratch),
            solid: &self.domain.solid,
            src: self.buf[self.pop()].as_slice(),
            conv: &self.conv[self.cur],
            forcing: self.forcing(),
            tau: self.domain.tau,
            isa: self.isa,
        }
    }

    /// Interpolate at `stencils` whose distinct nodes `nodes` and entry slots `map`
    /// [`interpolate::distinct_nodes`] gave, on every thread ([`reading::Reading`]).
    fn interpolate_nodes(
        &self,
        stencils: &Stencils,
        nodes: &[u32],
        map: &mut interpolate::NodeMap,
    ) -> Vec<Probe> {
        // only open edges that read at their inner node read the scratch
        let scratch = self.gathered(reading::reads_open(&self.plan, nodes));
        self.reading(&scratch).interpolate(
            stencils,
            nodes,
            map,
            Some(&self.pool),
            crate::ib::Reads::All,
        )
    }

    fn forcing(&self) -> Forcing<'_, R> {
        Forcing {
            body: self.cp.body,
            field: self.force.as_deref(),
        }
    }
}

impl<R: CpuReal> Backend for CpuBackend<R> {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "cpu".into(),
            precision: R::NAME.into(),
            device: format!(
                "{} threads, {:?}{}",
                self.pool.threads(),
                self.isa,
                if self.inplace.is_some() {
                    ", in place"
                } else if self.nt {
                    ", streaming stores"
                } else {
                    ""
                }
            ),
        }
    }

    fn domain(&self) -> &Domain {
        &self.domain
    }

    fn step(&mut self, n: u64) {
        self.step_with(n, None, None);
    }

    fn steps_done(&self) -> u64 {
        self.steps
    }

    fn fields(&mut self) -> Fields {
        if let Some((s, f)) = self.fields_cache.take() {
            if s == self.steps {
                return f;
            }
        }
        let scratch = self.gathered(true);
        fields::fields_stored(
            &self.reader(&scratch),
            self.buf[self.pop()].as_slice(),
            &self.conv[self.cur],
            &self.forcing(),
        )
    }

    fn health(&mut self, rho_band: f64, max_mach: f64) -> Option<crate::domain::health::Breach> {
        self.check_health(rho_band, max_mach)
    }

    fn save_state(&mut self) -> State {
        State {
            step: self.steps,
            g: {
                let (nodes, stride, lay) = (self.plan.nodes, self.stride, &self.layout);
                let b = self.buf[self.pop()].as_slice();
                let zero = R::from_f64(0.0);
                let (st, solid) = (self.stored(), &self.domain.solid);
                let streamed = self.form == Form::Streamed;
                (0..Q)
                    .flat_map(|i| {
                        (0..nodes).map(move |n| {
                            // a node without storage is solid: zero, as a stored solid
                            if !lay.stored(n) {
                                zero
                            } else if !streamed {
                                b[i * stride + lay.at(n)]
                            } else if solid[n] {
                                zero
                            } else {
                                b[in_place::streamed_post_at(&st, i, n)]
                            }
                            .to_f64()
                        })
                    })
                    .collect()
            },
            extra: self.conv[self.cur].iter().map(|v| v.to_f64()).collect(),
        }
    }

    fn load_state(&mut self, state: &State) {
        self.fields_cache = None;
        let nodes = self.plan.nodes;
        assert_eq!(
            state.g.len(),
            Q * nodes,
            "state has {} populations, lattice needs {}",
            state.g.len(),
            Q * nodes
        );
        assert_eq!(
            state.extra.len(),
            3 * self.plan.conv_nodes,
            "state has {} convective-outlet values, this domain needs {}",
            state.extra.len(),
            3 * self.plan.conv_nodes
        );
        let (stride, lay) = (self.stride, &self.layout);
        self.form = Form::Post;
        for b in 0..2 {
            let buf = self.buf[b].as_mut_slice();
            // (the in-place step's second buffer is empty)
            let planes = if buf.is_empty() { 0 } else { Q };
            for i in 0..planes {
                for n in (0..nodes).filter(|&n| lay.stored(n)) {
                    // solids hold zeros whatever the state says: they are never read
                    buf[i * stride + lay.at(n)] = if self.domain.solid[n] {
                        R::from_f64(0.0)
                    } else {
                        R::from_f64(state.g[i * nodes + n])
                    };
                }
            }
            for (d, s) in self.conv[b].iter_mut().zip(&state.extra) {
                *d = R::from_f64(*s);
            }
        }
        self.steps = state.step;
    }

    fn set_marker_forces(&mut self, stencils: &Stencils, forces: &[[f64; 2]]) {
        self.spread_markers(stencils, forces)
    }

    fn interpolate(&mut self, stencils: &Stencils) -> Vec<Probe> {
        self.read_prep = None;
        let mut map = std::mem::take(&mut self.node_map);
        let nodes = interpolate::distinct_nodes(stencils, &mut map, self.plan.nodes);
        let out = self.interpolate_nodes(stencils, &nodes, &mut map);
        self.node_map = map;
        out
    }

    fn host(&self) -> Host<'_> {
        Host {
            pool: &self.pool,
            overlaps_read_first: true,
        }
    }

    fn step_beside(&mut self, job: Beside<'_>) -> Besides {
        let t0 = self.side_time;
        let done = match job {
            Beside::ReadAfter(j) => Done::Read(self.read_after(j.spread, j.forces, j.n, j.side)),
            Beside::ReadFirst(j) => self.overlapped(j),
        };
        Besides {
            done,
            side_time: Some(self.side_time - t0),
        }
    }
}

impl<R: CpuReal> CpuBackend<R> {
    /// [`Beside::ReadAfter`]: `side` on one pool thread while the others step.
    fn read_after(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        side: &SideStencils,
    ) -> Option<(Stencils, Vec<Probe>)> {
        self.set_marker_forces(spread, forces);
        self.read_prep = None;
        // the side thread also numbers the distinct stencil nodes for the
        // interpolation that follows the step
        let lattice_nodes = self.plan.nodes;
        let map = std::sync::Mutex::new(std::mem::take(&mut self.node_map));
        let got: std::sync::Mutex<Option<(Stencils, Vec<u32>)>> = Default::default();
        let job = |v: &step::SideView<R>| {
            if let Some(st) = side(v.domain, &Serial).map(|n| n.read) {
                let mut m = map.lock().unwrap_or_else(|e| e.into_inner());
                let nodes = interpolate::distinct_nodes(&st, &mut m, lattice_nodes);
                *got.lock().unwrap_or_else(|e| e.into_inner()) = Some((st, nodes));
            }
        };
        self.step_with(n, Some(&job), None);
        let mut map = map.into_inner().unwrap_or_else(|e| e.into_inner());
        let got = got.into_inner().unwrap_or_else(|e| e.into_inner());
        let out = got.map(|(st, nodes)| {
            let q = self.interpolate_nodes(&st, &nodes, &mut map);
            (st, q)
        });
        self.node_map = map;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `side_time` (what `step_beside` reports) adds up the side jobs' wall time, on one thread and on two, in
    /// a step's hand-over and without one (no step).
    #[test]
    fn side_job_time_counts_the_side_jobs() {
        let d = Domain::channel(40, 20);
        for threads in [1, 2] {
            let mut b = CpuBackend::<f32>::new(&d, threads);
            assert_eq!(b.side_time, std::time::Duration::ZERO);
            let nap =
                |_: &step::SideView<f32>| std::thread::sleep(std::time::Duration::from_millis(3));
            b.step_with(1, Some(&nap), None);
            b.step_with(0, Some(&nap), None);
            b.step(2);
            let t = b.side_time;
            assert!(
                t >= std::time::Duration::from_millis(6),
                "{threads} threads: {t:?}"
            );
            assert!(
                t < std::time::Duration::from_secs(2),
                "{threads} threads: {t:?}"
            );
        }
    }

    /// The built-in default scene's expansion at l = 40 (solid row ends, open edges).
    fn expansion_l40() -> Domain {
        crate::backend::test_domains::default_expansion(40)
    }

    /// One stencil of weight 1/4 at the nodes `c`, `c + 1` and the two above them (an
    /// `nx`-wide lattice).
    fn square(c: usize, nx: usize) -> Stencils {
        Stencils {
            start: vec![0, 4],
            node: [c, c + 1, c + nx, c + nx + 1].map(|n| n as u32).to_vec(),
            weight: vec![0.25; 4],
        }
    }

    /// Only the nodes within a row's force extent take the field kernel, and that
    /// gives the bits of stepping the whole row with it: a force patch against the
    /// same patch plus a zero force at the row's far end (which widens the extent to
    /// the whole row), BGK in place and on two buffers, one and two threads, and TRT.
    #[test]
    fn force_extent_gives_the_whole_row_bits() {
        let d = expansion_l40();
        let mut trt = d.clone();
        trt.collision.kind = crate::lattice::CollisionKind::Trt;
        for d in [&d, &trt] {
            force_extent_case(d);
        }
    }

    fn force_extent_case(d: &Domain) {
        let y = d.ny / 2;
        let c = y * d.nx + d.nx / 3;
        let patch = square(c, d.nx);
        let mut wide = patch.clone();
        for x in [2, d.nx - 3] {
            for row in [y, y + 1] {
                wide.node.push((row * d.nx + x) as u32);
                wide.weight.push(0.5);
            }
            wide.start.push(wide.node.len() as u32);
        }
        let f = [1e-4, -2e-5];
        for (storage, threads) in [
            (Storage::InPlace, 1),
            (Storage::InPlace, 2),
            (Storage::TwoBuffers, 1),
            (Storage::TwoBuffers, 2),
        ] {
            let make =
                || CpuBackend::<f32>::with_storage(d, threads, Layout::new(d, true), storage);
            let (mut a, mut b) = (make(), make());
            for k in [&mut a, &mut b] {
                k.step(200);
            }
            a.set_marker_forces(&patch, &[f]);
            b.set_marker_forces(&wide, &[f, [0.0; 2], [0.0; 2]]);
            assert!(a.force_rows[y].hi - a.force_rows[y].lo == 2);
            assert!(b.force_rows[y].hi - b.force_rows[y].lo > d.nx as u32 / 2);
            for k in [&mut a, &mut b] {
                k.step(20);
            }
            let (sa, sb) = (a.save_state(), b.save_state());
            let kind = d.collision.kind;
            for (n, (x, w)) in sa.g.iter().zip(&sb.g).enumerate() {
                assert!(
                    x.to_bits() == w.to_bits(),
                    "{kind:?}, {storage:?}, {threads} threads: saved population {n}: \
                     {x} vs {w}"
                );
            }
        }
    }

    /// The compact layout gives the whole-row layout's bits: populations, fields,
    /// interpolation and the convective outlet's history, with a marker force field
    /// in rows that start and end in solid.
    #[test]
    fn compact_layout_gives_the_same_bits() {
        let d = &expansion_l40();
        let (compact, whole) = (Layout::new(d, true), Layout::new(d, false));
        assert!(
            compact.nodes() < whole.nodes(),
            "the expansion has solid row ends"
        );
        let mut b = [
            CpuBackend::<f32>::with_layout(d, 2, compact),
            CpuBackend::<f32>::with_layout(d, 2, whole),
        ];
        // a small force patch in the channel, whose rows end in solid
        let c = (d.ny / 2) * d.nx + d.nx / 6;
        let st = square(c, d.nx);
        let probe = Stencils {
            start: vec![0, 3],
            node: vec![c as u32, (c + 2) as u32, (d.nx * (d.ny - 1) - 1) as u32],
            weight: vec![0.5, 0.25, 0.25],
        };
        for k in &mut b {
            k.step(400);
            k.set_marker_forces(&st, &[[1e-4, -2e-5]]);
            k.step(30);
        }
        let s = b.each_mut().map(|k| k.save_state());
        assert!(s[0]
            .g
            .iter()
            .zip(&s[1].g)
            .all(|(a, w)| a.to_bits() == w.to_bits()));
        assert!(s[0]
            .extra
            .iter()
            .zip(&s[1].extra)
            .all(|(a, w)| a.to_bits() == w.to_bits()));
        let [f0, f1] = b.each_mut().map(|k| k.fields());
        assert_eq!(f0, f1);
        let [p0, p1] = b.each_mut().map(|k| k.interpolate(&probe));
        assert_eq!(format!("{p0:?}"), format!("{p1:?}"));
        // the comparison sees a difference: one more step on one of them
        b[0].step(1);
        assert_ne!(b[0].fields(), f1);
    }
}
