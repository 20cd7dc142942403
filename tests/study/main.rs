//! The paper's study: its plan, steady states, the report and its files. One binary for
//! the concept: cargo builds and links each test binary on its own.

#[path = "../support/mod.rs"]
mod support;

mod plan;
mod report;
mod report_io;
mod steady;
