//! Per-kernel twin tests of the GPU path: each WGSL kernel run alone on random
//! non-zero input against its CPU twin (`backend::cpu::*`, f32), one step, max relative
//! difference <= 1e-6, plus the proof that the comparison can fail. They need what the
//! public API does not give (run one kernel, read any buffer, set the force field),
//! so they live in the crate; the hooks are below. Skips (with a reason) where no
//! adapter exists; fails instead under CI. The shared helpers (adapter selection,
//! domains, random states, the comparison) are `tests/support/gpu.rs`, the file the
//! integration tests use.

#[path = "../../../../tests/support/gpu.rs"]
mod support;

mod kernels;
mod markers;
mod trt;

use super::{GpuBackend, GpuOptions, Kernel};
use crate::backend::cpu::stream_collide::Collision;
use crate::backend::plan::Plan;
use crate::domain::{Domain, EdgeBc, Profile};
use support::*;

/// The tolerance of every per-kernel comparison.
const TOL: f64 = 1e-6;

impl GpuBackend {
    /// Run one kernel alone on the current state: `StreamCollide` and `Boundary` write
    /// the other buffer without swapping (read it as `buffer("next")`).
    fn run_kernel(&mut self, k: Kernel) {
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
    fn upload_force_field(&mut self, f: &[f32]) {
        assert_eq!(f.len(), 2 * self.params.nodes as usize);
        self.upload(&self.force, bytemuck::cast_slice(f));
        self.set_use_force(true);
        self.wait();
    }

    /// The boundary node list (index order) the boundary kernel runs over.
    fn boundary_nodes(&self) -> Vec<u32> {
        let b = self.read_back(
            self.encoder(),
            &self.geo,
            4 * (self.params.off_bnd + self.params.n_bnd) as u64,
        );
        let w: &[u32] = bytemuck::cast_slice(&b);
        w[self.params.off_bnd as usize..].to_vec()
    }
}

fn domains() -> Vec<(&'static str, Domain)> {
    let mut e = expansion(40, 24, 10, 12, 0.05, 0.8);
    e.body_force = [1e-5, -2e-5];
    vec![
        ("expansion", e),
        ("box_mixed", box_mixed(20, 16)),
        ("periodic_couette", periodic_couette(18, 12)),
        ("open_corners", open_corners(16, 12)),
    ]
}

/// Open edges meeting at every corner (the corner rule's ordering of two open edges):
/// velocity left, convective right, pressure bottom, zero gradient top.
fn open_corners(nx: usize, ny: usize) -> Domain {
    let mut d = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Velocity {
                u_max: 0.03,
                profile: Profile::Uniform,
            },
            EdgeBc::Convective,
            EdgeBc::Pressure { rho: 0.998 },
            EdgeBc::ZeroGradient,
        ],
        0.75,
    );
    d.body_force = [1e-6, 3e-6];
    d
}

struct Setup {
    gpu: GpuBackend,
    plan: Plan<f32>,
    cp: Collision<f32>,
    g: Vec<f32>,
    conv: Vec<f32>,
    force: Option<Vec<f32>>,
}

fn setup(a: &wgpu::Adapter, d: &Domain, seed: u64, with_force: bool, opts: GpuOptions) -> Setup {
    let mut gpu = GpuBackend::with_options(d, a, opts).expect("gpu backend");
    // canonical layout g[i * nodes + n], as the GPU stores it
    let plan = Plan::<f32>::new(d);
    assert_eq!(plan.stride, d.nx * d.ny);
    assert_eq!(plan.conv_nodes, gpu.n_conv, "convective slot count");
    let (g, conv) = random_state(d, gpu.n_conv, seed);
    gpu.upload_raw(&g, &conv);
    let force = with_force.then(|| random_force(d.nx * d.ny, seed + 1));
    if let Some(f) = &force {
        gpu.upload_force_field(f);
    }
    Setup {
        gpu,
        plan,
        cp: Collision::<f32>::new(d.tau, d.body_force),
        g,
        conv,
        force,
    }
}
