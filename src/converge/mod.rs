//! "What does accuracy cost in time": one expansion scene swept over resolution and
//! the knobs that trade accuracy for time (precision, tau, collision, coupling,
//! transfer kernel), each run compared with the reference run (the finest lattice,
//! f64, the first value listed of every other knob) next to its wall time, steps,
//! MLUPs and memory. A capsule scene is compared on its capsule observables at common
//! t* samples ([`capsules`]) as well as on the fluid field; [`order`] gives the
//! observed order of convergence from the three finest runs of each setting, and
//! [`report`] the table and the error-against-wall-time plots.

pub mod capsules;
pub mod order;
pub mod report;

use crate::backend::{self, BackendKind, Precision};
use crate::domain::Fields;
use crate::ib::TransferKernel;
use crate::lattice::CollisionKind;
use crate::membrane::Coupling;
use crate::scene::{self, Overrides, Resolved, SceneError};
use capsules::{CapsuleErrors, Series};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to sweep. Empty knob lists keep the scene's own value.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Expansion scene (None: the built-in default scene).
    pub scene: Option<PathBuf>,
    /// Domain heights l.
    pub ls: Vec<usize>,
    /// Channel widths d, run instead of `ls` when not empty.
    pub ds: Vec<usize>,
    /// Precisions.
    pub precisions: Vec<Precision>,
    /// Relaxation times (Re, and so u_max = Re nu / d, kept).
    pub taus: Vec<f64>,
    /// Collision operators.
    pub collisions: Vec<CollisionKind>,
    /// Capsule couplings (capsule scenes only).
    pub couplings: Vec<Coupling>,
    /// Transfer kernels (capsule scenes only).
    pub kernels: Vec<TransferKernel>,
    /// End time t*, where the fields are compared.
    pub until: f64,
    /// Capsule observables are sampled at t* = k until / samples, k = 0..=samples.
    pub samples: usize,
    /// Backend.
    pub kind: BackendKind,
    /// CPU threads.
    pub threads: usize,
}

/// The knobs of one run other than l.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Setting {
    /// Precision of the populations.
    pub precision: Precision,
    /// Relaxation time.
    pub tau: f64,
    /// Collision operator.
    pub collision: CollisionKind,
    /// Coupling (capsule scenes).
    pub coupling: Option<Coupling>,
    /// Transfer kernel (capsule scenes).
    pub kernel: Option<TransferKernel>,
}

impl Setting {
    /// Short label, e.g. "f64 bgk tau=1 dynamic mls".
    pub fn label(&self) -> String {
        let mut s = format!(
            "{} {} tau={}",
            name(&self.precision),
            name(&self.collision),
            self.tau
        );
        if let Some(c) = self.coupling {
            s += &format!(" {}", name(&c));
        }
        if let Some(k) = self.kernel {
            s += &format!(" {}", name(&k));
        }
        s
    }
}

/// The snake_case name serde gives a value.
fn name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// One run of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Domain height l in nodes.
    pub l: usize,
    /// Channel width d in nodes.
    pub d: usize,
    /// Precision of the populations.
    pub precision: Precision,
    /// The other knobs.
    pub setting: Setting,
    /// Fluid nodes.
    pub nodes: usize,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the stepping (capsules included), seconds.
    pub wall_s: f64,
    /// Million fluid-node updates per second.
    pub mlups: f64,
    /// Memory of the two population buffers and the force field, MiB.
    pub memory_mib: f64,
    /// RMS of |u - u_ref| / u_max over the run's fluid nodes at the end (None for the
    /// reference or a failed run).
    pub l2: Option<f64>,
    /// Largest |u - u_ref| / u_max.
    pub max: Option<f64>,
    /// Capsule observables against the reference (capsule scenes).
    pub capsules: Option<CapsuleErrors>,
    /// Why the run stopped early (a membrane invariant or a non-finite field).
    pub failure: Option<String>,
    /// Whether this is the reference run.
    pub reference: bool,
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
    /// One row per run, the reference last.
    pub rows: Vec<Row>,
    /// Observed orders of convergence, one per setting with three or more heights.
    pub orders: Vec<order::Order>,
    /// The t* samples of the capsule observables (empty without capsules).
    pub samples: Vec<f64>,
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

/// A finished run with what the comparisons need.
pub(crate) struct Done {
    pub res: Resolved,
    pub fields: Option<Fields>,
    pub series: Option<Series>,
    pub row: Row,
}

/// Run `scene` (an expansion; None: the built-in default) at each height in `ls` and
/// each precision to time t* `until`, and compare every run with the finest one.
pub fn run(
    scene: Option<&Path>,
    ls: &[usize],
    precisions: &[Precision],
    until: f64,
    kind: BackendKind,
    threads: usize,
) -> Result<Study, StudyError> {
    sweep(&Sweep {
        scene: scene.map(Path::to_path_buf),
        ls: ls.to_vec(),
        ds: Vec::new(),
        precisions: precisions.to_vec(),
        taus: Vec::new(),
        collisions: Vec::new(),
        couplings: Vec::new(),
        kernels: Vec::new(),
        until,
        samples: 20,
        kind,
        threads,
    })
}

/// Run every combination of the sweep's knobs and compare.
pub fn sweep(sw: &Sweep) -> Result<Study, StudyError> {
    if (sw.ls.is_empty() && sw.ds.is_empty()) || sw.precisions.is_empty() {
        return Err(StudyError::Invalid(
            "give at least one --l and one --precision".into(),
        ));
    }
    if sw.samples == 0 {
        return Err(StudyError::Invalid("--samples must be at least 1".into()));
    }
    let base = load_scene(sw.scene.as_deref())?;
    let has_capsules = base.capsules.is_some();
    if !has_capsules && (!sw.couplings.is_empty() || !sw.kernels.is_empty()) {
        return Err(StudyError::Invalid(
            "--coupling and --kernel need a scene with capsules".into(),
        ));
    }
    let settings = settings(sw, &base);
    // Every run resolved and checked before the first one starts.
    let mut plan = Vec::new();
    let resolutions: Vec<Resolution> = if sw.ds.is_empty() {
        sw.ls.iter().map(|&l| Resolution::L(l)).collect()
    } else {
        sw.ds.iter().map(|&d| Resolution::D(d)).collect()
    };
    for &at in &resolutions {
        for s in &settings {
            backend::check_request(sw.kind, s.precision)?;
            let res = resolve_one(sw, &base, at, s)?;
            plan.push((res.domain.ny, *s, res));
        }
    }
    check_memory(&plan)?;
    let mut done = Vec::new();
    let mut backend_name = String::new();
    for (l, s, res) in plan {
        let (d, name) = one_run(sw, res, l, &s)?;
        backend_name = name;
        done.push(d);
    }
    // The reference: the finest lattice, f64 if run, then the first setting listed.
    let r = (0..done.len())
        .filter(|&k| done[k].row.failure.is_none())
        .max_by_key(|&k| {
            (
                done[k].row.l,
                done[k].row.precision == Precision::F64,
                std::cmp::Reverse(settings.iter().position(|s| *s == done[k].row.setting)),
            )
        })
        .ok_or_else(|| StudyError::Invalid("every run failed; nothing to compare with".into()))?;
    let samples: Vec<f64> = if has_capsules {
        (0..=sw.samples)
            .map(|k| sw.until * k as f64 / sw.samples as f64)
            .collect()
    } else {
        Vec::new()
    };
    let mut rows = Vec::new();
    for (k, run) in done.iter().enumerate() {
        let mut row = run.row.clone();
        if k == r {
            continue;
        }
        if let (Some(fa), Some(fr)) = (&run.fields, &done[r].fields) {
            let (l2, max) = compare(&run.res, fa, &done[r].res, fr);
            row.l2 = Some(l2);
            row.max = Some(max);
        }
        if let (Some(a), Some(b), None) = (&run.series, &done[r].series, &run.row.failure) {
            row.capsules = Some(capsules::compare(a, b));
        }
        rows.push(row);
    }
    let mut rr = done[r].row.clone();
    rr.reference = true;
    rows.push(rr);
    let orders = order::orders(&done, &settings);
    Ok(Study {
        scene: done[r]
            .res
            .scene
            .name
            .clone()
            .unwrap_or_else(|| done[r].res.source.display().to_string()),
        t_star: sw.until,
        backend: backend_name,
        rows,
        orders,
        samples,
    })
}

fn load_scene(path: Option<&Path>) -> Result<scene::Scene, StudyError> {
    Ok(match path {
        Some(p) => scene::read(p)?,
        None => scene::parse(scene::DEFAULT_SCENE, Path::new("<built-in default scene>"))?,
    })
}

/// Every combination of the knobs other than l, in the order listed.
fn settings(sw: &Sweep, base: &scene::Scene) -> Vec<Setting> {
    let or = |v: &[f64], d: f64| if v.is_empty() { vec![d] } else { v.to_vec() };
    let taus = or(&sw.taus, base.flow.tau);
    let collisions = if sw.collisions.is_empty() {
        vec![base.flow.collision]
    } else {
        sw.collisions.clone()
    };
    let caps = base.capsules.as_ref();
    let couplings: Vec<Option<Coupling>> = match caps {
        None => vec![None],
        Some(c) if sw.couplings.is_empty() => vec![Some(c.coupling)],
        Some(_) => sw.couplings.iter().map(|c| Some(*c)).collect(),
    };
    let kernels: Vec<Option<TransferKernel>> = match caps {
        None => vec![None],
        Some(c) if sw.kernels.is_empty() => vec![Some(c.kernel)],
        Some(_) => sw.kernels.iter().map(|k| Some(*k)).collect(),
    };
    let mut out = Vec::new();
    for &precision in &sw.precisions {
        for &collision in &collisions {
            for &tau in &taus {
                for &coupling in &couplings {
                    for &kernel in &kernels {
                        out.push(Setting {
                            precision,
                            tau,
                            collision,
                            coupling,
                            kernel,
                        });
                    }
                }
            }
        }
    }
    out
}

/// The memory of the sweep: the largest run while it runs, plus the f64 fields every
/// finished run keeps for the comparison.
fn check_memory(plan: &[(usize, Setting, Resolved)]) -> Result<(), StudyError> {
    let kept: u64 = plan
        .iter()
        .map(|(_, _, r)| (r.domain.nx as u64 * r.domain.ny as u64).saturating_mul(3 * 8))
        .sum();
    let Some((l, s, largest)) = plan
        .iter()
        .max_by_key(|(_, s, r)| scene::memory::Estimate::of(r, s.precision).total())
    else {
        return Ok(());
    };
    let need = scene::memory::Estimate::of(largest, s.precision)
        .total()
        .saturating_add(kept);
    let have = scene::memory::machine_memory();
    if need > have {
        return Err(StudyError::Invalid(format!(
            "the sweep needs about {} MB of memory (its largest run, l = {l} {}, and the fields of every run kept for the comparison) and this process may use {} MB",
            need >> 20,
            s.label(),
            have >> 20
        )));
    }
    Ok(())
}

/// A resolution of the sweep: a domain height or a channel width, in nodes.
#[derive(Debug, Clone, Copy)]
enum Resolution {
    L(usize),
    D(usize),
}

/// The scene of one combination, resolved.
fn resolve_one(
    sw: &Sweep,
    base: &scene::Scene,
    at: Resolution,
    s: &Setting,
) -> Result<Resolved, StudyError> {
    let mut sc = base.clone();
    sc.flow.tau = s.tau;
    sc.flow.collision = s.collision;
    if let Some(c) = sc.capsules.as_mut() {
        c.coupling = s.coupling.unwrap_or(c.coupling);
        c.kernel = s.kernel.unwrap_or(c.kernel);
    }
    let file = sw
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from("<built-in default scene>"));
    let (l, d) = match at {
        Resolution::L(l) => (Some(l), None),
        Resolution::D(d) => (None, Some(d)),
    };
    let ov = Overrides {
        l,
        d,
        until: Some(sw.until),
        ..Overrides::default()
    };
    let res = scene::resolve(sc, &file, &ov)?;
    if res.expansion.is_none() {
        return Err(StudyError::Invalid(
            "the study needs an expansion scene (it varies l)".into(),
        ));
    }
    Ok(res)
}

/// Run one resolved combination.
fn one_run(sw: &Sweep, res: Resolved, l: usize, s: &Setting) -> Result<(Done, String), StudyError> {
    let lay = res.expansion.expect("resolve_one keeps expansions only");
    let (mut b, _) = backend::create(sw.kind, s.precision, &res.domain, sw.threads)?;
    let info = b.info();
    let t = Instant::now();
    let (series, failure) = match &res.capsules {
        None => {
            b.step(res.steps);
            (None, None)
        }
        Some(_) => {
            let (ser, fail) = capsules::run(&res, &mut *b, sw.until, sw.samples);
            (Some(ser), fail)
        }
    };
    let wall_s = t.elapsed().as_secs_f64();
    let mut fields = Some(b.fields());
    let mut failure = failure;
    if failure.is_none() {
        let f = fields.as_ref().unwrap();
        if f.ux.iter().chain(&f.uy).any(|v| !v.is_finite()) {
            failure = Some("the fluid velocity is not finite".into());
        }
    }
    if failure.is_some() {
        fields = None;
    }
    let steps = b.steps_done();
    let nodes = res.domain.fluid_nodes();
    let bytes = match s.precision {
        Precision::F32 => 4.0,
        Precision::F64 => 8.0,
    };
    let all = (res.domain.nx * res.domain.ny) as f64;
    eprintln!(
        "  l = {l:>4} {} done in {wall_s:.1} s{}",
        s.label(),
        failure
            .as_ref()
            .map_or(String::new(), |f| format!(" (stopped: {f})"))
    );
    let row = Row {
        l,
        d: lay.d,
        precision: s.precision,
        setting: *s,
        nodes,
        steps,
        wall_s,
        mlups: nodes as f64 * steps as f64 / wall_s.max(1e-9) / 1e6,
        memory_mib: (2.0 * crate::lattice::Q as f64 + 2.0) * all * bytes / (1 << 20) as f64,
        l2: None,
        max: None,
        capsules: None,
        failure,
        reference: false,
    };
    Ok((
        Done {
            res,
            fields,
            series,
            row,
        },
        info.kind,
    ))
}

/// Node (x, y) of a run sits at X = (x + 1/2)/d, Y = (y - axis)/d in units of d: the
/// step's face (half a spacing before the first reservoir node) is at L_c/d for every
/// resolution, the walls at +-l/(2d). Returns the RMS and max of |u/u_max - u_r/u_max,r|
/// over `a`'s fluid nodes, `r` bilinearly sampled.
pub(crate) fn compare(a: &Resolved, fa: &Fields, r: &Resolved, fr: &Fields) -> (f64, f64) {
    let (la, lr) = (a.expansion.unwrap(), r.expansion.unwrap());
    let (da, dr) = (la.d as f64, lr.d as f64);
    let (ua, ur) = (a.units.u_ref, r.units.u_ref);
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
