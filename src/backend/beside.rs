//! The backend's one hook for host work beside the fluid: [`Backend::step_beside`]
//! runs a fluid step with its marker exchange (spread before, read after or before)
//! and a host job beside it, and [`Backend::host`] lends the backend's host threads.
//! What to exchange and when is the membrane's policy (`membrane::coupling`); here
//! are only the shapes a backend can run in one go, and their plain order
//! ([`serially`]) that every backend's result must equal bit for bit.

use super::Backend;
use crate::domain::Domain;
use crate::ib::{Probe, ReadAt, Reads, Stencils};
use std::sync::Arc;
use std::time::Duration;

/// Threads a job may spread its work over.
pub trait HostPool: Sync {
    /// Threads, the caller's included (1: serial).
    fn threads(&self) -> usize;
    /// Run `job(id)` for every `id` in `0..threads()` and wait for all.
    fn run(&self, job: &(dyn Fn(usize) + Sync));
}

/// The caller's thread alone.
#[derive(Debug, Clone, Copy, Default)]
pub struct Serial;

impl HostPool for Serial {
    fn threads(&self) -> usize {
        1
    }
    fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        job(0)
    }
}

impl HostPool for super::cpu::pool::Pool {
    fn threads(&self) -> usize {
        super::cpu::pool::Pool::threads(self)
    }
    fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        super::cpu::pool::Pool::run(self, job)
    }
}

/// What a backend lends the host side ([`Backend::host`]).
#[derive(Clone, Copy)]
pub struct Host<'a> {
    /// Its threads, idle between steps (the CPU backend's pool, the GPU backend's host
    /// threads).
    pub pool: &'a dyn HostPool,
    /// Whether [`Beside::ReadFirst`] overlaps its host work with the fluid step (the
    /// CPU backend). False: it runs the calls one after the other, and
    /// [`Beside::ReadAfter`] serves a membrane better (on the GPU, one round trip).
    pub overlaps_read_first: bool,
}

/// Host work beside a step that the step does not need, given the domain and the
/// threads it may use: the stencils to read at after the step and, if known, the
/// next step's spread stencils ([`Beside::ReadAfter`]; `None`: nothing is read).
pub type SideStencils<'a> = dyn Fn(&Domain, &dyn HostPool) -> Option<NextStencils> + Sync + 'a;

/// The membrane's host work in [`Beside::ReadFirst`]: from the fluid read at the
/// points, the marker forces to spread (`None`: stop).
pub type HostWork<'a> = dyn Fn(Vec<Probe>) -> Option<Vec<[f64; 2]>> + Sync + 'a;

/// Host work beside a [`Beside::ReadFirst`] step that the step does not need, given
/// the domain: the next step's stencils, if it built them.
pub type SideWork<'a> = dyn Fn(&Domain) -> Option<NextStencils> + Sync + 'a;

/// The stencils a side job built for the next coupled step ([`SideStencils`],
/// [`SideWork`]).
#[derive(Debug, Clone)]
pub struct NextStencils {
    /// The points to read at (after this step, or the next step's `read`).
    pub read: Stencils,
    /// The markers to spread with (the next step's `spread`), if known: a backend
    /// then prepares what it needs of them beside this step, not before the next
    /// (the CPU: where their entries lie in its force field; the GPU: where each
    /// point's weights come from), and finds them next step by identity.
    pub spread: Option<Arc<Stencils>>,
}

/// A fluid step with its marker exchange and host work beside it
/// ([`Backend::step_beside`]).
pub enum Beside<'a> {
    /// Spread, step, then read at what the side job built.
    ReadAfter(ReadAfter<'a>),
    /// Read, let the membrane work out its forces, spread, step once.
    ReadFirst(ReadFirst<'a>),
}

/// Set the marker forces (as [`Backend::set_marker_forces`]), advance `n` steps, then
/// read at the stencils `side` returns (as [`Backend::interpolate`]; a backend may
/// weigh them from `at`, the points they are built at, as
/// [`Backend::interpolate_at`] does). Plainly: `side` first (on [`Backend::host`]'s
/// threads), then those calls. The CPU backend hands `side` to one of its threads
/// (alone) while the others start the step; the GPU backend records the spread, the
/// steps and the read in one submission and runs `side` while the device steps
/// (where `at` is given: the read is put in place from the points before `side`
/// runs).
pub struct ReadAfter<'a> {
    /// Marker stencils to spread with.
    pub spread: &'a Stencils,
    /// One force per marker.
    pub forces: &'a [[f64; 2]],
    /// Steps to advance.
    pub n: u64,
    /// The points `side`'s stencils are built at (in their order), if known.
    pub at: Option<ReadAt<'a>>,
    /// The host work beside the step.
    pub side: &'a SideStencils<'a>,
}

/// For a membrane that reads the fluid before it knows its forces: read at `read` on
/// the current state (`reads`: the values each point needs; the others may come back
/// as zeros), hand that to `host`, which returns the marker forces to spread with
/// `spread` (`None`: stop), set them, run `side` and step once. Plainly, in this
/// order. The CPU backend makes the calls on one thread, the new force spread into a
/// second field, while the others step the row bands that neither `read`, `spread`
/// nor the force now in the lattice touch. When `host` stops, the step is not
/// counted, but the CPU backend's free bands may have stepped: the populations are
/// then unspecified, and a caller that goes on restores a saved state (as `capflow
/// run` does after a membrane failure).
pub struct ReadFirst<'a> {
    /// Stencils to read at (the previous step's side job's, found by identity).
    pub read: &'a Arc<Stencils>,
    /// The values each point needs.
    pub reads: Reads,
    /// Marker stencils to spread with.
    pub spread: &'a Arc<Stencils>,
    /// The membrane's work from the reading to the forces.
    pub host: &'a HostWork<'a>,
    /// The host work beside the step.
    pub side: &'a SideWork<'a>,
}

/// What [`Backend::step_beside`] did.
#[derive(Debug)]
pub struct Besides {
    /// The exchange's result.
    pub done: Done,
    /// Wall time of the side job on a thread of the backend's own beside the fluid
    /// step (the CPU backend); `None` where the host runs it on its own time (the
    /// plain order, the GPU). With `T` threads, a fluid step of `F`, a side job of `S`
    /// per step and an even split of all the work, a coupled step is
    /// `1 + S / (T F)` times the fluid step.
    pub side_time: Option<Duration>,
}

/// The result of a [`Beside`] step.
#[derive(Debug)]
pub enum Done {
    /// [`Beside::ReadAfter`]: the stencils `side` built and the fluid read at them
    /// after the step (`None`: `side` built none; the steps ran).
    Read(Option<(Stencils, Vec<Probe>)>),
    /// [`Beside::ReadFirst`]: the step ran; the stencils `side` built, if any (the
    /// next step's `read`: the CPU backend then has their nodes numbered already).
    Stepped(Option<Arc<Stencils>>),
    /// [`Beside::ReadFirst`]: `host` stopped it; the step is not counted (see there
    /// for the state).
    Stopped,
}

/// `b.step_beside(job)` in the plain order, one call after the other (what every
/// backend's result equals bit for bit).
pub fn serially(b: &mut (impl Backend + ?Sized), job: Beside<'_>) -> Besides {
    let done = match job {
        // (`at` only lets a backend weigh the points itself)
        Beside::ReadAfter(j) => {
            let probe = (j.side)(b.domain(), b.host().pool).map(|n| n.read);
            b.set_marker_forces(j.spread, j.forces);
            b.step(j.n);
            Done::Read(probe.map(|st| {
                let q = b.interpolate(&st);
                (st, q)
            }))
        }
        // every value at every point, whatever `reads` leaves out
        Beside::ReadFirst(j) => match (j.host)(b.interpolate(j.read)) {
            None => Done::Stopped,
            Some(f) => {
                b.set_marker_forces(j.spread, &f);
                let next = (j.side)(b.domain());
                b.step(1);
                Done::Stepped(next.map(|n| Arc::new(n.read)))
            }
        },
    };
    Besides {
        done,
        side_time: None,
    }
}
