//! The one units object: every conversion between lattice units (dx = dt = 1,
//! rho0 = 1) and a scene's reference scales goes through [`Units`], one line per
//! conversion with its formula.
//!
//! A scene's scales are a length l_ref (nodes) and a velocity u_ref (lattice units):
//! the paper's channel width d and peak inlet speed u_max for the expansion, the
//! scene's `flow.l_ref` / `flow.u_ref` (or their defaults) for a box. Time is
//! t* = t u_ref / l_ref. The scene resolver builds the object
//! (`scene::Resolved::units`); the unit table, the capsule parameters, the run's
//! outputs and the stability map read it.
//!
//! Each formula is written in one floating-point order and used in that order
//! everywhere, so a parameter has one value to its last bit wherever it is read.

use super::CS2;
use serde::Serialize;

/// Which reference scales a scene uses; it names them in the unit table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// The paper's channel: l_ref = d (nodes, as rounded), u_ref = u_max = Re nu / d.
    Channel,
    /// A box scene: l_ref and u_ref as the scene gives them (or their defaults).
    Box,
}

impl Scale {
    /// Name of the velocity scale: "u_max" (channel) or "u_ref" (box).
    pub fn velocity(self) -> &'static str {
        match self {
            Scale::Channel => "u_max",
            Scale::Box => "u_ref",
        }
    }

    /// Name of the length scale: "d" (channel) or "l_ref" (box).
    pub fn length(self) -> &'static str {
        match self {
            Scale::Channel => "d",
            Scale::Box => "l_ref",
        }
    }
}

/// A scene's reference scales and relaxation time, and the conversions between
/// them and lattice units.
///
/// ```
/// use capflow::lattice::units::Units;
/// // The paper's groups at d = 100 nodes: u_max = Re nu / d = 0.1 / 600.
/// let u = Units::channel(0.1, 1.0, 100.0);
/// assert!((u.u_ref - 0.1 / 600.0).abs() < 1e-15);
/// assert!((u.steps_per_t() - 600_000.0).abs() < 1e-6); // T = 6 d^2 / Re
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Units {
    /// Which scales these are (names them in the unit table).
    pub scale: Scale,
    /// Reference length l_ref in nodes (d for the channel).
    pub l_ref: f64,
    /// Reference velocity u_ref in lattice units (u_max for the channel).
    pub u_ref: f64,
    /// Relaxation time of the viscous moments.
    pub tau: f64,
    /// Reference density rho_ref that Ca and the mass ratio refer to (lattice units:
    /// a pressure edge's density, else 1).
    pub rho_ref: f64,
}

impl Units {
    /// The paper's channel from its Reynolds number: u_max = Re nu / d, rho_ref = 1.
    pub fn channel(re: f64, tau: f64, d: f64) -> Self {
        let u_ref = re * Self::nu_from_tau(tau) / d;
        Self {
            scale: Scale::Channel,
            l_ref: d,
            u_ref,
            tau,
            rho_ref: 1.0,
        }
    }

    /// A box scene's scales as given, rho_ref = 1.
    pub fn boxed(l_ref: f64, u_ref: f64, tau: f64) -> Self {
        Self {
            scale: Scale::Box,
            l_ref,
            u_ref,
            tau,
            rho_ref: 1.0,
        }
    }

    /// The same scales with the reference density `rho_ref`.
    pub fn with_rho_ref(self, rho_ref: f64) -> Self {
        Self { rho_ref, ..self }
    }

    // --- the fluid ---

    /// Kinematic viscosity from the relaxation time: nu = cs^2 (tau - 1/2).
    pub fn nu_from_tau(tau: f64) -> f64 {
        CS2 * (tau - 0.5)
    }

    /// Relaxation time from the viscosity: tau = nu / cs^2 + 1/2.
    pub fn tau_from_nu(nu: f64) -> f64 {
        nu / CS2 + 0.5
    }

    /// This scene's kinematic viscosity: nu = cs^2 (tau - 1/2) = (tau - 1/2)/3.
    pub fn nu(&self) -> f64 {
        Self::nu_from_tau(self.tau)
    }

    /// Reynolds number: Re = u_ref l_ref / nu.
    pub fn re(&self) -> f64 {
        self.u_ref * self.l_ref / self.nu()
    }

    /// Mach number of a lattice speed: Ma = u / cs.
    pub fn mach(u: f64) -> f64 {
        u / CS2.sqrt()
    }

    /// Mach number of the reference velocity: Ma = u_ref / cs.
    pub fn ma(&self) -> f64 {
        Self::mach(self.u_ref)
    }

    /// Lattice pressure from the density deviation: p = cs^2 rho = cs^2 (1 + drho).
    pub fn pressure(drho: f64) -> f64 {
        CS2 * (1.0 + drho)
    }

    /// Pressure relative to rest (rho0 = 1): p - p0 = cs^2 (rho - 1) = cs^2 drho.
    pub fn pressure_shifted(drho: f64) -> f64 {
        CS2 * drho
    }

    // --- time ---

    /// Steps in one time unit: T = l_ref / u_ref.
    pub fn steps_per_t(&self) -> f64 {
        self.l_ref / self.u_ref
    }

    /// t* of a step: t* = step / T.
    pub fn t_star(&self, step: u64) -> f64 {
        step as f64 / self.steps_per_t()
    }

    /// The step nearest t*, as a float (callers bound it before casting): round(t* T).
    pub fn steps_at(&self, t_star: f64) -> f64 {
        (t_star * self.steps_per_t()).round()
    }

    // --- lengths and velocities ---

    /// Nodes from a length in units of l_ref: x = (x / l_ref) l_ref.
    pub fn nodes(&self, x_over_l: f64) -> f64 {
        x_over_l * self.l_ref
    }

    /// A length in nodes in units of l_ref: x / l_ref.
    pub fn length(&self, nodes: f64) -> f64 {
        nodes / self.l_ref
    }

    /// A lattice velocity in units of u_ref: u / u_ref.
    pub fn velocity(&self, u: f64) -> f64 {
        u / self.u_ref
    }

    // --- the membrane ---

    /// Stretching constant from the capillary number: k_s = rho_ref (nu u_ref / Ca).
    pub fn k_s(&self, ca: f64) -> f64 {
        self.rho_ref * (self.nu() * self.u_ref / ca)
    }

    /// Capillary number of a stretching constant: Ca = rho_ref (nu u_ref / k_s).
    pub fn ca(&self, k_s: f64) -> f64 {
        self.rho_ref * (self.nu() * self.u_ref / k_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_numbers() {
        // The paper: Re = 0.1, tau = 1, d = 100 gives u_max = Re/(6 d) ~ 1.7e-4, T = 6 d^2 / Re.
        let u = Units::channel(0.1, 1.0, 100.0);
        assert!((u.nu() - 1.0 / 6.0).abs() < 1e-15);
        assert!((u.u_ref - 0.1 / 600.0).abs() < 1e-15);
        assert!((u.steps_per_t() - 6.0 * 1e4 / 0.1).abs() < 1e-6);
        assert!((u.re() - 0.1).abs() < 1e-15);
        assert!((Units::tau_from_nu(u.nu()) - 1.0).abs() < 1e-15);
        assert!((u.k_s(1e-3) - u.nu() * u.u_ref / 1e-3).abs() < 1e-18);
        assert!((u.ca(u.k_s(1e-3)) - 1e-3).abs() < 1e-18);
        assert!((u.t_star(u.steps_at(0.25) as u64) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn rho_ref_scales_k_s_and_ca_together() {
        let u = Units::boxed(32.0, 0.01, 0.8).with_rho_ref(1.02);
        let one = u.with_rho_ref(1.0);
        assert!((u.k_s(0.1) / one.k_s(0.1) - 1.02).abs() < 1e-14);
        assert!((u.ca(u.k_s(0.1)) - 0.1).abs() < 1e-14);
        assert_eq!((u.scale.velocity(), u.scale.length()), ("u_ref", "l_ref"));
    }
}
