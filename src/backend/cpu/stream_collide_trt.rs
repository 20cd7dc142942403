//! `stream_collide` with the TRT collision (KERNELS.md, TRT): the same pull over bulk
//! row spans as [`stream_collide`](super::stream_collide), then two relaxation times
//! with Guo forcing split into even and odd parts. Same operator as
//! `lattice::collide_trt_shifted`, rearranged per pair of opposite directions so that
//! the span loop vectorises; compiled generic and for AVX2+FMA, picked at run time.
//! Plain stores only (no streaming-store path: TRT runs are the small, accurate ones).

use super::cell::{collide_trt, Trt};
use super::common::{Isa, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use super::plan::{Plan, Span};
use super::stream::offsets;
use crate::lattice::{Real, Q};

/// The span loop: `s[i]` and `d[i]` equal-length slices, `f` the interleaved force of
/// the span's nodes (empty unless MODE_FIELD).
#[inline(always)]
pub(crate) fn span_body_trt<R: Real, const MODE: u8>(
    s: [&[R]; Q],
    d: [&mut [R]; Q],
    f: &[R],
    t: &Trt<R>,
) {
    let len = d[0].len();
    let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = d;
    let (d0, d1, d2, d3, d4, d5, d6, d7, d8) = (
        &mut d0[..len],
        &mut d1[..len],
        &mut d2[..len],
        &mut d3[..len],
        &mut d4[..len],
        &mut d5[..len],
        &mut d6[..len],
        &mut d7[..len],
        &mut d8[..len],
    );
    let s: [&[R]; Q] = std::array::from_fn(|i| &s[i][..len]);
    let f = if MODE == MODE_FIELD { &f[..2 * len] } else { f };
    for k in 0..len {
        let g = std::array::from_fn(|i| s[i][k]);
        let force = match MODE {
            MODE_NONE => [R::from_f64(0.0); 2],
            MODE_UNIFORM => t.body,
            _ => [t.body[0] + f[2 * k], t.body[1] + f[2 * k + 1]],
        };
        let o = collide_trt::<R, R, MODE>(g, t, force);
        d0[k] = o[0];
        d1[k] = o[1];
        d2[k] = o[2];
        d3[k] = o[3];
        d4[k] = o[4];
        d5[k] = o[5];
        d6[k] = o[6];
        d7[k] = o[7];
        d8[k] = o[8];
    }
}

/// One bulk span as the threaded driver holds it.
pub(crate) struct TrtSpan<'a, R> {
    pub src: &'a [R],
    pub dst: *mut R,
    pub stride: usize,
    pub off: [usize; Q],
    pub span: Span,
    /// The whole per-node force field, or empty.
    pub force: &'a [R],
}

#[inline(always)]
unsafe fn run_span<R: Real, const MODE: u8>(a: &TrtSpan<R>, t: &Trt<R>) {
    let (st, len, stride) = (a.span.start, a.span.len, a.stride);
    let s: [&[R]; Q] =
        std::array::from_fn(|i| &a.src[(i * stride + st).wrapping_sub(a.off[i])..][..len]);
    let d: [&mut [R]; Q] =
        std::array::from_fn(|i| std::slice::from_raw_parts_mut(a.dst.add(i * stride + st), len));
    let f = if MODE == MODE_FIELD {
        &a.force[2 * st..2 * (st + len)]
    } else {
        &a.force[..0]
    };
    span_body_trt::<R, MODE>(s, d, f, t)
}

unsafe fn span_generic<R: Real, const MODE: u8>(a: &TrtSpan<R>, t: &Trt<R>) {
    run_span::<R, MODE>(a, t)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn span_avx2<R: Real, const MODE: u8>(a: &TrtSpan<R>, t: &Trt<R>) {
    run_span::<R, MODE>(a, t)
}

/// A TRT span kernel.
pub(crate) type TrtFn<R> = unsafe fn(&TrtSpan<R>, &Trt<R>);

/// The TRT span kernel for an instruction set (AVX-512 machines get the AVX2 build)
/// and forcing mode.
pub(crate) fn trt_span_fn<R: Real>(isa: Isa, mode: u8) -> TrtFn<R> {
    macro_rules! pick {
        ($f:ident) => {
            match mode {
                MODE_NONE => $f::<R, MODE_NONE> as TrtFn<R>,
                MODE_UNIFORM => $f::<R, MODE_UNIFORM>,
                _ => $f::<R, MODE_FIELD>,
            }
        };
    }
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 => pick!(span_avx2),
        _ => pick!(span_generic),
    }
}

/// One TRT step of the bulk (the twin of `stream_collide::stream_collide`): for every
/// node of `plan.spans`, pull from `src`, collide, write `dst` (both `g[i * plan.stride
/// + n]`). `force`, if given, is the per-node force added to `t.body`.
pub fn stream_collide_trt<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    t: &Trt<R>,
    force: Option<&[R]>,
) {
    let stride = plan.stride;
    assert!(src.len() >= Q * stride && dst.len() >= Q * stride);
    let mode = match force {
        Some(f) => {
            assert!(f.len() >= 2 * plan.nodes);
            MODE_FIELD
        }
        None => t.base_mode(),
    };
    let kernel = trt_span_fn::<R>(Isa::detect(), mode);
    let off = offsets(plan.nx);
    let mut end = 0;
    for s in &plan.spans {
        assert!(
            s.start >= end && s.start + s.len <= plan.nodes,
            "spans overlap or leave the lattice"
        );
        end = s.start + s.len;
        let a = TrtSpan {
            src,
            dst: dst.as_mut_ptr(),
            stride,
            off,
            span: *s,
            force: force.unwrap_or(&[]),
        };
        // SAFETY: dst is exclusively borrowed; a plan's spans are disjoint bulk runs.
        unsafe { kernel(&a, t) }
    }
}
