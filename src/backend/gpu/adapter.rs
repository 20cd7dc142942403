//! Adapter discovery and backend selection for `capflow info` and
//! `--backend auto|gpu|cpu`.
//!
//! Rules: `auto` takes a hardware GPU (discrete, then integrated) on Vulkan, else the
//! CPU path; it never takes a software rasteriser (lavapipe/llvmpipe, device type Cpu)
//! nor the GL fallback. `gpu` takes the best Vulkan adapter, a software one included
//! (so tests and CI can run the kernels on lavapipe), and is a typed error when there
//! is none. `cpu` is the CPU path.

use crate::backend::BackendKind;
use serde::Serialize;

/// One adapter as `capflow info` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdapterSummary {
    /// Adapter name (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)").
    pub name: String,
    /// Graphics API: "Vulkan", "Gl", ...
    pub backend: String,
    /// "DiscreteGpu", "IntegratedGpu", "VirtualGpu", "Cpu", "Other".
    pub device_type: String,
    /// Driver name and info.
    pub driver: String,
    /// Largest buffer.
    pub max_buffer_size: u64,
    /// Largest storage buffer binding.
    pub max_storage_buffer_binding_size: u64,
    /// Storage buffers per shader stage.
    pub max_storage_buffers_per_shader_stage: u32,
    /// Workgroups per dispatch dimension.
    pub max_compute_workgroups_per_dimension: u32,
    /// Invocations per workgroup.
    pub max_compute_invocations_per_workgroup: u32,
    /// Whether GPU timestamp queries are available.
    pub timestamp_query: bool,
    /// Hardware GPU (discrete or integrated), the only kind `auto` takes.
    pub hardware: bool,
}

impl AdapterSummary {
    /// Summary of a wgpu adapter.
    pub fn of(adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let l = adapter.limits();
        Self {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            max_buffer_size: l.max_buffer_size,
            max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
            max_storage_buffers_per_shader_stage: l.max_storage_buffers_per_shader_stage,
            max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
            max_compute_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
            timestamp_query: adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY),
            hardware: is_hardware(&info),
        }
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} [{} / {}] driver: {}; max buffer {} MiB, max storage binding {} MiB, \
             {} storage buffers/stage, {} workgroups/dim, {} invocations/workgroup, \
             timestamps: {}",
            self.name,
            self.backend,
            self.device_type,
            if self.driver.is_empty() {
                "?"
            } else {
                &self.driver
            },
            self.max_buffer_size >> 20,
            self.max_storage_buffer_binding_size >> 20,
            self.max_storage_buffers_per_shader_stage,
            self.max_compute_workgroups_per_dimension,
            self.max_compute_invocations_per_workgroup,
            if self.timestamp_query { "yes" } else { "no" }
        )
    }
}

/// Errors of adapter selection and GPU backend creation.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// `--backend gpu` and no Vulkan adapter.
    #[error("--backend gpu: no Vulkan GPU adapter found{}", found_list(.found))]
    NoAdapter {
        /// Adapters of other APIs that were found (not used).
        found: Vec<AdapterSummary>,
    },
    /// The adapter refused a device.
    #[error("could not create a device on {adapter}: {source}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// wgpu's error.
        source: wgpu::RequestDeviceError,
    },
    /// A shader or pipeline failed to build (a bug: shaders are validated in tests).
    #[error("GPU pipeline error: {0}")]
    Pipeline(String),
    /// The lattice does not fit the adapter's limits.
    #[error("lattice too large for the adapter: {0}")]
    TooLarge(String),
}

fn found_list(found: &[AdapterSummary]) -> String {
    if found.is_empty() {
        " (none at all; install a Vulkan driver, e.g. mesa-vulkan-drivers for lavapipe, or use --backend cpu)".into()
    } else {
        let names: Vec<String> = found
            .iter()
            .map(|a| format!("{} [{}]", a.name, a.backend))
            .collect();
        format!(" (only: {}; use --backend cpu)", names.join(", "))
    }
}

fn is_hardware(info: &wgpu::AdapterInfo) -> bool {
    matches!(
        info.device_type,
        wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu
    )
}

/// A wgpu instance restricted to the given APIs (environment overrides ignored, so the
/// choice is ours).
pub(crate) fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    wgpu::Instance::new(desc)
}

/// The APIs the GPU backend runs on: Vulkan, Metal (macOS), DX12 (Windows); each is
/// compiled in only on its platforms, so this is Vulkan alone on Linux.
pub(crate) const COMPUTE_BACKENDS: wgpu::Backends = wgpu::Backends::VULKAN
    .union(wgpu::Backends::METAL)
    .union(wgpu::Backends::DX12);

/// Adapters of [`COMPUTE_BACKENDS`], best first: by device type (discrete,
/// integrated, virtual, other, software), then the platform's own API (Metal, then Vulkan, then DX12; a
/// Windows GPU is listed by both Vulkan and DX12).
pub(crate) fn compute_adapters() -> Vec<wgpu::Adapter> {
    let inst = instance(COMPUTE_BACKENDS);
    let mut v = pollster::block_on(inst.enumerate_adapters(COMPUTE_BACKENDS));
    let api = |b: wgpu::Backend| match b {
        wgpu::Backend::Metal => 0,
        wgpu::Backend::Vulkan => 1,
        wgpu::Backend::Dx12 => 2,
        _ => 3,
    };
    v.sort_by_key(|a| {
        let i = a.get_info();
        (rank(&i), api(i.backend))
    });
    v
}

fn rank(info: &wgpu::AdapterInfo) -> u8 {
    match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// Every adapter found (Vulkan, Metal, DX12 first, then GL), for `capflow info`.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let mut out: Vec<AdapterSummary> = compute_adapters().iter().map(AdapterSummary::of).collect();
    let inst = instance(wgpu::Backends::GL);
    for a in pollster::block_on(inst.enumerate_adapters(wgpu::Backends::GL)) {
        out.push(AdapterSummary::of(&a));
    }
    out
}

/// What `select` chose.
pub enum Choice {
    /// Run the GPU backend on this adapter.
    Gpu(wgpu::Adapter),
    /// Run the CPU path.
    Cpu,
}

/// The outcome of backend selection with a sentence for the start-up line.
pub struct Selection {
    /// The backend to run.
    pub choice: Choice,
    /// Summary of the adapter taken, if any.
    pub adapter: Option<AdapterSummary>,
    /// Human sentence: which backend and why.
    pub reason: String,
}

impl Selection {
    /// True when the GPU backend was chosen.
    pub fn is_gpu(&self) -> bool {
        matches!(self.choice, Choice::Gpu(_))
    }
}

/// Resolve `--backend auto|gpu|cpu` (see the module doc for the rules).
pub fn select(kind: BackendKind) -> Result<Selection, GpuError> {
    match kind {
        BackendKind::Cpu => Ok(Selection {
            choice: Choice::Cpu,
            adapter: None,
            reason: "CPU backend: requested with --backend cpu.".into(),
        }),
        BackendKind::Auto => {
            let adapters = compute_adapters();
            if let Some(a) = adapters.iter().find(|a| is_hardware(&a.get_info())) {
                let s = AdapterSummary::of(a);
                let reason = format!(
                    "GPU backend on {} ({} {}): --backend auto takes a hardware GPU when one exists.",
                    s.name, s.backend, s.device_type
                );
                return Ok(Selection {
                    choice: Choice::Gpu(a.clone()),
                    adapter: Some(s),
                    reason,
                });
            }
            let why = if adapters.is_empty() {
                "no Vulkan, Metal or DX12 adapter was found".to_string()
            } else {
                let names: Vec<String> = adapters
                    .iter()
                    .map(|a| {
                        let i = a.get_info();
                        format!("{} ({:?})", i.name, i.device_type)
                    })
                    .collect();
                format!(
                    "only software adapters were found ({}), which are slower than the CPU path",
                    names.join(", ")
                )
            };
            Ok(Selection {
                choice: Choice::Cpu,
                adapter: None,
                reason: format!(
                    "CPU backend: --backend auto found no hardware GPU: {why} (use --backend gpu to force one)."
                ),
            })
        }
        BackendKind::Gpu => {
            let adapters = compute_adapters();
            match adapters.into_iter().next() {
                Some(a) => {
                    let s = AdapterSummary::of(&a);
                    let reason = if s.hardware {
                        format!(
                            "GPU backend on {} ({} {}): requested with --backend gpu.",
                            s.name, s.backend, s.device_type
                        )
                    } else {
                        format!(
                            "GPU backend on {} ({} {}): requested with --backend gpu; this is a \
                             software adapter (correct but slow), the only one found.",
                            s.name, s.backend, s.device_type
                        )
                    };
                    Ok(Selection {
                        choice: Choice::Gpu(a),
                        adapter: Some(s),
                        reason,
                    })
                }
                None => {
                    let inst = instance(wgpu::Backends::GL);
                    let found = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::GL))
                        .iter()
                        .map(AdapterSummary::of)
                        .collect();
                    Err(GpuError::NoAdapter { found })
                }
            }
        }
    }
}

/// The text of `capflow info`'s adapter section.
pub fn describe_adapters() -> String {
    let list = list_adapters();
    if list.is_empty() {
        return "GPU adapters: none found (the GPU backend is unavailable; --backend auto uses the CPU path)\n".into();
    }
    let mut s = String::from("GPU adapters:\n");
    for (k, a) in list.iter().enumerate() {
        let note = if a.backend == "Gl" {
            " (not used: GL fallback)"
        } else if !a.hardware {
            " (software: used only with --backend gpu)"
        } else {
            ""
        };
        s.push_str(&format!("  [{k}] {a}{note}\n"));
    }
    s
}
