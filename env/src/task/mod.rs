//! The episodic task behind `PMETPush-v0` (the paper's protocol): trials, iterations, actions,
//! observations, rewards, termination and info. Lives in Rust so that every front (the Python
//! env, a vector env, a server) gives the same bits.
//!
//! A *trial* is one object on the table: a fresh table from the trial seed, a random start
//! pose, shape acquisition. An *iteration* (one episode) is one random goal for the model frame
//! M in the goal region; the object stays where the last iteration left it.

pub mod batch;
pub mod frame;
pub mod reward;

use crate::error::{PmetError, Result};
use crate::geometry::{v2, wrap_angle, Pose, V2};
use crate::perception::ShapeModel;
use crate::profile::Timings;
use crate::rng::{Purpose, Stream};
use crate::scenario::Scenario;
use crate::sim::{PushRequest, PushResult, PushStatus, Sim};
use crate::suite::{Split, TableSource};
use crate::task::frame::ObjectFrame;
use crate::task::reward::{PushOutcome, DEFAULT_SHAPING_GAMMA};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Shortest and longest push, m.
pub const MIN_PUSH: f64 = 0.0005;
/// Longest push, m.
pub const MAX_PUSH: f64 = 0.030;
/// Discrete push lengths: 0.5 mm to 30 mm every 0.5 mm.
pub const LENGTH_BINS: usize = 60;
/// Default push budget of an iteration (`TaskSettings::max_pushes`): 50 pushes, the
/// registered `max_episode_steps` of `PMETPush-v0`.
pub const DEFAULT_MAX_PUSHES: u32 = 50;
/// Default push-point bins of the discrete action on a suite split, whose tables differ in
/// perimeter: one fixed count keeps the action space the same across tables (about one bin
/// per 3 mm of a 300 mm outline).
pub const SUITE_POINT_BINS: usize = 100;
/// Most generated tables a task (and its clones) keeps in memory; the cache is emptied when
/// full. A table is a pure function of its split and index, so the cache changes no result.
const TABLE_CACHE: usize = 4096;

/// The [`TaskInfo`] fields that are ground truth: what scores an agent, which an agent under
/// evaluation must never read. Every front takes the list from here: the evaluation harness
/// moves them out of the info it hands an agent, the server's `withhold_truth` removes them
/// from its replies, and the docs list them.
pub const GROUND_TRUTH_KEYS: [&str; 4] = [
    "is_success",
    "true_max_error",
    "true_pose",
    "estimate_error",
];

/// How actions are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// `[position, length]` in [-1, 1]²: the position on the outline, an arc-length fraction
    /// `(a₀ + 1)/2` counter-clockwise from the start of the object frame C (the push point
    /// nearest to it is pushed), and the length 0.5–30 mm.
    Continuous,
    /// `[point bin, length bin]`: `point_bins` equal arcs of the outline from the start of C
    /// (the push point nearest to the bin's centre) × 60 lengths.
    Discrete,
}

/// Reward definition ([`reward`], version [`reward::REWARD_VERSION`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// +1 for the push that succeeds, −1 for one that fails, else 0.
    Sparse,
    /// The sparse reward plus the potential-based shaping γₛΦ(s′) − Φ(s), Φ = −ln(1 + d/1 mm)
    /// of the estimated RMS control-point error d.
    Dense,
}

/// An action, already decoded by the front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Continuous `[position, length]` in [-1, 1].
    Continuous([f64; 2]),
    /// Discrete `[point bin, length bin]`.
    Discrete([i64; 2]),
}

/// Construction settings of the task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSettings {
    /// Action mode. Default continuous.
    pub action_mode: ActionMode,
    /// Reward mode. Default sparse.
    pub reward_mode: RewardMode,
    /// Add ground truth to the observation. Default false.
    pub privileged: bool,
    /// Number of push-point bins of the discrete action (equal arcs of the outline from the
    /// start of the object frame C). Default: the true outline's perimeter over 3 mm, about
    /// one bin per push point.
    pub point_bins: Option<usize>,
    /// Ground-truth success tolerance, m: an iteration succeeds (and terminates) when every
    /// control point is within it of its goal position; the goal-mode reward uses it too.
    /// Default: the scenario's `task.tolerance` (1 mm, the paper's criterion). Looser values
    /// are for training; evaluations report the whole tolerance ladder whatever it is.
    pub success_tolerance: Option<f64>,
    /// Points of the acquired shape appended to the vector observation, `x, y` each, in C at
    /// equal arc lengths from C's start (a shape-generic policy's view of the object). Default
    /// 0: none.
    pub shape_points: usize,
    /// Iterations after which a reset without a seed starts a new trial (a fresh table, start
    /// pose and acquisition), as in the evaluation protocol's trials. Default None: the trial
    /// goes on while the object stays in the workspace.
    pub trial_iterations: Option<u64>,
    /// The push budget B of an iteration: the step that makes the B-th push without success
    /// or failure is truncated. Default 50 ([`DEFAULT_MAX_PUSHES`]). Every front feeds it
    /// from its `max_episode_steps`, so that one value truncates the episode.
    pub max_pushes: u32,
    /// Price a failure: the push that ends an iteration in failure earns
    /// [`reward::FAILURE_REWARD`] (−1), below the 0 of never arriving for a learner of any
    /// discount. A localization lost with the object within the tolerance of its goal ends the
    /// iteration as a success and is not priced. Default true; false makes failing worth what
    /// never arriving is.
    pub failure_penalty: bool,
    /// The discount γₛ of the dense reward's shaping γₛΦ(s′) − Φ(s), in (0, 1]: the shaping is
    /// exactly potential-based (it keeps the optimal policy) for a learner of this discount.
    /// Default 1 ([`reward::DEFAULT_SHAPING_GAMMA`]): the progress Φ(s′) − Φ(s) itself, which a
    /// discounted learner learns from faster ([`reward`]); the sparse and goal rewards do not
    /// use it.
    pub shaping_gamma: f64,
    /// With a suite split as the table source (`suite:SPLIT`): draw each trial's table from its
    /// first K tables only (indices 0..K), as Procgen's `num_levels` restricts its levels.
    /// Default None: any table of the split. An error with one scenario.
    pub num_tables: Option<u32>,
}

impl Default for TaskSettings {
    fn default() -> Self {
        TaskSettings {
            action_mode: ActionMode::Continuous,
            reward_mode: RewardMode::Sparse,
            privileged: false,
            point_bins: None,
            success_tolerance: None,
            shape_points: 0,
            trial_iterations: None,
            max_pushes: DEFAULT_MAX_PUSHES,
            failure_penalty: true,
            shaping_gamma: DEFAULT_SHAPING_GAMMA,
            num_tables: None,
        }
    }
}

/// Options of a reset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResetOptions {
    /// Start a new trial even if one is running.
    pub new_trial: bool,
    /// Goal pose of M (x, y, θ) instead of a random one.
    pub goal: Option<Pose>,
    /// Start pose of the object's body frame for a new trial (implies a new trial).
    pub start_pose: Option<Pose>,
}

/// Everything a step or reset reports besides the observation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskInfo {
    /// Ground-truth success: every control point within the tolerance of its goal position.
    pub is_success: bool,
    /// Why the episode ended in failure, if it did: `object_left_workspace`, or
    /// `lost: <reason>` (the retrace or the localization failed; the next reset starts a new
    /// trial).
    pub failure: Option<String>,
    /// Pushes in this iteration.
    pub pushes: u32,
    /// Largest true control-point distance to the goal, m.
    pub true_max_error: f64,
    /// Largest control-point distance between the estimated and the true pose of M, m.
    pub estimate_error: f64,
    /// Estimated RMS control-point distance to the goal, m.
    pub estimated_rms_error: f64,
    /// True pose of M.
    pub true_pose: Pose,
    /// Estimated pose of M.
    pub estimated_pose: Pose,
    /// Goal pose of M.
    pub goal: Pose,
    /// Robot time used in this trial so far (acquisition included), s.
    pub robot_time: f64,
    /// Trial counter: 1 for the trial a seeded reset starts, then counting up.
    pub trial: u64,
    /// Iteration within the trial.
    pub iteration: u64,
    /// The executed push, after a step.
    pub push: Option<PushInfo>,
    /// Reward terms (`success`; dense mode: `progress`; a failure: `failure`); the reward is
    /// their sum.
    pub reward_terms: Vec<(String, f64)>,
    /// The failure term of this step: −1 after a priced failure (with `failure_penalty` on),
    /// else 0. The goal mode's `compute_reward` adds it from the info, so that a relabelled
    /// failure costs what the env's own reward does.
    pub failure_penalty: f64,
    /// At the start of a trial: the model's control points (frame M).
    pub control_points: Option<Vec<[f64; 2]>>,
    /// At the start of a trial: the model's push points (frame M).
    pub push_points: Option<Vec<[f64; 2]>>,
    /// At the start of a trial: the inward normals at the push points (frame M).
    pub push_normals: Option<Vec<[f64; 2]>>,
    /// At the start of a trial: the pose of the object frame C in M.
    pub object_frame: Option<Pose>,
    /// At the start of a trial: each push point's outline position in C (the arc-length
    /// fraction from C's start, in [0, 1); the continuous action `2u − 1` pushes there).
    pub push_positions: Option<Vec<f64>>,
}

/// What a step returns: observation, reward, terminated, truncated, info.
pub type StepResult = (Vec<f64>, f64, bool, bool, TaskInfo);

/// The push a step executed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PushInfo {
    /// Index of the push point.
    pub index: usize,
    /// Push point in the table frame (from the estimate), m.
    pub point: [f64; 2],
    /// Push direction, table frame.
    pub direction: [f64; 2],
    /// Commanded length, m.
    pub commanded_length: f64,
    /// Measured (encoder) length, m.
    pub measured_length: f64,
    /// Contact was found.
    pub contact_found: bool,
    /// Push status.
    pub status: PushStatus,
}

/// The task. `Clone` gives a snapshot that continues bit-identically.
#[derive(Clone)]
pub struct PushTask {
    scenario: Scenario,
    settings: TaskSettings,
    point_bins: usize,
    /// The split the trials' tables come from (None: `scenario` always).
    split: Option<Split>,
    /// The current trial's table index in `split`.
    table: Option<u32>,
    /// Generated tables by index, shared by a task's clones.
    tables: Arc<Mutex<HashMap<u32, Arc<Scenario>>>>,
    sim: Option<Sim>,
    model: Option<ShapeModel>,
    frame: Option<ObjectFrame>,
    tolerance: f64,
    estimate: Pose,
    goal: Pose,
    rng: Option<Stream>,
    trial: u64,
    iteration: u64,
    pushes: u32,
    trial_start_time: f64,
    last_push: Option<(V2, V2)>,
    last_cloud: Vec<[f64; 2]>,
    done: bool,
    lost: bool,
    /// Wall time of all resets and steps, ns, and the timings of the trials' finished sims
    /// (profiling only).
    wall_ns: u64,
    retired: Timings,
}

impl PushTask {
    /// A task on `scenario` (nothing is simulated until the first reset).
    pub fn new(scenario: Scenario, settings: TaskSettings) -> Result<PushTask> {
        PushTask::from_source(scenario.into(), settings)
    }

    /// A task on one scenario or on a suite split, whose trials each draw a table (nothing is
    /// simulated until the first reset).
    pub fn from_source(source: TableSource, settings: TaskSettings) -> Result<PushTask> {
        let (scenario, split) = match source {
            TableSource::Scenario(sc) => {
                if let Some(k) = settings.num_tables {
                    return Err(PmetError::arg(
                        "num_tables",
                        k,
                        format!("restricts a suite split (scenario='suite:SPLIT'), not the one scenario {:?}", sc.name),
                    ));
                }
                sc.validate()?;
                (*sc, None)
            }
            TableSource::Split(split) => {
                if settings.num_tables == Some(0) {
                    return Err(PmetError::arg("num_tables", 0, "must be at least 1"));
                }
                (crate::suite::generate(split, 0)?.scenario, Some(split))
            }
        };
        let point_bins = match settings.point_bins {
            Some(0) => return Err(PmetError::arg("point_bins", 0, "must be positive")),
            Some(n) => n,
            None if split.is_some() => SUITE_POINT_BINS,
            None => ((scenario.outline_polygon()?.perimeter() / 0.003).round() as usize).max(8),
        };
        let tolerance = match settings.success_tolerance {
            Some(t) if !(t.is_finite() && t > 0.0) => {
                return Err(PmetError::arg(
                    "success_tolerance",
                    t,
                    "must be a positive finite number of metres",
                ))
            }
            Some(t) => t,
            None => scenario.task.tolerance,
        };
        if settings.shape_points > 1000 {
            return Err(PmetError::arg(
                "shape_points",
                settings.shape_points,
                "must be at most 1000",
            ));
        }
        if settings.max_pushes == 0 {
            return Err(PmetError::arg(
                "max_pushes",
                0,
                "must be at least 1 (the push budget of an iteration)",
            ));
        }
        if !(settings.shaping_gamma > 0.0 && settings.shaping_gamma <= 1.0) {
            return Err(PmetError::arg(
                "shaping_gamma",
                settings.shaping_gamma,
                "must be in (0, 1] (the learner's discount)",
            ));
        }
        if settings.trial_iterations == Some(0) {
            return Err(PmetError::arg(
                "trial_iterations",
                0,
                "must be positive (or None: no limit)",
            ));
        }
        Ok(PushTask {
            scenario,
            settings,
            point_bins,
            split,
            table: None,
            tables: Arc::new(Mutex::new(HashMap::new())),
            sim: None,
            model: None,
            frame: None,
            tolerance,
            estimate: Pose::default(),
            goal: Pose::default(),
            rng: None,
            trial: 0,
            iteration: 0,
            pushes: 0,
            trial_start_time: 0.0,
            last_push: None,
            last_cloud: vec![],
            done: false,
            lost: false,
            wall_ns: 0,
            retired: Timings::default(),
        })
    }

    /// Settings.
    pub fn settings(&self) -> &TaskSettings {
        &self.settings
    }

    /// The split the trials' tables come from and the current trial's table index (None on
    /// one scenario). Ground truth: an agent that knew it could generate the table.
    pub fn table(&self) -> Option<(Split, Option<u32>)> {
        self.split.map(|s| (s, self.table))
    }

    /// Table `index` of the task's split, generated once.
    fn suite_table(&self, split: Split, index: u32) -> Result<Arc<Scenario>> {
        let mut cache = self.tables.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(sc) = cache.get(&index) {
            return Ok(sc.clone());
        }
        let sc = Arc::new(crate::suite::generate(split, index)?.scenario);
        if cache.len() >= TABLE_CACHE {
            cache.clear();
        }
        cache.insert(index, sc.clone());
        Ok(sc)
    }

    /// Bins of the discrete push-point action.
    pub fn point_bins(&self) -> usize {
        self.point_bins
    }

    /// Observation length of the vector observation.
    pub fn obs_len(&self) -> usize {
        (if self.settings.privileged { 16 } else { 12 }) + 2 * self.settings.shape_points
    }

    /// The success tolerance in force, m.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The object frame C of the current trial's model.
    pub fn object_frame(&self) -> Option<&ObjectFrame> {
        self.frame.as_ref()
    }

    /// Bounds `(low, high)` of the vector observation (the `Box` of `observation_space`):
    /// positions within ±0.5 m of the table origin, unit cos/sin, relative offsets within ±1 m,
    /// the angle difference within ±π, the RMS error within [0, 1] m.
    pub fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        use std::f64::consts::PI;
        let mut high = vec![0.5, 0.5, 1.0, 1.0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0, PI, 1.0];
        if self.settings.privileged {
            high.extend([0.5, 0.5, 1.0, 1.0]);
        }
        high.extend(std::iter::repeat_n(0.25, 2 * self.settings.shape_points));
        let mut low: Vec<f64> = high.iter().map(|h| -h).collect();
        low[11] = 0.0;
        (low, high)
    }

    /// Bound of the goal vectors `[x, y, cos θ, sin θ]` (achieved and desired) of the goal
    /// observation mode: `±GOAL_HIGH`.
    pub const GOAL_HIGH: [f64; 4] = [0.5, 0.5, 1.0, 1.0];

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The simulated table, once a trial runs.
    pub fn sim(&self) -> Option<&Sim> {
        self.sim.as_ref()
    }

    /// The acquired model, once a trial runs.
    pub fn model(&self) -> Option<&ShapeModel> {
        self.model.as_ref()
    }

    /// Estimated pose of M.
    pub fn estimate(&self) -> Pose {
        self.estimate
    }

    /// Goal pose of M.
    pub fn goal(&self) -> Pose {
        self.goal
    }

    /// The last push line (start, end) and the last proximity cloud, for rendering.
    pub fn last_push(&self) -> Option<(V2, V2)> {
        self.last_push
    }

    /// The last proximity cloud.
    pub fn last_cloud(&self) -> &[[f64; 2]] {
        &self.last_cloud
    }

    fn ctrl(&self) -> Vec<V2> {
        self.model
            .as_ref()
            .map(|m| m.control_points.iter().map(|p| v2(p[0], p[1])).collect())
            .unwrap_or_default()
    }

    /// Largest distance between the control points placed at `a` and at `b`.
    pub fn max_point_distance(&self, a: &Pose, b: &Pose) -> f64 {
        self.ctrl()
            .iter()
            .map(|p| (a.apply(*p) - b.apply(*p)).norm())
            .fold(0.0, f64::max)
    }

    fn rms_point_distance(&self, a: &Pose, b: &Pose) -> f64 {
        let c = self.ctrl();
        (c.iter()
            .map(|p| (a.apply(*p) - b.apply(*p)).norm_squared())
            .sum::<f64>()
            / c.len().max(1) as f64)
            .sqrt()
    }

    fn random_goal(&mut self) -> Pose {
        let t = self.scenario.task.clone();
        let rng = self.rng.as_mut().expect("seeded");
        let h = t.goal_size / 2.0;
        Pose::new(
            t.goal_center[0] + rng.range(-h, h),
            t.goal_center[1] + rng.range(-h, h),
            t.goal_angle + rng.range(-0.5, 0.5) * t.goal_angle_range,
        )
    }

    /// Reset. With a seed: a new trial, deterministically. Without: the next iteration of the
    /// current trial (a new trial, seeded from the task's stream, if none is running or the
    /// object left the workspace).
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        opts: &ResetOptions,
    ) -> Result<(Vec<f64>, TaskInfo)> {
        let t = std::time::Instant::now();
        let r = self.reset_inner(seed, opts);
        self.wall_ns += crate::profile::ns(t);
        r
    }

    fn reset_inner(
        &mut self,
        seed: Option<u64>,
        opts: &ResetOptions,
    ) -> Result<(Vec<f64>, TaskInfo)> {
        if let Some(g) = opts.goal {
            if !g.is_finite() {
                return Err(PmetError::arg(
                    "options.goal",
                    g,
                    "must be finite (x, y, theta)",
                ));
            }
        }
        if let Some(p) = opts.start_pose {
            if !p.is_finite() {
                return Err(PmetError::arg(
                    "options.start_pose",
                    p,
                    "must be finite (x, y, theta)",
                ));
            }
        }
        // the object left the workspace, or the last iteration lost its localization: the
        // estimate is known to be wrong, so the next iteration starts a new trial
        let lost = self.lost
            || self.model.is_none()
            || self
                .sim
                .as_ref()
                .is_none_or(|s| !s.outline_in_workspace_now());
        let trial_done = self
            .settings
            .trial_iterations
            .is_some_and(|n| self.iteration >= n);
        let new_trial =
            seed.is_some() || opts.new_trial || opts.start_pose.is_some() || lost || trial_done;
        let mut trial_info = false;
        if new_trial {
            // build the new trial aside and commit it only if every step succeeds
            let mut rng = match seed {
                Some(s) => Stream::new(s, Purpose::Task),
                None => self
                    .rng
                    .clone()
                    .unwrap_or_else(|| Stream::new(0, Purpose::Task)),
            };
            // A failed acquisition (a perception error: the scan found nothing, the trace lost
            // the object or did not close, or the fit failed; `acquire` ticks no physics, so
            // it fails in no other way) redraws the table and the start pose from the task
            // stream, so that a long run of random actions never dies on a rare unlucky table;
            // the first attempt's draws are those of a run where it succeeds. An explicit start
            // pose is not redrawn.
            // on a split, the trial's table: an index from the task stream
            let table = match self.split {
                Some(split) => {
                    let k = self
                        .settings
                        .num_tables
                        .map_or(crate::suite::MAX_INDEX as f64 + 1.0, f64::from);
                    let index = ((rng.uniform() * k) as u32).min(crate::suite::MAX_INDEX);
                    Some((index, self.suite_table(split, index)?))
                }
                None => None,
            };
            let scenario = table
                .as_ref()
                .map_or_else(|| self.scenario.clone(), |(_, sc)| (**sc).clone());
            let mut attempt = 0;
            let (sim, acq) = loop {
                let trial_seed = (rng.uniform() * (u64::MAX as f64)) as u64;
                let start = opts
                    .start_pose
                    .unwrap_or_else(|| scenario.task.draw_start(&mut rng));
                let field = if opts.start_pose.is_some() {
                    "options.start_pose"
                } else {
                    "task.start_pose ± task.start_spread"
                };
                let mut sim = Sim::new(scenario.clone(), trial_seed)?;
                sim.set_object_pose(start).map_err(|e| match e {
                    PmetError::InvalidArgument { value, reason, .. } => {
                        PmetError::InvalidArgument {
                            field: field.into(),
                            value,
                            reason,
                        }
                    }
                    e => e,
                })?;
                match sim.acquire() {
                    Ok(acq) => break (sim, acq),
                    Err(PmetError::Perception(_)) if opts.start_pose.is_none() && attempt < 7 => {
                        attempt += 1;
                        self.retired.add(&sim.timings());
                    }
                    Err(e) => return Err(e),
                }
            };
            // a seeded reset starts over: trials are counted from it
            if seed.is_some() {
                self.trial = 0;
            }
            self.rng = Some(rng);
            self.table = table.map(|(i, _)| i);
            self.scenario = scenario;
            self.estimate = acq.model.acquisition_pose;
            self.last_cloud = acq.trace.cloud.clone();
            self.frame = Some(ObjectFrame::new(
                &acq.model.control_points,
                &acq.model.push_points,
            ));
            self.model = Some(acq.model);
            // the trial's robot clock includes the acquisition
            self.trial_start_time = 0.0;
            if let Some(old) = self.sim.replace(sim) {
                self.retired.add(&old.timings());
            }
            self.trial += 1;
            self.iteration = 0;
            self.last_push = None;
            self.lost = false;
            trial_info = true;
        }
        self.goal = match opts.goal {
            Some(g) => g,
            None => self.random_goal(),
        };
        self.iteration += 1;
        self.pushes = 0;
        self.done = false;
        let mut info = self.info(None, vec![]);
        if trial_info {
            let m = self.model.as_ref().expect("acquired");
            info.control_points = Some(m.control_points.clone());
            info.push_points = Some(m.push_points.clone());
            info.push_normals = Some(m.push_normals.clone());
            let f = self.frame.as_ref().expect("acquired");
            info.object_frame = Some(f.in_model);
            info.push_positions = Some(f.positions.clone());
        }
        Ok((self.observation(), info))
    }

    /// Decode an action into (push point index, length in m), validating it.
    pub fn decode(&self, action: &Action) -> Result<(usize, f64)> {
        let point = |u: f64| self.frame.as_ref().map_or(0, |f| f.nearest_push_point(u));
        match *action {
            Action::Continuous(a) => {
                if a.iter().any(|v| !v.is_finite() || v.abs() > 1.0) {
                    return Err(PmetError::arg(
                        "action",
                        a,
                        "must be finite and within [-1, 1] in both components (position, length)",
                    ));
                }
                Ok((
                    point((a[0] + 1.0) / 2.0),
                    MIN_PUSH + (a[1] + 1.0) / 2.0 * (MAX_PUSH - MIN_PUSH),
                ))
            }
            Action::Discrete(a) => {
                if a[0] < 0
                    || a[0] as usize >= self.point_bins
                    || a[1] < 0
                    || a[1] as usize >= LENGTH_BINS
                {
                    return Err(PmetError::arg(
                        "action",
                        a,
                        format!(
                            "must be [point bin in 0..{}, length bin in 0..{}]",
                            self.point_bins, LENGTH_BINS
                        ),
                    ));
                }
                Ok((
                    point((a[0] as f64 + 0.5) / self.point_bins as f64),
                    (a[1] + 1) as f64 * 0.0005,
                ))
            }
        }
    }

    /// Where push point `k` of the current model lies on the object, in the object's body frame
    /// (from ground truth: the true pose of M), m. For validation and benchmarks; an agent has
    /// no such thing.
    pub fn push_point_in_body(&self, k: usize) -> Option<V2> {
        let sim = self.sim.as_ref()?;
        let p = self.model.as_ref()?.push_points.get(k)?;
        let table = sim.true_model_pose()?.apply(v2(p[0], p[1]));
        Some(sim.object_pose().inverse_apply(table))
    }

    /// Check that `action` can be stepped now (a reset ran, the episode is not over, the action
    /// matches the mode and is in range), without stepping; returns the decoded push.
    pub fn check_step(&self, action: &Action) -> Result<(usize, f64)> {
        if self.sim.is_none() {
            return Err(PmetError::arg("step", "before reset", "call reset() first"));
        }
        if self.done {
            return Err(PmetError::arg(
                "step",
                "after the episode ended",
                "call reset() to start the next iteration",
            ));
        }
        match (action, self.settings.action_mode) {
            (Action::Continuous(_), ActionMode::Continuous)
            | (Action::Discrete(_), ActionMode::Discrete) => {}
            _ => {
                return Err(PmetError::arg(
                    "action",
                    action,
                    format!(
                        "does not match the action mode {:?}",
                        self.settings.action_mode
                    ),
                ))
            }
        }
        self.decode(action)
    }

    /// One push: execute it at the chosen push point of the estimated model, relocalize, score.
    /// Returns (observation, reward, terminated, truncated, info): terminated on success or
    /// failure, truncated when the push used the last of the budget `max_pushes` without
    /// either.
    pub fn step(&mut self, action: &Action) -> Result<StepResult> {
        let t = std::time::Instant::now();
        let r = self.step_inner(action);
        self.wall_ns += crate::profile::ns(t);
        r
    }

    /// Where the wall time of this task's resets and steps went (since it was made or
    /// [`clear_timings`](Self::clear_timings) ran).
    pub fn timings(&self) -> Timings {
        let mut t = self.retired;
        if let Some(s) = &self.sim {
            t.add(&s.timings());
        }
        t.task = (self.wall_ns as f64 * 1e-9 - t.total()).max(0.0);
        t
    }

    /// Zero the timing counters.
    pub fn clear_timings(&mut self) {
        self.wall_ns = 0;
        self.retired = Timings::default();
        if let Some(s) = &mut self.sim {
            s.clear_timings();
        }
    }

    fn step_inner(&mut self, action: &Action) -> Result<StepResult> {
        let (idx, length) = self.check_step(action)?;
        let m = self.model.as_ref().expect("acquired");
        let pp = m.push_points[idx];
        let pn = m.push_normals[idx];
        let point = self.estimate.apply(v2(pp[0], pp[1]));
        let dir = self.estimate.apply_vec(v2(pn[0], pn[1]));
        let before = self.rms_point_distance(&self.estimate, &self.goal);
        let sim = self.sim.as_mut().expect("trial");
        let r: PushResult = sim.push(&PushRequest {
            point,
            direction: dir,
            length,
            trace: false,
        })?;
        self.pushes += 1;
        self.last_push = Some((point - dir * 0.02, point + dir * length));
        let mut failure = None;
        if !r.object_in_workspace {
            failure = Some("object_left_workspace".to_string());
        } else if r.ticks == 0 {
            // Nothing was simulated: the push could not be lined up or reached, or the
            // approach found nothing to touch. The object is exactly where it was and the
            // robot knows it never touched it, so it does not retrace the contour: the
            // estimate stands.
        } else {
            let model = self.model.clone().expect("acquired");
            match self
                .sim
                .as_mut()
                .expect("trial")
                .localize(&model, self.estimate)
            {
                Ok(loc) => {
                    self.estimate = loc.estimate.pose;
                    self.last_cloud = loc.trace.cloud;
                }
                Err(e) => {
                    failure = Some(format!("lost: {e}"));
                    self.lost = true;
                }
            }
        }
        let after = self.rms_point_distance(&self.estimate, &self.goal);
        // a localization lost at the goal ends the iteration as a success, as the evaluation
        // scores it, and is not priced as a failure
        let at_goal = {
            let truth = self.sim.as_ref().and_then(|s| s.true_model_pose());
            truth.is_some_and(|t| self.max_point_distance(&t, &self.goal) <= self.tolerance)
        };
        let outcome = PushOutcome {
            success: at_goal,
            failure: failure.is_some() && !at_goal,
            before,
            after,
        };
        let terms = reward::reward_terms(
            self.settings.reward_mode,
            self.settings.shaping_gamma,
            self.settings.failure_penalty,
            &outcome,
        );
        let penalty = terms
            .iter()
            .find(|(k, _)| k == "failure")
            .map_or(0.0, |(_, v)| *v);
        let reward: f64 = terms.iter().map(|(_, v)| v).sum();
        let push = PushInfo {
            index: idx,
            point: [point.x, point.y],
            direction: [dir.x, dir.y],
            commanded_length: length,
            measured_length: r.measured_length,
            contact_found: r.contact_found,
            status: r.status,
        };
        let mut info = self.info(Some(push), terms);
        info.failure = failure;
        info.failure_penalty = penalty;
        let terminated = info.is_success || info.failure.is_some();
        let truncated = !terminated && self.pushes >= self.settings.max_pushes;
        self.done = terminated || truncated;
        Ok((self.observation(), reward, terminated, truncated, info))
    }

    fn info(&self, push: Option<PushInfo>, reward_terms: Vec<(String, f64)>) -> TaskInfo {
        let sim = self.sim.as_ref().expect("trial");
        let truth = sim.true_model_pose().expect("acquired");
        let true_max_error = self.max_point_distance(&truth, &self.goal);
        TaskInfo {
            is_success: true_max_error <= self.tolerance,
            failure: None,
            pushes: self.pushes,
            true_max_error,
            estimate_error: self.max_point_distance(&truth, &self.estimate),
            estimated_rms_error: self.rms_point_distance(&self.estimate, &self.goal),
            true_pose: truth,
            estimated_pose: self.estimate,
            goal: self.goal,
            robot_time: sim.robot_time() - self.trial_start_time,
            trial: self.trial,
            iteration: self.iteration,
            push,
            reward_terms,
            failure_penalty: 0.0,
            control_points: None,
            push_points: None,
            push_normals: None,
            object_frame: None,
            push_positions: None,
        }
    }

    /// The vector observation, poses of the object frame C (from estimates; ground truth
    /// appended when privileged): `[x, y, cos θ, sin θ]` of the estimate, the same of the goal,
    /// the goal relative to the estimate in C `[dx, dy, dθ]`, the estimated RMS control-point
    /// error; privileged: `[x, y, cos θ, sin θ]` of the true pose; then `shape_points` points
    /// of the model in C.
    pub fn observation(&self) -> Vec<f64> {
        let f = self.frame.as_ref();
        let c = |p: &Pose| f.map_or(*p, |f| f.to_c(p));
        let e = c(&self.estimate);
        let g = c(&self.goal);
        let rel = e.inverse_apply(g.pos());
        let mut o = vec![
            e.x,
            e.y,
            e.theta.cos(),
            e.theta.sin(),
            g.x,
            g.y,
            g.theta.cos(),
            g.theta.sin(),
            rel.x,
            rel.y,
            wrap_angle(g.theta - e.theta),
            self.rms_point_distance(&self.estimate, &self.goal),
        ];
        if self.settings.privileged {
            let t = self
                .sim
                .as_ref()
                .and_then(|s| s.true_model_pose())
                .unwrap_or_default();
            let t = c(&t);
            o.extend([t.x, t.y, t.theta.cos(), t.theta.sin()]);
        }
        if self.settings.shape_points > 0 {
            match f {
                Some(f) => o.extend(
                    f.resample(self.settings.shape_points)
                        .iter()
                        .flat_map(|p| [p.x, p.y]),
                ),
                None => o.extend(std::iter::repeat_n(0.0, 2 * self.settings.shape_points)),
            }
        }
        o
    }

    /// The goal mode's step reward from a step's vector observation and info: the goal reward
    /// of its achieved and desired goals as the float32 goal observation gives them
    /// ([`goal_observation`]), plus the step's failure penalty.
    pub fn goal_step_reward(&self, obs: &[f64], info: &TaskInfo) -> f64 {
        let (achieved, desired) = goal_observation(obs).goals();
        self.goal_reward(achieved, desired) + info.failure_penalty
    }

    /// Goal-conditioned reward for achieved and desired goals `[x, y, cos θ, sin θ]` of C (as
    /// in the observation): +1 if every control point is within the success tolerance, else 0
    /// ([`reward::goal_reward`]). A failure's term is not in it: the caller adds the info's
    /// `failure_penalty`.
    pub fn goal_reward(&self, achieved: [f64; 4], desired: [f64; 4]) -> f64 {
        self.goal_model().reward(achieved, desired)
    }

    /// Replace the current trial's per-push friction and sensor noise streams with those of
    /// `seed` (see [`Sim::reseed_noise`]): the same state and table meeting other noise, for
    /// what-if experiments. An error before the first trial.
    pub fn reseed_noise(&mut self, seed: u64) -> Result<()> {
        match self.sim.as_mut() {
            Some(sim) => {
                sim.reseed_noise(seed);
                Ok(())
            }
            None => Err(PmetError::arg(
                "reseed_noise",
                seed,
                "needs a trial: reset first",
            )),
        }
    }

    /// Each of `actions` tried on a copy of this task whose per-push friction and sensor noise
    /// are drawn afresh (candidate k from `noise_seed + k`), never from this task's own future
    /// draws: the largest true control-point distance to the goal after the push, m, or None
    /// if the push ended the iteration in failure. Ground truth: what the greedy true-state
    /// bound (a privileged agent) plans with. Candidates run in parallel (rayon); the result is
    /// the same for any thread count.
    pub fn try_pushes(&self, actions: &[Action], noise_seed: u64) -> Result<Vec<Option<f64>>> {
        use rayon::prelude::*;
        if self.sim.is_none() || self.done {
            return Err(PmetError::arg(
                "try_pushes",
                actions.len(),
                "needs a running iteration: reset first, and not after it ended",
            ));
        }
        actions
            .par_iter()
            .enumerate()
            .map(|(k, a)| {
                let mut t = self.clone();
                t.sim
                    .as_mut()
                    .expect("running")
                    .reseed_noise(noise_seed.wrapping_add(k as u64));
                let (_, _, _, _, info) = t.step(a)?;
                Ok(info.failure.is_none().then_some(info.true_max_error))
            })
            .collect()
    }

    /// What the goal reward of the current trial depends on: its model's control points, the
    /// object frame C in M and the success tolerance. A learner relabelling transitions of
    /// many trials (tables) keeps each transition's own.
    pub fn goal_model(&self) -> GoalModel {
        GoalModel {
            tolerance: self.tolerance,
            frame: self.frame.as_ref().map(|f| f.in_model),
            control_points: self
                .model
                .as_ref()
                .map(|m| m.control_points.clone())
                .unwrap_or_default(),
        }
    }
}

/// What a trial's goal reward depends on ([`PushTask::goal_model`]).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalModel {
    /// Success tolerance, m.
    pub tolerance: f64,
    /// The pose of the object frame C in M (None before the first acquisition).
    pub frame: Option<Pose>,
    /// The model's control points in M, m.
    pub control_points: Vec<[f64; 2]>,
}

impl GoalModel {
    /// The goal reward of [`PushTask::goal_reward`] under this model.
    pub fn reward(&self, achieved: [f64; 4], desired: [f64; 4]) -> f64 {
        let inv = self.frame.map(|f| f.inverse());
        let m = |g: [f64; 4]| {
            let p = Pose::new(g[0], g[1], g[3].atan2(g[2]));
            inv.map_or(p, |i| p.compose(&i))
        };
        let (a, b) = (m(achieved), m(desired));
        let d = self
            .control_points
            .iter()
            .map(|p| (a.apply(v2(p[0], p[1])) - b.apply(v2(p[0], p[1]))).norm())
            .fold(0.0, f64::max);
        reward::goal_reward(d, self.tolerance)
    }

    /// The flat form `[tolerance, frame x, y, θ, x₀, y₀, x₁, y₁, …]` (frame NaN if none): one
    /// small array per trial, which a replay buffer can keep with each transition.
    pub fn to_flat(&self) -> Vec<f64> {
        let f = self.frame.map_or([f64::NAN; 3], |p| [p.x, p.y, p.theta]);
        let mut v = vec![self.tolerance, f[0], f[1], f[2]];
        v.extend(self.control_points.iter().flatten());
        v
    }

    /// From [`GoalModel::to_flat`]'s form.
    pub fn from_flat(v: &[f64]) -> Result<GoalModel> {
        if v.len() < 4 || !v.len().is_multiple_of(2) || !(v[0].is_finite() && v[0] > 0.0) {
            return Err(PmetError::arg(
                "goal_model",
                v.len(),
                "must be [tolerance > 0, frame x, y, theta, x0, y0, ...] (an even length of at least 4)",
            ));
        }
        let frame = v[1..4]
            .iter()
            .all(|x| x.is_finite())
            .then(|| Pose::new(v[1], v[2], v[3]));
        Ok(GoalModel {
            tolerance: v[0],
            frame,
            control_points: v[4..].chunks(2).map(|c| [c[0], c[1]]).collect(),
        })
    }
}

/// The achieved and desired goals of a vector observation ([`PushTask::observation`]), exact:
/// items 0–3 and 4–7, `[x, y, cos θ, sin θ]` of the estimated pose and of the goal pose of C
/// (m, m, 1, 1). The goal observation ([`goal_observation`]) is these in float32; the server
/// sends these f64 values, which its client rounds to the same float32.
///
/// Panics if `obs` has fewer than 8 items (the task's observations have at least 12).
pub fn goals_of(obs: &[f64]) -> ([f64; 4], [f64; 4]) {
    (
        std::array::from_fn(|i| obs[i]),
        std::array::from_fn(|i| obs[4 + i]),
    )
}

/// The observation of the goal mode (`obs_mode="goal"`): the `Dict(observation,
/// achieved_goal, desired_goal)` a goal-conditioned learner (HER) sees, split from a vector
/// observation by [`goal_observation`].
///
/// All float32, as the observation spaces are: the agent stores and relabels these values,
/// so the goal mode's reward ([`PushTask::goal_step_reward`]) is computed from them, not from
/// the f64 observation, and a relabelled `compute_reward` gives the step's own reward again.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalObservation {
    /// The whole vector observation, each item rounded to the nearest float32.
    pub observation: Vec<f32>,
    /// The achieved goal: items 0–3, `[x, y, cos θ, sin θ]` of the estimated pose of C (m, m,
    /// 1, 1), float32.
    pub achieved_goal: [f32; 4],
    /// The desired goal: items 4–7, the same of the goal pose of C, float32.
    pub desired_goal: [f32; 4],
}

impl GoalObservation {
    /// The achieved and desired goals widened back to f64 (exactly), as
    /// [`PushTask::goal_reward`] takes them.
    pub fn goals(&self) -> ([f64; 4], [f64; 4]) {
        (
            self.achieved_goal.map(f64::from),
            self.desired_goal.map(f64::from),
        )
    }
}

/// The goal observation of vector observation `obs` ([`PushTask::observation`]): the whole
/// vector and its goals ([`goals_of`]) rounded to the nearest float32, as the Python env gives
/// it in the goal mode.
///
/// Panics if `obs` has fewer than 8 items (the task's observations have at least 12).
pub fn goal_observation(obs: &[f64]) -> GoalObservation {
    let (achieved, desired) = goals_of(obs);
    GoalObservation {
        observation: obs.iter().map(|v| *v as f32).collect(),
        achieved_goal: achieved.map(|v| v as f32),
        desired_goal: desired.map(|v| v as f32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The float32 after `y` away from zero.
    fn next_away(y: f32) -> f32 {
        f32::from_bits(y.to_bits() + 1)
    }

    /// Each item is the nearest float32 (ties to even), built from float32 values and their
    /// neighbours rather than by casting, and the goals are items 0–3 and 4–7.
    #[test]
    fn goal_observation_is_the_nearest_float32_split_at_4_and_8() {
        let ys: [f32; 12] = [
            0.75, -0.25, 0.1, -1.0, 0.003, -0.6, 1.0, 0.5, 12.5, -3.0e-8, 0.333, 7.0,
        ];
        let mut obs = Vec::new();
        let mut want = Vec::new();
        for (i, y) in ys.iter().enumerate() {
            let (y64, next) = (f64::from(*y), next_away(*y));
            // the distance to the next float32 away from zero, exact in f64
            let step = f64::from(next) - y64;
            match i % 3 {
                // exactly a float32
                0 => (obs.push(y64), want.push(*y)),
                // just under half-way to the next float32: rounds back
                1 => (obs.push(y64 + 0.49 * step), want.push(*y)),
                // half-way (exact in f64): the float32 with the even significand
                _ => {
                    let even = if y.to_bits() % 2 == 0 { *y } else { next };
                    (obs.push(y64 + 0.5 * step), want.push(even))
                }
            };
        }
        let g = goal_observation(&obs);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&g.observation), bits(&want));
        assert_eq!(bits(&g.achieved_goal), bits(&want[0..4]));
        assert_eq!(bits(&g.desired_goal), bits(&want[4..8]));
        let (a, d) = g.goals();
        for i in 0..4 {
            assert_eq!(a[i], f64::from(want[i]));
            assert_eq!(d[i], f64::from(want[4 + i]));
        }
        assert_eq!(
            goals_of(&obs),
            (obs[0..4].try_into().unwrap(), obs[4..8].try_into().unwrap())
        );
    }
}
