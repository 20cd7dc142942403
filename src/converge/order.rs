//! Observed order of convergence from the three finest runs of a setting, without an
//! exact solution: with spacings h1 > h2 > h3 (h = 1/d) and the differences between
//! successive runs e12 = |q(h1) - q(h2)|, e23 = |q(h2) - q(h3)|, the order p solves
//! `e12 / e23 = (h1^p - h2^p) / (h2^p - h3^p)` (for a constant refinement ratio r this
//! is `r^p`), found by bisection on [0.05, 8].

use super::capsules::{rms_diff, OBSERVABLES};
use super::{compare, Done, Setting};
use serde::Serialize;

/// Orders of one setting.
#[derive(Debug, Clone, Serialize)]
pub struct Order {
    /// The setting, as a label.
    pub setting: String,
    /// The three heights l used, coarsest first.
    pub ls: [usize; 3],
    /// Order of the fluid field (RMS difference between successive runs); None when
    /// the differences do not shrink as a power of h.
    pub field: Option<f64>,
    /// Orders of the capsule observables (x_cm/d, u_cm,x/u_max, stretch, Taylor D).
    pub capsules: Option<[Option<f64>; 4]>,
}

/// Solve `ratio = (h1^p - h2^p) / (h2^p - h3^p)` for p in [0.05, 8].
pub fn observed_order(h: [f64; 3], e12: f64, e23: f64) -> Option<f64> {
    if !(e12 > 0.0 && e23 > 0.0 && e12.is_finite() && e23.is_finite()) {
        return None;
    }
    let target = e12 / e23;
    let f = |p: f64| (h[0].powf(p) - h[1].powf(p)) / (h[1].powf(p) - h[2].powf(p)) - target;
    let (mut lo, mut hi) = (0.05, 8.0);
    if f(lo) > 0.0 || f(hi) < 0.0 {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The orders of every setting run at three or more heights (the three finest).
pub(crate) fn orders(done: &[Done], settings: &[Setting]) -> Vec<Order> {
    let mut out = Vec::new();
    for s in settings {
        let mut runs: Vec<&Done> = done
            .iter()
            .filter(|d| d.row.setting == *s && d.row.failure.is_none())
            .collect();
        runs.sort_by_key(|d| d.row.l);
        runs.dedup_by_key(|d| d.row.l);
        if runs.len() < 3 {
            continue;
        }
        let r = &runs[runs.len() - 3..];
        let h = [r[0], r[1], r[2]].map(|d| 1.0 / d.row.d as f64);
        let field = match (&r[0].fields, &r[1].fields, &r[2].fields) {
            (Some(a), Some(b), Some(c)) => {
                let e12 = compare(&r[0].res, a, &r[1].res, b).0;
                let e23 = compare(&r[1].res, b, &r[2].res, c).0;
                observed_order(h, e12, e23)
            }
            _ => None,
        };
        let capsules = match (&r[0].series, &r[1].series, &r[2].series) {
            (Some(a), Some(b), Some(c)) => Some(std::array::from_fn(|j| {
                let _ = OBSERVABLES[j];
                observed_order(h, rms_diff(a, b, j), rms_diff(b, c, j))
            })),
            _ => None,
        };
        out.push(Order {
            setting: s.label(),
            ls: [r[0].row.l, r[1].row.l, r[2].row.l],
            field,
            capsules,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_order_for_unequal_ratios() {
        for p in [1.0, 2.0, 3.3] {
            let h = [1.0 / 10.0, 1.0 / 16.0, 1.0 / 30.0];
            let q = |h: f64| 1.0 + 0.7 * h.powf(p);
            let got = observed_order(h, q(h[0]) - q(h[1]), q(h[1]) - q(h[2])).unwrap();
            assert!((got - p).abs() < 1e-9, "p = {p}: got {got}");
        }
        // differences that grow under refinement have no order
        assert!(observed_order([0.1, 0.05, 0.025], 1e-3, 2e-3).is_none());
    }
}
