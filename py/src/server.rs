//! `pmet._core.serve`: the environment server (see `pmet serve`).

use crate::convert::settings;
use crate::errors::{server_to_py, ServerError};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Run the environment server (see `pmet serve`) until it is shut down; `config` is a dict of
/// `ServerConfig` fields (missing ones default; a bad one is an InvalidArgumentError naming
/// it). Prints `pmet serve: listening on http://ADDR` once bound. The GIL is released while it
/// runs.
#[pyfunction]
#[pyo3(signature = (config=None))]
pub fn serve(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let cfg: pmet_server::ServerConfig = settings(config, "server setting")?;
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
