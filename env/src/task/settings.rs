//! The task's settings and a reset's options, and building a task from them: every setting is
//! checked here, once, before anything is simulated.

use super::*;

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
    /// Pushes of the trial's history appended to the vector observation after the shape
    /// points, newest first: per push, the action as the continuous mode gives it, the
    /// estimated pose change of C it produced `[dx, dy, dθ]` (m, m, rad, in C before the push)
    /// and a 1 ([`history`](super::history); zeros for a slot with no push yet). It spans the
    /// trial's iterations, so that a policy can adapt to the table as the map does. Default 0:
    /// none; at most [`MAX_HISTORY`].
    pub history: usize,
    /// The angled action (`PMETPushAngles-v0`): a third action component, the push direction's
    /// angle to the inward normal within ±[`MAX_PUSH_ANGLE`](super::MAX_PUSH_ANGLE) (a third
    /// discrete dimension of [`ANGLE_BINS`](super::ANGLE_BINS)). Default false: every push
    /// along the normal, the two-component action of `PMETPush-v0`.
    pub push_angles: bool,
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
            history: 0,
            push_angles: false,
            trial_iterations: None,
            max_pushes: DEFAULT_MAX_PUSHES,
            failure_penalty: true,
            shaping_gamma: DEFAULT_SHAPING_GAMMA,
            num_tables: None,
        }
    }
}

impl TaskSettings {
    /// Check every setting that stands on its own (the table source's are checked with it in
    /// [`PushTask::from_source`]): an error names the field and the value.
    pub fn check(&self) -> Result<()> {
        if self.point_bins == Some(0) {
            return Err(PmetError::arg("point_bins", 0, "must be positive"));
        }
        if let Some(t) = self.success_tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(PmetError::arg(
                    "success_tolerance",
                    t,
                    "must be a positive finite number of metres",
                ));
            }
        }
        if self.shape_points > 1000 {
            return Err(PmetError::arg(
                "shape_points",
                self.shape_points,
                "must be at most 1000",
            ));
        }
        if self.history > MAX_HISTORY {
            return Err(PmetError::arg(
                "history",
                self.history,
                format!("must be at most {MAX_HISTORY} pushes"),
            ));
        }
        if self.max_pushes == 0 {
            return Err(PmetError::arg(
                "max_pushes",
                0,
                "must be at least 1 (the push budget of an iteration)",
            ));
        }
        if !(self.shaping_gamma > 0.0 && self.shaping_gamma <= 1.0) {
            return Err(PmetError::arg(
                "shaping_gamma",
                self.shaping_gamma,
                "must be in (0, 1] (the learner's discount)",
            ));
        }
        if self.trial_iterations == Some(0) {
            return Err(PmetError::arg(
                "trial_iterations",
                0,
                "must be positive (or None: no limit)",
            ));
        }
        Ok(())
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

impl PushTask {
    /// A task on one scenario or on a suite split, whose trials each draw a table (nothing is
    /// simulated until the first reset). Every setting is checked here ([`TaskSettings::check`]),
    /// and the scenario once.
    pub fn from_source(source: TableSource, settings: TaskSettings) -> Result<PushTask> {
        settings.check()?;
        let (scenario, split) = match source {
            TableSource::Scenario(sc) => {
                if let Some(k) = settings.num_tables {
                    return Err(PmetError::arg(
                        "num_tables",
                        k,
                        format!("restricts a suite split (scenario='suite:SPLIT'), not the one scenario {:?}", sc.name),
                    ));
                }
                (sc, None)
            }
            TableSource::Split(split) => {
                if settings.num_tables == Some(0) {
                    return Err(PmetError::arg("num_tables", 0, "must be at least 1"));
                }
                (crate::suite::generate(split, 0)?.scenario, Some(split))
            }
        };
        let point_bins = match settings.point_bins {
            Some(n) => n,
            None if split.is_some() => SUITE_POINT_BINS,
            None => ((scenario.outline_polygon()?.perimeter() / 0.003).round() as usize).max(8),
        };
        let tolerance = settings
            .success_tolerance
            .unwrap_or(scenario.task.tolerance);
        let width = HISTORY_WIDTH + usize::from(settings.push_angles);
        let history = History::new(settings.history, width);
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
            history,
            done: false,
            lost: false,
            wall_ns: 0,
            retired: Timings::default(),
        })
    }
}
