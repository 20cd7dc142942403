//! The paper's figures under `OUT/figures/`, one PNG and one SVG per figure, named
//! after it (`fig2_flow_patterns.png`...). Field figures (2, 3, 5, A1) are blocks
//! lettered as in the paper's captions, each a grid of rendered fields sharing the
//! study's colour range for its quantity and one colour bar; the line-plot figures
//! (4, 6, A2) are in [`super::traces`]. A panel whose run is missing or too short
//! says so in place of the field, so every figure is always written.

use std::path::{Path, PathBuf};

use super::animate::SNAPSHOTS;
use super::data::{RunData, Study};
use super::relative::{self, baseline_frame};
use super::render::{draw, drawn_size, u_max, Field, StudyRanges};
use super::traces::{self, FONT, TRACES};
use crate::output::chart::{log_label, write_png_svg, Anchor, Axes, Axis, Canvas, Item};
use crate::output::frame::{colorbar_label_width, push_colorbar};
use crate::output::{ColorMap, Image, OutputError, Range};

/// Pixels across a field panel.
const PANEL_W: usize = 760;

/// The l/d and r/d values of the paper's grid.
pub const LD: [f64; 3] = [1.0, 2.5, 5.0];
/// See [`LD`].
pub const RD: [f64; 3] = [0.25, 0.5, 0.75];

/// The figures' files (PNG; each has an SVG beside it) and the paper's captions,
/// shortened.
pub const FIGURES: [(&str, &str); 7] = [
    ("fig2_flow_patterns.png", "Fig. 2. Flow without capsules, l/d = 2.5 (left) and 5 (right): a u_x, b u_y, c pressure relative to the outlet's."),
    ("fig3_one_capsule_fields.png", "Fig. 3. One capsule, l/d = 5, r/d = 0.5, at t* = 0, 5, 10, 20: a u_x, b u_x − u_x,NoC with the arrows of u − u_NoC."),
    ("fig4_one_capsule_traces.png", "Fig. 4. One capsule, every l/d (rows) and r/d (colours): a x_cm, b u_cm,x, c perimeter stretch against t*."),
    ("fig5_three_capsule_fields.png", "Fig. 5. Three capsules, l/d = 5, r/d = 0.5, at t* = 0, 5, 10, 20: a u_x, b u_x − u_x,NoC."),
    ("fig6_three_capsule_traces.png", "Fig. 6. Three capsules, columns r/d, rows l/d = 2.5 and 5: a x_cm, b u_cm,x, c perimeter stretch."),
    ("figA1_flow_patterns_ld1.png", "Fig. A1. Flow without capsules, l/d = 1: a u_x, b u_y, c pressure."),
    ("figA2_three_capsules_ld1.png", "Fig. A2. Three capsules, l/d = 1: x_cm for r/d = 0.25 (a), 0.5 (b), 0.75 (c)."),
];

/// Write every figure (PNG and SVG); returns the files.
pub fn write_all(
    out: &Path,
    study: &Study,
    ranges: &StudyRanges,
) -> Result<Vec<PathBuf>, OutputError> {
    let dir = out.join("figures");
    let figs: [Canvas; 7] = [
        flow_figure(study, ranges, &[2.5, 5.0]),
        snapshot_figure(study, ranges, 1),
        traces::one_capsule(study),
        snapshot_figure(study, ranges, 3),
        traces::three_capsules(study, &[2.5, 5.0], &TRACES),
        flow_figure(study, ranges, &[1.0]),
        traces::three_capsules(study, &[1.0], &TRACES[..1]),
    ];
    let mut written = Vec::new();
    for ((name, _), c) in FIGURES.iter().zip(figs) {
        written.extend(write_png_svg(&c, &dir.join(name))?);
    }
    Ok(written)
}

/// A drawn field and the lattice's size in units of d (width, height), when d is
/// known, for its x/d and y/d axes.
type Drawn = (Image, Option<[f64; 2]>);

/// A panel of a field block: the text above it and the field (or why there is none).
struct FieldPanel {
    label: String,
    image: Result<Drawn, String>,
}

/// The lattice size of `nx` x `ny` nodes in units of d.
fn extent(nx: usize, ny: usize, d: Option<f64>) -> Option<[f64; 2]> {
    d.filter(|d| *d > 0.0)
        .map(|d| [nx as f64 / d, ny as f64 / d])
}

/// d (nodes) of a run, from its summary or its baseline's.
fn d_of(run: &RunData, base: Option<&RunData>) -> Option<f64> {
    let d = |r: &RunData| r.summary.as_ref().map(|s| s.d).filter(|d| *d > 0.0);
    d(run).or_else(|| base.and_then(d))
}

/// A lettered block of field panels in `cols` columns with one colour bar.
struct FieldBlock {
    letter: &'static str,
    title: String,
    cols: usize,
    panels: Vec<FieldPanel>,
    bar: (ColorMap, Range, &'static str),
}

/// The size of a field panel of `run` (from its first frame), or a default.
fn panel_dims(run: Option<&RunData>) -> (usize, usize) {
    run.and_then(|r| r.frames.first())
        .and_then(|(_, p)| crate::output::read_vti(p).ok())
        .map_or((PANEL_W, PANEL_W / 3), |img| {
            drawn_size(img.nx, img.ny, PANEL_W)
        })
}

/// Field blocks stacked, panels `pw` x `ph` (smaller images centred).
fn field_figure(blocks: Vec<FieldBlock>, pw: usize, ph: usize) -> Canvas {
    let f = FONT;
    let m = (0.8 * f) as i32;
    let (pw, ph) = (pw as i32, ph as i32);
    let head = (1.8 * f) as i32;
    let label_h = (1.3 * f) as i32;
    let gap = (0.8 * f) as i32;
    let bar_w = (1.1 * f) as i32;
    let label_w = blocks
        .iter()
        .map(|b| colorbar_label_width(b.bar.1, 0.85 * f))
        .max()
        .unwrap_or(0);
    // x/d and y/d axes on every panel, their titles on the outer ones
    let ax_font = 0.8 * f;
    let (lm, bm) = Axes::margins(
        ax_font,
        &Axis::linear([0.0, 1.0], "x / d"),
        &Axis::linear([0.0, 1.0], "y / d"),
    );
    let cols = blocks.iter().map(|b| b.cols).max().unwrap_or(1) as i32;
    let grid_w = cols * (lm + pw) + (cols - 1) * gap;
    let width = m + grid_w + 2 * gap + bar_w + label_w + (1.6 * f) as i32 + m;
    let cell_h = label_h + ph + bm;
    let block_h = |b: &FieldBlock| {
        let rows = b.panels.len().div_ceil(b.cols) as i32;
        head + rows * cell_h + (rows - 1) * gap
    };
    let height = m + blocks.iter().map(|b| block_h(b) + m).sum::<i32>();
    let mut c = Canvas::new(width as u32, height as u32);
    let mut y = m;
    for b in &blocks {
        c.letter([m, y + (0.3 * f) as i32], b.letter, 1.1 * f);
        let lx = m + crate::output::chart::text_width(b.letter, 1.1 * f) + (0.5 * f) as i32;
        c.text(
            [lx, y + (0.3 * f + 0.55 * f) as i32],
            b.title.clone(),
            f,
            Anchor::Left,
        );
        let top = y + head;
        for (k, p) in b.panels.iter().enumerate() {
            let (r, col) = ((k / b.cols) as i32, (k % b.cols) as i32);
            let rows = b.panels.len().div_ceil(b.cols) as i32;
            let x0 = m + col * (lm + pw + gap) + lm;
            let y0 = top + r * (cell_h + gap);
            c.text(
                [x0, y0 + label_h / 2],
                p.label.clone(),
                0.9 * f,
                Anchor::Left,
            );
            let py = y0 + label_h;
            match &p.image {
                Ok((img, ext)) => {
                    let (dx, dy) = ((pw - img.width as i32) / 2, (ph - img.height as i32) / 2);
                    let at = [x0 + dx.max(0), py + dy.max(0)];
                    c.items.push(Item::Raster(at, img.clone()));
                    let rect = [at[0], at[1], img.width as i32, img.height as i32];
                    match ext {
                        Some([w, h]) => {
                            let title = |t: &'static str, outer: bool| if outer { t } else { "" };
                            c.items.push(Item::Axes(Box::new(Axes {
                                rect,
                                x: Axis::linear([0.0, *w], title("x / d", r == rows - 1)),
                                y: Axis::linear([-h / 2.0, h / 2.0], title("y / d", col == 0)),
                                lines: Vec::new(),
                                font: ax_font,
                                grid: false,
                            })));
                        }
                        None => c.items.push(Item::Frame(
                            [rect[0] - 1, rect[1] - 1, rect[2] + 2, rect[3] + 2],
                            [60, 60, 60],
                        )),
                    }
                }
                Err(msg) => {
                    c.items.push(Item::Raster(
                        [x0, py],
                        Image::new(pw as u32, ph as u32, [238, 238, 238]),
                    ));
                    c.items.push(Item::Frame([x0, py, pw, ph], [150, 150, 150]));
                    c.text(
                        [x0 + pw / 2, py + ph / 2],
                        msg.clone(),
                        0.8 * f,
                        Anchor::Center,
                    );
                }
            }
        }
        let (cm, range, name) = b.bar;
        let rows = b.panels.len().div_ceil(b.cols) as i32;
        let bar_top = top + label_h;
        let bar_h = rows * cell_h + (rows - 1) * gap - label_h - bm;
        let bx = m + grid_w + 2 * gap;
        let used = push_colorbar(&mut c, [bx, bar_top, bar_w, bar_h], cm, range, 0.85 * f);
        c.vertical_text(
            [
                bx + bar_w + used.max(label_w) + (0.9 * f) as i32,
                bar_top + bar_h / 2,
            ],
            name,
            0.9 * f,
        );
        y += block_h(b) + m;
    }
    c
}

/// One field quantity of a frame image, normalised.
#[derive(Clone, Copy)]
enum Q {
    Ux,
    Uy,
    P,
}

fn field_panel(
    run: &RunData,
    k: usize,
    q: Q,
    cm: ColorMap,
    range: Range,
    umax: f64,
    d: Option<f64>,
) -> Result<Drawn, String> {
    let (t, p) = &run.frames[k];
    let drawn = relative::read_frame(p).and_then(|(img, outl)| {
        let f = img.fields(p)?;
        let v: Vec<f64> = match q {
            Q::Ux => f.ux.iter().map(|u| u / umax).collect(),
            Q::Uy => f.uy.iter().map(|u| u / umax).collect(),
            Q::P => img.pressure(p)?.iter().map(|v| v / (umax * umax)).collect(),
        };
        let solid = img.solid();
        let field = Field {
            nx: img.nx,
            ny: img.ny,
            values: &v,
            solid: &solid,
            outlines: &outl,
            arrows: None,
            arrow_ref: 0.0,
            // iso-lines on u_x only: the zero level of u_y and p follows noise
            contours: matches!(q, Q::Ux),
        };
        Ok((
            draw(&field, cm, range, PANEL_W, None)?,
            extent(img.nx, img.ny, d),
        ))
    });
    drawn.map_err(|e| format!("t* = {t:.1}: {e}"))
}

/// Fig. 2 / A1: u_x, u_y and p - p0 of the baselines at their last frame.
fn flow_figure(study: &Study, r: &StudyRanges, lds: &[f64]) -> Canvas {
    let present = lds
        .iter()
        .filter_map(|ld| study.find(*ld, None, 0))
        .map(|i| &study.runs[i])
        .find(|r| !r.frames.is_empty());
    let (pw, ph) = panel_dims(present);
    let quantities = [
        (
            "a",
            "longitudinal velocity",
            Q::Ux,
            ColorMap::Viridis,
            r.ux,
            "u_x / u_max",
        ),
        (
            "b",
            "vertical velocity",
            Q::Uy,
            ColorMap::Diverging,
            r.uy,
            "u_y / u_max",
        ),
        (
            "c",
            "pressure, p₀ at the outlet",
            Q::P,
            ColorMap::Diverging,
            r.pressure,
            "(p − p₀) / (ρ u_max²)",
        ),
    ];
    let blocks = quantities
        .into_iter()
        .map(|(letter, title, q, cm, range, bar)| FieldBlock {
            letter,
            title: title.into(),
            cols: lds.len(),
            bar: (cm, range, bar),
            panels: lds
                .iter()
                .map(
                    |ld| match study.find(*ld, None, 0).map(|i| &study.runs[i]) {
                        Some(run) if !run.frames.is_empty() => {
                            let k = run.frames.len() - 1;
                            let umax = u_max(run, None).unwrap_or(1.0);
                            FieldPanel {
                                label: format!("l/d = {ld},  t* = {:.1}", run.frames[k].0),
                                image: field_panel(run, k, q, cm, range, umax, d_of(run, None)),
                            }
                        }
                        _ => FieldPanel {
                            label: format!("l/d = {ld}"),
                            image: Err("no baseline run".into()),
                        },
                    },
                )
                .collect(),
        })
        .collect::<Vec<_>>();
    field_figure(blocks, pw, ph)
}

/// Fig. 3 / 5: u_x and u_x - u_x,NoC at the snapshot times, l/d = 5, r/d = 0.5.
fn snapshot_figure(study: &Study, r: &StudyRanges, n: usize) -> Canvas {
    let run = study.find(5.0, Some(0.5), n).map(|i| &study.runs[i]);
    let base = run.and_then(|r| study.baseline_of(r));
    let (pw, ph) = panel_dims(run);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for t in SNAPSHOTS {
        let label = format!("t* = {t}");
        let Some(run) = run else {
            for v in [&mut a, &mut b] {
                v.push(FieldPanel {
                    label: label.clone(),
                    image: Err("no run".into()),
                });
            }
            continue;
        };
        let umax = u_max(run, base).unwrap_or(1.0);
        let Some(k) = run.frame_at(t) else {
            let msg = format!("no frame at t* = {t} (run ends at {:.2})", run.t_end());
            for v in [&mut a, &mut b] {
                v.push(FieldPanel {
                    label: label.clone(),
                    image: Err(msg.clone()),
                });
            }
            continue;
        };
        a.push(FieldPanel {
            label: label.clone(),
            image: field_panel(
                run,
                k,
                Q::Ux,
                ColorMap::Viridis,
                r.ux,
                umax,
                d_of(run, base),
            ),
        });
        let mut label = label;
        let rel = base.and_then(|bs| baseline_frame(bs, t).map(|s| (bs, s)));
        let image = match rel {
            None => Err("no baseline frame at this t*".to_string()),
            Some((bs, s)) => match relative::relative_frame(run, k, bs, s) {
                Ok(rf) => {
                    let aref = super::render::arrow_ref(&rf.du, &rf.dv, &rf.solid);
                    if aref > 0.0 {
                        label = format!("{label},  longest arrow {} u_max", log_label(aref / umax));
                    }
                    let v: Vec<f64> = rf.du.iter().map(|u| u / umax).collect();
                    let f = Field {
                        nx: rf.fields.nx,
                        ny: rf.fields.ny,
                        values: &v,
                        solid: &rf.solid,
                        outlines: &rf.outlines,
                        arrows: Some((&rf.du, &rf.dv)),
                        arrow_ref: aref,
                        contours: false,
                    };
                    draw(&f, ColorMap::Diverging, r.dux, PANEL_W, None)
                        .map(|img| (img, extent(rf.fields.nx, rf.fields.ny, d_of(run, base))))
                        .map_err(|e| e.to_string())
                }
                Err(e) => Err(e.to_string()),
            },
        };
        b.push(FieldPanel { label, image });
    }
    let blocks = vec![
        FieldBlock {
            letter: "a",
            title: "longitudinal velocity".into(),
            panels: a,
            cols: 2,
            bar: (ColorMap::Viridis, r.ux, "u_x / u_max"),
        },
        FieldBlock {
            letter: "b",
            title: "difference from the flow without capsules; arrows u − u_NoC, scaled per panel"
                .into(),
            panels: b,
            cols: 2,
            bar: (ColorMap::Diverging, r.dux, "(u_x − u_x,NoC) / u_max"),
        },
    ];
    field_figure(blocks, pw, ph)
}
