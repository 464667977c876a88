//! Routes, state, auth, limits and the JSON error mapping.

use crate::config::ServerConfig;
use crate::error::ServerError;
use crate::evaluation::{Caller, Evaluation};
use crate::instance::{parse, CreateRequest, EnvInstance, ResetRequest, StepRequest};
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Extension, Path, Query, Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, MethodRouter};
use axum::{Json, Router};
use rayon::prelude::*;
use serde::Deserialize;
use serde_json::{json, Map, Value};
use sha2::{Digest, Sha256};
use std::collections::hash_map::RandomState;
use std::collections::{HashMap, HashSet};
use std::hash::BuildHasher;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use subtle::ConstantTimeEq;
use tokio::sync::{Notify, Semaphore};

const OPENAPI: &str = include_str!("openapi.json");

/// One live instance: the env behind a lock, and when it was last used.
struct Slot {
    env_id: String,
    /// An async lock: a request waits for its instance before it takes a worker permit.
    env: Arc<tokio::sync::Mutex<EnvInstance>>,
    last_used_ms: AtomicU64,
}

type EnvGuard = tokio::sync::OwnedMutexGuard<EnvInstance>;

/// The server's shared state.
pub struct AppState {
    cfg: ServerConfig,
    envs: Mutex<HashMap<String, Arc<Slot>>>,
    gate: Arc<Semaphore>,
    /// The batch routes' threads (`workers` of them).
    pool: Arc<rayon::ThreadPool>,
    started: Instant,
    ids: RandomState,
    counter: AtomicU64,
    stop: Notify,
    /// With `withhold_truth`: the record the withheld truth goes to.
    truth: Option<Arc<crate::truth::TruthLog>>,
    /// The evaluation mode's state ([`crate::evaluation`]).
    eval: Option<Evaluation>,
}

type Res = Result<Response, ServerError>;

fn ok(v: Value) -> Res {
    Ok(Json(v).into_response())
}

impl AppState {
    /// Fresh state for `cfg`. Fails only if `withhold_truth` is on and its `truth_log` cannot
    /// be opened.
    pub fn new(mut cfg: ServerConfig) -> Result<AppState, ServerError> {
        if let Some(plan) = &cfg.evaluation {
            plan.check(cfg.token.as_deref())?;
            cfg.withhold_truth = true; // an evaluation never hands out its truth
        }
        let eval = cfg.evaluation.clone().map(Evaluation::new);
        let truth = if cfg.withhold_truth {
            Some(Arc::new(crate::truth::TruthLog::open(&cfg.truth_log)?))
        } else {
            None
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.worker_count())
            .thread_name(|i| format!("pmet-serve-batch-{i}"))
            .build()
            .expect("a thread pool");
        Ok(AppState {
            gate: Arc::new(Semaphore::new(cfg.worker_count())),
            pool: Arc::new(pool),
            cfg,
            envs: Mutex::new(HashMap::new()),
            started: Instant::now(),
            ids: RandomState::new(),
            counter: AtomicU64::new(0),
            stop: Notify::new(),
            truth,
            eval,
        })
    }

    /// Number of live instances.
    pub fn len(&self) -> usize {
        self.lock_envs().len()
    }

    /// No live instances.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock_envs(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<Slot>>> {
        // the map is only ever touched by short non-panicking sections
        self.envs.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn now_ms(&self) -> u64 {
        self.started.elapsed().as_millis() as u64
    }

    /// A fresh random u64 (instance ids, unseeded seeds).
    fn entropy(&self) -> u64 {
        self.ids
            .hash_one(self.counter.fetch_add(1, Ordering::Relaxed))
    }

    /// Refuse `caller` an instance of another client's (the evaluation mode).
    fn check_owner(&self, id: &str, caller: Caller) -> Result<(), ServerError> {
        match &self.eval {
            Some(ev) if !ev.may_use(id, caller) => Err(ServerError::Forbidden(format!(
                "instance {id:?} is not this client's: each token sees only the instances it created"
            ))),
            _ => Ok(()),
        }
    }

    fn slot(&self, id: &str) -> Result<Arc<Slot>, ServerError> {
        let envs = self.lock_envs();
        let s = envs
            .get(id)
            .cloned()
            .ok_or_else(|| ServerError::UnknownInstance(id.to_string()))?;
        // under the map lock, so the idle sweeper cannot close it in between
        s.last_used_ms.store(self.now_ms(), Ordering::Relaxed);
        Ok(s)
    }

    /// Run `f` on a blocking thread under the worker gate, turning a panic into an error.
    async fn blocking<T: Send + 'static>(
        &self,
        f: impl FnOnce() -> Result<T, ServerError> + Send + 'static,
    ) -> Result<T, ServerError> {
        let permit = self
            .gate
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| ServerError::Internal("worker gate closed".into()))?;
        tokio::task::spawn_blocking(move || {
            let _permit = permit; // held until the computation ends, even if the client left
            catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
                let what = pmet_env::error::panic_message(p.as_ref());
                Err(ServerError::Internal(format!(
                    "panic in an env computation: {what}"
                )))
            })
        })
        .await
        .map_err(|e| ServerError::Internal(format!("worker lost: {e}")))?
    }

    /// Run `f` on instance `id`: wait for the instance, then for a worker permit; an internal
    /// fault closes the instance (its state is unknown).
    async fn with_env<T: Send + 'static>(
        self: &Arc<Self>,
        id: &str,
        caller: Caller,
        f: impl FnOnce(&mut EnvInstance) -> Result<T, ServerError> + Send + 'static,
    ) -> Result<T, ServerError> {
        self.check_owner(id, caller)?;
        let slot = self.slot(id)?;
        let mut guard: EnvGuard = slot.env.clone().lock_owned().await;
        let r = self.blocking(move || f(&mut guard)).await;
        if matches!(r, Err(ServerError::Internal(_))) {
            self.lock_envs().remove(id);
        }
        r
    }

    /// Close every instance idle longer than the idle timeout (and not in use).
    fn expire(&self) -> usize {
        let limit = (self.cfg.idle_timeout_s * 1e3) as u64;
        let now = self.now_ms();
        let mut envs = self.lock_envs();
        let before = envs.len();
        envs.retain(|_, s| {
            let idle = now.saturating_sub(s.last_used_ms.load(Ordering::Relaxed));
            idle <= limit || s.env.try_lock().is_err()
        });
        before - envs.len()
    }

    /// Start the idle-expiry sweeper (on the current tokio runtime).
    pub fn spawn_expiry(self: &Arc<Self>) {
        let weak = Arc::downgrade(self);
        let period = Duration::from_secs_f64((self.cfg.idle_timeout_s / 4.0).clamp(0.05, 10.0));
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(period);
            loop {
                tick.tick().await;
                let Some(st) = weak.upgrade() else { break };
                let n = st.expire();
                if n > 0 {
                    release_memory();
                    if st.cfg.log_requests {
                        eprintln!("pmet serve: closed {n} idle instance(s)");
                    }
                }
            }
        });
    }

    /// Resolves when a shutdown was requested (route, Ctrl-C or SIGTERM).
    pub async fn shutdown_signal(&self) {
        let ctrl_c = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        #[cfg(unix)]
        let term = async {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut s) => {
                    s.recv().await;
                }
                Err(_) => std::future::pending::<()>().await,
            }
        };
        #[cfg(not(unix))]
        let term = std::future::pending::<()>();
        tokio::select! {
            _ = self.stop.notified() => {}
            _ = ctrl_c => {}
            _ = term => {}
        }
    }
}

// -- handlers ------------------------------------------------------------------------------

/// A body that may be empty or `null` (gym-http-api clients send `null`).
fn optional_body<T: serde::de::DeserializeOwned + Default>(
    b: &[u8],
    what: &str,
) -> Result<T, ServerError> {
    let t = std::str::from_utf8(b).map(str::trim).unwrap_or("x");
    if t.is_empty() || t == "null" {
        Ok(T::default())
    } else {
        parse(b, what)
    }
}

/// An evaluation's create: the given request refused if it sets a seed or another setting,
/// then the request the server makes itself for the next trial, and that trial's index.
fn planned_create(
    ev: &Evaluation,
    caller: Caller,
    body: &[u8],
) -> Result<(CreateRequest, usize), ServerError> {
    if caller == Caller::Operator {
        return Err(ServerError::Forbidden(
            "the operator's token does not play: clients create the evaluation's instances".into(),
        ));
    }
    let raw: Value = parse(body, "create")?;
    let given: CreateRequest = parse(body, "create")?;
    if !matches!(given.seed, None | Some(Value::Null)) {
        return Err(ServerError::Forbidden(
            "this evaluation fixes the seeds: a create takes no seed".into(),
        ));
    }
    ev.check_kwargs(&raw.get("kwargs").cloned())?;
    let k = ev.take_trial()?;
    let trial = &ev.plan.trials[k];
    let mut kwargs = ev.plan.kwargs.clone();
    kwargs.insert("scenario".into(), trial.scenario.clone());
    let req = CreateRequest {
        env_id: given.env_id,
        seed: Some(json!(trial.seed)),
        kwargs: Some(parse(
            &serde_json::to_vec(&kwargs).unwrap_or_default(),
            "the plan's kwargs",
        )?),
    };
    Ok((req, k))
}

async fn create(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    body: Bytes,
) -> Res {
    let (req, trial) = match &st.eval {
        Some(ev) => {
            let (r, k) = planned_create(ev, caller, &body)?;
            (r, Some(k))
        }
        None => (parse(&body, "create")?, None),
    };
    let max = st.cfg.max_envs;
    if st.len() >= max {
        return Err(ServerError::TooManyInstances(max));
    }
    let entropy = st.entropy();
    let truth = st.truth.clone();
    let mut env = st
        .blocking(move || EnvInstance::create(req, entropy, truth))
        .await?;
    let mut envs = st.lock_envs();
    if envs.len() >= max {
        return Err(ServerError::TooManyInstances(max));
    }
    let id = loop {
        let id = format!("{:08x}", st.entropy() as u32);
        if !envs.contains_key(&id) {
            break id;
        }
    };
    env.id = id.clone();
    let mut reply = json!({ "instance_id": id });
    if let (Some(k), Some(ev)) = (trial, &st.eval) {
        let t = &ev.plan.trials[k];
        env.for_trial(k, ev.plan.iterations, t.seed)?;
        ev.own(&id, caller);
        reply = json!({
            "instance_id": id,
            "trial": k + 1,
            "trials": ev.plan.trials.len(),
            "iterations": ev.plan.iterations,
            "agent_seed": t.agent_seed,
            "scenario": ev.plan.scenario_name,
            "kwargs": ev.plan.kwargs,
        });
    }
    envs.insert(
        id.clone(),
        Arc::new(Slot {
            env_id: env.env_id.clone(),
            env: Arc::new(tokio::sync::Mutex::new(env)),
            last_used_ms: AtomicU64::new(st.now_ms()),
        }),
    );
    drop(envs);
    ok(reply)
}

async fn list(State(st): State<Arc<AppState>>, Extension(caller): Extension<Caller>) -> Res {
    let envs = st.lock_envs();
    let all: Map<String, Value> = envs
        .iter()
        .filter(|(k, _)| st.eval.as_ref().is_none_or(|ev| ev.may_use(k, caller)))
        .map(|(k, s)| (k.clone(), Value::String(s.env_id.clone())))
        .collect();
    ok(json!({ "all_envs": all }))
}

async fn reset(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
    body: Bytes,
) -> Res {
    let req: ResetRequest = optional_body(&body, "reset")?;
    let entropy = st.entropy();
    ok(st
        .with_env(&id, caller, move |e| e.reset(req, entropy))
        .await?)
}

impl AppState {
    /// After a step: count the evaluation trial whose last iteration it ended; once every
    /// trial has, stop the server when the last instance closes or after
    /// [`crate::evaluation::CLOSE_GRACE`].
    fn after_step(self: &Arc<Self>, done: bool) {
        if let (true, Some(ev)) = (done, &self.eval) {
            if ev.finish_trial() {
                let weak = Arc::downgrade(self);
                tokio::spawn(async move {
                    tokio::time::sleep(crate::evaluation::CLOSE_GRACE).await;
                    if let Some(st) = weak.upgrade() {
                        st.stop.notify_one();
                    }
                });
            }
        }
    }
}

async fn step(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
    body: Bytes,
) -> Res {
    let req: StepRequest = parse(&body, "step")?;
    let (v, done) = st
        .with_env(&id, caller, move |e| {
            let v = e.step(&req)?;
            Ok((v, e.take_trial_done()))
        })
        .await?;
    st.after_step(done);
    ok(v)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RewardRequest {
    achieved_goal: Vec<[f64; 4]>,
    desired_goal: Vec<[f64; 4]>,
    /// Each row's failure penalty (the infos' `failure_penalty`); none: 0.
    #[serde(default)]
    failure_penalty: Option<Vec<f64>>,
}

async fn compute_reward(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
    body: Bytes,
) -> Res {
    let req: RewardRequest = parse(&body, "compute_reward")?;
    ok(st
        .with_env(&id, caller, move |e| {
            e.compute_reward(
                &req.achieved_goal,
                &req.desired_goal,
                req.failure_penalty.as_deref(),
            )
        })
        .await?)
}

async fn action_space(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
) -> Res {
    ok(json!({ "info": st.with_env(&id, caller, |e| Ok(e.action_space())).await? }))
}

async fn observation_space(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
) -> Res {
    ok(json!({ "info": st.with_env(&id, caller, |e| Ok(e.observation_space())).await? }))
}

async fn sample(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
) -> Res {
    ok(json!({ "action": st.with_env(&id, caller, |e| Ok(e.sample())).await? }))
}

async fn contains(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path((id, x)): Path<(String, String)>,
) -> Res {
    ok(json!({ "member": st.with_env(&id, caller, move |e| Ok(e.contains(&x))).await? }))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderQuery {
    width: Option<u32>,
    height: Option<u32>,
    format: Option<String>,
}

async fn render(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
    Query(q): Query<RenderQuery>,
) -> Res {
    let raw = match q.format.as_deref() {
        None | Some("png") => false,
        Some("raw") => true,
        Some(f) => {
            return Err(ServerError::BadRequest(format!(
                "invalid query `format` = {f:?}: png (default) or raw"
            )))
        }
    };
    let (bytes, w, h) = st
        .with_env(&id, caller, move |e| {
            let (dw, dh) = e.render_size();
            let (w, h) = (q.width.unwrap_or(dw), q.height.unwrap_or(dh));
            if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
                return Err(ServerError::BadRequest(format!(
                    "invalid render size {w}×{h}: width and height must be 16..4096"
                )));
            }
            if e.withholds_truth() {
                return Err(ServerError::TruthWithheld(
                    "rendering is refused: this server withholds the ground truth \
                     (withhold_truth), and the rendering draws the true object"
                        .into(),
                ));
            }
            let b = if raw {
                pmet_env::render::render(e.task(), w, h)
            } else {
                pmet_env::render::render_png(e.task(), w, h)?
            };
            Ok((b, w, h))
        })
        .await?;
    let ct = if raw {
        "application/octet-stream"
    } else {
        "image/png"
    };
    Ok((
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(ct)),
            (
                header::HeaderName::from_static("x-width"),
                HeaderValue::from(w),
            ),
            (
                header::HeaderName::from_static("x-height"),
                HeaderValue::from(h),
            ),
        ],
        bytes,
    )
        .into_response())
}

async fn close(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    Path(id): Path<String>,
) -> Res {
    st.check_owner(&id, caller)?;
    let slot = st
        .lock_envs()
        .remove(&id)
        .ok_or(ServerError::UnknownInstance(id))?;
    drop(slot); // freed here unless a computation still holds it
    release_memory();
    if st.eval.as_ref().is_some_and(Evaluation::all_finished) && st.lock_envs().is_empty() {
        st.stop.notify_one(); // the evaluation is over and its last instance closed
    }
    Ok(StatusCode::NO_CONTENT.into_response())
}

/// Hand freed heap pages back to the OS, so the server's memory returns to its baseline after
/// instances close (glibc keeps freed memory in its arenas otherwise).
#[allow(unsafe_code)]
fn release_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free memory of the allocator; it takes no pointers and
    // is thread-safe.
    unsafe {
        libc::malloc_trim(0);
    }
}

async fn monitor(Path(_id): Path<String>) -> Res {
    Err(ServerError::NoRoute(
        "the gym-http-api monitor routes are not supported (Gymnasium removed the Monitor); \
         record episodes on the client"
            .into(),
    ))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchStepItem {
    instance_id: String,
    action: Value,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchStep {
    steps: Vec<BatchStepItem>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchResetItem {
    instance_id: String,
    #[serde(default)]
    seed: Option<Value>,
    #[serde(default)]
    options: Option<crate::instance::ResetOptionsBody>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchReset {
    resets: Vec<BatchResetItem>,
}

impl AppState {
    /// Resolve the slots of a batch (all ids live, none twice).
    fn batch_slots<'a>(
        &self,
        ids: impl Iterator<Item = &'a str>,
        caller: Caller,
    ) -> Result<Vec<(String, Arc<Slot>)>, ServerError> {
        let mut seen = HashSet::new();
        let mut out = Vec::new();
        for id in ids {
            self.check_owner(id, caller)?;
            if !seen.insert(id) {
                return Err(ServerError::BadRequest(format!(
                    "instance_id {id:?} appears twice in one batch"
                )));
            }
            out.push((id.to_string(), self.slot(id)?));
        }
        if out.len() > self.cfg.max_batch {
            return Err(ServerError::BadRequest(format!(
                "batch of {} instances exceeds max_batch = {}",
                out.len(),
                self.cfg.max_batch
            )));
        }
        Ok(out)
    }
}

/// Per-item result of a batch: the single-instance response, or `{"error": {...}}`.
fn item_result(r: Result<Value, ServerError>) -> Value {
    r.unwrap_or_else(|e| json!({ "error": e.body() }))
}

impl AppState {
    /// Lock the instances of a batch (in id order, so that two batches never wait on each
    /// other), then take one worker permit and run `f` on each instance in parallel on the
    /// batch pool. Instances whose item hit an internal fault are closed.
    async fn run_batch<T: Send + 'static>(
        self: &Arc<Self>,
        slots: Vec<(String, Arc<Slot>)>,
        items: Vec<T>,
        f: impl Fn(&mut EnvInstance, T) -> Result<Value, ServerError> + Send + Sync + 'static,
    ) -> Result<Vec<Value>, ServerError> {
        let mut order: Vec<usize> = (0..slots.len()).collect();
        order.sort_by(|a, b| slots[*a].0.cmp(&slots[*b].0));
        let mut guards: Vec<Option<EnvGuard>> = (0..slots.len()).map(|_| None).collect();
        for k in order {
            guards[k] = Some(slots[k].1.env.clone().lock_owned().await);
        }
        let pool = self.pool.clone();
        let results: Vec<Result<Value, ServerError>> = self
            .blocking(move || {
                Ok(pool.install(|| {
                    guards
                        .into_par_iter()
                        .zip(items)
                        .map(|(g, it)| {
                            let mut g = g.expect("locked");
                            catch_unwind(AssertUnwindSafe(|| f(&mut g, it))).unwrap_or_else(|_| {
                                Err(ServerError::Internal("panic in an env computation".into()))
                            })
                        })
                        .collect()
                }))
            })
            .await?;
        let mut envs = self.lock_envs();
        for ((id, _), r) in slots.iter().zip(&results) {
            if matches!(r, Err(ServerError::Internal(_))) {
                envs.remove(id);
            }
        }
        drop(envs);
        Ok(results.into_iter().map(item_result).collect())
    }
}

async fn batch_step(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    body: Bytes,
) -> Res {
    let req: BatchStep = parse(&body, "batch step")?;
    let slots = st.batch_slots(req.steps.iter().map(|s| s.instance_id.as_str()), caller)?;
    let items: Vec<StepRequest> = req
        .steps
        .into_iter()
        .map(|s| StepRequest {
            action: s.action,
            render: None,
        })
        .collect();
    let results = st
        .run_batch(slots, items, |e, r| {
            let mut v = e.step(&r)?;
            if e.take_trial_done() {
                v["_trial_done"] = json!(true);
            }
            Ok(v)
        })
        .await?;
    let results: Vec<Value> = results
        .into_iter()
        .map(|mut v| {
            if let Some(o) = v.as_object_mut() {
                if o.remove("_trial_done").is_some() {
                    st.after_step(true);
                }
            }
            v
        })
        .collect();
    ok(json!({ "results": results }))
}

async fn batch_reset(
    State(st): State<Arc<AppState>>,
    Extension(caller): Extension<Caller>,
    body: Bytes,
) -> Res {
    let req: BatchReset = parse(&body, "batch reset")?;
    let slots = st.batch_slots(req.resets.iter().map(|s| s.instance_id.as_str()), caller)?;
    let items: Vec<(ResetRequest, u64)> = req
        .resets
        .into_iter()
        .map(|r| {
            (
                ResetRequest {
                    seed: r.seed,
                    options: r.options,
                },
                st.entropy(),
            )
        })
        .collect();
    let results = st
        .run_batch(slots, items, |e, (r, ent)| e.reset(r, ent))
        .await?;
    ok(json!({ "results": results }))
}

async fn shutdown(State(st): State<Arc<AppState>>, Extension(caller): Extension<Caller>) -> Res {
    if st.eval.is_some() && caller != Caller::Operator {
        return Err(ServerError::Forbidden(
            "only the operator's token shuts an evaluation server down".into(),
        ));
    }
    st.stop.notify_one();
    ok(json!({ "message": "Server shutting down" }))
}

async fn health(State(st): State<Arc<AppState>>) -> Res {
    let mut v = json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "instances": st.len(),
        "max_envs": st.cfg.max_envs,
        "workers": st.cfg.worker_count(),
    });
    if let Some(ev) = &st.eval {
        v["evaluation"] = json!({
            "scenario": ev.plan.scenario_name,
            "trials": ev.plan.trials.len(),
            "iterations": ev.plan.iterations,
            "finished": ev.finished(),
        });
    }
    ok(v)
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI).into_response()
}

async fn no_route(method: Method, uri: axum::http::Uri) -> ServerError {
    ServerError::NoRoute(format!(
        "no route {method} {}; the routes are listed at GET /v1/openapi.json",
        uri.path()
    ))
}

async fn wrong_method(method: Method, uri: axum::http::Uri) -> Response {
    let msg = format!(
        "method {method} is not allowed on {}; see GET /v1/openapi.json for the methods of each route",
        uri.path()
    );
    (
        StatusCode::METHOD_NOT_ALLOWED,
        Json(json!({"message": msg, "kind": "method_not_allowed", "status": 405})),
    )
        .into_response()
}

// -- middleware ----------------------------------------------------------------------------

/// Bearer-token check (constant-time), when a token is configured.
async fn auth(State(st): State<Arc<AppState>>, mut req: Request, next: Next) -> Response {
    let mut caller = Caller::Anyone;
    if let Some(token) = st.cfg.token.as_deref() {
        // the scheme is case-insensitive (RFC 7235)
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|h| h.to_str().ok())
            .and_then(|h| {
                let (scheme, rest) = h.split_once(' ')?;
                scheme.eq_ignore_ascii_case("bearer").then_some(rest.trim())
            })
            .unwrap_or("");
        // digests of equal length, compared in constant time: neither the content nor the
        // length of the token leaks through timing
        let digest = |s: &str| Sha256::digest(s.as_bytes());
        if bool::from(digest(given).as_slice().ct_eq(digest(token).as_slice())) {
            caller = Caller::Operator;
        } else if let Some(k) = st.eval.as_ref().and_then(|ev| ev.client_of(given)) {
            caller = Caller::Client(k);
        } else {
            return ServerError::Unauthorized.into_response();
        }
    }
    req.extensions_mut().insert(caller);
    next.run(req).await
}

/// The per-request time limit and the request log.
async fn limits(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let (method, path) = (req.method().clone(), req.uri().path().to_string());
    let t0 = Instant::now();
    let limit = st.cfg.request_timeout_s;
    let r = match tokio::time::timeout(Duration::from_secs_f64(limit), next.run(req)).await {
        Ok(r) => r,
        Err(_) => ServerError::Timeout(limit).into_response(),
    };
    if st.cfg.log_requests {
        eprintln!(
            "pmet serve: {method} {path} -> {} in {:.1} ms",
            r.status().as_u16(),
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    r
}

/// Every error response is JSON `{"message": ...}`: axum's own rejections (oversize body,
/// bad path, wrong method) are rewritten.
async fn json_errors(r: Response) -> Response {
    let status = r.status();
    let is_json = r
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return r;
    }
    let bytes = axum::body::to_bytes(r.into_body(), 64 << 10)
        .await
        .unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes).trim().to_string();
    let message = if status == StatusCode::PAYLOAD_TOO_LARGE {
        format!("request body too large ({text})")
    } else if text.is_empty() {
        status.canonical_reason().unwrap_or("error").to_string()
    } else {
        text
    };
    let kind = match status {
        StatusCode::PAYLOAD_TOO_LARGE => "payload_too_large",
        StatusCode::METHOD_NOT_ALLOWED => "method_not_allowed",
        s if s.is_client_error() => "bad_request",
        _ => "internal",
    };
    (
        status,
        Json(json!({"message": message, "kind": kind, "status": status.as_u16()})),
    )
        .into_response()
}

/// Register `path` with and without its trailing slash (gym-http-api clients differ).
fn both(
    r: Router<Arc<AppState>>,
    path: &str,
    m: MethodRouter<Arc<AppState>>,
) -> Router<Arc<AppState>> {
    let alt = match path.strip_suffix('/') {
        Some(p) => p.to_string(),
        None => format!("{path}/"),
    };
    r.route(path, m.clone()).route(&alt, m)
}

/// The server's router over `state`.
pub fn router(state: Arc<AppState>) -> Router {
    let mut r: Router<Arc<AppState>> = Router::new();
    for (path, m) in [
        ("/v1/envs/", post(create).get(list)),
        ("/v1/envs/{id}/reset/", post(reset)),
        ("/v1/envs/{id}/step/", post(step)),
        ("/v1/envs/{id}/compute_reward/", post(compute_reward)),
        ("/v1/envs/{id}/action_space/", get(action_space)),
        ("/v1/envs/{id}/observation_space/", get(observation_space)),
        ("/v1/envs/{id}/action_space/sample", get(sample)),
        ("/v1/envs/{id}/action_space/contains/{x}", get(contains)),
        ("/v1/envs/{id}/render/", get(render)),
        ("/v1/envs/{id}/close/", post(close)),
        ("/v1/envs/{id}/monitor/start/", post(monitor)),
        ("/v1/envs/{id}/monitor/close/", post(monitor)),
        ("/v1/batch/step/", post(batch_step)),
        ("/v1/batch/reset/", post(batch_reset)),
        ("/v1/shutdown/", post(shutdown)),
        ("/v1/health/", get(health)),
        ("/v1/openapi.json", get(openapi)),
    ] {
        r = both(r, path, m);
    }
    let limit = state.cfg.body_limit_bytes;
    r.fallback(no_route)
        .method_not_allowed_fallback(wrong_method)
        .layer(DefaultBodyLimit::max(limit))
        .layer(middleware::from_fn_with_state(state.clone(), limits))
        .layer(middleware::from_fn_with_state(state.clone(), auth))
        .layer(middleware::map_response(json_errors))
        .with_state(state)
}
