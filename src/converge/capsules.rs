//! The capsule side of the study: the observables the paper's results are made of
//! (x_cm/d, u_cm,x/u_max, perimeter stretch, Taylor deformation) sampled at common t*
//! for every run, and their differences to the reference run, max and RMS over time,
//! the worst capsule.

use crate::backend::Backend;
use crate::scene::Resolved;
use serde::Serialize;

/// Names of the observables, in the order of [`Series::values`].
pub const OBSERVABLES: [&str; 4] = ["x_cm/d", "u_cm,x/u_max", "stretch", "taylor"];

/// Per sample (`t* = samples[k]`), per capsule, the four observables.
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    /// The t* of each sample that was reached.
    pub t: Vec<f64>,
    /// `values[k][c]`: sample k, capsule c.
    pub values: Vec<Vec<[f64; 4]>>,
}

/// Differences of one run's observables to the reference, the worst capsule.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CapsuleErrors {
    /// Max over time of |x_cm - x_cm,ref| / d.
    pub x_max: f64,
    /// RMS over time of the same.
    pub x_rms: f64,
    /// Max over time of |u_cm,x - u_ref| / u_max.
    pub u_max: f64,
    /// RMS over time.
    pub u_rms: f64,
    /// Max over time of the perimeter stretch difference.
    pub stretch_max: f64,
    /// RMS over time.
    pub stretch_rms: f64,
    /// Max over time of the Taylor deformation difference.
    pub taylor_max: f64,
    /// RMS over time.
    pub taylor_rms: f64,
}

impl CapsuleErrors {
    /// (max, rms) of observable `j` in the order of [`OBSERVABLES`].
    pub fn get(&self, j: usize) -> (f64, f64) {
        match j {
            0 => (self.x_max, self.x_rms),
            1 => (self.u_max, self.u_rms),
            2 => (self.stretch_max, self.stretch_rms),
            _ => (self.taylor_max, self.taylor_rms),
        }
    }
}

/// Run the coupled scene to t* `until` on `b`, sampling `samples + 1` times. Returns
/// the series and, if a membrane invariant failed, why (the series then ends there).
pub fn run(
    res: &Resolved,
    b: &mut dyn Backend,
    until: f64,
    samples: usize,
) -> (Series, Option<String>) {
    let setup = res.capsules.as_ref().expect("a capsule scene");
    let mut sys = setup.system();
    let origin = res.expansion.map_or([0.0, 0.0], |e| [0.0, e.axis_y]);
    let units = res.units;
    let steps_at = |k: usize| res.units.steps_at(until * k as f64 / samples as f64) as u64;
    let mut ser = Series {
        t: Vec::new(),
        values: Vec::new(),
    };
    let record = |sys: &crate::membrane::CapsuleSystem, k: usize, ser: &mut Series| {
        ser.t.push(until * k as f64 / samples as f64);
        ser.values.push(
            sys.diagnostics()
                .iter()
                .map(|g| {
                    [
                        units.length(g.centre[0] - origin[0]),
                        units.velocity(g.velocity[0]),
                        g.stretch,
                        g.taylor,
                    ]
                })
                .collect(),
        );
    };
    let mut done = 0u64;
    for k in 0..=samples {
        let target = steps_at(k);
        while done < target {
            if let Err(e) = sys.step(b) {
                return (ser, Some(e.to_string()));
            }
            done += 1;
        }
        record(&sys, k, &mut ser);
    }
    (ser, None)
}

/// Differences of `a` to the reference `r` over the samples both reached.
pub fn compare(a: &Series, r: &Series) -> CapsuleErrors {
    let n = a.t.len().min(r.t.len());
    let caps = a.values.first().map_or(0, |v| v.len());
    let mut out = [[0.0f64; 2]; 4];
    for c in 0..caps {
        for (j, o) in out.iter_mut().enumerate() {
            let (mut max, mut sum) = (0.0f64, 0.0);
            for k in 0..n {
                let e = (a.values[k][c][j] - r.values[k][c][j]).abs();
                max = max.max(e);
                sum += e * e;
            }
            o[0] = o[0].max(max);
            o[1] = o[1].max((sum / n.max(1) as f64).sqrt());
        }
    }
    CapsuleErrors {
        x_max: out[0][0],
        x_rms: out[0][1],
        u_max: out[1][0],
        u_rms: out[1][1],
        stretch_max: out[2][0],
        stretch_rms: out[2][1],
        taylor_max: out[3][0],
        taylor_rms: out[3][1],
    }
}

/// RMS over time of the difference of observable `j` between two series, worst
/// capsule (for the order of convergence).
pub fn rms_diff(a: &Series, b: &Series, j: usize) -> f64 {
    compare(a, b).get(j).1
}
