//! `stream_collide` with the TRT collision (KERNELS.md, TRT): the same pull over bulk
//! row spans as [`stream_collide`](super::stream_collide), then two relaxation times
//! with Guo forcing split into even and odd parts. Same operator as
//! `lattice::collide_trt_shifted`, rearranged per pair of opposite directions so that
//! the span loop vectorises; compiled generic and for AVX2+FMA, picked at run time.
//! Plain stores only (no streaming-store path: TRT runs are the small, accurate ones).

use super::plan::{Plan, Span};
use super::stream_collide::{offsets, Isa, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use crate::lattice::{trt_rates, Real, Q};

/// Per-step TRT constants, in the backend's precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trt<R> {
    /// Even rate omega+ = 1 / tau.
    pub op: R,
    /// Odd rate omega- = 1 / (1/2 + magic / (tau - 1/2)).
    pub om: R,
    /// Even Guo prefactor 1 - omega+/2.
    pub gp: R,
    /// Odd Guo prefactor 1 - omega-/2.
    pub gm: R,
    /// Uniform body force (domain), added to any per-node force.
    pub body: [R; 2],
}

impl<R: Real> Trt<R> {
    /// Constants for relaxation time `tau`, magic parameter `magic` and body force.
    pub fn new(tau: f64, magic: f64, body: [f64; 2]) -> Self {
        let (op, om) = trt_rates(tau, magic);
        Self {
            op: R::from_f64(op),
            om: R::from_f64(om),
            gp: R::from_f64(1.0 - 0.5 * op),
            gm: R::from_f64(1.0 - 0.5 * om),
            body: [R::from_f64(body[0]), R::from_f64(body[1])],
        }
    }
}

#[inline(always)]
fn c<R: Real>(v: f64) -> R {
    R::from_f64(v)
}

/// TRT collision with Guo forcing of one node's shifted populations `g` under total
/// force `f` (ignored when `MODE == MODE_NONE`).
#[inline(always)]
pub fn collide_cell_trt<R: Real, const MODE: u8>(g: &[R; Q], t: &Trt<R>, f: [R; 2]) -> [R; Q] {
    let [g0, g1, g2, g3, g4, g5, g6, g7, g8] = *g;
    let drho = ((g0 + g1) + (g2 + g3)) + ((g4 + g5) + (g6 + g7)) + g8;
    let jx = (g1 - g3) + (g5 - g6) + (g8 - g7);
    let jy = (g2 - g4) + (g5 + g6) - (g7 + g8);
    let rho = c::<R>(1.0) + drho;
    let inv = c::<R>(1.0) / rho;
    let (ux, uy) = if MODE == MODE_NONE {
        (jx * inv, jy * inv)
    } else {
        let h = c::<R>(0.5);
        ((jx + h * f[0]) * inv, (jy + h * f[1]) * inv)
    };
    let (op, om) = (t.op, t.om);
    let half = c::<R>(0.5);
    let w0 = c::<R>(4.0 / 9.0);
    let w1 = c::<R>(1.0 / 9.0);
    let w5 = c::<R>(1.0 / 36.0);
    let base = drho - rho * c::<R>(1.5) * (ux * ux + uy * uy);
    let up = ux + uy; // e5, -e7
    let um = uy - ux; // e6, -e8
                      // Per pair (i, opp i) along e with eq = w (A +- B): the even deviation
                      // (g_i + g_j)/2 - w A relaxes at op, the odd one (g_i - g_j)/2 - w B at om.
    let pair = |gi: R, gj: R, w: R, eu: R| -> (R, R) {
        let a = base + c::<R>(4.5) * rho * eu * eu;
        let b = c::<R>(3.0) * rho * eu;
        let ne = op * ((gi + gj) * half - w * a);
        let no = om * ((gi - gj) * half - w * b);
        (gi - ne - no, gj - ne + no)
    };
    let (o1, o3) = pair(g1, g3, w1, ux);
    let (o2, o4) = pair(g2, g4, w1, uy);
    let (o5, o7) = pair(g5, g7, w5, up);
    let (o6, o8) = pair(g6, g8, w5, um);
    let mut out = [g0 - op * (g0 - w0 * base), o1, o2, o3, o4, o5, o6, o7, o8];
    if MODE != MODE_NONE {
        // S+ = gp w [9 (e.u)(e.F) - 3 u.F], S- = gm w 3 e.F
        let (fx, fy) = (f[0], f[1]);
        let uf = c::<R>(-3.0) * (ux * fx + uy * fy);
        let nine = c::<R>(9.0);
        let three = c::<R>(3.0);
        let (fp, fm) = (fx + fy, fy - fx);
        let (ep1, ep5) = (t.gp * w1, t.gp * w5);
        let (eo1, eo5) = (t.gm * w1 * three, t.gm * w5 * three);
        out[0] += t.gp * w0 * uf;
        let sx = ep1 * (uf + nine * ux * fx);
        let sy = ep1 * (uf + nine * uy * fy);
        let sp = ep5 * (uf + nine * up * fp);
        let sm = ep5 * (uf + nine * um * fm);
        out[1] += sx + eo1 * fx;
        out[3] += sx - eo1 * fx;
        out[2] += sy + eo1 * fy;
        out[4] += sy - eo1 * fy;
        out[5] += sp + eo5 * fp;
        out[7] += sp - eo5 * fp;
        out[6] += sm + eo5 * fm;
        out[8] += sm - eo5 * fm;
    }
    out
}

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
            MODE_NONE => [c::<R>(0.0); 2],
            MODE_UNIFORM => t.body,
            _ => [t.body[0] + f[2 * k], t.body[1] + f[2 * k + 1]],
        };
        let o = collide_cell_trt::<R, MODE>(&g, t, force);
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
        None => base_mode(t),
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

/// The forcing mode of a node without a per-node force.
pub fn base_mode<R: Real>(t: &Trt<R>) -> u8 {
    if t.body[0].to_f64() == 0.0 && t.body[1].to_f64() == 0.0 {
        MODE_NONE
    } else {
        MODE_UNIFORM
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{collide_trt_shifted, MAGIC_EXACT_WALL};

    #[test]
    fn cell_matches_the_lattice_operator() {
        let g = [
            0.012, -0.003, 0.004, 0.0015, -0.0035, 0.0007, -0.0009, 0.0003, 0.0012,
        ];
        for (tau, f) in [
            (0.51, [0.0, 0.0]),
            (1.0, [3e-5, -2e-5]),
            (3.0, [-1e-4, 5e-5]),
        ] {
            let t = Trt::<f64>::new(tau, MAGIC_EXACT_WALL, [0.0; 2]);
            let want = collide_trt_shifted(&g, tau, MAGIC_EXACT_WALL, f);
            let got = if f == [0.0; 2] {
                collide_cell_trt::<f64, MODE_NONE>(&g, &t, f)
            } else {
                collide_cell_trt::<f64, MODE_FIELD>(&g, &t, f)
            };
            for i in 0..Q {
                assert!(
                    (got[i] - want[i]).abs() < 1e-16,
                    "tau {tau} direction {i}: {} vs {}",
                    got[i],
                    want[i]
                );
            }
        }
    }
}
