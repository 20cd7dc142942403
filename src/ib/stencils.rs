//! What a backend reads and spreads at a set of points: the points' [`Stencils`]
//! (built by [`super::build_stencils`]), the [`Probe`] values read back, which of
//! them a read needs ([`Reads`]) and the points a read's stencils were built at
//! ([`ReadAt`]). The backends take and return these (`Backend::interpolate`,
//! `Backend::set_marker_forces`).

use serde::Serialize;

/// A set of points (Lagrangian markers or probes) with an explicit interpolation
/// stencil each: point `p` uses lattice nodes `node[start[p]..start[p+1]]` with the
/// matching `weight`s. The same stencil interpolates (gather) and spreads (scatter),
/// so the two are adjoint by construction. Weights come from `ib` (Peskin 4-point,
/// Roma 3-point or moving least squares).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stencils {
    /// Offsets into `node`/`weight`, length points + 1.
    pub start: Vec<u32>,
    /// Lattice node indices (y * nx + x).
    pub node: Vec<u32>,
    /// Weights, one per entry of `node`.
    pub weight: Vec<f64>,
}

impl Stencils {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }
    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The (node, weight) pairs of point `p`.
    pub fn entries(&self, p: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.start[p] as usize, self.start[p + 1] as usize);
        self.node[a..b]
            .iter()
            .zip(&self.weight[a..b])
            .map(|(n, w)| (*n as usize, *w))
    }
    /// Whether `other` has the same entries' nodes, point by point (the weights
    /// aside): what is worked out from the nodes alone (a numbering, storage slots,
    /// the nodes to clear) holds for both. At the paper's Reynolds numbers a membrane
    /// point crosses a lattice line once in thousands of steps, so one step's
    /// stencils mostly reach the same nodes as the last one's.
    pub fn same_nodes(&self, other: &Stencils) -> bool {
        self.start == other.start && self.node == other.node
    }
}

/// Which values of a [`Probe`] the points of a read need: the CPU backend sums only
/// those (the others come back as zeros there).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reads {
    /// Every value at every point.
    #[default]
    All,
    /// The first `n` points need the density and the velocity only (a membrane's
    /// vertices), the others the density and the stress only (its traction probes).
    Split(usize),
}

/// Fluid values interpolated at one point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Probe {
    /// Density deviation rho - 1 (pressure p - p0 = cs^2 drho).
    pub drho: f64,
    /// Velocity (Guo-corrected).
    pub u: [f64; 2],
    /// Viscous (deviatoric) stress from the non-equilibrium moments:
    /// sigma_ab = -(1 - 1/(2 tau)) sum_i (f_i - f_i^eq) e_ia e_ib; components xx, xy, yy.
    pub stress: [f64; 3],
}

impl Probe {
    /// The six values in one array: `[drho, ux, uy, sxx, sxy, syy]`.
    pub fn values(&self) -> [f64; 6] {
        let (u, s) = (self.u, self.stress);
        [self.drho, u[0], u[1], s[0], s[1], s[2]]
    }
}

/// The points a read's stencils were built at (`Backend::interpolate_at`,
/// `Beside::ReadAfter`).
#[derive(Debug, Clone, Copy)]
pub struct ReadAt<'a> {
    /// The points, one per stencil, in the stencils' order.
    pub xy: &'a [[f64; 2]],
    /// The kernel the stencils are built with (`ib::build_stencils`): a backend may
    /// build some points' stencils itself, before the caller's are ready.
    pub kernel: super::TransferKernel,
}

impl ReadAt<'_> {
    /// Whether a whole support's weights are Peskin's 4-point function,
    /// `phi(x_k - X) phi(y_k - Y)` (the `mls` and `peskin4` kernels: see `ib`), so
    /// that a backend can compute them from the point's position.
    pub fn peskin4(&self) -> bool {
        use super::TransferKernel as K;
        matches!(self.kernel, K::Mls | K::Peskin4)
    }
}
