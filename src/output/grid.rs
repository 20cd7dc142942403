//! A grid of line charts that line up: every data area the same size, the margins
//! of a column (tick labels, y titles) and of a row (x tick labels and titles) as
//! wide as its widest panel needs, column titles above the top row, row titles
//! (reading upwards) right of each row, clear of the y-axis titles, and a bold
//! letter and short title above each panel. Panels that share an axis leave its tick labels to the outer ones
//! ([`Axis::tick_labels`]). Drawn into a [`Canvas`] at an origin, so figures can stack
//! grids under one legend.

use super::chart::{Anchor, Axes, Axis, Canvas, Item, Line};

/// One panel of a [`Grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct GridPanel {
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// The lines.
    pub lines: Vec<Line>,
    /// Bold letter above the panel ("a"; may be empty).
    pub letter: String,
    /// Text after the letter (may be empty).
    pub title: String,
    /// Shown in the middle of the data area when there are no lines ("no run").
    pub note: String,
}

/// Panels in rows of `cols` (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Panels per row.
    pub cols: usize,
    /// Size of each data area in pixels.
    pub cell: [i32; 2],
    /// Text size in pixels.
    pub font: f64,
    /// Panels, row by row.
    pub panels: Vec<GridPanel>,
    /// Titles above the columns (empty: none).
    pub col_titles: Vec<String>,
    /// Titles left of the rows (empty: none).
    pub row_titles: Vec<String>,
}

impl Grid {
    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.cols.max(1))
    }

    fn panel(&self, r: usize, c: usize) -> Option<&GridPanel> {
        self.panels.get(r * self.cols + c)
    }

    fn lefts(&self) -> Vec<i32> {
        (0..self.cols)
            .map(|c| {
                (0..self.rows())
                    .filter_map(|r| self.panel(r, c))
                    .map(|p| Axes::margins(self.font, &p.x, &p.y).0)
                    .max()
                    .unwrap_or(0)
            })
            .collect()
    }

    fn bottoms(&self) -> Vec<i32> {
        (0..self.rows())
            .map(|r| {
                (0..self.cols)
                    .filter_map(|c| self.panel(r, c))
                    .map(|p| Axes::margins(self.font, &p.x, &p.y).1)
                    .max()
                    .unwrap_or(0)
            })
            .collect()
    }

    fn bands(&self) -> (i32, i32, i32, i32) {
        let f = self.font;
        let head = if self
            .panels
            .iter()
            .any(|p| !p.letter.is_empty() || !p.title.is_empty())
        {
            (1.5 * f) as i32
        } else {
            (0.5 * f) as i32
        };
        let col = if self.col_titles.iter().any(|t| !t.is_empty()) {
            (1.5 * f) as i32
        } else {
            0
        };
        let row = if self.row_titles.iter().any(|t| !t.is_empty()) {
            (2.2 * f) as i32
        } else {
            0
        };
        // room for the last x tick label and the next panel's first
        (head, col, row, (2.0 * f) as i32)
    }

    /// Width and height in pixels.
    pub fn size(&self) -> (i32, i32) {
        let (head, col, row, gap) = self.bands();
        let w = row
            + self
                .lefts()
                .iter()
                .map(|l| l + self.cell[0] + gap)
                .sum::<i32>();
        let h = col
            + self
                .bottoms()
                .iter()
                .map(|b| head + self.cell[1] + b)
                .sum::<i32>();
        (w, h)
    }

    /// Draw into `c` with the top-left at `origin`.
    pub fn draw(&self, c: &mut Canvas, origin: [i32; 2]) {
        let (head, col, row, gap) = self.bands();
        let (lefts, bottoms) = (self.lefts(), self.bottoms());
        let xs: Vec<i32> = (0..self.cols)
            .map(|k| {
                origin[0] + (0..k).map(|j| lefts[j] + self.cell[0] + gap).sum::<i32>() + lefts[k]
            })
            .collect();
        let ys: Vec<i32> = (0..self.rows())
            .map(|k| {
                origin[1]
                    + col
                    + (0..k)
                        .map(|j| head + self.cell[1] + bottoms[j])
                        .sum::<i32>()
                    + head
            })
            .collect();
        let f = self.font;
        for (k, t) in self.col_titles.iter().enumerate().take(self.cols) {
            c.text(
                [xs[k] + self.cell[0] / 2, origin[1] + col / 2],
                t.clone(),
                f,
                Anchor::Center,
            );
        }
        for (k, t) in self.row_titles.iter().enumerate().take(ys.len()) {
            let x = xs[self.cols - 1] + self.cell[0] + (0.4 * f) as i32 + row / 2;
            c.vertical_text([x, ys[k] + self.cell[1] / 2], t.clone(), f);
        }
        for (i, p) in self.panels.iter().enumerate() {
            let (r, k) = (i / self.cols, i % self.cols);
            let rect = [xs[k], ys[r], self.cell[0], self.cell[1]];
            let top = rect[1] - head / 2;
            let mut x = rect[0];
            if !p.letter.is_empty() {
                c.letter([x, top - (0.55 * f) as i32], &p.letter, 1.1 * f);
                x += super::chart::text_width(&p.letter, 1.1 * f) + (0.5 * f) as i32;
            }
            if !p.title.is_empty() {
                c.text([x, top], p.title.clone(), 0.95 * f, Anchor::Left);
            }
            c.items.push(Item::Axes(Box::new(Axes {
                rect,
                x: p.x.clone(),
                y: p.y.clone(),
                lines: p.lines.clone(),
                font: f,
                grid: true,
            })));
            if p.lines.is_empty() && !p.note.is_empty() {
                // on a white box, over the grid lines
                let (w, h) = (
                    super::chart::text_width(&p.note, 0.9 * f) + f as i32,
                    (1.4 * f) as i32,
                );
                let (cx, cy) = (rect[0] + rect[2] / 2, rect[1] + rect[3] / 2);
                c.items.push(Item::Fill(
                    [cx - w / 2, cy - h / 2, w, h],
                    super::image::WHITE,
                ));
                c.text([cx, cy], p.note.clone(), 0.9 * f, Anchor::Center);
            }
        }
    }
}

/// A line of width suited to text size `font`.
pub fn line(points: Vec<[f64; 2]>, color: super::image::Rgb, font: f64) -> Line {
    Line {
        points,
        color,
        width: (font / 9.0).max(2.0),
    }
}
