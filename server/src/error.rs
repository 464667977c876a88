//! The one error type of `pmet-server`, and its HTTP mapping (the one place where statuses are
//! chosen).

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use pmet_env::PmetError;
use thiserror::Error;

/// Everything a request (or starting the server) can fail with. Client faults map to 4xx,
/// server faults to 5xx; the body is always JSON `{"message": ..., "kind": ...}`.
#[derive(Debug, Error)]
pub enum ServerError {
    /// The server settings are invalid (not an HTTP error: `pmet serve` refuses to start).
    #[error("invalid server setting {0}")]
    Config(String),
    /// The server could not bind or run.
    #[error("server I/O error: {0}")]
    Io(#[from] std::io::Error),
    /// Malformed request: bad JSON, a missing or unknown field, a wrong type (400).
    #[error("{0}")]
    BadRequest(String),
    /// No env instance with this id (404).
    #[error("unknown instance_id {0:?} (it was closed, expired, or never created; GET /v1/envs/ lists the live ones)")]
    UnknownInstance(String),
    /// No such route (404).
    #[error("{0}")]
    NoRoute(String),
    /// Missing or wrong bearer token (401).
    #[error("missing or wrong bearer token: send `Authorization: Bearer <token>`")]
    Unauthorized,
    /// The server withholds the ground truth (`withhold_truth`) and the request would reveal
    /// it: a privileged env, or a rendering of the true object (403).
    #[error("{0}")]
    TruthWithheld(String),
    /// The request is not this caller's to make (403): another client's instance, a setting or
    /// seed an evaluation server fixes, a shutdown without the operator's token.
    #[error("{0}")]
    Forbidden(String),
    /// The instance limit is reached (429).
    #[error("instance limit reached: {0} env instances are live (max_envs); close some first")]
    TooManyInstances(usize),
    /// The request body exceeds the limit (413).
    #[error("request body too large: the limit is {0} bytes")]
    PayloadTooLarge(usize),
    /// The request took longer than the per-request limit (503).
    #[error("request exceeded the time limit of {0} s")]
    Timeout(f64),
    /// The env rejected the call: an invalid argument or scenario (400), or its simulation or
    /// perception failed, or it hit an internal fault (500, kinds `simulation`, `perception`,
    /// `internal`).
    #[error(transparent)]
    Env(#[from] PmetError),
    /// A fault inside the server (a panic in a computation, a lost worker): 500. The instance
    /// involved is closed.
    #[error("internal server error: {0}")]
    Internal(String),
}

impl ServerError {
    /// HTTP status and error kind of this error.
    pub fn status_kind(&self) -> (StatusCode, &'static str) {
        match self {
            ServerError::BadRequest(_) => (StatusCode::BAD_REQUEST, "bad_request"),
            ServerError::UnknownInstance(_) => (StatusCode::NOT_FOUND, "unknown_instance"),
            ServerError::NoRoute(_) => (StatusCode::NOT_FOUND, "no_route"),
            ServerError::Unauthorized => (StatusCode::UNAUTHORIZED, "unauthorized"),
            ServerError::TruthWithheld(_) => (StatusCode::FORBIDDEN, "truth_withheld"),
            ServerError::Forbidden(_) => (StatusCode::FORBIDDEN, "forbidden"),
            ServerError::TooManyInstances(_) => {
                (StatusCode::TOO_MANY_REQUESTS, "too_many_instances")
            }
            ServerError::PayloadTooLarge(_) => (StatusCode::PAYLOAD_TOO_LARGE, "payload_too_large"),
            ServerError::Timeout(_) => (StatusCode::SERVICE_UNAVAILABLE, "timeout"),
            ServerError::Env(PmetError::InvalidArgument { .. }) => {
                (StatusCode::BAD_REQUEST, "invalid_argument")
            }
            ServerError::Env(PmetError::Scenario { .. } | PmetError::UnknownScenario { .. }) => {
                (StatusCode::BAD_REQUEST, "scenario")
            }
            ServerError::Env(PmetError::Perception(_)) => {
                (StatusCode::INTERNAL_SERVER_ERROR, "perception")
            }
            ServerError::Env(PmetError::Internal(_)) => {
                (StatusCode::INTERNAL_SERVER_ERROR, "internal")
            }
            ServerError::Env(_) => (StatusCode::INTERNAL_SERVER_ERROR, "simulation"),
            ServerError::Config(_) | ServerError::Io(_) | ServerError::Internal(_) => {
                (StatusCode::INTERNAL_SERVER_ERROR, "internal")
            }
        }
    }

    /// The JSON body of this error.
    pub fn body(&self) -> serde_json::Value {
        let (status, kind) = self.status_kind();
        serde_json::json!({"message": self.to_string(), "kind": kind, "status": status.as_u16()})
    }
}

impl IntoResponse for ServerError {
    fn into_response(self) -> Response {
        let (status, _) = self.status_kind();
        let mut r = (status, axum::Json(self.body())).into_response();
        if status == StatusCode::UNAUTHORIZED {
            r.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_errors_map_to_statuses_by_kind() {
        let env = |e: PmetError| ServerError::Env(e).status_kind();
        assert_eq!(
            env(PmetError::Perception(
                "the workspace scan found no object".into()
            )),
            (StatusCode::INTERNAL_SERVER_ERROR, "perception")
        );
        assert_eq!(
            env(PmetError::Internal("PNG encoding: x".into())),
            (StatusCode::INTERNAL_SERVER_ERROR, "internal")
        );
        assert_eq!(
            env(PmetError::Diverged("non-finite object or tip state".into())),
            (StatusCode::INTERNAL_SERVER_ERROR, "simulation")
        );
        assert_eq!(
            env(PmetError::InvalidArgument {
                field: "seed".into(),
                value: "-1".into(),
                reason: "must be an int in [0, 2**63)".into(),
            }),
            (StatusCode::BAD_REQUEST, "invalid_argument")
        );
    }
}
