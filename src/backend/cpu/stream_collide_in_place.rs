//! The bulk kernel of the in-place step ([`super::in_place`]): node `k` of a span reads
//! direction `i` at `buf[start + k + rd[i]]`, collides, and writes output direction
//! `o` where it read input `OPP[o]`. Both in-place steps (from the post-collision and
//! from the streamed form) are this one kernel with different `rd`. A node's reads and
//! writes are the same nine locations and no other node of the step touches them, so
//! the vector loop needs no copy; it must not compute a node twice, though (the
//! two-buffer loop's overlapping last vector would read values already written), so
//! the tail is one vector of masked loads and stores
//! ([`super::stream_collide::Io::First`]). Same collision as the two-buffer
//! kernel ([`super::stream_collide`]): same bits.
//!
//! AVX-512 and AVX2 run explicit vectors ([`super::simd`]); the
//! baseline goes through blocks of [`BLK`] nodes copied in and out. Through blocks,
//! AVX2 made a library `memcpy` call per plane and block (variable length) and ran
//! the in-place step at a third to a half of the two-buffer step's rate; with vectors
//! it runs at 1.4-1.9x that rate (`CAPFLOW_ISA=avx2`; BENCHMARKS.md). A tail through
//! such a block costs 18 `memcpy` calls, and the 1500 x 500 channel has about 1 200
//! tails a step: with the masked vector the fluid step runs 4% fewer instructions
//! (callgrind, AVX2, f32).

#[cfg(target_arch = "x86_64")]
use super::cell::unit_omega;
use super::cell::Collision;
use super::common::{by_mode, CpuReal, Isa, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
#[cfg(target_arch = "x86_64")]
use super::simd::Vector;
use super::stream_collide::{span_plain, BLK};
use crate::lattice::{Real, OPP, Q};

/// One span of the in-place step.
pub(crate) struct InPlaceSpan<'a, R> {
    /// The population buffer, `buf_len` elements.
    pub buf: *mut R,
    pub buf_len: usize,
    /// Storage index of the span's first node.
    pub start: usize,
    /// Nodes in the span.
    pub len: usize,
    /// Per direction: where node `start + k` reads it, `start + k + rd[i]` (wrapping).
    pub rd: [usize; Q],
    pub cp: &'a Collision<R>,
    /// The whole per-node force field `force[2 s + c]`, or empty.
    pub force: &'a [R],
}

pub(crate) type InPlaceFn<R> = unsafe fn(&InPlaceSpan<R>);

/// Read and write pointers of the span's first node.
#[inline(always)]
unsafe fn pointers<R: Real>(a: &InPlaceSpan<R>) -> ([*const R; Q], [*mut R; Q]) {
    let s: [*mut R; Q] = std::array::from_fn(|i| a.buf.wrapping_add(a.start.wrapping_add(a.rd[i])));
    (s.map(|p| p as *const R), std::array::from_fn(|o| s[OPP[o]]))
}

/// Nodes `k0 .. k0 + l` (`l <= BLK`) through a copy: load, [`span_plain`], store.
#[inline(always)]
unsafe fn block<R: Real, const MODE: u8>(
    s: &[*const R; Q],
    d: &[*mut R; Q],
    a: &InPlaceSpan<R>,
    k0: usize,
    l: usize,
) {
    let zero = R::from_f64(0.0);
    let mut x = [[zero; BLK]; Q];
    let mut y = [[zero; BLK]; Q];
    for i in 0..Q {
        std::ptr::copy_nonoverlapping(s[i].add(k0), x[i].as_mut_ptr(), l);
    }
    let f = if MODE == MODE_FIELD {
        &a.force[2 * (a.start + k0)..2 * (a.start + k0 + l)]
    } else {
        &a.force[..0]
    };
    {
        let [y0, y1, y2, y3, y4, y5, y6, y7, y8] = &mut y;
        let out = [y0, y1, y2, y3, y4, y5, y6, y7, y8].map(|t| &mut t[..l]);
        span_plain::<R, MODE>(std::array::from_fn(|i| &x[i][..l]), out, f, a.cp);
    }
    for o in 0..Q {
        std::ptr::copy_nonoverlapping(y[o].as_ptr(), d[o].add(k0), l);
    }
}

/// The span in blocks of [`BLK`] nodes (any instruction set: the loop of the block
/// is compiled with the caller's target features).
#[inline(always)]
unsafe fn blocks<R: Real, const MODE: u8>(a: &InPlaceSpan<R>) {
    check::<R, MODE>(a);
    let (s, d) = pointers(a);
    let mut k = 0;
    while k < a.len {
        let l = BLK.min(a.len - k);
        block::<R, MODE>(&s, &d, a, k, l);
        k += l;
    }
}

/// The bounds the two-buffer kernel's slices would check, once per span.
#[inline(always)]
fn check<R: Real, const MODE: u8>(a: &InPlaceSpan<R>) {
    for i in 0..Q {
        let first = a.start.wrapping_add(a.rd[i]);
        assert!(
            first <= a.buf_len && a.buf_len - first >= a.len,
            "span leaves the buffer"
        );
    }
    if MODE == MODE_FIELD {
        assert!(
            a.force.len() >= 2 * (a.start + a.len),
            "force field shorter than the span"
        );
    }
}

/// Whole vectors through [`super::stream_collide::vec_node`], the tail one masked
/// vector ([`super::stream_collide::Io::First`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn vectors<R: Real, V: Vector<R>, const MODE: u8>(a: &InPlaceSpan<R>) {
    check::<R, MODE>(a);
    if unit_omega(a.cp) {
        vectors_loop::<R, V, MODE, true>(a)
    } else {
        vectors_loop::<R, V, MODE, false>(a)
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn vectors_loop<R: Real, V: Vector<R>, const MODE: u8, const UNIT: bool>(
    a: &InPlaceSpan<R>,
) {
    let (s, d) = pointers(a);
    let fp = a.force.as_ptr().wrapping_add(2 * a.start);
    let (b0, b1) = (V::splat(a.cp.body[0]), V::splat(a.cp.body[1]));
    let (omega, guo) = (a.cp.omega, a.cp.guo);
    let n = V::LANES;
    let mut k = 0;
    while k + n <= a.len {
        // the plane pointers reloaded per vector (see `span_vec_loop`)
        let (s, d) = std::hint::black_box((&s, &d));
        super::stream_collide::vec_node::<R, V, MODE, UNIT>(
            s,
            d,
            fp,
            [b0, b1],
            omega,
            guo,
            k,
            false,
        );
        k += n;
    }
    if k < a.len {
        // the tail as one vector, masked
        let (s, d) = std::hint::black_box((&s, &d));
        let io = super::stream_collide::Io::First(a.len - k);
        super::stream_collide::vec_nodes::<R, V, MODE, UNIT>(
            s,
            d,
            fp,
            ([b0, b1], omega, guo),
            k,
            io,
        );
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn in_place_avx512<R: CpuReal, const MODE: u8>(a: &InPlaceSpan<R>) {
    vectors::<R, R::Avx512, MODE>(a)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn in_place_avx2<R: CpuReal, const MODE: u8>(a: &InPlaceSpan<R>) {
    vectors::<R, R::Avx2, MODE>(a)
}

unsafe fn in_place_generic<R: Real, const MODE: u8>(a: &InPlaceSpan<R>) {
    blocks::<R, MODE>(a)
}

/// The in-place span kernel for an instruction set and forcing mode.
pub(crate) fn in_place_fn<R: CpuReal>(isa: Isa, mode: u8) -> InPlaceFn<R> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => by_mode!(InPlaceFn, in_place_avx512, mode),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => by_mode!(InPlaceFn, in_place_avx2, mode),
        _ => by_mode!(InPlaceFn, in_place_generic, mode),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::stream_collide::test_support::{
        isas, test_cell, test_spans, test_state, TEST_MODES,
    };

    /// Every in-place span kernel (instruction set, forcing mode, omega = 1 or not),
    /// on spans of every length and alignment, writes exactly the bits of
    /// `collide_cell` node by node, output `o` where input `OPP[o]` was read, and
    /// nothing outside the span. The reads are the streamed form's (each node its own
    /// nine planes), so that the expected value of every node is known up front.
    fn kernels_equal_the_cell<R: CpuReal>() {
        let (nx, stride, orig, force) = test_state::<R>(11);
        let nodes = force.len() / 2;
        let rd: [usize; Q] = std::array::from_fn(|i| OPP[i] * stride);
        let mut buf = orig.clone();
        for isa in isas() {
            for (mode, body, tau) in TEST_MODES {
                let cp = Collision::<R>::new(tau, body);
                let kernel = in_place_fn::<R>(isa, mode);
                for (start, len) in test_spans(nx) {
                    buf.copy_from_slice(&orig);
                    let a = InPlaceSpan {
                        buf: buf.as_mut_ptr(),
                        buf_len: buf.len(),
                        start,
                        len,
                        rd,
                        cp: &cp,
                        force: &force,
                    };
                    // SAFETY: every node reads and writes its own nine planes
                    unsafe { kernel(&a) };
                    for n in 0..nodes {
                        let g: [R; Q] = std::array::from_fn(|i| orig[OPP[i] * stride + n]);
                        let want = if (start..start + len).contains(&n) {
                            test_cell(mode, &cp, &g, &force, n)
                        } else {
                            // untouched: plane o still holds input o
                            std::array::from_fn(|o| orig[o * stride + n])
                        };
                        for o in 0..Q {
                            let got = buf[o * stride + n];
                            assert!(
                                got.to_f64().to_bits() == want[o].to_f64().to_bits(),
                                "{isa:?} mode {mode} tau {tau} span {start}+{len} node {n} \
                                 direction {o}: {got:?} vs {:?}",
                                want[o]
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn in_place_kernels_give_the_bits_of_the_cell_f32() {
        kernels_equal_the_cell::<f32>();
    }

    #[test]
    fn in_place_kernels_give_the_bits_of_the_cell_f64() {
        kernels_equal_the_cell::<f64>();
    }
}
