//! What one step of a resolved scene executes on a backend, pass by pass, and what
//! each output costs: what `capflow check` prints, so that a user sees which effects
//! the scene switches on before paying for them.

use super::Resolved;
use crate::domain::{EdgeBc, Side};
use crate::lattice::CollisionKind;
use crate::membrane::{BendingForm, Coupling, Traction};
use std::fmt::Write;

/// Which backend the listing is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    /// The CPU path.
    Cpu,
    /// The GPU path.
    Gpu,
}

fn edge(e: EdgeBc) -> &'static str {
    match e {
        EdgeBc::Wall => "bounce-back wall",
        EdgeBc::MovingWall { .. } => "moving wall",
        EdgeBc::Velocity { .. } => "zou-he velocity",
        EdgeBc::Pressure { .. } => "zou-he pressure",
        EdgeBc::Convective => "convective outlet",
        EdgeBc::ZeroGradient => "zero-gradient outlet",
        EdgeBc::Periodic => "periodic",
    }
}

/// The passes of one step, one line each (e.g. "stream_collide (bgk, no force)").
pub fn step_passes(res: &Resolved, path: Path) -> Vec<String> {
    let d = &res.domain;
    let caps = res.capsules.as_ref();
    let body = d.body_force != [0.0; 2];
    let coll = match d.collision.kind {
        CollisionKind::Bgk => "bgk".to_string(),
        CollisionKind::Trt => format!("trt, magic {}", d.collision.magic),
    };
    let force = match (body, caps.is_some()) {
        (false, false) => match path {
            Path::Cpu => "no force: Guo term and force reads skipped",
            Path::Gpu => "no force: NO_FORCE pipelines, Guo term and force reads skipped",
        },
        (true, false) => "uniform body force, Guo term",
        (false, true) => match path {
            Path::Cpu => "Guo term with the marker force field on the rows that hold it",
            Path::Gpu => "forcing pipelines: force field read and Guo term on every node",
        },
        (true, true) => "body force + marker force field, Guo term",
    };
    let mut v = vec![format!("stream_collide ({coll}; {force})")];
    let sides: Vec<String> = Side::ALL
        .iter()
        .map(|s| format!("{} {}", super::geometry::side_name(*s), edge(d.edge(*s))))
        .collect();
    let solids = d.solid.iter().any(|s| *s);
    v.push(format!(
        "boundary: {}{}",
        sides.join(", "),
        if solids {
            "; bounce-back off solid nodes"
        } else {
            ""
        }
    ));
    let Some(c) = caps else {
        v.push("no IB (no capsules)".into());
        return v;
    };
    let p = &c.params;
    let nv: usize = c.capsules.iter().map(|c| c.nv()).sum();
    let n = c.capsules.len();
    let mut forces = vec!["stretching".to_string()];
    if p.e_b > 0.0 {
        forces.push(format!(
            "bending ({})",
            match p.bending {
                BendingForm::Gradient => "gradient",
                BendingForm::Paper => "paper eq. 8",
            }
        ));
    }
    if p.k_a > 0.0 {
        forces.push("area".into());
    }
    if n > 1 && p.repulsion_strength > 0.0 {
        forces.push(format!("repulsion between {n} capsules"));
    }
    v.push(format!(
        "membrane forces on {nv} vertices of {n} capsule{}: {}",
        if n == 1 { "" } else { "s" },
        forces.join(", ")
    ));
    let probes = match (c.coupling, p.hydrodynamic) {
        (Coupling::Dynamic, true) => {
            let per = if p.traction == Traction::Jump { 2 } else { 1 };
            format!(
                " + {} hydrodynamic probes ({} dx off the membrane)",
                per * nv,
                p.probe_distance
            )
        }
        (Coupling::Dynamic, false) => " (hydrodynamic probes off)".into(),
        _ => String::new(),
    };
    let kernel = serde_json::to_value(c.kernel)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    v.push(format!(
        "interpolate ({kernel} kernel): {nv} markers{probes}"
    ));
    v.push(format!("spread: {nv} marker forces into the force field"));
    v
}

/// The passes and the output costs, as `capflow check` prints them.
pub fn describe(res: &Resolved, path: Path) -> String {
    let mut s = String::new();
    let name = match path {
        Path::Cpu => "CPU",
        Path::Gpu => "GPU",
    };
    let _ = writeln!(s, "one step on the {name} path:");
    for p in step_passes(res, path) {
        let _ = writeln!(s, "  - {p}");
    }
    let steps = res.steps.max(1) as f64;
    let frames = res.frame_steps.len();
    let q = res.scene.output.quantities.len();
    let checks = res.steps / res.scene.run.check_every.max(1);
    let _ = writeln!(
        s,
        "outputs (a fields pass reads the lattice once, about one step's traffic):"
    );
    let _ = writeln!(
        s,
        "  - frames: {frames} x (fields pass + {q} PNG{}) = {:.2e} of the steps",
        if res.scene.output.vtk { " + VTI" } else { "" },
        frames as f64 / steps
    );
    let _ = writeln!(
        s,
        "  - stability checks: every {} steps, {checks} fields passes = {:.2e} of the steps",
        res.scene.run.check_every,
        checks as f64 / steps
    );
    if res.capsules.is_some() {
        let _ = writeln!(
            s,
            "  - capsules.csv: a row per capsule every {} steps (membrane diagnostics, no fluid read)",
            res.series_every
        );
    }
    s
}
