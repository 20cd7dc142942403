//! The CPU benchmark (DESIGN.md section 3), ignored by default because timings need a
//! quiet machine: `cargo test --release --test cpu_bench -- --ignored --nocapture`.
//! `CAPFLOW_BENCH_SIZE=NXxNY` changes the lattice (default 1500x500).

use capflow::backend::cpu::bench::{bench, channel_domain, BenchOptions};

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
    let r = bench(&channel_domain(nx, ny), &BenchOptions::default());
    println!("{r}");
    println!("{}", serde_json::to_string(&r).unwrap());
}
