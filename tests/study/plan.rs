//! The study's plan: baselines de-duplicated from the resolved fluid problem (not from
//! file names), and the paper scenes laid out as docs/CHOICES.md infers.

use capflow::backend::BackendKind;
use capflow::scene::{self, Geometry, Overrides};
use capflow::study::{self, layout, Role, StudyConfig};
use std::path::{Path, PathBuf};

fn config(cases: &Path, out: &Path) -> StudyConfig {
    StudyConfig {
        cases: cases.to_path_buf(),
        out: out.to_path_buf(),
        l: Some(100),
        d: None,
        sets: Vec::new(),
        until: None,
        backend: BackendKind::Cpu,
        jobs: 2,
        threads: 2,
        only: None,
        frame_every: None,
        exe: PathBuf::from("capflow"),
    }
}

fn tmp(name: &str) -> PathBuf {
    crate::support::cli::tmp("plan", name)
}

fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/paper")
}

#[test]
fn paper_scenes_give_three_baselines_and_eighteen_capsule_runs() {
    let out = tmp("paper");
    let p = study::plan(&config(&paper(), &out)).unwrap();
    let names: Vec<&str> = p.jobs.iter().map(|j| j.run.name.as_str()).collect();
    assert_eq!(p.jobs.len(), 21, "{names:?}");
    let base: Vec<&str> = p
        .jobs
        .iter()
        .filter(|j| j.run.role == Role::Baseline)
        .map(|j| j.run.name.as_str())
        .collect();
    assert_eq!(
        base,
        ["baseline_ld1.0", "baseline_ld2.5", "baseline_ld5.0"],
        "{names:?}"
    );
    // baselines first, then the capsule runs, each pointing at the baseline of its l/d
    assert!(p.jobs[..3].iter().all(|j| j.run.role == Role::Baseline));
    for j in &p.jobs[3..] {
        assert_eq!(j.run.role, Role::Capsules);
        let b = j.run.baseline.as_deref().unwrap();
        assert_eq!(
            b,
            format!("baseline_ld{:.1}", j.run.l_over_d),
            "{}",
            j.run.name
        );
        let bj = p.jobs.iter().find(|x| x.run.name == b).unwrap();
        assert_eq!(bj.run.fluid_key, j.run.fluid_key);
        assert!(j.run.capsules == 1 || j.run.capsules == 3);
    }
    // the straight channel's baseline (l/d = 1) and only it may stop at steady state:
    // capsule runs go on, so that "constant after the adjustment" is read over t*
    for j in &p.jobs {
        let may = j.run.l_over_d == 1.0 && j.run.role == Role::Baseline;
        assert_eq!(j.steady, may, "{}", j.run.name);
    }
    // every capsule run has its phases in the 15 d domains (issue: channel, ejection
    // and at least 3 t* of reservoir; l/d = 1: of channel)
    let short: Vec<String> = p.jobs.iter().filter_map(|j| j.phase_shortfall()).collect();
    assert!(short.is_empty(), "{short:#?}");
    // the paper's literal 3 l layout (--set) loses them at l/d = 2.5 and 1, not at 5
    let mut literal = config(&paper(), &out);
    literal.sets =
        vec![capflow::scene::assign::parse_assignment("geometry.length_over_l=3").unwrap()];
    let lp = study::plan(&literal).unwrap();
    for j in lp.jobs.iter().filter(|j| j.run.role == Role::Capsules) {
        let short = j.phase_shortfall();
        assert_eq!(
            short.is_some(),
            j.run.l_over_d < 5.0,
            "{}: {short:?}",
            j.run.name
        );
    }
    assert_eq!(lp.manifest.sets, ["geometry.length_over_l=3"]);
    // the manifest written by the CLI is the plan's; it round-trips through JSON
    let json = serde_json::to_string(&p.manifest).unwrap();
    let back: study::Manifest = serde_json::from_str(&json).unwrap();
    assert_eq!(back, p.manifest);
    assert_eq!(back.runs.len(), 21);
}

#[test]
fn baselines_come_from_the_resolved_domain_not_the_file_name() {
    let dir = tmp("dedup");
    let src = std::fs::read_to_string(paper().join("ld5.0_rd0.50_one.toml")).unwrap();
    // same fluid problem under unrelated names: one baseline
    std::fs::write(dir.join("alpha.toml"), &src).unwrap();
    std::fs::write(
        dir.join("beta.toml"),
        src.replace("r_over_d = 0.50", "r_over_d = 0.25"),
    )
    .unwrap();
    // a name that claims l/d = 5 but a longer channel: another fluid problem
    std::fs::write(
        dir.join("ld5.0_rd0.50_one_copy.toml"),
        src.replace("lc_over_d = 6.16", "lc_over_d = 5.0"),
    )
    .unwrap();
    let out = tmp("dedup-out");
    let p = study::plan(&config(&dir, &out)).unwrap();
    let base: Vec<&str> = p
        .jobs
        .iter()
        .filter(|j| j.run.role == Role::Baseline)
        .map(|j| j.run.name.as_str())
        .collect();
    assert_eq!(base.len(), 2, "{base:?}");
    let of = |n: &str| {
        p.jobs
            .iter()
            .find(|j| j.run.name == n)
            .unwrap()
            .run
            .baseline
            .clone()
            .unwrap()
    };
    assert_eq!(of("alpha"), of("beta"));
    assert_ne!(of("alpha"), of("ld5.0_rd0.50_one_copy"));
    // no no-capsule scene in the folder: the baselines are written from a capsule scene,
    // and only when asked (planning writes nothing)
    for j in p.jobs.iter().filter(|j| j.run.role == Role::Baseline) {
        assert!(
            !j.scene.exists(),
            "{} written by the plan",
            j.scene.display()
        );
    }
    p.write_scenes().unwrap();
    for j in p.jobs.iter().filter(|j| j.run.role == Role::Baseline) {
        assert!(j.scene.starts_with(&out), "{}", j.scene.display());
        let r = scene::load(&j.scene, &Overrides::default()).unwrap();
        assert!(r.capsules.is_none());
    }
}

#[test]
fn only_selects_runs_with_their_baselines() {
    let out = tmp("only");
    let mut cfg = config(&paper(), &out);
    cfg.only = Some("ld2.5_*_three".into());
    let p = study::plan(&cfg).unwrap();
    let names: Vec<&str> = p.jobs.iter().map(|j| j.run.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "baseline_ld2.5",
            "ld2.5_rd0.25_three",
            "ld2.5_rd0.50_three",
            "ld2.5_rd0.75_three"
        ]
    );
}

/// The 27 scenes use the channel length and start docs/CHOICES.md infers.
#[test]
fn paper_scenes_use_the_inferred_channel_length_and_start() {
    let mut n = 0;
    for e in std::fs::read_dir(paper()).unwrap() {
        let p = e.unwrap().path();
        let r = scene::load(&p, &Overrides::default()).unwrap();
        let Geometry::Expansion(g) = &r.scene.geometry else {
            panic!("{}", p.display())
        };
        assert_eq!(g.lc_over_d, layout::channel_length(), "{}", p.display());
        if let Some(c) = &r.scene.capsules {
            assert_eq!(c.list[0].center, [layout::START_OVER_D, 0.0]);
        }
        n += 1;
    }
    assert_eq!(n, 27);
}
