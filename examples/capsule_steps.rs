//! Step the `capflow bench` capsule-overhead set-up (the paper's l/d = 5 expansion at
//! l = 500, CPU f32, r/d = 0.5 capsules, dynamic coupling, MLS) for instruction
//! counts: `valgrind --tool=callgrind --collect-atstart=no
//! --toggle-collect='capsule_steps::measured' target/release/examples/capsule_steps
//! CAPSULES STEPS [THREADS] [L] [WARMUP]` (CAPSULES 0: fluid only, one `step(STEPS)`
//! call; WARMUP fluid steps first, default 20). Without valgrind it prints the wall
//! time per step and the side job's time per step (`CapsuleSystem::side_job_time`).

use capflow::backend::{create, Backend, BackendKind, Precision};
use capflow::membrane::CapsuleSystem;
use capflow::scene::{self, CapsuleSpec, Capsules, Overrides};
use std::time::Instant;

#[inline(never)]
fn measured(sys: Option<&mut CapsuleSystem>, b: &mut dyn Backend, steps: u64) {
    match sys {
        None => b.step(steps),
        Some(s) => {
            for _ in 0..steps {
                s.step(b).expect("coupled step");
            }
        }
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let count: usize = a.get(1).map_or(1, |s| s.parse().unwrap());
    let steps: u64 = a.get(2).map_or(20, |s| s.parse().unwrap());
    let threads: usize = a.get(3).map_or(2, |s| s.parse().unwrap());
    let l: usize = a.get(4).map_or(500, |s| s.parse().unwrap());
    let warmup: u64 = a.get(5).map_or(20, |s| s.parse().unwrap());
    let ov = Overrides {
        l: Some(l),
        until: Some(0.0),
        ..Overrides::default()
    };
    let src = std::path::Path::new("<built-in default scene>");
    let mut sc = scene::parse(scene::DEFAULT_SCENE, src).unwrap();
    if count > 0 {
        sc.capsules = Some(Capsules::new(
            1e-3,
            vec![CapsuleSpec {
                r_over_d: 0.5,
                center: [1.0, 0.0],
                count,
                spacing: 1.0,
            }],
        ));
    }
    let res = scene::resolve(sc, src, &ov).unwrap();
    let mut sys = res.capsules.as_ref().map(|c| c.system());
    let (mut b, _) = create(BackendKind::Cpu, Precision::F32, &res.domain, threads).unwrap();
    // warm up as the bench does (and a few coupled steps: the prefetch is in place)
    b.step(warmup);
    if let Some(s) = sys.as_mut() {
        for _ in 0..3 {
            s.step(b.as_mut()).unwrap();
        }
    }
    let side_time = |s: Option<&capflow::membrane::CapsuleSystem>| {
        s.and_then(|s| s.side_job_time()).unwrap_or_default()
    };
    let s0 = side_time(sys.as_ref());
    let t = Instant::now();
    measured(sys.as_mut(), b.as_mut(), steps);
    let ms = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
    let side = (side_time(sys.as_ref()) - s0).as_secs_f64() * 1e3 / steps as f64;
    println!(
        "{} x {}, {count} capsules, {steps} steps, {threads} threads: {ms:.3} ms/step, side job {side:.3} ms/step",
        res.domain.nx, res.domain.ny
    );
}
