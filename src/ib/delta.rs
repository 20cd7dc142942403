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

/// Cubic B-spline weight used by the moving-least-squares kernel, of `q = |r| / h`:
/// `2/3 - 4q^2 + 4q^3` for q <= 1/2, `4/3 (1 - q)^3` for 1/2 < q < 1, else 0.
/// Smooth (C2), compact, positive inside its support.
#[inline]
pub fn cubic_spline(r: f64, h: f64) -> f64 {
    let q = r.abs() / h;
    if q <= 0.5 {
        2.0 / 3.0 - 4.0 * q * q + 4.0 * q * q * q
    } else if q < 1.0 {
        let s = 1.0 - q;
        4.0 / 3.0 * s * s * s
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
        assert!((cubic_spline(0.5 - 1e-9, 1.0) - cubic_spline(0.5 + 1e-9, 1.0)).abs() < 1e-8);
    }
}
