//! The goal-conditioned view: the goal observation, the goal reward and what it depends on.

use super::*;

impl PushTask {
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
