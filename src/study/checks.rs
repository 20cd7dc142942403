//! The measurements behind each finding of [`super::findings`]. Every threshold is
//! stated in the check's text, so a reader sees what "constant" or "close" meant.
//!
//! Times: the injection time t_inj of a capsule is the first sample at which its
//! centre x_cm/d passes the channel end L_c/d (l/d > 1). The channel window is from
//! t* = 1 (after the start-up) until the capsule's front x_cm + r/2 reaches L_c; the
//! reservoir window from t_inj + 2 to the end of the run (at least 0.5 t* long; the
//! l/d = 2.5 reservoir is 2.5 d long, so a capsule leaves it a few t* after its
//! injection).

use std::collections::HashMap;

use super::animate::SnapshotStats;
use super::data::{RunData, Sample, Study};
use super::findings::{statement, Check, Finding};

type Get = fn(&Sample) -> f64;
const X: Get = |s| s.x;
const U: Get = |s| s.u;
const S: Get = |s| s.stretch;

/// One capsule's series with its case.
struct Trace<'a> {
    run: &'a RunData,
    s: &'a [Sample],
    rd: f64,
    lc: Option<f64>,
}

impl Trace<'_> {
    fn t_end(&self) -> f64 {
        self.s.last().map_or(0.0, |p| p.t)
    }
    fn inj(&self) -> Option<f64> {
        let lc = self.lc?;
        self.s.iter().find(|p| p.x >= lc).map(|p| p.t)
    }
    /// Channel window (t0, t1): from 1 until the front reaches L_c.
    fn channel(&self) -> Option<(f64, f64)> {
        let lc = self.lc?;
        let t1 = self
            .s
            .iter()
            .find(|p| p.x + 0.5 * self.rd >= lc)
            .map(|p| p.t)?;
        (t1 > 1.5).then_some((1.0, t1))
    }
    fn reservoir(&self) -> Option<(f64, f64)> {
        let t0 = self.inj()? + 2.0;
        (self.t_end() >= t0 + 0.5).then_some((t0, self.t_end()))
    }
    fn name(&self) -> &str {
        &self.run.plan.name
    }
}

fn trace<'a>(study: &'a Study, ld: f64, rd: f64, n: usize, k: usize) -> Result<Trace<'a>, String> {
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
    let lc = (ld > 1.0 + 1e-9).then(|| {
        run.summary
            .as_ref()
            .and_then(|s| s.lc_over_d)
            .unwrap_or(5.0)
    });
    Ok(Trace { run, s, rd, lc })
}

/// The one-capsule traces of r/d = 0.25, 0.5 and 0.75 at `ld`, in that order.
fn single_capsules(study: &Study, ld: f64) -> Result<Vec<Trace<'_>>, String> {
    [0.25, 0.5, 0.75]
        .iter()
        .map(|rd| trace(study, ld, *rd, 1, 0))
        .collect()
}

fn window(s: &[Sample], t0: f64, t1: f64, f: Get) -> Vec<f64> {
    s.iter().filter(|p| p.t >= t0 && p.t <= t1).map(f).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn at(s: &[Sample], t: f64, f: Get) -> Option<f64> {
    let k = s.iter().position(|p| p.t >= t)?;
    if k == 0 {
        return (s[0].t - t).abs().lt(&1e-9).then(|| f(&s[0]));
    }
    let (a, b) = (&s[k - 1], &s[k]);
    let w = (t - a.t) / (b.t - a.t).max(1e-12);
    Some(f(a) + w * (f(b) - f(a)))
}

/// Moving average over +-h t*.
fn smooth(s: &[Sample], f: Get, h: f64) -> Vec<(f64, f64)> {
    s.iter()
        .map(|p| (p.t, mean(&window(s, p.t - h, p.t + h, f))))
        .collect()
}

fn n(name: &str, v: f64) -> (String, f64) {
    (name.to_string(), v)
}

/// Every finding, checked.
pub fn check_all(study: &Study, snaps: &HashMap<String, Vec<SnapshotStats>>) -> Vec<Finding> {
    vec![
        Finding::new(
            "ld1_constant",
            statement("ld1_constant"),
            ld1_constant(study),
        ),
        Finding::new("xcm_lag", statement("xcm_lag"), xcm_lag(study)),
        Finding::new("ucm_traces", statement("ucm_traces"), ucm_traces(study)),
        Finding::new(
            "secondary_peak",
            statement("secondary_peak"),
            secondary_peak(study),
        ),
        Finding::new("stretch", statement("stretch"), stretch(study)),
        Finding::new(
            "one_capsule_vortices",
            statement("one_capsule_vortices"),
            vortices(study, snaps),
        ),
        Finding::new(
            "three_capsules",
            statement("three_capsules"),
            three_capsules(study),
        ),
        Finding::new(
            "small_capsules_width",
            statement("small_capsules_width"),
            small_and_width(study),
        ),
    ]
}

/// The span in t* a steady-state stop has found the recorded quantities constant over
/// (`run::steady`'s default window).
const STEADY_SPAN: f64 = 0.5;

fn ld1_constant(study: &Study) -> Vec<Check> {
    let claim = "l/d = 1, one capsule: u_cm,x and the stretch constant after the adjustment; r/d = 0.75 stretches most";
    let mut nums = Vec::new();
    let mut constant = true;
    let mut means = Vec::new();
    let mut windows = Vec::new();
    for rd in [0.25, 0.5, 0.75] {
        let tr = match trace(study, 1.0, rd, 1, 0) {
            Ok(t) => t,
            Err(e) => return vec![Check::unmeasurable(claim, e)],
        };
        let steady = tr
            .run
            .summary
            .as_ref()
            .is_some_and(|s| s.ending.contains("steady"));
        // A run stopped at steady state: its last STEADY_SPAN t*, the window over which
        // the stop criterion found it adjusted. Otherwise after the start-up (0.5 t*)
        // and before the last 10 % (the outlet is 3 d away), which needs t* = 1.
        let (t0, t1) = if steady && tr.t_end() > STEADY_SPAN {
            (tr.t_end() - STEADY_SPAN, tr.t_end())
        } else if tr.t_end() >= 1.0 {
            (0.5, 0.9 * tr.t_end())
        } else {
            return vec![Check::unmeasurable(
                claim,
                format!(
                    "{} ends at t* = {:.2}; 1 needed (or a steady-state stop after t* = {})",
                    tr.name(),
                    tr.t_end(),
                    STEADY_SPAN
                ),
            )];
        };
        windows.push(format!("{rd}: {t0:.2}-{t1:.2}"));
        let u = window(tr.s, t0, t1, U);
        let st = window(tr.s, t0, t1, S);
        let spread = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            (hi - lo) / mean(v).abs().max(1e-12)
        };
        let (su, ss) = (spread(&u), spread(&st));
        constant &= su < 0.05 && ss < 0.2;
        nums.extend([
            n(&format!("rd{rd}_u_mean"), mean(&u)),
            n(&format!("rd{rd}_u_spread"), su),
            n(&format!("rd{rd}_stretch_mean"), mean(&st)),
            n(&format!("rd{rd}_stretch_spread"), ss),
        ]);
        means.push(mean(&st).abs());
    }
    let most = means[2] > means[0] && means[2] > means[1];
    vec![Check::made(
        claim,
        format!(
            "over t* windows (r/d: from-to) {}: (max - min)/mean of u_cm,x below 5 % and of the stretch below 20 % counts as constant ({}); mean |stretch| r/d = 0.25, 0.5, 0.75: {:.3e}, {:.3e}, {:.3e} ({})",
            windows.join(", "),
            if constant { "all three are" } else { "not all are" },
            means[0], means[1], means[2],
            if most { "0.75 largest" } else { "0.75 not largest" }
        ),
        nums,
        constant && most,
    )]
}

fn xcm_lag(study: &Study) -> Vec<Check> {
    [2.5, 5.0]
        .iter()
        .map(|ld| {
            let claim = format!("l/d = {ld}: x_cm of r/d = 0.25 and 0.5 close, r/d = 0.75 lags from its injection");
            let tr = match single_capsules(study, *ld) {
                Ok(t) => t,
                Err(e) => return Check::unmeasurable(claim, e),
            };
            let Some(inj) = tr[2].inj() else {
                return Check::unmeasurable(claim, format!("{} does not reach the reservoir (ends at t* = {:.2})", tr[2].name(), tr[2].t_end()));
            };
            let t_end = tr.iter().map(|t| t.t_end()).fold(f64::INFINITY, f64::min);
            if t_end < inj + 2.0 {
                return Check::unmeasurable(claim, format!("runs end at t* = {t_end:.2}; injection at {inj:.2} + 2 needed"));
            }
            let x = |k: usize, t: f64| at(tr[k].s, t, X).unwrap_or(f64::NAN);
            let small = (x(0, t_end) - x(1, t_end)).abs();
            let lag = x(1, t_end) - x(2, t_end);
            // when the gap x(0.5) - x(0.75) grows fastest (differences over 0.5 t*)
            let (mut best_t, mut best) = (f64::NAN, f64::NEG_INFINITY);
            let mut t = 1.0;
            while t + 0.5 <= t_end {
                let g = ((x(1, t + 0.5) - x(2, t + 0.5)) - (x(1, t) - x(2, t))) / 0.5;
                if g > best {
                    best = g;
                    best_t = t + 0.25;
                }
                t += 0.1;
            }
            let pass = small < lag && lag > 0.0 && (best_t - inj) > -1.5 && (best_t - inj) < 3.0;
            Check::made(
                claim,
                format!(
                    "at t* = {t_end:.2}: |x(0.25) - x(0.5)| = {small:.3} d, x(0.5) - x(0.75) = {lag:.3} d; the gap grows fastest at t* = {best_t:.2}, r/d = 0.75 injected at t* = {inj:.2} (pass: the lag is the larger gap and grows fastest within -1.5..+3 of the injection)"
                ),
                vec![n("gap_025_050", small), n("lag_075", lag), n("fastest_growth_t", best_t), n("injection_t", inj)],
                pass,
            )
        })
        .collect()
}

fn ucm_traces(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let mut res_means: Vec<(f64, Vec<f64>)> = Vec::new();
    for ld in [2.5, 5.0] {
        let claim = format!("l/d = {ld}: u_cm,x ordered by r/d in the channel, falling fast to values with little r/d effect in the reservoir");
        let tr = match single_capsules(study, ld) {
            Ok(t) => t,
            Err(e) => {
                checks.push(Check::unmeasurable(claim, e));
                continue;
            }
        };
        // (channel window, reservoir window, injection time) per r/d
        type Windows = ((f64, f64), (f64, f64), f64);
        let wins: Option<Vec<Windows>> = tr
            .iter()
            .map(|t| Some((t.channel()?, t.reservoir()?, t.inj()?)))
            .collect();
        let Some(wins) = wins else {
            checks.push(Check::unmeasurable(claim, "a run does not cover the channel (t* > 1.5 before injection) and 2.5 t* after its injection"));
            continue;
        };
        let ch: Vec<f64> = tr
            .iter()
            .zip(&wins)
            .map(|(t, w)| mean(&window(t.s, w.0 .0, w.0 .1, U)))
            .collect();
        let rs: Vec<f64> = tr
            .iter()
            .zip(&wins)
            .map(|(t, w)| mean(&window(t.s, w.1 .0, w.1 .1, U)))
            .collect();
        let ordered = (ch[0] < ch[1] && ch[1] < ch[2]) || (ch[0] > ch[1] && ch[1] > ch[2]);
        // duration of the fall: from 90 % to 10 % of the way from the channel to the reservoir value
        let fall: Vec<f64> = tr
            .iter()
            .zip(&wins)
            .zip(ch.iter().zip(&rs))
            .map(|((t, w), (c, r))| {
                let sm = smooth(t.s, U, 0.1);
                let hi = r + 0.9 * (c - r);
                let lo = r + 0.1 * (c - r);
                let a = sm
                    .iter()
                    .find(|(tt, v)| *tt >= w.0 .1 - 1.0 && (*v - hi) * (c - r).signum() <= 0.0)
                    .map(|p| p.0);
                let b = sm
                    .iter()
                    .find(|(tt, v)| {
                        *tt >= a.unwrap_or(f64::INFINITY) && (*v - lo) * (c - r).signum() <= 0.0
                    })
                    .map(|p| p.0);
                match (a, b) {
                    (Some(a), Some(b)) => b - a,
                    _ => f64::NAN,
                }
            })
            .collect();
        let spread = rs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - rs.iter().cloned().fold(f64::INFINITY, f64::min);
        let fast = fall.iter().all(|f| *f < 3.0);
        let little = spread < 0.15 * mean(&rs).abs();
        checks.push(Check::made(
            claim,
            format!(
                "channel means (r/d = 0.25, 0.5, 0.75) {:.3}, {:.3}, {:.3} ({}); reservoir means {:.3}, {:.3}, {:.3}, spread {:.3} ({} 15 % of their mean); fall (90 % to 10 %) takes {:.2}, {:.2}, {:.2} t* (fast: < 3)",
                ch[0], ch[1], ch[2], if ordered { "monotone in r/d" } else { "not monotone" },
                rs[0], rs[1], rs[2], spread, if little { "below" } else { "not below" },
                fall[0], fall[1], fall[2]
            ),
            vec![n("channel_025", ch[0]), n("channel_050", ch[1]), n("channel_075", ch[2]), n("reservoir_025", rs[0]), n("reservoir_050", rs[1]), n("reservoir_075", rs[2]), n("reservoir_spread", spread)],
            ordered && fast && little,
        ));
        res_means.push((ld, rs));
    }
    if res_means.len() == 2 {
        let claim = "the reservoir value is set by l/d: it differs more between l/d = 2.5 and 5 than between r/d";
        let by_ld = (mean(&res_means[0].1) - mean(&res_means[1].1)).abs();
        let by_rd = res_means
            .iter()
            .map(|(_, r)| {
                r.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                    - r.iter().cloned().fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        checks.push(Check::made(
            claim,
            format!("mean reservoir u_cm,x differs by {by_ld:.3} between l/d = 2.5 and 5, by at most {by_rd:.3} between r/d at one l/d"),
            vec![n("by_ld", by_ld), n("by_rd", by_rd)],
            by_ld > by_rd,
        ));
    }
    checks
}

/// Local maxima of a smoothed series after t0 with their prominence over the
/// preceding minimum: (t, height, prominence).
fn peaks(sm: &[(f64, f64)], t0: f64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    let mut low = f64::INFINITY;
    for k in 1..sm.len().saturating_sub(1) {
        let (t, v) = sm[k];
        low = low.min(v);
        if t >= t0 && v > sm[k - 1].1 && v >= sm[k + 1].1 {
            out.push((t, v, v - low));
            low = v;
        }
    }
    out
}

fn secondary_peak(study: &Study) -> Vec<Check> {
    let claim = "l/d = 5, r/d = 0.75: a secondary u_cm,x peak at t* ~ 8";
    let tr = match trace(study, 5.0, 0.75, 1, 0) {
        Ok(t) => t,
        Err(e) => return vec![Check::unmeasurable(claim, e)],
    };
    let Some(inj) = tr.inj() else {
        return vec![Check::unmeasurable(
            claim,
            format!(
                "{} does not reach the reservoir (ends at t* = {:.2})",
                tr.name(),
                tr.t_end()
            ),
        )];
    };
    if tr.t_end() < inj.max(8.0) + 1.5 {
        return vec![Check::unmeasurable(
            claim,
            format!(
                "{} ends at t* = {:.2}; max(injection {inj:.2}, 8) + 1.5 needed",
                tr.name(),
                tr.t_end()
            ),
        )];
    }
    let sm = smooth(tr.s, U, 0.1);
    // peaks after the capsule's front reached the channel end, at least 1 % of u_max
    let t_front = tr.channel().map_or(inj - 1.0, |w| w.1);
    let found: Vec<(f64, f64, f64)> = peaks(&sm, t_front)
        .into_iter()
        .filter(|p| p.2 >= 0.01)
        .collect();
    let near = found.iter().find(|p| (p.0 - 8.0).abs() <= 1.5);
    let list = found
        .iter()
        .map(|p| format!("t* = {:.2}: {:.3} (prominence {:.3})", p.0, p.1, p.2))
        .collect::<Vec<_>>()
        .join("; ");
    let mut nums: Vec<(String, f64)> = Vec::new();
    for (k, p) in found.iter().enumerate() {
        nums.push(n(&format!("peak{}_t", k + 1), p.0));
        nums.push(n(&format!("peak{}_u", k + 1), p.1));
    }
    vec![Check::made(
        claim,
        format!(
            "local maxima of u_cm,x/u_max (moving average over +-0.1 t*) after the front reaches the channel end (t* = {t_front:.2}), rising at least 0.01 over the preceding minimum: {}; pass: one within t* = 8 +- 1.5",
            if list.is_empty() { "none".into() } else { list }
        ),
        nums,
        near.is_some(),
    )]
}

fn stretch(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let mut amp: Vec<(f64, f64, f64)> = Vec::new();
    for ld in [2.5, 5.0] {
        let claim = format!("l/d = {ld}: stretch constant in the channel and ordered by r/d; at the ejection down then sharply up, then relaxing");
        let tr = match single_capsules(study, ld) {
            Ok(t) => t,
            Err(e) => {
                checks.push(Check::unmeasurable(claim, e));
                continue;
            }
        };
        let wins: Option<Vec<((f64, f64), f64)>> =
            tr.iter().map(|t| Some((t.channel()?, t.inj()?))).collect();
        let Some(wins) = wins.filter(|w| tr.iter().zip(w).all(|(t, w)| t.t_end() >= w.1 + 2.5))
        else {
            checks.push(Check::unmeasurable(
                claim,
                "a run does not cover the channel and 2.5 t* after its injection",
            ));
            continue;
        };
        let mut text = Vec::new();
        let mut nums = Vec::new();
        let mut ok = true;
        let mut ch_means = Vec::new();
        for (t, (cw, inj)) in tr.iter().zip(&wins) {
            let ch = window(t.s, cw.0, cw.1, S);
            let m = mean(&ch);
            let (lo, hi) = ch
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            let flat = (hi - lo) <= 0.5 * m.abs();
            let ej: Vec<&Sample> =
                t.s.iter()
                    .filter(|p| p.t >= cw.1 - 0.5 && p.t <= inj + 2.5)
                    .collect();
            // The sharp rise is the window's peak; the dip is the minimum before it
            // (after the peak the stretch relaxes, often below the channel value).
            let (kmax, tmax, smax) =
                ej.iter()
                    .enumerate()
                    .fold((0, f64::NAN, f64::NEG_INFINITY), |a, (k, p)| {
                        if p.stretch > a.2 {
                            (k, p.t, p.stretch)
                        } else {
                            a
                        }
                    });
            let (kmin, smin) = ej[..=kmax.min(ej.len().saturating_sub(1))]
                .iter()
                .enumerate()
                .fold((0, f64::INFINITY), |a, (k, p)| {
                    if p.stretch < a.1 {
                        (k, p.stretch)
                    } else {
                        a
                    }
                });
            let last = t.s.last().map_or(f64::NAN, |p| p.stretch);
            let shape = smin < m && smax > m && last < smax;
            ok &= flat && shape;
            ch_means.push(m);
            amp.push((ld, t.rd, (smax - smin) / m.abs().max(1e-12)));
            text.push(format!(
                "r/d = {}: channel mean {m:.3e}, (max - min) {:.3e} ({}); ejection min {smin:.3e} at t* = {:.2}, then max {smax:.3e} at t* = {tmax:.2}, last {last:.3e} ({})",
                t.rd, hi - lo, if flat { "within half the mean" } else { "not within half the mean" },
                ej[kmin].t, if shape { "down, up, relaxing" } else { "not that shape" }
            ));
            nums.extend([
                n(&format!("rd{}_channel", t.rd), m),
                n(&format!("rd{}_min", t.rd), smin),
                n(&format!("rd{}_max", t.rd), smax),
            ]);
        }
        let ordered =
            ch_means[0].abs() < ch_means[1].abs() && ch_means[1].abs() < ch_means[2].abs();
        text.push(if ordered {
            "|channel mean| increases with r/d".into()
        } else {
            "|channel mean| does not increase with r/d".into()
        });
        checks.push(Check::made(claim, text.join("; "), nums, ok && ordered));
    }
    if amp.len() == 6 {
        let claim = "the ejection swing (max - min)/channel mean is largest at l/d = 5, r/d = 0.75";
        let best =
            amp.iter().cloned().fold(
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
                amp.iter()
                    .map(|a| format!("({}, {}) {:.2}", a.0, a.1, a.2))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            amp.iter()
                .map(|a| n(&format!("ld{}_rd{}", a.0, a.1), a.2))
                .collect(),
            best.0 == 5.0 && best.1 == 0.75,
        ));
    }
    checks
}

fn vortices(study: &Study, snaps: &HashMap<String, Vec<SnapshotStats>>) -> Vec<Check> {
    let none = |c: &str, r: String| vec![Check::unmeasurable(c, r)];
    let claim5 =
        "t* = 5: a vortex pair beside the capsule (opposite circulation above and below it)";
    let Some(run) = study.find(5.0, Some(0.5), 1).map(|i| &study.runs[i]) else {
        return none(claim5, "no run l/d = 5, r/d = 0.5, one capsule".into());
    };
    let list = snaps.get(&run.plan.name).cloned().unwrap_or_default();
    let get = |t: f64| {
        list.iter()
            .find(|s| (s.t - t).abs() < 0.26 && !s.capsules.is_empty())
    };
    let why = |t: f64| {
        format!(
            "{}: no relative field at t* = {t} (run ends at t* = {:.2}, or no baseline frame)",
            run.plan.name,
            run.t_end()
        )
    };
    let mut checks = Vec::new();
    let s5 = get(5.0);
    match s5 {
        None => checks.push(Check::unmeasurable(claim5, why(5.0))),
        Some(s) => {
            let (u, l) = s.capsules[0].beside;
            checks.push(Check::made(
                claim5,
                format!("circulation of the relative field (units of u_max d) beside the capsule (|x - x_c| < d/2), above {u:.3e} and below {l:.3e} the centre line"),
                vec![n("upper", u), n("lower", l)],
                u * l < 0.0,
            ));
        }
    }
    let claim10 = "t* = 10: a counter-rotating pair on the capsule's trailing side";
    match (get(10.0), s5) {
        (None, _) => checks.push(Check::unmeasurable(claim10, why(10.0))),
        (Some(_), None) => checks.push(Check::unmeasurable(claim10, why(5.0))),
        (Some(s), Some(s5)) => {
            let (u, l) = s.capsules[0].trailing;
            let u5 = s5.capsules[0].beside.0;
            checks.push(Check::made(
                claim10,
                format!("trailing-side circulation (x_c - 3 r < x < x_c - r/2) above {u:.3e}, below {l:.3e}; above at t* = 5 it was {u5:.3e} (pass: opposite signs, and the upper one opposite to t* = 5's)"),
                vec![n("upper", u), n("lower", l), n("upper_t5", u5)],
                u * l < 0.0 && u * u5 < 0.0,
            ));
        }
    }
    let claim20 = "t* = 20: no marked influence of the capsule on the flow";
    match (get(20.0), s5) {
        (None, _) => checks.push(Check::unmeasurable(claim20, why(20.0))),
        (Some(_), None) => checks.push(Check::unmeasurable(claim20, why(5.0))),
        (Some(s), Some(s5)) => {
            let r = s.max_abs_dux / s5.max_abs_dux.max(1e-300);
            checks.push(Check::made(
                claim20,
                format!("largest |u_x - u_x,NoC|/u_max outside the capsule: {:.3e} at t* = 20 against {:.3e} at t* = 5 (ratio {r:.2}; pass below 0.3)", s.max_abs_dux, s5.max_abs_dux),
                vec![n("max_t20", s.max_abs_dux), n("max_t5", s5.max_abs_dux), n("ratio", r)],
                r < 0.3,
            ));
        }
    }
    checks
}

/// u_x of the baseline at t* = t, bilinear at the point (x, y) in nodes.
fn noc_speed(study: &Study, run: &RunData, t: f64, p: [f64; 2]) -> Option<f64> {
    let base = study.baseline_of(run)?;
    let src = super::relative::baseline_frame(base, t)?;
    let path = &base.frames[src.index()].1;
    let img = crate::output::read_vti(path).ok()?;
    let f = img.fields(path).ok()?;
    let (x0, y0) = (
        p[0].floor().max(0.0) as usize,
        p[1].floor().max(0.0) as usize,
    );
    let (x1, y1) = ((x0 + 1).min(f.nx - 1), (y0 + 1).min(f.ny - 1));
    let (wx, wy) = (p[0] - x0 as f64, p[1] - y0 as f64);
    let v = |x: usize, y: usize| f.ux[y * f.nx + x];
    Some(
        (1.0 - wy) * ((1.0 - wx) * v(x0, y0) + wx * v(x1, y0))
            + wy * ((1.0 - wx) * v(x0, y1) + wx * v(x1, y1)),
    )
}

fn three_capsules(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let claim = "l/d = 5, r/d = 0.5, t* = 10: capsules 2 and 3 faster than the flow without capsules at their centres, capsule 1 slower";
    let tr: Result<Vec<Trace>, String> = (0..3).map(|k| trace(study, 5.0, 0.5, 3, k)).collect();
    match tr {
        Err(e) => checks.push(Check::unmeasurable(claim, e)),
        Ok(tr) if tr[0].t_end() < 10.0 => checks.push(Check::unmeasurable(
            claim,
            format!(
                "{} ends at t* = {:.2}; 10 needed",
                tr[0].name(),
                tr[0].t_end()
            ),
        )),
        Ok(tr) => {
            let run = tr[0].run;
            let (d, umax, ny) = run
                .summary
                .as_ref()
                .map_or((f64::NAN, f64::NAN, 0), |s| (s.d, s.u_ref, s.ny));
            let axis = (ny as f64 - 1.0) / 2.0;
            let mut text = Vec::new();
            let mut nums = Vec::new();
            let mut rel = Vec::new();
            for (k, t) in tr.iter().enumerate() {
                let (u, x, y) = (at(t.s, 10.0, U), at(t.s, 10.0, X), at(t.s, 10.0, |s| s.y));
                let noc = match (x, y) {
                    (Some(x), Some(y)) => {
                        noc_speed(study, run, 10.0, [x * d, axis + y * d]).map(|v| v / umax)
                    }
                    _ => None,
                };
                match (u, noc) {
                    (Some(u), Some(noc)) => {
                        text.push(format!("capsule {}: {u:.3} against {noc:.3}", k + 1));
                        nums.extend([
                            n(&format!("c{}_u", k + 1), u),
                            n(&format!("c{}_noc", k + 1), noc),
                        ]);
                        rel.push(u - noc);
                    }
                    _ => break,
                }
            }
            if rel.len() < 3 {
                checks.push(Check::unmeasurable(
                    claim,
                    "no baseline field at t* = 10 (or no summary for the scales)",
                ));
            } else {
                checks.push(Check::made(
                    claim,
                    format!("u_cm,x/u_max at t* = 10 against the baseline's u_x/u_max at the capsule centre: {}", text.join("; ")),
                    nums,
                    rel[0] < 0.0 && rel[1] > 0.0 && rel[2] > 0.0,
                ));
            }
        }
    }
    let claim = "l/d = 5, r/d = 0.75: capsule 3 fastest and drawing away, capsule 1 stretching most, capsule 3 oscillating most";
    let tr: Result<Vec<Trace>, String> = (0..3).map(|k| trace(study, 5.0, 0.75, 3, k)).collect();
    match tr {
        Err(e) => checks.push(Check::unmeasurable(claim, e)),
        Ok(tr) => match tr[0].inj() {
            Some(inj) if tr.iter().all(|t| t.t_end() >= inj + 2.5) => {
                let te = tr.iter().map(|t| t.t_end()).fold(f64::INFINITY, f64::min);
                let mean_u: Vec<f64> = tr.iter().map(|t| mean(&window(t.s, 0.0, te, U))).collect();
                let gap = |t: f64| {
                    at(tr[2].s, t, X).unwrap_or(f64::NAN) - at(tr[1].s, t, X).unwrap_or(f64::NAN)
                };
                let gap12 = |t: f64| {
                    at(tr[1].s, t, X).unwrap_or(f64::NAN) - at(tr[0].s, t, X).unwrap_or(f64::NAN)
                };
                let t0 = tr[0].s[0].t;
                let away = gap(te) - gap(t0);
                let away12 = gap12(te) - gap12(t0);
                let smax: Vec<f64> = tr
                    .iter()
                    .map(|t| t.s.iter().map(|p| p.stretch.abs()).fold(0.0, f64::max))
                    .collect();
                // oscillation: rms of u_cm,x about its +-0.5 t* moving average from capsule 1's injection - 1
                let osc: Vec<f64> = tr
                    .iter()
                    .map(|t| {
                        let sm = smooth(t.s, U, 0.5);
                        let d: Vec<f64> =
                            t.s.iter()
                                .zip(&sm)
                                .filter(|(p, _)| p.t >= inj - 1.0 && p.t <= te - 0.5)
                                .map(|(p, m)| (p.u - m.1).powi(2))
                                .collect();
                        mean(&d).sqrt()
                    })
                    .collect();
                let fastest = mean_u[2] > mean_u[0] && mean_u[2] > mean_u[1];
                let stretch1 = smax[0] > smax[1] && smax[0] > smax[2];
                let osc3 = osc[2] > osc[0] && osc[2] > osc[1];
                checks.push(Check::made(
                    claim,
                    format!(
                        "mean u_cm,x/u_max to t* = {te:.2}: {:.3}, {:.3}, {:.3}; gap x3 - x2 grew by {away:.3} d (x2 - x1 by {away12:.3} d); largest |stretch| {:.3e}, {:.3e}, {:.3e}; rms of u_cm,x about its 1-t* moving average from t* = {:.2}: {:.2e}, {:.2e}, {:.2e} (capsules 1, 2, 3)",
                        mean_u[0], mean_u[1], mean_u[2], smax[0], smax[1], smax[2], inj - 1.0, osc[0], osc[1], osc[2]
                    ),
                    vec![n("mean_u1", mean_u[0]), n("mean_u2", mean_u[1]), n("mean_u3", mean_u[2]), n("gap32_growth", away), n("gap21_growth", away12), n("max_stretch1", smax[0]), n("max_stretch2", smax[1]), n("max_stretch3", smax[2]), n("osc1", osc[0]), n("osc2", osc[1]), n("osc3", osc[2])],
                    fastest && away > 0.0 && away > away12 && stretch1 && osc3,
                ));
            }
            _ => checks.push(Check::unmeasurable(
                claim,
                format!(
                    "{} does not cover 2.5 t* after capsule 1's injection (ends at t* = {:.2})",
                    tr[0].name(),
                    tr[0].t_end()
                ),
            )),
        },
    }
    checks
}

/// Largest |u_cm,x| difference (units of u_max) between the capsules of a train and
/// the single capsule of the same case at the same position x_cm, after the start-up
/// (t* >= 0.5) and within the positions the single capsule passed.
fn train_effect(train: &[Trace], single: &Trace) -> f64 {
    let pts: Vec<(f64, f64)> = single
        .s
        .iter()
        .filter(|p| p.t >= 0.5)
        .map(|p| (p.x, p.u))
        .collect();
    let u_at = |x: f64| -> Option<f64> {
        let k = pts.iter().position(|p| p.0 >= x)?;
        if k == 0 {
            return None;
        }
        let (a, b) = (pts[k - 1], pts[k]);
        let w = (x - a.0) / (b.0 - a.0).max(1e-12);
        Some(a.1 + w * (b.1 - a.1))
    };
    let mut m = 0.0f64;
    for t in train {
        for p in t.s.iter().filter(|p| p.t >= 0.5) {
            if let Some(u) = u_at(p.x) {
                m = m.max((p.u - u).abs());
            }
        }
    }
    m
}

fn small_and_width(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let claim = "r/d = 0.25: the train's effect almost imperceptible (its capsules move as the single capsule does at the same position, within 0.05 u_max, and closer than at r/d = 0.75)";
    let mut nums = Vec::new();
    let mut text = Vec::new();
    let mut pass = Some(true);
    for ld in [2.5, 5.0] {
        let effect = |rd: f64| -> Result<f64, String> {
            let train: Vec<Trace> = (0..3)
                .map(|k| trace(study, ld, rd, 3, k))
                .collect::<Result<_, _>>()?;
            let single = trace(study, ld, rd, 1, 0)?;
            if train[0].inj().is_none() {
                return Err(format!(
                    "{}: the train does not reach the reservoir",
                    train[0].name()
                ));
            }
            Ok(train_effect(&train, &single))
        };
        match (effect(0.25), effect(0.75)) {
            (Ok(cs), Ok(cl)) => {
                text.push(format!("l/d = {ld}: largest |u_cm,x(train) - u_cm,x(single)| at the same x_cm: {cs:.3} u_max at r/d = 0.25, {cl:.3} at r/d = 0.75"));
                nums.extend([
                    n(&format!("ld{ld}_rd025"), cs),
                    n(&format!("ld{ld}_rd075"), cl),
                ]);
                pass = pass.map(|p| p && cs < 0.05 && cs < cl);
            }
            (Err(e), _) | (_, Err(e)) => {
                text.push(e);
                pass = None;
            }
        }
    }
    checks.push(match pass {
        Some(p) => Check::made(claim, text.join("; "), nums, p),
        None => Check::unmeasurable(claim, text.join("; ")),
    });
    let claim = "beyond a given l/d the reservoir width has no noticeable influence: the trains' x_cm traces at l/d = 2.5 and 5 within 0.25 d of each other";
    let diff = |a: f64, b: f64| -> Result<(f64, f64), String> {
        let mut m = 0.0f64;
        let mut te_min = f64::INFINITY;
        for rd in [0.25, 0.5, 0.75] {
            for k in 0..3 {
                let (ta, tb) = (trace(study, a, rd, 3, k)?, trace(study, b, rd, 3, k)?);
                let te = ta.t_end().min(tb.t_end());
                te_min = te_min.min(te);
                for p in ta.s.iter().filter(|p| p.t <= te) {
                    if let Some(x) = at(tb.s, p.t, X) {
                        m = m.max((p.x - x).abs());
                    }
                }
            }
        }
        Ok((m, te_min))
    };
    let reach = study
        .find(2.5, Some(0.5), 3)
        .and_then(|i| study.runs[i].series.first())
        .and_then(|s| s.last().map(|p| p.x));
    checks.push(match (diff(2.5, 5.0), reach) {
        (Ok((b, te)), Some(x)) if x > 5.5 => {
            let other = match diff(1.0, 2.5) {
                Ok((a, te1)) => format!("; between l/d = 1 and 2.5 (to t* = {te1:.2}): {a:.3} d"),
                Err(e) => format!("; l/d = 1 not compared: {e}"),
            };
            Check::made(
                claim,
                format!("largest |x_cm(l/d = 2.5) - x_cm(l/d = 5)| over the capsules, r/d and t* up to {te:.2}: {b:.3} d{other}"),
                vec![n("ld2.5_vs_ld5", b), n("until", te)],
                b < 0.25,
            )
        }
        (Ok(_), _) => Check::unmeasurable(claim, "the l/d = 2.5, r/d = 0.5 train does not reach the reservoir"),
        (Err(e), _) => Check::unmeasurable(claim, e),
    });
    checks
}
