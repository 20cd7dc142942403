//! Stability checks: NaN anywhere, a density outside the sane band, or a lattice Mach
//! number above the scene's limit (`run.mach_limit`). [`node_breach`] is the per-node rule;
//! [`check_limits`] applies it node by node in index order (the GPU backend's
//! reduction reports the same first node, see `Backend::health`).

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

/// The first node found that breaks an invariant.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Breach {
    /// Node x.
    pub x: usize,
    /// Node y.
    pub y: usize,
    /// Which invariant: "NaN in rho or u" or "rho outside [1 - band, 1 + band]".
    pub invariant: String,
    /// rho at the node.
    pub rho: f64,
    /// Velocity at the node.
    pub u: [f64; 2],
}

/// Check every fluid node; `None` when all are finite with |rho - 1| <= band and
/// |u| / cs <= the Mach limit.
pub fn check(domain: &Domain, f: &Fields, limits: &Limits) -> Option<Breach> {
    check_limits(domain, f, limits.rho_band, limits.mach)
}

/// Which invariant one node's `drho`, `u` break, if any, in the order NaN, density
/// band, Mach number `|u| / cs > max_mach` (infinite: no Mach limit).
pub fn node_breach(d: f64, ux: f64, uy: f64, band: f64, max_mach: f64) -> Option<String> {
    if !(d.is_finite() && ux.is_finite() && uy.is_finite()) {
        Some("NaN or infinity in rho or u".to_string())
    } else if d.abs() > band {
        Some(format!("rho outside [{}, {}]", 1.0 - band, 1.0 + band))
    } else if crate::lattice::units::Units::mach(ux.hypot(uy)) > max_mach {
        Some(format!(
            "Mach number {:.3} above the limit {max_mach} (run.mach_limit)",
            crate::lattice::units::Units::mach(ux.hypot(uy))
        ))
    } else {
        None
    }
}

/// [`check`] with a Mach limit: the first fluid node (in index order) that
/// [`node_breach`] flags.
pub fn check_limits(domain: &Domain, f: &Fields, band: f64, max_mach: f64) -> Option<Breach> {
    for n in 0..domain.nx * domain.ny {
        if domain.solid[n] {
            continue;
        }
        let (d, ux, uy) = (f.drho[n], f.ux[n], f.uy[n]);
        let Some(invariant) = node_breach(d, ux, uy, band, max_mach) else {
            continue;
        };
        return Some(Breach {
            x: n % domain.nx,
            y: n / domain.nx,
            invariant,
            rho: 1.0 + d,
            u: [ux, uy],
        });
    }
    None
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
