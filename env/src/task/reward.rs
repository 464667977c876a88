//! The task's reward, version [`REWARD_VERSION`]: success-based, so that losing the object never
//! pays a learner of any discount, with optional potential-based shaping.
//!
//! **Why success-based.** A bootstrapping learner of discount γ values an iteration that never
//! arrives at the sum of its rewards over an endless horizon (a truncation is bootstrapped). With
//! a cost per push that is −1/(1 − γ), up to −1000 pushes' worth at γ = 0.999, and a failure must
//! cost more than that or throwing the object away pays (version 1 priced it at the rest of the
//! budget, −(B − n + 1), which PPO at γ = 0.98 learned to exploit). Here a push costs nothing:
//!
//! - a push that ends the iteration in success earns [`SUCCESS_REWARD`] (+1);
//! - a push that ends it in failure earns [`FAILURE_REWARD`] (−1; 0 with `failure_penalty` off);
//! - every other push earns 0.
//!
//! Every return is then γⁿ⁻¹ (success at push n), 0 (never arriving, however long) or −γⁿ⁻¹
//! (failure at push n): losing the object is below never arriving, for every γ < 1, with no
//! discount to know. The discount alone prices the pushes, as the score (pushes to goal) does.
//!
//! **Dense shaping** (`reward_mode = "dense"`) adds F = γₛ Φ(s′) − Φ(s) to each push, with the
//! potential Φ(s) = −ln(1 + d/d₀) of the estimated RMS control-point error d (m, the
//! observation's item 11; d₀ = [`SHAPING_SCALE`], 1 mm) and γₛ the task's `shaping_gamma`. It is
//! potential-based (Ng et al. 1999): for a learner of discount γₛ it leaves the optimal policy as
//! it is. Φ is taken 0 after a success (a terminal state); after a failure the estimate stands,
//! so the failing push's F is (γₛ − 1)Φ(s) ≥ 0, what a push that changes nothing earns: failing
//! costs exactly 1 below standing still, whatever the learner's γ.
//!
//! The default γₛ is 1 ([`DEFAULT_SHAPING_GAMMA`]): F = Φ(s′) − Φ(s), the progress itself, 0 for
//! a push that changes nothing. For an undiscounted learner that is the exact potential-based
//! form (the score, pushes to goal, is undiscounted); for a discounted one it also rewards
//! progress made sooner, which is what the score rewards. With γₛ equal to a bootstrapping
//! learner's γ, the shaping pays for *being* close to the goal, not for getting closer, and a
//! perfect critic cancels it from the advantages; PPO at γ = 0.98 so shaped reached 10 mm in 0 %
//! of its evaluation iterations after 300 000 pushes, against 41–43 % with γₛ = 1
//! (docs/learners.md). The logarithm rewards progress at every distance: any push that
//! decreases d earns F > 0, halving the error earns about ln 2 ≈ 0.69 far from the goal and
//! ln(3/2) ≈ 0.41 from 2 mm to 1 mm.

use super::RewardMode;

/// Version of the reward: results files and trained models record it, and a model trained
/// under another version is refused. 1 was −1 per push and a failure priced at the rest of
/// the budget (CHANGELOG.md); 2 is this module's.
pub const REWARD_VERSION: u32 = 2;

/// The reward of the push that ends an iteration in success.
pub const SUCCESS_REWARD: f64 = 1.0;

/// The reward of the push that ends an iteration in failure (with `failure_penalty` on).
pub const FAILURE_REWARD: f64 = -1.0;

/// d₀ of the shaping potential, m (1 mm, the paper's tolerance): below it the potential is
/// close to linear in the error, above it logarithmic.
pub const SHAPING_SCALE: f64 = 0.001;

/// Default discount γₛ of the dense shaping (`TaskSettings::shaping_gamma`): 1, the progress
/// Φ(s′) − Φ(s) itself (see the module's doc for why, and the measurement). A learner passes
/// its own γ for the shaping that keeps its optimal policy exactly.
pub const DEFAULT_SHAPING_GAMMA: f64 = 1.0;

/// The shaping potential Φ of an estimated RMS control-point error `d` (m): −ln(1 + d/d₀).
pub fn potential(d: f64) -> f64 {
    -(d.max(0.0) / SHAPING_SCALE).ln_1p()
}

/// How a push ended, as the reward sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushOutcome {
    /// The push ended the iteration in success (ground truth).
    pub success: bool,
    /// The push ended the iteration in a failure that is priced (not at the goal all the same).
    pub failure: bool,
    /// The estimated RMS control-point error before the push, m.
    pub before: f64,
    /// The estimated RMS control-point error after it, m.
    pub after: f64,
}

/// The reward terms of one push: `success`, `failure` (with `priced_failure`) and, dense,
/// `progress`; the push's reward is their sum (0 for a push with none).
pub fn reward_terms(
    mode: RewardMode,
    shaping_gamma: f64,
    priced_failure: bool,
    o: &PushOutcome,
) -> Vec<(String, f64)> {
    let mut terms = vec![];
    if o.success {
        terms.push(("success".to_string(), SUCCESS_REWARD));
    }
    if mode == RewardMode::Dense {
        let next = if o.success { 0.0 } else { potential(o.after) };
        terms.push((
            "progress".to_string(),
            shaping_gamma * next - potential(o.before),
        ));
    }
    if o.failure && priced_failure && !o.success {
        terms.push(("failure".to_string(), FAILURE_REWARD));
    }
    terms
}

/// The goal-conditioned reward of a pair of goals whose largest control-point distance is `d`
/// (m) under the success `tolerance` (m): [`SUCCESS_REWARD`] within it, else 0. A relabelled
/// transition's failure term is added by the caller from the info (`failure_penalty`).
pub fn goal_reward(d: f64, tolerance: f64) -> f64 {
    if d <= tolerance {
        SUCCESS_REWARD
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(success: bool, failure: bool, before: f64, after: f64) -> PushOutcome {
        PushOutcome {
            success,
            failure,
            before,
            after,
        }
    }

    fn total(mode: RewardMode, g: f64, o: &PushOutcome) -> f64 {
        reward_terms(mode, g, true, o).iter().map(|t| t.1).sum()
    }

    /// For every reward mode, shaping discount and learner discount up to 0.999, failing from a
    /// state is worth less than never arriving from it (the estimate standing, bootstrapped
    /// forever), and less than pushing on to a truncation.
    #[test]
    fn failing_is_worth_less_than_never_arriving_for_any_discount() {
        for mode in [RewardMode::Sparse, RewardMode::Dense] {
            for gs in [0.9, 0.99, 0.999, 1.0] {
                for g in [0.9, 0.95, 0.98, 0.99, 0.999] {
                    for d in [0.0, 0.0005, 0.001, 0.01, 0.1, 0.5] {
                        let fail = total(mode, gs, &outcome(false, true, d, d));
                        let stay = total(mode, gs, &outcome(false, false, d, d));
                        let never = stay / (1.0 - g);
                        assert!(
                            fail < never,
                            "{mode:?} gs {gs} g {g} d {d}: {fail} vs {never}"
                        );
                        for left in [1, 10, 49] {
                            let truncated = stay * (1.0 - g.powi(left)) / (1.0 - g);
                            assert!(fail < truncated, "{mode:?} gs {gs} g {g} d {d} left {left}");
                        }
                    }
                }
            }
        }
    }

    /// The shaping telescopes: with the learner's discount equal to γₛ, the discounted sum of
    /// the progress terms along any path is γₛᵀΦ(s_T) − Φ(s_0), whatever the path.
    #[test]
    fn shaping_telescopes_for_its_own_discount() {
        let g = 0.97;
        let path = [0.04, 0.05, 0.02, 0.008, 0.003, 0.0012, 0.0009];
        let mut sum = 0.0;
        for (t, w) in path.windows(2).enumerate() {
            let r = total(RewardMode::Dense, g, &outcome(false, false, w[0], w[1]));
            sum += g.powi(t as i32) * r;
        }
        let want =
            g.powi(path.len() as i32 - 1) * potential(path[path.len() - 1]) - potential(path[0]);
        assert!((sum - want).abs() < 1e-12, "{sum} vs {want}");
    }

    /// Any push that decreases the estimated error is rewarded, at every distance down to below
    /// 1 mm (and, under a discounted shaping, any that does not increase it), one that changes
    /// nothing earns nothing under the default, and a success ends with +1 and the potential's
    /// release.
    #[test]
    fn progress_pays_at_every_distance() {
        for d in [0.1, 0.01, 0.002, 0.001, 0.0005] {
            for f in [0.9, 0.5, 0.1] {
                for g in [DEFAULT_SHAPING_GAMMA, 0.99] {
                    let r = total(RewardMode::Dense, g, &outcome(false, false, d, d * f));
                    assert!(r > 0.0, "d {d} f {f} g {g}: {r}");
                }
            }
            let stay = total(
                RewardMode::Dense,
                DEFAULT_SHAPING_GAMMA,
                &outcome(false, false, d, d),
            );
            assert_eq!(stay, 0.0);
            assert!(total(RewardMode::Dense, 0.99, &outcome(false, false, d, d)) > 0.0);
        }
        let s = total(
            RewardMode::Dense,
            0.99,
            &outcome(true, false, 0.002, 0.0008),
        );
        assert!((s - (1.0 + (2.0f64).ln_1p())).abs() < 1e-12);
        assert_eq!(
            total(
                RewardMode::Sparse,
                0.99,
                &outcome(false, false, 0.01, 0.005)
            ),
            0.0
        );
        assert_eq!(goal_reward(0.0009, 0.001), 1.0);
        assert_eq!(goal_reward(0.0011, 0.001), 0.0);
    }
}
