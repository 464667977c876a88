//! One env instance of the server: `PMETPush-v0` on the same Rust task as the Python front
//! (its push budget, `max_episode_steps`, truncates in the task), so a seeded run gives the
//! same bits here and there.

use crate::error::ServerError;
use crate::truth::{take_truth, TruthLog};
use pmet_env::suite::TableSource;
use pmet_env::task::{Action, ActionMode, PushTask, ResetOptions, RewardMode, TaskSettings};
use pmet_env::{Pose, Scenario, ValidScenario};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};
use std::sync::Arc;

/// The env ids this server makes (`pmet:PMETPush-v0` is the same env, as in `gymnasium.make`).
pub const ENV_IDS: [&str; 2] = ["PMETPush-v0", "pmet:PMETPush-v0"];

/// Observation layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObsMode {
    /// The flat vector (`Box`).
    #[default]
    Vector,
    /// `Dict(observation, achieved_goal, desired_goal)` for goal-conditioned learners.
    Goal,
}

fn default_scenario() -> Value {
    Value::String("peanut".into())
}
fn default_steps() -> Option<u32> {
    Some(50)
}
fn default_side() -> u32 {
    480
}
fn default_true() -> bool {
    true
}

fn default_shaping_gamma() -> f64 {
    pmet_env::task::reward::DEFAULT_SHAPING_GAMMA
}

/// The env kwargs of a create request: the keyword arguments of
/// `gymnasium.make("PMETPush-v0", ...)` that make sense remotely.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvKwargs {
    /// A shipped scenario name, a suite split (`suite:SPLIT`: a table drawn at every trial) or
    /// table (`suite:SPLIT/INDEX`), or a whole scenario as a JSON object. Default `peanut`.
    /// (Paths are not accepted: a remote caller may not make the server read files.)
    #[serde(default = "default_scenario")]
    pub scenario: Value,
    /// `continuous` (default) or `discrete`.
    #[serde(default)]
    pub action_mode: Option<ActionMode>,
    /// `vector` (default) or `goal`.
    #[serde(default)]
    pub obs_mode: ObsMode,
    /// `sparse` (default) or `dense`.
    #[serde(default)]
    pub reward_mode: Option<RewardMode>,
    /// Append ground truth to the observation. Default false.
    #[serde(default)]
    pub privileged: bool,
    /// Push-point bins of the discrete action. Default: the outline's perimeter over 3 mm.
    #[serde(default)]
    pub point_bins: Option<usize>,
    /// Ground-truth success tolerance, m. Default: the scenario's (1 mm).
    #[serde(default)]
    pub success_tolerance: Option<f64>,
    /// Points of the acquired shape appended to the observation. Default 0.
    #[serde(default)]
    pub shape_points: usize,
    /// Pushes of the trial's history appended to the observation (the task's `history`).
    /// Default 0.
    #[serde(default)]
    pub history: usize,
    /// The angled action (the task's `push_angles`): a third component, the push angle.
    /// Default false.
    #[serde(default)]
    pub push_angles: bool,
    /// Iterations after which a reset starts a new trial. Default none.
    #[serde(default)]
    pub trial_iterations: Option<u64>,
    /// The push budget of an episode (the task's `max_pushes`): it truncates the episode and
    /// prices a failure. A positive integer; default 50 (as registered).
    #[serde(default = "default_steps")]
    pub max_episode_steps: Option<u32>,
    /// Price a failure (the task's `failure_penalty`: −1 for the failing push). Default true.
    #[serde(default = "default_true")]
    pub failure_penalty: bool,
    /// The dense reward's shaping discount (the task's `shaping_gamma`), in (0, 1]. Default 1.
    #[serde(default = "default_shaping_gamma")]
    pub shaping_gamma: f64,
    /// On a suite split: draw from its first K tables only (the task's `num_tables`). Default
    /// none: any table.
    #[serde(default)]
    pub num_tables: Option<u32>,
    /// `None` or `"rgb_array"`; rendering is always available from the render route.
    #[serde(default)]
    pub render_mode: Option<String>,
    /// Render width, px. Default 480.
    #[serde(default = "default_side")]
    pub width: u32,
    /// Render height, px. Default 480.
    #[serde(default = "default_side")]
    pub height: u32,
}

impl Default for EnvKwargs {
    fn default() -> Self {
        serde_json::from_value(json!({})).expect("defaults")
    }
}

/// Parse JSON `text` as `T`, naming the offending field in the error.
pub fn parse<T: serde::de::DeserializeOwned>(text: &[u8], what: &str) -> Result<T, ServerError> {
    let de = &mut serde_json::Deserializer::from_slice(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            ServerError::BadRequest(format!("malformed JSON in the {what} body: {inner}"))
        } else {
            ServerError::BadRequest(format!("invalid {what} body: field `{path}`: {inner}"))
        }
    })
}

/// A request's `seed` as a u64: an integer in [0, 2**63), as the Python env takes, or an
/// invalid argument with the Python env's message (`invalid argument `seed` = -1: must be an
/// int in [0, 2**63)`). JSON `null` or no seed is `None`.
pub fn seed_arg(v: &Option<Value>) -> Result<Option<u64>, ServerError> {
    match v {
        None | Some(Value::Null) => Ok(None),
        Some(x) => match x.as_u64().filter(|s| *s < 1 << 63) {
            Some(s) => Ok(Some(s)),
            None => Err(ServerError::Env(pmet_env::PmetError::InvalidArgument {
                field: "seed".into(),
                value: x.to_string(),
                reason: "must be an int in [0, 2**63)".into(),
            })),
        },
    }
}

/// Body of `POST /v1/envs/`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CreateRequest {
    /// `PMETPush-v0`.
    pub env_id: String,
    /// Seed of the first reset (and of `action_space/sample`), unless a reset gives one: an
    /// integer in [0, 2**63) (checked by [`seed_arg`]).
    #[serde(default)]
    pub seed: Option<Value>,
    /// Env kwargs.
    #[serde(default)]
    pub kwargs: Option<EnvKwargs>,
}

/// `options` of a reset.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetOptionsBody {
    /// Start a new trial.
    #[serde(default)]
    pub new_trial: bool,
    /// Goal pose of M `[x, y, theta]`.
    #[serde(default)]
    pub goal: Option<[f64; 3]>,
    /// Start pose of the object `[x, y, theta]` (implies a new trial).
    #[serde(default)]
    pub start_pose: Option<[f64; 3]>,
}

/// Body of `POST /v1/envs/{id}/reset/` (may be empty or `null`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetRequest {
    /// Seed: a new trial, deterministically. An integer in [0, 2**63) (checked by
    /// [`seed_arg`]).
    #[serde(default)]
    pub seed: Option<Value>,
    /// Reset options.
    #[serde(default)]
    pub options: Option<ResetOptionsBody>,
}

/// Body of `POST /v1/envs/{id}/step/`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRequest {
    /// The action: two numbers (`[position, length]` in [-1, 1], continuous) or two integers
    /// (`[point bin, length bin]`, discrete).
    pub action: Value,
    /// Accepted for gym-http-api clients; the server never opens a window (use the render
    /// route).
    #[serde(default)]
    pub render: Option<bool>,
}

/// One env instance.
pub struct EnvInstance {
    /// The env id it was created with.
    pub env_id: String,
    task: PushTask,
    kwargs: EnvKwargs,
    action_mode: ActionMode,
    pending_seed: Option<u64>,
    started: bool,
    rng: ChaCha8Rng,
    /// The instance id (set by the server once it is registered), for the truth record.
    pub id: String,
    /// With `withhold_truth`: where this instance's ground truth goes instead of its replies.
    truth: Option<Arc<TruthLog>>,
    /// In the evaluation mode: the trial this instance plays.
    trial: Option<EvalTrial>,
}

/// The trial an instance of an evaluation plays ([`crate::evaluation`]).
#[derive(Debug, Clone, Copy)]
pub struct EvalTrial {
    /// Its index in the plan.
    pub index: usize,
    /// Iterations in the trial.
    pub iterations: u64,
    /// Resets made (iterations started).
    pub started: u64,
    /// The last iteration has ended.
    pub done: bool,
}

impl EnvInstance {
    /// Make an instance from a create request. `entropy` seeds what the request leaves
    /// unseeded; `truth`, when the server withholds the ground truth, is where it goes.
    pub fn create(
        req: CreateRequest,
        entropy: u64,
        truth: Option<Arc<TruthLog>>,
    ) -> Result<EnvInstance, ServerError> {
        if !ENV_IDS.contains(&req.env_id.as_str()) {
            return Err(ServerError::BadRequest(format!(
                "unknown env_id {:?}: this server makes PMETPush-v0",
                req.env_id
            )));
        }
        let given_seed = seed_arg(&req.seed)?;
        let kwargs = req.kwargs.unwrap_or_default();
        if let Some(m) = kwargs.render_mode.as_deref() {
            if m != "rgb_array" {
                return Err(ServerError::BadRequest(format!(
                    "invalid env kwarg `render_mode` = {m:?}: must be null or \"rgb_array\" \
                     (a server opens no window)"
                )));
            }
        }
        let scenario = match &kwargs.scenario {
            Value::String(name) if name.starts_with("suite:") => TableSource::load(name)?,
            Value::String(name) => {
                if !Scenario::shipped_names().contains(&name.as_str()) {
                    return Err(ServerError::Env(pmet_env::PmetError::Scenario {
                        scenario: name.clone(),
                        field: "kwargs.scenario".into(),
                        message: format!(
                            "not a shipped scenario ({}) or a suite table (suite:SPLIT, \
                             suite:SPLIT/INDEX); send a whole scenario as a JSON object instead \
                             (the server reads no files)",
                            Scenario::shipped_names().join(", ")
                        ),
                    }));
                }
                ValidScenario::load(name)?.into()
            }
            Value::Object(_) => {
                let origin = kwargs
                    .scenario
                    .get("name")
                    .and_then(Value::as_str)
                    .unwrap_or("<inline>");
                ValidScenario::from_json(&kwargs.scenario.to_string(), origin)?.into()
            }
            other => {
                return Err(ServerError::BadRequest(format!(
                    "invalid env kwarg `scenario` = {other}: a shipped name or a scenario object"
                )))
            }
        };
        if truth.is_some() && kwargs.privileged {
            return Err(ServerError::TruthWithheld(
                "invalid env kwarg `privileged` = true: this server withholds the ground truth \
                 (withhold_truth), and a privileged observation is ground truth"
                    .into(),
            ));
        }
        let max_pushes = kwargs
            .max_episode_steps
            .filter(|n| *n >= 1)
            .ok_or_else(|| {
                ServerError::BadRequest(format!(
                    "invalid env kwarg `max_episode_steps` = {}: must be a positive integer (the \
                 push budget, which truncates the episode and prices a failure)",
                    kwargs
                        .max_episode_steps
                        .map_or("null".to_string(), |n| n.to_string())
                ))
            })?;
        let action_mode = kwargs.action_mode.unwrap_or(ActionMode::Continuous);
        let settings = TaskSettings {
            action_mode,
            reward_mode: kwargs.reward_mode.unwrap_or(RewardMode::Sparse),
            privileged: kwargs.privileged,
            point_bins: kwargs.point_bins,
            success_tolerance: kwargs.success_tolerance,
            shape_points: kwargs.shape_points,
            history: kwargs.history,
            push_angles: kwargs.push_angles,
            trial_iterations: kwargs.trial_iterations,
            max_pushes,
            failure_penalty: kwargs.failure_penalty,
            shaping_gamma: kwargs.shaping_gamma,
            num_tables: kwargs.num_tables,
        };
        let task = PushTask::from_source(scenario, settings)?;
        let seed = given_seed.unwrap_or(entropy);
        Ok(EnvInstance {
            env_id: req.env_id,
            task,
            kwargs,
            action_mode,
            pending_seed: given_seed,
            started: false,
            // the sampling stream is separate from the env's own streams
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5A3F_1E00_0000),
            id: String::new(),
            truth,
            trial: None,
        })
    }

    /// Make this the instance of trial `index` of an evaluation of `iterations` iterations:
    /// its resets then take no seed or options, the first starts the trial from its seed, and
    /// after `iterations` the trial is over. Its creation goes to the truth record with the
    /// trial's seed and settings.
    pub fn for_trial(
        &mut self,
        index: usize,
        iterations: u64,
        seed: u64,
    ) -> Result<(), ServerError> {
        self.trial = Some(EvalTrial {
            index,
            iterations,
            started: 0,
            done: false,
        });
        if let Some(log) = &self.truth {
            let kwargs = serde_json::to_value(&self.kwargs)
                .map_err(|e| ServerError::Internal(format!("kwargs: {e}")))?;
            log.append(&json!({
                "instance_id": self.id,
                "event": "create",
                "trial_index": index,
                "seed": seed,
                "settings": kwargs,
            }))?;
        }
        Ok(())
    }

    /// Whether the evaluation trial of this instance has just had its last iteration end
    /// (once: the flag is taken).
    pub fn take_trial_done(&mut self) -> bool {
        match &mut self.trial {
            Some(t) if t.done => {
                t.done = false;
                t.started = u64::MAX; // counted once, and no further reset
                true
            }
            _ => false,
        }
    }

    /// Whether this instance withholds the ground truth.
    pub fn withholds_truth(&self) -> bool {
        self.truth.is_some()
    }

    /// The info of a reply: the task's, without the ground truth when it is withheld (which
    /// then goes to the truth record with what the step reported).
    fn reply_info(
        &self,
        info: &pmet_env::task::TaskInfo,
        event: &str,
        ended: (bool, bool),
        action: Option<&Value>,
    ) -> Result<Value, ServerError> {
        let mut v =
            serde_json::to_value(info).map_err(|e| ServerError::Internal(format!("info: {e}")))?;
        if let Some(log) = &self.truth {
            let mut line = take_truth(&mut v);
            line.insert("instance_id".into(), json!(self.id));
            line.insert("event".into(), json!(event));
            if let Some(t) = &self.trial {
                line.insert("trial_index".into(), json!(t.index));
            }
            if let Some(a) = action {
                line.insert("action".into(), a.clone());
            }
            line.insert("trial".into(), json!(info.trial));
            line.insert("iteration".into(), json!(info.iteration));
            line.insert("pushes".into(), json!(info.pushes));
            line.insert("terminated".into(), json!(ended.0));
            line.insert("truncated".into(), json!(ended.1));
            line.insert("failure".into(), json!(info.failure));
            log.append(&Value::Object(line))?;
        }
        Ok(v)
    }

    /// Render size (width, height) from the kwargs.
    pub fn render_size(&self) -> (u32, u32) {
        (self.kwargs.width, self.kwargs.height)
    }

    /// The task (for rendering).
    pub fn task(&self) -> &PushTask {
        &self.task
    }

    /// The observation of a reply. The goal mode's split is the task's
    /// ([`pmet_env::task::goals_of`]), sent in f64: the client rounds it to the float32
    /// [`pmet_env::task::GoalObservation`] the Python env gives.
    fn obs(&self, o: &[f64]) -> Value {
        match self.kwargs.obs_mode {
            ObsMode::Vector => json!(o),
            ObsMode::Goal => {
                let (achieved, desired) = pmet_env::task::goals_of(o);
                json!({
                    "observation": o,
                    "achieved_goal": achieved,
                    "desired_goal": desired,
                })
            }
        }
    }

    /// Reset: `{"observation", "info"}`.
    pub fn reset(&mut self, req: ResetRequest, entropy: u64) -> Result<Value, ServerError> {
        if let Some(t) = &mut self.trial {
            if !matches!(req.seed, None | Some(Value::Null)) || req.options.is_some() {
                return Err(ServerError::Forbidden(
                    "this evaluation fixes the seeds and the goals: a reset takes no seed and no options".into(),
                ));
            }
            if t.started >= t.iterations {
                return Err(ServerError::Forbidden(format!(
                    "this trial's {} iterations are done: close the instance and create another for the next trial",
                    t.iterations
                )));
            }
            t.started += 1;
        }
        let given_seed = seed_arg(&req.seed)?;
        let o = req.options.unwrap_or_default();
        let pose = |p: Option<[f64; 3]>| p.map(|p| Pose::new(p[0], p[1], p[2]));
        let opts = ResetOptions {
            new_trial: o.new_trial,
            goal: pose(o.goal),
            start_pose: pose(o.start_pose),
        };
        // as the Python env: the first reset without a seed seeds a new trial
        let seed = given_seed
            .or_else(|| self.pending_seed.take())
            .or(if self.started { None } else { Some(entropy) });
        let (obs, info) = self.task.reset(seed, &opts)?;
        self.pending_seed = None;
        self.started = true;
        let info = self.reply_info(&info, "reset", (false, false), None)?;
        Ok(json!({"observation": self.obs(&obs), "info": info}))
    }

    fn action(&self, a: &Value) -> Result<Action, ServerError> {
        let bad = |why: &str| {
            ServerError::Env(pmet_env::PmetError::InvalidArgument {
                field: "action".into(),
                value: a.to_string(),
                reason: why.into(),
            })
        };
        let angled = self.kwargs.push_angles;
        let want = if angled {
            "expected an array of three numbers (position, length, angle)"
        } else {
            "expected an array of two numbers"
        };
        let n = if angled { 3 } else { 2 };
        let items = a
            .as_array()
            .filter(|v| v.len() == n)
            .ok_or_else(|| bad(want))?;
        let nums: Vec<f64> = items
            .iter()
            .map(|v| v.as_f64().ok_or_else(|| bad(want)))
            .collect::<Result<_, _>>()?;
        Action::from_numbers(self.action_mode, angled, &nums).map_err(ServerError::Env)
    }

    /// Step: `{"observation", "reward", "terminated", "truncated", "done", "info"}` (`done` =
    /// terminated or truncated, for gym-http-api clients).
    pub fn step(&mut self, req: &StepRequest) -> Result<Value, ServerError> {
        if !self.started {
            return Err(ServerError::Env(pmet_env::PmetError::InvalidArgument {
                field: "step".into(),
                value: "before reset".into(),
                reason: "call reset first (POST /v1/envs/{id}/reset/)".into(),
            }));
        }
        let action = self.action(&req.action)?;
        let (obs, mut reward, terminated, truncated, info) = self.task.step(&action)?;
        if self.kwargs.obs_mode == ObsMode::Goal {
            // as the Python env: the reward of the float32 goals, and the failure's penalty
            reward = self.task.goal_step_reward(&obs, &info);
        }
        let info = self.reply_info(&info, "step", (terminated, truncated), Some(&req.action))?;
        if let Some(t) = &mut self.trial {
            if (terminated || truncated) && t.started == t.iterations {
                t.done = true;
            }
        }
        Ok(json!({
            "observation": self.obs(&obs),
            "reward": reward,
            "terminated": terminated,
            "truncated": truncated,
            "done": terminated || truncated,
            "info": info,
        }))
    }

    /// Goal rewards of (N, 4) achieved and desired goals, plus each row's failure penalty (the
    /// infos' `failure_penalty`, none: 0): `{"reward": [...]}`.
    pub fn compute_reward(
        &self,
        achieved: &[[f64; 4]],
        desired: &[[f64; 4]],
        failure_penalty: Option<&[f64]>,
    ) -> Result<Value, ServerError> {
        if let Some(p) = failure_penalty {
            if p.len() != achieved.len() {
                return Err(ServerError::BadRequest(format!(
                    "`failure_penalty` has {} rows and `achieved_goal` {}: they must match",
                    p.len(),
                    achieved.len()
                )));
            }
        }
        if achieved.len() != desired.len() {
            return Err(ServerError::BadRequest(format!(
                "`achieved_goal` has {} rows and `desired_goal` {}: they must match",
                achieved.len(),
                desired.len()
            )));
        }
        if self.task.model().is_none() {
            return Err(ServerError::BadRequest(
                "compute_reward needs the acquired model: reset first".into(),
            ));
        }
        let r: Vec<f64> = achieved
            .iter()
            .zip(desired)
            .enumerate()
            .map(|(i, (a, d))| {
                self.task.goal_reward(*a, *d) + failure_penalty.map_or(0.0, |p| p[i])
            })
            .collect();
        Ok(json!({ "reward": r }))
    }

    /// The action space as gym-http-api space JSON.
    pub fn action_space(&self) -> Value {
        let angled = self.kwargs.push_angles;
        let n = if angled { 3 } else { 2 };
        match self.action_mode {
            ActionMode::Continuous => boxed(&vec![-1.0; n], &vec![1.0; n]),
            ActionMode::Discrete => {
                let mut nvec = vec![self.task.point_bins(), pmet_env::task::LENGTH_BINS];
                if angled {
                    nvec.push(pmet_env::task::ANGLE_BINS);
                }
                json!({ "name": "MultiDiscrete", "nvec": nvec, "shape": [n], "dtype": "int64" })
            }
        }
    }

    /// The observation space as gym-http-api space JSON (`Dict` in the goal mode).
    pub fn observation_space(&self) -> Value {
        let (lo, hi) = self.task.observation_bounds();
        let vec = boxed(&lo, &hi);
        match self.kwargs.obs_mode {
            ObsMode::Vector => vec,
            ObsMode::Goal => {
                let h = PushTask::GOAL_HIGH;
                let l = h.map(|v| -v);
                let g = boxed(&l, &h);
                let mut spaces = Map::new();
                // gymnasium's Dict sorts its keys
                spaces.insert("achieved_goal".into(), g.clone());
                spaces.insert("desired_goal".into(), g);
                spaces.insert("observation".into(), vec);
                json!({"name": "Dict", "spaces": spaces})
            }
        }
    }

    /// A random action (uniform, from the instance's own sampling stream).
    pub fn sample(&mut self) -> Value {
        match self.action_mode {
            ActionMode::Continuous => {
                let a: [f64; 2] = [0, 1].map(|_| (self.rng.random::<f32>() * 2.0 - 1.0) as f64);
                json!(a)
            }
            ActionMode::Discrete => {
                let p = self.rng.random_range(0..self.task.point_bins() as i64);
                let l = self.rng.random_range(0..pmet_env::task::LENGTH_BINS as i64);
                json!([p, l])
            }
        }
    }

    /// Whether `x` (JSON `[a, b]`, or `a,b`) is in the action space.
    pub fn contains(&self, x: &str) -> bool {
        let nums: Option<Vec<f64>> = serde_json::from_str::<Vec<f64>>(x).ok().or_else(|| {
            x.trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .map(|s| s.trim().parse::<f64>().ok())
                .collect()
        });
        let Some(v) = nums.filter(|v| v.len() == 2) else {
            return false;
        };
        match self.action_mode {
            ActionMode::Continuous => v.iter().all(|a| a.is_finite() && a.abs() <= 1.0),
            ActionMode::Discrete => {
                let n = [
                    self.task.point_bins() as f64,
                    pmet_env::task::LENGTH_BINS as f64,
                ];
                v.iter()
                    .zip(n)
                    .all(|(a, n)| a.fract() == 0.0 && *a >= 0.0 && *a < n)
            }
        }
    }
}

fn boxed(lo: &[f64], hi: &[f64]) -> Value {
    // bounds are those of the float32 Box the Python env builds
    let f = |v: &[f64]| v.iter().map(|x| *x as f32 as f64).collect::<Vec<_>>();
    json!({"name": "Box", "shape": [lo.len()], "low": f(lo), "high": f(hi), "dtype": "float32"})
}
