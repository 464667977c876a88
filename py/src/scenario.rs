//! Scenarios across the boundary. A scenario's plain form is its file's: the JSON data model
//! (dicts in field order, lists, numbers, strings), so a dict from `pmet.load_scenario` equals
//! `json.load` of the file with every default written out. They come in as such dicts (or as
//! a shipped name or a path) and go out as them, with no JSON text in between.

use crate::convert::to_py;
use crate::errors::{guarded, to_py as err, InternalError};
use pmet_env::Scenario;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

/// A scenario argument: a shipped name or a path (loaded and validated later, off the GIL), or
/// a scenario dict (its fields read now, while the GIL is held; validated later).
pub enum ScenarioArg {
    /// A shipped name or a JSON file's path.
    Named(String),
    /// Fields read from a dict, not yet validated.
    Given(Box<Scenario>),
}

impl ScenarioArg {
    /// From a `str` or a `dict`; a dict is named in errors by its `name` when that is a
    /// string, else `<dict>` (a `name` of another type is then itself a bad field).
    pub fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(s) = obj.cast::<PyString>() {
            return Ok(ScenarioArg::Named(s.to_str()?.to_string()));
        }
        let Ok(d) = obj.cast::<PyDict>() else {
            return Err(crate::errors::InvalidArgumentError::new_err(format!(
                "invalid argument `scenario` = {}: expected a scenario name, a path or a dict",
                obj.repr()?
            )));
        };
        let origin = match d.get_item("name")? {
            Some(n) if n.is_instance_of::<PyString>() => n.extract::<String>()?,
            _ => "<dict>".to_string(),
        };
        let mut de = pythonize::Depythonizer::from_object(obj);
        Scenario::parse(&mut de, &origin)
            .map(|sc| ScenarioArg::Given(Box::new(sc)))
            .map_err(err)
    }

    /// The validated scenario (no GIL needed).
    pub fn resolve(self) -> pmet_env::Result<Scenario> {
        match self {
            ScenarioArg::Named(name) => Scenario::load(&name),
            ScenarioArg::Given(sc) => {
                sc.validate()?;
                Ok(*sc)
            }
        }
    }
}

/// A scenario as its plain (JSON data model) form.
pub fn scenario_to_py<'py>(py: Python<'py>, sc: &Scenario) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(sc)
        .map_err(|e| InternalError::new_err(format!("internal error (scenario form): {e}")))?;
    to_py(py, &value)
}

/// Names of the shipped scenarios.
#[pyfunction]
pub fn shipped_scenarios() -> Vec<&'static str> {
    Scenario::shipped_names()
}

/// Validate a scenario (a shipped name, a path or a dict); returns it as a dict with every
/// default written out.
#[pyfunction]
pub fn load_scenario<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let arg = ScenarioArg::from_py(scenario)?;
    let sc = guarded(py, move || arg.resolve())?;
    scenario_to_py(py, &sc)
}
