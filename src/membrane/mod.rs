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
//! - [`invariants`]: self-intersection, step displacement, area drift;
//! - [`coupling`]: one coupled step over any [`crate::backend::Backend`], `dynamic`
//!   (the paper's) or `peskin`.

use crate::ib::IbError;
use serde::{Deserialize, Serialize};

pub mod capsule;
pub mod coupling;
pub mod diagnostics;
pub mod forces;
pub mod invariants;
pub mod params;
pub mod verlet;

pub use capsule::{default_nv, Capsule, RestShape};
pub use coupling::{CapsuleSystem, Coupling};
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

/// Errors of the membrane code.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MembraneError {
    /// A capsule could not be built from the given shape.
    #[error("bad capsule shape: {0}")]
    BadShape(String),
    /// A vertex coordinate became NaN or infinite.
    #[error("capsule {capsule}: invariant `finite` failed: vertex {vertex} is not finite")]
    NonFinite {
        /// Capsule index.
        capsule: usize,
        /// Vertex index.
        vertex: usize,
    },
    /// A vertex moved too far in one step.
    #[error("capsule {capsule}: invariant `step_displacement` failed: vertex {vertex} moved {distance:.4} dx in one step (limit {limit} dx)")]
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
    #[error("capsule {capsule}: invariant `area` failed: A/A0 = {ratio:.5}, allowed 1 +- {bound}")]
    AreaDrift {
        /// Capsule index.
        capsule: usize,
        /// A / A0.
        ratio: f64,
        /// The bound on |A/A0 - 1|.
        bound: f64,
    },
    /// Two non-adjacent elements cross.
    #[error("capsule {capsule}: invariant `self_intersection` failed: elements {a} and {b} cross")]
    SelfIntersection {
        /// Capsule index.
        capsule: usize,
        /// First element.
        a: usize,
        /// Second element.
        b: usize,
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
