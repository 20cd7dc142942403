//! Stability checks with the scene's limits (`run.rho_band`, `run.mach_limit`): the
//! per-node rule and the first breaching node are `domain::health`'s; the whole-field
//! diagnostics of the summary.

use crate::domain::health::{check_limits, Breach};
use crate::domain::{Domain, Fields};

/// What the fields must stay within.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest |rho - 1|.
    pub rho_band: f64,
    /// Largest lattice Mach number |u| / cs.
    pub mach: f64,
}

impl Limits {
    /// The limits a resolved scene sets (`run.rho_band`, `run.mach_limit`).
    pub fn of(res: &crate::scene::Resolved) -> Self {
        Self {
            rho_band: res.scene.run.rho_band,
            mach: res.scene.run.mach_limit,
        }
    }
}

/// Check every fluid node; `None` when all are finite with |rho - 1| <= band and
/// |u| / cs <= the Mach limit.
pub fn check(domain: &Domain, f: &Fields, limits: &Limits) -> Option<Breach> {
    check_limits(domain, f, limits.rho_band, limits.mach)
}

/// Whole-field diagnostics for the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diagnostics {
    /// Sum of rho - 1 over fluid nodes (mass change).
    pub mass_excess: f64,
    /// Largest |u| / u_ref.
    pub max_speed_over_uref: f64,
    /// Largest lattice Mach number |u| / cs.
    pub max_mach: f64,
    /// Volume flux through the first column (sum of u_x over its fluid nodes).
    pub flux_in: f64,
    /// Volume flux through the last column.
    pub flux_out: f64,
    /// Largest |u_x(x, y) - u_x(x, ny-1-y)| / u_ref (mirror symmetry about the axis).
    pub asymmetry: f64,
}

/// Compute diagnostics of a field.
pub fn diagnostics(domain: &Domain, f: &Fields, u_ref: f64) -> Diagnostics {
    let (nx, ny) = (domain.nx, domain.ny);
    let mut mass = 0.0;
    let mut umax: f64 = 0.0;
    let mut asym: f64 = 0.0;
    for y in 0..ny {
        for x in 0..nx {
            let n = y * nx + x;
            if domain.solid[n] {
                continue;
            }
            mass += f.drho[n];
            umax = umax.max(f.ux[n].hypot(f.uy[n]));
            let m = (ny - 1 - y) * nx + x;
            asym = asym.max((f.ux[n] - f.ux[m]).abs() / u_ref);
        }
    }
    let col = |x: usize| {
        (0..ny)
            .map(|y| y * nx + x)
            .filter(|n| !domain.solid[*n])
            .map(|n| f.ux[n])
            .sum::<f64>()
    };
    Diagnostics {
        mass_excess: mass,
        max_speed_over_uref: umax / u_ref,
        max_mach: crate::lattice::units::Units::mach(umax),
        flux_in: col(0),
        flux_out: col(nx - 1),
        asymmetry: asym,
    }
}
