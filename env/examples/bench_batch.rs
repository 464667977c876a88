//! How well a [`BatchTask`] spreads its work over two threads, without Python:
//! `cargo run --release -p pmet-env --example bench_batch [-- STEPS]`.
//!
//! Random actions on `peanut`, envs seeded 0..N, next-step autoreset after a goal or 50 steps
//! (as `PMETPushVectorEnv`). For each N it prints:
//! - the measured throughput of the batch on 1 and 2 threads (the same jobs on both, run in
//!   alternating chunks);
//! - from each job's wall time on one thread, the two-thread *scheduling bound*: the work over
//!   twice the sum, over batch steps, of max(half the step's work, its longest job). No
//!   schedule can beat it; its ratio is what the batch barrier leaves of a perfect 2×.
//!
//! Then the machine's own two-thread scaling on the same work: two threads, each stepping its
//! own copy of the same env with the same actions, no barrier.
use pmet_env::task::batch::{BatchTask, Job};
use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::Scenario;
use std::time::Instant;

const EPISODE: usize = 50;

/// The jobs of `rounds` batch steps of `n` envs: random actions (a fixed xorshift stream per
/// env), an env that terminated or used its 50 steps resets at its next step.
fn jobs(sc: &Scenario, n: usize, rounds: usize) -> Vec<Vec<Job>> {
    let mut tasks: Vec<PushTask> = (0..n)
        .map(|i| {
            let mut t = PushTask::new(sc.clone(), TaskSettings::default()).unwrap();
            t.reset(Some(i as u64), &ResetOptions::default()).unwrap();
            t
        })
        .collect();
    let mut rng: Vec<u64> = (0..n)
        .map(|i| 0x9e37_79b9_7f4a_7c15 ^ (i as u64 + 1))
        .collect();
    let mut steps = vec![0usize; n];
    let mut reset = vec![false; n];
    let mut out = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let mut row = Vec::with_capacity(n);
        for i in 0..n {
            let job = if reset[i] {
                reset[i] = false;
                steps[i] = 0;
                tasks[i].reset(None, &ResetOptions::default()).unwrap();
                Job::Reset(None, ResetOptions::default())
            } else {
                let a = Action::Continuous([uniform(&mut rng[i]), uniform(&mut rng[i])]);
                let (_, _, term, trunc, _) = tasks[i].step(&a).unwrap();
                let done = term || trunc;
                steps[i] += 1;
                reset[i] = done || steps[i] >= EPISODE;
                Job::Step(a)
            };
            row.push(job);
        }
        out.push(row);
    }
    out
}

fn uniform(s: &mut u64) -> f64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    (*s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// A batch of `n` envs reset with seeds 0..n, and the output buffers of its steps.
struct Bench {
    b: BatchTask,
    obs: Vec<f32>,
    rew: Vec<f64>,
    term: Vec<bool>,
    trunc: Vec<bool>,
}

impl Bench {
    fn new(sc: &Scenario, n: usize, threads: usize) -> Bench {
        let sc = pmet_env::ValidScenario::new(sc.clone()).unwrap();
        let mut b = BatchTask::new(sc, TaskSettings::default(), n, threads).unwrap();
        let all: Vec<usize> = (0..n).collect();
        let seeds: Vec<Option<u64>> = (0..n as u64).map(Some).collect();
        let mut obs = vec![0.0; n * b.task(0).obs_len()];
        b.reset_into(&all, &seeds, &vec![ResetOptions::default(); n], &mut obs)
            .unwrap();
        Bench {
            b,
            obs,
            rew: vec![0.0; n],
            term: vec![false; n],
            trunc: vec![false; n],
        }
    }

    /// Run `jobs` on the envs `envs`, s of wall time.
    fn run(&mut self, envs: &[usize], jobs: &[Job]) -> f64 {
        let t = Instant::now();
        self.b
            .run_into(
                envs,
                jobs,
                &mut self.obs,
                &mut self.rew,
                (&mut self.term, &mut self.trunc),
            )
            .unwrap();
        t.elapsed().as_secs_f64()
    }

    /// Run every row of `rows` on all the envs, s of wall time.
    fn run_rows(&mut self, rows: &[Vec<Job>]) -> f64 {
        let all: Vec<usize> = (0..rows[0].len()).collect();
        rows.iter().map(|row| self.run(&all, row)).sum()
    }
}

/// Each job's wall time, the jobs run one at a time on this thread on a fresh batch.
fn job_costs(sc: &Scenario, jobs: &[Vec<Job>]) -> Vec<Vec<f64>> {
    let mut b = Bench::new(sc, jobs[0].len(), 1);
    jobs.iter()
        .map(|row| {
            row.iter()
                .enumerate()
                .map(|(i, j)| b.run(&[i], std::slice::from_ref(j)))
                .collect()
        })
        .collect()
}

/// Wall time of the job list on a fresh batch of 1 thread and on one of 2, the two run in
/// alternating chunks of a tenth of the rows, in reversing order (1 2, 2 1, ...), so that the
/// shared machine's load changes fall on both alike.
fn one_and_two_threads(sc: &Scenario, jobs: &[Vec<Job>]) -> (f64, f64) {
    let n = jobs[0].len();
    let mut sides = [Bench::new(sc, n, 1), Bench::new(sc, n, 2)];
    let mut walls = [0.0; 2];
    for (c, chunk) in jobs.chunks(jobs.len().div_ceil(10)).enumerate() {
        for k in if c % 2 == 0 { [0, 1] } else { [1, 0] } {
            walls[k] += sides[k].run_rows(chunk);
        }
    }
    (walls[0], walls[1])
}

/// Two threads each stepping its own env through the same jobs (env 0's), against one thread
/// stepping two such envs in turn; the two sides alternate, five rounds each, the envs'
/// set-up (their first reset) untimed.
fn machine_scaling(sc: &Scenario, jobs: &[Vec<Job>]) -> f64 {
    let col: Vec<Vec<Job>> = jobs.iter().map(|r| vec![r[0]]).collect();
    let (mut one, mut two) = (0.0, 0.0);
    for _ in 0..5 {
        let mut envs = [Bench::new(sc, 1, 1), Bench::new(sc, 1, 1)];
        one += envs.iter_mut().map(|b| b.run_rows(&col)).sum::<f64>();
        let mut envs = [Bench::new(sc, 1, 1), Bench::new(sc, 1, 1)];
        let t0 = Instant::now();
        std::thread::scope(|s| {
            for b in envs.iter_mut() {
                s.spawn(|| b.run_rows(&col));
            }
        });
        two += t0.elapsed().as_secs_f64();
    }
    one / two
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("STEPS: a number"))
        .unwrap_or(1000);
    let sc = Scenario::load("peanut").unwrap();
    println!("batch of PushTasks on 'peanut', random actions, ~{steps} env steps per N");
    let mut machine = 0.0;
    for n in [2usize, 4, 8, 16, 32] {
        let rounds = (steps / n).max(20);
        let js = jobs(&sc, n, rounds);
        let costs = job_costs(&sc, &js);
        let work: f64 = costs.iter().flatten().sum();
        let bound: f64 = costs
            .iter()
            .map(|c| {
                let sum: f64 = c.iter().sum();
                let max = c.iter().cloned().fold(0.0, f64::max);
                (sum / 2.0).max(max)
            })
            .sum();
        let (w1, w2) = one_and_two_threads(&sc, &js);
        let per_s = |w: f64| (rounds * n) as f64 / w;
        println!(
            "{n:3} envs: {:7.1} env steps/s on 1 thread, {:7.1} on 2 ({:.2}x); \
             scheduling bound {:.2}x",
            per_s(w1),
            per_s(w2),
            w1 / w2,
            work / bound
        );
        if n == 2 {
            machine = machine_scaling(&sc, &js);
        }
    }
    println!("the machine's own 2-thread scaling (own env per thread, no barrier): {machine:.2}x");
}
