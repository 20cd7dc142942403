//! The run driver: checkpoint and resume, the last good state, only the effects a scene
//! calls for. One binary for the concept: cargo builds and links each test binary on
//! its own.

#[path = "../support/mod.rs"]
mod support;

mod effects_off;
mod resume;
mod snapshot;
