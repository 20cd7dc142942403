//! Test-only entry points of the GPU backend: run one kernel alone, read or overwrite
//! any buffer, set the marker force field. The per-kernel twin tests
//! (`backend::twins`) need them and they need the private fields, so they live here,
//! compiled only under `cfg(test)`.

use super::{GpuBackend, Kernel};

impl GpuBackend {
    /// Run one kernel alone on the current state: `StreamCollide` and `Boundary` write
    /// the other buffer without swapping (read it as `buffer("next")`).
    pub(crate) fn run_kernel(&mut self, k: Kernel) {
        let count = match k {
            Kernel::StreamCollide | Kernel::Fields => self.params.nodes,
            Kernel::Boundary => self.params.n_bnd,
            _ => panic!("use the marker API for {k:?}"),
        };
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, k, count);
        }
        self.submit(enc.finish());
        self.wait();
    }

    /// Overwrite the whole marker force field `force[2 n + c]` and switch it on.
    pub(crate) fn upload_force_field(&mut self, f: &[f32]) {
        assert_eq!(f.len(), 2 * self.params.nodes as usize);
        self.upload(&self.force, bytemuck::cast_slice(f));
        self.set_use_force(true);
        self.wait();
    }

    /// The boundary node list (index order) the boundary kernel runs over.
    pub(crate) fn boundary_nodes(&self) -> Vec<u32> {
        let b = self.read_back(
            self.encoder(),
            &self.geo,
            4 * (self.params.off_bnd + self.params.n_bnd) as u64,
        );
        let w: &[u32] = bytemuck::cast_slice(&b);
        w[self.params.off_bnd as usize..].to_vec()
    }
}
