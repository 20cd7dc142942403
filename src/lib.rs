//! capflow: deformable capsules carried by a 2D channel flow into a reservoir.
//!
//! A D2Q9 lattice Boltzmann fluid (BGK, Guo forcing) coupled through an immersed
//! boundary to mass-spring membranes, on wgpu compute shaders or a multithreaded CPU
//! path with the same physics. See docs/PHYSICS.md, docs/ARCHITECTURE.md and README.md.
//!
//! Layout: [`lattice`] (tables, per-cell operators, units), [`domain`] (the resolved
//! problem), [`scene`] (TOML scenes), [`backend`] (cpu, gpu), [`membrane`] and [`ib`]
//! (capsules), [`run`] (the driver), [`output`] (PNG, VTK, CSV, JSON), [`converge`]
//! (accuracy against cost), [`stability`], [`study`]. The command line and the
//! benchmark of `capflow bench` are the binary's (src/main.rs, src/cli).

#[cfg(test)]
mod test_rng;

pub mod backend;
pub mod converge;
pub mod domain;
pub mod ib;
pub mod lattice;
pub mod membrane;
pub mod output;
pub mod run;
pub mod scene;
pub mod stability;
pub mod study;
