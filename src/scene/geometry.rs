//! Validation and construction of the lattice problem from a parsed scene.

use super::{
    invalid, Expansion, Geometry, Obstacle, Outlet, Resolved, Scene, SceneError, MA_LIMIT, MA_WARN,
    MIN_CHANNEL_NODES,
};
use crate::domain::{Domain, EdgeBc, Side};
use crate::lattice::units::Units;
use serde::Serialize;
use std::path::Path;

/// Where the paper's geometry put things, in nodes, after rounding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExpansionLayout {
    /// Channel width d actually used (a whole number of nodes, symmetric about the axis).
    pub d: usize,
    /// First fluid row of the channel.
    pub channel_y0: usize,
    /// Channel length L_c in nodes (solid step for x < L_c outside the channel).
    pub lc: usize,
    /// Axis position y (nodes): (ny - 1) / 2.
    pub axis_y: f64,
}

/// The channel width d in nodes of a domain l nodes high at `l_over_d`: l / (l/d)
/// rounded to the nearest width with the parity of l, so that the channel is
/// symmetric about the axis.
pub fn channel_nodes(l: usize, l_over_d: f64) -> usize {
    let d_exact = l as f64 / l_over_d;
    let mut d = d_exact.round() as usize;
    if d % 2 != l % 2 {
        d = if (d as f64) < d_exact {
            d + 1
        } else {
            d.saturating_sub(1)
        };
    }
    d.min(l)
}

/// The domain height l whose channel is `d` nodes wide at `l_over_d` ([`channel_nodes`]),
/// the one nearest d (l/d) when several are (`None` when none is).
pub fn height_for(d: usize, l_over_d: f64) -> Option<usize> {
    let near = (d as f64 * l_over_d).round() as i64;
    (0..=4i64)
        .flat_map(|k| [near - k, near + k])
        .filter(|&l| l >= d as i64)
        .map(|l| l as usize)
        .find(|&l| channel_nodes(l, l_over_d) == d)
}

fn finite_positive(file: &Path, key: &str, v: f64) -> Result<(), SceneError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(invalid(
            file,
            key,
            format!("must be a finite number > 0, got {v}"),
        ));
    }
    Ok(())
}

fn check_tau(file: &Path, tau: f64) -> Result<(), SceneError> {
    if !tau.is_finite() || tau <= 0.5 {
        return Err(invalid(
            file,
            "flow.tau",
            format!(
                "tau = {tau}: BGK needs tau > 1/2 (viscosity nu = (tau - 1/2)/3 must be positive)"
            ),
        ));
    }
    Ok(())
}

fn check_mach(
    file: &Path,
    key: &str,
    u: f64,
    warnings: &mut Vec<String>,
) -> Result<(), SceneError> {
    let ma = Units::mach(u.abs());
    if ma > MA_LIMIT {
        return Err(invalid(
            file,
            key,
            format!(
                "Mach number {ma:.3} (u = {u:.4} lattice units) is above the limit {MA_LIMIT}: \
                 lower the speed or raise the resolution"
            ),
        ));
    }
    if ma > MA_WARN {
        warnings.push(format!(
            "{key}: Mach number {ma:.3} is above {MA_WARN}; compressibility errors grow as Ma^2"
        ));
    }
    Ok(())
}

/// Validate and build.
pub(super) fn resolve(scene: Scene, file: &Path) -> Result<Resolved, SceneError> {
    let mut warnings = Vec::new();
    check_tau(file, scene.flow.tau)?;
    if !(scene.flow.magic.is_finite() && scene.flow.magic > 0.0) {
        return Err(invalid(
            file,
            "flow.magic",
            format!(
                "{}: the TRT magic parameter must be a finite number > 0",
                scene.flow.magic
            ),
        ));
    }
    let (mut domain, units, expansion) = match &scene.geometry {
        Geometry::Expansion(e) => {
            let (d, u, layout) = expansion(&scene, e, file, &mut warnings)?;
            (d, u, Some(layout))
        }
        Geometry::Box(_) => {
            let (d, u) = boxed(&scene, file, &mut warnings)?;
            (d, u, None)
        }
    };
    // Ca and the mass ratio refer to the fluid's density
    let units = units.with_rho_ref(super::capsules::reference_density(&domain));
    domain.collision = crate::lattice::CollisionModel {
        kind: scene.flow.collision,
        magic: scene.flow.magic,
    };
    let (steps, frame_steps) = schedule(&scene, file, &units, domain.fluid_nodes(), &mut warnings)?;
    if !scene.output.quantities.is_empty() {
        super::memory::frame_scale(file, domain.nx, domain.ny, scene.output.png_scale)?;
    }
    for (q, r) in &scene.output.ranges {
        if !(r[0].is_finite() && r[1].is_finite() && r[1] > r[0]) {
            return Err(invalid(
                file,
                &format!("output.ranges.{q}"),
                format!("[{}, {}]: needs finite lo < hi", r[0], r[1]),
            ));
        }
    }
    let capsules = match &scene.capsules {
        None => None,
        Some(spec) => {
            super::memory::membranes(file, spec, units.l_ref)?;
            let origin = match &expansion {
                Some(e) => [0.0, e.axis_y],
                None => [0.0, 0.0],
            };
            Some(super::capsules::resolve(
                spec, &domain, origin, &units, file,
            )?)
        }
    };
    let series_every = match scene.run.series_every {
        Some(0) => return Err(invalid(file, "run.series_every", "must be at least 1")),
        Some(n) => n,
        // 50 rows per time unit by default.
        None => (units.steps_per_t() / 50.0).round().max(1.0) as u64,
    };
    Ok(Resolved {
        series_every,
        capsules,
        source: file.to_path_buf(),
        scene,
        domain,
        units,
        steps,
        frame_steps,
        warnings,
        expansion,
    })
}

fn expansion(
    scene: &Scene,
    e: &Expansion,
    file: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Domain, Units, ExpansionLayout), SceneError> {
    let re = scene.flow.re.ok_or_else(|| {
        invalid(
            file,
            "flow.re",
            "missing: the expansion is given by its Reynolds number",
        )
    })?;
    finite_positive(file, "flow.re", re)?;
    finite_positive(file, "geometry.l_over_d", e.l_over_d)?;
    finite_positive(file, "geometry.lc_over_d", e.lc_over_d)?;
    finite_positive(file, "geometry.length_over_l", e.length_over_l)?;
    if e.l_over_d < 1.0 {
        return Err(invalid(
            file,
            "geometry.l_over_d",
            format!(
                "{} < 1: the channel cannot be wider than the domain",
                e.l_over_d
            ),
        ));
    }
    if scene.boundaries.is_some() {
        return Err(invalid(file, "boundaries", "the expansion fixes its own boundaries (inlet, walls, outlet); use geometry.inlet / geometry.outlet"));
    }
    if scene.flow.body_force.is_some() || scene.flow.u_ref.is_some() || scene.flow.l_ref.is_some() {
        return Err(invalid(file, "flow", "body_force, u_ref and l_ref are for box scenes; the expansion's scales are u_max and d"));
    }
    let l = e.l;
    let d = channel_nodes(l, e.l_over_d);
    if d < MIN_CHANNEL_NODES {
        return Err(invalid(
            file,
            "geometry.l",
            format!(
                "the channel would be {d} nodes wide (l = {l}, l/d = {}): at least {MIN_CHANNEL_NODES} are needed; raise l",
                e.l_over_d
            ),
        ));
    }
    let nx = (e.length_over_l * l as f64).round() as usize;
    super::memory::lattice(file, "geometry.l", nx, l)?;
    // With d = l (a straight channel) there is no step and L_c plays no part.
    let lc = if d == l {
        0
    } else {
        (e.lc_over_d * d as f64).round() as usize
    };
    if lc.saturating_add(2) > nx {
        return Err(invalid(
            file,
            "geometry.lc_over_d",
            format!("channel length {lc} nodes leaves no reservoir in a domain {nx} nodes long"),
        ));
    }
    let ny = l;
    let y0 = (l - d) / 2;
    let units = Units::channel(re, scene.flow.tau, d as f64);
    let (nu, u_max) = (units.nu(), units.u_ref);
    // u_max = Re nu / d: blame tau when it is the one far from the paper's 1
    let key = if scene.flow.tau > 1.0 {
        "flow.tau"
    } else {
        "flow.re"
    };
    check_mach(file, key, u_max, warnings).map_err(|_| {
        invalid(
            file,
            key,
            format!(
                "u_max = Re nu / d = {re} x {nu:.4e} / {d} = {u_max:.4e} (nu = (tau - 1/2)/3 with tau = {}) \
                 is Mach {:.3}, above the limit {MA_LIMIT}: lower flow.re or flow.tau, or raise geometry.l",
                scene.flow.tau,
                units.ma()
            ),
        )
    })?;
    let outlet_rho = match (e.outlet, e.outlet_rho) {
        (_, None) => 1.0,
        (Outlet::Pressure, Some(r)) if r.is_finite() && r > 0.5 && r < 1.5 => r,
        (Outlet::Pressure, Some(r)) => {
            return Err(invalid(
                file,
                "geometry.outlet_rho",
                format!("must be a finite density in (0.5, 1.5), got {r}"),
            ))
        }
        (_, Some(_)) => {
            return Err(invalid(
                file,
                "geometry.outlet_rho",
                "only applies to outlet = \"pressure\"",
            ))
        }
    };
    let outlet = match e.outlet {
        Outlet::Convective => EdgeBc::Convective,
        Outlet::Pressure => EdgeBc::Pressure { rho: outlet_rho },
        Outlet::ZeroGradient => EdgeBc::ZeroGradient,
    };
    let mut dom = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Velocity {
                u_max,
                profile: e.inlet,
            },
            outlet,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        scene.flow.tau,
    );
    for y in 0..ny {
        if y < y0 || y >= y0 + d {
            for x in 0..lc {
                let i = dom.idx(x, y);
                dom.solid[i] = true;
            }
        }
    }
    if outlet_rho != 1.0 {
        // start at rest at the outlet's density, not with a pressure step there
        dom.init_drho = Some(vec![outlet_rho - 1.0; nx * ny]);
    }
    let layout = ExpansionLayout {
        d,
        channel_y0: y0,
        lc,
        axis_y: (ny as f64 - 1.0) / 2.0,
    };
    Ok((dom, units, layout))
}

fn boxed(
    scene: &Scene,
    file: &Path,
    warnings: &mut Vec<String>,
) -> Result<(Domain, Units), SceneError> {
    let Geometry::Box(b) = &scene.geometry else {
        unreachable!()
    };
    if b.nx < 3 || b.ny < 3 {
        return Err(invalid(
            file,
            if b.nx < 3 {
                "geometry.nx"
            } else {
                "geometry.ny"
            },
            format!("{} x {} nodes: a box needs at least 3 x 3", b.nx, b.ny),
        ));
    }
    super::memory::lattice(
        file,
        if b.nx >= b.ny {
            "geometry.nx"
        } else {
            "geometry.ny"
        },
        b.nx,
        b.ny,
    )?;
    if scene.flow.re.is_some() {
        return Err(invalid(
            file,
            "flow.re",
            "a box scene is given in lattice units (tau, boundary speeds, body_force), not by Re",
        ));
    }
    let bc = scene.boundaries.ok_or_else(|| {
        invalid(
            file,
            "boundaries",
            "missing: a box needs left, right, bottom and top",
        )
    })?;
    let edges: [EdgeBc; 4] = [
        bc.left.into(),
        bc.right.into(),
        bc.bottom.into(),
        bc.top.into(),
    ];
    for (side, e) in Side::ALL.iter().zip(edges) {
        let key = format!("boundaries.{}", side_name(*side));
        match e {
            EdgeBc::Periodic => {
                let opposite = match side {
                    Side::Left => edges[1],
                    Side::Right => edges[0],
                    Side::Bottom => edges[3],
                    Side::Top => edges[2],
                };
                if opposite != EdgeBc::Periodic {
                    return Err(invalid(
                        file,
                        &key,
                        "periodic must be paired with a periodic opposite edge",
                    ));
                }
            }
            EdgeBc::Velocity { u_max, .. } => {
                if !u_max.is_finite() {
                    return Err(invalid(file, &format!("{key}.u_max"), "must be finite"));
                }
                if u_max < 0.0 {
                    return Err(invalid(
                        file,
                        &format!("{key}.u_max"),
                        format!("{u_max}: the peak speed into the domain must be >= 0 (an outflow is a pressure, convective or zero_gradient edge)"),
                    ));
                }
                check_mach(file, &format!("{key}.u_max"), u_max, warnings)?;
            }
            EdgeBc::MovingWall { speed } => {
                if !speed.is_finite() {
                    return Err(invalid(file, &format!("{key}.speed"), "must be finite"));
                }
                check_mach(file, &format!("{key}.speed"), speed, warnings)?;
            }
            EdgeBc::Pressure { rho } if !(rho.is_finite() && rho > 0.5 && rho < 1.5) => {
                return Err(invalid(
                    file,
                    &format!("{key}.rho"),
                    format!(
                        "{rho}: a density outside (0.5, 1.5) is far beyond the low-Mach regime"
                    ),
                ));
            }
            _ => {}
        }
    }
    let mut dom = Domain::new_box(b.nx, b.ny, edges, scene.flow.tau);
    if let Some(f) = scene.flow.body_force {
        if !(f[0].is_finite() && f[1].is_finite()) {
            return Err(invalid(file, "flow.body_force", "must be finite"));
        }
        dom.body_force = f;
    }
    for (k, ob) in b.obstacles.iter().enumerate() {
        let key = format!("geometry.obstacles[{k}]");
        let (xa, ya, xb, yb) = match *ob {
            Obstacle::Rect { x0, y0, x1, y1 } => {
                if x1 < x0 || y1 < y0 {
                    return Err(invalid(file, &key, "rect needs x0 <= x1 and y0 <= y1"));
                }
                (x0, y0, x1, y1)
            }
            Obstacle::Circle { cx, cy, r } => {
                finite_positive(file, &format!("{key}.r"), r)?;
                (cx - r, cy - r, cx + r, cy + r)
            }
        };
        let (w, h) = ((b.nx - 1) as f64, (b.ny - 1) as f64);
        if !(xa >= 0.0 && ya >= 0.0 && xb <= w && yb <= h) {
            return Err(invalid(
                file,
                &key,
                format!("extends over [{xa}, {xb}] x [{ya}, {yb}], outside the domain [0, {w}] x [0, {h}]"),
            ));
        }
        for y in 0..b.ny {
            for x in 0..b.nx {
                let (px, py) = (x as f64, y as f64);
                let inside = match *ob {
                    Obstacle::Rect { x0, y0, x1, y1 } => {
                        px >= x0 && px <= x1 && py >= y0 && py <= y1
                    }
                    Obstacle::Circle { cx, cy, r } => {
                        (px - cx).powi(2) + (py - cy).powi(2) <= r * r
                    }
                };
                if inside {
                    let i = dom.idx(x, y);
                    dom.solid[i] = true;
                }
            }
        }
    }
    if dom.fluid_nodes() == 0 {
        return Err(invalid(file, "geometry.obstacles", "no fluid node is left"));
    }
    let fastest = edges
        .iter()
        .map(|e| match e {
            EdgeBc::Velocity { u_max, .. } => u_max.abs(),
            EdgeBc::MovingWall { speed } => speed.abs(),
            _ => 0.0,
        })
        .fold(0.0, f64::max);
    let u_ref = match scene.flow.u_ref {
        Some(u) => {
            finite_positive(file, "flow.u_ref", u)?;
            u
        }
        None if fastest > 0.0 => fastest,
        None => return Err(invalid(
            file,
            "flow.u_ref",
            "missing: no boundary moves the fluid, so give the velocity scale for u/u_ref and t*",
        )),
    };
    let l_ref = scene.flow.l_ref.unwrap_or(b.ny as f64);
    finite_positive(file, "flow.l_ref", l_ref)?;
    Ok((dom, Units::boxed(l_ref, u_ref, scene.flow.tau)))
}

/// Lower-case edge name as in the scene file.
pub fn side_name(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
        Side::Bottom => "bottom",
        Side::Top => "top",
    }
}

/// Most steps a run may have: 1e12 is weeks of a fast GPU on a small lattice.
pub const MAX_STEPS: u64 = 1_000_000_000_000;
/// Most frames a run may write.
pub const MAX_FRAMES: u64 = 1_000_000;

fn schedule(
    scene: &Scene,
    file: &Path,
    units: &Units,
    fluid_nodes: usize,
    warnings: &mut Vec<String>,
) -> Result<(u64, Vec<u64>), SceneError> {
    let r = &scene.run;
    let too_long = |key: &str, steps: f64| {
        invalid(
            file,
            key,
            format!(
                "{steps:.3e} steps over {fluid_nodes} fluid nodes ({:.1e} hours at 1000 MLUPs) is more than the {MAX_STEPS:.0e} steps a run may have",
                steps / 1e9 / 3600.0 * fluid_nodes as f64
            ),
        )
    };
    let steps = match (r.until, r.steps) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                file,
                "run.steps",
                "give either run.until (t*) or run.steps, not both",
            ))
        }
        (Some(t), None) => {
            if !(t.is_finite() && t >= 0.0) {
                return Err(invalid(
                    file,
                    "run.until",
                    format!("{t}: must be a finite t* >= 0"),
                ));
            }
            let s = units.steps_at(t);
            if s > MAX_STEPS as f64 {
                return Err(too_long("run.until", s));
            }
            s as u64
        }
        (None, Some(s)) if s > MAX_STEPS => return Err(too_long("run.steps", s as f64)),
        (None, Some(s)) => s,
        (None, None) => {
            return Err(invalid(
                file,
                "run.until",
                "missing: give the end time as run.until (t*) or run.steps",
            ))
        }
    };
    if r.check_every == 0 {
        return Err(invalid(file, "run.check_every", "must be at least 1"));
    }
    if !(r.rho_band.is_finite() && r.rho_band > 0.0) {
        return Err(invalid(file, "run.rho_band", "must be a finite number > 0"));
    }
    finite_positive(file, "run.steady_window", r.steady_window)?;
    finite_positive(file, "run.steady_tol", r.steady_tol)?;
    if !(r.mach_limit.is_finite() && r.mach_limit > 0.0) {
        return Err(invalid(
            file,
            "run.mach_limit",
            "must be a finite number > 0",
        ));
    }
    let mut frames: Vec<u64> = match (&r.frames_at, r.frame_every) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                file,
                "run.frame_every",
                "give either run.frames_at (t*) or run.frame_every (steps), not both",
            ))
        }
        (Some(ts), None) => {
            let mut v = Vec::new();
            let mut late = Vec::new();
            for (k, t) in ts.iter().enumerate() {
                if !(t.is_finite() && *t >= 0.0) {
                    return Err(invalid(
                        file,
                        &format!("run.frames_at[{k}]"),
                        format!("{t}: must be a finite t* >= 0"),
                    ));
                }
                let s = units.steps_at(*t);
                if s <= steps as f64 {
                    v.push(s as u64);
                } else {
                    late.push(*t);
                }
            }
            if !late.is_empty() {
                let end = units.t_star(steps);
                warnings.push(format!(
                    "run.frames_at: {} frame(s) after the end time t* = {end:.4} are not written ({late:?}){}",
                    late.len(),
                    if v.is_empty() { "; a frame is written at the end instead" } else { "" }
                ));
                if v.is_empty() {
                    v.push(steps);
                }
            }
            v
        }
        (None, Some(0)) => return Err(invalid(file, "run.frame_every", "must be at least 1")),
        (None, Some(n)) => {
            if steps / n >= MAX_FRAMES {
                return Err(invalid(
                    file,
                    "run.frame_every",
                    format!(
                        "{n} steps between frames makes {} frames over {steps} steps; at most {MAX_FRAMES}",
                        steps / n + 1
                    ),
                ));
            }
            (0..=steps)
                .step_by(usize::try_from(n).unwrap_or(usize::MAX))
                .collect()
        }
        (None, None) => vec![steps],
    };
    frames.sort_unstable();
    frames.dedup();
    Ok((steps, frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_height_is_found_for_every_channel_width_it_can_give() {
        for l_over_d in [1.0, 2.5, 5.0, 3.0, 1.7] {
            for d in 4..60 {
                match height_for(d, l_over_d) {
                    Some(l) => {
                        assert_eq!(channel_nodes(l, l_over_d), d, "l/d {l_over_d}, d {d}");
                        assert!((l as f64 - d as f64 * l_over_d).abs() <= 4.0);
                    }
                    None => {
                        let near = (d as f64 * l_over_d) as usize;
                        assert!((near.saturating_sub(8)..near + 8)
                            .all(|l| channel_nodes(l, l_over_d) != d));
                    }
                }
            }
        }
        assert_eq!(height_for(20, 5.0), Some(100));
        assert_eq!(height_for(12, 2.5), Some(30));
        assert_eq!(height_for(20, 1.0), Some(20));
    }

    /// The backend's tests run `backend::test_domains::default_expansion`, built
    /// without `scene`: it must be the built-in default scene's domain.
    #[test]
    fn the_backend_tests_expansion_is_the_default_scene() {
        for l in [30, 40] {
            let ov = crate::scene::Overrides {
                l: Some(l),
                ..Default::default()
            };
            let scene = crate::scene::default_scene(&ov).unwrap().domain;
            assert_eq!(
                crate::backend::test_domains::default_expansion(l),
                scene,
                "l = {l}"
            );
        }
    }
}
