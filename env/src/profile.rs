//! Wall-clock accounting of where the time of a step goes, for the benchmark (`pmet bench`).
//! It never feeds back into the simulation: results are bit-identical with or without it.

use serde::Serialize;
use std::time::Instant;

/// Nanoseconds since `t`.
pub(crate) fn ns(t: Instant) -> u64 {
    t.elapsed().as_nanos() as u64
}

/// Accumulated wall time by part, s, since the task was made (or the counters were cleared).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    /// rapier2d pipeline steps (`PhysicsWorld::step`), s.
    pub rapier: f64,
    /// The rest of the control ticks: encoders, servo, the support-friction model, contact
    /// readout, accelerometer, s. `rapier + friction_and_tick` is the physics.
    pub friction_and_tick: f64,
    /// The push primitive outside the ticks (line-up sweep, set-up, bookkeeping), s.
    pub push_other: f64,
    /// Sensing: scans, approaches and contour tracing (the proximity sensor's ray casts), s.
    pub sensing: f64,
    /// The Levenberg–Marquardt fits (shape at acquisition, pose at each localization), s.
    pub fit: f64,
    /// The task outside the above (trial set-up, goals, observation, info, rewards), s.
    pub task: f64,
    /// Control ticks simulated.
    pub ticks: u64,
    /// rapier steps taken.
    pub rapier_steps: u64,
}

impl Timings {
    /// Total, s.
    pub fn total(&self) -> f64 {
        self.rapier + self.friction_and_tick + self.push_other + self.sensing + self.fit + self.task
    }

    /// Element-wise sum (for a batch).
    pub fn add(&mut self, o: &Timings) {
        self.rapier += o.rapier;
        self.friction_and_tick += o.friction_and_tick;
        self.push_other += o.push_other;
        self.sensing += o.sensing;
        self.fit += o.fit;
        self.task += o.task;
        self.ticks += o.ticks;
        self.rapier_steps += o.rapier_steps;
    }
}

/// Raw counters of a [`crate::Sim`], ns.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SimCounters {
    pub push_ns: u64,
    pub sensing_ns: u64,
    pub fit_ns: u64,
    /// Ticks and rapier steps at the last clear.
    pub ticks0: u64,
    pub steps0: u64,
}
