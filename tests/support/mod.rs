//! Helpers shared by the test binaries: scenes from text, and per concept the
//! helpers of the binary-driving tests ([`cli`]), the CPU tests ([`cpu`]), the GPU
//! tests ([`gpu`]) and the hard cases ([`hard_cases`]).
#![allow(dead_code)]

pub mod cli;
pub mod cpu;
pub mod gpu;
pub mod hard_cases;

use capflow::scene::{self, Overrides, Resolved, SceneError};
use std::path::Path;

/// Parse and resolve scene text (as the file `test.toml`) with no overrides.
pub fn try_resolve(text: &str) -> Result<Resolved, SceneError> {
    let f = Path::new("test.toml");
    scene::resolve(scene::parse(text, f)?, f, &Overrides::default())
}

/// [`try_resolve`] of a scene that must resolve.
pub fn resolve(text: &str) -> Resolved {
    try_resolve(text).unwrap()
}
