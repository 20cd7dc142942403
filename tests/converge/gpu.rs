//! `capflow converge` on the GPU path (lavapipe in CI) for a capsule scene: the sweep
//! runs the coupled capsule on the wgpu backend at every resolution, and its errors
//! against the finest run match the CPU path's f32 sweep of the same scene, so the
//! accuracy-against-cost table means the same on either backend.

use crate::support::gpu as support;

use capflow::backend::{BackendKind, Precision};
use capflow::converge::{sweep, Study, Sweep};

fn run(kind: BackendKind, file: &std::path::Path) -> Study {
    sweep(&Sweep {
        scene: Some(file.to_path_buf()),
        ls: vec![30, 40],
        ds: Vec::new(),
        precisions: vec![Precision::F32],
        taus: vec![],
        collisions: vec![],
        couplings: vec![],
        kernels: vec![],
        until: 0.1,
        samples: 2,
        kind,
        threads: 2,
    })
    .unwrap()
}

#[test]
fn capsule_converge_runs_on_the_gpu_and_agrees_with_the_cpu() {
    if support::adapter("capsule_converge_runs_on_the_gpu").is_none() {
        return;
    }
    let file = std::env::temp_dir().join(format!("capflow-cgpu-{}.toml", std::process::id()));
    std::fs::copy("cases/paper/ld5.0_rd0.50_one.toml", &file).unwrap();
    let gpu = run(BackendKind::Gpu, &file);
    let cpu = run(BackendKind::Cpu, &file);
    std::fs::remove_file(&file).ok();
    print!("{gpu}{cpu}");
    // The backend that actually ran (BackendInfo::kind), not the one asked for.
    assert_eq!((gpu.backend.as_str(), cpu.backend.as_str()), ("gpu", "cpu"));
    let coarse = |s: &Study| {
        let r = s.rows.iter().find(|r| r.l == 30).unwrap();
        assert!(r.failure.is_none(), "{}: {:?}", s.backend, r.failure);
        assert!(r.steps > 0 && r.wall_s > 0.0 && r.mlups > 0.0);
        (r.l2.unwrap(), r.capsules.unwrap())
    };
    let ((lg, cg), (lc, cc)) = (coarse(&gpu), coarse(&cpu));
    // Both backends store shifted f32 populations; they differ by round-off (about
    // 1e-7 relative per step), far below the l = 30 vs l = 40 discretisation error.
    let close = |a: f64, b: f64, what: &str| {
        assert!(a > 0.0 && b > 0.0, "{what}: gpu {a:e}, cpu {b:e}");
        assert!(
            (a - b).abs() <= 1e-3 * b,
            "{what}: gpu {a:e} against cpu {b:e}"
        );
    };
    close(lg, lc, "field l2 error");
    for j in 0..4 {
        let ((mg, rg), (mc, rc)) = (cg.get(j), cc.get(j));
        close(mg, mc, &format!("observable {j} max"));
        close(rg, rc, &format!("observable {j} rms"));
    }
}
