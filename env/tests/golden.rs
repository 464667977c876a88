//! Golden fingerprints: the observations, and apart from them the rewards, of `bench_step`'s 200
//! fixed actions on `peanut`, seed 0, each folded into an FNV-style hash. A change that alters
//! any bit of them changes results and must say so in CHANGELOG.md (and update the value here);
//! two hashes say which changed, the simulation or the reward (reward version 2 changed only
//! the second).

use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::Scenario;

#[test]
fn bench_step_fingerprint_is_the_golden_one() {
    let sc = Scenario::load("peanut").unwrap();
    let mut task = PushTask::new(sc, TaskSettings::default()).unwrap();
    task.reset(Some(0), &ResetOptions::default()).unwrap();
    let fold = |fp: u64, v: f64| (fp ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
    let (mut obs_fp, mut reward_fp) = (0xcbf2_9ce4_8422_2325u64, 0xcbf2_9ce4_8422_2325u64);
    for k in 1..=200u64 {
        let a = [
            ((k * 37) % 100) as f64 / 50.0 - 1.0,
            ((k * 53) % 100) as f64 / 100.0 - 0.9,
        ];
        let (obs, r, terminated, truncated, _) = task.step(&Action::Continuous(a)).unwrap();
        obs_fp = obs.iter().fold(obs_fp, |fp, v| fold(fp, *v));
        reward_fp = fold(reward_fp, r);
        if terminated || truncated {
            task.reset(None, &ResetOptions::default()).unwrap();
        }
    }
    assert_eq!(
        (format!("{obs_fp:016x}"), format!("{reward_fp:016x}")),
        (
            "3e93f5f4add786d3".to_string(),
            "48d27190f725c8c5".to_string()
        )
    );
}
