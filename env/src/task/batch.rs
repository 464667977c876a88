//! Many [`PushTask`]s stepped in parallel on a fixed thread pool (rayon). Each task is
//! independent and deterministic, so task i gives exactly what a single task with the same seed
//! gives, for any thread count.

use crate::error::{PmetError, Result};
use crate::profile::Timings;
use crate::suite::TableSource;
use crate::task::{Action, PushTask, ResetOptions, TaskInfo, TaskSettings};

/// What one task of a batch does in a [`BatchTask::run_into`] pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Job {
    /// Step with this action.
    Step(Action),
    /// Reset with this seed (None: the next iteration) and these options.
    Reset(Option<u64>, ResetOptions),
}

/// A batch of tasks on one scenario or one suite split (each task then draws its own tables).
pub struct BatchTask {
    tasks: Vec<PushTask>,
    pool: rayon::ThreadPool,
}

impl BatchTask {
    /// `n` tasks stepped on `threads` worker threads.
    pub fn new(
        source: impl Into<TableSource>,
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
        let first = PushTask::from_source(source.into(), settings)?;
        let tasks = vec![first; n];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PmetError::Internal(format!("thread pool: {e}")))?;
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

    /// Reset the tasks `which` (distinct indices) with their seeds and options, in parallel,
    /// writing observation row `i` of `obs` (row-major, `len() × obs_len`, float32) for task i.
    pub fn reset_into(
        &mut self,
        which: &[usize],
        seeds: &[Option<u64>],
        opts: &[ResetOptions],
        obs: &mut [f32],
    ) -> Result<Vec<TaskInfo>> {
        self.check(which, seeds.len())?;
        self.check(which, opts.len())?;
        let jobs: Vec<Job> = seeds
            .iter()
            .zip(opts)
            .map(|(s, o)| Job::Reset(*s, *o))
            .collect();
        let n = self.tasks.len();
        let flags = (&mut vec![false; n][..], &mut vec![false; n][..]);
        self.run_into(which, &jobs, obs, &mut vec![0.0; n], flags)
    }

    /// Step the tasks `which` with `actions`, in parallel, writing each task's observation,
    /// reward and terminated and truncated flags into its row of the caller's buffers (`obs`:
    /// row-major `len() × obs_len` float32; `reward`, `done.0` terminated, `done.1`
    /// truncated: `len()`). Every action is checked first, so a bad one fails the call before
    /// any task moves.
    pub fn step_into(
        &mut self,
        which: &[usize],
        actions: &[Action],
        obs: &mut [f32],
        reward: &mut [f64],
        done: (&mut [bool], &mut [bool]),
    ) -> Result<Vec<TaskInfo>> {
        let jobs: Vec<Job> = actions.iter().map(|a| Job::Step(*a)).collect();
        self.run_into(which, &jobs, obs, reward, done)
    }

    /// Run one job per task of `which` (distinct indices) in one parallel pass: steps and
    /// resets together, so that a task's long reset (a new trial's acquisition) overlaps the
    /// others' steps instead of following them. Writes as [`step_into`](Self::step_into); a
    /// reset writes its observation, reward 0 and both flags false. Every step's action is
    /// checked first, so a bad one fails the call before any task moves.
    pub fn run_into(
        &mut self,
        which: &[usize],
        jobs: &[Job],
        obs: &mut [f32],
        reward: &mut [f64],
        done: (&mut [bool], &mut [bool]),
    ) -> Result<Vec<TaskInfo>> {
        let (terminated, truncated) = done;
        self.check(which, jobs.len())?;
        let d = self.tasks[0].obs_len();
        self.check_len("obs", obs.len(), d)?;
        self.check_len("reward", reward.len(), 1)?;
        self.check_len("terminated", terminated.len(), 1)?;
        self.check_len("truncated", truncated.len(), 1)?;
        // the commanded push lengths, to start the longest pushes first (below); a reset
        // counts as longer than any push
        let mut length = vec![f64::INFINITY; jobs.len()];
        for (k, &i) in which.iter().enumerate() {
            let Job::Step(a) = &jobs[k] else { continue };
            length[k] = self.tasks[i]
                .check_step(a)
                .map(|p| p.length)
                .map_err(|e| match e {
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
        type Slot<'a> = (&'a mut [f32], (&'a mut f64, (&'a mut bool, &'a mut bool)));
        let outs: Vec<Slot> = rows(obs, d)
            .into_iter()
            .zip(
                reward
                    .iter_mut()
                    .zip(terminated.iter_mut().zip(truncated.iter_mut())),
            )
            .collect();
        let sel: Vec<std::sync::Mutex<_>> = selected(tasks, outs, which)
            .into_iter()
            .map(std::sync::Mutex::new)
            .collect();
        // Every job runs (a failure does not leave a timing-dependent subset of the tasks
        // moved); then the first error, if any, is returned. A batch step waits for its last
        // job, and a task's work ranges from nothing to a whole acquisition, so the long jobs
        // go first: the pool's threads take the jobs one at a time from a shared counter,
        // resets (which may acquire) first, then pushes by commanded length, longest first.
        // The order decides only which thread runs a job, never what the job computes.
        let mut order: Vec<usize> = (0..jobs.len()).collect();
        order.sort_by(|&a, &b| length[b].total_cmp(&length[a]));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let done: Vec<Vec<(usize, Result<TaskInfo>)>> = pool.broadcast(|_| {
            let mut mine = Vec::new();
            loop {
                let j = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&k) = order.get(j) else { break };
                // each slot is taken by one thread only: the lock is never contended
                let mut slot = sel[k].lock().unwrap_or_else(|e| e.into_inner());
                let (t, (row, (r, (term, trunc)))) = &mut *slot;
                let out = match &jobs[k] {
                    Job::Step(a) => t.step(a),
                    Job::Reset(seed, opts) => t
                        .reset(*seed, opts)
                        .map(|(o, info)| (o, 0.0, false, false, info)),
                };
                mine.push((
                    k,
                    out.map(|(o, rew, te, tr, info)| {
                        write_row(row, &o);
                        **r = rew;
                        **term = te;
                        **trunc = tr;
                        info
                    }),
                ));
            }
            mine
        });
        let mut results: Vec<Option<Result<TaskInfo>>> = (0..jobs.len()).map(|_| None).collect();
        for (k, r) in done.into_iter().flatten() {
            results[k] = Some(r);
        }
        results
            .into_iter()
            .map(|r| r.expect("every job ran"))
            .collect()
    }

    /// Check that buffer `name` of `n` elements holds `per_task` values per task.
    fn check_len(&self, name: &str, n: usize, per_task: usize) -> Result<()> {
        if n != per_task * self.tasks.len() {
            return Err(PmetError::arg(
                name,
                n,
                format!(
                    "the output buffer must hold {per_task} value(s) for each of the {} envs",
                    self.tasks.len()
                ),
            ));
        }
        Ok(())
    }

    /// Where the wall time of every task went, summed.
    pub fn timings(&self) -> Timings {
        let mut t = Timings::default();
        for task in &self.tasks {
            t.add(&task.timings());
        }
        t
    }

    /// Zero every task's timing counters.
    pub fn clear_timings(&mut self) {
        self.tasks.iter_mut().for_each(PushTask::clear_timings);
    }
}

fn rows(obs: &mut [f32], d: usize) -> Vec<&mut [f32]> {
    obs.chunks_mut(d).collect()
}

fn write_row(row: &mut [f32], o: &[f64]) {
    for (dst, v) in row.iter_mut().zip(o) {
        *dst = *v as f32;
    }
}

/// The tasks `which` (distinct, checked) paired with their output slots, in that order.
fn selected<'a, O>(
    tasks: &'a mut [PushTask],
    outs: Vec<O>,
    which: &[usize],
) -> Vec<(&'a mut PushTask, O)> {
    let mut slots: Vec<Option<(&'a mut PushTask, O)>> =
        tasks.iter_mut().zip(outs).map(Some).collect();
    which
        .iter()
        .map(|&i| slots[i].take().expect("distinct indices"))
        .collect()
}
