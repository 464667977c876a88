//! The object frame C makes an action name the same place of the object in every trial,
//! whatever the start pose and wherever the contour trace began.
use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::{Scenario, V2};

/// Largest distance between any two of `places`, m.
fn diameter(places: &[V2]) -> f64 {
    let mut d: f64 = 0.0;
    for a in places {
        for b in places {
            d = d.max((a - b).norm());
        }
    }
    d
}

#[test]
fn a_fixed_action_pushes_the_same_place_of_the_object() {
    for name in ["peanut", "kidney"] {
        let mut task =
            PushTask::new(Scenario::load(name).unwrap(), TaskSettings::default()).unwrap();
        let actions = [-1.0, -0.6, -0.2, 0.2, 0.6];
        let (mut now, mut trace_order) = (vec![vec![]; 5], vec![vec![]; 5]);
        let mut starts = vec![];
        for seed in 0..12 {
            task.reset(Some(seed), &ResetOptions::default()).unwrap();
            let k = task.model().unwrap().push_points.len();
            starts.push(task.model().unwrap().push_points[0]);
            for (j, &a0) in actions.iter().enumerate() {
                let (idx, _) = task.decode(&Action::Continuous([a0, 0.0])).unwrap();
                now[j].push(task.push_point_in_body(idx).unwrap());
                let old = (((a0 + 1.0) / 2.0 * k as f64).floor() as usize).min(k - 1);
                trace_order[j].push(task.push_point_in_body(old).unwrap());
            }
        }
        // the trials differ: the traces start at different places of the object
        let s: Vec<V2> = starts.iter().map(|p| V2::new(p[0], p[1])).collect();
        assert!(
            diameter(&s) > 0.02,
            "{name}: trace starts within {} m",
            diameter(&s)
        );
        for j in 0..actions.len() {
            // within the push points' 3 mm spacing and the perception error of a few mm
            let d = diameter(&now[j]);
            assert!(d < 0.008, "{name}: a0 = {}: places {d} m apart", actions[j]);
            // indexing the push points in trace order (no object frame) does not
            assert!(
                diameter(&trace_order[j]) > 0.03,
                "{name}: a0 = {}",
                actions[j]
            );
        }
    }
}

#[test]
fn the_observation_is_in_the_object_frame() {
    // Ground truth in the privileged observation: the true pose of C is the true pose of M
    // composed with C's pose in M, and the relative goal is the goal of C seen from the estimate
    // of C.
    let settings = TaskSettings {
        privileged: true,
        shape_points: 8,
        ..TaskSettings::default()
    };
    let mut task = PushTask::new(Scenario::load("peanut").unwrap(), settings).unwrap();
    let (o, info) = task.reset(Some(3), &ResetOptions::default()).unwrap();
    assert_eq!(o.len(), task.obs_len());
    assert_eq!(o.len(), 16 + 16);
    let c = info.object_frame.unwrap();
    let est_c = info.estimated_pose.compose(&c);
    let goal_c = info.goal.compose(&c);
    let true_c = info.true_pose.compose(&c);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(o[0], est_c.x) && close(o[1], est_c.y) && close(o[2], est_c.theta.cos()));
    assert!(close(o[4], goal_c.x) && close(o[7], goal_c.theta.sin()));
    let rel = est_c.inverse_apply(goal_c.pos());
    assert!(close(o[8], rel.x) && close(o[9], rel.y));
    assert!(close(o[12], true_c.x) && close(o[15], true_c.theta.sin()));
    // the shape points start on C's +x axis and go counter-clockwise
    assert!(o[16] > 0.03 && o[17].abs() < 1e-9, "{:?}", &o[16..18]);
    assert!(o[16 + 2 * 2 + 1] > 0.0); // a quarter of the way round: +y side
                                      // the goal reward takes goals of C
    let g = |p: pmet_env::Pose| [p.x, p.y, p.theta.cos(), p.theta.sin()];
    assert_eq!(task.goal_reward(g(goal_c), g(goal_c)), 1.0);
    let off = pmet_env::Pose::new(goal_c.x + 0.002, goal_c.y, goal_c.theta);
    assert_eq!(task.goal_reward(g(off), g(goal_c)), 0.0);
}

#[test]
fn every_push_point_has_an_action_that_pushes_exactly_there() {
    // The baseline plans push-point indices and sends `2u − 1` (as float32, Gymnasium's Box
    // dtype): it must come back as the same index, and the bin holding u as a nearby one.
    let mut task =
        PushTask::new(Scenario::load("kidney").unwrap(), TaskSettings::default()).unwrap();
    for seed in 0..5 {
        task.reset(Some(seed), &ResetOptions::default()).unwrap();
        let positions = task.object_frame().unwrap().positions.clone();
        let bins = task.point_bins();
        for (k, u) in positions.iter().enumerate() {
            let a0 = (2.0 * u - 1.0) as f32 as f64;
            assert_eq!(task.decode(&Action::Continuous([a0, 0.0])).unwrap().0, k);
            let b = ((u * bins as f64).floor() as i64).min(bins as i64 - 1);
            let (j, _) = task.decode(&Action::Discrete([b, 0])).unwrap();
            let d = (positions[j] - u).abs();
            assert!(
                d.min(1.0 - d) <= 1.0 / bins as f64,
                "bin {b} of {bins} for u {u}"
            );
        }
    }
}
