//! The stability check on the device (`shaders/health.wgsl`): `fields` into the output
//! buffer, a reduction to the first flagged node index, and a readback of 4 bytes (plus
//! 12 for the flagged node's values). The CPU twin is the default `Backend::health`
//! (`domain::health::check_limits` on the fields); both report the same node:
//! - NaN/infinity and the density band are tested exactly: a f32 `drho` lies outside an
//!   f64 band exactly when `|drho|` exceeds the largest f32 not above the band;
//! - the Mach limit is tested in f32 against a bound 1e-5 below the limit, so every
//!   node the f64 test flags is flagged too; the host re-checks the flagged node in f64
//!   and, if it was a near miss, asks again from the next node on.

use super::GpuBackend;
use crate::domain::health::{node_breach, Breach};

/// Uniform of `health.wgsl` (WGSL `HealthParams`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct HealthParams {
    /// Lattice nodes.
    pub(crate) nodes: u32,
    /// First node index to consider.
    pub(crate) start: u32,
    /// Largest f32 not above the density band.
    pub(crate) band: f32,
    /// Flag `ux^2 + uy^2` above this (f32, slightly below the Mach limit's).
    pub(crate) u2max: f32,
}

/// Relative margin of the f32 Mach pre-test below the f64 limit (f32 rounding of
/// `ux^2 + uy^2` is a few 1e-7).
const MACH_MARGIN: f64 = 1e-5;

/// The WGSL source of the reduction.
pub(crate) fn shader_source() -> &'static str {
    include_str!("../../../shaders/health.wgsl")
}

/// The largest f32 not above `b` (so that `(x as f64) > b` iff `x > below(b)` for f32 x).
pub(crate) fn f32_at_most(b: f64) -> f32 {
    if b.is_nan() {
        return f32::NAN;
    }
    let f = b as f32;
    if (f as f64) > b {
        f.next_down()
    } else {
        f
    }
}

/// The f32 bound on `ux^2 + uy^2` for a Mach limit (infinite for none).
pub(crate) fn u2_bound(max_mach: f64) -> f32 {
    let u = max_mach * crate::lattice::CS2.sqrt();
    let u2 = u * u * (1.0 - MACH_MARGIN);
    if u2.is_finite() {
        u2 as f32
    } else {
        f32::INFINITY
    }
}

/// Pipeline and buffers of the reduction (its own bind group layout: uniform, the
/// fields output, the result word).
pub(crate) struct Health {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    params: wgpu::Buffer,
    result: wgpu::Buffer,
    /// Bind group for the current output buffer (rebuilt when it grows).
    bind: wgpu::BindGroup,
}

impl Health {
    /// Build the pipeline; `out` is the backend's output buffer (fields land there).
    pub(crate) fn new(device: &wgpu::Device, out: &wgpu::Buffer) -> Health {
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("health"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(2, wgpu::BufferBindingType::Storage { read_only: false }),
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("health"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("health"),
            source: wgpu::ShaderSource::Wgsl(shader_source().into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("health"),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("health params"),
            size: std::mem::size_of::<HealthParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let result = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("health result"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = Self::bind_for(device, &layout, &params, &result, out);
        Health {
            pipeline,
            layout,
            params,
            result,
            bind,
        }
    }

    fn bind_for(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        params: &wgpu::Buffer,
        result: &wgpu::Buffer,
        out: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("health"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: out.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: result.as_entire_binding(),
                },
            ],
        })
    }

    /// Point the reduction at a new output buffer.
    pub(crate) fn rebind(&mut self, device: &wgpu::Device, out: &wgpu::Buffer) {
        self.bind = Self::bind_for(device, &self.layout, &self.params, &self.result, out);
    }
}

impl GpuBackend {
    /// [`crate::backend::Backend::health`] on the device (see the module docs).
    pub(crate) fn health_on_device(&mut self, band: f64, max_mach: f64) -> Option<Breach> {
        let nodes = self.params.nodes;
        let hp = |start: u32| HealthParams {
            nodes,
            start,
            band: f32_at_most(band),
            u2max: u2_bound(max_mach),
        };
        // fields once, then as many reductions as near misses of the Mach pre-test
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, super::Kernel::Fields, nodes);
        }
        let mut start = 0u32;
        let mut first_pass = Some(enc);
        loop {
            let mut enc = first_pass.take().unwrap_or_else(|| self.encoder());
            self.upload(&self.health.params, bytemuck::bytes_of(&hp(start)));
            self.upload(&self.health.result, bytemuck::bytes_of(&u32::MAX));
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
                pass.set_pipeline(&self.health.pipeline);
                pass.set_bind_group(0, &self.health.bind, &[]);
                let (x, y) = super::device::workgroups(nodes);
                pass.dispatch_workgroups(x, y, 1);
                self.count(|s| s.dispatches += 1);
            }
            let word = self.read_back(enc, &self.health.result, 4);
            let n = u32::from_le_bytes(word[..4].try_into().unwrap());
            if n == u32::MAX || n >= nodes {
                return None;
            }
            let v = self.read_words(&self.out, &[n, nodes + n, 2 * nodes + n]);
            let (d, ux, uy) = (v[0] as f64, v[1] as f64, v[2] as f64);
            let nx = self.domain.nx;
            if !self.domain.solid[n as usize] {
                if let Some(invariant) = node_breach(d, ux, uy, band, max_mach) {
                    return Some(Breach {
                        x: n as usize % nx,
                        y: n as usize / nx,
                        invariant,
                        rho: 1.0 + d,
                        u: [ux, uy],
                    });
                }
            }
            start = n + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_band_test_is_exact() {
        for b in [0.5, 0.1, 0.3, 1e-3, 0.2500001, 1.0 / 3.0] {
            let fb = f32_at_most(b);
            assert!(fb as f64 <= b);
            assert!((fb.next_up() as f64) > b);
            // every f32 near the band: the f32 test agrees with the f64 one
            let mut x = fb.next_down().next_down();
            for _ in 0..5 {
                assert_eq!(x > fb, (x as f64) > b, "band {b}, value {x}");
                x = x.next_up();
            }
        }
        assert_eq!(u2_bound(f64::INFINITY), f32::INFINITY);
        let u2 = u2_bound(0.3) as f64;
        assert!(u2 < 0.3 * 0.3 / 3.0 && u2 > 0.3 * 0.3 / 3.0 * (1.0 - 2e-5));
    }
}
