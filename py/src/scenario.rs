//! Scenarios across the boundary. A scenario's plain form is its file's: the JSON data model
//! (dicts in field order, lists, numbers, strings), so a dict from `pmet.load_scenario` equals
//! `json.load` of the file with every default written out. They come in as such dicts (or as
//! a shipped name or a path) and go out as them, with no JSON text in between.

use crate::convert::to_py;
use crate::errors::{guarded, to_py as err, InternalError};
use pmet_env::suite::{self, Split, SuiteSplit, TableSource, Version};
use pmet_env::{Scenario, ValidScenario};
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

    /// The validated scenario (no GIL needed): a shipped name, a path, a generated table
    /// (`suite:SPLIT/INDEX`) or a dict; a whole split is an error.
    pub fn resolve(self) -> pmet_env::Result<ValidScenario> {
        match self {
            ScenarioArg::Named(name) => pmet_env::suite::load_scenario(&name),
            ScenarioArg::Given(sc) => ValidScenario::new(*sc),
        }
    }

    /// The validated table source (no GIL needed): a scenario as in [`Self::resolve`], or a
    /// whole suite split (`suite:SPLIT`) for a task to draw its trials' tables from.
    pub fn resolve_source(self) -> pmet_env::Result<TableSource> {
        match self {
            ScenarioArg::Named(name) => TableSource::load(&name),
            given => given.resolve().map(TableSource::from),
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

/// Split `split` (`train`, `validation`, `test`, `test-novel`) of suite version `version`.
fn suite_split(split: &str, version: u32) -> PyResult<SuiteSplit> {
    Ok(SuiteSplit {
        version: Version::from_number(version).map_err(err)?,
        split: Split::parse(split).map_err(err)?,
    })
}

/// Table `index` of suite split `split` (`train`, `validation`, `test`, `test-novel`) of suite
/// `version` (default 1): a dict of `name` (`suite:SPLIT/INDEX`, `suite@N:SPLIT/INDEX` for a
/// later version), `split`, `index`, `family`, `scenario` (its plain form), `measures` and
/// `redraws`. Ground truth: the evaluation harness reads it, agents never.
#[pyfunction]
#[pyo3(signature = (split, index, version = 1))]
pub fn suite_table<'py>(
    py: Python<'py>,
    split: &str,
    index: i64,
    version: u32,
) -> PyResult<Bound<'py, PyAny>> {
    let split = suite_split(split, version)?;
    let index = u32::try_from(index)
        .ok()
        .filter(|i| *i <= suite::MAX_INDEX)
        .ok_or_else(|| {
            err(pmet_env::PmetError::InvalidArgument {
                field: "index".into(),
                value: index.to_string(),
                reason: format!("must be an integer in 0..={}", suite::MAX_INDEX),
            })
        })?;
    let table = guarded(py, move || suite::generate(split, index))?;
    table_dict(py, &table, suite::table_name(split, index))
}

/// A generated table as the dict the Python side takes, its `name` set to `name`.
fn table_dict<'py, T: serde::Serialize>(
    py: Python<'py>,
    table: &T,
    name: String,
) -> PyResult<Bound<'py, PyAny>> {
    let mut value = serde_json::to_value(table)
        .map_err(|e| InternalError::new_err(format!("internal error (table form): {e}")))?;
    value["name"] = name.into();
    to_py(py, &value)
}

/// A private table of suite split `split` of suite `version` (default 1), drawn from the
/// 64-bit table `key` (an HMAC of the evaluator's key; `pmet eval --secret`): the same dict as
/// [`suite_table`]'s, with `index` None and `name` `suite[@N]:SPLIT/private`. Ground truth, as
/// every table is.
#[pyfunction]
#[pyo3(signature = (split, key, version = 1))]
pub fn suite_private_table<'py>(
    py: Python<'py>,
    split: &str,
    key: u64,
    version: u32,
) -> PyResult<Bound<'py, PyAny>> {
    let split = suite_split(split, version)?;
    let table = guarded(py, move || suite::generate_private(split, key))?;
    table_dict(py, &table, format!("{}/private", split.name()))
}

/// The suite's constants: `version` (the newest), `versions` (each version's
/// `min_moment_spread`), `splits`, `max_index`, `min_moment_spread` (version 1's),
/// `concavity_train_max`, `concavity_novel_min`, `max_draws`, `point_bins`.
#[pyfunction]
pub fn suite_info<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    let versions: serde_json::Map<String, serde_json::Value> = Version::ALL
        .iter()
        .map(|v| {
            (
                v.number().to_string(),
                serde_json::json!({ "min_moment_spread": v.min_moment_spread() }),
            )
        })
        .collect();
    let value = serde_json::json!({
        "version": suite::SUITE_VERSION,
        "versions": versions,
        "splits": Split::ALL.iter().map(|s| s.name()).collect::<Vec<_>>(),
        "max_index": suite::MAX_INDEX,
        "min_moment_spread": suite::MIN_MOMENT_SPREAD,
        "concavity_train_max": suite::CONCAVITY_TRAIN_MAX,
        "concavity_novel_min": suite::CONCAVITY_NOVEL_MIN,
        "max_draws": suite::MAX_DRAWS,
        "point_bins": pmet_env::task::SUITE_POINT_BINS,
    });
    to_py(py, &value)
}
