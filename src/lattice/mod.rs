//! D2Q9 lattice: the one source of truth for velocities, weights and the per-cell
//! operators of [`cell`] (moments, equilibrium, Guo forcing, stress, the BGK and TRT
//! collisions, which the CPU kernels run over scalars and SIMD lanes), with their f64
//! forms here for the setup and the tests, shared by every backend.
//!
//! Populations are stored *shifted*: `g_i = f_i - w_i` (rho0 = 1). At the paper's Mach
//! numbers (u ~ 1e-4) plain f32 would keep only a few digits of the velocity; the
//! shifted form keeps them. Both precisions store shifted values so that there is one
//! code path. The WGSL kernels get the same tables from [`wgsl_prelude`].

pub mod cell;
pub mod units;

/// Number of discrete velocities.
pub const Q: usize = 9;

/// Discrete velocities in the paper's order: rest, the four axes (E, N, W, S), then the
/// diagonals (NE, NW, SW, SE).
pub const E: [[i32; 2]; Q] = [
    [0, 0],
    [1, 0],
    [0, 1],
    [-1, 0],
    [0, -1],
    [1, 1],
    [-1, 1],
    [-1, -1],
    [1, -1],
];

/// Quadrature weights.
pub const W: [f64; Q] = [
    4.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 9.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
];

/// Index of the opposite velocity: `E[OPP[i]] == -E[i]`.
pub const OPP: [usize; Q] = [0, 3, 4, 1, 2, 7, 8, 5, 6];

/// Lattice speed of sound squared, cs^2 = 1/3 (dx = dt = 1).
pub const CS2: f64 = 1.0 / 3.0;

/// Floating-point type a CPU backend can run in. f64 is the accuracy reference.
pub trait Real:
    Copy
    + Send
    + Sync
    + PartialOrd
    + std::fmt::Debug
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::ops::AddAssign
    + 'static
{
    /// Name used in reports: "f32" or "f64".
    const NAME: &'static str;
    /// Convert from f64 (rounding for f32).
    fn from_f64(v: f64) -> Self;
    /// Widen to f64.
    fn to_f64(self) -> f64;
    /// `self * a + b` with one rounding (fused multiply-add): the same bits as the
    /// vector FMA instructions of the CPU bulk kernel, lane by lane.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

impl Real for f32 {
    const NAME: &'static str = "f32";
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
}

impl Real for f64 {
    const NAME: &'static str = "f64";
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
}

/// Shifted equilibrium `f_i^eq - w_i` (paper eq. 2) in f64: [`cell::equilibrium`].
#[inline(always)]
pub fn equilibrium(drho: f64, u: [f64; 2]) -> [f64; Q] {
    cell::equilibrium::<f64, f64>(drho, u)
}

/// The non-equilibrium second moment of `g` and its equilibrium `eq` in f64:
/// [`cell::neq_stress`].
pub fn neq_stress(g: &[f64; Q], eq: &[f64; Q]) -> [f64; 3] {
    cell::neq_stress::<f64, f64>(g, eq)
}

/// Guo forcing term (paper eq. 5) in f64 from `tau`: [`cell::guo`] with prefactor
/// `1 - 1/(2 tau)`.
#[inline(always)]
pub fn guo(tau: f64, u: [f64; 2], force: [f64; 2]) -> [f64; Q] {
    cell::guo::<f64, f64>(u, force, 1.0 - 0.5 / tau)
}

/// Density deviation and velocity of shifted populations with Guo's half-force
/// correction, in f64: [`cell::moments`], then [`cell::velocity`].
#[inline(always)]
pub fn moments_shifted(g: &[f64; Q], force: [f64; 2]) -> (f64, [f64; 2]) {
    let m = cell::moments::<f64, f64>(g);
    (m.drho, cell::velocity(m, force))
}

/// One BGK collision with Guo forcing on shifted populations, in f64 from `tau`: the
/// operator of every kernel ([`cell::collide_cell`]) under total force `force`.
#[inline(always)]
pub fn collide_shifted(g: &[f64; Q], tau: f64, force: [f64; 2]) -> [f64; Q] {
    cell::collide_cell::<f64, { cell::MODE_FIELD }>(g, &cell::Collision::new(tau, [0.0; 2]), force)
}

/// The collision operator (docs/PHYSICS.md, collision).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    /// Single relaxation time (the paper's): every moment relaxes at 1/tau.
    #[default]
    Bgk,
    /// Two relaxation times: even moments at 1/tau (viscosity), odd ones at a rate
    /// set by the magic parameter, which fixes where a bounce-back wall lies.
    Trt,
}

/// Ginzburg's magic parameter Lambda = (tau+ - 1/2)(tau- - 1/2) that places a
/// half-way bounce-back wall exactly for plane Poiseuille flow at any tau.
pub const MAGIC_EXACT_WALL: f64 = 3.0 / 16.0;

/// A collision operator with its parameter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollisionModel {
    /// BGK or TRT.
    pub kind: CollisionKind,
    /// TRT magic parameter (ignored by BGK).
    pub magic: f64,
}

impl Default for CollisionModel {
    fn default() -> Self {
        Self {
            kind: CollisionKind::Bgk,
            magic: MAGIC_EXACT_WALL,
        }
    }
}

impl CollisionModel {
    /// TRT with magic parameter `magic`.
    pub fn trt(magic: f64) -> Self {
        Self {
            kind: CollisionKind::Trt,
            magic,
        }
    }
}

/// TRT relaxation rates `(omega+, omega-)` for relaxation time `tau` (viscosity) and
/// magic parameter `magic`: `tau- = 1/2 + magic / (tau - 1/2)`.
#[inline]
pub fn trt_rates(tau: f64, magic: f64) -> (f64, f64) {
    let tau_m = 0.5 + magic / (tau - 0.5);
    (1.0 / tau, 1.0 / tau_m)
}

/// One TRT collision with Guo forcing on shifted populations, in f64 from `tau` and
/// `magic`: the operator of every kernel ([`cell::collide_trt`]) under total force
/// `force`. The even parts of `g - g^eq` relax at omega+, the odd parts at omega-; the
/// Guo source is split the same way, each part with its own `(1 - omega/2)`
/// prefactor, so that `omega- = omega+` is BGK.
#[inline(always)]
pub fn collide_trt_shifted(g: &[f64; Q], tau: f64, magic: f64, force: [f64; 2]) -> [f64; Q] {
    let t = cell::Trt::new(tau, magic, [0.0; 2]);
    cell::collide_trt::<f64, f64, { cell::MODE_FIELD }>(*g, &t, force)
}

/// WGSL source with the lattice tables, generated from the constants above so that
/// the shaders cannot drift from the CPU path. Prepended to every kernel.
pub fn wgsl_prelude() -> String {
    let ex: Vec<String> = E.iter().map(|e| format!("{}", e[0])).collect();
    let ey: Vec<String> = E.iter().map(|e| format!("{}", e[1])).collect();
    let w: Vec<String> = W.iter().map(|w| format!("{:.9e}", w)).collect();
    let opp: Vec<String> = OPP.iter().map(|o| format!("{}u", o)).collect();
    format!(
        "// Generated by capflow::lattice::wgsl_prelude: do not edit.\n\
         const Q: u32 = {Q}u;\n\
         const CS2: f32 = {CS2:.9e};\n\
         const EX = array<i32, 9>({});\n\
         const EY = array<i32, 9>({});\n\
         const WT = array<f32, 9>({});\n\
         const OPP = array<u32, 9>({});\n",
        ex.join(", "),
        ey.join(", "),
        w.join(", "),
        opp.join(", ")
    )
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_consistent() {
        let sw: f64 = W.iter().sum();
        assert!((sw - 1.0).abs() < 1e-15);
        for i in 0..Q {
            assert_eq!(E[OPP[i]], [-E[i][0], -E[i][1]], "opposite of {i}");
            // second moment isotropy: sum w e_a e_b = cs2 delta_ab
        }
        for a in 0..2 {
            for b in 0..2 {
                let m: f64 = (0..Q).map(|i| W[i] * (E[i][a] * E[i][b]) as f64).sum();
                let want = if a == b { CS2 } else { 0.0 };
                assert!((m - want).abs() < 1e-15, "second moment {a}{b}");
            }
        }
    }

    #[test]
    fn equilibrium_moments() {
        let (drho, u) = (0.02, [0.03, -0.05]);
        let g = equilibrium(drho, u);
        let (d2, u2) = moments_shifted(&g, [0.0, 0.0]);
        assert!((d2 - drho).abs() < 1e-14);
        assert!((u2[0] - u[0]).abs() < 1e-14 && (u2[1] - u[1]).abs() < 1e-14);
    }

    #[test]
    fn collision_conserves_mass_momentum_and_fixes_equilibrium() {
        let g = [
            0.01, -0.002, 0.003, 0.001, -0.004, 0.0005, -0.0007, 0.0002, 0.0011,
        ];
        let out = collide_shifted(&g, 0.8, [0.0, 0.0]);
        let (d0, u0) = moments_shifted(&g, [0.0; 2]);
        let (d1, u1) = moments_shifted(&out, [0.0; 2]);
        assert!((d0 - d1).abs() < 1e-15);
        assert!((u0[0] - u1[0]).abs() < 1e-15 && (u0[1] - u1[1]).abs() < 1e-15);
        let eq = equilibrium(0.01, [0.02, 0.01]);
        let out = collide_shifted(&eq, 0.7, [0.0, 0.0]);
        for i in 0..Q {
            assert!((out[i] - eq[i]).abs() < 1e-16, "direction {i}");
        }
    }

    #[test]
    fn guo_moments() {
        // sum S = 0, sum S e = (1 - 1/(2 tau)) F
        let (tau, f) = (0.9, [1e-5, -2e-5]);
        let s = guo(tau, [0.01, 0.02], f);
        let m0: f64 = s.iter().sum();
        let mx: f64 = (0..Q).map(|i| s[i] * E[i][0] as f64).sum();
        let my: f64 = (0..Q).map(|i| s[i] * E[i][1] as f64).sum();
        let pre = 1.0 - 0.5 / tau;
        assert!(m0.abs() < 1e-20);
        assert!((mx - pre * f[0]).abs() < 1e-18 && (my - pre * f[1]).abs() < 1e-18);
    }

    #[test]
    fn trt_conserves_mass_and_momentum_and_equals_bgk_at_equal_rates() {
        let g = [
            0.01, -0.002, 0.003, 0.001, -0.004, 0.0005, -0.0007, 0.0002, 0.0011,
        ];
        let f = [2e-5, -1e-5];
        for tau in [0.51, 0.8, 2.0, 3.0] {
            let out = collide_trt_shifted(&g, tau, MAGIC_EXACT_WALL, [0.0; 2]);
            let (d0, u0) = moments_shifted(&g, [0.0; 2]);
            let (d1, u1) = moments_shifted(&out, [0.0; 2]);
            assert!((d0 - d1).abs() < 1e-15, "mass at tau {tau}");
            assert!((u0[0] - u1[0]).abs() < 1e-15 && (u0[1] - u1[1]).abs() < 1e-15);
            // with a force: momentum gains exactly F (Guo: j' = j + F)
            let out = collide_trt_shifted(&g, tau, MAGIC_EXACT_WALL, f);
            let sum =
                |v: &[f64; Q], c: usize| -> f64 { (0..Q).map(|i| v[i] * E[i][c] as f64).sum() };
            assert!(
                (sum(&out, 0) - sum(&g, 0) - f[0]).abs() < 1e-17,
                "x momentum at {tau}"
            );
            assert!(
                (sum(&out, 1) - sum(&g, 1) - f[1]).abs() < 1e-17,
                "y momentum at {tau}"
            );
        }
        // magic = (tau - 1/2)^2 gives tau- = tau: TRT is BGK
        let tau = 0.9;
        let a = collide_trt_shifted(&g, tau, (tau - 0.5) * (tau - 0.5), f);
        let b = collide_shifted(&g, tau, f);
        for i in 0..Q {
            assert!(
                (a[i] - b[i]).abs() < 1e-16,
                "direction {i}: {} vs {}",
                a[i],
                b[i]
            );
        }
        // and another magic is not
        let c = collide_trt_shifted(&g, tau, MAGIC_EXACT_WALL, f);
        assert!((0..Q).any(|i| (c[i] - b[i]).abs() > 1e-6));
    }
}
