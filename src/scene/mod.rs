//! Scenes: TOML files parsed with serde into typed structs, validated, and turned into
//! a [`Domain`] plus the scales the outputs need.
//!
//! Two geometries: the paper's `expansion` (given in the paper's dimensionless groups
//! Re, tau, l, l/d, with t* = t u_max / d) and a general `box` in lattice units with a
//! boundary condition per edge and rectangle/circle obstacles. Unknown keys are
//! refused by name; every semantic error names the file, the key and the problem.

mod capsules;
mod geometry;
mod schema;
mod table;

pub use capsules::CapsuleSetup;
pub use geometry::ExpansionLayout;
pub use schema::*;
pub use table::UnitTable;

use crate::domain::Domain;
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
    /// Velocity scale (lattice units) for u/u_max and t*.
    pub u_ref: f64,
    /// Length scale (nodes) for t* = t u_ref / l_ref and positions in units of d.
    pub l_ref: f64,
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
    /// Steps per unit of t*: T = l_ref / u_ref.
    pub fn steps_per_t(&self) -> f64 {
        self.l_ref / self.u_ref
    }
    /// t* of a step.
    pub fn t_star(&self, step: u64) -> f64 {
        step as f64 / self.steps_per_t()
    }
    /// The unit table `capflow check` prints.
    pub fn unit_table(&self) -> UnitTable {
        UnitTable::new(self)
    }
}

/// The scene `capflow run` uses without a file: the paper's l/d = 5 expansion, no
/// capsules, at l = 100 nodes so it finishes in about a minute on two cores.
pub const DEFAULT_SCENE: &str = include_str!("../../cases/default.toml");

/// Overrides from the command line, applied before validation.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Domain height l in nodes (expansion only): keeps every dimensionless group.
    pub l: Option<usize>,
    /// End time t*.
    pub until: Option<f64>,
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
    toml::from_str(text).map_err(|e| SceneError::Parse {
        file: file.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Read, parse, override and validate a scene file.
pub fn load(path: &Path, ov: &Overrides) -> Result<Resolved, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    resolve(parse(&text, path)?, path, ov)
}

/// The built-in default scene, resolved.
pub fn default_scene(ov: &Overrides) -> Result<Resolved, SceneError> {
    let file = Path::new("<built-in default scene>");
    resolve(parse(DEFAULT_SCENE, file)?, file, ov)
}

/// Apply overrides, validate and build the domain.
pub fn resolve(mut scene: Scene, file: &Path, ov: &Overrides) -> Result<Resolved, SceneError> {
    if let Some(l) = ov.l {
        match &mut scene.geometry {
            Geometry::Expansion(e) => e.l = l,
            Geometry::Box(_) => return Err(invalid(
                file,
                "geometry.l",
                "--l applies to the paper's expansion geometry only; a box scene sets nx and ny",
            )),
        }
    }
    if let Some(t) = ov.until {
        scene.run.until = Some(t);
        scene.run.steps = None;
    }
    if ov.steady {
        scene.run.stop_at_steady = true;
    }
    geometry::resolve(scene, file)
}

pub(crate) fn invalid(file: &Path, key: &str, problem: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        file: file.to_path_buf(),
        key: key.to_string(),
        problem: problem.into(),
    }
}
