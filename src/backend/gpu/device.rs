//! Device setup: the logical device and queue, buffers, the one bind group layout of
//! every lattice kernel, the compute pipelines (with the collision operator and
//! `NO_FORCE` as pipeline constants), and the recording of a step's dispatches.

use super::params::{self, Kernel, WORKGROUP};
use super::{AdapterSummary, GpuBackend, GpuError, GpuOptions};
use crate::domain::Domain;
use wgpu::util::DeviceExt;

/// The logical device and queue on `adapter` (timestamp queries where offered).
pub(super) fn request(
    adapter: &wgpu::Adapter,
    summary: &AdapterSummary,
) -> Result<(wgpu::Device, wgpu::Queue), GpuError> {
    let mut features = wgpu::Features::empty();
    if summary.timestamp_query {
        features |= wgpu::Features::TIMESTAMP_QUERY;
    }
    pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("capflow"),
        required_features: features,
        required_limits: adapter.limits(),
        ..Default::default()
    }))
    .map_err(|source| GpuError::Device {
        adapter: summary.name.clone(),
        source,
    })
}

/// A storage buffer holding `data` (at least 16 bytes: bindings must be non-empty).
pub(super) fn storage(
    device: &wgpu::Device,
    label: &str,
    data: &[u8],
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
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

/// Workgroups (x, y) covering `count` threads (y > 1 beyond 65535 groups).
pub(super) fn workgroups(count: u32) -> (u32, u32) {
    let groups = count.div_ceil(WORKGROUP).max(1);
    let x = groups.min(65535);
    (x, groups.div_ceil(x))
}

/// The bind group layout every lattice kernel shares (bindings of common.wgsl).
pub(super) fn layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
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
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
    })
}

/// The bind groups reading `g[0]` (parity 0) and `g[1]` (parity 1). `bufs` are the
/// bindings 0..8 for parity 0: params, g0, g1, geo, conv, force, markers, out.
pub(super) fn bind_groups(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    bufs: [&wgpu::Buffer; 8],
) -> [wgpu::BindGroup; 2] {
    let group = |p: usize| {
        let mut order = bufs;
        if p == 1 {
            order.swap(1, 2);
        }
        let entries: Vec<wgpu::BindGroupEntry<'_>> = order
            .iter()
            .enumerate()
            .map(|(k, buf)| wgpu::BindGroupEntry {
                binding: k as u32,
                resource: buf.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("lb"),
            layout,
            entries: &entries,
        })
    };
    [group(0), group(1)]
}

/// The stepping pipelines compiled with `NO_FORCE` (see [`GpuBackend::step_uses_force`]).
pub(super) struct NoForcePipelines {
    sc: wgpu::ComputePipeline,
    bnd: wgpu::ComputePipeline,
    fused: Option<wgpu::ComputePipeline>,
}

/// The compute pipelines of a backend.
pub(super) struct Pipelines {
    /// Entry `main` of each kernel, in [`Kernel::ALL`] order.
    main: Vec<wgpu::ComputePipeline>,
    /// Entry `fused` of stream_collide (`GpuOptions::fused_step`).
    fused: Option<wgpu::ComputePipeline>,
    /// Stepping pipelines built with NO_FORCE (no force reads, no Guo term), used
    /// while no force acts: present when the domain has no body force.
    noforce: Option<NoForcePipelines>,
    /// Entry `edge` of fields (the boundary-list part).
    fields_edge: wgpu::ComputePipeline,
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

impl Pipelines {
    /// Compile every kernel for `domain` (under `cfg(test)`, `opts.shader_patch` rewrites
    /// the sources).
    pub(super) fn build(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        domain: &Domain,
        opts: &GpuOptions,
    ) -> Self {
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("lb"),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
        let mut main = Vec::new();
        let mut fused = None;
        let mut fields_edge = None;
        let mut nf_bnd = None;
        let mut nf_sc = None;
        // the stepping kernels' pipeline constants (shaders/common.wgsl)
        let step_consts = step_constants(domain);
        let mut nf_consts = step_consts.clone();
        nf_consts.push(("NO_FORCE", 1.0));
        let want_nf = domain.body_force == [0.0; 2];
        for k in Kernel::ALL {
            let src = params::shader_source(k);
            #[cfg(test)]
            let src = match &opts.shader_patch {
                Some(p) => p(k, src),
                None => src,
            };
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
            main.push(make("main"));
            if k == Kernel::StreamCollide && opts.fused_step {
                fused = Some(make("fused"));
            }
            if want_nf && k == Kernel::StreamCollide {
                let f = opts.fused_step.then(|| make_with("fused", &nf_consts));
                nf_sc = Some((make_with("main", &nf_consts), f));
            }
            if want_nf && k == Kernel::Boundary {
                nf_bnd = Some(make_with("main", &nf_consts));
            }
            if k == Kernel::Fields {
                fields_edge = Some(make("edge"));
            }
        }
        Pipelines {
            main,
            fused,
            noforce: match (nf_sc, nf_bnd) {
                (Some((sc, fused)), Some(bnd)) => Some(NoForcePipelines { sc, bnd, fused }),
                _ => None,
            },
            fields_edge: fields_edge.expect("fields edge pipeline"),
        }
    }

    /// Entry `main` of a kernel.
    pub(super) fn get(&self, k: Kernel) -> &wgpu::ComputePipeline {
        &self.main[Kernel::ALL.iter().position(|x| *x == k).unwrap()]
    }

    /// Whether the `NO_FORCE` pipelines exist (the domain has no body force).
    pub(super) fn has_noforce(&self) -> bool {
        self.noforce.is_some()
    }
}

impl GpuBackend {
    /// Entry `main` of a kernel.
    pub(crate) fn pipeline(&self, k: Kernel) -> &wgpu::ComputePipeline {
        self.pipes.get(k)
    }

    /// Record one lattice step (two dispatches, or one when fused) into a pass,
    /// reading `parity`.
    pub(crate) fn record_step(&self, pass: &mut wgpu::ComputePass<'_>, parity: usize) {
        pass.set_bind_group(0, &self.bind[parity], &[]);
        let (sc, bnd, fused) = match self.pipes.noforce.as_ref() {
            Some(nf) if self.params.use_force == 0 => (&nf.sc, &nf.bnd, nf.fused.as_ref()),
            _ => (
                self.pipeline(Kernel::StreamCollide),
                self.pipeline(Kernel::Boundary),
                self.pipes.fused.as_ref(),
            ),
        };
        if let Some(f) = fused {
            pass.set_pipeline(f);
            let pad = self.params.nodes.div_ceil(WORKGROUP) * WORKGROUP;
            let (x, y) = workgroups(pad + self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
            self.count(|s| s.dispatches += 1);
            return;
        }
        pass.set_pipeline(sc);
        let (x, y) = workgroups(self.params.nodes);
        pass.dispatch_workgroups(x, y, 1);
        self.count(|s| s.dispatches += 1);
        if self.params.n_bnd > 0 {
            pass.set_pipeline(bnd);
            let (x, y) = workgroups(self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
            self.count(|s| s.dispatches += 1);
        }
    }

    /// Record one kernel over `count` threads on the current state (`Fields` adds its
    /// boundary-list dispatch).
    pub(crate) fn record_kernel(&self, pass: &mut wgpu::ComputePass<'_>, k: Kernel, count: u32) {
        pass.set_bind_group(0, &self.bind[self.cur], &[]);
        pass.set_pipeline(self.pipeline(k));
        let (x, y) = workgroups(count);
        pass.dispatch_workgroups(x, y, 1);
        self.count(|s| s.dispatches += 1);
        if k == Kernel::Fields && self.params.n_bnd > 0 {
            pass.set_pipeline(&self.pipes.fields_edge);
            let (x, y) = workgroups(self.params.n_bnd);
            pass.dispatch_workgroups(x, y, 1);
            self.count(|s| s.dispatches += 1);
        }
    }
}
