//! The paper's line-plot figures (4, 6, A2) as grids of panels with shared axes:
//! the perimeter stretch, which spans decades between cases, on a log axis (values
//! <= 0, such as the t* = 0 point, are left out and the axis says "log"); each l/d
//! its own t* range, so the l/d = 1 runs (about 1 t* long) fill their panels; one
//! legend per figure, above the panels.

use super::data::{Sample, Study};
use super::figures::{LD, RD};
use crate::output::chart::{Axis, Canvas};
use crate::output::grid::{line, Grid, GridPanel};
use crate::output::image::Rgb;
use crate::output::plot::{fit_range, palette};

/// Text size of the figures, pixels.
pub const FONT: f64 = 26.0;
/// Title of every t* axis.
pub const T_LABEL: &str = "t* = t u_max / d";

/// One trace: column title, axis title, value, log axis.
pub struct Trace {
    /// What it is, above the panels.
    pub title: &'static str,
    /// The y axis' title.
    pub axis: &'static str,
    /// The value of a sample.
    pub value: fn(&Sample) -> f64,
    /// Drawn on a log axis.
    pub log: bool,
}

/// x_cm, u_cm,x and the stretch, the paper's panels a, b, c.
pub const TRACES: [Trace; 3] = [
    Trace {
        title: "centre of mass",
        axis: "x_cm / d",
        value: |s| s.x,
        log: false,
    },
    Trace {
        title: "centre-of-mass velocity",
        axis: "u_cm,x / u_max",
        value: |s| s.u,
        log: false,
    },
    Trace {
        title: "stretch δp = (p − p₀)/p₀",
        axis: "δp (log scale)",
        value: |s| s.stretch,
        log: true,
    },
];

const LETTERS: [&str; 9] = ["a", "b", "c", "d", "e", "f", "g", "h", "i"];

/// The colour of r/d value k in Fig. 4: r/d is ordered, so a sequential map (viridis,
/// short of its light yellow end), apart from the capsules' category colours.
fn rd_color(k: usize) -> Rgb {
    colorous::VIRIDIS
        .eval_continuous([0.0, 0.42, 0.78][k.min(2)])
        .as_array()
}

fn points(s: &[Sample], f: fn(&Sample) -> f64) -> Vec<[f64; 2]> {
    s.iter().map(|p| [p.t, f(p)]).collect()
}

/// [0, the last t*] of the runs' samples, or [0, 1].
fn t_range(series: &[&[Sample]]) -> [f64; 2] {
    let t = series
        .iter()
        .filter_map(|s| s.last())
        .map(|s| s.t)
        .fold(0.0f64, f64::max);
    [0.0, if t > 0.0 { t } else { 1.0 }]
}

fn y_range(lines: &[Vec<[f64; 2]>], log: bool) -> [f64; 2] {
    fit_range(lines.iter().flatten(), 1, log).unwrap_or(if log { [1e-8, 1e-4] } else { [0.0, 1.0] })
}

/// A figure of stacked grids under one legend.
fn stack(grids: &[Grid], legend: &[(String, Rgb)]) -> Canvas {
    let m = (0.8 * FONT) as i32;
    let legend_h = (2.0 * FONT) as i32;
    let w = grids.iter().map(|g| g.size().0).max().unwrap_or(100);
    let h: i32 = grids.iter().map(|g| g.size().1 + m).sum();
    let mut c = Canvas::new((w + 2 * m) as u32, (legend_h + h + m) as u32);
    c.legend([(w + 2 * m) / 2, m / 2 + legend_h / 2], legend, FONT);
    let mut y = legend_h + m / 2;
    for g in grids {
        g.draw(&mut c, [m, y]);
        y += g.size().1 + m;
    }
    c
}

/// Fig. 4: rows l/d, columns x_cm, u_cm,x and the stretch; one line per r/d.
pub fn one_capsule(study: &Study) -> Canvas {
    let mut panels = Vec::new();
    for (r, ld) in LD.iter().enumerate() {
        let runs: Vec<(usize, &[Sample])> = RD
            .iter()
            .enumerate()
            .filter_map(|(i, rd)| {
                let run = &study.runs[study.find(*ld, Some(*rd), 1)?];
                run.series
                    .first()
                    .filter(|s| !s.is_empty())
                    .map(|s| (i, s.as_slice()))
            })
            .collect();
        let xr = t_range(&runs.iter().map(|r| r.1).collect::<Vec<_>>());
        for (c, tr) in TRACES.iter().enumerate() {
            let lines = runs
                .iter()
                .map(|(i, s)| line(points(s, tr.value), rd_color(*i), FONT))
                .collect();
            panels.push(GridPanel {
                x: Axis::linear(xr, if r == LD.len() - 1 { T_LABEL } else { "" }),
                y: Axis {
                    log: tr.log,
                    ..Axis::linear([0.0, 1.0], tr.axis)
                },
                lines,
                letter: if r == 0 {
                    LETTERS[c].into()
                } else {
                    String::new()
                },
                title: if r == 0 {
                    tr.title.into()
                } else {
                    String::new()
                },
                note: "no one-capsule run".into(),
            });
        }
    }
    // a quantity's column shares one y range, so the l/d compare
    for (c, tr) in TRACES.iter().enumerate() {
        let all: Vec<Vec<[f64; 2]>> = (0..LD.len())
            .flat_map(|r| panels[r * 3 + c].lines.iter().map(|l| l.points.clone()))
            .collect();
        let yr = y_range(&all, tr.log);
        for r in 0..LD.len() {
            panels[r * 3 + c].y.range = yr;
        }
    }
    let grid = Grid {
        cols: 3,
        cell: [480, 290],
        font: FONT,
        panels,
        col_titles: vec![],
        row_titles: LD.iter().map(|ld| format!("l/d = {ld}")).collect(),
    };
    let legend: Vec<(String, Rgb)> = RD
        .iter()
        .enumerate()
        .map(|(i, rd)| (format!("r/d = {rd:.2}"), rd_color(i)))
        .collect();
    stack(&[grid], &legend)
}

fn capsule_legend() -> Vec<(String, Rgb)> {
    (0..3)
        .map(|k| (format!("capsule {}", k + 1), palette(k)))
        .collect()
}

/// Fig. 6 (`traces` = all three, panels a, b, c) or A2 (x_cm only, one panel per
/// r/d lettered a, b, c): three-capsule runs, columns r/d, rows l/d; each quantity
/// one y range, every panel one t* range.
pub fn three_capsules(study: &Study, lds: &[f64], traces: &[Trace]) -> Canvas {
    let runs: Vec<Option<&[Vec<Sample>]>> = lds
        .iter()
        .flat_map(|ld| {
            RD.iter().map(move |rd| {
                study
                    .find(*ld, Some(*rd), 3)
                    .map(|k| study.runs[k].series.as_slice())
                    .filter(|s| s.iter().any(|s| !s.is_empty()))
            })
        })
        .collect();
    let all: Vec<&[Sample]> = runs
        .iter()
        .flatten()
        .flat_map(|r| r.iter())
        .map(|s| s.as_slice())
        .collect();
    let xr = t_range(&all);
    let one_row = lds.len() == 1 && traces.len() == 1;
    let grids: Vec<Grid> = traces
        .iter()
        .enumerate()
        .map(|(b, tr)| {
            let lines: Vec<Vec<Vec<[f64; 2]>>> = runs
                .iter()
                .map(|r| {
                    r.map_or(Vec::new(), |r| {
                        r.iter().map(|s| points(s, tr.value)).collect()
                    })
                })
                .collect();
            let flat: Vec<Vec<[f64; 2]>> = lines.iter().flatten().cloned().collect();
            let yr = y_range(&flat, tr.log);
            let panels = lines
                .into_iter()
                .enumerate()
                .map(|(i, ls)| {
                    let (r, c) = (i / RD.len(), i % RD.len());
                    let (letter, title) = if one_row {
                        (LETTERS[c].to_string(), format!("r/d = {:.2}", RD[c]))
                    } else if i == 0 {
                        (LETTERS[b].to_string(), tr.title.to_string())
                    } else {
                        (String::new(), String::new())
                    };
                    GridPanel {
                        x: Axis {
                            tick_labels: r == lds.len() - 1,
                            ..Axis::linear(xr, if r == lds.len() - 1 { T_LABEL } else { "" })
                        },
                        y: Axis {
                            log: tr.log,
                            tick_labels: c == 0,
                            ..Axis::linear(yr, if c == 0 { tr.axis } else { "" })
                        },
                        lines: ls
                            .into_iter()
                            .enumerate()
                            .map(|(k, p)| line(p, palette(k), FONT))
                            .collect(),
                        letter,
                        title,
                        note: "no three-capsule run".into(),
                    }
                })
                .collect();
            Grid {
                cols: RD.len(),
                cell: [440, 230],
                font: FONT,
                panels,
                col_titles: if one_row || b > 0 {
                    vec![]
                } else {
                    RD.iter().map(|rd| format!("r/d = {rd:.2}")).collect()
                },
                row_titles: if one_row {
                    vec![]
                } else {
                    lds.iter().map(|ld| format!("l/d = {ld}")).collect()
                },
            }
        })
        .collect();
    stack(&grids, &capsule_legend())
}
