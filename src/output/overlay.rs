//! What is drawn over a rendered field: iso-lines (marching squares on the node
//! field, at given levels) and arrows of a vector field on a coarse grid. Both work
//! in lattice coordinates (node (x, y) at the point (x, y)) and are drawn in the
//! pixels of [`super::frame::lattice_to_px`].

use super::frame::lattice_to_px;
use super::image::{Image, Rgb};

/// The segments of the iso-line `v = level` of a node field, by marching squares:
/// each cell of four nodes (none solid, all finite) that the level crosses gives one
/// segment, or two at a saddle (split by the cell's mean). Endpoints are linear
/// interpolations along the cell's edges, in lattice coordinates.
pub fn iso_segments(
    nx: usize,
    ny: usize,
    v: &[f64],
    solid: Option<&[bool]>,
    level: f64,
) -> Vec<[[f64; 2]; 2]> {
    let mut out = Vec::new();
    if nx < 2 || ny < 2 || !level.is_finite() {
        return out;
    }
    let skip = |i: usize| solid.is_some_and(|s| s[i]) || !v[i].is_finite();
    for y in 0..ny - 1 {
        for x in 0..nx - 1 {
            // corners counter-clockwise from the bottom-left
            let idx = [
                y * nx + x,
                y * nx + x + 1,
                (y + 1) * nx + x + 1,
                (y + 1) * nx + x,
            ];
            if idx.iter().any(|i| skip(*i)) {
                continue;
            }
            let c = idx.map(|i| v[i]);
            let p = [
                [x as f64, y as f64],
                [x as f64 + 1.0, y as f64],
                [x as f64 + 1.0, y as f64 + 1.0],
                [x as f64, y as f64 + 1.0],
            ];
            let above = c.map(|c| c >= level);
            // crossing point on edge k (corner k to corner k+1)
            let cross = |k: usize| {
                let (a, b) = (k, (k + 1) % 4);
                let t = (level - c[a]) / (c[b] - c[a]);
                [
                    p[a][0] + t * (p[b][0] - p[a][0]),
                    p[a][1] + t * (p[b][1] - p[a][1]),
                ]
            };
            let edges: Vec<usize> = (0..4).filter(|k| above[*k] != above[(k + 1) % 4]).collect();
            // a level through a node gives zero-length pieces in the cells around it
            let mut push = |a: [f64; 2], b: [f64; 2]| {
                if (a[0] - b[0]).hypot(a[1] - b[1]) > 1e-12 {
                    out.push([a, b]);
                }
            };
            match edges.len() {
                2 => push(cross(edges[0]), cross(edges[1])),
                4 => {
                    // saddle: the mean decides which corners the level joins
                    let centre_above = c.iter().sum::<f64>() / 4.0 >= level;
                    if centre_above == above[0] {
                        push(cross(0), cross(1));
                        push(cross(2), cross(3));
                    } else {
                        push(cross(3), cross(0));
                        push(cross(1), cross(2));
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// Draw the iso-lines of `v` at each of `levels` on a field image rendered with
/// `upscale` pixels per node, `width` pixels wide.
#[allow(clippy::too_many_arguments)]
pub fn draw_iso_lines(
    img: &mut Image,
    nx: usize,
    ny: usize,
    v: &[f64],
    solid: Option<&[bool]>,
    levels: &[f64],
    upscale: u32,
    width: f64,
    color: Rgb,
) {
    for level in levels {
        for [a, b] in iso_segments(nx, ny, v, solid, *level) {
            img.draw_line(
                lattice_to_px(a, upscale, ny),
                lattice_to_px(b, upscale, ny),
                width,
                color,
            );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_ramps_iso_line_lies_where_the_ramp_crosses_the_level() {
        // v = 0.5 x + 0.25 y on 9 x 5 nodes: the level 2 is the line x = 4 - y / 2,
        // through the nodes (4, 0), (3, 2) and (2, 4)
        let (nx, ny) = (9, 5);
        let v: Vec<f64> = (0..nx * ny)
            .map(|i| 0.5 * (i % nx) as f64 + 0.25 * (i / nx) as f64)
            .collect();
        let segs = iso_segments(nx, ny, &v, None, 2.0);
        assert_eq!(segs.len(), ny - 1, "one segment per row of cells");
        for s in &segs {
            for p in s {
                assert!((p[0] - (4.0 - 0.5 * p[1])).abs() < 1e-12, "{p:?}");
            }
        }
        // the segments join into one line from y = 0 to y = 4
        let ys: Vec<f64> = segs.iter().flat_map(|s| [s[0][1], s[1][1]]).collect();
        assert!(ys.contains(&0.0) && ys.contains(&4.0));
        // a level outside the field, and cells next to a solid, give nothing
        assert!(iso_segments(nx, ny, &v, None, 10.0).is_empty());
        let solid = vec![true; nx * ny];
        assert!(iso_segments(nx, ny, &v, Some(&solid), 2.0).is_empty());
    }

    #[test]
    fn a_saddle_gives_two_segments() {
        // bottom-left and top-right high, the other two low
        let v = [1.0, 0.0, 0.0, 1.0];
        let segs = iso_segments(2, 2, &v, None, 0.5);
        assert_eq!(segs.len(), 2);
    }
}
