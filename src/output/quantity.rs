//! The scalar fields a run draws, normalised for the paper's figures:
//! u_x/u_max, u_y/u_max, |u|/u_max and (p - p0)/(rho0 u_max^2), with the lattice
//! pressure p = cs^2 (1 + drho) and p0 a reference pressure the caller gives
//! (the paper's p0 is the outlet pressure; cs^2 for the rest density).

use serde::{Deserialize, Serialize};

use super::colormap::{ColorMap, Range};
use crate::domain::Fields;
use crate::lattice::units::Units;

/// A scalar field to draw. Serialised (scene TOML) and given on the command line as
/// `ux`, `uy`, `speed`, `pressure`.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// u_x / u_max (sequential map).
    Ux,
    /// u_y / u_max (diverging map).
    Uy,
    /// |u| / u_max (sequential map).
    Speed,
    /// (p - p0) / (rho0 u_max^2) (diverging map).
    Pressure,
}

/// The scale values the quantities are normalised with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// Peak inlet speed, lattice units.
    pub u_max: f64,
    /// Reference pressure p0, lattice units (absolute: cs^2 rho at the reference).
    pub p0: f64,
    /// Reference density in rho0 u_max^2 (1 in lattice units).
    pub rho0: f64,
}

impl Scales {
    /// Scales with rho0 = 1.
    pub fn new(u_max: f64, p0: f64) -> Self {
        Self {
            u_max,
            p0,
            rho0: 1.0,
        }
    }
}

impl Quantity {
    /// All quantities, in a fixed order.
    pub const ALL: [Quantity; 4] = [
        Quantity::Ux,
        Quantity::Uy,
        Quantity::Speed,
        Quantity::Pressure,
    ];

    /// Short name for files and folders: "ux", "uy", "speed", "pressure".
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Ux => "ux",
            Quantity::Uy => "uy",
            Quantity::Speed => "speed",
            Quantity::Pressure => "pressure",
        }
    }

    /// Title for colour bars and plots, e.g. "u_x/u_max".
    pub fn title(self) -> &'static str {
        match self {
            Quantity::Ux => "u_x/u_max",
            Quantity::Uy => "u_y/u_max",
            Quantity::Speed => "|u|/u_max",
            Quantity::Pressure => "(p-p0)/(rho u_max^2)",
        }
    }

    /// The colour map it is drawn with.
    pub fn colormap(self) -> ColorMap {
        match self {
            Quantity::Ux | Quantity::Speed => ColorMap::Viridis,
            Quantity::Uy | Quantity::Pressure => ColorMap::Diverging,
        }
    }

    /// Value at one node from its density deviation and velocity.
    #[inline]
    pub fn value(self, drho: f64, ux: f64, uy: f64, s: &Scales) -> f64 {
        match self {
            Quantity::Ux => ux / s.u_max,
            Quantity::Uy => uy / s.u_max,
            Quantity::Speed => ux.hypot(uy) / s.u_max,
            Quantity::Pressure => (Units::pressure(drho) - s.p0) / (s.rho0 * s.u_max * s.u_max),
        }
    }

    /// The field on every node (index `y * nx + x`, as [`Fields`]).
    pub fn compute(self, f: &Fields, s: &Scales) -> Vec<f64> {
        (0..f.nx * f.ny)
            .map(|i| self.value(f.drho[i], f.ux[i], f.uy[i], s))
            .collect()
    }

    /// A fixed range for a sequence of this quantity fitted to a first field (see
    /// [`Range::fit`]): symmetric for the diverging quantities, from 0 (or the most
    /// negative value) up for the sequential ones; 0.1 % of the fluid nodes may
    /// saturate at each end, so one singular corner node does not set the scale.
    pub fn fit_range(self, values: &[f64], solid: Option<&[bool]>) -> Range {
        Range::fit(values, solid, self.colormap().is_diverging(), 1e-3)
    }
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::CS2;

    #[test]
    fn values_are_normalised() {
        let s = Scales::new(0.1, CS2);
        assert!((Quantity::Ux.value(0.0, 0.05, 0.0, &s) - 0.5).abs() < 1e-15);
        assert!((Quantity::Speed.value(0.0, 0.03, 0.04, &s) - 0.5).abs() < 1e-15);
        // drho = 0.03 => p - p0 = 0.01 => / 0.01 = 1
        assert!((Quantity::Pressure.value(0.03, 0.0, 0.0, &s) - 1.0).abs() < 1e-12);
        assert_eq!(
            serde_json::to_string(&Quantity::Pressure).unwrap(),
            "\"pressure\""
        );
        use clap::ValueEnum;
        assert_eq!(Quantity::from_str("ux", false).unwrap(), Quantity::Ux);
    }
}
