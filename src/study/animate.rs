//! Per run: an animated PNG of u_x with the capsule outlines (`animation_ux.png`) and,
//! for a capsule run, the relative velocity as `.vti` fields, a numbered PNG sequence
//! with arrows and its animation (`relative/`, `animation_relative_ux.png`), all in the
//! study's colour ranges. Each pass also measures the relative field at the paper's
//! snapshot times for the findings.

use std::path::PathBuf;

use super::data::RunData;
use super::relative::{self, centre_radius, circulation, vorticity, BaselineSource, Window};
use super::render::{draw, Field, StudyRanges};
use crate::output::apng::write_apng;
use crate::output::{ColorMap, OutputError, PvdWriter};

/// Pixels across a drawn frame.
const FRAME_WIDTH: usize = 720;
/// Milliseconds per animation frame.
const DELAY_MS: u16 = 120;
/// The paper's snapshot times (Figs. 3 and 5).
pub const SNAPSHOTS: [f64; 4] = [0.0, 5.0, 10.0, 20.0];

/// Measurements of the relative field at one snapshot time.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SnapshotStats {
    /// t* of the frame.
    pub t: f64,
    /// Largest |u_x - u_x,NoC| / u_max over the fluid outside the capsules.
    pub max_abs_dux: f64,
    /// Per capsule (left to right): centre x/d, and the relative field's circulation
    /// (upper, lower half) beside it (|x - x_c| < d/2, |y - y_c| < d) and on its
    /// trailing side (x_c - 3 r < x < x_c - r/2, |y - y_c| < 2.5 r; r the radius), in
    /// units of u_max d.
    pub capsules: Vec<CapsuleVortex>,
}

/// The relative field's vortices next to one capsule.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CapsuleVortex {
    /// Centre x / d.
    pub x_over_d: f64,
    /// Circulation above and below the centre line, beside the capsule.
    pub beside: (f64, f64),
    /// Circulation above and below the centre line, on the trailing (upstream) side.
    pub trailing: (f64, f64),
}

/// What one run's pass produced.
#[derive(Debug, Clone, Default)]
pub struct AnimOutcome {
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Relative frames written, with where the baseline came from.
    pub sources: Vec<(f64, BaselineSource)>,
    /// Frames of the capsule run with no baseline frame (t*).
    pub unpaired: Vec<f64>,
    /// Measurements at the snapshot times.
    pub snapshots: Vec<SnapshotStats>,
}

/// The u_x animation of any run with frames.
pub fn animate_ux(
    run: &RunData,
    umax: f64,
    ranges: &StudyRanges,
) -> Result<Vec<PathBuf>, OutputError> {
    if run.frames.is_empty() {
        return Ok(Vec::new());
    }
    let path = run.dir.join("animation_ux.png");
    write_apng(&path, run.frames.len(), DELAY_MS, |k| {
        let (t, p) = &run.frames[k];
        let (img, outlines) = relative::read_frame(p)?;
        let f = img.fields(p)?;
        let v: Vec<f64> = f.ux.iter().map(|u| u / umax).collect();
        let solid = img.solid();
        let field = Field {
            nx: img.nx,
            ny: img.ny,
            values: &v,
            solid: &solid,
            outlines: &outlines,
            arrows: None,
            arrow_ref: 0.0,
            contours: true,
        };
        let caption = format!("{}   t* = {t:.2}", run.plan.name);
        draw(
            &field,
            ColorMap::Viridis,
            ranges.ux,
            FRAME_WIDTH,
            Some(("u_x/u_max", &caption)),
        )
    })?;
    Ok(vec![path])
}

/// The relative fields, frames and animation of a capsule run against `base`.
pub fn animate_relative(
    run: &RunData,
    base: &RunData,
    umax: f64,
    ranges: &StudyRanges,
) -> Result<AnimOutcome, OutputError> {
    let (pairs, unpaired) = relative::pairing(run, base);
    let mut out = AnimOutcome {
        unpaired,
        ..AnimOutcome::default()
    };
    if pairs.is_empty() {
        return Ok(out);
    }
    let dir = run.dir.join("relative");
    let mut pvd = PvdWriter::new(dir.join("relative.pvd"));
    let mut written = Vec::new();
    let apng = run.dir.join("animation_relative_ux.png");
    let tol = super::data::frame_tolerance(&run.frames);
    write_apng(&apng, pairs.len(), DELAY_MS, |j| {
        let (k, src) = pairs[j];
        let rf = relative::relative_frame(run, k, base, src)?;
        let vti = dir.join(format!("relative_{j:04}.vti"));
        rf.write_vti(&vti)?;
        pvd.add(rf.t, &vti)?;
        written.push(vti);
        out.sources.push((rf.t, src));
        if SNAPSHOTS.iter().any(|s| (s - rf.t).abs() <= tol) {
            out.snapshots
                .push(measure(&rf, umax, run.summary.as_ref().map(|s| s.d)));
        }
        let aref = super::render::arrow_ref(&rf.du, &rf.dv, &rf.solid);
        let v: Vec<f64> = rf.du.iter().map(|u| u / umax).collect();
        let field = Field {
            nx: rf.fields.nx,
            ny: rf.fields.ny,
            values: &v,
            solid: &rf.solid,
            outlines: &rf.outlines,
            arrows: Some((&rf.du, &rf.dv)),
            arrow_ref: aref,
            contours: false,
        };
        let caption = format!("t* = {:.2}   arrows <= {:.1e} u_max", rf.t, aref / umax);
        let img = draw(
            &field,
            ColorMap::Diverging,
            ranges.dux,
            FRAME_WIDTH,
            Some(("(u_x-u_x,NoC)/u_max", &caption)),
        )?;
        let png = dir.join(format!("relative_ux_{j:04}.png"));
        img.save_png(&png)?;
        written.push(png);
        Ok(img)
    })?;
    written.push(pvd.path().to_path_buf());
    written.push(apng);
    out.written = written;
    Ok(out)
}

/// Measure the relative field of one frame (see [`SnapshotStats`]).
pub fn measure(rf: &relative::RelativeFrame, umax: f64, d: Option<f64>) -> SnapshotStats {
    let (nx, ny) = (rf.fields.nx, rf.fields.ny);
    let caps: Vec<([f64; 2], f64)> = rf.outlines.iter().map(|o| centre_radius(o)).collect();
    let d = d.unwrap_or(ny as f64);
    let w = vorticity(&rf.du, &rf.dv, &rf.solid, nx, ny);
    let mut max_abs = 0.0f64;
    for i in 0..nx * ny {
        let (x, y) = ((i % nx) as f64, (i / nx) as f64);
        let inside = caps
            .iter()
            .any(|(c, r)| (x - c[0]).hypot(y - c[1]) < 1.25 * r);
        if !rf.solid[i] && !inside {
            max_abs = max_abs.max(rf.du[i].abs() / umax);
        }
    }
    let scale = 1.0 / (umax * d); // circulation in units of u_max d (dx = 1)
    let capsules = caps
        .iter()
        .map(|(c, r)| {
            let (bu, bl) = circulation(
                &w,
                &rf.solid,
                nx,
                ny,
                &caps,
                Window {
                    x0: c[0] - 0.5 * d,
                    x1: c[0] + 0.5 * d,
                    yc: c[1],
                    half_h: d,
                },
            );
            let (tu, tl) = circulation(
                &w,
                &rf.solid,
                nx,
                ny,
                &caps,
                Window {
                    x0: c[0] - 3.0 * r,
                    x1: c[0] - 0.5 * r,
                    yc: c[1],
                    half_h: 2.5 * r,
                },
            );
            CapsuleVortex {
                x_over_d: c[0] / d,
                beside: (bu * scale, bl * scale),
                trailing: (tu * scale, tl * scale),
            }
        })
        .collect();
    SnapshotStats {
        t: rf.t,
        max_abs_dux: max_abs,
        capsules,
    }
}
