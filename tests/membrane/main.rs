//! Capsules: mechanics without fluid, the transfer stencils, the fluid's load, the
//! coupled step on both backends, capsules in the fluid and the paper's scenes. One
//! binary for the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod coupled_step;
mod fluid;
mod gauge;
mod ib;
mod mechanics;
mod paper_capsules;
mod traction;
