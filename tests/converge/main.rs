//! The accuracy-against-cost sweeps (CPU, and GPU against CPU) and the stability map.
//! One binary for the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod gpu;
mod stability;
mod sweeps;
