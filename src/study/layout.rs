//! The channel length L_c and the capsules' start the paper implies, from measured
//! capsule speeds (the inference is written out in docs/CHOICES.md), and the
//! capsule-speed model the plan uses to predict when a capsule run reaches the outlet.
//!
//! The paper gives neither L_c nor the start. Its times do: at t* = 5 the r/d = 0.5
//! capsule is still in the narrow channel and by t* = 10 in the reservoir (its Fig. 3,
//! l/d = 5), and the r/d = 0.75 capsule is injected at t* ~ 7.5 (l/d = 2.5 and 5).
//! With the start as close to the inlet as a three-capsule train 1 d apart allows
//! ([`START_OVER_D`]), the r/d = 0.75 centre reaches the channel end at t* = 7.5 when
//! L_c = start + 7.5 v(0.75).

/// Capsule r/d and its measured in-channel speed u_cm,x / u_max (dynamic coupling,
/// MLS, Ca = 1e-3, E_b = 0.05, d = 20 nodes, l/d = 5 with an 11 d channel, t* = 1-6;
/// the speed is constant to 3e-4 after t* = 0.05), measured with `capflow run`
/// (scenes in docs/CHOICES.md).
pub const CHANNEL_SPEED: [(f64, f64); 3] = [(0.25, 0.957), (0.5, 0.866), (0.75, 0.754)];

/// The paper's injection time of the r/d = 0.75 capsule (its centre at the channel end).
pub const INJECTION_T: f64 = 7.5;

/// Start of the (first) capsule's centre, in d from the inlet: the r/d = 0.75 capsule
/// keeps 0.125 d to the inlet, and a three-capsule train 1 d apart fits in the channel.
pub const START_OVER_D: f64 = 0.5;

/// In-channel speed over u_max of a capsule of diameter r/d, interpolated linearly in
/// the measured table (clamped at its ends).
pub fn channel_speed(r_over_d: f64) -> f64 {
    let t = &CHANNEL_SPEED;
    if r_over_d <= t[0].0 {
        return t[0].1;
    }
    for w in t.windows(2) {
        let ((a, ua), (b, ub)) = (w[0], w[1]);
        if r_over_d <= b {
            return ua + (ub - ua) * (r_over_d - a) / (b - a);
        }
    }
    t[t.len() - 1].1
}

/// The inferred channel length L_c / d: start + 7.5 v(0.75), to two decimals (6.16).
pub fn channel_length() -> f64 {
    ((START_OVER_D + INJECTION_T * channel_speed(0.75)) * 100.0).round() / 100.0
}

/// Predicted t* at which the leading capsule's centre reaches `x_stop` (in d):
/// in the channel at its measured speed, in the reservoir at the centreline speed of
/// the developed reservoir flow, u_max d / l (the flux (2/3) u_max d spread over the
/// height l). Measured at l/d = 2.5: 0.38-0.39 against 0.40; at l/d = 5 the capsules
/// still run 0.20-0.21 at t* = 20 against 0.20.
pub fn predicted_arrival(
    r_over_d: f64,
    x_front: f64,
    lc_over_d: f64,
    l_over_d: f64,
    x_stop: f64,
) -> f64 {
    let v = channel_speed(r_over_d);
    let lc = if l_over_d <= 1.0 + 1e-9 {
        f64::INFINITY
    } else {
        lc_over_d
    };
    if x_stop <= lc {
        return (x_stop - x_front).max(0.0) / v;
    }
    let t_in = (lc - x_front).max(0.0) / v;
    t_in + (x_stop - x_front.max(lc)) / (1.0 / l_over_d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inferred_channel_length_puts_the_injection_at_7_5() {
        assert_eq!(channel_length(), 6.16);
        let t = (channel_length() - START_OVER_D) / channel_speed(0.75);
        assert!((t - INJECTION_T).abs() < 0.02, "{t}");
        // at t* = 5 the r/d = 0.5 capsule, front included, is in the channel
        assert!(START_OVER_D + 5.0 * channel_speed(0.5) + 0.25 < channel_length());
    }

    #[test]
    fn arrival_model() {
        // straight channel: the channel speed throughout
        let t = predicted_arrival(0.5, 0.5, 6.16, 1.0, 2.5);
        assert!((t - 2.0 / 0.866).abs() < 1e-9);
        // l/d = 2.5: reservoir at 0.4 u_max after the channel end
        let t = predicted_arrival(0.75, 0.5, 6.16, 2.5, 6.86);
        assert!((t - (5.66 / 0.754 + 0.7 / 0.4)).abs() < 1e-9, "{t}");
    }
}
