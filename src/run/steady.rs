//! The steady-state stop: a run may end early once the quantities it records have
//! stopped changing.
//!
//! Criterion (documented in docs/CHOICES.md). Every `sample` t* (at the first
//! stability check at or after it) the watch compares the state with the previous
//! sample and forms rates of change per unit t*:
//! - fluid: without capsules, the largest |u(t) - u(t - dt)| / u_max over the fluid
//!   nodes; with capsules, whose wake moves with them, the relative change of the
//!   kinetic energy sum |u|^2 (invariant under a translation of the flow pattern, so it
//!   settles once the flow is steady in the capsules' frame);
//! - capsules: the largest change of a capsule's centre velocity, |du_cm| / u_max.
//!
//! Each rate is divided by dt. The run is steady when every rate stayed below `tol`
//! for all samples over the last `window` t*; it then stops with [`Ending`] `steady_state`
//! and writes a last frame. Off unless the scene asks (`run.stop_at_steady`) or
//! `capflow run --steady`.
//!
//! [`Ending`]: super::Ending

use crate::domain::Fields;
use crate::membrane::CapsuleDiagnostics;
use crate::scene::Resolved;
use serde::Serialize;

/// Why a run was judged steady: the criterion and the largest rates over the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyReport {
    /// t* at which the run was judged steady.
    pub t_star: f64,
    /// Window in t* over which every rate stayed below `tol`.
    pub window: f64,
    /// Tolerance on each rate, per unit t*.
    pub tol: f64,
    /// Largest fluid rate over the window (max |du|/u_max per t* without capsules,
    /// relative kinetic-energy change per t* with them).
    pub fluid_rate: f64,
    /// What `fluid_rate` measures.
    pub fluid_measure: &'static str,
    /// Largest capsule-velocity rate over the window (|du_cm|/u_max per t*; 0 without
    /// capsules).
    pub capsule_rate: f64,
}

impl SteadyReport {
    /// One line for `ending_reason`.
    pub fn reason(&self) -> String {
        format!(
            "steady state at t* = {:.4}: over the last {} t*, {} changed by at most {:.2e} per t* \
             and capsule speeds by at most {:.2e} u_max per t* (tolerance {:.0e})",
            self.t_star,
            self.window,
            self.fluid_measure,
            self.fluid_rate,
            self.capsule_rate,
            self.tol
        )
    }
}

/// One sample of the watched quantities.
struct Sample {
    t: f64,
    ux: Vec<f64>,
    uy: Vec<f64>,
    energy: f64,
    caps: Vec<[f64; 2]>,
}

/// Watches a run for steady state.
pub struct SteadyWatch {
    u_ref: f64,
    with_capsules: bool,
    solid: Vec<bool>,
    sample: f64,
    window: f64,
    tol: f64,
    prev: Option<Sample>,
    /// (t* from, t* to, fluid rate, capsule rate) between samples, oldest first.
    rates: Vec<(f64, f64, f64, f64)>,
}

impl SteadyWatch {
    /// The watch for a run, or None when the scene does not ask for the stop.
    pub fn new(res: &Resolved) -> Option<Self> {
        let r = &res.scene.run;
        if !r.stop_at_steady {
            return None;
        }
        Some(Self {
            u_ref: res.units.u_ref,
            with_capsules: res.capsules.is_some(),
            solid: res.domain.solid.clone(),
            sample: r.steady_window / 10.0,
            window: r.steady_window,
            tol: r.steady_tol,
            prev: None,
            rates: Vec::new(),
        })
    }

    /// Whether [`SteadyWatch::observe`] at t* would sample (else it ignores the
    /// fields, which the caller then need not compute).
    pub fn due(&self, t: f64) -> bool {
        self.prev
            .as_ref()
            .is_none_or(|p| t - p.t >= self.sample * (1.0 - 1e-9))
    }

    /// Look at the state at t*; Some when the run has been steady over the window.
    pub fn observe(
        &mut self,
        t: f64,
        fields: &Fields,
        caps: &[CapsuleDiagnostics],
    ) -> Option<SteadyReport> {
        if !self.due(t) {
            return None;
        }
        let s = self.take(t, fields, caps);
        if let Some(p) = self.prev.take() {
            let dt = s.t - p.t;
            let fluid = if self.with_capsules {
                (s.energy - p.energy).abs() / s.energy.max(p.energy).max(f64::MIN_POSITIVE)
            } else {
                let mut m: f64 = 0.0;
                for n in 0..s.ux.len() {
                    if !self.solid[n] {
                        m = m.max((s.ux[n] - p.ux[n]).hypot(s.uy[n] - p.uy[n]));
                    }
                }
                m / self.u_ref
            } / dt;
            let cap = s
                .caps
                .iter()
                .zip(&p.caps)
                .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]) / self.u_ref)
                .fold(0.0, f64::max)
                / dt;
            self.rates.push((p.t, s.t, fluid, cap));
        }
        self.prev = Some(s);
        self.judge(t)
    }

    fn take(&self, t: f64, f: &Fields, caps: &[CapsuleDiagnostics]) -> Sample {
        let energy =
            f.ux.iter()
                .zip(&f.uy)
                .map(|(a, b)| a * a + b * b)
                .sum::<f64>();
        Sample {
            t,
            // Pointwise residuals are used only without capsules.
            ux: if self.with_capsules {
                Vec::new()
            } else {
                f.ux.clone()
            },
            uy: if self.with_capsules {
                Vec::new()
            } else {
                f.uy.clone()
            },
            energy,
            caps: caps.iter().map(|c| c.velocity).collect(),
        }
    }

    /// Steady when the sample intervals cover the whole window and all are below tol.
    fn judge(&self, t: f64) -> Option<SteadyReport> {
        let from = t - self.window;
        if self.rates.first()?.0 > from + 1e-9 {
            return None;
        }
        let inside = self.rates.iter().filter(|r| r.1 > from + 1e-12);
        let (fluid, cap) = inside.fold((0.0f64, 0.0f64), |(f, c), r| (f.max(r.2), c.max(r.3)));
        (fluid < self.tol && cap < self.tol).then_some(SteadyReport {
            t_star: t,
            window: self.window,
            tol: self.tol,
            fluid_rate: fluid,
            fluid_measure: if self.with_capsules {
                "the fluid's kinetic energy (relative)"
            } else {
                "the fluid velocity (max |du|/u_max)"
            },
            capsule_rate: cap,
        })
    }
}
