//! The coupled step in one submission ([`Beside::ReadAfter`](crate::backend::Beside::ReadAfter) on the GPU, and
//! [`GpuBackend::coupled_step`]): the spread's and the
//! read's marker buffers filled (only what changed goes up), spread, n steps,
//! interpolate, one readback. With the read's points known before their stencils
//! (`at` given) the read is put in place from the points (the stencils built
//! first only for the points whose support is not the one of the last read) and the
//! step submitted first: the host's side job (the next stencils, the internal
//! forces) runs while the device steps, one submission and one wait per coupled
//! step, and nothing between the readback and the next submission but what needs
//! the readback.

use super::markers::{probe_bytes, probes, Pack};
use super::weights::spread_sources;
use super::{GpuBackend, Kernel, QueueStats};
use crate::backend::beside::{Done, NextStencils, ReadAfter, SideStencils};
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

    /// [`Beside::ReadAfter`](crate::backend::Beside::ReadAfter) on the GPU: with the
    /// points `at`, the read put in place from them and `side` run while the device
    /// steps ([`Self::coupled_step_at_impl`]); without, `side` first and then the step
    /// in one submission and one readback.
    pub(super) fn read_after(&mut self, j: ReadAfter<'_>) -> Done {
        let (spread, forces, n) = (j.spread, j.forces, j.n);
        assert_eq!(spread.len(), forces.len(), "one force per stencil point");
        if let Some(at) = j.at {
            return Done::Read(self.coupled_step_at_impl(spread, forces, n, at, j.side));
        }
        let probe = (j.side)(&self.domain, &self.host).map(|n| n.read);
        let none = Stencils::default();
        let q = self.coupled_step_impl(spread, forces, n, probe.as_ref().unwrap_or(&none), None);
        Done::Read(probe.map(|p| (p, q)))
    }

    /// Spread `forces` with `spread`, advance `n` steps and read at `probe`, in one
    /// submission and one readback (the fixed-probe coupled step of the benches).
    pub fn coupled_step(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        probe: &Stencils,
    ) -> Vec<Probe> {
        assert_eq!(spread.len(), forces.len(), "one force per stencil point");
        self.coupled_step_impl(spread, forces, n, probe, None)
    }

    /// [`GpuBackend::coupled_step`], reading with `at`'s weights where given.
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

    /// [`Beside::ReadAfter`](crate::backend::Beside::ReadAfter) with its points: the read put in place from the
    /// points ([`GpuBackend::upload_read_ahead`]: only the points whose support
    /// changed get their stencils built, here), submit, run `side` while the device
    /// steps, then wait: one submission and one wait. (Where the points' stencils
    /// cannot be built the step runs without a read, and `side`, whose stencils
    /// cannot be built either, says so.)
    pub(super) fn coupled_step_at_impl(
        &mut self,
        spread: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
        at: ReadAt<'_>,
        side: &SideStencils,
    ) -> Option<(Stencils, Vec<Probe>)> {
        let before = self.stats.get();
        let np = at.xy.len();
        let ahead = if np > 0 {
            self.upload_read_ahead(at)
        } else {
            None
        };
        let read = ahead.is_some();
        let hs = self.upload_spread(spread, forces);
        let enc = self.record_coupled(hs.n_touched, n, if read { np } else { 0 });
        let pending = if read {
            Some(self.read_back_start(enc, &self.out, probe_bytes(np)))
        } else {
            self.submit(enc.finish());
            None
        };
        let (next, beside) = self.side_job(side, &before);
        // the next spread's weight sources while the device still steps
        if let Some(sp) = next.as_ref().and_then(|n| n.spread.clone()) {
            let dev = spread_sources(&sp, self.domain.nx, self.domain.ny);
            self.next_spread = Some((sp, dev));
        }
        let next = next.map(|n| n.read);
        let q = pending.map(|b| probes(&self.read_back_finish(b), np));
        self.count(|s| {
            s.coupled += 1;
            s.overlapped += beside as u64;
            s.rebuilt += (ahead == Some(false)) as u64;
        });
        let probe = next?;
        let resident = self.read_resident.as_ref();
        let same = resident.is_some_and(|r| probe.start == r.start && probe.node == r.node);
        match q {
            Some(q) if same => Some((probe, q)),
            _ if probe.is_empty() => Some((probe, Vec::new())),
            _ => {
                // A support the points did not tell apart (an entry of weight zero
                // at its edge dropped): read again at the stencils themselves, on
                // the same state.
                self.count(|s| s.rereads += 1);
                let q = self.interpolate_impl(&probe, Some(at));
                Some((probe, q))
            }
        }
    }

    /// Run `side` on the host threads; with it whether it ran beside the device's
    /// step (taken when it starts: a submission since `before` in, no wait yet).
    fn side_job(&self, side: &SideStencils, before: &QueueStats) -> (Option<NextStencils>, bool) {
        let s = self.stats.get();
        let beside = s.submits > before.submits && s.waits == before.waits;
        (side(&self.domain, &self.host), beside)
    }
}
