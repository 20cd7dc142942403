//! Timings of the CPU backend's parts, ignored by default because timings need a quiet
//! machine: `cargo test --release --test cpu timings:: -- --ignored --nocapture`. The
//! benchmark itself is `capflow bench` (its own ignored tests: `cargo test --release
//! --bin capflow cpu_mlups -- --ignored --nocapture`).

use capflow::domain::Domain;

/// Cost per node of the bulk and the boundary pass, and the step overhead on a small
/// lattice: `cargo test --release --test cpu timings::small -- --ignored --nocapture`.
#[test]
#[ignore]
fn small_lattice_costs() {
    use capflow::backend::cpu::CpuBackend;
    use capflow::backend::plan::Plan;
    use capflow::backend::testing::{boundary, stream_collide, Collision};
    use capflow::backend::Backend;
    use std::time::Instant;
    let d = Domain::channel(300, 100);
    let plan = Plan::<f32>::new(&d);
    let cp = Collision::<f32>::new(d.tau, [0.0; 2]);
    let n = 9 * plan.nodes;
    let src = vec![0.001f32; n];
    let mut dst = vec![0f32; n];
    let (cs, mut cd) = (
        vec![0f32; 3 * plan.conv_nodes],
        vec![0f32; 3 * plan.conv_nodes],
    );
    let bulk: usize = plan.spans.iter().map(|s| s.len).sum();
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..200 {
            stream_collide(&plan, &src, &mut dst, &cp, None);
        }
        let tb = t.elapsed().as_secs_f64() / 200.0;
        let t = Instant::now();
        for _ in 0..200 {
            boundary(&plan, &src, &mut dst, &cs, &mut cd, &cp, None);
        }
        let tw = t.elapsed().as_secs_f64() / 200.0;
        println!(
            "bulk {} nodes {:.2} ns/node, boundary {} nodes {:.2} ns/node; boundary share {:.0}%",
            bulk,
            1e9 * tb / bulk as f64,
            plan.bnodes.len(),
            1e9 * tw / plan.bnodes.len() as f64,
            100.0 * tw / (tb + tw)
        );
    }
    for (threads, chunks) in [(1, 1), (2, 2), (2, 8), (2, 2), (2, 8)] {
        let mut b = CpuBackend::<f32>::new(&d, threads);
        b.set_chunks(chunks);
        b.step(100);
        for (calls, per) in [(1, 2000u64), (2000, 1)] {
            let t = Instant::now();
            for _ in 0..calls {
                b.step(per);
            }
            let dt = t.elapsed().as_secs_f64() / 2000.0;
            println!(
                "{threads} threads, {chunks} chunks, step({per}) x {calls}: {:.1} us/step, {:.0} MLUPs",
                1e6 * dt,
                3e4 / dt / 1e6
            );
        }
    }
}

/// Time of one `fields()` and one `step(1)` on the benchmark lattice.
#[test]
#[ignore]
fn fields_cost() {
    use capflow::backend::cpu::CpuBackend;
    use capflow::backend::Backend;
    use std::time::Instant;
    let d = Domain::channel(1500, 500);
    let mut b = CpuBackend::<f32>::new(&d, 2);
    b.step(2);
    let t = Instant::now();
    b.step(5);
    let ts = t.elapsed().as_secs_f64() / 5.0;
    let t = Instant::now();
    let f = b.fields();
    let tf = t.elapsed().as_secs_f64();
    println!(
        "step {:.2} ms, fields {:.2} ms ({} nodes)",
        1e3 * ts,
        1e3 * tf,
        f.ux.len()
    );
}

/// Whether the population buffers got transparent huge pages (Linux).
#[test]
#[ignore]
fn huge_pages_in_use() {
    use capflow::backend::cpu::CpuBackend;
    use capflow::backend::Backend;
    let mut b = CpuBackend::<f32>::new(&Domain::channel(1500, 500), 1);
    b.step(1);
    let s = std::fs::read_to_string("/proc/self/smaps_rollup").unwrap_or_default();
    for l in s
        .lines()
        .filter(|l| l.starts_with("AnonHugePages") || l.starts_with("Rss"))
    {
        println!("{l}");
    }
}
