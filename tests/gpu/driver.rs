//! Whole-driver runs on the GPU against the CPU path (lavapipe in CI): the same files
//! come out of either backend, and a capsule scene's vertices agree after 500 steps.

use crate::support::gpu as support;

use crate::support::resolve;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::Backend;
use capflow::membrane::{CapsuleSystem, Traction};
use capflow::run::{self, RunOptions};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const CAPSULE_SCENE: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n[run]\nsteps = 500\n";

fn files(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    for sub in ["", "frames", "fields"] {
        if let Ok(rd) = std::fs::read_dir(dir.join(sub)) {
            for e in rd {
                let p = e.unwrap().path();
                if p.is_file() {
                    out.insert(p.strip_prefix(dir).unwrap().to_path_buf());
                }
            }
        }
    }
    out
}

#[test]
fn capsule_vertices_match_cpu_f32_after_500_steps() {
    let Some(adapter) = support::adapter("capsule_vertices_match_cpu_f32_after_500_steps") else {
        return;
    };
    let r = resolve(CAPSULE_SCENE);
    // the default jump load (four probe sets) and the paper's outside traction
    for traction in [Traction::Jump, Traction::Outside] {
        let mut c = r.capsules.clone().unwrap();
        c.params.traction = traction;
        let mut cpu = CpuBackend::<f32>::new(&r.domain, 2);
        let mut gpu = GpuBackend::new(&r.domain, &adapter).unwrap();
        let mut a = CapsuleSystem::new(c.capsules.clone(), c.params, c.kernel, c.coupling);
        let mut b = CapsuleSystem::new(c.capsules.clone(), c.params, c.kernel, c.coupling);
        let s0 = gpu.queue_stats();
        for _ in 0..500 {
            a.step(&mut cpu).unwrap();
            b.step(&mut gpu).unwrap();
        }
        // one submission and one wait per coupled step (the first step's read of
        // its own stencils one more), every side job beside the device's step, the
        // steps whose points reach other nodes (a few in ten) included
        let q = gpu.queue_stats().since(&s0);
        eprintln!("{traction:?}: queue over 500 coupled steps {q:?}");
        assert!(q.submits <= 501 && q.waits <= 501, "{q:?}");
        assert_eq!((q.coupled, q.overlapped, q.rereads), (500, 500, 0), "{q:?}");
        assert!(q.rebuilt > 0, "{q:?}");
        let moved = (a.capsules[0].x[0][0] - c.capsules[0].x[0][0]).abs();
        assert!(
            moved > 0.05,
            "the capsule should have moved (moved {moved} dx)"
        );
        let mut worst = (0.0f64, 0);
        for (v, (p, q)) in a.capsules[0].x.iter().zip(&b.capsules[0].x).enumerate() {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d > worst.0 {
                worst = (d, v);
            }
        }
        eprintln!("{traction:?}: capsule after 500 steps: moved {moved:.4} dx; max vertex distance gpu-cpu {:.3e} dx at vertex {}", worst.0, worst.1);
        assert!(
            worst.0 < 1e-5,
            "{traction:?}: vertex {} differs by {:.3e} dx between GPU and CPU f32",
            worst.1,
            worst.0
        );
    }
}

#[test]
fn both_backends_write_the_same_files_with_the_same_values() {
    let Some(adapter) = support::adapter("both_backends_write_the_same_files_with_the_same_values")
    else {
        return;
    };
    let r = resolve(&CAPSULE_SCENE.replace(
        "steps = 500",
        "steps = 300\nframe_every = 150\nseries_every = 50",
    ));
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gpu-driver");
    let _ = std::fs::remove_dir_all(&root);
    let opts = |name: &str| RunOptions {
        out: root.join(name),
        progress: false,
        ..Default::default()
    };
    let mut cpu = CpuBackend::<f32>::new(&r.domain, 2);
    let mut gpu = GpuBackend::new(&r.domain, &adapter).unwrap();
    let sc = run::run(&r, &mut cpu, &opts("cpu")).unwrap();
    let sg = run::run(&r, &mut gpu, &opts("gpu")).unwrap();
    let (fc, fg) = (files(&root.join("cpu")), files(&root.join("gpu")));
    assert_eq!(fc, fg, "file sets differ");
    assert!(
        fc.iter()
            .any(|p| p.to_string_lossy().contains("frames/ux_0002.png")),
        "{fc:?}"
    );
    assert!(
        fc.contains(Path::new("capsules.csv")) && fc.contains(Path::new("summary.json")),
        "{fc:?}"
    );
    assert_eq!(sc.steps, sg.steps);
    assert_eq!(sg.backend.kind, "gpu");
    let (dc, dg) = (&sc.diagnostics, &sg.diagnostics);
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(1e-30);
    assert!(
        rel(dc.flux_in, dg.flux_in) < 1e-4 && rel(dc.flux_out, dg.flux_out) < 1e-4,
        "{dc:?} vs {dg:?}"
    );
    assert!(
        rel(dc.max_speed_over_uref, dg.max_speed_over_uref) < 1e-4,
        "{dc:?} vs {dg:?}"
    );
    let (cc, cg) = (&sc.capsules[0], &sg.capsules[0]);
    assert!(
        (cc.centre[0] - cg.centre[0]).abs() < 1e-5 && (cc.centre[1] - cg.centre[1]).abs() < 1e-5,
        "{cc:?} vs {cg:?}"
    );
    // The series files have the same rows.
    let rows = |p: &Path| std::fs::read_to_string(p).unwrap().lines().count();
    assert_eq!(
        rows(&root.join("cpu/capsules.csv")),
        rows(&root.join("gpu/capsules.csv"))
    );
    let _ = cpu.steps_done();
}

#[test]
fn the_steady_watch_reads_the_fields_only_when_it_samples() {
    let Some(adapter) = support::adapter("the_steady_watch_reads_the_fields_only_when_it_samples")
    else {
        return;
    };
    let text = "[geometry]\ntype = \"expansion\"\nl = 20\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
                [run]\nsteps = 400\ncheck_every = 20\nstop_at_steady = true\nsteady_tol = 1e-300\n";
    let r0 = resolve(text);
    // a sample every 100 steps (a tenth of the window), a check every 20
    let window = 1000.0 * r0.units.t_star(1);
    let mut r = resolve(&format!("{text}steady_window = {window:e}\n"));
    r.frame_steps.clear();
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gpu-driver-steady");
    let _ = std::fs::remove_dir_all(&root);
    let opts = RunOptions {
        out: root.clone(),
        progress: false,
        ..Default::default()
    };
    let mut gpu = GpuBackend::new(&r.domain, &adapter).unwrap();
    let s0 = gpu.queue_stats();
    let sum = run::run(&r, &mut gpu, &opts).unwrap();
    let q = gpu.queue_stats().since(&s0);
    assert_eq!(sum.steps, 400, "no steady stop at this tolerance");
    let full = 12 * (r.domain.nx * r.domain.ny) as u64;
    // the samples (one every 100 steps) and the end's: a handful of readbacks of the
    // fields, not one per check (20)
    eprintln!(
        "bytes down {} = {:.2} field readbacks",
        q.bytes_down,
        q.bytes_down as f64 / full as f64
    );
    assert!(
        q.bytes_down < 10 * full,
        "{} B down, {full} B a readback",
        q.bytes_down
    );
    let _ = std::fs::remove_dir_all(&root);
}
