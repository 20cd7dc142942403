//! GPU backend: wgpu compute shaders (WGSL in `shaders/`), f32 shifted populations kept
//! on the GPU, structure of arrays `g[i * nodes + n]`, double-buffered pull (a step
//! reads buffer `cur` and writes the other). See docs/KERNELS.md for the contract.
//!
//! - **Kernels** (one WGSL file each, all prefixed by `lattice::wgsl_prelude()` and
//!   `shaders/common.wgsl`, one bind group layout for all): `stream_collide` (bulk
//!   nodes: straight pull + BGK + Guo, written out per direction), `boundary` (the
//!   boundary node list: a pull table resolved once on the CPU by
//!   `backend::cpu::plan::resolve`, the same corner rule the CPU path uses, then the
//!   open-edge rules and the same collision), `fields` (output steps only: a lean bulk
//!   entry plus a boundary-list entry), `spread` and `interpolate` (markers).
//! - **A step** is two dispatches (bulk, then boundary list) in a compute pass that
//!   holds [`STEPS_PER_SUBMIT`] steps; at most [`MAX_IN_FLIGHT`] submits are in
//!   flight. `GpuOptions::fused_step` runs it as one dispatch instead (bulk and
//!   boundary workgroups side by side, no barrier between them); the benchmark
//!   measures both (on lavapipe the fused kernel is several times slower).
//! - **Transfers**: nothing leaves the GPU unless asked. `fields()` and
//!   `interpolate()` do one readback each; marker coupling uploads one packed buffer
//!   per call; [`GpuBackend::coupled_steps`] does spread + n steps + interpolate in one
//!   upload and one readback, the per-step round trip capsules need.
//! - **The coupled step** ([`Backend::coupled_step`], what the `Newton` capsule
//!   coupling calls): spread, n steps and the interpolation at the next step's
//!   stencils in one submission (both marker packs in one upload, the interpolation's
//!   at an aligned offset) and one readback: 1 submission and 1 wait per coupled step
//!   (the separate calls take 3-4 and 2-3).
//! - **The stability check** ([`Backend::health`], [`health`]): a reduction over the
//!   fields on the device with its own small bind group; 4 bytes come back instead of
//!   the fields.
//! - [`GpuBackend::queue_stats`] counts submissions, waits and bytes each way.
//! - **Deterministic spreading** is a gather: per touched node, its contributions
//!   summed in marker order from a CPU-built inverse map (see `shaders/spread.wgsl`
//!   for why not fixed-point atomics). Same input, same bits; bit-identical to the
//!   CPU's f32 accumulation order.
//! - Parameter structs ([`Params`], [`MarkerHeader`]) are defined once in
//!   [`params`] and mirrored in WGSL; tests check them against naga's reflection.

pub mod adapter;
pub mod bench;
mod coupled;
pub mod health;
pub mod params;
mod snapshot;

pub use adapter::{
    describe_adapters, list_adapters, select, AdapterSummary, Choice, GpuError, Selection,
};
pub use params::{Kernel, MarkerHeader, Params};
pub use snapshot::DeviceSnapshot;

use crate::backend::cpu::plan::{resolve, Source};
use crate::backend::{Backend, BackendInfo, Probe, State, Stencils};
use crate::domain::{Domain, EdgeBc, Fields, Side};
use crate::lattice::{equilibrium_shifted, E, OPP, Q};
use params::{edge_code, flag};
use wgpu::util::DeviceExt;

/// Steps encoded per submit: lavapipe gets slow with encoders of hundreds of passes.
pub const STEPS_PER_SUBMIT: u64 = 32;
/// Submits of `step` allowed in flight before the host waits for the oldest.
pub const MAX_IN_FLIGHT: usize = 3;
const WG: u32 = 64;

/// Delta function whose weights the kernels compute from marker positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeltaKind {
    /// Peskin 4-point cosine-free delta (support 4 x 4).
    Peskin4,
    /// Roma 3-point delta (support 3 x 3).
    Roma3,
}

impl DeltaKind {
    fn code(self) -> u32 {
        match self {
            DeltaKind::Peskin4 => 1,
            DeltaKind::Roma3 => 2,
        }
    }
    /// Lower-left support node and width for a point (same rule as the kernels).
    pub fn support(self, x: [f64; 2]) -> ([i64; 2], i64) {
        let c = [x[0].floor() as i64, x[1].floor() as i64];
        match self {
            DeltaKind::Peskin4 => ([c[0] - 1, c[1] - 1], 4),
            DeltaKind::Roma3 => {
                let up = |v: f64, c: i64| if v - c as f64 >= 0.5 { 1 } else { 0 };
                ([c[0] + up(x[0], c[0]) - 1, c[1] + up(x[1], c[1]) - 1], 3)
            }
        }
    }
    /// 1D weight factor at distance r (f64 reference of the WGSL function).
    pub fn phi(self, r: f64) -> f64 {
        let a = r.abs();
        match self {
            DeltaKind::Peskin4 => {
                if a <= 1.0 {
                    (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).max(0.0).sqrt()) / 8.0
                } else if a < 2.0 {
                    (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).max(0.0).sqrt()) / 8.0
                } else {
                    0.0
                }
            }
            DeltaKind::Roma3 => {
                if a <= 0.5 {
                    (1.0 + (1.0 - 3.0 * a * a).max(0.0).sqrt()) / 3.0
                } else if a < 1.5 {
                    let b = 1.0 - a;
                    (5.0 - 3.0 * a - (1.0 - 3.0 * b * b).max(0.0).sqrt()) / 6.0
                } else {
                    0.0
                }
            }
        }
    }
    /// Explicit stencils with this delta's weights (nodes inside the lattice only), in
    /// the order the kernels visit them.
    pub fn stencils(self, nx: usize, ny: usize, points: &[[f64; 2]]) -> Stencils {
        let mut s = Stencils {
            start: vec![0],
            ..Default::default()
        };
        for x in points {
            let (lo, w) = self.support(*x);
            for dy in 0..w {
                for dx in 0..w {
                    let (cx, cy) = (lo[0] + dx, lo[1] + dy);
                    if cx < 0 || cy < 0 || cx >= nx as i64 || cy >= ny as i64 {
                        continue;
                    }
                    s.node.push((cy as usize * nx + cx as usize) as u32);
                    s.weight
                        .push(self.phi(cx as f64 - x[0]) * self.phi(cy as f64 - x[1]));
                }
            }
            s.start.push(s.node.len() as u32);
        }
        s
    }
}

/// For the CLI: resolve `--backend` and, when the GPU is chosen, build the GPU backend
/// for `domain`. Returns `(Some(gpu), sentence)` or `(None, sentence)` when the CPU path
/// should run; the sentence says which backend and why (print it at start-up).
pub fn open(
    domain: &Domain,
    kind: crate::backend::BackendKind,
) -> Result<(Option<GpuBackend>, String), GpuError> {
    let sel = select(kind)?;
    match sel.choice {
        Choice::Gpu(a) => Ok((Some(GpuBackend::new(domain, &a)?), sel.reason)),
        Choice::Cpu => Ok((None, sel.reason)),
    }
}

/// Construction options (tests use `shader_patch` to build perturbed kernels).
#[derive(Default)]
pub struct GpuOptions {
    /// Rewrites a kernel's full WGSL source before compilation (test-only use).
    #[allow(clippy::type_complexity)]
    pub shader_patch: Option<Box<dyn Fn(Kernel, String) -> String>>,
    /// Run a step as one dispatch (entry `fused` of stream_collide.wgsl: bulk and
    /// boundary workgroups side by side) instead of two (bulk, then boundary).
    pub fused_step: bool,
}

/// The wgpu backend.
pub struct GpuBackend {
    domain: Domain,
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) summary: AdapterSummary,
    pub(crate) params: Params,
    params_buf: wgpu::Buffer,
    pub(crate) g: [wgpu::Buffer; 2],
    geo: wgpu::Buffer,
    conv: wgpu::Buffer,
    force: wgpu::Buffer,
    mk: wgpu::Buffer,
    pub(crate) out: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    pub(crate) pipelines: Vec<wgpu::ComputePipeline>,
    fused: Option<wgpu::ComputePipeline>,
    /// Stepping pipelines built with NO_FORCE (no force reads, no Guo term), used
    /// while no force acts: present when the domain has no body force.
    noforce: Option<NoForcePipelines>,
    fields_edge: wgpu::ComputePipeline,
    pub(crate) bind: [wgpu::BindGroup; 2],
    pub(crate) cur: usize,
    steps: u64,
    n_conv: usize,
    pub(crate) prev_touched: Vec<u32>,
    in_flight: std::collections::VecDeque<wgpu::SubmissionIndex>,
    staging: std::cell::RefCell<Option<wgpu::Buffer>>,
    health: health::Health,
    stats: std::cell::Cell<QueueStats>,
}

/// What the backend asked of the queue so far: what a step costs in driver
/// round trips, apart from the kernels (`capflow bench --backend gpu` reports it per
/// step).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct QueueStats {
    /// Command buffers submitted (`queue.submit` calls).
    pub submits: u64,
    /// Times the host blocked on the device (readbacks, bounded queue depth).
    pub waits: u64,
    /// Bytes written to device buffers from the host.
    pub bytes_up: u64,
    /// Bytes read back to the host.
    pub bytes_down: u64,
}

impl QueueStats {
    /// The difference `self - earlier`.
    pub fn since(&self, earlier: &QueueStats) -> QueueStats {
        QueueStats {
            submits: self.submits - earlier.submits,
            waits: self.waits - earlier.waits,
            bytes_up: self.bytes_up - earlier.bytes_up,
            bytes_down: self.bytes_down - earlier.bytes_down,
        }
    }
}

fn storage(
    device: &wgpu::Device,
    label: &str,
    data: &[u8],
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    // Bindings must be non-empty.
    let mut v = data.to_vec();
    if v.len() < 16 {
        v.resize(16, 0);
    }
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &v,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC
            | extra,
    })
}

fn workgroups(count: u32) -> (u32, u32) {
    let groups = count.div_ceil(WG).max(1);
    let x = groups.min(65535);
    (x, groups.div_ceil(x))
}

impl GpuBackend {
    /// A GPU backend for `domain` on `adapter` (from [`select`] or
    /// [`adapter::vulkan_adapters`]).
    pub fn new(domain: &Domain, adapter: &wgpu::Adapter) -> Result<Self, GpuError> {
        Self::with_options(domain, adapter, GpuOptions::default())
    }

    /// [`GpuBackend::new`] on the adapter `select(BackendKind::Gpu)` picks.
    pub fn new_default(domain: &Domain) -> Result<Self, GpuError> {
        let sel = select(crate::backend::BackendKind::Gpu)?;
        match sel.choice {
            Choice::Gpu(a) => Self::new(domain, &a),
            Choice::Cpu => Err(GpuError::NoAdapter { found: vec![] }),
        }
    }

    /// As [`GpuBackend::new`], with options.
    pub fn with_options(
        domain: &Domain,
        adapter: &wgpu::Adapter,
        opts: GpuOptions,
    ) -> Result<Self, GpuError> {
        let summary = AdapterSummary::of(adapter);
        let mut features = wgpu::Features::empty();
        if summary.timestamp_query {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("capflow"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|source| GpuError::Device {
            adapter: summary.name.clone(),
            source,
        })?;

        let (nx, ny) = (domain.nx, domain.ny);
        let nodes = nx * ny;
        let pop_bytes = (Q * nodes * 4) as u64;
        if pop_bytes > summary.max_storage_buffer_binding_size {
            return Err(GpuError::TooLarge(format!(
                "{nx} x {ny}: {pop_bytes} bytes of populations > max storage binding {}",
                summary.max_storage_buffer_binding_size
            )));
        }

        // Geometry: flags, boundary list, edge speeds, convective slots.
        let mut geo: Vec<u32> = vec![0; nodes];
        let mut bnd = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let n = y * nx + x;
                if domain.solid[n] {
                    geo[n] = flag::SOLID;
                    continue;
                }
                let bulk = (1..Q).all(|i| {
                    let sx = x as i64 - E[i][0] as i64;
                    let sy = y as i64 - E[i][1] as i64;
                    sx >= 0
                        && sy >= 0
                        && sx < nx as i64
                        && sy < ny as i64
                        && !domain.solid[sy as usize * nx + sx as usize]
                });
                if bulk {
                    geo[n] = flag::BULK;
                } else {
                    geo[n] = flag::BOUNDARY;
                    bnd.push(n as u32);
                }
            }
        }
        let off_bnd = geo.len() as u32;
        geo.extend_from_slice(&bnd);
        let off_espeed = geo.len() as u32;
        for side in Side::ALL {
            let len = if matches!(side, Side::Left | Side::Right) {
                ny
            } else {
                nx
            };
            for k in 0..len {
                geo.push((domain.inlet_speed(side, k) as f32).to_bits());
            }
        }
        let off_cslot = geo.len() as u32;
        let slots = conv_slots(domain);
        geo.extend(slots.iter().map(|s| s.map_or(u32::MAX, |v| v as u32)));
        let n_conv = slots.iter().filter(|s| s.is_some()).count();

        // Boundary pull table: the pull rules resolved once, by the CPU plan's resolver
        // (one implementation of the corner rule for both backends).
        let off_tab = geo.len() as u32;
        for &bn in &bnd {
            let n = bn as usize;
            let (x, y) = (n % nx, n / nx);
            let mut idx = [0u32; Q];
            let mut delta = [0u32; Q];
            let mut own = 0u32;
            for i in 0..Q {
                match resolve(domain, x, y, i) {
                    Source::Node(s) => idx[i] = (i * nodes + s) as u32,
                    Source::Bounce(dl) => {
                        idx[i] = (OPP[i] * nodes + n) as u32;
                        delta[i] = (dl as f32).to_bits();
                    }
                    Source::Unknown(side) => own |= (side as u32 + 1) << (3 * i),
                }
            }
            geo.extend_from_slice(&idx);
            geo.extend_from_slice(&delta);
            geo.push(own);
        }

        let mut edge_type = [0u32; 4];
        let mut edge_val = [0f32; 4];
        for (k, e) in domain.edges.iter().enumerate() {
            let (t, v) = match *e {
                EdgeBc::Wall => (edge_code::WALL, 0.0),
                EdgeBc::MovingWall { speed } => (edge_code::MOVING, speed),
                EdgeBc::Velocity { .. } => (edge_code::VELOCITY, 0.0),
                EdgeBc::Pressure { rho } => (edge_code::PRESSURE, rho),
                EdgeBc::Convective => (edge_code::CONVECTIVE, 0.0),
                EdgeBc::ZeroGradient => (edge_code::ZERO_GRADIENT, 0.0),
                EdgeBc::Periodic => (edge_code::PERIODIC, 0.0),
            };
            edge_type[k] = t;
            edge_val[k] = v as f32;
        }
        let params = Params {
            nx: nx as u32,
            ny: ny as u32,
            nodes: nodes as u32,
            n_bnd: bnd.len() as u32,
            edge_type,
            edge_val,
            omega: (1.0 / domain.tau) as f32,
            pre: (1.0 - 0.5 / domain.tau) as f32,
            fx: domain.body_force[0] as f32,
            fy: domain.body_force[1] as f32,
            off_bnd,
            off_espeed,
            off_cslot,
            use_force: 0,
            off_tab,
            ..Default::default()
        };

        // Initial state: equilibrium of the initial fields.
        let g0 = initial_populations(domain);
        let g0f: Vec<f32> = g0.iter().map(|v| *v as f32).collect();
        let conv0 = initial_conv(domain, &g0);
        let conv0f: Vec<f32> = conv0.iter().map(|v| *v as f32).collect();

        let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let none = wgpu::BufferUsages::empty();
        let g = [
            storage(&device, "g0", bytemuck::cast_slice(&g0f), none),
            storage(&device, "g1", bytemuck::cast_slice(&g0f), none),
        ];
        let geo_buf = storage(&device, "geo", bytemuck::cast_slice(&geo), none);
        let conv = storage(&device, "conv_prev", bytemuck::cast_slice(&conv0f), none);
        let force = storage(&device, "force", &vec![0u8; 8 * nodes], none);
        let mk = storage(&device, "markers", &vec![0u8; 4096], none);
        let out = storage(&device, "out", &vec![0u8; 12 * nodes], none);

        let ro = |b: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding: b,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("lb"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                ro(1, true),
                ro(2, false),
                ro(3, true),
                ro(4, false),
                ro(5, false),
                ro(6, true),
                ro(7, false),
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("lb"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let mut pipelines = Vec::new();
        let mut fused = None;
        let mut fields_edge = None;
        let mut noforce = None;
        // the stepping kernels' pipeline constants (shaders/common.wgsl)
        let step_consts = step_constants(domain);
        let mut nf_consts = step_consts.clone();
        nf_consts.push(("NO_FORCE", 1.0));
        let want_nf = domain.body_force == [0.0; 2];
        let mut nf_sc = None;
        for k in Kernel::ALL {
            let mut src = params::shader_source(k);
            if let Some(p) = &opts.shader_patch {
                src = p(k, src);
            }
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(k.name()),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            });
            let stepping = matches!(k, Kernel::StreamCollide | Kernel::Boundary);
            let make_with = |entry: &str, consts: &[(&str, f64)]| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(k.name()),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: consts,
                        ..Default::default()
                    },
                    cache: None,
                })
            };
            let make = |entry: &str| make_with(entry, if stepping { &step_consts } else { &[] });
            pipelines.push(make("main"));
            if k == Kernel::StreamCollide && opts.fused_step {
                fused = Some(make("fused"));
            }
            if want_nf && k == Kernel::StreamCollide {
                let f = opts.fused_step.then(|| make_with("fused", &nf_consts));
                nf_sc = Some((make_with("main", &nf_consts), f));
            }
            if want_nf && k == Kernel::Boundary {
                noforce = Some(make_with("main", &nf_consts));
            }
            if k == Kernel::Fields {
                fields_edge = Some(make("edge"));
            }
        }
        let bind = make_bind(
            &device,
            &layout,
            &params_buf,
            &g,
            &geo_buf,
            &conv,
            &force,
            &mk,
            &out,
        );
        let health = health::Health::new(&device, &out);
        Ok(Self {
            domain: domain.clone(),
            device,
            queue,
            summary,
            params,
            params_buf,
            g,
            geo: geo_buf,
            conv,
            force,
            mk,
            out,
            layout,
            pipelines,
            fused,
            noforce: match (nf_sc, noforce) {
                (Some((sc, fused)), Some(bnd)) => Some(NoForcePipelines { sc, bnd, fused }),
                _ => None,
            },
            fields_edge: fields_edge.expect("fields edge pipeline"),
            bind,
            cur: 0,
            steps: 0,
            n_conv,
            prev_touched: Vec::new(),
            in_flight: Default::default(),
            staging: Default::default(),
            health,
            stats: Default::default(),
        })
    }

    /// The adapter this backend runs on.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.summary
    }

    fn rebind(&mut self) {
        self.health.rebind(&self.device, &self.out);
        self.bind = make_bind(
            &self.device,
            &self.layout,
            &self.params_buf,
            &self.g,
            &self.geo,
            &self.conv,
            &self.force,
            &self.mk,
            &self.out,
        );
    }

    pub(crate) fn pipeline(&self, k: Kernel) -> &wgpu::ComputePipeline {
        &self.pipelines[Kernel::ALL.iter().position(|x| *x == k).unwrap()]
    }

    /// Record one lattice step (two dispatches, or one when fused) into a pass,
    /// reading `parity`.
    pub(crate) fn record_step(&self, pass: &mut wgpu::ComputePass<'_>, parity: usize) {
        pass.set_bind_group(0, &self.bind[parity], &[]);
        if let Some(nf) = self.noforce.as_ref().filter(|_| self.params.use_force == 0) {
            record_noforce(self, nf, pass);
            return;
        }
        if let Some(f) = &self.fused {
            pass.set_pipeline(f);
            let pad = self.params.nodes.div_ceil(WG) * WG;
            let (x, y) = workgroups(pad + self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
            return;
        }
        pass.set_pipeline(self.pipeline(Kernel::StreamCollide));
        let (x, y) = workgroups(self.params.nodes);
        pass.dispatch_workgroups(x, y, 1);
        if self.params.n_bnd > 0 {
            pass.set_pipeline(self.pipeline(Kernel::Boundary));
            let (x, y) = workgroups(self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
        }
    }

    /// Record one kernel over `count` threads on the current state (`Fields` adds its
    /// boundary-list dispatch).
    pub(crate) fn record_kernel(&self, pass: &mut wgpu::ComputePass<'_>, k: Kernel, count: u32) {
        pass.set_bind_group(0, &self.bind[self.cur], &[]);
        pass.set_pipeline(self.pipeline(k));
        let (x, y) = workgroups(count);
        pass.dispatch_workgroups(x, y, 1);
        if k == Kernel::Fields && self.params.n_bnd > 0 {
            pass.set_pipeline(&self.fields_edge);
            let (x, y) = workgroups(self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
        }
    }

    /// Block until the queue is idle.
    pub fn wait(&self) {
        // (stale entries of `in_flight` are harmless: waiting on a finished submit returns)
        self.count(|s| s.waits += 1);
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
    }

    /// Queue use so far (submits, waits, bytes each way).
    pub fn queue_stats(&self) -> QueueStats {
        self.stats.get()
    }

    fn count(&self, f: impl FnOnce(&mut QueueStats)) {
        let mut s = self.stats.get();
        f(&mut s);
        self.stats.set(s);
    }

    /// Submit one command buffer (counted).
    pub(crate) fn submit(&self, cb: wgpu::CommandBuffer) -> wgpu::SubmissionIndex {
        self.count(|s| s.submits += 1);
        self.queue.submit(Some(cb))
    }

    /// Write `data` to the start of `buf` (counted; lands before the next submit).
    pub(crate) fn upload(&self, buf: &wgpu::Buffer, data: &[u8]) {
        self.count(|s| s.bytes_up += data.len() as u64);
        self.queue.write_buffer(buf, 0, data);
    }

    /// Read the f32 words at `idx` of `buf` (one submit + wait, 4 bytes each).
    pub(crate) fn read_words(&self, buf: &wgpu::Buffer, idx: &[u32]) -> Vec<f32> {
        let bytes = 4 * idx.len() as u64;
        let tmp = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("words"),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.encoder();
        for (k, i) in idx.iter().enumerate() {
            enc.copy_buffer_to_buffer(buf, 4 * *i as u64, &tmp, 4 * k as u64, 4);
        }
        let b = self.read_back(enc, &tmp, bytes);
        bytemuck::cast_slice(&b[..bytes as usize]).to_vec()
    }

    /// Copy `bytes` from the start of `buf` back to the host (one submit + wait).
    pub(crate) fn read_back(
        &self,
        encoder: wgpu::CommandEncoder,
        buf: &wgpu::Buffer,
        bytes: u64,
    ) -> Vec<u8> {
        let mut encoder = encoder;
        let bytes = bytes.max(4).next_multiple_of(4);
        // One persistent staging buffer, grown on demand (no allocation per readback).
        let mut cache = self.staging.borrow_mut();
        if cache.as_ref().is_none_or(|b| b.size() < bytes) {
            *cache = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: bytes.next_power_of_two().max(4096),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let staging = cache.as_ref().unwrap();
        encoder.copy_buffer_to_buffer(buf, 0, staging, 0, bytes);
        self.count(|s| s.bytes_down += bytes);
        self.submit(encoder.finish());
        let slice = staging.slice(..bytes);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.wait();
        let v = slice.get_mapped_range().expect("mapped readback").to_vec();
        staging.unmap();
        v
    }

    fn encoder(&self) -> wgpu::CommandEncoder {
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None })
    }

    fn set_use_force(&mut self, on: bool) {
        let v = on as u32;
        if self.params.use_force != v {
            self.params.use_force = v;
            self.upload(&self.params_buf, bytemuck::bytes_of(&self.params));
        }
    }

    /// Upload the packed marker buffer (one write), growing it (and the output) if needed.
    fn upload_markers(&mut self, words: &[u32], out_floats: usize) {
        let bytes = (words.len() * 4) as u64;
        let mut rebind = false;
        if bytes > self.mk.size() {
            self.mk = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("markers"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            rebind = true;
        }
        if (out_floats * 4) as u64 > self.out.size() {
            self.out = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("out"),
                size: ((out_floats * 4) as u64).next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            rebind = true;
        }
        if rebind {
            self.rebind();
        }
        self.upload(&self.mk, bytemuck::cast_slice(words));
    }

    /// Pack marker data; `with_inverse` adds the spreading gather map (and, for it,
    /// the clearing of the previous stencils' nodes).
    pub(crate) fn pack(
        &mut self,
        kind: u32,
        stencils: &Stencils,
        points: &[[f64; 2]],
        forces: &[[f64; 2]],
        with_inverse: bool,
    ) -> Vec<u32> {
        let np = if kind == 0 {
            stencils.len()
        } else {
            points.len()
        };
        let mut h = MarkerHeader {
            n_points: np as u32,
            kind,
            ..Default::default()
        };
        let mut data: Vec<u32> = Vec::new();
        h.off_pts = 0;
        #[allow(clippy::needless_range_loop)]
        for p in 0..np {
            let x = if kind == 0 { [0.0, 0.0] } else { points[p] }; // (p also indexes forces)
            let c = [x[0].floor(), x[1].floor()];
            let f = forces.get(p).copied().unwrap_or([0.0; 2]);
            data.extend_from_slice(&[
                (c[0] as i32) as u32,
                (c[1] as i32) as u32,
                ((x[0] - c[0]) as f32).to_bits(),
                ((x[1] - c[1]) as f32).to_bits(),
                (f[0] as f32).to_bits(),
                (f[1] as f32).to_bits(),
            ]);
        }
        // Explicit stencils (or the delta supports, which the inverse map needs).
        let st_owned;
        let st: &Stencils = if kind == 0 {
            stencils
        } else {
            let dk = if kind == 1 {
                DeltaKind::Peskin4
            } else {
                DeltaKind::Roma3
            };
            st_owned = dk.stencils(self.domain.nx, self.domain.ny, points);
            &st_owned
        };
        // Explicit stencils only: delta kinds compute supports and weights in-kernel.
        h.off_start = data.len() as u32;
        if kind == 0 {
            data.extend_from_slice(&st.start);
            if st.start.is_empty() {
                data.push(0);
            }
        }
        h.off_node = data.len() as u32;
        if kind == 0 {
            data.extend_from_slice(&st.node);
        }
        h.off_weight = data.len() as u32;
        if kind == 0 {
            data.extend(st.weight.iter().map(|w| (*w as f32).to_bits()));
        }
        if with_inverse {
            // (node, point, entry) in marker order, stably grouped by node.
            let mut ent: Vec<(u32, u32, u32)> = Vec::with_capacity(st.node.len());
            for p in 0..st.len() {
                for e in st.start[p]..st.start[p + 1] {
                    ent.push((st.node[e as usize], p as u32, e));
                }
            }
            ent.sort_by_key(|t| t.0);
            let mut touched: Vec<u32> = ent.iter().map(|t| t.0).collect();
            touched.dedup();
            let mut all = touched.clone();
            all.extend_from_slice(&self.prev_touched);
            all.sort_unstable();
            all.dedup();
            h.off_tnode = data.len() as u32;
            data.extend_from_slice(&all);
            h.off_tstart = data.len() as u32;
            let mut k = 0;
            for n in &all {
                data.push(k as u32);
                while k < ent.len() && ent[k].0 == *n {
                    k += 1;
                }
            }
            data.push(k as u32);
            h.off_tent = data.len() as u32;
            for t in &ent {
                data.extend_from_slice(&[t.1, t.2]);
            }
            h.n_touched = all.len() as u32;
            h.n_inv = ent.len() as u32;
            self.prev_touched = touched;
        }
        let mut words: Vec<u32> = bytemuck::cast_slice(bytemuck::bytes_of(&h)).to_vec();
        words.extend_from_slice(&data);
        words
    }

    fn spread_impl(&mut self, kind: u32, st: &Stencils, points: &[[f64; 2]], forces: &[[f64; 2]]) {
        let words = self.pack(kind, st, points, forces, true);
        let n_touched = words[2];
        self.upload_markers(&words, 0);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
        }
        self.submit(enc.finish());
    }

    fn interpolate_impl(&mut self, kind: u32, st: &Stencils, points: &[[f64; 2]]) -> Vec<Probe> {
        let words = self.pack(kind, st, points, &[], false);
        let np = words[0] as usize;
        if np == 0 {
            return Vec::new();
        }
        self.upload_markers(&words, 6 * np);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
        }
        let bytes = self.read_back(enc, &self.out, (24 * np) as u64);
        probes(&bytes, np)
    }

    /// Spread forces at points with a delta function evaluated in-kernel (the inverse
    /// map of touched nodes is built here from the supports).
    pub fn set_marker_forces_delta(
        &mut self,
        kind: DeltaKind,
        points: &[[f64; 2]],
        forces: &[[f64; 2]],
    ) {
        self.spread_impl(kind.code(), &Stencils::default(), points, forces);
    }

    /// Interpolate at points with a delta function evaluated in-kernel.
    pub fn interpolate_delta(&mut self, kind: DeltaKind, points: &[[f64; 2]]) -> Vec<Probe> {
        self.interpolate_impl(kind.code(), &Stencils::default(), points)
    }

    /// One coupling round trip as capsules need it, in one upload and one readback:
    /// spread `forces` over `stencils`, advance `n` steps, interpolate at the same
    /// stencils.
    pub fn coupled_steps(
        &mut self,
        stencils: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
    ) -> Vec<Probe> {
        let words = self.pack(0, stencils, &[], forces, true);
        let (np, n_touched) = (words[0] as usize, words[2]);
        self.upload_markers(&words, 6 * np);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
            for _ in 0..n {
                self.record_step(&mut pass, self.cur);
                self.cur ^= 1;
            }
            if np > 0 {
                self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
            }
        }
        self.steps += n;
        let bytes = self.read_back(enc, &self.out, (24 * np) as u64);
        probes(&bytes, np)
    }

    /// Run one kernel alone on the current state (tests): `StreamCollide` and
    /// `Boundary` write the other buffer without swapping; see [`GpuBackend::buffer`].
    #[doc(hidden)]
    pub fn run_kernel(&mut self, k: Kernel) {
        let count = match k {
            Kernel::StreamCollide | Kernel::Fields => self.params.nodes,
            Kernel::Boundary => self.params.n_bnd,
            _ => panic!("use the marker API for {k:?}"),
        };
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, k, count);
        }
        self.submit(enc.finish());
        self.wait();
    }

    /// Read a buffer as f32 (tests): "cur", "next", "conv", "force", "out".
    #[doc(hidden)]
    pub fn buffer(&self, which: &str) -> Vec<f32> {
        let (b, n) = match which {
            "cur" => (&self.g[self.cur], Q * self.params.nodes as usize),
            "next" => (&self.g[self.cur ^ 1], Q * self.params.nodes as usize),
            "conv" => (&self.conv, 3 * self.n_conv),
            "force" => (&self.force, 2 * self.params.nodes as usize),
            "out" => (&self.out, 3 * self.params.nodes as usize),
            _ => panic!("unknown buffer {which}"),
        };
        if n == 0 {
            return Vec::new();
        }
        let bytes = self.read_back(self.encoder(), b, (4 * n) as u64);
        bytemuck::cast_slice(&bytes[..4 * n]).to_vec()
    }

    /// Overwrite the current populations and convective history with f32 values
    /// (tests: random input).
    #[doc(hidden)]
    pub fn upload_raw(&mut self, g: &[f32], conv: &[f32]) {
        assert_eq!(g.len(), Q * self.params.nodes as usize);
        self.upload(&self.g[self.cur], bytemuck::cast_slice(g));
        if !conv.is_empty() {
            self.upload(&self.conv, bytemuck::cast_slice(conv));
        }
        self.wait();
    }

    /// Overwrite the whole marker force field `force[2 n + c]` and switch it on (tests).
    #[doc(hidden)]
    pub fn upload_force_field(&mut self, f: &[f32]) {
        assert_eq!(f.len(), 2 * self.params.nodes as usize);
        self.upload(&self.force, bytemuck::cast_slice(f));
        self.set_use_force(true);
        self.wait();
    }

    /// The boundary node list (index order) the boundary kernel runs over.
    pub fn boundary_nodes(&self) -> Vec<u32> {
        let b = self.read_back(
            self.encoder(),
            &self.geo,
            4 * (self.params.off_bnd + self.params.n_bnd) as u64,
        );
        let w: &[u32] = bytemuck::cast_slice(&b);
        w[self.params.off_bnd as usize..].to_vec()
    }

    /// Number of convective history slots (State::extra has 3 per slot).
    pub fn conv_slots(&self) -> usize {
        self.n_conv
    }
}

fn probes(bytes: &[u8], np: usize) -> Vec<Probe> {
    let f: &[f32] = bytemuck::cast_slice(&bytes[..24 * np]);
    (0..np)
        .map(|p| {
            let q = &f[6 * p..6 * p + 6];
            Probe {
                drho: q[0] as f64,
                u: [q[1] as f64, q[2] as f64],
                stress: [q[3] as f64, q[4] as f64, q[5] as f64],
            }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn make_bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    params: &wgpu::Buffer,
    g: &[wgpu::Buffer; 2],
    geo: &wgpu::Buffer,
    conv: &wgpu::Buffer,
    force: &wgpu::Buffer,
    mk: &wgpu::Buffer,
    out: &wgpu::Buffer,
) -> [wgpu::BindGroup; 2] {
    let mk_group = |p: usize| {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("lb"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: g[p].as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: g[1 - p].as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: geo.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: conv.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: force.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 6,
                    resource: mk.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 7,
                    resource: out.as_entire_binding(),
                },
            ],
        })
    };
    [mk_group(0), mk_group(1)]
}

/// Convective history slots per edge node, in the layout of the geometry tables (left
/// ny, right ny, bottom nx, top nx): edges in the order left, right, bottom, top, fluid
/// nodes along each in increasing coordinate. This order defines `State::extra`.
pub fn conv_slots(d: &Domain) -> Vec<Option<usize>> {
    let mut v = Vec::new();
    let mut k = 0;
    for side in Side::ALL {
        let len = if matches!(side, Side::Left | Side::Right) {
            d.ny
        } else {
            d.nx
        };
        for a in 0..len {
            let n = match side {
                Side::Left => d.idx(0, a),
                Side::Right => d.idx(d.nx - 1, a),
                Side::Bottom => d.idx(a, 0),
                Side::Top => d.idx(a, d.ny - 1),
            };
            if d.edge(side) == EdgeBc::Convective && !d.solid[n] {
                v.push(Some(k));
                k += 1;
            } else {
                v.push(None);
            }
        }
    }
    v
}

/// Initial shifted populations (f64), direction-major; zeros on solids.
pub fn initial_populations(d: &Domain) -> Vec<f64> {
    let nodes = d.nx * d.ny;
    let mut g = vec![0.0; Q * nodes];
    for n in 0..nodes {
        if d.solid[n] {
            continue;
        }
        let drho = d.init_drho.as_ref().map_or(0.0, |v| v[n]);
        let u = d.init_u.as_ref().map_or([0.0; 2], |v| v[n]);
        let eq = equilibrium_shifted(drho, u);
        for i in 0..Q {
            g[i * nodes + n] = eq[i];
        }
    }
    g
}

/// Initial convective history: the initial populations of each slot's unknowns.
fn initial_conv(d: &Domain, g: &[f64]) -> Vec<f64> {
    let nodes = d.nx * d.ny;
    let slots = conv_slots(d);
    let mut out = Vec::new();
    let mut idx = 0;
    for side in Side::ALL {
        let len = if matches!(side, Side::Left | Side::Right) {
            d.ny
        } else {
            d.nx
        };
        let nrm = side.inward();
        for a in 0..len {
            if slots[idx].is_some() {
                let n = match side {
                    Side::Left => d.idx(0, a),
                    Side::Right => d.idx(d.nx - 1, a),
                    Side::Bottom => d.idx(a, 0),
                    Side::Top => d.idx(a, d.ny - 1),
                };
                for i in 0..Q {
                    if E[i][0] * nrm[0] + E[i][1] * nrm[1] > 0 {
                        out.push(g[i * nodes + n]);
                    }
                }
            }
            idx += 1;
        }
    }
    out
}

impl Backend for GpuBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "gpu".into(),
            precision: "f32".into(),
            device: format!(
                "{} ({} {})",
                self.summary.name, self.summary.backend, self.summary.device_type
            ),
        }
    }

    fn domain(&self) -> &Domain {
        &self.domain
    }

    fn step(&mut self, n: u64) {
        let mut left = n;
        while left > 0 {
            let k = left.min(STEPS_PER_SUBMIT);
            let mut enc = self.encoder();
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
                for _ in 0..k {
                    self.record_step(&mut pass, self.cur);
                    self.cur ^= 1;
                }
            }
            let idx = self.submit(enc.finish());
            // Bound the work in flight (and the host running ahead) to a few submits.
            self.in_flight.push_back(idx);
            if self.in_flight.len() > MAX_IN_FLIGHT {
                let old = self.in_flight.pop_front().unwrap();
                self.count(|s| s.waits += 1);
                let _ = self.device.poll(wgpu::PollType::Wait {
                    submission_index: Some(old),
                    timeout: None,
                });
            }
            left -= k;
        }
        self.steps += n;
    }

    fn steps_done(&self) -> u64 {
        self.steps
    }

    fn fields(&mut self) -> Fields {
        let nodes = self.params.nodes as usize;
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Fields, nodes as u32);
        }
        let bytes = self.read_back(enc, &self.out, (12 * nodes) as u64);
        let f: &[f32] = bytemuck::cast_slice(&bytes[..12 * nodes]);
        Fields {
            nx: self.domain.nx,
            ny: self.domain.ny,
            drho: f[..nodes].iter().map(|v| *v as f64).collect(),
            ux: f[nodes..2 * nodes].iter().map(|v| *v as f64).collect(),
            uy: f[2 * nodes..].iter().map(|v| *v as f64).collect(),
        }
    }

    fn save_state(&mut self) -> State {
        let g = self.buffer("cur").iter().map(|v| *v as f64).collect();
        let extra = self.buffer("conv").iter().map(|v| *v as f64).collect();
        State {
            step: self.steps,
            g,
            extra,
        }
    }

    fn load_state(&mut self, state: &State) {
        let g: Vec<f32> = state.g.iter().map(|v| *v as f32).collect();
        let c: Vec<f32> = state.extra.iter().map(|v| *v as f32).collect();
        assert_eq!(c.len(), 3 * self.n_conv, "state: convective history length");
        self.upload_raw(&g, &c);
        self.steps = state.step;
    }

    fn snapshot(&mut self) -> crate::backend::Snapshot {
        self.snapshot_impl()
    }

    fn snapshot_into(&mut self, s: &mut crate::backend::Snapshot) {
        self.snapshot_into_impl(s)
    }

    fn restore(&mut self, s: &crate::backend::Snapshot) {
        self.restore_impl(s)
    }

    fn snapshot_state(&mut self, s: &crate::backend::Snapshot) -> State {
        self.snapshot_state_impl(s)
    }

    fn set_marker_forces(&mut self, stencils: &Stencils, forces: &[[f64; 2]]) {
        assert_eq!(stencils.len(), forces.len(), "one force per stencil point");
        self.spread_impl(0, stencils, &[], forces);
    }

    fn interpolate(&mut self, stencils: &Stencils) -> Vec<Probe> {
        self.interpolate_impl(0, stencils, &[])
    }

    fn health(&mut self, rho_band: f64, max_mach: f64) -> Option<crate::run::Breach> {
        self.health_on_device(rho_band, max_mach)
    }

    fn coupled_step(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        probe: &Stencils,
    ) -> Vec<Probe> {
        assert_eq!(spread.len(), forces.len(), "one force per stencil point");
        self.coupled_step_impl(spread, forces, n, probe)
    }
}

/// The stepping pipelines compiled with `NO_FORCE` (see [`GpuBackend::step_uses_force`]).
struct NoForcePipelines {
    sc: wgpu::ComputePipeline,
    bnd: wgpu::ComputePipeline,
    fused: Option<wgpu::ComputePipeline>,
}

/// Pipeline constants of stream_collide and boundary for a domain: the collision
/// operator (TRT's odd rate and prefactor; BGK keeps the shader defaults).
fn step_constants(domain: &Domain) -> Vec<(&'static str, f64)> {
    match domain.collision.kind {
        crate::lattice::CollisionKind::Bgk => Vec::new(),
        crate::lattice::CollisionKind::Trt => {
            let (_, om) = crate::lattice::trt_rates(domain.tau, domain.collision.magic);
            vec![("TRT", 1.0), ("TRT_OM", om), ("TRT_PRE_M", 1.0 - 0.5 * om)]
        }
    }
}

/// One step with the no-force pipelines (bind group already set).
fn record_noforce(b: &GpuBackend, nf: &NoForcePipelines, pass: &mut wgpu::ComputePass<'_>) {
    if let Some(f) = &nf.fused {
        pass.set_pipeline(f);
        let pad = b.params.nodes.div_ceil(WG) * WG;
        let (x, y) = workgroups(pad + b.params.n_bnd);
        pass.dispatch_workgroups(x, y, 1);
        return;
    }
    pass.set_pipeline(&nf.sc);
    let (x, y) = workgroups(b.params.nodes);
    pass.dispatch_workgroups(x, y, 1);
    if b.params.n_bnd > 0 {
        pass.set_pipeline(&nf.bnd);
        let (x, y) = workgroups(b.params.n_bnd);
        pass.dispatch_workgroups(x, y, 1);
    }
}

impl GpuBackend {
    /// Whether the next step runs the pipelines that read a force and add the Guo
    /// term (false: the `NO_FORCE` specialisation, no body force and no marker field).
    pub fn step_uses_force(&self) -> bool {
        !(self.noforce.is_some() && self.params.use_force == 0)
    }
}
