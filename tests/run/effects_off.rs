//! Only the effects a scene calls for: a fluid-only scene runs no IB pass (no
//! interpolation, no spreading) through the run driver on the CPU path and keeps the
//! force-free kernels (no force field is ever allocated); switching the hydrodynamic
//! probes off removes their interpolation; a zero body force keeps the force-free
//! kernels on both backends; `capflow check` lists exactly the passes. The GPU runs
//! are on lavapipe in CI (skipped without an adapter outside CI).

use crate::support::gpu as support;

use crate::support::resolve;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::{Backend, BackendInfo, State};
use capflow::domain::{Domain, Fields};
use capflow::ib::{Probe, Stencils};
use capflow::scene::passes::{step_passes, Path as P};
use capflow::scene::Resolved;

/// A backend that counts the IB calls it forwards.
struct Counting<B> {
    inner: B,
    interpolated_points: usize,
    interpolations: usize,
    spreads: usize,
}

impl<B> Counting<B> {
    fn new(inner: B) -> Self {
        Counting {
            inner,
            interpolated_points: 0,
            interpolations: 0,
            spreads: 0,
        }
    }
}

impl<B: Backend> Backend for Counting<B> {
    fn info(&self) -> BackendInfo {
        self.inner.info()
    }
    fn domain(&self) -> &Domain {
        self.inner.domain()
    }
    fn step(&mut self, n: u64) {
        self.inner.step(n)
    }
    fn steps_done(&self) -> u64 {
        self.inner.steps_done()
    }
    fn fields(&mut self) -> Fields {
        self.inner.fields()
    }
    fn save_state(&mut self) -> State {
        self.inner.save_state()
    }
    fn load_state(&mut self, s: &State) {
        self.inner.load_state(s)
    }
    fn set_marker_forces(&mut self, st: &Stencils, f: &[[f64; 2]]) {
        self.spreads += 1;
        self.inner.set_marker_forces(st, f)
    }
    fn interpolate(&mut self, st: &Stencils) -> Vec<Probe> {
        self.interpolations += 1;
        self.interpolated_points += st.len();
        self.inner.interpolate(st)
    }
    // Forwarded so that the GPU backend keeps its device-side check. `coupled_step`
    // is not: its default calls the counted methods above.
    fn health(&mut self, rho_band: f64, max_mach: f64) -> Option<capflow::domain::health::Breach> {
        self.inner.health(rho_band, max_mach)
    }
}

/// Run `res` through the run driver into a scratch folder; the steps it ran.
fn run_through_the_driver(res: &Resolved, b: &mut dyn Backend, tag: &str) -> u64 {
    let out = std::env::temp_dir().join(format!("capflow-effects-{tag}-{}", std::process::id()));
    let opts = capflow::run::RunOptions {
        out: out.clone(),
        progress: false,
        ..Default::default()
    };
    let s = capflow::run::run(res, b, &opts).unwrap();
    std::fs::remove_dir_all(&out).ok();
    s.steps
}

const FLUID: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n\
    [flow]\nre = 0.1\n[run]\nsteps = 300\n[output]\nquantities = []\nvtk = false\n";

/// The CPU path (f32), then the GPU.
#[test]
fn fluid_only_scene_runs_no_ib_pass_on_every_backend() {
    let res = resolve(FLUID);
    let mut b = Counting::new(CpuBackend::<f32>::new(&res.domain, 1));
    assert_eq!(run_through_the_driver(&res, &mut b, "cpu"), 300);
    assert_eq!(
        (b.interpolations, b.spreads),
        (0, 0),
        "IB passes in a fluid-only run"
    );
    assert!(
        b.inner.force_field().is_none(),
        "a force field was allocated"
    );
    assert!(!b.inner.step_uses_force(), "a forcing kernel is selected");
    let passes = step_passes(&res, P::Cpu);
    assert!(passes[0].contains("no force"), "{passes:?}");
    assert!(
        passes.iter().any(|p| p == "no IB (no capsules)"),
        "{passes:?}"
    );
    let gpu = step_passes(&res, P::Gpu);
    assert!(gpu[0].contains("NO_FORCE"), "{gpu:?}");

    let Some(adapter) = support::adapter("fluid_only_scene_runs_no_ib_pass_on_every_backend")
    else {
        return;
    };
    let mut b = Counting::new(GpuBackend::new(&res.domain, &adapter).unwrap());
    assert_eq!(run_through_the_driver(&res, &mut b, "gpu"), 300);
    assert_eq!(
        (b.interpolations, b.spreads),
        (0, 0),
        "IB passes in a fluid-only run on the GPU"
    );
    assert!(
        !b.inner.step_uses_force(),
        "the GPU steps a fluid-only scene with the forcing pipelines"
    );
}

fn capsule_scene(probes: bool) -> Resolved {
    resolve(&format!(
        "{FLUID}[capsules]\nca = 1e-3\nhydrodynamic_probes = {probes}\n\
         [[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n"
    ))
}

/// IB calls of `steps` coupled steps.
fn count(res: &Resolved, steps: usize) -> Counting<CpuBackend<f32>> {
    let mut b = Counting::new(CpuBackend::<f32>::new(&res.domain, 1));
    let mut sys = res.capsules.as_ref().unwrap().system();
    for _ in 0..steps {
        sys.step(&mut b).unwrap();
    }
    b
}

#[test]
fn hydrodynamic_probes_cost_nothing_when_off() {
    let (on, off) = (capsule_scene(true), capsule_scene(false));
    let nv = on.capsules.as_ref().unwrap().capsules[0].nv();
    let (a, b) = (count(&on, 20), count(&off, 20));
    eprintln!(
        "20 steps, nv = {nv}: probes on {} points in {} calls, off {} points in {} calls",
        a.interpolated_points, a.interpolations, b.interpolated_points, b.interpolations
    );
    assert_eq!(a.spreads, 20);
    assert_eq!(b.spreads, 20);
    // off: the markers only, nv points per interpolation
    assert_eq!(
        b.interpolated_points,
        nv * b.interpolations,
        "probes interpolated while off"
    );
    assert!(
        a.interpolated_points >= b.interpolated_points + 20 * nv,
        "no probes while on"
    );
    let listed = step_passes(&off, P::Cpu).join("\n");
    assert!(listed.contains("probes off"), "{listed}");
    assert!(step_passes(&on, P::Cpu)
        .join("\n")
        .contains("hydrodynamic probes ("));
}

/// The Poiseuille box scene with body force `f` and collision `coll`.
fn poiseuille(f: f64, coll: &str) -> Resolved {
    let text = std::fs::read_to_string("cases/poiseuille.toml")
        .unwrap()
        .replace(
            "body_force = [1.28e-5, 0.0]",
            &format!("body_force = [{f:e}, 0.0]"),
        )
        .replace("[flow]\n", &format!("[flow]\ncollision = \"{coll}\"\n"));
    resolve(&text)
}

#[test]
fn a_zero_body_force_keeps_the_force_free_kernels() {
    let gpu = support::adapter("a_zero_body_force_keeps_the_force_free_kernels");
    for coll in ["bgk", "trt"] {
        for (f, forced) in [(0.0, false), (1.28e-5, true)] {
            let res = poiseuille(f, coll);
            assert_eq!(res.domain.body_force, [f, 0.0]);
            let mut cpu = CpuBackend::<f64>::new(&res.domain, 1);
            cpu.step(10);
            assert_eq!(cpu.step_uses_force(), forced, "cpu, {coll}, body force {f}");
            if let Some(a) = &gpu {
                let mut g = GpuBackend::new(&res.domain, a).unwrap();
                g.step(10);
                assert_eq!(g.step_uses_force(), forced, "gpu, {coll}, body force {f}");
            }
            let listed = step_passes(&res, P::Cpu)[0].clone();
            assert_eq!(listed.contains("no force"), !forced, "{listed}");
        }
    }
}

/// Whether five coupled steps of `sys` keep every vertex finite (a step that
/// reports a broken membrane invariant counts as not finite).
fn stays_finite(mut sys: capflow::membrane::coupling::CapsuleSystem, res: &Resolved) -> bool {
    let mut b = CpuBackend::<f64>::new(&res.domain, 1);
    for _ in 0..5 {
        if sys.step(&mut b).is_err() {
            return false;
        }
    }
    sys.capsules
        .iter()
        .all(|c| c.x.iter().all(|p| p[0].is_finite() && p[1].is_finite()))
}

// "Costs nothing when off" means the term is never evaluated: its inputs are poisoned
// with NaN, which reaches the vertices if and only if the term runs.
#[test]
fn bending_costs_nothing_when_off() {
    let res = capsule_scene(false);
    let poisoned = |e_b: f64| {
        let mut sys = res.capsules.as_ref().unwrap().system();
        sys.params.e_b = e_b;
        for c in &mut sys.capsules {
            c.rest.theta0.iter_mut().for_each(|t| *t = f64::NAN);
        }
        sys
    };
    assert!(
        !stays_finite(poisoned(0.05), &res),
        "the poison does not reach the vertices with bending on"
    );
    assert!(
        stays_finite(poisoned(0.0), &res),
        "bending evaluated with e_b = 0"
    );
}

#[test]
fn repulsion_costs_nothing_when_off() {
    let res = resolve(&format!(
        "{FLUID}[capsules]\nca = 1e-3\nhydrodynamic_probes = false\n\
         [[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n\
         [[capsules.list]]\nr_over_d = 0.5\ncenter = [2.0, 0.0]\n"
    ));
    let poisoned = |strength: f64| {
        let mut sys = res.capsules.as_ref().unwrap().system();
        sys.params.repulsion_strength = strength;
        // NaN defeats the bounding-box cut-off test and every distance test
        sys.params.repulsion_cutoff = f64::NAN;
        sys
    };
    let on = res.capsules.as_ref().unwrap().params.repulsion_strength;
    assert!(on > 0.0, "the scene's default repulsion is on");
    assert!(
        !stays_finite(poisoned(on), &res),
        "the poison does not reach the vertices with repulsion on"
    );
    assert!(
        stays_finite(poisoned(0.0), &res),
        "repulsion evaluated with strength 0"
    );
}
