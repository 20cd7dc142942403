//! `Backend::coupled_step` (spread, step, interpolate in one call) as the `Newton`
//! coupling uses it: the next step's stencils built before the fluid step and the
//! fluid read with it give the same bits as the separate calls one step later, on the
//! CPU (the default method) and on the GPU (one submission, one readback per step).
//! The baseline runs the separate calls: `Plain` forwards every method but
//! `coupled_step` (so the trait's default makes the three calls), and `wrap_periodic`
//! on a non-periodic domain (which moves nothing) drops the prefetched reading.

#[path = "support/gpu.rs"]
mod support;

use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::Backend;
use capflow::membrane::CapsuleSystem;
use capflow::scene::{self, Overrides, Resolved};
use std::path::Path;

const SCENE: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\ncount = 2\nspacing = 1.5\n[run]\nsteps = 60\n";

/// A backend seen through the trait's default `coupled_step`.
struct Plain<'a>(&'a mut dyn Backend);

impl Backend for Plain<'_> {
    fn info(&self) -> capflow::backend::BackendInfo {
        self.0.info()
    }
    fn domain(&self) -> &capflow::domain::Domain {
        self.0.domain()
    }
    fn step(&mut self, n: u64) {
        self.0.step(n)
    }
    fn steps_done(&self) -> u64 {
        self.0.steps_done()
    }
    fn fields(&mut self) -> capflow::domain::Fields {
        self.0.fields()
    }
    fn save_state(&mut self) -> capflow::backend::State {
        self.0.save_state()
    }
    fn load_state(&mut self, s: &capflow::backend::State) {
        self.0.load_state(s)
    }
    fn set_marker_forces(&mut self, st: &capflow::backend::Stencils, f: &[[f64; 2]]) {
        self.0.set_marker_forces(st, f)
    }
    fn interpolate(&mut self, st: &capflow::backend::Stencils) -> Vec<capflow::backend::Probe> {
        self.0.interpolate(st)
    }
    fn host_threads(&self) -> usize {
        self.0.host_threads()
    }
    fn host_run(&self, job: &(dyn Fn(usize) + Sync)) {
        self.0.host_run(job)
    }
}

fn resolve() -> Resolved {
    let f = Path::new("coupled-step-test.toml");
    scene::resolve(scene::parse(SCENE, f).unwrap(), f, &Overrides::default()).unwrap()
}

fn systems(r: &Resolved) -> (CapsuleSystem, CapsuleSystem) {
    let c = r.capsules.clone().unwrap();
    let s = || CapsuleSystem::new(c.capsules.clone(), c.params, c.kernel, c.coupling);
    (s(), s())
}

/// Run `steps` coupled steps on both backends, `b`'s system without the prefetch.
fn run_pair(
    r: &Resolved,
    x: &mut dyn Backend,
    y: &mut dyn Backend,
    steps: usize,
) -> (CapsuleSystem, CapsuleSystem) {
    let (mut a, mut b) = systems(r);
    for _ in 0..steps {
        a.step(x).unwrap();
        b.wrap_periodic(&r.domain);
        b.step(&mut Plain(&mut *y)).unwrap();
    }
    (a, b)
}

fn same_bits(a: &CapsuleSystem, b: &CapsuleSystem) {
    for (ca, cb) in a.capsules.iter().zip(&b.capsules) {
        for (p, q) in ca.x.iter().zip(&cb.x) {
            assert_eq!(
                (p[0].to_bits(), p[1].to_bits()),
                (q[0].to_bits(), q[1].to_bits())
            );
        }
    }
}

#[test]
fn prefetched_reading_gives_the_same_bits_on_the_cpu() {
    let r = resolve();
    let mut x = CpuBackend::<f64>::new(&r.domain, 2);
    let mut y = CpuBackend::<f64>::new(&r.domain, 2);
    let (a, b) = run_pair(&r, &mut x, &mut y, 60);
    same_bits(&a, &b);
    assert_eq!(x.save_state(), y.save_state());
    assert_ne!(a.capsules[0].x, r.capsules.as_ref().unwrap().capsules[0].x);
}

#[test]
fn gpu_coupled_step_is_one_submission_with_the_same_bits() {
    let Some(adapter) = support::adapter("gpu_coupled_step_is_one_submission_with_the_same_bits")
    else {
        return;
    };
    let r = resolve();
    let mut x = GpuBackend::new(&r.domain, &adapter).unwrap();
    let mut y = GpuBackend::new(&r.domain, &adapter).unwrap();
    let (mut a, mut b) = run_pair(&r, &mut x, &mut y, 30);
    same_bits(&a, &b);
    // queue use per coupled step, with and without the batched call
    let (sx, sy) = (x.queue_stats(), y.queue_stats());
    let n = 10;
    for _ in 0..n {
        a.step(&mut x).unwrap();
        b.wrap_periodic(&r.domain);
        b.step(&mut Plain(&mut y)).unwrap();
    }
    let (dx, dy) = (x.queue_stats().since(&sx), y.queue_stats().since(&sy));
    eprintln!("per coupled step: batched {dx:?} / {n}, separate {dy:?} / {n}");
    assert_eq!(dx.submits, n, "one submission per coupled step");
    assert_eq!(dx.waits, n, "one wait (the readback) per coupled step");
    assert!(
        dy.submits >= 3 * n,
        "separate calls: spread, step, interpolate"
    );
    same_bits(&a, &b);
    assert_eq!(x.save_state(), y.save_state());
}
