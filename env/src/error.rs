//! The one error type of `pmet-env`.

use thiserror::Error;

/// Everything that can go wrong in `pmet-env`. Each variant names the offending field or
/// argument and carries the value, so a caller (or the Python user) sees what to fix.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PmetError {
    /// A scenario file or value failed to parse or validate. `field` is a dotted path such as
    /// `object.support.regions[1].mu`.
    #[error("scenario {scenario:?}: field `{field}`: {message}")]
    Scenario {
        /// Scenario name or path.
        scenario: String,
        /// Dotted path of the offending field (`.` for the document root).
        field: String,
        /// What is wrong, including the value.
        message: String,
    },
    /// No shipped scenario has this name and no file exists at this path.
    #[error("unknown scenario {name:?}: not a shipped scenario ({known}) and not a readable file: {reason}")]
    UnknownScenario {
        /// Name or path asked for.
        name: String,
        /// Comma-separated list of shipped scenario names.
        known: String,
        /// Why the path could not be read.
        reason: String,
    },
    /// An argument of an API call is out of range or not finite.
    #[error("invalid argument `{field}` = {value}: {reason}")]
    InvalidArgument {
        /// Argument name, e.g. `length` or `direction`.
        field: String,
        /// The value as given, formatted.
        value: String,
        /// What the valid range is.
        reason: String,
    },
    /// Numerical failure inside the physics (non-finite state, the tip out of the arm's reach).
    /// The world is left as it was before the call that failed.
    #[error("simulation diverged: {0}")]
    Diverged(String),
    /// The robot's perception failed: the workspace scan found no object, contour following lost
    /// the object or did not close its loop, or the shape fit or the localization did not
    /// converge or explains the cloud badly. A failure of the simulated robot, not of the
    /// numerics: the task redraws the table when an acquisition fails so.
    #[error("perception failed: {0}")]
    Perception(String),
    /// A fault inside pmet that no input caused: a thread pool that could not start, an image
    /// that could not be encoded.
    #[error("internal error: {0}")]
    Internal(String),
}

/// The message of a caught panic payload (for the fronts that turn panics into errors).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

/// Result alias of `pmet-env`.
pub type Result<T> = std::result::Result<T, PmetError>;

impl PmetError {
    pub(crate) fn arg(field: &str, value: impl std::fmt::Debug, reason: impl Into<String>) -> Self {
        PmetError::InvalidArgument {
            field: field.to_string(),
            value: format!("{value:?}"),
            reason: reason.into(),
        }
    }
}
