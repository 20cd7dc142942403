//! one_capsule_vortices: vortices of the relative field u - u_NoC found as
//! Okubo-Weiss cores (Q = s_n^2 + s_s^2 - w^2 below -0.2 sigma_Q, the usual threshold
//! of Isern-Fontanet et al. 2003, sigma_Q over the fluid outside the capsules) at a
//! stated place next to the capsule, each core's strength its vorticity extremum. A
//! velocity deficit alone (a shear layer) has Q >= 0 and is no core.

use super::{at, n, trace, Trace, T_ADJ, X};
use crate::study::data::{RunData, Study};
use crate::study::findings::Check;
use crate::study::relative::{self, baseline_frame, centre_radius, BaselineSource};

/// Half-width (nodes) of the immersed boundary's 4-point kernel: the field within this
/// of the membrane is the coupling's, not the flow's.
const IB_HALF: f64 = 2.0;

/// Okubo-Weiss threshold in units of sigma_Q.
const OW_K: f64 = 0.2;

/// "No marked influence": the largest relative speed below a tenth of the earlier
/// snapshots', under one level of a ten-level contour map (the paper's Fig. 3b).
const NO_MARK: f64 = 0.1;

/// A relative velocity field on the lattice (nodes, row-major, y up).
#[derive(Debug, Clone, Copy)]
pub struct RelField<'a> {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// u_x - u_x,NoC.
    pub du: &'a [f64],
    /// u_y - u_y,NoC.
    pub dv: &'a [f64],
    /// Solid nodes.
    pub solid: &'a [bool],
}

/// Where to look for a core: a box (nodes), less the discs of radius + IB_HALF
/// around the capsules.
#[derive(Debug, Clone)]
pub struct CoreRegion {
    /// x range.
    pub x: (f64, f64),
    /// y range.
    pub y: (f64, f64),
    /// Capsules (centre, radius), in nodes.
    pub caps: Vec<([f64; 2], f64)>,
}

/// A vortex core: its strongest node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VortexCore {
    /// Node (x, y).
    pub at: [f64; 2],
    /// Vorticity there (lattice units).
    pub omega: f64,
    /// Q there.
    pub q: f64,
}

/// Vorticity and Okubo-Weiss Q by central differences on nodes whose four
/// neighbours are fluid; sigma_Q over those nodes outside `caps`.
struct Ow {
    w: Vec<f64>,
    q: Vec<f64>,
    ok: Vec<bool>,
    sigma_q: f64,
}

fn outside(caps: &[([f64; 2], f64)], x: f64, y: f64) -> bool {
    caps.iter()
        .all(|(c, r)| (x - c[0]).hypot(y - c[1]) > r + IB_HALF)
}

fn okubo_weiss(f: &RelField, caps: &[([f64; 2], f64)]) -> Ow {
    let (nx, ny) = (f.nx, f.ny);
    let mut w = vec![0.0; nx * ny];
    let mut q = vec![0.0; nx * ny];
    let mut ok = vec![false; nx * ny];
    let (mut s2, mut cnt) = (0.0, 0.0);
    for y in 1..ny.saturating_sub(1) {
        for x in 1..nx.saturating_sub(1) {
            let i = y * nx + x;
            if [i, i - 1, i + 1, i - nx, i + nx]
                .iter()
                .any(|j| f.solid[*j])
            {
                continue;
            }
            let ux = 0.5 * (f.du[i + 1] - f.du[i - 1]);
            let uy = 0.5 * (f.du[i + nx] - f.du[i - nx]);
            let vx = 0.5 * (f.dv[i + 1] - f.dv[i - 1]);
            let vy = 0.5 * (f.dv[i + nx] - f.dv[i - nx]);
            w[i] = vx - uy;
            q[i] = (ux - vy).powi(2) + (vx + uy).powi(2) - w[i].powi(2);
            ok[i] = true;
            if outside(caps, x as f64, y as f64) {
                s2 += q[i] * q[i];
                cnt += 1.0;
            }
        }
    }
    let sigma_q = if cnt > 0.0 { (s2 / cnt).sqrt() } else { 0.0 };
    Ow { w, q, ok, sigma_q }
}

/// Fewest nodes a region must hold for a core to be looked for: a 3 x 3 block, the
/// least on which an extremum of a central-difference field is resolved.
const MIN_NODES: usize = 9;

impl Ow {
    /// Nodes of the region where Q is defined, clear of the membranes.
    fn nodes(&self, f: &RelField, r: &CoreRegion) -> usize {
        let mut k = 0;
        self.scan(f, r, |_, _, _| k += 1);
        k
    }

    fn scan(&self, f: &RelField, r: &CoreRegion, mut visit: impl FnMut(usize, usize, usize)) {
        let y0 = r.y.0.max(0.0).ceil() as usize;
        let y1 = (r.y.1.min(f.ny as f64 - 1.0)).floor().max(0.0) as usize;
        let x0 = r.x.0.max(0.0).ceil() as usize;
        let x1 = (r.x.1.min(f.nx as f64 - 1.0)).floor().max(0.0) as usize;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let i = y * f.nx + x;
                if self.ok[i] && outside(&r.caps, x as f64, y as f64) {
                    visit(x, y, i);
                }
            }
        }
    }

    fn core(&self, f: &RelField, r: &CoreRegion) -> Option<VortexCore> {
        let mut best: Option<VortexCore> = None;
        self.scan(f, r, |x, y, i| {
            if self.sigma_q == 0.0 || self.q[i] >= -OW_K * self.sigma_q {
                return;
            }
            if best.is_none_or(|b| self.w[i].abs() > b.omega.abs()) {
                best = Some(VortexCore {
                    at: [x as f64, y as f64],
                    omega: self.w[i],
                    q: self.q[i],
                });
            }
        });
        best
    }
}

/// The strongest Okubo-Weiss core of `f` in `region` (None: no node there has
/// Q < -0.2 sigma_Q).
pub fn vortex_core(f: &RelField, region: &CoreRegion) -> Option<VortexCore> {
    okubo_weiss(f, &region.caps).core(f, region)
}

/// Cores above and below the capsule centred at c (radius rad, nodes): beside it
/// (within its own length, between its edge and the walls) when `beside`, else on
/// its trailing side (from one diameter behind its rear to the rear, within d of its
/// axis). Err when a region holds fewer than [`MIN_NODES`] nodes clear of the
/// membranes (the lattice does not resolve the gap).
pub fn pair(
    f: &RelField,
    caps: &[([f64; 2], f64)],
    k: usize,
    d: f64,
    beside: bool,
) -> Result<(Option<VortexCore>, Option<VortexCore>), String> {
    let (c, rad) = caps[k];
    let ow = okubo_weiss(f, caps);
    let (xr, up, lo) = if beside {
        (
            (c[0] - rad, c[0] + rad),
            (c[1] + rad, f.ny as f64),
            (0.0, c[1] - rad),
        )
    } else {
        (
            (c[0] - 3.0 * rad, c[0] - rad),
            (c[1] + 1.0, c[1] + d),
            (c[1] - d, c[1] - 1.0),
        )
    };
    let reg = |y: (f64, f64)| CoreRegion {
        x: xr,
        y,
        caps: caps.to_vec(),
    };
    let (up, lo) = (reg(up), reg(lo));
    for r in [&up, &lo] {
        let k = ow.nodes(f, r);
        if k < MIN_NODES {
            return Err(format!(
                "{k} nodes clear of the membrane in x = {:.0}-{:.0}, y = {:.0}-{:.0} (nodes); {MIN_NODES} needed to resolve a core",
                r.x.0, r.x.1, r.y.0, r.y.1
            ));
        }
    }
    Ok((ow.core(f, &up), ow.core(f, &lo)))
}

/// A counter-rotating pair: both cores found, with opposite vorticity.
pub fn is_pair(p: &(Option<VortexCore>, Option<VortexCore>)) -> bool {
    matches!(p, (Some(a), Some(b)) if a.omega * b.omega < 0.0)
}

/// Largest |du| over the fluid outside the capsules.
fn max_du(f: &RelField, caps: &[([f64; 2], f64)]) -> f64 {
    (0..f.nx * f.ny)
        .filter(|i| !f.solid[*i] && outside(caps, (i % f.nx) as f64, (i / f.nx) as f64))
        .map(|i| f.du[i].abs())
        .fold(0.0, f64::max)
}

/// One frame's measurements.
struct Snap {
    t: f64,
    pair: (Option<VortexCore>, Option<VortexCore>),
    max_du: f64,
}

/// The frame of `run` with a baseline frame, nearest `target` among those whose
/// t* satisfies `phase`.
fn pick(
    run: &RunData,
    base: &RunData,
    target: f64,
    phase: impl Fn(f64) -> bool,
) -> Option<(usize, BaselineSource)> {
    run.frames
        .iter()
        .enumerate()
        .filter(|(_, (t, _))| phase(*t))
        .filter_map(|(k, (t, _))| baseline_frame(base, *t).map(|s| (k, s, (t - target).abs())))
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(k, s, _)| (k, s))
}

fn snap(
    run: &RunData,
    base: &RunData,
    pick: (usize, BaselineSource),
    d: f64,
    beside: bool,
) -> Result<Snap, String> {
    let rf = relative::relative_frame(run, pick.0, base, pick.1).map_err(|e| e.to_string())?;
    let caps: Vec<([f64; 2], f64)> = rf.outlines.iter().map(|o| centre_radius(o)).collect();
    if caps.is_empty() {
        return Err(format!(
            "{}: no capsule outline at t* = {:.2}",
            run.plan.name, rf.t
        ));
    }
    let f = RelField {
        nx: rf.fields.nx,
        ny: rf.fields.ny,
        du: &rf.du,
        dv: &rf.dv,
        solid: &rf.solid,
    };
    let p = pair(&f, &caps, 0, d, beside)
        .map_err(|e| format!("{} at t* = {:.2}: {e}", run.plan.name, rf.t))?;
    Ok(Snap {
        t: rf.t,
        pair: p,
        max_du: max_du(&f, &caps),
    })
}

fn describe(p: &(Option<VortexCore>, Option<VortexCore>), scale: f64) -> String {
    let one = |c: &Option<VortexCore>| match c {
        Some(c) => format!(
            "w d/u_max = {:+.3} at ({:.0}, {:.0})",
            c.omega * scale,
            c.at[0],
            c.at[1]
        ),
        None => "no core".into(),
    };
    format!("above: {}; below: {}", one(&p.0), one(&p.1))
}

pub fn vortices(study: &Study) -> Vec<Check> {
    let c5 = "channel phase (nearest t* = 5): an Okubo-Weiss vortex pair of opposite sign in the relative field between the capsule and the walls, within the capsule's length";
    let c10 = "ejected (rear 0.5 d past L_c, nearest t* = 10): a counter-rotating Okubo-Weiss pair within one diameter behind the capsule's rear and d of its axis, its upper core turning opposite to the channel's";
    let c20 = "settled (centre past L_c + l/2, nearest t* = 20): largest |u_x - u_x,NoC| outside the capsule below a tenth of the channel and ejected snapshots'";
    let all_none = |r: String| {
        vec![
            Check::unmeasurable(c5, r.clone()),
            Check::unmeasurable(c10, r.clone()),
            Check::unmeasurable(c20, r),
        ]
    };
    let tr: Trace = match trace(study, 5.0, 0.5, 1, 0) {
        Ok(t) => t,
        Err(e) => return all_none(e),
    };
    let run = tr.run;
    let Some(base) = study.baseline_of(run) else {
        return all_none(format!(
            "{}: its baseline is not in the study",
            run.plan.name
        ));
    };
    let Some((d, umax)) = run.summary.as_ref().map(|s| (s.d, s.u_ref)) else {
        return all_none(format!("{}: no summary (d, u_max)", run.plan.name));
    };
    let scale = d / umax;
    let x = |t: f64| at(tr.s, t, X).unwrap_or(f64::NAN);
    let (ch_end, ej, st) = (tr.channel_end(), tr.ejected(), tr.settled());
    let get = |target: f64, phase: &dyn Fn(f64) -> bool, beside: bool, what: &str| {
        let p = pick(run, base, target, phase).ok_or_else(|| {
            format!("{}: no frame with a baseline frame {what} (run ends at t* = {:.2}, centre at {:.2} d)", run.plan.name, run.t_end(), tr.x_end())
        })?;
        snap(run, base, p, d, beside)
    };
    let s5 = match ch_end {
        Some(te) => get(
            5.0,
            &|t| t >= T_ADJ && t <= te,
            true,
            "in the channel phase",
        ),
        None => Err(format!("{}: never leaves the channel", run.plan.name)),
    };
    let s10 = match ej {
        Some(te) => get(10.0, &|t| t >= te, false, "after the ejection"),
        None => Err(format!(
            "{}: not ejected (ends at x_cm = {:.2} d)",
            run.plan.name,
            tr.x_end()
        )),
    };
    let s20 = match st {
        Some(ts) => get(20.0, &|t| t >= ts, true, "once settled"),
        None => Err(format!(
            "{}: centre never at L_c + l/2 (ends at x_cm = {:.2} d)",
            run.plan.name,
            tr.x_end()
        )),
    };
    let mut out = Vec::new();
    out.push(match &s5 {
        Ok(s) => Check::made(
            c5,
            format!(
                "t* = {:.2} (x_cm = {:.2} d): {}",
                s.t,
                x(s.t),
                describe(&s.pair, scale)
            ),
            core_nums(&s.pair, scale),
            is_pair(&s.pair),
        ),
        Err(e) => Check::unmeasurable(c5, e.clone()),
    });
    out.push(match (&s10, &s5) {
        (Ok(s), Ok(s5)) => {
            let counter = match (s.pair.0, s5.pair.0) {
                (Some(a), Some(b)) => a.omega * b.omega < 0.0,
                _ => false,
            };
            Check::made(
                c10,
                format!(
                    "t* = {:.2} (x_cm = {:.2} d): {}; upper core {} the channel's",
                    s.t,
                    x(s.t),
                    describe(&s.pair, scale),
                    if counter {
                        "opposite to"
                    } else {
                        "not opposite to"
                    }
                ),
                core_nums(&s.pair, scale),
                is_pair(&s.pair) && counter,
            )
        }
        (Err(e), _) | (_, Err(e)) => Check::unmeasurable(c10, e.clone()),
    });
    out.push(match (&s20, &s5, &s10) {
        (Ok(s), Ok(a), Ok(b)) => {
            let r = s.max_du / a.max_du.max(b.max_du).max(1e-300);
            Check::made(
                c20,
                format!("largest |du|/u_max outside the capsule: {:.3e} at t* = {:.2} against {:.3e} (t* = {:.2}) and {:.3e} (t* = {:.2}): ratio {r:.3} (limit {NO_MARK})", s.max_du / umax, s.t, a.max_du / umax, a.t, b.max_du / umax, b.t),
                vec![n("max_late", s.max_du / umax), n("max_channel", a.max_du / umax), n("max_ejected", b.max_du / umax), n("ratio", r)],
                r < NO_MARK,
            )
        }
        (Err(e), _, _) | (_, Err(e), _) | (_, _, Err(e)) => Check::unmeasurable(c20, e.clone()),
    });
    out
}

fn core_nums(p: &(Option<VortexCore>, Option<VortexCore>), scale: f64) -> Vec<(String, f64)> {
    let mut v = Vec::new();
    for (name, c) in [("upper", &p.0), ("lower", &p.1)] {
        if let Some(c) = c {
            v.push(n(&format!("{name}_omega"), c.omega * scale));
            v.push(n(&format!("{name}_x"), c.at[0]));
            v.push(n(&format!("{name}_y"), c.at[1]));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    const NX: usize = 140;
    const NY: usize = 41;

    /// A channel (walls at y = 0 and NY - 1) with the velocity `f(x, y)`.
    fn field(f: impl Fn(f64, f64) -> (f64, f64)) -> (Vec<f64>, Vec<f64>, Vec<bool>) {
        let mut du = vec![0.0; NX * NY];
        let mut dv = vec![0.0; NX * NY];
        let mut solid = vec![false; NX * NY];
        for y in 0..NY {
            for x in 0..NX {
                let i = y * NX + x;
                if y == 0 || y == NY - 1 {
                    solid[i] = true;
                    continue;
                }
                (du[i], dv[i]) = f(x as f64, y as f64);
            }
        }
        (du, dv, solid)
    }

    /// Lamb-Oseen vortex of circulation g and core radius 3 at (xv, yv).
    fn vortex(x: f64, y: f64, xv: f64, yv: f64, g: f64) -> (f64, f64) {
        let (dx, dy) = (x - xv, y - yv);
        let r2 = (dx * dx + dy * dy).max(1e-12);
        let ut = g / (2.0 * std::f64::consts::PI * r2) * (1.0 - (-r2 / 9.0).exp());
        (-ut * dy, ut * dx)
    }

    fn rel<'a>(f: &'a (Vec<f64>, Vec<f64>, Vec<bool>)) -> RelField<'a> {
        RelField {
            nx: NX,
            ny: NY,
            du: &f.0,
            dv: &f.1,
            solid: &f.2,
        }
    }

    #[test]
    fn a_vortex_pair_beside_the_capsule_is_found_and_a_deficit_is_not() {
        let caps = vec![([60.0, 20.0], 5.0)];
        let f = field(|x, y| {
            let a = vortex(x, y, 60.0, 31.0, 1.0);
            let b = vortex(x, y, 60.0, 9.0, -1.0);
            (a.0 + b.0, a.1 + b.1)
        });
        let p = pair(&rel(&f), &caps, 0, 20.0, true).unwrap();
        assert!(is_pair(&p), "{p:?}");
        let up = p.0.unwrap();
        assert!(up.omega > 0.0 && (up.at[1] - 31.0).abs() <= 1.0, "{up:?}");
        // the velocity deficit of a capsule (no rotation of its own): Q >= 0, no core
        let f = field(|x, y| {
            (
                -0.1 * (-((x - 60.0).powi(2) + (y - 20.0).powi(2)) / 64.0).exp(),
                0.0,
            )
        });
        let p = pair(&rel(&f), &caps, 0, 20.0, true).unwrap();
        assert!(!is_pair(&p), "{p:?}");
        assert_eq!(p, (None, None));
    }

    #[test]
    fn a_trailing_pair_is_looked_for_behind_the_capsule_only() {
        let caps = vec![([80.0, 20.0], 5.0)];
        let behind = field(|x, y| {
            let a = vortex(x, y, 68.0, 26.0, -1.0);
            let b = vortex(x, y, 68.0, 14.0, 1.0);
            (a.0 + b.0, a.1 + b.1)
        });
        let p = pair(&rel(&behind), &caps, 0, 20.0, false).unwrap();
        assert!(is_pair(&p), "{p:?}");
        assert!(p.0.unwrap().omega < 0.0);
        // the same pair ahead of the capsule is not at its trailing side
        let ahead = field(|x, y| {
            let a = vortex(x, y, 92.0, 26.0, -1.0);
            let b = vortex(x, y, 92.0, 14.0, 1.0);
            (a.0 + b.0, a.1 + b.1)
        });
        let p = pair(&rel(&ahead), &caps, 0, 20.0, false).unwrap();
        assert!(!is_pair(&p), "{p:?}");
    }

    #[test]
    fn a_gap_the_lattice_does_not_resolve_is_not_measurable() {
        // d = 8 nodes, r/d = 0.5: radius 2, walls 4 nodes from the centre, so no node
        // between the capsule and a wall is clear of the IB kernel
        let ny = 9;
        let solid: Vec<bool> = (0..NX * ny)
            .map(|i| i / NX == 0 || i / NX == ny - 1)
            .collect();
        let du: Vec<f64> = (0..NX * ny).map(|i| 1e-3 * (i % 7) as f64).collect();
        let dv = vec![0.0; NX * ny];
        let f = RelField {
            nx: NX,
            ny,
            du: &du,
            dv: &dv,
            solid: &solid,
        };
        assert!(pair(&f, &[([60.0, 4.0], 2.0)], 0, 8.0, true).is_err());
        // at d = 40 the same capsule size leaves room
        let g = field(|x, y| vortex(x, y, 60.0, 35.0, 1.0));
        assert!(pair(&rel(&g), &[([60.0, 20.0], 10.0)], 0, 40.0, true).is_ok());
    }

    #[test]
    fn vortex_checks_not_measurable_without_frames() {
        let s = crate::study::checks::testutil::study(Vec::new());
        let c = vortices(&s);
        assert_eq!(c.len(), 3);
        assert!(c.iter().all(|c| c.pass.is_none() && !c.reason.is_empty()));
    }
}
