//! Scene files: parsing, validation, the keys of the optional effects. One binary for
//! the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod effects;
mod parse;
