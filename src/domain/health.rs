//! The health of a state: NaN anywhere, a density outside the sane band, or a lattice
//! Mach number above a limit. [`node_breach`] is the per-node rule; [`check_limits`]
//! applies it node by node in index order (the GPU backend's reduction reports the
//! same first node, see `Backend::health`). The limits a scene sets are read by
//! `run::health`.

use super::{Domain, Fields};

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

/// The first fluid node (in index order) that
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
