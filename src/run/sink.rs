//! Where a run's files go: PNG sequences (one fixed colour range per sequence) and an
//! animated PNG of u_x (`frames/ux_animation.png`), .vti
//! fields with a .pvd collection, the summary and, after an instability, the last good
//! fields. Every file is written atomically by `output`.

use super::checkpoint::WriterState;
use crate::domain::{EdgeBc, Fields, Side};
use crate::output::{
    self, FrameStyle, OutputError, PvdWriter, Quantity, Range, Scales, VtkEncoding,
};
use crate::scene::Resolved;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A frame held back until every quantity has a range: (index, t*, fields, outlines).
type Pending = (usize, f64, Fields, Vec<Vec<[f64; 2]>>);

/// Writes the outputs of one run.
pub struct Sink {
    out: PathBuf,
    nx: usize,
    ny: usize,
    solid: Vec<bool>,
    right_open: bool,
    u_ref: f64,
    quantities: Vec<Quantity>,
    contours: Vec<Quantity>,
    ranges: BTreeMap<Quantity, Range>,
    vtk: bool,
    style: FrameStyle,
    pvd: PvdWriter,
    written: Vec<(u64, f64)>,
    /// Frames whose quantity had no range yet (uniform so far), rendered once one is fixed.
    pending: Vec<Pending>,
}

impl Sink {
    /// Create the output folders; a clear error if they cannot be written.
    pub fn new(res: &Resolved, out: &Path) -> Result<Self, OutputError> {
        output::atomic::ensure_dir(out)?;
        if res.scene.output.vtk {
            output::atomic::ensure_dir(&out.join("fields"))?;
        }
        if !res.scene.output.quantities.is_empty() {
            output::atomic::ensure_dir(&out.join("frames"))?;
        }
        // Probe: fail now, not after an hour of stepping.
        output::write_bytes_atomic(&out.join(".capflow-write-test"), b"ok")?;
        let _ = std::fs::remove_file(out.join(".capflow-write-test"));
        let d = &res.domain;
        let mut style = FrameStyle::auto(d.nx, d.ny);
        if res.scene.output.png_scale > 0 {
            style.upscale = res.scene.output.png_scale;
        }
        Ok(Self {
            out: out.to_path_buf(),
            nx: d.nx,
            ny: d.ny,
            solid: d.solid.clone(),
            right_open: d.edge(Side::Right).is_open()
                && !matches!(d.edge(Side::Right), EdgeBc::Velocity { .. }),
            u_ref: res.units.u_ref,
            quantities: res.scene.output.quantities.clone(),
            contours: res.scene.output.contours.clone(),
            ranges: res
                .scene
                .output
                .ranges
                .iter()
                .map(|(q, r)| (*q, Range::new(r[0], r[1])))
                .collect(),
            vtk: res.scene.output.vtk,
            style,
            pvd: PvdWriter::new(out.join("fields.pvd")),
            written: Vec::new(),
            pending: Vec::new(),
        })
    }

    /// The reference pressure p0: the mean over the outlet column when the right edge
    /// is an outflow (the paper's p0), else the mean over the fluid.
    pub fn p0(&self, f: &Fields) -> f64 {
        let (nx, ny) = (f.nx, f.ny);
        let nodes: Vec<usize> = if self.right_open {
            (0..ny)
                .map(|y| y * nx + nx - 1)
                .filter(|n| !self.solid[*n])
                .collect()
        } else {
            (0..nx * ny).filter(|n| !self.solid[*n]).collect()
        };
        let mean = nodes.iter().map(|n| f.drho[*n]).sum::<f64>() / nodes.len().max(1) as f64;
        crate::lattice::units::Units::pressure(mean)
    }

    /// Write frame `step` (time t*).
    pub fn frame(
        &mut self,
        step: u64,
        t: f64,
        f: &Fields,
        outlines: &[Vec<[f64; 2]>],
    ) -> Result<usize, OutputError> {
        let k = self.written.len();
        let p0 = self.p0(f);
        if self.vtk {
            let name = format!("fields/field_{k:04}.vti");
            output::write_vti(
                &self.out.join(&name),
                f,
                Some(&self.solid),
                p0,
                Some(t),
                VtkEncoding::Binary,
            )?;
            self.pvd.add(t, &self.out.join(&name))?;
        }
        self.written.push((step, t));
        let scales = Scales::new(self.u_ref, p0);
        let mut waiting = false;
        for q in self.quantities.clone() {
            let v = q.compute(f, &scales);
            // The step-0 field (a fluid starting from rest, moving only at the inlet)
            // is far weaker than the developed flow: a range fitted on it saturates
            // every later frame, so it waits for the next frame like a uniform one.
            if !self.ranges.contains_key(&q) && step > 0 && !self.uniform(&v) {
                self.ranges.insert(q, q.fit_range(&v, Some(&self.solid)));
                self.flush_pending(q)?;
            }
            if self.ranges.contains_key(&q) {
                self.png(q, k, t, &v, outlines)?;
            } else {
                waiting = true;
            }
        }
        if waiting {
            self.pending.push((k, t, f.clone(), outlines.to_vec()));
        }
        Ok(k)
    }

    /// Whether `v` takes one value on every fluid node.
    fn uniform(&self, v: &[f64]) -> bool {
        let fluid = v
            .iter()
            .zip(&self.solid)
            .filter(|(_, s)| !**s)
            .map(|(x, _)| *x);
        let (lo, hi) = fluid.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        hi - lo <= 1e-12 * (1.0 + hi.abs())
    }

    fn flush_pending(&mut self, q: Quantity) -> Result<(), OutputError> {
        for (k, t, f, o) in std::mem::take(&mut self.pending) {
            let v = q.compute(&f, &Scales::new(self.u_ref, self.p0(&f)));
            self.png(q, k, t, &v, &o)?;
            self.pending.push((k, t, f, o));
        }
        // Keep only frames some quantity still waits for.
        if self.quantities.iter().all(|q| self.ranges.contains_key(q)) {
            self.pending.clear();
        }
        Ok(())
    }

    fn png(
        &self,
        q: Quantity,
        k: usize,
        t: f64,
        v: &[f64],
        outlines: &[Vec<[f64; 2]>],
    ) -> Result<(), OutputError> {
        let caption = format!("t* = {t:.3}");
        let frame = output::Frame {
            nx: self.nx,
            ny: self.ny,
            values: v,
            solid: Some(&self.solid),
            range: self.ranges[&q],
            colormap: q.colormap(),
            title: q.title(),
            caption: &caption,
            outlines,
        };
        let style = FrameStyle {
            contours: self.contours.contains(&q),
            ..self.style.clone()
        };
        output::write_frame_png(
            &self.out.join(format!("frames/{}_{k:04}.png", q.name())),
            &frame,
            &style,
        )
    }

    /// Frames written so far (step, t*).
    pub fn frames_written(&self) -> Vec<(u64, f64)> {
        self.written.clone()
    }

    /// What a checkpoint keeps of the writers.
    pub fn state(&self) -> WriterState {
        WriterState {
            frames: self.written.clone(),
            ranges: self
                .ranges
                .iter()
                .map(|(q, r)| (q.name().to_string(), r.lo, r.hi))
                .collect(),
            pvd: self.pvd.entries().to_vec(),
            pending: self
                .pending
                .iter()
                .map(|(k, t, f, o)| (*k as u64, *t, f.clone(), o.clone()))
                .collect(),
        }
    }

    /// Continue from a checkpoint's writer state; `fields.pvd` is rewritten with the
    /// entries the checkpoint knew.
    pub fn restore(&mut self, w: &WriterState) -> Result<(), OutputError> {
        self.written = w.frames.clone();
        self.ranges.clear();
        for (name, lo, hi) in &w.ranges {
            let q = Quantity::ALL
                .into_iter()
                .find(|q| q.name() == name)
                .ok_or_else(|| {
                    OutputError::invalid(&self.out, format!("unknown quantity {name:?}"))
                })?;
            // Range::new may widen a degenerate range: store the fields as they were
            self.ranges.insert(q, Range { lo: *lo, hi: *hi });
        }
        self.pending = w
            .pending
            .iter()
            .map(|(k, t, f, o)| (*k as usize, *t, f.clone(), o.clone()))
            .collect();
        if self.vtk {
            self.pvd = PvdWriter::with_entries(self.out.join("fields.pvd"), w.pvd.clone())?;
        }
        Ok(())
    }

    /// Write `summary.json` alone (an interrupted run: frames waiting for a range
    /// stay waiting, in the checkpoint).
    pub fn write_summary<S: serde::Serialize>(&self, summary: &S) -> Result<(), OutputError> {
        output::write_summary(&self.out.join("summary.json"), summary)
    }

    /// Render frames still waiting (a field uniform throughout), write the summary,
    /// after an instability `last_good.vti`, and the u_x animation; returns the path
    /// of `last_good.vti`.
    pub fn finish<S: serde::Serialize>(
        &mut self,
        summary: &S,
        last_good: Option<&Fields>,
    ) -> Result<Option<PathBuf>, OutputError> {
        for q in self.quantities.clone() {
            if !self.ranges.contains_key(&q) {
                // Only a step-0 frame, or uniform throughout (e.g. a fluid at rest):
                // fit to the first frame that is not uniform, else any range shows it.
                let fitted = self.pending.iter().find_map(|(_, _, f, _)| {
                    let v = q.compute(f, &Scales::new(self.u_ref, self.p0(f)));
                    (!self.uniform(&v)).then(|| q.fit_range(&v, Some(&self.solid)))
                });
                self.ranges
                    .insert(q, fitted.unwrap_or(Range::new(-1.0, 1.0)));
                self.flush_pending(q)?;
            }
        }
        // (the summary and the last good fields before the animation, which a
        // frame that failed to write would stop)
        output::write_summary(&self.out.join("summary.json"), summary)?;
        let kept = match last_good {
            Some(f) => {
                let p = self.out.join("last_good.vti");
                output::write_vti(
                    &p,
                    f,
                    Some(&self.solid),
                    self.p0(f),
                    None,
                    VtkEncoding::Binary,
                )?;
                Some(p)
            }
            None => None,
        };
        // u_x as an animated PNG, to watch the run without ParaView
        if self.quantities.contains(&Quantity::Ux) && self.written.len() > 1 {
            let frames: Vec<PathBuf> = (0..self.written.len())
                .map(|k| self.out.join(format!("frames/ux_{k:04}.png")))
                .collect();
            output::apng::write_apng_from_pngs(
                &self.out.join("frames/ux_animation.png"),
                &frames,
                150,
            )?;
        }
        Ok(kept)
    }
}
