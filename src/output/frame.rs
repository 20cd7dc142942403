//! PNG frames of one scalar field on the lattice.
//!
//! Layout: a title line at the top (quantity and caption, e.g. "u_x/u_max   t* = 5.00"),
//! the field below it with a thin frame, and a vertical colour bar with tick labels on
//! the right. Node (x, y) is a block of `upscale` x `upscale` pixels; the image's y
//! axis points up like the lattice's (row y = 0 at the bottom). Solid nodes are grey,
//! non-finite values magenta (an unstable run shows at once), and closed polylines
//! (capsule outlines, in lattice coordinates: node (x, y) at the point (x, y)) are
//! drawn on top, clipped to the field.

use std::path::Path;

use super::axis::{format_ticks, nice_ticks};
use super::colormap::{ColorMap, Range};
use super::font::{text_height, text_width, LINE_HEIGHT};
use super::image::{Image, Rgb, BLACK, WHITE};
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
    /// Font scale (0: chosen from the field's height).
    pub text_scale: u32,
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
}

impl Default for FrameStyle {
    fn default() -> Self {
        Self {
            upscale: 1,
            text_scale: 0,
            decorations: true,
            solid_color: [128, 128, 128],
            nan_color: [255, 0, 255],
            outline_color: BLACK,
            outline_width: 0.0,
            outline_halo: Some(WHITE),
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

    fn font_scale(&self, field_w: u32, field_h: u32) -> u32 {
        if self.text_scale > 0 {
            self.text_scale
        } else {
            ((field_h.max(field_w / 3) + 40) / 120).clamp(1, 3)
        }
    }
}

/// Render a frame to an image (see the module docs for the layout).
pub fn render_frame(frame: &Frame, style: &FrameStyle) -> Image {
    render_frame_over(frame, style, |_| {})
}

/// [`render_frame`] with `overlay` drawn on the field image (pixel coordinates of
/// [`lattice_to_px`]) before the title and colour bar are added, e.g. arrows.
pub fn render_frame_over(
    frame: &Frame,
    style: &FrameStyle,
    overlay: impl FnOnce(&mut Image),
) -> Image {
    let mut field = render_field(frame, style);
    overlay(&mut field);
    if !style.decorations {
        return field;
    }
    let (fw, fh) = (field.width as i64, field.height as i64);
    let ts = style.font_scale(field.width, field.height);
    let line = (LINE_HEIGHT * ts) as i64;
    let m = 8 * ts as i64; // outer margin
    let header = if frame.title.is_empty() && frame.caption.is_empty() {
        0
    } else {
        line + ts as i64 * 3
    };

    // colour bar geometry: at least five label lines tall
    let bar_w = 10 * ts as i64 + 2;
    let bar_h = fh.max(5 * line);
    let max_ticks = ((bar_h / (2 * line)) as usize).clamp(2, 11);
    let ticks = nice_ticks(frame.range.lo, frame.range.hi, max_ticks);
    let labels = format_ticks(&ticks);
    let label_w = labels
        .iter()
        .map(|l| text_width(l, ts) as i64)
        .max()
        .unwrap_or(0);
    let tick_len = 3 * ts as i64;
    let gap = 2 * m;

    let width = m + 1 + fw + 1 + gap + bar_w + tick_len + ts as i64 * 3 + label_w + m;
    let height = m + header + bar_h.max(fh + 2) + m;
    let mut img = Image::new(width as u32, height as u32, WHITE);

    // title line
    let text = match (frame.title.is_empty(), frame.caption.is_empty()) {
        (false, false) => format!("{}   {}", frame.title, frame.caption),
        (false, true) => frame.title.to_string(),
        _ => frame.caption.to_string(),
    };
    img.draw_text(m, m, &text, ts, BLACK);

    // field with a 1-pixel frame around it
    let (x0, y0) = (m + 1, m + header + 1 + (bar_h - fh - 2).max(0) / 2);
    img.stroke_rect(x0 - 1, y0 - 1, fw + 2, fh + 2, 1, [60, 60, 60]);
    for y in 0..field.height {
        let src = 3 * (y * field.width) as usize;
        let dst = 3 * ((y0 as u32 + y) * img.width + x0 as u32) as usize;
        img.data[dst..dst + 3 * field.width as usize]
            .copy_from_slice(&field.data[src..src + 3 * field.width as usize]);
    }

    // colour bar: top row = hi, bottom row = lo
    let bx = x0 + fw + 1 + gap;
    let by = m + header;
    for r in 0..bar_h {
        let t = 1.0 - (r as f64 + 0.5) / bar_h as f64;
        let c = frame.colormap.color(t);
        img.fill_rect(bx, by + r, bar_w, 1, c);
    }
    img.stroke_rect(bx - 1, by - 1, bar_w + 2, bar_h + 2, 1, BLACK);
    let th = text_height(ts) as i64;
    for (v, label) in ticks.iter().zip(&labels) {
        let t = frame.range.normalise(*v);
        let ty = by + ((1.0 - t) * (bar_h - 1) as f64).round() as i64;
        img.fill_rect(bx + bar_w, ty, tick_len, ts as i64, BLACK);
        let ly = (ty - th / 2).clamp(0, height - th);
        img.draw_text(bx + bar_w + tick_len + 3 * ts as i64, ly, label, ts, BLACK);
    }
    img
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
    render_frame(frame, style).save_png(path)
}
