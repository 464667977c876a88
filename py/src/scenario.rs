//! Scenario loading and validation (scenarios cross as JSON text: they are files).

use crate::errors::{guarded, to_py};
use pmet_env::Scenario;
use pyo3::prelude::*;

/// A scenario from JSON text when given, else by shipped name or path.
pub fn scenario_from(name: &str, text: Option<&str>) -> pmet_env::Result<Scenario> {
    match text {
        Some(t) => Scenario::from_json(t, name),
        None => Scenario::load(name),
    }
}

/// Names of the shipped scenarios.
#[pyfunction]
pub fn shipped_scenarios() -> Vec<&'static str> {
    Scenario::shipped_names()
}

/// Validate scenario JSON text; returns it normalised (defaults written out).
#[pyfunction]
#[pyo3(signature = (text, origin="<json>"))]
pub fn validate_scenario(text: &str, origin: &str) -> PyResult<String> {
    Scenario::from_json(text, origin)
        .map(|s| s.to_json())
        .map_err(to_py)
}

/// Load a shipped scenario by name (or a file by path) and return its normalised JSON.
#[pyfunction]
pub fn load_scenario(py: Python<'_>, name: &str) -> PyResult<String> {
    let name = name.to_string();
    guarded(py, move || Scenario::load(&name).map(|s| s.to_json()))
}
