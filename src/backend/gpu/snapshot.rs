//! The last good state on the device ([`crate::backend::Backend::snapshot`] on the
//! GPU): the current populations and convective history copied into buffers of their
//! own with `copy_buffer_to_buffer` (one submission, no wait, nothing read back),
//! copied back the same way to restore, and read back to the host only when a
//! checkpoint needs the state ([`crate::backend::Backend::snapshot_state`]).
//!
//! A restore writes the buffer the next step reads, as `load_state` does, so a run
//! restored from a snapshot repeats the steps after it bit for bit.

use super::GpuBackend;
use crate::backend::{Snapshot, State};
use crate::lattice::Q;

/// A state kept in device buffers of the backend that took it.
#[derive(Debug)]
pub struct DeviceSnapshot {
    step: u64,
    g: wgpu::Buffer,
    conv: wgpu::Buffer,
}

impl DeviceSnapshot {
    /// Steps done when taken.
    pub fn step(&self) -> u64 {
        self.step
    }
}

impl GpuBackend {
    fn pop_bytes(&self) -> u64 {
        (4 * Q) as u64 * self.params.nodes as u64
    }

    fn conv_bytes(&self) -> u64 {
        12 * self.n_conv as u64
    }

    fn snapshot_buffer(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// [`crate::backend::Backend::snapshot`]: new device buffers holding the current
    /// state.
    pub(super) fn snapshot_impl(&mut self) -> Snapshot {
        let mut s = Snapshot::Device(DeviceSnapshot {
            step: self.steps,
            g: self.snapshot_buffer("snapshot g", self.pop_bytes()),
            conv: self.snapshot_buffer("snapshot conv", self.conv_bytes()),
        });
        self.snapshot_into_impl(&mut s);
        s
    }

    /// [`crate::backend::Backend::snapshot_into`]: copy the current state into `s`'s
    /// device buffers (new ones when `s` holds none), one submission, no wait.
    pub(super) fn snapshot_into_impl(&mut self, s: &mut Snapshot) {
        let (pb, cb) = (self.pop_bytes(), self.conv_bytes());
        let reuse = matches!(s, Snapshot::Device(d) if d.g.size() >= pb.max(4) && d.conv.size() >= cb.max(4));
        if !reuse {
            *s = Snapshot::Device(DeviceSnapshot {
                step: 0,
                g: self.snapshot_buffer("snapshot g", pb),
                conv: self.snapshot_buffer("snapshot conv", cb),
            });
        }
        let Snapshot::Device(d) = s else {
            unreachable!("a device snapshot was just made")
        };
        let mut enc = self.encoder();
        enc.copy_buffer_to_buffer(&self.g[self.cur], 0, &d.g, 0, pb);
        if cb > 0 {
            enc.copy_buffer_to_buffer(&self.conv, 0, &d.conv, 0, cb);
        }
        self.submit(enc.finish());
        d.step = self.steps;
    }

    /// [`crate::backend::Backend::restore`]: copy a snapshot back into the buffer the
    /// next step reads (a host snapshot is uploaded, as `load_state` does).
    pub(super) fn restore_impl(&mut self, s: &Snapshot) {
        let d = match s {
            Snapshot::Host(st) => return crate::backend::Backend::load_state(self, st),
            Snapshot::Device(d) => d,
        };
        let (pb, cb) = (self.pop_bytes(), self.conv_bytes());
        let mut enc = self.encoder();
        enc.copy_buffer_to_buffer(&d.g, 0, &self.g[self.cur], 0, pb);
        if cb > 0 {
            enc.copy_buffer_to_buffer(&d.conv, 0, &self.conv, 0, cb);
        }
        self.submit(enc.finish());
        self.steps = d.step;
    }

    /// [`crate::backend::Backend::snapshot_state`]: a snapshot on the host (a device
    /// one is read back: its populations and history, one wait each).
    pub(super) fn snapshot_state_impl(&mut self, s: &Snapshot) -> State {
        let d = match s {
            Snapshot::Host(st) => return st.clone(),
            Snapshot::Device(d) => d,
        };
        let (pb, cb) = (self.pop_bytes(), self.conv_bytes());
        let widen = |b: Vec<u8>, n: u64| -> Vec<f64> {
            bytemuck::cast_slice::<u8, f32>(&b[..n as usize])
                .iter()
                .map(|v| *v as f64)
                .collect()
        };
        let g = widen(self.read_back(self.encoder(), &d.g, pb), pb);
        let extra = if cb > 0 {
            widen(self.read_back(self.encoder(), &d.conv, cb), cb)
        } else {
            Vec::new()
        };
        State {
            step: d.step,
            g,
            extra,
        }
    }
}
