//! The relative velocity u - u_NoC of a capsule run against its baseline (the same
//! fluid problem without capsules) at the same t*: written as `.vti` fields
//! (`relative/relative_NNNN.vti`, the capsule run's arrays plus `relative_velocity`
//! and `velocity_noc`, listed in `relative/relative.pvd`), and measured for the
//! findings (the circulation of its vorticity around each capsule).
//!
//! The baseline serves its frame at the same t* (within half a frame spacing). A
//! baseline that stopped at a steady state serves its last frame for every later t*;
//! the report says which frames were served that way.

use std::path::{Path, PathBuf};

use super::data::RunData;
use crate::domain::Fields;
use crate::lattice::units::Units;
use crate::output::{self, read_vti, read_vtp_polygons, OutputError, VtiImage, VtkEncoding};

/// Where the baseline field of one frame came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BaselineSource {
    /// The baseline's own frame at this t* (its index).
    Frame(usize),
    /// The baseline's last frame (its index), at a steady state reached before this t*.
    Steady(usize),
}

impl BaselineSource {
    /// The baseline frame index.
    pub fn index(self) -> usize {
        match self {
            BaselineSource::Frame(k) | BaselineSource::Steady(k) => k,
        }
    }
}

/// The baseline frame serving t*, if any.
pub fn baseline_frame(base: &RunData, t: f64) -> Option<BaselineSource> {
    if let Some(k) = base.frame_at(t) {
        return Some(BaselineSource::Frame(k));
    }
    let last = base.frames.len().checked_sub(1)?;
    (base.steady() && t > base.frames[last].0).then_some(BaselineSource::Steady(last))
}

/// One frame of a capsule run with its baseline, at full resolution.
#[derive(Debug, Clone)]
pub struct RelativeFrame {
    /// t* of the capsule run's frame.
    pub t: f64,
    /// The capsule run's fields.
    pub fields: Fields,
    /// Its solid mask.
    pub solid: Vec<bool>,
    /// u_x - u_x,NoC and u_y - u_y,NoC (lattice units; 0 on solids).
    pub du: Vec<f64>,
    /// See `du`.
    pub dv: Vec<f64>,
    /// The baseline's u_x (lattice units).
    pub ux_noc: Vec<f64>,
    /// The baseline's u_y.
    pub uy_noc: Vec<f64>,
    /// The capsule outlines at this frame (lattice coordinates).
    pub outlines: Vec<Vec<[f64; 2]>>,
    /// Where the baseline field came from.
    pub source: BaselineSource,
    /// The capsule run's `pressure` array (p - p0, lattice units).
    pub pressure: Vec<f64>,
}

/// Path of the capsule outlines written with the frame `vti` (`field_NNNN.vti` ->
/// `capsules_NNNN.vtp`).
pub fn outline_path(vti: &Path) -> PathBuf {
    let name = vti.file_name().map(|n| n.to_string_lossy().into_owned());
    let vtp = name
        .unwrap_or_default()
        .replace("field_", "capsules_")
        .replace(".vti", ".vtp");
    vti.with_file_name(vtp)
}

/// Closed polylines (capsule outlines) in lattice coordinates.
pub type Outlines = Vec<Vec<[f64; 2]>>;

/// Read one frame of a run: the image and its outlines (none when it has no `.vtp`).
pub fn read_frame(vti: &Path) -> Result<(VtiImage, Outlines), OutputError> {
    let img = read_vti(vti)?;
    let vtp = outline_path(vti);
    let outlines = if vtp.exists() {
        read_vtp_polygons(&vtp)?
    } else {
        Vec::new()
    };
    Ok((img, outlines))
}

/// Frame `k` of the capsule run against the baseline frame `source`.
pub fn relative_frame(
    cap: &RunData,
    k: usize,
    base: &RunData,
    source: BaselineSource,
) -> Result<RelativeFrame, OutputError> {
    let (t, path) = &cap.frames[k];
    let (img, outlines) = read_frame(path)?;
    let bpath = &base.frames[source.index()].1;
    let bimg = read_vti(bpath)?;
    if (bimg.nx, bimg.ny) != (img.nx, img.ny) {
        return Err(OutputError::invalid(
            bpath,
            format!(
                "baseline lattice {} x {} differs from the capsule run's {} x {}",
                bimg.nx, bimg.ny, img.nx, img.ny
            ),
        ));
    }
    let fields = img.fields(path)?;
    let bf = bimg.fields(bpath)?;
    let solid = img.solid();
    let bsolid = bimg.solid();
    let n = img.nx * img.ny;
    let mut du = vec![0.0; n];
    let mut dv = vec![0.0; n];
    for i in 0..n {
        if !solid[i] && !bsolid[i] {
            du[i] = fields.ux[i] - bf.ux[i];
            dv[i] = fields.uy[i] - bf.uy[i];
        }
    }
    Ok(RelativeFrame {
        t: *t,
        pressure: img.pressure(path)?.to_vec(),
        fields,
        solid,
        du,
        dv,
        ux_noc: bf.ux,
        uy_noc: bf.uy,
        outlines,
        source,
    })
}

impl RelativeFrame {
    /// Write it as `.vti`: the capsule run's arrays plus `relative_velocity`
    /// (u - u_NoC, 0) and `velocity_noc`, lattice units.
    pub fn write_vti(&self, path: &Path) -> Result<(), OutputError> {
        let n = self.du.len();
        let mut rel = Vec::with_capacity(3 * n);
        let mut noc = Vec::with_capacity(3 * n);
        for i in 0..n {
            rel.extend_from_slice(&[self.du[i], self.dv[i], 0.0]);
            noc.extend_from_slice(&[self.ux_noc[i], self.uy_noc[i], 0.0]);
        }
        // the capsule run's pressure array is p - p0 already: p0 = cs^2 (1 + drho)
        // - pressure, taken at any fluid node (the same everywhere)
        let p0 = (0..n)
            .find(|i| !self.solid[*i])
            .map_or(Units::pressure(0.0), |i| {
                Units::pressure(self.fields.drho[i]) - self.pressure[i]
            });
        output::write_vti_with(
            path,
            &self.fields,
            Some(&self.solid),
            p0,
            Some(self.t),
            VtkEncoding::Binary,
            &[("relative_velocity", 3, &rel), ("velocity_noc", 3, &noc)],
        )
    }
}

/// The vorticity d(v)/dx - d(u)/dy by central differences, on nodes whose four
/// neighbours are fluid (0 elsewhere).
pub fn vorticity(u: &[f64], v: &[f64], solid: &[bool], nx: usize, ny: usize) -> Vec<f64> {
    let mut w = vec![0.0; nx * ny];
    for y in 1..ny.saturating_sub(1) {
        for x in 1..nx.saturating_sub(1) {
            let i = y * nx + x;
            let nb = [i - 1, i + 1, i - nx, i + nx];
            if solid[i] || nb.iter().any(|j| solid[*j]) {
                continue;
            }
            w[i] = 0.5 * (v[i + 1] - v[i - 1]) - 0.5 * (u[i + nx] - u[i - nx]);
        }
    }
    w
}

/// Centroid and mean radius of a closed polygon.
pub fn centre_radius(poly: &[[f64; 2]]) -> ([f64; 2], f64) {
    let n = poly.len().max(1) as f64;
    let c = poly
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let r = poly
        .iter()
        .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
        .sum::<f64>()
        / n;
    (c, r)
}

/// A box next to a capsule: x in [x0, x1], within `half_h` of the centre line `yc`.
#[derive(Debug, Clone, Copy)]
pub struct Window {
    /// Left end (nodes).
    pub x0: f64,
    /// Right end (nodes).
    pub x1: f64,
    /// Centre line y (nodes).
    pub yc: f64,
    /// Half height (nodes).
    pub half_h: f64,
}

/// Circulation (sum of vorticity `w`, lattice units) over the fluid of `win` outside
/// every capsule (distance to each centre above 1.25 radii), split into the halves
/// above and below the centre line: (upper, lower).
pub fn circulation(
    w: &[f64],
    solid: &[bool],
    nx: usize,
    ny: usize,
    capsules: &[([f64; 2], f64)],
    win: Window,
) -> (f64, f64) {
    let Window { x0, x1, yc, half_h } = win;
    let (mut up, mut lo) = (0.0, 0.0);
    let xa = x0.max(0.0).ceil() as usize;
    let xb = (x1.min((nx - 1) as f64)).floor().max(0.0) as usize;
    for y in 0..ny {
        let dy = y as f64 - yc;
        if dy.abs() > half_h || dy == 0.0 {
            continue;
        }
        for x in xa..=xb.min(nx - 1) {
            let i = y * nx + x;
            let inside = capsules
                .iter()
                .any(|(c, r)| (x as f64 - c[0]).hypot(y as f64 - c[1]) < 1.25 * r);
            if solid[i] || inside {
                continue;
            }
            if dy > 0.0 {
                up += w[i];
            } else {
                lo += w[i];
            }
        }
    }
    (up, lo)
}

/// Frames of a capsule run that have a baseline frame, with its source; and the t*
/// of those without one.
pub fn pairing(cap: &RunData, base: &RunData) -> (Vec<(usize, BaselineSource)>, Vec<f64>) {
    let mut ok = Vec::new();
    let mut missing = Vec::new();
    for (k, (t, _)) in cap.frames.iter().enumerate() {
        match baseline_frame(base, *t) {
            Some(s) => ok.push((k, s)),
            None => missing.push(*t),
        }
    }
    (ok, missing)
}
