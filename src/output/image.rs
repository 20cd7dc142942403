//! A small 8-bit RGB canvas with just what rendered fields need: rectangles,
//! antialiased thick line segments (outlines, arrows, iso-lines), copying one image
//! into another, and PNG encoding (written atomically). Text and axes are drawn by
//! [`super::chart`].
//!
//! Pixel coordinates: (0, 0) is the top-left pixel, x to the right, y down; pixel
//! (i, j) covers [i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5).

use std::path::Path;

use super::atomic::write_atomic;
use super::{OutputError, Result};

/// An RGB colour.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];

/// An RGB8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB bytes, `3 * (y * width + x)`.
    pub data: Vec<u8>,
}

impl Image {
    /// An image filled with `bg`.
    pub fn new(width: u32, height: u32, bg: Rgb) -> Self {
        let mut data = Vec::with_capacity(3 * width as usize * height as usize);
        for _ in 0..width as usize * height as usize {
            data.extend_from_slice(&bg);
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Colour of pixel (x, y). Panics outside the image.
    pub fn get(&self, x: u32, y: u32) -> Rgb {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside"
        );
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Set pixel (x, y); ignored outside the image.
    #[inline]
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        self.data[i..i + 3].copy_from_slice(&c);
    }

    /// Blend `c` over pixel (x, y) with opacity `a` in [0, 1]; ignored outside.
    #[inline]
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f64) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return;
        }
        let a = a.clamp(0.0, 1.0);
        let i = 3 * (y as usize * self.width as usize + x as usize);
        for (d, c) in self.data[i..i + 3].iter_mut().zip(c) {
            let old = *d as f64;
            *d = (old + (c as f64 - old) * a).round() as u8;
        }
    }

    /// Fill the rectangle with top-left (x, y) and size w x h (clipped).
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = (x + w).min(self.width as i64);
        let y1 = (y + h).min(self.height as i64);
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.set(xx, yy, c);
            }
        }
    }

    /// Outline (1 pixel, or `t` pixels thick, inside) of the rectangle at (x, y), w x h.
    pub fn stroke_rect(&mut self, x: i64, y: i64, w: i64, h: i64, t: i64, c: Rgb) {
        self.fill_rect(x, y, w, t, c);
        self.fill_rect(x, y + h - t, w, t, c);
        self.fill_rect(x, y, t, h, c);
        self.fill_rect(x + w - t, y, t, h, c);
    }

    /// An antialiased segment from (x0, y0) to (x1, y1) in continuous pixel
    /// coordinates, `width` pixels wide with round ends.
    pub fn draw_line(&mut self, p0: [f64; 2], p1: [f64; 2], width: f64, c: Rgb) {
        if !(p0[0].is_finite() && p0[1].is_finite() && p1[0].is_finite() && p1[1].is_finite()) {
            return;
        }
        let r = 0.5 * width.max(0.5);
        let xmin = (p0[0].min(p1[0]) - r - 1.0).floor().max(-1.0) as i64;
        let xmax = (p0[0].max(p1[0]) + r + 1.0)
            .ceil()
            .min(self.width as f64 + 1.0) as i64;
        let ymin = (p0[1].min(p1[1]) - r - 1.0).floor().max(-1.0) as i64;
        let ymax = (p0[1].max(p1[1]) + r + 1.0)
            .ceil()
            .min(self.height as f64 + 1.0) as i64;
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let len2 = dx * dx + dy * dy;
        for y in ymin..=ymax {
            for x in xmin..=xmax {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let s = if len2 > 0.0 {
                    (((px - p0[0]) * dx + (py - p0[1]) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (qx, qy) = (p0[0] + s * dx - px, p0[1] + s * dy - py);
                let d = (qx * qx + qy * qy).sqrt();
                let cover = r + 0.5 - d;
                if cover > 0.0 {
                    self.blend(x, y, c, cover.min(1.0));
                }
            }
        }
    }

    /// A polyline through `points` (closed if `closed`), see [`Image::draw_line`].
    pub fn draw_polyline(&mut self, points: &[[f64; 2]], closed: bool, width: f64, c: Rgb) {
        for w in points.windows(2) {
            self.draw_line(w[0], w[1], width, c);
        }
        if closed && points.len() > 2 {
            self.draw_line(points[points.len() - 1], points[0], width, c);
        }
    }

    /// Copy `src` into this image with its top-left at (x, y), clipped.
    pub fn blit(&mut self, src: &Image, x: i64, y: i64) {
        for r in 0..src.height as i64 {
            let yy = y + r;
            if yy < 0 || yy >= self.height as i64 {
                continue;
            }
            let c0 = (-x).max(0);
            let c1 = (self.width as i64 - x).min(src.width as i64);
            if c1 <= c0 {
                continue;
            }
            let s0 = 3 * (r * src.width as i64 + c0) as usize;
            let d0 = 3 * (yy * self.width as i64 + x + c0) as usize;
            let n = 3 * (c1 - c0) as usize;
            self.data[d0..d0 + n].copy_from_slice(&src.data[s0..s0 + n]);
        }
    }

    /// Encode as an 8-bit RGB PNG.
    pub fn encode_png<W: std::io::Write>(&self, w: W, path: &Path) -> Result<()> {
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = |source| OutputError::Png {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&self.data).map_err(png_err)?;
        writer.finish().map_err(png_err)
    }

    /// Write as PNG to `path`, atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(OutputError::invalid(path, "the image is empty"));
        }
        write_atomic(path, |w| self.encode_png(w, path))
    }
}
