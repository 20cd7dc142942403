//! Moving-least-squares shape functions (Vanella & Balaras, J. Comput. Phys. 228,
//! 2009). For a point X and its fluid support nodes x_k, with the shifted linear basis
//! `p(x) = [1, x - X, y - Y]` and weights `W_k = w(x_k - X) w(y_k - Y)` (cubic
//! B-spline of half-width [`SUPPORT`]), the moment matrix `A = sum_k W_k p_k p_k^T`
//! (3x3) gives the shape functions `phi_k = p(X)^T A^{-1} W_k p_k = W_k (A^{-1} p_k)_0`.
//! They reproduce every linear field exactly: `sum phi_k = 1`, `sum phi_k (x_k - X) =
//! 0`, `sum phi_k (y_k - Y) = 0`. They may be slightly negative away from the point.

use super::{delta::cubic_spline, Candidate};
use nalgebra::{Matrix3, Vector3};

/// Half-width of the weight function in lattice spacings: nodes within 2 dx along
/// both axes (a 4x4 block, 3x3 when the point sits on a node).
pub const SUPPORT: f64 = 2.0;

/// Fill `w` with the shape function of each candidate (same order). Falls back to the
/// normalised weight function when the moment matrix is singular (fewer than three
/// non-collinear nodes left).
pub(crate) fn shape_functions(cand: &[Candidate], w: &mut Vec<f64>) {
    w.clear();
    let mut a = Matrix3::<f64>::zeros();
    let mut wk = Vec::with_capacity(cand.len());
    for c in cand {
        let q = cubic_spline(c.dx, SUPPORT) * cubic_spline(c.dy, SUPPORT);
        let p = Vector3::new(1.0, c.dx, c.dy);
        a += q * p * p.transpose();
        wk.push(q);
    }
    // Relative conditioning test: the determinant of a well-posed fit is of order
    // (sum W)^3 times the squared spread of the nodes (~1).
    let sw: f64 = wk.iter().sum();
    let inv = if a.determinant().abs() > 1e-10 * sw.powi(3) {
        a.try_inverse()
    } else {
        None
    };
    match inv {
        Some(inv) => {
            let row = inv.row(0);
            for (c, q) in cand.iter().zip(&wk) {
                w.push(q * (row[0] + row[1] * c.dx + row[2] * c.dy));
            }
        }
        None => {
            for q in &wk {
                w.push(if sw > 0.0 { q / sw } else { 0.0 });
            }
        }
    }
}
