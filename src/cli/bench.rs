//! `capflow bench`: MLUPs of a backend on the paper's 1500 x 500 expansion lattice (or
//! any scene), against a memory-copy roof measured in the same run.

use crate::backend::BackendKind;
use crate::scene::{self, Overrides};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[path = "bench_driver.rs"]
mod bench_driver;
#[path = "bench_effects.rs"]
mod bench_effects;

/// Options of `capflow bench`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct BenchArgs {
    /// Backend to measure (auto: the one `run` would take).
    #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
    backend: BackendKind,
    /// Scene whose lattice to measure (default: the paper's l/d = 5 expansion at
    /// l = 500, a 1500 x 500 lattice).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Domain height for the expansion, 1 to 10^6 (default 500).
    #[arg(long, value_parser = super::args::height)]
    l: Option<usize>,
    /// Thread counts to measure on the CPU path, e.g. `--threads 1,2` (each 1 to four
    /// times the cores available: oversubscription is worth measuring, a thousand
    /// threads is not).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2], value_parser = thread_count)]
    threads: Vec<usize>,
    /// Repetitions per configuration (the median is reported), at least 1.
    #[arg(long, default_value_t = 5, value_parser = super::args::count)]
    reps: usize,
    /// Seconds per repetition (finite, > 0).
    #[arg(long, default_value_t = 0.5, value_parser = super::args::positive_seconds)]
    rep_seconds: f64,
    /// Also write the report as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Skip the capsule overhead measurement (1 and 3 capsules against fluid only).
    #[arg(long)]
    no_capsules: bool,
    /// Steps per timed block in the capsule overhead (15 blocks per configuration,
    /// each coupled block right after a fluid-only one; the ratio is the median of
    /// the 15 neighbour ratios); 1 to 10^9.
    #[arg(long, default_value_t = 100, value_parser = super::args::steps)]
    capsule_steps: u64,
    /// Steps of each whole run the GPU driver rows count (fluid only, one and three
    /// capsules): queue submissions, waits, dispatches and bytes per step of
    /// `capflow run`; 1 to 10^9.
    #[arg(long, default_value_t = 1000, value_parser = super::args::steps)]
    driver_steps: u64,
    /// A peer's figure to put against this run's roof, `NAME:PRECISION:THREADS:MLUPS`
    /// (e.g. `lbmpy:f32:2:700`; THREADS at least 1, MLUPS finite and > 0),
    /// repeatable: for side-by-side runs.
    #[arg(long, value_parser = parse_peer)]
    peer: Vec<(String, String, usize, f64)>,
    /// CPU path: how the bulk keeps the populations, kinds to compare, e.g. `--stores
    /// in-place,plain,streaming` (default: the backend's own choice: in place where the
    /// domain allows it, else two buffers with streaming stores beyond the caches).
    #[arg(long, value_delimiter = ',', value_enum)]
    stores: Vec<crate::backend::cpu::bench::Stores>,
    /// CPU path: time from rest instead of first stepping each precision until no
    /// population is subnormal (the start-up phase runs several times slower).
    #[arg(long)]
    no_warmup: bool,
}

fn parse_peer(s: &str) -> Result<(String, String, usize, f64), String> {
    let p: Vec<&str> = s.split(':').collect();
    let bad = || format!("--peer {s}: expected NAME:PRECISION:THREADS:MLUPS, e.g. lbmpy:f32:2:700");
    if p.len() != 4 || !matches!(p[1], "f32" | "f64") {
        return Err(bad());
    }
    let threads = super::args::count(p[2]).map_err(|e| format!("{} (THREADS: {e})", bad()))?;
    let mlups = super::args::positive(p[3])
        .map_err(|_| format!("{} (MLUPS: give a finite number > 0)", bad()))?;
    if p[0].is_empty() {
        return Err(format!("{} (NAME is empty)", bad()));
    }
    Ok((p[0].to_string(), p[1].to_string(), threads, mlups))
}

fn thread_count(s: &str) -> Result<usize, String> {
    let max = 4 * crate::backend::available_threads();
    match s.parse::<usize>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!(
            "{s}: give 1 to {max} threads (4x the cores available)"
        )),
    }
}

/// Run the benchmark and print its table.
pub fn run(a: BenchArgs, con: &mut super::Console) -> anyhow::Result<ExitCode> {
    if let Some(p) = &a.json {
        super::args::output_file("--json", p)?;
    }
    let ov = Overrides {
        l: Some(a.l.unwrap_or(500)),
        until: Some(0.0),
        ..Overrides::default()
    };
    let res = match &a.scene {
        Some(p) => scene::load(
            p,
            &Overrides {
                l: a.l,
                until: Some(0.0),
                ..Overrides::default()
            },
        )?,
        None => scene::resolve(
            scene::parse(
                crate::scene::DEFAULT_SCENE,
                std::path::Path::new("<built-in default scene>"),
            )?,
            std::path::Path::new("<built-in default scene>"),
            &ov,
        )?,
    };
    let d = &res.domain;
    con.out(format_args!(
        "lattice {} x {} ({} fluid nodes) from {}\n",
        d.nx,
        d.ny,
        d.fluid_nodes(),
        res.source.display()
    ));
    let gpu = match a.backend {
        BackendKind::Cpu => false,
        BackendKind::Gpu => true,
        BackendKind::Auto => crate::backend::gpu::select(BackendKind::Auto)?.is_gpu(),
    };
    let json = if gpu {
        let mut opts = crate::backend::gpu::bench::BenchOptions::default();
        if a.scene.is_some() || a.l.is_some() {
            opts.sizes = vec![(d.nx, d.ny)];
        }
        opts.target_s = a.rep_seconds.max(0.2);
        let rep = crate::backend::gpu::bench::run_selected(&opts)?;
        con.out(format_args!("{rep}"));
        serde_json::to_string_pretty(&rep)?
    } else {
        let opts = crate::backend::cpu::bench::BenchOptions {
            threads: a.threads.clone(),
            reps: a.reps,
            rep_seconds: a.rep_seconds,
            peers: a.peer.clone(),
            stores: a.stores.clone(),
            warmup: !a.no_warmup,
        };
        let rep = crate::backend::cpu::bench::bench(d, &opts);
        con.out(format_args!("{rep}"));
        serde_json::to_string_pretty(&rep)?
    };
    if !a.no_capsules {
        let rep = capsule_overhead(
            &res,
            gpu,
            a.threads.iter().copied().max().unwrap_or(2),
            a.capsule_steps,
        )?;
        con.out(format_args!("{rep}"));
        con.out(format_args!(
            "{}",
            bench_effects::effects(
                &res,
                gpu,
                a.threads.iter().copied().max().unwrap_or(2),
                a.capsule_steps
            )?
        ));
    }
    if gpu {
        let (one, three) = (capsule_scene(&res, 1)?, capsule_scene(&res, 3)?);
        let scenes = [
            ("fluid only", &res),
            ("1 capsule", &one),
            ("3 capsules", &three),
        ];
        con.out(format_args!(
            "{}",
            bench_driver::driver_queue(&scenes, a.driver_steps)?
        ));
    }
    if let Some(p) = a.json {
        crate::output::write_bytes_atomic(&p, json.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `count` of the paper's capsules (r/d = 0.5, Ca = 1e-3, dynamic coupling, MLS) one
/// diameter apart, the first one diameter into the channel: the bench's capsules.
fn bench_capsules(count: usize) -> crate::scene::Capsules {
    crate::scene::Capsules::new(
        1e-3,
        vec![crate::scene::CapsuleSpec {
            r_over_d: 0.5,
            center: [1.0, 0.0],
            count,
            spacing: 1.0,
        }],
    )
}

/// `res` with `count` [`bench_capsules`] in its channel (the capsule overhead and
/// driver rows).
fn capsule_scene(res: &scene::Resolved, count: usize) -> anyhow::Result<scene::Resolved> {
    let mut scene = res.scene.clone();
    scene.capsules = Some(bench_capsules(count));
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
    /// own ([`CapsuleSystem::side_job_time`](crate::membrane::CapsuleSystem::side_job_time)): the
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
fn capsule_overhead(
    res: &scene::Resolved,
    gpu: bool,
    threads: usize,
    steps: u64,
) -> anyhow::Result<CapsuleOverhead> {
    use crate::backend::{create, Precision};
    use std::time::Instant;
    let kind = if gpu {
        BackendKind::Gpu
    } else {
        BackendKind::Cpu
    };
    let spec = |count: usize| -> anyhow::Result<crate::scene::CapsuleSetup> {
        capsule_scene(res, count)?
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
    let probe = crate::ib::Stencils {
        start: vec![0, 1],
        node: vec![0],
        weight: vec![1.0],
    };
    let sync = |b: &mut Box<dyn crate::backend::Backend>| {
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
