//! Shape fit and localization on a given cloud (see `pmet.perception`).

use crate::convert::{points, pose, settings, to_py};
use crate::errors::{guarded, InvalidArgumentError};
use pmet_env::perception::{PerceptionConfig, ShapeModel};
use pmet_env::Pose;
use pyo3::prelude::*;

/// A model of the given control points only (what `localize` needs).
pub fn model_from_points(control_points: Vec<[f64; 2]>) -> PyResult<ShapeModel> {
    if control_points.len() < 3
        || control_points
            .iter()
            .any(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(InvalidArgumentError::new_err(format!(
            "invalid argument `control_points`: need at least 3 finite points, got {}",
            control_points.len()
        )));
    }
    Ok(ShapeModel {
        control_points,
        push_points: vec![],
        push_normals: vec![],
        acquisition_pose: Pose::default(),
        residual_rms: 0.0,
        evaluations: 0,
    })
}

/// Fit a shape model to a cloud (trace order, table frame); `config` a dict of
/// `PerceptionConfig` fields (missing ones default). Returns the `ShapeModel`.
#[pyfunction]
#[pyo3(signature = (cloud, config=None))]
pub fn fit_shape<'py>(
    py: Python<'py>,
    cloud: Vec<[f64; 2]>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: PerceptionConfig = settings(config, "invalid argument `config`")?;
    let cloud = points(cloud);
    let m = guarded(py, move || pmet_env::perception::fit_shape(&cloud, &cfg))?;
    to_py(py, &m)
}

/// Localize control points (model frame) against a cloud from an initial pose; returns the
/// `PoseEstimate`.
#[pyfunction]
#[pyo3(signature = (control_points, cloud, init, config=None))]
pub fn localize<'py>(
    py: Python<'py>,
    control_points: Vec<[f64; 2]>,
    cloud: Vec<[f64; 2]>,
    init: (f64, f64, f64),
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: PerceptionConfig = settings(config, "invalid argument `config`")?;
    let (cp, cloud) = (points(control_points), points(cloud));
    let e = guarded(py, move || {
        pmet_env::perception::localize(&cp, &cloud, &pose(init), &cfg)
    })?;
    to_py(py, &e)
}
