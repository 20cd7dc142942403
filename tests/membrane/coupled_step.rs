//! `Backend::step_beside`'s two shapes, `Beside::ReadAfter` (spread, step,
//! interpolate in one call) and `Beside::ReadFirst` (read, membrane work, spread and
//! step in one hand-over), as the `Newton` coupling uses them: the next step's stencils built
//! before the fluid step and the fluid read with it give the same bits as the
//! separate calls one step later, on the CPU (the default method, overlapped) and on
//! the GPU (one submission, one readback per step). The baseline runs the separate
//! calls: `Plain` forwards every method but the coupled ones (so the trait's defaults
//! make the calls one after the other), and `wrap_periodic` on a non-periodic domain
//! (which moves nothing) drops the prefetched reading.

use crate::support::gpu as support;

use capflow::backend::cpu::{CpuBackend, Storage};
use capflow::backend::gpu::GpuBackend;
use capflow::backend::Backend;
use capflow::membrane::CapsuleSystem;
use capflow::scene::{self, Overrides, Resolved};
use std::path::Path;

const SCENE: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\ncount = 2\nspacing = 1.5\n[run]\nsteps = 60\n";

/// A backend seen through the trait's default coupled steps; `.1`: whether it says
/// it overlaps host work (then the coupling asks for the default `ReadFirst`).
struct Plain<'a>(&'a mut dyn Backend, bool);

impl Backend for Plain<'_> {
    fn host(&self) -> capflow::backend::Host<'_> {
        capflow::backend::Host {
            pool: self.0.host().pool,
            overlaps_read_first: self.1,
        }
    }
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
    fn set_marker_forces(&mut self, st: &capflow::ib::Stencils, f: &[[f64; 2]]) {
        self.0.set_marker_forces(st, f)
    }
    fn interpolate(&mut self, st: &capflow::ib::Stencils) -> Vec<capflow::ib::Probe> {
        self.0.interpolate(st)
    }
    fn interpolate_at(
        &mut self,
        st: &capflow::ib::Stencils,
        at: capflow::ib::ReadAt<'_>,
    ) -> Vec<capflow::ib::Probe> {
        self.0.interpolate_at(st, at)
    }
}

fn resolve() -> Resolved {
    crate::support::resolve(SCENE)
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
        b.step(&mut Plain(&mut *y, false)).unwrap();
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
        b.step(&mut Plain(&mut y, false)).unwrap();
    }
    let (dx, dy) = (x.queue_stats().since(&sx), y.queue_stats().since(&sy));
    eprintln!("per coupled step: batched {dx:?} / {n}, separate {dy:?} / {n}");
    assert_eq!(dx.submits, n, "one submission per coupled step");
    assert_eq!(dx.waits, n, "one wait (the readback) per coupled step");
    assert!(dx.dispatches <= 4 * n, "spread, two per step, interpolate");
    assert_eq!(
        dx.coupled, n,
        "every step through ReadAfter with its points"
    );
    assert_eq!(
        dx.overlapped, n,
        "every step's side job ran while the device stepped"
    );
    same_bits(&a, &b);
    // bytes up per step: while the stencils reach the same nodes, 8 bytes a read
    // point (its offset) and per marker its force and offset, no weights (the
    // device computes them, the supports the walls cut included); a step whose
    // stencils moved to other nodes uploads those too
    let markers: usize = a.capsules.iter().map(|c| c.nv()).sum();
    let reads = 5 * markers; // vertices and the traction's four probe sets
    let bound = (8 * reads + 16 * markers) as u64;
    let steps: Vec<_> = (0..n)
        .map(|_| {
            let s = x.queue_stats();
            a.step(&mut x).unwrap();
            b.wrap_periodic(&r.domain);
            b.step(&mut Plain(&mut y, false)).unwrap();
            x.queue_stats().since(&s)
        })
        .collect();
    // every step, those whose points reach other nodes included: one submission,
    // one wait, the side job beside the device's step
    for (k, q) in steps.iter().enumerate() {
        assert!(q.submits <= 1 && q.waits <= 1, "step {k}: {q:?}");
        assert_eq!((q.coupled, q.overlapped), (1, 1), "step {k}: {q:?}");
    }
    let rebuilt = steps.iter().filter(|q| q.rebuilt == 1).count();
    eprintln!("{rebuilt} of {n} steps with points that reach other nodes");
    assert!(rebuilt > 0, "some steps' points cross a lattice line");
    let mut per: Vec<u64> = steps.iter().map(|q| q.bytes_up).collect();
    per.sort_unstable();
    eprintln!("bytes up per coupled step {per:?}, bound {bound} ({markers} markers)");
    // the fewest at most that (weights would add 64 B a marker); the median
    // with the nodes of the points that reached other nodes, 64 B a point, for a
    // tenth of the read points
    assert!(
        per[0] <= bound,
        "the fewest bytes up in a step {} > {bound}",
        per[0]
    );
    let slack = (64 * reads / 10) as u64;
    assert!(
        per[per.len() / 2] <= bound + slack,
        "median {} > {bound} + {slack}",
        per[per.len() / 2]
    );
    assert!(
        dy.submits >= 3 * n,
        "separate calls: spread, step, interpolate"
    );
    same_bits(&a, &b);
    assert_eq!(x.save_state(), y.save_state());
}

/// Three capsules, far enough from the lattice's top and bottom rows that the
/// overlapped step has free row bands.
const WIDE: &str = "[geometry]\ntype = \"expansion\"\nl = 60\nl_over_d = 5\n[flow]\nre = 0.1\n\
[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\ncount = 3\nspacing = 1.0\n[run]\nsteps = 40\n";

/// Run `steps` coupled steps of the `WIDE` capsules on a `threads`-thread CPU backend,
/// with `overlap` as given; the system and the backend's state.
fn run_wide(
    storage: Storage,
    threads: usize,
    overlap: bool,
    steps: usize,
) -> (CapsuleSystem, capflow::backend::State) {
    let f = Path::new("wide.toml");
    let r = scene::resolve(scene::parse(WIDE, f).unwrap(), f, &Overrides::default()).unwrap();
    let lay = capflow::backend::cpu::Layout::from_env(&r.domain);
    let mut b = CpuBackend::<f32>::with_storage(&r.domain, threads, lay, storage);
    assert_eq!(b.storage(), storage);
    let (mut s, _) = systems(&r);
    s.overlap = overlap;
    for _ in 0..steps {
        s.step(&mut b).unwrap();
    }
    assert_eq!(b.steps_done(), steps as u64);
    (s, b.save_state())
}

#[test]
fn overlapped_step_gives_the_bits_of_the_step_between_fluid_steps() {
    for storage in [Storage::InPlace, Storage::TwoBuffers] {
        let (a, sa) = run_wide(storage, 2, true, 40);
        let (b, sb) = run_wide(storage, 2, false, 40);
        same_bits(&a, &b);
        assert!(sa == sb, "populations differ ({storage:?})");
        // and on one thread, where the side job runs before every band
        let (c, sc) = run_wide(storage, 1, true, 40);
        same_bits(&a, &c);
        assert!(sa == sc, "one thread differs ({storage:?})");
    }
}

#[test]
fn overlapped_step_matches_the_default_calls_one_after_the_other() {
    let r = resolve();
    let mut x = CpuBackend::<f64>::new(&r.domain, 2);
    let mut y = CpuBackend::<f64>::new(&r.domain, 2);
    let (mut a, mut b) = systems(&r);
    for _ in 0..40 {
        a.step(&mut x).unwrap();
        b.step(&mut Plain(&mut y, true)).unwrap();
    }
    same_bits(&a, &b);
    assert_eq!(x.save_state(), y.save_state());
}

#[test]
fn a_membrane_failure_in_an_overlapped_step_is_not_counted_as_a_step() {
    let r = resolve();
    let mut x = CpuBackend::<f64>::new(&r.domain, 2);
    let (mut a, _) = systems(&r);
    a.step(&mut x).unwrap();
    a.step(&mut x).unwrap();
    // no area is good enough: the next step's check fails
    a.params.max_area_error = -1.0;
    let before = x.steps_done();
    let e = a.step(&mut x).expect_err("the area check fails");
    assert!(e.to_string().contains("invariant `area` failed"), "{e}");
    assert_eq!(x.steps_done(), before);
    assert_eq!(a.steps(), 2);
}

fn probe_bits(q: &[capflow::ib::Probe]) -> Vec<[u64; 6]> {
    q.iter().map(|p| p.values().map(f64::to_bits)).collect()
}

/// `q` with the values `reads` does not ask for at each point zeroed, as the CPU's
/// overlapped step returns them.
fn only(reads: capflow::ib::Reads, q: Vec<capflow::ib::Probe>) -> Vec<capflow::ib::Probe> {
    use capflow::ib::Reads;
    q.into_iter()
        .enumerate()
        .map(|(k, mut p)| {
            match reads {
                Reads::All => {}
                Reads::Split(n) if k < n => p.stress = [0.0; 3],
                Reads::Split(_) => p.u = [0.0; 2],
            }
            p
        })
        .collect()
}

/// The CPU's overlapped step on its own against the calls one after the other on a
/// twin: stencils reaching the open inlet and outlet (whose values read the in-place
/// scratch of the open rules, so no band may step before them) or only the bulk,
/// constant forces, both storage schemes, four steps (both in-place forms), reading
/// every value or the first point's velocity and the second's stress in turn; then a
/// host that stops, which leaves the step count as it was.
#[test]
fn cpu_overlapped_step_reads_and_steps_as_the_calls_one_after_the_other() {
    use capflow::backend::beside::NextStencils;
    use capflow::backend::Done as Overlapped;
    use capflow::ib::{build_stencils, TransferKernel};
    use capflow::ib::{Probe, Reads};
    use std::sync::{Arc, Mutex};
    let r = resolve();
    let d = &r.domain;
    let (nx, ny) = (d.nx as f64, d.ny as f64);
    let open = [[1.3, 0.5 * ny + 0.4], [nx - 2.2, 0.5 * ny - 0.3]];
    let bulk = [
        [0.3 * nx + 0.37, 0.5 * ny + 0.21],
        [0.3 * nx + 2.1, 0.5 * ny - 1.6],
    ];
    for storage in [Storage::InPlace, Storage::TwoBuffers] {
        for pts in [&open[..], &bulk[..]] {
            let st = Arc::new(build_stencils(TransferKernel::Mls, pts, d).unwrap());
            let lay = capflow::backend::cpu::Layout::from_env(d);
            let mut x = CpuBackend::<f32>::with_storage(d, 2, lay.clone(), storage);
            let mut y = CpuBackend::<f32>::with_storage(d, 2, lay, storage);
            x.step(30);
            y.step(30);
            let forces: Vec<[f64; 2]> = (0..pts.len())
                .map(|k| [1e-4 * (k as f64 + 1.0), -2e-4])
                .collect();
            for s in 0..4 {
                let got: Mutex<Vec<Probe>> = Mutex::new(Vec::new());
                let host = |q: Vec<Probe>| {
                    *got.lock().unwrap() = q;
                    Some(forces.clone())
                };
                let reads = [Reads::All, Reads::Split(1)][s % 2];
                let none = |_: &capflow::domain::Domain| None::<NextStencils>;
                let done = read_first(&mut x, &st, reads, &st, &host, &none);
                assert!(matches!(done, Overlapped::Stepped(None)));
                let want = only(reads, y.interpolate(&st));
                y.set_marker_forces(&st, &forces);
                y.step(1);
                let got = got.into_inner().unwrap();
                assert_eq!(
                    probe_bits(&got),
                    probe_bits(&want),
                    "step {s}, {storage:?}, points {pts:?}"
                );
                assert!(
                    x.save_state() == y.save_state(),
                    "step {s}, {storage:?}, points {pts:?}"
                );
            }
            let before = x.steps_done();
            let stop = read_first(
                &mut x,
                &st,
                Reads::All,
                &st,
                &|_: Vec<Probe>| None,
                &|_: &capflow::domain::Domain| None::<NextStencils>,
            );
            assert!(matches!(stop, Overlapped::Stopped));
            assert_eq!(x.steps_done(), before);
        }
    }
}

/// The next stencils a side job returns, read and spread at in the next overlapped
/// step, against the calls one after the other on a twin: points moved a little (the
/// same nodes, new weights: the numbering and the spread's slots are reused) and
/// across a lattice line (new nodes: numbered and slotted afresh), in turn, reading
/// and spreading at different point sets, both storage schemes; two points read for
/// their velocity, one for its stress.
#[test]
fn cpu_overlapped_steps_read_and_spread_at_the_next_stencils_the_side_job_built() {
    use capflow::backend::beside::NextStencils;
    use capflow::backend::Done as Overlapped;
    use capflow::ib::{build_stencils, TransferKernel};
    use capflow::ib::{Probe, Reads, Stencils};
    use std::sync::{Arc, Mutex};
    let r = resolve();
    let d = &r.domain;
    let (nx, ny) = (d.nx as f64, d.ny as f64);
    let base = [
        [0.3 * nx + 0.37, 0.5 * ny + 0.21],
        [0.3 * nx + 2.1, 0.5 * ny - 1.6],
        [0.4 * nx + 0.6, 0.5 * ny + 1.45],
    ];
    // step s's points: a shift of 0.01 s along x, and one lattice spacing more on
    // steps 2 and 5 (each shift but those keeps every point's nodes)
    let at = |s: usize, dy: f64| -> Vec<[f64; 2]> {
        let jump = [0, 0, 1, 1, 1, 2, 2][s] as f64;
        base.iter()
            .map(|p| [p[0] + 0.01 * s as f64 + jump, p[1] + dy])
            .collect()
    };
    let read_at = |s: usize| build_stencils(TransferKernel::Mls, &at(s, 0.0), d).unwrap();
    let spread_at = |s: usize| build_stencils(TransferKernel::Mls, &at(s, 0.3), d).unwrap();
    let same = |a: &Stencils, b: &Stencils| a.start == b.start && a.node == b.node;
    assert!(same(&read_at(0), &read_at(1)) && !same(&read_at(1), &read_at(2)));
    assert!(same(&spread_at(3), &spread_at(4)) && !same(&spread_at(4), &spread_at(5)));
    for storage in [Storage::InPlace, Storage::TwoBuffers] {
        let lay = capflow::backend::cpu::Layout::from_env(d);
        let mut x = CpuBackend::<f32>::with_storage(d, 2, lay.clone(), storage);
        let mut y = CpuBackend::<f32>::with_storage(d, 2, lay, storage);
        x.step(30);
        y.step(30);
        let (mut read, mut spread) = (Arc::new(read_at(0)), Arc::new(spread_at(0)));
        for s in 0..6 {
            let forces: Vec<[f64; 2]> = (0..base.len())
                .map(|k| [1e-4 * (k as f64 + 1.0 + s as f64), -2e-4])
                .collect();
            let got: Mutex<Vec<Probe>> = Mutex::new(Vec::new());
            let host = |q: Vec<Probe>| {
                *got.lock().unwrap() = q;
                Some(forces.clone())
            };
            // the next spread goes in as the side job gave it (its slots are found by
            // identity)
            let next_spread = Arc::new(spread_at(s + 1));
            let side = |_: &capflow::domain::Domain| {
                Some(NextStencils {
                    read: read_at(s + 1),
                    spread: Some(next_spread.clone()),
                })
            };
            let reads = Reads::Split(2);
            let done = read_first(&mut x, &read, reads, &spread, &host, &side);
            let want = only(reads, y.interpolate(&read));
            y.set_marker_forces(&spread, &forces);
            y.step(1);
            assert_eq!(
                probe_bits(&got.into_inner().unwrap()),
                probe_bits(&want),
                "step {s}, {storage:?}"
            );
            assert!(x.save_state() == y.save_state(), "step {s}, {storage:?}");
            let Overlapped::Stepped(Some(next)) = done else {
                panic!("step {s}: no next stencils")
            };
            assert!(same(&next, &read_at(s + 1)), "step {s}");
            read = next;
            spread = next_spread;
        }
    }
}

/// The GPU's `ReadAfter` without the points (the side job first, then spread, steps
/// and read in one submission) against the plain order on a twin: the same probes
/// and populations, one submission and one wait; and a side job that builds no
/// stencils still spreads and steps.
#[test]
fn gpu_read_after_without_points_is_the_plain_order_in_one_submission() {
    use capflow::backend::beside::{serially, HostPool, NextStencils, ReadAfter};
    use capflow::backend::{Beside, Done};
    use capflow::ib::{build_stencils, TransferKernel};
    let Some(adapter) = support::adapter("gpu_read_after_without_points") else {
        return;
    };
    let r = resolve();
    let d = &r.domain;
    let mut x = GpuBackend::new(d, &adapter).unwrap();
    let mut y = GpuBackend::new(d, &adapter).unwrap();
    let pts = [[0.3 * d.nx as f64 + 0.37, 0.5 * d.ny as f64 + 0.21]];
    let st = build_stencils(TransferKernel::Mls, &pts, d).unwrap();
    let forces = [[2e-4, -1e-4]];
    let side = |_: &capflow::domain::Domain, _: &dyn HostPool| {
        Some(NextStencils {
            read: st.clone(),
            spread: None,
        })
    };
    let job = || {
        Beside::ReadAfter(ReadAfter {
            spread: &st,
            forces: &forces,
            n: 3,
            at: None,
            side: &side,
        })
    };
    let s0 = x.queue_stats();
    let got = x.step_beside(job()).done;
    let q = x.queue_stats().since(&s0);
    let want = serially(&mut y, job()).done;
    let (Done::Read(Some((_, a))), Done::Read(Some((_, b)))) = (got, want) else {
        panic!("both read")
    };
    assert_eq!(probe_bits(&a), probe_bits(&b));
    assert_eq!((q.submits, q.waits), (1, 1), "{q:?}");
    let none = |_: &capflow::domain::Domain, _: &dyn HostPool| None::<NextStencils>;
    let no_read = || {
        Beside::ReadAfter(ReadAfter {
            spread: &st,
            forces: &forces,
            n: 2,
            at: None,
            side: &none,
        })
    };
    assert!(matches!(x.step_beside(no_read()).done, Done::Read(None)));
    assert!(matches!(serially(&mut y, no_read()).done, Done::Read(None)));
    assert_eq!(x.steps_done(), 5);
    assert_eq!(x.save_state(), y.save_state());
}

/// `x`'s `Beside::ReadFirst` step and what it did.
fn read_first(
    x: &mut dyn Backend,
    read: &std::sync::Arc<capflow::ib::Stencils>,
    reads: capflow::ib::Reads,
    spread: &std::sync::Arc<capflow::ib::Stencils>,
    host: &capflow::backend::beside::HostWork,
    side: &capflow::backend::beside::SideWork,
) -> capflow::backend::Done {
    let job = capflow::backend::beside::ReadFirst {
        read,
        reads,
        spread,
        host,
        side,
    };
    x.step_beside(capflow::backend::Beside::ReadFirst(job)).done
}
