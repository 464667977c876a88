//! Planner decision time, greedy and lookahead:
//! `cargo run --release -p pmet-agents --example bench_planner`.
use pmet_agents::{LookaheadConfig, ManipulationMap, MapConfig};
use pmet_env::geometry::Pose;

fn main() {
    // 100 push points on a 50 mm circle, 34 control points, every point at the 30 mm maximum
    // (60 lengths each)
    let n = 100;
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            [0.05 * a.cos(), 0.05 * a.sin()]
        })
        .collect();
    let nrm: Vec<[f64; 2]> = pts.iter().map(|p| [-p[0] / 0.05, -p[1] / 0.05]).collect();
    let cp: Vec<[f64; 2]> = pts.iter().step_by(3).cloned().collect();
    let mut m = ManipulationMap::new(pts, nrm, 0, MapConfig::default()).unwrap();
    m.w.iter_mut().for_each(|w| *w = 5.0);
    let (pose, goal) = (Pose::new(0.0, 0.0, 0.0), Pose::new(0.01, -0.015, 0.4));
    let reps = 2000;
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..reps {
        acc += m.best_push(&pose, &goal, &cp).unwrap().metric;
    }
    let us = t.elapsed().as_secs_f64() / reps as f64 * 1e6;
    println!("planner: {n} push points x 60 lengths ({} control points): {us:.1} us per decision (checksum {acc:.3e})", cp.len());
    // the lookahead planner on the same map: at depth 1 it is the greedy planner
    for (depth, beam, reps) in [(1, 64, 200), (2, 16, 20), (2, 64, 20), (3, 16, 5)] {
        let cfg = LookaheadConfig {
            depth,
            beam,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for _ in 0..reps {
            acc += m
                .plan_lookahead(&pose, &goal, &cp, &[], &cfg)
                .unwrap()
                .metric;
        }
        let ms = t.elapsed().as_secs_f64() / reps as f64 * 1e3;
        println!(
            "lookahead depth {depth}, beam {beam}: {ms:.2} ms per decision (checksum {acc:.3e})"
        );
    }
}
