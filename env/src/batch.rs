//! Many [`PushTask`]s stepped in parallel on a fixed thread pool (rayon). Each task is
//! independent and deterministic, so task i gives exactly what a single task with the same seed
//! gives, for any thread count.

use crate::error::{PmetError, Result};
use crate::scenario::Scenario;
use crate::task::{Action, PushTask, ResetOptions, TaskInfo, TaskSettings};
use rayon::prelude::*;

/// What one task's reset returns.
pub type ResetOut = (Vec<f64>, TaskInfo);
/// What one task's step returns: observation, reward, terminated, info.
pub type StepOut = (Vec<f64>, f64, bool, TaskInfo);

/// A batch of tasks on one scenario.
pub struct BatchTask {
    tasks: Vec<PushTask>,
    pool: rayon::ThreadPool,
}

impl BatchTask {
    /// `n` tasks stepped on `threads` worker threads.
    pub fn new(
        scenario: Scenario,
        settings: TaskSettings,
        n: usize,
        threads: usize,
    ) -> Result<BatchTask> {
        if n == 0 {
            return Err(PmetError::arg("num_envs", n, "must be at least 1"));
        }
        if !(1..=256).contains(&threads) {
            return Err(PmetError::arg(
                "num_threads",
                threads,
                "must be within 1..=256",
            ));
        }
        let first = PushTask::new(scenario, settings)?;
        let tasks = vec![first; n];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PmetError::Diverged(format!("thread pool: {e}")))?;
        Ok(BatchTask { tasks, pool })
    }

    /// Number of tasks.
    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    /// True if empty (never: construction needs one task).
    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }

    /// Task `i`.
    pub fn task(&self, i: usize) -> &PushTask {
        &self.tasks[i]
    }

    fn check(&self, which: &[usize], n_inputs: usize) -> Result<()> {
        if which.len() != n_inputs {
            return Err(PmetError::arg(
                "indices",
                which.len(),
                format!("must match the {n_inputs} inputs"),
            ));
        }
        let mut seen = vec![false; self.tasks.len()];
        for &i in which {
            if i >= self.tasks.len() || seen[i] {
                return Err(PmetError::arg(
                    "indices",
                    i,
                    format!("must be distinct and below {}", self.tasks.len()),
                ));
            }
            seen[i] = true;
        }
        Ok(())
    }

    /// Reset the tasks `which` (distinct indices) with their seeds and options, in parallel.
    pub fn reset(
        &mut self,
        which: &[usize],
        seeds: &[Option<u64>],
        opts: &[ResetOptions],
    ) -> Result<Vec<ResetOut>> {
        self.check(which, seeds.len())?;
        self.check(which, opts.len())?;
        let BatchTask { tasks, pool } = self;
        let mut sel = selected(tasks, which);
        pool.install(|| {
            sel.par_iter_mut()
                .enumerate()
                .map(|(k, t)| t.reset(seeds[k], &opts[k]))
                .collect()
        })
    }

    /// Step the tasks `which` with `actions`, in parallel. Every action is checked first, so a
    /// bad one fails the call before any task moves.
    pub fn step(&mut self, which: &[usize], actions: &[Action]) -> Result<Vec<StepOut>> {
        self.check(which, actions.len())?;
        for (k, &i) in which.iter().enumerate() {
            self.tasks[i].check_step(&actions[k]).map_err(|e| match e {
                PmetError::InvalidArgument {
                    field,
                    value,
                    reason,
                } => PmetError::InvalidArgument {
                    field: format!("{field}[{i}]"),
                    value,
                    reason,
                },
                e => e,
            })?;
        }
        let BatchTask { tasks, pool } = self;
        let mut sel = selected(tasks, which);
        pool.install(|| {
            sel.par_iter_mut()
                .enumerate()
                .map(|(k, t)| t.step(&actions[k]))
                .collect()
        })
    }
}

/// Mutable references to the tasks `which` (distinct, checked), in that order.
fn selected<'a>(tasks: &'a mut [PushTask], which: &[usize]) -> Vec<&'a mut PushTask> {
    let mut slots: Vec<Option<&'a mut PushTask>> = tasks.iter_mut().map(Some).collect();
    which
        .iter()
        .map(|&i| slots[i].take().expect("distinct indices"))
        .collect()
}
