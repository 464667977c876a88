//! `pmet._core.Batch`: many tasks stepped in parallel with the GIL released (see
//! `pmet.envs.PMETPushVectorEnv`).

use crate::convert::to_py;
use crate::errors::{guarded, index_error, InvalidArgumentError};
use crate::scenario::ScenarioArg;
use crate::task::{goal_rewards_of, rgb, task_settings};
use numpy::{PyArray1, PyArray3, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pmet_env::task::batch::{BatchTask, Job};
use pmet_env::task::{Action, ResetOptions, TaskInfo};
use pyo3::prelude::*;

#[pyclass(module = "pmet._core", name = "Batch")]
pub struct PyBatch {
    inner: BatchTask,
}

/// The infos in their serde form.
fn infos<'py>(py: Python<'py>, infos: &[TaskInfo]) -> PyResult<Vec<Bound<'py, PyAny>>> {
    infos.iter().map(|i| to_py(py, i)).collect()
}

/// A writable buffer's slice, or an error naming it if it is not C-contiguous.
fn contiguous<'a, T>(
    s: Result<&'a mut [T], numpy::NotContiguousError>,
    name: &str,
) -> PyResult<&'a mut [T]> {
    s.map_err(|_| {
        InvalidArgumentError::new_err(format!(
            "invalid argument `{name}`: the output buffer must be C-contiguous"
        ))
    })
}

#[pymethods]
impl PyBatch {
    /// `settings`: a dict of `TaskSettings` fields, as for `Task`.
    #[new]
    #[pyo3(signature = (scenario, settings, num_envs, num_threads))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        settings: Option<&Bound<'_, PyAny>>,
        num_envs: usize,
        num_threads: usize,
    ) -> PyResult<Self> {
        let settings = task_settings(settings)?;
        let scenario = ScenarioArg::from_py(scenario)?;
        let inner = guarded(py, move || {
            BatchTask::new(scenario.resolve_source()?, settings, num_envs, num_threads)
        })?;
        Ok(PyBatch { inner })
    }

    /// Reset the envs `indices` (seeds may be None), writing their observation rows into
    /// `obs` (N, d) float32 in place; returns their infos.
    fn reset_into<'py>(
        &mut self,
        py: Python<'py>,
        indices: Vec<usize>,
        seeds: Vec<Option<u64>>,
        mut obs: PyReadwriteArray2<'py, f32>,
    ) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let opts = vec![ResetOptions::default(); indices.len()];
        let obs = contiguous(obs.as_slice_mut(), "obs")?;
        let inner = &mut self.inner;
        let out = guarded(py, move || inner.reset_into(&indices, &seeds, &opts, obs))?;
        infos(py, &out)
    }

    /// Step the envs `indices` with actions (k, 2), or (k, 3) with `push_angles` (continuous, or the integer bins of the
    /// discrete mode as floats, already checked to be integral) and, in the same parallel pass,
    /// reset the envs `reset_indices` (the next-step autoreset), writing observations, rewards
    /// and terminated and truncated flags into the (N, ...) buffers in place; returns the infos, the stepped
    /// envs' first.
    #[allow(clippy::too_many_arguments)] // mirrors the Python call
    fn step_into<'py>(
        &mut self,
        py: Python<'py>,
        mut indices: Vec<usize>,
        actions: PyReadonlyArray2<'py, f64>,
        reset_indices: Vec<usize>,
        mut obs: PyReadwriteArray2<'py, f32>,
        mut reward: PyReadwriteArray1<'py, f64>,
        mut terminated: PyReadwriteArray1<'py, bool>,
        mut truncated: PyReadwriteArray1<'py, bool>,
    ) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let a = actions.as_array();
        let settings = self.inner.task(0).settings();
        let (mode, angled) = (settings.action_mode, settings.push_angles);
        let mut jobs: Vec<Job> = a
            .rows()
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                Action::from_numbers(mode, angled, &r.to_vec())
                    .map(Job::Step)
                    .map_err(|e| match e {
                        pmet_env::PmetError::InvalidArgument {
                            field,
                            value,
                            reason,
                        } => pmet_env::PmetError::InvalidArgument {
                            field: format!("{field}[{i}]"),
                            value,
                            reason,
                        },
                        e => e,
                    })
            })
            .collect::<Result<_, _>>()
            .map_err(crate::errors::to_py)?;
        jobs.extend(
            reset_indices
                .iter()
                .map(|_| Job::Reset(None, ResetOptions::default())),
        );
        indices.extend(reset_indices);
        let obs = contiguous(obs.as_slice_mut(), "obs")?;
        let reward = contiguous(reward.as_slice_mut(), "reward")?;
        let terminated = contiguous(terminated.as_slice_mut(), "terminated")?;
        let truncated = contiguous(truncated.as_slice_mut(), "truncated")?;
        let inner = &mut self.inner;
        let out = guarded(py, move || {
            inner.run_into(&indices, &jobs, obs, reward, (terminated, truncated))
        })?;
        infos(py, &out)
    }

    /// Goal rewards of env `index` for (N, 4) achieved and desired goals (poses of C).
    fn goal_rewards<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        achieved: PyReadonlyArray2<'py, f64>,
        desired: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if index >= self.inner.len() {
            return Err(index_error("index", index, self.inner.len()));
        }
        let task = self.inner.task(index);
        if task.model().is_none() {
            return Err(InvalidArgumentError::new_err(
                "compute_reward needs the acquired model: call reset() first",
            ));
        }
        Ok(PyArray1::from_vec(
            py,
            goal_rewards_of(task, achieved, desired)?,
        ))
    }

    /// Where the wall time of every env went (the `Timings` fields, summed over the envs).
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.timings())
    }

    /// Zero the timing counters.
    fn clear_timings(&mut self) {
        self.inner.clear_timings()
    }

    fn obs_len(&self) -> usize {
        self.inner.task(0).obs_len()
    }

    fn point_bins(&self) -> usize {
        self.inner.task(0).point_bins()
    }

    fn render<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if index >= self.inner.len() {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `index` = {index}: below {}",
                self.inner.len()
            )));
        }
        let px = pmet_env::render::render(self.inner.task(index), width, height);
        rgb(py, px, width, height)
    }

    /// The current trial's goal model of env `index` (`GoalModel::to_flat`'s form).
    fn goal_model<'py>(
        &self,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if index >= self.inner.len() {
            return Err(index_error("index", index, self.inner.len()));
        }
        Ok(PyArray1::from_vec(
            py,
            self.inner.task(index).goal_model().to_flat(),
        ))
    }

    /// The current table of env `index` on a suite split (`suite:SPLIT/INDEX`), or None on
    /// one scenario. Ground truth.
    fn table(&self, index: usize) -> PyResult<Option<String>> {
        if index >= self.inner.len() {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `index` = {index}: below {}",
                self.inner.len()
            )));
        }
        Ok(self.inner.task(index).table().map(|(split, i)| match i {
            Some(i) => pmet_env::suite::table_name(split, i),
            None => split.name(),
        }))
    }
}
