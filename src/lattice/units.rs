//! Unit conversions between the paper's dimensionless groups and lattice units
//! (dx = dt = 1, rho0 = 1). One line each, formula in the comment.

use super::CS2;

/// Kinematic viscosity from the relaxation time: nu = cs^2 (tau - 1/2).
pub fn nu_from_tau(tau: f64) -> f64 {
    CS2 * (tau - 0.5)
}

/// Relaxation time from the viscosity: tau = nu / cs^2 + 1/2.
pub fn tau_from_nu(nu: f64) -> f64 {
    nu / CS2 + 0.5
}

/// Peak inlet speed from the Reynolds number: u_max = Re nu / d.
pub fn u_max_from_re(re: f64, nu: f64, d: f64) -> f64 {
    re * nu / d
}

/// Membrane stretching constant from the capillary number: k_s = rho nu u_max / Ca.
pub fn ks_from_ca(ca: f64, nu: f64, u_max: f64) -> f64 {
    nu * u_max / ca
}

/// Lattice Mach number: Ma = u / cs.
pub fn mach(u: f64) -> f64 {
    u / CS2.sqrt()
}

/// Steps in one convective time unit: T = d / u_max.
pub fn steps_per_time_unit(d: f64, u_max: f64) -> f64 {
    d / u_max
}

/// Lattice pressure from density: p = cs^2 rho; relative to rho0 = 1: p - p0 = cs^2 (rho - 1).
pub fn pressure_shifted(drho: f64) -> f64 {
    CS2 * drho
}

/// The derived lattice values of a scene given in the paper's groups.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PaperUnits {
    /// Relaxation time.
    pub tau: f64,
    /// Kinematic viscosity, lattice units.
    pub nu: f64,
    /// Narrow channel width in nodes (as rounded).
    pub d: f64,
    /// Peak inlet speed, lattice units.
    pub u_max: f64,
    /// Mach number of u_max.
    pub mach: f64,
    /// Membrane stretching constant k_s (force per length... lattice units).
    pub k_s: f64,
    /// Steps per time unit T = d / u_max.
    pub steps_per_t: f64,
}

impl PaperUnits {
    /// Derive from Re, Ca, tau and the channel width d in nodes.
    ///
    /// ```
    /// use capflow::lattice::units::PaperUnits;
    /// // The paper's groups at d = 100 nodes: u_max = Re nu / d = 0.1 / 600.
    /// let u = PaperUnits::new(0.1, 1e-3, 1.0, 100.0);
    /// assert!((u.u_max - 0.1 / 600.0).abs() < 1e-15);
    /// assert!((u.steps_per_t - 600_000.0).abs() < 1e-6); // T = 6 d^2 / Re
    /// ```
    pub fn new(re: f64, ca: f64, tau: f64, d: f64) -> Self {
        let nu = nu_from_tau(tau);
        let u_max = u_max_from_re(re, nu, d);
        Self {
            tau,
            nu,
            d,
            u_max,
            mach: mach(u_max),
            k_s: ks_from_ca(ca, nu, u_max),
            steps_per_t: steps_per_time_unit(d, u_max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_numbers() {
        // The paper: Re = 0.1, tau = 1, d = 100 gives u_max = Re/(6 d) ~ 1.7e-4, T = 6 d^2 / Re.
        let u = PaperUnits::new(0.1, 1e-3, 1.0, 100.0);
        assert!((u.nu - 1.0 / 6.0).abs() < 1e-15);
        assert!((u.u_max - 0.1 / 600.0).abs() < 1e-15);
        assert!((u.steps_per_t - 6.0 * 1e4 / 0.1).abs() < 1e-6);
        assert!((tau_from_nu(u.nu) - 1.0).abs() < 1e-15);
        assert!((u.k_s - u.nu * u.u_max / 1e-3).abs() < 1e-18);
    }
}
