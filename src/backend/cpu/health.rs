//! `health`: the CPU side of `shaders/health.wgsl`, the stability check. The GPU
//! reduces on the device; the CPU checks the fields it computes anyway with the
//! domain's rule ([`crate::domain::health::check_limits`]) and keeps them for the
//! `fields` call that follows in the driver (same step, no change since): one pass
//! instead of two.

use super::common::CpuReal;
use super::CpuBackend;
use crate::backend::Backend;
use crate::domain::health::Breach;

impl<R: CpuReal> CpuBackend<R> {
    /// [`Backend::health`]: the first node past the density band or the Mach limit.
    pub(super) fn check_health(&mut self, rho_band: f64, max_mach: f64) -> Option<Breach> {
        let f = self.fields();
        let b = crate::domain::health::check_limits(&self.domain, &f, rho_band, max_mach);
        self.fields_cache = Some((self.steps, f));
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::ib::Stencils;

    /// `health` hands its fields to the next `fields` call only while nothing changed.
    #[test]
    fn health_fields_cache_is_dropped_on_every_change() {
        let d = Domain::channel(40, 20);
        let mut b = CpuBackend::<f64>::new(&d, 2);
        b.step(20);
        let fresh = b.fields();
        assert_eq!(b.health(0.1, f64::INFINITY), None);
        assert_eq!(b.fields(), fresh, "cached fields differ from a fresh pass");
        let _ = b.health(0.1, f64::INFINITY);
        b.step(1);
        let after = b.fields();
        assert_ne!(after, fresh, "a step must drop the cache");
        let _ = b.health(0.1, f64::INFINITY);
        let st = Stencils {
            start: vec![0, 1],
            node: vec![(10 * 40 + 20) as u32],
            weight: vec![1.0],
        };
        b.set_marker_forces(&st, &[[1e-3, 0.0]]);
        assert_ne!(b.fields(), after, "new marker forces must drop the cache");
        let mut s = b.save_state();
        let before = b.fields();
        b.step(3);
        let _ = b.health(0.1, f64::INFINITY);
        // the saved state at the cached step number: the cache must not survive
        s.step = b.steps_done();
        b.load_state(&s);
        assert_eq!(b.fields(), before, "load_state must drop the cache");
    }
}
