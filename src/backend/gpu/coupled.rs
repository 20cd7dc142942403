//! The coupled step in one submission ([`crate::backend::Backend::coupled_step`] on the GPU): both
//! marker packs in one upload (the interpolation's at an aligned offset of the marker
//! buffer, bound with an offset), spread, n steps, interpolate, one readback.

use super::device::workgroups;
use super::markers::{probe_bytes, probes};
use super::{GpuBackend, Kernel};
use crate::backend::{Probe, Stencils};

impl GpuBackend {
    /// [`crate::backend::Backend::coupled_step`] in one submission: both marker packs in one upload
    /// (the interpolation's at an aligned offset of the marker buffer), spread, `n`
    /// steps, interpolate, one readback.
    pub(super) fn coupled_step_impl(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        probe: &Stencils,
    ) -> Vec<Probe> {
        let (hs, ws) = self.pack(spread, forces, true);
        let (hi, wi) = self.pack(probe, &[], false);
        let (n_touched, np) = (hs.n_touched, hi.n_points as usize);
        let align = self
            .device
            .limits()
            .min_storage_buffer_offset_alignment
            .max(4) as usize;
        let off_i = (ws.len() * 4).next_multiple_of(align);
        let mut words = ws;
        words.resize(off_i / 4, 0);
        words.extend_from_slice(&wi);
        self.upload_markers(&words, probe_bytes(np));
        self.set_use_force(true);
        // the interpolation reads the state after the n steps
        let parity = self.cur ^ (n as usize & 1);
        let interp_bind =
            (np > 0).then(|| self.bind_markers_at(parity, off_i as u64, (wi.len() * 4) as u64));
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
            for _ in 0..n {
                self.record_step(&mut pass, self.cur);
                self.cur ^= 1;
            }
            if let Some(bg) = &interp_bind {
                pass.set_bind_group(0, bg, &[]);
                pass.set_pipeline(self.pipeline(Kernel::Interpolate));
                let (x, y) = workgroups(np as u32);
                pass.dispatch_workgroups(x, y, 1);
                self.count(|s| s.dispatches += 1);
            }
        }
        self.steps += n;
        if np == 0 {
            self.submit(enc.finish());
            return Vec::new();
        }
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }

    /// The bind group reading parity `p` with the marker binding at `offset`.
    fn bind_markers_at(&self, p: usize, offset: u64, size: u64) -> wgpu::BindGroup {
        fn buf(b: &wgpu::Buffer) -> wgpu::BindingResource<'_> {
            b.as_entire_binding()
        }
        fn e(binding: u32, resource: wgpu::BindingResource<'_>) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry { binding, resource }
        }
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("lb markers"),
            layout: &self.layout,
            entries: &[
                e(0, buf(&self.params_buf)),
                e(1, buf(&self.g[p])),
                e(2, buf(&self.g[1 - p])),
                e(3, buf(&self.geo)),
                e(4, buf(&self.conv)),
                e(5, buf(&self.force)),
                e(
                    6,
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &self.mk,
                        offset,
                        size: std::num::NonZeroU64::new(size.max(4)),
                    }),
                ),
                e(7, buf(&self.out)),
            ],
        })
    }
}
