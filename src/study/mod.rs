//! The paper's study in one command: plan the runs (one baseline per distinct fluid
//! problem, then the capsule runs), run them, and build the relative fields, the
//! figures and the report of findings.

pub mod manifest;
