//! PNG line plots of one or more series against t* (or any x): axes with nice ticks
//! and labels, a light grid, one colour per series (Tableau's category10) and a
//! legend, all drawn with the built-in bitmap font. Enough for x_cm/d, u_cm,x/u_max
//! and the perimeter stretch per capsule.
//!
//! Non-finite points break a line (a series can have gaps); the axes fit the finite
//! data, rounded out to whole tick steps, unless a range is given.

use std::path::Path;

use super::axis::{format_ticks, nice_ticks};
use super::font::{text_height, text_width, LINE_HEIGHT};
use super::image::{Image, Rgb, BLACK, WHITE};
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
    /// Label under the x axis, e.g. "t*".
    pub x_label: String,
    /// Label along the y axis, e.g. "x_cm/d".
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
    /// Font scale.
    pub text_scale: u32,
}

impl Plot {
    /// An empty 900 x 560 plot.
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
            text_scale: 2,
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

/// Axis limits and ticks for data in [lo, hi]: rounded out to whole tick steps.
fn axis(lo: f64, hi: f64, fixed: Option<[f64; 2]>, max_ticks: usize) -> (f64, f64, Vec<f64>) {
    if let Some([a, b]) = fixed.filter(|[a, b]| b > a) {
        return (a, b, nice_ticks(a, b, max_ticks));
    }
    let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        let w = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        lo -= w;
        hi += w;
    }
    let ticks = nice_ticks(lo, hi, max_ticks);
    let step = if ticks.len() > 1 {
        ticks[1] - ticks[0]
    } else {
        hi - lo
    };
    let a = (lo / step + 1e-9).floor() * step;
    let b = (hi / step - 1e-9).ceil() * step;
    (a, b, nice_ticks(a, b, max_ticks))
}

/// Render the plot.
pub fn render_plot(plot: &Plot) -> Image {
    let ts = plot.text_scale.max(1);
    let (w, h) = (plot.width.max(200) as i64, plot.height.max(150) as i64);
    let mut img = Image::new(w as u32, h as u32, WHITE);
    let line = (LINE_HEIGHT * ts) as i64;
    let th = text_height(ts) as i64;
    let m = 6 * ts as i64;

    let finite = || {
        plot.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p[0].is_finite() && p[1].is_finite())
    };
    let fold = |k: usize| {
        finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[k]), b.max(p[k]))
        })
    };
    let (xl, xh) = fold(0);
    let (yl, yh) = fold(1);

    // vertical layout: title, axes, x tick labels, x label
    let top = m + if plot.title.is_empty() { 0 } else { line + m };
    let bottom = h - m - if plot.x_label.is_empty() { 0 } else { line } - line - 2 * ts as i64;
    let y_ticks_n = (((bottom - top) / (3 * line)) as usize).clamp(3, 9);
    let (y0, y1, yt) = axis(yl, yh, plot.y_range, y_ticks_n);
    let ylabels = format_ticks(&yt);
    let ylw = ylabels
        .iter()
        .map(|l| text_width(l, ts) as i64)
        .max()
        .unwrap_or(0);
    let left =
        m + if plot.y_label.is_empty() {
            0
        } else {
            line + m / 2
        } + ylw
            + 3 * ts as i64;
    let right = w - m - 2 * ts as i64;
    let x_ticks_n = (((right - left) / (12 * 6 * ts as i64)) as usize).clamp(3, 11);
    let (x0, x1, xt) = axis(xl, xh, plot.x_range, x_ticks_n);
    let xlabels = format_ticks(&xt);
    let (pw, ph) = (right - left, bottom - top);

    let px = |x: f64| (x - x0) / (x1 - x0) * pw as f64;
    let py = |y: f64| (1.0 - (y - y0) / (y1 - y0)) * ph as f64;

    // plot area: grid and lines, clipped
    let mut area = Image::new(pw as u32, ph as u32, WHITE);
    let grid = [225, 225, 225];
    for x in &xt {
        area.fill_rect(px(*x).round() as i64, 0, 1, ph, grid);
    }
    for y in &yt {
        area.fill_rect(0, py(*y).round() as i64, pw, 1, grid);
    }
    let lw = 1.0 + 0.75 * ts as f64;
    for (k, s) in plot.series.iter().enumerate() {
        let c = s.color.unwrap_or_else(|| palette(k));
        let mut run: Vec<[f64; 2]> = Vec::new();
        let flush = |run: &mut Vec<[f64; 2]>, area: &mut Image| {
            if run.len() == 1 {
                area.draw_line(run[0], run[0], lw + 2.0, c);
            } else {
                area.draw_polyline(run, false, lw, c);
            }
            run.clear();
        };
        for p in &s.points {
            if p[0].is_finite() && p[1].is_finite() {
                run.push([px(p[0]), py(p[1])]);
            } else {
                flush(&mut run, &mut area);
            }
        }
        flush(&mut run, &mut area);
    }
    for y in 0..ph {
        let src = 3 * (y * pw) as usize;
        let dst = 3 * ((top + y) * w + left) as usize;
        img.data[dst..dst + 3 * pw as usize]
            .copy_from_slice(&area.data[src..src + 3 * pw as usize]);
    }
    img.stroke_rect(left - 1, top - 1, pw + 2, ph + 2, 1, BLACK);

    // ticks and labels
    let tl = 2 * ts as i64;
    for (x, l) in xt.iter().zip(&xlabels) {
        let xp = left + px(*x).round() as i64;
        img.fill_rect(xp, bottom + 1, 1.max(ts as i64 / 2), tl, BLACK);
        let lw = text_width(l, ts) as i64;
        img.draw_text(xp - lw / 2, bottom + tl + ts as i64 * 2, l, ts, BLACK);
    }
    for (y, l) in yt.iter().zip(&ylabels) {
        let yp = top + py(*y).round() as i64;
        img.fill_rect(left - 1 - tl, yp, tl, 1.max(ts as i64 / 2), BLACK);
        let lw = text_width(l, ts) as i64;
        img.draw_text(left - tl - ts as i64 * 2 - lw, yp - th / 2, l, ts, BLACK);
    }

    // title, axis labels
    if !plot.title.is_empty() {
        let tw = text_width(&plot.title, ts) as i64;
        img.draw_text(left + (pw - tw) / 2, m, &plot.title, ts, BLACK);
    }
    if !plot.x_label.is_empty() {
        let tw = text_width(&plot.x_label, ts) as i64;
        img.draw_text(
            left + (pw - tw) / 2,
            h - m - th + ts as i64,
            &plot.x_label,
            ts,
            BLACK,
        );
    }
    if !plot.y_label.is_empty() {
        let tw = text_width(&plot.y_label, ts) as i64;
        img.draw_text_vertical(m, top + (ph - tw) / 2, &plot.y_label, ts, BLACK);
    }

    // legend, top right inside the axes
    let entries: Vec<(usize, &Series)> = plot
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.label.is_empty())
        .collect();
    if !entries.is_empty() {
        let sample = 8 * ts as i64;
        let lw_max = entries
            .iter()
            .map(|(_, s)| text_width(&s.label, ts) as i64)
            .max()
            .unwrap_or(0);
        let pad = 3 * ts as i64;
        let bw = pad + sample + pad + lw_max + pad;
        let bh = pad + entries.len() as i64 * line - (line - th) + pad;
        // the corner of the axes whose box covers the fewest data points
        let inset = 4 * ts as i64;
        let corners = [
            (right - bw - inset, top + inset),
            (left + inset, top + inset),
            (right - bw - inset, bottom - bh - inset),
            (left + inset, bottom - bh - inset),
        ];
        let covered = |(cx, cy): (i64, i64)| {
            plot.series
                .iter()
                .flat_map(|s| s.points.iter())
                .filter(|p| {
                    let (qx, qy) = (left as f64 + px(p[0]), top as f64 + py(p[1]));
                    qx >= (cx - inset) as f64
                        && qx <= (cx + bw + inset) as f64
                        && qy >= (cy - inset) as f64
                        && qy <= (cy + bh + inset) as f64
                })
                .count()
        };
        let (bx, by) = corners
            .into_iter()
            .min_by_key(|c| covered(*c))
            .unwrap_or(corners[0]);
        img.fill_rect(bx, by, bw, bh, WHITE);
        img.stroke_rect(bx, by, bw, bh, 1, [160, 160, 160]);
        for (row, (k, s)) in entries.iter().enumerate() {
            let c = s.color.unwrap_or_else(|| palette(*k));
            let ly = by + pad + row as i64 * line;
            let cy = ly as f64 + th as f64 / 2.0;
            img.draw_line(
                [(bx + pad) as f64, cy],
                [(bx + pad + sample) as f64, cy],
                lw,
                c,
            );
            img.draw_text(bx + pad + sample + pad, ly, &s.label, ts, BLACK);
        }
    }
    img
}

/// Render and write the plot as PNG, atomically. A plot with no finite point is
/// refused with [`OutputError::Invalid`] rather than drawn empty.
pub fn write_plot_png(path: &Path, plot: &Plot) -> Result<()> {
    let any = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .any(|p| p[0].is_finite() && p[1].is_finite());
    if !any {
        return Err(OutputError::invalid(
            path,
            "the plot has no finite data point",
        ));
    }
    render_plot(plot).save_png(path)
}
