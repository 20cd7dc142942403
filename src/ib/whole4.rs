//! MLS's common case, a point whose 4 x 4 support lies whole in the fluid, in AVX2
//! registers: the axes' first nodes, roots and weights as packed arithmetic
//! ([`axis_block`], a lane an axis of a point), a row's four nodes and four weights
//! one store each. Four points at a time ([`push_block4`], a point a lane) where all
//! four qualify, else one ([`push_whole4`], its x and y axes two lanes). The same
//! operations on the same values as the portable path (`axes4` and `push_whole4` in
//! the parent module), so the same bits; `fast_path_matches_the_general_path_bit_for_bit`
//! checks both on every CPU with AVX2.
//!
//! Why: three capsules' markers, vertices and probes are about 2 800 points a step.
//! The builder's loop ran about 200 instructions a point with the portable path
//! compiled for AVX2 (scalar stores of the 32 entries, the tests as branches), about
//! 135 a point at a time in vectors, and about 100 four points at a time (callgrind).

#[cfg(target_arch = "x86_64")]
use super::Stencils;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Append the 16 entries of the point `p` to `st` (nodes `y * nx + x` in the order of
/// `candidates`: row by row, x fastest; weights `phi(dx) phi(dy)`) if its support
/// along both axes is four nodes inside the `nx` x `ny` lattice, all of nonzero
/// weight and none `solid`; false otherwise (nothing appended: the portable path
/// then). `st.start` is the caller's.
///
/// `lens`: `[nx, ny]` as doubles (converted once, by the caller).
///
/// # Safety
/// Only inlined into code compiled for AVX2, run where the CPU has it (inlined
/// always, so that the intrinsics are too); `p` finite.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn push_whole4(
    p: [f64; 2],
    (nx, lens): (usize, [f64; 2]),
    solid: &[bool],
    st: &mut Stencils,
) -> bool {
    // lane 0 the x axis, lane 1 the y axis (lanes 2 and 3 the same again, unused)
    let c = _mm256_setr_pd(p[0], p[1], p[0], p[1]);
    let len = _mm256_setr_pd(lens[0], lens[1], lens[0], lens[1]);
    let (ok, i0, w) = axis_block(c, len);
    if _mm256_movemask_pd(ok) & 0b11 != 0b11 {
        return false;
    }
    let first = _mm256_cvttpd_epi32(i0);
    let (x0, y0) = (
        _mm_cvtsi128_si32(first) as usize,
        _mm_extract_epi32::<1>(first) as usize,
    );
    let r0 = y0 * nx + x0;
    // one bounds check for the support's flags
    let flags = &solid[r0..r0 + 3 * nx + 4];
    if !dry(flags.as_ptr(), nx) {
        return false;
    }
    // lane 0's weights (the x axis), lane 1's (the y axis)
    let w = transpose(w);
    let at = st.node.len();
    st.node.reserve(16);
    st.weight.reserve(16);
    write_point(
        (st.node.as_mut_ptr().add(at), st.weight.as_mut_ptr().add(at)),
        r0 as u32,
        (w[0], w[1]),
        nx,
    );
    // SAFETY: the 16 entries past the old length are written, within the capacity
    st.node.set_len(at + 16);
    st.weight.set_len(at + 16);
    true
}

/// [`push_whole4`] of four points at once, a point a lane: the 64 entries and the
/// four `start` values appended if all four qualify, false otherwise (nothing
/// appended: the caller then takes the points one by one). The same operations on
/// the same values as [`push_whole4`], so the same bits.
///
/// # Safety
/// As [`push_whole4`], without `p` finite (a non-finite point makes it false).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn push_block4(
    p: &[[f64; 2]; 4],
    (nx, lens): (usize, [f64; 2]),
    solid: &[bool],
    st: &mut Stencils,
) -> bool {
    // [x0 y0 x1 y1] and [x2 y2 x3 y3] to [x0 x1 x2 x3] and [y0 y1 y2 y3]
    let a = _mm256_loadu_pd(p.as_ptr().cast());
    let b = _mm256_loadu_pd(p.as_ptr().add(2).cast());
    let xs = _mm256_permute4x64_pd::<0xd8>(_mm256_unpacklo_pd(a, b));
    let ys = _mm256_permute4x64_pd::<0xd8>(_mm256_unpackhi_pd(a, b));
    // a non-finite coordinate fails here (x - x is NaN), and the caller's one by one
    // path reports it
    let finite = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_sub_pd(xs, xs), _mm256_setzero_pd()),
        _mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_sub_pd(ys, ys), _mm256_setzero_pd()),
    );
    if _mm256_movemask_pd(finite) != 0b1111 {
        return false;
    }
    let (okx, i0x, wx) = axis_block(xs, _mm256_set1_pd(lens[0]));
    let (oky, i0y, wy) = axis_block(ys, _mm256_set1_pd(lens[1]));
    if _mm256_movemask_pd(_mm256_and_pd(okx, oky)) != 0b1111 {
        return false;
    }
    // each point's first node, `y0 nx + x0` (fits 32 bits, as the lattice's nodes)
    let r0 = _mm_add_epi32(
        _mm_mullo_epi32(_mm256_cvttpd_epi32(i0y), _mm_set1_epi32(nx as i32)),
        _mm256_cvttpd_epi32(i0x),
    );
    let mut first = [0u32; 4];
    _mm_storeu_si128(first.as_mut_ptr().cast(), r0);
    // the supports' flags within `solid`, checked once for all four
    let top = first.iter().max().map_or(0, |&r| r as usize);
    assert!(top + 3 * nx + 4 <= solid.len());
    if !first
        .iter()
        .all(|&r| dry(solid.as_ptr().add(r as usize), nx))
    {
        return false;
    }
    let (wx, wy) = (transpose(wx), transpose(wy));
    let at = st.node.len();
    st.node.reserve(64);
    st.weight.reserve(64);
    let (np, wp) = (st.node.as_mut_ptr().add(at), st.weight.as_mut_ptr().add(at));
    for k in 0..4 {
        let e = 16 * k;
        write_point((np.add(e), wp.add(e)), first[k], (wx[k], wy[k]), nx);
    }
    // SAFETY: the 64 entries past the old length are written, within the capacity
    st.node.set_len(at + 64);
    st.weight.set_len(at + 64);
    let s = at as u32;
    st.start
        .extend_from_slice(&[s + 16, s + 32, s + 48, s + 64]);
    true
}

/// One axis of four lanes (`c`, finite) on lattices `len` nodes long (a lane each):
/// whether each lane's support is four nodes inside its lattice, all of nonzero
/// weight (a mask), its first node, and the weights of its four nodes (one vector a
/// node): `delta::peskin4_axis` lane by lane, `|d_j|` as `s_j d0 + o_j` (`-d0 + -1`
/// is `-(d0 + 1)`: rounding is symmetric) and `(c_j - 2 |d_j|) -+ q` as the addition
/// of `-+q` (the same as subtracting `q`).
///
/// # Safety
/// As [`push_whole4`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn axis_block(c: __m256d, len: __m256d) -> (__m256d, __m256d, [__m256d; 4]) {
    let two = _mm256_set1_pd(2.0);
    let i0 = _mm256_ceil_pd(_mm256_sub_pd(c, two));
    let i1 = _mm256_floor_pd(_mm256_add_pd(c, two));
    // four nodes, inside the lattice (integral doubles below 2^53: exact compares)
    let four = _mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_sub_pd(i1, i0), _mm256_set1_pd(3.0));
    let inside = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_GE_OQ>(i0, _mm256_setzero_pd()),
        _mm256_cmp_pd::<_CMP_LT_OQ>(i1, len),
    );
    // the offset to the first node, `i0 - c` (exact), and the root of `peskin4_root`
    // at `d0 + 2`: `sqrt(1 + 4 (s (1 - s)))`
    let d0 = _mm256_sub_pd(i0, c);
    let s = _mm256_add_pd(d0, two);
    let one = _mm256_set1_pd(1.0);
    let rad = _mm256_add_pd(
        one,
        _mm256_mul_pd(_mm256_set1_pd(4.0), _mm256_mul_pd(s, _mm256_sub_pd(one, s))),
    );
    let q = _mm256_sqrt_pd(rad);
    // node j's constants in every lane
    const S: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];
    const O: [f64; 4] = [0.0, -1.0, 2.0, 3.0];
    const C: [f64; 4] = [5.0, 3.0, 3.0, 5.0];
    const QS: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
    let mut ok = _mm256_and_pd(four, inside);
    // a loop, not `array::from_fn`: a closure would not inherit the AVX2 code
    let mut w = [_mm256_setzero_pd(); 4];
    for j in 0..4 {
        let a = _mm256_add_pd(
            _mm256_mul_pd(_mm256_set1_pd(S[j]), d0),
            _mm256_set1_pd(O[j]),
        );
        let t = _mm256_sub_pd(_mm256_set1_pd(C[j]), _mm256_mul_pd(two, a));
        w[j] = _mm256_mul_pd(
            _mm256_add_pd(t, _mm256_mul_pd(_mm256_set1_pd(QS[j]), q)),
            _mm256_set1_pd(0.125),
        );
        ok = _mm256_andnot_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(w[j], _mm256_setzero_pd()), ok);
    }
    (ok, i0, w)
}

/// Whether no node of the 4 x 4 support whose first node's flag is at `f` is solid:
/// a row's four flags at once (a bool is one byte, 0 or 1).
///
/// # Safety
/// `f..f + 3 nx + 4` readable.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn dry(f: *const bool, nx: usize) -> bool {
    let mut wet = 0u32;
    for j in 0..4 {
        wet |= f.add(j * nx).cast::<u32>().read_unaligned();
    }
    wet == 0
}

/// A point's 16 entries at `np` and `wp`: the nodes from `r0` row by row, the weights
/// `wx_i wy_j` (`w`: the x and y axes' four weights).
///
/// # Safety
/// 16 writable entries at each pointer; AVX2 code (as [`push_whole4`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn write_point(
    (np, wp): (*mut u32, *mut f64),
    r0: u32,
    (wx, wy): (__m256d, __m256d),
    nx: usize,
) {
    let row = _mm_add_epi32(_mm_set1_epi32(r0 as i32), _mm_setr_epi32(0, 1, 2, 3));
    let wy_j = [
        _mm256_permute4x64_pd::<0x00>(wy),
        _mm256_permute4x64_pd::<0x55>(wy),
        _mm256_permute4x64_pd::<0xaa>(wy),
        _mm256_permute4x64_pd::<0xff>(wy),
    ];
    for (j, wyj) in wy_j.into_iter().enumerate() {
        let nodes = _mm_add_epi32(row, _mm_set1_epi32((j * nx) as i32));
        _mm_storeu_si128(np.add(4 * j).cast(), nodes);
        _mm256_storeu_pd(wp.add(4 * j), _mm256_mul_pd(wx, wyj));
    }
}

/// The 4 x 4 transpose: from node j's vector of four lanes' weights to lane k's
/// vector of its four nodes' weights.
///
/// # Safety
/// The CPU has AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn transpose(w: [__m256d; 4]) -> [__m256d; 4] {
    let t0 = _mm256_unpacklo_pd(w[0], w[1]);
    let t1 = _mm256_unpackhi_pd(w[0], w[1]);
    let t2 = _mm256_unpacklo_pd(w[2], w[3]);
    let t3 = _mm256_unpackhi_pd(w[2], w[3]);
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}
