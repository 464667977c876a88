//! [`Sim`]: one scenario's table with its finger, and the paper's push primitive.
//!
//! Push procedure (paper section III):
//! 1. line up `lineup_distance` (20 mm) from the object along the push line;
//! 2. move towards the object until the accelerometer reports an impact and the proximity
//!    sensor reads under `contact_proximity` (2 mm);
//! 3. record the start (encoder forward kinematics);
//! 4. keep moving along the push line, pushing the object;
//! 5. stop when the encoder travel from the start reaches the push length;
//! 6. retract at once along the line.
//!
//! Nothing touches during the transit and the first part of the approach, so those are not
//! simulated: the contact distance is found by sweeping the fingertip disc against the outline,
//! the tip is placed `simulated_approach` (2 mm) before it in the steady state of the approach,
//! and the skipped time is added to the robot clock. The same holds for the end of the retract
//! once the finger has left the object and the object has stopped.

pub mod acquisition;

use crate::error::{PmetError, Result};
use crate::geometry::{v2, wrap_angle, Polygon, Pose, V2};
use crate::physics::support::{field_factors, ObjectModel};
use crate::physics::world::{TickSample, World};
use crate::rng::{Purpose, Stream};
use crate::scenario::{PushConfig, Scenario};
use crate::validation::ValidScenario;
pub use acquisition::{Acquisition, Localization, Trace};
use serde::Serialize;

/// A push to execute: along `direction` on the line through `point` (table frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushRequest {
    /// A point of the push line, normally the contact point on the object's surface, m.
    pub point: V2,
    /// Push direction (normalised internally; typically the inward surface normal).
    pub direction: V2,
    /// Commanded push length (encoder travel after contact), m, in (0, 0.1].
    pub length: f64,
    /// Record the per-tick trace.
    pub trace: bool,
}

/// How a push ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PushStatus {
    /// Executed: contact found, object pushed the commanded length, finger retracted.
    Ok,
    /// No contact along the push line within the search travel: nothing was touched.
    NoContact,
    /// The line-up point overlaps the object: the push line starts inside it.
    LineupBlocked,
    /// The line-up point or the end of the push is outside the workspace or the arm's reach;
    /// nothing was simulated.
    OutOfWorkspace,
    /// The finger could not complete the travel (torque limits) within the time limit.
    Stalled,
}

impl PushStatus {
    /// Every status, in declaration order.
    pub const ALL: [PushStatus; 5] = [
        PushStatus::Ok,
        PushStatus::NoContact,
        PushStatus::LineupBlocked,
        PushStatus::OutOfWorkspace,
        PushStatus::Stalled,
    ];

    /// A push of this status moved nothing: its line-up or end out of reach, its line-up
    /// inside the object, or nothing met (all but a late `no_contact` simulate no tick), so the
    /// object is where it was and the env does not relocalize.
    pub fn moved_nothing(self) -> bool {
        matches!(
            self,
            PushStatus::NoContact | PushStatus::LineupBlocked | PushStatus::OutOfWorkspace
        )
    }

    /// The snake-case name (`ok`, `no_contact`, `lineup_blocked`, `out_of_workspace`,
    /// `stalled`), as it is serialised.
    pub fn as_str(self) -> &'static str {
        match self {
            PushStatus::Ok => "ok",
            PushStatus::NoContact => "no_contact",
            PushStatus::LineupBlocked => "lineup_blocked",
            PushStatus::OutOfWorkspace => "out_of_workspace",
            PushStatus::Stalled => "stalled",
        }
    }
}

impl Serialize for PushStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// Summary of a force signal over the pushing phase (start recorded → stop).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ForceSummary {
    /// Largest component along the push direction, N.
    pub peak: f64,
    /// Mean component along the push direction, N.
    pub mean: f64,
    /// Mean magnitude of the component across the push direction, N.
    pub mean_lateral: f64,
    /// Impulse along the push direction, N·s.
    pub impulse: f64,
}

/// Per-tick record of a push (simulated part only).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PushTrace {
    /// Time since the push started (robot clock), s.
    pub t: Vec<f64>,
    /// Phase per tick: 0 approach, 1 push, 2 retract.
    pub phase: Vec<u8>,
    /// True tip position [x, y].
    pub tip: Vec<[f64; 2]>,
    /// Encoder tip position [x, y].
    pub tip_enc: Vec<[f64; 2]>,
    /// Object pose [x, y, theta].
    pub object: Vec<[f64; 3]>,
    /// Force estimate from motor torques [x, y], N.
    pub force_est: Vec<[f64; 2]>,
    /// Solver contact force on the object (normal part) [x, y], N.
    pub contact_force: Vec<[f64; 2]>,
    /// Size of the finger friction force on the object (the tangential part), N.
    pub friction_force: Vec<f64>,
    /// Measured acceleration [x, y], m/s².
    pub accel: Vec<[f64; 2]>,
    /// Finger–object contact.
    pub contact: Vec<bool>,
    /// Object held by static friction.
    pub stuck: Vec<bool>,
}

/// What a push did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PushResult {
    /// How it ended.
    pub status: PushStatus,
    /// Human-readable detail for a status other than `ok`.
    pub detail: String,
    /// Unit push direction.
    pub direction: [f64; 2],
    /// Commanded length, m.
    pub commanded_length: f64,
    /// Encoder travel from the recorded start to where the stop was triggered, m.
    pub measured_length: f64,
    /// Largest encoder travel from the start (includes the finger's overshoot), m.
    pub max_travel: f64,
    /// Object centre-of-mass displacement along the push direction, m.
    pub object_travel: f64,
    /// Where the push start was recorded (encoder forward kinematics), m.
    pub start_point: [f64; 2],
    /// Contact was found.
    pub contact_found: bool,
    /// Object pose before.
    pub pose_before: Pose,
    /// Object pose after.
    pub pose_after: Pose,
    /// Pose change in the table frame (dx, dy, dθ).
    pub delta_table: [f64; 3],
    /// Pose change expressed in the body frame at the start of the push.
    pub delta_body: [f64; 3],
    /// Force estimate from the motor torques.
    pub force_est: ForceSummary,
    /// Contact force from the solver (normal impulses only; finger friction not included).
    pub contact_force: ForceSummary,
    /// Robot time of the whole primitive (transit, approach, push, retract), s.
    pub robot_time: f64,
    /// Simulated (ticked) part of it, s.
    pub simulated_time: f64,
    /// Control ticks simulated.
    pub ticks: u64,
    /// rapier steps taken.
    pub physics_steps: u64,
    /// Physics substeps per control tick.
    pub substeps: u32,
    /// A motor torque limit was hit during the push.
    pub saturated: bool,
    /// The object's outline is still inside the workspace.
    pub object_in_workspace: bool,
    /// Per-tick trace, if asked for.
    pub trace: Option<PushTrace>,
}

/// The simulated table of one scenario. `Clone` is a snapshot that continues bit-identically.
#[derive(Clone)]
pub struct Sim {
    scenario: ValidScenario,
    world: World,
    push_rng: Stream,
    rest: V2,
    robot_time: f64,
    pushes: u64,
    body_to_model: Option<Pose>,
    pub(crate) prof: crate::profile::SimCounters,
}

impl Sim {
    /// A table for `scenario` (validated here: [`ValidScenario::new`]); `seed` fixes the surface
    /// imperfection, the per-push variation and the sensor noise.
    pub fn new(scenario: Scenario, seed: u64) -> Result<Sim> {
        Sim::from_valid(ValidScenario::new(scenario)?, seed)
    }

    /// A table for an already validated scenario (nothing is checked or built again but the
    /// seeded imperfection of its support cells); `seed` as in [`Sim::new`].
    pub fn from_valid(scenario: ValidScenario, seed: u64) -> Result<Sim> {
        let world = World::new(&scenario, scenario.cells(), seed)?;
        let home = v2(scenario.finger.home[0], scenario.finger.home[1]);
        if world.arm.ik(home).is_none() {
            return Err(PmetError::Scenario {
                scenario: scenario.name.clone(),
                field: "finger.home".into(),
                message: format!(
                    "home position {:?} is outside the arm's reach or joint limits",
                    scenario.finger.home
                ),
            });
        }
        Ok(Sim {
            push_rng: Stream::new(seed, Purpose::PerPush),
            scenario,
            world,
            rest: home,
            robot_time: 0.0,
            pushes: 0,
            body_to_model: None,
            prof: Default::default(),
        })
    }

    /// Replace the per-push friction and sensor noise streams with those of `seed`, so that
    /// a copy of this table meets noise of its own, not the original's future draws (the
    /// greedy true-state reference tries its candidate pushes on such copies). The table itself
    /// (support, imperfection field) and the state are unchanged.
    pub fn reseed_noise(&mut self, seed: u64) {
        self.push_rng = Stream::new(seed, Purpose::PerPush);
        self.world.sensor_rng = Stream::new(seed, Purpose::Sensors);
    }

    /// Where this table's wall time went (the task part is zero here).
    pub fn timings(&self) -> crate::profile::Timings {
        let w = &self.world;
        let s = 1e-9;
        crate::profile::Timings {
            rapier: w.rapier_ns as f64 * s,
            friction_and_tick: w.tick_ns.saturating_sub(w.rapier_ns) as f64 * s,
            push_other: self.prof.push_ns.saturating_sub(w.tick_ns) as f64 * s,
            sensing: self.prof.sensing_ns as f64 * s,
            fit: self.prof.fit_ns as f64 * s,
            task: 0.0,
            ticks: ((w.time() / w.dt).round() as u64).saturating_sub(self.prof.ticks0),
            rapier_steps: w.physics_steps().saturating_sub(self.prof.steps0),
        }
    }

    /// Zero the timing counters.
    pub fn clear_timings(&mut self) {
        self.prof = crate::profile::SimCounters {
            ticks0: (self.world.time() / self.world.dt).round() as u64,
            steps0: self.world.physics_steps(),
            ..Default::default()
        };
        self.world.rapier_ns = 0;
        self.world.tick_ns = 0;
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        self.scenario.scenario()
    }

    /// The validated scenario, shared.
    pub fn valid_scenario(&self) -> &ValidScenario {
        &self.scenario
    }

    /// The object model (body-frame outline, mass properties, support cells).
    pub fn model(&self) -> &ObjectModel {
        &self.world.model
    }

    /// The world (read-only).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// True object pose (body frame at the centre of mass).
    pub fn object_pose(&self) -> Pose {
        self.world.object_pose()
    }

    /// Object outline at its true pose.
    pub fn outline_world(&self) -> Polygon {
        self.world.outline_world()
    }

    /// Fingertip position (true).
    pub fn finger_position(&self) -> V2 {
        self.world.tip_position()
    }

    /// Robot time used so far, s.
    pub fn robot_time(&self) -> f64 {
        self.robot_time
    }

    /// Pushes executed so far.
    pub fn pushes(&self) -> u64 {
        self.pushes
    }

    /// The true pose of the model frame M (ground truth, for scoring), once a shape has been
    /// acquired.
    pub fn true_model_pose(&self) -> Option<Pose> {
        self.body_to_model.map(|t| self.object_pose().compose(&t))
    }

    /// The constant body → model-frame transform recorded at acquisition.
    pub fn body_to_model(&self) -> Option<Pose> {
        self.body_to_model
    }

    pub(crate) fn set_model_frame(&mut self, model_pose_at_acquisition: Pose) {
        self.body_to_model = Some(
            self.object_pose()
                .inverse()
                .compose(&model_pose_at_acquisition),
        );
    }

    pub(crate) fn sensor_stream(&self) -> Stream {
        self.world.sensor_rng.clone()
    }

    pub(crate) fn set_sensor_stream(&mut self, s: Stream) {
        self.world.sensor_rng = s;
    }

    pub(crate) fn add_robot_time(&mut self, t: f64) {
        self.robot_time += t;
    }

    /// Leave the finger at rest at `p` (home if `p` is out of reach).
    pub(crate) fn park_finger(&mut self, p: V2) {
        let p = if self.reachable(p) {
            p
        } else {
            v2(self.scenario.finger.home[0], self.scenario.finger.home[1])
        };
        self.world.park_tip(p);
        self.rest = p;
    }

    /// Per-cell sliding forces F_i = mu_i p_i in effect (those of the last push), N.
    pub fn friction_forces(&self) -> &[f64] {
        self.world.friction_forces()
    }

    /// Place the object at rest at `pose` (it must be inside the workspace and clear of the
    /// finger).
    pub fn set_object_pose(&mut self, pose: Pose) -> Result<()> {
        if !pose.is_finite() {
            return Err(PmetError::arg("pose", pose, "must be finite"));
        }
        let outline = self.world.model.outline.transformed(&pose);
        if !self.outline_in_workspace(&outline) {
            return Err(PmetError::arg(
                "pose",
                pose,
                "the object's outline must lie inside the workspace",
            ));
        }
        let overlaps = |p: V2| {
            let (_, dist, _, _) = outline.closest_point(p);
            outline.contains(p) || dist < self.world.tip_radius()
        };
        let home = v2(self.scenario.finger.home[0], self.scenario.finger.home[1]);
        let tip = self.world.tip_position();
        if overlaps(tip) {
            if overlaps(home) {
                return Err(PmetError::arg(
                    "pose",
                    pose,
                    "the object would overlap the finger's home position",
                ));
            }
            // move the finger out of the way
            self.world.park_tip(home);
            self.rest = home;
        }
        self.world.set_object_pose(pose);
        Ok(())
    }

    /// Point on the true outline at arc-length fraction `u` ∈ [0, 1) and the inward unit
    /// normal there (table frame). A helper for studying the table; agents use their model.
    pub fn surface_point(&self, u: f64) -> Result<(V2, V2)> {
        if !(u.is_finite() && (0.0..1.0).contains(&u)) {
            return Err(PmetError::arg("u", u, "must be in [0, 1)"));
        }
        let poly = self.outline_world();
        let target = u * poly.perimeter();
        let mut acc = 0.0;
        for i in 0..poly.len() {
            let (a, b) = poly.edge(i);
            let l = (b - a).norm();
            if acc + l >= target {
                let t = (target - acc) / l;
                let p = a + (b - a) * t;
                // vertex normals (mean of the adjacent edges) interpolated along the edge
                let n = poly.len();
                let vn = |j: usize| {
                    (poly.edge_normal((j + n - 1) % n) + poly.edge_normal(j)).normalize()
                };
                let nrm = (vn(i) * (1.0 - t) + vn((i + 1) % n) * t).normalize();
                return Ok((p, -nrm));
            }
            acc += l;
        }
        unreachable!("u < 1 lies on the outline")
    }

    /// Run the physics for `duration` seconds with the finger parked (for creep checks).
    pub fn idle(&mut self, duration: f64) -> Result<()> {
        if !(duration.is_finite() && (0.0..=60.0).contains(&duration)) {
            return Err(PmetError::arg(
                "duration",
                duration,
                "must be within [0, 60] s",
            ));
        }
        let ticks = (duration / self.world.dt).round() as u64;
        self.world.set_substeps(self.scenario.physics.min_substeps);
        self.world.idle(ticks)?;
        self.robot_time += ticks as f64 * self.world.dt;
        Ok(())
    }

    /// True if the object's outline lies inside the workspace.
    pub fn outline_in_workspace_now(&self) -> bool {
        self.outline_in_workspace(&self.world.outline_world())
    }

    fn outline_in_workspace(&self, outline: &Polygon) -> bool {
        let (lo, hi) = outline.bounds();
        let t = &self.scenario.table;
        lo.x >= t.workspace_min[0]
            && lo.y >= t.workspace_min[1]
            && hi.x <= t.workspace_max[0]
            && hi.y <= t.workspace_max[1]
    }

    fn reachable(&self, p: V2) -> bool {
        let t = &self.scenario.table;
        p.x >= t.workspace_min[0]
            && p.y >= t.workspace_min[1]
            && p.x <= t.workspace_max[0]
            && p.y <= t.workspace_max[1]
            && self.world.arm.ik(p).is_some()
    }

    /// Proximity reading along `axis` from the tip (the sensor model of [`crate::robot::sensing`]).
    fn proximity(&mut self, outline: &Polygon, axis: V2) -> Option<f64> {
        let cfg = self.scenario.sensors.clone();
        let sensor = crate::robot::sensing::Proximity::new(
            &cfg,
            outline,
            &self.world.model.vertex_radius,
            self.world.tip_radius(),
        );
        let tip = self.world.tip_position();
        match sensor.read(tip, axis, &mut self.world.sensor_rng) {
            crate::robot::sensing::Reading::Hit(d) => Some(d),
            crate::robot::sensing::Reading::Dropout(_) => None,
        }
    }

    /// Execute one push (the paper's six steps). Bad arguments give an error and change
    /// nothing; a push that cannot be carried out returns a status other than `ok`.
    pub fn push(&mut self, req: &PushRequest) -> Result<PushResult> {
        let t = std::time::Instant::now();
        let r = self.push_inner(req);
        self.prof.push_ns += crate::profile::ns(t);
        r
    }

    fn push_inner(&mut self, req: &PushRequest) -> Result<PushResult> {
        let d = push_direction(req)?;
        let cfg = self.scenario.push.clone();
        let p0 = req.point - d * (cfg.lineup_distance + self.world.tip_radius());
        let mut res = PushResult::not_executed(req, d, self.world.object_pose());
        let Some(contact_travel) = self.line_up(req, d, p0, &cfg, &mut res) else {
            return Ok(res);
        };
        let mut run = self.skip_to_approach(req, d, cfg, p0, contact_travel, &mut res);
        let Some(start) = self.approach_contact(&mut run)? else {
            res.status = PushStatus::NoContact;
            res.detail =
                "approach ended without the accelerometer and proximity sensor detecting contact"
                    .into();
            return self.finish(res, run, p0);
        };
        res.contact_found = true;
        res.start_point = [start.x, start.y];
        self.drive(&mut run, req.length, start, &mut res)?;
        let rest = self.retract(&mut run, start, &mut res)?;
        self.finish(res, run, rest)
    }

    /// Step 1, the line-up at `p0` (on the push line, `lineup_distance` before the object
    /// along the unit direction `d`). Returns the travel from `p0` to contact, m; or `None`
    /// when the push cannot be carried out, with the status and detail set in `res`: the
    /// line-up point or the end of the push is out of reach, the line-up point overlaps the
    /// object, or the line misses it (then the transit and the search travel are paid for,
    /// and the finger waits at `p0`).
    fn line_up(
        &mut self,
        req: &PushRequest,
        d: V2,
        p0: V2,
        cfg: &PushConfig,
        res: &mut PushResult,
    ) -> Option<f64> {
        let r = self.world.tip_radius();
        let outline = self.world.outline_world();
        if !self.reachable(p0) {
            res.status = PushStatus::OutOfWorkspace;
            res.detail = format!(
                "line-up point ({:.4}, {:.4}) is outside the workspace or the arm's reach",
                p0.x, p0.y
            );
            return None;
        }
        let (_, d0, _, _) = outline.closest_point(p0);
        if outline.contains(p0) || d0 < r {
            res.status = PushStatus::LineupBlocked;
            res.detail = format!(
                "line-up point ({:.4}, {:.4}) overlaps the object",
                p0.x, p0.y
            );
            return None;
        }
        let search = cfg.lineup_distance + cfg.contact_search;
        let Some(hit) = outline.disc_cast(p0, d, r, search) else {
            res.status = PushStatus::NoContact;
            res.detail = format!(
                "no contact within {:.1} mm of travel from the line-up point",
                search * 1e3
            );
            // transit, then the search travel out and back
            res.robot_time = (p0 - self.rest).norm() / cfg.transit_speed + 2.0 * search / cfg.speed;
            self.robot_time += res.robot_time;
            self.pushes += 1;
            self.rest = p0;
            self.world.park_tip(p0);
            return None;
        };
        let p_end = p0 + d * (hit.t + req.length + 0.005);
        if !self.reachable(p_end) {
            res.status = PushStatus::OutOfWorkspace;
            res.detail = format!(
                "end of the push ({:.4}, {:.4}) is outside the workspace or the arm's reach",
                p_end.x, p_end.y
            );
            return None;
        }
        Some(hit.t)
    }

    /// The contact-free part, not simulated: the transit to `p0` and the approach up to
    /// `simulated_approach` before contact (`contact_travel` m from `p0` along `d`). Draws this
    /// push's mu variation, sets the substeps (recorded in `res`) and places the tip in the
    /// approach's steady state; the returned run starts the simulated part.
    fn skip_to_approach(
        &mut self,
        req: &PushRequest,
        d: V2,
        cfg: PushConfig,
        p0: V2,
        contact_travel: f64,
        res: &mut PushResult,
    ) -> PushRun {
        let s_pre = (contact_travel - cfg.simulated_approach).max(0.0);
        let robot_time = (p0 - self.rest).norm() / cfg.transit_speed + s_pre / cfg.speed;
        let factors = if self.scenario.object.support.per_push.amplitude > 0.0 {
            let c = &self.world.model.cells;
            Some(field_factors(
                &self.scenario.object.support.per_push,
                &mut self.push_rng,
                &c.x,
                &c.y,
            ))
        } else {
            None
        };
        self.world.set_friction_factors(factors.as_deref());
        let ph = &self.scenario.physics;
        let mu_mean = self.world.model.cells.mean_mu();
        let k = ((2.0 * ph.control_dt * mu_mean * ph.gravity / cfg.speed).ceil() as u32)
            .max(ph.min_substeps);
        self.world.set_substeps(k);
        res.substeps = k;
        self.world.place_tip(p0 + d * s_pre, d * cfg.speed);
        PushRun {
            d,
            steps0: self.world.physics_steps(),
            t0: self.world.time(),
            trace: req.trace.then(PushTrace::default),
            robot_time,
            cfg,
        }
    }

    /// Steps 2–3: approach until the accelerometer and the proximity sensor agree on contact; the
    /// encoder tip position there (the recorded start), or `None` if the approach ends first.
    fn approach_contact(&mut self, run: &mut PushRun) -> Result<Option<V2>> {
        let dt = self.world.dt;
        let max_approach =
            ((run.cfg.simulated_approach + run.cfg.contact_search) / run.cfg.speed / dt).ceil()
                as u64
                + 10;
        // The impact spike latches; the proximity sensor then confirms (on that tick or a
        // later one, as its reading is noisy).
        let mut impact = false;
        for _ in 0..max_approach {
            let s = self.world.tick()?;
            run.record(&s, 0);
            impact |= s.accel.norm() > run.cfg.contact_accel;
            if impact {
                let ol = self.world.outline_world();
                if self
                    .proximity(&ol, run.d)
                    .is_some_and(|x| x < run.cfg.contact_proximity)
                {
                    return Ok(Some(s.tip_enc)); // 3. record the start
                }
            }
        }
        Ok(None)
    }

    /// Steps 4–5: push until the encoder travel from `start` reaches `length` (m). Fills in the
    /// travel, the force summaries and saturation of `res`, and the `stalled` status if the
    /// time limit comes first.
    fn drive(
        &mut self,
        run: &mut PushRun,
        length: f64,
        start: V2,
        res: &mut PushResult,
    ) -> Result<()> {
        let (d, dt) = (run.d, self.world.dt);
        let proj = |p: V2| p.dot(&d);
        let mut fe = Acc::default();
        let mut fc = Acc::default();
        let max_push = ((3.0 * length / run.cfg.speed + 0.5) / dt).ceil() as u64;
        let mut stopped = false;
        for _ in 0..max_push {
            let s = self.world.tick()?;
            run.record(&s, 1);
            fe.add(s.force_est, d, dt);
            fc.add(s.contact_force, d, dt);
            res.saturated |= s.saturated;
            let travel = proj(s.tip_enc - start);
            res.max_travel = res.max_travel.max(travel);
            if travel >= length {
                res.measured_length = travel;
                stopped = true;
                break;
            }
        }
        res.force_est = fe.summary();
        res.contact_force = fc.summary();
        if !stopped {
            res.status = PushStatus::Stalled;
            res.detail = format!(
                "travel {:.2} mm of {:.2} mm after {:.2} s",
                res.max_travel * 1e3,
                length * 1e3,
                max_push as f64 * dt
            );
        }
        Ok(())
    }

    /// Step 6: retract at once; simulate until the finger is clear and the object has stopped, and
    /// add the unsimulated rest of the retract to the run's robot time. Returns where the
    /// finger comes to rest: `retract_distance` back from `start` along the push line.
    fn retract(&mut self, run: &mut PushRun, start: V2, res: &mut PushResult) -> Result<V2> {
        let (d, dt) = (run.d, self.world.dt);
        let proj = |p: V2| p.dot(&d);
        self.world
            .set_reference_velocity(-d * run.cfg.retract_speed);
        let mut quiet = 0;
        let max_retract = (2.0 / dt) as u64;
        for _ in 0..max_retract {
            let s = self.world.tick()?;
            run.record(&s, 2);
            res.max_travel = res.max_travel.max(proj(s.tip_enc - start));
            // clear: out of contact and backed off at least 0.5 mm from the furthest point
            let backed_off = proj(s.tip_enc - start) < res.max_travel - 0.0005;
            if !s.contact && s.stuck && backed_off {
                quiet += 1;
                if quiet >= 5 {
                    break;
                }
            } else {
                quiet = 0;
            }
        }
        let rest = start - d * run.cfg.retract_distance;
        run.robot_time += (rest - self.world.tip_position()).norm() / run.cfg.retract_speed;
        Ok(rest)
    }

    /// Close the push: the simulated time and steps, the robot clock, the pose change, and the
    /// finger parked at `rest`.
    fn finish(&mut self, mut res: PushResult, run: PushRun, rest: V2) -> Result<PushResult> {
        let sim_t = self.world.time() - run.t0;
        res.simulated_time = sim_t;
        res.ticks = (sim_t / self.world.dt).round() as u64;
        res.physics_steps = self.world.physics_steps() - run.steps0;
        res.robot_time = run.robot_time + sim_t;
        self.robot_time += res.robot_time;
        self.pushes += 1;
        self.park_finger(rest);
        let after = self.world.object_pose();
        res.pose_after = after;
        let dp = after.pos() - res.pose_before.pos();
        let dth = after.theta - res.pose_before.theta;
        res.delta_table = [dp.x, dp.y, dth];
        let b = res.pose_before.inverse_apply(after.pos());
        res.delta_body = [b.x, b.y, wrap_angle(dth)];
        res.object_travel = dp.dot(&v2(res.direction[0], res.direction[1]));
        res.object_in_workspace = self.outline_in_workspace(&self.world.outline_world());
        res.trace = run.trace;
        Ok(res)
    }
}

/// The unit direction of a push, after checking the request's arguments: a finite point, a
/// finite non-zero direction, a length within (0, 0.1] m.
fn push_direction(req: &PushRequest) -> Result<V2> {
    let p = req.point;
    if !(p.x.is_finite() && p.y.is_finite()) {
        return Err(PmetError::arg("point", [p.x, p.y], "must be finite"));
    }
    let dn = req.direction.norm();
    if !(dn.is_finite() && dn > 1e-12) {
        return Err(PmetError::arg(
            "direction",
            [req.direction.x, req.direction.y],
            "must be a finite non-zero vector",
        ));
    }
    if !(req.length.is_finite() && req.length > 0.0 && req.length <= 0.1) {
        return Err(PmetError::arg(
            "length",
            req.length,
            "must be within (0, 0.1] m",
        ));
    }
    Ok(req.direction / dn)
}

impl PushResult {
    /// The result of a push along unit `d` that has not (yet) moved anything: status `ok`,
    /// zero travel and force, the object still at `pose_before`.
    fn not_executed(req: &PushRequest, d: V2, pose_before: Pose) -> PushResult {
        PushResult {
            status: PushStatus::Ok,
            detail: String::new(),
            direction: [d.x, d.y],
            commanded_length: req.length,
            measured_length: 0.0,
            max_travel: 0.0,
            object_travel: 0.0,
            start_point: [f64::NAN; 2],
            contact_found: false,
            pose_before,
            pose_after: pose_before,
            delta_table: [0.0; 3],
            delta_body: [0.0; 3],
            force_est: ForceSummary::default(),
            contact_force: ForceSummary::default(),
            robot_time: 0.0,
            simulated_time: 0.0,
            ticks: 0,
            physics_steps: 0,
            substeps: 1,
            saturated: false,
            object_in_workspace: true,
            trace: None,
        }
    }
}

/// A push in its simulated part: its direction and settings, the robot time of its
/// unsimulated part so far, where the simulation's clock and step count stood when the part
/// began, and the per-tick trace.
struct PushRun {
    /// Unit push direction (table frame).
    d: V2,
    /// The scenario's push settings.
    cfg: PushConfig,
    /// Robot time outside the simulation (transit, skipped approach, end of the retract), s.
    robot_time: f64,
    /// Simulation time when the simulated part began, s.
    t0: f64,
    /// rapier steps taken before the simulated part.
    steps0: u64,
    /// Per-tick trace, if asked for.
    trace: Option<PushTrace>,
}

impl PushRun {
    /// Record tick `s` of `phase` (0 approach, 1 push, 2 retract) in the trace, if there is
    /// one, at its time since the push started (robot clock).
    fn record(&mut self, s: &TickSample, phase: u8) {
        record(&mut self.trace, s, phase, self.robot_time + s.t - self.t0);
    }
}

#[derive(Default)]
struct Acc {
    n: u64,
    peak: f64,
    sum: f64,
    lat: f64,
    imp: f64,
}
impl Acc {
    fn add(&mut self, f: V2, d: V2, dt: f64) {
        let a = f.dot(&d);
        self.n += 1;
        self.peak = if self.n == 1 { a } else { self.peak.max(a) };
        self.sum += a;
        self.lat += (f - d * a).norm();
        self.imp += a * dt;
    }
    fn summary(&self) -> ForceSummary {
        let n = self.n.max(1) as f64;
        ForceSummary {
            peak: self.peak,
            mean: self.sum / n,
            mean_lateral: self.lat / n,
            impulse: self.imp,
        }
    }
}

fn record(trace: &mut Option<PushTrace>, s: &TickSample, phase: u8, t: f64) {
    if let Some(tr) = trace {
        tr.t.push(t);
        tr.phase.push(phase);
        tr.tip.push([s.tip.x, s.tip.y]);
        tr.tip_enc.push([s.tip_enc.x, s.tip_enc.y]);
        tr.object.push([s.object.x, s.object.y, s.object.theta]);
        tr.force_est.push([s.force_est.x, s.force_est.y]);
        tr.contact_force
            .push([s.contact_force.x, s.contact_force.y]);
        tr.friction_force.push(s.friction_force);
        tr.accel.push([s.accel.x, s.accel.y]);
        tr.contact.push(s.contact);
        tr.stuck.push(s.stuck);
    }
}
