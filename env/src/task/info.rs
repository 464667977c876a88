//! What a reset or step reports: the info and the vector observation.

use super::*;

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
    /// Angle of the push direction to the inward normal, rad, counter-clockwise positive; only
    /// with `push_angles` (absent otherwise, so the two-component mode's info is unchanged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle: Option<f64>,
}
impl PushTask {
    pub(super) fn info(
        &self,
        push: Option<PushInfo>,
        reward_terms: Vec<(String, f64)>,
    ) -> TaskInfo {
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
    /// of the model in C; then the `history` slots ([`super::history`]).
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
        self.history.extend_observation(&mut o);
        o
    }
}
