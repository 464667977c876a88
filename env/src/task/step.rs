//! A step: an action decoded and checked, the push executed at the estimated model, the object
//! relocalized, the push scored.

use super::*;

impl PushTask {
    /// Decode an action into (push point index, length in m), validating it (the angle, if
    /// any, is [`decode_push`](Self::decode_push)'s).
    pub fn decode(&self, action: &Action) -> Result<(usize, f64)> {
        self.decode_push(action).map(|p| (p.index, p.length))
    }

    /// Decode an action into its push (point, length, angle to the normal), validating it.
    pub fn decode_push(&self, action: &Action) -> Result<Push> {
        let point = |u: f64| self.frame.as_ref().map_or(0, |f| f.nearest_push_point(u));
        let continuous = |a: &[f64]| -> Result<Push> {
            if a.iter().any(|v| !v.is_finite() || v.abs() > 1.0) {
                return Err(PmetError::arg(
                    "action",
                    a,
                    "must be finite and within [-1, 1] in every component (position, length, angle)",
                ));
            }
            Ok(Push {
                index: point((a[0] + 1.0) / 2.0),
                length: MIN_PUSH + (a[1] + 1.0) / 2.0 * (MAX_PUSH - MIN_PUSH),
                angle: a.get(2).map_or(0.0, |v| v * MAX_PUSH_ANGLE),
            })
        };
        let discrete = |a: &[i64]| -> Result<Push> {
            let angle_ok = a.get(2).is_none_or(|j| (0..ANGLE_BINS as i64).contains(j));
            if a[0] < 0
                || a[0] as usize >= self.point_bins
                || a[1] < 0
                || a[1] as usize >= LENGTH_BINS
                || !angle_ok
            {
                return Err(PmetError::arg(
                    "action",
                    a,
                    format!(
                        "must be [point bin in 0..{}, length bin in 0..{}{}]",
                        self.point_bins,
                        LENGTH_BINS,
                        if a.len() == 3 {
                            format!(", angle bin in 0..{ANGLE_BINS}")
                        } else {
                            String::new()
                        }
                    ),
                ));
            }
            Ok(Push {
                index: point((a[0] as f64 + 0.5) / self.point_bins as f64),
                length: (a[1] + 1) as f64 * 0.0005,
                angle: a.get(2).map_or(0.0, |j| {
                    (*j as f64 / (ANGLE_BINS - 1) as f64 * 2.0 - 1.0) * MAX_PUSH_ANGLE
                }),
            })
        };
        match action {
            Action::Continuous(a) => continuous(a),
            Action::ContinuousAngled(a) => continuous(a),
            Action::Discrete(a) => discrete(a),
            Action::DiscreteAngled(a) => discrete(a),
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
    pub fn check_step(&self, action: &Action) -> Result<Push> {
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
        let continuous = matches!(action, Action::Continuous(_) | Action::ContinuousAngled(_));
        if continuous != (self.settings.action_mode == ActionMode::Continuous) {
            return Err(PmetError::arg(
                "action",
                action,
                format!(
                    "does not match the action mode {:?}",
                    self.settings.action_mode
                ),
            ));
        }
        if action.components() != self.action_len() {
            return Err(PmetError::arg(
                "action",
                action,
                format!(
                    "has {} components; this task's action has {} (push_angles = {})",
                    action.components(),
                    self.action_len(),
                    self.settings.push_angles
                ),
            ));
        }
        self.decode_push(action)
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
        let push = self.check_step(action)?;
        let (idx, length) = (push.index, push.length);
        let m = self.model.as_ref().expect("acquired");
        let pp = m.push_points[idx];
        let pn = m.push_normals[idx];
        let point = self.estimate.apply(v2(pp[0], pp[1]));
        // the inward normal turned by the push angle (0 in the two-component modes)
        let (c, s) = (push.angle.cos(), push.angle.sin());
        let turned = v2(c * pn[0] - s * pn[1], s * pn[0] + c * pn[1]);
        let dir = self.estimate.apply_vec(if self.settings.push_angles {
            turned
        } else {
            v2(pn[0], pn[1])
        });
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
        if self.settings.history > 0 {
            let entry = HistoryEntry {
                action: self.continuous_action(action),
                change: history::pose_change(&c_before, &self.estimate_of_c()),
            };
            self.history.record(entry);
        }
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
            angle: self.settings.push_angles.then_some(push.angle),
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
