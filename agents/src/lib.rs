//! # pmet-agents
//!
//! Agents for the PMET table. [`ManipulationMap`] is the paper's memory-based model of how the
//! object moves per unit push at each push point (section IV, eqs. 5–7) with its greedy
//! one-step planner (section V), and the [`lookahead`](ManipulationMap::plan_lookahead)
//! planner the paper names as its first improvement. Agents see only what a real robot sees — the estimated shape
//! and pose of the model frame M — never the world.
//!
//! Units are SI: a map entry q_k = [dx, dy, dθ] is the pose change of M per metre of push,
//! expressed in the object (M) frame at the start of the push (the paper's 0.01 rad per mm is
//! 10 rad per metre).

use pmet_env::geometry::{v2, Pose, V2};
use pmet_env::rng::{Purpose, Stream};
use pmet_env::PmetError;
use serde::{Deserialize, Serialize};

mod lookahead;
pub use lookahead::{LookaheadConfig, LookaheadPlan, LookaheadScore};

/// Settings of the manipulation map and its planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Spread σ of an update to neighbouring push points (eq. 5), m. Default 0.010.
    pub sigma: f64,
    /// Push length at the middle of the length sigmoid (eq. 5), m. Default 0.005.
    pub sigmoid_center: f64,
    /// Scale of the length sigmoid, m. Default 0.001 (the paper's "l − 5 mm" in millimetres).
    pub sigmoid_scale: f64,
    /// Initial weight w_k. Default 0.3.
    pub initial_weight: f64,
    /// Standard deviation of the initial rotation per metre of push, rad/m. Default 10
    /// (0.01 rad per mm).
    pub initial_rotation_sd: f64,
    /// Candidate push lengths step, m. Default 0.0005.
    pub length_step: f64,
    /// Smallest maximum push length (at the initial weight), m. Default 0.005.
    pub min_max_length: f64,
    /// Largest maximum push length, m. Default 0.030.
    pub max_max_length: f64,
    /// Weight at which the maximum push length reaches `max_max_length` (linear in w_k from the
    /// initial weight). Default 2.0.
    pub full_length_weight: f64,
    /// Spread σ_α of an update across push angles (eq. 5 extended to a map of angled entries),
    /// rad: an update at angle α_k reaches the entry of angle α_i with the factor
    /// exp(−(α_i − α_k)² / 2σ_α²). Default 0.1 ([`ANGLE_SIGMA`]): entries 11.25° apart share
    /// about 15 % of an update. Unused by a map without angles.
    pub angle_sigma: f64,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            sigma: 0.010,
            sigmoid_center: 0.005,
            sigmoid_scale: 0.001,
            initial_weight: 0.3,
            initial_rotation_sd: 10.0,
            length_step: 0.0005,
            min_max_length: 0.005,
            max_max_length: 0.030,
            full_length_weight: 2.0,
            angle_sigma: ANGLE_SIGMA,
        }
    }
}

/// Default [`MapConfig::angle_sigma`], rad.
pub const ANGLE_SIGMA: f64 = 0.1;

/// A planned push.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlannedPush {
    /// Push point index.
    pub index: usize,
    /// Push length, m.
    pub length: f64,
    /// Predicted sum of squared control-point distances to the goal, m².
    pub metric: f64,
}

/// The manipulation map: per push point y_k (frame M) an inward normal u_k, a pose change per
/// metre of push q_k and a weight w_k.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManipulationMap {
    /// Push points y_k, frame M, m.
    pub points: Vec<[f64; 2]>,
    /// Inward unit normals u_k, frame M.
    pub normals: Vec<[f64; 2]>,
    /// q_k = [dx, dy, dθ] per metre of push (m/m, m/m, rad/m), frame M at the start of a push.
    pub q: Vec<[f64; 3]>,
    /// Weights w_k.
    pub w: Vec<f64>,
    /// Push angle of each entry to its point's inward normal, rad (`normals` then holds the
    /// turned push directions): the angled action's entries per (point, angle). Empty: every
    /// entry pushes along the normal (the paper's map).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub angles: Vec<f64>,
    /// Settings.
    pub config: MapConfig,
}

fn arg(field: &str, value: impl std::fmt::Debug, reason: &str) -> PmetError {
    PmetError::InvalidArgument {
        field: field.into(),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}

impl ManipulationMap {
    /// A fresh map: q_k = [u_x, u_y, N(0, 1)·initial_rotation_sd], w_k = initial_weight.
    pub fn new(
        points: Vec<[f64; 2]>,
        normals: Vec<[f64; 2]>,
        seed: u64,
        config: MapConfig,
    ) -> Result<Self, PmetError> {
        if points.is_empty() || points.len() != normals.len() {
            return Err(arg(
                "push_points",
                points.len(),
                &format!(
                    "need at least one push point and as many normals ({} given)",
                    normals.len()
                ),
            ));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(arg(
                &format!("push_points[{i}]"),
                points[i],
                "must be finite",
            ));
        }
        if let Some(i) = normals.iter().position(|n| {
            !(n[0].is_finite() && n[1].is_finite()) || (n[0].hypot(n[1]) - 1.0).abs() > 1e-6
        }) {
            return Err(arg(
                &format!("normals[{i}]"),
                normals[i],
                "must be a unit vector",
            ));
        }
        for (f, v) in [
            ("sigma", config.sigma),
            ("sigmoid_scale", config.sigmoid_scale),
            ("initial_weight", config.initial_weight),
            ("length_step", config.length_step),
            ("min_max_length", config.min_max_length),
            ("max_max_length", config.max_max_length),
            ("angle_sigma", config.angle_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(arg(f, v, "must be positive"));
            }
        }
        if config.min_max_length < config.length_step {
            return Err(arg(
                "min_max_length",
                config.min_max_length,
                &format!(
                    "must be at least length_step ({}): a shorter maximum leaves no candidate push",
                    config.length_step
                ),
            ));
        }
        if config.full_length_weight <= config.initial_weight
            || config.max_max_length < config.min_max_length
        {
            return Err(arg(
                "full_length_weight",
                config.full_length_weight,
                "must exceed initial_weight, and max_max_length must be at least min_max_length",
            ));
        }
        let mut rng = Stream::new(seed, Purpose::Agent);
        let q = normals
            .iter()
            .map(|n| [n[0], n[1], rng.normal() * config.initial_rotation_sd])
            .collect();
        let w = vec![config.initial_weight; points.len()];
        Ok(ManipulationMap {
            points,
            normals,
            q,
            w,
            angles: vec![],
            config,
        })
    }

    /// A fresh map of angled entries: entry i pushes point `points[i]` along `directions[i]`,
    /// at `angles[i]` (rad) to the point's inward normal; q_i starts as the translation along
    /// the push direction, as [`new`](Self::new)'s along the normal. Eq. 5's spread then runs
    /// over the distance between points and the difference of angles ([`ANGLE_SIGMA`]).
    pub fn with_angles(
        points: Vec<[f64; 2]>,
        directions: Vec<[f64; 2]>,
        angles: Vec<f64>,
        seed: u64,
        config: MapConfig,
    ) -> Result<Self, PmetError> {
        if angles.len() != points.len() || angles.iter().any(|a| !a.is_finite()) {
            return Err(arg(
                "angles",
                angles.len(),
                &format!("need one finite angle per entry ({} entries)", points.len()),
            ));
        }
        let mut map = ManipulationMap::new(points, directions, seed, config)?;
        map.angles = angles;
        Ok(map)
    }

    /// Replace every entry: `q` (per metre of push, frame M) and the weights `w` — a prior
    /// learned elsewhere in place of the paper's initial map. One row per push point; `q`
    /// finite, `w` finite and positive.
    pub fn set_entries(&mut self, q: Vec<[f64; 3]>, w: Vec<f64>) -> Result<(), PmetError> {
        if q.len() != self.len() || w.len() != self.len() {
            return Err(arg(
                "q/w",
                (q.len(), w.len()),
                &format!("need one row per push point ({})", self.len()),
            ));
        }
        if let Some(i) = q.iter().position(|r| r.iter().any(|v| !v.is_finite())) {
            return Err(arg(&format!("q[{i}]"), q[i], "must be finite"));
        }
        if let Some(i) = w.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(arg(&format!("w[{i}]"), w[i], "must be a positive weight"));
        }
        self.q = q;
        self.w = w;
        Ok(())
    }

    /// Number of push points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True if the map has no push points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn check_index(&self, k: usize) -> Result<(), PmetError> {
        if k >= self.len() {
            return Err(arg(
                "k",
                k,
                &format!("must be a push point index below {}", self.len()),
            ));
        }
        Ok(())
    }

    /// Adjustments a_i of a push of `length` at point `k` (eq. 5).
    pub fn adjustments(&self, k: usize, length: f64) -> Result<Vec<f64>, PmetError> {
        self.check_index(k)?;
        let c = &self.config;
        let yk = v2(self.points[k][0], self.points[k][1]);
        let s = 1.0 / (1.0 + (-(length - c.sigmoid_center) / c.sigmoid_scale).exp());
        let turn = |i: usize| {
            self.angles.get(k).map_or(1.0, |ak| {
                let d = self.angles[i] - ak;
                (-d * d / (2.0 * c.angle_sigma * c.angle_sigma)).exp()
            })
        };
        Ok(self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let d2 = (v2(p[0], p[1]) - yk).norm_squared();
                (-d2 / (2.0 * c.sigma * c.sigma)).exp() * s * turn(i)
            })
            .collect())
    }

    /// Learn from a push of measured travel `length` at point `k` that changed the pose of M by
    /// `delta` = [dx, dy, dθ] (frame M at the start of the push): r = delta / length, then
    /// q_i ← (q_i w_i + r a_i) / (w_i + a_i) and w_i ← w_i + a_i (eqs. 6–7).
    pub fn update(&mut self, k: usize, length: f64, delta: [f64; 3]) -> Result<(), PmetError> {
        if !(length.is_finite() && length > 0.0) {
            return Err(arg(
                "length",
                length,
                "must be a positive push travel in metres",
            ));
        }
        if delta.iter().any(|v| !v.is_finite()) {
            return Err(arg("delta", delta, "must be finite"));
        }
        let a = self.adjustments(k, length)?;
        let r = [delta[0] / length, delta[1] / length, delta[2] / length];
        for (i, ai) in a.iter().enumerate() {
            let wi = self.w[i];
            for (qj, rj) in self.q[i].iter_mut().zip(r) {
                *qj = (*qj * wi + rj * ai) / (wi + ai);
            }
            self.w[i] = wi + ai;
        }
        Ok(())
    }

    /// Maximum candidate push length at point `k`: linear in w_k from `min_max_length` at the
    /// initial weight to `max_max_length` at `full_length_weight`.
    pub fn max_length(&self, k: usize) -> f64 {
        let c = &self.config;
        let f = ((self.w[k] - c.initial_weight) / (c.full_length_weight - c.initial_weight))
            .clamp(0.0, 1.0);
        c.min_max_length + f * (c.max_max_length - c.min_max_length)
    }

    /// The pose of M the map predicts after pushing `length` at point `k` from `pose`.
    pub fn predict(&self, pose: &Pose, k: usize, length: f64) -> Pose {
        let q = self.q[k];
        let d = pose.apply_vec(v2(q[0] * length, q[1] * length));
        Pose::new(pose.x + d.x, pose.y + d.y, pose.theta + q[2] * length)
    }

    /// The greedy choice (section V): every push point, every length in `length_step` steps up
    /// to its maximum; the push minimising the predicted sum of squared control-point distances
    /// to the goal.
    pub fn best_push(
        &self,
        pose: &Pose,
        goal: &Pose,
        control_points: &[[f64; 2]],
    ) -> Result<PlannedPush, PmetError> {
        self.best_push_excluding(pose, goal, control_points, &[])
    }

    /// [`best_push`](Self::best_push) over the push points not in `excluded` (indices, e.g. the
    /// points whose pushes turned out infeasible from this pose: their line-up or end out of
    /// reach, or blocked). Every point excluded is an error.
    pub fn best_push_excluding(
        &self,
        pose: &Pose,
        goal: &Pose,
        control_points: &[[f64; 2]],
        excluded: &[usize],
    ) -> Result<PlannedPush, PmetError> {
        let skip = self.plan_inputs(pose, goal, control_points, excluded)?;
        let objective = Objective::new(goal, control_points);
        let mut best = PlannedPush {
            index: skip.iter().position(|&s| !s).expect("one point left"),
            length: self.config.length_step,
            metric: f64::INFINITY,
        };
        for k in (0..self.len()).filter(|&k| !skip[k]) {
            for j in 1..=self.length_steps(k) {
                let l = j as f64 * self.config.length_step;
                let m = objective.metric(&self.predict(pose, k, l));
                if m < best.metric {
                    best = PlannedPush {
                        index: k,
                        length: l,
                        metric: m,
                    };
                }
            }
        }
        Ok(best)
    }

    /// Number of candidate lengths at point `k`: `length_step`, 2 `length_step`, ... up to
    /// [`max_length`](Self::max_length).
    pub(crate) fn length_steps(&self, k: usize) -> usize {
        (self.max_length(k) / self.config.length_step + 1e-9).floor() as usize
    }

    /// Check a planning request; the push points left to plan over (`true`: skipped).
    pub(crate) fn plan_inputs(
        &self,
        pose: &Pose,
        goal: &Pose,
        control_points: &[[f64; 2]],
        excluded: &[usize],
    ) -> Result<Vec<bool>, PmetError> {
        let mut skip = vec![false; self.len()];
        for (i, &k) in excluded.iter().enumerate() {
            if k >= self.len() {
                return Err(arg(
                    &format!("excluded[{i}]"),
                    k,
                    &format!("must be a push point index below {}", self.len()),
                ));
            }
            skip[k] = true;
        }
        if skip.iter().all(|&s| s) {
            return Err(arg(
                "excluded",
                excluded.len(),
                "excludes every push point: nothing left to plan",
            ));
        }
        if !pose.is_finite() || !goal.is_finite() {
            return Err(arg("pose/goal", (pose, goal), "must be finite"));
        }
        if control_points.is_empty() {
            return Err(arg("control_points", 0, "need at least one control point"));
        }
        Ok(skip)
    }
}

/// The planners' objective: the sum over the control points x_i of |R(θ) x_i + p − g_i|², m²,
/// for a pose (p, θ) of M, with g_i the goal positions of the control points. It expands into
/// sums over the control points computed once, so each candidate pose costs O(1) instead of
/// O(n): Σ|x|² + n|p|² + Σ|g|² + 2 p·R Σx − 2 p·Σg − 2 (cos θ S1 + sin θ S2), with S1 = Σ g·x
/// and S2 = Σ g·perp(x).
pub(crate) struct Objective {
    n: f64,
    x2: f64,
    g2: f64,
    s1: f64,
    s2: f64,
    sx: V2,
    sg: V2,
}

impl Objective {
    pub(crate) fn new(goal: &Pose, control_points: &[[f64; 2]]) -> Objective {
        let n = control_points.len() as f64;
        let (mut x2, mut g2, mut s1, mut s2) = (0.0, 0.0, 0.0, 0.0);
        let (mut sx, mut sg) = (V2::zeros(), V2::zeros());
        for p in control_points {
            let x = v2(p[0], p[1]);
            let g = goal.apply(x);
            x2 += x.norm_squared();
            g2 += g.norm_squared();
            s1 += g.x * x.x + g.y * x.y;
            s2 += g.y * x.x - g.x * x.y;
            sx += x;
            sg += g;
        }
        Objective {
            n,
            x2,
            g2,
            s1,
            s2,
            sx,
            sg,
        }
    }

    /// The objective at pose `p` of M, m² (never negative).
    #[inline]
    pub(crate) fn metric(&self, p: &Pose) -> f64 {
        let (s, c) = p.theta.sin_cos();
        self.metric_cs(p, c, s)
    }

    /// [`metric`](Self::metric) with cos θ and sin θ of the pose given.
    #[inline]
    pub(crate) fn metric_cs(&self, p: &Pose, c: f64, s: f64) -> f64 {
        let sx = self.sx;
        let rsx = v2(c * sx.x - s * sx.y, s * sx.x + c * sx.y);
        let pos = p.pos();
        (self.x2 + self.n * pos.norm_squared() + self.g2 + 2.0 * pos.dot(&(rsx - self.sg))
            - 2.0 * (c * self.s1 + s * self.s2))
            .max(0.0)
    }
}

/// The pose change of M from `before` to `after`, expressed in the frame of `before`.
pub fn relative_change(before: &Pose, after: &Pose) -> [f64; 3] {
    let d = before.inverse_apply(after.pos());
    [d.x, d.y, after.theta - before.theta]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three() -> ManipulationMap {
        // three push points 10 mm apart on a line, pushing +y
        let pts = vec![[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]];
        let nrm = vec![[0.0, 1.0]; 3];
        ManipulationMap::new(pts, nrm, 7, MapConfig::default()).unwrap()
    }

    #[test]
    fn initial_map_translates_along_the_normal_with_random_rotation() {
        let m = three();
        for (q, n) in m.q.iter().zip(&m.normals) {
            assert_eq!([q[0], q[1]], *n);
        }
        assert!(m.q.iter().any(|q| q[2] != 0.0));
        assert_eq!(m.w, vec![0.3; 3]);
    }

    #[test]
    fn angled_entries_spread_an_update_over_points_and_angles() {
        // one point at three angles and a second point 10 mm away at the normal
        let a = 11.25_f64.to_radians();
        let pts = vec![[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.01, 0.0]];
        let dirs = vec![
            [-a.sin(), a.cos()],
            [0.0, 1.0],
            [a.sin(), a.cos()],
            [0.0, 1.0],
        ];
        let m = ManipulationMap::with_angles(
            pts,
            dirs.clone(),
            vec![-a, 0.0, a, 0.0],
            7,
            MapConfig::default(),
        )
        .unwrap();
        // the translation starts along each entry's own push direction
        for (q, d) in m.q.iter().zip(&dirs) {
            assert_eq!([q[0], q[1]], *d);
        }
        let adj = m.adjustments(1, 0.010).unwrap();
        let s = 1.0 / (1.0 + (-(0.010_f64 - 0.005) / 0.001).exp());
        let by_angle = (-a * a / (2.0 * ANGLE_SIGMA * ANGLE_SIGMA)).exp();
        let by_distance = (-0.01_f64.powi(2) / (2.0 * 0.01 * 0.01)).exp();
        let want = [s * by_angle, s, s * by_angle, s * by_distance];
        for (got, want) in adj.iter().zip(want) {
            assert!((got - want).abs() < 1e-12, "{adj:?}");
        }
        // the paper's map is the angled one with every angle 0
        let plain = ManipulationMap::new(
            vec![[0.0, 0.0], [0.01, 0.0]],
            vec![[0.0, 1.0]; 2],
            7,
            MapConfig::default(),
        )
        .unwrap();
        let zero = ManipulationMap::with_angles(
            vec![[0.0, 0.0], [0.01, 0.0]],
            vec![[0.0, 1.0]; 2],
            vec![0.0; 2],
            7,
            MapConfig::default(),
        )
        .unwrap();
        assert_eq!(
            plain.adjustments(0, 0.004).unwrap(),
            zero.adjustments(0, 0.004).unwrap()
        );
        assert_eq!(plain.q, zero.q);
        assert!(ManipulationMap::with_angles(
            vec![[0.0, 0.0]],
            vec![[0.0, 1.0]],
            vec![],
            0,
            MapConfig::default()
        )
        .is_err());
    }

    #[test]
    fn adjustments_match_eq_5_by_hand() {
        let m = three();
        // a 5 mm push at point 0: sigmoid(0) = 1/2; neighbours at 10 and 20 mm with σ = 10 mm
        let a = m.adjustments(0, 0.005).unwrap();
        assert!((a[0] - 0.5).abs() < 1e-12);
        assert!((a[1] - 0.5 * (-0.5f64).exp()).abs() < 1e-12); // exp(-(10²)/(2·10²))
        assert!((a[2] - 0.5 * (-2.0f64).exp()).abs() < 1e-12); // exp(-(20²)/(2·10²))
                                                               // a 7 mm push: 1/(1 + e^-2)
        let a = m.adjustments(1, 0.007).unwrap();
        assert!((a[1] - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn update_matches_eqs_6_and_7_by_hand() {
        let mut m = three();
        let q0 = m.q.clone();
        // a 5 mm push at point 0 moved M by (1 mm, 4 mm, 0.02 rad): r = (0.2, 0.8, 4 rad/m)
        m.update(0, 0.005, [0.001, 0.004, 0.02]).unwrap();
        let a0 = 0.5;
        let expect0 = [
            (q0[0][0] * 0.3 + 0.2 * a0) / 0.8,
            (q0[0][1] * 0.3 + 0.8 * a0) / 0.8,
            (q0[0][2] * 0.3 + 4.0 * a0) / 0.8,
        ];
        for (got, want) in m.q[0].iter().zip(expect0) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((m.w[0] - 0.8).abs() < 1e-12);
        let a1 = 0.5 * (-0.5f64).exp();
        assert!((m.w[1] - (0.3 + a1)).abs() < 1e-12);
        assert!((m.q[1][1] - (1.0 * 0.3 + 0.8 * a1) / (0.3 + a1)).abs() < 1e-12);
    }

    #[test]
    fn max_length_grows_linearly_with_weight() {
        let mut m = three();
        assert!((m.max_length(0) - 0.005).abs() < 1e-12);
        m.w[0] = 0.3 + (2.0 - 0.3) / 2.0;
        assert!((m.max_length(0) - 0.0175).abs() < 1e-12);
        m.w[0] = 5.0;
        assert!((m.max_length(0) - 0.030).abs() < 1e-12);
    }

    #[test]
    fn greedy_planner_picks_the_push_that_reaches_the_goal() {
        let mut m = three();
        for q in &mut m.q {
            q[2] = 0.0;
        }
        m.w = vec![2.0; 3]; // full 30 mm range
        let cp = [[0.0, 0.0], [0.02, 0.0], [0.01, 0.01]];
        let pose = Pose::new(0.0, 0.0, 0.0);
        let goal = Pose::new(0.0, 0.012, 0.0);
        let p = m.best_push(&pose, &goal, &cp).unwrap();
        assert!(
            (p.length - 0.012).abs() < 1e-12 && p.metric < 1e-12,
            "{p:?}"
        );
        // with point 2 turning the object, a pure translation goal avoids it
        m.q[2][2] = 50.0;
        let p = m.best_push(&pose, &goal, &cp).unwrap();
        assert_ne!(p.index, 2);
        // in a rotated pose the push moves M along its own frame
        let pose = Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let goal = Pose::new(-0.012, 0.0, std::f64::consts::FRAC_PI_2);
        let p = m.best_push(&pose, &goal, &cp).unwrap();
        assert!(
            (p.length - 0.012).abs() < 1e-12 && p.metric < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn excluded_push_points_are_never_chosen() {
        let mut m = three();
        for q in &mut m.q {
            q[2] = 0.0;
        }
        m.w = vec![2.0; 3];
        let cp = [[0.0, 0.0], [0.02, 0.0], [0.01, 0.01]];
        let (pose, goal) = (Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, 0.012, 0.0));
        // all three reach the goal equally: the first wins, then the next one left
        assert_eq!(m.best_push(&pose, &goal, &cp).unwrap().index, 0);
        let p = m.best_push_excluding(&pose, &goal, &cp, &[0]).unwrap();
        assert_eq!(p.index, 1);
        assert!((p.length - 0.012).abs() < 1e-12 && p.metric < 1e-12);
        assert_eq!(
            m.best_push_excluding(&pose, &goal, &cp, &[1, 0])
                .unwrap()
                .index,
            2
        );
        let e = m
            .best_push_excluding(&pose, &goal, &cp, &[0, 1, 2])
            .unwrap_err();
        assert!(e.to_string().contains("excluded"), "{e}");
        let e = m
            .best_push_excluding(&pose, &goal, &cp, &[1, 3])
            .unwrap_err();
        assert!(e.to_string().contains("excluded[1]"), "{e}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(ManipulationMap::new(vec![], vec![], 0, MapConfig::default()).is_err());
        assert!(
            ManipulationMap::new(vec![[0.0, 0.0]], vec![[0.0, 2.0]], 0, MapConfig::default())
                .is_err()
        );
        let short = MapConfig {
            min_max_length: 0.0004,
            ..MapConfig::default()
        };
        let e = ManipulationMap::new(vec![[0.0, 0.0]], vec![[0.0, 1.0]], 0, short).unwrap_err();
        assert!(e.to_string().contains("min_max_length"), "{e}");
        let mut m = three();
        assert!(m.update(3, 0.01, [0.0; 3]).is_err());
        assert!(m.update(0, 0.0, [0.0; 3]).is_err());
        assert!(m.update(0, 0.01, [f64::NAN, 0.0, 0.0]).is_err());
        assert!(m
            .best_push(
                &Pose::new(f64::NAN, 0.0, 0.0),
                &Pose::default(),
                &[[0.0, 0.0]]
            )
            .is_err());
    }
}
