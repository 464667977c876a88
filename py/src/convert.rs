//! The one schema across the boundary: Rust results and infos cross as the plain Python objects
//! of their serde form (dicts in field order, lists, tuples, None, str, numbers: the structure
//! the server sends as JSON), and settings come in as dicts of the same form. Adding a field to
//! a result or settings type therefore needs no edit here; `pmet._schema` turns poses and
//! point lists into numpy arrays, for the local and the remote env alike.

use crate::errors::{InternalError, InvalidArgumentError};
use pmet_env::geometry::{v2, V2};
use pmet_env::Pose;
use pyo3::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A serde value as plain Python objects.
pub fn to_py<'py, T: Serialize + ?Sized>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, v)
        .map_err(|e| InternalError::new_err(format!("internal error (conversion to Python): {e}")))
}

/// Settings from a Python dict of their fields (missing ones default; None: all defaults). A
/// bad value is an InvalidArgumentError "{what}: field `NAME`: WHY", an unknown field one
/// "{what}: unknown field `NAME`, expected one of ...".
pub fn settings<T: DeserializeOwned + Default>(
    obj: Option<&Bound<'_, PyAny>>,
    what: &str,
) -> PyResult<T> {
    match obj {
        None => Ok(T::default()),
        Some(o) if o.is_none() => Ok(T::default()),
        Some(o) => {
            let mut de = pythonize::Depythonizer::from_object(o);
            serde_path_to_error::deserialize(&mut de).map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner();
                InvalidArgumentError::new_err(match path.as_str() {
                    "" | "." => format!("{what}: {inner}"),
                    _ => format!("{what}: field `{path}`: {inner}"),
                })
            })
        }
    }
}

/// `(x, y, theta)` as a pose.
pub fn pose(p: (f64, f64, f64)) -> Pose {
    Pose::new(p.0, p.1, p.2)
}

/// `[[x, y], ...]` as points.
pub fn points(v: Vec<[f64; 2]>) -> Vec<V2> {
    v.into_iter().map(|p| v2(p[0], p[1])).collect()
}
