//! Moving-least-squares shape functions (Vanella & Balaras, J. Comput. Phys. 228,
//! 2009). For a point X and its fluid support nodes x_k, with the shifted linear basis
//! `p(x) = [1, x - X, y - Y]` and weights `W_k = w(x_k - X) w(y_k - Y)` (cubic
//! B-spline of half-width [`SUPPORT`]), the moment matrix `A = sum_k W_k p_k p_k^T`
//! (3x3) gives the shape functions `phi_k = p(X)^T A^{-1} W_k p_k = W_k (A^{-1} p_k)_0`.
//! They reproduce every linear field exactly: `sum phi_k = 1`, `sum phi_k (x_k - X) =
//! 0`, `sum phi_k (y_k - Y) = 0`. They may be slightly negative away from the point.

use super::Candidate;
use nalgebra::{Matrix3, Vector3};

/// Half-width of the weight function in lattice spacings: nodes within 2 dx along
/// both axes (a 4x4 block, 3x3 when the point sits on a node).
pub const SUPPORT: f64 = 2.0;

/// Fill `w` with the shape function of each candidate (same order); `Candidate::w`
/// holds the weight function `W_k` there. Falls back to the
/// normalised weight function when the moment matrix is singular (fewer than three
/// non-collinear nodes left).
pub(crate) fn shape_functions(cand: &[Candidate], w: &mut Vec<f64>) {
    w.clear();
    // the six distinct moments of the symmetric 3x3 matrix
    let (mut s0, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for c in cand {
        let q = c.w;
        s0 += q;
        sx += q * c.dx;
        sy += q * c.dy;
        sxx += q * c.dx * c.dx;
        sxy += q * c.dx * c.dy;
        syy += q * c.dy * c.dy;
    }
    let a = Matrix3::new(s0, sx, sy, sx, sxx, sxy, sy, sxy, syy);
    // Relative conditioning test: the determinant of a well-posed fit is of order
    // (sum W)^3 times the squared spread of the nodes (~1).
    let inv = if a.determinant().abs() > 1e-10 * s0.powi(3) {
        a.try_inverse()
    } else {
        None
    };
    match inv {
        Some(inv) => {
            let row = Vector3::new(inv[(0, 0)], inv[(0, 1)], inv[(0, 2)]);
            for c in cand {
                w.push(c.w * (row[0] + row[1] * c.dx + row[2] * c.dy));
            }
        }
        None => {
            for c in cand {
                w.push(if s0 > 0.0 { c.w / s0 } else { 0.0 });
            }
        }
    }
}
