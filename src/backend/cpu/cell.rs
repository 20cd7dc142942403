//! `cell`: the CPU side of `shaders/cell.wgsl`. The per-node operators every CPU
//! kernel runs are the lattice's ([`crate::lattice::cell`]: moments, velocity,
//! equilibrium, Guo source, stress, the collision constants, the BGK and TRT
//! collisions, each written once over scalars and SIMD lanes), so that the kernels and
//! the tests use one set; the lane types are this backend's `simd.rs`.

/// What the vector types of `simd.rs` implement.
#[cfg(target_arch = "x86_64")]
pub use crate::lattice::cell::Lane;
pub use crate::lattice::cell::{
    collide_bgk, collide_cell, collide_trt, moments, neq_stress_closed, unit_omega, velocity,
    Collision, Trt,
};
