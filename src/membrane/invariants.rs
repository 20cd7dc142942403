//! Invariant checks after a step. Each failure is a [`MembraneError`] naming the
//! capsule and the invariant.

use super::capsule::{v2::*, Capsule};
use super::MembraneError;

/// Check `c` (index `capsule`): finite positions, no vertex moved more than
/// `max_disp` since `prev` (if given), |A/A0 - 1| <= `max_area_error`, and (when
/// `intersections`) no two non-adjacent elements cross.
pub fn check(
    c: &Capsule,
    capsule: usize,
    prev: Option<&[[f64; 2]]>,
    max_disp: f64,
    max_area_error: f64,
    intersections: bool,
) -> Result<(), MembraneError> {
    for (v, p) in c.x.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(MembraneError::NonFinite { capsule, vertex: v });
        }
    }
    if let Some(prev) = prev {
        for (v, (a, b)) in c.x.iter().zip(prev).enumerate() {
            let d = norm(sub(*a, *b));
            if d > max_disp {
                return Err(MembraneError::VertexJump {
                    capsule,
                    vertex: v,
                    distance: d,
                    limit: max_disp,
                });
            }
        }
    }
    let ratio = c.area() / c.rest.area0;
    if (ratio - 1.0).abs() > max_area_error {
        return Err(MembraneError::AreaDrift {
            capsule,
            ratio,
            bound: max_area_error,
        });
    }
    if intersections {
        if let Some((a, b)) = self_intersection(&c.x) {
            return Err(MembraneError::SelfIntersection { capsule, a, b });
        }
    }
    Ok(())
}

/// The first pair of non-adjacent elements (a < b) of the closed chain `x` that
/// intersect, if any. Sweep over the elements sorted by their smallest x.
pub fn self_intersection(x: &[[f64; 2]]) -> Option<(usize, usize)> {
    let n = x.len();
    let seg = |e: usize| (x[e], x[(e + 1) % n]);
    let mut order: Vec<(f64, f64, usize)> = (0..n)
        .map(|e| {
            let (p, q) = seg(e);
            (p[0].min(q[0]), p[0].max(q[0]), e)
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
    let mut best: Option<(usize, usize)> = None;
    for i in 0..n {
        let (_, xmax, e) = order[i];
        for &(xmin2, _, f) in &order[i + 1..] {
            if xmin2 > xmax {
                break;
            }
            let (a, b) = (e.min(f), e.max(f));
            if b == a + 1 || (a == 0 && b == n - 1) {
                continue; // adjacent elements share a vertex
            }
            let (p1, p2) = seg(a);
            let (q1, q2) = seg(b);
            if segments_cross(p1, p2, q1, q2) && best.is_none_or(|bb| (a, b) < bb) {
                best = Some((a, b));
            }
        }
    }
    best
}

fn segments_cross(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d1 = cross(sub(p2, p1), sub(q1, p1));
    let d2 = cross(sub(p2, p1), sub(q2, p1));
    let d3 = cross(sub(q2, q1), sub(p1, q1));
    let d4 = cross(sub(q2, q1), sub(p2, q1));
    let strad = |a: f64, b: f64| (a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0);
    if strad(d1, d2) && strad(d3, d4) {
        return true;
    }
    // touching / collinear overlap counts as an intersection
    let on = |a: [f64; 2], b: [f64; 2], p: [f64; 2], d: f64| {
        d == 0.0
            && p[0] >= a[0].min(b[0])
            && p[0] <= a[0].max(b[0])
            && p[1] >= a[1].min(b[1])
            && p[1] <= a[1].max(b[1])
    };
    on(p1, p2, q1, d1) || on(p1, p2, q2, d2) || on(q1, q2, p1, d3) || on(q1, q2, p2, d4)
}
