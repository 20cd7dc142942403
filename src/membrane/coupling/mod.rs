//! Fluid-membrane coupling, one lattice step at a time, over any
//! [`Backend`] (`&mut dyn Backend`). Time step dt = 1 (lattice units). Why the
//! defaults are what they are, with the measurements behind them, is in
//! docs/CHOICES.md, "Capsules" and "The coupling, measured".
//!
//! **`dynamic`** (the paper's, "dynamic IB" with direct forcing after Favier et al.).
//! Per step, with all capsules' positions X(t):
//! 1. one stencil set for the element markers, the vertices and (if hydrodynamic
//!    forces are on) the probes along each element's normal that the
//!    [`Traction`](crate::membrane::Traction) reads (default: at 1.2 and 2.4 dx on
//!    each side);
//! 2. interpolate the fluid: with [`DirectForcing::Newton`] the velocity is
//!    the lattice's own, `u = (sum f e + F/2)/rho` with the force the fluid is under
//!    (body force and the previous step's marker force), i.e. the velocity the
//!    collision uses; with [`DirectForcing::Length`] the previous marker
//!    force is cleared first (`u* = (sum f e + F_body/2)/rho`);
//! 3. vertex forces: internal (stretch, bending, area, repulsion), plus the
//!    hydrodynamic load on each element, half to each vertex (the jump of the
//!    traction across the membrane by default, see
//!    [`Traction`](crate::membrane::Traction)), plus, with
//!    [`Traction::Outside`](crate::membrane::Traction::Outside) only, the domain's
//!    uniform body force on the vertex mass, `m_v F_body / rho0`;
//! 4. `Newton`: the marker force is fixed, `F_e = (F_tot,a + F_tot,b)/2` from the
//!    element's two vertices (see 5), and the vertex velocities read in 2 are brought
//!    to the ones this step's collision will use: `u(t) = u_read + I_v (S F(t) -
//!    S_prev F(t-1)) / (2 rho)`, this step's half-force in place of the previous one
//!    (computed on the CPU from the stencils; no extra backend call);
//!    Verlet (eqs. 12-13) per vertex from the vertex velocity u(t):
//!    `X(t+1) = X(t) + u dt + F_tot dt^2 / (2 m_v)`, U(t+1) by eq. 13;
//! 5. direct forcing on the markers (spread with the marker stencils at X(t)):
//!    - `Newton`: `F_e = m_v (U_e(t+1) - u_e(t)) / dt`, where at each vertex
//!      `U(t+1) - u(t) = 2 (X(t+1) - X(t))/dt - 2 u(t) = F_tot dt / m_v` is the
//!      velocity change relative to the fluid that eq. 12's constant-acceleration step
//!      gives the vertex, and the marker's is the mean of its two vertices': the
//!      fluid receives, marker by marker, exactly the force that moved the membrane;
//!    - `Length` (the paper's form): `F_e = (U_e - u*_e)/dt * l_e`, U_e the mean of the
//!      element's two eq.-13 velocities, u*_e read at the marker, l_e its length
//!      (optionally corrected, see [`CapsuleSystem::forcing_iterations`]);
//! 6. invariant checks (on failure: error, the step not counted), `set_marker_forces`,
//!    `backend.step(1)`. With [`CapsuleSystem::overlap`] (`Newton`, CPU) steps 2-6 run
//!    on one thread inside the fluid step's hand-over, while the row bands away from
//!    the capsules step ([`Beside::ReadFirst`](crate::backend::Beside::ReadFirst)).
//!
//! Signs: `F_e` is the force on the fluid, along `U - u` (it drags the fluid toward
//! the membrane's velocity); the probe traction `-p n + sigma.n` is the force of the
//! outside fluid on the membrane (n outward).
//!
//! **`peskin`** (classic IB-LBM). Per step:
//! 1. internal forces F(X(t)) at the vertices (the Lagrangian points of this method:
//!    interpolation and spreading use vertex stencils, so force and torque handed to
//!    the fluid equal the membrane's exactly);
//! 2. spread F to the fluid (`set_marker_forces`): the membrane's elastic force
//!    `-dE/dX` is the force it exerts on the fluid (a massless membrane in equilibrium
//!    with the fluid's traction), so it is spread with a plus sign;
//! 3. interpolate the velocity, now `u = (sum f e + F/2)/rho` with this step's force,
//!    the velocity the collision uses; X(t+1) = X(t) + u dt, vertex velocity = u;
//! 4. invariant checks, `backend.step(1)`. No probes, no membrane mass.

use super::capsule::Capsule;
use super::diagnostics::{diagnose, CapsuleDiagnostics};
use super::invariants::{check, check_placement};
use super::params::MembraneParams;
use super::MembraneError;
use crate::backend::Backend;
use crate::domain::{Domain, EdgeBc, Side};
use crate::ib::Stencils;
use crate::ib::{build_stencils_parallel, TransferKernel};
use serde::{Deserialize, Serialize};

mod dynamic;
mod peskin;
mod scratch;

pub use dynamic::dynamic_step;
pub use peskin::peskin_step;

/// Lattice time step.
pub(super) const DT: f64 = 1.0;

/// Fluid-membrane coupling method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Coupling {
    /// The paper's: Newton + Verlet per vertex (internal + hydrodynamic forces), no
    /// slip by direct forcing.
    #[default]
    Dynamic,
    /// Classic immersed boundary: vertices move with the fluid, membrane forces are
    /// spread as a body force.
    Peskin,
}

/// How the `dynamic` coupling turns the membrane's step into the direct-forcing force
/// (see the module docs, "Which force the fluid gets").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum DirectForcing {
    /// The consistent reading (default): the fluid velocity is read as the lattice
    /// defines it, with the marker force in place; the marker force is the marker's
    /// mass times the velocity change the Newton step gives it relative to the fluid,
    /// `F_e = m_e (U_e(t+1) - u_e(t))/dt`, `U(t+1) = u(t) + F_tot dt/m` at the
    /// vertices and both velocities taken at the vertices (so the fluid gets, marker by
    /// marker, exactly the force that moved the membrane: action = reaction). It agrees
    /// with `peskin` within 2 % in Poiseuille flow at r/d up to 0.75.
    #[default]
    Newton,
    /// The paper's form as Favier et al. write it: velocities read without the marker
    /// force, `F_e = l_e (U_e - u*_e)/dt` with `U_e` the mean of eq. 13's velocities of
    /// the element's vertices and `u*_e` read at the marker, `l_e` the element length.
    /// The membrane then carries `2 m_v / l_e` (about mass_ratio R) times the force the
    /// fluid gets (see the module docs): in Poiseuille flow at Ca = 0.05 its steady
    /// speed is below `peskin`'s by 0.3 %, 1.5 % and 5.8 % at r/d = 0.25, 0.5 and 0.75.
    Length,
}

/// Totals of the last step, per capsule (for diagnostics and tests).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StepForces {
    /// Sum of the internal forces on the vertices.
    pub internal: Vec<[f64; 2]>,
    /// Sum of the hydrodynamic (probe) forces on the membrane (dynamic only).
    pub hydrodynamic: Vec<[f64; 2]>,
    /// Sum of the forces handed to the fluid (spread).
    pub on_fluid: Vec<[f64; 2]>,
}

/// Marker stencils with the forces spread through them.
pub type MarkerSpread = (Stencils, Vec<[f64; 2]>);

/// All capsules of a run with their parameters and coupling choices.
#[derive(Debug, Clone)]
pub struct CapsuleSystem {
    /// The capsules.
    pub capsules: Vec<Capsule>,
    /// Mechanical parameters (shared by all capsules).
    pub params: MembraneParams,
    /// Transfer kernel.
    pub kernel: TransferKernel,
    /// Coupling method.
    pub coupling: Coupling,
    /// Run the self-intersection check every this many steps (0: never). The other
    /// invariants are checked every step.
    pub intersection_check_every: u64,
    /// Direct-forcing force of the dynamic coupling (default [`DirectForcing::Newton`]).
    pub direct_forcing: DirectForcing,
    /// Direct-forcing passes per step (dynamic coupling with
    /// [`DirectForcing::Length`] only; the Newton force is fixed by the membrane's step).
    /// 1 is the single pass of
    /// Favier et al. (the paper's); n > 1 is multi-direct forcing (Wang, Fan & Luo
    /// 2008): the force is corrected n - 1 times by the slip left after spreading it,
    /// `F += (U - u* - I S F) l` (velocity change of a collision = force density,
    /// rho ~ 1), computed on the CPU from the stencils (no extra backend calls).
    pub forcing_iterations: u32,
    /// `Newton`, on a backend that overlaps host work with the fluid step
    /// ([`Host::overlaps_read_first`](crate::backend::Host::overlaps_read_first), the CPU's): run each step's membrane work
    /// (reading the fluid, forces, Verlet, spreading, the next stencils) inside the
    /// step's hand-over ([`Beside::ReadFirst`](crate::backend::Beside::ReadFirst)), while the row bands
    /// away from the capsules step (default true). False: that work runs between
    /// fluid steps, as on the GPU. The same bits either way.
    pub overlap: bool,
    /// Force totals of the last step.
    pub last: StepForces,
    /// The marker stencils and forces this system last handed the backend
    /// (`Newton`: the force now in the lattice, whose half-force the velocities read
    /// next step carry). The system assumes it alone sets the marker forces.
    prev_spread: Option<(std::sync::Arc<Stencils>, Vec<[f64; 2]>)>,
    /// The scratch of the half-force change and the multi-direct forcing (`I S F`).
    scratch: scratch::Scratch,
    steps: u64,
    /// Wall time of this system's side jobs on a thread of the backend's own
    /// ([`crate::backend::Besides::side_time`], summed; `None`: none ran there).
    side_time: Option<std::time::Duration>,
    /// `Newton`: the next step's stencils and internal forces, built from X(t+1) on
    /// the side while this step's fluid step runs, and (without `overlap`) the fluid
    /// read at them right after it, in one backend call
    /// ([`Beside::ReadAfter`](crate::backend::Beside::ReadAfter): on the CPU the side job runs on one pool
    /// thread during the fluid step; on the GPU one submission and one readback).
    /// Used by the next step while the backend is still at `Prefetch::at` steps; the
    /// same calls on the same state as building and reading them then.
    prefetched: Option<Prefetch>,
}

/// See [`CapsuleSystem::prefetched`].
#[derive(Debug, Clone)]
pub(super) struct Prefetch {
    /// Backend steps when read.
    pub at: u64,
    /// Marker stencils (spreading).
    pub markers: std::sync::Arc<Stencils>,
    /// Vertex and probe stencils (interpolation).
    pub points: std::sync::Arc<Stencils>,
    /// The fluid at `points` (`None`: the overlapped step reads it).
    pub probes: Option<Vec<crate::ib::Probe>>,
    /// The internal vertex forces at the positions the stencils were built from
    /// (`None`: computed when used).
    pub forces: Option<Vec<Vec<[f64; 2]>>>,
}

pub(super) fn sum(v: &[[f64; 2]]) -> [f64; 2] {
    v.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
}

impl CapsuleSystem {
    /// A system of `capsules` with the given parameters, kernel and coupling; the
    /// self-intersection check runs every 10 steps.
    pub fn new(
        capsules: Vec<Capsule>,
        params: MembraneParams,
        kernel: TransferKernel,
        coupling: Coupling,
    ) -> Self {
        Self {
            capsules,
            params,
            kernel,
            coupling,
            intersection_check_every: 10,
            direct_forcing: DirectForcing::Newton,
            forcing_iterations: 1,
            overlap: true,
            last: StepForces::default(),
            prev_spread: None,
            scratch: scratch::Scratch::default(),
            steps: 0,
            side_time: None,
            prefetched: None,
        }
    }

    /// Wall time spent so far in this system's side jobs (the membrane work beside
    /// the fluid step: reading, forces, spreading, the next stencils) on a thread of
    /// the backend's own; `None` where the backend runs none there (the GPU's host
    /// runs them on its own time).
    pub fn side_job_time(&self) -> Option<std::time::Duration> {
        self.side_time
    }

    /// Tell the system that the backend's marker forces were cleared by someone else
    /// (e.g. a benchmark between timed blocks): the next `Newton` step then does not
    /// subtract the half-force of a force that is no longer in the lattice.
    pub fn marker_forces_cleared(&mut self) {
        self.prev_spread = None;
        self.prefetched = None;
    }

    /// Put back into `backend` the marker forces this system last set (or clear them):
    /// after restoring the backend's populations from a saved state together with a
    /// clone of the system made at the same step, the lattice then carries the force
    /// it carried then, and the next steps repeat the original run bit for bit.
    pub fn restore_marker_forces(&self, backend: &mut dyn Backend) {
        match &self.prev_spread {
            Some((st, f)) => backend.set_marker_forces(st, f),
            None => backend.set_marker_forces(&Stencils::default(), &[]),
        }
    }

    /// The marker stencils and forces this system last set and its step count: what
    /// a checkpoint needs besides the capsules to repeat the run bit for bit.
    pub fn spread_state(&self) -> (Option<MarkerSpread>, u64) {
        let spread = self.prev_spread.as_ref();
        (
            spread.map(|(st, f)| ((**st).clone(), f.clone())),
            self.steps,
        )
    }

    /// Put back what [`CapsuleSystem::spread_state`] gave (then call
    /// [`CapsuleSystem::restore_marker_forces`] on the restored backend).
    pub fn set_spread_state(&mut self, spread: Option<MarkerSpread>, steps: u64) {
        self.prev_spread = spread.map(|(st, f)| (std::sync::Arc::new(st), f));
        self.steps = steps;
    }

    /// Coupled steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Diagnostics of every capsule.
    pub fn diagnostics(&self) -> Vec<CapsuleDiagnostics> {
        self.capsules.iter().map(diagnose).collect()
    }

    /// Check the starting configuration against `domain` (walls, solids, overlaps;
    /// see [`crate::membrane::invariants::check_placement`]).
    pub fn check_placement(&self, domain: &Domain, margin: f64) -> Result<(), MembraneError> {
        check_placement(&self.capsules, domain, margin)
    }

    /// Translate every capsule whose centre of mass left the lattice across a
    /// periodic edge by one lattice length back inside (mechanics unchanged; the
    /// stencils wrap anyway, this only keeps coordinates and outputs in range).
    pub fn wrap_periodic(&mut self, domain: &Domain) {
        self.prefetched = None;
        let px = domain.edge(Side::Left) == EdgeBc::Periodic;
        let py = domain.edge(Side::Bottom) == EdgeBc::Periodic;
        let (lx, ly) = (domain.nx as f64, domain.ny as f64);
        for c in self.capsules.iter_mut() {
            let g = diagnose(c).centre;
            let mut d = [0.0; 2];
            if px {
                d[0] = -(g[0] + 0.5).div_euclid(lx) * lx;
            }
            if py {
                d[1] = -(g[1] + 0.5).div_euclid(ly) * ly;
            }
            if d != [0.0; 2] {
                c.translate(d);
            }
        }
    }

    /// One coupled step (membrane update, marker forces, `backend.step(1)`), by the
    /// chosen method. On an error the step is not counted (`backend.steps_done()` is
    /// unchanged) and, but for an overlapped step ([`CapsuleSystem::overlap`]), the
    /// fluid has not been stepped; after an overlapped one its state is unspecified:
    /// to go on, restore a saved state (as `capflow run` does).
    pub fn step(&mut self, backend: &mut dyn Backend) -> Result<(), MembraneError> {
        match self.coupling {
            Coupling::Dynamic => dynamic_step(self, backend),
            Coupling::Peskin => peskin_step(self, backend),
        }
    }

    fn check_all(&self) -> Result<(), MembraneError> {
        let inter = self.intersection_check_every > 0
            && (self.steps + 1).is_multiple_of(self.intersection_check_every);
        for (k, c) in self.capsules.iter().enumerate() {
            check(
                c,
                k,
                c.x_prev.as_deref(),
                self.params.max_step_displacement,
                self.params.max_area_error,
                inter,
            )?;
        }
        Ok(())
    }
}

/// The stencils of `pts`, built on the backend's host threads.
pub(super) fn stencils(
    kernel: TransferKernel,
    pts: &[[f64; 2]],
    backend: &dyn Backend,
) -> Result<Stencils, MembraneError> {
    let pool = backend.host().pool;
    let run = |job: &(dyn Fn(usize) + Sync)| pool.run(job);
    Ok(build_stencils_parallel(
        kernel,
        pts,
        backend.domain(),
        pool.threads(),
        &run,
    )?)
}
