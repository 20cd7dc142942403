//! The paper's figures as PNG under `OUT/figures/`, one file per figure, named after
//! it (`fig2_flow_patterns.png`...). Field panels of one block share the study's
//! colour range for their quantity and one colour bar; a panel whose run is missing
//! or too short says so in place of the field, so every figure is always written.

use std::path::{Path, PathBuf};

use super::animate::SNAPSHOTS;
use super::data::{RunData, Sample, Study};
use super::relative::{self, baseline_frame};
use super::render::{draw, drawn_size, u_max, Field, StudyRanges};
use crate::output::figure::{compose, Block, Panel};
use crate::output::font::text_width;
use crate::output::plot::{palette, render_plot};
use crate::output::{ColorMap, Image, OutputError, Plot, Range};

/// Pixels across a field panel.
const PANEL_W: usize = 460;
/// Font scale of the figures.
const TS: u32 = 2;

/// The l/d and r/d values of the paper's grid.
pub const LD: [f64; 3] = [1.0, 2.5, 5.0];
/// See [`LD`].
pub const RD: [f64; 3] = [0.25, 0.5, 0.75];

/// Write every figure; returns the files.
pub fn write_all(
    out: &Path,
    study: &Study,
    ranges: &StudyRanges,
) -> Result<Vec<PathBuf>, OutputError> {
    let dir = out.join("figures");
    let figs: [(&str, Image); 7] = [
        (
            "fig2_flow_patterns.png",
            flow_figure(
                study,
                ranges,
                &[2.5, 5.0],
                "Fig. 2  Flow without capsules, l/d = 2.5 and 5",
            ),
        ),
        (
            "fig3_one_capsule_fields.png",
            snapshot_figure(study, ranges, 1, "Fig. 3  One capsule, l/d = 5, r/d = 0.5"),
        ),
        ("fig4_one_capsule_traces.png", traces_figure(study)),
        (
            "fig5_three_capsule_fields.png",
            snapshot_figure(
                study,
                ranges,
                3,
                "Fig. 5  Three capsules, l/d = 5, r/d = 0.5",
            ),
        ),
        (
            "fig6_three_capsule_traces.png",
            train_figure(
                study,
                &[2.5, 5.0],
                true,
                "Fig. 6  Three capsules: columns r/d, rows l/d",
            ),
        ),
        (
            "figA1_flow_patterns_ld1.png",
            flow_figure(
                study,
                ranges,
                &[1.0],
                "Fig. A1  Flow without capsules, l/d = 1",
            ),
        ),
        (
            "figA2_three_capsules_ld1.png",
            train_figure(
                study,
                &[1.0],
                false,
                "Fig. A2  Three capsules, l/d = 1: x_cm/d",
            ),
        ),
    ];
    let mut written = Vec::new();
    for (name, img) in figs {
        let p = dir.join(name);
        img.save_png(&p)?;
        written.push(p);
    }
    Ok(written)
}

/// A grey panel with a message, in place of a missing field or plot.
fn placeholder(msg: &str, w: usize) -> Image {
    placeholder_sized(msg, w, (w / 3).max(60))
}

/// The size of a field panel of `run` (from its first frame), or a default.
fn panel_dims(run: Option<&RunData>) -> (usize, usize) {
    run.and_then(|r| r.frames.first())
        .and_then(|(_, p)| crate::output::read_vti(p).ok())
        .map_or((PANEL_W, PANEL_W / 3), |img| {
            drawn_size(img.nx, img.ny, PANEL_W)
        })
}

fn placeholder_sized(msg: &str, w: usize, h: usize) -> Image {
    let mut img = Image::new(w as u32, h as u32, [235, 235, 235]);
    img.stroke_rect(0, 0, w as i64, h as i64, 1, [150, 150, 150]);
    let ts = if text_width(msg, TS) + 20 <= w as u32 {
        TS
    } else {
        1
    };
    img.draw_text(10, h as i64 / 2 - 4 * ts as i64, msg, ts, [90, 90, 90]);
    img
}

/// One field quantity of a frame image, normalised.
#[derive(Clone, Copy)]
enum Q {
    Ux,
    Uy,
    P,
}

fn field_panel(run: &RunData, k: usize, q: Q, cm: ColorMap, range: Range, umax: f64) -> Image {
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
        };
        Ok(draw(&field, cm, range, PANEL_W, None))
    });
    drawn.unwrap_or_else(|e| placeholder(&format!("t* = {t:.1}: {e}"), PANEL_W))
}

/// Fig. 2 / A1: u_x, u_y and p - p0 of the baselines at their last frame.
fn flow_figure(study: &Study, r: &StudyRanges, lds: &[f64], title: &str) -> Image {
    let present = lds
        .iter()
        .filter_map(|ld| study.find(*ld, None, 0))
        .map(|i| &study.runs[i])
        .find(|r| !r.frames.is_empty());
    let (pw, ph) = panel_dims(present);
    let quantities = [
        ("a  u_x/u_max", Q::Ux, ColorMap::Viridis, r.ux),
        ("b  u_y/u_max", Q::Uy, ColorMap::Diverging, r.uy),
        (
            "c  (p-p0)/(rho u_max^2), p0 at the outlet",
            Q::P,
            ColorMap::Diverging,
            r.pressure,
        ),
    ];
    let blocks = quantities
        .iter()
        .map(|(name, q, cm, range)| Block {
            title: name.to_string(),
            columns: lds.len(),
            bar: Some((*cm, *range)),
            panels: lds
                .iter()
                .map(
                    |ld| match study.find(*ld, None, 0).map(|i| &study.runs[i]) {
                        Some(run) if !run.frames.is_empty() => {
                            let k = run.frames.len() - 1;
                            let umax = u_max(run, None).unwrap_or(1.0);
                            Panel {
                                label: format!("l/d = {ld}   t* = {:.1}", run.frames[k].0),
                                image: field_panel(run, k, *q, *cm, *range, umax),
                            }
                        }
                        _ => Panel {
                            label: format!("l/d = {ld}"),
                            image: placeholder_sized("no baseline run", pw, ph),
                        },
                    },
                )
                .collect(),
        })
        .collect::<Vec<_>>();
    compose(title, &blocks, TS)
}

/// Fig. 3 / 5: u_x and u_x - u_x,NoC at the snapshot times, l/d = 5, r/d = 0.5.
fn snapshot_figure(study: &Study, r: &StudyRanges, n: usize, title: &str) -> Image {
    let run = study.find(5.0, Some(0.5), n).map(|i| &study.runs[i]);
    let base = run.and_then(|r| study.baseline_of(r));
    let (pw, ph) = panel_dims(run);
    let placeholder = |msg: &str, _w: usize| placeholder_sized(msg, pw, ph);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for t in SNAPSHOTS {
        let mut label = format!("t* = {t}");
        let Some(run) = run else {
            a.push(Panel {
                label: label.clone(),
                image: placeholder("no run", PANEL_W),
            });
            b.push(Panel {
                label,
                image: placeholder("no run", PANEL_W),
            });
            continue;
        };
        let umax = u_max(run, base).unwrap_or(1.0);
        let Some(k) = run.frame_at(t) else {
            let msg = format!("no frame at t* = {t} (run ends at {:.2})", run.t_end());
            a.push(Panel {
                label: label.clone(),
                image: placeholder(&msg, PANEL_W),
            });
            b.push(Panel {
                label,
                image: placeholder(&msg, PANEL_W),
            });
            continue;
        };
        a.push(Panel {
            label: label.clone(),
            image: field_panel(run, k, Q::Ux, ColorMap::Viridis, r.ux, umax),
        });
        let rel = base.and_then(|bs| baseline_frame(bs, t).map(|s| (bs, s)));
        let img = match rel {
            None => placeholder("no baseline frame at this t*", PANEL_W),
            Some((bs, s)) => match relative::relative_frame(run, k, bs, s) {
                Ok(rf) => {
                    let aref = super::render::arrow_ref(&rf.du, &rf.dv, &rf.solid);
                    if aref > 0.0 {
                        let v = crate::output::axis::format_value(aref / umax);
                        label = format!("{label}  arrows <= {v}");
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
                    };
                    draw(&f, ColorMap::Diverging, r.dux, PANEL_W, None)
                }
                Err(e) => placeholder(&e.to_string(), PANEL_W),
            },
        };
        b.push(Panel {
            label: label.clone(),
            image: img,
        });
    }
    let blocks = [
        Block {
            title: "a  u_x/u_max".into(),
            panels: a,
            columns: 2,
            bar: Some((ColorMap::Viridis, r.ux)),
        },
        Block {
            title:
                "b  (u_x - u_x,NoC)/u_max; arrows u - u_NoC, longest <= the label's value (u_max)"
                    .into(),
            panels: b,
            columns: 2,
            bar: Some((ColorMap::Diverging, r.dux)),
        },
    ];
    compose(title, &blocks, TS)
}

/// The three traces of a series: title, short axis label, value.
type Trace = (&'static str, &'static str, fn(&Sample) -> f64);
const TRACES: [Trace; 3] = [
    ("x_cm/d", "x_cm/d", |s| s.x),
    ("u_cm,x/u_max", "u_cm,x/u_max", |s| s.u),
    ("perimeter stretch (p-p0)/p0", "stretch", |s| s.stretch),
];

fn points(s: &[Sample], f: fn(&Sample) -> f64) -> Vec<[f64; 2]> {
    s.iter().map(|p| [p.t, f(p)]).collect()
}

/// Fig. 4: the one-capsule traces of every l/d and r/d on one figure.
fn traces_figure(study: &Study) -> Image {
    let mut panels = Vec::new();
    for (name, _, f) in TRACES {
        let mut plot = Plot::new(name, "t*", name);
        plot.width = 1000;
        plot.height = 420;
        for (j, ld) in LD.iter().enumerate() {
            for (i, rd) in RD.iter().enumerate() {
                let Some(run) = study.find(*ld, Some(*rd), 1).map(|k| &study.runs[k]) else {
                    continue;
                };
                if let Some(s) = run.series.first().filter(|s| !s.is_empty()) {
                    let mut series =
                        crate::output::Series::new(format!("l/d={ld} r/d={rd:.2}"), points(s, f));
                    series.color = Some(palette(3 * j + i));
                    plot.series.push(series);
                }
            }
        }
        let img = if plot.series.is_empty() {
            placeholder("no one-capsule run", 1000)
        } else {
            render_plot(&plot)
        };
        panels.push(Panel {
            label: String::new(),
            image: img,
        });
    }
    let block = Block {
        title: "a  x_cm/d   b  u_cm,x/u_max   c  perimeter stretch".into(),
        panels,
        columns: 1,
        bar: None,
    };
    compose("Fig. 4  One capsule: every l/d and r/d", &[block], TS)
}

/// Fig. 6 (all three traces) or A2 (x_cm only): a grid of columns r/d, rows l/d,
/// capsules 1-3 (left to right) told apart by colour.
fn train_figure(study: &Study, lds: &[f64], all: bool, title: &str) -> Image {
    let traces = if all { &TRACES[..] } else { &TRACES[..1] };
    let blocks: Vec<Block> = traces
        .iter()
        .zip(["a", "b", "c"])
        .map(|((name, short, f), letter)| {
            let mut panels = Vec::new();
            for ld in lds {
                for rd in RD {
                    let label = format!("l/d = {ld}, r/d = {rd:.2}");
                    let run = study.find(*ld, Some(rd), 3).map(|k| &study.runs[k]);
                    let image = match run.filter(|r| r.series.iter().any(|s| !s.is_empty())) {
                        None => placeholder_sized("no three-capsule run", 520, 330),
                        Some(run) => {
                            let mut plot = Plot::new("", "t*", *short);
                            plot.width = 520;
                            plot.height = 330;
                            for (c, s) in run.series.iter().enumerate() {
                                plot = plot.with(format!("capsule {}", c + 1), points(s, *f));
                            }
                            render_plot(&plot)
                        }
                    };
                    panels.push(Panel { label, image });
                }
            }
            Block {
                title: format!("{letter}  {name}"),
                panels,
                columns: RD.len(),
                bar: None,
            }
        })
        .collect();
    compose(title, &blocks, TS)
}
