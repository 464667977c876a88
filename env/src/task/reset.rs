//! A reset: the next iteration of the running trial, or a new trial (a table, a start pose and
//! the shape acquisition), built aside and committed only if every step succeeds.

use super::*;
use crate::sim::Acquisition;

/// Attempts at a trial's acquisition before a perception error is returned: a failed
/// acquisition redraws the table's start pose from the task stream (see
/// [`PushTask::acquire_trial`]). 8, so that a long run of random actions never dies on a rare
/// unlucky table.
const ACQUISITION_ATTEMPTS: u32 = 8;

/// A new trial built aside: its stream (after its draws), table, simulation and acquisition.
struct NewTrial {
    rng: Stream,
    table: Option<u32>,
    scenario: ValidScenario,
    sim: Sim,
    acquisition: Acquisition,
}

impl PushTask {
    /// A random goal pose of M in the scenario's goal region, from the task stream.
    pub(super) fn random_goal(&mut self) -> Pose {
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
    /// current trial (a new trial, seeded from the task's stream, if none is running, the
    /// object left the workspace, the last iteration lost its localization, or the trial has
    /// run `trial_iterations`).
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
        check_reset_options(opts)?;
        let new_trial = self.needs_new_trial(seed, opts);
        if new_trial {
            let trial = self.build_trial(seed, opts)?;
            self.commit_trial(trial, seed.is_some());
        }
        self.goal = match opts.goal {
            Some(g) => g,
            None => self.random_goal(),
        };
        self.iteration += 1;
        self.pushes = 0;
        self.done = false;
        let mut info = self.info(None, vec![]);
        if new_trial {
            self.add_trial_info(&mut info);
        }
        Ok((self.observation(), info))
    }

    /// Whether this reset starts a new trial: a seed, the options ask for one, or the running
    /// trial cannot go on (none runs, the object left the workspace, the last iteration lost
    /// its localization so the estimate is known to be wrong, or the trial has run its
    /// `trial_iterations`).
    fn needs_new_trial(&self, seed: Option<u64>, opts: &ResetOptions) -> bool {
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
        seed.is_some() || opts.new_trial || opts.start_pose.is_some() || lost || trial_done
    }

    /// On a split, the trial's table: an index drawn from the task stream (within the first
    /// `num_tables` if set), generated once.
    fn draw_table(&self, rng: &mut Stream) -> Result<Option<(u32, ValidScenario)>> {
        let Some(split) = self.split else {
            return Ok(None);
        };
        let k = self
            .settings
            .num_tables
            .map_or(crate::suite::MAX_INDEX as f64 + 1.0, f64::from);
        let index = ((rng.uniform() * k) as u32).min(crate::suite::MAX_INDEX);
        Ok(Some((index, self.suite_table(split, index)?)))
    }

    /// A new trial, built aside (the task is not changed): the stream from `seed` (else the
    /// task's own), the table, then the simulation and its acquisition.
    fn build_trial(&mut self, seed: Option<u64>, opts: &ResetOptions) -> Result<NewTrial> {
        let mut rng = match seed {
            Some(s) => Stream::new(s, Purpose::Task),
            None => self
                .rng
                .clone()
                .unwrap_or_else(|| Stream::new(0, Purpose::Task)),
        };
        let (table, scenario) = match self.draw_table(&mut rng)? {
            Some((index, sc)) => (Some(index), sc),
            None => (None, self.scenario.clone()),
        };
        let (sim, acquisition) = self.acquire_trial(&scenario, &mut rng, opts.start_pose)?;
        Ok(NewTrial {
            rng,
            table,
            scenario,
            sim,
            acquisition,
        })
    }

    /// The trial's simulation, with the object at its start pose, and its shape acquisition.
    ///
    /// A failed acquisition (a perception error: the scan found nothing, the trace lost the
    /// object or did not close, or the fit failed; `acquire` ticks no physics, so it fails in
    /// no other way) redraws the start pose and the trial seed from the task stream, up to
    /// [`ACQUISITION_ATTEMPTS`] times; the first attempt's draws are those of a run where it
    /// succeeds. An explicit start pose is not redrawn.
    fn acquire_trial(
        &mut self,
        scenario: &ValidScenario,
        rng: &mut Stream,
        start_pose: Option<Pose>,
    ) -> Result<(Sim, Acquisition)> {
        let field = if start_pose.is_some() {
            "options.start_pose"
        } else {
            "task.start_pose ± task.start_spread"
        };
        let mut attempt = 1;
        loop {
            let trial_seed = (rng.uniform() * (u64::MAX as f64)) as u64;
            let start = start_pose.unwrap_or_else(|| scenario.task.draw_start(rng));
            let mut sim = Sim::from_valid(scenario.clone(), trial_seed)?;
            sim.set_object_pose(start).map_err(|e| match e {
                PmetError::InvalidArgument { value, reason, .. } => PmetError::InvalidArgument {
                    field: field.into(),
                    value,
                    reason,
                },
                e => e,
            })?;
            match sim.acquire() {
                Ok(acq) => return Ok((sim, acq)),
                Err(PmetError::Perception(_))
                    if start_pose.is_none() && attempt < ACQUISITION_ATTEMPTS =>
                {
                    attempt += 1;
                    self.retired.add(&sim.timings());
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Make `trial` the running one: its model, estimate, frame and simulation; trials are
    /// counted from a seeded reset.
    fn commit_trial(&mut self, trial: NewTrial, seeded: bool) {
        let NewTrial {
            rng,
            table,
            scenario,
            sim,
            acquisition: acq,
        } = trial;
        if seeded {
            self.trial = 0;
        }
        self.rng = Some(rng);
        self.table = table;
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
        self.history.clear();
        self.lost = false;
    }

    /// A new trial's info: the model (control points, push points and normals) and the object
    /// frame C with each push point's position in it.
    fn add_trial_info(&self, info: &mut TaskInfo) {
        let m = self.model.as_ref().expect("acquired");
        info.control_points = Some(m.control_points.clone());
        info.push_points = Some(m.push_points.clone());
        info.push_normals = Some(m.push_normals.clone());
        let f = self.frame.as_ref().expect("acquired");
        info.object_frame = Some(f.in_model);
        info.push_positions = Some(f.positions.clone());
    }
}

/// The reset options' poses are finite.
fn check_reset_options(opts: &ResetOptions) -> Result<()> {
    for (field, pose) in [
        ("options.goal", opts.goal),
        ("options.start_pose", opts.start_pose),
    ] {
        if let Some(p) = pose {
            if !p.is_finite() {
                return Err(PmetError::arg(field, p, "must be finite (x, y, theta)"));
            }
        }
    }
    Ok(())
}
