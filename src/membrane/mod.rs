//! Capsule mechanics (paper eqs. 6-13), pure CPU: a capsule is a closed chain of
//! vertices on a circle of diameter r (the paper's r is a diameter), spacing about
//! 1 dx by default; element centroids are the Lagrangian markers.
//!
//! - [`capsule`]: construction, geometry (area, perimeter, normals, markers, probes);
//! - [`params`]: [`MembraneParams`] (k_s from Ca by the caller, E_b, k_a, p_ref,
//!   repulsion, mass ratio, probe distance, invariant bounds);
//! - [`forces`]: stretch, bending, area, repulsion and hydrodynamic forces, and the
//!   energies of the conservative ones;
//! - [`verlet`]: the Verlet scheme of eqs. 12-13 and a fluid-free damped stepper;
//! - [`diagnostics`]: centre of mass, velocity, stretch, area ratio, Taylor deformation;
//! - [`invariants`]: self-intersection, step displacement, area drift, and the
//!   placement of a starting configuration (walls, solids, overlaps);
//! - [`coupling`]: one coupled step over any [`crate::backend::Backend`], `dynamic`
//!   (the paper's) or `peskin`.
//!
//! **Choices where the paper is silent** (each documented where it is made):
//! - bending: exact gradient of `E = sum_v k_b/2 (theta_v - theta0_v)^2` with the
//!   signed turning angle (default, [`BendingForm::Gradient`]); eq. 8 as printed is
//!   [`BendingForm::Paper`] (zero net force, but not torque-free: -0.14 on a jiggled
//!   d = 12 capsule with k_b = 0.3, and not a gradient);
//! - k_b = E_b k_s R^2 with R the radius (the paper's r is a diameter);
//! - area: eq. 10 with p_ref = k_s, which is exactly `-grad` of
//!   `k_a p_ref A0/2 (1 - A/A0)^2`;
//! - repulsion: eq. 9 along the vertex's own inward normal, shifted to vanish at the
//!   cutoff and evaluated no closer than dx/2;
//! - hydrodynamics: the jump of the traction `-p n + sigma.n` across the membrane
//!   ([`Traction::Jump`], default), each side extrapolated to the membrane from
//!   probes at 1.2 and 2.4 dx along the element's normal, MLS (or the chosen kernel)
//!   interpolation there, p = cs^2 rho, viscous stress from the non-equilibrium
//!   moments (`Probe::stress`); zero in any field linear across the membrane. The
//!   paper's single outside probe with p - p0 = cs^2 (rho - 1) is
//!   [`Traction::Outside`];
//! - Verlet: the first step uses `u = (x1 - x0)/dt` (no x(-dt) exists);
//! - mass: `mass_ratio rho0 pi R^2 / nv` per vertex (rho0 the fluid's reference
//!   density); the body force acts on it only with [`Traction::Outside`], where the
//!   mass stands for the content (see [`coupling`], "Mass and body force");
//! - direct forcing (dynamic coupling): the marker force is the vertex mass times the
//!   velocity change the Verlet step gives it relative to the fluid, read with the
//!   marker force in place, so the fluid receives exactly the membrane's total force
//!   ([`DirectForcing::Newton`]; the previous `l_e (U - u*)` reading, which handed the
//!   fluid about `1/(mass_ratio R)` of it, is [`DirectForcing::Length`]);
//! - the fluid-free stepper [`verlet::free_step`] is damped semi-implicit Euler, since
//!   eqs. 12-13 driven by the vertex's own velocity are unstable.

use crate::ib::IbError;
use serde::{Deserialize, Serialize};

pub mod capsule;
pub mod coupling;

/// The index after `i` on a closed ring of `n` (`(i + 1) % n` without the division:
/// a membrane's loops take it per vertex, and an integer division costs tens of
/// cycles).
#[inline(always)]
pub(crate) fn next(i: usize, n: usize) -> usize {
    if i + 1 == n {
        0
    } else {
        i + 1
    }
}

/// The index before `i` on a closed ring of `n` (`(i + n - 1) % n`, as [`next`]).
#[inline(always)]
pub(crate) fn prev(i: usize, n: usize) -> usize {
    if i == 0 {
        n - 1
    } else {
        i - 1
    }
}
pub mod diagnostics;
pub mod forces;
pub mod invariants;
pub mod params;
pub mod verlet;

pub use capsule::{default_nv, Capsule, RestShape};
pub use coupling::{CapsuleSystem, Coupling, DirectForcing};
pub use diagnostics::{diagnose, CapsuleDiagnostics};
pub use params::{BendingForm, MembraneParams, Traction};

/// The invariant a failed check names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariant {
    /// All vertex coordinates finite.
    Finite,
    /// No vertex moves more than the bound (default 0.5 dx) in one step.
    StepDisplacement,
    /// |A/A0 - 1| within the bound.
    Area,
    /// No two non-adjacent elements of a capsule cross.
    SelfIntersection,
}

/// Errors of the membrane code. `capsule` fields are 0-based indices; the messages
/// number capsules from 1, as `capsules.csv` and the plots do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MembraneError {
    /// A capsule could not be built from the given shape.
    #[error("bad capsule shape: {0}")]
    BadShape(String),
    /// A vertex coordinate became NaN or infinite.
    #[error("capsule {}: invariant `finite` failed: vertex {vertex} is not finite", .capsule + 1)]
    NonFinite {
        /// Capsule index.
        capsule: usize,
        /// Vertex index.
        vertex: usize,
    },
    /// A vertex moved too far in one step.
    #[error("capsule {}: invariant `step_displacement` failed: vertex {vertex} moved {distance:.4} dx in one step (limit {limit} dx)", .capsule + 1)]
    VertexJump {
        /// Capsule index.
        capsule: usize,
        /// Vertex index.
        vertex: usize,
        /// Distance moved.
        distance: f64,
        /// The bound.
        limit: f64,
    },
    /// The enclosed area drifted beyond the bound.
    #[error("capsule {}: invariant `area` failed: A/A0 = {ratio:.5}, allowed 1 +- {bound}", .capsule + 1)]
    AreaDrift {
        /// Capsule index.
        capsule: usize,
        /// A / A0.
        ratio: f64,
        /// The bound on |A/A0 - 1|.
        bound: f64,
    },
    /// Two non-adjacent elements cross.
    #[error("capsule {}: invariant `self_intersection` failed: elements {a} and {b} cross", .capsule + 1)]
    SelfIntersection {
        /// Capsule index.
        capsule: usize,
        /// First element.
        a: usize,
        /// Second element.
        b: usize,
    },
    /// A starting configuration the scheme cannot run (see
    /// [`invariants::check_placement`]).
    #[error("capsule {}: bad placement: {reason}", .capsule + 1)]
    Placement {
        /// Capsule index.
        capsule: usize,
        /// What is wrong.
        reason: String,
    },
    /// Building the transfer stencils failed.
    #[error("immersed-boundary stencil: {0}")]
    Ib(#[from] IbError),
}

impl MembraneError {
    /// The capsule and invariant a failed check names (None for other errors).
    pub fn invariant(&self) -> Option<(usize, Invariant)> {
        match *self {
            MembraneError::NonFinite { capsule, .. } => Some((capsule, Invariant::Finite)),
            MembraneError::VertexJump { capsule, .. } => {
                Some((capsule, Invariant::StepDisplacement))
            }
            MembraneError::AreaDrift { capsule, .. } => Some((capsule, Invariant::Area)),
            MembraneError::SelfIntersection { capsule, .. } => {
                Some((capsule, Invariant::SelfIntersection))
            }
            _ => None,
        }
    }
}
