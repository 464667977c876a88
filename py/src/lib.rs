//! pyo3 glue for pmet: the `pmet._core` extension module. No behaviour lives here: every call
//! forwards to `pmet-env`, errors are mapped to Python exceptions in [`to_py`] (the one place),
//! and long calls run with the GIL released and behind a panic guard.

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2,
};
use pmet_env::batch::Job;
use pmet_env::geometry::{v2, V2};
use pmet_env::perception::{PerceptionConfig, ShapeModel};
use pmet_env::task::{Action, PushTask, ResetOptions, TaskInfo, TaskSettings};
use pmet_env::{PmetError as CoreError, Pose, PushRequest, Scenario, Sim as CoreSim};
use pyo3::prelude::*;
use pyo3::types::PyDict;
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

/// Map a core error to its Python exception: the one place where this happens.
fn to_py(e: CoreError) -> PyErr {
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
fn server_to_py(e: pmet_server::ServerError) -> PyErr {
    match e {
        pmet_server::ServerError::Env(e) => to_py(e),
        pmet_server::ServerError::Config(_) => InvalidArgumentError::new_err(e.to_string()),
        other => ServerError::new_err(other.to_string()),
    }
}

/// Run `f` without the GIL, turning a Rust panic into an InternalError.
fn guarded<T: Send>(py: Python<'_>, f: impl FnOnce() -> pmet_env::Result<T> + Send) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|p| {
            let what = pmet_env::error::panic_message(p.as_ref());
            InternalError::new_err(format!("internal error (Rust panic): {what}"))
        })?
        .map_err(to_py)
}

/// A scenario from JSON text when given, else by shipped name or path.
fn scenario_from(name: &str, text: Option<&str>) -> pmet_env::Result<Scenario> {
    match text {
        Some(t) => Scenario::from_json(t, name),
        None => Scenario::load(name),
    }
}

fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("serialisable")
}

/// What a step returns to Python: observation, reward, terminated, info.
type StepOut<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, Bound<'py, PyDict>);

/// A step's or reset's info as a Python dict, built here instead of parsed from JSON (which
/// cost a noticeable share of a step): the fields of
/// `TaskInfo` in its order, poses as float64 arrays `[x, y, θ]`, `reward_terms` as a dict,
/// the point lists as (n, 2) float64 arrays or None; `push` a dict as in the JSON form (its
/// `status` the snake-case name). `pmet.envs.PMETPushEnv._info` finishes it.
fn info_dict<'py>(py: Python<'py>, i: &TaskInfo) -> PyResult<Bound<'py, PyDict>> {
    let pose = |p: &Pose| PyArray1::from_slice(py, &[p.x, p.y, p.theta]);
    let points = |v: &Option<Vec<[f64; 2]>>| -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        v.as_ref()
            .map(|v| {
                let flat: Vec<f64> = v.iter().flatten().copied().collect();
                PyArray1::from_vec(py, flat).reshape([v.len(), 2])
            })
            .transpose()
    };
    let d = PyDict::new(py);
    d.set_item("is_success", i.is_success)?;
    d.set_item("failure", i.failure.as_deref())?;
    d.set_item("pushes", i.pushes)?;
    d.set_item("true_max_error", i.true_max_error)?;
    d.set_item("estimate_error", i.estimate_error)?;
    d.set_item("estimated_rms_error", i.estimated_rms_error)?;
    d.set_item("true_pose", pose(&i.true_pose))?;
    d.set_item("estimated_pose", pose(&i.estimated_pose))?;
    d.set_item("goal", pose(&i.goal))?;
    d.set_item("robot_time", i.robot_time)?;
    d.set_item("trial", i.trial)?;
    d.set_item("iteration", i.iteration)?;
    match &i.push {
        Some(p) => {
            let pd = PyDict::new(py);
            pd.set_item("index", p.index)?;
            pd.set_item("point", p.point.to_vec())?;
            pd.set_item("direction", p.direction.to_vec())?;
            pd.set_item("commanded_length", p.commanded_length)?;
            pd.set_item("measured_length", p.measured_length)?;
            pd.set_item("contact_found", p.contact_found)?;
            pd.set_item("status", p.status.as_str())?;
            d.set_item("push", pd)?;
        }
        None => d.set_item("push", py.None())?,
    }
    let terms = PyDict::new(py);
    for (k, v) in &i.reward_terms {
        terms.set_item(k, v)?;
    }
    d.set_item("reward_terms", terms)?;
    d.set_item("control_points", points(&i.control_points)?)?;
    d.set_item("push_points", points(&i.push_points)?)?;
    d.set_item("push_normals", points(&i.push_normals)?)?;
    d.set_item("object_frame", i.object_frame.as_ref().map(pose))?;
    d.set_item(
        "push_positions",
        i.push_positions
            .as_ref()
            .map(|v| PyArray1::from_slice(py, v)),
    )?;
    Ok(d)
}

/// The simulated PMET table of one scenario (low-level; see `pmet.Sim` for the Python API).
#[pyclass(module = "pmet._core", name = "Sim")]
struct PySim {
    inner: CoreSim,
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (scenario, seed=0))]
    fn new(py: Python<'_>, scenario: &str, seed: u64) -> PyResult<Self> {
        let scenario = scenario.to_string();
        let inner = guarded(py, move || CoreSim::new(Scenario::load(&scenario)?, seed))?;
        Ok(PySim { inner })
    }

    /// Build from scenario JSON text.
    #[staticmethod]
    #[pyo3(signature = (text, seed=0, origin="<json>"))]
    fn from_json(py: Python<'_>, text: &str, seed: u64, origin: &str) -> PyResult<Self> {
        let (text, origin) = (text.to_string(), origin.to_string());
        let inner = guarded(py, move || {
            CoreSim::new(Scenario::from_json(&text, &origin)?, seed)
        })?;
        Ok(PySim { inner })
    }

    /// The scenario as JSON (all defaults written out).
    fn scenario_json(&self) -> String {
        self.inner.scenario().to_json()
    }

    /// True object pose (x, y, theta) of the body frame (centre of mass).
    fn object_pose(&self) -> (f64, f64, f64) {
        let p = self.inner.object_pose();
        (p.x, p.y, p.theta)
    }

    fn set_object_pose(&mut self, x: f64, y: f64, theta: f64) -> PyResult<()> {
        self.inner
            .set_object_pose(Pose::new(x, y, theta))
            .map_err(to_py)
    }

    fn finger_position(&self) -> (f64, f64) {
        let p = self.inner.finger_position();
        (p.x, p.y)
    }

    fn robot_time(&self) -> f64 {
        self.inner.robot_time()
    }

    fn pushes(&self) -> u64 {
        self.inner.pushes()
    }

    /// Execute one push; returns the result as JSON text.
    #[pyo3(signature = (point, direction, length, trace=false))]
    fn push(
        &mut self,
        py: Python<'_>,
        point: (f64, f64),
        direction: (f64, f64),
        length: f64,
        trace: bool,
    ) -> PyResult<String> {
        let req = PushRequest {
            point: v2(point.0, point.1),
            direction: v2(direction.0, direction.1),
            length,
            trace,
        };
        let inner = &mut self.inner;
        guarded(py, move || inner.push(&req).map(|r| json(&r)))
    }

    /// Point on the true outline at arc-length fraction u and the inward normal there.
    fn surface_point(&self, u: f64) -> PyResult<((f64, f64), (f64, f64))> {
        let (p, n) = self.inner.surface_point(u).map_err(to_py)?;
        Ok(((p.x, p.y), (n.x, n.y)))
    }

    /// Run the physics with the finger parked for `duration` seconds.
    fn idle(&mut self, py: Python<'_>, duration: f64) -> PyResult<()> {
        let inner = &mut self.inner;
        guarded(py, move || inner.idle(duration))
    }

    /// The outline at the true pose, [[x, y], ...].
    fn outline_world(&self) -> Vec<[f64; 2]> {
        self.inner
            .outline_world()
            .pts
            .iter()
            .map(|p| [p.x, p.y])
            .collect()
    }

    /// Scan the workspace, trace the object and fit its shape; returns the acquisition as JSON.
    fn acquire(&mut self, py: Python<'_>) -> PyResult<String> {
        let inner = &mut self.inner;
        guarded(py, move || inner.acquire().map(|a| json(&a)))
    }

    /// Retrace and localize the model (given as acquisition/model JSON) from an estimate of the
    /// model frame's pose; returns the localization as JSON.
    fn localize(
        &mut self,
        py: Python<'_>,
        control_points: Vec<[f64; 2]>,
        estimate: (f64, f64, f64),
    ) -> PyResult<String> {
        let model = model_from_points(control_points)?;
        let inner = &mut self.inner;
        guarded(py, move || {
            inner
                .localize(&model, Pose::new(estimate.0, estimate.1, estimate.2))
                .map(|l| json(&l))
        })
    }

    /// Ground-truth pose of the model frame (after an acquisition), or None.
    fn true_model_pose(&self) -> Option<(f64, f64, f64)> {
        self.inner.true_model_pose().map(|p| (p.x, p.y, p.theta))
    }

    /// Model facts as JSON: body-frame outline, COM in the outline frame, mass, inertia, cells.
    fn model_json(&self) -> String {
        let m = self.inner.model();
        let c = &m.cells;
        json(&serde_json::json!({
            "outline": m.outline.pts.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "com_in_outline": [m.com_in_outline.x, m.com_in_outline.y],
            "mass": m.mass,
            "inertia": m.inertia,
            "tip_radius": self.inner.world().tip_radius(),
            "cells": {
                "x": c.x, "y": c.y, "load": c.load, "mu": c.mu, "region": c.region,
                "friction_force": self.inner.friction_forces(), "pitch": c.pitch,
            },
        }))
    }
}

fn model_from_points(control_points: Vec<[f64; 2]>) -> PyResult<ShapeModel> {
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

fn points(v: Vec<[f64; 2]>) -> Vec<V2> {
    v.into_iter().map(|p| v2(p[0], p[1])).collect()
}

/// Fit a shape model to a cloud (trace order, table frame); settings as a JSON object of
/// `PerceptionConfig` fields (missing ones default). Returns the model as JSON.
#[pyfunction]
#[pyo3(signature = (cloud, config="{}"))]
fn fit_shape(py: Python<'_>, cloud: Vec<[f64; 2]>, config: &str) -> PyResult<String> {
    let cfg: PerceptionConfig = serde_json::from_str(config)
        .map_err(|e| InvalidArgumentError::new_err(format!("invalid argument `config`: {e}")))?;
    let cloud = points(cloud);
    guarded(py, move || {
        pmet_env::perception::fit_shape(&cloud, &cfg).map(|m| json(&m))
    })
}

/// Localize control points (model frame) against a cloud from an initial pose. Returns JSON.
#[pyfunction]
#[pyo3(signature = (control_points, cloud, init, config="{}"))]
fn localize(
    py: Python<'_>,
    control_points: Vec<[f64; 2]>,
    cloud: Vec<[f64; 2]>,
    init: (f64, f64, f64),
    config: &str,
) -> PyResult<String> {
    let cfg: PerceptionConfig = serde_json::from_str(config)
        .map_err(|e| InvalidArgumentError::new_err(format!("invalid argument `config`: {e}")))?;
    let (cp, cloud) = (points(control_points), points(cloud));
    guarded(py, move || {
        pmet_env::perception::localize(&cp, &cloud, &Pose::new(init.0, init.1, init.2), &cfg)
            .map(|e| json(&e))
    })
}

/// The `PMETPush-v0` task (low-level; see `pmet.envs.PMETPushEnv`).
#[pyclass(module = "pmet._core", name = "Task")]
#[derive(Clone)]
struct PyTask {
    inner: PushTask,
}

fn pose3(p: Option<(f64, f64, f64)>) -> Option<Pose> {
    p.map(|(x, y, t)| Pose::new(x, y, t))
}

#[pymethods]
impl PyTask {
    /// `scenario`: shipped name or path; or `scenario_json` text. `settings`: JSON of
    /// `TaskSettings` fields.
    #[new]
    #[pyo3(signature = (scenario, settings="{}", scenario_json=None))]
    fn new(
        py: Python<'_>,
        scenario: &str,
        settings: &str,
        scenario_json: Option<&str>,
    ) -> PyResult<Self> {
        let settings: TaskSettings = serde_json::from_str(settings)
            .map_err(|e| InvalidArgumentError::new_err(format!("invalid env argument: {e}")))?;
        let (name, text) = (scenario.to_string(), scenario_json.map(str::to_string));
        let inner = guarded(py, move || {
            let sc = scenario_from(&name, text.as_deref())?;
            PushTask::new(sc, settings)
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

    fn scenario_json(&self) -> String {
        self.inner.scenario().to_json()
    }

    /// Reset; returns (observation float64 array, info dict).
    #[pyo3(signature = (seed=None, new_trial=false, goal=None, start_pose=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        new_trial: bool,
        goal: Option<(f64, f64, f64)>,
        start_pose: Option<(f64, f64, f64)>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let opts = ResetOptions {
            new_trial,
            goal: pose3(goal),
            start_pose: pose3(start_pose),
        };
        let inner = &mut self.inner;
        let (obs, info) = guarded(py, move || inner.reset(seed, &opts))?;
        Ok((PyArray1::from_vec(py, obs), info_dict(py, &info)?))
    }

    /// One push from a continuous action; returns (obs, reward, terminated, info dict).
    fn step_continuous<'py>(
        &mut self,
        py: Python<'py>,
        a0: f64,
        a1: f64,
    ) -> PyResult<StepOut<'py>> {
        self.step(py, Action::Continuous([a0, a1]))
    }

    /// One push from a discrete action.
    fn step_discrete<'py>(&mut self, py: Python<'py>, a0: i64, a1: i64) -> PyResult<StepOut<'py>> {
        self.step(py, Action::Discrete([a0, a1]))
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
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let inner = &self.inner;
        let px = guarded(py, move || {
            Ok(pmet_env::render::render(inner, width, height))
        })?;
        let (w, h) = (width.max(16) as usize, height.max(16) as usize);
        let arr = numpy::ndarray::Array3::from_shape_vec((h, w, 3), px)
            .map_err(|e| InternalError::new_err(e.to_string()))?;
        Ok(numpy::PyArray3::from_owned_array(py, arr))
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

    /// Where this env's wall time went (JSON of `Timings`).
    fn timings(&self) -> String {
        json(&self.inner.timings())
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
        let (o, r, t, i) = guarded(py, move || inner.step(&a))?;
        Ok((PyArray1::from_vec(py, o), r, t, info_dict(py, &i)?))
    }
}

/// Many tasks stepped in parallel with the GIL released (see `pmet.envs.PMETPushVectorEnv`).
/// The goal rewards of `task` for (N, 4) achieved and desired goals (poses of C).
fn goal_rewards_of(
    task: &PushTask,
    achieved: PyReadonlyArray2<'_, f64>,
    desired: PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<f64>> {
    let (a, d) = (achieved.as_array(), desired.as_array());
    if a.shape() != d.shape() || a.ncols() != 4 {
        return Err(InvalidArgumentError::new_err(format!("invalid argument `achieved_goal`/`desired_goal`: need matching (N, 4) arrays, got {:?} and {:?}", a.shape(), d.shape())));
    }
    Ok((0..a.nrows())
        .map(|i| {
            task.goal_reward(
                [a[(i, 0)], a[(i, 1)], a[(i, 2)], a[(i, 3)]],
                [d[(i, 0)], d[(i, 1)], d[(i, 2)], d[(i, 3)]],
            )
        })
        .collect())
}

#[pyclass(module = "pmet._core", name = "Batch")]
struct PyBatch {
    inner: pmet_env::batch::BatchTask,
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (scenario, settings, num_envs, num_threads, scenario_json=None))]
    fn new(
        py: Python<'_>,
        scenario: &str,
        settings: &str,
        num_envs: usize,
        num_threads: usize,
        scenario_json: Option<&str>,
    ) -> PyResult<Self> {
        let settings: TaskSettings = serde_json::from_str(settings)
            .map_err(|e| InvalidArgumentError::new_err(format!("invalid env argument: {e}")))?;
        let (name, text) = (scenario.to_string(), scenario_json.map(str::to_string));
        let inner = guarded(py, move || {
            let sc = scenario_from(&name, text.as_deref())?;
            pmet_env::batch::BatchTask::new(sc, settings, num_envs, num_threads)
        })?;
        Ok(PyBatch { inner })
    }

    /// Reset the envs `indices` (seeds may be None), writing their observation rows into
    /// `obs` (N, d) float32 in place; returns their info dicts.
    fn reset_into<'py>(
        &mut self,
        py: Python<'py>,
        indices: Vec<usize>,
        seeds: Vec<Option<u64>>,
        mut obs: PyReadwriteArray2<'py, f32>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let opts = vec![ResetOptions::default(); indices.len()];
        let obs = contiguous(obs.as_slice_mut(), "obs")?;
        let inner = &mut self.inner;
        let infos = guarded(py, move || inner.reset_into(&indices, &seeds, &opts, obs))?;
        infos.iter().map(|i| info_dict(py, i)).collect()
    }

    /// Step the envs `indices` with actions (k, 2) (continuous, or the integer bins of the
    /// discrete mode as floats, already checked to be integral) and, in the same parallel pass,
    /// reset the envs `reset_indices` (the next-step autoreset), writing observations, rewards
    /// and terminated flags into the (N, ...) buffers in place; returns the info dicts, the
    /// stepped envs' first.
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
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let a = actions.as_array();
        let discrete =
            self.inner.task(0).settings().action_mode == pmet_env::task::ActionMode::Discrete;
        let mut jobs: Vec<Job> = (0..a.nrows())
            .map(|i| {
                let (a0, a1) = (a[(i, 0)], a[(i, 1)]);
                Job::Step(if discrete {
                    Action::Discrete([a0 as i64, a1 as i64])
                } else {
                    Action::Continuous([a0, a1])
                })
            })
            .collect();
        jobs.extend(
            reset_indices
                .iter()
                .map(|_| Job::Reset(None, ResetOptions::default())),
        );
        indices.extend(reset_indices);
        let obs = contiguous(obs.as_slice_mut(), "obs")?;
        let reward = contiguous(reward.as_slice_mut(), "reward")?;
        let terminated = contiguous(terminated.as_slice_mut(), "terminated")?;
        let inner = &mut self.inner;
        let infos = guarded(py, move || {
            inner.run_into(&indices, &jobs, obs, reward, terminated)
        })?;
        infos.iter().map(|i| info_dict(py, i)).collect()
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
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `index` = {index}: must be below {}",
                self.inner.len()
            )));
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

    /// Where the wall time of every env went (JSON of `Timings`, summed over the envs).
    fn timings(&self) -> String {
        json(&self.inner.timings())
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
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        if index >= self.inner.len() {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `index` = {index}: below {}",
                self.inner.len()
            )));
        }
        let px = pmet_env::render::render(self.inner.task(index), width, height);
        let (w, h) = (width.max(16) as usize, height.max(16) as usize);
        let arr = numpy::ndarray::Array3::from_shape_vec((h, w, 3), px)
            .map_err(|e| InternalError::new_err(e.to_string()))?;
        Ok(numpy::PyArray3::from_owned_array(py, arr))
    }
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

/// The paper's manipulation map (see `pmet.agents.ManipulationMap`).
#[pyclass(module = "pmet._core", name = "ManipulationMap")]
#[derive(Clone)]
struct PyMap {
    inner: pmet_agents::ManipulationMap,
}

#[pymethods]
impl PyMap {
    #[new]
    #[pyo3(signature = (push_points, normals, seed=0, config="{}"))]
    fn new(
        push_points: Vec<[f64; 2]>,
        normals: Vec<[f64; 2]>,
        seed: u64,
        config: &str,
    ) -> PyResult<Self> {
        let cfg: pmet_agents::MapConfig = serde_json::from_str(config).map_err(|e| {
            InvalidArgumentError::new_err(format!("invalid argument `config`: {e}"))
        })?;
        pmet_agents::ManipulationMap::new(push_points, normals, seed, cfg)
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
        let (p, g) = (
            Pose::new(pose.0, pose.1, pose.2),
            Pose::new(goal.0, goal.1, goal.2),
        );
        let b = guarded(py, move || {
            m.best_push_excluding(&p, &g, &control_points, &exclude)
        })?;
        Ok((b.index, b.length, b.metric))
    }

    fn predict(&self, pose: (f64, f64, f64), k: usize, length: f64) -> PyResult<(f64, f64, f64)> {
        if k >= self.inner.len() {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `k` = {k}: must be below {}",
                self.inner.len()
            )));
        }
        let p = self
            .inner
            .predict(&Pose::new(pose.0, pose.1, pose.2), k, length);
        Ok((p.x, p.y, p.theta))
    }

    fn max_length(&self, k: usize) -> PyResult<f64> {
        if k >= self.inner.len() {
            return Err(InvalidArgumentError::new_err(format!(
                "invalid argument `k` = {k}: must be below {}",
                self.inner.len()
            )));
        }
        Ok(self.inner.max_length(k))
    }

    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        PyArray2::from_vec2(
            py,
            &self.inner.q.iter().map(|q| q.to_vec()).collect::<Vec<_>>(),
        )
        .expect("rectangular")
    }

    fn w<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.w.clone())
    }

    fn push_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        PyArray2::from_vec2(
            py,
            &self
                .inner
                .points
                .iter()
                .map(|q| q.to_vec())
                .collect::<Vec<_>>(),
        )
        .expect("rectangular")
    }

    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        PyArray2::from_vec2(
            py,
            &self
                .inner
                .normals
                .iter()
                .map(|q| q.to_vec())
                .collect::<Vec<_>>(),
        )
        .expect("rectangular")
    }
}

/// Names of the shipped scenarios.
#[pyfunction]
fn shipped_scenarios() -> Vec<&'static str> {
    Scenario::shipped_names()
}

/// Validate scenario JSON text; returns it normalised (defaults written out).
#[pyfunction]
#[pyo3(signature = (text, origin="<json>"))]
fn validate_scenario(text: &str, origin: &str) -> PyResult<String> {
    Scenario::from_json(text, origin)
        .map(|s| s.to_json())
        .map_err(to_py)
}

/// Load a shipped scenario by name (or a file by path) and return its normalised JSON.
#[pyfunction]
fn load_scenario(py: Python<'_>, name: &str) -> PyResult<String> {
    let name = name.to_string();
    guarded(py, move || Scenario::load(&name).map(|s| s.to_json()))
}

/// Run the environment server (see `pmet serve`) until it is shut down; `config` is JSON of
/// `ServerConfig` fields. Prints `pmet serve: listening on http://ADDR` once bound. The GIL is
/// released while it runs.
#[pyfunction]
fn serve(py: Python<'_>, config: &str) -> PyResult<()> {
    let cfg: pmet_server::ServerConfig = serde_json::from_str(config)
        .map_err(|e| InvalidArgumentError::new_err(format!("invalid server setting: {e}")))?;
    py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| {
            pmet_server::serve_blocking(cfg, |addr| {
                println!("pmet serve: listening on http://{addr}");
            })
        }))
    })
    .map_err(|_| ServerError::new_err("internal error (Rust panic) in the server"))?
    .map_err(server_to_py)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PySim>()?;
    m.add_class::<PyTask>()?;
    m.add_class::<PyMap>()?;
    m.add_class::<PyBatch>()?;
    m.add_function(wrap_pyfunction!(shipped_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(fit_shape, m)?)?;
    m.add_function(wrap_pyfunction!(localize, m)?)?;
    m.add_function(wrap_pyfunction!(serve, m)?)?;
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
    Ok(())
}
