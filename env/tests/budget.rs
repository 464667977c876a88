//! The push budget and the failure penalty: one budget truncates, and losing the object never
//! returns more than pushing on to the budget (reward version 2: success +1, failure −1, else 0,
//! plus the dense mode's potential-based shaping).

use pmet_env::task::{Action, PushTask, ResetOptions, RewardMode, TaskSettings, GROUND_TRUTH_KEYS};
use pmet_env::Scenario;

/// A deterministic stream of actions in [-1, 1]² (xorshift).
fn actions(seed: u64) -> impl FnMut() -> Action {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    move || {
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        Action::Continuous([u(), u()])
    }
}

/// One iteration of random pushes: (return, pushes, failed, truncated, the last push's reward).
fn iteration(task: &mut PushTask, act: &mut impl FnMut() -> Action) -> (f64, u32, bool, bool, f64) {
    let (mut ret, mut n) = (0.0, 0);
    loop {
        let (_, r, terminated, truncated, info) = task.step(&act()).unwrap();
        ret += r;
        n += 1;
        if terminated || truncated {
            return (ret, n, info.failure.is_some(), truncated, r);
        }
    }
}

#[test]
fn a_failure_returns_less_than_a_truncation() {
    let budget = 20;
    for mode in [RewardMode::Sparse, RewardMode::Dense] {
        let settings = TaskSettings {
            reward_mode: mode,
            max_pushes: budget,
            ..TaskSettings::default()
        };
        let mut task = PushTask::new(Scenario::load("peanut").unwrap(), settings).unwrap();
        let (mut failures, mut truncations) = (0, 0);
        for seed in 0..40u64 {
            task.reset(Some(seed), &ResetOptions::default()).unwrap();
            let mut act = actions(seed);
            let (ret, n, failed, truncated, last) = iteration(&mut task, &mut act);
            assert!(n <= budget, "{n} pushes of a budget of {budget}");
            if truncated {
                assert_eq!(n, budget);
                truncations += 1;
                if mode == RewardMode::Sparse {
                    assert_eq!(ret, 0.0, "a push that neither succeeds nor fails earns 0");
                }
            }
            if failed {
                failures += 1;
                match mode {
                    // nothing for the pushes, −1 for the failure: below the 0 of a truncation
                    RewardMode::Sparse => assert_eq!(ret, -1.0),
                    // with γₛ = 1 the failing push's shaping is Φ(s) − Φ(s) = 0 (the estimate
                    // stands): failing costs exactly 1 below a push that changes nothing
                    RewardMode::Dense => assert_eq!(last, -1.0),
                }
            }
            if failures > 0 && truncations > 0 {
                break;
            }
        }
        assert!(
            failures > 0 && truncations > 0,
            "{mode:?}: {failures} failures, {truncations} truncations"
        );
    }
}

#[test]
fn the_penalty_can_be_switched_off_and_the_budget_is_checked() {
    use pmet_env::task::reward::{reward_terms, PushOutcome, FAILURE_REWARD};
    let failed = PushOutcome {
        success: false,
        failure: true,
        before: 0.02,
        after: 0.02,
    };
    let priced = |on: bool| -> f64 {
        reward_terms(RewardMode::Sparse, 1.0, on, &failed)
            .iter()
            .filter(|(k, _)| k == "failure")
            .map(|(_, v)| v)
            .sum()
    };
    assert_eq!(priced(false), 0.0);
    assert_eq!(priced(true), FAILURE_REWARD);
    let sc = Scenario::load("peanut").unwrap();
    let zero = TaskSettings {
        max_pushes: 0,
        ..TaskSettings::default()
    };
    let e = PushTask::new(sc, zero)
        .err()
        .expect("a zero budget is refused");
    assert!(e.to_string().contains("max_pushes"), "{e}");
}

#[test]
fn the_ground_truth_keys_are_info_fields() {
    let mut task =
        PushTask::new(Scenario::load("peanut").unwrap(), TaskSettings::default()).unwrap();
    let (_, info) = task.reset(Some(0), &ResetOptions::default()).unwrap();
    let v = serde_json::to_value(&info).unwrap();
    for k in GROUND_TRUTH_KEYS {
        assert!(v.get(k).is_some(), "{k} is not a TaskInfo field");
    }
}
