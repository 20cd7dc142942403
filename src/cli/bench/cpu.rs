//! MLUPs of the CPU path (f32/f64, 1 and 2 threads, or any thread counts) with a
//! memory roof measured in the same run: the bulk kernel moves 9 populations in and 9
//! out per node, 72 bytes in f32 and 144 in f64, so `roof = GB/s / bytes`. The GB/s is
//! the best of several ways to move those bytes over a working set of the
//! precision's own lattice size ([`Roof`], [`WAYS`]: plain copy, a read-only sum plus
//! a write-only fill and a copy with streaming stores, each also with explicit
//! AVX-512 or AVX2 loads and stores, and a stream-only pass with the kernel's own
//! access pattern), so that no way of moving them the kernel could take beats it; a
//! kernel row or peer above 100% says the roof missed a faster way and is flagged.
//! Timings are medians of several repetitions (the machine is shared and noisy).

use super::roof::{self, ways_bandwidth, Roof, WAYS};
use capflow::backend::cpu::{CpuBackend, Isa, Layout, Storage};
use capflow::backend::Backend;
use capflow::domain::Domain;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Thread counts to run (each for f32 and f64).
    pub threads: Vec<usize>,
    /// Repetitions per configuration (the median is reported).
    pub reps: usize,
    /// Target wall time of one repetition, seconds.
    pub rep_seconds: f64,
    /// Store kinds to compare; empty: the backend's choice.
    pub stores: Vec<Stores>,
    /// Peer figures to put against the roof: (name, precision, threads, MLUPs).
    pub peers: Vec<(String, String, usize, f64)>,
    /// Step each precision from rest until its populations hold no subnormal value
    /// before timing (see [`Warmup`]).
    pub warmup: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            threads: vec![1, 2],
            reps: 7,
            rep_seconds: 0.3,
            stores: Vec::new(),
            peers: Vec::new(),
            warmup: true,
        }
    }
}

/// How the bulk keeps the populations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Stores {
    /// One buffer, stepped in place (`backend::cpu::inplace`).
    InPlace,
    /// Two buffers, plain stores.
    Plain,
    /// Two buffers, streaming (non-temporal) stores.
    Streaming,
}

impl Stores {
    fn label(self) -> &'static str {
        match self {
            Stores::InPlace => "in place",
            Stores::Plain => "plain",
            Stores::Streaming => "streaming",
        }
    }
}

/// One configuration's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchRow {
    /// "f32" or "f64".
    pub precision: String,
    /// Threads.
    pub threads: usize,
    /// How the bulk kept the populations.
    pub stores: Stores,
    /// Median over repetitions, million fluid-node updates per second.
    pub mlups: f64,
    /// Slowest and fastest repetition.
    pub mlups_min: f64,
    /// Fastest repetition.
    pub mlups_max: f64,
    /// Steps per repetition.
    pub steps: u64,
    /// Median as a fraction of the copy roof of its precision.
    pub of_roof: f64,
}

/// A peer's figure, as a fraction of this run's roof.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PeerRow {
    /// Peer name as given.
    pub name: String,
    /// "f32" or "f64".
    pub precision: String,
    /// Threads.
    pub threads: usize,
    /// Its MLUPs.
    pub mlups: f64,
    /// Of the roof of that precision.
    pub of_roof: f64,
}

/// A benchmark run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Lattice size.
    pub nx: usize,
    /// Lattice size.
    pub ny: usize,
    /// Fluid nodes (what MLUPs counts).
    pub fluid_nodes: usize,
    /// Instruction set of the bulk kernel.
    pub isa: String,
    /// Memory copy bandwidth (read + write bytes per second), GB/s, with the largest
    /// thread count, on buffers of the f32 lattice's two-buffer size; median of copies
    /// interleaved with the repetitions.
    pub copy_gbs: f64,
    /// Thread count of the copy measurement.
    pub copy_threads: usize,
    /// Copy bandwidth on large (512 MiB in all) buffers, GB/s.
    pub copy_gbs_large: f64,
    /// MLUPs roof in f32: the best way of [`Roof`] on the f32 lattice's working set,
    /// over 72 bytes.
    pub roof_f32: f64,
    /// MLUPs roof in f64: the same on the f64 working set, over 144 bytes.
    pub roof_f64: f64,
    /// The ways of moving the bytes, per precision (f32, f64), GB/s (largest samples).
    pub roofs: Vec<Roof>,
    /// Peer MLUPs given on the command line (precision, threads, MLUPs, fraction of
    /// the roof), for side-by-side runs.
    pub peers: Vec<PeerRow>,
    /// The warm-up of each precision.
    pub warmups: Vec<Warmup>,
    /// Results.
    pub rows: Vec<BenchRow>,
}

/// The warm-up of one precision before timing. Started from rest, the populations
/// ahead of the first disturbance pass through subnormal values (f32: about the
/// first nx + ny steps), and each operation on one costs ~100 cycles on x86: a short
/// benchmark would time that phase, not the kernel. One backend is stepped until no
/// population is subnormal and its state is loaded into every configuration of the
/// precision. (The bulk does not flush subnormals to zero: that would change the
/// results' bits.)
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warmup {
    /// "f32" or "f64".
    pub precision: String,
    /// Steps taken.
    pub steps: u64,
    /// Subnormal populations left (0 unless the step cap was reached).
    pub subnormals_left: usize,
    /// Seconds it took.
    pub seconds: f64,
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "CPU benchmark: {} x {} ({} fluid nodes), kernel {}",
            self.nx, self.ny, self.fluid_nodes, self.isa
        )?;
        for r in &self.roofs {
            let ways: Vec<String> = WAYS
                .iter()
                .zip(&r.ways_gbs)
                .map(|(w, g)| format!("{w} {g:.1}"))
                .collect();
            writeln!(
                f,
                "roof {} ({} threads, {:.0} MB; vector ways {}), GB/s: {}; best {} {:.1} GB/s = {:.0} MLUPs",
                r.precision,
                self.copy_threads,
                r.bytes as f64 / 1e6,
                r.vector_isa,
                ways.join(", "),
                r.best,
                r.best_gbs,
                if r.precision == "f32" { self.roof_f32 } else { self.roof_f64 }
            )?;
        }
        writeln!(
            f,
            "plain copy at 512 MiB: {:.1} GB/s (beyond the last-level cache where it is smaller)",
            self.copy_gbs_large
        )?;
        for w in &self.warmups {
            writeln!(
                f,
                "warm-up {}: {} steps from rest in {:.1} s, {} subnormal populations left",
                w.precision, w.steps, w.seconds, w.subnormals_left
            )?;
        }
        writeln!(
            f,
            "{:>9} {:>7} {:>9} {:>10} {:>10} {:>10} {:>8}",
            "precision", "threads", "stores", "MLUPs", "min", "max", "of roof"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:>9} {:>7} {:>9} {:>10.1} {:>10.1} {:>10.1} {:>7.0}%",
                r.precision,
                r.threads,
                r.stores.label(),
                r.mlups,
                r.mlups_min,
                r.mlups_max,
                100.0 * r.of_roof
            )?;
        }
        for p in &self.peers {
            writeln!(
                f,
                "{:>9} {:>7} {:>9} {:>10.1} {:>10} {:>10} {:>7.0}%   (peer: {})",
                p.precision,
                p.threads,
                "-",
                p.mlups,
                "",
                "",
                100.0 * p.of_roof,
                p.name
            )?;
        }
        let roof = |p: &str| {
            if p == "f64" {
                self.roof_f64
            } else {
                self.roof_f32
            }
        };
        let over = self.rows.iter().any(|r| r.mlups_max > roof(&r.precision))
            || self.peers.iter().any(|p| p.of_roof > 1.0);
        if over {
            writeln!(
                f,
                "ABOVE THE ROOF: a kernel repetition or a peer moved the bytes faster than every \
                 way the roof measured, so this roof is not one (a faster way was missed, or the \
                 machine changed between the roof's samples and that run)"
            )?;
        }
        Ok(())
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One configuration under test.
struct Config {
    b: Box<dyn Backend>,
    precision: &'static str,
    threads: usize,
    stores: Stores,
    steps: u64,
    mlups: Vec<f64>,
}

fn config<R: capflow::backend::cpu::CpuReal>(
    d: &Domain,
    threads: usize,
    stores: Option<Stores>,
    state: Option<&capflow::backend::State>,
) -> Config {
    let layout = || Layout::from_env(d);
    let mut b = match stores {
        None => CpuBackend::<R>::new(d, threads),
        Some(Stores::InPlace) => {
            CpuBackend::<R>::with_storage(d, threads, layout(), Storage::InPlace)
        }
        Some(k) => {
            let mut b = CpuBackend::<R>::with_storage(d, threads, layout(), Storage::TwoBuffers);
            b.set_nontemporal(k == Stores::Streaming);
            b
        }
    };
    if let Some(s) = state {
        b.load_state(s);
    }
    Config {
        precision: R::NAME,
        threads: b.host().pool.threads(),
        stores: if b.storage() == Storage::InPlace {
            Stores::InPlace
        } else if b.nontemporal() {
            Stores::Streaming
        } else {
            Stores::Plain
        },
        b: Box::new(b),
        steps: 0,
        mlups: Vec::new(),
    }
}

/// Step `d` from rest on `threads` threads for at least `nx + ny` steps and until no
/// population is subnormal (at most `4 (nx + ny)` steps, checked every 100): the state
/// to time from ([`Warmup`]).
fn warm_up<R: capflow::backend::cpu::CpuReal>(
    d: &Domain,
    threads: usize,
) -> (capflow::backend::State, Warmup) {
    let mut b = CpuBackend::<R>::new(d, threads);
    let tiny = if R::NAME == "f32" {
        f32::MIN_POSITIVE as f64
    } else {
        f64::MIN_POSITIVE
    };
    let count = |b: &CpuBackend<R>| {
        b.populations()
            .iter()
            .filter(|v| {
                let x = v.to_f64().abs();
                x != 0.0 && x < tiny
            })
            .count()
    };
    let cap = 4 * (d.nx + d.ny) as u64;
    let t = Instant::now();
    let mut steps = 0;
    let mut left = 0;
    // from rest nothing is subnormal until the first disturbance has spread, and the
    // last ones go once it has crossed the lattice: nx + ny steps at least
    let min = (d.nx + d.ny) as u64;
    while steps < cap && (steps < min || left > 0) {
        b.step(100);
        steps += 100;
        left = count(&b);
    }
    let w = Warmup {
        precision: R::NAME.into(),
        steps,
        subnormals_left: left,
        seconds: t.elapsed().as_secs_f64(),
    };
    (b.save_state(), w)
}

/// Copy bandwidth in GB/s (bytes read + written) of `threads` threads each copying
/// its own buffer of `bytes_per_thread` bytes, repeated to about 20 ms per sample;
/// median of `reps` samples. Threads are started once and meet at a barrier before
/// and after each sample.
pub fn copy_bandwidth(threads: usize, bytes_per_thread: usize, reps: usize) -> f64 {
    let n = (bytes_per_thread / 8).max(1);
    let iters = ((20usize << 20) / (n * 8 * threads)).clamp(1, 10_000);
    let reps = reps.max(1);
    let start = std::sync::Barrier::new(threads + 1);
    let stop = std::sync::Barrier::new(threads + 1);
    let mut v = Vec::with_capacity(reps);
    std::thread::scope(|s| {
        for t in 0..threads {
            let (start, stop) = (&start, &stop);
            s.spawn(move || {
                let a: Vec<u64> = (0..n as u64).map(|i| i ^ t as u64).collect();
                let mut b = vec![0u64; n];
                b.copy_from_slice(&a); // first touch
                for _ in 0..reps {
                    start.wait();
                    for _ in 0..iters {
                        b.copy_from_slice(&a);
                        std::hint::black_box(&mut b);
                    }
                    stop.wait();
                }
            });
        }
        for _ in 0..reps {
            start.wait();
            let t = Instant::now();
            stop.wait();
            v.push((2 * threads * n * 8 * iters) as f64 / t.elapsed().as_secs_f64() / 1e9);
        }
    });
    median(&mut v)
}

/// Measure MLUPs of `domain` for f32 and f64 at each thread count of `opts`, and the
/// copy roof in the same run. Repetitions of all configurations are interleaved, so
/// that load from elsewhere on the machine hits them alike.
pub fn bench(domain: &Domain, opts: &BenchOptions) -> BenchReport {
    let tmax = opts.threads.iter().cloned().max().unwrap_or(1).max(1);
    let lattice_bytes = 2 * 9 * 4 * domain.nx * domain.ny;
    let sizes = [lattice_bytes, 2 * lattice_bytes];
    let elems = [4, 8];
    let mut ways: [Vec<Vec<f64>>; 2] = Default::default();
    for ((w, b), e) in ways.iter_mut().zip(sizes).zip(elems) {
        w.push(ways_bandwidth(tmax, b / tmax, e, domain.nx, 3));
    }
    let mut copy = vec![copy_bandwidth(tmax, lattice_bytes / (2 * tmax), 5)];
    let copy_gbs_large = copy_bandwidth(tmax, (256 << 20) / tmax, 5);
    let fluid = domain.fluid_nodes() as f64;
    let stores: Vec<Option<Stores>> = if opts.stores.is_empty() {
        vec![None]
    } else {
        opts.stores.iter().map(|b| Some(*b)).collect()
    };
    let mut warmups = Vec::new();
    let (s32, s64) = if opts.warmup {
        let (a, wa) = warm_up::<f32>(domain, tmax);
        let (b, wb) = warm_up::<f64>(domain, tmax);
        warmups = vec![wa, wb];
        (Some(a), Some(b))
    } else {
        (None, None)
    };
    let mut cfgs = Vec::new();
    for &t in &opts.threads {
        for &nt in &stores {
            cfgs.push(config::<f32>(domain, t, nt, s32.as_ref()));
            cfgs.push(config::<f64>(domain, t, nt, s64.as_ref()));
        }
    }
    for c in cfgs.iter_mut() {
        // warm up, then size a repetition to about rep_seconds
        c.b.step(3);
        let t = Instant::now();
        c.b.step(5);
        let per = t.elapsed().as_secs_f64() / 5.0;
        c.steps = ((opts.rep_seconds / per.max(1e-9)) as u64).clamp(3, 1_000_000);
    }
    for _ in 0..opts.reps.max(1) {
        for c in cfgs.iter_mut() {
            let t = Instant::now();
            c.b.step(c.steps);
            c.mlups
                .push(fluid * c.steps as f64 / t.elapsed().as_secs_f64() / 1e6);
        }
        copy.push(copy_bandwidth(tmax, lattice_bytes / (2 * tmax), 1));
        for ((w, b), e) in ways.iter_mut().zip(sizes).zip(elems) {
            w.push(ways_bandwidth(tmax, b / tmax, e, domain.nx, 1));
        }
    }
    let copy_gbs = median(&mut copy);
    let roofs = vec![
        roof::roof_of("f32", sizes[0], &ways[0]),
        roof::roof_of("f64", sizes[1], &ways[1]),
    ];
    let (roof_f32, roof_f64) = (
        roofs[0].best_gbs * 1e3 / 72.0,
        roofs[1].best_gbs * 1e3 / 144.0,
    );
    let rows = cfgs
        .into_iter()
        .map(|mut c| {
            let lo = c.mlups.iter().cloned().fold(f64::MAX, f64::min);
            let hi = c.mlups.iter().cloned().fold(0.0, f64::max);
            let m = median(&mut c.mlups);
            let roof = if c.precision == "f32" {
                roof_f32
            } else {
                roof_f64
            };
            BenchRow {
                precision: c.precision.into(),
                threads: c.threads,
                stores: c.stores,
                mlups: m,
                mlups_min: lo,
                mlups_max: hi,
                steps: c.steps,
                of_roof: m / roof,
            }
        })
        .collect();
    let peers = opts
        .peers
        .iter()
        .map(|(name, p, t, m)| PeerRow {
            name: name.clone(),
            precision: p.clone(),
            threads: *t,
            mlups: *m,
            of_roof: m / if p == "f64" { roof_f64 } else { roof_f32 },
        })
        .collect();
    BenchReport {
        nx: domain.nx,
        ny: domain.ny,
        fluid_nodes: domain.fluid_nodes(),
        isa: format!("{:?}", Isa::detect()),
        copy_gbs,
        copy_threads: tmax,
        copy_gbs_large,
        roof_f32,
        roof_f64,
        roofs,
        peers,
        warmups,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CPU benchmark on [`Domain::channel`], ignored by default (timings need a
    /// quiet machine): `cargo test --release --bin capflow cpu_mlups -- --ignored
    /// --nocapture`. `CAPFLOW_BENCH_SIZE=NXxNY` changes the lattice (default
    /// 1500x500); `CAPFLOW_BENCH_NT=1` compares the in-place step with two buffers,
    /// plain and streaming stores.
    #[test]
    #[ignore]
    fn cpu_mlups() {
        let (nx, ny) = std::env::var("CAPFLOW_BENCH_SIZE")
            .ok()
            .and_then(|s| {
                let (a, b) = s.split_once('x')?;
                Some((a.parse().ok()?, b.parse().ok()?))
            })
            .unwrap_or((1500, 500));
        let mut o = BenchOptions::default();
        if std::env::var("CAPFLOW_BENCH_NT").is_ok() {
            o.stores = vec![Stores::InPlace, Stores::Plain, Stores::Streaming];
        }
        let r = bench(&Domain::channel(nx, ny), &o);
        println!("{r}");
        println!("{}", serde_json::to_string(&r).unwrap());
    }

    /// Copy bandwidth against buffer size (where the caches end): `cargo test
    /// --release --bin capflow copy_sizes -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn copy_sizes() {
        for mb in [1usize, 4, 16, 32, 64, 128, 256] {
            let one = copy_bandwidth(1, mb << 20, 5);
            let two = copy_bandwidth(2, mb << 20, 5);
            println!("{mb:>4} MiB per thread: 1 thread {one:.1} GB/s, 2 threads {two:.1} GB/s");
        }
    }
}
