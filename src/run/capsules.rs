//! The capsule side of a run: the coupled step, `capsules.csv`, the outlet rule, and
//! the plot of the time series.

use super::checkpoint::CapsulesState;
use crate::backend::Backend;
use crate::lattice::units::Units;
use crate::membrane::{CapsuleSystem, MembraneError};
use crate::output::{self, CsvWriter, OutputError};
use crate::scene::Resolved;
use std::path::{Path, PathBuf};

/// Columns of `capsules.csv`.
pub const COLUMNS: [&str; 9] = [
    "t_star",
    "capsule",
    "x_cm_over_d",
    "y_cm_over_d",
    "u_cm_x_over_u_max",
    "u_cm_y_over_u_max",
    "perimeter_stretch",
    "area_ratio",
    "taylor_deformation",
];

/// Capsules of a running scene with their time series.
pub struct CapsuleRun {
    /// The coupled system.
    pub sys: CapsuleSystem,
    csv: CsvWriter,
    csv_path: PathBuf,
    origin: [f64; 2],
    units: Units,
    outlet_x: f64,
    reach: f64,
    /// (t*, per capsule [x_cm/d, u_cm_x/u_max, stretch]) for the plot.
    series: Vec<(f64, Vec<[f64; 3]>)>,
}

impl CapsuleRun {
    /// Start from a resolved scene with capsules; None when it has none.
    /// `resume`: the checkpoint's state, whose `capsules.csv.partial` is continued
    /// (cut back to the checkpoint's rows) instead of a new file started.
    pub fn new(
        res: &Resolved,
        out: &Path,
        resume: Option<&CapsulesState>,
    ) -> Result<Option<Self>, OutputError> {
        let Some(setup) = &res.capsules else {
            return Ok(None);
        };
        let sys = setup.system();
        let csv_path = out.join("capsules.csv");
        let csv = match resume {
            None => CsvWriter::create(&csv_path, &COLUMNS)?,
            Some(st) => CsvWriter::reopen(&csv_path, &COLUMNS, st.csv_bytes, st.csv_rows as usize)?,
        };
        let origin = res.expansion.map_or([0.0, 0.0], |e| [0.0, e.axis_y]);
        Ok(Some(Self {
            sys,
            csv,
            csv_path,
            origin,
            units: res.units,
            // The outlet column, when the right edge is open.
            outlet_x: if res.domain.edge(crate::domain::Side::Right).is_open() {
                (res.domain.nx - 1) as f64
            } else {
                f64::INFINITY
            },
            // A capsule's stencil reaches its half-width beyond the vertices (plus the
            // outermost probe for the dynamic coupling: 2.4 dx with the jump).
            reach: setup.kernel.half_width()
                + setup.params.traction.outer_reach() * setup.params.probe_distance,
            series: Vec::new(),
        }))
    }

    /// What a checkpoint keeps of the capsules (syncs `capsules.csv.partial`).
    pub fn state(&self) -> Result<CapsulesState, OutputError> {
        let (spread, steps) = self.sys.spread_state();
        Ok(CapsulesState {
            x: self.sys.capsules.iter().map(|c| c.x.clone()).collect(),
            v: self.sys.capsules.iter().map(|c| c.v.clone()).collect(),
            x_prev: self.sys.capsules.iter().map(|c| c.x_prev.clone()).collect(),
            spread,
            steps,
            series: self.series.clone(),
            csv_bytes: self.csv.position()?,
            csv_rows: self.csv.rows() as u64,
        })
    }

    /// Continue from a checkpoint: vertices, Verlet history, the marker force field
    /// (set into `backend`, whose populations must already be restored), the series
    /// (`capsules.csv.partial` was reopened by [`CapsuleRun::new`]).
    pub fn restore(
        &mut self,
        st: &CapsulesState,
        backend: &mut dyn Backend,
        out: &Path,
    ) -> Result<(), OutputError> {
        let n = self.sys.capsules.len();
        if st.x.len() != n || st.v.len() != n || st.x_prev.len() != n {
            return Err(OutputError::invalid(
                &out.join(super::checkpoint::CHECKPOINT_FILE),
                format!("it holds {} capsules, the scene {n}", st.x.len()),
            ));
        }
        for (k, c) in self.sys.capsules.iter_mut().enumerate() {
            if st.x[k].len() != c.x.len() {
                return Err(OutputError::invalid(
                    &out.join(super::checkpoint::CHECKPOINT_FILE),
                    format!(
                        "capsule {} has {} vertices there, {} in the scene",
                        k + 1,
                        st.x[k].len(),
                        c.x.len()
                    ),
                ));
            }
            c.x = st.x[k].clone();
            c.v = st.v[k].clone();
            c.x_prev = st.x_prev[k].clone();
        }
        self.sys.set_spread_state(st.spread.clone(), st.steps);
        self.sys.restore_marker_forces(backend);
        self.series = st.series.clone();
        Ok(())
    }

    /// One coupled step (membrane update, spreading, one fluid step).
    pub fn step(&mut self, backend: &mut dyn Backend) -> Result<(), MembraneError> {
        self.sys.step(backend)
    }

    /// The first capsule (numbered from 1, left to right) whose stencil would reach the
    /// outlet column, if any.
    pub fn at_outlet(&self) -> Option<usize> {
        self.sys
            .capsules
            .iter()
            .position(|c| {
                c.x.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + self.reach
                    >= self.outlet_x - 1.0
            })
            .map(|k| k + 1)
    }

    /// Outlines for frames: each capsule's vertices in lattice coordinates, shifted by
    /// whole periods into the lattice across periodic edges (positions in the series
    /// stay unwrapped, so x_cm/d keeps growing).
    pub fn outlines(&self, domain: &crate::domain::Domain) -> Vec<Vec<[f64; 2]>> {
        let mut sys = self.sys.clone();
        sys.wrap_periodic(domain);
        sys.capsules.iter().map(|c| c.x.clone()).collect()
    }

    /// Append one row per capsule at time t*.
    pub fn record(&mut self, t: f64) -> Result<(), OutputError> {
        let mut per = Vec::new();
        for (k, g) in self.sys.diagnostics().iter().enumerate() {
            let row = [
                t,
                (k + 1) as f64,
                self.units.length(g.centre[0] - self.origin[0]),
                self.units.length(g.centre[1] - self.origin[1]),
                self.units.velocity(g.velocity[0]),
                self.units.velocity(g.velocity[1]),
                g.stretch,
                g.area_ratio,
                g.taylor,
            ];
            self.csv.row(&row)?;
            per.push([row[2], row[4], row[6]]);
        }
        self.series.push((t, per));
        Ok(())
    }

    /// Sync `capsules.csv.partial` and leave it under that name (an interrupted run).
    pub fn suspend(self) -> Result<(), OutputError> {
        self.csv.position().map(|_| ())
    }

    /// Close `capsules.csv` and draw `capsules.png` (and `capsules.svg`): x_cm/d,
    /// u_cm_x/u_max and the perimeter stretch (log axis) against t*, stacked on one
    /// t* axis, one line per capsule and one legend above.
    pub fn finish(self, out: &Path) -> Result<(), OutputError> {
        self.csv.finish()?;
        let _ = &self.csv_path;
        if self.series.len() < 2 {
            return Ok(());
        }
        let canvas = traces_canvas(&self.series);
        output::chart::write_png_svg(&canvas, &out.join("capsules.png"))?;
        Ok(())
    }
}

/// The three traces of every capsule, stacked (see [`CapsuleRun::finish`]).
fn traces_canvas(series: &[(f64, Vec<[f64; 3]>)]) -> output::chart::Canvas {
    use output::chart::{Axis, Canvas};
    use output::grid::{line, Grid, GridPanel};
    let n = series[0].1.len();
    let font = 20.0;
    let names = ["x_cm / d", "u_cm,x / u_max", "(p − p₀)/p₀, log"];
    let t_end = series.last().map_or(1.0, |s| s.0).max(1e-9);
    let panels = names
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let log = j == 2;
            let lines: Vec<_> = (0..n)
                .map(|k| {
                    let pts = series.iter().map(|(t, v)| [*t, v[k][j]]).collect();
                    line(pts, output::plot::palette(k), font)
                })
                .collect();
            let y = output::plot::fit_range(lines.iter().flat_map(|l| l.points.iter()), 1, log)
                .unwrap_or([1e-8, 1e-7]);
            GridPanel {
                x: Axis {
                    tick_labels: j == 2,
                    ..Axis::linear([0.0, t_end], if j == 2 { "t* = t u_max / d" } else { "" })
                },
                y: Axis {
                    log,
                    ..Axis::linear(y, *name)
                },
                lines,
                letter: ["a", "b", "c"][j].into(),
                title: String::new(),
                note: "no positive stretch".into(),
            }
        })
        .collect();
    let grid = Grid {
        cols: 1,
        cell: [820, 230],
        font,
        panels,
        col_titles: vec![],
        row_titles: vec![],
    };
    let (w, h) = grid.size();
    let legend_h = (2.0 * font) as i32;
    let m = font as i32;
    let mut c = Canvas::new((w + 2 * m) as u32, (h + legend_h + m) as u32);
    let entries: Vec<(String, output::image::Rgb)> = (0..n)
        .map(|k| (format!("capsule {}", k + 1), output::plot::palette(k)))
        .collect();
    c.legend([(w + 2 * m) / 2, legend_h / 2 + m / 2], &entries, font);
    grid.draw(&mut c, [m, legend_h]);
    c
}
