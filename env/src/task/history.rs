//! The trial's push history in the observation (`TaskSettings::history`): what a policy needs
//! to adapt within a trial as the manipulation map does, from what the robot itself knows.
//!
//! Each of the last K pushes of the trial is one slot, newest first: the action as the
//! continuous mode gives it, the estimated pose change of the object frame C that the push
//! produced, in C before the push, and a 1 that says the slot holds a push. A slot with no push
//! yet is all zeros. The history spans the iterations of a trial (the object and the table are
//! the same) and is cleared when a new trial starts. Everything in it is a function of the
//! agent's own actions and observations, so an agent under evaluation can rebuild it (the
//! `sb3:` agents do).

use super::*;
use std::collections::VecDeque;

/// Numbers in one history slot of the two-component action: `[position, length]`, the pose
/// change `[dx, dy, dθ]` (m, m, rad) and the slot's flag (1 holds a push, 0 empty). The angled
/// action (`push_angles`) records its angle after the length: one more
/// ([`PushTask::history_width`]).
pub const HISTORY_WIDTH: usize = 6;

/// Most pushes the history observation can carry (`TaskSettings::history`): 64 slots of
/// [`HISTORY_WIDTH`] numbers, more than an iteration's typical 5–10 pushes by far.
pub const MAX_HISTORY: usize = 64;

/// Bound of a slot's pose change (the observation `Box`'s high; the low is its negative):
/// position changes within ±1 m (twice the table's extent), the angle change within ±π. The
/// action's components are within ±1, the flag in [0, 1].
pub const HISTORY_CHANGE_HIGH: [f64; 3] = [1.0, 1.0, std::f64::consts::PI];

/// One push of the history.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryEntry {
    /// The action, as the continuous mode gives it (2 components, or 3 with `push_angles`).
    pub action: Vec<f64>,
    /// The estimated pose change of C, `[dx, dy, dθ]`, in C before the push (m, m, rad).
    pub change: [f64; 3],
}

/// The last pushes of a trial, newest first, at most `capacity`.
#[derive(Debug, Clone, Default)]
pub struct History {
    capacity: usize,
    width: usize,
    entries: VecDeque<HistoryEntry>,
}

impl History {
    /// An empty history of `capacity` slots of `width` numbers (0 slots: the observation has
    /// none).
    pub fn new(capacity: usize, width: usize) -> History {
        History {
            capacity,
            width,
            entries: VecDeque::with_capacity(capacity),
        }
    }

    /// Forget every push (a new trial).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Record a push as the newest, dropping the oldest past the capacity.
    pub fn record(&mut self, entry: HistoryEntry) {
        if self.capacity == 0 {
            return;
        }
        if self.entries.len() == self.capacity {
            self.entries.pop_back();
        }
        self.entries.push_front(entry);
    }

    /// The pushes held, newest first.
    pub fn entries(&self) -> impl Iterator<Item = &HistoryEntry> {
        self.entries.iter()
    }

    /// Append the `capacity × width` history items to an observation.
    pub fn extend_observation(&self, o: &mut Vec<f64>) {
        for e in &self.entries {
            o.extend(&e.action);
            o.extend(e.change);
            o.push(1.0);
        }
        o.extend(std::iter::repeat_n(
            0.0,
            (self.capacity - self.entries.len()) * self.width,
        ));
    }
}

/// The pose change from `before` to `after` (poses of C in the table frame): `[dx, dy, dθ]` in
/// `before`'s frame, the angle wrapped to (−π, π]. Computed from the cosine and sine as an
/// agent computes it from the observation's items 0–3, so that the two agree to rounding.
pub fn pose_change(before: &Pose, after: &Pose) -> [f64; 3] {
    let (c0, s0) = (before.theta.cos(), before.theta.sin());
    let (c1, s1) = (after.theta.cos(), after.theta.sin());
    let (dx, dy) = (after.x - before.x, after.y - before.y);
    [
        c0 * dx + s0 * dy,
        -s0 * dx + c0 * dy,
        (s1 * c0 - c1 * s0).atan2(c1 * c0 + s1 * s0),
    ]
}

impl PushTask {
    /// `action` as the continuous mode gives it: a discrete action's point bin at its centre,
    /// its length bin's length and its angle bin's angle, mapped to [-1, 1].
    pub fn continuous_action(&self, action: &Action) -> Vec<f64> {
        let bins = |a: &[i64]| {
            let u = (a[0] as f64 + 0.5) / self.point_bins as f64;
            let length = (a[1] + 1) as f64 * 0.0005;
            vec![
                2.0 * u - 1.0,
                2.0 * (length - MIN_PUSH) / (MAX_PUSH - MIN_PUSH) - 1.0,
            ]
        };
        match *action {
            Action::Continuous(a) => a.to_vec(),
            Action::ContinuousAngled(a) => a.to_vec(),
            Action::Discrete(a) => bins(&a),
            Action::DiscreteAngled(a) => {
                let mut v = bins(&a);
                v.push(a[2] as f64 / (ANGLE_BINS - 1) as f64 * 2.0 - 1.0);
                v
            }
        }
    }

    /// The estimated pose of C (the model frame M's estimate in the trial's frame).
    pub(super) fn estimate_of_c(&self) -> Pose {
        self.frame
            .as_ref()
            .map_or(self.estimate, |f| f.to_c(&self.estimate))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(k: f64) -> HistoryEntry {
        HistoryEntry {
            action: vec![k, -k],
            change: [k * 1e-3, 0.0, 0.0],
        }
    }

    #[test]
    fn newest_first_and_padded_with_empty_slots() {
        let mut h = History::new(3, HISTORY_WIDTH);
        h.record(entry(0.1));
        h.record(entry(0.2));
        let mut o = vec![];
        h.extend_observation(&mut o);
        assert_eq!(o.len(), 3 * HISTORY_WIDTH);
        assert_eq!(&o[..HISTORY_WIDTH], &[0.2, -0.2, 2e-4, 0.0, 0.0, 1.0]);
        assert_eq!(o[2 * HISTORY_WIDTH - 1], 1.0);
        assert!(o[2 * HISTORY_WIDTH..].iter().all(|v| *v == 0.0));
        for k in 3..6 {
            h.record(entry(k as f64 / 10.0));
        }
        assert_eq!(h.entries().count(), 3);
        assert_eq!(h.entries().next().unwrap().action[0], 0.5);
        h.clear();
        assert_eq!(h.entries().count(), 0);
    }

    #[test]
    fn pose_change_is_the_motion_in_the_frame_before() {
        // C turned by 90°: a motion along the table's +y is along C's +x
        let before = Pose::new(0.1, 0.2, std::f64::consts::FRAC_PI_2);
        let after = Pose::new(0.1, 0.203, std::f64::consts::FRAC_PI_2 + 0.05);
        let [dx, dy, dth] = pose_change(&before, &after);
        assert!((dx - 0.003).abs() < 1e-12 && dy.abs() < 1e-12);
        assert!((dth - 0.05).abs() < 1e-12);
        // across ±π the change stays small
        let a = Pose::new(0.0, 0.0, 3.1);
        let b = Pose::new(0.0, 0.0, -3.1);
        let [_, _, d] = pose_change(&a, &b);
        assert!((d - (2.0 * std::f64::consts::PI - 6.2)).abs() < 1e-12);
    }
}
