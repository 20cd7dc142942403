//! One backend trait, two implementations: `cpu` (the reference, multithreaded,
//! f32 or f64) and `gpu` (wgpu compute shaders, f32). The driver in `run` only talks to
//! [`Backend`], so both feed the same output code. Both run the same resolved problem,
//! [`plan::Plan`]: the CPU steps it directly, the GPU encodes its buffers from it.
//! Neither backend imports the other; `twins` (tests only) compares them kernel by
//! kernel, with the helpers of `testing` (hidden: public for the integration tests).

use crate::domain::health::{check_limits, Breach};
use crate::domain::{Domain, Fields};
use crate::ib::{Probe, ReadAt, Reads, Stencils};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub mod cpu;
pub mod gpu;
pub mod plan;
#[cfg(test)]
pub(crate) mod test_domains;
#[doc(hidden)]
pub mod testing;
#[cfg(test)]
mod twins;

/// Which backend to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// A hardware GPU adapter if one exists, else the CPU path (never a software rasteriser).
    Auto,
    /// wgpu compute shaders; an error if no adapter exists.
    Gpu,
    /// The multithreaded CPU path.
    Cpu,
}

/// Storage precision of the populations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// 32-bit (shifted populations); the only precision of the GPU backend.
    F32,
    /// 64-bit, the accuracy reference (CPU only).
    F64,
}

/// A snapshot of the populations, for checkpoints and for keeping the last good state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Steps done when taken.
    pub step: u64,
    /// Shifted populations f_i - w_i as f64, direction-major: `g[i * nodes + n]`.
    pub g: Vec<f64>,
    /// Extra per-edge history some boundaries keep (the convective outlet's previous
    /// populations), backend-defined but identical across backends.
    pub extra: Vec<f64>,
}

/// A kept state a backend can return to ([`Backend::snapshot`]), the run's last good
/// state: a host copy on the CPU path, device buffers on the GPU backend (nothing read
/// back until [`Backend::snapshot_state`] asks). The marker force field is not part of
/// it (see `CapsuleSystem::restore_marker_forces`).
#[derive(Debug)]
pub enum Snapshot {
    /// On the host.
    Host(State),
    /// In device buffers of the GPU backend that took it.
    Device(gpu::DeviceSnapshot),
}

impl Snapshot {
    /// Steps done when taken.
    pub fn step(&self) -> u64 {
        match self {
            Snapshot::Host(s) => s.step,
            Snapshot::Device(d) => d.step(),
        }
    }
}

/// What a backend is, for the start-up line and the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BackendInfo {
    /// "cpu" or "gpu".
    pub kind: String,
    /// "f32" or "f64".
    pub precision: String,
    /// Threads (cpu) or adapter name (gpu).
    pub device: String,
}

/// A fluid solver the driver can step, read and couple to markers.
pub trait Backend {
    /// What this backend is.
    fn info(&self) -> BackendInfo;
    /// The problem it runs.
    fn domain(&self) -> &Domain;
    /// Advance `n` steps.
    fn step(&mut self, n: u64);
    /// Steps done since the start (or since the loaded state's step).
    fn steps_done(&self) -> u64;
    /// Macroscopic fields of the current state (a full pass: output steps only).
    fn fields(&mut self) -> Fields;
    /// Copy of the populations.
    fn save_state(&mut self) -> State;
    /// Restore populations saved by `save_state` (from either backend).
    fn load_state(&mut self, state: &State);
    /// Keep the current state as a snapshot. The default is a host copy
    /// ([`Backend::save_state`]); the GPU backend copies its buffers on the device
    /// (one submission, no wait, nothing read back).
    fn snapshot(&mut self) -> Snapshot {
        Snapshot::Host(self.save_state())
    }
    /// Overwrite `s` with the current state, reusing its storage where the backend
    /// can (the GPU backend's device buffers). The default is `*s = self.snapshot()`.
    fn snapshot_into(&mut self, s: &mut Snapshot) {
        *s = self.snapshot();
    }
    /// Make `s` the current state again, bit for bit (populations, boundary history,
    /// step count), as [`Backend::load_state`] of the same state would. A device
    /// snapshot restores on the GPU backend that took it, on the device.
    fn restore(&mut self, s: &Snapshot) {
        match s {
            Snapshot::Host(st) => self.load_state(st),
            Snapshot::Device(_) => {
                panic!("a device snapshot restores only on the GPU backend that took it")
            }
        }
    }
    /// `s` as a host [`State`] (what a checkpoint stores): the GPU backend reads a
    /// device snapshot back.
    fn snapshot_state(&mut self, s: &Snapshot) -> State {
        match s {
            Snapshot::Host(st) => st.clone(),
            Snapshot::Device(_) => {
                panic!("a device snapshot is read back only by the GPU backend that took it")
            }
        }
    }
    /// Set the body force spread from markers: `forces[p]` is distributed over the
    /// nodes of `stencils` point p with its weights, on top of the domain's uniform body
    /// force, and acts on every following step until replaced. Deterministic: the same
    /// input gives the same bits. Only the nodes of the stencils are touched (the
    /// previous spread's nodes are cleared, nothing else).
    fn set_marker_forces(&mut self, stencils: &Stencils, forces: &[[f64; 2]]);
    /// Interpolate the fluid at each point of `stencils` from the current state.
    fn interpolate(&mut self, stencils: &Stencils) -> Vec<Probe>;
    /// The stability check of the current state: the first fluid node (index order)
    /// with a NaN, `|rho - 1| > rho_band` or a Mach number above `max_mach`
    /// (infinite: none), as [`crate::domain::health::check_limits`] finds it on
    /// [`Backend::fields`]. The default does exactly that; the GPU backend reduces on
    /// the device and reads back a few numbers instead of the fields, with the same
    /// answer.
    fn health(&mut self, rho_band: f64, max_mach: f64) -> Option<Breach> {
        let f = self.fields();
        check_limits(self.domain(), &f, rho_band, max_mach)
    }
    /// One coupled step as the membrane side needs it: set the marker forces (as
    /// [`Backend::set_marker_forces`]), advance `n` steps, then interpolate at `probe`
    /// on the new state. The default makes exactly those three calls; the GPU backend
    /// records all of it in one submission and one readback (the one
    /// synchronous wait a coupled step cannot avoid: the next forces depend on these
    /// velocities).
    fn coupled_step(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        probe: &Stencils,
    ) -> Vec<Probe> {
        self.set_marker_forces(spread, forces);
        self.step(n);
        self.interpolate(probe)
    }
    /// [`Backend::coupled_step`] with host work that the fluid step does not need:
    /// `side` runs once, given the domain and the host threads it may use, and returns
    /// the stencils to interpolate at after the `n` steps (`None`: the marker forces
    /// are set and the steps run, nothing is interpolated, and the result is `None`).
    /// The default runs `side` first, on [`Backend::host_run`]'s threads, and then
    /// makes the calls of [`Backend::coupled_step`]; the CPU backend hands `side` to
    /// one of its threads (alone) while the others start the fluid step (that thread
    /// joins the step when done); the GPU backend runs it on its host threads while
    /// the device steps. Either way the same calls on the same state: same bits.
    fn coupled_step_with(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        side: &SideStencils,
    ) -> Option<(Stencils, Vec<Probe>)> {
        let run = |job: &(dyn Fn(usize) + Sync)| self.host_run(job);
        let host = HostThreads {
            threads: self.host_threads(),
            run: &run,
        };
        match side(self.domain(), host) {
            Some(probe) => {
                let q = self.coupled_step(spread, forces, n, &probe);
                Some((probe, q))
            }
            None => {
                self.set_marker_forces(spread, forces);
                self.step(n);
                None
            }
        }
    }
    /// [`Backend::interpolate`] of stencils built at the points `at` (in their
    /// order): a backend may weigh the points itself from their positions (the GPU
    /// backend, with the `mls` and `peskin4` kernels), with the same result within its
    /// precision.
    /// The default is [`Backend::interpolate`].
    fn interpolate_at(&mut self, stencils: &Stencils, at: ReadAt<'_>) -> Vec<Probe> {
        let _ = at;
        self.interpolate(stencils)
    }
    /// [`Backend::coupled_step_with`] whose `side` builds its stencils at the points
    /// `at` (in their order), known before the step: the GPU backend then uploads 8
    /// bytes a point instead of the stencils (and the nodes of the points whose
    /// support changed, whose stencils it builds) and submits the step before running
    /// `side`, which then runs while the device steps. The default is
    /// [`Backend::coupled_step_with`] (the same calls, the same bits).
    fn coupled_step_at(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        at: ReadAt<'_>,
        side: &SideStencils,
    ) -> Option<(Stencils, Vec<Probe>)> {
        let _ = at;
        self.coupled_step_with(spread, forces, n, side)
    }
    /// Whether [`Backend::coupled_step_overlapped`] overlaps its host work with the
    /// fluid step (the CPU backend). False (the default): it makes its calls one after
    /// the other, and [`Backend::coupled_step_with`] serves a membrane better (on the
    /// GPU, one round trip per step).
    fn overlaps_host_work(&self) -> bool {
        false
    }
    /// One coupled step for a membrane that reads the fluid before it knows its
    /// forces: interpolate at `read` on the current state (`reads`: the values each
    /// point needs; the others may come back as zeros), hand that to `host`, which
    /// returns the marker forces to spread with `spread` (`None`: stop), set them, run
    /// `side` (whose read stencils the result holds; the CPU backend prepares its
    /// spread stencils for the next call, which finds them by identity) and step
    /// once. The default makes these calls in this order. The CPU backend
    /// makes them on one thread, the new force spread into a second field, while the
    /// others step the row bands that neither `read`, `spread` nor the force now in
    /// the lattice touch; the bands they touch wait for the new force. The same
    /// calls on the same state, so the same bits. When `host` stops, the step is not
    /// counted, but the CPU backend's free bands may have stepped: the populations are
    /// then unspecified, and a caller that goes on restores a saved state (as
    /// `capflow run` does after a membrane failure).
    fn coupled_step_overlapped(
        &mut self,
        read: &Arc<Stencils>,
        reads: Reads,
        spread: &Arc<Stencils>,
        host: &HostWork,
        side: &SideWork,
    ) -> Overlapped {
        // every value at every point, whatever `reads` leaves out
        let _ = reads;
        let q = self.interpolate(read);
        let Some(f) = host(q) else {
            return Overlapped::Stopped;
        };
        self.set_marker_forces(spread, &f);
        let next = side(self.domain());
        self.step(1);
        Overlapped::Stepped(next.map(|n| Arc::new(n.read)))
    }
    /// Wall time spent so far in the side jobs of coupled steps on a thread of the
    /// backend's own, beside the fluid step: on the CPU, the membrane work of
    /// [`Backend::coupled_step_overlapped`] (reading, forces, spreading, the next
    /// stencils) or the next stencils of [`Backend::coupled_step_with`]. `None` where
    /// the host runs them before the fluid step instead (the GPU). With `T` threads
    /// and a fluid step of `F`, a side job of `S` per step and an even split of all
    /// the work make a coupled step `1 + S / (T F)` times the fluid step.
    fn side_job_time(&self) -> Option<std::time::Duration> {
        None
    }
    /// Host threads [`Backend::host_run`] spreads work over (1: serial).
    fn host_threads(&self) -> usize {
        1
    }
    /// Run `job(id)` for every `id` in `0..host_threads()` and wait for all: lets the
    /// membrane side use the CPU backend's thread pool between fluid steps (the pool is
    /// idle then). The default runs `job(0)` on the caller.
    fn host_run(&self, job: &(dyn Fn(usize) + Sync)) {
        job(0)
    }
}

/// The host threads a side job may spread its work over
/// ([`Backend::coupled_step_with`]).
#[derive(Clone, Copy)]
pub struct HostThreads<'a> {
    /// Threads, the caller's included (1: serial).
    pub threads: usize,
    /// Calls `job(id)` for every `id` in `0..threads` and waits for all.
    #[allow(clippy::type_complexity)] // the pool's job signature, spelled out
    pub run: &'a dyn Fn(&(dyn Fn(usize) + Sync)),
}

impl HostThreads<'static> {
    /// One thread: the caller's.
    pub fn serial() -> Self {
        fn run(job: &(dyn Fn(usize) + Sync)) {
            job(0)
        }
        HostThreads {
            threads: 1,
            run: &run,
        }
    }
}

/// Host work beside a coupled step that the fluid step does not need, given the
/// domain and the host threads it may use: the stencils to interpolate at after the
/// steps ([`Backend::coupled_step_with`]).
pub type SideStencils<'a> = dyn Fn(&Domain, HostThreads<'_>) -> Option<Stencils> + Sync + 'a;

/// The membrane's host work in [`Backend::coupled_step_overlapped`]: from the fluid
/// read at the points, the marker forces to spread (`None`: stop).
pub type HostWork<'a> = dyn Fn(Vec<Probe>) -> Option<Vec<[f64; 2]>> + Sync + 'a;

/// Host work beside an overlapped coupled step that the fluid step does not need,
/// given the domain: the next step's stencils, if it built them
/// ([`Backend::coupled_step_overlapped`]).
pub type SideWork<'a> = dyn Fn(&Domain) -> Option<NextStencils> + Sync + 'a;

/// The stencils a [`SideWork`] built for the next coupled step.
#[derive(Debug, Clone)]
pub struct NextStencils {
    /// The points to read at (the next step's `read`).
    pub read: Stencils,
    /// The markers to spread with (the next step's `spread`), if known: the CPU
    /// backend then works out where their entries lie in its force field on the side
    /// thread too, not before the next step's hand-over.
    pub spread: Option<Arc<Stencils>>,
}

/// What [`Backend::coupled_step_overlapped`] did.
#[derive(Debug)]
pub enum Overlapped {
    /// `host` stopped it: the step is not counted (see the method for the state).
    Stopped,
    /// The step ran; the stencils `side` built, if it built any (the next step's
    /// `read`: the CPU backend then has their nodes numbered already).
    Stepped(Option<Arc<Stencils>>),
}

/// Why a backend could not be created.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// `--backend gpu` (or auto's choice) found no usable adapter or failed to start.
    #[error("GPU backend: {0}")]
    Gpu(String),
    /// A combination the backends do not offer.
    #[error("{0}")]
    Unsupported(String),
}

/// Threads the CPU path uses by default: all the cores there are.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Refuse a backend and precision that can never run together (f64 on the GPU), before
/// anything is started.
pub fn check_request(kind: BackendKind, precision: Precision) -> Result<(), BackendError> {
    if kind == BackendKind::Gpu && precision == Precision::F64 {
        return Err(BackendError::Unsupported(
            "the GPU backend stores f32 only (WGSL has no f64); use --backend cpu for f64".into(),
        ));
    }
    Ok(())
}

/// Create the backend asked for, with a sentence saying which one and why.
pub fn create(
    kind: BackendKind,
    precision: Precision,
    domain: &Domain,
    threads: usize,
) -> Result<(Box<dyn Backend>, String), BackendError> {
    let cpu = |why: String| -> (Box<dyn Backend>, String) {
        let b: Box<dyn Backend> = match precision {
            Precision::F32 => Box::new(cpu::CpuBackend::<f32>::new(domain, threads)),
            Precision::F64 => Box::new(cpu::CpuBackend::<f64>::new(domain, threads)),
        };
        let info = b.info();
        (
            b,
            format!("cpu ({}, {}): {why}", info.precision, info.device),
        )
    };
    match kind {
        BackendKind::Cpu => Ok(cpu("asked for with --backend cpu".into())),
        BackendKind::Gpu | BackendKind::Auto => {
            check_request(kind, precision)?;
            if precision == Precision::F64 {
                return Ok(cpu("f64 asked for, which only the CPU path offers".into()));
            }
            let sel = gpu::select(kind).map_err(|e| BackendError::Gpu(e.to_string()))?;
            match sel.choice {
                gpu::Choice::Gpu(adapter) => {
                    // (the host side's threads: the membrane work beside the device;
                    // a software adapter's device is these cores, which host threads
                    // would only take from it)
                    let hardware = gpu::AdapterSummary::of(&adapter).hardware;
                    let opts = gpu::GpuOptions {
                        host_threads: if hardware { threads } else { 1 },
                        ..Default::default()
                    };
                    let b = gpu::GpuBackend::with_options(domain, &adapter, opts)
                        .map_err(|e| BackendError::Gpu(e.to_string()))?;
                    Ok((Box::new(b), sel.reason))
                }
                gpu::Choice::Cpu => Ok(cpu(sel.reason)),
            }
        }
    }
}
