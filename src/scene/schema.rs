//! The TOML schema of a scene. Every struct refuses unknown keys; defaults are the
//! ones docs/PHYSICS.md fixes.

use crate::domain::{EdgeBc, Profile};
use crate::output::Quantity;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A whole scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name, used in reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Lattice and solids.
    pub geometry: Geometry,
    /// Fluid parameters.
    #[serde(default)]
    pub flow: Flow,
    /// Edge conditions (box geometry only; the expansion fixes its own).
    #[serde(default)]
    pub boundaries: Option<Boundaries>,
    /// Capsules and their coupling (none when absent).
    #[serde(default)]
    pub capsules: Option<Capsules>,
    /// How long and what to write.
    #[serde(default)]
    pub run: RunSpec,
    /// Output choices.
    #[serde(default)]
    pub output: OutputSpec,
}

/// The two geometries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Geometry {
    /// The paper's narrow channel opening into a reservoir.
    Expansion(Expansion),
    /// A rectangle of nx x ny nodes with obstacles, lattice units.
    Box(BoxGeometry),
}

/// The paper's geometry: domain height l (nodes), length `length_over_l` l, a centred
/// channel of width d = l / l_over_d that opens into the full height at x = L_c.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expansion {
    /// Domain height in nodes (paper: 500).
    pub l: usize,
    /// Reservoir-to-channel ratio l/d (1 is a straight channel).
    pub l_over_d: f64,
    /// Channel length L_c in units of d.
    #[serde(default = "default_lc")]
    pub lc_over_d: f64,
    /// Domain length in units of l.
    #[serde(default = "default_length")]
    pub length_over_l: f64,
    /// Inlet profile over the channel.
    #[serde(default = "default_profile")]
    pub inlet: Profile,
    /// Outlet condition.
    #[serde(default = "default_outlet")]
    pub outlet: Outlet,
    /// Density of the `pressure` outlet (default 1); the fluid starts at rest at this
    /// density. Only with `outlet = "pressure"`.
    #[serde(default)]
    pub outlet_rho: Option<f64>,
}

fn default_lc() -> f64 {
    5.0
}
fn default_length() -> f64 {
    3.0
}
fn default_profile() -> Profile {
    Profile::Parabolic
}
fn default_outlet() -> Outlet {
    Outlet::Convective
}

/// Outlet choices of the expansion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Outlet {
    /// Yang 2013 convective outflow (the paper's).
    Convective,
    /// Zou-He at rho = 1.
    Pressure,
    /// Copy from the neighbour inside.
    ZeroGradient,
}

/// A general box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxGeometry {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Solid shapes; node centres inside are solid.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

/// A solid shape, in node coordinates (node (x, y) sits at (x, y)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// Axis-aligned rectangle, corners inclusive.
    Rect {
        /// Left.
        x0: f64,
        /// Bottom.
        y0: f64,
        /// Right.
        x1: f64,
        /// Top.
        y1: f64,
    },
    /// Disc.
    Circle {
        /// Centre x.
        cx: f64,
        /// Centre y.
        cy: f64,
        /// Radius in nodes.
        r: f64,
    },
}

/// Edge conditions of a box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundaries {
    /// x = 0.
    pub left: EdgeSpec,
    /// x = nx - 1.
    pub right: EdgeSpec,
    /// y = 0.
    pub bottom: EdgeSpec,
    /// y = ny - 1.
    pub top: EdgeSpec,
}

/// One edge as written in a scene, e.g. `{ type = "velocity", u_max = 0.05 }`. Every
/// variant is a struct so that a stray key (`{ type = "wall", speed = 1 }`) is refused
/// by name; internally tagged unit variants would silently accept it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum EdgeSpec {
    /// No slip.
    Wall {},
    /// Tangential wall speed (lattice units; +x on bottom/top, +y on left/right).
    MovingWall {
        /// Wall speed.
        speed: f64,
    },
    /// Zou-He velocity: peak normal speed into the domain, and profile.
    Velocity {
        /// Peak normal speed into the domain.
        u_max: f64,
        /// Profile over each opening (default parabolic).
        #[serde(default = "default_profile")]
        profile: Profile,
    },
    /// Zou-He pressure at density rho.
    Pressure {
        /// Density.
        rho: f64,
    },
    /// Convective outflow.
    Convective {},
    /// Zero gradient.
    ZeroGradient {},
    /// Periodic (pair with the opposite edge).
    Periodic {},
}

impl From<EdgeSpec> for EdgeBc {
    fn from(e: EdgeSpec) -> Self {
        match e {
            EdgeSpec::Wall {} => EdgeBc::Wall,
            EdgeSpec::MovingWall { speed } => EdgeBc::MovingWall { speed },
            EdgeSpec::Velocity { u_max, profile } => EdgeBc::Velocity { u_max, profile },
            EdgeSpec::Pressure { rho } => EdgeBc::Pressure { rho },
            EdgeSpec::Convective {} => EdgeBc::Convective,
            EdgeSpec::ZeroGradient {} => EdgeBc::ZeroGradient,
            EdgeSpec::Periodic {} => EdgeBc::Periodic,
        }
    }
}

/// Fluid parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flow {
    /// Reynolds number u_max d / nu (expansion: required).
    #[serde(default)]
    pub re: Option<f64>,
    /// BGK relaxation time (paper: 1).
    #[serde(default = "default_tau")]
    pub tau: f64,
    /// Uniform body force density, lattice units (box).
    #[serde(default)]
    pub body_force: Option<[f64; 2]>,
    /// Velocity scale for outputs and t* (box; default: the fastest boundary speed).
    #[serde(default)]
    pub u_ref: Option<f64>,
    /// Length scale for t* (box; default: ny).
    #[serde(default)]
    pub l_ref: Option<f64>,
    /// Collision operator: `bgk` (the paper's) or `trt` (two relaxation times; with
    /// the default magic the bounce-back walls stay where they belong at any tau).
    #[serde(default)]
    pub collision: crate::lattice::CollisionKind,
    /// TRT magic parameter (tau+ - 1/2)(tau- - 1/2); 3/16 places a half-way
    /// bounce-back wall exactly for Poiseuille flow. Ignored by BGK.
    #[serde(default = "default_magic")]
    pub magic: f64,
}

fn default_magic() -> f64 {
    crate::lattice::MAGIC_EXACT_WALL
}

fn default_tau() -> f64 {
    1.0
}

impl Default for Flow {
    fn default() -> Self {
        Self {
            re: None,
            tau: default_tau(),
            body_force: None,
            u_ref: None,
            l_ref: None,
            collision: Default::default(),
            magic: default_magic(),
        }
    }
}

/// Run length and frame schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// End time in t* (exclusive with `steps`).
    #[serde(default)]
    pub until: Option<f64>,
    /// End time in steps.
    #[serde(default)]
    pub steps: Option<u64>,
    /// Frames at these t* values.
    #[serde(default)]
    pub frames_at: Option<Vec<f64>>,
    /// Or a frame every N steps.
    #[serde(default)]
    pub frame_every: Option<u64>,
    /// Steps between rows of capsules.csv (default: 50 per time unit).
    #[serde(default)]
    pub series_every: Option<u64>,
    /// Steps between stability checks (the last good state is kept at each).
    #[serde(default = "default_check_every")]
    pub check_every: u64,
    /// Largest |rho - 1| considered sane.
    #[serde(default = "default_rho_band")]
    pub rho_band: f64,
    /// End the run early at steady state (see `run::steady`; default off).
    #[serde(default)]
    pub stop_at_steady: bool,
    /// Window in t* over which the recorded quantities must have stopped changing.
    #[serde(default = "default_steady_window")]
    pub steady_window: f64,
    /// Largest rate of change per unit t* still counted as steady.
    #[serde(default = "default_steady_tol")]
    pub steady_tol: f64,
    /// Largest lattice Mach number |u| / cs a run may reach before it is stopped as
    /// unstable (default 0.3, the limit the scene's speeds are checked against).
    #[serde(default = "default_mach_limit")]
    pub mach_limit: f64,
}

fn default_steady_window() -> f64 {
    0.5
}
fn default_steady_tol() -> f64 {
    5e-3
}
fn default_mach_limit() -> f64 {
    super::MA_LIMIT
}

fn default_check_every() -> u64 {
    500
}
fn default_rho_band() -> f64 {
    0.5
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            until: None,
            steps: None,
            frames_at: None,
            frame_every: None,
            series_every: None,
            check_every: default_check_every(),
            rho_band: default_rho_band(),
            stop_at_steady: false,
            steady_window: default_steady_window(),
            steady_tol: default_steady_tol(),
            mach_limit: default_mach_limit(),
        }
    }
}

/// What to write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// PNG sequences to write (ux, uy, speed, pressure).
    #[serde(default = "default_quantities")]
    pub quantities: Vec<Quantity>,
    /// Fixed colour ranges per quantity, e.g. `ux = [0.0, 1.2]`; a quantity not listed
    /// gets a range fitted to the first frame in which it is not uniform, kept for the
    /// whole sequence.
    #[serde(default)]
    pub ranges: BTreeMap<Quantity, [f64; 2]>,
    /// Write .vti fields for ParaView at each frame.
    #[serde(default = "default_true")]
    pub vtk: bool,
    /// Pixels per node in PNG frames (0: chosen so the image is at least ~600 px wide).
    #[serde(default)]
    pub png_scale: u32,
    /// Sequences whose frames get iso-lines at the colour bar's ticks (default: ux
    /// and speed; `[]` for none). Left out of the written scene when default, so a
    /// scene's hash does not change with it.
    #[serde(
        default = "default_contours",
        skip_serializing_if = "is_default_contours"
    )]
    pub contours: Vec<Quantity>,
}

fn default_contours() -> Vec<Quantity> {
    vec![Quantity::Ux, Quantity::Speed]
}
fn is_default_contours(q: &[Quantity]) -> bool {
    q == default_contours().as_slice()
}

fn default_quantities() -> Vec<Quantity> {
    Quantity::ALL.to_vec()
}
fn default_true() -> bool {
    true
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            quantities: default_quantities(),
            ranges: BTreeMap::new(),
            vtk: true,
            png_scale: 0,
            contours: default_contours(),
        }
    }
}

/// The capsules of a scene: shared membrane parameters, coupling and transfer kernel,
/// and a list of capsules or trains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capsules {
    /// Coupling method: `dynamic` (the paper's) or `peskin`.
    #[serde(default)]
    pub coupling: crate::membrane::Coupling,
    /// Lattice-marker transfer: `mls` (the paper's), `peskin4` or `roma3`.
    #[serde(default)]
    pub kernel: crate::ib::TransferKernel,
    /// How the `dynamic` coupling forms the direct-forcing force: `newton` (the fluid
    /// gets exactly the force that moved the membrane) or `length` (l_e (U - u)/dt).
    #[serde(default)]
    pub direct_forcing: crate::membrane::coupling::DirectForcing,
    /// Load of the fluid on the membrane (dynamic coupling): `jump` across it
    /// (default, gauge-free), `jump_at_probes` or the paper's `outside`.
    #[serde(default)]
    pub traction: crate::membrane::Traction,
    /// Capillary number Ca = rho nu u_max / k_s.
    pub ca: f64,
    /// Bending number E_b = k_b / (k_s R^2).
    #[serde(default = "default_e_b")]
    pub e_b: f64,
    /// Area penalty coefficient k_a (1: the paper's incompressible membrane).
    #[serde(default = "default_k_a")]
    pub k_a: f64,
    /// Reference pressure of the area penalty, lattice units (default k_s).
    #[serde(default)]
    pub p_ref: Option<f64>,
    /// Membrane mass over rho0 pi R^2.
    #[serde(default = "default_mass_ratio")]
    pub mass_ratio: f64,
    /// Vertex spacing in dx (default 1; ignored when `nv` is given).
    #[serde(default)]
    pub vertex_spacing: Option<f64>,
    /// Vertices per capsule.
    #[serde(default)]
    pub nv: Option<usize>,
    /// Bending force: `gradient` (exact gradient of the bending energy, conserves
    /// momentum) or `paper` (eq. 8 as printed).
    #[serde(default)]
    pub bending: crate::membrane::BendingForm,
    /// Hydrodynamic element forces from probes (dynamic coupling; the paper's eq. 11).
    /// `false` leaves the membrane to direct forcing alone and skips the probe pass.
    #[serde(default = "default_true")]
    pub hydrodynamic_probes: bool,
    /// Probe distance along each element's outward normal, dx (paper: 1.2).
    #[serde(default = "default_probe_distance")]
    pub probe_distance: f64,
    /// Repulsion amplitude between vertices of different capsules (eq. 9's 1e-4);
    /// 0 switches repulsion off.
    #[serde(default = "default_repulsion_strength")]
    pub repulsion_strength: f64,
    /// Repulsion cutoff distance, dx (default 2).
    #[serde(default = "default_repulsion_cutoff")]
    pub repulsion_cutoff: f64,
    /// The capsules (or trains of them).
    pub list: Vec<CapsuleSpec>,
}

impl Capsules {
    /// `[capsules]` with every key at its default but Ca and the list.
    pub fn new(ca: f64, list: Vec<CapsuleSpec>) -> Self {
        Self {
            coupling: Default::default(),
            kernel: Default::default(),
            traction: Default::default(),
            direct_forcing: Default::default(),
            ca,
            e_b: default_e_b(),
            k_a: default_k_a(),
            p_ref: None,
            mass_ratio: default_mass_ratio(),
            vertex_spacing: None,
            nv: None,
            bending: Default::default(),
            hydrodynamic_probes: true,
            probe_distance: default_probe_distance(),
            repulsion_strength: default_repulsion_strength(),
            repulsion_cutoff: default_repulsion_cutoff(),
            list,
        }
    }
}

fn default_e_b() -> f64 {
    0.05
}
fn default_k_a() -> f64 {
    1.0
}
fn default_mass_ratio() -> f64 {
    1.0
}
fn default_probe_distance() -> f64 {
    1.2
}
fn default_repulsion_strength() -> f64 {
    1e-4
}
fn default_repulsion_cutoff() -> f64 {
    2.0
}

/// One capsule, or a train of `count` capsules `spacing` apart along x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleSpec {
    /// Diameter over the channel width d (the paper's r/d; r is a diameter).
    pub r_over_d: f64,
    /// Centre of the first capsule in units of d: x from the inlet, y from the axis
    /// (expansion) or from the bottom row (box, where d is flow.l_ref).
    pub center: [f64; 2],
    /// Capsules in the train.
    #[serde(default = "default_count")]
    pub count: usize,
    /// Centre spacing along x, in units of d.
    #[serde(default = "default_spacing")]
    pub spacing: f64,
}

fn default_count() -> usize {
    1
}
fn default_spacing() -> f64 {
    1.0
}
