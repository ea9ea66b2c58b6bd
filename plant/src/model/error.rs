//! What can go wrong writing or preparing a model.

use super::floorplan::PlanError;

/// A model that cannot be written or prepared.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The plan failed validation.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// A [`ModelSpec`](super::ModelSpec) field is out of range.
    #[error("model spec: {field} {message}")]
    Spec {
        /// The bad field, e.g. `run_period.end_day`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// ExpandObjects could not be run or failed.
    #[error("ExpandObjects failed: {0}")]
    Expand(String),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}
