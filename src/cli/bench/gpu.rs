//! `capflow bench --backend gpu`: MLUPs per lattice size (the paper's 1500 x 500
//! included), time per pass (GPU timestamp queries where the adapter has them, wall
//! clock per dispatch otherwise), the per-step small upload + readback capsules need,
//! bytes moved per node update and the ratio to a device-to-device copy roof measured
//! in the same run. [`run`] returns a serde-serialisable [`GpuBenchReport`] whose
//! `Display` is the table the CLI prints.

use capflow::backend::gpu::{
    select, AdapterSummary, Choice, GpuBackend, GpuError, GpuOptions, Kernel, QueueStats,
    STEPS_PER_SUBMIT,
};
use capflow::backend::{Backend, BackendKind};
use capflow::domain::Domain;
use capflow::ib::Stencils;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Lattice sizes (nx, ny).
    pub sizes: Vec<(usize, usize)>,
    /// Wall-clock target per measurement, seconds.
    pub target_s: f64,
    /// Marker points of the coupling round trip (3 capsules of 100 vertices: 300).
    pub markers: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            sizes: vec![(300, 100), (750, 250), (1500, 500)],
            target_s: 1.0,
            markers: 300,
        }
    }
}

/// Time of one pass.
#[derive(Debug, Clone, Serialize)]
pub struct PassTime {
    /// Kernel name.
    pub kernel: String,
    /// Threads dispatched.
    pub threads: u32,
    /// Microseconds per pass.
    pub us: f64,
    /// "timestamp" (GPU timestamp queries) or "wall" (wall clock over a batch).
    pub method: String,
}

/// One lattice size.
#[derive(Debug, Clone, Serialize)]
pub struct SizeResult {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Steps timed.
    pub steps: u64,
    /// Microseconds per fluid-only step (batched submits, no readback).
    pub step_us: f64,
    /// Million lattice updates per second (all nodes).
    pub mlups: f64,
    /// Bytes moved per step / step time, GB/s.
    pub effective_gbps: f64,
    /// Device-to-device copy of a population buffer, GB/s (read + write counted).
    pub copy_roof_gbps: f64,
    /// effective / roof.
    pub roof_fraction: f64,
    /// Microseconds per step with the one-dispatch step (`GpuOptions::fused_step`).
    pub fused_step_us: f64,
    /// MLUPs of the one-dispatch step.
    pub fused_mlups: f64,
    /// Per-pass times.
    pub passes: Vec<PassTime>,
    /// Queue submissions per fluid-only step (`step(n)` batches
    /// `STEPS_PER_SUBMIT` steps per submission).
    pub submits_per_step: f64,
    /// Host waits per fluid-only step (bounding the work in flight).
    pub waits_per_step: f64,
    /// The stability check (`Backend::health`, a reduction): microseconds and bytes
    /// read back.
    pub health_us: f64,
    /// Bytes the check reads back.
    pub health_bytes_down: u64,
    /// The full-field readback (`fields()`) it replaces: microseconds and bytes.
    pub fields_us: f64,
    /// Bytes `fields()` reads back.
    pub fields_bytes_down: u64,
}

/// The coupling round trip capsules need each step.
#[derive(Debug, Clone, Serialize)]
pub struct RoundTrip {
    /// Lattice it was measured on.
    pub nx: usize,
    /// Lattice it was measured on.
    pub ny: usize,
    /// Marker points.
    pub points: usize,
    /// Bytes uploaded per step (packed stencils, inverse map and forces).
    pub upload_bytes: usize,
    /// Bytes read back per step (interpolated probes).
    pub readback_bytes: usize,
    /// Microseconds of the upload + spread + interpolate + readback alone (no step).
    pub round_trip_us: f64,
    /// Microseconds of a fluid-only step (batched).
    pub fluid_step_us: f64,
    /// Microseconds of a step with the upload, spread, interpolation and readback.
    pub coupled_step_us: f64,
    /// coupled / fluid.
    pub ratio: f64,
    /// Hiding the round trip by several fluid steps per coupling: (fluid steps per
    /// round trip, microseconds per fluid step).
    pub amortized: Vec<(u64, f64)>,
    /// Queue use per coupled step through `GpuBackend::coupled_step` (one submission,
    /// as the capsule coupling's steps): submissions, waits, bytes up and down.
    pub coupled_queue: QueueStats,
    /// The same through the three separate calls (set_marker_forces, step,
    /// interpolate), for comparison.
    pub separate_queue: QueueStats,
}

/// Everything `capflow bench --backend gpu` reports.
#[derive(Debug, Clone, Serialize)]
pub struct GpuBenchReport {
    /// The adapter measured.
    pub adapter: AdapterSummary,
    /// Whether per-pass times come from GPU timestamps.
    pub timestamps: bool,
    /// Explanation when they do not.
    pub timestamp_note: String,
    /// Bytes moved per bulk node update: 9 f32 read + 9 written + the u32 node flag.
    pub bytes_per_node_update: f64,
    /// The same with the marker force field active (+ 2 f32 read).
    pub bytes_per_node_update_with_force: f64,
    /// Per lattice size.
    pub sizes: Vec<SizeResult>,
    /// The coupling round trip on the largest size.
    pub round_trip: Option<RoundTrip>,
}

/// Bytes per bulk node update.
pub const BYTES_PER_NODE: f64 = (9 * 4 * 2 + 4) as f64;

/// A paper-like expansion (l/d = 2.5, L_c = 5 d capped at a third of the length) of
/// the given size: velocity inlet, convective outlet, walls.
fn bench_domain(nx: usize, ny: usize) -> Domain {
    let d = ((ny as f64 / 2.5).round() as usize).max(2);
    Domain::expansion(nx, ny, d, (5 * d).min(nx / 3), 0.01, 1.0)
}

/// Steps timed, seconds per step, and the queue use of those steps.
fn time_steps(b: &mut GpuBackend, target_s: f64) -> (u64, f64, QueueStats) {
    b.step(4);
    b.wait();
    let t = Instant::now();
    b.step(STEPS_PER_SUBMIT);
    b.wait();
    let one = t.elapsed().as_secs_f64() / STEPS_PER_SUBMIT as f64;
    let steps = ((target_s / one.max(1e-7)) as u64).clamp(STEPS_PER_SUBMIT, 200_000);
    let s0 = b.queue_stats();
    let t = Instant::now();
    b.step(steps);
    let q = b.queue_stats().since(&s0);
    b.wait();
    (steps, t.elapsed().as_secs_f64() / steps as f64, q)
}

/// Microseconds and bytes read back of `f` on `b`, median of 5.
fn time_readback<T>(b: &mut GpuBackend, f: impl Fn(&mut GpuBackend) -> T) -> (f64, u64) {
    let mut v = Vec::new();
    let mut bytes = 0;
    for _ in 0..5 {
        b.wait();
        let s0 = b.queue_stats();
        let t = Instant::now();
        let _ = f(b);
        v.push(t.elapsed().as_secs_f64() * 1e6);
        bytes = b.queue_stats().since(&s0).bytes_down;
    }
    v.sort_by(f64::total_cmp);
    (v[2], bytes)
}

fn copy_roof(b: &GpuBackend, target_s: f64) -> f64 {
    b.time_population_copies(2);
    let one = b.time_population_copies(4) / 4.0;
    let k = ((target_s / one.max(1e-7)) as u32).clamp(4, 2000);
    // leaves the populations as they were (even number of copies of identical data is
    // not guaranteed, but the bench state is disposable)
    let t = b.time_population_copies(k);
    2.0 * b.population_bytes() as f64 * k as f64 / t / 1e9
}

/// Per-pass wall time: `k` dispatches of one kernel in one pass, submitted and waited.
fn pass_wall(b: &mut GpuBackend, kernel: Kernel, count: u32, target_s: f64) -> f64 {
    b.time_dispatches(kernel, count, 1);
    let one = b.time_dispatches(kernel, count, 4) / 4.0;
    let k = ((target_s / one.max(1e-7)) as u32).clamp(4, 64);
    b.time_dispatches(kernel, count, k) / k as f64 * 1e6
}

/// Peskin 4-point stencils over each point's whole 4 x 4 support from floor - 1, in
/// row-major order, zero weights kept and nodes outside the lattice skipped (solids
/// included, no renormalisation: the marker work the benchmark times, not a run's
/// stencils, which `capflow::ib::build_stencils` builds).
fn peskin4_supports(nx: usize, ny: usize, points: &[[f64; 2]]) -> Stencils {
    let phi = capflow::ib::delta::peskin4;
    let mut s = Stencils {
        start: vec![0],
        ..Default::default()
    };
    for x in points {
        let lo = [x[0].floor() as i64 - 1, x[1].floor() as i64 - 1];
        for dy in 0..4 {
            for dx in 0..4 {
                let (cx, cy) = (lo[0] + dx, lo[1] + dy);
                if cx >= 0 && cy >= 0 && cx < nx as i64 && cy < ny as i64 {
                    s.node.push((cy as usize * nx + cx as usize) as u32);
                    s.weight.push(phi(cx as f64 - x[0]) * phi(cy as f64 - x[1]));
                }
            }
        }
        s.start.push(s.node.len() as u32);
    }
    s
}

fn ring_markers(d: &Domain, m: usize) -> (Stencils, Vec<[f64; 2]>) {
    // three capsules of m/3 vertices in the reservoir
    let per = (m / 3).max(1);
    let mut pts = Vec::new();
    for c in 0..3 {
        let (cx, cy, r) = (
            d.nx as f64 * (0.45 + 0.15 * c as f64),
            d.ny as f64 * 0.5 + 0.25,
            (d.ny as f64 * 0.08).max(3.0),
        );
        for k in 0..per {
            let a = 2.0 * std::f64::consts::PI * k as f64 / per as f64;
            pts.push([cx + r * a.cos(), cy + r * a.sin()]);
        }
    }
    let st = peskin4_supports(d.nx, d.ny, &pts);
    let f = pts
        .iter()
        .map(|p| [1e-6 * p[1].sin(), 1e-6 * p[0].cos()])
        .collect();
    (st, f)
}

/// Run the benchmark on an adapter.
pub fn run(adapter: &wgpu::Adapter, opts: &BenchOptions) -> Result<GpuBenchReport, GpuError> {
    let summary = AdapterSummary::of(adapter);
    let timestamps = summary.timestamp_query;
    let timestamp_note = if timestamps {
        "per-pass times from GPU timestamp queries".to_string()
    } else {
        format!(
            "{} has no TIMESTAMP_QUERY feature: per-pass times are wall clock over a batch of dispatches (they include submit and wait overhead)",
            summary.name
        )
    };
    let mut sizes = Vec::new();
    let mut round_trip = None;
    for (k, &(nx, ny)) in opts.sizes.iter().enumerate() {
        let d = bench_domain(nx, ny);
        let mut b = GpuBackend::new(&d, adapter)?;
        let (steps, t_step, q) = time_steps(&mut b, opts.target_s);
        let t_fused = {
            let mut f = GpuBackend::with_options(
                &d,
                adapter,
                GpuOptions {
                    fused_step: true,
                    ..Default::default()
                },
            )?;
            time_steps(&mut f, opts.target_s).1
        };
        let (health_us, health_bytes_down) = time_readback(&mut b, |b| b.health(0.1, 0.3));
        let (fields_us, fields_bytes_down) = time_readback(&mut b, |b| b.fields());
        let nodes = (nx * ny) as f64;
        let roof = copy_roof(&b, opts.target_s / 4.0);
        let eff = BYTES_PER_NODE * nodes / t_step / 1e9;
        let (st, forces) = ring_markers(&d, opts.markers);
        let kernels = [
            (Kernel::StreamCollide, (nx * ny) as u32),
            (Kernel::Boundary, b.boundary_node_count()),
            (Kernel::Fields, (nx * ny) as u32),
        ];
        let mut passes: Vec<PassTime> = Vec::new();
        if timestamps {
            // prime the marker buffer so spread/interpolate have real work
            b.set_marker_forces(&st, &forces);
            let _ = b.interpolate(&st);
            let touched = b.spread_node_count();
            let mut ks = kernels.to_vec();
            ks.push((Kernel::Interpolate, st.len() as u32));
            // the first dispatch of a pipeline may include its compilation: warm up
            let _ = b.time_passes(&ks);
            let times = b.time_passes(&ks);
            for ((kk, c), us) in ks.iter().zip(times) {
                passes.push(PassTime {
                    kernel: kk.name().into(),
                    threads: *c,
                    us,
                    method: "timestamp".into(),
                });
            }
            // spread needs its own upload (interpolate replaced the marker buffer)
            b.set_marker_forces(&st, &forces);
            let _ = b.time_passes(&[(Kernel::Spread, touched)]);
            let t = b.time_passes(&[(Kernel::Spread, touched)]);
            passes.push(PassTime {
                kernel: "spread".into(),
                threads: touched,
                us: t[0],
                method: "timestamp".into(),
            });
        } else {
            for (kk, c) in kernels {
                let us = pass_wall(&mut b, kk, c, opts.target_s / 8.0);
                passes.push(PassTime {
                    kernel: kk.name().into(),
                    threads: c,
                    us,
                    method: "wall".into(),
                });
            }
        }
        sizes.push(SizeResult {
            nx,
            ny,
            steps,
            step_us: t_step * 1e6,
            mlups: nodes / t_step / 1e6,
            effective_gbps: eff,
            copy_roof_gbps: roof,
            roof_fraction: eff / roof,
            fused_step_us: t_fused * 1e6,
            fused_mlups: nodes / t_fused / 1e6,
            passes,
            submits_per_step: q.submits as f64 / steps as f64,
            waits_per_step: q.waits as f64 / steps as f64,
            health_us,
            health_bytes_down,
            fields_us,
            fields_bytes_down,
        });
        if k + 1 == opts.sizes.len() {
            // Coupling round trip on the largest lattice.
            let upload_bytes = b.marker_upload_bytes(&st, &forces);
            let readback_bytes = GpuBackend::probe_readback_bytes(st.len()) as usize;
            let _ = b.coupled_steps(&st, &forces, 1);
            let reps = ((opts.target_s / (t_step * 3.0).max(1e-4)) as u32).clamp(5, 2000);
            let t = Instant::now();
            for _ in 0..reps {
                let _ = b.coupled_steps(&st, &forces, 0);
            }
            let rt = t.elapsed().as_secs_f64() / reps as f64;
            let t = Instant::now();
            for _ in 0..reps {
                let _ = b.coupled_steps(&st, &forces, 1);
            }
            let cs = t.elapsed().as_secs_f64() / reps as f64;
            let mut amortized = Vec::new();
            for m in [4u64, 16] {
                let r2 = (reps / m as u32).max(2);
                let t = Instant::now();
                for _ in 0..r2 {
                    let _ = b.coupled_steps(&st, &forces, m);
                }
                amortized.push((m, t.elapsed().as_secs_f64() / (r2 as u64 * m) as f64 * 1e6));
            }
            let per = |q: QueueStats, n: u64| q.per(n);
            let s0 = b.queue_stats();
            for _ in 0..10 {
                let _ = b.coupled_step(&st, &forces, 1, &st);
            }
            let coupled_queue = per(b.queue_stats().since(&s0), 10);
            let s0 = b.queue_stats();
            for _ in 0..10 {
                b.set_marker_forces(&st, &forces);
                b.step(1);
                let _ = b.interpolate(&st);
            }
            let separate_queue = per(b.queue_stats().since(&s0), 10);
            round_trip = Some(RoundTrip {
                nx,
                ny,
                points: st.len(),
                upload_bytes,
                readback_bytes,
                round_trip_us: rt * 1e6,
                fluid_step_us: t_step * 1e6,
                coupled_step_us: cs * 1e6,
                ratio: cs / t_step,
                amortized,
                coupled_queue,
                separate_queue,
            });
        }
    }
    Ok(GpuBenchReport {
        adapter: summary,
        timestamps,
        timestamp_note,
        bytes_per_node_update: BYTES_PER_NODE,
        bytes_per_node_update_with_force: BYTES_PER_NODE + 8.0,
        sizes,
        round_trip,
    })
}

/// `capflow bench --backend gpu`: select the adapter as `--backend gpu` does and run.
pub fn run_selected(opts: &BenchOptions) -> Result<GpuBenchReport, GpuError> {
    let sel = select(BackendKind::Gpu)?;
    match sel.choice {
        Choice::Gpu(a) => run(&a, opts),
        Choice::Cpu => Err(GpuError::NoAdapter { found: vec![] }),
    }
}

impl std::fmt::Display for GpuBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "GPU benchmark on {} [{} / {}]",
            self.adapter.name, self.adapter.backend, self.adapter.device_type
        )?;
        writeln!(
            f,
            "bytes per node update: {} (bulk: 9 f32 read + 9 written + u32 flag), {} with the marker force field",
            self.bytes_per_node_update, self.bytes_per_node_update_with_force
        )?;
        writeln!(
            f,
            "{:>11} {:>8} {:>11} {:>9} {:>10} {:>10} {:>7} {:>13} {:>11}",
            "lattice",
            "steps",
            "us/step",
            "MLUPs",
            "GB/s",
            "copy GB/s",
            "roof %",
            "fused us/step",
            "fused MLUPs"
        )?;
        for s in &self.sizes {
            writeln!(
                f,
                "{:>11} {:>8} {:>11.1} {:>9.1} {:>10.2} {:>10.2} {:>6.1}% {:>13.1} {:>11.1}",
                format!("{}x{}", s.nx, s.ny),
                s.steps,
                s.step_us,
                s.mlups,
                s.effective_gbps,
                s.copy_roof_gbps,
                100.0 * s.roof_fraction,
                s.fused_step_us,
                s.fused_mlups
            )?;
        }
        for s in &self.sizes {
            writeln!(
                f,
                "  {}x{}: {:.3} submissions and {:.3} waits per fluid-only step; health check {:.1} us, {} B read back (fields: {:.1} us, {} B)",
                s.nx,
                s.ny,
                s.submits_per_step,
                s.waits_per_step,
                s.health_us,
                s.health_bytes_down,
                s.fields_us,
                s.fields_bytes_down
            )?;
        }
        writeln!(f, "time per pass ({}):", self.timestamp_note)?;
        for s in &self.sizes {
            let p: Vec<String> = s
                .passes
                .iter()
                .map(|p| format!("{} {:.1} us ({} threads)", p.kernel, p.us, p.threads))
                .collect();
            writeln!(f, "  {}x{}: {}", s.nx, s.ny, p.join(", "))?;
        }
        if let Some(r) = &self.round_trip {
            writeln!(
                f,
                "coupling round trip on {}x{} ({} markers, {} B up, {} B down): alone {:.1} us; \
                 fluid step {:.1} us, step with upload + spread + interpolate + readback {:.1} us: {:.2}x",
                r.nx, r.ny, r.points, r.upload_bytes, r.readback_bytes, r.round_trip_us, r.fluid_step_us, r.coupled_step_us, r.ratio
            )?;
            let a: Vec<String> = r
                .amortized
                .iter()
                .map(|(m, us)| {
                    format!(
                        "{m} steps per round trip: {us:.1} us/step ({:.2}x)",
                        us / r.fluid_step_us
                    )
                })
                .collect();
            writeln!(
                f,
                "  hiding it by several fluid steps per coupling: {}",
                a.join(", ")
            )?;
            let q = |q: &QueueStats| {
                format!(
                    "{} submissions, {} waits, {} dispatches, {} B up, {} B down",
                    q.submits, q.waits, q.dispatches, q.bytes_up, q.bytes_down
                )
            };
            writeln!(
                f,
                "  per coupled step: coupled_step {}; separate calls {}",
                q(&r.coupled_queue),
                q(&r.separate_queue)
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use capflow::backend::testing::adapter;

    /// A quick run on a small lattice: every part measured, the readback of the
    /// round trip 24 bytes per marker, the report serialisable.
    #[test]
    fn bench_smoke_small_lattice() {
        let Some(a) = adapter("bench_smoke") else {
            return;
        };
        let r = run(
            &a,
            &BenchOptions {
                sizes: vec![(64, 32)],
                target_s: 0.05,
                markers: 30,
            },
        )
        .unwrap();
        eprintln!("{r}");
        let s = &r.sizes[0];
        assert!(s.mlups > 0.0 && s.copy_roof_gbps > 0.0);
        assert!(r.round_trip.as_ref().unwrap().readback_bytes == 24 * 30);
        serde_json::to_string(&r).unwrap();
    }

    /// The full benchmark (incl. 1500 x 500), ignored by default (timings need a quiet
    /// machine): `cargo test --release --bin capflow bench_full -- --ignored
    /// --nocapture`; prints the table, and writes the JSON report to
    /// `CAPFLOW_BENCH_JSON` where set.
    #[test]
    #[ignore]
    fn bench_full() {
        let Some(a) = adapter("bench_full") else {
            return;
        };
        let r = run(&a, &BenchOptions::default()).unwrap();
        println!("{r}");
        if let Ok(p) = std::env::var("CAPFLOW_BENCH_JSON") {
            std::fs::write(&p, serde_json::to_string_pretty(&r).unwrap()).unwrap();
            println!("JSON report written to {p}");
        }
    }
}
