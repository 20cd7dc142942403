//! `capflow bench`: MLUPs of a backend on the paper's 1500 x 500 expansion lattice (or
//! any scene), against a memory-copy roof measured in the same run.
//!
//! Files: `cpu` (the CPU path's MLUPs per precision, thread count and store kind)
//! with `roof` (the ways of moving the bytes its roof is the best of), `gpu` (MLUPs,
//! pass times and the coupling round trip on the device, through the GPU backend's
//! timing hooks), `capsules` (step time with one and three capsules), `effects` (the
//! cost of each effect a scene can switch on), `driver` (the GPU queue use of a whole
//! run). This file holds the options and runs the parts in order.

use capflow::backend::BackendKind;
use capflow::scene::{self, Overrides};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

mod capsules;
mod cpu;
mod driver;
mod effects;
mod gpu;
mod roof;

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
    stores: Vec<cpu::Stores>,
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
    let max = 4 * capflow::backend::available_threads();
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
                capflow::scene::DEFAULT_SCENE,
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
        BackendKind::Auto => capflow::backend::gpu::select(BackendKind::Auto)?.is_gpu(),
    };
    let json = if gpu {
        let mut opts = gpu::BenchOptions::default();
        if a.scene.is_some() || a.l.is_some() {
            opts.sizes = vec![(d.nx, d.ny)];
        }
        opts.target_s = a.rep_seconds.max(0.2);
        let rep = gpu::run_selected(&opts)?;
        con.out(format_args!("{rep}"));
        serde_json::to_string_pretty(&rep)?
    } else {
        let opts = cpu::BenchOptions {
            threads: a.threads.clone(),
            reps: a.reps,
            rep_seconds: a.rep_seconds,
            peers: a.peer.clone(),
            stores: a.stores.clone(),
            warmup: !a.no_warmup,
        };
        let rep = cpu::bench(d, &opts);
        con.out(format_args!("{rep}"));
        serde_json::to_string_pretty(&rep)?
    };
    if !a.no_capsules {
        let rep = capsules::overhead(
            &res,
            gpu,
            a.threads.iter().copied().max().unwrap_or(2),
            a.capsule_steps,
        )?;
        con.out(format_args!("{rep}"));
        con.out(format_args!(
            "{}",
            effects::effects(
                &res,
                gpu,
                a.threads.iter().copied().max().unwrap_or(2),
                a.capsule_steps
            )?
        ));
    }
    if gpu {
        let (one, three) = (
            capsules::scene_with(&res, 1)?,
            capsules::scene_with(&res, 3)?,
        );
        let scenes = [
            ("fluid only", &res),
            ("1 capsule", &one),
            ("3 capsules", &three),
        ];
        con.out(format_args!(
            "{}",
            driver::driver_queue(&scenes, a.driver_steps)?
        ));
    }
    if let Some(p) = a.json {
        capflow::output::write_bytes_atomic(&p, json.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}
