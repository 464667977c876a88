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
