//! Three-capsule findings: three_capsules and small_capsules_width. Capsules are
//! numbered left to right (capsule 1 trails, capsule 3 leads), as in the paper.
//! Capsules are compared at equal position x: in a steady flow, passive tracers on
//! one streamline pass every x with the same delay between them, so a delay that
//! grows with x is the capsules' own doing.

use super::{
    at, at_x, grid, line, max_of, mean, n, smooth, trace, train, Trace, MIN_SPAN, NOISE_K, RDS, S,
    STEP_MARGIN, T_ADJ, U, VISCOUS_T, X,
};
use crate::study::data::{RunData, Study};
use crate::study::findings::Check;
use crate::study::relative::baseline_frame;

/// Positions every capsule of `tr` passed after the start-up: from the largest x at
/// T_ADJ to the smallest last x.
fn common_x(tr: &[&Trace]) -> (f64, f64) {
    let x0 = tr
        .iter()
        .filter_map(|t| at(t.s, T_ADJ, X))
        .fold(f64::NEG_INFINITY, f64::max);
    let x1 = tr.iter().map(|t| t.x_end()).fold(f64::INFINITY, f64::min);
    (x0, x1)
}

/// Delay of capsule b behind a at x.
fn delay(a: &Trace, b: &Trace, x: f64) -> Option<f64> {
    Some(b.t_at_x(x)? - a.t_at_x(x)?)
}

/// u_x of the baseline at t* = t, bilinear at the point (x, y) in nodes.
fn noc_speed(study: &Study, run: &RunData, t: f64, p: [f64; 2]) -> Option<f64> {
    let base = study.baseline_of(run)?;
    let src = baseline_frame(base, t)?;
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

/// Signs of u - u_NoC for capsules 1, 2, 3 against the paper's (-, +, +), each
/// resolved beyond NOISE_K times that capsule's channel noise.
pub fn faster_than_noc(rel: &[f64], noise: &[f64]) -> bool {
    rel.len() == 3
        && rel[0] < -NOISE_K * noise[0]
        && rel[1] > NOISE_K * noise[1]
        && rel[2] > NOISE_K * noise[2]
}

pub fn three_capsules(study: &Study) -> Vec<Check> {
    vec![
        against_noc(study),
        leader(study),
        stretch_most(study),
        oscillations(study),
    ]
}

fn against_noc(study: &Study) -> Check {
    let claim = "l/d = 5, r/d = 0.5, all three capsules ejected (capsule 1's rear 0.5 d past L_c; nearest t* = 10): capsules 2 and 3 faster than the flow without capsules at their centres, capsule 1 slower, each beyond 3 channel-noise sigmas";
    let tr = match train(study, 5.0, 0.5) {
        Ok(t) => t,
        Err(e) => return Check::unmeasurable(claim, e),
    };
    let run = tr[0].run;
    let Some(t_all) = tr[0].ejected() else {
        return Check::unmeasurable(
            claim,
            format!(
                "{}: capsule 1 not ejected (ends at x_cm = {:.2} d)",
                run.plan.name,
                tr[0].x_end()
            ),
        );
    };
    let Some(base) = study.baseline_of(run) else {
        return Check::unmeasurable(
            claim,
            format!("{}: its baseline is not in the study", run.plan.name),
        );
    };
    let t_last = tr.iter().map(|t| t.t_end()).fold(f64::INFINITY, f64::min);
    let Some(t) = run
        .frames
        .iter()
        .map(|f| f.0)
        .filter(|t| *t >= t_all && *t <= t_last && baseline_frame(base, *t).is_some())
        .min_by(|a, b| (a - 10.0).abs().total_cmp(&(b - 10.0).abs()))
    else {
        return Check::unmeasurable(
            claim,
            format!(
                "{}: no frame with a baseline frame after t* = {t_all:.2}",
                run.plan.name
            ),
        );
    };
    let Some((d, umax, ny)) = run.summary.as_ref().map(|s| (s.d, s.u_ref, s.ny)) else {
        return Check::unmeasurable(claim, format!("{}: no summary", run.plan.name));
    };
    let axis = (ny as f64 - 1.0) / 2.0;
    let mut rel = Vec::new();
    let mut noise = Vec::new();
    let mut nums = vec![n("t", t)];
    let mut text = Vec::new();
    for (k, c) in tr.iter().enumerate() {
        let (Some(u), Some(x), Some(y)) = (at(c.s, t, U), at(c.s, t, X), at(c.s, t, |s| s.y))
        else {
            return Check::unmeasurable(claim, "a capsule has no sample at that time");
        };
        let Some(noc) = noc_speed(study, run, t, [x * d, axis + y * d]).map(|v| v / umax) else {
            return Check::unmeasurable(claim, format!("no baseline field at t* = {t:.2}"));
        };
        let sig = c.channel_fit(U).map_or(f64::NAN, |f| f.sigma);
        text.push(format!(
            "capsule {}: {u:.4} against {noc:.4} (noise {sig:.1e})",
            k + 1
        ));
        nums.extend([
            n(&format!("c{}_u", k + 1), u),
            n(&format!("c{}_noc", k + 1), noc),
        ]);
        rel.push(u - noc);
        noise.push(sig);
    }
    if noise.iter().any(|s| !s.is_finite()) {
        return Check::unmeasurable(claim, "a capsule has no channel phase to measure its noise");
    }
    Check::made(
        claim,
        format!("u_cm,x/u_max at t* = {t:.2} against the baseline's u_x/u_max at the capsule centre: {}", text.join("; ")),
        nums,
        faster_than_noc(&rel, &noise),
    )
}

/// Growth of the delays of capsules 1 and 2 behind capsule 3 over [x0, x1], and the
/// noise of those delays in the channel: ((growth31, noise31), (growth32, noise32)).
type Growth = ((f64, f64), (f64, f64));

fn delay_growth(tr: &[Trace], x0: f64, x1: f64, ch: (f64, f64)) -> Option<Growth> {
    let one = |k: usize| -> Option<(f64, f64)> {
        let g = delay(&tr[2], &tr[k], x1)? - delay(&tr[2], &tr[k], x0)?;
        let pts: Option<Vec<(f64, f64)>> = grid(ch.0, ch.1, 40)
            .map(|x| Some((x, delay(&tr[2], &tr[k], x)?)))
            .collect();
        let (_, _, sigma) = line(&pts?)?;
        Some((g, sigma))
    };
    Some((one(0)?, one(1)?))
}

/// A range of positions x/d: (from, to).
type Span = (f64, f64);

/// Reservoir positions (after every capsule's ejection) and the channel positions
/// every capsule passed, for the train `tr`; Err when too short.
fn ranges(tr: &[Trace]) -> Result<(Span, Span), String> {
    let lc = tr[0].lc.ok_or("no step")?;
    let refs: Vec<&Trace> = tr.iter().collect();
    let (x0, x1) = common_x(&refs);
    let xr = tr[0].x_ejected().ok_or("no step")?;
    let xc = lc - STEP_MARGIN - 0.5 * tr[0].rd;
    if x1 < xr + 0.5 {
        return Err(format!(
            "{}: capsule 1 ends at x_cm = {x1:.2} d; {:.2} d needed (0.5 d past its ejection)",
            tr[0].name(),
            xr + 0.5
        ));
    }
    if xc - x0 < 0.5 {
        return Err(format!("{}: channel positions every capsule passed after the start-up ({x0:.2}-{xc:.2} d) shorter than 0.5 d", tr[0].name()));
    }
    Ok(((xr, x1), (x0, xc)))
}

/// The l/d = 5, r/d = 0.75 train with its reservoir and channel position ranges.
fn train_075(study: &Study) -> Result<(Vec<Trace<'_>>, Span, Span), String> {
    let tr = train(study, 5.0, 0.75)?;
    let (res, ch) = ranges(&tr)?;
    Ok((tr, res, ch))
}

fn leader(study: &Study) -> Check {
    let claim = "l/d = 5, r/d = 0.75: capsule 3 faster at equal x in the reservoir, drawing away: the delays of capsules 1 and 2 behind it grow over the reservoir positions all three passed, beyond 3 sigmas of those delays' channel scatter";
    let (tr, res, ch) = match train_075(study) {
        Ok(t) => t,
        Err(e) => return Check::unmeasurable(claim, e),
    };
    let Some(((g31, s31), (g32, s32))) = delay_growth(&tr, res.0, res.1, ch) else {
        return Check::unmeasurable(claim, "a capsule does not pass the positions compared");
    };
    let u_eq: Vec<f64> = tr
        .iter()
        .map(|t| {
            mean(
                &grid(res.0, res.1, 40)
                    .filter_map(|x| at_x(t.s, x, U))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    Check::made(
        claim,
        format!(
            "over x = {:.2}-{:.2} d the delay behind capsule 3 grew by {g31:.3} t* for capsule 1 (noise {s31:.1e}), {g32:.3} t* for capsule 2 (noise {s32:.1e}); mean u_cm,x/u_max at equal x: {:.4}, {:.4}, {:.4} (capsules 1, 2, 3)",
            res.0, res.1, u_eq[0], u_eq[1], u_eq[2]
        ),
        vec![n("growth31", g31), n("noise31", s31), n("growth32", g32), n("noise32", s32), n("u1", u_eq[0]), n("u2", u_eq[1]), n("u3", u_eq[2])],
        g31 > NOISE_K * s31 && g32 > NOISE_K * s32,
    )
}

fn stretch_most(study: &Study) -> Check {
    let claim = "l/d = 5, r/d = 0.75: capsule 1's largest |stretch| over the positions all three passed (channel, ejection, reservoir) above the others' by more than 3 channel-noise sigmas";
    let (tr, res, ch) = match train_075(study) {
        Ok(t) => t,
        Err(e) => return Check::unmeasurable(claim, e),
    };
    let (x0, x1) = (ch.0, res.1);
    let peak: Vec<f64> = tr
        .iter()
        .map(|t| {
            t.s.iter()
                .filter(|p| p.x >= x0 && p.x <= x1)
                .map(|p| p.stretch.abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let noise = tr
        .iter()
        .filter_map(|t| t.channel_fit(S).map(|f| f.sigma))
        .fold(0.0, f64::max);
    let margin = peak[0] - peak[1].max(peak[2]);
    Check::made(
        claim,
        format!("largest |stretch| over x = {x0:.2}-{x1:.2} d: {:.3e}, {:.3e}, {:.3e} (capsules 1, 2, 3); capsule 1's margin {margin:.2e} against 3 x noise {:.2e}", peak[0], peak[1], peak[2], NOISE_K * noise),
        vec![n("peak1", peak[0]), n("peak2", peak[1]), n("peak3", peak[2]), n("margin", margin), n("noise", noise)],
        margin > NOISE_K * noise,
    )
}

/// Non-monotone variation of f over the samples at x0 <= x <= x1: its total variation
/// less its net change, after a moving average over the viscous time (+-0.1 t*). A
/// monotone trace (a plain fall) gives 0; each swing of an oscillation adds twice its
/// amplitude.
pub fn wobble(t: &Trace, f: super::Get, x0: f64, x1: f64) -> f64 {
    let v: Vec<f64> = smooth(t.s, f, VISCOUS_T)
        .into_iter()
        .zip(t.s)
        .filter(|(_, p)| p.x >= x0 && p.x <= x1)
        .map(|(m, _)| m.1)
        .collect();
    if v.len() < 2 {
        return 0.0;
    }
    let tv: f64 = v.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
    tv - (v[v.len() - 1] - v[0]).abs()
}

/// Strictly decreasing from capsule 3 to capsule 1.
pub fn three_most(v: &[f64]) -> bool {
    v.len() == 3 && v[2] > v[1] && v[1] > v[0]
}

fn oscillations(study: &Study) -> Check {
    let claim = "l/d = 5, r/d = 0.75: oscillations of u_cm,x and of the stretch, over the reservoir positions all three passed (each after its own ejection), largest for capsule 3 and smallest for capsule 1";
    let (tr, res, _) = match train_075(study) {
        Ok(t) => t,
        Err(e) => return Check::unmeasurable(claim, e),
    };
    let ou: Vec<f64> = tr.iter().map(|t| wobble(t, U, res.0, res.1)).collect();
    let os: Vec<f64> = tr.iter().map(|t| wobble(t, S, res.0, res.1)).collect();
    let spans: Vec<f64> = tr
        .iter()
        .map(|t| t.t_at_x(res.1).unwrap_or(t.t_end()) - t.t_at_x(res.0).unwrap_or(0.0))
        .collect();
    if spans.iter().any(|s| *s < MIN_SPAN) {
        return Check::unmeasurable(
            claim,
            format!(
                "a capsule spends under {MIN_SPAN} t* in x = {:.2}-{:.2} d",
                res.0, res.1
            ),
        );
    }
    Check::made(
        claim,
        format!(
            "non-monotone variation (total variation less net change, after a +-{VISCOUS_T} t* moving average) over x = {:.2}-{:.2} d: u_cm,x {:.2e}, {:.2e}, {:.2e}; stretch {:.2e}, {:.2e}, {:.2e} (capsules 1, 2, 3)",
            res.0, res.1, ou[0], ou[1], ou[2], os[0], os[1], os[2]
        ),
        vec![n("osc_u1", ou[0]), n("osc_u2", ou[1]), n("osc_u3", ou[2]), n("osc_s1", os[0]), n("osc_s2", os[1]), n("osc_s3", os[2])],
        three_most(&ou) && three_most(&os),
    )
}

/// The train's effect at (ld, rd): rms over x in [x0, x1] and over the three
/// capsules of u_cm,x(train) - u_cm,x(single) at equal x, and the noise it is judged
/// against (the rms over capsules of the sum of both traces' channel noise).
fn effect(
    study: &Study,
    ld: f64,
    rd: f64,
    xr: Option<(f64, f64)>,
) -> Result<(f64, f64, (f64, f64)), String> {
    let tr = train(study, ld, rd)?;
    let single = trace(study, ld, rd, 1, 0)?;
    let mut refs: Vec<&Trace> = tr.iter().collect();
    refs.push(&single);
    let (x0, x1) = xr.unwrap_or_else(|| common_x(&refs));
    let xe = tr[0].x_ejected().ok_or("no step")?;
    if x1 < xe + 0.5 {
        return Err(format!(
            "{}: positions to x_cm = {x1:.2} d; {:.2} d needed (0.5 d past the ejection)",
            tr[0].name(),
            xe + 0.5
        ));
    }
    let sig_s = single
        .channel_fit(U)
        .ok_or_else(|| format!("{}: no channel phase", single.name()))?
        .sigma;
    let (mut e2, mut s2) = (0.0, 0.0);
    for t in &tr {
        let d: Vec<f64> = grid(x0, x1, 80)
            .filter_map(|x| Some((at_x(t.s, x, U)? - at_x(single.s, x, U)?).powi(2)))
            .collect();
        e2 += mean(&d);
        let sig = t
            .channel_fit(U)
            .ok_or_else(|| format!("{}: no channel phase", t.name()))?
            .sigma;
        s2 += (sig + sig_s).powi(2);
    }
    Ok(((e2 / 3.0).sqrt(), (s2 / 3.0).sqrt(), (x0, x1)))
}

pub fn small_and_width(study: &Study) -> Vec<Check> {
    let mut checks = Vec::new();
    let claim = "r/d = 0.25: the train's effect (rms over x of u_cm,x(train) - u_cm,x(single) at equal x) within 3 noise sigmas, and smaller than at r/d = 0.75, at l/d = 2.5 and 5";
    let mut text = Vec::new();
    let mut nums = Vec::new();
    let mut pass = Some(true);
    for ld in [2.5, 5.0] {
        match (effect(study, ld, 0.25, None), effect(study, ld, 0.75, None)) {
            (Ok((es, ns, xr)), Ok((el, _, _))) => {
                text.push(format!("l/d = {ld} (x = {:.2}-{:.2} d): {es:.2e} u_max at r/d = 0.25 (3 x noise {:.2e}), {el:.2e} at r/d = 0.75", xr.0, xr.1, NOISE_K * ns));
                nums.extend([
                    n(&format!("ld{ld}_rd025"), es),
                    n(&format!("ld{ld}_rd025_noise"), ns),
                    n(&format!("ld{ld}_rd075"), el),
                ]);
                pass = pass.map(|p| p && es <= NOISE_K * ns && es < el);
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
    let claim = "beyond a given l/d the reservoir width has no noticeable influence: the train's effect changes less between l/d = 2.5 and 5 (at each r/d) than between r/d = 0.25 and 0.75 (at each l/d), over the positions both l/d share";
    let mut table = Vec::new();
    let got: Result<(), String> = (|| {
        // one x range for every run compared
        let mut x0 = f64::NEG_INFINITY;
        let mut x1 = f64::INFINITY;
        for ld in [2.5, 5.0] {
            for rd in RDS {
                let (_, _, r) = effect(study, ld, rd, None)?;
                x0 = x0.max(r.0);
                x1 = x1.min(r.1);
            }
        }
        for ld in [2.5, 5.0] {
            for rd in RDS {
                table.push((ld, rd, effect(study, ld, rd, Some((x0, x1)))?.0));
            }
        }
        Ok(())
    })();
    checks.push(match got {
        Err(e) => Check::unmeasurable(claim, e),
        Ok(()) => {
            let e = |ld: f64, rd: f64| table.iter().find(|t| t.0 == ld && t.1 == rd).map_or(f64::NAN, |t| t.2);
            let by_ld = max_of(&RDS.map(|rd| (e(2.5, rd) - e(5.0, rd)).abs()));
            let by_rd = [2.5, 5.0].map(|ld| (e(ld, 0.75) - e(ld, 0.25)).abs()).into_iter().fold(f64::INFINITY, f64::min);
            Check::made(
                claim,
                format!("train effect (l/d, r/d): {}; largest change with l/d {by_ld:.2e}, smallest change with r/d {by_rd:.2e}", table.iter().map(|t| format!("({}, {}) {:.2e}", t.0, t.1, t.2)).collect::<Vec<_>>().join(", ")),
                vec![n("by_ld", by_ld), n("by_rd", by_rd)],
                by_ld < by_rd,
            )
        }
    });
    checks
}

#[cfg(test)]
mod tests {
    use super::super::testutil::{self as tu, Cap, LC};
    use super::*;

    #[test]
    fn against_noc_needs_the_papers_signs_beyond_the_noise() {
        let noise = [1e-3; 3];
        assert!(faster_than_noc(&[-0.01, 0.02, 0.03], &noise));
        assert!(!faster_than_noc(&[0.01, 0.02, 0.03], &noise));
        // a difference within 3 sigmas does not count
        assert!(!faster_than_noc(&[-0.01, 0.002, 0.03], &noise));
    }

    /// A train at (ld, rd) from x = 1, 2, 3 (capsule 1 trailing), each following the
    /// same field u(x) plus its own reservoir offset, an oscillation of period 1 t*
    /// (amplitude `wig` in u, a hundredth of it in the stretch), and a stretch peak.
    fn train_run(ld: f64, rd: f64, offset: [f64; 3], wig: [f64; 3], s_peak: [f64; 3]) -> RunData {
        let u: Vec<Box<dyn Fn(f64, f64) -> f64>> = (0..3)
            .map(|k| {
                let (o, a) = (offset[k], wig[k]);
                Box::new(move |t: f64, x: f64| {
                    tu::fall(x, LC, 0.2, tu::u_ch(rd), 1.0 / ld + 0.02)
                        + o * tu::fall(x, LC, 0.2, 0.0, 1.0)
                        + tu::wiggle(t + k as f64, 1e-4)
                        + a * (std::f64::consts::TAU * t).sin()
                }) as Box<dyn Fn(f64, f64) -> f64>
            })
            .collect();
        let s: Vec<Box<dyn Fn(f64, f64) -> f64>> = (0..3)
            .map(|k| {
                let (p, a) = (s_peak[k], wig[k]);
                Box::new(move |t: f64, x: f64| {
                    1e-4 + tu::bump(x, LC + 0.4, 0.15, p)
                        + tu::wiggle(t + 2.0 * k as f64, 1e-7)
                        + 0.01 * a * (std::f64::consts::TAU * t).sin()
                }) as Box<dyn Fn(f64, f64) -> f64>
            })
            .collect();
        let caps: Vec<Cap> = (0..3)
            .map(|k| Cap {
                x0: 1.0 + k as f64,
                u: &*u[k],
                stretch: &*s[k],
            })
            .collect();
        tu::run(ld, rd, &caps, 30.0)
    }

    fn single_run(ld: f64, rd: f64) -> RunData {
        let u = move |t: f64, x: f64| {
            tu::fall(x, LC, 0.2, tu::u_ch(rd), 1.0 / ld + 0.02) + tu::wiggle(t + 7.0, 1e-4)
        };
        tu::run(
            ld,
            rd,
            &[Cap {
                x0: 1.0,
                u: &u,
                stretch: &|_, _| 1e-4,
            }],
            30.0,
        )
    }

    #[test]
    fn leader_and_stretch_most_pass_and_fail() {
        let w = [1e-4; 3];
        let good = tu::study(vec![train_run(
            5.0,
            0.75,
            [0.0, 0.0, 0.02],
            w,
            [3e-3, 2e-3, 1e-3],
        )]);
        let c = three_capsules(&good);
        assert_eq!(c[0].pass, None, "no baseline: {}", c[0].reason);
        assert_eq!(c[1].pass, Some(true), "{}", c[1].measured);
        assert_eq!(c[2].pass, Some(true), "{}", c[2].measured);
        let bad = tu::study(vec![train_run(
            5.0,
            0.75,
            [0.0, 0.0, -0.02],
            w,
            [1e-3, 2e-3, 3e-3],
        )]);
        let c = three_capsules(&bad);
        assert_eq!(c[1].pass, Some(false), "{}", c[1].measured);
        assert_eq!(c[2].pass, Some(false), "{}", c[2].measured);
    }

    #[test]
    fn oscillations_strongest_for_capsule_3() {
        let p = [1e-3; 3];
        let run =
            |w: [f64; 3]| three_capsules(&tu::study(vec![train_run(5.0, 0.75, [0.0; 3], w, p)]));
        let c = &run([2e-3, 4e-3, 6e-3])[3];
        assert_eq!(c.pass, Some(true), "{}", c.measured);
        let c = &run([6e-3, 4e-3, 2e-3])[3];
        assert_eq!(c.pass, Some(false), "{}", c.measured);
    }

    /// Trains and single capsules at both l/d; the trains' reservoir offset at (ld, rd)
    /// from `off`.
    fn width_study(off: fn(f64, f64) -> f64) -> Study {
        let mut runs = Vec::new();
        for ld in [2.5, 5.0] {
            for rd in RDS {
                let o = off(ld, rd);
                runs.push(train_run(ld, rd, [o, o, o], [1e-4; 3], [1e-3; 3]));
                runs.push(single_run(ld, rd));
            }
        }
        tu::study(runs)
    }

    #[test]
    fn small_capsules_and_width_pass_and_fail() {
        let c = small_and_width(&width_study(
            |_, rd| if rd == 0.25 { 0.0 } else { 0.04 * rd },
        ));
        assert_eq!(c[0].pass, Some(true), "{}", c[0].measured);
        assert_eq!(c[1].pass, Some(true), "{}", c[1].measured);
        // a perceptible effect at r/d = 0.25, and one that depends on l/d more than on r/d
        let c = small_and_width(&width_study(|ld, _| if ld == 2.5 { 0.1 } else { 0.01 }));
        assert_eq!(c[0].pass, Some(false), "{}", c[0].measured);
        assert_eq!(c[1].pass, Some(false), "{}", c[1].measured);
    }
}
