//! Only the effects a scene calls for: a fluid-only scene runs no IB pass (no
//! interpolation, no spreading) through the run driver on the CPU path and keeps the
//! force-free kernels (no force field is ever allocated); switching the hydrodynamic
//! probes off removes their interpolation; `capflow check` lists exactly the passes.
//! (The GPU side, the NO_FORCE pipelines of a fluid-only scene, is `tests/gpu_trt.rs`.)

use capflow::backend::cpu::CpuBackend;
use capflow::backend::{Backend, BackendInfo, Probe, State, Stencils};
use capflow::domain::{Domain, Fields};
use capflow::scene::passes::{step_passes, Path as P};
use capflow::scene::{self, Overrides, Resolved};
use std::path::Path;

/// A backend that counts the IB calls it forwards.
struct Counting<B> {
    inner: B,
    interpolated_points: usize,
    interpolations: usize,
    spreads: usize,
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
}

fn resolve(text: &str) -> Resolved {
    let f = Path::new("effects.toml");
    scene::resolve(scene::parse(text, f).unwrap(), f, &Overrides::default()).unwrap()
}

const FLUID: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n\
    [flow]\nre = 0.1\n[run]\nsteps = 300\n[output]\nquantities = []\nvtk = false\n";

#[test]
fn fluid_only_scene_runs_no_ib_pass_on_the_cpu_path() {
    let res = resolve(FLUID);
    let mut b = Counting {
        inner: CpuBackend::<f32>::new(&res.domain, 1),
        interpolated_points: 0,
        interpolations: 0,
        spreads: 0,
    };
    let out = std::env::temp_dir().join(format!("capflow-effects-{}", std::process::id()));
    let opts = capflow::run::RunOptions {
        out: out.clone(),
        progress: false,
        ..Default::default()
    };
    let s = capflow::run::run(&res, &mut b, &opts).unwrap();
    std::fs::remove_dir_all(&out).ok();
    assert_eq!(s.steps, 300);
    assert_eq!(
        (b.interpolations, b.spreads),
        (0, 0),
        "IB passes in a fluid-only run"
    );
    assert!(
        b.inner.force_field().is_none(),
        "a force field was allocated"
    );
    let passes = step_passes(&res, P::Cpu);
    assert!(passes[0].contains("no force"), "{passes:?}");
    assert!(
        passes.iter().any(|p| p == "no IB (no capsules)"),
        "{passes:?}"
    );
    let gpu = step_passes(&res, P::Gpu);
    assert!(gpu[0].contains("NO_FORCE"), "{gpu:?}");
}

fn capsule_scene(probes: bool) -> Resolved {
    resolve(&format!(
        "{FLUID}[capsules]\nca = 1e-3\nhydrodynamic_probes = {probes}\n\
         [[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n"
    ))
}

/// IB calls of `steps` coupled steps.
fn count(res: &Resolved, steps: usize) -> Counting<CpuBackend<f32>> {
    let mut b = Counting {
        inner: CpuBackend::<f32>::new(&res.domain, 1),
        interpolated_points: 0,
        interpolations: 0,
        spreads: 0,
    };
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
