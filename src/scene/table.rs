//! The unit table printed by `capflow check` and at the start of a run: a view of
//! the scene's [`Units`](crate::lattice::units::Units) (every value is one of its
//! conversions), with the scales named as the scene names them (u_max and d for the
//! paper's channel, u_ref and l_ref for a box).

use super::Resolved;
use crate::domain::{EdgeBc, Profile, Side};
use crate::lattice::units::Scale;
use serde::Serialize;
use std::fmt;

/// Derived lattice values of a resolved scene.
#[derive(Debug, Clone, Serialize)]
pub struct UnitTable {
    /// Scene name.
    pub name: String,
    /// Lattice size.
    pub nx: usize,
    /// Lattice size.
    pub ny: usize,
    /// Fluid nodes.
    pub fluid_nodes: usize,
    /// Which scales u_ref and l_ref are: "channel" (u_max, d) or "box" (u_ref, l_ref).
    pub scale: Scale,
    /// Relaxation time.
    pub tau: f64,
    /// Collision operator, in words ("bgk", "trt (magic 0.1875)").
    pub collision: String,
    /// Kinematic viscosity, lattice units.
    pub nu: f64,
    /// Velocity scale u_max (expansion) or u_ref (box), lattice units.
    pub u_ref: f64,
    /// Mach number of u_ref.
    pub mach: f64,
    /// Length scale d (expansion, as rounded) or l_ref (box), nodes.
    pub l_ref: f64,
    /// Reynolds number Re = u_ref l_ref / nu.
    pub re: f64,
    /// Steps per time unit T = l_ref / u_ref.
    pub steps_per_t: f64,
    /// Steps to the end time.
    pub steps: u64,
    /// End time t*.
    pub t_end: f64,
    /// Frames to write.
    pub frames: usize,
    /// Membrane stretching constant k_s = rho nu u_ref / Ca, when capsules are present.
    pub k_s: Option<f64>,
    /// Edge conditions as `summary.json` writes them (`left: Velocity { .. }`, Rust's
    /// debug form; kept so that summaries compare across versions).
    pub edges: Vec<String>,
    /// The same in words, as `capflow check` and a run print them
    /// (`left: velocity inlet, parabolic, u_max = 0.05`).
    #[serde(skip)]
    pub edges_in_words: Vec<String>,
}

/// An edge condition in words, e.g. "velocity inlet, parabolic, u_max = 0.05" (values
/// to 6 significant digits).
pub fn edge_in_words(e: &EdgeBc) -> String {
    let short = |x: f64| format!("{x:.5e}").parse::<f64>().unwrap_or(x);
    match *e {
        EdgeBc::Wall => "wall (no slip)".into(),
        EdgeBc::MovingWall { speed } => format!("moving wall, speed = {}", short(speed)),
        EdgeBc::Velocity { u_max, profile } => {
            let way = if u_max < 0.0 { "outlet" } else { "inlet" };
            let profile = match profile {
                Profile::Parabolic => "parabolic",
                Profile::Uniform => "uniform",
            };
            format!("velocity {way}, {profile}, u_max = {}", short(u_max))
        }
        EdgeBc::Pressure { rho } => format!("pressure, rho = {}", short(rho)),
        EdgeBc::Convective => "convective outflow".into(),
        EdgeBc::ZeroGradient => "zero gradient".into(),
        EdgeBc::Periodic => "periodic".into(),
    }
}

impl UnitTable {
    /// Build from a resolved scene.
    pub fn new(r: &Resolved) -> Self {
        let (d, u) = (&r.domain, &r.units);
        let edges = |words: fn(&EdgeBc) -> String| -> Vec<String> {
            Side::ALL
                .iter()
                .map(|s| format!("{}: {}", super::geometry::side_name(*s), words(&d.edge(*s))))
                .collect()
        };
        Self {
            name: r
                .scene
                .name
                .clone()
                .unwrap_or_else(|| r.source.display().to_string()),
            nx: d.nx,
            ny: d.ny,
            fluid_nodes: d.fluid_nodes(),
            scale: u.scale,
            tau: u.tau,
            collision: match d.collision.kind {
                crate::lattice::CollisionKind::Bgk => "bgk".into(),
                crate::lattice::CollisionKind::Trt => format!("trt (magic {})", d.collision.magic),
            },
            nu: u.nu(),
            u_ref: u.u_ref,
            mach: u.ma(),
            l_ref: u.l_ref,
            re: u.re(),
            steps_per_t: u.steps_per_t(),
            steps: r.steps,
            t_end: u.t_star(r.steps),
            frames: r.frame_steps.len(),
            k_s: r.capsules.as_ref().map(|c| c.params.k_s),
            edges: edges(|e| format!("{e:?}")),
            edges_in_words: edges(edge_in_words),
        }
    }
}

impl fmt::Display for UnitTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let row = |f: &mut fmt::Formatter<'_>, k: &str, v: String| writeln!(f, "  {k:<28} {v}");
        let (u, l) = (self.scale.velocity(), self.scale.length());
        writeln!(f, "scene: {}", self.name)?;
        row(
            f,
            "lattice nx x ny",
            format!(
                "{} x {} ({} fluid nodes)",
                self.nx, self.ny, self.fluid_nodes
            ),
        )?;
        row(f, "tau", format!("{}", self.tau))?;
        row(f, "collision", self.collision.clone())?;
        row(f, "nu = (tau - 1/2)/3", format!("{:.6e}", self.nu))?;
        row(f, &format!("{u} (lattice)"), format!("{:.6e}", self.u_ref))?;
        row(f, &format!("Ma = {u} / cs"), format!("{:.3e}", self.mach))?;
        row(f, &format!("{l} (nodes)"), format!("{}", self.l_ref))?;
        row(f, &format!("Re = {u} {l} / nu"), format!("{:.4}", self.re))?;
        row(
            f,
            &format!("k_s = rho nu {u} / Ca"),
            self.k_s
                .map_or("n/a (no capsules)".into(), |k| format!("{k:.6e}")),
        )?;
        row(
            f,
            &format!("T = {l} / {u} (steps)"),
            format!("{:.1}", self.steps_per_t),
        )?;
        row(
            f,
            "steps to end",
            format!("{} (t* = {:.3})", self.steps, self.t_end),
        )?;
        row(f, "frames", format!("{}", self.frames))?;
        row(
            f,
            "node updates",
            format!("{:.3e}", self.steps as f64 * self.fluid_nodes as f64),
        )?;
        for e in &self.edges_in_words {
            row(f, "edge", e.clone())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::{parse, resolve, Overrides};
    use std::path::Path;

    fn table(text: &str) -> String {
        let f = Path::new("t.toml");
        let r = resolve(parse(text, f).unwrap(), f, &Overrides::default()).unwrap();
        r.unit_table().to_string()
    }

    #[test]
    fn the_scales_are_named_as_the_scene_names_them() {
        let exp = table(
            "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 0.01\n",
        );
        for k in [
            "u_max (lattice)",
            "d (nodes)",
            "Re = u_max d / nu",
            "T = d / u_max (steps)",
        ] {
            assert!(exp.contains(k), "missing `{k}` in:\n{exp}");
        }
        let boxed = table(
            "[geometry]\ntype = \"box\"\nnx = 16\nny = 8\n[flow]\ntau = 0.8\nu_ref = 0.01\n\
             [boundaries]\nleft = { type = \"periodic\" }\nright = { type = \"periodic\" }\n\
             bottom = { type = \"wall\" }\ntop = { type = \"moving_wall\", speed = 0.01 }\n\
             [run]\nsteps = 10\n",
        );
        for k in [
            "u_ref (lattice)",
            "Ma = u_ref / cs",
            "l_ref (nodes)",
            "Re = u_ref l_ref / nu",
            "T = l_ref / u_ref (steps)",
        ] {
            assert!(boxed.contains(k), "missing `{k}` in:\n{boxed}");
        }
        assert!(
            !boxed.contains("u_max") && !boxed.contains("d (nodes)"),
            "{boxed}"
        );
    }

    #[test]
    fn edges_are_printed_in_words() {
        let exp = table(
            "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 0.01\n",
        );
        let boxed = table(
            "[geometry]\ntype = \"box\"\nnx = 16\nny = 8\n[flow]\ntau = 0.8\nu_ref = 0.01\n\
             [boundaries]\nleft = { type = \"velocity\", u_max = 0.02, profile = \"uniform\" }\n\
             right = { type = \"pressure\", rho = 1.0 }\n\
             bottom = { type = \"wall\" }\ntop = { type = \"moving_wall\", speed = 0.01 }\n\
             [run]\nsteps = 10\n",
        );
        let edge_rows = |t: &str| -> Vec<String> {
            t.lines()
                .filter_map(|l| l.trim().strip_prefix("edge"))
                .map(|r| r.trim().to_string())
                .collect()
        };
        let exp_edges = edge_rows(&exp);
        assert_eq!(exp_edges.len(), 4, "{exp}");
        // u_max = Re nu / d = 0.1 (1/6) / 8, to 6 significant digits
        assert_eq!(
            exp_edges[0], "left: velocity inlet, parabolic, u_max = 0.00208333",
            "{exp}"
        );
        assert!(
            exp_edges.iter().any(|e| e == "top: wall (no slip)"),
            "{exp}"
        );
        assert_eq!(
            edge_rows(&boxed),
            [
                "left: velocity inlet, uniform, u_max = 0.02",
                "right: pressure, rho = 1",
                "bottom: wall (no slip)",
                "top: moving wall, speed = 0.01",
            ],
            "{boxed}"
        );
        for t in [&exp, &boxed] {
            assert!(!t.contains('{') && !t.contains("Velocity"), "{t}");
        }
    }
}
