//! Helpers of the GPU tests, shared by the kernel-by-kernel comparisons inside the
//! crate (`backend::twins`) and the integration tests (`tests/support/gpu.rs`): adapter
//! selection with skip/CI rules, test domains, random non-zero states, and the one
//! comparison helper every kernel test uses.

use crate::backend::gpu::{select, Choice};
use crate::backend::BackendKind;
use crate::domain::{Domain, EdgeBc, Fields};
use crate::lattice::{equilibrium, Q, W};

/// True when running under CI (env CI set to anything but "", "0", "false").
pub fn under_ci() -> bool {
    match std::env::var("CI") {
        Ok(v) => !(v.is_empty() || v == "0" || v.eq_ignore_ascii_case("false")),
        Err(_) => false,
    }
}

/// The adapter the GPU tests run on, or None (with a printed reason) where there is
/// none. Under CI a missing adapter is a failure, never a skip.
pub fn adapter(test: &str) -> Option<wgpu::Adapter> {
    let fail_or_skip = |why: String| {
        if under_ci() {
            panic!("{test}: CI is set, so GPU tests must run, but: {why}");
        }
        eprintln!("SKIP {test}: {why}");
        None
    };
    match select(BackendKind::Gpu) {
        Ok(sel) => match (sel.choice, sel.adapter) {
            (Choice::Gpu(a), Some(s)) => {
                // The kernels must run on Vulkan (lavapipe here), never the GL fallback.
                assert_eq!(
                    s.backend, "Vulkan",
                    "{test}: expected a Vulkan adapter, got {s}"
                );
                if s.device_type == "Cpu" {
                    let n = s.name.to_lowercase();
                    assert!(
                        n.contains("llvmpipe") || n.contains("lavapipe"),
                        "{test}: software adapter is not lavapipe: {s}"
                    );
                }
                eprintln!(
                    "{test}: adapter {} [{} / {}]",
                    s.name, s.backend, s.device_type
                );
                Some(a)
            }
            _ => fail_or_skip("selection returned no GPU".into()),
        },
        Err(e) => fail_or_skip(e.to_string()),
    }
}

/// [`Domain::expansion`] (the kernels' and scenes' common test lattice).
pub fn expansion(nx: usize, ny: usize, d: usize, lc: usize, u_max: f64, tau: f64) -> Domain {
    Domain::expansion(nx, ny, d, lc, u_max, tau)
}

/// A box with every other rule: pressure left, zero gradient right, moving wall
/// bottom, wall top, and a solid block inside.
pub fn box_mixed(nx: usize, ny: usize) -> Domain {
    let mut d = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Pressure { rho: 1.002 },
            EdgeBc::ZeroGradient,
            EdgeBc::MovingWall { speed: 0.03 },
            EdgeBc::Wall,
        ],
        0.7,
    );
    for y in ny / 3..ny / 2 {
        for x in nx / 3..nx / 2 {
            let i = d.idx(x, y);
            d.solid[i] = true;
        }
    }
    d.body_force = [2e-6, -1e-6];
    d
}

/// Periodic in x, a wall below and a moving wall above (Couette), with an obstacle.
#[cfg(test)]
pub(crate) fn periodic_couette(nx: usize, ny: usize) -> Domain {
    let mut d = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: -0.02 },
        ],
        0.9,
    );
    let i = d.idx(nx / 2, ny / 2);
    d.solid[i] = true;
    let i = d.idx(0, ny / 2);
    d.solid[i] = true;
    d
}

/// Random non-zero shifted populations (equilibrium of random drho, u plus random
/// non-equilibrium parts), zeros on solids; and a random convective history.
/// `uniform(lo, hi)` draws from `[lo, hi)` (the tests seed `rand`'s `StdRng`).
pub fn random_state(
    d: &Domain,
    conv_slots: usize,
    uniform: &mut dyn FnMut(f64, f64) -> f64,
) -> (Vec<f32>, Vec<f32>) {
    let nodes = d.nx * d.ny;
    let mut g = vec![0f32; Q * nodes];
    for n in 0..nodes {
        if d.solid[n] {
            continue;
        }
        let drho = uniform(-0.02, 0.02);
        let u = [uniform(-0.05, 0.05), uniform(-0.05, 0.05)];
        let eq = equilibrium(drho, u);
        for i in 0..Q {
            g[i * nodes + n] = (eq[i] + W[i] * uniform(-0.01, 0.01)) as f32;
        }
    }
    let conv = (0..3 * conv_slots)
        .map(|_| uniform(-0.01, 0.01) as f32)
        .collect();
    (g, conv)
}

/// Random non-zero per-node force field (`uniform` as in [`random_state`]).
#[cfg(test)]
pub(crate) fn random_force(nodes: usize, uniform: &mut dyn FnMut(f64, f64) -> f64) -> Vec<f32> {
    (0..2 * nodes)
        .map(|_| uniform(-1e-4, 1e-4) as f32)
        .collect()
}

/// Outcome of a comparison: the largest relative difference and where.
#[derive(Debug, Clone)]
pub struct Diff {
    /// The largest relative difference (infinite for a NaN).
    pub max_rel: f64,
    /// Where it is, in words.
    pub at: String,
}

/// Compare `gpu` with `cpu`, both laid out component-major (`v[c * count + k]`, c the
/// direction or field component), over the entries `which` (None: all). The relative
/// difference of an entry is |gpu - cpu| / scale_c, scale_c the largest |cpu| of that
/// component over the compared entries (entries near zero are judged against the
/// component's magnitude, not against themselves, which f32 cancellation would make
/// meaningless). Err names the kernel, the node and the direction of the worst entry
/// when it exceeds `tol`.
pub fn compare(
    kernel: &str,
    gpu: &[f64],
    cpu: &[f64],
    comps: usize,
    which: Option<&[usize]>,
    label: &dyn Fn(usize) -> String,
    tol: f64,
) -> Result<Diff, String> {
    assert_eq!(gpu.len(), cpu.len(), "{kernel}: lengths differ");
    let count = cpu.len() / comps;
    let all: Vec<usize> = (0..count).collect();
    let idx = which.unwrap_or(&all);
    assert!(!idx.is_empty(), "{kernel}: nothing to compare");
    let mut worst = Diff {
        max_rel: 0.0,
        at: String::new(),
    };
    let mut nonzero = false;
    for c in 0..comps {
        let scale = idx
            .iter()
            .map(|&k| cpu[c * count + k].abs())
            .fold(0.0, f64::max);
        if scale == 0.0 {
            continue;
        }
        nonzero = true;
        for &k in idx {
            let (a, b) = (gpu[c * count + k], cpu[c * count + k]);
            let rel = (a - b).abs() / scale;
            // written so that a NaN counts as the worst difference
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let worse = !(rel <= worst.max_rel);
            if worse {
                worst = Diff {
                    max_rel: if rel.is_nan() { f64::INFINITY } else { rel },
                    at: format!(
                        "{}, direction/component {c}: gpu {a:e}, cpu {b:e}",
                        label(k)
                    ),
                };
            }
        }
    }
    assert!(
        nonzero,
        "{kernel}: reference is all zeros (test input must be non-trivial)"
    );
    if worst.max_rel <= tol {
        Ok(worst)
    } else {
        Err(format!(
            "kernel {kernel}: max relative difference {:.3e} > {tol:e} at {}",
            worst.max_rel, worst.at
        ))
    }
}

/// Label of a node index for failure messages.
pub fn node_label(nx: usize) -> impl Fn(usize) -> String {
    move |n| format!("node {n} (x {}, y {})", n % nx, n / nx)
}

/// drho, ux and uy of `f` one after the other (three components for [`compare`]).
pub fn cat(f: &Fields) -> Vec<f64> {
    [f.drho.clone(), f.ux.clone(), f.uy.clone()].concat()
}

/// The fluid nodes of `d` (the nodes [`compare`] looks at in a whole-run check).
pub fn fluid(d: &Domain) -> Vec<usize> {
    (0..d.nx * d.ny).filter(|n| !d.solid[*n]).collect()
}

/// `v` in f64.
pub fn widen(v: &[f32]) -> Vec<f64> {
    v.iter().map(|x| *x as f64).collect()
}
