//! # pmet-server
//!
//! An HTTP/JSON server of `PMETPush-v0` for agents in other processes, languages or machines.
//! It speaks openai/gym-http-api v1 (so its clients work unchanged) plus Gymnasium's
//! five-tuple (`terminated`/`truncated`), seeds, env kwargs and a batch extension; the routes
//! are documented in `docs/server.md` and served as OpenAPI at `GET /v1/openapi.json`.
//!
//! - [`ServerConfig`]: settings (bind, token, limits).
//! - [`router`]: the axum router over an [`AppState`] (testable without a socket).
//! - [`serve_blocking`]: bind, print the address, serve until `POST /v1/shutdown/`, Ctrl-C or
//!   SIGTERM.
//!
//! Env work (create, reset, step) runs on blocking threads, never on the I/O threads, with at
//! most [`ServerConfig::workers`] computations at once.

pub mod config;
pub mod error;
pub mod evaluation;
pub mod instance;
mod routes;
pub mod truth;

pub use config::ServerConfig;
pub use error::ServerError;
pub use routes::{router, AppState};

use std::net::SocketAddr;
use std::sync::Arc;

/// Bind to `cfg.host:cfg.port`, call `on_ready` with the bound address, and serve until a
/// shutdown request, Ctrl-C or SIGTERM. Runs its own tokio runtime (two I/O threads).
pub fn serve_blocking(
    cfg: ServerConfig,
    on_ready: impl FnOnce(SocketAddr),
) -> Result<(), ServerError> {
    let ip = cfg.bind_ip()?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("pmet-serve-io")
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(SocketAddr::new(ip, cfg.port))
            .await
            .map_err(|e| {
                ServerError::Config(format!("could not bind {}:{}: {e}", cfg.host, cfg.port))
            })?;
        let addr = listener.local_addr()?;
        let state = Arc::new(AppState::new(cfg)?);
        let app = router(state.clone());
        state.spawn_expiry();
        on_ready(addr);
        let stop = state.clone();
        axum::serve(listener, app)
            .with_graceful_shutdown(async move { stop.shutdown_signal().await })
            .await?;
        Ok(())
    })
}
