//! `boundary`: every fluid node outside the bulk (KERNELS.md), the CPU side of
//! `shaders/boundary.wgsl`: stream the node with all rules ([`super::stream`], then
//! [`super::open_edges`]), then collide exactly as the bulk does, in batches through
//! the bulk's span loop.

use super::cell::{Collision, Trt};
use super::common::{Forcing, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use super::open_edges::conv_update;
use super::plan::{BNode, Plan};
use super::stream::{stream_node_from, Buffer, Source};
use super::stream_collide::span_body;
use super::stream_collide_trt::span_body_trt;
use crate::lattice::{Real, Q};

/// Stream, collide and write one range of boundary nodes.
///
/// # Safety
/// `dst` must hold `Q * stride` elements and `conv_dst` the conv_prev length; no
/// reference may alias the elements written (the nodes of `bnodes`, their conv slots).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn boundary_raw<R: Real>(
    bnodes: &[BNode<R>],
    src: &[R],
    dst: *mut R,
    stride: usize,
    conv_src: &[R],
    conv_dst: *mut R,
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    forcing: &Forcing<R>,
) {
    let from = Buffer { src, stride };
    boundary_batches(
        bnodes.len(),
        |k| (&bnodes[k], from),
        |k, i| dst.add(i * stride + bnodes[k].node),
        conv_src,
        conv_dst,
        cp,
        trt,
        forcing,
    )
}

/// Nodes `0..count` (node `k` and its source: `node(k)`), streamed, collided in
/// batches through the bulk's vectorised loop (bitwise the same operator) and written:
/// post-collision population `i` of node `k` to `write(k, i)`.
///
/// # Safety
/// `write` gives writable locations that no reference aliases, `conv_dst` holds the
/// conv_prev length, and no source reads a location written here by another node.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) unsafe fn boundary_batches<'a, R: Real + 'a, S: Source<R>>(
    count: usize,
    node: impl Fn(usize) -> (&'a BNode<R>, S),
    write: impl Fn(usize, usize) -> *mut R,
    conv_src: &[R],
    conv_dst: *mut R,
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    forcing: &Forcing<R>,
) {
    let zero = R::from_f64(0.0);
    let mut c0 = 0;
    while c0 < count {
        let m = BATCH.min(count - c0);
        let mut pre = [[zero; BATCH]; Q];
        let mut post = [[zero; BATCH]; Q];
        let mut f = [zero; 2 * BATCH];
        for k in 0..m {
            let (b, from) = node(c0 + k);
            let g = stream_node_from(b, &from, conv_src, forcing);
            conv_update(b, &g, |s, v| *conv_dst.add(s) = v);
            for i in 0..Q {
                pre[i][k] = g[i];
            }
            if let Some(field) = forcing.field {
                f[2 * k] = field[2 * b.node];
                f[2 * k + 1] = field[2 * b.node + 1];
            }
        }
        // the field kernel only for a batch with some marker force: with a zero field
        // the base kernel gives the same bits (as the bulk's spans outside a row's
        // force extent), and most batches lie in rows without force
        let mode = if forcing.field.is_some() && f[..2 * m].iter().any(|&v| v != zero) {
            MODE_FIELD
        } else {
            cp.base_mode()
        };
        let s: [&[R]; Q] = std::array::from_fn(|i| &pre[i][..m]);
        let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = &mut post;
        let d = [d0, d1, d2, d3, d4, d5, d6, d7, d8].map(|t| &mut t[..m]);
        match (mode, trt) {
            (MODE_NONE, None) => span_body::<R, MODE_NONE>(s, d, &f, cp),
            (MODE_UNIFORM, None) => span_body::<R, MODE_UNIFORM>(s, d, &f, cp),
            (_, None) => span_body::<R, MODE_FIELD>(s, d, &f[..2 * m], cp),
            (MODE_NONE, Some(t)) => span_body_trt::<R, MODE_NONE>(s, d, &f, t),
            (MODE_UNIFORM, Some(t)) => span_body_trt::<R, MODE_UNIFORM>(s, d, &f, t),
            (_, Some(t)) => span_body_trt::<R, MODE_FIELD>(s, d, &f[..2 * m], t),
        }
        for k in 0..m {
            for (i, p) in post.iter().enumerate() {
                *write(c0 + k, i) = p[k];
            }
        }
        c0 += m;
    }
}

/// Boundary nodes collided together.
const BATCH: usize = 16;

/// One step of every boundary node of `plan`: reads `src` and `conv_src`, writes the
/// boundary nodes of `dst` and the convective slots of `conv_dst` (unwritten slots are
/// left as they are). `force` is the optional per-node field added to `cp.body`.
pub fn boundary<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    cp: &Collision<R>,
    force: Option<&[R]>,
) {
    boundary_with(plan, src, dst, conv_src, conv_dst, cp, None, force)
}

/// [`boundary`] with the TRT collision `t` (its body force is the one applied).
pub fn boundary_trt<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    t: &Trt<R>,
    force: Option<&[R]>,
) {
    // the BGK constants only pick the forcing mode (from the same body force)
    let cp = Collision::<R> {
        omega: t.op,
        guo: t.gp,
        body: t.body,
    };
    boundary_with(plan, src, dst, conv_src, conv_dst, &cp, Some(t), force)
}

#[allow(clippy::too_many_arguments)]
fn boundary_with<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    force: Option<&[R]>,
) {
    let stride = plan.stride;
    assert!(src.len() >= Q * stride && dst.len() >= Q * stride);
    assert!(conv_src.len() >= 3 * plan.conv_nodes && conv_dst.len() >= 3 * plan.conv_nodes);
    let forcing = Forcing {
        body: cp.body,
        field: force,
    };
    // SAFETY: exclusive borrows of dst and conv_dst; the plan's indices are in range.
    unsafe {
        boundary_raw(
            &plan.bnodes,
            src,
            dst.as_mut_ptr(),
            stride,
            conv_src,
            conv_dst.as_mut_ptr(),
            cp,
            trt,
            &forcing,
        )
    }
}
