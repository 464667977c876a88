//! Cost of one PMETPush-v0 step split into the push and the localization:
//! `cargo run --release -p pmet-env --example bench_step`. `DT=0.001` and `ITERS=2` override
//! the control tick and rapier's solver iterations; the printed fingerprint of every
//! observation and reward tells whether a change kept the results bit for bit.
use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::Scenario;
use std::time::Instant;

fn main() {
    let mut sc = Scenario::load("peanut").unwrap();
    if let Ok(v) = std::env::var("DT") {
        sc.physics.control_dt = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("ITERS") {
        sc.physics.solver_iterations = v.parse().unwrap();
    }
    let mut task = PushTask::new(sc, TaskSettings::default()).unwrap();
    task.reset(Some(0), &ResetOptions::default()).unwrap();
    let (mut n, t0) = (0, Instant::now());
    let mut k = 0u64;
    // FNV-style fingerprint of every observation and reward: equal runs print equal values
    let mut fp = 0xcbf2_9ce4_8422_2325u64;
    while n < 200 {
        k += 1;
        let a = [
            ((k * 37) % 100) as f64 / 50.0 - 1.0,
            ((k * 53) % 100) as f64 / 100.0 - 0.9,
        ];
        let (obs, r, terminated, truncated, _) = task.step(&Action::Continuous(a)).unwrap();
        let done = terminated || truncated;
        for v in obs.iter().chain([r].iter()) {
            fp = (fp ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
        n += 1;
        if done {
            task.reset(None, &ResetOptions::default()).unwrap();
        }
    }
    let el = t0.elapsed().as_secs_f64();
    println!(
        "{n} steps: {:.2} ms per step incl. resets ({:.0} steps/s), fingerprint {fp:016x}",
        el / n as f64 * 1e3,
        n as f64 / el
    );
    let t = task.timings();
    let ms = |v: f64| v / n as f64 * 1e3;
    println!(
        "per step, ms: rapier {:.2}, friction and ticks {:.2}, push other {:.2}, sensing {:.2}, \
         fits {:.2}, task {:.2} (this trial's sims and the earlier ones)",
        ms(t.rapier),
        ms(t.friction_and_tick),
        ms(t.push_other),
        ms(t.sensing),
        ms(t.fit),
        ms(t.task)
    );
}
