//! Acquisitions from the task's start poses: `cargo run --release -p pmet-env --example
//! bench_acquire [N]` (default 1000 per shipped scenario). Counts the fitted models that miss
//! the true outline (mean distance above 0.6 mm, largest above 2 mm, perimeter more than 5 %
//! off, or a segment longer than 20 mm: a model cutting across the object) and prints the
//! acquisitions that failed (the trace lost the object) and the time per acquisition (scan,
//! two traced loops and the shape fit). For the first 8 models off the outline it prints why.
use pmet_env::geometry::{v2, Polygon};
use pmet_env::perception::outline_error;
use pmet_env::rng::{Purpose, Stream};
use pmet_env::{Scenario, Sim};
use std::time::Instant;

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("N: a count of acquisitions"))
        .unwrap_or(1000);
    for name in Scenario::shipped_names() {
        let sc = Scenario::load(name).unwrap();
        let mut rng = Stream::new(0, Purpose::Task);
        let (mut bad, mut failed, mut wall) = (vec![], 0, 0.0);
        for seed in 0..n {
            let start = sc.task.draw_start(&mut rng);
            let mut sim = Sim::new(sc.clone(), seed).unwrap();
            sim.set_object_pose(start).unwrap();
            let t0 = Instant::now();
            let acq = sim.acquire();
            wall += t0.elapsed().as_secs_f64();
            let Ok(acq) = acq else {
                failed += 1; // the acquisition gave up (the trace lost the object)
                continue;
            };
            let m = acq.model;
            let fit: Vec<_> = m
                .control_points
                .iter()
                .map(|p| m.acquisition_pose.apply(v2(p[0], p[1])))
                .collect();
            let truth = sim.outline_world();
            let (mean, max) = outline_error(&truth.pts, &fit);
            let longest = (0..fit.len())
                .map(|i| (fit[(i + 1) % fit.len()] - fit[i]).norm())
                .fold(0.0, f64::max);
            let per = Polygon::new(fit).perimeter() / truth.perimeter();
            if mean > 0.0006 || max > 0.002 || (per - 1.0).abs() > 0.05 || longest > 0.02 {
                bad.push(format!(
                    "seed {seed}: mean {:.3} mm, max {:.3} mm, perimeter x{per:.3}, longest {:.1} mm",
                    mean * 1e3,
                    max * 1e3,
                    longest * 1e3
                ));
            }
        }
        println!(
            "{name}: {} of {n} models off the outline [{}], {failed} acquisitions failed; {:.2} ms \
             per acquisition",
            bad.len(),
            bad[..bad.len().min(8)].join("; "),
            wall / n as f64 * 1e3
        );
    }
}
