//! The study's table (stdout) and its plots of error against wall time.

use super::capsules::OBSERVABLES;
use super::{Row, Study};
use crate::output::{self, Plot};
use std::fmt;
use std::path::{Path, PathBuf};

fn e(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.2e}"))
}

fn status(r: &Row) -> String {
    if r.reference {
        "(reference)".into()
    } else {
        r.failure
            .as_ref()
            .map_or(String::new(), |f| format!("FAILED: {f}"))
    }
}

impl fmt::Display for Study {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "accuracy against cost: {} at t* = {} ({} backend)",
            self.scene, self.t_star, self.backend
        )?;
        writeln!(
            f,
            "field: |u - u_ref| / u_max at each run's fluid nodes at the end, u_ref the reference bilinearly sampled"
        )?;
        let caps = !self.samples.is_empty();
        if caps {
            writeln!(
                f,
                "capsules: |q - q_ref| at {} common t* samples, RMS (max) over time, worst capsule",
                self.samples.len()
            )?;
        }
        write!(
            f,
            "{:>5} {:>4} {:<28} {:>8} {:>9} {:>8} {:>6} {:>7} {:>9} {:>9}",
            "l",
            "d",
            "setting",
            "nodes",
            "steps",
            "wall s",
            "MLUPs",
            "MiB",
            "field rms",
            "field max"
        )?;
        if caps {
            for o in OBSERVABLES {
                write!(f, " {:>19}", o)?;
            }
        }
        writeln!(f)?;
        for r in &self.rows {
            write!(
                f,
                "{:>5} {:>4} {:<28} {:>8} {:>9} {:>8.2} {:>6.1} {:>7.1} {:>9} {:>9}",
                r.l,
                r.d,
                r.setting.label(),
                r.nodes,
                r.steps,
                r.wall_s,
                r.mlups,
                r.memory_mib,
                e(r.l2),
                e(r.max)
            )?;
            if caps {
                for j in 0..4 {
                    let v = r.capsules.map(|c| c.get(j));
                    let s = v.map_or("-".to_string(), |(mx, rms)| {
                        format!("{} ({})", e(Some(rms)), e(Some(mx)))
                    });
                    write!(f, " {s:>19}")?;
                }
            }
            writeln!(f, " {}", status(r))?;
        }
        if !self.orders.is_empty() {
            writeln!(
                f,
                "observed order of convergence (three finest heights; - : differences not shrinking as a power of h)"
            )?;
            for o in &self.orders {
                write!(
                    f,
                    "  {:<28} l = {:?}: field {}",
                    o.setting,
                    o.ls,
                    o.field.map_or("-".into(), |p| format!("{p:.2}"))
                )?;
                if let Some(c) = o.capsules {
                    for (j, p) in c.iter().enumerate() {
                        write!(
                            f,
                            ", {} {}",
                            OBSERVABLES[j],
                            p.map_or("-".into(), |p| format!("{p:.2}"))
                        )?;
                    }
                }
                writeln!(f)?;
            }
        }
        Ok(())
    }
}

/// Write the error-against-wall-time plots into `dir` (log axes, one line per
/// setting, points in order of l): `converge_field.png` and, for a capsule scene,
/// `converge_x_cm.png`, `converge_stretch.png`, each with its `.svg`. Returns the
/// files written.
pub fn write_plots(study: &Study, dir: &Path) -> output::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|source| output::OutputError::io("create the folder", dir, source))?;
    let mut labels: Vec<String> = Vec::new();
    for r in &study.rows {
        let l = r.setting.label();
        if !labels.contains(&l) {
            labels.push(l);
        }
    }
    let metric = |name: &str, get: &dyn Fn(&Row) -> Option<f64>| {
        let mut p = Plot::new(
            format!("{}: {name} error against wall time", study.scene),
            "wall time (s), log",
            format!("{name} error, log"),
        );
        p.x_log = true;
        p.y_log = true;
        for l in &labels {
            let mut pts: Vec<(usize, [f64; 2])> = study
                .rows
                .iter()
                .filter(|r| &r.setting.label() == l && !r.reference)
                .filter_map(|r| get(r).filter(|v| *v > 0.0).map(|v| (r.l, [r.wall_s, v])))
                .collect();
            pts.sort_by_key(|p| p.0);
            p = p.with(l.clone(), pts.into_iter().map(|p| p.1).collect());
        }
        p
    };
    let mut out = Vec::new();
    let mut plots = vec![("converge_field.png", metric("field rms", &|r: &Row| r.l2))];
    if !study.samples.is_empty() {
        plots.push((
            "converge_x_cm.png",
            metric("x_cm/d rms", &|r: &Row| r.capsules.map(|c| c.x_rms)),
        ));
        plots.push((
            "converge_stretch.png",
            metric("stretch rms", &|r: &Row| r.capsules.map(|c| c.stretch_rms)),
        ));
    }
    for (file, plot) in plots {
        let path = dir.join(file);
        if let Ok(files) = output::plot::write_plot(&path, &plot) {
            out.extend(files);
        }
    }
    Ok(out)
}
