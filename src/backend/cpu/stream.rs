//! `stream`: the pull of a boundary node, the CPU side of `shaders/stream.wgsl`
//! (docs/KERNELS.md, pull): each direction as the plan resolved it (in-lattice
//! source, periodic wrap, half-way bounce-back off solids and walls, Ladd's moving
//! wall), then the open-edge rules ([`super::open_edges`]); and the constant pull
//! offsets of the bulk ([`offsets`]), whose straight pull the bulk kernels fuse with
//! the collision.

use super::common::Forcing;
use super::open_edges::apply_open;
use super::plan::{BNode, UNKNOWN};
use crate::lattice::{Real, E, Q};

/// Pull offsets: the source of direction i at node n is `n - offset[i]`.
pub fn offsets(nx: usize) -> [usize; Q] {
    std::array::from_fn(|i| (E[i][0] as isize + E[i][1] as isize * nx as isize) as usize)
}

#[inline(always)]
fn r<R: Real>(v: f64) -> R {
    R::from_f64(v)
}

/// Where [`stream_node_from`] reads: the resolved pulls, and the open rules' reads at
/// an inner node (its pulls for the unknowns, its post-collision populations).
pub(crate) trait Source<R> {
    /// The population a resolved pull names (`at`, before its `delta`).
    fn pull(&self, at: usize) -> R;
    /// Inner pull `k` (index `at`) of open edge `oi` of the node.
    fn inner_pull(&self, oi: usize, k: usize, at: usize) -> R;
    /// Post-collision population `i` at inner node `m` (storage) of open edge `oi`.
    fn inner_post(&self, oi: usize, i: usize, m: usize) -> R;
}

/// A buffer holding the post-collision state, `g[i * stride + n]`, read throughout.
#[derive(Clone, Copy)]
pub(crate) struct Buffer<'a, R> {
    pub(crate) src: &'a [R],
    pub(crate) stride: usize,
}

impl<R: Real> Source<R> for Buffer<'_, R> {
    #[inline(always)]
    fn pull(&self, at: usize) -> R {
        self.src[at]
    }
    #[inline(always)]
    fn inner_pull(&self, _: usize, _: usize, at: usize) -> R {
        self.src[at]
    }
    #[inline(always)]
    fn inner_post(&self, _: usize, i: usize, m: usize) -> R {
        self.src[i * self.stride + m]
    }
}

/// The populations streamed into boundary node `b` (pre-collision; buffers laid out as
/// `g[i * stride + n]`, the plan's stride): pulls, then the
/// open rules. `conv_prev` is read for convective unknowns, never written.
pub fn stream_node<R: Real>(
    b: &BNode<R>,
    src: &[R],
    stride: usize,
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> [R; Q] {
    stream_node_from(b, &Buffer { src, stride }, conv_prev, forcing)
}

/// [`stream_node`] reading through `src` (the in-place step's layouts).
#[inline]
pub(crate) fn stream_node_from<R: Real, S: Source<R>>(
    b: &BNode<R>,
    src: &S,
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> [R; Q] {
    let zero = r::<R>(0.0);
    let mut g = [zero; Q];
    for (i, p) in b.pull.iter().enumerate() {
        if p.at != UNKNOWN {
            g[i] = src.pull(p.at) + p.delta;
        }
    }
    apply_open(b, src, &mut g, conv_prev, forcing);
    g
}
