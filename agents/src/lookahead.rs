//! The lookahead planner: a beam search over sequences of pushes through the map's own
//! predictions, the "multi-step look ahead" the paper names as its first improvement
//! (section VII). It scores a sequence on the predicted control-point errors along it (or only
//! after it, [`LookaheadScore`]) and executes only the first push; the agent replans after
//! every push, from the new estimate.

use crate::{arg, ManipulationMap, Objective, PlannedPush};
use pmet_env::geometry::Pose;
use pmet_env::PmetError;
use serde::{Deserialize, Serialize};

/// Settings of the lookahead planner ([`ManipulationMap::plan_lookahead`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LookaheadConfig {
    /// Pushes searched ahead, at least 1 (1 is the greedy planner). Default 3, with
    /// [`beam`](Self::beam) 16: the configuration with the fewest pushes to goal on the
    /// validation seed among depth 2 and 3 and both scores (`pmet benchmark-agents`), within
    /// the 20 ms decision budget.
    pub depth: usize,
    /// Push sequences kept at each level of the search but the last, at least 1. Default 16.
    pub beam: usize,
    /// Of those, at most this many end with a push at the same push point, at least 1.
    /// Default 2: the many lengths of the one push point that is best on its own would
    /// otherwise fill the beam and crowd out the pushes at other points that set up the next
    /// push.
    pub per_point: usize,
    /// Predicted RMS control-point distance to the goal at which a sequence counts as having
    /// arrived, m. Default 0.0005 (half the paper's 1 mm tolerance). A plan that arrives in
    /// fewer pushes wins over one that arrives in more; among plans that arrive equally soon,
    /// or that all miss, the smallest predicted error wins.
    pub arrive_rms: f64,
    /// How sequences are compared. Default [`LookaheadScore::Path`].
    pub score: LookaheadScore,
}

/// How the lookahead compares push sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LookaheadScore {
    /// The predicted objective after the sequence (the paper's suggestion taken literally). It
    /// trusts the map's prediction of every push of the plan, so it may choose a first push
    /// that helps only if the next one goes as predicted.
    Final,
    /// The sum of the predicted objectives after each push of the sequence: a plan must make
    /// progress with its first push too, not only set up the next one. Under an inaccurate map
    /// the first push is the only one that is executed as planned.
    Path,
}

impl Default for LookaheadConfig {
    fn default() -> Self {
        LookaheadConfig {
            depth: 3,
            beam: 16,
            per_point: 2,
            arrive_rms: 0.0005,
            score: LookaheadScore::Path,
        }
    }
}

impl LookaheadConfig {
    fn check(&self) -> Result<(), PmetError> {
        for (f, v) in [
            ("depth", self.depth),
            ("beam", self.beam),
            ("per_point", self.per_point),
        ] {
            if v == 0 {
                return Err(arg(f, v, "must be at least 1"));
            }
        }
        if self.depth > MAX_DEPTH {
            return Err(arg(
                "depth",
                self.depth,
                "must be at most 4 (each level multiplies the work by beam × candidates)",
            ));
        }
        if !(self.arrive_rms.is_finite() && self.arrive_rms >= 0.0) {
            return Err(arg(
                "arrive_rms",
                self.arrive_rms,
                "must be a distance ≥ 0 m",
            ));
        }
        Ok(())
    }
}

/// A plan of the lookahead planner.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LookaheadPlan {
    /// The push to execute now; its `metric` is the predicted objective after it, m².
    pub first: PlannedPush,
    /// The whole planned sequence, (push point index, length in m), the first push first.
    pub pushes: Vec<(usize, f64)>,
    /// Predicted sum of squared control-point distances to the goal after the sequence, m².
    pub metric: f64,
    /// Whether the sequence is predicted to arrive (RMS distance within `arrive_rms`).
    pub arrives: bool,
}

/// One candidate push with what it does to a pose, precomputed once per decision: the
/// translation `d` in M's frame at the start of the push and the rotation, with its cos and
/// sin, so that composing it onto a pose needs no trigonometry.
struct Candidate {
    k: usize,
    length: f64,
    d: [f64; 2],
    dtheta: f64,
    cos: f64,
    sin: f64,
}

/// A node of the search: a pose of M reached by a sequence, the objective there, and the
/// sequence (indices into the candidates).
#[derive(Clone, Copy)]
struct Node {
    pose: Pose,
    cos: f64,
    sin: f64,
    metric: f64,
    /// What sequences are compared by: `metric`, or the sum of the metrics along the sequence.
    score: f64,
    seq: Seq,
}

/// A push sequence as candidate indices; at most [`MAX_DEPTH`] long, so it is `Copy`.
#[derive(Clone, Copy)]
struct Seq {
    len: usize,
    cands: [usize; MAX_DEPTH],
}

impl Seq {
    fn one(c: usize) -> Seq {
        let mut cands = [0; MAX_DEPTH];
        cands[0] = c;
        Seq { len: 1, cands }
    }

    fn then(mut self, c: usize) -> Seq {
        self.cands[self.len] = c;
        self.len += 1;
        self
    }

    fn as_slice(&self) -> &[usize] {
        &self.cands[..self.len]
    }
}

/// The deepest search allowed: each level multiplies the work by beam × candidates.
const MAX_DEPTH: usize = 4;

/// A child of a node, before it is kept in a beam: its parent, its candidate push, its pose.
#[derive(Clone, Copy)]
struct Child {
    parent: usize,
    cand: usize,
    pose: Pose,
    cos: f64,
    sin: f64,
    metric: f64,
    score: f64,
}

impl ManipulationMap {
    /// Plan with a beam search `config.depth` pushes ahead. Level 1 is every push point not in
    /// `excluded` at every candidate length, exactly as
    /// [`best_push_excluding`](Self::best_push_excluding) evaluates them; deeper levels push
    /// from the predicted poses with every push point. Each level but the last keeps the
    /// `beam` best sequences by score, at most `per_point` of them ending at one push point.
    /// The search stops at the first level where a sequence arrives; the plan is the one that
    /// arrives with the best score there. Else it is the best-scored full-depth sequence (path
    /// score), or the one with the smallest final error over all levels (final score, the
    /// shallower on a tie). With depth 1, or when one push is predicted to arrive, the first
    /// push is the greedy planner's. Deterministic: ties go to the sequence enumerated first
    /// (parents in beam order, then push points and lengths ascending).
    pub fn plan_lookahead(
        &self,
        pose: &Pose,
        goal: &Pose,
        control_points: &[[f64; 2]],
        excluded: &[usize],
        config: &LookaheadConfig,
    ) -> Result<LookaheadPlan, PmetError> {
        config.check()?;
        let skip = self.plan_inputs(pose, goal, control_points, excluded)?;
        let objective = Objective::new(goal, control_points);
        let arrive = config.arrive_rms * config.arrive_rms * control_points.len() as f64;
        let step = self.config.length_step;
        let mut cands = Vec::new();
        for k in 0..self.len() {
            let q = self.q[k];
            for j in 1..=self.length_steps(k) {
                let l = j as f64 * step;
                let (sin, cos) = (q[2] * l).sin_cos();
                cands.push(Candidate {
                    k,
                    length: l,
                    d: [q[0] * l, q[1] * l],
                    dtheta: q[2] * l,
                    cos,
                    sin,
                });
            }
        }
        // level 1: the greedy planner's candidates and arithmetic
        let mut level: Vec<Node> = Vec::new();
        for (ci, c) in cands.iter().enumerate().filter(|(_, c)| !skip[c.k]) {
            let p = self.predict(pose, c.k, c.length);
            let (sin, cos) = p.theta.sin_cos();
            level.push(Node {
                pose: p,
                cos,
                sin,
                metric: objective.metric(&p),
                score: objective.metric(&p),
                seq: Seq::one(ci),
            });
        }
        let path = config.score == LookaheadScore::Path;
        let mut best = *first_min(&level);
        for depth in 2..=config.depth {
            if best.metric <= arrive {
                break;
            }
            let beam = select(&level, &cands, config);
            let node = |c: &Child| Node {
                pose: c.pose,
                cos: c.cos,
                sin: c.sin,
                metric: c.metric,
                score: c.score,
                seq: beam[c.parent].seq.then(c.cand),
            };
            let last = depth == config.depth;
            let mut children = Vec::new();
            // the best child, and the best of those that arrive
            let (mut b, mut a): (Option<Child>, Option<Child>) = (None, None);
            expand(&beam, &cands, &objective, path, |c| {
                if b.as_ref().is_none_or(|b| c.score < b.score) {
                    b = Some(c);
                }
                if c.metric <= arrive && a.as_ref().is_none_or(|a| c.score < a.score) {
                    a = Some(c);
                }
                if !last {
                    children.push(c);
                }
            });
            let Some(b) = b else {
                break;
            };
            if let Some(a) = a {
                best = node(&a);
            } else if path || b.score < best.score {
                // path scores of different lengths do not compare: the deeper plan stands
                best = node(&b);
            }
            level = children.iter().map(node).collect();
        }
        let first = &cands[best.seq.cands[0]];
        Ok(LookaheadPlan {
            first: PlannedPush {
                index: first.k,
                length: first.length,
                metric: objective.metric(&self.predict(pose, first.k, first.length)),
            },
            pushes: best
                .seq
                .as_slice()
                .iter()
                .map(|&c| (cands[c].k, cands[c].length))
                .collect(),
            metric: best.metric,
            arrives: best.metric <= arrive,
        })
    }
}

/// Every candidate push from every node of the beam, in beam order then candidate order,
/// handed to `visit`.
fn expand(
    beam: &[Node],
    cands: &[Candidate],
    objective: &Objective,
    path: bool,
    mut visit: impl FnMut(Child),
) {
    for (parent, n) in beam.iter().enumerate() {
        let (c1, s1) = (n.cos, n.sin);
        for (cand, c) in cands.iter().enumerate() {
            let pose = Pose::new(
                n.pose.x + c1 * c.d[0] - s1 * c.d[1],
                n.pose.y + s1 * c.d[0] + c1 * c.d[1],
                n.pose.theta + c.dtheta,
            );
            let (cos, sin) = (c1 * c.cos - s1 * c.sin, s1 * c.cos + c1 * c.sin);
            let metric = objective.metric_cs(&pose, cos, sin);
            visit(Child {
                parent,
                cand,
                metric,
                score: if path { n.score + metric } else { metric },
                pose,
                cos,
                sin,
            });
        }
    }
}

/// The node with the smallest score, the first of equals.
fn first_min(level: &[Node]) -> &Node {
    let mut b = &level[0];
    for n in &level[1..] {
        if n.score < b.score {
            b = n;
        }
    }
    b
}

/// The beam: the `beam` best nodes (score, then enumeration order), at most `per_point`
/// of them ending with a push at the same push point, in enumeration order.
fn select(level: &[Node], cands: &[Candidate], config: &LookaheadConfig) -> Vec<Node> {
    let mut order: Vec<usize> = (0..level.len()).collect();
    order.sort_by(|&a, &b| level[a].score.total_cmp(&level[b].score).then(a.cmp(&b)));
    let points = cands.iter().map(|c| c.k).max().map_or(0, |m| m + 1);
    let mut taken = vec![0usize; points];
    let mut keep = Vec::with_capacity(config.beam);
    for i in order {
        let seq = level[i].seq;
        let k = cands[seq.cands[seq.len - 1]].k;
        if taken[k] < config.per_point {
            taken[k] += 1;
            keep.push(i);
            if keep.len() == config.beam {
                break;
            }
        }
    }
    keep.sort_unstable();
    keep.iter().map(|&i| level[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MapConfig;
    use pmet_env::rng::{Purpose, Stream};

    /// Three push points: A and B translate M along its x axis and turn it ±5 rad per metre,
    /// C translates it without turning but at most 10 mm (a lower weight); four control points
    /// on a 10 mm circle; the goal 20 mm along x.
    fn trap() -> (ManipulationMap, [[f64; 2]; 4], Pose, Pose) {
        let pts = vec![[0.0, -0.01], [0.0, 0.01], [0.0, 0.0]];
        let mut m = ManipulationMap::new(pts, vec![[1.0, 0.0]; 3], 0, MapConfig::default())
            .expect("valid map");
        m.q = vec![[1.0, 0.0, 5.0], [1.0, 0.0, -5.0], [1.0, 0.0, 0.0]];
        // max length 5 mm + f · 25 mm with f = (w − 0.3)/1.7: 30 mm for A and B, 10 mm for C
        m.w = vec![2.0, 2.0, 0.3 + 0.2 * 1.7];
        let cp = [[0.01, 0.0], [-0.01, 0.0], [0.0, 0.01], [0.0, -0.01]];
        (m, cp, Pose::new(0.0, 0.0, 0.0), Pose::new(0.02, 0.0, 0.0))
    }

    #[test]
    fn the_two_push_optimum_is_not_the_greedy_first_choice() {
        let (m, cp, pose, goal) = trap();
        assert!((m.max_length(2) - 0.010).abs() < 1e-12);
        // Greedy: A 20 mm puts M's origin on the goal turned by 0.1 rad, 1 mm RMS off:
        // 4 · 2r²(1 − cos 0.1) = 4.0e-6 m², against 4 · (10 mm)² for C's 10 mm.
        let g = m.best_push(&pose, &goal, &cp).unwrap();
        assert_eq!((g.index, g.length), (0, 0.020));
        let by_hand = 4.0 * 2.0 * 1e-4 * (1.0 - 0.1f64.cos());
        assert!((g.metric - by_hand).abs() < 1e-12, "{g:?} vs {by_hand}");
        // after it no push undoes the turn without overshooting: greedy twice stays off
        let g2 = m
            .best_push(&m.predict(&pose, g.index, g.length), &goal, &cp)
            .unwrap();
        assert!(g2.metric > 1e-8, "{g2:?}");
        // two pushes ahead: C 10 mm twice lands exactly, so push C first
        let p = m
            .plan_lookahead(&pose, &goal, &cp, &[], &LookaheadConfig::default())
            .unwrap();
        assert_eq!(p.pushes, vec![(2, 0.010), (2, 0.010)], "{p:?}");
        assert_eq!((p.first.index, p.first.length), (2, 0.010));
        assert!(p.metric < 1e-20 && p.arrives, "{p:?}");
        assert!((p.first.metric - 4.0 * 1e-4).abs() < 1e-12, "{p:?}");
        // scoring the final error only, or the whole path (4e-4 m² after C's first push),
        // changes nothing here: a plan that arrives in two pushes beats one that does not
        let path = LookaheadConfig {
            score: LookaheadScore::Final,
            ..Default::default()
        };
        let p = m.plan_lookahead(&pose, &goal, &cp, &[], &path).unwrap();
        assert_eq!(p.pushes, vec![(2, 0.010), (2, 0.010)], "{p:?}");
        // nothing arrives when the goal is 0.5 mm further than C's two pushes go: the final
        // score still takes the two C pushes (0.5 mm left), the path score A's 20 mm first
        let far = Pose::new(0.0205, 0.0, 0.0);
        let strict = LookaheadConfig {
            arrive_rms: 0.0,
            score: LookaheadScore::Final,
            ..Default::default()
        };
        let p = m.plan_lookahead(&pose, &far, &cp, &[], &strict).unwrap();
        assert_eq!(p.first.index, 2, "{p:?}");
        let p = m
            .plan_lookahead(
                &pose,
                &far,
                &cp,
                &[],
                &LookaheadConfig {
                    score: LookaheadScore::Path,
                    ..strict.clone()
                },
            )
            .unwrap();
        assert_eq!(p.first.index, 0, "{p:?}");
        // with C's 10 mm crowded out of a beam of one, the search cannot find it
        let narrow = LookaheadConfig {
            beam: 1,
            ..Default::default()
        };
        let p = m.plan_lookahead(&pose, &goal, &cp, &[], &narrow).unwrap();
        assert_eq!(p.first.index, 0, "{p:?}");
        assert!(!p.arrives);
    }

    #[test]
    fn depth_one_and_one_push_arrivals_are_the_greedy_choice() {
        let (mut m, cp, _, _) = trap();
        let mut s = Stream::new(3, Purpose::Task);
        for q in &mut m.q {
            *q = [s.range(-1.0, 1.0), s.range(-1.0, 1.0), s.range(-20.0, 20.0)];
        }
        let one = LookaheadConfig {
            depth: 1,
            ..Default::default()
        };
        for _ in 0..200 {
            let pose = Pose::new(
                s.range(-0.02, 0.02),
                s.range(-0.02, 0.02),
                s.range(-3.0, 3.0),
            );
            let goal = Pose::new(
                s.range(-0.02, 0.02),
                s.range(-0.02, 0.02),
                s.range(-3.0, 3.0),
            );
            let g = m.best_push_excluding(&pose, &goal, &cp, &[1]).unwrap();
            let p = m.plan_lookahead(&pose, &goal, &cp, &[1], &one).unwrap();
            assert_eq!(p.first, g);
            assert_eq!(p.pushes, vec![(g.index, g.length)]);
            // a goal one greedy push reaches: the lookahead stops there
            let reach = m.predict(&pose, g.index, g.length);
            let p = m
                .plan_lookahead(&pose, &reach, &cp, &[], &LookaheadConfig::default())
                .unwrap();
            let g = m.best_push(&pose, &reach, &cp).unwrap();
            assert_eq!((p.first, p.pushes.len(), p.arrives), (g, 1, true));
        }
    }

    #[test]
    fn bad_settings_are_errors_naming_the_field() {
        let (m, cp, pose, goal) = trap();
        for (cfg, field) in [
            (
                LookaheadConfig {
                    depth: 0,
                    ..Default::default()
                },
                "depth",
            ),
            (
                LookaheadConfig {
                    depth: 9,
                    ..Default::default()
                },
                "depth",
            ),
            (
                LookaheadConfig {
                    beam: 0,
                    ..Default::default()
                },
                "beam",
            ),
            (
                LookaheadConfig {
                    per_point: 0,
                    ..Default::default()
                },
                "per_point",
            ),
            (
                LookaheadConfig {
                    arrive_rms: f64::NAN,
                    ..Default::default()
                },
                "arrive_rms",
            ),
        ] {
            let e = m.plan_lookahead(&pose, &goal, &cp, &[], &cfg).unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
        }
        let e = m
            .plan_lookahead(&pose, &goal, &cp, &[0, 1, 2], &LookaheadConfig::default())
            .unwrap_err();
        assert!(e.to_string().contains("excluded"), "{e}");
    }
}
