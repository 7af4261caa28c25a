//! Error type of the eWave module.

use thiserror::Error;

/// Errors reported by the eWave solver. Invalid inputs are rejected here
/// rather than propagated into the fields.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EwaveError {
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(&'static str),
    /// A time step that is negative, NaN or infinite.
    #[error("invalid time step {0} s (must be finite and >= 0)")]
    InvalidTimeStep(f64),
    /// An input contained NaN or infinity.
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// A field of the wrong length was supplied.
    #[error("size mismatch: expected {expected} values, got {actual}")]
    SizeMismatch {
        /// Expected number of values (`n * n`).
        expected: usize,
        /// Number of values supplied.
        actual: usize,
    },
}
