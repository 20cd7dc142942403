//! One backend trait, two implementations: `cpu` (the reference, multithreaded,
//! f32 or f64) and `gpu` (wgpu compute shaders, f32). The driver in `run` only talks to
//! [`Backend`], so both feed the same output code. Both run the same resolved problem,
//! [`plan::Plan`]: the CPU steps it directly, the GPU encodes its buffers from it.
//! Neither backend imports the other; `twins` (tests only) compares them kernel by
//! kernel, with the helpers of `testing` (hidden: public for the integration tests).
//!
//! The trait is the fluid: step, fields, state and snapshots, spreading marker
//! forces, reading at points, the health check, and one hook to run host work beside
//! a step ([`Backend::step_beside`], with the host threads of [`Backend::host`]).
//! Which exchange a membrane asks for, and when, is `membrane::coupling`'s policy.

use crate::domain::health::{check_limits, Breach};
use crate::domain::{Domain, Fields};
use crate::ib::{Probe, ReadAt, Stencils};
pub use beside::{Beside, Besides, Done, Host, HostPool, Serial};
use serde::{Deserialize, Serialize};

pub mod beside;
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
    /// [`Backend::interpolate`] of stencils built at the points `at` (in their
    /// order): a backend may weigh the points itself from their positions (the GPU
    /// backend, with the `mls` and `peskin4` kernels), with the same result within its
    /// precision.
    /// The default is [`Backend::interpolate`].
    fn interpolate_at(&mut self, stencils: &Stencils, at: ReadAt<'_>) -> Vec<Probe> {
        let _ = at;
        self.interpolate(stencils)
    }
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
    /// The host threads this backend lends the membrane side between and beside its
    /// steps, and what [`Backend::step_beside`] overlaps. The default: the caller's
    /// thread, nothing overlapped.
    fn host(&self) -> Host<'_> {
        Host {
            pool: &Serial,
            overlaps_read_first: false,
        }
    }
    /// A fluid step with its marker exchange and host work beside it (see [`Beside`]
    /// for each shape). The default makes the calls one after the other
    /// ([`beside::serially`]); a backend that runs them otherwise gives the same bits.
    fn step_beside(&mut self, job: Beside<'_>) -> Besides {
        beside::serially(self, job)
    }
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
