//! The measurements behind each finding of [`super::findings`], each derived from the
//! paper's own sentence (quoted in docs/STUDY_REPORT.md) with a threshold that comes
//! from physics or from the trace's measured noise, fixed here before any study runs.
//!
//! Phases come from each run's own geometry (L_c/d from its summary, l/d and r/d from
//! its plan; r is the capsule's diameter, as in the paper): the capsule's front is
//! x_cm + r/2, its rear x_cm - r/2.
//! - start-up: t* < [`T_ADJ`];
//! - channel: from [`T_ADJ`] until the front is [`STEP_MARGIN`] before L_c;
//! - injection: the centre passes L_c;
//! - ejection: from the end of the channel phase until the rear is [`STEP_MARGIN`]
//!   past L_c;
//! - reservoir: after the ejection; the flow there has settled once the centre is
//!   half the reservoir width (l/2) past L_c (`Trace::settled`).
//!
//! Noise is measured on each trace: the rms residual of a straight-line fit over the
//! channel phase (`Fit::sigma`), where the capsule moves steadily; a difference
//! counts as resolved when it exceeds [`NOISE_K`] times it.

mod single;
#[cfg(test)]
mod testutil;
mod train;
mod vortex;

use std::collections::HashMap;

use super::animate::SnapshotStats;
use super::data::{RunData, Sample, Study};
use super::findings::{statement, Check, Finding};

pub use vortex::{vortex_core, CoreRegion, RelField, VortexCore};

/// A quantity of a sample.
pub(crate) type Get = fn(&Sample) -> f64;
pub(crate) const X: Get = |s| s.x;
pub(crate) const U: Get = |s| s.u;
pub(crate) const S: Get = |s| s.stretch;

/// End of the start-up, t*: five viscous times d^2/nu (one is Re = 0.1 t*), after
/// which the fluid's slowest transverse mode (decay time d^2/(pi^2 nu) = 0.01 t*) and
/// the membrane (relaxation time ~ Ca r/d ~ 1e-3 t*) have long adjusted.
pub const T_ADJ: f64 = 0.5;

/// Distance (in d) from the step at which the channel flow is Poiseuille again: a
/// Stokes disturbance of a channel of half-width d/2 decays as exp(-4.21 x/(d/2))
/// (the first Papkovich-Fadle eigenvalue), so 0.5 d is four e-folds (below 2 %).
pub const STEP_MARGIN: f64 = 0.5;

/// Shortest window (t*) a level or trend is read over: the window over which a run's
/// steady-state stop finds its quantities constant (`run::steady`'s default).
pub const MIN_SPAN: f64 = 0.5;

/// Smoothing half-width (t*) of a trace before its peaks or swings are read: the
/// viscous time d^2/nu = Re t* = 0.1 t*, below which the fluid carries no feature of
/// its own.
pub const VISCOUS_T: f64 = 0.1;

/// A difference is resolved when it exceeds this many noise sigmas (for Gaussian
/// noise, a 0.3 % chance of a false difference).
pub const NOISE_K: f64 = 3.0;

/// One capsule's series with its case.
pub(crate) struct Trace<'a> {
    pub run: &'a RunData,
    pub s: &'a [Sample],
    /// Capsule diameter / d.
    pub rd: f64,
    /// l/d.
    pub ld: f64,
    /// L_c/d (None without a step, l/d = 1).
    pub lc: Option<f64>,
}

impl Trace<'_> {
    pub fn t_end(&self) -> f64 {
        self.s.last().map_or(0.0, |p| p.t)
    }
    pub fn x_end(&self) -> f64 {
        self.s.last().map_or(0.0, |p| p.x)
    }
    pub fn name(&self) -> &str {
        &self.run.plan.name
    }
    /// First t* at which the centre passes x (interpolated).
    pub fn t_at_x(&self, x: f64) -> Option<f64> {
        t_at_x(self.s, x)
    }
    /// Injection: the centre passes L_c.
    pub fn inj(&self) -> Option<f64> {
        self.t_at_x(self.lc?)
    }
    /// End of the channel phase: the front STEP_MARGIN before L_c.
    pub fn channel_end(&self) -> Option<f64> {
        self.t_at_x(self.lc? - STEP_MARGIN - 0.5 * self.rd)
    }
    /// Channel phase (t0, t1), at least MIN_SPAN long.
    pub fn channel(&self) -> Option<(f64, f64)> {
        let t1 = self.channel_end()?;
        (t1 >= T_ADJ + MIN_SPAN).then_some((T_ADJ, t1))
    }
    /// End of the ejection: the rear STEP_MARGIN past L_c.
    pub fn ejected(&self) -> Option<f64> {
        self.t_at_x(self.x_ejected()?)
    }
    /// Centre position at the end of the ejection.
    pub fn x_ejected(&self) -> Option<f64> {
        Some(self.lc? + STEP_MARGIN + 0.5 * self.rd)
    }
    /// Centre position half the reservoir width past L_c, where the expansion's
    /// disturbance (decaying as exp(-4.21 x/(l/2))) has fallen below 2 %.
    pub fn x_settled(&self) -> Option<f64> {
        Some(self.lc? + 0.5 * self.ld)
    }
    /// t* at which the centre reaches [`Trace::x_settled`].
    pub fn settled(&self) -> Option<f64> {
        self.t_at_x(self.x_settled()?)
    }
    /// The straight-line fit of `f` over the channel phase (the noise reference).
    pub fn channel_fit(&self, f: Get) -> Option<Fit> {
        let (t0, t1) = self.channel()?;
        fit(self.s, t0, t1, f)
    }
}

pub(crate) fn trace<'a>(
    study: &'a Study,
    ld: f64,
    rd: f64,
    n: usize,
    k: usize,
) -> Result<Trace<'a>, String> {
    let i = study
        .find(ld, Some(rd), n)
        .ok_or_else(|| format!("no run l/d = {ld}, r/d = {rd}, {n} capsule(s) in the study"))?;
    let run = &study.runs[i];
    let s = run.series.get(k).filter(|s| s.len() > 2).ok_or_else(|| {
        format!(
            "{}: no capsule series ({})",
            run.plan.name,
            run.state.describe()
        )
    })?;
    let lc = if ld > 1.0 + 1e-9 {
        Some(
            run.summary
                .as_ref()
                .and_then(|s| s.lc_over_d)
                .ok_or_else(|| format!("{}: no L_c/d in its summary", run.plan.name))?,
        )
    } else {
        None
    };
    Ok(Trace { run, s, rd, ld, lc })
}

/// The one-capsule traces of r/d = 0.25, 0.5 and 0.75 at `ld`, in that order.
pub(crate) fn single_capsules(study: &Study, ld: f64) -> Result<Vec<Trace<'_>>, String> {
    RDS.iter().map(|rd| trace(study, ld, *rd, 1, 0)).collect()
}

/// The three capsules of the train at (ld, rd), capsule 1 (trailing) first.
pub(crate) fn train(study: &Study, ld: f64, rd: f64) -> Result<Vec<Trace<'_>>, String> {
    (0..3).map(|k| trace(study, ld, rd, 3, k)).collect()
}

/// The paper's capsule sizes.
pub(crate) const RDS: [f64; 3] = [0.25, 0.5, 0.75];

/// A least-squares straight line over a window, and the scatter about it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fit {
    pub mean: f64,
    /// Per t*.
    pub slope: f64,
    /// rms residual about the line: the measured noise.
    pub sigma: f64,
    /// Window length, t*.
    pub span: f64,
}

impl Fit {
    /// Change of the fitted line over the window.
    pub fn drift(&self) -> f64 {
        (self.slope * self.span).abs()
    }
}

/// Fit of f over t0 <= t <= t1 (None with fewer than 3 samples).
pub(crate) fn fit(s: &[Sample], t0: f64, t1: f64, f: Get) -> Option<Fit> {
    let pts: Vec<(f64, f64)> = s
        .iter()
        .filter(|p| p.t >= t0 && p.t <= t1)
        .map(|p| (p.t, f(p)))
        .collect();
    line(&pts).map(|(mean, slope, sigma)| Fit {
        mean,
        slope,
        sigma,
        span: t1 - t0,
    })
}

/// (mean of y, slope, rms residual) of a least-squares line through pts.
pub(crate) fn line(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let res: f64 = pts
        .iter()
        .map(|p| (p.1 - my - slope * (p.0 - mx)).powi(2))
        .sum();
    Some((my, slope, (res / n).sqrt()))
}

pub(crate) fn window(s: &[Sample], t0: f64, t1: f64, f: Get) -> Vec<f64> {
    s.iter().filter(|p| p.t >= t0 && p.t <= t1).map(f).collect()
}

pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// f at t*, linearly interpolated (None outside the series).
pub(crate) fn at(s: &[Sample], t: f64, f: Get) -> Option<f64> {
    let k = s.iter().position(|p| p.t >= t)?;
    if k == 0 {
        return (s[0].t - t).abs().lt(&1e-9).then(|| f(&s[0]));
    }
    let (a, b) = (&s[k - 1], &s[k]);
    let w = (t - a.t) / (b.t - a.t).max(1e-12);
    Some(f(a) + w * (f(b) - f(a)))
}

/// First t* at which x_cm/d reaches x (interpolated; None if it never does).
pub(crate) fn t_at_x(s: &[Sample], x: f64) -> Option<f64> {
    let k = s.iter().position(|p| p.x >= x)?;
    if k == 0 {
        return None;
    }
    let (a, b) = (&s[k - 1], &s[k]);
    let w = (x - a.x) / (b.x - a.x).max(1e-12);
    Some(a.t + w * (b.t - a.t))
}

/// f when the centre first reaches x.
pub(crate) fn at_x(s: &[Sample], x: f64, f: Get) -> Option<f64> {
    at(s, t_at_x(s, x)?, f)
}

/// Moving average over +-h t*.
pub(crate) fn smooth(s: &[Sample], f: Get, h: f64) -> Vec<(f64, f64)> {
    s.iter()
        .map(|p| (p.t, mean(&window(s, p.t - h, p.t + h, f))))
        .collect()
}

/// `n` evenly spaced points from a to b inclusive.
pub(crate) fn grid(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |k| a + (b - a) * k as f64 / (n - 1).max(1) as f64)
}

pub(crate) fn n(name: &str, v: f64) -> (String, f64) {
    (name.to_string(), v)
}

pub(crate) fn max_of(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
}

pub(crate) fn min_of(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Every finding, checked. The relative-field checks read the runs' frames
/// themselves (`_snaps`, the animation pass's box circulations, are not used: next to
/// a no-slip wall a box circulation is mostly the velocity deficit, not a vortex).
pub fn check_all(study: &Study, _snaps: &HashMap<String, Vec<SnapshotStats>>) -> Vec<Finding> {
    let f = |id: &'static str, checks: Vec<Check>| Finding::new(id, statement(id), checks);
    vec![
        f("ld1_constant", single::ld1_constant(study)),
        f("xcm_lag", single::xcm_lag(study)),
        f("ucm_traces", single::ucm_traces(study)),
        f("secondary_peak", single::secondary_peak(study)),
        f("stretch", single::stretch(study)),
        f("one_capsule_vortices", vortex::vortices(study)),
        f("three_capsules", train::three_capsules(study)),
        f("small_capsules_width", train::small_and_width(study)),
    ]
}
