//! A study over several resolutions and model variants: one member study per
//! (resolution, variant), each a whole study in its own folder (`OUT/d12/default/`,
//! `OUT/d20/traction=outside/`, ...) with its own manifest and report, run together as
//! one queue of jobs. The set's own report ([`super::robust`]) puts the members'
//! verdicts side by side.
//!
//! A variant that leaves the fluid unchanged (a capsule key such as
//! `capsules.traction`) shares the baselines of the first variant at its resolution:
//! the no-capsule flow is the same problem, so it runs once and the later variants'
//! manifests point at its folder.

use super::manifest::Role;
use super::plan::{plan, Plan, StudyConfig};
use super::{Manifest, StudyError};
use crate::scene::assign::{parse_assignment, Assignment};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// File name of the set's manifest inside its output folder.
pub const SET_FILE: &str = "set.json";

/// How a member's scenes are sized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resolution {
    /// Each scene's own l.
    Own,
    /// Domain height l in nodes (`--l`).
    L(usize),
    /// Channel width d in nodes (`--d`).
    D(usize),
}

impl Resolution {
    /// Folder name: `d12`, `l60` or `own`.
    pub fn label(&self) -> String {
        match self {
            Resolution::Own => "own".into(),
            Resolution::L(l) => format!("l{l}"),
            Resolution::D(d) => format!("d{d}"),
        }
    }

    /// In words: `d = 12`, `l = 60`, `own l`.
    pub fn words(&self) -> String {
        match self {
            Resolution::Own => "own l".into(),
            Resolution::L(l) => format!("l = {l}"),
            Resolution::D(d) => format!("d = {d}"),
        }
    }

    /// The resolutions of `--l` or `--d` (at most one of them is non-empty).
    pub fn list(l: &[usize], d: &[usize]) -> Vec<Resolution> {
        match (l.is_empty(), d.is_empty()) {
            (true, true) => vec![Resolution::Own],
            (false, _) => l.iter().map(|&l| Resolution::L(l)).collect(),
            (true, false) => d.iter().map(|&d| Resolution::D(d)).collect(),
        }
    }
}

/// `--vary KEY=V1,V2,...`: an axis of the study, one variant per value.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// The values as assignments of the one key, in the order given.
    pub values: Vec<Assignment>,
}

impl std::fmt::Display for Vary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let key = self.values.first().map_or("", |a| a.key.as_str());
        let vals: Vec<String> = self.values.iter().map(|a| a.value.to_string()).collect();
        write!(f, "{key}={}", vals.join(","))
    }
}

/// Parse `KEY=V1,V2,...` (clap's value parser for `--vary`): each value is read as in
/// `--set`; commas inside brackets or quotes belong to the value. Two or more distinct
/// values.
pub fn parse_vary(s: &str) -> Result<Vary, String> {
    let (key, raw) = s
        .split_once('=')
        .ok_or_else(|| format!("{s}: give KEY=V1,V2, e.g. capsules.ca=1e-3,1e-2"))?;
    let values = split_top(raw)
        .into_iter()
        .map(|v| parse_assignment(&format!("{key}={v}")))
        .collect::<Result<Vec<_>, _>>()?;
    if values.len() < 2 {
        return Err(format!(
            "{s}: give two or more values (one value is a --set)"
        ));
    }
    for (i, a) in values.iter().enumerate() {
        if values[..i].iter().any(|b| b.value == a.value) {
            return Err(format!("{s}: the value {} is given twice", a.value));
        }
    }
    Ok(Vary { values })
}

/// `raw` split at the commas outside brackets, braces and quotes.
fn split_top(raw: &str) -> Vec<String> {
    let (mut parts, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in raw.chars() {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    parts.push(cur);
    parts
}

/// One member of the set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    /// Folder relative to the set's folder, `RESOLUTION/VARIANT` (e.g. `d12/default`).
    pub dir: PathBuf,
    /// Its resolution.
    pub resolution: Resolution,
    /// Its variant in words: `default` without `--vary`, else `traction=outside` etc.
    pub variant: String,
    /// The `--vary` assignments that make the variant (on top of the set's `--set`).
    pub assignments: Vec<String>,
}

/// `OUT/set.json`: the members of the set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetManifest {
    /// Folder the scene files came from.
    pub cases: PathBuf,
    /// `--set` assignments applied to every member.
    pub sets: Vec<String>,
    /// `--vary` axes, as given.
    pub varies: Vec<String>,
    /// The resolutions, in the order given.
    pub resolutions: Vec<Resolution>,
    /// The variants in words, in order (one per combination of the `--vary` values).
    pub variants: Vec<String>,
    /// Every (resolution, variant), resolution-major.
    pub members: Vec<Member>,
}

impl SetManifest {
    /// The member at resolution `r` and variant `v` (indices).
    pub fn member(&self, r: usize, v: usize) -> &Member {
        &self.members[r * self.variants.len() + v]
    }
}

/// The set's plan: the manifest, each member's plan, and the one queue the jobs run
/// in (baselines first; a shared baseline once).
#[derive(Debug, Clone)]
pub struct SetPlan {
    /// What `set.json` holds.
    pub manifest: SetManifest,
    /// Each member's plan (its manifest goes to `OUT/MEMBER/study.json`).
    pub members: Vec<Plan>,
    /// Every job to run, named `MEMBER/RUN`, with the set's config.
    pub queue: Plan,
}

/// Every combination of the axes' values (the first axis varies slowest).
fn combinations(varies: &[Vary]) -> Vec<Vec<Assignment>> {
    let mut out = vec![Vec::new()];
    for v in varies {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                v.values.iter().map(move |a| {
                    let mut p = prefix.clone();
                    p.push(a.clone());
                    p
                })
            })
            .collect();
    }
    out
}

/// A variant's name: `KEY_TAIL=VALUE` per axis joined by `,`, or `default`.
fn variant_name(assignments: &[Assignment]) -> String {
    if assignments.is_empty() {
        return "default".into();
    }
    assignments
        .iter()
        .map(|a| {
            let tail = a.key.rsplit('.').next().unwrap_or(&a.key);
            let v = match &a.value {
                toml::Value::String(s) => s.clone(),
                v => v.to_string(),
            };
            let v: String = v
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || "-+.".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("{tail}={v}")
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Plan the set: each (resolution, variant) planned as a study of its own under
/// `cfg.out`, then merged into one queue.
pub fn plan_set(
    cfg: &StudyConfig,
    resolutions: &[Resolution],
    varies: &[Vary],
) -> Result<SetPlan, StudyError> {
    let combos = combinations(varies);
    let variants: Vec<String> = combos.iter().map(|c| variant_name(c)).collect();
    if let Some(dup) = (1..variants.len()).find(|&i| variants[..i].contains(&variants[i])) {
        return Err(StudyError::Plan(format!(
            "two variants share the folder name `{}`; give values that differ in words",
            variants[dup]
        )));
    }
    let mut members = Vec::new();
    let mut plans = Vec::new();
    for &r in resolutions {
        for (combo, vname) in combos.iter().zip(&variants) {
            let dir = PathBuf::from(r.label()).join(vname);
            let mut mcfg = cfg.clone();
            (mcfg.l, mcfg.d) = match r {
                Resolution::Own => (None, None),
                Resolution::L(l) => (Some(l), None),
                Resolution::D(d) => (None, Some(d)),
            };
            mcfg.out = cfg.out.join(&dir);
            mcfg.sets.extend(combo.iter().cloned());
            plans.push(plan(&mcfg)?);
            members.push(Member {
                dir,
                resolution: r,
                variant: vname.clone(),
                assignments: combo.iter().map(|a| a.to_string()).collect(),
            });
        }
    }
    share_baselines(&mut plans, variants.len());
    let queue = merge(cfg, &plans, &members)?;
    Ok(SetPlan {
        manifest: SetManifest {
            cases: plans[0].manifest.cases.clone(),
            sets: cfg.sets.iter().map(|a| a.to_string()).collect(),
            varies: varies.iter().map(|v| v.to_string()).collect(),
            resolutions: resolutions.to_vec(),
            variants,
            members,
        },
        members: plans,
        queue,
    })
}

/// Point each later variant's baselines at the first variant's at the same
/// resolution where they solve the same fluid problem to the same time; those
/// baselines leave the later variants' jobs.
fn share_baselines(plans: &mut [Plan], per_resolution: usize) {
    for group in plans.chunks_mut(per_resolution) {
        let (first, rest) = group.split_first_mut().expect("a variant per resolution");
        let first_dir = first
            .config
            .out
            .file_name()
            .map(PathBuf::from)
            .unwrap_or_default();
        for p in rest {
            let mut shared = Vec::new();
            for j in p.jobs.iter().filter(|j| j.run.role == Role::Baseline) {
                let same = first.jobs.iter().find(|b| {
                    b.run.role == Role::Baseline
                        && b.run.name == j.run.name
                        && b.run.fluid_key == j.run.fluid_key
                        && b.until == j.until
                        && b.steady == j.steady
                });
                if let Some(b) = same {
                    shared.push((j.run.name.clone(), b.run.scene.clone(), b.scene.clone()));
                }
            }
            for (name, scene, scene_file) in &shared {
                let dir = PathBuf::from("..").join(&first_dir).join("runs").join(name);
                for r in p.manifest.runs.iter_mut().filter(|r| &r.name == name) {
                    r.dir = dir.clone();
                    r.scene = scene.clone();
                }
                let own_scene = p
                    .jobs
                    .iter()
                    .find(|j| &j.run.name == name)
                    .map(|j| j.scene.clone());
                p.jobs.retain(|j| &j.run.name != name);
                if let Some(own) = own_scene.filter(|own| own != scene_file) {
                    p.scenes.retain(|(path, _)| path != &own);
                }
            }
        }
    }
}

/// One queue of every member's jobs (baselines first), each named `MEMBER/RUN`.
fn merge(cfg: &StudyConfig, plans: &[Plan], members: &[Member]) -> Result<Plan, StudyError> {
    let mut baselines = Vec::new();
    let mut capsule_runs = Vec::new();
    for (p, m) in plans.iter().zip(members) {
        for j in &p.jobs {
            let mut j = j.clone();
            j.run.name = format!("{}/{}", m.dir.display(), j.run.name);
            j.run.dir = m.dir.join(&j.run.dir);
            if j.run.role == Role::Baseline {
                baselines.push(j);
            } else {
                capsule_runs.push(j);
            }
        }
    }
    let jobs: Vec<_> = baselines.into_iter().chain(capsule_runs).collect();
    let manifest = Manifest {
        cases: plans[0].manifest.cases.clone(),
        l: None,
        d: None,
        sets: cfg.sets.iter().map(|a| a.to_string()).collect(),
        until: jobs.iter().map(|j| j.until).fold(0.0, f64::max),
        frame_every: cfg.frame_every,
        backend: plans[0].manifest.backend.clone(),
        runs: jobs.iter().map(|j| j.run.clone()).collect(),
    };
    let mut config = cfg.clone();
    config.out = super::plan::absolute(&cfg.out)?;
    Ok(Plan {
        manifest,
        jobs,
        config,
        scenes: plans.iter().flat_map(|p| p.scenes.clone()).collect(),
    })
}

impl SetPlan {
    /// Write every member's scenes and manifest, and `set.json`.
    pub fn write(&self, out: &std::path::Path) -> Result<(), StudyError> {
        for (p, m) in self.members.iter().zip(&self.manifest.members) {
            p.write_scenes()?;
            let json = serde_json::to_string_pretty(&p.manifest)
                .map_err(|e| StudyError::Plan(e.to_string()))?;
            super::jobs::write_text(&out.join(&m.dir).join(super::MANIFEST_FILE), &json)?;
        }
        let json = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| StudyError::Plan(e.to_string()))?;
        super::jobs::write_text(&out.join(SET_FILE), &json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_values_split_at_top_level_commas() {
        let v = parse_vary("capsules.ca=1e-3,1e-2").unwrap();
        assert_eq!(v.values.len(), 2);
        assert_eq!(v.values[1].value, toml::Value::Float(1e-2));
        let v = parse_vary("run.frames_at=[0.0, 5.0],[1.0]").unwrap();
        assert_eq!(v.values.len(), 2, "{v:?}");
        assert!(parse_vary("capsules.ca=1e-3").is_err());
        assert!(parse_vary("capsules.ca=1e-3,1e-3").is_err());
        assert!(parse_vary("capsules.ca").is_err());
        assert_eq!(v.to_string(), "run.frames_at=[0.0, 5.0],[1.0]");
    }

    #[test]
    fn variants_are_every_combination_named_by_key_tail() {
        let a = parse_vary("capsules.traction=jump,outside").unwrap();
        let b = parse_vary("capsules.ca=1e-3,1e-2").unwrap();
        let names: Vec<String> = combinations(&[a, b])
            .iter()
            .map(|c| variant_name(c))
            .collect();
        assert_eq!(
            names,
            [
                "traction=jump,ca=0.001",
                "traction=jump,ca=0.01",
                "traction=outside,ca=0.001",
                "traction=outside,ca=0.01"
            ]
        );
        assert_eq!(variant_name(&[]), "default");
        assert_eq!(combinations(&[]).len(), 1);
    }

    #[test]
    fn resolutions_from_the_options() {
        assert_eq!(Resolution::list(&[], &[]), [Resolution::Own]);
        assert_eq!(
            Resolution::list(&[], &[12, 20]),
            [Resolution::D(12), Resolution::D(20)]
        );
        assert_eq!(Resolution::D(12).label(), "d12");
        assert_eq!(Resolution::L(60).words(), "l = 60");
    }
}
