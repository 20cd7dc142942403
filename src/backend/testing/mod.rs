//! What the integration tests in tests/ reach beyond the API: the CPU kernels one at a
//! time (the bulk, the boundary nodes, the per-cell collision, the spreading), a
//! whole reference step on one thread, and the helpers of the GPU tests (`gpu`,
//! shared with the in-crate kernel comparisons and the binary's bench tests). Hidden
//! from the docs and not part of the API: public only because the integration tests
//! and the binary are other crates; what only the in-crate tests use is `cfg(test)`.

mod gpu;

pub use gpu::*;

pub use crate::backend::cpu::boundary::boundary;
use crate::backend::cpu::boundary::boundary_trt;
pub use crate::backend::cpu::cell::{collide_cell, Collision, Trt};
pub use crate::backend::cpu::common::{Forcing, MODE_UNIFORM};
pub use crate::backend::cpu::spread::spread;
pub use crate::backend::cpu::stream::stream_node;
pub use crate::backend::cpu::stream_collide::stream_collide;
use crate::backend::cpu::stream_collide_trt::stream_collide_trt;
use crate::backend::cpu::CpuReal;
use crate::backend::plan::Plan;

/// One whole step on one thread, for comparisons with the GPU kernels: the bulk
/// ([`stream_collide`]) and the boundary nodes ([`boundary`])
/// of `plan`, reading `src` / `conv_src` and writing `dst` / `conv_dst` (layout
/// `g[i * plan.stride + n]`, `conv[3 k + j]`; `Plan::new` gives the canonical
/// `stride = nodes`). `force` is the optional per-node field `force[2 n + c]`.
/// Solid nodes of `dst` are not written.
pub fn reference_step<R: CpuReal>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    cp: &Collision<R>,
    force: Option<&[R]>,
) {
    stream_collide(plan, src, dst, cp, force);
    boundary(plan, src, dst, conv_src, conv_dst, cp, force);
}

/// [`reference_step`] with the TRT collision.
pub fn reference_step_trt<R: CpuReal>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    t: &Trt<R>,
    force: Option<&[R]>,
) {
    stream_collide_trt(plan, src, dst, t, force);
    boundary_trt(plan, src, dst, conv_src, conv_dst, t, force);
}
