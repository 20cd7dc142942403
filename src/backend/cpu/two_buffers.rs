//! The two-buffer stepper: a chunk of a step reads buffer `from` and writes its own
//! nodes of buffer `1 - from` (bulk spans through the stream-collide kernels, BGK or
//! TRT, then the boundary nodes), so that any number of threads can step disjoint
//! chunks at once; the buffers swap when the step is done. The hand-over that gives
//! the chunks out is [`super::step`].

use super::boundary::boundary_raw;
use super::chunks::Chunk;
use super::step::{ByForce, ChunkConv, FieldView};
use super::stream_collide::{store_fence, SpanArgs, SpanFn};
use super::stream_collide_trt::TrtSpan;
use super::{SendPtr, TrtKernels};
use crate::lattice::{Real, Q};

/// What a two-buffer step's chunks share: the two population buffers, the conv_prev
/// buffers, the stride and the BGK constants, the BGK span kernels.
pub(super) struct TwoBuffers<'a, R> {
    pub(super) bufs: [SendPtr<R>; 2],
    pub(super) conv: ChunkConv<'a, R>,
    pub(super) kernels: ByForce<SpanFn<R>>,
    /// The TRT constants and kernels, in place of the BGK ones.
    pub(super) trt: Option<&'a TrtKernels<R>>,
    /// Streaming stores in the bulk.
    pub(super) nt: bool,
}

impl<R: Real> TwoBuffers<'_, R> {
    /// One chunk of a step from buffer `from`, under the marker force of `v`.
    ///
    /// # Safety
    /// During the step nobody writes buffer `from`; no other chunk of the step writes
    /// the chunk's spans, boundary nodes or their conv slots (the chunks are disjoint
    /// row bands); the step starts only once the previous one is done.
    #[inline]
    pub(super) unsafe fn chunk(&self, from: usize, part: &Chunk<R>, v: &FieldView<R>) {
        let (force, rows, has_field) = (v.force, v.rows, v.forcing.field.is_some());
        let (stride, cp) = (self.conv.stride, self.conv.cp);
        let src = std::slice::from_raw_parts(self.bufs[from].0, Q * stride);
        let csrc = self.conv.read(from);
        let dst = self.bufs[1 - from].0;
        for run in &part.runs {
            for (span, field) in run.pieces(has_field.then_some(rows)) {
                if let Some(k) = self.trt {
                    let a = TrtSpan {
                        src,
                        dst,
                        stride,
                        off: run.off,
                        span,
                        force,
                    };
                    (if field { k.field } else { k.base })(&a, &k.t);
                    continue;
                }
                let a = SpanArgs {
                    src,
                    dst,
                    stride,
                    off: run.off,
                    span,
                    cp,
                    force,
                    nt: self.nt,
                };
                (self.kernels.pick(field))(&a)
            }
        }
        boundary_raw(
            &part.bnodes,
            src,
            dst,
            stride,
            csrc,
            self.conv.write(from),
            cp,
            self.trt.map(|k| &k.t),
            &v.forcing,
        );
        if self.nt {
            // streaming stores are not ordered by the Release that ends the chunk
            store_fence();
        }
    }
}
