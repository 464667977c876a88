//! `pmet._core.ManipulationMap`: the paper's manipulation map (see `pmet.agents.ManipulationMap`).

use crate::convert::{pose, settings};
use crate::errors::{guarded, index_error, to_py};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// The paper's manipulation map (see `pmet.agents.ManipulationMap`).
#[pyclass(module = "pmet._core", name = "ManipulationMap")]
#[derive(Clone)]
pub struct PyMap {
    inner: pmet_agents::ManipulationMap,
}

fn rows<'py, const N: usize>(py: Python<'py>, v: &[[f64; N]]) -> Bound<'py, PyArray2<f64>> {
    PyArray2::from_vec2(py, &v.iter().map(|q| q.to_vec()).collect::<Vec<_>>()).expect("rectangular")
}

#[pymethods]
impl PyMap {
    /// `config`: a dict of `MapConfig` fields (missing ones default); `angles`: one push angle
    /// per entry (rad, `normals` then the turned push directions), or None for the paper's map.
    #[new]
    #[pyo3(signature = (push_points, normals, seed=0, config=None, angles=None))]
    fn new(
        push_points: Vec<[f64; 2]>,
        normals: Vec<[f64; 2]>,
        seed: u64,
        config: Option<&Bound<'_, PyAny>>,
        angles: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let cfg: pmet_agents::MapConfig = settings(config, "invalid argument `config`")?;
        match angles {
            None => pmet_agents::ManipulationMap::new(push_points, normals, seed, cfg),
            Some(a) => {
                pmet_agents::ManipulationMap::with_angles(push_points, normals, a, seed, cfg)
            }
        }
        .map(|inner| PyMap { inner })
        .map_err(to_py)
    }

    fn update(&mut self, k: usize, length: f64, delta: (f64, f64, f64)) -> PyResult<()> {
        self.inner
            .update(k, length, [delta.0, delta.1, delta.2])
            .map_err(to_py)
    }

    fn adjustments<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        length: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(
            py,
            self.inner.adjustments(k, length).map_err(to_py)?,
        ))
    }

    /// (index, length, metric) of the greedy best push, skipping the push points `exclude`.
    #[pyo3(signature = (pose, goal, control_points, exclude=vec![]))]
    fn best_push(
        &self,
        py: Python<'_>,
        pose: (f64, f64, f64),
        goal: (f64, f64, f64),
        control_points: Vec<[f64; 2]>,
        exclude: Vec<usize>,
    ) -> PyResult<(usize, f64, f64)> {
        let m = &self.inner;
        let (p, g) = (self::pose(pose), self::pose(goal));
        let b = guarded(py, move || {
            m.best_push_excluding(&p, &g, &control_points, &exclude)
        })?;
        Ok((b.index, b.length, b.metric))
    }

    /// The lookahead plan (a dict of `LookaheadPlan`'s fields) from `pose` to `goal`;
    /// `config`: a dict of `LookaheadConfig` fields. The GIL is released while it searches.
    #[pyo3(signature = (pose, goal, control_points, exclude=vec![], config=None))]
    fn plan_lookahead<'py>(
        &self,
        py: Python<'py>,
        pose: (f64, f64, f64),
        goal: (f64, f64, f64),
        control_points: Vec<[f64; 2]>,
        exclude: Vec<usize>,
        config: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cfg: pmet_agents::LookaheadConfig = settings(config, "invalid argument `lookahead`")?;
        let m = &self.inner;
        let (p, g) = (self::pose(pose), self::pose(goal));
        let plan = guarded(py, move || {
            m.plan_lookahead(&p, &g, &control_points, &exclude, &cfg)
        })?;
        crate::convert::to_py(py, &plan)
    }

    /// Replace every entry with a prior: `q` (n, 3) per metre of push, `w` (n,) weights.
    fn set_entries(&mut self, q: Vec<[f64; 3]>, w: Vec<f64>) -> PyResult<()> {
        self.inner.set_entries(q, w).map_err(to_py)
    }

    fn predict(&self, pose: (f64, f64, f64), k: usize, length: f64) -> PyResult<(f64, f64, f64)> {
        if k >= self.inner.len() {
            return Err(index_error("k", k, self.inner.len()));
        }
        let p = self.inner.predict(&self::pose(pose), k, length);
        Ok((p.x, p.y, p.theta))
    }

    fn max_length(&self, k: usize) -> PyResult<f64> {
        if k >= self.inner.len() {
            return Err(index_error("k", k, self.inner.len()));
        }
        Ok(self.inner.max_length(k))
    }

    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.inner.q)
    }

    fn w<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.w.clone())
    }

    fn push_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.inner.points)
    }

    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.inner.normals)
    }
}
