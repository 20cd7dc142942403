//! A fixed pseudo-random sequence for the library's tests (xorshift64; no dependency).

/// Uniform doubles in [0, 1) from `seed` (nonzero), the same sequence every run.
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
