//! The coupled step in one submission ([`crate::backend::Backend::coupled_step`] and
//! [`crate::backend::Backend::coupled_step_at`] on the GPU): the spread's and the
//! read's marker buffers filled (only what changed goes up), spread, n steps,
//! interpolate, one readback. With the read's points known before their stencils
//! (`coupled_step_at`) and their supports on the nodes of the last read, the step is
//! submitted first and the host's side job (the next stencils, the internal forces)
//! runs while the device steps: one submission and one wait per coupled step, and
//! nothing between the readback and the next submission but what needs the readback.

use super::markers::{probe_bytes, probes, Pack};
use super::{GpuBackend, Kernel};
use crate::domain::Domain;
use crate::ib::{Probe, ReadAt, Stencils};

impl GpuBackend {
    /// Record spread, `n` steps and (with `np > 0` points) the interpolation of the
    /// read buffer into one encoder.
    fn record_coupled(&mut self, n_touched: u32, n: u64, np: usize) -> wgpu::CommandEncoder {
        self.ensure_marker_room(Pack::Read, 0, probe_bytes(np));
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
            for _ in 0..n {
                self.record_step(&mut pass, self.cur);
                self.cur ^= 1;
            }
            if np > 0 {
                self.record_read(&mut pass, self.cur, np as u32);
            }
        }
        self.steps += n;
        enc
    }

    /// [`crate::backend::Backend::coupled_step`] in one submission and one readback.
    pub(super) fn coupled_step_impl(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        probe: &Stencils,
        at: Option<ReadAt<'_>>,
    ) -> Vec<Probe> {
        let hs = self.upload_spread(spread, forces);
        let np = probe.len();
        if np > 0 {
            self.upload_read(probe, at);
        }
        let enc = self.record_coupled(hs.n_touched, n, np);
        if np == 0 {
            self.submit(enc.finish());
            return Vec::new();
        }
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }

    /// [`crate::backend::Backend::coupled_step_at`]: where the points `at` reach the
    /// nodes of the last read ([`GpuBackend::upload_read_points`]), submit, run `side`
    /// while the device steps, then wait; else `side` first.
    pub(super) fn coupled_step_at_impl(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        at: ReadAt<'_>,
        side: &(dyn Fn(&Domain) -> Option<Stencils> + Sync),
    ) -> Option<(Stencils, Vec<Probe>)> {
        let np = at.xy.len();
        if np == 0 || !self.upload_read_points(at) {
            let Some(probe) = side(&self.domain) else {
                let hs = self.upload_spread(spread, forces);
                let enc = self.record_coupled(hs.n_touched, n, 0);
                self.submit(enc.finish());
                return None;
            };
            let q = self.coupled_step_impl(spread, forces, n, &probe, Some(at));
            return Some((probe, q));
        }
        let hs = self.upload_spread(spread, forces);
        let enc = self.record_coupled(hs.n_touched, n, np);
        let bytes = self.read_back_start(enc, &self.out, probe_bytes(np));
        let next = side(&self.domain);
        let q = probes(&self.read_back_finish(bytes), np);
        let probe = next?;
        let r = self.read_resident.as_ref().expect("the read is resident");
        if probe.start == r.start && probe.node == r.node {
            return Some((probe, q));
        }
        // A support the points did not tell apart (an entry of weight zero at its
        // edge dropped): read again at the stencils themselves, on the same state.
        let q = self.interpolate_impl(&probe, Some(at));
        Some((probe, q))
    }
}
