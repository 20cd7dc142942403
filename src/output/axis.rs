//! Tick positions and labels shared by colour bars and plots: "nice" steps of 1, 2 or
//! 5 times a power of ten, labels with the fewest decimals that tell them apart, and
//! a common exponent ("1.5e-4") for very small or large values.

/// Nice tick values within [lo, hi], at most about `max_n` of them (at least 2 when
/// the interval is non-empty). Values within a hair of zero are snapped to 0.
pub fn nice_ticks(lo: f64, hi: f64, max_n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return if lo.is_finite() { vec![lo] } else { vec![] };
    }
    let max_n = max_n.max(2);
    let raw = (hi - lo) / (max_n - 1) as f64;
    let e = raw.log10().floor() as i32;
    let m = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .find(|m| times_pow10(*m, e) >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0);
    let step = times_pow10(m, e);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = times_pow10(k as f64 * m, e);
            if v.abs() < step * 1e-9 {
                0.0
            } else {
                v
            }
        })
        .collect()
}

/// m x 10^e, computed so that short decimals come out exact (3 x 10^-1 is 0.3, not
/// 0.30000000000000004).
pub fn times_pow10(m: f64, e: i32) -> f64 {
    if e >= 0 {
        m * 10f64.powi(e)
    } else {
        m / 10f64.powi(-e)
    }
}

/// Fewest decimals (0..=9) at which every value of `vals` is an integer multiple of
/// 10^-d, to a relative tolerance.
fn decimals(vals: &[f64]) -> usize {
    (0..=9)
        .find(|&d| {
            let f = 10f64.powi(d as i32);
            vals.iter().all(|v| {
                let x = v * f;
                (x - x.round()).abs() < 1e-6 * x.abs().max(1.0)
            })
        })
        .unwrap_or(9)
}

/// Labels for tick values (as from [`nice_ticks`]): plain decimals for magnitudes in
/// [1e-3, 1e5), otherwise a common exponent, e.g. `["0", "0.5e-4", "1.0e-4"]`.
pub fn format_ticks(ticks: &[f64]) -> Vec<String> {
    let mag = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if mag == 0.0 {
        return ticks.iter().map(|_| "0".to_string()).collect();
    }
    if (1e-3..1e5).contains(&mag) {
        let d = decimals(ticks);
        ticks.iter().map(|v| fixed(*v, d)).collect()
    } else {
        let e = mag.log10().floor() as i32;
        let f = 10f64.powi(e);
        let m: Vec<f64> = ticks.iter().map(|v| v / f).collect();
        let d = decimals(&m);
        m.iter()
            .map(|v| {
                if *v == 0.0 {
                    "0".to_string()
                } else {
                    format!("{}e{}", fixed(*v, d), e)
                }
            })
            .collect()
    }
}

/// `v` with `d` decimals, never "-0".
fn fixed(v: f64, d: usize) -> String {
    let s = format!("{:.*}", d, v);
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A short label for one value (legends, captions): 3 significant digits.
pub fn format_value(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&v.abs()) {
        let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        fixed(v, d)
    } else {
        format!("{:.2e}", v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_labels_short() {
        let t = nice_ticks(-1.0, 1.0, 5);
        assert_eq!(t, vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        assert_eq!(format_ticks(&t), vec!["-1.0", "-0.5", "0.0", "0.5", "1.0"]);
        let t = nice_ticks(0.0, 1.5e-4, 4);
        assert_eq!(format_ticks(&t), vec!["0", "0.5e-4", "1.0e-4", "1.5e-4"]);
        let t = nice_ticks(0.0, 20.0, 6);
        assert_eq!(format_ticks(&t), vec!["0", "5", "10", "15", "20"]);
        let t = nice_ticks(0.0, 1.0, 6);
        assert_eq!(
            format_ticks(&t),
            vec!["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
    }
}
