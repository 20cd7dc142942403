//! GPU backend: wgpu compute shaders (WGSL in `shaders/`), f32 shifted populations kept
//! on the GPU, structure of arrays `g[i * nodes + n]`, double-buffered pull (a step
//! reads buffer `cur` and writes the other). See docs/KERNELS.md for the contract.
//!
//! - **Kernels** (one WGSL file each, all prefixed by `lattice::wgsl_prelude()`,
//!   `params::wgsl_constants()` and `shaders/common.wgsl`, one bind group layout for
//!   all): `stream_collide` (bulk
//!   nodes: straight pull + BGK + Guo, written out per direction), `boundary` (the
//!   boundary node list: a pull table encoded from the neutral
//!   [`crate::backend::plan::Plan`] the CPU path runs, then the open-edge rules and
//!   the same collision), `fields` (output steps only: a lean bulk entry plus a
//!   boundary-list entry), `spread` and `interpolate` (markers).
//! - **A step** is two dispatches (bulk, then boundary list) in a compute pass that
//!   holds `STEPS_PER_SUBMIT` steps; at most `MAX_IN_FLIGHT` submits are in
//!   flight. `GpuOptions::fused_step` runs it as one dispatch instead (bulk and
//!   boundary workgroups side by side, no barrier between them); the benchmark
//!   measures both (the ratio: BENCHMARKS.md, "The fused GPU step").
//! - **Transfers**: nothing leaves the GPU unless asked. `fields()` and
//!   `interpolate()` do one readback each. Marker coupling keeps two packs on the
//!   device, the spread's (`markers`: forces, offsets, stencils, gather map) and the
//!   read's (`reads`: per point its offset, stencils); while their nodes stay the
//!   same only the forces and the points' offsets go up. The device computes the
//!   weights of the `mls` and `peskin4` kernels itself, whole supports and those
//!   walls or solids cut (`weights`, `shaders/mls.wgsl`); other kernels upload them.
//! - **The coupled step** ([`Backend::step_beside`]'s [`Beside::ReadAfter`], what
//!   the `Newton` capsule coupling asks for; `coupled`): spread, n steps and the
//!   interpolation at the next step's points in one submission and one readback: 1
//!   submission, 1 wait and 4 dispatches per coupled step (the separate calls take 3-4
//!   and 2-3). The step is submitted before the host's side job, which runs while
//!   the device steps: the read is put in place from the next points (only the
//!   points whose support changed get their stencils built first).
//! - **The stability check** ([`Backend::health`], `health`): a reduction over the
//!   fields on the device with its own small bind group; 4 bytes come back instead of
//!   the fields.
//! - [`GpuBackend::queue_stats`] counts submissions, waits, dispatches and bytes each
//!   way.
//! - **Deterministic spreading** is a gather: per touched node, its contributions
//!   summed in marker order from a CPU-built inverse map (see `shaders/spread.wgsl`
//!   for why not fixed-point atomics). Same input, same bits; the CPU's f32
//!   accumulation order.
//! - Parameter structs (`Params`, `MarkerHeader`) are defined once in
//!   `params` and mirrored in WGSL; tests check them against naga's reflection.
//!   The constants both sides use (edge codes, node flags, buffer layouts) are
//!   generated from `params` into every kernel's source.
//!
//! Files: `device` (device, pipelines, bind groups, a step's dispatches), `geometry`
//! (the buffers encoded from the plan), `markers` (marker packing, spread and
//! interpolate), `reads` (the interpolation's pack), `weights` (where each point's
//! weights come from: computed on the device or uploaded), `queue`
//! (transfers and their counts), `coupled` (the coupled step),
//! `health` (the stability reduction), `timing` (what `capflow bench` times on the
//! device: a kernel alone, timestamped passes, buffer copies), `test_hooks` (`cfg(test)` only: run one kernel
//! alone, read any buffer, for the per-kernel twin tests in `backend::twins`); this
//! file holds the backend and its [`Backend`] implementation.

mod adapter;
mod coupled;
mod device;
mod geometry;
mod health;
mod markers;
mod params;
mod queue;
mod reads;
mod snapshot;
#[cfg(test)]
mod test_hooks;
mod timing;
mod weights;

pub use adapter::{
    describe_adapters, list_adapters, select, AdapterSummary, Choice, GpuError, Selection,
};
use params::Params;
pub use params::{shader_source, Kernel, CELL_WGSL};
pub use queue::QueueStats;
pub use snapshot::DeviceSnapshot;

use crate::backend::{Backend, BackendInfo, Beside, Besides, Host, State};
use crate::domain::{Domain, Fields};
use crate::ib::{Probe, ReadAt, Stencils};
use crate::lattice::Q;
use device::storage;
use wgpu::util::DeviceExt;

/// Steps encoded per submit of [`Backend::step`]: lavapipe gets slow with encoders of
/// hundreds of passes.
pub const STEPS_PER_SUBMIT: u64 = 32;
/// Submits of `step` allowed in flight before the host waits for the oldest.
pub(crate) const MAX_IN_FLIGHT: usize = 3;

/// Construction options.
#[derive(Default)]
pub struct GpuOptions {
    /// Rewrites a kernel's full WGSL source before compilation: the in-crate tests
    /// build perturbed kernels with it to show their comparisons can fail.
    #[cfg(test)]
    #[allow(clippy::type_complexity)]
    pub(crate) shader_patch: Option<Box<dyn Fn(Kernel, String) -> String>>,
    /// Run a step as one dispatch (entry `fused` of stream_collide.wgsl: bulk and
    /// boundary workgroups side by side) instead of two (bulk, then boundary).
    pub fused_step: bool,
    /// Host threads for the membrane side's work (the caller counts as one; 0: one
    /// per core): stencils built by the backend or through [`Backend::host`].
    pub host_threads: usize,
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
    mk_read: wgpu::Buffer,
    pub(crate) out: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    pipes: device::Pipelines,
    pub(crate) bind: [wgpu::BindGroup; 2],
    /// As `bind`, with the interpolation's marker buffer `mk_read` at binding 6.
    bind_read: [wgpu::BindGroup; 2],
    pub(crate) cur: usize,
    steps: u64,
    pub(crate) n_conv: usize,
    pub(crate) prev_touched: Vec<u32>,
    /// What `mk` holds of the last spread (`markers::Resident`).
    spread_resident: Option<markers::Resident>,
    /// The weight sources of the next spread's stencils, worked out beside the step
    /// whose side job built them (held, so that their address is theirs until used).
    next_spread: Option<(std::sync::Arc<Stencils>, Option<weights::SpreadWeights>)>,
    /// What `mk_read` holds of the last read.
    read_resident: Option<markers::Resident>,
    in_flight: std::collections::VecDeque<wgpu::SubmissionIndex>,
    staging: std::cell::RefCell<Option<wgpu::Buffer>>,
    health: health::Health,
    stats: std::cell::Cell<QueueStats>,
    /// The host side's threads ([`GpuOptions::host_threads`]).
    host: crate::backend::cpu::pool::Pool,
}

impl GpuBackend {
    /// A GPU backend for `domain` on `adapter` (from [`select`]).
    pub fn new(domain: &Domain, adapter: &wgpu::Adapter) -> Result<Self, GpuError> {
        Self::with_options(domain, adapter, GpuOptions::default())
    }

    /// As [`GpuBackend::new`], with options.
    pub fn with_options(
        domain: &Domain,
        adapter: &wgpu::Adapter,
        opts: GpuOptions,
    ) -> Result<Self, GpuError> {
        let summary = AdapterSummary::of(adapter);
        let (device, queue) = device::request(adapter, &summary)?;
        let (nx, ny) = (domain.nx, domain.ny);
        let nodes = nx * ny;
        let pop_bytes = (Q * nodes * 4) as u64;
        if pop_bytes > summary.max_storage_buffer_binding_size {
            return Err(GpuError::TooLarge(format!(
                "{nx} x {ny}: {pop_bytes} bytes of populations > max storage binding {}",
                summary.max_storage_buffer_binding_size
            )));
        }
        let geo = geometry::Geometry::encode(domain);
        let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&geo.params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let none = wgpu::BufferUsages::empty();
        let g0 = bytemuck::cast_slice(&geo.g0);
        let g = [
            storage(&device, "g0", g0, none),
            storage(&device, "g1", g0, none),
        ];
        let geo_buf = storage(&device, "geo", bytemuck::cast_slice(&geo.words), none);
        let conv = storage(&device, "conv_prev", bytemuck::cast_slice(&geo.conv0), none);
        let force = storage(&device, "force", &vec![0u8; 8 * nodes], none);
        let mk = storage(&device, "markers", &vec![0u8; 4096], none);
        let mk_read = storage(&device, "markers read", &vec![0u8; 4096], none);
        let out = storage(&device, "out", &vec![0u8; 12 * nodes], none);
        let layout = device::layout(&device);
        let pipes = device::Pipelines::build(&device, &layout, domain, &opts);
        let bufs = |m| [&params_buf, &g[0], &g[1], &geo_buf, &conv, &force, m, &out];
        let bind = device::bind_groups(&device, &layout, bufs(&mk));
        let bind_read = device::bind_groups(&device, &layout, bufs(&mk_read));
        let health = health::Health::new(&device, &out);
        let host = crate::backend::cpu::pool::Pool::new(opts.host_threads);
        Ok(Self {
            domain: domain.clone(),
            device,
            queue,
            summary,
            params: geo.params,
            params_buf,
            g,
            geo: geo_buf,
            conv,
            force,
            mk,
            mk_read,
            out,
            layout,
            pipes,
            bind,
            bind_read,
            cur: 0,
            steps: 0,
            n_conv: geo.n_conv,
            prev_touched: Vec::new(),
            spread_resident: None,
            next_spread: None,
            read_resident: None,
            in_flight: Default::default(),
            staging: Default::default(),
            health,
            stats: Default::default(),
            host,
        })
    }

    /// Rebuild the bind groups after a buffer was replaced (grown).
    fn rebind(&mut self) {
        self.health.rebind(&self.device, &self.out);
        let b = |m| {
            [
                &self.params_buf,
                &self.g[0],
                &self.g[1],
                &self.geo,
                &self.conv,
                &self.force,
                m,
                &self.out,
            ]
        };
        self.bind = device::bind_groups(&self.device, &self.layout, b(&self.mk));
        self.bind_read = device::bind_groups(&self.device, &self.layout, b(&self.mk_read));
    }

    /// [`crate::ib::build_stencils`] of `pts` on the host threads.
    fn build_on_pool(
        &self,
        kernel: crate::ib::TransferKernel,
        pts: &[[f64; 2]],
    ) -> Result<Stencils, crate::ib::IbError> {
        let run = |job: &(dyn Fn(usize) + Sync)| self.host.run(job);
        let threads = self.host.threads();
        crate::ib::build_stencils_parallel(kernel, pts, &self.domain, threads, &run)
    }

    /// Whether the next step runs the pipelines that read a force and add the Guo
    /// term (false: the `NO_FORCE` specialisation, no body force and no marker field).
    pub fn step_uses_force(&self) -> bool {
        !(self.pipes.has_noforce() && self.params.use_force == 0)
    }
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
        self.spread_impl(stencils, forces);
    }

    fn interpolate(&mut self, stencils: &Stencils) -> Vec<Probe> {
        self.interpolate_impl(stencils, None)
    }

    fn interpolate_at(&mut self, stencils: &Stencils, at: ReadAt<'_>) -> Vec<Probe> {
        self.interpolate_impl(stencils, Some(at))
    }

    fn health(&mut self, rho_band: f64, max_mach: f64) -> Option<crate::domain::health::Breach> {
        self.health_on_device(rho_band, max_mach)
    }

    fn host(&self) -> Host<'_> {
        Host {
            pool: &self.host,
            overlaps_read_first: false,
        }
    }

    fn step_beside(&mut self, job: Beside<'_>) -> Besides {
        let done = match job {
            Beside::ReadAfter(j) => self.read_after(j),
            Beside::ReadFirst(_) => return crate::backend::beside::serially(self, job),
        };
        Besides {
            done,
            side_time: None,
        }
    }
}
