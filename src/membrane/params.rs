//! Membrane parameters (paper eqs. 6-13; docs/PHYSICS.md, membrane) and the choices the
//! paper leaves open.

use serde::{Deserialize, Serialize};

/// How the bending force (paper eq. 8) is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BendingForm {
    /// Exact negative gradient of `E = sum_v k_b/2 (theta_v - theta0_v)^2`, theta_v
    /// the signed turning angle at vertex v. Conserves momentum and angular momentum.
    /// At unit spacing its forces are about twice those of eq. 8 as printed.
    #[default]
    Gradient,
    /// Eq. 8 as printed: `-k_b (theta - theta0) n_v` on the vertex and
    /// `+k_b (theta - theta0) l_side/(l_left + l_right) n_v` on each neighbour, n_v
    /// the outward vertex normal. Sums to zero force, not an exact gradient.
    Paper,
}

/// Which load the hydrodynamic probes give the membrane (dynamic coupling). `h` is
/// [`MembraneParams::probe_distance`] (paper: 1.2 dx); `t(s)` the traction
/// `-(p - p0) n + sigma.n` of the fluid read at distance `s` along the element's
/// outward normal `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Traction {
    /// The jump of the traction across the membrane, each side's traction
    /// extrapolated linearly to the membrane from two probes on that side:
    /// `[2 t(h) - t(2h)] - [2 t(-h) - t(-2h)]` (default). Fluid on both sides, so a
    /// uniform pressure offset gives no load, and neither does any pressure or
    /// viscous-stress field linear across the membrane (element by element, exactly):
    /// the load is the discontinuity the membrane itself sustains. No body force acts
    /// on the membrane's mass (the enclosed fluid carries its own).
    #[default]
    Jump,
    /// The plain difference of one probe on each side, `t(h) - t(-h)`: gauge-free,
    /// but a field linear across the membrane leaves `2 h (n.grad) t` on each element
    /// (a net drag `-2 h sum_e (n n l)_e . grad p` in a pressure gradient). For
    /// comparison.
    JumpAtProbes,
    /// The paper's eq. 11: the outside fluid's traction only, `t(h)`, with p0 = cs^2
    /// (rho = 1) and the domain's body force on the membrane mass, which stands for the
    /// capsule's content. The load depends on the pressure gauge: a uniform offset
    /// `dp` squeezes the capsule like an inner pressure `-dp`.
    Outside,
}

impl Traction {
    /// The probes this load reads, as (distance along the outward normal in units of
    /// `h`, weight): the element load is `sum weight * t(distance h)`.
    pub fn probes(self) -> &'static [(f64, f64)] {
        match self {
            Traction::Jump => &[(1.0, 2.0), (2.0, -1.0), (-1.0, -2.0), (-2.0, 1.0)],
            Traction::JumpAtProbes => &[(1.0, 1.0), (-1.0, -1.0)],
            Traction::Outside => &[(1.0, 1.0)],
        }
    }

    /// Whether the domain's body force acts on the membrane mass (only where the mass
    /// stands for the content, i.e. without an inner probe).
    pub fn body_force_on_mass(self) -> bool {
        self == Traction::Outside
    }

    /// Farthest reach of the probes outside the membrane, in units of `h`.
    pub fn outer_reach(self) -> f64 {
        self.probes().iter().map(|p| p.0).fold(0.0, f64::max)
    }

    /// Deepest reach of the probes inside the membrane, in units of `h` (0: none).
    pub fn inner_reach(self) -> f64 {
        self.probes().iter().map(|p| -p.0).fold(0.0, f64::max)
    }
}

/// Mechanical parameters of every capsule (lattice units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MembraneParams {
    /// Stretching constant k_s (eq. 6); the caller derives it from Ca:
    /// `k_s = rho nu u_max / Ca` (see `lattice::units::Units::k_s`).
    pub k_s: f64,
    /// Bending number E_b = k_b / (k_s R^2), R the radius (default 0.05, docs/PHYSICS.md).
    /// Zero switches bending off.
    pub e_b: f64,
    /// Bending formulation.
    pub bending: BendingForm,
    /// Area penalty coefficient k_a (eq. 10; 1 = the paper's "incompressible").
    /// Zero switches the area force off.
    pub k_a: f64,
    /// Reference pressure p_ref of eq. 10 (force per length); `None` means p_ref = k_s.
    pub p_ref: Option<f64>,
    /// Repulsion cutoff distance between vertices of different capsules (dx).
    pub repulsion_cutoff: f64,
    /// Repulsion amplitude: the `1e-4` numerator of eq. 9 (force at d = dx before the
    /// cutoff shift, times 8 sqrt 2). Zero switches repulsion off.
    pub repulsion_strength: f64,
    /// Total membrane mass over rho0 pi R^2 (spread evenly over the vertices).
    pub mass_ratio: f64,
    /// Probe distance h along each element's normal for the hydrodynamic stresses
    /// (eq. 11; paper: 1.2 dx); the jump also reads at 2h and on the inside.
    pub probe_distance: f64,
    /// Include the hydrodynamic element forces (dynamic coupling only).
    pub hydrodynamic: bool,
    /// The load the probes give: the jump across the membrane (default) or the
    /// paper's outside traction.
    pub traction: Traction,
    /// Largest allowed vertex displacement in one step (dx); beyond it a step fails.
    pub max_step_displacement: f64,
    /// Largest allowed |A/A0 - 1| before a step fails.
    pub max_area_error: f64,
}

impl Default for MembraneParams {
    fn default() -> Self {
        Self {
            k_s: 1e-2,
            e_b: 0.05,
            bending: BendingForm::Gradient,
            k_a: 1.0,
            p_ref: None,
            repulsion_cutoff: 2.0,
            repulsion_strength: 1e-4,
            mass_ratio: 1.0,
            probe_distance: 1.2,
            hydrodynamic: true,
            traction: Traction::Jump,
            max_step_displacement: 0.5,
            max_area_error: 0.2,
        }
    }
}

impl MembraneParams {
    /// Defaults with the given stretching constant.
    pub fn with_ks(k_s: f64) -> Self {
        Self {
            k_s,
            ..Self::default()
        }
    }

    /// Bending constant k_b = E_b k_s R^2 for a capsule of radius `radius`.
    pub fn k_b(&self, radius: f64) -> f64 {
        self.e_b * self.k_s * radius * radius
    }

    /// Reference pressure of the area penalty (p_ref, default k_s).
    pub fn p_ref(&self) -> f64 {
        self.p_ref.unwrap_or(self.k_s)
    }
}
