//! Figures drawn with `plotters`, written as PNG and SVG from one description.
//!
//! A [`Canvas`] is a list of [`Item`]s in pixel coordinates (top-left origin): raster
//! images (rendered fields, colour-bar gradients), text, rectangles, line samples,
//! and [`Axes`] (a line chart whose data area is a given rectangle, so panels of a
//! grid line up and share axes). [`render_png`] draws it through plotters' bitmap
//! backend into an [`Image`]; [`render_svg`] through its SVG backend, the rasters
//! embedded as PNG `<image>` elements under the vector content.
//!
//! All text is DejaVu Sans, registered from the bytes the `dejavu` crate embeds, so a
//! figure looks the same on every machine; the SVG names the family, with sans-serif
//! as the fallback. The font table is plotters' own (registered once per process).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;

use super::axis::format_ticks;
use super::image::{Image, Rgb, WHITE};
use super::{write_bytes_atomic, OutputError, Result};

/// The family every figure's text is set in.
pub const FONT: &str = "DejaVu Sans";

/// Register DejaVu Sans (regular, bold, oblique) with plotters, once.
fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are the crate's own TTF files; a failure would be a broken crate.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
        let _ = plotters::style::register_font(FONT, FontStyle::Italic, dejavu::sans::oblique());
    });
}

/// x, y (top-left), width, height in pixels.
pub type Rect = [i32; 4];

/// Where a text's anchor point lies on the text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// Left end, vertically centred.
    Left,
    /// Centre.
    Center,
    /// Right end, vertically centred.
    Right,
    /// Left end, top.
    TopLeft,
}

/// A line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// (x, y) points; a non-finite point (or, on a log axis, one <= 0) breaks the line.
    pub points: Vec<[f64; 2]>,
    /// Colour.
    pub color: Rgb,
    /// Width in pixels.
    pub width: f64,
}

/// One axis of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Data range shown (lo < hi; on a log axis both > 0).
    pub range: [f64; 2],
    /// Logarithmic (base 10).
    pub log: bool,
    /// Axis title (empty: none).
    pub label: String,
    /// Print the tick labels (false for an axis shared with a neighbour panel).
    pub tick_labels: bool,
}

impl Axis {
    /// A linear axis over `range` with tick labels and title `label`.
    pub fn linear(range: [f64; 2], label: impl Into<String>) -> Self {
        Self {
            range,
            log: false,
            label: label.into(),
            tick_labels: true,
        }
    }
}

/// A line chart whose data area is `rect`; its tick labels and titles lie outside,
/// in the margins [`Axes::margins`] gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    /// The data area.
    pub rect: Rect,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// The lines, drawn in order.
    pub lines: Vec<Line>,
    /// Text size in pixels.
    pub font: f64,
    /// Light grid lines at the ticks (false over a rendered field).
    pub grid: bool,
}

impl Axes {
    /// (left, bottom) margins in pixels an axes at text size `font` needs for its tick
    /// labels and titles; the same for every panel, so a grid lines up.
    pub fn margins(font: f64, x: &Axis, y: &Axis) -> (i32, i32) {
        let left = if y.tick_labels {
            4.2 * font
        } else {
            0.6 * font
        } + if y.label.is_empty() { 0.0 } else { 1.5 * font };
        let bottom = if x.tick_labels {
            1.7 * font
        } else {
            0.6 * font
        } + if x.label.is_empty() { 0.0 } else { 1.5 * font };
        (left.round() as i32, bottom.round() as i32)
    }

    /// The most ticks (x, y) the data area has room for at its text size.
    fn max_ticks(&self) -> (usize, usize) {
        let n = |px: i32, per: f64| ((px as f64) / (per * self.font)).clamp(2.0, 10.0) as usize;
        (n(self.rect[2], 3.5), n(self.rect[3], 2.2))
    }
}

/// One thing to draw.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// An image with its top-left at the point, at its own size.
    Raster([i32; 2], Image),
    /// Text: anchor point, text, size in pixels, anchor, bold, rotated to read upwards.
    Text {
        /// The anchor point.
        at: [i32; 2],
        /// The text.
        text: String,
        /// Size in pixels.
        size: f64,
        /// Which point of the text `at` is.
        anchor: Anchor,
        /// Bold face (panel letters).
        bold: bool,
        /// Rotated a quarter turn to read bottom to top (a y-axis title).
        vertical: bool,
    },
    /// A rectangle's outline, 1 pixel.
    Frame(Rect, Rgb),
    /// A filled rectangle.
    Fill(Rect, Rgb),
    /// A straight segment: from, to, colour, width.
    Segment([i32; 2], [i32; 2], Rgb, f64),
    /// A line chart.
    Axes(Box<Axes>),
}

/// A figure: size and items, drawn in order (rasters first, under everything else).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Canvas {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// What to draw.
    pub items: Vec<Item>,
}

impl Canvas {
    /// An empty white canvas.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            items: Vec::new(),
        }
    }

    /// Add text with the given anchor (regular face, horizontal).
    pub fn text(&mut self, at: [i32; 2], text: impl Into<String>, size: f64, anchor: Anchor) {
        self.items.push(Item::Text {
            at,
            text: text.into(),
            size,
            anchor,
            bold: false,
            vertical: false,
        });
    }

    /// Add a bold panel letter ("a") with its top-left at `at`.
    pub fn letter(&mut self, at: [i32; 2], letter: &str, size: f64) {
        self.items.push(Item::Text {
            at,
            text: letter.into(),
            size,
            anchor: Anchor::TopLeft,
            bold: true,
            vertical: false,
        });
    }

    /// Add text reading bottom to top, centred on `at`.
    pub fn vertical_text(&mut self, at: [i32; 2], text: impl Into<String>, size: f64) {
        self.items.push(Item::Text {
            at,
            text: text.into(),
            size,
            anchor: Anchor::Center,
            bold: false,
            vertical: true,
        });
    }

    /// Add a horizontal legend: a line sample and a label per entry, the row centred
    /// on `center`. Returns nothing; entries are spaced by their estimated widths.
    pub fn legend(&mut self, center: [i32; 2], entries: &[(String, Rgb)], size: f64) {
        let sample = (2.0 * size) as i32;
        let gap = (1.4 * size) as i32;
        let widths: Vec<i32> = entries
            .iter()
            .map(|(l, _)| sample + (0.4 * size) as i32 + text_width(l, size))
            .collect();
        let total: i32 = widths.iter().sum::<i32>() + gap * (entries.len() as i32 - 1).max(0);
        let mut x = center[0] - total / 2;
        for ((label, color), w) in entries.iter().zip(&widths) {
            let y = center[1];
            self.items.push(Item::Segment(
                [x, y],
                [x + sample, y],
                *color,
                (0.14 * size).max(2.0),
            ));
            self.text(
                [x + sample + (0.4 * size) as i32, y],
                label.clone(),
                size,
                Anchor::Left,
            );
            x += w + gap;
        }
    }
}

/// Width in pixels of `text` at `size` in [`FONT`] (plotters' own estimate).
pub fn text_width(text: &str, size: f64) -> i32 {
    register_fonts();
    let font = (FONT, size).into_font();
    font.box_size(text).map_or(0, |(w, _)| w as i32)
}

/// A log-axis tick label: "10⁻⁵", or "2×10⁻⁵" between decades.
pub fn log_label(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return String::new();
    }
    let e = v.log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let sup: String = e
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d as usize - '0' as usize],
        })
        .collect();
    let m = (m * 10.0).round() / 10.0;
    if (m - 1.0).abs() < 1e-6 {
        format!("10{sup}")
    } else if m >= 9.95 {
        log_label(10f64.powi(e + 1))
    } else {
        format!("{}×10{sup}", format!("{m:.1}").trim_end_matches(".0"))
    }
}

type DrawResult = std::result::Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn font(size: f64, bold: bool) -> FontDesc<'static> {
    let f = (FONT, size).into_font();
    if bold {
        f.style(FontStyle::Bold)
    } else {
        f
    }
}

fn paint<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Canvas) -> DrawResult {
    register_fonts();
    for item in &c.items {
        match item {
            Item::Raster(..) => {}
            Item::Text {
                at,
                text,
                size,
                anchor,
                bold,
                vertical,
            } => {
                let (h, v) = match anchor {
                    Anchor::Left => (HPos::Left, VPos::Center),
                    Anchor::Center => (HPos::Center, VPos::Center),
                    Anchor::Right => (HPos::Right, VPos::Center),
                    Anchor::TopLeft => (HPos::Left, VPos::Top),
                };
                let mut style = TextStyle::from(font(*size, *bold))
                    .color(&BLACK)
                    .pos(Pos::new(h, v));
                if *vertical {
                    style = style.transform(FontTransform::Rotate270);
                }
                root.draw(&plotters::element::Text::new(
                    text.clone(),
                    (at[0], at[1]),
                    style,
                ))
                .map_err(err)?;
            }
            Item::Frame([x, y, w, h], col) => {
                root.draw(&Rectangle::new(
                    [(*x, *y), (x + w - 1, y + h - 1)],
                    rgb(*col).stroke_width(1),
                ))
                .map_err(err)?;
            }
            Item::Fill([x, y, w, h], col) => {
                root.draw(&Rectangle::new(
                    [(*x, *y), (x + w - 1, y + h - 1)],
                    rgb(*col).filled(),
                ))
                .map_err(err)?;
            }
            Item::Segment(a, b, col, w) => {
                root.draw(&PathElement::new(
                    vec![(a[0], a[1]), (b[0], b[1])],
                    rgb(*col).stroke_width(w.round().max(1.0) as u32),
                ))
                .map_err(err)?;
            }
            Item::Axes(a) => paint_axes(root, a)?,
        }
    }
    Ok(())
}

/// Tick values of a linear axis as plotters' mesh places them (at most `max_n`),
/// and their labels with the decimals the steps need ([`format_ticks`]).
fn linear_ticks(range: [f64; 2], max_n: usize) -> (Vec<f64>, Vec<String>) {
    let coord: RangedCoordf64 = (range[0]..range[1]).into();
    let t = coord.key_points(max_n);
    let l = format_ticks(&t);
    (t, l)
}

fn paint_axes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Axes) -> DrawResult {
    let [x0, x1] = a.x.range;
    let [y0, y1] = a.y.range;
    let (nx, ny) = a.max_ticks();
    let (xt, xl) = linear_ticks(a.x.range, nx);
    let (yt, yl) = linear_ticks(a.y.range, ny);
    let label = |ticks: &[f64], labels: &[String], v: f64| {
        ticks
            .iter()
            .zip(labels)
            .min_by(|p, q| (p.0 - v).abs().total_cmp(&(q.0 - v).abs()))
            .map_or(String::new(), |p| p.1.clone())
    };
    let fx = |v: &f64| match (a.x.tick_labels, a.x.log) {
        (false, _) => String::new(),
        (true, true) => log_label(*v),
        (true, false) => label(&xt, &xl, *v),
    };
    let fy = |v: &f64| match (a.y.tick_labels, a.y.log) {
        (false, _) => String::new(),
        (true, true) => log_label(*v),
        (true, false) => label(&yt, &yl, *v),
    };
    let (lx, ly) = (x0..x1, y0..y1);
    match (a.x.log, a.y.log) {
        (false, false) => chart(root, a, lx, ly, &fx, &fy),
        (false, true) => chart(root, a, lx, (y0..y1).log_scale(), &fx, &fy),
        (true, false) => chart(root, a, (x0..x1).log_scale(), ly, &fx, &fy),
        (true, true) => chart(
            root,
            a,
            (x0..x1).log_scale(),
            (y0..y1).log_scale(),
            &fx,
            &fy,
        ),
    }
}

type Fmt<'a> = &'a dyn Fn(&f64) -> String;

fn chart<DB, X, Y>(
    root: &DrawingArea<DB, Shift>,
    a: &Axes,
    x: X,
    y: Y,
    fx: Fmt,
    fy: Fmt,
) -> DrawResult
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let (left, bottom) = Axes::margins(a.font, &a.x, &a.y);
    let [rx, ry, rw, rh] = a.rect;
    let area = root.clone().shrink(
        ((rx - left).max(0), ry),
        ((rw + left) as u32, (rh + bottom) as u32),
    );
    let mut ch = ChartBuilder::on(&area)
        .set_label_area_size(LabelAreaPosition::Left, left)
        .set_label_area_size(LabelAreaPosition::Bottom, bottom)
        .build_cartesian_2d(x, y)
        .map_err(err)?;
    let tick_font = font(0.85 * a.font, false);
    let xs = a.x.range[1] - a.x.range[0];
    let (xlog, ylog) = (a.x.log, a.y.log);
    let (nx, ny) = a.max_ticks();
    ch.configure_mesh()
        .x_labels(nx)
        .y_labels(ny)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(a.x.label.clone())
        .y_desc(a.y.label.clone())
        .label_style(tick_font)
        .axis_desc_style(font(a.font, false))
        .bold_line_style(if a.grid {
            RGBColor(222, 222, 222).stroke_width(1)
        } else {
            TRANSPARENT.stroke_width(0)
        })
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .set_all_tick_mark_size((0.3 * a.font) as u32)
        .draw()
        .map_err(err)?;
    let ok = |p: &[f64; 2]| {
        p[0].is_finite()
            && p[1].is_finite()
            && (!xlog || p[0] > 0.0)
            && (!ylog || p[1] > 0.0)
            && p[0] >= a.x.range[0].min(a.x.range[1]) - 1e-12 * xs.abs()
            && p[0] <= a.x.range[0].max(a.x.range[1]) + 1e-12 * xs.abs()
    };
    for l in &a.lines {
        let style = rgb(l.color).stroke_width(l.width.round().max(1.0) as u32);
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut flush = |run: &mut Vec<(f64, f64)>| -> DrawResult {
            if run.len() == 1 {
                ch.draw_series(std::iter::once(Circle::new(
                    run[0],
                    l.width.max(2.0) as i32,
                    rgb(l.color).filled(),
                )))
                .map_err(err)?;
            } else if run.len() > 1 {
                ch.draw_series(std::iter::once(PathElement::new(run.clone(), style)))
                    .map_err(err)?;
            }
            run.clear();
            Ok(())
        };
        for p in &l.points {
            if ok(p) {
                run.push((p[0], p[1]));
            } else {
                flush(&mut run)?;
            }
        }
        flush(&mut run)?;
    }
    // a frame around the data area (plotters draws only the left and bottom axes)
    root.draw(&Rectangle::new(
        [(rx, ry), (rx + rw - 1, ry + rh - 1)],
        BLACK.stroke_width(1),
    ))
    .map_err(err)
}

/// Draw the canvas into an RGB image.
pub fn render_png(c: &Canvas) -> Result<Image, String> {
    let (w, h) = (c.width.max(1), c.height.max(1));
    let mut img = Image::new(w, h, WHITE);
    for item in &c.items {
        if let Item::Raster([x, y], src) = item {
            img.blit(src, *x as i64, *y as i64);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut img.data, (w, h)).into_drawing_area();
        paint(&root, c)?;
        root.present().map_err(err)?;
    }
    Ok(img)
}

/// Draw the canvas as an SVG document.
pub fn render_svg(c: &Canvas) -> Result<String, String> {
    let (w, h) = (c.width.max(1), c.height.max(1));
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        paint(&root, c)?;
        root.present().map_err(err)?;
    }
    // the rasters go first, under the vector content
    let mut under = format!(r##"<rect x="0" y="0" width="{w}" height="{h}" fill="#FFFFFF"/>"##);
    for item in &c.items {
        if let Item::Raster([x, y], img) = item {
            let mut png = Vec::new();
            img.encode_png(&mut png, Path::new("(embedded raster)"))
                .map_err(|e| e.to_string())?;
            let mut data = String::new();
            super::vtk::base64_into(&png, &mut data);
            under.push_str(&format!(
                r#"<image x="{x}" y="{y}" width="{}" height="{}" preserveAspectRatio="none" href="data:image/png;base64,{data}"/>"#,
                img.width, img.height
            ));
        }
    }
    let open = s
        .find("<svg")
        .and_then(|k| s[k..].find('>').map(|e| k + e + 1));
    let Some(at) = open else {
        return Err("the SVG backend wrote no <svg> element".into());
    };
    s.insert_str(at, &under);
    // SVG viewers without DejaVu Sans fall back to their own sans-serif
    Ok(s.replace(
        &format!("font-family=\"{FONT}\""),
        &format!("font-family=\"{FONT}, sans-serif\""),
    ))
}

/// Write the canvas as `png` and, beside it, the same name with `.svg`, both
/// atomically. Returns the two files.
pub fn write_png_svg(c: &Canvas, png: &Path) -> Result<Vec<PathBuf>> {
    let invalid = |e: String| OutputError::invalid(png, e);
    let svg = png.with_extension("svg");
    render_png(c).map_err(invalid)?.save_png(png)?;
    let text = render_svg(c).map_err(|e| OutputError::invalid(&svg, e))?;
    write_bytes_atomic(&svg, text.as_bytes())?;
    Ok(vec![png.to_path_buf(), svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_labels_read_as_powers_of_ten() {
        assert_eq!(log_label(1e-5), "10⁻⁵");
        assert_eq!(log_label(100.0), "10²");
        assert_eq!(log_label(2e-7), "2×10⁻⁷");
        let (t, l) = linear_ticks([0.0, 3.0], 5);
        assert_eq!(t, [0.0, 1.0, 2.0, 3.0]);
        assert_eq!(l, ["0", "1", "2", "3"]);
    }
}
