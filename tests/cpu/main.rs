//! The CPU path: its kernels one step at a time, invariants, analytic and benchmark
//! flows, TRT, the expansion to steady state, timings of its parts (ignored). One
//! binary for the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod expansion;
mod flows;
mod invariants;
mod kernels;
mod poiseuille;
mod timings;
mod trt;
