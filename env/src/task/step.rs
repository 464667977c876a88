//! A step: an action decoded and checked, the push executed at the estimated model, the object
//! relocalized, the push scored.

use super::*;

impl PushTask {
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

    pub(super) fn step_inner(&mut self, action: &Action) -> Result<StepResult> {
        let (idx, length) = self.check_step(action)?;
        let m = self.model.as_ref().expect("acquired");
        let pp = m.push_points[idx];
        let pn = m.push_normals[idx];
        let point = self.estimate.apply(v2(pp[0], pp[1]));
        let dir = self.estimate.apply_vec(v2(pn[0], pn[1]));
        let before = self.rms_point_distance(&self.estimate, &self.goal);
        let c_before = self.estimate_of_c();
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
        let entry = HistoryEntry {
            action: self.continuous_action(action),
            change: history::pose_change(&c_before, &self.estimate_of_c()),
        };
        self.history.record(entry);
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
}
