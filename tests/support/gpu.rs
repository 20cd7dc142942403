//! The GPU tests' helpers: `capflow::backend::testing` (shared with the in-crate kernel
//! comparisons), with its random states drawn from `rand`'s `StdRng`.
#![allow(dead_code)]

// every binary compiles the shared helpers; those without GPU tests use none of these
#[allow(unused_imports)]
pub use capflow::backend::testing::*;
use rand::{Rng, SeedableRng};

/// Uniform draws from `[lo, hi)` of a `StdRng` seeded with `seed`.
pub fn uniform(seed: u64) -> impl FnMut(f64, f64) -> f64 {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    move |lo, hi| rng.gen_range(lo..hi)
}
