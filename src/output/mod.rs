//! Everything a run writes to disk: PNG frames of the fields with a colour bar and
//! capsule outlines and iso-lines, VTK files for ParaView, CSV time series, line
//! plots (PNG and SVG) and the summary JSON.
//!
//! Every file goes through [`atomic`]: it is written under a temporary name in the
//! same folder and renamed into place, so a killed run never leaves a half-written
//! file under a final name. The one exception by design is the CSV time series (see
//! [`csv`]), which grows row by row under `<name>.partial` and is renamed on
//! [`csv::CsvWriter::finish`].
//!
//! Modules:
//! - [`atomic`]: the write-to-temporary-and-rename rule;
//! - [`image`]: a small RGB canvas (lines, rectangles) encoded as PNG;
//! - [`chart`]: figures drawn with plotters (text in DejaVu Sans, line charts with
//!   linear or log axes, embedded rasters) written as PNG and SVG;
//! - [`colormap`]: colour maps and value ranges (fixed per sequence);
//! - [`quantity`]: the scalar fields the driver asks for ([`Quantity`]), normalised
//!   by u_max;
//! - [`frame`]: a PNG frame of one scalar field with colour bar, solids, outlines
//!   and iso-lines;
//! - [`grid`]: grids of line charts that share axes;
//! - [`overlay`]: iso-lines (marching squares) and arrows drawn over a field;
//! - [`sequence`]: numbered frames of one quantity with one fixed range;
//! - [`axis`]: nice ticks and their labels;
//! - [`vtk`]: `.vti` image data, `.vtp` capsule polygons and the `.pvd` collection;
//! - [`vtk_read`]: reading those back (the study's report works from finished runs);
//! - [`csv`]: time-series CSV, flushed per row;
//! - [`plot`]: line plots of series against t* (or any x), PNG and SVG;
//! - [`apng`]: animated PNG of a frame sequence;
//! - [`summary`]: pretty-printed `summary.json`;
//! - [`limited`]: reading files with a size limit.

pub mod apng;
pub mod atomic;
pub mod axis;
pub mod chart;
pub mod colormap;
pub mod csv;
pub mod frame;
pub mod grid;
pub mod image;
pub mod limited;
pub mod overlay;
pub mod plot;
pub mod quantity;
pub mod sequence;
pub mod summary;
pub mod vtk;
pub mod vtk_read;

use std::path::{Path, PathBuf};

pub use atomic::{write_atomic, write_bytes_atomic};
pub use colormap::{ColorMap, Range};
pub use csv::{read_csv, CsvTable, CsvWriter};
pub use frame::{render_frame, render_frame_over, write_frame_png, Frame, FrameStyle};
pub use image::Image;
pub use plot::{write_plot, Plot, Series};
pub use quantity::{Quantity, Scales};
pub use sequence::FrameSequence;
pub use summary::write_summary;
pub use vtk::{write_vti, write_vti_with, write_vtp, PvdWriter, VtkEncoding};
pub use vtk_read::{read_pvd, read_vti, read_vtp_polygons, VtiImage};

/// Why an output file could not be written. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An operating-system error while `action` (e.g. "create temporary file for").
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done, as a verb phrase that reads before the path.
        action: &'static str,
        /// The file (or folder) concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("cannot encode PNG {}: {source}", path.display())]
    Png {
        /// The image file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
    },
    /// A value could not be serialised to JSON.
    #[error("cannot serialise JSON for {}: {source}", path.display())]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// The serialiser's error.
        #[source]
        source: serde_json::Error,
    },
    /// A file read back is not what capflow writes (a missing array, a torn row...).
    #[error("cannot read {}: {problem}", path.display())]
    Unreadable {
        /// The file that was read.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The data handed to a writer does not fit what the file needs (sizes that do not
    /// match, an empty series, a CSV row of the wrong length...).
    #[error("cannot write {}: {problem}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the input.
        problem: String,
    },
}

impl OutputError {
    /// An [`OutputError::Io`] for `path`.
    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        OutputError::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }

    /// An [`OutputError::Unreadable`] for `path`.
    pub fn unreadable(path: &Path, problem: impl Into<String>) -> Self {
        OutputError::Unreadable {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }

    /// An [`OutputError::Invalid`] for `path`.
    pub fn invalid(path: &Path, problem: impl Into<String>) -> Self {
        OutputError::Invalid {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// Result of an output operation.
pub type Result<T, E = OutputError> = std::result::Result<T, E>;
