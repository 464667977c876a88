//! Seeded random streams, one per purpose, so that adding a draw in one subsystem never shifts
//! the numbers of another (ChaCha8 with the purpose as its stream id).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What a random stream is used for. The discriminant is the ChaCha stream id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Spatial variation of mu over the support (surface imperfection), drawn once per seed.
    Imperfection = 1,
    /// Per-push variation of mu (non-repeatability), drawn at the start of each push.
    PerPush = 2,
    /// Sensor noise (accelerometer, proximity).
    Sensors = 3,
    /// Task-level draws (start poses, goals).
    Task = 4,
    /// An agent's own draws (the manipulation map's random initial turns), from the agent
    /// seed: no stream of the env's, so an agent never replays the numbers that drew the table,
    /// the start pose or the goals.
    Agent = 5,
    /// The suite generator's draws of a table, from the table's split and index
    /// (`pmet_env::suite`).
    Suite = 6,
    /// The suite generator's draws of a private table, from an evaluator's 64-bit table key
    /// (`pmet_env::suite::generate_private`): a stream of its own, so that no public table
    /// index gives the same draws.
    PrivateSuite = 7,
}

impl Purpose {
    /// The purposes of the env's own streams (every one but [`Purpose::Agent`]).
    pub const ENV: [Purpose; 6] = [
        Purpose::Imperfection,
        Purpose::PerPush,
        Purpose::Sensors,
        Purpose::Task,
        Purpose::Suite,
        Purpose::PrivateSuite,
    ];
}

/// A reproducible random stream.
#[derive(Debug, Clone)]
pub struct Stream(ChaCha8Rng);

impl Stream {
    /// The stream for `purpose` under `seed`.
    pub fn new(seed: u64, purpose: Purpose) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(purpose as u64);
        Stream(r)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.random::<f64>()
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller; one value per call, deterministic).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The agent's stream id is none of the env's, and its first draws for seed 0 are those of
    /// ChaCha8 on stream 5 (computed here independently), different from every env stream's.
    #[test]
    fn agent_stream_is_its_own() {
        let ids: Vec<u64> = Purpose::ENV.iter().map(|p| *p as u64).collect();
        assert_eq!(ids, vec![1, 2, 3, 4, 6, 7]);
        assert!(!ids.contains(&(Purpose::Agent as u64)));
        let mut reference = ChaCha8Rng::seed_from_u64(0);
        reference.set_stream(5);
        let mut agent = Stream::new(0, Purpose::Agent);
        let first: Vec<f64> = (0..4).map(|_| agent.uniform()).collect();
        let want: Vec<f64> = (0..4).map(|_| reference.random::<f64>()).collect();
        assert_eq!(first, want);
        for p in Purpose::ENV {
            let mut env = Stream::new(0, p);
            let theirs: Vec<f64> = (0..4).map(|_| env.uniform()).collect();
            assert_ne!(first, theirs, "{p:?}");
        }
    }
}
