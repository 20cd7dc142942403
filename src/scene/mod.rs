//! Scenes: TOML files parsed with serde into typed structs, validated, and turned into
//! a [`Domain`] plus the scales the outputs need.
//!
//! Two geometries: the paper's `expansion` (given in the paper's dimensionless groups
//! Re, tau, l, l/d, with t* = t u_max / d) and a general `box` in lattice units with a
//! boundary condition per edge and rectangle/circle obstacles. Unknown keys are
//! refused by name; every semantic error names the file, the key and the problem.

pub mod assign;
mod capsules;
mod geometry;
pub use geometry::{channel_nodes, height_for};
pub mod memory;
pub mod passes;
mod schema;
mod table;

pub use capsules::CapsuleSetup;
pub use geometry::{ExpansionLayout, MAX_FRAMES, MAX_STEPS};
pub use schema::*;
pub use table::UnitTable;

use crate::domain::Domain;
use crate::lattice::units::Units;
use std::path::{Path, PathBuf};

/// Largest Mach number the scheme is allowed to run at (compressibility error ~ Ma^2).
pub const MA_LIMIT: f64 = 0.3;
/// Above this Mach number a warning is printed.
pub const MA_WARN: f64 = 0.1;
/// Narrowest channel, in nodes, that the scheme resolves usefully.
pub const MIN_CHANNEL_NODES: usize = 6;

/// Something wrong with a scene: always names the file and, where there is one, the key.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// Scene path.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown key, a missing key or a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// Scene path.
        file: PathBuf,
        /// The parser's message (it names the key and the line).
        message: String,
    },
    /// A value the scheme cannot run.
    #[error("{file}: key `{key}`: {problem}")]
    Invalid {
        /// Scene path.
        file: PathBuf,
        /// Dotted key, e.g. `flow.tau`.
        key: String,
        /// What is wrong and what would be valid.
        problem: String,
    },
    /// A command-line override the scene cannot take (`--l`, `--until`,
    /// `--frame-every`): a bad command line, not a bad scene.
    #[error("{option}: {problem} ({file}, key `{key}`)")]
    Override {
        /// The option and its value, e.g. `--l 20`.
        option: String,
        /// Scene path.
        file: PathBuf,
        /// The scene key the option set.
        key: String,
        /// What is wrong and what would be valid.
        problem: String,
    },
}

/// A scene ready to run: its source, the parsed description, the lattice problem and
/// the scales outputs are reported in.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// Where the scene came from (a path or "built-in default").
    pub source: PathBuf,
    /// The parsed scene (after command-line overrides).
    pub scene: Scene,
    /// The lattice problem.
    pub domain: Domain,
    /// The reference scales (u_max and d for the expansion, u_ref and l_ref for a
    /// box) and every conversion to and from lattice units.
    pub units: Units,
    /// Steps to run.
    pub steps: u64,
    /// Steps at which frames are written (sorted, unique, within 0..=steps).
    pub frame_steps: Vec<u64>,
    /// Warnings to print (e.g. Mach number above MA_WARN).
    pub warnings: Vec<String>,
    /// Expansion layout, for the paper's geometry.
    pub expansion: Option<ExpansionLayout>,
    /// Capsules, when the scene has any.
    pub capsules: Option<CapsuleSetup>,
    /// Steps between rows of `capsules.csv`.
    pub series_every: u64,
}

impl Resolved {
    /// The unit table `capflow check` prints.
    pub fn unit_table(&self) -> UnitTable {
        UnitTable::new(self)
    }
}

/// The scene `capflow run` uses without a file: the paper's l/d = 5 expansion, no
/// capsules, at l = 100 nodes so it finishes in well under a minute on two cores.
pub const DEFAULT_SCENE: &str = include_str!("../../cases/default.toml");

/// Overrides from the command line, applied before validation.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Domain height l in nodes (expansion only): keeps every dimensionless group.
    pub l: Option<usize>,
    /// Channel width d in nodes (expansion only; instead of `l`): the height is the one
    /// whose channel is d nodes wide ([`height_for`]), so that capsules of a
    /// given r/d are resolved alike at every l/d.
    pub d: Option<usize>,
    /// End time t*.
    pub until: Option<f64>,
    /// A frame every this many t* (`--frame-every`), added to the scene's own frame
    /// schedule (its `run.frames_at` times, e.g. the paper's snapshot times, stay in),
    /// together with the last step.
    pub frame_every: Option<f64>,
    /// Stop at steady state (`--steady`): sets `run.stop_at_steady`.
    pub steady: bool,
}

/// Parse scene text; `file` names it in errors.
///
/// ```
/// use capflow::scene::{parse, resolve, Overrides};
/// use std::path::Path;
/// let text = "[geometry]\ntype = \"expansion\"\nl = 100\nl_over_d = 5.0\n\
///             [flow]\nre = 0.1\n[run]\nuntil = 1.0\n";
/// let f = Path::new("example.toml");
/// let r = resolve(parse(text, f).unwrap(), f, &Overrides::default()).unwrap();
/// assert_eq!((r.domain.nx, r.domain.ny, r.expansion.unwrap().d), (300, 100, 20));
/// // an unknown key is refused by name
/// let e = parse(&text.replace("re = 0.1", "re = 0.1\nmu = 1"), f).unwrap_err();
/// assert!(e.to_string().contains("mu"));
/// ```
pub fn parse(text: &str, file: &Path) -> Result<Scene, SceneError> {
    toml::from_str(text).map_err(|e| {
        // only an error the parser placed on the `[geometry]` header is re-located
        let on_header = e.span().is_some_and(|r| {
            text.get(r.start..)
                .is_some_and(|t| t.starts_with("[geometry]"))
        });
        let message = on_header
            .then(|| geometry_error(text))
            .flatten()
            .unwrap_or_else(|| e.to_string());
        SceneError::Parse {
            file: file.to_path_buf(),
            message: message.trim_end().to_string(),
        }
    })
}

/// The error inside `[geometry]` located at its key. `geometry` is a tagged enum,
/// which serde reads into a buffer first, so the parser can only point at the table
/// header; parsed again as the variant its `type` names (that line blanked, the
/// line numbers kept), the same error points at the key's line.
fn geometry_error(text: &str) -> Option<String> {
    #[derive(serde::Deserialize)]
    struct Exp {
        #[serde(rename = "geometry")]
        _geometry: Expansion,
    }
    #[derive(serde::Deserialize)]
    struct Bx {
        #[serde(rename = "geometry")]
        _geometry: BoxGeometry,
    }
    let table: toml::Table = toml::from_str(text).ok()?;
    let kind = table.get("geometry")?.get("type")?.as_str()?.to_string();
    let mut blanked = String::with_capacity(text.len());
    let mut inside = false;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with('[') {
            inside = t.starts_with("[geometry]");
        }
        let is_type = t
            .strip_prefix("type")
            .is_some_and(|r| r.trim_start().starts_with('='));
        if inside && is_type {
            blanked.push('\n');
        } else {
            blanked.push_str(line);
        }
    }
    let e = match kind.as_str() {
        "expansion" => toml::from_str::<Exp>(&blanked).err()?,
        "box" => toml::from_str::<Bx>(&blanked).err()?,
        _ => return None,
    };
    Some(e.to_string())
}

/// Read and parse a scene file (at most [`crate::output::limited::SCENE_BYTES`]).
pub fn read(path: &Path) -> Result<Scene, SceneError> {
    read_with(path, &[])
}

/// [`read`] with `--set` assignments applied ([`assign::apply`]).
pub fn read_with(path: &Path, sets: &[assign::Assignment]) -> Result<Scene, SceneError> {
    let limit = crate::output::limited::SCENE_BYTES;
    let text = crate::output::limited::read_text_limited(path, limit).map_err(|source| {
        SceneError::Io {
            file: path.to_path_buf(),
            source,
        }
    })?;
    assign::apply(&text, path, sets)
}

/// Read, parse, override and validate a scene file.
pub fn load(path: &Path, ov: &Overrides) -> Result<Resolved, SceneError> {
    resolve(read(path)?, path, ov)
}

/// The built-in default scene, resolved.
pub fn default_scene(ov: &Overrides) -> Result<Resolved, SceneError> {
    let file = Path::new("<built-in default scene>");
    resolve(parse(DEFAULT_SCENE, file)?, file, ov)
}

/// Apply overrides, validate and build the domain.
pub fn resolve(mut scene: Scene, file: &Path, ov: &Overrides) -> Result<Resolved, SceneError> {
    if let Some(d) = ov.d {
        let refuse = |problem: String| SceneError::Override {
            option: format!("--d {d}"),
            file: file.to_path_buf(),
            key: "geometry.l".into(),
            problem,
        };
        let Geometry::Expansion(e) = &mut scene.geometry else {
            return Err(refuse(
                "--d applies to the paper's expansion geometry only; a box scene sets nx and ny"
                    .into(),
            ));
        };
        if ov.l.is_some() {
            return Err(refuse("give --l or --d, not both".into()));
        }
        e.l = geometry::height_for(d, e.l_over_d).ok_or_else(|| {
            refuse(format!(
                "no domain height gives a channel {d} nodes wide at l/d = {}",
                e.l_over_d
            ))
        })?;
    }
    if let Some(l) = ov.l {
        match &mut scene.geometry {
            Geometry::Expansion(e) => e.l = l,
            Geometry::Box(_) => return Err(SceneError::Override {
                option: format!("--l {l}"),
                file: file.to_path_buf(),
                key: "geometry.l".into(),
                problem:
                    "--l applies to the paper's expansion geometry only; a box scene sets nx and ny"
                        .into(),
            }),
        }
    }
    if let Some(t) = ov.until {
        scene.run.until = Some(t);
        scene.run.steps = None;
    }
    if ov.steady {
        scene.run.stop_at_steady = true;
    }
    let mut res = geometry::resolve(scene, file).map_err(|e| blame_override(e, ov))?;
    if let Some(every) = ov.frame_every {
        add_frame_interval(&mut res, every, file)?;
    }
    Ok(res)
}

/// An error on a key that a command-line option set is the option's.
fn blame_override(e: SceneError, ov: &Overrides) -> SceneError {
    let SceneError::Invalid { file, key, problem } = e else {
        return e;
    };
    let option = match (key.as_str(), ov.l, ov.until) {
        ("geometry.l", Some(l), _) => format!("--l {l}"),
        ("geometry.l", None, _) if ov.d.is_some() => format!("--d {}", ov.d.unwrap_or(0)),
        ("run.until" | "run.steps", _, Some(t)) => format!("--until {t}"),
        _ => return SceneError::Invalid { file, key, problem },
    };
    SceneError::Override {
        option,
        file,
        key,
        problem,
    }
}

/// Merge frames every `every` t* (0, every, 2 every, ..., and the last step) into the
/// resolved frame schedule.
fn add_frame_interval(res: &mut Resolved, every: f64, file: &Path) -> Result<(), SceneError> {
    let refuse = |problem: String| SceneError::Override {
        option: format!("--frame-every {every}"),
        file: file.to_path_buf(),
        key: "run.frames_at".into(),
        problem,
    };
    if !(every.is_finite() && every > 0.0) {
        return Err(refuse("give a finite t* > 0".into()));
    }
    let n = (res.units.t_star(res.steps) / every + 1e-9).floor();
    if n > 100_000.0 {
        return Err(refuse(format!(
            "gives {n:.0} frames to t* = {:.4}; at most 100000",
            res.units.t_star(res.steps)
        )));
    }
    let n = n as u64;
    let grid = (0..=n).map(|k| (res.units.steps_at(k as f64 * every) as u64).min(res.steps));
    res.frame_steps.extend(grid);
    res.frame_steps.push(res.steps);
    res.frame_steps.sort_unstable();
    res.frame_steps.dedup();
    Ok(())
}

/// The scene in TOML, as a checkpoint stores it (after overrides; parses back to
/// the same scene).
pub fn scene_toml(scene: &Scene) -> String {
    toml::to_string(scene).expect("a parsed scene serialises to TOML")
}

/// The scene's hash: FNV-1a (64 bit) of [`scene_toml`], 16 hex digits.
pub fn scene_hash(scene: &Scene) -> String {
    hash_hex(scene_toml(scene).as_bytes())
}

/// FNV-1a (64 bit) of `bytes`, as 16 hex digits.
pub fn hash_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

pub(crate) fn invalid(file: &Path, key: &str, problem: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        file: file.to_path_buf(),
        key: key.to_string(),
        problem: problem.into(),
    }
}
