//! Localization over many acquired models: `cargo run --release -p pmet-env --example
//! bench_localize`. For 4 tables per shape, acquire, then localize at 50 random goal-region
//! poses warm-started up to 5 mm and 5° off; prints LM evaluations and wall time per
//! localization (the retrace included) and the RMS position and angle errors of M.
use pmet_env::geometry::Pose;
use pmet_env::rng::{Purpose, Stream};
use pmet_env::{Scenario, Sim};
use std::time::Instant;

fn main() {
    for name in ["peanut", "kidney", "ellipse"] {
        let (mut evals, mut n, mut wall, mut e_pos, mut e_ang) = (0, 0, 0.0, 0.0, 0.0);
        for seed in 0..4 {
            let sc = Scenario::load(name).unwrap();
            let t = sc.task.clone();
            let mut sim = Sim::new(sc, seed).unwrap();
            let acq = sim.acquire().unwrap();
            let mut rng = Stream::new(seed, Purpose::Task);
            let body_to_m = sim
                .object_pose()
                .inverse()
                .compose(&sim.true_model_pose().unwrap());
            let h = t.goal_size / 2.0;
            for _ in 0..50 {
                let goal = Pose::new(
                    t.goal_center[0] + rng.range(-h, h),
                    t.goal_center[1] + rng.range(-h, h),
                    t.goal_angle + rng.range(-0.5, 0.5) * t.goal_angle_range,
                );
                sim.set_object_pose(goal.compose(&body_to_m.inverse()))
                    .unwrap();
                let truth = sim.true_model_pose().unwrap();
                let init = Pose::new(
                    truth.x + rng.range(-0.005, 0.005),
                    truth.y + rng.range(-0.005, 0.005),
                    truth.theta + rng.range(-5f64.to_radians(), 5f64.to_radians()),
                );
                let t0 = Instant::now();
                let loc = sim.localize(&acq.model, init).unwrap();
                wall += t0.elapsed().as_secs_f64();
                evals += loc.estimate.evaluations;
                n += 1;
                let e = loc.estimate.pose;
                e_pos += (e.x - truth.x).powi(2) + (e.y - truth.y).powi(2);
                e_ang += (e.theta - truth.theta).powi(2);
            }
        }
        let n = n as f64;
        println!(
            "{name}: {:.2} LM evaluations and {:.3} ms per localization; RMS error {:.4} mm, {:.4}°",
            evals as f64 / n,
            wall / n * 1e3,
            (e_pos / n).sqrt() * 1e3,
            (e_ang / n).sqrt().to_degrees()
        );
    }
}
