//! Host-device traffic: submits, waits, dispatches, uploads and readbacks (all counted in
//! [`QueueStats`]), and raw access to the device buffers (what `save_state` /
//! `load_state` and the per-kernel tests, `backend::twins`, read and write).

use super::GpuBackend;
use crate::lattice::Q;

/// What the backend asked of the queue so far: what a step costs in driver
/// round trips, apart from the kernels (`capflow bench --backend gpu` reports it per
/// step).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct QueueStats {
    /// Command buffers submitted (`queue.submit` calls).
    pub submits: u64,
    /// Times the host blocked on the device (readbacks, bounded queue depth).
    pub waits: u64,
    /// Compute dispatches recorded (kernel launches; a step is one or two).
    pub dispatches: u64,
    /// Bytes written to device buffers from the host.
    pub bytes_up: u64,
    /// Bytes read back to the host.
    pub bytes_down: u64,
    /// Coupled steps whose read points were known first
    /// ([`crate::backend::Beside::ReadAfter`] with `at`).
    pub coupled: u64,
    /// Of those, the steps whose side job ran while the device stepped (the step's
    /// one submission in, no wait yet).
    pub overlapped: u64,
    /// Of those, the steps some of whose read points' stencils were built before
    /// the submission: points on other nodes than at the last read.
    pub rebuilt: u64,
    /// Of those, the steps that read again at the side job's stencils (whose nodes
    /// the points had not told apart): one more submission and wait each.
    pub rereads: u64,
}

impl QueueStats {
    /// Each count divided by `n` (rounded down): per step of `n` steps.
    pub fn per(&self, n: u64) -> QueueStats {
        let n = n.max(1);
        QueueStats {
            submits: self.submits / n,
            waits: self.waits / n,
            dispatches: self.dispatches / n,
            bytes_up: self.bytes_up / n,
            bytes_down: self.bytes_down / n,
            coupled: self.coupled / n,
            overlapped: self.overlapped / n,
            rebuilt: self.rebuilt / n,
            rereads: self.rereads / n,
        }
    }

    /// The difference `self - earlier`.
    pub fn since(&self, earlier: &QueueStats) -> QueueStats {
        QueueStats {
            submits: self.submits - earlier.submits,
            waits: self.waits - earlier.waits,
            dispatches: self.dispatches - earlier.dispatches,
            bytes_up: self.bytes_up - earlier.bytes_up,
            bytes_down: self.bytes_down - earlier.bytes_down,
            coupled: self.coupled - earlier.coupled,
            overlapped: self.overlapped - earlier.overlapped,
            rebuilt: self.rebuilt - earlier.rebuilt,
            rereads: self.rereads - earlier.rereads,
        }
    }
}

impl GpuBackend {
    /// Block until the queue is idle.
    pub fn wait(&self) {
        // (stale entries of `in_flight` are harmless: waiting on a finished submit returns)
        self.count(|s| s.waits += 1);
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
    }

    /// Queue use so far (submits, waits, dispatches, bytes each way).
    pub fn queue_stats(&self) -> QueueStats {
        self.stats.get()
    }

    pub(super) fn count(&self, f: impl FnOnce(&mut QueueStats)) {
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
        self.upload_at(buf, 0, data);
    }

    /// Write `data` to `buf` at byte `offset` (counted; lands before the next submit).
    pub(crate) fn upload_at(&self, buf: &wgpu::Buffer, offset: u64, data: &[u8]) {
        if data.is_empty() {
            return;
        }
        self.count(|s| s.bytes_up += data.len() as u64);
        self.queue.write_buffer(buf, offset, data);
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
        let bytes = self.read_back_start(encoder, buf, bytes);
        self.read_back_finish(bytes)
    }

    /// The first half of [`GpuBackend::read_back`]: record the copy of `bytes` of
    /// `buf` into the staging buffer, submit and ask for the mapping, no wait; the
    /// host may work until [`GpuBackend::read_back_finish`] (given the returned size).
    pub(crate) fn read_back_start(
        &self,
        encoder: wgpu::CommandEncoder,
        buf: &wgpu::Buffer,
        bytes: u64,
    ) -> u64 {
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
        staging
            .slice(..bytes)
            .map_async(wgpu::MapMode::Read, |_| {});
        bytes
    }

    /// Wait for the readback [`GpuBackend::read_back_start`] started and return it.
    pub(crate) fn read_back_finish(&self, bytes: u64) -> Vec<u8> {
        self.wait();
        let cache = self.staging.borrow();
        let staging = cache.as_ref().expect("a readback was started");
        let slice = staging.slice(..bytes);
        let v = slice.get_mapped_range().expect("mapped readback").to_vec();
        staging.unmap();
        v
    }

    pub(super) fn encoder(&self) -> wgpu::CommandEncoder {
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None })
    }

    pub(super) fn set_use_force(&mut self, on: bool) {
        let v = on as u32;
        if self.params.use_force != v {
            self.params.use_force = v;
            self.upload(&self.params_buf, bytemuck::bytes_of(&self.params));
        }
    }

    /// Read a buffer as f32: "cur", "next", "conv", "force", "out".
    pub(crate) fn buffer(&self, which: &str) -> Vec<f32> {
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

    /// Overwrite the current populations and convective history with f32 values.
    pub(crate) fn upload_raw(&mut self, g: &[f32], conv: &[f32]) {
        assert_eq!(g.len(), Q * self.params.nodes as usize);
        self.upload(&self.g[self.cur], bytemuck::cast_slice(g));
        if !conv.is_empty() {
            self.upload(&self.conv, bytemuck::cast_slice(conv));
        }
        self.wait();
    }
}
