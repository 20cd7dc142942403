//! Checkpoint and resume give the bits of an uninterrupted run: a run cut at an
//! arbitrary step (`RunOptions::interrupt_at`) and resumed from its checkpoint ends
//! with the same populations, capsule vertices and output files, on the CPU path in
//! f32 and f64 and on the GPU path (lavapipe in CI), with and without capsules. A
//! checkpoint of another precision, scene, or a damaged one is refused by name.

use crate::support::gpu as support;

use crate::support::resolve;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::gpu::GpuBackend;
use capflow::backend::{Backend, State};
use capflow::run::{self, RunError, RunOptions, Summary};
use capflow::scene::Resolved;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A capsule in the paper's expansion (convective outlet: its history is part of
/// the state), frames at 0 (a fluid at rest: its colour ranges wait for the next
/// frame), 100, 200 and 300, a series row every 25 steps.
const CAPSULES: &str =
    "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n\
[run]\nsteps = 300\nframe_every = 100\nseries_every = 25\ncheck_every = 50\n";

const FLUID: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 2.5\n[flow]\nre = 0.1\n\
[run]\nsteps = 300\nframe_every = 100\ncheck_every = 50\n";

fn dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("resume-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

type Make = dyn Fn(&Resolved) -> Box<dyn Backend>;

/// Every output file but the summary (wall times) and the lock: path -> bytes.
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    for sub in ["", "frames", "fields"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_file() && name != "summary.json" && name != "capflow.lock" {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

fn bits(s: &State) -> (u64, Vec<u64>, Vec<u64>) {
    (
        s.step,
        s.g.iter().map(|v| v.to_bits()).collect(),
        s.extra.iter().map(|v| v.to_bits()).collect(),
    )
}

fn whole(res: &Resolved, make: &Make, out: &Path) -> (Summary, State) {
    let mut b = make(res);
    let opts = RunOptions {
        out: out.to_path_buf(),
        ..Default::default()
    };
    let s = run::run(res, b.as_mut(), &opts).unwrap();
    (s, b.save_state())
}

fn cut(res: &Resolved, make: &Make, out: &Path, at: u64) -> (Summary, State) {
    let mut b = make(res);
    let opts = RunOptions {
        out: out.to_path_buf(),
        checkpoint_every: None,
        interrupt_at: Some(at),
        ..Default::default()
    };
    match run::run(res, b.as_mut(), &opts) {
        Err(RunError::Interrupted { step, .. }) => assert_eq!(step, at),
        other => panic!("expected an interruption at step {at}, got {other:?}"),
    }
    drop(b);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"ending\": \"interrupted\""), "{summary}");
    assert!(
        summary.contains("\"signal\": \"interrupt_at\""),
        "{summary}"
    );
    // a new process would start from here: the scene comes from the checkpoint
    let (ck, r2) = run::load(out).unwrap();
    assert_eq!(ck.state.step, at);
    let mut b2 = make(&r2);
    let opts = RunOptions {
        out: out.to_path_buf(),
        ..Default::default()
    };
    let s = run::resume_on(&r2, ck, b2.as_mut(), &opts).unwrap();
    assert_eq!(s.resumed_from_step, at);
    (s, b2.save_state())
}

fn same_run(text: &str, make: &Make, name: &str, cuts: &[u64]) {
    let res = resolve(text);
    let d0 = dir(&format!("{name}-whole"));
    let (s0, st0) = whole(&res, make, &d0);
    assert_eq!(s0.steps, 300);
    let f0 = outputs(&d0);
    assert!(
        f0.contains_key(Path::new("frames/ux_0003.png")),
        "{:?}",
        f0.keys()
    );
    for &at in cuts {
        let d = dir(&format!("{name}-cut{at}"));
        let (s, st) = cut(&res, make, &d, at);
        assert!(
            bits(&st) == bits(&st0),
            "{name}: populations differ after a cut at {at}"
        );
        assert_eq!(s.frames, s0.frames, "{name}: frames");
        assert_eq!(
            serde_json::to_string(&s.capsules).unwrap(),
            serde_json::to_string(&s0.capsules).unwrap(),
            "{name}: capsules after a cut at {at}"
        );
        assert_eq!(
            serde_json::to_string(&s.diagnostics).unwrap(),
            serde_json::to_string(&s0.diagnostics).unwrap()
        );
        let f = outputs(&d);
        assert_eq!(
            f.keys().collect::<Vec<_>>(),
            f0.keys().collect::<Vec<_>>(),
            "{name}: file sets after a cut at {at}"
        );
        for (p, bytes) in &f0 {
            assert!(
                &f[p] == bytes,
                "{name}: {} differs after a cut at {at}",
                p.display()
            );
        }
        // a finished run leaves no checkpoint
        assert!(!d.join(run::CHECKPOINT_FILE).exists());
    }
}

fn cpu32() -> Box<Make> {
    Box::new(|r: &Resolved| Box::new(CpuBackend::<f32>::new(&r.domain, 2)) as Box<dyn Backend>)
}

fn cpu64() -> Box<Make> {
    Box::new(|r: &Resolved| Box::new(CpuBackend::<f64>::new(&r.domain, 2)) as Box<dyn Backend>)
}

/// CPU f32 (capsules and fluid only) and f64 (capsules), then the GPU with and
/// without capsules, and a GPU checkpoint continued on the CPU.
#[test]
fn resume_is_bit_identical_on_every_backend_and_precision() {
    // 37: the first frame still waits for its colour ranges; 137: mid-chunk, between
    // series rows and frames
    same_run(CAPSULES, &*cpu32(), "cpu32-caps", &[37, 137]);
    same_run(CAPSULES, &*cpu64(), "cpu64-caps", &[211]);
    same_run(FLUID, &*cpu32(), "cpu32-fluid", &[163]);
    let Some(adapter) = support::adapter("resume_is_bit_identical_on_every_backend_and_precision")
    else {
        return;
    };
    let make: Box<Make> = Box::new(move |r: &Resolved| {
        Box::new(GpuBackend::new(&r.domain, &adapter).unwrap()) as Box<dyn Backend>
    });
    same_run(CAPSULES, &*make, "gpu-caps", &[137]);
    same_run(FLUID, &*make, "gpu-fluid", &[163]);
    // a GPU checkpoint continues on the CPU f32 path (the state moves exactly) and
    // says that the steps after it are the CPU's
    let res = resolve(CAPSULES);
    let d = dir("gpu-to-cpu");
    let mut g = make(&res);
    let opts = RunOptions {
        out: d.clone(),
        interrupt_at: Some(120),
        ..Default::default()
    };
    assert!(matches!(
        run::run(&res, g.as_mut(), &opts),
        Err(RunError::Interrupted { .. })
    ));
    let (ck, r2) = run::load(&d).unwrap();
    let mut c = CpuBackend::<f32>::new(&r2.domain, 2);
    let note = run::backend_fits(&ck, &c).unwrap().expect("a note");
    assert!(
        note.contains("gpu backend") && note.contains("not bit-identical"),
        "{note}"
    );
    let state = ck.state.clone();
    c.load_state(&state);
    assert!(
        bits(&c.save_state()) == bits(&state),
        "the f32 state moves exactly"
    );
    let opts = RunOptions {
        out: d,
        ..Default::default()
    };
    let s = run::resume_on(&r2, ck, &mut c, &opts).unwrap();
    assert_eq!((s.steps, s.backend.kind.as_str()), (300, "cpu"));
}

#[test]
fn wrong_precision_damaged_file_and_other_scene_are_refused() {
    let res = resolve(CAPSULES);
    let d = dir("refused");
    let mut b = CpuBackend::<f32>::new(&res.domain, 2);
    let opts = RunOptions {
        out: d.clone(),
        interrupt_at: Some(60),
        ..Default::default()
    };
    assert!(matches!(
        run::run(&res, &mut b, &opts),
        Err(RunError::Interrupted { .. })
    ));
    // another precision
    let (ck, r2) = run::load(&d).unwrap();
    let mut b64 = CpuBackend::<f64>::new(&r2.domain, 2);
    let e = run::resume_on(&r2, ck.clone(), &mut b64, &opts).unwrap_err();
    assert!(e.to_string().contains("f32 populations"), "{e}");
    // another scene
    let other = resolve(&CAPSULES.replace("ca = 1e-3", "ca = 2e-3"));
    let e = run::check_scene(&ck, &other).unwrap_err();
    assert!(e.to_string().contains("another scene"), "{e}");
    // a damaged file
    let p = d.join(run::CHECKPOINT_FILE);
    let mut bytes = std::fs::read(&p).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    let e = run::load(&d).unwrap_err();
    assert!(e.to_string().contains("corrupt checkpoint"), "{e}");
    // not a checkpoint at all
    std::fs::write(&p, b"hello").unwrap();
    let e = run::load(&d).unwrap_err();
    assert!(e.to_string().contains("not a capflow checkpoint"), "{e}");
}

/// A CPU backend whose first state copy (the run's first last-good state, before
/// any output) puts a folder where the file `at` goes, so that writing it fails.
struct Blocking {
    b: CpuBackend<f32>,
    at: PathBuf,
}

impl Backend for Blocking {
    fn info(&self) -> capflow::backend::BackendInfo {
        self.b.info()
    }
    fn domain(&self) -> &capflow::domain::Domain {
        self.b.domain()
    }
    fn step(&mut self, n: u64) {
        self.b.step(n)
    }
    fn steps_done(&self) -> u64 {
        self.b.steps_done()
    }
    fn fields(&mut self) -> capflow::domain::Fields {
        self.b.fields()
    }
    fn save_state(&mut self) -> State {
        let _ = std::fs::create_dir_all(self.at.join("keep"));
        self.b.save_state()
    }
    fn load_state(&mut self, s: &State) {
        self.b.load_state(s)
    }
    fn set_marker_forces(&mut self, st: &capflow::ib::Stencils, f: &[[f64; 2]]) {
        self.b.set_marker_forces(st, f)
    }
    fn interpolate(&mut self, st: &capflow::ib::Stencils) -> Vec<capflow::ib::Probe> {
        self.b.interpolate(st)
    }
}

/// Checkpoints and frames are written beside the steps: a write that fails (every
/// checkpoint; the third frame's speed) is still reported as the run's error, and
/// only after the run went on to its end and wrote its other files (the frames, a
/// summary of its end).
#[test]
fn a_failed_checkpoint_or_frame_write_is_reported_after_the_runs_files_are_written() {
    let res = resolve(FLUID);
    for (name, blocked, every) in [
        (
            "checkpoint",
            run::CHECKPOINT_FILE,
            Some(std::time::Duration::ZERO),
        ),
        ("speed_0002", "frames/speed_0002.png", None),
    ] {
        let out = dir(&format!("failed-{name}"));
        let mut b = Blocking {
            b: CpuBackend::<f32>::new(&res.domain, 2),
            at: out.join(blocked),
        };
        let opts = RunOptions {
            out: out.clone(),
            checkpoint_every: every,
            ..Default::default()
        };
        let err = run::run(&res, &mut b, &opts).unwrap_err();
        assert!(matches!(err, RunError::Output(_)), "{name}: {err}");
        assert!(err.to_string().contains(name), "{name}: {err}");
        assert_eq!(b.steps_done(), 300, "{name}: the run went on to its end");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert!(summary.contains("\"ending\": \"end_time\""), "{summary}");
        let frames = outputs(&out)
            .keys()
            .filter(|p| p.starts_with("frames"))
            .count();
        assert!(frames >= 4, "{name}: {frames} frame files");
    }
}
