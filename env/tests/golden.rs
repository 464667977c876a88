//! Golden fingerprint: the observations and rewards of `bench_step`'s 200 fixed actions on
//! `peanut`, seed 0, folded into one FNV-style hash. A change that alters any bit of them
//! changes results and must say so in CHANGELOG.md (and update the value here).

use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::Scenario;

#[test]
fn bench_step_fingerprint_is_the_golden_one() {
    let sc = Scenario::load("peanut").unwrap();
    let mut task = PushTask::new(sc, TaskSettings::default()).unwrap();
    task.reset(Some(0), &ResetOptions::default()).unwrap();
    let mut fp = 0xcbf2_9ce4_8422_2325u64;
    for k in 1..=200u64 {
        let a = [
            ((k * 37) % 100) as f64 / 50.0 - 1.0,
            ((k * 53) % 100) as f64 / 100.0 - 0.9,
        ];
        let (obs, r, terminated, truncated, _) = task.step(&Action::Continuous(a)).unwrap();
        for v in obs.iter().chain([r].iter()) {
            fp = (fp ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
        if terminated || truncated {
            task.reset(None, &ResetOptions::default()).unwrap();
        }
    }
    assert_eq!(format!("{fp:016x}"), "8d1b183b67b4363f");
}
