//! `pmet._core.serve`: the environment server (see `pmet serve`).

use crate::errors::{server_to_py, InvalidArgumentError, ServerError};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Run the environment server (see `pmet serve`) until it is shut down; `config` is JSON of
/// `ServerConfig` fields (the command line's, as `pmet serve` writes them). Prints `pmet serve:
/// listening on http://ADDR` once bound. The GIL is released while it runs.
#[pyfunction]
pub fn serve(py: Python<'_>, config: &str) -> PyResult<()> {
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
