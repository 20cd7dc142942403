//! One-capsule findings: ld1_constant, xcm_lag, ucm_traces, secondary_peak, stretch.

use super::{
    at, fit, grid, line, max_of, mean, min_of, n, single_capsules, smooth, trace, Fit, Sample,
    Trace, MIN_SPAN, NOISE_K, RDS, S, T_ADJ, U, VISCOUS_T,
};
use crate::study::data::Study;
use crate::study::findings::Check;

/// "Constant" for a run that is steady by the solver's own rule: a change below the
/// steady-state tolerance a run stops at (scene key run.steady_tol, default 5e-3 per
/// t*, relative to u_max for speeds and to the level itself for the stretch).
const STEADY_TOL: f64 = 5e-3;

/// No trend: the line's change over the window is within NOISE_K sigma of its own
/// scatter or within the steady tolerance (scale: 1 for u/u_max, |level| for the
/// stretch).
fn flat(f: &Fit, scale: f64) -> bool {
    f.drift() <= (NOISE_K * f.sigma).max(STEADY_TOL * f.span * scale)
}

pub fn ld1_constant(study: &Study) -> Vec<Check> {
    let claim = "l/d = 1, one capsule: after the start-up u_cm,x and the stretch show no trend above their noise (or the steady tolerance); the r/d = 0.75 capsule stretches most, by more than the noise";
    let mut nums = Vec::new();
    let mut text = Vec::new();
    let mut all_flat = true;
    let mut st = Vec::new();
    for rd in RDS {
        let tr = match trace(study, 1.0, rd, 1, 0) {
            Ok(t) => t,
            Err(e) => return vec![Check::unmeasurable(claim, e)],
        };
        let (t0, t1) = (T_ADJ, tr.t_end());
        if t1 - t0 < MIN_SPAN {
            return vec![Check::unmeasurable(
                claim,
                format!(
                    "{} ends at t* = {t1:.2}; {:.2} needed ({MIN_SPAN} t* after the start-up)",
                    tr.name(),
                    T_ADJ + MIN_SPAN
                ),
            )];
        }
        let (Some(fu), Some(fs)) = (fit(tr.s, t0, t1, U), fit(tr.s, t0, t1, S)) else {
            return vec![Check::unmeasurable(
                claim,
                format!("{}: fewer than 3 samples", tr.name()),
            )];
        };
        let ok = flat(&fu, 1.0) && flat(&fs, fs.mean.abs());
        all_flat &= ok;
        text.push(format!(
            "r/d = {rd} (t* {t0:.2}-{t1:.2}): u {:.4} drift {:.2e} (noise {:.2e}), stretch {:.3e} drift {:.2e} (noise {:.2e}){}",
            fu.mean, fu.drift(), fu.sigma, fs.mean, fs.drift(), fs.sigma,
            if ok { "" } else { " TREND" }
        ));
        nums.extend([
            n(&format!("rd{rd}_u"), fu.mean),
            n(&format!("rd{rd}_u_drift"), fu.drift()),
            n(&format!("rd{rd}_u_noise"), fu.sigma),
            n(&format!("rd{rd}_stretch"), fs.mean),
            n(&format!("rd{rd}_stretch_drift"), fs.drift()),
            n(&format!("rd{rd}_stretch_noise"), fs.sigma),
        ]);
        st.push(fs);
    }
    let margin = st[2].mean.abs() - st[0].mean.abs().max(st[1].mean.abs());
    let noise = NOISE_K * st.iter().map(|f| f.sigma).fold(0.0, f64::max);
    nums.push(n("stretch_075_margin", margin));
    text.push(format!(
        "|stretch| of r/d = 0.75 exceeds the others by {margin:.3e} (resolved above {noise:.2e})"
    ));
    vec![Check::made(
        claim,
        text.join("; "),
        nums,
        all_flat && margin > noise,
    )]
}

/// Delay t_b(x) - t_a(x) (capsule b reaching x after capsule a).
fn delay(a: &Trace, b: &Trace, x: f64) -> Option<f64> {
    Some(b.t_at_x(x)? - a.t_at_x(x)?)
}

/// The delay of `b` behind `a` fitted over the channel positions [x0, x1]: (slope per
/// d, noise). Passive tracers on one streamline of a steady flow keep a constant delay,
/// so any slope is the capsules' own speed difference.
fn channel_delay(a: &Trace, b: &Trace, x0: f64, x1: f64) -> Option<(f64, f64)> {
    let pts: Option<Vec<(f64, f64)>> = grid(x0, x1, 40)
        .map(|x| Some((x, delay(a, b, x)?)))
        .collect();
    let (_, slope, sigma) = line(&pts?)?;
    Some((slope, sigma))
}

pub fn xcm_lag(study: &Study) -> Vec<Check> {
    [2.5, 5.0].iter().map(|ld| xcm_lag_at(study, *ld)).collect()
}

fn xcm_lag_at(study: &Study, ld: f64) -> Check {
    let claim = format!("l/d = {ld}: x_cm of r/d = 0.25 and 0.5 lie closer than r/d = 0.75's; the r/d = 0.75 capsule's delay at equal x jumps across the step beyond its channel drift, more than for r/d = 0.5 behind 0.25, and more than it grows over the next equal length");
    let tr = match single_capsules(study, ld) {
        Ok(t) => t,
        Err(e) => return Check::unmeasurable(claim, e),
    };
    let big = &tr[2];
    let (Some(lc), Some(xb0)) = (big.lc, big.x_ejected()) else {
        return Check::unmeasurable(claim, "no step in this geometry");
    };
    // the ejection region of the r/d = 0.75 capsule, and an equal length after it
    let xa = lc - super::STEP_MARGIN - 0.5 * big.rd;
    let xb = xb0;
    let xc = xb + (xb - xa);
    let x0 = tr
        .iter()
        .filter_map(|t| at(t.s, T_ADJ, super::X))
        .fold(f64::NEG_INFINITY, f64::max);
    let x_last = tr.iter().map(|t| t.x_end()).fold(f64::INFINITY, f64::min);
    if x_last < xc {
        return Check::unmeasurable(
            claim,
            format!("{} ends at x_cm = {x_last:.2} d; {xc:.2} d needed (ejection region {xa:.2}-{xb:.2} d and as long again)", big.name()),
        );
    }
    if xa - x0 < 0.5 {
        return Check::unmeasurable(
            claim,
            format!("channel phase at equal x ({x0:.2}-{xa:.2} d) shorter than 0.5 d"),
        );
    }
    let pair = |a: &Trace, b: &Trace| -> Option<(f64, f64, f64)> {
        let (slope, sigma) = channel_delay(a, b, x0, xa)?;
        let jump = delay(a, b, xb)? - delay(a, b, xa)? - slope * (xb - xa);
        let after = delay(a, b, xc)? - delay(a, b, xb)?;
        Some((jump, after, sigma))
    };
    let (Some((j75, after75, sig75)), Some((j50, _, _))) =
        (pair(&tr[1], &tr[2]), pair(&tr[0], &tr[1]))
    else {
        return Check::unmeasurable(claim, "a capsule does not pass the positions compared");
    };
    let t_end = tr.iter().map(|t| t.t_end()).fold(f64::INFINITY, f64::min);
    let x = |k: usize| at(tr[k].s, t_end, super::X).unwrap_or(f64::NAN);
    let small = (x(0) - x(1)).abs();
    let lag = x(1) - x(2);
    let inj = big.inj().unwrap_or(f64::NAN);
    let pass = small < lag && j75 > NOISE_K * sig75 && j75 > j50 && j75 > after75;
    Check::made(
        claim,
        format!(
            "at t* = {t_end:.2}: |x(0.25) - x(0.5)| = {small:.3} d, x(0.5) - x(0.75) = {lag:.3} d; delay of r/d = 0.75 behind 0.5 at equal x: jump across x = {xa:.2}-{xb:.2} d beyond the channel drift {j75:.3} t* (noise {sig75:.2e}), for 0.5 behind 0.25 {j50:.3} t*, growth over {xb:.2}-{xc:.2} d {after75:.3} t*; r/d = 0.75 injected at t* = {inj:.2}"
        ),
        vec![
            n("gap_025_050", small),
            n("lag_075", lag),
            n("jump_075", j75),
            n("jump_075_noise", sig75),
            n("jump_050", j50),
            n("after_075", after75),
            n("injection_t", inj),
        ],
        pass,
    )
}

/// Mean of f over the samples with the centre within 0.25 d of x (None if the run
/// does not pass x + 0.25).
fn level_at(s: &[Sample], x: f64, f: super::Get) -> Option<f64> {
    if s.last()?.x < x + 0.25 {
        return None;
    }
    let v: Vec<f64> = s
        .iter()
        .filter(|p| (p.x - x).abs() <= 0.25)
        .map(f)
        .collect();
    (!v.is_empty()).then(|| mean(&v))
}

/// (channel level, its noise, reservoir level, fall distance in d) of one capsule.
fn levels(t: &Trace) -> Result<(f64, f64, f64, f64), String> {
    let fc = t
        .channel_fit(U)
        .ok_or_else(|| format!("{}: no channel phase of {MIN_SPAN} t*", t.name()))?;
    let xs = t.x_settled().ok_or("no step")?;
    let res = level_at(t.s, xs, U).ok_or_else(|| {
        format!(
            "{} ends at x_cm = {:.2} d, before {:.2} d (L_c + l/2, where the reservoir flow has settled)",
            t.name(),
            t.x_end(),
            xs + 0.25
        )
    })?;
    let (hi, lo) = (res + 0.9 * (fc.mean - res), res + 0.1 * (fc.mean - res));
    let sgn = (fc.mean - res).signum();
    let t0 = t.channel().map_or(T_ADJ, |w| w.0);
    let after: Vec<&Sample> = t.s.iter().filter(|p| p.t >= t0).collect();
    let k90 = after.iter().position(|p| (p.u - hi) * sgn <= 0.0);
    let k10 = k90.and_then(|k| {
        after[k..]
            .iter()
            .position(|p| (p.u - lo) * sgn <= 0.0)
            .map(|j| j + k)
    });
    let fall = match (k90, k10) {
        (Some(a), Some(b)) => after[b].x - after[a].x,
        _ => f64::NAN,
    };
    Ok((fc.mean, fc.sigma, res, fall))
}

pub fn ucm_traces(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let mut res_by_ld: Vec<(f64, Vec<f64>)> = Vec::new();
    for ld in [2.5, 5.0] {
        let claim = format!("l/d = {ld}: u_cm,x in the channel ordered by r/d (steps above the noise); falling 90 % -> 10 % of the way to the settled reservoir level (at L_c + l/2) within l/2 of travel; the r/d spread of that level, relative to it, smaller than in the channel");
        let got: Result<Vec<_>, String> =
            single_capsules(study, ld).and_then(|tr| tr.iter().map(levels).collect());
        let v = match got {
            Ok(v) => v,
            Err(e) => {
                checks.push(Check::unmeasurable(claim, e));
                continue;
            }
        };
        let ch: Vec<f64> = v.iter().map(|l| l.0).collect();
        let sg: Vec<f64> = v.iter().map(|l| l.1).collect();
        let rs: Vec<f64> = v.iter().map(|l| l.2).collect();
        let fall: Vec<f64> = v.iter().map(|l| l.3).collect();
        let d1 = ch[0] - ch[1];
        let d2 = ch[1] - ch[2];
        let ordered = d1 * d2 > 0.0
            && d1.abs() > NOISE_K * (sg[0] + sg[1])
            && d2.abs() > NOISE_K * (sg[1] + sg[2]);
        let rel = |x: &[f64]| (max_of(x) - min_of(x)) / mean(x).abs().max(1e-300);
        let (rel_ch, rel_res) = (rel(&ch), rel(&rs));
        let rapid = fall.iter().all(|f| *f <= 0.5 * ld);
        checks.push(Check::made(
            claim,
            format!(
                "channel levels (r/d = 0.25, 0.5, 0.75) {:.4}, {:.4}, {:.4} (noise {:.1e}, {:.1e}, {:.1e}; {}); settled reservoir levels {:.4}, {:.4}, {:.4} (developed Poiseuille d/l = {:.3}); relative r/d spread {rel_res:.3} in the reservoir against {rel_ch:.3} in the channel; fall distances {:.2}, {:.2}, {:.2} d (limit l/2 = {:.2} d)",
                ch[0], ch[1], ch[2], sg[0], sg[1], sg[2],
                if ordered { "ordered" } else { "not ordered above the noise" },
                rs[0], rs[1], rs[2], 1.0 / ld, fall[0], fall[1], fall[2], 0.5 * ld
            ),
            vec![
                n("channel_025", ch[0]), n("channel_050", ch[1]), n("channel_075", ch[2]),
                n("reservoir_025", rs[0]), n("reservoir_050", rs[1]), n("reservoir_075", rs[2]),
                n("rel_spread_channel", rel_ch), n("rel_spread_reservoir", rel_res),
                n("fall_025", fall[0]), n("fall_050", fall[1]), n("fall_075", fall[2]),
            ],
            ordered && rapid && rel_res < rel_ch,
        ));
        res_by_ld.push((ld, rs));
    }
    let claim = "the settled reservoir level is set by l/d: it differs more between l/d = 2.5 and 5 than between r/d at either";
    if res_by_ld.len() == 2 {
        let by_ld = (mean(&res_by_ld[0].1) - mean(&res_by_ld[1].1)).abs();
        let by_rd = res_by_ld
            .iter()
            .map(|(_, r)| max_of(r) - min_of(r))
            .fold(0.0, f64::max);
        checks.push(Check::made(
            claim,
            format!("mean settled level differs by {by_ld:.4} between l/d = 2.5 and 5, by at most {by_rd:.4} between r/d"),
            vec![n("by_ld", by_ld), n("by_rd", by_rd)],
            by_ld > by_rd,
        ));
    } else {
        checks.push(Check::unmeasurable(
            claim,
            "the levels of both l/d are needed (see the checks above)",
        ));
    }
    checks
}

/// Peaks of a smoothed series within [t0, t1] by hysteresis: a maximum that rose more
/// than `limit` above the lowest value before it (since the window's start or the
/// previous peak) and then fell more than `limit` below itself: (t, height,
/// prominence). A maximum still pending at the window's end is not a peak.
fn peaks(sm: &[(f64, f64)], t0: f64, t1: f64, limit: f64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    let mut low = f64::INFINITY;
    let mut high: Option<(f64, f64)> = None;
    for &(t, v) in sm.iter().filter(|p| p.0 >= t0 && p.0 <= t1) {
        match high {
            None if v - low > limit => high = Some((t, v)),
            None => low = low.min(v),
            Some(h) if v > h.1 => high = Some((t, v)),
            Some(h) if h.1 - v > limit => {
                out.push((h.0, h.1, h.1 - low));
                low = v;
                high = None;
            }
            Some(_) => {}
        }
    }
    out
}

pub fn secondary_peak(study: &Study) -> Vec<Check> {
    let claim = "l/d = 5, r/d = 0.75: during the fall into the reservoir (front at the channel end until the centre is at L_c + l/2), a peak of u_cm,x: a rise above the preceding minimum and a fall after it, each by more than 3 noise sigmas";
    let tr = match trace(study, 5.0, 0.75, 1, 0) {
        Ok(t) => t,
        Err(e) => return vec![Check::unmeasurable(claim, e)],
    };
    let (Some(t0), Some(fc)) = (tr.channel_end(), tr.channel_fit(U)) else {
        return vec![Check::unmeasurable(
            claim,
            format!(
                "{}: no channel phase of {MIN_SPAN} t* (ends at t* = {:.2})",
                tr.name(),
                tr.t_end()
            ),
        )];
    };
    let settled = tr.settled();
    let t1 = settled.unwrap_or(tr.t_end());
    let sm = smooth(tr.s, U, VISCOUS_T);
    let limit = NOISE_K * fc.sigma;
    let found = peaks(&sm, t0, t1, limit);
    let inj = tr.inj().unwrap_or(f64::NAN);
    if found.is_empty() && settled.is_none() {
        return vec![Check::unmeasurable(
            claim,
            format!(
                "{} ends at t* = {:.2}, before its centre reaches L_c + l/2; no peak found so far",
                tr.name(),
                tr.t_end()
            ),
        )];
    }
    let list = found
        .iter()
        .map(|p| {
            format!(
                "t* = {:.2} (injection {:+.2}): {:.3} (prominence {:.2e})",
                p.0,
                p.0 - inj,
                p.1,
                p.2
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let mut nums = vec![
        n("window_t0", t0),
        n("window_t1", t1),
        n("noise", fc.sigma),
        n("injection_t", inj),
    ];
    for (k, p) in found.iter().enumerate() {
        nums.push(n(&format!("peak{}_t", k + 1), p.0));
        nums.push(n(&format!("peak{}_u", k + 1), p.1));
        nums.push(n(&format!("peak{}_prominence", k + 1), p.2));
    }
    vec![Check::made(
        claim,
        format!(
            "maxima of u_cm,x/u_max (moving average over +-{VISCOUS_T} t*) in t* = {t0:.2}-{t1:.2} rising and then falling by more than {limit:.2e} (3 x the channel noise): {} (the paper's: t* ~ 8, 0.5 after its injection at ~7.5)",
            if list.is_empty() { "none".into() } else { list }
        ),
        nums,
        !found.is_empty(),
    )]
}

/// One capsule's stretch through the ejection: channel fit, dip before the peak, peak,
/// settled level (all relative stretch).
struct Ejection {
    ch: Fit,
    dip: f64,
    t_dip: f64,
    peak: f64,
    t_peak: f64,
    settled: f64,
}

fn ejection(t: &Trace) -> Result<Ejection, String> {
    let ch = t
        .channel_fit(S)
        .ok_or_else(|| format!("{}: no channel phase of {MIN_SPAN} t*", t.name()))?;
    let xs = t.x_settled().ok_or("no step")?;
    let (Some(t0), Some(t1), Some(settled)) = (t.channel_end(), t.settled(), level_at(t.s, xs, S))
    else {
        return Err(format!(
            "{} ends at x_cm = {:.2} d, before {:.2} d (L_c + l/2)",
            t.name(),
            t.x_end(),
            xs + 0.25
        ));
    };
    let ej: Vec<&Sample> = t.s.iter().filter(|p| p.t >= t0 && p.t <= t1).collect();
    let kmax = (0..ej.len())
        .max_by(|a, b| ej[*a].stretch.total_cmp(&ej[*b].stretch))
        .ok_or("no samples in the ejection")?;
    let kmin = (0..=kmax)
        .min_by(|a, b| ej[*a].stretch.total_cmp(&ej[*b].stretch))
        .unwrap_or(0);
    Ok(Ejection {
        ch,
        dip: ej[kmin].stretch,
        t_dip: ej[kmin].t,
        peak: ej[kmax].stretch,
        t_peak: ej[kmax].t,
        settled,
    })
}

pub fn stretch(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let mut swings: Vec<(f64, f64, Option<f64>)> = Vec::new();
    let mut all_six = true;
    for ld in [2.5, 5.0] {
        let claim = format!("l/d = {ld}: stretch in the channel drifting less than its ejection dip; in the ejection a dip below and then a peak above the channel level, both beyond 3 noise sigmas; settled reservoir stretch smaller in size than the channel's");
        let got: Result<Vec<Ejection>, String> =
            single_capsules(study, ld).and_then(|tr| tr.iter().map(ejection).collect());
        let ej = match got {
            Ok(e) => e,
            Err(e) => {
                checks.push(Check::unmeasurable(claim, e));
                all_six = false;
                continue;
            }
        };
        let mut ok = true;
        let mut text = Vec::new();
        let mut nums = Vec::new();
        for (rd, e) in RDS.iter().zip(&ej) {
            let (m, sig) = (e.ch.mean, e.ch.sigma);
            let depth = m - e.dip;
            let rise = e.peak - m;
            let this = e.ch.drift() < depth
                && depth > NOISE_K * sig
                && rise > NOISE_K * sig
                && e.settled.abs() < m.abs();
            ok &= this;
            text.push(format!(
                "r/d = {rd}: channel {m:.3e} (drift {:.2e}, noise {sig:.2e}), dip {:.3e} at t* = {:.2}, peak {:.3e} at t* = {:.2}, settled {:.3e}{}",
                e.ch.drift(), e.dip, e.t_dip, e.peak, e.t_peak, e.settled,
                if this { "" } else { " (not that shape)" }
            ));
            nums.extend([
                n(&format!("rd{rd}_channel"), m),
                n(&format!("rd{rd}_noise"), sig),
                n(&format!("rd{rd}_dip"), e.dip),
                n(&format!("rd{rd}_peak"), e.peak),
                n(&format!("rd{rd}_settled"), e.settled),
            ]);
            let resolved = m.abs() > NOISE_K * sig;
            swings.push((ld, *rd, resolved.then(|| (e.peak - e.dip) / m.abs())));
        }
        checks.push(Check::made(claim, text.join("; "), nums, ok));
        checks.push(ordered(ld, &ej));
    }
    let claim = "the ejection swing (peak - dip)/|channel level| is largest at l/d = 5, r/d = 0.75";
    if !all_six {
        checks.push(Check::unmeasurable(
            claim,
            "all six one-capsule runs through the ejection are needed",
        ));
    } else if let Some(bad) = swings.iter().find(|s| s.2.is_none()) {
        checks.push(Check::unmeasurable(
            claim,
            format!("the channel stretch at l/d = {}, r/d = {} is within 3 noise sigmas of 0, so a swing relative to it is not resolved", bad.0, bad.1),
        ));
    } else {
        let v: Vec<(f64, f64, f64)> = swings
            .iter()
            .map(|s| (s.0, s.1, s.2.unwrap_or(0.0)))
            .collect();
        let best =
            v.iter().cloned().fold(
                (0.0, 0.0, f64::NEG_INFINITY),
                |a, b| if b.2 > a.2 { b } else { a },
            );
        checks.push(Check::made(
            claim,
            format!(
                "largest at l/d = {}, r/d = {} ({:.2}); all: {}",
                best.0,
                best.1,
                best.2,
                v.iter()
                    .map(|a| format!("({}, {}) {:.2}", a.0, a.1, a.2))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            v.iter()
                .map(|a| n(&format!("ld{}_rd{}", a.0, a.1), a.2))
                .collect(),
            best.0 == 5.0 && best.1 == 0.75,
        ));
    }
    checks
}

/// |channel stretch| increasing with r/d: each step resolved (pass), one reversed
/// beyond the noise (fail), or a step within the noise (not measurable).
fn ordered(ld: f64, ej: &[Ejection]) -> Check {
    let claim = format!(
        "l/d = {ld}: |channel stretch| larger for larger r/d, each step beyond 3 noise sigmas"
    );
    let lv: Vec<(f64, f64)> = ej.iter().map(|e| (e.ch.mean.abs(), e.ch.sigma)).collect();
    let steps: Vec<(f64, f64)> = lv
        .windows(2)
        .map(|w| (w[1].0 - w[0].0, NOISE_K * (w[0].1 + w[1].1)))
        .collect();
    let text = format!(
        "|channel stretch| {:.3e}, {:.3e}, {:.3e}; steps {:.2e}, {:.2e} against noise limits {:.2e}, {:.2e}",
        lv[0].0, lv[1].0, lv[2].0, steps[0].0, steps[1].0, steps[0].1, steps[1].1
    );
    let nums = vec![n("step_025_050", steps[0].0), n("step_050_075", steps[1].0)];
    if steps.iter().any(|(d, lim)| *d < -lim) {
        Check::made(claim, text, nums, false)
    } else if steps.iter().all(|(d, lim)| *d > *lim) {
        Check::made(claim, text, nums, true)
    } else {
        Check::unmeasurable(claim, format!("{text}: a step within the noise"))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::{self as tu, Cap, LC};
    use super::*;

    fn one(
        ld: f64,
        rd: f64,
        u: &dyn Fn(f64, f64) -> f64,
        s: &dyn Fn(f64, f64) -> f64,
        t_end: f64,
    ) -> crate::study::data::RunData {
        tu::run(
            ld,
            rd,
            &[Cap {
                x0: 1.0,
                u,
                stretch: s,
            }],
            t_end,
        )
    }

    fn ld1(trend: f64, s075: f64) -> Vec<Check> {
        let runs = RDS
            .iter()
            .map(|&rd| {
                let u = move |t: f64, _: f64| tu::u_ch(rd) - trend * t + tu::wiggle(t, 1e-4);
                let m = if rd == 0.75 { s075 } else { 1e-3 * rd };
                let s = move |t: f64, _: f64| m + tu::wiggle(t + 1.0, 1e-6);
                one(1.0, rd, &u, &s, 3.0)
            })
            .collect();
        ld1_constant(&tu::study(runs))
    }

    #[test]
    fn ld1_constant_passes_flat_traces_and_fails_a_trend_or_a_small_075() {
        assert_eq!(ld1(0.0, 2e-3)[0].pass, Some(true), "{:?}", ld1(0.0, 2e-3));
        assert_eq!(ld1(0.02, 2e-3)[0].pass, Some(false));
        assert_eq!(ld1(0.0, 4e-4)[0].pass, Some(false));
    }

    /// l/d = 5 single capsules falling at the step to 0.23; the r/d = 0.75 one slowed
    /// by `dip` as it crosses the step.
    fn lag_study(dip: f64) -> Study {
        let runs = RDS
            .iter()
            .map(|&rd| {
                let extra = if rd == 0.75 { dip } else { 0.0 };
                let u = move |_: f64, x: f64| {
                    tu::fall(x, LC, 0.2, tu::u_ch(rd), 0.23) - tu::bump(x, LC, 0.3, extra)
                };
                one(5.0, rd, &u, &|_, _| 0.0, 22.0)
            })
            .collect();
        tu::study(runs)
    }

    #[test]
    fn xcm_lag_needs_a_delay_jump_at_the_step_beyond_the_channel_drift() {
        let c = &xcm_lag(&lag_study(0.15))[1];
        assert_eq!(c.pass, Some(true), "{}", c.measured);
        // the same channel speeds (a delay growing at a constant rate) without the
        // step's extra slowing: no lag appears at the injection
        let c = &xcm_lag(&lag_study(0.0))[1];
        assert_eq!(c.pass, Some(false), "{}", c.measured);
        // l/d = 2.5 is not in the study
        assert_eq!(xcm_lag(&lag_study(0.15))[0].pass, None);
    }

    fn ucm_study(w: f64) -> Study {
        let mut runs = Vec::new();
        for ld in [2.5, 5.0] {
            for rd in RDS {
                let u = move |t: f64, x: f64| {
                    tu::fall(x, LC, w, tu::u_ch(rd), 1.0 / ld + 0.02) + tu::wiggle(t, 1e-4)
                };
                runs.push(one(ld, rd, &u, &|_, _| 0.0, 22.0));
            }
        }
        tu::study(runs)
    }

    #[test]
    fn ucm_traces_pass_a_fall_at_the_step_and_fail_a_slow_one() {
        let c = ucm_traces(&ucm_study(0.2));
        assert!(c.iter().all(|c| c.pass == Some(true)), "{c:?}");
        let c = ucm_traces(&ucm_study(1.5));
        assert_eq!(c[1].pass, Some(false), "{}", c[1].measured);
    }

    #[test]
    fn reservoir_level_set_by_ld_fails_when_both_ld_share_it() {
        let mut runs = Vec::new();
        for ld in [2.5, 5.0] {
            for rd in RDS {
                // the same level at both l/d, and an r/d spread
                let u = move |_: f64, x: f64| tu::fall(x, LC, 0.2, tu::u_ch(rd), 0.25 + 0.02 * rd);
                runs.push(one(ld, rd, &u, &|_, _| 0.0, 22.0));
            }
        }
        let c = ucm_traces(&tu::study(runs));
        assert_eq!(c[2].pass, Some(false), "{}", c[2].measured);
    }

    fn peak_study(h: f64) -> Study {
        let u = move |t: f64, x: f64| {
            tu::fall(x, LC, 0.2, tu::u_ch(0.75), 0.23)
                + tu::bump(x, LC + 0.6, 0.15, h)
                + tu::wiggle(t, 1e-4)
        };
        tu::study(vec![one(5.0, 0.75, &u, &|_, _| 0.0, 22.0)])
    }

    #[test]
    fn secondary_peak_found_above_the_noise_and_not_in_a_plain_fall() {
        let c = &secondary_peak(&peak_study(0.05))[0];
        assert_eq!(c.pass, Some(true), "{}", c.measured);
        let c = &secondary_peak(&peak_study(0.0))[0];
        assert_eq!(c.pass, Some(false), "{}", c.measured);
    }

    /// Six single capsules with a channel stretch m(rd), a dip of `dip` m before the
    /// step and a peak of `peak(ld, rd)` m after it, relaxing to 0 in the reservoir.
    fn stretch_study(m: fn(f64) -> f64, dip: f64, peak: fn(f64, f64) -> f64) -> Study {
        let mut runs = Vec::new();
        for ld in [2.5, 5.0] {
            for rd in RDS {
                let (mm, pk) = (m(rd), peak(ld, rd));
                let u = move |_: f64, x: f64| tu::fall(x, LC, 0.2, tu::u_ch(rd), 1.0 / ld);
                let s = move |t: f64, x: f64| {
                    mm * tu::fall(x, LC, 0.1, 1.0, 0.0) - tu::bump(x, LC - 0.2, 0.15, dip * mm)
                        + tu::bump(x, LC + 0.4, 0.15, pk * mm)
                        + tu::wiggle(t, 1e-8)
                };
                runs.push(one(ld, rd, &u, &s, 22.0));
            }
        }
        tu::study(runs)
    }

    #[test]
    fn stretch_shape_order_and_swing_pass_and_fail() {
        let m = |rd: f64| 1e-3 * rd;
        let most = |ld: f64, rd: f64| 1.0 + ld * rd;
        let c = stretch(&stretch_study(m, 0.5, most));
        assert!(c.iter().all(|c| c.pass == Some(true)), "{c:?}");
        // no dip, no peak: not the shape
        let c = stretch(&stretch_study(m, 0.0, |_, _| 0.0));
        assert_eq!(c[2].pass, Some(false), "{}", c[2].measured);
        // smaller capsules stretching more: the order fails
        let c = stretch(&stretch_study(|rd| 1e-3 * (1.0 - rd), 0.5, most));
        assert_eq!(c[3].pass, Some(false), "{}", c[3].measured);
        // the largest swing at l/d = 2.5, r/d = 0.25
        let c = stretch(&stretch_study(m, 0.5, |ld, rd| 10.0 / (ld * rd)));
        assert_eq!(c[4].pass, Some(false), "{}", c[4].measured);
        // equal channel stretch: the order is within the noise, not measurable
        let c = stretch(&stretch_study(|_| 5e-4, 0.5, most));
        assert_eq!(c[3].pass, None, "{}", c[3].measured);
    }
}
