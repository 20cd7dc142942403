//! Line plots of one or more series against t* (or any x), drawn by [`super::chart`]:
//! axes with ticks and titles, a light grid, one colour per series (Tableau's
//! category10) and a legend above the axes, outside the data. Either axis may be
//! logarithmic. Written as PNG and SVG.
//!
//! Non-finite points break a line (a series can have gaps; on a log axis so do
//! values <= 0); the axes fit the finite data unless a range is given.

use std::path::{Path, PathBuf};

use super::chart::{write_png_svg, Anchor, Axes, Axis, Canvas, Item, Line};
use super::image::Rgb;
use super::{OutputError, Result};

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry (empty: not listed).
    pub label: String,
    /// (x, y) points in drawing order.
    pub points: Vec<[f64; 2]>,
    /// Colour (None: the next of the palette).
    pub color: Option<Rgb>,
}

impl Series {
    /// A series with the palette's colour.
    pub fn new(label: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        Self {
            label: label.into(),
            points,
            color: None,
        }
    }
}

/// A line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Title above the axes (may be empty).
    pub title: String,
    /// Title of the x axis, e.g. "t u_max/d".
    pub x_label: String,
    /// Title of the y axis, e.g. "x_cm/d".
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Fixed x range (None: fitted).
    pub x_range: Option<[f64; 2]>,
    /// Fixed y range (None: fitted).
    pub y_range: Option<[f64; 2]>,
    /// Logarithmic x axis.
    pub x_log: bool,
    /// Logarithmic y axis.
    pub y_log: bool,
}

impl Plot {
    /// An empty 900 x 560 plot with linear axes.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            width: 900,
            height: 560,
            x_range: None,
            y_range: None,
            x_log: false,
            y_log: false,
        }
    }

    /// Add a series (builder style).
    pub fn with(mut self, label: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        self.series.push(Series::new(label, points));
        self
    }
}

/// The default palette, colour of series k.
pub fn palette(k: usize) -> Rgb {
    colorous::CATEGORY10[k % colorous::CATEGORY10.len()].as_array()
}

/// The range of coordinate `k` over the points that can be drawn (finite, > 0 on a
/// log axis), padded: 5 % each side on a linear axis, out to whole decades on a log
/// one. None when no point can be drawn.
pub fn fit_range<'a>(
    points: impl Iterator<Item = &'a [f64; 2]>,
    k: usize,
    log: bool,
) -> Option<[f64; 2]> {
    let (lo, hi) = points
        .map(|p| p[k])
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    Some(if log {
        let (a, b) = (lo.log10().floor(), hi.log10().ceil());
        [10f64.powf(a), 10f64.powf(b.max(a + 1.0))]
    } else if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        let w = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        [lo - w, hi + w]
    } else {
        let pad = 0.05 * (hi - lo);
        [lo - pad, hi + pad]
    })
}

/// The plot as a canvas (see the module docs).
pub fn plot_canvas(plot: &Plot) -> Canvas {
    let (w, h) = (plot.width.max(240) as i32, plot.height.max(180) as i32);
    let font = (h.min(w) as f64 / 24.0).clamp(12.0, 26.0);
    let pts = || plot.series.iter().flat_map(|s| s.points.iter());
    let xr = plot
        .x_range
        .filter(|[a, b]| b > a)
        .or_else(|| fit_range(pts(), 0, plot.x_log))
        .unwrap_or([0.0, 1.0]);
    let yr = plot
        .y_range
        .filter(|[a, b]| b > a)
        .or_else(|| fit_range(pts(), 1, plot.y_log))
        .unwrap_or([0.0, 1.0]);
    let x = Axis {
        log: plot.x_log,
        ..Axis::linear(xr, plot.x_label.clone())
    };
    let y = Axis {
        log: plot.y_log,
        ..Axis::linear(yr, plot.y_label.clone())
    };
    let (left, bottom) = Axes::margins(font, &x, &y);
    let m = (0.8 * font) as i32;
    let entries: Vec<(String, Rgb)> = plot
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.label.is_empty())
        .map(|(k, s)| (s.label.clone(), s.color.unwrap_or_else(|| palette(k))))
        .collect();
    let title_h = if plot.title.is_empty() {
        0
    } else {
        (1.6 * font) as i32
    };
    let legend_h = if entries.is_empty() {
        0
    } else {
        (1.6 * font) as i32
    };
    let top = m + title_h + legend_h;
    let rect = [left + m, top, w - left - 2 * m, h - top - bottom - m];
    let mut c = Canvas::new(w as u32, h as u32);
    if !plot.title.is_empty() {
        c.text(
            [rect[0] + rect[2] / 2, m + title_h / 2],
            plot.title.clone(),
            font,
            Anchor::Center,
        );
    }
    if !entries.is_empty() {
        c.legend(
            [rect[0] + rect[2] / 2, m + title_h + legend_h / 2],
            &entries,
            0.9 * font,
        );
    }
    let lines = plot
        .series
        .iter()
        .enumerate()
        .map(|(k, s)| Line {
            points: s.points.clone(),
            color: s.color.unwrap_or_else(|| palette(k)),
            width: (font / 8.0).max(2.0),
        })
        .collect();
    c.items.push(Item::Axes(Box::new(Axes {
        rect,
        x,
        y,
        lines,
        font,
        grid: true,
    })));
    c
}

/// Draw the plot and write it as `path` (PNG) and the same name with `.svg`,
/// atomically. A plot with no point that can be drawn is refused with
/// [`OutputError::Invalid`] rather than drawn empty.
pub fn write_plot(path: &Path, plot: &Plot) -> Result<Vec<PathBuf>> {
    let any = plot.series.iter().flat_map(|s| s.points.iter()).any(|p| {
        p[0].is_finite()
            && p[1].is_finite()
            && (!plot.x_log || p[0] > 0.0)
            && (!plot.y_log || p[1] > 0.0)
    });
    if !any {
        return Err(OutputError::invalid(
            path,
            "the plot has no finite data point",
        ));
    }
    write_png_svg(&plot_canvas(plot), path)
}
