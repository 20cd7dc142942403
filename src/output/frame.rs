//! PNG frames of one scalar field on the lattice.
//!
//! Layout: a title line at the top (quantity and caption, e.g. "u_x/u_max   t* = 5.00"),
//! the field below it with a thin frame, and a vertical colour bar with tick labels on
//! the right, all text set by [`super::chart`]. Iso-lines at the colour bar's ticks
//! can be drawn over the colours ([`FrameStyle::contours`]). Node (x, y) is a block
//! of `upscale` x `upscale` pixels; the image's y axis points up like the lattice's (row y = 0 at the bottom). Solid nodes are grey,
//! non-finite values magenta (an unstable run shows at once), and closed polylines
//! (capsule outlines, in lattice coordinates: node (x, y) at the point (x, y)) are
//! drawn on top, clipped to the field.

use std::path::Path;

use super::axis::{format_ticks, nice_ticks};
use super::chart::{render_png, text_width, Anchor, Canvas, Item, Rect};
use super::colormap::{ColorMap, Range};
use super::image::{Image, Rgb, BLACK, WHITE};
use super::overlay::draw_iso_lines;
use super::{OutputError, Result};

/// One field to draw.
#[derive(Debug, Clone)]
pub struct Frame<'a> {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Value per node, index `y * nx + x`.
    pub values: &'a [f64],
    /// Solid mask (drawn grey), same indexing; None for none.
    pub solid: Option<&'a [bool]>,
    /// Fixed range of the sequence.
    pub range: Range,
    /// Colour map.
    pub colormap: ColorMap,
    /// Title above the field, e.g. "u_x/u_max" (may be empty).
    pub title: &'a str,
    /// Extra text after the title, e.g. "t* = 5.00" (may be empty).
    pub caption: &'a str,
    /// Closed polylines in lattice coordinates, drawn on top.
    pub outlines: &'a [Vec<[f64; 2]>],
}

/// How frames look. [`FrameStyle::default`] draws one pixel per node;
/// [`FrameStyle::auto`] enlarges small lattices.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameStyle {
    /// Pixels per node along each axis (>= 1).
    pub upscale: u32,
    /// Text height in pixels (0: chosen from the field's size).
    pub text_px: u32,
    /// Draw the colour bar and the title line.
    pub decorations: bool,
    /// Colour of solid nodes.
    pub solid_color: Rgb,
    /// Colour of NaN / infinite values.
    pub nan_color: Rgb,
    /// Colour of the outlines.
    pub outline_color: Rgb,
    /// Outline width in pixels (0: chosen from the upscale).
    pub outline_width: f64,
    /// A halo drawn under the outlines, one pixel wider each side, so they show on
    /// dark and light colours alike (None: no halo).
    pub outline_halo: Option<Rgb>,
    /// Iso-lines at the colour bar's ticks inside the range ([`contour_levels`]).
    pub contours: bool,
}

impl Default for FrameStyle {
    fn default() -> Self {
        Self {
            upscale: 1,
            text_px: 0,
            decorations: true,
            solid_color: [128, 128, 128],
            nan_color: [255, 0, 255],
            outline_color: BLACK,
            outline_width: 0.0,
            outline_halo: Some(WHITE),
            contours: false,
        }
    }
}

impl FrameStyle {
    /// The default style with an integer upscale making the field at least about 600
    /// pixels wide and 200 tall (at most 8 pixels per node).
    pub fn auto(nx: usize, ny: usize) -> Self {
        let need = |n: usize, px: usize| px.div_ceil(n.max(1));
        let s = need(nx, 600).max(need(ny, 200)).clamp(1, 8);
        Self {
            upscale: s as u32,
            ..Self::default()
        }
    }

    fn font_px(&self, field_w: u32, field_h: u32) -> f64 {
        if self.text_px > 0 {
            self.text_px as f64
        } else {
            (field_h.max(field_w / 3) as f64 / 14.0).clamp(13.0, 30.0)
        }
    }
}

/// Render a frame to an image (see the module docs for the layout).
pub fn render_frame(frame: &Frame, style: &FrameStyle) -> Result<Image> {
    render_frame_over(frame, style, |_| {})
}

/// The colour bar's tick values for `range`: nice steps, plus an end of the range
/// that lies far from every tick (a range of +-800 would otherwise read only "0").
/// The iso-lines of a frame are drawn at the ticks inside the range.
pub fn bar_ticks(range: Range) -> Vec<f64> {
    let mut ticks = nice_ticks(range.lo, range.hi, 6);
    for end in [range.lo, range.hi] {
        if ticks
            .iter()
            .all(|t| (t - end).abs() > 0.2 * (range.hi - range.lo))
        {
            ticks.push(end);
        }
    }
    ticks.sort_by(|a, b| a.total_cmp(b));
    ticks
}

/// The iso-line levels of a frame: the colour bar's ticks strictly inside the range.
pub fn contour_levels(range: Range) -> Vec<f64> {
    let eps = 1e-9 * (range.hi - range.lo).abs();
    bar_ticks(range)
        .into_iter()
        .filter(|t| *t > range.lo + eps && *t < range.hi - eps)
        .collect()
}

/// Add a vertical colour bar in `rect` (hi at the top) with its ticks and labels at
/// its right, text `font` pixels high; returns the width used right of the bar.
pub fn push_colorbar(c: &mut Canvas, rect: Rect, cm: ColorMap, range: Range, font: f64) -> i32 {
    let [x, y, w, h] = rect;
    let mut bar = Image::new(w.max(1) as u32, h.max(1) as u32, WHITE);
    for r in 0..h.max(1) {
        let t = 1.0 - (r as f64 + 0.5) / h.max(1) as f64;
        bar.fill_rect(0, r as i64, w as i64, 1, cm.color(t));
    }
    c.items.push(Item::Raster([x, y], bar));
    c.items
        .push(Item::Frame([x - 1, y - 1, w + 2, h + 2], BLACK));
    let ticks = bar_ticks(range);
    let labels = format_ticks(&ticks);
    let tick = (0.35 * font).round() as i32;
    let mut used = 0;
    for (v, label) in ticks.iter().zip(&labels) {
        let ty = y + ((1.0 - range.normalise(*v)) * (h - 1) as f64).round() as i32;
        c.items
            .push(Item::Segment([x + w, ty], [x + w + tick, ty], BLACK, 1.0));
        let lx = x + w + tick + (0.3 * font) as i32;
        c.text([lx, ty], label.clone(), font, Anchor::Left);
        used = used.max(lx - x - w + text_width(label, font));
    }
    used
}

/// Width that [`push_colorbar`]'s labels take for `range` at `font`.
pub fn colorbar_label_width(range: Range, font: f64) -> i32 {
    let labels = format_ticks(&bar_ticks(range));
    let tick = (0.35 * font).round() as i32 + (0.3 * font) as i32;
    tick + labels
        .iter()
        .map(|l| text_width(l, font))
        .max()
        .unwrap_or(0)
}

/// [`render_frame`] with `overlay` drawn on the field image (pixel coordinates of
/// [`lattice_to_px`]) before the title and colour bar are added, e.g. arrows.
pub fn render_frame_over(
    frame: &Frame,
    style: &FrameStyle,
    overlay: impl FnOnce(&mut Image),
) -> Result<Image> {
    let mut field = render_field(frame, style);
    overlay(&mut field);
    if !style.decorations {
        return Ok(field);
    }
    let (fw, fh) = (field.width as i32, field.height as i32);
    let font = style.font_px(field.width, field.height);
    let m = (0.8 * font) as i32;
    let header = if frame.title.is_empty() && frame.caption.is_empty() {
        0
    } else {
        (1.6 * font) as i32
    };
    let bar_w = (1.1 * font) as i32;
    let bar_h = fh.max((5.0 * 1.6 * font) as i32);
    let gap = (1.2 * font) as i32;
    let label_w = colorbar_label_width(frame.range, font);
    let width = m + 1 + fw + 1 + gap + bar_w + label_w + m;
    let height = m + header + bar_h.max(fh + 2) + m;
    let mut c = Canvas::new(width as u32, height as u32);
    let text = match (frame.title.is_empty(), frame.caption.is_empty()) {
        (false, false) => format!("{}   {}", frame.title, frame.caption),
        (false, true) => frame.title.to_string(),
        _ => frame.caption.to_string(),
    };
    c.text([m, m + header / 2], text, font, Anchor::Left);
    let (x0, y0) = (m + 1, m + header + 1 + (bar_h - fh - 2).max(0) / 2);
    c.items.push(Item::Raster([x0, y0], field));
    c.items
        .push(Item::Frame([x0 - 1, y0 - 1, fw + 2, fh + 2], [60, 60, 60]));
    let bx = x0 + fw + 1 + gap;
    push_colorbar(
        &mut c,
        [bx, m + header, bar_w, bar_h],
        frame.colormap,
        frame.range,
        font,
    );
    render_png(&c).map_err(|e| OutputError::invalid(std::path::Path::new("(frame)"), e))
}

/// Pixel position (in the field image of [`render_field`]) of the lattice point p, for
/// `upscale` pixels per node and `ny` rows.
pub fn lattice_to_px(p: [f64; 2], upscale: u32, ny: usize) -> [f64; 2] {
    let s = upscale.max(1) as f64;
    [(p[0] + 0.5) * s, (ny as f64 - 0.5 - p[1]) * s]
}

/// The field alone, one block per node, with solids, NaNs and outlines.
pub fn render_field(frame: &Frame, style: &FrameStyle) -> Image {
    let s = style.upscale.max(1) as usize;
    let (nx, ny) = (frame.nx, frame.ny);
    let mut img = Image::new((nx * s) as u32, (ny * s) as u32, WHITE);
    let w = nx * s;
    for y in 0..ny {
        for x in 0..nx {
            let i = y * nx + x;
            let v = frame.values[i];
            let c = if frame.solid.is_some_and(|m| m[i]) {
                style.solid_color
            } else if !v.is_finite() {
                style.nan_color
            } else {
                frame.colormap.color(frame.range.normalise(v))
            };
            let row0 = (ny - 1 - y) * s;
            for r in row0..row0 + s {
                for px in x * s..(x + 1) * s {
                    let k = 3 * (r * w + px);
                    img.data[k..k + 3].copy_from_slice(&c);
                }
            }
        }
    }
    if style.contours {
        let lw = (0.2 * s as f64).clamp(1.0, 1.6);
        let levels = contour_levels(frame.range);
        draw_iso_lines(
            &mut img,
            nx,
            ny,
            frame.values,
            frame.solid,
            &levels,
            s as u32,
            lw,
            [25, 25, 25],
        );
    }
    let lw = if style.outline_width > 0.0 {
        style.outline_width
    } else {
        (0.5 * s as f64).max(1.5)
    };
    let to_px = |p: &[f64; 2]| lattice_to_px(*p, s as u32, ny);
    let pts: Vec<Vec<[f64; 2]>> = frame
        .outlines
        .iter()
        .map(|o| o.iter().map(to_px).collect())
        .collect();
    if let Some(halo) = style.outline_halo {
        for p in &pts {
            img.draw_polyline(p, true, lw + 2.0, halo);
        }
    }
    for p in &pts {
        img.draw_polyline(p, true, lw, style.outline_color);
    }
    img
}

/// Render and write a frame as PNG, atomically. Errors name the file; a frame whose
/// sizes do not match gives [`OutputError::Invalid`].
pub fn write_frame_png(path: &Path, frame: &Frame, style: &FrameStyle) -> Result<()> {
    let n = frame.nx * frame.ny;
    if n == 0 {
        return Err(OutputError::invalid(path, "the lattice is empty"));
    }
    if frame.values.len() != n {
        return Err(OutputError::invalid(
            path,
            format!(
                "{} values for a {} x {} lattice",
                frame.values.len(),
                frame.nx,
                frame.ny
            ),
        ));
    }
    if frame.solid.is_some_and(|m| m.len() != n) {
        return Err(OutputError::invalid(
            path,
            "the solid mask does not match the lattice size",
        ));
    }
    render_frame(frame, style)
        .map_err(|e| match e {
            OutputError::Invalid { problem, .. } => OutputError::invalid(path, problem),
            e => e,
        })?
        .save_png(path)
}
