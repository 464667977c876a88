//! pyo3 glue for pmet: the `pmet._core` extension module. No behaviour lives here: every call
//! forwards to `pmet-env` (or `pmet-agents`, `pmet-server`), errors are mapped to Python
//! exceptions in [`errors::to_py`] (the one place), results and settings cross in their serde
//! form through [`convert`], and long calls run with the GIL released and behind a panic guard.
//!
//! One file per concept: `errors`, `convert`, `scenario`, `sim`, `perception`, `task`,
//! `batch`, `map`, `server`.

mod batch;
mod convert;
mod errors;
mod map;
mod perception;
mod scenario;
mod server;
mod sim;
mod task;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    task::add_constants(m)?;
    m.add_class::<sim::PySim>()?;
    m.add_class::<task::PyTask>()?;
    m.add_class::<map::PyMap>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_function(wrap_pyfunction!(scenario::shipped_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::suite_table, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::suite_private_table, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::suite_info, m)?)?;
    m.add_function(wrap_pyfunction!(task::goal_observation, m)?)?;
    m.add_function(wrap_pyfunction!(task::goal_rewards_with, m)?)?;
    m.add_function(wrap_pyfunction!(perception::fit_shape, m)?)?;
    m.add_function(wrap_pyfunction!(perception::localize, m)?)?;
    m.add_function(wrap_pyfunction!(server::serve, m)?)?;
    errors::register(m)
}
