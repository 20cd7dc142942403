//! `cell`: the per-node operators, the Rust side of `shaders/cell.wgsl` under its
//! names, the ones the CPU kernels run and the tests check: [`moments`] (and
//! [`moments_paired`]), [`velocity`], [`equilibrium`], [`guo`], [`neq_stress`] (and
//! its closed form [`neq_stress_closed`], what the CPU interpolation runs), the
//! collision constants ([`Collision`] for BGK, [`Trt`]) and the BGK and TRT
//! collisions with Guo forcing ([`collide_bgk`], [`collide_trt`]). Each is written
//! once over lanes ([`Lane`]: a scalar or a SIMD vector of the CPU backend), so that
//! the scalar, the autovectorised and the explicit vector kernels give the same bits;
//! the f64 forms of `lattice` ([`super::equilibrium`], [`super::moments_shifted`]...)
//! are these at `f64`. The collisions are the textbook operator (docs/PHYSICS.md)
//! rearranged for speed, in a fixed order: changing an order changes the last bits of
//! a run. Forcing modes ([`MODE_NONE`], [`MODE_UNIFORM`], [`MODE_FIELD`]) are const
//! parameters, so that a node without force skips the Guo terms at compile time.

mod collide;

pub use collide::{
    base_mode, collide_bgk, collide_cell, collide_trt, unit_omega, Collision, Trt, MODE_FIELD,
    MODE_NONE, MODE_UNIFORM,
};

use super::{Real, E, Q, W};

/// What the operators are written over: a scalar `R` or a vector of `R` lanes
/// (`backend::cpu`'s `simd`), with the four IEEE operations and the fused multiply-add lane by lane.
pub trait Lane<R: Real>:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    /// Every lane `r`.
    fn splat(r: R) -> Self;
    /// `self * a + b`, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

impl<R: Real> Lane<R> for R {
    #[inline(always)]
    fn splat(r: R) -> R {
        r
    }
    #[inline(always)]
    fn mul_add(self, a: R, b: R) -> R {
        Real::mul_add(self, a, b)
    }
}

/// Density deviation and momentum of one node's shifted populations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments<L> {
    /// `sum_i g_i = rho - 1`.
    pub drho: L,
    /// `sum_i g_i e_ix`.
    pub jx: L,
    /// `sum_i g_i e_iy`.
    pub jy: L,
}

/// `acc + x e` for a lattice velocity component (or product of two) `e` in
/// {-1, 0, 1}, without the product: `x` or `-x` is the product's exact value, and
/// where `e` is 0 the term is a zero, which leaves a sum started at +0 as it is (a
/// round-to-nearest sum that starts at +0 is never -0, and `a + (±0) = a` for every
/// other `a`). So the bits of the products written out, for finite `x`; with `e` a
/// constant the branch goes at compile time.
#[inline(always)]
fn term<R: Real, L: Lane<R>>(acc: L, x: L, e: i32) -> L {
    match e {
        0 => acc,
        1 => acc + x,
        -1 => acc - x,
        _ => acc + x * L::splat(R::from_f64(e as f64)),
    }
}

/// Moments as a running sum over `i = 0..8` from +0, the terms of `e_i = 0` left out
/// (see `term`: the bits of `sum_i g_i e_i` written out): the boundary nodes, the
/// fields, the interpolation and the open edges' convective rule.
#[inline(always)]
pub fn moments<R: Real, L: Lane<R>>(g: &[L; Q]) -> Moments<L> {
    let zero = L::splat(R::from_f64(0.0));
    let (mut drho, mut jx, mut jy) = (zero, zero, zero);
    for i in 0..Q {
        drho = drho + g[i];
        jx = term(jx, g[i], E[i][0]);
        jy = term(jy, g[i], E[i][1]);
    }
    Moments { drho, jx, jy }
}

/// Moments as pairwise sums with the velocity signs of the D2Q9 order written out
/// (shorter dependency chains): the TRT collision.
#[inline(always)]
pub fn moments_paired<R: Real, L: Lane<R>>(g: &[L; Q]) -> Moments<L> {
    let [g0, g1, g2, g3, g4, g5, g6, g7, g8] = *g;
    Moments {
        drho: ((g0 + g1) + (g2 + g3)) + ((g4 + g5) + (g6 + g7)) + g8,
        jx: (g1 - g3) + (g5 - g6) + (g8 - g7),
        jy: (g2 - g4) + (g5 + g6) - (g7 + g8),
    }
}

/// Velocity with Guo's half-force correction, `u = (j + F/2) / rho`.
#[inline(always)]
pub fn velocity<R: Real, L: Lane<R>>(m: Moments<L>, f: [L; 2]) -> [L; 2] {
    let c = |v: f64| L::splat(R::from_f64(v));
    let rho = c(1.0) + m.drho;
    [(m.jx + c(0.5) * f[0]) / rho, (m.jy + c(0.5) * f[1]) / rho]
}

/// Shifted equilibrium `f_i^eq - w_i` (paper eq. 2) from the density deviation
/// `drho = rho - 1` and the velocity `u`:
/// `w_i [drho + rho (3 e.u + 4.5 (e.u)^2 - 1.5 u.u)]`.
#[inline(always)]
pub fn equilibrium<R: Real, L: Lane<R>>(drho: L, u: [L; 2]) -> [L; Q] {
    let c = |v: f64| L::splat(R::from_f64(v));
    let rho = c(1.0) + drho;
    let uu = c(1.5) * (u[0] * u[0] + u[1] * u[1]);
    std::array::from_fn(|i| {
        let eu = c(E[i][0] as f64) * u[0] + c(E[i][1] as f64) * u[1];
        c(W[i]) * (drho + rho * (c(3.0) * eu + c(4.5) * eu * eu - uu))
    })
}

/// Guo forcing term (paper eq. 5) with its prefactor `pre = 1 - 1/(2 tau)`:
/// `pre w_i [3 (e_i - u) + 9 (e_i.u) e_i] . F`.
#[inline(always)]
pub fn guo<R: Real, L: Lane<R>>(u: [L; 2], f: [L; 2], pre: R) -> [L; Q] {
    let c = |v: f64| L::splat(R::from_f64(v));
    std::array::from_fn(|i| {
        let (ex, ey) = (c(E[i][0] as f64), c(E[i][1] as f64));
        let eu = ex * u[0] + ey * u[1];
        let cx = c(3.0) * (ex - u[0]) + c(9.0) * eu * ex;
        let cy = c(3.0) * (ey - u[1]) + c(9.0) * eu * ey;
        L::splat(pre * R::from_f64(W[i])) * (cx * f[0] + cy * f[1])
    })
}

/// The non-equilibrium second moment `sum_i (g_i - eq_i) e_ia e_ib` (xx, xy, yy) of
/// shifted populations `g` and their equilibrium `eq`: times `-(1 - 1/(2 tau))` the
/// viscous stress.
#[inline(always)]
pub fn neq_stress<R: Real, L: Lane<R>>(g: &[L; Q], eq: &[L; Q]) -> [L; 3] {
    let c = |v: f64| L::splat(R::from_f64(v));
    let mut s = [c(0.0); 3];
    for i in 0..Q {
        let (ex, ey) = (c(E[i][0] as f64), c(E[i][1] as f64));
        let ne = g[i] - eq[i];
        s[0] = s[0] + ne * ex * ex;
        s[1] = s[1] + ne * ex * ey;
        s[2] = s[2] + ne * ey * ey;
    }
    s
}

/// [`neq_stress`] of `g` and `equilibrium(m.drho, u)` (`m` the moments of `g`, `u`
/// its velocity) with the equilibrium's second moment in closed form: D2Q9's weights
/// make `sum_i w_i e_ia e_ib [drho + rho (3 e.u + 4.5 (e.u)^2 - 1.5 u.u)]` exactly
/// `drho/3 delta_ab + rho u_a u_b`, so this is
/// `sum_i g_i e_ia e_ib - drho/3 delta_ab - rho u_a u_b`: 16 additions in place of
/// nine equilibria, the same value to rounding (not the same bits).
#[inline(always)]
pub fn neq_stress_closed<R: Real, L: Lane<R>>(g: &[L; Q], m: Moments<L>, u: [L; 2]) -> [L; 3] {
    let c = |v: f64| L::splat(R::from_f64(v));
    let mut s = [c(0.0); 3];
    for i in 0..Q {
        let (ex, ey) = (E[i][0], E[i][1]);
        s[0] = term(s[0], g[i], ex * ex);
        s[1] = term(s[1], g[i], ex * ey);
        s[2] = term(s[2], g[i], ey * ey);
    }
    let rho = c(1.0) + m.drho;
    let third = m.drho * c(1.0 / 3.0);
    [
        s[0] - third - rho * u[0] * u[0],
        s[1] - rho * u[0] * u[1],
        s[2] - third - rho * u[1] * u[1],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{equilibrium, neq_stress};

    /// Density deviation and velocity with every product `g_i e_i` written out, the
    /// textbook sums (f64).
    fn moments_written_out(g: &[f64; Q], f: [f64; 2]) -> (f64, [f64; 2]) {
        let (mut drho, mut jx, mut jy) = (0.0, 0.0, 0.0);
        for i in 0..Q {
            drho += g[i];
            jx += g[i] * E[i][0] as f64;
            jy += g[i] * E[i][1] as f64;
        }
        let rho = 1.0 + drho;
        (drho, [(jx + 0.5 * f[0]) / rho, (jy + 0.5 * f[1]) / rho])
    }

    /// [`moments`] and [`velocity`] have the bits of the products written out, and
    /// [`neq_stress_closed`] is [`neq_stress`] of the equilibrium within rounding:
    /// populations of both signs, zeros of both signs, a fluid at rest (every velocity
    /// a zero, whose sign is where leaving a term out could show), and flows far from
    /// rest, where the closed form's `rho u u` is most of the second moment. The
    /// stress bound is four roundings of the sum of the terms' sizes (the largest
    /// difference here is about 6% of it), far below the equilibrium terms the closed
    /// form stands for (one off by a relative 1e-9 fails it).
    #[test]
    fn moments_and_closed_stress_match_the_textbook_sums() {
        let mut u = crate::test_rng::uniform(0x2545_f491_4f6c_dd1du64);
        let mut next = || u() - 0.5;
        let mut cases: Vec<([f64; Q], [f64; 2])> = (0..500)
            .map(|_| {
                let g = std::array::from_fn(|_| 0.02 * next());
                (g, [1e-4 * next(), 1e-4 * next()])
            })
            .collect();
        // a fast flow: the shifted equilibrium of drho = 0.01, u = (0.1, -0.05), plus
        // a small non-equilibrium part
        let eq = equilibrium(0.01, [0.1, -0.05]);
        cases.extend((0..100).map(|_| (eq.map(|e| e + 1e-4 * next()), [0.0; 2])));
        cases.push(([0.0; Q], [0.0; 2]));
        cases.push(([-0.0; Q], [-0.0, 0.0]));
        // opposite directions equal: no momentum, velocities zero
        let mut g = [0.01; Q];
        g[0] = -0.03;
        cases.push((g, [0.0, -0.0]));
        for (n, (g, f)) in cases.iter().enumerate() {
            let m = moments::<f64, f64>(g);
            let u = velocity(m, *f);
            let (drho, want_u) = moments_written_out(g, *f);
            assert_eq!(m.drho.to_bits(), drho.to_bits(), "case {n}: drho");
            for c in 0..2 {
                assert_eq!(u[c].to_bits(), want_u[c].to_bits(), "case {n}: u[{c}]");
            }
            let got = neq_stress_closed(g, m, u);
            let feq = equilibrium(drho, u);
            let want = neq_stress(g, &feq);
            let rho = 1.0 + drho;
            let scale = (0..Q).map(|i| g[i].abs() + feq[i].abs()).sum::<f64>()
                + rho.abs() * (u[0] * u[0] + u[1] * u[1])
                + drho.abs();
            let tol = 4.0 * f64::EPSILON * scale;
            for c in 0..3 {
                let d = (got[c] - want[c]).abs();
                assert!(
                    d <= tol,
                    "case {n}, stress {c}: {} against {} (tolerance {tol:e})",
                    got[c],
                    want[c]
                );
            }
        }
    }

    /// The f32 moments have the bits of the f32 products written out too (the open
    /// edges' convective rule runs them in the storage precision).
    #[test]
    fn f32_moments_match_the_products_written_out() {
        let mut u = crate::test_rng::uniform(0x5851_f42d_4c95_7f2du64);
        for n in 0..500 {
            let g: [f32; Q] = std::array::from_fn(|i| {
                let v = (0.02 * (u() - 0.5)) as f32;
                // zeros of both signs in some cases
                match (n % 7, i % 3) {
                    (0, 0) => 0.0,
                    (0, 1) => -0.0,
                    _ => v,
                }
            });
            let m = moments::<f32, f32>(&g);
            let (mut drho, mut jx, mut jy) = (0.0f32, 0.0f32, 0.0f32);
            for i in 0..Q {
                drho += g[i];
                jx += E[i][0] as f32 * g[i];
                jy += E[i][1] as f32 * g[i];
            }
            let got = [m.drho, m.jx, m.jy].map(f32::to_bits);
            assert_eq!(got, [drho, jx, jy].map(f32::to_bits), "case {n}");
        }
    }
}
