//! The capsule rows of `capflow bench`: the paper's capsules on the bench's lattice,
//! and the step time with one and three of them against the fluid-only step.

use capflow::backend::BackendKind;
use capflow::scene::{self, Overrides};

/// `count` of the paper's capsules (r/d = 0.5, Ca = 1e-3, dynamic coupling, MLS) one
/// diameter apart, the first one diameter into the channel: the bench's capsules.
pub(super) fn paper(count: usize) -> capflow::scene::Capsules {
    capflow::scene::Capsules::new(
        1e-3,
        vec![capflow::scene::CapsuleSpec {
            r_over_d: 0.5,
            center: [1.0, 0.0],
            count,
            spacing: 1.0,
        }],
    )
}

/// `res` with `count` [`paper`] capsules in its channel (the capsule overhead and
/// driver rows).
pub(super) fn scene_with(res: &scene::Resolved, count: usize) -> anyhow::Result<scene::Resolved> {
    let mut scene = res.scene.clone();
    scene.capsules = Some(paper(count));
    Ok(scene::resolve(scene, &res.source, &Overrides::default())?)
}

/// Step time with 1 and 3 capsules over the fluid-only step.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CapsuleOverhead {
    /// Backend measured.
    pub backend: String,
    /// Lattice.
    pub nx: usize,
    /// Lattice.
    pub ny: usize,
    /// Median milliseconds per fluid-only step.
    pub fluid_ms: f64,
    /// (capsules, vertices in all, median ms per coupled step, ratio to fluid only).
    pub rows: Vec<(usize, usize, f64, f64)>,
    /// Threads of the backend.
    pub threads: usize,
    /// Per row of `rows`, where the backend runs the membrane work on a thread of its
    /// own ([`CapsuleSystem::side_job_time`](capflow::membrane::CapsuleSystem::side_job_time)): the
    /// median ms per coupled step of that side job, and the median over the blocks
    /// of its share of the fluid-only step ([`CapsuleOverhead::side_share`], with the
    /// block's fluid-only neighbour).
    pub side_job: Vec<Option<(f64, f64)>>,
    /// Where the backend overlaps the membrane work with the fluid step (the CPU): the
    /// three capsules again with that work between the fluid steps
    /// (`CapsuleSystem::overlap` off), median ms per step and ratio.
    pub between: Option<(f64, f64)>,
}

impl CapsuleOverhead {
    /// A side job of `side_ms` per step as a share of a fluid-only step of `fluid_ms`
    /// on `threads` threads in thread time, `side / (threads x fluid)`: an even split
    /// of all the work over the threads would make the coupled step `1 + share` times
    /// the fluid-only one. (A memory-bound fluid step runs faster on the threads the
    /// side job leaves it, so the measured ratio can fall below that.)
    pub fn side_share(side_ms: f64, fluid_ms: f64, threads: usize) -> f64 {
        side_ms / (threads as f64 * fluid_ms)
    }
}

impl std::fmt::Display for CapsuleOverhead {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "capsule overhead ({}, {} x {}): fluid-only step {:.3} ms",
            self.backend, self.nx, self.ny, self.fluid_ms
        )?;
        let side = self.side_job.iter().any(Option::is_some);
        write!(
            f,
            "{:>9} {:>9} {:>10} {:>8}",
            "capsules", "vertices", "ms/step", "ratio"
        )?;
        if side {
            write!(f, " {:>13} {:>9}", "side job ms", "of fluid")?;
        }
        writeln!(f)?;
        for (k, (n, v, ms, r)) in self.rows.iter().enumerate() {
            write!(f, "{n:>9} {v:>9} {ms:>10.3} {r:>7.3}x")?;
            if let Some(Some((s, share))) = self.side_job.get(k) {
                write!(f, " {s:>13.3} {:>8.0}%", 100.0 * share)?;
            }
            writeln!(f)?;
        }
        if side {
            writeln!(
                f,
                "(side job: the membrane work on one thread beside the fluid step; of fluid: its \
                 share of the fluid-only step's thread time, side / ({} x fluid-only), median \
                 over the blocks; an even split of all the work would give a ratio of 1 + share)",
                self.threads
            )?;
        }
        if let Some((ms, r)) = self.between {
            writeln!(
                f,
                "3 capsules, membrane work between the fluid steps (not overlapped): {ms:.3} ms/step, {r:.3}x"
            )?;
        }
        Ok(())
    }
}

/// The paper's capsules (r/d = 0.5, dynamic coupling, MLS) on the benchmark lattice:
/// time blocks of `steps` coupled steps with 1 and 3 capsules, each right after a
/// block of `steps` fluid-only steps, 15 times; report the median step times and the
/// median of the per-block ratios (on a backend that overlaps the membrane work with
/// the fluid step, the three capsules once more without the overlap). The lattice is
/// the expansion's, so the capsules start in its channel.
pub(super) fn overhead(
    res: &scene::Resolved,
    gpu: bool,
    threads: usize,
    steps: u64,
) -> anyhow::Result<CapsuleOverhead> {
    use capflow::backend::{create, Precision};
    use std::time::Instant;
    let kind = if gpu {
        BackendKind::Gpu
    } else {
        BackendKind::Cpu
    };
    let spec = |count: usize| -> anyhow::Result<capflow::scene::CapsuleSetup> {
        scene_with(res, count)?
            .capsules
            .ok_or_else(|| anyhow::anyhow!("no capsules resolved"))
    };
    let (mut b, _) = create(kind, Precision::F32, &res.domain, threads)?;
    // the last setup without the overlap, where the backend has one
    let overlaps = b.host().overlaps_read_first;
    let mut setups = vec![spec(1)?, spec(3)?];
    if overlaps {
        setups.push(spec(3)?);
    }
    // A one-point interpolation reads back from the device: it waits for every step
    // submitted before it (the GPU backend's `step` only submits).
    let probe = capflow::ib::Stencils {
        start: vec![0, 1],
        node: vec![0],
        weight: vec![1.0],
    };
    let sync = |b: &mut Box<dyn capflow::backend::Backend>| {
        let _ = b.interpolate(&probe);
    };
    b.step(20); // warm up
    sync(&mut b);
    // Many short interleaved blocks, each coupled block timed right after a fluid-only
    // one: on a shared machine the ratio of neighbours in time is far steadier than
    // the ratio of two medians taken minutes apart. The systems persist across blocks.
    const BLOCKS: usize = 15;
    let mut systems: Vec<_> = setups.iter().map(|s| s.system()).collect();
    if overlaps {
        systems[2].overlap = false;
    }
    let mut fluid = Vec::new();
    let mut side: Vec<Vec<f64>> = vec![Vec::new(); setups.len()];
    let mut shares: Vec<Vec<f64>> = vec![Vec::new(); setups.len()];
    let mut coupled: Vec<Vec<f64>> = vec![Vec::new(); setups.len()];
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); setups.len()];
    for _ in 0..BLOCKS {
        for (k, sys) in systems.iter_mut().enumerate() {
            // Leave the lattice force-free for the fluid-only timing.
            b.set_marker_forces(&Default::default(), &[]);
            sys.marker_forces_cleared();
            let t = Instant::now();
            b.step(steps);
            sync(&mut b);
            let f = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
            fluid.push(f);
            let s0 = sys.side_job_time();
            let t = Instant::now();
            for _ in 0..steps {
                sys.step(b.as_mut())?;
            }
            sync(&mut b);
            let c = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
            if let Some(s1) = sys.side_job_time() {
                let s = (s1 - s0.unwrap_or_default()).as_secs_f64() * 1e3 / steps as f64;
                side[k].push(s);
                shares[k].push(CapsuleOverhead::side_share(s, f, b.host().pool.threads()));
            }
            coupled[k].push(c);
            ratios[k].push(c / f);
        }
    }
    b.set_marker_forces(&Default::default(), &[]);
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let fluid_ms = med(&mut fluid);
    let mut rows: Vec<_> = setups
        .iter()
        .zip(coupled.iter_mut().zip(ratios.iter_mut()))
        .map(|(s, (c, r))| {
            (
                s.capsules.len(),
                s.capsules.iter().map(|c| c.nv()).sum(),
                med(c),
                med(r),
            )
        })
        .collect();
    let mut side_job: Vec<Option<(f64, f64)>> = side
        .iter_mut()
        .zip(shares.iter_mut())
        .map(|(v, sh)| (!v.is_empty()).then(|| (med(v), med(sh))))
        .collect();
    let between = overlaps
        .then(|| rows.pop().map(|(_, _, ms, r)| (ms, r)))
        .flatten();
    side_job.truncate(rows.len());
    Ok(CapsuleOverhead {
        backend: b.info().kind,
        nx: res.domain.nx,
        ny: res.domain.ny,
        fluid_ms,
        rows,
        threads: b.host().pool.threads(),
        side_job,
        between,
    })
}
