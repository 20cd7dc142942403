//! The stability map of a capsule scene: for each coupling, the largest membrane
//! stiffnesses in lattice units that a run holds for a fixed number of steps, so that
//! a user choosing l, tau and Ca knows beforehand whether a run will hold.
//!
//! The explicit couplings are limited by the membrane's stiffness in lattice units:
//! k_s = rho nu u_max / Ca (which grows as nu^2 at fixed Re and Ca, and falls as 1/l
//! at fixed tau) and k_b = E_b k_s R^2 (which grows as l). One search scales the whole
//! membrane (k_s, with k_b following at the scene's E_b), the other k_b alone at the
//! scene's k_s, each by geometric bisection upwards from the scene's value (or
//! downwards when the scene itself fails; a much softer membrane fails for another
//! reason, its area giving way to the start-up pressure): a trial is
//! stable when no membrane invariant fails and the fluid stays finite within
//! `steps` steps from the scene's initial state.

use crate::backend::{self, BackendKind, Precision};
use crate::membrane::Coupling;
use crate::scene::Resolved;
use serde::Serialize;
use std::fmt;

/// What to search.
#[derive(Debug, Clone)]
pub struct Options {
    /// Couplings to map.
    pub couplings: Vec<Coupling>,
    /// Steps a trial must hold.
    pub steps: u64,
    /// Bisection rounds per search (each halves the bracket's log-width).
    pub rounds: usize,
    /// Backend and precision of the trials.
    pub kind: BackendKind,
    /// Precision.
    pub precision: Precision,
    /// CPU threads.
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            couplings: vec![Coupling::Dynamic, Coupling::Peskin],
            steps: 2000,
            rounds: 8,
            kind: BackendKind::Cpu,
            precision: Precision::F32,
            threads: 1,
        }
    }
}

/// The limits of one coupling.
#[derive(Debug, Clone, Serialize)]
pub struct Limits {
    /// The coupling.
    pub coupling: Coupling,
    /// Whether the scene's own k_s and k_b hold.
    pub scene_stable: bool,
    /// Largest stable k_s with k_b following at the scene's E_b (the lower end of the
    /// final bracket; None when even the smallest tried fails).
    pub k_s_max: Option<f64>,
    /// Largest stable k_b at the scene's k_s.
    pub k_b_max: Option<f64>,
    /// The smallest Ca that holds at this l and tau and the scene's E_b:
    /// rho nu u_max / k_s_max.
    pub ca_min: Option<f64>,
    /// The invariant that failed first above the k_s limit.
    pub k_s_failure: Option<String>,
    /// The invariant that failed first above the k_b limit.
    pub k_b_failure: Option<String>,
}

/// The map of a scene.
#[derive(Debug, Clone, Serialize)]
pub struct Map {
    /// Scene name.
    pub scene: String,
    /// Domain height and channel width (nodes), tau.
    pub l: usize,
    /// Channel width d.
    pub d: f64,
    /// Relaxation time.
    pub tau: f64,
    /// The scene's k_s.
    pub k_s: f64,
    /// The scene's k_b (first capsule's radius).
    pub k_b: f64,
    /// Steps each trial ran.
    pub steps: u64,
    /// One entry per coupling.
    pub limits: Vec<Limits>,
}

/// Why the map could not be made.
#[derive(Debug, thiserror::Error)]
pub enum StabilityError {
    /// The scene has no capsules.
    #[error("the stability map needs a scene with capsules")]
    NoCapsules,
    /// The backend could not start.
    #[error(transparent)]
    Backend(#[from] backend::BackendError),
}

/// One trial: None if stable, else the failure.
fn trial(
    res: &Resolved,
    coupling: Coupling,
    k_s: f64,
    k_b: f64,
    o: &Options,
) -> Result<Option<String>, StabilityError> {
    let mut setup = res.capsules.clone().ok_or(StabilityError::NoCapsules)?;
    let r0 = setup.diameters[0] / 2.0;
    setup.coupling = coupling;
    setup.params.k_s = k_s;
    setup.params.e_b = k_b / (k_s * r0 * r0);
    let mut sys = setup.system();
    let (mut b, _) = backend::create(o.kind, o.precision, &res.domain, o.threads)?;
    for _ in 0..o.steps {
        if let Err(e) = sys.step(&mut *b) {
            return Ok(Some(e.to_string()));
        }
    }
    let f = b.fields();
    if f.ux.iter().chain(&f.uy).any(|v| !v.is_finite()) {
        return Ok(Some("the fluid velocity is not finite".into()));
    }
    Ok(None)
}

/// Largest stable x by geometric bisection, upwards from `base` to `base * 1e4` when
/// `base` holds, else downwards to `base / 100`: (largest stable, the failure at the
/// smallest unstable value tried).
fn search(
    base: f64,
    rounds: usize,
    mut stable_at: impl FnMut(f64) -> Result<Option<String>, StabilityError>,
) -> Result<(Option<f64>, Option<String>), StabilityError> {
    let (mut lo, mut hi, mut fail_hi) = match stable_at(base)? {
        None => (base, base * 1e4, None),
        Some(f) => (base * 1e-2, base, Some(f)),
    };
    if fail_hi.is_none() {
        fail_hi = stable_at(hi)?;
        if fail_hi.is_none() {
            return Ok((Some(hi), None));
        }
    } else if stable_at(lo)?.is_some() {
        return Ok((None, fail_hi));
    }
    for _ in 0..rounds {
        let mid = (lo * hi).sqrt();
        match stable_at(mid)? {
            None => lo = mid,
            Some(f) => {
                hi = mid;
                fail_hi = Some(f);
            }
        }
    }
    Ok((Some(lo), fail_hi))
}

/// Map the scene `res` (with capsules).
pub fn map(res: &Resolved, o: &Options) -> Result<Map, StabilityError> {
    let setup = res.capsules.as_ref().ok_or(StabilityError::NoCapsules)?;
    let r0 = setup.diameters[0] / 2.0;
    let (k_s, k_b) = (setup.params.k_s, setup.params.k_b(r0));
    let mut limits = Vec::new();
    for &c in &o.couplings {
        let scene_stable = trial(res, c, k_s, k_b, o)?.is_none();
        // k_s with k_b following at the scene's E_b (the whole membrane stiffer)
        let (k_s_max, k_s_failure) = search(k_s, o.rounds, |x| trial(res, c, x, k_b * x / k_s, o))?;
        let (k_b_max, k_b_failure) = if k_b > 0.0 {
            search(k_b, o.rounds, |x| trial(res, c, k_s, x, o))?
        } else {
            (None, None)
        };
        limits.push(Limits {
            coupling: c,
            scene_stable,
            k_s_max,
            k_b_max,
            ca_min: k_s_max.map(|k| res.units.ca(k)),
            k_s_failure,
            k_b_failure,
        });
    }
    Ok(Map {
        scene: res
            .scene
            .name
            .clone()
            .unwrap_or_else(|| res.source.display().to_string()),
        l: res.domain.ny,
        d: res.units.l_ref,
        tau: res.domain.tau,
        k_s,
        k_b,
        steps: o.steps,
        limits,
    })
}

impl fmt::Display for Map {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "stability map: {} at l = {} (d = {}), tau = {}, {} steps per trial",
            self.scene, self.l, self.d, self.tau, self.steps
        )?;
        writeln!(
            f,
            "scene: k_s = {:.3e}, k_b = {:.3e} (lattice units)",
            self.k_s, self.k_b
        )?;
        writeln!(
            f,
            "{:<9} {:>7} {:>11} {:>8} {:>11} {:>8} {:>9}  first failure above the k_s limit",
            "coupling", "scene", "k_s max", "x scene", "k_b max", "x scene", "Ca min"
        )?;
        let v = |x: Option<f64>| x.map_or("none".to_string(), |x| format!("{x:.3e}"));
        let r = |x: Option<f64>, b: f64| x.map_or("-".to_string(), |x| format!("{:.3}", x / b));
        for l in &self.limits {
            writeln!(
                f,
                "{:<9} {:>7} {:>11} {:>8} {:>11} {:>8} {:>9}  {}",
                serde_json::to_value(l.coupling)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default(),
                if l.scene_stable { "holds" } else { "FAILS" },
                v(l.k_s_max),
                r(l.k_s_max, self.k_s),
                v(l.k_b_max),
                r(l.k_b_max, self.k_b),
                v(l.ca_min),
                l.k_s_failure.as_deref().unwrap_or("-")
            )?;
        }
        Ok(())
    }
}
