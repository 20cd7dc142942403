//! One-dimensional regularised delta functions. A 2D weight is the tensor product
//! `phi(x - X) phi(y - Y)` in lattice units (dx = 1).
//!
//! Both kernels satisfy the zeroth and first discrete moment conditions exactly at
//! every offset, `sum_j phi(r - j) = 1` and `sum_j (r - j) phi(r - j) = 0`, plus
//! `sum_j phi(r - j)^2 = C` (3/8 for Peskin's 4-point, 1/2 for Roma's 3-point),
//! which makes the interpolation shift-invariant in its smoothing.

/// Peskin's classic 4-point function (the "cosine-free" one, Peskin 2002, eq. 6.27),
/// support |r| < 2: `(3 - 2a + q(a)) / 8` for `a = |r| < 1`, `(5 - 2a - q(a - 1)) / 8`
/// for `1 <= a < 2`, with [`peskin4_root`] `q` (the radicands `1 + 4a - 4a^2` and
/// `-7 + 12a - 4a^2` of eq. 6.27 are both `1 + 4s(1 - s)`, at `s = a` and `s = a - 1`).
#[inline]
pub fn peskin4(r: f64) -> f64 {
    let a = r.abs();
    if a < 1.0 {
        (3.0 - 2.0 * a + peskin4_root(a)) / 8.0
    } else if a < 2.0 {
        (5.0 - 2.0 * a - peskin4_root(a - 1.0)) / 8.0
    } else {
        0.0
    }
}

/// `sqrt(1 + 4 s (1 - s))`, the square root of [`peskin4`] at `s` in [0, 1]. Written
/// so that `s` and `1 - s` give the same bits where both are exact: the four nodes
/// of a support share one root ([`peskin4_axis`]).
#[inline(always)]
pub fn peskin4_root(s: f64) -> f64 {
    radicand(s).sqrt()
}

/// `1 + 4 s (1 - s)`, [`peskin4_root`]'s radicand.
#[inline(always)]
fn radicand(s: f64) -> f64 {
    1.0 + 4.0 * (s * (1.0 - s))
}

/// [`peskin4`] at the four offsets `d0 + j` (j = 0..4) of a whole support, `d0` in
/// (-2, -1), given the support's root `q = peskin4_root(d0 + 2)`: the same bits as
/// `peskin4(d0 + j)` wherever `d0 + j`, `d0 + 2` and `1 - (d0 + 2)` are exact (offsets
/// `i - c` of a point `c >= 1`, multiples of its ulp): each node's own root is `q`
/// then (at `s = d0 + 2` or `s = -1 - d0 = 1 - (d0 + 2)`). One square root per support
/// in place of four; [`peskin4_roots`] takes the two of a point at once.
#[inline(always)]
pub fn peskin4_axis(d0: f64, q: f64) -> [f64; 4] {
    // |d_j|: the outer, inner, inner and outer node
    let a = [-d0, -(d0 + 1.0), d0 + 2.0, d0 + 3.0];
    [
        (5.0 - 2.0 * a[0] - q) * 0.125,
        (3.0 - 2.0 * a[1] + q) * 0.125,
        (3.0 - 2.0 * a[2] + q) * 0.125,
        (5.0 - 2.0 * a[3] - q) * 0.125,
    ]
}

/// [`peskin4_root`] of both axes' `s` in one instruction where the CPU has vectors of
/// two doubles (the same bits: a square root is correctly rounded either way).
#[inline(always)]
pub fn peskin4_roots(s: [f64; 2]) -> [f64; 2] {
    let r = s.map(radicand);
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; two values in, two out
        unsafe {
            let v = _mm_sqrt_pd(_mm_loadu_pd(r.as_ptr()));
            let mut out = [0.0; 2];
            _mm_storeu_pd(out.as_mut_ptr(), v);
            out
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    r.map(f64::sqrt)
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

    /// The axis form gives `peskin4`'s bits at the four offsets of whole supports, for
    /// points across the lattice (near the origin and far from it, near nodes and
    /// between them), and sums to one within rounding. A root taken from `1 - s` where
    /// that is not exact would show in the bits.
    #[test]
    fn peskin4_axis_matches_peskin4_bit_for_bit() {
        let mut cs: Vec<f64> = (0..20_000).map(|k| 1.0 + k as f64 * 0.0731).collect();
        cs.extend((0..2000).map(|k| 1500.0 + 1e-9 * k as f64));
        cs.extend((1..2000).map(|k| 37.0 - 1e-12 * k as f64));
        let mut tested = 0;
        for c in cs {
            let i0 = (c - 2.0).ceil();
            if (c + 2.0).floor() - i0 != 3.0 {
                continue; // on a node: not a whole support of four
            }
            let d0 = i0 - c;
            let [q, _] = peskin4_roots([d0 + 2.0, 0.5]);
            let w = peskin4_axis(d0, q);
            for (j, w) in w.iter().enumerate() {
                let want = peskin4(d0 + j as f64);
                assert_eq!(w.to_bits(), want.to_bits(), "c {c}, node {j}");
            }
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15, "c {c}");
            tested += 1;
        }
        assert!(tested > 20_000);
    }

    /// Both branches' radicand form is eq. 6.27's, to rounding.
    #[test]
    fn peskin4_is_eq_6_27() {
        for k in 0..4000 {
            let a = k as f64 * 5e-4;
            let want = if a < 1.0 {
                (3.0 - 2.0 * a + (1.0 + 4.0 * a - 4.0 * a * a).sqrt()) / 8.0
            } else {
                (5.0 - 2.0 * a - (-7.0 + 12.0 * a - 4.0 * a * a).max(0.0).sqrt()) / 8.0
            };
            assert!((peskin4(a) - want).abs() < 1e-15, "at {a}");
            assert_eq!(peskin4(-a), peskin4(a));
        }
        assert_eq!(peskin4(2.0), 0.0);
        assert_eq!(peskin4(-3.5), 0.0);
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
