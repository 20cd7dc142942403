//! "What does accuracy cost in time": one expansion scene at several resolutions and
//! precisions, each compared with the finest (highest-precision) run at common
//! physical points, next to its wall time.

use crate::backend::{self, BackendKind, Precision};
use crate::domain::Fields;
use crate::scene::{self, Overrides, Resolved, SceneError};
use serde::Serialize;
use std::fmt;
use std::path::Path;
use std::time::Instant;

/// One run of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Domain height l in nodes.
    pub l: usize,
    /// Channel width d in nodes.
    pub d: usize,
    /// Precision of the populations.
    pub precision: Precision,
    /// Fluid nodes.
    pub nodes: usize,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the stepping, seconds.
    pub wall_s: f64,
    /// Million node updates per second.
    pub mlups: f64,
    /// RMS of |u - u_ref| / u_max over the run's fluid nodes (None for the reference).
    pub l2: Option<f64>,
    /// Largest |u - u_ref| / u_max.
    pub max: Option<f64>,
}

/// The study's result.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// Scene name.
    pub scene: String,
    /// t* compared at.
    pub t_star: f64,
    /// Backend that ran.
    pub backend: String,
    /// One row per (l, precision), the reference last.
    pub rows: Vec<Row>,
}

/// Why the study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A resolution or the scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The backend could not start.
    #[error(transparent)]
    Backend(#[from] backend::BackendError),
    /// Something else the study needs.
    #[error("{0}")]
    Invalid(String),
}

struct Done {
    res: Resolved,
    fields: Fields,
    row: Row,
}

/// Run `scene` (an expansion; None: the built-in default) at each height in `ls` and each precision, to time t*
/// `until`, and compare every run with the finest one.
pub fn run(
    scene: Option<&Path>,
    ls: &[usize],
    precisions: &[Precision],
    until: f64,
    kind: BackendKind,
    threads: usize,
) -> Result<Study, StudyError> {
    if ls.is_empty() || precisions.is_empty() {
        return Err(StudyError::Invalid(
            "give at least one --l and one --precision".into(),
        ));
    }
    let mut done = Vec::new();
    let mut backend_name = String::new();
    for &l in ls {
        for &p in precisions {
            let ov = Overrides {
                l: Some(l),
                until: Some(until),
                ..Default::default()
            };
            let res = match scene {
                Some(p) => scene::load(p, &ov)?,
                None => scene::default_scene(&ov)?,
            };
            let lay = res.expansion.ok_or_else(|| {
                StudyError::Invalid("the study needs an expansion scene (it varies l)".into())
            })?;
            if res.capsules.is_some() {
                return Err(StudyError::Invalid(
                    "the study compares fluid fields; use a scene without capsules".into(),
                ));
            }
            let (mut b, _) = backend::create(kind, p, &res.domain, threads)?;
            backend_name = b.info().kind;
            let t = Instant::now();
            b.step(res.steps);
            let fields = b.fields();
            let wall_s = t.elapsed().as_secs_f64();
            let nodes = res.domain.fluid_nodes();
            eprintln!(
                "  l = {l:>4} ({}) done in {wall_s:.1} s",
                b.info().precision
            );
            let row = Row {
                l,
                d: lay.d,
                precision: p,
                nodes,
                steps: res.steps,
                wall_s,
                mlups: nodes as f64 * res.steps as f64 / wall_s.max(1e-9) / 1e6,
                l2: None,
                max: None,
            };
            done.push(Done { res, fields, row });
        }
    }
    // The reference: the finest lattice, in its highest precision.
    let r = (0..done.len())
        .max_by_key(|&k| (done[k].row.l, done[k].row.precision == Precision::F64))
        .expect("at least one run");
    let mut rows = Vec::new();
    for (k, run) in done.iter().enumerate() {
        let mut row = run.row.clone();
        if k != r {
            let (l2, max) = compare(&run.res, &run.fields, &done[r].res, &done[r].fields);
            row.l2 = Some(l2);
            row.max = Some(max);
            rows.push(row);
        }
    }
    rows.push(done[r].row.clone());
    Ok(Study {
        scene: done[r]
            .res
            .scene
            .name
            .clone()
            .unwrap_or_else(|| done[r].res.source.display().to_string()),
        t_star: until,
        backend: backend_name,
        rows,
    })
}

/// Node (x, y) of a run sits at X = (x + 1/2)/d, Y = (y - axis)/d in units of d: the
/// step's face (half a spacing before the first reservoir node) is at L_c/d for every
/// resolution, the walls at +-l/(2d).
fn compare(a: &Resolved, fa: &Fields, r: &Resolved, fr: &Fields) -> (f64, f64) {
    let (la, lr) = (a.expansion.unwrap(), r.expansion.unwrap());
    let (da, dr) = (la.d as f64, lr.d as f64);
    let (ua, ur) = (a.u_ref, r.u_ref);
    let dom = &r.domain;
    let (mut sum, mut n, mut max) = (0.0, 0usize, 0.0f64);
    for y in 0..a.domain.ny {
        for x in 0..a.domain.nx {
            let i = a.domain.idx(x, y);
            if a.domain.solid[i] {
                continue;
            }
            let xr = (x as f64 + 0.5) / da * dr - 0.5;
            let yr = lr.axis_y + (y as f64 - la.axis_y) / da * dr;
            let (x0, y0) = (xr.floor(), yr.floor());
            if x0 < 0.0 || y0 < 0.0 || x0 as usize + 1 >= dom.nx || y0 as usize + 1 >= dom.ny {
                continue;
            }
            let (x0, y0) = (x0 as usize, y0 as usize);
            let (tx, ty) = (xr - x0 as f64, yr - y0 as f64);
            let corners = [
                (x0, y0, (1.0 - tx) * (1.0 - ty)),
                (x0 + 1, y0, tx * (1.0 - ty)),
                (x0, y0 + 1, (1.0 - tx) * ty),
                (x0 + 1, y0 + 1, tx * ty),
            ];
            if corners
                .iter()
                .any(|(cx, cy, _)| dom.solid[dom.idx(*cx, *cy)])
            {
                continue;
            }
            let (mut ux, mut uy) = (0.0, 0.0);
            for (cx, cy, w) in corners {
                let j = dom.idx(cx, cy);
                ux += w * fr.ux[j];
                uy += w * fr.uy[j];
            }
            let e = (fa.ux[i] / ua - ux / ur).hypot(fa.uy[i] / ua - uy / ur);
            sum += e * e;
            n += 1;
            max = max.max(e);
        }
    }
    ((sum / n.max(1) as f64).sqrt(), max)
}

impl fmt::Display for Study {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "accuracy against cost: {} at t* = {} ({} backend)",
            self.scene, self.t_star, self.backend
        )?;
        writeln!(f, "error: |u - u_ref| / u_max at each run's fluid nodes, u_ref the last row bilinearly sampled")?;
        writeln!(
            f,
            "{:>6} {:>5} {:>5} {:>9} {:>9} {:>9} {:>7} {:>10} {:>10}",
            "l", "d", "prec", "nodes", "steps", "wall s", "MLUPs", "rms err", "max err"
        )?;
        for r in &self.rows {
            let e = |v: Option<f64>| v.map_or("(ref)".to_string(), |x| format!("{x:.3e}"));
            writeln!(
                f,
                "{:>6} {:>5} {:>5} {:>9} {:>9} {:>9.2} {:>7.0} {:>10} {:>10}",
                r.l,
                r.d,
                match r.precision {
                    Precision::F32 => "f32",
                    Precision::F64 => "f64",
                },
                r.nodes,
                r.steps,
                r.wall_s,
                r.mlups,
                e(r.l2),
                e(r.max)
            )?;
        }
        Ok(())
    }
}
