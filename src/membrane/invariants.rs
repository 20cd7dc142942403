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
    let seg = |e: usize| (x[e], x[super::next(e, n)]);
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

/// Check a starting configuration against the domain: every vertex at least `margin`
/// from walls and solid nodes (a solid node is the unit square around it; a wall edge
/// lies half a spacing beyond the last node), no vertex of a capsule inside another
/// capsule, and vertices of different capsules at least one spacing apart.
pub fn check_placement(
    caps: &[Capsule],
    domain: &crate::domain::Domain,
    margin: f64,
) -> Result<(), MembraneError> {
    use crate::domain::{EdgeBc, Side};
    let px = domain.edge(Side::Left) == EdgeBc::Periodic;
    let py = domain.edge(Side::Bottom) == EdgeBc::Periodic;
    let err = |capsule: usize, reason: String| Err(MembraneError::Placement { capsule, reason });
    for (k, c) in caps.iter().enumerate() {
        for (v, p) in c.x.iter().enumerate() {
            let (lo, hix, hiy) = (
                -0.5 + margin,
                domain.nx as f64 - 0.5 - margin,
                domain.ny as f64 - 0.5 - margin,
            );
            if (!px && (p[0] < lo || p[0] > hix)) || (!py && (p[1] < lo || p[1] > hiy)) {
                return err(k, format!("vertex {v} at ({:.2}, {:.2}) is within {margin} dx of a domain wall or outside", p[0], p[1]));
            }
            let r = margin + 0.5;
            for iy in (p[1] - r).floor() as i64..=(p[1] + r).ceil() as i64 {
                for ix in (p[0] - r).floor() as i64..=(p[0] + r).ceil() as i64 {
                    let wrapi = |i: i64, n: usize, per: bool| {
                        if (0..n as i64).contains(&i) {
                            Some(i as usize)
                        } else if per {
                            Some(i.rem_euclid(n as i64) as usize)
                        } else {
                            None
                        }
                    };
                    let (Some(x), Some(y)) = (wrapi(ix, domain.nx, px), wrapi(iy, domain.ny, py))
                    else {
                        continue;
                    };
                    if !domain.solid[domain.idx(x, y)] {
                        continue;
                    }
                    // distance from the vertex to the node's unit square
                    let dx = ((p[0] - ix as f64).abs() - 0.5).max(0.0);
                    let dy = ((p[1] - iy as f64).abs() - 0.5).max(0.0);
                    if dx.hypot(dy) < margin {
                        return err(
                            k,
                            format!("vertex {v} is within {margin} dx of solid node ({x}, {y})"),
                        );
                    }
                }
            }
        }
    }
    for a in 0..caps.len() {
        for b in 0..caps.len() {
            if a == b {
                continue;
            }
            for (v, p) in caps[a].x.iter().enumerate() {
                if inside(&caps[b].x, *p) {
                    return err(a, format!("vertex {v} lies inside capsule {b}"));
                }
                if b > a {
                    for q in &caps[b].x {
                        if norm(sub(*p, *q)) < 1.0 {
                            return err(
                                a,
                                format!("vertex {v} is closer than 1 dx to capsule {b}"),
                            );
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// Point-in-polygon by the crossing number.
fn inside(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = poly.len();
    let mut c = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[super::next(i, n)]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}
