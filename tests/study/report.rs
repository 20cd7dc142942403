//! The study report on a tiny study made here (the paper's l/d = 5 scenes at l = 30,
//! to t* = 1, a frame every 0.25 t*), without the study
//! runner (a run cut short and a planned run left missing among them): the relative
//! field, every figure, report.md with every finding, and the animations.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use capflow::backend::cpu::CpuBackend;
use capflow::output::apng::decode_apng;
use capflow::run::{self, RunOptions};
use capflow::scene::{self, Overrides};
use capflow::study::data::{RunData, Study};
use capflow::study::findings::{Verdict, FINDINGS};
use capflow::study::manifest::{Manifest, PlannedRun, Role};
use capflow::study::relative::{relative_frame, BaselineSource};
use capflow::study::report;

const UNTIL: f64 = 1.0;
const EVERY: f64 = 0.25;

fn planned(name: &str, role: Role, rd: Option<f64>, n: usize) -> PlannedRun {
    PlannedRun {
        name: name.into(),
        dir: PathBuf::from("runs").join(name),
        scene: PathBuf::from(format!("cases/paper/{name}.toml")),
        role,
        baseline: (role == Role::Capsules).then(|| "ld5.0_rd0.50_none".to_string()),
        l_over_d: 5.0,
        r_over_d: rd,
        capsules: n,
        d: 6,
        capsule_nodes: rd.map(|r| r * 6.0),
        fluid_key: "ld5".into(),
        steps: 0,
        node_updates: 0.0,
        estimate_s: 0.0,
        steady: false,
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// The study folder, made once for all tests of this file.
fn study_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("study-report");
        let _ = std::fs::remove_dir_all(&out);
        let mut runs = vec![
            planned("ld5.0_rd0.50_none", Role::Baseline, None, 0),
            planned("ld5.0_rd0.50_one", Role::Capsules, Some(0.5), 1),
            planned("ld5.0_rd0.50_three", Role::Capsules, Some(0.5), 3),
        ];
        for p in &runs {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(&p.scene);
            let ov = Overrides {
                l: Some(30),
                d: None,
                until: Some(UNTIL),
                frame_every: Some(EVERY),
                steady: false,
            };
            let r = scene::load(&path, &ov).unwrap();
            let mut b = CpuBackend::<f64>::new(&r.domain, 2);
            let opts = RunOptions {
                out: out.join(&p.dir),
                progress: false,
                ..Default::default()
            };
            run::run(&r, &mut b, &opts).unwrap_or_else(|e| panic!("{}: {e}", p.name));
        }
        // a run cut short: no summary.json, the series still in its .partial file
        let cut = out.join("runs/ld5.0_rd0.75_one");
        copy_dir(&out.join("runs/ld5.0_rd0.50_one"), &cut);
        std::fs::remove_file(cut.join("summary.json")).unwrap();
        std::fs::rename(cut.join("capsules.csv"), cut.join("capsules.csv.partial")).unwrap();
        runs.push(planned("ld5.0_rd0.75_one", Role::Capsules, Some(0.75), 1));
        // planned but never run: must be listed, not crash the report
        let mut missing = planned("ld2.5_rd0.75_one", Role::Capsules, Some(0.75), 1);
        missing.l_over_d = 2.5;
        missing.baseline = Some("ld2.5_rd0.75_none".into());
        runs.push(missing);
        let m = Manifest {
            cases: "cases/paper".into(),
            l: Some(30),
            d: None,
            sets: Vec::new(),
            until: UNTIL,
            frame_every: Some(EVERY),
            backend: "cpu".into(),
            runs,
        };
        std::fs::write(
            out.join(capflow::study::manifest::MANIFEST_FILE),
            serde_json::to_string_pretty(&m).unwrap(),
        )
        .unwrap();
        out
    })
}

fn manifest() -> Manifest {
    let text = std::fs::read_to_string(study_dir().join("study.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The report, built once (tests run in parallel and would race on its files).
fn built() -> &'static report::ReportOutcome {
    static OUT: OnceLock<report::ReportOutcome> = OnceLock::new();
    OUT.get_or_init(|| report::build(study_dir(), &manifest()).unwrap())
}

fn load(name: &str) -> RunData {
    let m = manifest();
    let p = m.runs.iter().find(|r| r.name == name).unwrap();
    RunData::load(study_dir(), p)
}

#[test]
fn frame_every_adds_frames_and_keeps_the_scenes_own() {
    let run = load("ld5.0_rd0.50_one");
    let t: Vec<f64> = run.frames.iter().map(|f| f.0).collect();
    let want = [0.0, 0.25, 0.5, 0.75, 1.0];
    assert_eq!(t.len(), want.len(), "{t:?}");
    for (a, b) in t.iter().zip(want) {
        assert!((a - b).abs() < 1e-3, "{t:?}");
    }
    // the scene's own frames_at (0, 5, 10, 20) stay in when they are reached
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper/ld5.0_rd0.50_one.toml");
    let ov = Overrides {
        l: Some(30),
        d: None,
        until: Some(6.0),
        frame_every: Some(4.0),
        steady: false,
    };
    let r = scene::load(&path, &ov).unwrap();
    let per = r.units.steps_per_t();
    let t: Vec<f64> = r.frame_steps.iter().map(|s| *s as f64 / per).collect();
    assert_eq!(t, vec![0.0, 4.0, 5.0, 6.0]);
    let bad = Overrides {
        frame_every: Some(0.0),
        ..ov
    };
    assert!(scene::load(&path, &bad)
        .unwrap_err()
        .to_string()
        .contains("--frame-every"));
}

#[test]
fn relative_field_of_a_run_against_itself_is_zero() {
    let run = load("ld5.0_rd0.50_one");
    for k in [0, run.frames.len() - 1] {
        let rf = relative_frame(&run, k, &run, BaselineSource::Frame(k)).unwrap();
        assert!(rf.du.iter().chain(&rf.dv).all(|v| *v == 0.0), "frame {k}");
        assert!(rf.fields.ux.iter().any(|v| *v != 0.0), "a moving fluid");
    }
}

#[test]
fn relative_field_against_the_baseline_is_zero_upstream_at_the_start() {
    let (run, base) = (load("ld5.0_rd0.50_one"), load("ld5.0_rd0.50_none"));
    let rf = relative_frame(&run, 0, &base, BaselineSource::Frame(0)).unwrap();
    assert_eq!(rf.t, 0.0);
    let nx = rf.fields.nx;
    // far upstream of the capsule (centre at x = 1 d = 6 nodes, radius 1.5 nodes):
    // the inlet columns
    for (i, (du, dv)) in rf.du.iter().zip(&rf.dv).enumerate() {
        if i % nx < 2 {
            assert!(du.abs() < 1e-12 && dv.abs() < 1e-12, "node {i}: {du} {dv}");
        }
    }
    // and later on the capsule shows: the relative field is not zero everywhere
    let last = run.frames.len() - 1;
    let rf = relative_frame(&run, last, &base, BaselineSource::Frame(last)).unwrap();
    let max = rf.du.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        max > 1e-3 * 0.1 / 36.0,
        "the capsule disturbs the flow: {max}"
    );
    // and the relative .vti holds it
    let vti = study_dir().join("runs/ld5.0_rd0.50_one/relative/relative_0004.vti");
    built();
    let img = capflow::output::read_vti(&vti).unwrap();
    let a = img.array("relative_velocity").unwrap();
    let n = rf.du.len();
    assert_eq!(a.values.len(), 3 * n);
    for i in 0..n {
        assert_eq!(a.values[3 * i], rf.du[i]);
        assert_eq!(a.values[3 * i + 1], rf.dv[i]);
    }
}

#[test]
fn report_only_writes_every_figure_and_lists_every_finding() {
    let out = built();
    let figs = [
        "fig2_flow_patterns.png",
        "fig3_one_capsule_fields.png",
        "fig4_one_capsule_traces.png",
        "fig5_three_capsule_fields.png",
        "fig6_three_capsule_traces.png",
        "figA1_flow_patterns_ld1.png",
        "figA2_three_capsules_ld1.png",
    ];
    for f in figs {
        let p = study_dir().join("figures").join(f);
        assert!(out.written.contains(&p), "{f} not in written");
        let (w, h, frames) = decode_apng(&p).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            w > 200 && h > 100 && frames == 1,
            "{f}: {w} x {h}, {frames} frames"
        );
    }
    let md = std::fs::read_to_string(study_dir().join("report.md")).unwrap();
    for (id, statement) in FINDINGS {
        assert!(md.contains(&format!("### {id}:")), "{id} missing");
        assert!(md.contains(statement), "{id}: statement missing");
    }
    assert_eq!(out.findings.len(), FINDINGS.len());
    // a t* = 1 study cannot show the ejection: every finding is "not measurable",
    // each with a reason
    for f in &out.findings {
        assert_eq!(
            f.verdict,
            Verdict::NotMeasurable,
            "{}: {:?}",
            f.id,
            f.checks
        );
        assert!(f.checks.iter().any(|c| !c.reason.is_empty()), "{}", f.id);
    }
    // the run table and the missing run
    assert!(md.contains("| ld5.0_rd0.50_three |"), "{md}");
    assert!(md.contains("ld2.5_rd0.75_one: missing"), "{md}");
    assert!(md.contains("ld5.0_rd0.75_one: cut short"), "{md}");
    assert!(
        md.contains(
            "| ld5.0_rd0.75_one | cases/paper/ld5.0_rd0.75_one.toml | 30 | 6 / 4.5 | - | 1.00 |"
        ),
        "{md}"
    );
    assert!(md.contains("Total wall time"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(study_dir().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(json["findings"].as_array().unwrap().len(), FINDINGS.len());
    // one range per quantity, symmetric for the relative velocity
    assert_eq!(out.ranges.dux.lo, -out.ranges.dux.hi);
}

#[test]
fn animations_play_with_one_frame_per_field_frame() {
    built();
    for (run, name) in [
        ("ld5.0_rd0.50_none", "animation_ux.png"),
        ("ld5.0_rd0.50_one", "animation_ux.png"),
        ("ld5.0_rd0.50_one", "animation_relative_ux.png"),
        ("ld5.0_rd0.50_three", "animation_relative_ux.png"),
        // written by the run itself, from its PNG frames
        ("ld5.0_rd0.50_one", "frames/ux_animation.png"),
    ] {
        let p = study_dir().join("runs").join(run).join(name);
        let (_, _, frames) = decode_apng(&p).unwrap_or_else(|e| panic!("{run}/{name}: {e}"));
        assert_eq!(frames, 5, "{run}/{name}");
    }
}

#[test]
fn study_finds_runs_and_baselines() {
    let s = Study::load(study_dir(), &manifest());
    let one = s.find(5.0, Some(0.5), 1).unwrap();
    assert_eq!(s.runs[one].plan.name, "ld5.0_rd0.50_one");
    assert_eq!(
        s.baseline_of(&s.runs[one]).unwrap().plan.name,
        "ld5.0_rd0.50_none"
    );
    assert_eq!(s.find(5.0, None, 0), Some(0));
    assert_eq!(s.runs[3].state, capflow::study::data::RunState::Cut);
    assert_eq!(s.runs[3].series.len(), 1, "series read from the .partial");
    assert_eq!(s.runs[4].state, capflow::study::data::RunState::Missing);
    assert_eq!(s.runs[2].series.len(), 3);
}

/// Pixels of a PNG equal to `c`, and all pixels.
fn count_color(path: &Path, c: [u8; 3]) -> (usize, usize) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    let px = &buf[..info.buffer_size()];
    let n = px.chunks(3).filter(|p| *p == c).count();
    (n, px.len() / 3)
}

/// At l = 60 the t* = 0 field (moving only at the inlet) fitted a u_x range of
/// [0, 0.5] and the developed channel flow saturated in every later frame; the run's
/// frames now take their range from the first frame after t* = 0.
#[test]
fn run_frames_do_not_fit_their_range_on_the_rest_field() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper/ld5.0_rd0.50_none.toml");
    let ov = Overrides {
        l: Some(60),
        d: None,
        until: Some(0.5),
        frame_every: Some(0.5),
        steady: false,
    };
    let r = scene::load(&path, &ov).unwrap();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("study-report-l60");
    let _ = std::fs::remove_dir_all(&out);
    let mut b = CpuBackend::<f32>::new(&r.domain, 2);
    let opts = RunOptions {
        out: out.clone(),
        progress: false,
        ..Default::default()
    };
    run::run(&r, &mut b, &opts).unwrap();
    let top = capflow::output::ColorMap::Viridis.color(1.0);
    let (n, all) = count_color(&out.join("frames/ux_0001.png"), top);
    // the channel core (u_x > 0.5 u_max) alone is ~3 % of the image
    assert!(n * 200 < all, "{n} of {all} pixels saturated");
    let (n0, _) = count_color(&out.join("frames/ux_0000.png"), top);
    assert!(n0 * 200 < all, "t* = 0 frame: {n0} of {all} saturated");
}

/// A one-capsule run l/d = 5, r/d = 0.75 whose u_cm,x (units of u_max) is `u(t)`,
/// sampled every 0.02 t* to t* = 20 (its centre then past L_c + l/2, where the
/// reservoir flow has settled), x_cm/d its integral from 1.
fn synthetic_run(u: impl Fn(f64) -> f64) -> RunData {
    synthetic(0.75, u, |_| 0.01)
}

/// As [`synthetic_run`] for r/d = `rd`, with the perimeter stretch `stretch(t)`.
fn synthetic(rd: f64, u: impl Fn(f64) -> f64, stretch: impl Fn(f64) -> f64) -> RunData {
    use capflow::study::data::{RunState, Sample, SummaryInfo};
    let mut s = Vec::new();
    let mut x = 1.0;
    for k in 0..=1000 {
        let t = k as f64 * 0.02;
        s.push(Sample {
            t,
            x,
            y: 0.0,
            u: u(t),
            stretch: stretch(t),
        });
        x += 0.02 * u(t);
    }
    let name = format!("ld5.0_rd{rd:.2}_one");
    let mut plan = planned(&name, Role::Capsules, Some(rd), 1);
    plan.baseline = None;
    RunData {
        plan,
        dir: PathBuf::from("/nonexistent"),
        state: RunState::Finished("end_time".into()),
        summary: Some(SummaryInfo {
            steps: 1,
            t_star: 20.0,
            wall_s: 1.0,
            mlups: 1.0,
            ending: "end_time".into(),
            ending_reason: String::new(),
            u_ref: 0.01,
            d: 20.0,
            ny: 100,
            backend: "cpu".into(),
            lc_over_d: Some(5.0),
        }),
        frames: Vec::new(),
        series: vec![s],
        notes: Vec::new(),
    }
}

/// The secondary-peak verdict follows the series: a bump of u_cm,x at t* = 8 after the
/// fall into the reservoir is found, the same fall without it is not.
#[test]
fn secondary_peak_verdict_comes_from_the_series() {
    let fall = |t: f64| 0.25 + 0.45 / (1.0 + ((t - 6.0) / 0.3).exp());
    let verdict = |bump: f64| {
        let run = synthetic_run(move |t| fall(t) + bump * (-((t - 8.0) / 0.4).powi(2)).exp());
        let study = Study {
            manifest: manifest(),
            runs: vec![run],
        };
        let f = capflow::study::checks::check_all(&study, &Default::default());
        let p = f.into_iter().find(|f| f.id == "secondary_peak").unwrap();
        (
            p.verdict,
            p.checks[0].measured.clone(),
            p.checks[0].numbers.clone(),
        )
    };
    let (with, text, nums) = verdict(0.05);
    assert_eq!(with, Verdict::Reproduced, "{text}");
    // the bump sits on the falling trace, so its maximum comes a little early
    let t = nums.iter().find(|(n, _)| n == "peak1_t").unwrap().1;
    assert!((7.5..8.1).contains(&t), "{text}");
    let (without, text, _) = verdict(0.0);
    assert_eq!(without, Verdict::NotReproduced, "{text}");
}

/// The stretch verdict reads "down, then sharply up, then relaxing" in that order: the
/// dip is the minimum before the peak, so a relaxation below the channel value after
/// the peak does not hide the shape, and a trace that never rises is not taken for it.
#[test]
fn stretch_shape_is_the_dip_before_the_peak() {
    let u = |t: f64| 0.25 + 0.45 / (1.0 + ((t - 6.0) / 0.3).exp());
    let check = |peak: f64| {
        let runs = [0.25, 0.5, 0.75]
            .iter()
            .map(|&rd| {
                let m = 1e-3 * rd;
                let bump = |t: f64, t0: f64, w: f64| (-((t - t0) / w).powi(2)).exp();
                // channel value m until the front reaches L_c (t* ~ 5.2); a dip at
                // t* = 5.7, a peak at 6.2, relaxing to 0
                let relax = move |t: f64| 1.0 / (1.0 + ((t - 6.7) / 0.15).exp());
                synthetic(rd, u, move |t| {
                    m * relax(t) - 0.5 * m * bump(t, 5.7, 0.15) + peak * m * bump(t, 6.2, 0.15)
                })
            })
            .collect();
        let study = Study {
            manifest: manifest(),
            runs,
        };
        let f = capflow::study::checks::check_all(&study, &Default::default());
        let st = f.into_iter().find(|f| f.id == "stretch").unwrap();
        st.checks
            .into_iter()
            .find(|c| c.claim.starts_with("l/d = 5"))
            .unwrap()
    };
    let c = check(5.0);
    assert_eq!(c.pass, Some(true), "{}", c.measured);
    let c = check(0.0);
    assert_eq!(c.pass, Some(false), "{}", c.measured);
}
