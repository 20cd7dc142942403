//! The resolved problem a backend runs: lattice size, solid mask, one boundary
//! condition per edge, relaxation time, body force and initial state. Scenes (TOML)
//! are turned into a `Domain` by `scene`; backends never see TOML.
//!
//! Conventions: node (x, y) has index `y * nx + x`, x fastest (rows are contiguous),
//! y = 0 is the bottom edge. Solid nodes use half-way bounce-back, so a wall lies half
//! a spacing beyond the last fluid node. The four domain edges are outside the lattice:
//! a `Wall` edge behaves exactly like a row/column of solid nodes beyond it.
//!
//! **Corner rule.** A population arriving at an edge node from outside the lattice is
//! resolved as follows. (1) Periodic edges wrap the source first. (2) If the source is
//! still outside, and the node lies on an open edge (velocity, pressure, convective,
//! zero gradient) whose inward normal n satisfies e_i . n > 0, that open edge's rule
//! sets it (Zou-He sets all three of its unknowns, including the diagonal through the
//! corner). (3) Otherwise it is set by the first wall/moving wall edge it crosses
//! (bounce-back). (4) A population crossing two open edges at a corner takes the rule
//! of the edge in the order left, right, bottom, top.

use serde::{Deserialize, Serialize};

pub mod health;

/// Index of an edge in [`Domain::edges`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// x = 0, inward normal +x.
    Left,
    /// x = nx - 1, inward normal -x.
    Right,
    /// y = 0, inward normal +y.
    Bottom,
    /// y = ny - 1, inward normal -y.
    Top,
}

impl Side {
    /// All four, in the order of [`Domain::edges`] (and of the corner rule).
    pub const ALL: [Side; 4] = [Side::Left, Side::Right, Side::Bottom, Side::Top];

    /// Inward unit normal.
    pub fn inward(self) -> [i32; 2] {
        match self {
            Side::Left => [1, 0],
            Side::Right => [-1, 0],
            Side::Bottom => [0, 1],
            Side::Top => [0, -1],
        }
    }
}

/// Shape of a prescribed inlet velocity across each fluid opening of its edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Plane Poiseuille: zero on the walls (half a spacing beyond the last fluid node),
    /// peak at the middle of the opening.
    Parabolic,
    /// The same speed on every node of the opening.
    Uniform,
}

/// Boundary condition on one domain edge (docs/PHYSICS.md, boundaries).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum EdgeBc {
    /// No slip, half-way bounce-back.
    Wall,
    /// Half-way bounce-back of a wall moving tangentially at `speed` (lattice units,
    /// along +x on bottom/top, +y on left/right).
    MovingWall {
        /// Tangential wall speed.
        speed: f64,
    },
    /// Zou-He velocity inlet/outlet: normal velocity `u_max` (peak, into the domain
    /// positive) with the given profile over each fluid opening of the edge.
    Velocity {
        /// Peak normal speed into the domain.
        u_max: f64,
        /// Profile across the opening.
        profile: Profile,
    },
    /// Zou-He pressure boundary at density `rho`, zero tangential velocity.
    Pressure {
        /// Prescribed density.
        rho: f64,
    },
    /// Convective outflow (Yang 2013): df/dt + U df/dn = 0 for the unknown
    /// populations, U the local normal velocity of the neighbour inside.
    Convective,
    /// Unknown populations copied from the neighbour inside.
    ZeroGradient,
    /// Wraps to the opposite edge (which must be periodic too).
    Periodic,
}

impl EdgeBc {
    /// Open edges own the populations entering through them (corner rule, step 2).
    pub fn is_open(&self) -> bool {
        matches!(
            self,
            EdgeBc::Velocity { .. }
                | EdgeBc::Pressure { .. }
                | EdgeBc::Convective
                | EdgeBc::ZeroGradient
        )
    }
}

/// Everything a backend needs to run the fluid.
#[derive(Debug, Clone, PartialEq)]
pub struct Domain {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// `true` where the node is solid (bounce-back); length nx * ny.
    pub solid: Vec<bool>,
    /// Boundary conditions, indexed like [`Side::ALL`]: left, right, bottom, top.
    pub edges: [EdgeBc; 4],
    /// Relaxation time of the viscous (even) moments: nu = (tau - 1/2) / 3.
    pub tau: f64,
    /// Collision operator (BGK, the paper's, unless a scene asks for TRT).
    pub collision: crate::lattice::CollisionModel,
    /// Uniform body force density (Guo forcing), lattice units; applied on fluid nodes.
    pub body_force: [f64; 2],
    /// Initial density deviation rho - 1 per node (None: zero everywhere).
    pub init_drho: Option<Vec<f64>>,
    /// Initial velocity per node (None: at rest). Populations start at equilibrium.
    pub init_u: Option<Vec<[f64; 2]>>,
}

impl Domain {
    /// A box of fluid with the given edges, no solids, at rest.
    pub fn new_box(nx: usize, ny: usize, edges: [EdgeBc; 4], tau: f64) -> Self {
        Self {
            nx,
            ny,
            solid: vec![false; nx * ny],
            edges,
            tau,
            collision: Default::default(),
            body_force: [0.0; 2],
            init_drho: None,
            init_u: None,
        }
    }

    /// A straight channel at rest: walls top and bottom, a parabolic velocity inlet
    /// on the left (u_max = 0.05), a pressure outlet on the right, tau = 0.8. The CPU
    /// benchmark's lattice and a plain case for tests.
    pub fn channel(nx: usize, ny: usize) -> Self {
        Self::new_box(
            nx,
            ny,
            [
                EdgeBc::Velocity {
                    u_max: 0.05,
                    profile: Profile::Parabolic,
                },
                EdgeBc::Pressure { rho: 1.0 },
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            0.8,
        )
    }

    /// Left-to-right channel-to-expansion without a scene: a channel `d` nodes wide
    /// and `lc` long on the left (solid nodes above and below it, centred), then the
    /// reservoir; walls top and bottom, a parabolic velocity inlet of `u_max`, a
    /// convective outlet, relaxation time `tau`. The kernel tests' and the GPU
    /// benchmark's lattice.
    pub fn expansion(nx: usize, ny: usize, d: usize, lc: usize, u_max: f64, tau: f64) -> Self {
        let mut dom = Self::new_box(
            nx,
            ny,
            [
                EdgeBc::Velocity {
                    u_max,
                    profile: Profile::Parabolic,
                },
                EdgeBc::Convective,
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            tau,
        );
        let lo = (ny - d) / 2;
        for y in 0..ny {
            for x in 0..lc {
                if y < lo || y >= lo + d {
                    let i = dom.idx(x, y);
                    dom.solid[i] = true;
                }
            }
        }
        dom
    }

    /// Boundary condition of one edge.
    pub fn edge(&self, side: Side) -> EdgeBc {
        self.edges[side as usize]
    }

    /// Node index of (x, y).
    #[inline(always)]
    pub fn idx(&self, x: usize, y: usize) -> usize {
        y * self.nx + x
    }

    /// Nodes along an edge: ny for left and right, nx for bottom and top.
    pub fn edge_len(&self, side: Side) -> usize {
        match side {
            Side::Left | Side::Right => self.ny,
            Side::Bottom | Side::Top => self.nx,
        }
    }

    /// Lattice node at position `along` of an edge, counted in increasing y (left,
    /// right) or x (bottom, top).
    #[inline]
    pub fn edge_node(&self, side: Side, along: usize) -> usize {
        match side {
            Side::Left => self.idx(0, along),
            Side::Right => self.idx(self.nx - 1, along),
            Side::Bottom => self.idx(along, 0),
            Side::Top => self.idx(along, self.ny - 1),
        }
    }

    /// Number of fluid nodes.
    pub fn fluid_nodes(&self) -> usize {
        self.solid.iter().filter(|s| !**s).count()
    }

    /// Prescribed normal inflow speed at an edge node for a `Velocity` edge: the
    /// profile over the contiguous fluid run of the edge containing the node, walls
    /// half a spacing beyond its ends. Zero for solid nodes and other edge types.
    pub fn inlet_speed(&self, side: Side, along: usize) -> f64 {
        let EdgeBc::Velocity { u_max, profile } = self.edge(side) else {
            return 0.0;
        };
        let n = self.edge_len(side);
        let node = |d: &Domain, k: usize| d.edge_node(side, k);
        if along >= n || self.solid[node(self, along)] {
            return 0.0;
        }
        match profile {
            Profile::Uniform => u_max,
            Profile::Parabolic => {
                let mut lo = along;
                while lo > 0 && !self.solid[node(self, lo - 1)] {
                    lo -= 1;
                }
                let mut hi = along;
                while hi + 1 < n && !self.solid[node(self, hi + 1)] {
                    hi += 1;
                }
                let h = (hi - lo + 1) as f64;
                let s = (along - lo) as f64 + 0.5; // distance from the wall at lo - 1/2
                4.0 * u_max * s * (h - s) / (h * h)
            }
        }
    }
}

/// Macroscopic fields on the whole lattice, in f64 whatever the backend's precision.
#[derive(Debug, Clone, PartialEq)]
pub struct Fields {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Density deviation rho - 1 (0 on solids).
    pub drho: Vec<f64>,
    /// Velocity x (0 on solids), Guo-corrected.
    pub ux: Vec<f64>,
    /// Velocity y (0 on solids), Guo-corrected.
    pub uy: Vec<f64>,
}

impl Fields {
    /// Zeroed fields of the given size.
    pub fn zeros(nx: usize, ny: usize) -> Self {
        Self {
            nx,
            ny,
            drho: vec![0.0; nx * ny],
            ux: vec![0.0; nx * ny],
            uy: vec![0.0; nx * ny],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_inlet_is_symmetric_and_peaks_at_u_max_for_odd_width() {
        let mut d = Domain::new_box(
            4,
            9,
            [
                EdgeBc::Velocity {
                    u_max: 0.1,
                    profile: Profile::Parabolic,
                },
                EdgeBc::Convective,
                EdgeBc::Wall,
                EdgeBc::Wall,
            ],
            1.0,
        );
        for k in 0..9 {
            assert!(
                (d.inlet_speed(Side::Left, k) - d.inlet_speed(Side::Left, 8 - k)).abs() < 1e-15
            );
        }
        assert!((d.inlet_speed(Side::Left, 4) - 0.1).abs() < 1e-15);
        // a solid row splits the opening
        for x in 0..4 {
            let i = d.idx(x, 4);
            d.solid[i] = true;
        }
        assert_eq!(d.inlet_speed(Side::Left, 4), 0.0);
        assert!((d.inlet_speed(Side::Left, 1) - d.inlet_speed(Side::Left, 2)).abs() < 1e-15);
    }
}
