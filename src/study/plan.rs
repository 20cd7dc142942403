//! Planning: read every scene of the study, group them by the fluid problem they
//! resolve to (the lattice, its solids, its boundaries and tau; capsules left out), and
//! make one no-capsule baseline per group followed by the capsule runs.

use super::done::{fnv_hex, scene_hash};
use super::manifest::{Manifest, PlannedRun, Role};
use super::{io_err, StudyError};
use crate::backend::BackendKind;
use crate::domain::Domain;
use crate::scene::{self, Geometry, Overrides, Resolved};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What the study was asked to do.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    /// Folder of scene files (`*.toml`).
    pub cases: PathBuf,
    /// Output folder (`study.json`, `runs/NAME`, the report).
    pub out: PathBuf,
    /// Domain height override for every scene.
    pub l: Option<usize>,
    /// Channel width override for every scene (instead of `l`).
    pub d: Option<usize>,
    /// Scene keys set in every scene (`--set KEY=VALUE`).
    pub sets: Vec<crate::scene::assign::Assignment>,
    /// End time override for every scene.
    pub until: Option<f64>,
    /// Backend of every run.
    pub backend: BackendKind,
    /// Runs at a time.
    pub jobs: usize,
    /// CPU threads in all (split between the jobs).
    pub threads: usize,
    /// Only the runs whose name matches this pattern (`*` any text), with their baselines.
    pub only: Option<String>,
    /// Frame interval in t* passed to every run.
    pub frame_every: Option<f64>,
    /// The capflow binary the jobs run.
    pub exe: PathBuf,
}

impl StudyConfig {
    /// Threads each job gets.
    pub fn threads_per_job(&self) -> usize {
        (self.threads / self.jobs.max(1)).max(1)
    }
}

/// One run of the plan with what it takes to run it.
#[derive(Debug, Clone)]
pub struct Job {
    /// Its entry in the manifest.
    pub run: PlannedRun,
    /// Scene file, absolute.
    pub scene: PathBuf,
    /// Output folder, absolute.
    pub dir: PathBuf,
    /// End time t* it runs to.
    pub until: f64,
    /// Whether it may stop at steady state.
    pub steady: bool,
    /// Hash of the scene as it will run (the completion marker compares it).
    pub scene_hash: String,
    /// t* at which it is expected to end: the end time, or earlier when the leading
    /// capsule is predicted to reach the outlet ([`super::layout::predicted_arrival`]).
    pub expected_t: f64,
    /// The resolved scene (for the speed probe).
    pub resolved: Resolved,
    /// Predicted t* at which the last capsule's centre passes the channel end (its
    /// injection; None without capsules or a step).
    pub last_injection: Option<f64>,
    /// `--l` it runs with (its study's).
    pub l: Option<usize>,
    /// `--d` it runs with (its study's).
    pub d: Option<usize>,
}

impl Job {
    /// What the predicted run leaves a finding to read, when too little: under 3 t*
    /// of reservoir phase after the last capsule's injection, or under 3 t* of
    /// straight channel. `None` when every phase is there (or it is a baseline).
    pub fn phase_shortfall(&self) -> Option<String> {
        let caps = self.resolved.capsules.as_ref()?;
        let straight = self.run.l_over_d <= 1.0 + 1e-9;
        if straight {
            return (self.expected_t < MIN_PHASE).then(|| {
                format!(
                    "{}: {:.2} t* in the channel (under {MIN_PHASE}): `ld1_constant` reads the speed and stretch after the adjustment",
                    self.run.name, self.expected_t
                )
            });
        }
        let inj = match self.last_injection {
            Some(t) if t < self.expected_t => t,
            _ => {
                return Some(format!(
                    "{}: the last capsule is not injected before the predicted end (t* = {:.2}): every reservoir finding loses it",
                    self.run.name, self.expected_t
                ))
            }
        };
        let reservoir = self.expected_t - inj;
        (reservoir < MIN_PHASE).then(|| {
            format!(
                "{}: {reservoir:.2} t* of reservoir phase after the last of {} capsule(s) is injected (under {MIN_PHASE}): `ucm_traces`, `secondary_peak`, `stretch`{} read it",
                self.run.name,
                caps.capsules.len(),
                if caps.capsules.len() > 1 { ", `three_capsules`" } else { ", `one_capsule_vortices`" }
            )
        })
    }
}

/// The least phase (t*) a finding is read over: the channel before the ejection, the
/// reservoir after it.
pub const MIN_PHASE: f64 = 3.0;

/// The plan: the manifest and the jobs in the order they run (baselines first).
/// Making it writes nothing; [`Plan::write_scenes`] writes the baseline scenes it made.
#[derive(Debug, Clone)]
pub struct Plan {
    /// What `study.json` holds.
    pub manifest: Manifest,
    /// The runs.
    pub jobs: Vec<Job>,
    /// The request.
    pub config: StudyConfig,
    /// Baseline scenes the study made (path under `OUT/scenes/`, TOML text), for the
    /// groups that have no scene without capsules.
    pub scenes: Vec<(PathBuf, String)>,
}

impl Plan {
    /// Write the baseline scenes the jobs run ([`Plan::scenes`]).
    pub fn write_scenes(&self) -> Result<(), StudyError> {
        for (path, text) in &self.scenes {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(io_err(dir))?;
            }
            crate::output::write_bytes_atomic(path, text.as_bytes()).map_err(|e| {
                StudyError::Io {
                    path: path.clone(),
                    source: std::io::Error::other(e.to_string()),
                }
            })?;
        }
        Ok(())
    }
}

/// Hash of the fluid problem a scene resolves to: everything the baseline's fluid
/// depends on (lattice size, solids, edges, tau, body force, scales), nothing about
/// capsules, frames or the end time.
pub fn fluid_key(d: &Domain, u_ref: f64, l_ref: f64) -> String {
    let mut b = Vec::new();
    b.extend_from_slice(&(d.nx as u64).to_le_bytes());
    b.extend_from_slice(&(d.ny as u64).to_le_bytes());
    b.extend_from_slice(&d.tau.to_le_bytes());
    for x in [d.body_force[0], d.body_force[1], u_ref, l_ref] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    for s in crate::domain::Side::ALL {
        b.extend_from_slice(format!("{:?};", d.edge(s)).as_bytes());
    }
    b.extend(d.solid.iter().map(|s| u8::from(*s)));
    fnv_hex(&b)
}

/// `*` matches any text; otherwise the pattern must match the whole name.
pub fn matches(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let mut rest = name;
    for (k, p) in parts.iter().enumerate() {
        if k == 0 {
            let Some(r) = rest.strip_prefix(p) else {
                return false;
            };
            rest = r;
        } else if k == parts.len() - 1 {
            return rest.ends_with(p);
        } else if let Some(i) = rest.find(p) {
            rest = &rest[i + p.len()..];
        } else {
            return false;
        }
    }
    true
}

/// A scene of the study, resolved.
struct Case {
    path: PathBuf,
    stem: String,
    /// The scene as read, before the overrides.
    parsed: scene::Scene,
    res: Resolved,
    key: String,
    l_over_d: f64,
}

fn overrides(cfg: &StudyConfig, until: Option<f64>, steady: bool) -> Overrides {
    Overrides {
        l: cfg.l,
        d: cfg.d,
        until,
        frame_every: cfg.frame_every,
        steady,
    }
}

/// The straight channel (d = l) has no step: its flow and its capsules settle to a
/// steady state (in the capsules' frame) long before t* = 20.
fn needs_steady(res: &Resolved) -> bool {
    res.expansion
        .is_some_and(|e| e.lc == 0 || e.d == res.domain.ny)
}

/// Make the plan. Scene files must be expansion scenes (they carry l/d).
pub fn plan(cfg: &StudyConfig) -> Result<Plan, StudyError> {
    let cases_dir = std::fs::canonicalize(&cfg.cases).map_err(io_err(&cfg.cases))?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&cases_dir)
        .map_err(io_err(&cases_dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(StudyError::Plan(format!(
            "{}: no scene files (*.toml)",
            cases_dir.display()
        )));
    }
    let mut cases = Vec::new();
    for path in files {
        let parsed = scene::read_with(&path, &cfg.sets)?;
        let res = scene::resolve(parsed.clone(), &path, &overrides(cfg, cfg.until, false))?;
        let Geometry::Expansion(e) = &res.scene.geometry else {
            return Err(StudyError::Plan(format!(
                "{}: the study runs the paper's expansion scenes; this is a box scene",
                path.display()
            )));
        };
        let l_over_d = e.l_over_d;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        cases.push(Case {
            key: fluid_key(&res.domain, res.units.u_ref, res.units.l_ref),
            path,
            stem,
            parsed,
            res,
            l_over_d,
        });
    }
    // Groups in order of first appearance of their l/d, then key.
    let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (i, c) in cases.iter().enumerate() {
        groups.entry(c.key.clone()).or_default().push(i);
    }
    let mut order: Vec<(String, Vec<usize>)> = groups.into_iter().collect();
    order.sort_by(|a, b| {
        let (ca, cb) = (&cases[a.1[0]], &cases[b.1[0]]);
        ca.l_over_d
            .total_cmp(&cb.l_over_d)
            .then(ca.stem.cmp(&cb.stem))
    });
    let out = absolute(&cfg.out)?;
    let mut baselines = Vec::new();
    let mut capsule_runs = Vec::new();
    let mut names: Vec<String> = Vec::new();
    let mut scenes = Vec::new();
    for (key, members) in &order {
        let first = &cases[members[0]];
        let mut name = format!("baseline_ld{:.1}", first.l_over_d);
        let mut k = 2;
        while names.contains(&name) {
            name = format!("baseline_ld{:.1}_{k}", first.l_over_d);
            k += 1;
        }
        let caps: Vec<&Case> = members
            .iter()
            .map(|&i| &cases[i])
            .filter(|c| c.res.capsules.is_some())
            .collect();
        let selected: Vec<&&Case> = caps
            .iter()
            .filter(|c| cfg.only.as_deref().is_none_or(|p| matches(p, &c.stem)))
            .collect();
        let base_selected = cfg.only.as_deref().is_none_or(|p| matches(p, &name));
        if selected.is_empty() && !base_selected {
            continue;
        }
        names.push(name.clone());
        // The baseline runs as long as the longest run it serves.
        let until = members
            .iter()
            .map(|&i| cases[i].res.units.t_star(cases[i].res.steps))
            .fold(0.0, f64::max);
        let until = cfg.until.unwrap_or(until);
        let none_scene = members
            .iter()
            .map(|&i| &cases[i])
            .find(|c| c.res.capsules.is_none());
        let (scene_path, parsed) = match none_scene {
            Some(c) if cfg.sets.is_empty() => (c.path.clone(), c.parsed.clone()),
            _ => {
                let (path, text) = baseline_scene(&out, &name, &first.res)?;
                let parsed = scene::parse(&text, &path)?;
                scenes.push((path.clone(), text));
                (path, parsed)
            }
        };
        baselines.push(job(
            cfg,
            &out,
            &name,
            (&scene_path, &parsed),
            Role::Baseline,
            None,
            first.l_over_d,
            key,
            until,
        )?);
        for c in selected {
            // a scene changed by --set runs from its own copy under OUT/scenes/
            let scene_path = if cfg.sets.is_empty() {
                c.path.clone()
            } else {
                let path = out.join("scenes").join(format!("{}.toml", c.stem));
                let text = format!(
                    "# Written by `capflow study` from {} with --set {}.\n{}",
                    c.path.display(),
                    sets_text(&cfg.sets),
                    toml::to_string(&c.parsed).map_err(|e| StudyError::Plan(e.to_string()))?
                );
                scenes.push((path.clone(), text));
                path
            };
            if names.contains(&c.stem) {
                return Err(StudyError::Plan(format!(
                    "{}: run name `{}` is used twice",
                    c.path.display(),
                    c.stem
                )));
            }
            names.push(c.stem.clone());
            let until = c.res.units.t_star(c.res.steps);
            capsule_runs.push(job(
                cfg,
                &out,
                &c.stem,
                (&scene_path, &c.parsed),
                Role::Capsules,
                Some(name.clone()),
                c.l_over_d,
                key,
                until,
            )?);
        }
    }
    if baselines.is_empty() {
        return Err(StudyError::Plan(format!(
            "no run matches --only {}",
            cfg.only.as_deref().unwrap_or("")
        )));
    }
    let jobs: Vec<Job> = baselines.into_iter().chain(capsule_runs).collect();
    let manifest = Manifest {
        cases: cases_dir,
        l: cfg.l,
        d: cfg.d,
        sets: cfg.sets.iter().map(|a| a.to_string()).collect(),
        until: jobs.iter().map(|j| j.until).fold(0.0, f64::max),
        frame_every: cfg.frame_every,
        backend: format!("{:?}", cfg.backend).to_lowercase(),
        runs: jobs.iter().map(|j| j.run.clone()).collect(),
    };
    check_memory(&jobs, cfg.jobs)?;
    Ok(Plan {
        manifest,
        jobs,
        config: cfg.clone(),
        scenes,
    })
}

/// Refuse a plan whose `slots` largest runs, running at once, need more memory than
/// this process may use.
fn check_memory(jobs: &[Job], slots: usize) -> Result<(), StudyError> {
    let mut est: Vec<(u64, &Job)> = jobs
        .iter()
        .map(|j| {
            let e = crate::scene::memory::Estimate::of(&j.resolved, crate::backend::Precision::F32);
            (e.total(), j)
        })
        .collect();
    est.sort_by_key(|e| std::cmp::Reverse(e.0));
    let at_once = slots.clamp(1, est.len().max(1));
    let need: u64 = est.iter().take(at_once).map(|e| e.0).sum();
    let have = crate::scene::memory::machine_memory();
    if need > have {
        let largest = est.first().map_or("", |e| e.1.run.name.as_str());
        return Err(StudyError::Plan(format!(
            "{at_once} runs at a time need about {} MB of memory (the largest: {largest}) and this process may use {} MB; give fewer --jobs or a smaller --l",
            need >> 20,
            have >> 20
        )));
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn job(
    cfg: &StudyConfig,
    out: &Path,
    name: &str,
    (scene_path, parsed): (&Path, &scene::Scene),
    role: Role,
    baseline: Option<String>,
    l_over_d: f64,
    key: &str,
    until: f64,
) -> Result<Job, StudyError> {
    // Resolve as the command will run it, to plan steps and hash the scene.
    let resolve = |steady| {
        scene::resolve(
            parsed.clone(),
            scene_path,
            &overrides(cfg, Some(until), steady),
        )
    };
    // capsule runs go on to their end or the outlet: their phases are what the
    // findings read (a straight channel settles, but "constant" needs several t*)
    let steady = {
        let r = resolve(false)?;
        needs_steady(&r) && r.capsules.is_none()
    };
    let res = resolve(steady)?;
    let (r_over_d, capsules) = match (&res.scene.capsules, &res.capsules) {
        (Some(spec), Some(setup)) => (spec.list.first().map(|c| c.r_over_d), setup.capsules.len()),
        _ => (None, 0),
    };
    let d = res.expansion.map_or(res.domain.ny, |e| e.d);
    let capsule_nodes = res
        .capsules
        .as_ref()
        .and_then(|c| c.diameters.first().copied());
    let dir_rel = PathBuf::from("runs").join(name);
    let expected_t = until.min(outlet_time(&res, l_over_d).unwrap_or(f64::INFINITY));
    Ok(Job {
        run: PlannedRun {
            name: name.to_string(),
            dir: dir_rel.clone(),
            scene: scene_path.to_path_buf(),
            role,
            baseline,
            l_over_d,
            r_over_d,
            capsules,
            d,
            capsule_nodes,
            fluid_key: key.to_string(),
            steps: res.steps,
            node_updates: res.steps as f64 * res.domain.fluid_nodes() as f64,
            estimate_s: 0.0,
            steady,
        },
        scene: scene_path.to_path_buf(),
        dir: out.join(dir_rel),
        until,
        steady,
        scene_hash: scene_hash(&res.scene),
        expected_t,
        last_injection: last_injection(&res, l_over_d),
        resolved: res,
        l: cfg.l,
        d: cfg.d,
    })
}

/// Predicted t* at which a capsule run stops because its leading capsule's stencil
/// reaches the outlet (None without capsules or an open outlet).
fn outlet_time(res: &Resolved, l_over_d: f64) -> Option<f64> {
    let (setup, e) = (res.capsules.as_ref()?, res.expansion?);
    let u = &res.units;
    let reach = setup.kernel.half_width() + setup.params.probe_distance;
    let (k, front) = setup
        .capsules
        .iter()
        .map(|c| c.x.iter().map(|p| p[0]).sum::<f64>() / c.x.len() as f64)
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let r = setup.diameters[k] / 2.0;
    let x_stop = u.length((res.domain.nx - 2) as f64 - reach - r);
    Some(super::layout::predicted_arrival(
        u.length(setup.diameters[k]),
        u.length(front),
        u.length(e.lc as f64),
        l_over_d,
        x_stop,
    ))
}

/// `KEY=VALUE, ...` of the study's `--set` assignments.
fn sets_text(sets: &[crate::scene::assign::Assignment]) -> String {
    sets.iter()
        .map(|a| a.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Predicted t* at which the last (upstream) capsule's centre passes L_c, at its
/// measured channel speed ([`super::layout::channel_speed`]).
fn last_injection(res: &Resolved, l_over_d: f64) -> Option<f64> {
    let (setup, e) = (res.capsules.as_ref()?, res.expansion?);
    if e.lc == 0 || l_over_d <= 1.0 + 1e-9 {
        return None;
    }
    let u = &res.units;
    setup
        .capsules
        .iter()
        .zip(&setup.diameters)
        .map(|(c, dia)| {
            let x = c.x.iter().map(|p| p[0]).sum::<f64>() / c.x.len() as f64;
            let v = super::layout::channel_speed(u.length(*dia));
            (u.length(e.lc as f64) - u.length(x)).max(0.0) / v
        })
        .max_by(f64::total_cmp)
}

/// A baseline for a group without a no-capsule scene: the first scene without its
/// capsules, for `OUT/scenes/NAME.toml` (path and text; [`Plan::write_scenes`]
/// writes it).
fn baseline_scene(out: &Path, name: &str, res: &Resolved) -> Result<(PathBuf, String), StudyError> {
    let mut s = res.scene.clone();
    s.capsules = None;
    s.name = Some(format!("{name} (no capsules)"));
    let path = out.join("scenes").join(format!("{name}.toml"));
    let text = format!(
        "# Baseline written by `capflow study` from {} without its capsules.\n{}",
        res.source.display(),
        toml::to_string(&s).map_err(|e| StudyError::Plan(e.to_string()))?
    );
    Ok((path, text))
}

/// `p` made absolute against the current folder (it need not exist yet).
pub fn absolute(p: &Path) -> Result<PathBuf, StudyError> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    let cwd = std::env::current_dir().map_err(io_err(p))?;
    Ok(cwd.join(p))
}
