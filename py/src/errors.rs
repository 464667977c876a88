//! The Python exceptions of pmet and the one mapping of core errors onto them.

use pmet_env::PmetError as CoreError;
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

// The exception classes are defined in Python (`pmet.errors`), where `ScenarioError` and
// `InvalidArgumentError` can subclass both `PmetError` and `ValueError`; these are their
// handles, imported on first use.
pyo3::import_exception!(pmet.errors, PmetError);
pyo3::import_exception!(pmet.errors, ScenarioError);
pyo3::import_exception!(pmet.errors, InvalidArgumentError);
pyo3::import_exception!(pmet.errors, SimulationError);
pyo3::import_exception!(pmet.errors, PerceptionError);
pyo3::import_exception!(pmet.errors, InternalError);
pyo3::import_exception!(pmet.errors, ServerError);
pyo3::import_exception!(pmet.errors, AuthenticationError);
pyo3::import_exception!(pmet.errors, PermissionDeniedError);

/// Map a core error to its Python exception: the one place where this happens.
pub fn to_py(e: CoreError) -> PyErr {
    let msg = e.to_string();
    match e {
        CoreError::Scenario { .. } | CoreError::UnknownScenario { .. } => {
            ScenarioError::new_err(msg)
        }
        CoreError::InvalidArgument { .. } => InvalidArgumentError::new_err(msg),
        CoreError::Perception(_) => PerceptionError::new_err(msg),
        CoreError::Internal(_) => InternalError::new_err(msg),
        _ => SimulationError::new_err(msg),
    }
}

/// Map a server error to its Python exception.
pub fn server_to_py(e: pmet_server::ServerError) -> PyErr {
    match e {
        pmet_server::ServerError::Env(e) => to_py(e),
        pmet_server::ServerError::Config(_) => InvalidArgumentError::new_err(e.to_string()),
        other => ServerError::new_err(other.to_string()),
    }
}

/// Run `f` without the GIL, turning a Rust panic into an InternalError.
pub fn guarded<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> pmet_env::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|p| {
            let what = pmet_env::error::panic_message(p.as_ref());
            InternalError::new_err(format!("internal error (Rust panic): {what}"))
        })?
        .map_err(to_py)
}

/// The InvalidArgumentError for an index out of range.
pub fn index_error(name: &str, index: usize, len: usize) -> PyErr {
    InvalidArgumentError::new_err(format!(
        "invalid argument `{name}` = {index}: must be below {len}"
    ))
}

/// Register the exception classes on the module (re-exported from `pmet.errors`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PmetError", py.get_type::<PmetError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add(
        "InvalidArgumentError",
        py.get_type::<InvalidArgumentError>(),
    )?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("PerceptionError", py.get_type::<PerceptionError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("ServerError", py.get_type::<ServerError>())?;
    // raised by the HTTP client (`pmet.envs.remote.Client`) for a 401 and a 403; re-exported so
    // that every class of `pmet.errors` is also `pmet._core`'s
    m.add("AuthenticationError", py.get_type::<AuthenticationError>())?;
    m.add(
        "PermissionDeniedError",
        py.get_type::<PermissionDeniedError>(),
    )?;
    Ok(())
}
