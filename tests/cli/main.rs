//! The binary: bad input, limits, errors and long runs through `capflow`. One binary
//! for the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod bad_input;
mod errors;
mod limits;
#[cfg(unix)] // sends signals with libc::kill
mod runs;
