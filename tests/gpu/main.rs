//! The GPU path (lavapipe in CI; skipped with a reason where no adapter exists, failed
//! instead under CI): adapter selection, the WGSL cell operators, whole runs, the
//! driver and the health check against the CPU path, the no-force pipelines. One binary
//! for the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod adapters;
mod cells;
mod driver;
mod health;
mod health_reduction;
mod no_force;
mod scenes;
