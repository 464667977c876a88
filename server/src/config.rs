//! Server settings.

use crate::error::ServerError;
use serde::{Deserialize, Serialize};
use std::net::IpAddr;

/// Settings of `pmet serve`. Every field has a default; a JSON object with any subset of the
/// fields (and no others) deserializes into it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerConfig {
    /// Address to bind: an IP address or `localhost`. Default `127.0.0.1` (loopback). Any other
    /// address requires [`token`](Self::token).
    pub host: String,
    /// TCP port; 0 picks a free one (the bound address is printed). Default 5000.
    pub port: u16,
    /// Bearer token. When set, every request must carry `Authorization: Bearer <token>`
    /// (compared in constant time). Required for a non-loopback bind. Default none.
    pub token: Option<String>,
    /// Largest number of live env instances; creates beyond it get 429. Default 64.
    pub max_envs: usize,
    /// An instance not used for this long is closed, s. Default 600.
    pub idle_timeout_s: f64,
    /// Longest time one request may take, from its first byte to its response, s; a slower
    /// request gets 503 (an env computation it started still finishes, holding its
    /// instance). Default 60.
    pub request_timeout_s: f64,
    /// Largest request body, bytes; larger bodies get 413. Default 1 MiB.
    pub body_limit_bytes: usize,
    /// Env computations (create, reset, step, batch) running at once; the rest queue. 0 = the
    /// number of cores. Default 0.
    pub workers: usize,
    /// Largest number of instances in one batch request. Default 1024.
    pub max_batch: usize,
    /// Print one line per request to stderr. Default false.
    pub log_requests: bool,
    /// Keep the ground truth from the clients, so that a remote agent cannot read what scores
    /// it: every reply's info goes without the ground-truth keys
    /// (`pmet_env::task::GROUND_TRUTH_KEYS`), `privileged` envs and rendering (which draws the
    /// true object) are refused with 403, and the truth goes to [`truth_log`](Self::truth_log).
    /// Default false.
    pub withhold_truth: bool,
    /// The JSON-lines file the withheld truth is appended to (one line per reset and step),
    /// for whoever runs the server. Used only with `withhold_truth`. Default
    /// `pmet-truth.jsonl` in the working directory.
    pub truth_log: String,
    /// The evaluation mode ([`crate::evaluation`]): the trials, settings and client tokens of
    /// one evaluation, which the server fixes (it then withholds the truth, and `token` is the
    /// operator's). Default none: an ordinary server.
    pub evaluation: Option<crate::evaluation::EvaluationPlan>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            host: "127.0.0.1".to_string(),
            port: 5000,
            token: None,
            max_envs: 64,
            idle_timeout_s: 600.0,
            request_timeout_s: 60.0,
            body_limit_bytes: 1 << 20,
            workers: 0,
            max_batch: 1024,
            log_requests: false,
            withhold_truth: false,
            truth_log: "pmet-truth.jsonl".to_string(),
            evaluation: None,
        }
    }
}

impl ServerConfig {
    /// The bind address, checked: a non-loopback address needs a token, the limits must be
    /// positive.
    pub fn bind_ip(&self) -> Result<IpAddr, ServerError> {
        let ip: IpAddr = if self.host == "localhost" {
            IpAddr::from([127, 0, 0, 1])
        } else {
            self.host.parse().map_err(|_| {
                ServerError::Config(format!(
                    "`host` = {:?}: not an IP address (use e.g. 127.0.0.1, ::1 or 0.0.0.0)",
                    self.host
                ))
            })?
        };
        if let Some(plan) = &self.evaluation {
            plan.check(self.token.as_deref())?;
        }
        if !ip.is_loopback() && self.token.as_deref().is_none_or(str::is_empty) {
            return Err(ServerError::Config(format!(
                "`host` = {:?} is not a loopback address: a non-loopback bind requires a token \
                 (--token T; clients send `Authorization: Bearer T`)",
                self.host
            )));
        }
        for (name, v) in [
            ("idle_timeout_s", self.idle_timeout_s),
            ("request_timeout_s", self.request_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1e6) {
                return Err(ServerError::Config(format!(
                    "`{name}` = {v}: must be a positive number of seconds, at most 1e6"
                )));
            }
        }
        for (name, v) in [
            ("max_envs", self.max_envs),
            ("body_limit_bytes", self.body_limit_bytes),
            ("max_batch", self.max_batch),
        ] {
            if v == 0 {
                return Err(ServerError::Config(format!(
                    "`{name}` = 0: must be at least 1"
                )));
            }
        }
        Ok(ip)
    }

    /// Env computations at once (`workers`, or the number of cores).
    pub fn worker_count(&self) -> usize {
        if self.workers > 0 {
            self.workers
        } else {
            std::thread::available_parallelism().map_or(2, |n| n.get())
        }
    }
}
