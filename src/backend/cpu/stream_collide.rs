//! `stream_collide`: the fused bulk kernel (KERNELS.md). For every node of a bulk row
//! span: pull the nine populations (slices shifted by a constant per direction, no
//! branch), BGK with Guo forcing, write to the other buffer. One read and one write per
//! population. The collision is written once ([`collide_bgk`], over scalars or
//! vectors, with fused multiply-adds and a separate omega = 1 form); the span loop is
//! plain slice arithmetic that LLVM vectorises (generic and AVX2+FMA builds; AVX-512
//! with plain stores) or, for AVX-512 with streaming stores, an explicit vector loop
//! ([`span_vec`]) that streams straight from registers. The kernel is picked at run
//! time; all give the same bits.

use super::cell::{collide_bgk, unit_omega, Collision};
use super::common::{by_mode, CpuReal, Isa, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use super::plan::{Plan, Span};
use super::stream::offsets;
use crate::lattice::{Real, Q};

#[cfg(target_arch = "x86_64")]
use super::simd;

/// The span loop for callers outside the bulk kernels (the boundary nodes' batches):
/// [`span_plain`] compiled with fused multiply-add where the CPU has it (without, the
/// `mul_add` of the collision is a call into libm, exact and slow). `s[i]` and `d[i]`
/// are equal-length slices, `f` the interleaved force of the span's nodes (empty
/// unless MODE_FIELD).
pub(crate) fn span_body<R: Real, const MODE: u8>(
    s: [&[R]; Q],
    d: [&mut [R]; Q],
    f: &[R],
    cp: &Collision<R>,
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the instruction sets are present
        return unsafe { span_body_fma::<R, MODE>(s, d, f, cp) };
    }
    span_plain::<R, MODE>(s, d, f, cp)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn span_body_fma<R: Real, const MODE: u8>(
    s: [&[R]; Q],
    d: [&mut [R]; Q],
    f: &[R],
    cp: &Collision<R>,
) {
    span_plain::<R, MODE>(s, d, f, cp)
}

/// The span loop, picking the omega = 1 collision once per span ([`unit_omega`]).
#[inline(always)]
pub(crate) fn span_plain<R: Real, const MODE: u8>(
    s: [&[R]; Q],
    d: [&mut [R]; Q],
    f: &[R],
    cp: &Collision<R>,
) {
    if unit_omega(cp) {
        span_loop::<R, MODE, true>(s, d, f, cp)
    } else {
        span_loop::<R, MODE, false>(s, d, f, cp)
    }
}

#[inline(always)]
fn span_loop<R: Real, const MODE: u8, const UNIT: bool>(
    s: [&[R]; Q],
    d: [&mut [R]; Q],
    f: &[R],
    cp: &Collision<R>,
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
    let (s0, s1, s2, s3, s4, s5, s6, s7, s8) = (
        &s[0][..len],
        &s[1][..len],
        &s[2][..len],
        &s[3][..len],
        &s[4][..len],
        &s[5][..len],
        &s[6][..len],
        &s[7][..len],
        &s[8][..len],
    );
    let f = if MODE == MODE_FIELD { &f[..2 * len] } else { f };
    for k in 0..len {
        let g = [
            s0[k], s1[k], s2[k], s3[k], s4[k], s5[k], s6[k], s7[k], s8[k],
        ];
        let force = match MODE {
            MODE_NONE => [R::from_f64(0.0); 2],
            MODE_UNIFORM => cp.body,
            _ => [cp.body[0] + f[2 * k], cp.body[1] + f[2 * k + 1]],
        };
        let o = collide_bgk::<R, R, MODE, UNIT>(g, cp.omega, cp.guo, force);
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

/// Arguments of one span, as the threaded driver holds them.
pub(crate) struct SpanArgs<'a, R> {
    pub src: &'a [R],
    pub dst: *mut R,
    pub stride: usize,
    pub off: [usize; Q],
    pub span: Span,
    pub cp: &'a Collision<R>,
    /// The whole per-node force field, or empty.
    pub force: &'a [R],
    /// Write with non-temporal (streaming) stores: no read-for-ownership of the
    /// destination, which is then not kept in cache. Needs `dst` 64-byte aligned and
    /// `stride` a multiple of 16. (x86 only: elsewhere plain stores.)
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub nt: bool,
}

/// Nodes per non-temporal block: one 64-byte line of f32, two of f64.
pub(super) const BLK: usize = 16;

/// Run one span.
///
/// # Safety
/// `dst` must point to a buffer of `Q * stride` elements, no other reference may
/// alias `dst[i * stride + span.start ..][..span.len]` for any i during the call, and
/// the span's sources must lie inside the lattice (bulk nodes only).
#[inline(always)]
unsafe fn run_span<R: Real, const MODE: u8>(a: &SpanArgs<R>, isa: Isa) {
    let (st, len, stride) = (a.span.start, a.span.len, a.stride);
    let src = |k0: usize, l: usize| -> [&[R]; Q] {
        std::array::from_fn(|i| &a.src[(i * stride + k0).wrapping_sub(a.off[i])..][..l])
    };
    let dst = |k0: usize, l: usize| -> [&mut [R]; Q] {
        std::array::from_fn(|i| std::slice::from_raw_parts_mut(a.dst.add(i * stride + k0), l))
    };
    let force = |k0: usize, l: usize| {
        if MODE == MODE_FIELD {
            &a.force[2 * k0..2 * (k0 + l)]
        } else {
            &a.force[..0]
        }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = isa;
    #[cfg(target_arch = "x86_64")]
    if a.nt && len >= 2 * BLK {
        // head up to a block boundary (aligned in every plane: stride % 16 == 0),
        // whole blocks with streaming stores, tail with plain stores
        let head = (BLK - st % BLK) % BLK;
        let blocks = (len - head) / BLK;
        span_plain::<R, MODE>(src(st, head), dst(st, head), force(st, head), a.cp);
        let mut tmp = [[R::from_f64(0.0); BLK]; Q];
        for b in 0..blocks {
            let k0 = st + head + b * BLK;
            {
                let [t0, t1, t2, t3, t4, t5, t6, t7, t8] = &mut tmp;
                span_plain::<R, MODE>(
                    src(k0, BLK),
                    [t0, t1, t2, t3, t4, t5, t6, t7, t8].map(|t| &mut t[..]),
                    force(k0, BLK),
                    a.cp,
                );
            }
            for (i, t) in tmp.iter().enumerate() {
                nt_copy::<R>(a.dst.add(i * stride + k0), t, isa);
            }
        }
        let k0 = st + head + blocks * BLK;
        let rest = len - head - blocks * BLK;
        span_plain::<R, MODE>(src(k0, rest), dst(k0, rest), force(k0, rest), a.cp);
        return;
    }
    // plain stores: the nodes up to the first 64-byte boundary apart, so that the
    // vector loop's stores are aligned (a store across two cache lines costs two)
    let head = if len >= 2 * BLK {
        (BLK - st % BLK) % BLK
    } else {
        0
    };
    span_plain::<R, MODE>(src(st, head), dst(st, head), force(st, head), a.cp);
    let (k0, rest) = (st + head, len - head);
    span_plain::<R, MODE>(src(k0, rest), dst(k0, rest), force(k0, rest), a.cp)
}

/// Copy one block to 64-byte aligned `dst` with streaming stores.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn nt_copy<R: Real>(dst: *mut R, t: &[R; BLK], isa: Isa) {
    use std::arch::x86_64::*;
    let bytes = BLK * std::mem::size_of::<R>();
    let (d, s) = (dst as *mut u8, t.as_ptr() as *const u8);
    let mut o = 0;
    while o < bytes {
        match isa {
            Isa::Avx512 => {
                _mm512_stream_si512(
                    d.add(o) as *mut __m512i,
                    _mm512_loadu_si512(s.add(o) as *const __m512i),
                );
                o += 64;
            }
            Isa::Avx2 => {
                _mm256_stream_si256(
                    d.add(o) as *mut __m256i,
                    _mm256_loadu_si256(s.add(o) as *const __m256i),
                );
                o += 32;
            }
            _ => {
                _mm_stream_si128(
                    d.add(o) as *mut __m128i,
                    _mm_loadu_si128(s.add(o) as *const __m128i),
                );
                o += 16;
            }
        }
    }
}

/// Make this thread's streaming stores visible before a barrier.
#[inline]
pub(crate) fn store_fence() {
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_sfence()
    }
}

unsafe fn span_generic<R: Real, const MODE: u8>(a: &SpanArgs<R>) {
    run_span::<R, MODE>(a, Isa::Generic)
}

/// The explicit vector span loop: whole vectors of `V::LANES` nodes, the first and
/// last one unaligned and overlapping their neighbours when the span is not a whole
/// number of vectors (a node computed twice is written twice with the same bits; the
/// source buffer is not written during a step), the ones between starting on a
/// vector boundary, with streaming stores when `a.nt`. Spans shorter than one vector
/// take the scalar loop.
///
/// # Safety
/// As [`run_span`], and the instruction set of `V` enabled.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn span_vec<R: Real, V: simd::Vector<R>, const MODE: u8>(a: &SpanArgs<R>) {
    if a.span.len < V::LANES {
        return run_span::<R, MODE>(&SpanArgs { nt: false, ..*a }, Isa::Generic);
    }
    if unit_omega(a.cp) {
        span_vec_loop::<R, V, MODE, true>(a)
    } else {
        span_vec_loop::<R, V, MODE, false>(a)
    }
}

/// [`span_vec`] for spans of at least one vector.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn span_vec_loop<R: Real, V: simd::Vector<R>, const MODE: u8, const UNIT: bool>(
    a: &SpanArgs<R>,
) {
    let (st, len, stride) = (a.span.start, a.span.len, a.stride);
    let n = V::LANES;
    // the bounds the slices of the scalar loop would check, once per span
    for i in 0..Q {
        let first = (i * stride + st).wrapping_sub(a.off[i]);
        assert!(
            first <= a.src.len() && a.src.len() - first >= len,
            "span source leaves the buffer"
        );
    }
    if MODE == MODE_FIELD {
        assert!(
            a.force.len() >= 2 * (st + len),
            "force field shorter than the span"
        );
    }
    let base = a.src.as_ptr();
    let s: [*const R; Q] =
        std::array::from_fn(|i| base.add((i * stride + st).wrapping_sub(a.off[i])));
    let d: [*mut R; Q] = std::array::from_fn(|i| a.dst.add(i * stride + st));
    let fp = a.force.as_ptr().wrapping_add(2 * st);
    let (b0, b1) = (V::splat(a.cp.body[0]), V::splat(a.cp.body[1]));
    let (omega, guo) = (a.cp.omega, a.cp.guo);
    // a macro over an inlined function, not a closure: a closure does not inherit the
    // caller's target features, and LLVM would call it (and each intrinsic in it) out
    // of line
    // The 18 plane pointers go through `black_box` at every vector, so that each
    // access is one reload from the stack and `[pointer + 4 k]`: left alone, LLVM's
    // loop strength reduction gives every plane its own induction variable, 18 of
    // them in 14 free registers, and spills and bumps them all per vector (36 moves
    // and 19 adds per 92 arithmetic instructions, measured in the AVX-512 f32 loop).
    macro_rules! node {
        ($k:expr, $nt:expr) => {{
            let (s, d) = std::hint::black_box((&s, &d));
            vec_node::<R, V, MODE, UNIT>(s, d, fp, [b0, b1], omega, guo, $k, $nt)
        }};
    }
    // planes start 64-byte aligned (stride % 16 == 0): node st + k is aligned for
    // streaming stores when (st + k) % n == 0
    let mut k = (n - st % n) % n;
    if k > 0 {
        node!(0, false);
    }
    while k + n <= len {
        node!(k, a.nt);
        k += n;
    }
    if k < len {
        node!(len - n, false);
    }
}

/// One vector of nodes `k..k + V::LANES` of a span (see [`span_vec`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn vec_node<R: Real, V: simd::Vector<R>, const MODE: u8, const UNIT: bool>(
    s: &[*const R; Q],
    d: &[*mut R; Q],
    fp: *const R,
    body: [V; 2],
    omega: R,
    guo: R,
    k: usize,
    nt: bool,
) {
    let io = if nt { Io::Stream } else { Io::Plain };
    vec_nodes::<R, V, MODE, UNIT>(s, d, fp, (body, omega, guo), k, io)
}

/// How [`vec_nodes`] loads and stores a vector.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) enum Io {
    /// Whole vectors, plain stores.
    Plain,
    /// Whole vectors, streaming stores.
    Stream,
    /// The first `n` lanes alone (`n < LANES`), no streaming stores: masked loads and
    /// stores, so nothing past the `n` nodes is read or written (the other lanes
    /// collide zeros and are dropped). Each lane the same operations as a whole
    /// vector's, so the same bits.
    First(usize),
}

/// [`vec_node`] with its loads and stores as `io` says (a constant at each call site
/// once inlined, so its branches go at compile time).
///
/// # Safety
/// As [`vec_node`], for the nodes `io` covers.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn vec_nodes<R: Real, V: simd::Vector<R>, const MODE: u8, const UNIT: bool>(
    s: &[*const R; Q],
    d: &[*mut R; Q],
    fp: *const R,
    (body, omega, guo): ([V; 2], R, R),
    k: usize,
    io: Io,
) {
    let mut g = [V::splat(R::from_f64(0.0)); Q];
    for i in 0..Q {
        g[i] = match io {
            Io::First(n) => V::load_first(s[i].add(k), n),
            _ => V::load(s[i].add(k)),
        };
    }
    let f = match MODE {
        MODE_NONE => [V::splat(R::from_f64(0.0)); 2],
        MODE_UNIFORM => body,
        _ => {
            let (fx, fy) = match io {
                Io::First(n) => V::load_pairs_first(fp.add(2 * k), n),
                _ => V::load_pairs(fp.add(2 * k)),
            };
            [body[0] + fx, body[1] + fy]
        }
    };
    let o = collide_bgk::<R, V, MODE, UNIT>(g, omega, guo, f);
    for i in 0..Q {
        match io {
            Io::Plain => o[i].store(d[i].add(k)),
            Io::Stream => o[i].stream(d[i].add(k)),
            Io::First(n) => o[i].store_first(d[i].add(k), n),
        }
    }
}

/// Bulk kernel, AVX2 + FMA: the autovectorised loop (the collision's `mul_add` become
/// FMA instructions; Rust contracts nothing else). The collision with FMA cut the
/// instructions this function executes per step to 0.57x of the literal IEEE order
/// (callgrind, f32, 1 thread). With 16 ymm registers the explicit vector
/// loop of [`span_vec`] spills more (20.1 against 17.7 instructions per node for the
/// literal order).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn span_avx2<R: Real, const MODE: u8>(a: &SpanArgs<R>) {
    run_span::<R, MODE>(a, Isa::Avx2)
}

/// Bulk kernel, AVX-512: with streaming stores the explicit vector loop of
/// [`span_vec`] (f32: 101 instructions per 16 nodes without force at tau = 1, no
/// store-and-copy through a block), with plain stores the autovectorised loop (f32: 73
/// per 16 nodes, f64: 75 per 8; the explicit loop needs about 100 there, its plane
/// pointers reloaded per vector). Counted in the disassembly of the release binary.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn span_avx512<R: CpuReal, const MODE: u8>(a: &SpanArgs<R>) {
    if a.nt {
        span_vec::<R, R::Avx512, MODE>(a)
    } else {
        run_span::<R, MODE>(a, Isa::Avx512)
    }
}

pub(crate) type SpanFn<R> = unsafe fn(&SpanArgs<R>);

/// The span kernel for an instruction set and forcing mode.
pub(crate) fn span_fn<R: CpuReal>(isa: Isa, mode: u8) -> SpanFn<R> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => by_mode!(SpanFn, span_avx512, mode),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => by_mode!(SpanFn, span_avx2, mode),
        _ => by_mode!(SpanFn, span_generic, mode),
    }
}

/// One step of the bulk: for every node of `plan.spans`, pull from `src`, collide,
/// write `dst` (both laid out `g[i * plan.stride + n]`). `force`, if given, is the
/// per-node force `force[2 n + c]` added to `cp.body`. Nodes outside the spans are
/// untouched.
pub fn stream_collide<R: CpuReal>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    cp: &Collision<R>,
    force: Option<&[R]>,
) {
    let stride = plan.stride;
    assert!(src.len() >= Q * stride && dst.len() >= Q * stride);
    let mode = if force.is_some() {
        MODE_FIELD
    } else {
        cp.base_mode()
    };
    if let Some(f) = force {
        assert!(f.len() >= 2 * plan.nodes);
    }
    let kernel = span_fn::<R>(Isa::detect(), mode);
    let off = offsets(plan.nx);
    let mut end = 0;
    for s in &plan.spans {
        assert!(
            s.start >= end && s.start + s.len <= plan.nodes,
            "spans overlap or leave the lattice"
        );
        end = s.start + s.len;
        let a = SpanArgs {
            src,
            dst: dst.as_mut_ptr(),
            stride,
            off,
            span: *s,
            cp,
            force: force.unwrap_or(&[]),
            nt: false,
        };
        // SAFETY: dst is exclusively borrowed; a plan's spans are disjoint bulk runs.
        unsafe { kernel(&a) }
    }
}

/// What the kernel tests of this module and of `stream_collide_in_place` share: the instruction
/// sets, forcing modes, spans and random state they go through, and what
/// `collide_cell` expects of each node.
#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::backend::cpu::cell::collide_cell;

    /// The instruction sets this machine can run (for tests that go through each).
    pub(crate) fn isas() -> Vec<Isa> {
        #[cfg_attr(not(target_arch = "x86_64"), allow(unused_mut))]
        let mut v = vec![Isa::Generic];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                v.push(Isa::Avx2);
            }
            if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
            {
                v.push(Isa::Avx512);
            }
        }
        v
    }

    /// The forcing modes, body forces and relaxation times the kernel tests go through
    /// (tau = 1: the omega = 1 collision).
    pub(crate) const TEST_MODES: [(u8, [f64; 2], f64); 6] = [
        (MODE_NONE, [0.0, 0.0], 0.7),
        (MODE_UNIFORM, [2e-4, -1e-4], 0.7),
        (MODE_FIELD, [2e-4, -1e-4], 0.7),
        (MODE_NONE, [0.0, 0.0], 1.0),
        (MODE_UNIFORM, [2e-4, -1e-4], 1.0),
        (MODE_FIELD, [2e-4, -1e-4], 1.0),
    ];

    /// The spans `(first node, length)` of row 2 of an `nx`-wide lattice the kernel tests
    /// step: every alignment with short lengths, and long ones.
    pub(crate) fn test_spans(nx: usize) -> Vec<(usize, usize)> {
        (1..nx - 1)
            .flat_map(|x0| (1..nx - x0).map(move |l| (x0, l)))
            .filter(|(x0, l)| x0 * 7 + l * 3 < 60 || *l > 30)
            .map(|(x0, l)| (x0 + 2 * nx, l))
            .collect()
    }

    /// What `collide_cell` makes of populations `g` of node `n` in forcing `mode`, the
    /// per-node force `force[2 n + c]` added to the body force in `MODE_FIELD` (the
    /// kernel tests' expectation).
    pub(crate) fn test_cell<R: Real>(
        mode: u8,
        cp: &Collision<R>,
        g: &[R; Q],
        force: &[R],
        n: usize,
    ) -> [R; Q] {
        match mode {
            MODE_NONE => collide_cell::<R, MODE_NONE>(g, cp, [R::from_f64(0.0); 2]),
            MODE_UNIFORM => collide_cell::<R, MODE_UNIFORM>(g, cp, cp.body),
            _ => collide_cell::<R, MODE_FIELD>(
                g,
                cp,
                [cp.body[0] + force[2 * n], cp.body[1] + force[2 * n + 1]],
            ),
        }
    }

    /// The kernel tests' lattice: 45 x 6 nodes, its plane stride, random shifted
    /// populations (`Q` planes) and a random per-node force, from `seed`.
    pub(crate) fn test_state<R: Real>(seed: u64) -> (usize, usize, Vec<R>, Vec<R>) {
        use rand::{Rng, SeedableRng};
        let (nx, ny): (usize, usize) = (45, 6);
        let nodes = nx * ny;
        let stride = nodes.div_ceil(16) * 16;
        let mut r = rand::rngs::StdRng::seed_from_u64(seed);
        let pops = (0..Q * stride)
            .map(|_| R::from_f64(r.gen_range(-0.02..0.02)))
            .collect();
        let force = (0..2 * nodes)
            .map(|_| R::from_f64(r.gen_range(-1e-3..1e-3)))
            .collect();
        (nx, stride, pops, force)
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    /// Every span kernel (instruction set, forcing mode, plain and streaming stores)
    /// writes, on spans of every length and alignment, exactly the bits of
    /// `collide_cell` node by node, and nothing outside the span.
    fn kernels_equal_the_cell<R: CpuReal>() {
        let (nx, stride, src, force) = test_state::<R>(7);
        let nodes = force.len() / 2;
        let off = offsets(nx);
        let sentinel = R::from_f64(1234.5);
        // a destination starting on a 64-byte boundary (streaming stores need it)
        let mut raw = vec![sentinel; Q * stride + 64];
        let a0 = raw.as_ptr().align_offset(64);
        for isa in isas() {
            for (mode, body, tau) in TEST_MODES {
                let cp = Collision::<R>::new(tau, body);
                let kernel = span_fn::<R>(isa, mode);
                for nt in [false, true] {
                    for (start, len) in test_spans(nx) {
                        let dst = &mut raw[a0..a0 + Q * stride];
                        dst.fill(sentinel);
                        let a = SpanArgs {
                            src: &src,
                            dst: dst.as_mut_ptr(),
                            stride,
                            off,
                            span: Span { start, len },
                            cp: &cp,
                            force: &force,
                            nt,
                        };
                        unsafe { kernel(&a) };
                        store_fence();
                        for n in 0..nodes {
                            let inside = (start..start + len).contains(&n);
                            let want = if inside {
                                let g = std::array::from_fn(|i| {
                                    src[(i * stride + n).wrapping_sub(off[i])]
                                });
                                test_cell(mode, &cp, &g, &force, n)
                            } else {
                                [sentinel; Q]
                            };
                            for i in 0..Q {
                                let got = dst[i * stride + n];
                                assert!(
                                    got.to_f64().to_bits() == want[i].to_f64().to_bits(),
                                    "{isa:?} mode {mode} tau {tau} nt {nt} span {start}+{len} node {n} \
                                     direction {i}: {got:?} vs {:?}",
                                    want[i]
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn span_kernels_give_the_bits_of_the_cell_f32() {
        kernels_equal_the_cell::<f32>();
    }

    #[test]
    fn span_kernels_give_the_bits_of_the_cell_f64() {
        kernels_equal_the_cell::<f64>();
    }
}
