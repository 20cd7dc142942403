//! The steady-state stop: off unless asked for; the straight channel's baseline stops
//! once its velocity has stopped changing (and says why, with a last frame); a flow
//! still developing does not.

use capflow::backend::cpu::CpuBackend;
use capflow::domain::Fields;
use capflow::run::steady::SteadyWatch;
use capflow::run::{self, Ending, RunOptions};
use capflow::scene::{self, Overrides};
use std::path::{Path, PathBuf};

fn paper(case: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases/paper")
        .join(case)
}

fn ov(l: usize, until: f64, steady: bool) -> Overrides {
    let mut o = Overrides::default();
    (o.l, o.until, o.steady) = (Some(l), Some(until), steady);
    o
}

fn run_case(case: &str, l: usize, until: f64, steady: bool) -> (run::Summary, PathBuf) {
    let r = scene::load(&paper(case), &ov(l, until, steady)).unwrap();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("steady-{l}-{case}"));
    let _ = std::fs::remove_dir_all(&out);
    let mut b = CpuBackend::<f32>::new(&r.domain, 2);
    let opts = RunOptions {
        out: out.clone(),
        progress: false,
        ..Default::default()
    };
    (run::run(&r, &mut b, &opts).unwrap(), out)
}

#[test]
fn off_unless_asked_for() {
    for case in ["ld1.0_rd0.25_none.toml", "ld1.0_rd0.50_one.toml"] {
        let r = scene::load(&paper(case), &ov(30, 1.0, false)).unwrap();
        assert!(!r.scene.run.stop_at_steady);
        assert!(SteadyWatch::new(&r).is_none());
        let r = scene::load(&paper(case), &ov(30, 1.0, true)).unwrap();
        assert!(SteadyWatch::new(&r).is_some());
    }
    let text = "[geometry]\ntype = \"expansion\"\nl = 30\nl_over_d = 1.0\n[flow]\nre = 0.1\n\
                [run]\nuntil = 1.0\nstop_at_steady = true\nsteady_window = 0.25\nsteady_tol = 1e-2\n";
    let f = Path::new("steady.toml");
    let r = scene::resolve(scene::parse(text, f).unwrap(), f, &Overrides::default()).unwrap();
    assert!(r.scene.run.stop_at_steady);
    let bad = text.replace("steady_tol = 1e-2", "steady_tol = 0");
    let e = scene::resolve(scene::parse(&bad, f).unwrap(), f, &Overrides::default()).unwrap_err();
    assert!(e.to_string().contains("run.steady_tol"), "{e}");
}

#[test]
fn straight_channel_baseline_stops_at_steady_state() {
    let (s, out) = run_case("ld1.0_rd0.25_none.toml", 30, 6.0, true);
    assert_eq!(s.ending, Ending::SteadyState, "{}", s.ending_reason);
    assert!(s.t_star > 0.5 && s.t_star < 6.0, "t* = {}", s.t_star);
    let st = s.steady.as_ref().unwrap();
    assert!(st.fluid_rate < st.tol && st.window == 0.5);
    assert!(
        s.ending_reason.contains("steady state"),
        "{}",
        s.ending_reason
    );
    // the last frame is the stopped state
    assert_eq!(s.frames.last().unwrap().0, s.steps);
    let json = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(json.contains("\"ending\": \"steady_state\""), "{json}");
}

#[test]
fn developing_flow_is_not_steady() {
    // l/d = 5 from rest: the reservoir flow develops over a few t* (diffusion over l).
    let (s, _) = run_case("ld5.0_rd0.25_none.toml", 30, 1.5, true);
    assert_eq!(s.ending, Ending::EndTime, "{}", s.ending_reason);
}

/// The watch on synthetic fields: a constant field is steady once the window is
/// covered, one that keeps changing at 1e-2 u_max per t* is not.
#[test]
fn watch_needs_the_whole_window_below_tolerance() {
    let r = scene::load(&paper("ld1.0_rd0.25_none.toml"), &ov(30, 10.0, true)).unwrap();
    let n = r.domain.nx * r.domain.ny;
    let field = |a: f64| Fields {
        nx: r.domain.nx,
        ny: r.domain.ny,
        drho: vec![0.0; n],
        ux: vec![a * r.units.u_ref; n],
        uy: vec![0.0; n],
    };
    let mut w = SteadyWatch::new(&r).unwrap();
    let mut stopped = None;
    for k in 0..200 {
        let t = k as f64 * 0.01;
        if w.observe(t, &field(1.0), &[]).is_some() {
            stopped = Some(t);
            break;
        }
    }
    let t = stopped.expect("a constant field is steady");
    assert!((0.5..0.6).contains(&t), "stopped at {t}");
    let mut w = SteadyWatch::new(&r).unwrap();
    for k in 0..300 {
        let t = k as f64 * 0.01;
        assert!(
            w.observe(t, &field(1.0 + 1e-2 * t), &[]).is_none(),
            "t = {t}"
        );
    }
}
