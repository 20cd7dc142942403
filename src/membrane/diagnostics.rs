//! Per-capsule diagnostics: centre of mass and its velocity, perimeter stretch,
//! area ratio and Taylor deformation.

use super::capsule::{polygon_area, Capsule};
use serde::Serialize;

/// Diagnostics of one capsule at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CapsuleDiagnostics {
    /// Centre of mass (mean of the equal-mass vertices).
    pub centre: [f64; 2],
    /// Velocity of the centre of mass (mean vertex velocity).
    pub velocity: [f64; 2],
    /// Perimeter stretch (P - P0) / P0.
    pub stretch: f64,
    /// Area ratio A / A0.
    pub area_ratio: f64,
    /// Taylor deformation (L - B)/(L + B), L and B the axes of the ellipse with the
    /// same second moments of area as the enclosed region.
    pub taylor: f64,
    /// Angle of the long axis to +x, radians in (-pi/2, pi/2].
    pub orientation: f64,
}

/// Compute the diagnostics of `c`.
pub fn diagnose(c: &Capsule) -> CapsuleDiagnostics {
    let n = c.nv() as f64;
    let mut centre = [0.0; 2];
    let mut velocity = [0.0; 2];
    for (x, v) in c.x.iter().zip(&c.v) {
        centre[0] += x[0];
        centre[1] += x[1];
        velocity[0] += v[0];
        velocity[1] += v[1];
    }
    centre = [centre[0] / n, centre[1] / n];
    velocity = [velocity[0] / n, velocity[1] / n];
    let area = c.area();
    let (taylor, orientation) = taylor_deformation(&c.x, centre);
    CapsuleDiagnostics {
        centre,
        velocity,
        stretch: (c.perimeter() - c.rest.perimeter0) / c.rest.perimeter0,
        area_ratio: area / c.rest.area0,
        taylor,
        orientation,
    }
}

/// Taylor deformation and orientation of a polygon from its area inertia tensor
/// about its area centroid. `origin` is any nearby point (for round-off).
pub fn taylor_deformation(x: &[[f64; 2]], origin: [f64; 2]) -> (f64, f64) {
    let n = x.len();
    let a = polygon_area(x);
    let (mut cx, mut cy, mut ixx, mut iyy, mut ixy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (x0, y0) = (x[i][0] - origin[0], x[i][1] - origin[1]);
        let j = (i + 1) % n;
        let (x1, y1) = (x[j][0] - origin[0], x[j][1] - origin[1]);
        let cr = x0 * y1 - x1 * y0;
        cx += (x0 + x1) * cr;
        cy += (y0 + y1) * cr;
        ixx += (x0 * x0 + x0 * x1 + x1 * x1) * cr;
        iyy += (y0 * y0 + y0 * y1 + y1 * y1) * cr;
        ixy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cr;
    }
    let (cx, cy) = (cx / (6.0 * a), cy / (6.0 * a));
    // second moments about the centroid: int (x - c)(x - c)^T dA
    let sxx = ixx / 12.0 - a * cx * cx;
    let syy = iyy / 12.0 - a * cy * cy;
    let sxy = ixy / 24.0 - a * cx * cy;
    let tr = 0.5 * (sxx + syy);
    let det = (0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy).sqrt();
    let (l1, l2) = (tr + det, (tr - det).max(0.0));
    // ellipse: int x^2 dA = pi a^3 b / 4 along its axis, so L/B = sqrt(l1 / l2)
    let (sl, sb) = (l1.sqrt(), l2.sqrt());
    let orientation = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    ((sl - sb) / (sl + sb), orientation)
}
