//! Cost of one PMETPush-v0 step split into the push and the localization:
//! `cargo run --release -p pmet-env --example bench_step`.
use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::Scenario;
use std::time::Instant;

fn main() {
    let mut task =
        PushTask::new(Scenario::load("peanut").unwrap(), TaskSettings::default()).unwrap();
    task.reset(Some(0), &ResetOptions::default()).unwrap();
    let (mut n, t0) = (0, Instant::now());
    let mut k = 0u64;
    while n < 200 {
        k += 1;
        let a = [
            ((k * 37) % 100) as f64 / 50.0 - 1.0,
            ((k * 53) % 100) as f64 / 100.0 - 0.9,
        ];
        let (_, _, done, _) = task.step(&Action::Continuous(a)).unwrap();
        n += 1;
        if done {
            task.reset(None, &ResetOptions::default()).unwrap();
        }
    }
    let el = t0.elapsed().as_secs_f64();
    println!(
        "{n} steps: {:.2} ms per step incl. resets ({:.0} steps/s)",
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
