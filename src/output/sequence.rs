//! A numbered PNG sequence of one [`Quantity`] with one colour range for all its
//! frames: `<dir>/<name>_<index:06>.png` (ffmpeg-friendly: `-i ux_%06d.png`).
//!
//! The range is either given up front (best: the same range for every case of a
//! study, or the one stored in a checkpoint) or fitted to the first frame with
//! [`Quantity::fit_range`] and then kept. A fluid at rest (t* = 0) is a poor first
//! field to fit; give a range, or start the sequence later.

use std::path::{Path, PathBuf};

use super::colormap::Range;
use super::frame::{write_frame_png, Frame, FrameStyle};
use super::quantity::{Quantity, Scales};
use super::Result;
use crate::domain::Fields;

/// Writes the frames of one quantity with a fixed range.
#[derive(Debug, Clone)]
pub struct FrameSequence {
    quantity: Quantity,
    dir: PathBuf,
    style: FrameStyle,
    range: Option<Range>,
    written: usize,
}

impl FrameSequence {
    /// A sequence in `dir` (created when the first frame is written). `range`: the
    /// fixed range, or None to fit it to the first frame.
    pub fn new(
        quantity: Quantity,
        dir: impl Into<PathBuf>,
        style: FrameStyle,
        range: Option<Range>,
    ) -> Self {
        Self {
            quantity,
            dir: dir.into(),
            style,
            range,
            written: 0,
        }
    }

    /// The quantity drawn.
    pub fn quantity(&self) -> Quantity {
        self.quantity
    }

    /// The range in use (None until fixed by the first frame), e.g. to store in the
    /// summary or a checkpoint.
    pub fn range(&self) -> Option<Range> {
        self.range
    }

    /// Frames written by this value.
    pub fn written(&self) -> usize {
        self.written
    }

    /// Path of frame `index`.
    pub fn path(&self, index: usize) -> PathBuf {
        self.dir
            .join(format!("{}_{:06}.png", self.quantity.name(), index))
    }

    /// The folder of the frames.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Compute the quantity from `fields` and write frame `index`, captioned with
    /// t*, solids grey and `outlines` (lattice coordinates) on top. Returns its path.
    pub fn write(
        &mut self,
        index: usize,
        fields: &Fields,
        solid: Option<&[bool]>,
        scales: &Scales,
        t_star: f64,
        outlines: &[Vec<[f64; 2]>],
    ) -> Result<PathBuf> {
        let values = self.quantity.compute(fields, scales);
        let range = *self
            .range
            .get_or_insert_with(|| self.quantity.fit_range(&values, solid));
        let caption = format!("t* = {t_star:.2}");
        let frame = Frame {
            nx: fields.nx,
            ny: fields.ny,
            values: &values,
            solid,
            range,
            colormap: self.quantity.colormap(),
            title: self.quantity.title(),
            caption: &caption,
            outlines,
        };
        let path = self.path(index);
        write_frame_png(&path, &frame, &self.style)?;
        self.written += 1;
        Ok(path)
    }
}
