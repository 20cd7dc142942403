//! GPU against CPU, kernel by kernel: each WGSL kernel run alone on random non-zero
//! input against its CPU twin (`backend::cpu::*`, f32), one step, max relative
//! difference <= 1e-6, plus the proof that each comparison can fail (perturbed kernels
//! built with `GpuOptions::shader_patch`, which exists only under `cfg(test)`). This
//! module sits beside both backends so that neither imports the other; the GPU side
//! it needs beyond the public API (run one kernel, read any buffer, set the force
//! field) is `gpu/test_hooks.rs`. Skips (with a reason) where no adapter exists;
//! fails instead under CI. The shared helpers (adapter selection, domains, random
//! states, the comparison) are `backend::testing`, which the integration tests use too.

mod support {
    pub use crate::backend::testing::*;
    use rand::{Rng, SeedableRng};

    /// Uniform draws from `[lo, hi)` of a `StdRng` seeded with `seed`.
    pub fn uniform(seed: u64) -> impl FnMut(f64, f64) -> f64 {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        move |lo, hi| rng.gen_range(lo..hi)
    }
}

mod kernels;
mod markers;
mod perturbed;
mod trt;

use crate::backend::cpu::cell::Collision;
use crate::backend::gpu::{GpuBackend, GpuOptions};
use crate::backend::plan::Plan;
use crate::domain::{Domain, EdgeBc, Profile};
use support::*;

/// The tolerance of every per-kernel comparison.
const TOL: f64 = 1e-6;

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
    let (g, conv) = random_state(d, gpu.n_conv, &mut uniform(seed));
    gpu.upload_raw(&g, &conv);
    let force = with_force.then(|| random_force(d.nx * d.ny, &mut uniform(seed + 1)));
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
