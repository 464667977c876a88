//! `pmet._core.Task`: the `PMETPush-v0` task (see `pmet.envs.PMETPushEnv`).

use crate::convert::{settings, to_py};
use crate::errors::{guarded, InternalError, InvalidArgumentError};
use crate::scenario::{scenario_to_py, ScenarioArg};
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pmet_env::task::{Action, ActionMode, GoalModel, PushTask, ResetOptions, TaskSettings};
use pmet_env::{PmetError as CoreError, Pose};
use pyo3::prelude::*;

/// What a step returns to Python: observation, reward, terminated, truncated, info (the
/// `TaskInfo` in its serde form; `pmet.envs.PMETPushEnv._info` finishes it).
type StepOut<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    Bound<'py, PyAny>,
);

/// The `PMETPush-v0` task (low-level; see `pmet.envs.PMETPushEnv`).
#[pyclass(module = "pmet._core", name = "Task")]
#[derive(Clone)]
pub struct PyTask {
    inner: PushTask,
}

fn pose3(p: Option<(f64, f64, f64)>) -> Option<Pose> {
    p.map(crate::convert::pose)
}

/// The settings of a task from a dict of `TaskSettings` fields.
pub fn task_settings(obj: Option<&Bound<'_, PyAny>>) -> PyResult<TaskSettings> {
    settings(obj, "invalid env argument")
}

/// An RGB image (height, width, 3) from the renderer's pixels.
pub fn rgb<'py>(
    py: Python<'py>,
    px: Vec<u8>,
    width: u32,
    height: u32,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let (w, h) = (width.max(16) as usize, height.max(16) as usize);
    let arr = numpy::ndarray::Array3::from_shape_vec((h, w, 3), px)
        .map_err(|e| InternalError::new_err(e.to_string()))?;
    Ok(PyArray3::from_owned_array(py, arr))
}

/// The goal rewards of `task` for (N, 4) achieved and desired goals (poses of C).
pub fn goal_rewards_of(
    task: &PushTask,
    achieved: PyReadonlyArray2<'_, f64>,
    desired: PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<f64>> {
    rewards_under(&task.goal_model(), achieved, desired)
}

/// The goal rewards under goal model `model` (`GoalModel::to_flat`'s form: `[tolerance, frame
/// x, y, θ, x₀, y₀, …]`) for (N, 4) achieved and desired goals (poses of C): a transition's
/// reward under the trial (table) it came from.
#[pyfunction]
pub fn goal_rewards_with<'py>(
    py: Python<'py>,
    model: PyReadonlyArray1<'py, f64>,
    achieved: PyReadonlyArray2<'py, f64>,
    desired: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let model = GoalModel::from_flat(model.as_slice()?).map_err(crate::errors::to_py)?;
    Ok(PyArray1::from_vec(
        py,
        rewards_under(&model, achieved, desired)?,
    ))
}

/// The goal rewards under `model` for (N, 4) achieved and desired goals.
fn rewards_under(
    model: &GoalModel,
    achieved: PyReadonlyArray2<'_, f64>,
    desired: PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<f64>> {
    let (a, d) = (achieved.as_array(), desired.as_array());
    if a.shape() != d.shape() || a.ncols() != 4 {
        return Err(InvalidArgumentError::new_err(format!("invalid argument `achieved_goal`/`desired_goal`: need matching (N, 4) arrays, got {:?} and {:?}", a.shape(), d.shape())));
    }
    Ok((0..a.nrows())
        .map(|i| {
            model.reward(
                [a[(i, 0)], a[(i, 1)], a[(i, 2)], a[(i, 3)]],
                [d[(i, 0)], d[(i, 1)], d[(i, 2)], d[(i, 3)]],
            )
        })
        .collect())
}

/// What `goal_observation` returns to Python: observation, achieved goal, desired goal.
type GoalObsOut<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
);

/// The goal mode's observation of a float64 vector observation `obs` (1-D, at least 8 items)
/// as float32 arrays `(observation (n,), achieved_goal (4,), desired_goal (4,))`: the whole
/// vector, items 0–3 and items 4–7 (`pmet_env::task::goal_observation`).
#[pyfunction]
pub fn goal_observation<'py>(
    py: Python<'py>,
    obs: PyReadonlyArray1<'py, f64>,
) -> PyResult<GoalObsOut<'py>> {
    let o = obs.as_array().to_vec();
    if o.len() < 8 {
        return Err(InvalidArgumentError::new_err(format!("invalid argument `obs`: need a vector observation of at least 8 items (the achieved and desired goals are items 0–3 and 4–7), got {}", o.len())));
    }
    let g = pmet_env::task::goal_observation(&o);
    Ok((
        PyArray1::from_vec(py, g.observation),
        PyArray1::from_slice(py, &g.achieved_goal),
        PyArray1::from_slice(py, &g.desired_goal),
    ))
}

/// The task's contract constants, exported so that Python never types them again:
/// `GROUND_TRUTH_KEYS` (the info keys an agent must not read), `MIN_PUSH` / `MAX_PUSH` (m),
/// `LENGTH_BINS`, `MAX_PUSH_ANGLE` (rad) and `ANGLE_BINS` (the angled action's), `DEFAULT_MAX_PUSHES`, `HISTORY_WIDTH` / `MAX_HISTORY` (the history
/// observation's slot width and most slots), `GOAL_HIGH` (the goal vectors' bound), `PUSH_STATUSES`
/// and `NOT_EXECUTED` (the statuses of a push that moved nothing), and the reward's
/// `REWARD_VERSION`, `DEFAULT_SHAPING_GAMMA`, `SHAPING_SCALE` (m), `SUCCESS_REWARD` and
/// `FAILURE_REWARD`.
pub fn add_constants(m: &Bound<'_, PyModule>) -> PyResult<()> {
    use pmet_env::task as t;
    m.add("GROUND_TRUTH_KEYS", t::GROUND_TRUTH_KEYS.to_vec())?;
    m.add("MIN_PUSH", t::MIN_PUSH)?;
    m.add("MAX_PUSH", t::MAX_PUSH)?;
    m.add("LENGTH_BINS", t::LENGTH_BINS)?;
    m.add("DEFAULT_MAX_PUSHES", t::DEFAULT_MAX_PUSHES)?;
    m.add("HISTORY_WIDTH", t::HISTORY_WIDTH)?;
    m.add("MAX_PUSH_ANGLE", t::MAX_PUSH_ANGLE)?;
    m.add("ANGLE_BINS", t::ANGLE_BINS)?;
    m.add("MAX_HISTORY", t::MAX_HISTORY)?;
    m.add("GOAL_HIGH", PushTask::GOAL_HIGH.to_vec())?;
    m.add("REWARD_VERSION", t::reward::REWARD_VERSION)?;
    m.add("DEFAULT_SHAPING_GAMMA", t::reward::DEFAULT_SHAPING_GAMMA)?;
    m.add("SHAPING_SCALE", t::reward::SHAPING_SCALE)?;
    m.add("SUCCESS_REWARD", t::reward::SUCCESS_REWARD)?;
    m.add("FAILURE_REWARD", t::reward::FAILURE_REWARD)?;
    use pmet_env::sim::PushStatus;
    let names = |f: fn(&PushStatus) -> bool| -> Vec<&'static str> {
        PushStatus::ALL
            .iter()
            .filter(|s| f(s))
            .map(|s| s.as_str())
            .collect()
    };
    m.add("PUSH_STATUSES", names(|_| true))?;
    m.add("NOT_EXECUTED", names(|s| s.moved_nothing()))?;
    Ok(())
}

#[pymethods]
impl PyTask {
    /// `scenario`: a shipped name, a path or a scenario dict. `settings`: a dict of
    /// `TaskSettings` fields.
    #[new]
    #[pyo3(signature = (scenario, settings=None))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        settings: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let settings = task_settings(settings)?;
        let scenario = ScenarioArg::from_py(scenario)?;
        let inner = guarded(py, move || {
            PushTask::from_source(scenario.resolve_source()?, settings)
        })?;
        Ok(PyTask { inner })
    }

    fn obs_len(&self) -> usize {
        self.inner.obs_len()
    }

    fn point_bins(&self) -> usize {
        self.inner.point_bins()
    }

    /// (low, high) of the vector observation.
    fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.inner.observation_bounds()
    }

    /// Replace the trial's per-push friction and sensor noise streams with those of `seed`
    /// (`PushTask::reseed_noise`): the same state and table meeting other noise.
    fn reseed_noise(&mut self, seed: u64) -> PyResult<()> {
        self.inner.reseed_noise(seed).map_err(crate::errors::to_py)
    }

    /// Continuous `actions` ((N, 2), or (N, 3) with `push_angles`; each in [-1, 1]) tried on copies of the task with fresh
    /// noise (`PushTask::try_pushes`): the true largest control-point error after each, m (NaN
    /// where the push ended in failure). Ground truth, for privileged agents.
    fn try_pushes<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        noise_seed: u64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let a = actions.as_array();
        let n = self.inner.action_len();
        if a.ncols() != n {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `actions`: need an (N, {n}) array, got {:?}",
                a.shape()
            )));
        }
        let angled = self.inner.settings().push_angles;
        let acts: Vec<Action> = a
            .rows()
            .into_iter()
            .map(|r| Action::from_numbers(ActionMode::Continuous, angled, &r.to_vec()))
            .collect::<Result<_, _>>()
            .map_err(crate::errors::to_py)?;
        let inner = &self.inner;
        let out = guarded(py, move || inner.try_pushes(&acts, noise_seed))?;
        Ok(PyArray1::from_vec(
            py,
            out.into_iter().map(|e| e.unwrap_or(f64::NAN)).collect(),
        ))
    }

    /// The current trial's goal model (`GoalModel::to_flat`'s form), for
    /// `goal_rewards_with`.
    fn goal_model<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.goal_model().to_flat())
    }

    /// The current trial's table on a suite split, `suite:SPLIT/INDEX` (`suite:SPLIT` before
    /// the first trial), or None on one scenario. Ground truth.
    fn table(&self) -> Option<String> {
        self.inner.table().map(|(split, index)| match index {
            Some(i) => pmet_env::suite::table_name(split, i),
            None => split.name(),
        })
    }

    /// The scenario in force, every default written out.
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        scenario_to_py(py, self.inner.scenario())
    }

    /// Reset; returns (observation float64 array, info).
    #[pyo3(signature = (seed=None, new_trial=false, goal=None, start_pose=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        new_trial: bool,
        goal: Option<(f64, f64, f64)>,
        start_pose: Option<(f64, f64, f64)>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
        let opts = ResetOptions {
            new_trial,
            goal: pose3(goal),
            start_pose: pose3(start_pose),
        };
        let inner = &mut self.inner;
        let (obs, info) = guarded(py, move || inner.reset(seed, &opts))?;
        Ok((PyArray1::from_vec(py, obs), to_py(py, &info)?))
    }

    /// One push from a continuous action (`a2`, the angle, with `push_angles` only); returns
    /// (obs, reward, terminated, truncated, info).
    #[pyo3(signature = (a0, a1, a2=None))]
    fn step_continuous<'py>(
        &mut self,
        py: Python<'py>,
        a0: f64,
        a1: f64,
        a2: Option<f64>,
    ) -> PyResult<StepOut<'py>> {
        self.step(
            py,
            a2.map_or(Action::Continuous([a0, a1]), |a2| {
                Action::ContinuousAngled([a0, a1, a2])
            }),
        )
    }

    /// One push from a discrete action (`a2`, the angle bin, with `push_angles` only).
    #[pyo3(signature = (a0, a1, a2=None))]
    fn step_discrete<'py>(
        &mut self,
        py: Python<'py>,
        a0: i64,
        a1: i64,
        a2: Option<i64>,
    ) -> PyResult<StepOut<'py>> {
        self.step(
            py,
            a2.map_or(Action::Discrete([a0, a1]), |a2| {
                Action::DiscreteAngled([a0, a1, a2])
            }),
        )
    }

    /// Goal rewards for (N, 4) achieved and desired goals.
    fn goal_rewards<'py>(
        &self,
        py: Python<'py>,
        achieved: PyReadonlyArray2<'py, f64>,
        desired: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(
            py,
            goal_rewards_of(&self.inner, achieved, desired)?,
        ))
    }

    /// RGB image (height, width, 3) uint8.
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let inner = &self.inner;
        let px = guarded(py, move || {
            Ok(pmet_env::render::render(inner, width, height))
        })?;
        rgb(py, px, width, height)
    }

    /// The rendered image as PNG bytes.
    fn render_png<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        let inner = &self.inner;
        let png = guarded(py, move || {
            pmet_env::render::render_png(inner, width, height)
        })?;
        Ok(pyo3::types::PyBytes::new(py, &png))
    }

    /// Where this env's wall time went (the `Timings` fields).
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.timings())
    }

    /// Zero the timing counters.
    fn clear_timings(&mut self) {
        self.inner.clear_timings()
    }

    /// Wall time of `n` bare rapier steps of the current scene, s, and the share of them with a
    /// loaded contact (finger driven into the object at `speed` m/s, the object pressed back,
    /// no friction model: `World::bench_rapier`); needs a reset first.
    fn bench_rapier(&self, py: Python<'_>, n: u32, speed: f64) -> PyResult<(f64, f64)> {
        let inner = &self.inner;
        guarded(py, move || {
            inner
                .sim()
                .map(|s| s.world().bench_rapier(n, speed))
                .ok_or_else(|| CoreError::InvalidArgument {
                    field: "bench_rapier".into(),
                    value: "before reset".into(),
                    reason: "call reset() first".into(),
                })
        })
    }

    /// A snapshot that continues bit-identically.
    fn snapshot(&self) -> PyTask {
        self.clone()
    }

    /// The model's control points (frame M), (n, 2), or None before the first reset.
    fn control_points<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.inner.model().map(|m| {
            PyArray2::from_vec2(
                py,
                &m.control_points
                    .iter()
                    .map(|p| p.to_vec())
                    .collect::<Vec<_>>(),
            )
            .expect("rectangular")
        })
    }
}

impl PyTask {
    fn step<'py>(&mut self, py: Python<'py>, a: Action) -> PyResult<StepOut<'py>> {
        let inner = &mut self.inner;
        let (o, r, te, tr, i) = guarded(py, move || inner.step(&a))?;
        Ok((PyArray1::from_vec(py, o), r, te, tr, to_py(py, &i)?))
    }
}
