//! Colour maps and the value range a sequence of frames is drawn with.
//!
//! Two maps, both perceptually uniform (from the `colorous` crate): [`ColorMap::Viridis`]
//! for sequential quantities (|u|, u_x) and [`ColorMap::Diverging`] (ColorBrewer RdBu,
//! blue for negative, white at the middle, red for positive) for signed ones (u_y,
//! pressure). A [`Range`] is fixed for a whole sequence so frames compare; the
//! [`Range::fit`] helper picks one from a first field.

use serde::{Deserialize, Serialize};

use super::image::Rgb;

/// A colour map from [0, 1] to RGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorMap {
    /// Viridis (dark purple at 0, yellow at 1): sequential.
    Viridis,
    /// RdBu reversed: blue at 0, near-white at 0.5, red at 1: diverging.
    Diverging,
}

impl ColorMap {
    /// Colour at `t`, clamped to [0, 1].
    pub fn color(self, t: f64) -> Rgb {
        let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
        match self {
            ColorMap::Viridis => colorous::VIRIDIS.eval_continuous(t).as_array(),
            ColorMap::Diverging => colorous::RED_BLUE.eval_continuous(1.0 - t).as_array(),
        }
    }

    /// Whether the map is meant for signed data (centred on zero).
    pub fn is_diverging(self) -> bool {
        matches!(self, ColorMap::Diverging)
    }
}

/// A value range [lo, hi] mapped onto the colour map; values outside are clamped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Value drawn with the colour at 0.
    pub lo: f64,
    /// Value drawn with the colour at 1.
    pub hi: f64,
}

impl Range {
    /// The range [lo, hi]. A degenerate or inverted range is widened around lo so
    /// that [`Range::normalise`] stays finite.
    pub fn new(lo: f64, hi: f64) -> Self {
        if hi > lo {
            Self { lo, hi }
        } else {
            let w = if lo.abs() > 0.0 { lo.abs() * 1e-6 } else { 1.0 };
            Self {
                lo: lo - w,
                hi: lo + w,
            }
        }
    }

    /// The symmetric range [-m, m].
    pub fn symmetric(m: f64) -> Self {
        Self::new(-m.abs(), m.abs())
    }

    /// Position of `v` in the range, clamped to [0, 1] (NaN stays NaN).
    pub fn normalise(&self, v: f64) -> f64 {
        ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }

    /// A range for a sequence, fitted to a first field.
    ///
    /// Only finite values on fluid nodes (`solid[i]` false, or all nodes when `solid`
    /// is `None`) count. `clip` is the fraction of those nodes allowed to fall beyond
    /// each end (0 for the full range, 0.001 to ignore a few extreme nodes near a
    /// singular corner). With `symmetric` the range is [-m, m], m the (1 - clip)
    /// quantile of |v|; otherwise [lo, hi] from the clip and 1 - clip quantiles, with
    /// lo pulled down to 0 when the field is non-negative. Ends are rounded outwards to
    /// a nice value (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k). A field that is zero
    /// everywhere (a fluid at rest) gives [-1, 1] or [0, 1].
    pub fn fit(values: &[f64], solid: Option<&[bool]>, symmetric: bool, clip: f64) -> Self {
        let mut v: Vec<f64> = values
            .iter()
            .enumerate()
            .filter(|(i, x)| x.is_finite() && solid.is_none_or(|s| s.get(*i) != Some(&true)))
            .map(|(_, x)| *x)
            .collect();
        let clip = clip.clamp(0.0, 0.49);
        if symmetric {
            for x in v.iter_mut() {
                *x = x.abs();
            }
            let m = quantile(&mut v, 1.0 - clip).unwrap_or(0.0);
            if m > 0.0 {
                Self::symmetric(nice_ceil(m))
            } else {
                Self::symmetric(1.0)
            }
        } else {
            let lo = quantile(&mut v, clip).unwrap_or(0.0);
            let hi = quantile(&mut v, 1.0 - clip).unwrap_or(0.0);
            let lo = if lo >= 0.0 { 0.0 } else { -nice_ceil(-lo) };
            let hi = if hi > 0.0 { nice_ceil(hi) } else { 0.0 };
            if hi > lo {
                Self::new(lo, hi)
            } else if lo < 0.0 {
                Self::new(lo, 0.0)
            } else {
                Self::new(0.0, 1.0)
            }
        }
    }
}

/// The q-quantile (nearest rank) of `v`, reordering it. None when empty.
fn quantile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*x)
}

/// The smallest value of {1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8} x 10^k not below `x` > 0.
pub fn nice_ceil(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return x;
    }
    let e = x.log10().floor() as i32;
    [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .iter()
        .map(|m| super::axis::times_pow10(*m, e))
        .find(|c| *c >= x * (1.0 - 1e-12))
        .unwrap_or(super::axis::times_pow10(10.0, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_rounds_out_and_ignores_solids() {
        let v = [0.0, 0.3, -0.7, 5.0];
        let solid = [false, false, false, true];
        let r = Range::fit(&v, Some(&solid), true, 0.0);
        assert_eq!((r.lo, r.hi), (-0.8, 0.8));
        let r = Range::fit(&v, Some(&solid), false, 0.0);
        assert_eq!((r.lo, r.hi), (-0.8, 0.3));
        let r = Range::fit(&[0.0, 0.93, 0.2], None, false, 0.0);
        assert_eq!((r.lo, r.hi), (0.0, 1.0));
        let r = Range::fit(&[0.0; 4], None, true, 0.0);
        assert_eq!((r.lo, r.hi), (-1.0, 1.0));
        assert_eq!(nice_ceil(1.7e-4), 2e-4);
    }

    #[test]
    fn diverging_is_blue_white_red() {
        let [r, _, b] = ColorMap::Diverging.color(0.0);
        assert!(b > r);
        let [r, _, b] = ColorMap::Diverging.color(1.0);
        assert!(r > b);
        let mid = ColorMap::Diverging.color(0.5);
        assert!(mid.iter().all(|c| *c > 230));
    }
}
