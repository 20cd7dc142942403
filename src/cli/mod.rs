//! Command-line interface: `capflow run | check | info | bench`. A thin layer over the
//! library; errors are reported with anyhow at this edge.

use capflow::backend::{BackendKind, Precision};
use capflow::scene::{self, Overrides, Resolved};
use clap::{Parser, Subcommand};
use console::{note, say, Console};
use std::path::PathBuf;
use std::process::ExitCode;

pub mod args;
mod bench;
pub mod console;
mod run;
mod study;

/// Deformable capsules carried by a 2D channel flow into a reservoir: D2Q9 lattice
/// Boltzmann + immersed boundary, on the GPU (wgpu) or the CPU.
///
/// Exit codes: 0 success, 1 bad input or an error (the message names the file, key and
/// problem), 2 bad command line, 3 the run went unstable or a membrane broke an
/// invariant (the message names the step, node or capsule; the last good fields are
/// kept), 4 interrupted by SIGINT, SIGTERM or SIGHUP (checkpoint and summary written;
/// `capflow resume DIR` continues the run).
#[derive(Debug, Parser)]
#[command(name = "capflow", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scene (default: the paper's l/d = 5 expansion at l = 100, well under a
    /// minute on two cores) and write frames, fields and summary.json into --out.
    #[command(allow_negative_numbers = true)]
    Run {
        /// Scene TOML file; omit for the built-in default.
        scene: Option<PathBuf>,
        /// Output folder (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Backend: auto takes a hardware GPU if there is one, else the CPU path.
        #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
        backend: BackendKind,
        /// Population storage precision (the GPU runs f32 only).
        #[arg(long, value_enum, default_value_t = Precision::F32)]
        precision: Precision,
        /// End time t* >= 0 (overrides the scene's run.until / run.steps).
        #[arg(long, value_parser = args::time)]
        until: Option<f64>,
        /// Domain height l in nodes (1 to 10^6) for the paper's expansion, keeping every
        /// dimensionless group (e.g. run a paper scene at l = 100 on a laptop).
        #[arg(long, value_parser = args::height)]
        l: Option<usize>,
        /// Channel width d in nodes (1 to 10^6) for the paper's expansion, instead of
        /// --l: the domain height is the one whose channel is d nodes wide, so capsules
        /// of one r/d are resolved alike at every l/d.
        #[arg(long, value_parser = args::height, conflicts_with = "l")]
        d: Option<usize>,
        /// A frame every T > 0 in t* (the scene's frames_at times stay in; at most
        /// 100000 frames).
        #[arg(long, value_name = "T", value_parser = args::positive_time)]
        frame_every: Option<f64>,
        /// CPU threads, 1 to the cores available (default: all of them).
        #[arg(long, value_parser = args::threads)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// End early at steady state (sets run.stop_at_steady; criterion in docs/CHOICES.md).
        #[arg(long)]
        steady: bool,
        /// Clear the files of an earlier run in --out (only files capflow writes;
        /// others stay) instead of refusing the folder.
        #[arg(long)]
        force: bool,
        /// Minutes of wall time between checkpoints (checkpoint.capflow in --out),
        /// >= 0; 0: only when a signal stops the run.
        #[arg(long, default_value_t = 10.0, value_parser = args::minutes)]
        checkpoint_every: f64,
    },
    /// Continue an interrupted run in DIR from its checkpoint to its end (the same
    /// files and bits as an uninterrupted run).
    #[command(allow_negative_numbers = true)]
    Resume {
        /// The run's output folder.
        dir: PathBuf,
        /// Backend (default: the one that wrote the checkpoint; the other one is
        /// accepted at the same precision, f32, and said to be not bit-identical).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
        /// Refuse the checkpoint unless it is of this scene file.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// CPU threads, as for `run`.
        #[arg(long, value_parser = args::threads)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Minutes between checkpoints, as for `run`.
        #[arg(long, default_value_t = 10.0, value_parser = args::minutes)]
        checkpoint_every: f64,
    },
    /// Validate a scene and print its unit table without running it.
    #[command(allow_negative_numbers = true)]
    Check {
        /// Scene TOML file.
        scene: PathBuf,
        /// Domain height override, as for `run`.
        #[arg(long, value_parser = args::height)]
        l: Option<usize>,
        /// Channel width override, as for `run`.
        #[arg(long, value_parser = args::height, conflicts_with = "l")]
        d: Option<usize>,
        /// End time override, as for `run`.
        #[arg(long, value_parser = args::time)]
        until: Option<f64>,
        /// Backend whose passes to list (auto: the one `run` would take).
        #[arg(long, value_enum, default_value_t = BackendKind::Auto)]
        backend: BackendKind,
    },
    /// The paper's study in one command: plan the runs (one baseline per distinct
    /// fluid problem, then the capsule runs), run them N at a time, and build the report.
    Study(study::StudyArgs),
    /// List the compute adapters found, with backend, device type and key limits.
    Info,
    /// Measure MLUPs of a backend against a memory-copy roof measured in the same run.
    Bench(bench::BenchArgs),
    /// For each coupling, the largest membrane k_s and k_b (lattice units) a capsule
    /// scene holds for a fixed number of steps.
    Stability(StabilityArgs),
    /// What accuracy costs in time: run an expansion scene at several resolutions and
    /// precisions and print each one's error against the finest next to its wall time.
    #[command(allow_negative_numbers = true)]
    Converge {
        /// Expansion scene, with or without capsules (default: the built-in default scene).
        scene: Option<PathBuf>,
        /// Domain heights l to run, at least two and all different, e.g. `--l
        /// 40,60,80,120` (the finest is the reference).
        #[arg(long, value_delimiter = ',', default_values_t = [40usize, 60, 80, 120], value_parser = args::height)]
        l: Vec<usize>,
        /// Channel widths d in nodes to run instead of --l, e.g. `--d 8,12,16,24`
        /// (the finest is the reference).
        #[arg(long, value_delimiter = ',', value_parser = args::height, conflicts_with = "l")]
        d: Vec<usize>,
        /// Precisions to run at each height.
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Precision::F32, Precision::F64])]
        precision: Vec<Precision>,
        /// Relaxation times to run, each above 1/2 (Re kept; default: the scene's).
        #[arg(long, value_delimiter = ',', value_parser = args::tau)]
        tau: Vec<f64>,
        /// Collision operators to run (default: the scene's).
        #[arg(long, value_enum, value_delimiter = ',')]
        collision: Vec<capflow::lattice::CollisionKind>,
        /// Capsule couplings to run (capsule scenes; default: the scene's).
        #[arg(long, value_enum, value_delimiter = ',')]
        coupling: Vec<capflow::membrane::Coupling>,
        /// Transfer kernels to run (capsule scenes; default: the scene's).
        #[arg(long, value_enum, value_delimiter = ',')]
        kernel: Vec<capflow::ib::TransferKernel>,
        /// Compare at this t* > 0 (default 2).
        #[arg(long, default_value_t = 2.0, value_parser = args::positive_time)]
        until: f64,
        /// Capsule observables are compared at this many t* intervals (1 to 10^6).
        #[arg(long, default_value_t = 20, value_parser = args::count)]
        samples: usize,
        /// Backend.
        #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
        backend: BackendKind,
        /// Also write the table as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write the error-against-wall-time plots (PNG) into this folder.
        #[arg(long)]
        plots: Option<PathBuf>,
    },
}

/// Arguments of `capflow stability`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
struct StabilityArgs {
    /// Scene with capsules.
    scene: PathBuf,
    /// Domain height override, as for `run`.
    #[arg(long, value_parser = args::height)]
    l: Option<usize>,
    /// Couplings to map.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [capflow::membrane::Coupling::Dynamic, capflow::membrane::Coupling::Peskin])]
    coupling: Vec<capflow::membrane::Coupling>,
    /// Steps each trial must hold (1 to 10^9).
    #[arg(long, default_value_t = 2000, value_parser = args::steps)]
    steps: u64,
    /// Bisection rounds per search (1 to 30).
    #[arg(long, default_value_t = 8, value_parser = args::rounds)]
    rounds: usize,
    /// Also write the map as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn stability(a: StabilityArgs, con: &mut Console) -> anyhow::Result<ExitCode> {
    args::distinct("--coupling", &a.coupling)?;
    if let Some(p) = &a.json {
        args::output_file("--json", p)?;
    }
    let r = resolve(
        Some(&a.scene),
        &Overrides {
            l: a.l,
            until: None,
            ..Overrides::default()
        },
    )?;
    let m = capflow::stability::map(
        &r,
        &capflow::stability::Options {
            couplings: a.coupling,
            steps: a.steps,
            rounds: a.rounds,
            threads: capflow::backend::available_threads(),
            ..Default::default()
        },
    )?;
    con.out(format_args!("{m}"));
    if let Some(p) = a.json {
        capflow::output::write_summary(&p, &m)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    // Mesa's device-select layer prints a harmless XDG_RUNTIME_DIR complaint on
    // headless machines unless this is set; set it before any thread or adapter exists.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are not errors; a closed stdout is not either
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let mut con = Console::default();
    let code = match dispatch(cli, &mut con) {
        Ok(code) => code,
        Err(e) => {
            note!("error: {}", console::error_message(&e));
            return ExitCode::from(args::exit_code(&e));
        }
    };
    match con.check() {
        Ok(()) => code,
        Err(e) => {
            note!("error: {e}");
            // a run that stopped for its own reason keeps its code
            if code == ExitCode::SUCCESS {
                ExitCode::from(1)
            } else {
                code
            }
        }
    }
}

fn resolve(scene: Option<&PathBuf>, ov: &Overrides) -> anyhow::Result<Resolved> {
    Ok(match scene {
        Some(p) => scene::load(p, ov)?,
        None => scene::default_scene(ov)?,
    })
}

fn dispatch(cli: Cli, con: &mut Console) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Check {
            scene,
            l,
            d,
            until,
            backend,
        } => {
            let r = resolve(
                Some(&scene),
                &Overrides {
                    l,
                    d,
                    until,
                    ..Overrides::default()
                },
            )?;
            con.out(format_args!("{}", r.unit_table()));
            let est = capflow::scene::memory::Estimate::of(&r, Precision::F32);
            est.check(capflow::scene::memory::machine_memory())
                .map_err(|e| anyhow::anyhow!("{}: {e}", r.source.display()))?;
            say!(con, "{est}");
            let path = match backend {
                BackendKind::Cpu => scene::passes::Path::Cpu,
                BackendKind::Gpu => scene::passes::Path::Gpu,
                BackendKind::Auto => match capflow::backend::gpu::select(backend).map(|s| s.choice)
                {
                    Ok(capflow::backend::gpu::Choice::Gpu(_)) => scene::passes::Path::Gpu,
                    _ => scene::passes::Path::Cpu,
                },
            };
            con.out(format_args!("{}", scene::passes::describe(&r, path)));
            for w in &r.warnings {
                note!("warning: {w}");
            }
            for line in r.capsules.iter().flat_map(|c| c.resolution_report()) {
                if line.starts_with("warning:") {
                    note!("{line}");
                } else {
                    say!(con, "{line}");
                }
            }
            say!(con, "ok: {} is valid", scene.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Info => {
            say!(con, "capflow {}", env!("CARGO_PKG_VERSION"));
            say!(
                con,
                "CPU: {} threads available",
                capflow::backend::available_threads()
            );
            con.out(format_args!(
                "{}",
                capflow::backend::gpu::describe_adapters()
            ));
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => bench::run(args, con),
        Command::Stability(args) => stability(args, con),
        Command::Study(args) => study::run(args),
        Command::Converge {
            scene,
            l,
            d,
            precision,
            tau,
            collision,
            coupling,
            kernel,
            until,
            samples,
            backend,
            json,
            plots,
        } => {
            args::distinct("--l", &l)?;
            args::distinct("--d", &d)?;
            let heights = if d.is_empty() { l.len() } else { d.len() };
            args::distinct("--precision", &precision)?;
            args::distinct("--tau", &tau)?;
            args::distinct("--collision", &collision)?;
            args::distinct("--coupling", &coupling)?;
            args::distinct("--kernel", &kernel)?;
            let runs = heights
                * precision.len()
                * tau.len().max(1)
                * collision.len().max(1)
                * coupling.len().max(1)
                * kernel.len().max(1);
            if runs < 2 {
                args::usage!("converge compares runs with the finest: give at least two --l values (or two --precision, --tau, ...)");
            }
            for p in &precision {
                capflow::backend::check_request(backend, *p)
                    .map_err(|e| args::Usage(format!("--backend gpu --precision f64: {e}")))?;
            }
            if let Some(p) = &json {
                args::output_file("--json", p)?;
            }
            if let Some(p) = &plots {
                args::output_folder("--plots", p)?;
            }
            let s = capflow::converge::sweep(&capflow::converge::Sweep {
                scene,
                ls: l,
                ds: d,
                precisions: precision,
                taus: tau,
                collisions: collision,
                couplings: coupling,
                kernels: kernel,
                until,
                samples,
                kind: backend,
                threads: capflow::backend::available_threads(),
            })?;
            con.out(format_args!("{s}"));
            if let Some(p) = json {
                capflow::output::write_summary(&p, &s)?;
            }
            if let Some(dir) = plots {
                for p in capflow::converge::report::write_plots(&s, &dir)? {
                    say!(con, "wrote {}", p.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            scene,
            out,
            backend,
            precision,
            until,
            l,
            d,
            frame_every,
            threads,
            quiet,
            steady,
            force,
            checkpoint_every,
        } => {
            let ov = Overrides {
                l,
                d,
                until,
                frame_every,
                steady,
            };
            let r = resolve(scene.as_ref(), &ov)?;
            let out = out.unwrap_or_else(|| {
                let stem = scene
                    .as_ref()
                    .and_then(|p| p.file_stem())
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "default".into());
                PathBuf::from("out").join(stem)
            });
            let args = run::Common {
                backend,
                threads,
                quiet,
                checkpoint_every,
            };
            run::run(con, &r, precision, &out, force, &args)
        }
        Command::Resume {
            dir,
            backend,
            scene,
            threads,
            quiet,
            checkpoint_every,
        } => {
            let args = run::Common {
                backend: backend.unwrap_or(BackendKind::Auto),
                threads,
                quiet,
                checkpoint_every,
            };
            run::resume(con, &dir, backend.is_some(), scene.as_ref(), &args)
        }
    }
}
