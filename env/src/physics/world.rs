//! The physical world on rapier2d: the object as a dynamic body with the support-friction model,
//! the fingertip as a dynamic disc driven by the arm's servo, stepped one control tick at a time.

use crate::error::{PmetError, Result};
use crate::geometry::{v2, wrap_angle, Polygon, Pose, V2};
use crate::physics::friction::{FrictionAction, SupportFriction};
use crate::physics::support::{ObjectModel, SupportCells};
use crate::rng::{Purpose, Stream};
use crate::robot::finger::{Arm, Encoders, Servo};
use crate::scenario::{FingerContact, Scenario};
use rapier2d::math::{Pose as RPose, Vector as RVec};
use rapier2d::prelude::{
    ColliderBuilder, ColliderHandle, CollisionPipeline, MassProperties, NarrowPhase,
    PhysicsPipeline, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, SpringCoefficients,
};

/// What one control tick measured and did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickSample {
    /// Simulated time at the end of the tick, s.
    pub t: f64,
    /// True tip position.
    pub tip: V2,
    /// Tip position from the encoder angles (forward kinematics).
    pub tip_enc: V2,
    /// Servo reference position.
    pub reference: V2,
    /// Object pose (body frame) at the end of the tick.
    pub object: Pose,
    /// Servo tip force (= the robot's force estimate from motor torques), N.
    pub force_est: V2,
    /// Finger→object contact force from the solver (its normal impulses: rapier's
    /// `total_impulse` leaves out the tangential, finger-friction part), N.
    pub contact_force: V2,
    /// Size of the finger→object friction force, the tangential part that `contact_force`
    /// leaves out (the solver's tangent impulses), N. At most `object.finger_friction` ×
    /// |`contact_force`|, and equal to it while the finger slides on the object.
    pub friction_force: f64,
    /// Measured tip acceleration (true + noise), m/s².
    pub accel: V2,
    /// Finger and object touch.
    pub contact: bool,
    /// The friction model held the object at rest in the last substep.
    pub stuck: bool,
    /// A motor torque limit was hit.
    pub saturated: bool,
}

/// The simulated table.
#[derive(Clone)]
pub struct World {
    pw: Pw,
    obj: RigidBodyHandle,
    obj_col: ColliderHandle,
    tip: RigidBodyHandle,
    tip_col: ColliderHandle,
    /// The object (outline, mass properties, support cells).
    pub model: ObjectModel,
    friction: SupportFriction,
    /// mu_i · p_i before the per-push variation.
    base_forces: Vec<f64>,
    /// The arm.
    pub arm: Arm,
    /// Does the narrow phase make one finger contact ([`crate::physics::contact::BallOnOutline`])?
    single_contact: bool,
    /// Joint encoders.
    pub enc: Encoders,
    servo: Servo,
    /// Control tick, s.
    pub dt: f64,
    substeps: u32,
    time: f64,
    theta: f64,
    rot_angle: f64,
    tip_radius: f64,
    tip_vel_prev: V2,
    accel_noise: f64,
    pub(crate) sensor_rng: Stream,
    ref_pos: V2,
    ref_vel: V2,
    physics_steps: u64,
    stuck: bool,
    /// Wall time in rapier steps / in whole ticks, ns (profiling only).
    pub(crate) rapier_ns: u64,
    pub(crate) tick_ns: u64,
}

/// rapier's world, cloneable: every part but the pipelines (which hold only per-step scratch
/// data and are made anew) is cloned, so a clone steps on bit-identically.
struct Pw(PhysicsWorld);

impl Clone for Pw {
    fn clone(&self) -> Self {
        let w = &self.0;
        Pw(PhysicsWorld {
            gravity: w.gravity,
            integration_parameters: w.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
            ccd_solver: w.ccd_solver.clone(),
        })
    }
}

impl std::ops::Deref for Pw {
    type Target = PhysicsWorld;
    fn deref(&self) -> &PhysicsWorld {
        &self.0
    }
}

impl std::ops::DerefMut for Pw {
    fn deref_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.0
    }
}

fn rv(p: V2) -> RVec {
    RVec::new(p.x as f32, p.y as f32)
}
fn fv(p: RVec) -> V2 {
    v2(p.x as f64, p.y as f64)
}

/// rapier's world for `sc` without bodies: no gravity (a table seen from above), the control
/// step, soft contacts and the solver of `sc.physics`, and, where a ball can only touch the
/// outline once, one contact per finger–object pair (the module doc of `contact`). Returns it
/// and whether that single contact is in force.
fn physics_world(sc: &Scenario, model: &ObjectModel) -> (PhysicsWorld, bool) {
    let ph = &sc.physics;
    let mut pw = PhysicsWorld::new();
    pw.gravity = RVec::ZERO;
    // one contact per finger–object pair where a ball can only touch the outline once
    // (the module doc of `contact`); parry's per-segment manifolds otherwise
    let single_contact = ph.finger_contact == FingerContact::Single
        && model
            .outline
            .touched_once_by_disc(sc.finger.tip_radius + ph.contact_prediction);
    if single_contact {
        pw.narrow_phase =
            NarrowPhase::with_query_dispatcher(crate::physics::contact::BallOnOutline);
    }
    let ip = &mut pw.integration_parameters;
    ip.dt = ph.control_dt as f32;
    ip.contact_recycling = false;
    ip.contact_softness =
        SpringCoefficients::new(ph.contact_frequency as f32, ph.contact_damping_ratio as f32);
    ip.static_contact_softness = ip.contact_softness;
    ip.num_solver_iterations = ph.solver_iterations as usize;
    // no CCD: rapier's CCD only sweeps fast bodies against fixed colliders (or bullets
    // against all), and there are none, so it never acts (bit-identical results without
    // it, and a cheaper push: docs/performance.md#a-push). A fixed collider added later
    // gets none.
    ip.max_ccd_substeps = 0;
    // speculative contacts within `physics.contact_prediction` (its doc has the trade-off);
    // rapier's default (2 cm) made the ball meet tens of 1 mm polyline segments per step
    // (the cost: docs/design.md#7-design-decisions).
    ip.normalized_prediction_distance = ph.contact_prediction as f32;
    (pw, single_contact)
}

/// The object: a dynamic body at the scenario's start pose with the model's mass and inertia
/// (its colliders weigh nothing), and the exact outline as a closed polyline collider. Concave
/// parts stay exact (a convex decomposition approximates them), and the finger is a ball that
/// never gets inside.
fn insert_object(
    pw: &mut PhysicsWorld,
    sc: &Scenario,
    model: &ObjectModel,
) -> (RigidBodyHandle, ColliderHandle) {
    let start = sc.task.start_pose;
    let obj = pw.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(RPose::new(
                RVec::new(start[0] as f32, start[1] as f32),
                start[2] as f32,
            ))
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                RVec::ZERO,
                model.mass as f32,
                model.inertia as f32,
            )),
    );
    let verts: Vec<RVec> = model.outline.pts.iter().map(|p| rv(*p)).collect();
    let n = verts.len() as u32;
    let idx: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
    let obj_col = pw.colliders.insert_with_parent(
        ColliderBuilder::polyline(verts, Some(idx))
            .density(0.0)
            .friction(sc.object.finger_friction as f32)
            .restitution(0.0),
        obj,
        &mut pw.bodies,
    );
    (obj, obj_col)
}

/// The fingertip: a dynamic ball at `home` that does not rotate, of the finger's tip mass.
fn insert_finger(
    pw: &mut PhysicsWorld,
    sc: &Scenario,
    home: V2,
) -> (RigidBodyHandle, ColliderHandle) {
    let f = &sc.finger;
    let tip = pw.bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(rv(home))
            .lock_rotations()
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(RVec::ZERO, f.tip_mass as f32, 1.0)),
    );
    let tip_col = pw.colliders.insert_with_parent(
        ColliderBuilder::ball(f.tip_radius as f32)
            .density(0.0)
            .friction(sc.object.finger_friction as f32)
            .restitution(0.0),
        tip,
        &mut pw.bodies,
    );
    (tip, tip_col)
}

impl World {
    /// Build the world for a validated scenario and its seed-free support cells
    /// ([`crate::validation::ValidScenario`] holds both); `seed` draws the imperfection and
    /// sensor noise.
    pub fn new(sc: &Scenario, cells: &SupportCells, seed: u64) -> Result<World> {
        let model = ObjectModel::build(sc, cells, seed)?;
        let ph = &sc.physics;
        let (mut pw, single_contact) = physics_world(sc, &model);
        let start = sc.task.start_pose;
        let (obj, obj_col) = insert_object(&mut pw, sc, &model);
        let f = &sc.finger;
        let home = v2(f.home[0], f.home[1]);
        let (tip, tip_col) = insert_finger(&mut pw, sc, home);
        let base_forces: Vec<f64> = model
            .cells
            .mu
            .iter()
            .zip(&model.cells.load)
            .map(|(m, p)| m * p)
            .collect();
        let friction = SupportFriction::new(
            model.cells.x.clone(),
            model.cells.y.clone(),
            base_forces.clone(),
            model.mass,
            model.inertia,
            ph.friction_epsilon,
        );
        let arm = Arm::new(f);
        let mut w = World {
            pw: Pw(pw),
            obj,
            obj_col,
            tip,
            tip_col,
            model,
            friction,
            base_forces,
            arm,
            enc: Encoders {
                resolution: std::f64::consts::TAU / f.encoder_counts as f64,
            },
            servo: Servo::new(f, ph.control_dt),
            dt: ph.control_dt,
            substeps: 1,
            time: 0.0,
            theta: start[2],
            rot_angle: start[2],
            tip_radius: f.tip_radius,
            tip_vel_prev: V2::zeros(),
            accel_noise: f.accel_noise,
            sensor_rng: Stream::new(seed, Purpose::Sensors),
            ref_pos: home,
            ref_vel: V2::zeros(),
            physics_steps: 0,
            rapier_ns: 0,
            tick_ns: 0,
            stuck: true,
            single_contact,
        };
        w.set_object_pose(Pose::new(start[0], start[1], start[2]));
        w.park_tip(home);
        Ok(w)
    }

    /// Object pose (body frame, centre of mass), orientation unwrapped (continuous).
    pub fn object_pose(&self) -> Pose {
        let b = &self.pw.bodies[self.obj];
        let t = fv(b.translation());
        Pose::new(t.x, t.y, self.theta)
    }

    /// Object twist (vx, vy, ω) at the centre of mass.
    pub fn object_twist(&self) -> [f64; 3] {
        let b = &self.pw.bodies[self.obj];
        let v = b.linvel();
        [v.x as f64, v.y as f64, b.angvel() as f64]
    }

    /// Place the object at rest at `pose`.
    pub fn set_object_pose(&mut self, pose: Pose) {
        let b = &mut self.pw.bodies[self.obj];
        b.set_position(
            RPose::new(RVec::new(pose.x as f32, pose.y as f32), pose.theta as f32),
            true,
        );
        b.set_linvel(RVec::ZERO, true);
        b.set_angvel(0.0, true);
        b.reset_forces(true);
        b.reset_torques(true);
        let r = b.rotation();
        self.rot_angle = (r.sin() as f64).atan2(r.cos() as f64);
        self.theta = pose.theta;
        self.stuck = true;
    }

    /// True tip position.
    pub fn tip_position(&self) -> V2 {
        fv(self.pw.bodies[self.tip].translation())
    }

    /// Fingertip radius, m.
    pub fn tip_radius(&self) -> f64 {
        self.tip_radius
    }

    /// Object outline at its current pose.
    pub fn outline_world(&self) -> Polygon {
        let b = &self.pw.bodies[self.obj];
        let r = b.rotation();
        self.model
            .outline
            .transformed_cs(fv(b.translation()), r.cos() as f64, r.sin() as f64)
    }

    /// Put the tip at `p` at rest, servo holding it there.
    pub fn park_tip(&mut self, p: V2) {
        self.place_tip(p, V2::zeros());
    }

    /// Put the tip at `p` moving with velocity `v`, the servo tracking a reference that passes
    /// through `p` at `v` (the steady state of a contact-free move at constant speed).
    pub fn place_tip(&mut self, p: V2, v: V2) {
        let b = &mut self.pw.bodies[self.tip];
        b.set_translation(rv(p), true);
        b.set_linvel(rv(v), true);
        b.reset_forces(true);
        // encoder position one tick back, so the differenced velocity starts at v
        let q_prev = self
            .arm
            .ik_unchecked(p - v * self.dt)
            .unwrap_or([0.0, -1.0]);
        let x_prev = self.arm.fk(self.enc.read(q_prev));
        self.servo.reset(x_prev, v);
        self.ref_pos = p;
        self.ref_vel = v;
        self.tip_vel_prev = v;
    }

    /// Set the servo reference velocity (the reference position continues from where it is).
    pub fn set_reference_velocity(&mut self, v: V2) {
        self.ref_vel = v;
    }

    /// Servo reference position.
    pub fn reference(&self) -> V2 {
        self.ref_pos
    }

    /// Physics substeps per control tick.
    pub fn set_substeps(&mut self, k: u32) {
        self.substeps = k.max(1);
        self.pw.integration_parameters.dt = (self.dt / self.substeps as f64) as f32;
    }

    /// Physics substeps per control tick.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// Multiply every cell's sliding force by `factors` (per-push variation); `None` restores
    /// the base forces.
    pub fn set_friction_factors(&mut self, factors: Option<&[f64]>) {
        let f = match factors {
            Some(k) => self.base_forces.iter().zip(k).map(|(a, b)| a * b).collect(),
            None => self.base_forces.clone(),
        };
        self.friction.set_forces(f);
    }

    /// Per-cell sliding forces F_i = mu_i p_i in effect, N.
    pub fn friction_forces(&self) -> &[f64] {
        self.friction.forces()
    }

    /// Simulated time so far, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Wall time of `n` bare rapier steps of this scene, s, and the share of them with a contact
    /// impulse: the object and the fingertip colliders, the tip driven into the object's lowest
    /// point along +y at `speed` (m/s, its velocity set before every step) and the object
    /// pressed against it by a constant force Σ μᵢpᵢ through its centre of mass, free to move
    /// only along y (so the loaded contact stays where it is: free, the object turns off the
    /// tip and flies; without the force it drifts away and the steps are contact-free). Steps
    /// of the control tick's length; no friction model, servo or sensing: rapier's own cost
    /// for this contact (the timed loop also reads the contact pair, a small extra). Runs on a
    /// clone; this world is untouched.
    pub fn bench_rapier(&self, n: u32, speed: f64) -> (f64, f64) {
        let mut pw = self.pw.clone();
        // one rapier step per control tick (the last push may have left substeps set), and
        // no force left on the tip by the env's last servo update
        pw.integration_parameters.dt = self.dt as f32;
        pw.bodies[self.tip].reset_forces(true);
        let outline = self.outline_world();
        let low = outline
            .pts
            .iter()
            .cloned()
            .fold(outline.pts[0], |b, p| if p.y < b.y { p } else { b });
        pw.bodies[self.tip].set_translation(rv(low - v2(0.0, self.tip_radius)), true);
        let ob = &mut pw.bodies[self.obj];
        ob.lock_rotations(true, true);
        ob.set_enabled_translations(false, true, true);
        let press = rv(v2(0.0, -self.base_forces.iter().sum::<f64>()));
        let mut loaded = 0u32;
        let t = std::time::Instant::now();
        for _ in 0..n {
            pw.bodies[self.tip].set_linvel(rv(v2(0.0, speed)), true);
            let ob = &mut pw.bodies[self.obj];
            ob.reset_forces(true);
            ob.add_force(press, true);
            pw.step();
            if let Some(p) = pw.narrow_phase.contact_pair(self.obj_col, self.tip_col) {
                loaded += (p.total_impulse().length() > 0.0) as u32;
            }
        }
        (t.elapsed().as_secs_f64(), loaded as f64 / n.max(1) as f64)
    }

    /// Does the finger meet the object in one contact (the outline admits it, see
    /// [`crate::physics::contact`]) rather than parry's one per outline segment?
    pub fn single_contact(&self) -> bool {
        self.single_contact
    }

    /// rapier steps taken so far.
    pub fn physics_steps(&self) -> u64 {
        self.physics_steps
    }

    /// Joint angles the true tip position implies.
    pub fn joint_angles(&self) -> Option<[f64; 2]> {
        self.arm.ik_unchecked(self.tip_position())
    }

    /// One control tick: encoders → servo → tip force; then the substeps, each applying the
    /// support friction and stepping rapier.
    pub fn tick(&mut self) -> Result<TickSample> {
        let t_tick = std::time::Instant::now();
        let r = self.tick_inner();
        self.tick_ns += crate::profile::ns(t_tick);
        r
    }

    /// The finger→object impulses of the last physics step, if the two touch (speculative
    /// contacts exist before touching: contact means a non-zero impulse): the normal impulse on
    /// the object (rapier's `total_impulse`) and the size of the friction impulse (the sum of
    /// the tangent impulses), N·s.
    fn finger_impulses(&self) -> Option<(V2, f64)> {
        let pair = self
            .pw
            .narrow_phase
            .contact_pair(self.obj_col, self.tip_col)?;
        let j = fv(pair.total_impulse());
        if j.norm_squared() <= 0.0 {
            return None;
        }
        let friction = pair
            .solver_manifolds()
            .iter()
            .map(|m| {
                m.points
                    .iter()
                    .map(|p| p.data.tangent_impulse[0])
                    .sum::<f32>()
            })
            .map(|t| f64::from(t).abs())
            .sum::<f64>();
        // the impulse acts on collider2 along +normal
        Some((
            if pair.collider2 == self.obj_col {
                j
            } else {
                -j
            },
            friction,
        ))
    }

    fn tick_inner(&mut self) -> Result<TickSample> {
        let tip_p = self.tip_position();
        let q_true = self.arm.ik_unchecked(tip_p).ok_or_else(|| {
            PmetError::Diverged(format!(
                "tip at ({:.4}, {:.4}) is out of the arm's reach",
                tip_p.x, tip_p.y
            ))
        })?;
        let q_enc = self.enc.read(q_true);
        let out = self
            .servo
            .update(&self.arm, q_enc, self.ref_pos, self.ref_vel);
        {
            let tb = &mut self.pw.bodies[self.tip];
            tb.reset_forces(true);
            tb.add_force(rv(out.force), true);
        }
        let h = self.dt / self.substeps as f64;
        let mut impulse = V2::zeros();
        let mut friction = 0.0;
        let mut contact = false;
        for _ in 0..self.substeps {
            let b = &mut self.pw.bodies[self.obj];
            let r = *b.rotation();
            let v = b.linvel();
            let u0 = [v.x as f64, v.y as f64, b.angvel() as f64];
            match self.friction.step(r.cos() as f64, r.sin() as f64, u0, h) {
                FrictionAction::Stick => {
                    b.set_linvel(RVec::ZERO, true);
                    b.set_angvel(0.0, true);
                    b.reset_forces(true);
                    b.reset_torques(true);
                    self.stuck = true;
                }
                FrictionAction::Slide { fx, fy, tau } => {
                    b.reset_forces(true);
                    b.reset_torques(true);
                    b.add_force(RVec::new(fx as f32, fy as f32), true);
                    b.add_torque(tau as f32, true);
                    self.stuck = false;
                }
            }
            let t_rapier = std::time::Instant::now();
            self.pw.step();
            self.rapier_ns += crate::profile::ns(t_rapier);
            self.physics_steps += 1;
            if let Some((j, t)) = self.finger_impulses() {
                contact = true;
                impulse += j;
                friction += t;
            }
        }
        self.time += self.dt;
        self.ref_pos += self.ref_vel * self.dt;
        let b = &self.pw.bodies[self.obj];
        let r = b.rotation();
        let ang = (r.sin() as f64).atan2(r.cos() as f64);
        self.theta += wrap_angle(ang - self.rot_angle);
        self.rot_angle = ang;
        let pose = self.object_pose();
        let tip_v = fv(self.pw.bodies[self.tip].linvel());
        let acc_true = (tip_v - self.tip_vel_prev) / self.dt;
        self.tip_vel_prev = tip_v;
        let noise = v2(self.sensor_rng.normal(), self.sensor_rng.normal()) * self.accel_noise;
        let tip = self.tip_position();
        if !(pose.is_finite() && tip.x.is_finite() && tip.y.is_finite()) {
            return Err(PmetError::Diverged("non-finite object or tip state".into()));
        }
        Ok(TickSample {
            t: self.time,
            tip,
            tip_enc: self.arm.fk(q_enc),
            reference: self.ref_pos,
            object: pose,
            force_est: out.force,
            contact_force: impulse / self.dt,
            friction_force: friction / self.dt,
            accel: acc_true + noise,
            contact,
            stuck: self.stuck,
            saturated: out.saturated,
        })
    }

    /// Run physics only (finger parked away, object free) for `ticks` control ticks; used to
    /// check that a resting object stays put.
    pub fn idle(&mut self, ticks: u64) -> Result<()> {
        for _ in 0..ticks {
            self.tick()?;
        }
        Ok(())
    }
}
