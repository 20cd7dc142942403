//! `capflow bench`: MLUPs of a backend on the paper's 1500 x 500 expansion lattice (or
//! any scene), against a memory-copy roof measured in the same run.

use crate::backend::BackendKind;
use crate::scene::{self, Overrides};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `capflow bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Backend to measure (auto: the one `run` would take).
    #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
    backend: BackendKind,
    /// Scene whose lattice to measure (default: the paper's l/d = 5 expansion at
    /// l = 500, a 1500 x 500 lattice).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Domain height for the expansion (default 500).
    #[arg(long)]
    l: Option<usize>,
    /// Thread counts to measure on the CPU path, e.g. `--threads 1,2`.
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    threads: Vec<usize>,
    /// Repetitions per configuration (the median is reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Seconds per repetition.
    #[arg(long, default_value_t = 0.5)]
    rep_seconds: f64,
    /// Also write the report as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Run the benchmark and print its table.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let ov = Overrides {
        l: Some(a.l.unwrap_or(500)),
        until: Some(0.0),
    };
    let res = match &a.scene {
        Some(p) => scene::load(
            p,
            &Overrides {
                l: a.l,
                until: Some(0.0),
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
    println!(
        "lattice {} x {} ({} fluid nodes) from {}",
        d.nx,
        d.ny,
        d.fluid_nodes(),
        res.source.display()
    );
    let gpu = match a.backend {
        BackendKind::Cpu => false,
        BackendKind::Gpu => true,
        BackendKind::Auto => crate::backend::gpu::select(BackendKind::Auto)?.is_gpu(),
    };
    let json = if gpu {
        // TODO(merge): gpu::bench lands with the GPU branch.
        anyhow::bail!("GPU benchmark not wired yet")
    } else {
        let opts = crate::backend::cpu::bench::BenchOptions {
            threads: a.threads.clone(),
            reps: a.reps,
            rep_seconds: a.rep_seconds,
        };
        let rep = crate::backend::cpu::bench::bench(d, &opts);
        print!("{rep}");
        serde_json::to_string_pretty(&rep)?
    };
    if let Some(p) = a.json {
        crate::output::write_bytes_atomic(&p, json.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}
