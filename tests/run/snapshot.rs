//! The last good state a run keeps ([`Backend::snapshot`]): a restore gives the
//! state back bit for bit on both backends (on the GPU without reading anything
//! back), and a run that breaks an invariant ends on the state it kept: the fields it
//! reports as the last good ones are those of a run stopped at that step. The GPU
//! cases run on lavapipe in CI (skipped, with a reason, where no adapter exists).

use crate::support::gpu as support;

use crate::support::resolve;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::{Backend, State};
use capflow::domain::Domain;
use capflow::run::{self, RunError, RunOptions};
use capflow::scene::Resolved;
use std::path::{Path, PathBuf};

fn bits(s: &State) -> (u64, Vec<u64>, Vec<u64>) {
    let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect();
    (s.step, b(&s.g), b(&s.extra))
}

/// A lattice with every kind of state: bulk, walls, a velocity inlet and a convective
/// outlet (which keeps boundary history), and a marker force acting.
fn domain() -> Domain {
    support::expansion(48, 24, 10, 12, 0.04, 0.8)
}

fn marker_force(b: &mut dyn Backend) {
    let d = b.domain().clone();
    let pts = [[30.3, 12.2], [31.7, 11.4], [29.1, 13.6]];
    let st = capflow::ib::build_stencils(capflow::ib::TransferKernel::Peskin4, &pts, &d).unwrap();
    b.set_marker_forces(&st, &[[2e-4, -1e-4], [-1e-4, 3e-4], [1e-4, 1e-4]]);
}

/// Step, snapshot, step on, restore: the state and the steps after it repeat bit for
/// bit, and the snapshot read back is the state it was taken of.
fn restore_repeats(b: &mut dyn Backend) {
    marker_force(b);
    b.step(37);
    let at = b.save_state();
    let mut snap = b.snapshot();
    assert_eq!(snap.step(), 37);
    b.step(53);
    let later = b.save_state();
    assert_ne!(
        bits(&later).1,
        bits(&at).1,
        "the state should have moved on"
    );
    b.restore(&snap);
    assert_eq!(b.steps_done(), 37);
    assert!(bits(&b.save_state()) == bits(&at), "restored state differs");
    b.step(53);
    assert!(
        bits(&b.save_state()) == bits(&later),
        "the steps after a restore differ"
    );
    assert!(bits(&b.snapshot_state(&snap)) == bits(&at));
    // a snapshot taken again into the same storage holds the new state
    b.snapshot_into(&mut snap);
    assert_eq!(snap.step(), 90);
    b.step(5);
    b.restore(&snap);
    assert!(bits(&b.save_state()) == bits(&later));
}

/// CPU f32 and f64, then the GPU (on the device).
#[test]
fn snapshot_restores_bit_for_bit_on_every_backend_and_precision() {
    restore_repeats(&mut CpuBackend::<f32>::new(&domain(), 2));
    restore_repeats(&mut CpuBackend::<f64>::new(&domain(), 2));
    let Some(adapter) =
        support::adapter("snapshot_restores_bit_for_bit_on_every_backend_and_precision")
    else {
        return;
    };
    let mut b = GpuBackend::new(&domain(), &adapter).unwrap();
    restore_repeats(&mut b);
    // taking and restoring a snapshot reads nothing back and does not wait
    b.wait();
    let q0 = b.queue_stats();
    let mut snap = b.snapshot();
    b.snapshot_into(&mut snap);
    b.restore(&snap);
    let q = b.queue_stats().since(&q0);
    assert_eq!((q.bytes_down, q.bytes_up, q.waits), (0, 0, 0), "{q:?}");
    assert!(matches!(snap, capflow::backend::Snapshot::Device(_)));
}

/// A channel between walls, periodic along x, driven by a body force, with one
/// capsule: `FORCE`, `CA` and the series interval (32 steps unless given) pick how
/// and where it fails.
const CAPSULE_BOX: &str = "[geometry]\ntype = \"box\"\nnx = 48\nny = 32\n[boundaries]\n\
left = { type = \"periodic\" }\nright = { type = \"periodic\" }\nbottom = { type = \"wall\" }\n\
top = { type = \"wall\" }\n[flow]\ntau = 1.0\nbody_force = [FORCE, 0.0]\nu_ref = 0.01\nl_ref = 16\n\
[capsules]\nca = CA\n[[capsules.list]]\nr_over_d = 0.25\ncenter = [1.5, 1.0]\n[run]\n\
steps = STEPS\ncheck_every = 100\nSERIES";

fn capsule_box(force: &str, ca: &str, series: &str, steps: u64) -> Resolved {
    resolve(
        &CAPSULE_BOX
            .replace("FORCE", force)
            .replace("CA", ca)
            .replace("SERIES", series)
            .replace("STEPS", &steps.to_string()),
    )
}

fn out(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("snapshot-{name}"));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn diagnostics(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["diagnostics"].clone()
}

/// Run `failing` (which must break an invariant) and the same scene stopped at the
/// failing run's last good step, both on a fresh backend from `make`; the failing
/// run's last good fields (its summary's diagnostics) must be those of the stopped
/// run, bit for bit. Returns (failing step, last good step, "unstable"/"membrane").
fn ends_on_its_last_good_state(
    name: &str,
    failing: &Resolved,
    at: impl Fn(u64) -> Resolved,
    make: &dyn Fn(&Domain) -> Box<dyn Backend>,
) -> (u64, u64, &'static str) {
    let dir = out(&format!("{name}-fail"));
    let opts = RunOptions {
        out: dir.clone(),
        ..Default::default()
    };
    let (step, good, kind) = match run::run(failing, make(&failing.domain).as_mut(), &opts) {
        Err(RunError::Unstable {
            step,
            last_good_step,
            ..
        }) => (step, last_good_step, "unstable"),
        Err(RunError::Membrane {
            step,
            last_good_step,
            ..
        }) => (step, last_good_step, "membrane"),
        other => panic!("{name}: expected a failed run, got {other:?}"),
    };
    assert!(
        dir.join("last_good.vti").is_file(),
        "{name}: no last_good.vti"
    );
    let stopped = at(good);
    let dir2 = out(&format!("{name}-stopped"));
    let opts2 = RunOptions {
        out: dir2.clone(),
        ..Default::default()
    };
    let s = run::run(&stopped, make(&stopped.domain).as_mut(), &opts2).unwrap();
    assert_eq!(s.steps, good);
    assert_eq!(
        diagnostics(&dir),
        diagnostics(&dir2),
        "{name}: the last good fields of the failed run (step {good}) are not those of the run stopped there"
    );
    (step, good, kind)
}

fn both_failures(
    make: &dyn Fn(&Domain) -> Box<dyn Backend>,
    name: &str,
) -> [(u64, u64, &'static str); 2] {
    // Mach limit: the breach lies inside a chunk of 32 steps (the series interval), so
    // the run goes back to the chunk's start and steps one at a time to it
    let mach = ends_on_its_last_good_state(
        &format!("{name}-mach"),
        &capsule_box("6e-4", "1e-2", "", 3000),
        |s| capsule_box("6e-4", "1e-2", "", s),
        make,
    );
    assert_eq!(mach.2, "unstable");
    assert_eq!(mach.1 + 1, mach.0);
    assert_ne!(
        mach.0 % 32,
        0,
        "the breach should lie inside a chunk: {mach:?}"
    );
    // a soft membrane fails its displacement check: the run ends on the last chunk
    // boundary's state, steps behind the failure (chunks of 20 steps here, so that the
    // backend has moved past the kept state on both backends: cpu f32 fails at step
    // 51, the GPU at 33)
    let series = "series_every = 20\n";
    let membrane = ends_on_its_last_good_state(
        &format!("{name}-membrane"),
        &capsule_box("1e-4", "1e-3", series, 3000),
        |s| capsule_box("1e-4", "1e-3", series, s),
        make,
    );
    assert_eq!(membrane.2, "membrane");
    assert!(
        membrane.1 + 1 < membrane.0,
        "the failure should lie steps past the kept state (else nothing is restored; pick another series_every): {membrane:?}"
    );
    [mach, membrane]
}

/// CPU f32, then the GPU (which restores its device snapshot) against it.
#[test]
fn a_run_ends_on_its_last_good_state_on_every_backend() {
    let c = both_failures(&|d| Box::new(CpuBackend::<f32>::new(d, 2)), "cpu");
    eprintln!("cpu f32: {c:?}");
    let Some(adapter) = support::adapter("a_run_ends_on_its_last_good_state_on_every_backend")
    else {
        return;
    };
    let g = both_failures(&|d| Box::new(GpuBackend::new(d, &adapter).unwrap()), "gpu");
    eprintln!("gpu: {g:?}; cpu f32: {c:?}");
    // the fluid breach is where the CPU f32 run finds it (the membrane failure, an
    // instability, grows from rounding and comes at another step)
    assert_eq!(
        g[0], c[0],
        "the GPU run should break the Mach limit where the CPU f32 run does"
    );
}

/// A fluid-only GPU run reads back a few bytes per stability check (the reduction),
/// not the fields or the populations: here 20 checks, and one fields pass for the
/// frame at the end (which the summary reuses).
#[test]
fn gpu_run_reads_back_a_few_bytes_per_check() {
    let Some(adapter) = support::adapter("gpu_run_reads_back_a_few_bytes_per_check") else {
        return;
    };
    let r = resolve(
        "[geometry]\ntype=\"box\"\nnx=48\nny=32\n[boundaries]\nleft={type=\"periodic\"}\n\
right={type=\"periodic\"}\nbottom={type=\"wall\"}\ntop={type=\"wall\"}\n[flow]\ntau=0.8\n\
body_force=[1e-6,0.0]\nu_ref=0.01\nl_ref=16\n[run]\nsteps=2000\ncheck_every=100\n",
    );
    let mut b = GpuBackend::new(&r.domain, &adapter).unwrap();
    let opts = RunOptions {
        out: out("readback"),
        checkpoint_every: None,
        ..Default::default()
    };
    let q0 = b.queue_stats();
    run::run(&r, &mut b, &opts).unwrap();
    let q = b.queue_stats().since(&q0);
    let fields_pass = 12 * (r.domain.nx * r.domain.ny) as u64;
    eprintln!("2000 steps, 20 checks: {q:?} (one fields pass: {fields_pass} B)");
    assert!(
        q.bytes_down <= fields_pass + 20 * 64,
        "{} B read back over 20 checks: more than the checks' reductions and one fields pass",
        q.bytes_down
    );
    // waits: one per check's reduction, one for the frame's fields, and at most one per
    // step submission (4 per chunk of 100 steps: bounding the work in flight, which
    // after a check waits on finished submissions and returns at once); keeping the
    // fields and the populations on the host took 2 more per check
    assert!(q.waits <= 20 * (1 + 4) + 1, "{q:?}");
}
