//! The episodic task behind `PMETPush-v0` (the paper's protocol): trials, iterations, actions,
//! observations, rewards, termination and info. Lives in Rust so that every front (the Python
//! env, a vector env, a server) gives the same bits.
//!
//! A *trial* is one object on the table: a fresh table from the trial seed, a random start
//! pose, shape acquisition. An *iteration* (one episode) is one random goal for the model frame
//! M in the goal region; the object stays where the last iteration left it.

pub mod batch;
pub mod frame;
mod goal;
pub mod history;
mod info;
mod reset;
pub mod reward;
mod settings;
mod step;

pub use goal::{goal_observation, goals_of, GoalModel, GoalObservation};
pub use history::{History, HistoryEntry, HISTORY_WIDTH, MAX_HISTORY};
pub use info::{PushInfo, StepResult, TaskInfo};
pub use settings::{ResetOptions, TaskSettings};

use crate::error::{PmetError, Result};
use crate::geometry::{v2, wrap_angle, Pose, V2};
use crate::perception::ShapeModel;
use crate::profile::Timings;
use crate::rng::{Purpose, Stream};
use crate::scenario::Scenario;
use crate::sim::{PushRequest, PushResult, PushStatus, Sim};
use crate::suite::{SuiteSplit, TableSource};
use crate::task::frame::ObjectFrame;
use crate::task::reward::{PushOutcome, DEFAULT_SHAPING_GAMMA};
use crate::validation::ValidScenario;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Shortest and longest push, m.
pub const MIN_PUSH: f64 = 0.0005;
/// Longest push, m.
pub const MAX_PUSH: f64 = 0.030;
/// Discrete push lengths: 0.5 mm to 30 mm every 0.5 mm.
pub const LENGTH_BINS: usize = 60;
/// Largest push angle to the inward normal of the angled action (`TaskSettings::push_angles`),
/// rad: ±45°. Beyond it the push's tangential component exceeds its normal one, and with the
/// shipped finger–object friction of 0.2 (a cone of ±11.3°) the finger slides along the surface
/// more than it pushes into it.
pub const MAX_PUSH_ANGLE: f64 = std::f64::consts::FRAC_PI_4;
/// Discrete push angles of the angled action: 9 bins from −45° to +45°, 11.25° apart, so that
/// the bins next to the normal (±11.25°) lie at the edge of the shipped friction cone.
pub const ANGLE_BINS: usize = 9;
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
    /// Continuous `[position, length, angle]` in [-1, 1] (`push_angles`): the angle to the
    /// inward normal is `a₂ · MAX_PUSH_ANGLE`, counter-clockwise positive.
    ContinuousAngled([f64; 3]),
    /// Discrete `[point bin, length bin, angle bin]` (`push_angles`): angle bin j is
    /// `(j / (ANGLE_BINS − 1) · 2 − 1) · MAX_PUSH_ANGLE`.
    DiscreteAngled([i64; 3]),
}

impl Action {
    /// Its components: 2, or 3 for an angled action.
    pub fn components(&self) -> usize {
        match self {
            Action::Continuous(_) | Action::Discrete(_) => 2,
            Action::ContinuousAngled(_) | Action::DiscreteAngled(_) => 3,
        }
    }

    /// An action of `mode` from numbers (the fronts' arrays): two, or three with `angled`;
    /// discrete ones must be integers. An error names the action and why.
    pub fn from_numbers(mode: ActionMode, angled: bool, a: &[f64]) -> Result<Action> {
        let n = if angled { 3 } else { 2 };
        if a.len() != n {
            return Err(PmetError::arg(
                "action",
                a,
                format!(
                    "expected {n} numbers ({})",
                    if angled {
                        "position, length, angle"
                    } else {
                        "position, length"
                    }
                ),
            ));
        }
        if mode == ActionMode::Discrete && a.iter().any(|v| v.fract() != 0.0 || v.abs() > 1e15) {
            return Err(PmetError::arg("action", a, "discrete actions are integers"));
        }
        Ok(match (mode, angled) {
            (ActionMode::Continuous, false) => Action::Continuous([a[0], a[1]]),
            (ActionMode::Continuous, true) => Action::ContinuousAngled([a[0], a[1], a[2]]),
            (ActionMode::Discrete, false) => Action::Discrete([a[0] as i64, a[1] as i64]),
            (ActionMode::Discrete, true) => {
                Action::DiscreteAngled([a[0] as i64, a[1] as i64, a[2] as i64])
            }
        })
    }
}

/// A decoded push: the push point, the length and the angle to the inward normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Index of the model's push point.
    pub index: usize,
    /// Commanded length, m.
    pub length: f64,
    /// Angle of the push direction to the inward normal, rad, counter-clockwise positive (0 in
    /// the two-component modes).
    pub angle: f64,
}

/// The task. `Clone` gives a snapshot that continues bit-identically.
#[derive(Clone)]
pub struct PushTask {
    /// The scenario of the current trial (the one scenario, or the trial's table of a split).
    scenario: ValidScenario,
    settings: TaskSettings,
    point_bins: usize,
    /// The split the trials' tables come from (None: `scenario` always).
    split: Option<SuiteSplit>,
    /// The current trial's table index in `split`.
    table: Option<u32>,
    /// Generated tables by index, shared by a task's clones.
    tables: Arc<Mutex<HashMap<u32, ValidScenario>>>,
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
    /// The trial's last pushes, for the history observation.
    history: History,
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
        PushTask::from_source(ValidScenario::new(scenario)?.into(), settings)
    }

    /// Settings.
    pub fn settings(&self) -> &TaskSettings {
        &self.settings
    }

    /// The split the trials' tables come from and the current trial's table index (None on
    /// one scenario). Ground truth: an agent that knew it could generate the table.
    pub fn table(&self) -> Option<(SuiteSplit, Option<u32>)> {
        self.split.map(|s| (s, self.table))
    }

    /// Table `index` of the task's split, generated once.
    fn suite_table(&self, split: SuiteSplit, index: u32) -> Result<ValidScenario> {
        let mut cache = self.tables.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(sc) = cache.get(&index) {
            return Ok(sc.clone());
        }
        let sc = crate::suite::generate(split, index)?.scenario;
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
        (if self.settings.privileged { 16 } else { 12 })
            + 2 * self.settings.shape_points
            + self.history_width() * self.settings.history
    }

    /// Components of an action: 2, or 3 with `push_angles`.
    pub fn action_len(&self) -> usize {
        if self.settings.push_angles {
            3
        } else {
            2
        }
    }

    /// Numbers in one history slot: the action's components, the pose change and the flag.
    pub fn history_width(&self) -> usize {
        self.action_len() + 4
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
    /// the angle difference within ±π, the RMS error within [0, 1] m; the shape points within
    /// ±0.25 m; the history slots within [`history::HISTORY_HIGH`], flags in [0, 1].
    pub fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        use std::f64::consts::PI;
        let mut high = vec![0.5, 0.5, 1.0, 1.0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0, PI, 1.0];
        if self.settings.privileged {
            high.extend([0.5, 0.5, 1.0, 1.0]);
        }
        high.extend(std::iter::repeat_n(0.25, 2 * self.settings.shape_points));
        let slots = high.len();
        let width = self.history_width();
        for _ in 0..self.settings.history {
            high.extend(std::iter::repeat_n(1.0, self.action_len()));
            high.extend(history::HISTORY_CHANGE_HIGH);
            high.push(1.0);
        }
        let mut low: Vec<f64> = high.iter().map(|h| -h).collect();
        low[11] = 0.0;
        for flag in (slots + width - 1..low.len()).step_by(width) {
            low[flag] = 0.0;
        }
        (low, high)
    }

    /// Bound of the goal vectors `[x, y, cos θ, sin θ]` (achieved and desired) of the goal
    /// observation mode: `±GOAL_HIGH`.
    pub const GOAL_HIGH: [f64; 4] = [0.5, 0.5, 1.0, 1.0];

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        self.scenario.scenario()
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
}
