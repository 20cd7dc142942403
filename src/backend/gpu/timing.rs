//! Timing hooks for `capflow bench`: the few measurements that need the backend's own
//! buffers and pipelines (one kernel dispatched alone, timestamp queries around a
//! pass, device-to-device copies of a population buffer, the size of a marker
//! upload). The measurement loops and the report live with the command; nothing here
//! changes the lattice's state except what the dispatched kernels write.

use super::{markers, GpuBackend, Kernel};
use crate::ib::Stencils;
use std::time::Instant;

impl GpuBackend {
    /// Nodes of the boundary list: the threads of a `Boundary` dispatch.
    pub fn boundary_node_count(&self) -> u32 {
        self.params.n_bnd
    }

    /// Nodes the last spread touched: the threads of a `Spread` dispatch.
    pub fn spread_node_count(&self) -> u32 {
        self.prev_touched.len() as u32
    }

    /// Bytes of one population buffer (the lattice's nine f32 planes).
    pub fn population_bytes(&self) -> u64 {
        self.g[0].size()
    }

    /// Wall seconds of `k` device-to-device copies between the two population
    /// buffers (alternating directions), recorded in one encoder, submitted and
    /// waited for. The populations are left as copies of each other.
    pub fn time_population_copies(&self, k: u32) -> f64 {
        let size = self.population_bytes();
        let mut enc = self.device.create_command_encoder(&Default::default());
        for j in 0..k {
            let (s, d) = if j % 2 == 0 {
                (&self.g[0], &self.g[1])
            } else {
                (&self.g[1], &self.g[0])
            };
            enc.copy_buffer_to_buffer(s, 0, d, 0, size);
        }
        let t = Instant::now();
        self.submit(enc.finish());
        self.wait();
        t.elapsed().as_secs_f64()
    }

    /// Wall seconds of `k` dispatches of `kernel` over `threads` threads on the
    /// current state, in one compute pass, submitted and waited for.
    pub fn time_dispatches(&self, kernel: Kernel, threads: u32, k: u32) -> f64 {
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            for _ in 0..k {
                self.record_kernel(&mut pass, kernel, threads);
            }
        }
        let t = Instant::now();
        self.submit(enc.finish());
        self.wait();
        t.elapsed().as_secs_f64()
    }

    /// GPU microseconds of each `(kernel, threads)` run alone in a pass of its own,
    /// from timestamp queries at the pass's start and end (one submission and one
    /// readback for all). Needs the adapter's `TIMESTAMP_QUERY` feature
    /// ([`super::AdapterSummary::timestamp_query`]).
    pub fn time_passes(&self, kernels: &[(Kernel, u32)]) -> Vec<f64> {
        let n = kernels.len() as u32;
        let qs = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("bench"),
            ty: wgpu::QueryType::Timestamp,
            count: 2 * n,
        });
        let bytes = 16 * n as u64;
        let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ts"),
            size: bytes,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        for (j, (k, count)) in kernels.iter().enumerate() {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(k.name()),
                timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                    query_set: &qs,
                    beginning_of_pass_write_index: Some(2 * j as u32),
                    end_of_pass_write_index: Some(2 * j as u32 + 1),
                }),
            });
            self.record_kernel(&mut pass, *k, *count);
        }
        enc.resolve_query_set(&qs, 0..2 * n, &resolve, 0);
        let raw = self.read_back(enc, &resolve, bytes);
        let ticks: &[u64] = bytemuck::cast_slice(&raw);
        let period = self.queue.get_timestamp_period() as f64;
        (0..n as usize)
            .map(|j| ticks[2 * j + 1].saturating_sub(ticks[2 * j]) as f64 * period / 1e3)
            .collect()
    }

    /// Bytes a spread of `forces` over `stencils` uploads when its pack is built
    /// anew (forces, offsets or weights, stencils and the gather map).
    pub fn marker_upload_bytes(&mut self, stencils: &Stencils, forces: &[[f64; 2]]) -> usize {
        let dev = super::weights::spread_sources(stencils, self.domain.nx, self.domain.ny);
        4 * self.pack(stencils, forces, true, dev.as_ref()).1.len()
    }

    /// Bytes an interpolation at `points` points reads back.
    pub fn probe_readback_bytes(points: usize) -> u64 {
        markers::probe_bytes(points)
    }
}
