//! One-dimensional regularised delta functions. A 2D weight is the tensor product
//! `phi(x - X) phi(y - Y)` in lattice units (dx = 1).
//!
//! Both kernels satisfy the zeroth and first discrete moment conditions exactly at
//! every offset, `sum_j phi(r - j) = 1` and `sum_j (r - j) phi(r - j) = 0`, plus
//! `sum_j phi(r - j)^2 = C` (3/8 for Peskin's 4-point, 1/2 for Roma's 3-point),
//! which makes the interpolation shift-invariant in its smoothing.

/// Peskin's classic 4-point function (the "cosine-free" one, Peskin 2002, eq. 6.27),
/// support |r| < 2.
#[inline]
pub fn peskin4(r: f64) -> f64 {
    let a = r.abs();
    if a < 1.0 {
        (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).sqrt()) / 8.0
    } else if a < 2.0 {
        (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).max(0.0).sqrt()) / 8.0
    } else {
        0.0
    }
}

/// [`peskin4`] at `N` offsets at once, lane for lane the same operations (so the same
/// bits), both branches computed and one selected: no data-dependent branch, and the
/// lanes can share vector instructions.
#[inline(always)]
pub fn peskin4_lanes<const N: usize>(r: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, r) in out.iter_mut().zip(r) {
        let a = r.abs();
        let inner = (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).sqrt()) / 8.0;
        let outer = (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).max(0.0).sqrt()) / 8.0;
        let far = if a < 2.0 { outer } else { 0.0 };
        *o = if a < 1.0 { inner } else { far };
    }
    out
}

/// [`peskin4_lanes`] of eight offsets in one AVX-512 vector, with one square root per
/// lane: each lane's radicand is that of its branch, so each lane goes through the
/// operations [`peskin4`] makes for it (the same bits). The square roots bound the
/// time here, and the generic version computes both branches' (over a 4-wide and two
/// 2-wide vectors).
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub unsafe fn peskin4_x8(r: [f64; 8]) -> [f64; 8] {
    use std::arch::x86_64::*;
    let c = _mm512_set1_pd;
    // SAFETY: eight values are read from and written to arrays of eight
    let r = unsafe { _mm512_loadu_pd(r.as_ptr()) };
    let a = _mm512_abs_pd(r);
    let (two_a, four_a) = (_mm512_mul_pd(c(2.0), a), _mm512_mul_pd(c(4.0), a));
    let four_aa = _mm512_mul_pd(four_a, a);
    let near = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, c(1.0));
    let within = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, c(2.0));
    // a < 1: 1 + 4a - 4aa; else max(-7 + 12a - 4aa, 0), `max` as f64::max compiles it
    // (the second operand where the first is NaN or both are zeros)
    let inner = _mm512_sub_pd(_mm512_add_pd(c(1.0), four_a), four_aa);
    let outer = _mm512_add_pd(c(-7.0), _mm512_mul_pd(c(12.0), a));
    let outer = _mm512_max_pd(_mm512_sub_pd(outer, four_aa), _mm512_setzero_pd());
    let root = _mm512_sqrt_pd(_mm512_mask_mov_pd(outer, near, inner));
    // (3 - 2a + root) / 8 and (5 - 2a - root) / 8
    let inner = _mm512_div_pd(_mm512_add_pd(_mm512_sub_pd(c(3.0), two_a), root), c(8.0));
    let outer = _mm512_div_pd(_mm512_sub_pd(_mm512_sub_pd(c(5.0), two_a), root), c(8.0));
    let w = _mm512_mask_mov_pd(_mm512_maskz_mov_pd(within, outer), near, inner);
    let mut out = [0.0; 8];
    // SAFETY: as above
    unsafe { _mm512_storeu_pd(out.as_mut_ptr(), w) };
    out
}

/// [`peskin4_x8`] with AVX2: four offsets in one vector, one square root per lane.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn peskin4_x4(r: [f64; 4]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let c = _mm256_set1_pd;
    // SAFETY: four values are read from and written to arrays of four
    let r = unsafe { _mm256_loadu_pd(r.as_ptr()) };
    // |r|: the sign bit cleared
    let a = _mm256_andnot_pd(c(-0.0), r);
    let (two_a, four_a) = (_mm256_mul_pd(c(2.0), a), _mm256_mul_pd(c(4.0), a));
    let four_aa = _mm256_mul_pd(four_a, a);
    let near = _mm256_cmp_pd::<_CMP_LT_OQ>(a, c(1.0));
    let within = _mm256_cmp_pd::<_CMP_LT_OQ>(a, c(2.0));
    let inner = _mm256_sub_pd(_mm256_add_pd(c(1.0), four_a), four_aa);
    let outer = _mm256_add_pd(c(-7.0), _mm256_mul_pd(c(12.0), a));
    // `max` as f64::max compiles it (the second operand where the first is NaN)
    let outer = _mm256_max_pd(_mm256_sub_pd(outer, four_aa), _mm256_setzero_pd());
    let root = _mm256_sqrt_pd(_mm256_blendv_pd(outer, inner, near));
    // (3 - 2a + root) / 8 and (5 - 2a - root) / 8 (x / 8 and x * 0.125 round alike)
    let inner = _mm256_mul_pd(_mm256_add_pd(_mm256_sub_pd(c(3.0), two_a), root), c(0.125));
    let outer = _mm256_mul_pd(_mm256_sub_pd(_mm256_sub_pd(c(5.0), two_a), root), c(0.125));
    let w = _mm256_blendv_pd(_mm256_and_pd(outer, within), inner, near);
    let mut out = [0.0; 4];
    // SAFETY: as above
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), w) };
    out
}

/// Roma, Peskin & Berger (1999) 3-point function, support |r| < 1.5.
#[inline]
pub fn roma3(r: f64) -> f64 {
    let a = r.abs();
    if a <= 0.5 {
        (1.0 + (1.0 - 3.0 * a * a).sqrt()) / 3.0
    } else if a < 1.5 {
        let b = 1.0 - a;
        (5.0 - 3.0 * a - (1.0 - 3.0 * b * b).max(0.0).sqrt()) / 6.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(phi: fn(f64) -> f64, r: f64) -> (f64, f64, f64) {
        let mut m = (0.0, 0.0, 0.0);
        for j in -4..=4 {
            let d = r - j as f64;
            let p = phi(d);
            m.0 += p;
            m.1 += d * p;
            m.2 += p * p;
        }
        m
    }

    #[test]
    fn moment_conditions_hold_at_every_offset() {
        for k in 0..=40 {
            let r = k as f64 / 40.0 - 0.5;
            let (m0, m1, m2) = moments(peskin4, r);
            assert!((m0 - 1.0).abs() < 1e-14, "peskin4 sum at {r}: {m0}");
            assert!(m1.abs() < 1e-14, "peskin4 first moment at {r}: {m1}");
            assert!(
                (m2 - 0.375).abs() < 1e-14,
                "peskin4 square sum at {r}: {m2}"
            );
            let (m0, m1, m2) = moments(roma3, r);
            assert!((m0 - 1.0).abs() < 1e-14, "roma3 sum at {r}: {m0}");
            assert!(m1.abs() < 1e-14, "roma3 first moment at {r}: {m1}");
            assert!((m2 - 0.5).abs() < 1e-14, "roma3 square sum at {r}: {m2}");
        }
    }

    /// Peskin's even-odd condition (why MLS weighs with this function): the weights on
    /// even and on odd nodes each sum to 1/2, so a zigzag of forces spreads to nothing
    /// and the checkerboard velocity mode interpolates to zero. Roma's function does not
    /// meet it (the check can fail).
    #[test]
    fn peskin4_meets_the_even_odd_condition_and_roma3_does_not() {
        let even_odd = |phi: fn(f64) -> f64, r: f64| {
            let (mut e, mut o) = (0.0, 0.0);
            for j in -4i32..=4 {
                if j.rem_euclid(2) == 0 {
                    e += phi(r - j as f64);
                } else {
                    o += phi(r - j as f64);
                }
            }
            (e, o)
        };
        for k in 0..=40 {
            let r = k as f64 / 40.0 - 0.5;
            let (e, o) = even_odd(peskin4, r);
            assert!(
                (e - 0.5).abs() < 1e-14 && (o - 0.5).abs() < 1e-14,
                "at {r}: {e} {o}"
            );
        }
        let (e, o) = even_odd(roma3, 0.0);
        assert!((e - o).abs() > 0.3, "{e} {o}");
    }

    /// Offsets over the support and beyond, the breakpoints and their neighbours, and
    /// offsets as the stencils form them, `i - c` with c far from the origin.
    fn offsets() -> Vec<f64> {
        let mut r: Vec<f64> = (0..20_000)
            .map(|k| (k as f64 - 10_000.0) * 2.7e-4)
            .collect();
        for b in [0.0f64, 1.0, 2.0, -1.0, -2.0] {
            r.extend([b, b.next_up(), b.next_down()]);
        }
        r.extend((0..2000).map(|k| 1001.0 - (999.0 + k as f64 * 1.37e-3)));
        r
    }

    /// `lanes` gives `peskin4`'s bits at every offset of `r`, `N` at a time.
    fn matches_peskin4<const N: usize>(r: &[f64], lanes: impl Fn([f64; N]) -> [f64; N]) {
        for c in r.chunks(N) {
            let mut v = [0.0; N];
            v[..c.len()].copy_from_slice(c);
            for (x, g) in c.iter().zip(lanes(v)) {
                assert_eq!(g.to_bits(), peskin4(*x).to_bits(), "at {x}");
            }
        }
    }

    /// The lane version gives `peskin4`'s bits at every offset, the breakpoints, their
    /// neighbours and beyond the support included.
    #[test]
    fn peskin4_lanes_matches_peskin4_bit_for_bit() {
        matches_peskin4::<5>(&offsets(), peskin4_lanes);
    }

    /// The AVX-512 version gives `peskin4`'s bits at the same offsets and a few special
    /// values.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn peskin4_x8_matches_peskin4_bit_for_bit() {
        if !std::is_x86_feature_detected!("avx512f") {
            eprintln!("no AVX-512F on this CPU: peskin4_x8 not checked");
            return;
        }
        let mut r = offsets();
        r.extend([f64::NAN, f64::INFINITY, -0.0, 1e-300, -3.0]);
        // SAFETY: checked above
        matches_peskin4::<8>(&r, |v| unsafe { peskin4_x8(v) });
    }

    /// The AVX2 version gives `peskin4`'s bits at the same offsets and special values.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn peskin4_x4_matches_peskin4_bit_for_bit() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: peskin4_x4 not checked");
            return;
        }
        let mut r = offsets();
        r.extend([f64::NAN, f64::INFINITY, -0.0, 1e-300, -3.0]);
        // SAFETY: checked above
        matches_peskin4::<4>(&r, |v| unsafe { peskin4_x4(v) });
    }

    #[test]
    fn kernels_are_continuous_at_their_breakpoints() {
        for (f, b) in [
            (peskin4 as fn(f64) -> f64, 1.0),
            (peskin4, 2.0),
            (roma3, 0.5),
            (roma3, 1.5),
        ] {
            assert!((f(b - 1e-9) - f(b + 1e-9)).abs() < 1e-6, "jump at {b}");
        }
    }
}
