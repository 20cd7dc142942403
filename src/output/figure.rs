//! Multi-panel figures: blocks of labelled panels (rendered fields or line plots)
//! stacked top to bottom, each block with a title ("a  u_x/u_max") and, for fields,
//! one colour bar shared by all its panels, so the panels of a block compare. Also
//! arrows on a field (the relative velocity's vector plot).

use super::axis::{format_ticks, nice_ticks};
use super::colormap::{ColorMap, Range};
use super::font::{text_height, text_width, LINE_HEIGHT};
use super::frame::lattice_to_px;
use super::image::{Image, Rgb, BLACK, WHITE};

/// One panel: a label above it and its image.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Text above the panel (may be empty).
    pub label: String,
    /// The panel.
    pub image: Image,
}

/// A titled grid of panels with an optional shared colour bar at its right.
#[derive(Debug, Clone)]
pub struct Block {
    /// Title line of the block.
    pub title: String,
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row (>= 1).
    pub columns: usize,
    /// The colour map and range every panel of the block was drawn with.
    pub bar: Option<(ColorMap, Range)>,
}

/// Compose blocks into one figure under `title`, text at font scale `ts`.
pub fn compose(title: &str, blocks: &[Block], ts: u32) -> Image {
    let ts = ts.max(1);
    let line = (LINE_HEIGHT * ts) as i64;
    let m = 8 * ts as i64;
    let gap = 4 * ts as i64;
    let rendered: Vec<Image> = blocks.iter().map(|b| render_block(b, ts)).collect();
    let w = rendered
        .iter()
        .map(|b| b.width as i64)
        .max()
        .unwrap_or(1)
        .max(text_width(title, ts) as i64)
        + 2 * m;
    let head = if title.is_empty() { 0 } else { line + m };
    let h = m + head + rendered.iter().map(|b| b.height as i64 + gap).sum::<i64>() + m;
    let mut img = Image::new(w.max(1) as u32, h.max(1) as u32, WHITE);
    img.draw_text(m, m, title, ts, BLACK);
    let mut y = m + head;
    for b in &rendered {
        blit(&mut img, b, m, y);
        y += b.height as i64 + gap;
    }
    img
}

fn render_block(b: &Block, ts: u32) -> Image {
    let line = (LINE_HEIGHT * ts) as i64;
    let cols = b.columns.max(1);
    let rows = b.panels.len().div_ceil(cols);
    let pad = 6 * ts as i64;
    let lab = if b.panels.iter().any(|p| !p.label.is_empty()) {
        line
    } else {
        0
    };
    let cw = b
        .panels
        .iter()
        .map(|p| p.image.width as i64)
        .max()
        .unwrap_or(0);
    let ch = b
        .panels
        .iter()
        .map(|p| p.image.height as i64)
        .max()
        .unwrap_or(0)
        + lab;
    let grid_w = cols as i64 * cw + (cols as i64 - 1) * pad;
    let grid_h = rows as i64 * ch + (rows as i64 - 1).max(0) * pad;
    let head = if b.title.is_empty() {
        0
    } else {
        line + pad / 2
    };
    let bar = b
        .bar
        .map(|(cm, r)| colorbar(cm, r, grid_h.max(5 * line), ts));
    let bar_w = bar.as_ref().map_or(0, |i| i.width as i64 + 3 * pad);
    let bar_h = bar.as_ref().map_or(0, |i| i.height as i64);
    let mut img = Image::new(
        (grid_w + bar_w).max(text_width(&b.title, ts) as i64).max(1) as u32,
        (head + grid_h.max(bar_h)).max(1) as u32,
        WHITE,
    );
    img.draw_text(0, 0, &b.title, ts, BLACK);
    for (k, p) in b.panels.iter().enumerate() {
        let (c, r) = ((k % cols) as i64, (k / cols) as i64);
        let (x, y) = (c * (cw + pad), head + r * (ch + pad));
        img.draw_text(x, y, &p.label, ts, BLACK);
        blit(&mut img, &p.image, x, y + lab);
    }
    if let Some(bar) = bar {
        blit(&mut img, &bar, grid_w + 3 * pad, head);
    }
    img
}

/// A vertical colour bar `h` pixels tall (hi at the top) with tick labels at its right.
pub fn colorbar(cm: ColorMap, range: Range, h: i64, ts: u32) -> Image {
    let line = (LINE_HEIGHT * ts) as i64;
    let th = text_height(ts) as i64;
    let bar_w = 10 * ts as i64 + 2;
    let mut ticks = nice_ticks(range.lo, range.hi, ((h / (2 * line)) as usize).clamp(2, 11));
    // label the ends too when the nice steps leave them far from any tick (a range
    // of +-800 on a short bar would otherwise read only "0")
    for end in [range.lo, range.hi] {
        if ticks
            .iter()
            .all(|t| (t - end).abs() > 0.2 * (range.hi - range.lo))
        {
            ticks.push(end);
        }
    }
    ticks.sort_by(|a, b| a.total_cmp(b));
    let labels = format_ticks(&ticks);
    let lw = labels
        .iter()
        .map(|l| text_width(l, ts) as i64)
        .max()
        .unwrap_or(0);
    let tick = 3 * ts as i64;
    let w = 1 + bar_w + tick + 3 * ts as i64 + lw + 1;
    let mut img = Image::new(w as u32, (h + th + 2) as u32, WHITE);
    let y0 = th / 2 + 1;
    for r in 0..h {
        let t = 1.0 - (r as f64 + 0.5) / h as f64;
        img.fill_rect(1, y0 + r, bar_w, 1, cm.color(t));
    }
    img.stroke_rect(0, y0 - 1, bar_w + 2, h + 2, 1, BLACK);
    for (v, l) in ticks.iter().zip(&labels) {
        let ty = y0 + ((1.0 - range.normalise(*v)) * (h - 1) as f64).round() as i64;
        img.fill_rect(1 + bar_w, ty, tick, ts as i64, BLACK);
        img.draw_text(1 + bar_w + tick + 3 * ts as i64, ty - th / 2, l, ts, BLACK);
    }
    img
}

/// Copy `src` into `dst` with its top-left at (x, y), clipped.
pub fn blit(dst: &mut Image, src: &Image, x: i64, y: i64) {
    for r in 0..src.height as i64 {
        for c in 0..src.width as i64 {
            dst.set(x + c, y + r, src.get(c as u32, r as u32));
        }
    }
}

/// Arrows of a vector field on every `every`-th node (a coarse grid), drawn on a field
/// image rendered with `upscale` pixels per node: an arrow of magnitude `vref` is
/// `0.9 * every` nodes long (`vref` <= 0: the largest |v| on the grid), so panels and
/// frames given one `vref` compare. Nodes with `skip[i]` (solids) get none; `v` is
/// (v_x, v_y) per node, index `y * nx + x`.
#[allow(clippy::too_many_arguments)]
pub fn draw_arrows(
    img: &mut Image,
    nx: usize,
    ny: usize,
    vx: &[f64],
    vy: &[f64],
    skip: &[bool],
    every: usize,
    upscale: u32,
    vref: f64,
    color: Rgb,
) {
    let every = every.max(1);
    let grid: Vec<usize> = (every / 2..ny)
        .step_by(every)
        .flat_map(|y| (every / 2..nx).step_by(every).map(move |x| y * nx + x))
        .filter(|i| !skip[*i] && vx[*i].is_finite() && vy[*i].is_finite())
        .collect();
    let vmax = grid
        .iter()
        .map(|i| vx[*i].hypot(vy[*i]))
        .fold(0.0f64, f64::max);
    let vref = if vref > 0.0 { vref } else { vmax };
    if vref <= 0.0 {
        return;
    }
    let scale = 0.9 * every as f64 / vref;
    let lw = (0.25 * upscale as f64).max(1.0);
    for i in grid {
        let (x, y) = ((i % nx) as f64, (i / nx) as f64);
        // longer than the grid spacing would overlap its neighbours
        let (mut dx, mut dy) = (vx[i] * scale, vy[i] * scale);
        let len = dx.hypot(dy);
        if len > every as f64 {
            dx *= every as f64 / len;
            dy *= every as f64 / len;
        }
        if dx.hypot(dy) < 0.15 * every as f64 {
            continue; // too short to read; a dot would clutter
        }
        let p0 = lattice_to_px([x - 0.5 * dx, y - 0.5 * dy], upscale, ny);
        let p1 = lattice_to_px([x + 0.5 * dx, y + 0.5 * dy], upscale, ny);
        img.draw_line(p0, p1, lw, color);
        // head: two short strokes back from the tip at +-25 degrees
        let (ux, uy) = (p0[0] - p1[0], p0[1] - p1[1]);
        let len = ux.hypot(uy);
        let hl = (0.35 * len).min(3.0 * upscale as f64);
        for s in [-1.0f64, 1.0] {
            let (c, sn) = (25f64.to_radians().cos(), s * 25f64.to_radians().sin());
            let (hx, hy) = ((ux * c - uy * sn) / len, (ux * sn + uy * c) / len);
            img.draw_line(p1, [p1[0] + hl * hx, p1[1] + hl * hy], lw, color);
        }
    }
}
