//! `pmet._core.Sim`: the simulated table of one scenario (see `pmet.Sim`).

use crate::convert::{pose, to_py};
use crate::errors::{guarded, to_py as err};
use crate::perception::model_from_points;
use crate::scenario::{scenario_to_py, ScenarioArg};
use pmet_env::geometry::v2;
use pmet_env::{Pose, PushRequest, Sim as CoreSim};
use pyo3::prelude::*;
use serde::Serialize;

/// The simulated PMET table of one scenario (low-level; see `pmet.Sim` for the Python API).
#[pyclass(module = "pmet._core", name = "Sim")]
pub struct PySim {
    inner: CoreSim,
}

/// The support cells in the body frame.
#[derive(Serialize)]
struct Cells<'a> {
    x: &'a [f64],
    y: &'a [f64],
    load: &'a [f64],
    mu: &'a [f64],
    region: &'a [u16],
    friction_force: &'a [f64],
    pitch: f64,
}

/// Model facts: body-frame outline, COM in the outline frame, mass, inertia, cells.
#[derive(Serialize)]
struct ModelFacts<'a> {
    outline: Vec<[f64; 2]>,
    com_in_outline: [f64; 2],
    mass: f64,
    inertia: f64,
    tip_radius: f64,
    cells: Cells<'a>,
}

#[pymethods]
impl PySim {
    /// `scenario`: a shipped name, a path or a scenario dict.
    #[new]
    #[pyo3(signature = (scenario, seed=0))]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyAny>, seed: u64) -> PyResult<Self> {
        let scenario = ScenarioArg::from_py(scenario)?;
        let inner = guarded(py, move || CoreSim::from_valid(scenario.resolve()?, seed))?;
        Ok(PySim { inner })
    }

    /// The scenario in force, every default written out.
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        scenario_to_py(py, self.inner.scenario())
    }

    /// True object pose (x, y, theta) of the body frame (centre of mass).
    fn object_pose(&self) -> (f64, f64, f64) {
        let p = self.inner.object_pose();
        (p.x, p.y, p.theta)
    }

    fn set_object_pose(&mut self, x: f64, y: f64, theta: f64) -> PyResult<()> {
        self.inner
            .set_object_pose(Pose::new(x, y, theta))
            .map_err(err)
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

    /// Execute one push; returns the `PushResult` in its serde form.
    #[pyo3(signature = (point, direction, length, trace=false))]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        point: (f64, f64),
        direction: (f64, f64),
        length: f64,
        trace: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let req = PushRequest {
            point: v2(point.0, point.1),
            direction: v2(direction.0, direction.1),
            length,
            trace,
        };
        let inner = &mut self.inner;
        let r = guarded(py, move || inner.push(&req))?;
        to_py(py, &r)
    }

    /// Point on the true outline at arc-length fraction u and the inward normal there.
    fn surface_point(&self, u: f64) -> PyResult<((f64, f64), (f64, f64))> {
        let (p, n) = self.inner.surface_point(u).map_err(err)?;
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

    /// Scan the workspace, trace the object and fit its shape; returns the `Acquisition`.
    fn acquire<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        let a = guarded(py, move || inner.acquire())?;
        to_py(py, &a)
    }

    /// Retrace and localize the model (its control points) from an estimate of the model
    /// frame's pose; returns the `Localization`.
    fn localize<'py>(
        &mut self,
        py: Python<'py>,
        control_points: Vec<[f64; 2]>,
        estimate: (f64, f64, f64),
    ) -> PyResult<Bound<'py, PyAny>> {
        let model = model_from_points(control_points)?;
        let inner = &mut self.inner;
        let l = guarded(py, move || inner.localize(&model, pose(estimate)))?;
        to_py(py, &l)
    }

    /// Ground-truth pose of the model frame (after an acquisition), or None.
    fn true_model_pose(&self) -> Option<(f64, f64, f64)> {
        self.inner.true_model_pose().map(|p| (p.x, p.y, p.theta))
    }

    /// Model facts: body-frame outline, COM in the outline frame, mass, inertia, tip radius and
    /// the support cells (x, y, load, mu, region, friction_force, pitch).
    fn model<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.model();
        let c = &m.cells;
        let facts = ModelFacts {
            outline: m.outline.pts.iter().map(|p| [p.x, p.y]).collect(),
            com_in_outline: [m.com_in_outline.x, m.com_in_outline.y],
            mass: m.mass,
            inertia: m.inertia,
            tip_radius: self.inner.world().tip_radius(),
            cells: Cells {
                x: &c.x,
                y: &c.y,
                load: &c.load,
                mu: &c.mu,
                region: &c.region,
                friction_force: self.inner.friction_forces(),
                pitch: c.pitch,
            },
        };
        to_py(py, &facts)
    }
}
