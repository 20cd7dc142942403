//! Output files: atomic writes, VTK, CSV, JSON, PNG frames and plots. One binary for
//! the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod files;
mod frames;
