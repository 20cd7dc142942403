//! Capsules of a scene: positions in units of d turned into lattice coordinates,
//! parameters from Ca, and the checks that refuse overlaps.

use super::{invalid, Capsules, SceneError};
use crate::domain::{Domain, EdgeBc, Side};
use crate::ib::TransferKernel;
use crate::lattice::units::Units;
use crate::membrane::{Capsule, Coupling, MembraneParams};
use std::path::Path;

/// The capsules of a resolved scene, ready for a [`crate::membrane::CapsuleSystem`].
#[derive(Debug, Clone)]
pub struct CapsuleSetup {
    /// The capsules, numbered left to right as in the paper (capsule 1 is upstream).
    pub capsules: Vec<Capsule>,
    /// Shared mechanical parameters (k_s from Ca).
    pub params: MembraneParams,
    /// Transfer kernel.
    pub kernel: TransferKernel,
    /// Coupling method.
    pub coupling: Coupling,
    /// Direct-forcing variant of the dynamic coupling.
    pub direct_forcing: crate::membrane::coupling::DirectForcing,
    /// Capsule diameters in nodes, in the same order.
    pub diameters: Vec<f64>,
}

/// Build and check the capsules. `origin` is the lattice point of the scene's (0, 0)
/// (the inlet on the axis for the expansion); positions and diameters are in units
/// of `units.l_ref` (d), k_s follows from Ca through `units`.
pub(super) fn resolve(
    spec: &Capsules,
    domain: &Domain,
    origin: [f64; 2],
    units: &Units,
    file: &Path,
) -> Result<CapsuleSetup, SceneError> {
    let pos = |k: &str, v: f64| -> Result<(), SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(invalid(
                file,
                k,
                format!("must be a finite number > 0, got {v}"),
            ))
        }
    };
    pos("capsules.ca", spec.ca)?;
    pos("capsules.mass_ratio", spec.mass_ratio)?;
    for (k, v) in [("capsules.e_b", spec.e_b), ("capsules.k_a", spec.k_a)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(
                file,
                k,
                format!("must be a finite number >= 0, got {v}"),
            ));
        }
    }
    if let Some(p) = spec.p_ref {
        pos("capsules.p_ref", p)?;
    }
    if let Some(s) = spec.vertex_spacing {
        pos("capsules.vertex_spacing", s)?;
    }
    if spec.list.is_empty() {
        return Err(invalid(
            file,
            "capsules.list",
            "is empty: give at least one capsule, or drop [capsules]",
        ));
    }
    let mut params = MembraneParams::with_ks(units.k_s(spec.ca));
    params.e_b = spec.e_b;
    params.k_a = spec.k_a;
    params.p_ref = spec.p_ref;
    params.mass_ratio = spec.mass_ratio;
    params.traction = spec.traction;
    set_effects(spec, &mut params, file)?;

    // Centres and diameters in lattice units, with the key that placed each.
    let mut placed: Vec<([f64; 2], f64, String)> = Vec::new();
    for (k, c) in spec.list.iter().enumerate() {
        let key = format!("capsules.list[{k}]");
        pos(&format!("{key}.r_over_d"), c.r_over_d)?;
        if c.count == 0 {
            return Err(invalid(file, &format!("{key}.count"), "must be at least 1"));
        }
        if !(c.center[0].is_finite() && c.center[1].is_finite() && c.spacing.is_finite()) {
            return Err(invalid(file, &key, "center and spacing must be finite"));
        }
        for j in 0..c.count {
            let centre = [
                origin[0] + units.nodes(c.center[0] + j as f64 * c.spacing),
                origin[1] + units.nodes(c.center[1]),
            ];
            let what = if c.count > 1 {
                format!("{key} (capsule {} of the train)", j + 1)
            } else {
                key.clone()
            };
            placed.push((centre, units.nodes(c.r_over_d), what));
        }
    }
    placed.sort_by(|a, b| a.0[0].total_cmp(&b.0[0]));
    for (centre, diam, what) in &placed {
        check_inside(domain, *centre, diam / 2.0, what, file)?;
    }
    for i in 0..placed.len() {
        for j in i + 1..placed.len() {
            let (a, b) = (&placed[i], &placed[j]);
            let dist = (a.0[0] - b.0[0]).hypot(a.0[1] - b.0[1]);
            // Vertices of different capsules must start at least 1 dx apart.
            if dist < (a.1 + b.1) / 2.0 + 1.0 {
                return Err(invalid(
                    file,
                    &b.2,
                    format!(
                        "overlaps {}: centres {dist:.2} nodes apart, diameters {:.2} and {:.2} nodes (need a gap of at least 1 dx)",
                        a.2, a.1, b.1
                    ),
                ));
            }
        }
    }
    let mut capsules = Vec::new();
    let mut diameters = Vec::new();
    for (centre, diam, what) in &placed {
        let nv = spec.nv.or_else(|| {
            spec.vertex_spacing
                .map(|s| ((std::f64::consts::PI * diam / s).round() as usize).max(8))
        });
        let c = Capsule::circle(*centre, *diam, nv, units.rho_ref * spec.mass_ratio)
            .map_err(|e| invalid(file, what, e.to_string()))?;
        capsules.push(c);
        diameters.push(*diam);
    }
    Ok(CapsuleSetup {
        capsules,
        params,
        kernel: spec.kernel,
        coupling: spec.coupling,
        direct_forcing: spec.direct_forcing,
        diameters,
    })
}

/// The fluid's reference density: that of the first pressure edge (left, right,
/// bottom, top), else 1. With the jump traction a capsule then sees the same
/// dimensionless problem, and so does the same thing, at any mean density.
pub(super) fn reference_density(domain: &Domain) -> f64 {
    Side::ALL
        .iter()
        .find_map(|&s| match domain.edge(s) {
            EdgeBc::Pressure { rho } => Some(rho),
            _ => None,
        })
        .unwrap_or(1.0)
}

/// The optional effects of `[capsules]`: bending form, probes, repulsion.
fn set_effects(spec: &Capsules, p: &mut MembraneParams, file: &Path) -> Result<(), SceneError> {
    let check = |k: &str, v: f64, zero_ok: bool| {
        if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
            Ok(())
        } else {
            Err(invalid(
                file,
                k,
                format!(
                    "must be a finite number {} 0, got {v}",
                    if zero_ok { ">=" } else { ">" }
                ),
            ))
        }
    };
    check("capsules.probe_distance", spec.probe_distance, false)?;
    check("capsules.repulsion_strength", spec.repulsion_strength, true)?;
    check("capsules.repulsion_cutoff", spec.repulsion_cutoff, false)?;
    p.bending = spec.bending;
    p.hydrodynamic = spec.hydrodynamic_probes;
    p.probe_distance = spec.probe_distance;
    p.repulsion_strength = spec.repulsion_strength;
    p.repulsion_cutoff = spec.repulsion_cutoff;
    Ok(())
}

/// A capsule must lie in the fluid with a gap of at least 1 dx to every wall (solid
/// nodes' faces are half a spacing beyond them) and inside the lattice.
fn check_inside(
    domain: &Domain,
    c: [f64; 2],
    r: f64,
    what: &str,
    file: &Path,
) -> Result<(), SceneError> {
    let (nx, ny) = (domain.nx as f64, domain.ny as f64);
    let wall_gap = |side: Side| {
        if matches!(domain.edge(side), EdgeBc::Periodic) {
            f64::NEG_INFINITY
        } else {
            -0.5
        }
    };
    let lo_x = wall_gap(Side::Left).max(0.0);
    let hi_x = if matches!(domain.edge(Side::Right), EdgeBc::Periodic) {
        f64::INFINITY
    } else {
        nx - 1.0
    };
    let lo_y = wall_gap(Side::Bottom);
    let hi_y = if matches!(domain.edge(Side::Top), EdgeBc::Periodic) {
        f64::INFINITY
    } else {
        ny - 0.5
    };
    if c[0] - r - 1.0 < lo_x
        || c[0] + r + 1.0 > hi_x
        || c[1] - r - 1.0 < lo_y
        || c[1] + r + 1.0 > hi_y
    {
        return Err(invalid(
            file,
            what,
            format!("capsule at ({:.2}, {:.2}) nodes with radius {r:.2} overlaps a wall or leaves the domain", c[0], c[1]),
        ));
    }
    let reach = r + 1.5;
    let (x0, x1) = (
        (c[0] - reach).floor().max(0.0) as usize,
        ((c[0] + reach).ceil() as usize).min(domain.nx - 1),
    );
    let (y0, y1) = (
        (c[1] - reach).floor().max(0.0) as usize,
        ((c[1] + reach).ceil() as usize).min(domain.ny - 1),
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            if domain.solid[domain.idx(x, y)] && (x as f64 - c[0]).hypot(y as f64 - c[1]) < r + 1.5
            {
                return Err(invalid(
                    file,
                    what,
                    format!("capsule at ({:.2}, {:.2}) nodes with radius {r:.2} overlaps the solid node ({x}, {y})", c[0], c[1]),
                ));
            }
        }
    }
    Ok(())
}

impl CapsuleSetup {
    /// The coupled system of these capsules, as the scene configures it.
    pub fn system(&self) -> crate::membrane::CapsuleSystem {
        let mut s = crate::membrane::CapsuleSystem::new(
            self.capsules.clone(),
            self.params,
            self.kernel,
            self.coupling,
        );
        s.direct_forcing = self.direct_forcing;
        s
    }
}

/// Smallest capsule diameter, in nodes, below which `capflow check` warns. The jump
/// load reads the fluid 2.4 dx inside the membrane through stencils 2 dx wide, so
/// below ~6.4 nodes those stencils reach the membrane's forcing on the far side; and
/// the channel perimeter stretch changes by more than 10 % on doubling l below this
/// (measured at r/d = 0.5: -39 % from 5 to 10 nodes, -20 % from 10 to 20; the
/// ejection peak -17 % and -9 %; see docs/CHOICES.md, "Resolution of a capsule").
pub const MIN_DIAMETER_NODES: f64 = 20.0;

impl CapsuleSetup {
    /// Lines for `capflow check`: how many nodes each capsule spans and, below
    /// `MIN_DIAMETER_NODES`, a warning that says why that is too few.
    pub fn resolution_report(&self) -> Vec<String> {
        let mut sizes: Vec<f64> = self.diameters.clone();
        sizes.sort_by(f64::total_cmp);
        sizes.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let mut out = vec![format!(
            "capsule diameter (nodes)     {}",
            sizes
                .iter()
                .map(|d| format!("{d:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        )];
        // the deepest inner probe's stencil (depth + half-width) meets the far side's
        // forcing band (a half-width inside it) below depth + 2 half-widths across
        // (6.4 nodes for the jump with MLS)
        let far = if self.coupling == Coupling::Dynamic && self.params.hydrodynamic {
            self.params.traction.inner_reach() * self.params.probe_distance
                + 2.0 * self.kernel.half_width()
        } else {
            0.0
        };
        for d in sizes.iter().filter(|d| **d < MIN_DIAMETER_NODES) {
            let why = if *d < far {
                format!("; below {far:.1} nodes the inner probes' stencils also reach the forcing of the far side")
            } else {
                String::new()
            };
            out.push(format!(
                "warning: a capsule spans {d:.1} nodes, fewer than {MIN_DIAMETER_NODES}: its perimeter stretch is not resolved (it changes by more than 10 % on doubling l{why}); raise --l by {:.1}x or more",
                MIN_DIAMETER_NODES / d
            ));
        }
        out
    }
}
