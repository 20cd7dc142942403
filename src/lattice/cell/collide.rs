//! The BGK and TRT collisions with Guo forcing over lanes ([`collide_bgk`],
//! [`collide_trt`], and [`collide_cell`] for one node), their per-step constants
//! ([`Collision`], [`Trt`]) and the forcing modes, the operators `collide_bgk` and
//! `collide_trt` of `shaders/cell.wgsl`.

use super::{moments_paired, Lane, Moments};
use crate::lattice::{trt_rates, Real, Q};

/// No force at all: the Guo term is skipped.
pub const MODE_NONE: u8 = 0;
/// The uniform body force only.
pub const MODE_UNIFORM: u8 = 1;
/// Uniform body force plus the per-node field `force[2 n + c]`.
pub const MODE_FIELD: u8 = 2;

/// The forcing mode of a node under uniform force `body` alone: [`MODE_NONE`] where
/// it is zero.
pub fn base_mode<R: Real>(body: [R; 2]) -> u8 {
    if body[0].to_f64() == 0.0 && body[1].to_f64() == 0.0 {
        MODE_NONE
    } else {
        MODE_UNIFORM
    }
}

/// Per-step collision constants, in the backend's precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision<R> {
    /// 1 / tau.
    pub omega: R,
    /// Guo prefactor 1 - 1/(2 tau).
    pub guo: R,
    /// Uniform body force (domain), added to any per-node force.
    pub body: [R; 2],
}

impl<R: Real> Collision<R> {
    /// Constants for relaxation time `tau` and uniform body force `body`.
    pub fn new(tau: f64, body: [f64; 2]) -> Self {
        Self {
            omega: R::from_f64(1.0 / tau),
            guo: R::from_f64(1.0 - 0.5 / tau),
            body: [R::from_f64(body[0]), R::from_f64(body[1])],
        }
    }
    /// The forcing mode a node without a per-node force uses.
    pub fn base_mode(&self) -> u8 {
        base_mode(self.body)
    }
}

/// Whether `cp` relaxes at omega = 1 exactly (tau = 1, the paper's), where the
/// collision skips the populations' own share: `f_out = f_eq + S`.
#[inline(always)]
pub fn unit_omega<R: Real>(cp: &Collision<R>) -> bool {
    cp.omega.to_f64() == 1.0
}

/// BGK collision with Guo forcing of one node's shifted populations `g` under total
/// force `f` (ignored when `MODE == MODE_NONE`). Same operator as
/// [`crate::lattice::collide_shifted`] (see [`collide_bgk`]).
#[inline(always)]
pub fn collide_cell<R: Real, const MODE: u8>(g: &[R; Q], cp: &Collision<R>, f: [R; 2]) -> [R; Q] {
    if unit_omega(cp) {
        collide_bgk::<R, R, MODE, true>(*g, cp.omega, cp.guo, f)
    } else {
        collide_bgk::<R, R, MODE, false>(*g, cp.omega, cp.guo, f)
    }
}

/// [`collide_cell`] over lanes: the one place the bulk's arithmetic is written, so the
/// scalar, the autovectorised and the explicit vector kernels give the same bits
/// (`UNIT`: omega == 1, see [`unit_omega`]; the caller picks it from omega).
///
/// The relaxation is folded into the equilibrium: `out_i = (1 - omega) g_i +
/// omega f^eq_i + S_i` with the scalar factors `omega w_i`, `omega 4.5 w_i`,
/// `omega 3 w_i` (and `guo w_i` for `S_i`) computed once, and `rho u = j + F/2` used
/// as it is (`rho (e.u)^2 = (e.j') (e.u)`), so that a node without force costs 49
/// vector operations at omega = 1 and 58 otherwise (19 of them fused
/// multiply-adds), with force 15 more.
#[inline(always)]
pub fn collide_bgk<R: Real, L: Lane<R>, const MODE: u8, const UNIT: bool>(
    g: [L; Q],
    omega: R,
    guo: R,
    f: [L; 2],
) -> [L; Q] {
    let k = |v: f64| R::from_f64(v);
    let c = |v: f64| L::splat(R::from_f64(v));
    let s = |v: R| L::splat(v);
    let [g0, g1, g2, g3, g4, g5, g6, g7, g8] = g;
    // partial sums by the sign of e_x and e_y
    let px = (g1 + g5) + g8;
    let mx = (g3 + g6) + g7;
    let py = (g2 + g5) + g6;
    let my = (g4 + g7) + g8;
    let drho = (px + mx) + ((g0 + g2) + g4);
    let (jx, jy) = (px - mx, py - my);
    let rho = c(1.0) + drho;
    let inv = c(1.0) / rho;
    // rho u = j + F/2
    let (rx, ry) = if MODE == MODE_NONE {
        (jx, jy)
    } else {
        (f[0].mul_add(c(0.5), jx), f[1].mul_add(c(0.5), jy))
    };
    let (ux, uy) = (rx * inv, ry * inv);
    let u2 = ux.mul_add(ux, uy * uy);
    // omega w_i [drho - 1.5 rho u.u]
    let base = (rho * c(-1.5)).mul_add(u2, drho);
    let (w0, w1, w5) = (k(4.0 / 9.0), k(1.0 / 9.0), k(1.0 / 36.0));
    let mut eq0 = s(omega * w0) * base;
    let mut b1 = s(omega * w1) * base;
    let mut b5 = s(omega * w5) * base;
    // per pair of opposite directions: A (even in e) and B (odd), eq = A +- B with
    // A = b + omega 4.5 w (e.j')(e.u) and B = omega 3 w (e.j')
    let (h1, t1) = (s(omega * k(0.5)), s(omega * k(1.0 / 3.0)));
    let (h5, t5) = (s(omega * k(0.125)), s(omega * k(1.0 / 12.0)));
    let (up, um) = (ux + uy, uy - ux); // e5 = -e7, e6 = -e8
    let (rp, rm) = (rx + ry, ry - rx);
    let (qx, qy, qp, qm, bx, by, bp, bm);
    if MODE == MODE_NONE {
        (qx, qy, qp, qm) = (rx * h1, ry * h1, rp * h5, rm * h5);
        (bx, by, bp, bm) = (t1 * rx, t1 * ry, t5 * rp, t5 * rm);
    } else {
        // Guo: S_i = guo w_i [3 e.F - 3 u.F + 9 (e.u)(e.F)], split the same way:
        // -3 guo w u.F into b, 9 guo w (e.u)(e.F) into A, 3 guo w e.F into B
        let (fx, fy) = (f[0], f[1]);
        let (fp, fm) = (fx + fy, fy - fx);
        let uf = ux.mul_add(fx, uy * fy);
        let (gw0, gw1, gw5) = (guo * w0, guo * w1, guo * w5);
        eq0 = uf.mul_add(s(gw0 * k(-3.0)), eq0);
        b1 = uf.mul_add(s(gw1 * k(-3.0)), b1);
        b5 = uf.mul_add(s(gw5 * k(-3.0)), b5);
        let (n1, n5) = (s(gw1 * k(9.0)), s(gw5 * k(9.0)));
        (qx, qy) = (rx.mul_add(h1, fx * n1), ry.mul_add(h1, fy * n1));
        (qp, qm) = (rp.mul_add(h5, fp * n5), rm.mul_add(h5, fm * n5));
        let (s1, s5) = (s(gw1 * k(3.0)), s(gw5 * k(3.0)));
        (bx, by) = (fx.mul_add(s1, t1 * rx), fy.mul_add(s1, t1 * ry));
        (bp, bm) = (fp.mul_add(s5, t5 * rp), fm.mul_add(s5, t5 * rm));
    }
    let ax = ux.mul_add(qx, b1);
    let ay = uy.mul_add(qy, b1);
    let ap = up.mul_add(qp, b5);
    let am = um.mul_add(qm, b5);
    let eq = [
        eq0,
        ax + bx,
        ay + by,
        ax - bx,
        ay - by,
        ap + bp,
        am + bm,
        ap - bp,
        am - bm,
    ];
    if UNIT {
        eq
    } else {
        let keep = s(k(1.0) - omega);
        std::array::from_fn(|i| g[i].mul_add(keep, eq[i]))
    }
}

/// Per-step TRT constants, in the backend's precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trt<R> {
    /// Even rate omega+ = 1 / tau.
    pub op: R,
    /// Odd rate omega- = 1 / (1/2 + magic / (tau - 1/2)).
    pub om: R,
    /// Even Guo prefactor 1 - omega+/2.
    pub gp: R,
    /// Odd Guo prefactor 1 - omega-/2.
    pub gm: R,
    /// Uniform body force (domain), added to any per-node force.
    pub body: [R; 2],
}

impl<R: Real> Trt<R> {
    /// Constants for relaxation time `tau`, magic parameter `magic` and body force.
    pub fn new(tau: f64, magic: f64, body: [f64; 2]) -> Self {
        let (op, om) = trt_rates(tau, magic);
        Self {
            op: R::from_f64(op),
            om: R::from_f64(om),
            gp: R::from_f64(1.0 - 0.5 * op),
            gm: R::from_f64(1.0 - 0.5 * om),
            body: [R::from_f64(body[0]), R::from_f64(body[1])],
        }
    }
    /// The forcing mode a node without a per-node force uses.
    pub fn base_mode(&self) -> u8 {
        base_mode(self.body)
    }
}

/// TRT collision with Guo forcing of one node's shifted populations `g` under total
/// force `f` (ignored when `MODE == MODE_NONE`), over lanes as [`collide_bgk`] (the
/// operations of the scalar form lane by lane, none fused).
#[inline(always)]
pub fn collide_trt<R: Real, L: Lane<R>, const MODE: u8>(
    g: [L; Q],
    t: &Trt<R>,
    f: [L; 2],
) -> [L; Q] {
    let c = |v: f64| L::splat(R::from_f64(v));
    let s = |v: R| L::splat(v);
    let Moments { drho, jx, jy } = moments_paired::<R, L>(&g);
    let [g0, g1, g2, g3, g4, g5, g6, g7, g8] = g;
    let rho = c(1.0) + drho;
    let inv = c(1.0) / rho;
    let (ux, uy) = if MODE == MODE_NONE {
        (jx * inv, jy * inv)
    } else {
        let h = c(0.5);
        ((jx + h * f[0]) * inv, (jy + h * f[1]) * inv)
    };
    let (op, om) = (s(t.op), s(t.om));
    let half = c(0.5);
    let w0 = c(4.0 / 9.0);
    let w1 = c(1.0 / 9.0);
    let w5 = c(1.0 / 36.0);
    let base = drho - rho * c(1.5) * (ux * ux + uy * uy);
    let up = ux + uy; // e5, -e7
    let um = uy - ux; // e6, -e8
                      // Per pair (i, opp i) along e with eq = w (A +- B): the even deviation
                      // (g_i + g_j)/2 - w A relaxes at op, the odd one (g_i - g_j)/2 - w B at om.
    let pair = |gi: L, gj: L, w: L, eu: L| -> (L, L) {
        let a = base + c(4.5) * rho * eu * eu;
        let b = c(3.0) * rho * eu;
        let ne = op * ((gi + gj) * half - w * a);
        let no = om * ((gi - gj) * half - w * b);
        (gi - ne - no, gj - ne + no)
    };
    let (o1, o3) = pair(g1, g3, w1, ux);
    let (o2, o4) = pair(g2, g4, w1, uy);
    let (o5, o7) = pair(g5, g7, w5, up);
    let (o6, o8) = pair(g6, g8, w5, um);
    let o0 = g0 - op * (g0 - w0 * base);
    if MODE == MODE_NONE {
        return [o0, o1, o2, o3, o4, o5, o6, o7, o8];
    }
    // S+ = gp w [9 (e.u)(e.F) - 3 u.F], S- = gm w 3 e.F
    let (fx, fy) = (f[0], f[1]);
    let uf = c(-3.0) * (ux * fx + uy * fy);
    let nine = c(9.0);
    let three = c(3.0);
    let (fp, fm) = (fx + fy, fy - fx);
    let (gp, gm) = (s(t.gp), s(t.gm));
    let (ep1, ep5) = (gp * w1, gp * w5);
    let (eo1, eo5) = (gm * w1 * three, gm * w5 * three);
    let sx = ep1 * (uf + nine * ux * fx);
    let sy = ep1 * (uf + nine * uy * fy);
    let sp = ep5 * (uf + nine * up * fp);
    let sm = ep5 * (uf + nine * um * fm);
    [
        o0 + gp * w0 * uf,
        o1 + (sx + eo1 * fx),
        o2 + (sy + eo1 * fy),
        o3 + (sx - eo1 * fx),
        o4 + (sy - eo1 * fy),
        o5 + (sp + eo5 * fp),
        o6 + (sm + eo5 * fm),
        o7 + (sp - eo5 * fp),
        o8 + (sm - eo5 * fm),
    ]
}
