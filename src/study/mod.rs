//! The paper's study in one command: plan the runs (one baseline per distinct fluid
//! problem, then the capsule runs), run them, and build the relative fields, the
//! figures and the report of findings.

pub mod animate;
pub mod checks;
pub mod data;
pub mod figures;
pub mod findings;
pub mod manifest;
pub mod relative;
pub mod render;
pub mod report;
