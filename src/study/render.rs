//! Drawing the study's fields: one colour range per quantity for the whole study
//! (every figure, sequence and animation), fitted over the frames of every run, and
//! the panels and frames drawn with it.
//!
//! The ranges are fitted over frames after t* = 0 where a run has any: the t* = 0
//! field (a fluid starting from rest) is far weaker than the developed flow, so a
//! range fitted on it alone saturates every later frame. Each sampled frame gives a
//! [`Range::fit`] (0.1 % of the fluid nodes may saturate at each end) and the study's
//! range is their union.

use super::data::RunData;
use super::relative::BaselineSource;
use crate::output::overlay::draw_arrows;
use crate::output::{render_frame_over, ColorMap, Frame, FrameStyle, Image, OutputError, Range};

/// Frames sampled per run when fitting the ranges.
const RANGE_SAMPLES: usize = 8;

/// Largest width, in nodes, a frame is drawn at; larger lattices are thinned (every
/// k-th node) so a long animation stays a few MB.
pub const MAX_DRAWN_NODES: usize = 900;

/// The study's colour ranges, in the normalised units of the figures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StudyRanges {
    /// u_x / u_max.
    pub ux: Range,
    /// u_y / u_max.
    pub uy: Range,
    /// (p - p0) / (rho u_max^2).
    pub pressure: Range,
    /// (u_x - u_x,NoC) / u_max.
    pub dux: Range,
}

/// u_max of a run (lattice units): from its summary, else from `fallback` (its
/// baseline's), else the largest inlet u_x of its first frame.
pub fn u_max(run: &RunData, fallback: Option<&RunData>) -> Option<f64> {
    let from = |r: &RunData| r.summary.as_ref().map(|s| s.u_ref).filter(|u| *u > 0.0);
    from(run).or_else(|| fallback.and_then(from)).or_else(|| {
        let (_, p) = run.frames.first()?;
        let img = crate::output::read_vti(p).ok()?;
        let f = img.fields(p).ok()?;
        (0..f.ny)
            .map(|y| f.ux[y * f.nx])
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            .filter(|u| *u > 0.0)
    })
}

/// Up to `n` frame indices spread over the run, t* = 0 left out when others exist.
pub fn sample_frames(times: &[f64], n: usize) -> Vec<usize> {
    let idx: Vec<usize> = (0..times.len())
        .filter(|k| times[*k] > 1e-9 || times.len() == 1)
        .collect();
    if idx.len() <= n {
        return idx;
    }
    (0..n)
        .map(|j| idx[(j * (idx.len() - 1)) / (n - 1).max(1)])
        .collect()
}

/// The union of `a` and the range fitted to `v`; a field that is zero on every fluid
/// node (a fluid at rest, a capsule run against itself) adds nothing.
fn union(a: Option<Range>, v: &[f64], solid: &[bool], symmetric: bool) -> Option<Range> {
    let any = v
        .iter()
        .zip(solid)
        .any(|(x, s)| !s && x.is_finite() && *x != 0.0);
    if !any {
        return a;
    }
    let b = Range::fit(v, Some(solid), symmetric, 1e-3);
    Some(match a {
        None => b,
        Some(a) => Range::new(a.lo.min(b.lo), a.hi.max(b.hi)),
    })
}

/// Fit the study's ranges. `pairs`: for each capsule run, its baseline (index into
/// `runs`) when there is one.
pub fn fit_ranges(runs: &[RunData], baseline_of: &[Option<usize>]) -> StudyRanges {
    let (mut ux, mut uy, mut p, mut du) = (None, None, None, None);
    for (ri, run) in runs.iter().enumerate() {
        let base = baseline_of[ri].map(|b| &runs[b]);
        let Some(umax) = u_max(run, base) else {
            continue;
        };
        let times: Vec<f64> = run.frames.iter().map(|f| f.0).collect();
        for k in sample_frames(&times, RANGE_SAMPLES) {
            let path = &run.frames[k].1;
            let Ok(img) = crate::output::read_vti(path) else {
                continue;
            };
            let (Ok(f), Ok(pr)) = (img.fields(path), img.pressure(path)) else {
                continue;
            };
            let solid = img.solid();
            let n: Vec<f64> = f.ux.iter().map(|v| v / umax).collect();
            ux = union(ux, &n, &solid, false);
            let n: Vec<f64> = f.uy.iter().map(|v| v / umax).collect();
            uy = union(uy, &n, &solid, true);
            let n: Vec<f64> = pr.iter().map(|v| v / (umax * umax)).collect();
            p = union(p, &n, &solid, true);
            if let Some(b) = base {
                if let Some(src) = super::relative::baseline_frame(b, times[k]) {
                    if let Ok(rf) = super::relative::relative_frame(run, k, b, src) {
                        let n: Vec<f64> = rf.du.iter().map(|v| v / umax).collect();
                        du = union(du, &n, &rf.solid, true);
                    }
                }
            }
        }
    }
    StudyRanges {
        ux: ux.unwrap_or(Range::new(0.0, 1.0)),
        uy: uy.unwrap_or(Range::symmetric(1.0)),
        pressure: p.unwrap_or(Range::symmetric(1.0)),
        dux: du.unwrap_or(Range::symmetric(1.0)),
    }
}

/// A scalar field ready to draw (already normalised), at full resolution.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Values, index `y * nx + x`.
    pub values: &'a [f64],
    /// Solid mask.
    pub solid: &'a [bool],
    /// Outlines, lattice coordinates.
    pub outlines: &'a [Vec<[f64; 2]>],
    /// Arrows (v_x, v_y per node) on a coarse grid, when given.
    pub arrows: Option<(&'a [f64], &'a [f64])>,
    /// The arrow magnitude drawn one grid cell long (0: the panel's largest).
    pub arrow_ref: f64,
    /// Iso-lines at the colour bar's ticks.
    pub contours: bool,
}

/// Draw `f` with `cm` over `range` at about `width` pixels: thinned to at most
/// [`MAX_DRAWN_NODES`] (and `width`) nodes across, upscaled to fill `width`.
/// `decor`: Some((title, caption)) for a frame with a title line and colour bar,
/// None for a bare panel.
pub fn draw(
    f: &Field,
    cm: ColorMap,
    range: Range,
    width: usize,
    decor: Option<(&str, &str)>,
) -> Result<Image, OutputError> {
    let k = f.nx.div_ceil(MAX_DRAWN_NODES.min(width.max(1))).max(1);
    let (nxs, nys) = (f.nx.div_ceil(k), f.ny.div_ceil(k));
    let pick = |v: &[f64]| -> Vec<f64> {
        (0..nys)
            .flat_map(|y| (0..nxs).map(move |x| (y * k, x * k)))
            .map(|(y, x)| v[y * f.nx + x])
            .collect()
    };
    let values = pick(f.values);
    let solid: Vec<bool> = (0..nys)
        .flat_map(|y| (0..nxs).map(move |x| (y * k, x * k)))
        .map(|(y, x)| f.solid[y * f.nx + x])
        .collect();
    let outlines: Vec<Vec<[f64; 2]>> = f
        .outlines
        .iter()
        .map(|o| {
            o.iter()
                .map(|p| [p[0] / k as f64, p[1] / k as f64])
                .collect()
        })
        .collect();
    let mut style = FrameStyle::auto(nxs, nys);
    style.upscale = (width / nxs).clamp(1, 8) as u32;
    style.decorations = decor.is_some();
    style.contours = f.contours;
    let (title, caption) = decor.unwrap_or(("", ""));
    let frame = Frame {
        nx: nxs,
        ny: nys,
        values: &values,
        solid: Some(&solid),
        range,
        colormap: cm,
        title,
        caption,
        outlines: &outlines,
    };
    let arrows = f.arrows.map(|(u, v)| (pick(u), pick(v)));
    let up = style.upscale;
    render_frame_over(&frame, &style, |img| {
        if let Some((u, v)) = &arrows {
            // about 24 arrows across the domain
            let every = (nxs / 24).max(2);
            draw_arrows(
                img,
                nxs,
                nys,
                u,
                v,
                &solid,
                every,
                up,
                f.arrow_ref,
                [20, 20, 20],
            );
        }
    })
}

/// The largest |u - u_NoC| on the fluid, the magnitude drawn as the longest arrow:
/// arrows are scaled per panel (the relative field at t* = 20 is a hundredth of that
/// at t* = 5, and would show no arrow at a common scale), and the panel's label or
/// caption gives this value in units of u_max.
pub fn arrow_ref(du: &[f64], dv: &[f64], solid: &[bool]) -> f64 {
    (0..du.len())
        .filter(|i| !solid[*i])
        .map(|i| du[i].hypot(dv[i]))
        .fold(0.0, f64::max)
}

/// The size in pixels [`draw`] gives a bare panel of an nx x ny lattice at `width`.
pub fn drawn_size(nx: usize, ny: usize, width: usize) -> (usize, usize) {
    let k = nx.div_ceil(MAX_DRAWN_NODES.min(width.max(1))).max(1);
    let (nxs, nys) = (nx.div_ceil(k), ny.div_ceil(k));
    let s = (width / nxs).clamp(1, 8);
    (nxs * s, nys * s)
}

/// A note for the report on where the baseline frames came from.
pub fn source_note(sources: &[(f64, BaselineSource)]) -> String {
    let steady: Vec<String> = sources
        .iter()
        .filter(|(_, s)| matches!(s, BaselineSource::Steady(_)))
        .map(|(t, _)| format!("{t:.2}"))
        .collect();
    if steady.is_empty() {
        "baseline frames at the same t*".into()
    } else {
        format!(
            "baseline's steady field (its last frame) at t* = {}; its own frames elsewhere",
            steady.join(", ")
        )
    }
}
