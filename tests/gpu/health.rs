//! The stability check stops a run at the same step on both backends: a fully
//! periodic box accelerated past the Mach limit by a body force (lavapipe in CI).

use crate::support::gpu as support;

use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::Backend;
use capflow::run::{self, RunError, RunOptions};
use capflow::scene::{self, Overrides};
use std::path::{Path, PathBuf};

const MACH: &str =
    "[geometry]\ntype=\"box\"\nnx=32\nny=32\n[boundaries]\nleft={type=\"periodic\"}\n\
right={type=\"periodic\"}\nbottom={type=\"periodic\"}\ntop={type=\"periodic\"}\n[flow]\ntau=1.0\n\
body_force=[1e-2,0.0]\nu_ref=0.01\n[run]\nsteps=2000\n";

fn unstable_step(b: &mut dyn Backend, name: &str) -> (u64, String) {
    let f = Path::new("mach.toml");
    let r = scene::resolve(scene::parse(MACH, f).unwrap(), f, &Overrides::default()).unwrap();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("health-{name}"));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        out,
        ..Default::default()
    };
    match run::run(&r, b, &opts) {
        Err(RunError::Unstable { step, breach, .. }) => (step, breach.invariant),
        other => panic!("{name}: expected an unstable run, got {other:?}"),
    }
}

#[test]
fn both_backends_stop_at_the_same_step_on_the_mach_limit() {
    let Some(adapter) = support::adapter("both_backends_stop_at_the_same_step_on_the_mach_limit")
    else {
        return;
    };
    let r = scene::resolve(
        scene::parse(MACH, Path::new("m.toml")).unwrap(),
        Path::new("m.toml"),
        &Overrides::default(),
    )
    .unwrap();
    let mut cpu = CpuBackend::<f32>::new(&r.domain, 2);
    let mut gpu = GpuBackend::new(&r.domain, &adapter).unwrap();
    let c = unstable_step(&mut cpu, "cpu");
    let g = unstable_step(&mut gpu, "gpu");
    assert_eq!(c, g);
    assert_eq!(c.0, 17, "{c:?}");
    assert!(c.1.contains("Mach number"), "{c:?}");
}
