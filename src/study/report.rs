//! Report stub (replaced by the report builder on merge).
use super::Manifest;
/// Files the report wrote.
pub struct ReportOutcome {
    /// Paths written.
    pub written: Vec<std::path::PathBuf>,
}
/// Why the report failed.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ReportError(pub String);
/// Build the report of the study in `out` (stub: writes nothing).
pub fn build(_out: &std::path::Path, _manifest: &Manifest) -> Result<ReportOutcome, ReportError> {
    Ok(ReportOutcome {
        written: Vec::new(),
    })
}
