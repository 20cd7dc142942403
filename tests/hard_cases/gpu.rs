//! The GPU subset of the hard cases (lavapipe in CI): the r/d = 0.75 capsule on the
//! GPU path keeps the invariants' bounds and follows the CPU f32 trajectory. Skips
//! (with a reason) where no adapter exists; fails instead under CI.

use crate::support::gpu as support;

use crate::support::hard_cases::*;
use capflow::backend::{BackendKind, Precision};

#[test]
fn rd075_on_the_gpu_path_matches_the_cpu() {
    if support::adapter("rd075_on_the_gpu_path_matches_the_cpu").is_none() {
        return;
    }
    let text = paper(
        "",
        &format!("coupling = \"dynamic\"\nca = 1e-3\n{}", one(0.75, 1.0, 0.0)),
    );
    let res = resolve(&text, 40, 0.5);
    let g = run(&res, BackendKind::Gpu, Precision::F32, 4);
    let c = run(&res, BackendKind::Cpu, Precision::F32, 4);
    report("gpu", &g);
    report("cpu", &c);
    assert!(g.failure.is_none(), "{:?}", g.failure);
    assert!(g.area_drift < 0.02 && !g.crossed && g.wall_gap > 0.0 && g.off_axis < 0.01);
    let dx = (g.x_cm[0] - c.x_cm[0]).abs();
    assert!(dx < 1e-4, "GPU and CPU x_cm/d differ by {dx:.3e}");
}
