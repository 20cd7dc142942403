//! Hard cases at reduced size through the coupled step, on the CPU path and its GPU
//! subset. The longer versions are `#[ignore]`d: `cargo test --release --test
//! hard_cases -- --ignored`. One binary for the concept: cargo builds and links each
//! test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod cpu;
mod gpu;
