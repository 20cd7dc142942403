//! The GPU benchmark as a test target (scripts/gpu-check.sh runs it with --ignored):
//! `cargo test --release --test gpu_bench -- --ignored --nocapture`. A quick smoke
//! version runs by default on a small lattice.

#[path = "support/gpu.rs"]
mod support;

use capflow::backend::gpu::bench::{run, BenchOptions};

#[test]
fn bench_smoke_small_lattice() {
    let Some(a) = support::adapter("bench_smoke") else {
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

/// The full benchmark (incl. 1500 x 500); prints the table and the JSON report.
#[test]
#[ignore]
fn bench_full() {
    let Some(a) = support::adapter("bench_full") else {
        return;
    };
    let r = run(&a, &BenchOptions::default()).unwrap();
    println!("{r}");
    if let Ok(p) = std::env::var("CAPFLOW_BENCH_JSON") {
        std::fs::write(&p, serde_json::to_string_pretty(&r).unwrap()).unwrap();
        println!("JSON report written to {p}");
    }
}
