//! Where a fixed action lands on the object across trials: `cargo run --release -p pmet-env
//! --example bench_invariance [SCENARIO] [TRIALS]` (default `peanut`, 100). For each of a few
//! fixed continuous actions a₀ it prints the spread over the trials (seeds 0..TRIALS) of the
//! pushed place in the object's body frame, as a polar angle about the centre of mass (range
//! and circular standard deviation, degrees) and as the largest distance from the places'
//! medoid (mm): with the outline positions of the object frame C (the env's mapping) and with
//! the trace-order index `⌊(a₀ + 1)/2 · k⌋` of the acquired model's k push points (the mapping
//! before C).
use pmet_env::task::{Action, PushTask, ResetOptions, TaskSettings};
use pmet_env::{Scenario, V2};

fn spread(places: &[V2]) -> (f64, f64, f64) {
    let ang: Vec<f64> = places.iter().map(|p| p.y.atan2(p.x)).collect();
    let (s, c) = ang
        .iter()
        .fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    let mean = s.atan2(c);
    let dev: Vec<f64> = ang
        .iter()
        .map(|a| pmet_env::geometry::wrap_angle(a - mean))
        .collect();
    let range =
        dev.iter().cloned().fold(f64::MIN, f64::max) - dev.iter().cloned().fold(f64::MAX, f64::min);
    let r = (s * s + c * c).sqrt() / ang.len() as f64;
    let circ_sd = (-2.0 * r.ln()).sqrt();
    let medoid = places
        .iter()
        .min_by(|a, b| {
            let da: f64 = places.iter().map(|q| (*a - q).norm()).sum();
            let db: f64 = places.iter().map(|q| (*b - q).norm()).sum();
            da.total_cmp(&db)
        })
        .expect("places");
    let far = places
        .iter()
        .map(|q| (medoid - q).norm())
        .fold(0.0, f64::max);
    (range.to_degrees(), circ_sd.to_degrees(), far * 1e3)
}

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "peanut".into());
    let trials: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().expect("TRIALS: a count"))
        .unwrap_or(100);
    let sc = Scenario::load(&name).expect("scenario");
    let mut task = PushTask::new(sc, TaskSettings::default()).expect("task");
    let actions = [-1.0, -0.5, 0.0, 0.5];
    let mut now = vec![vec![]; actions.len()];
    let mut before = vec![vec![]; actions.len()];
    let mut counts = (usize::MAX, 0);
    for seed in 0..trials {
        task.reset(Some(seed), &ResetOptions::default())
            .expect("reset");
        let k = task.model().expect("model").push_points.len();
        counts = (counts.0.min(k), counts.1.max(k));
        for (j, &a0) in actions.iter().enumerate() {
            let (idx, _) = task.decode(&Action::Continuous([a0, 0.0])).expect("action");
            now[j].push(task.push_point_in_body(idx).expect("place"));
            let old = (((a0 + 1.0) / 2.0 * k as f64).floor() as usize).min(k - 1);
            before[j].push(task.push_point_in_body(old).expect("place"));
        }
    }
    println!(
        "{name}: where a fixed action pushes, body frame, {trials} trials (seeds 0..{trials}; {}-{} push points)",
        counts.0, counts.1
    );
    println!(
        "{:>5} | {:>28} | {:>28}",
        "a0", "object frame C: range, sd, far", "trace order: range, sd, far"
    );
    for (j, a0) in actions.iter().enumerate() {
        let (r1, s1, f1) = spread(&now[j]);
        let (r0, s0, f0) = spread(&before[j]);
        println!(
            "{a0:>5.1} | {r1:>8.1} deg {s1:>6.2} deg {f1:>6.2} mm | {r0:>8.1} deg {s0:>6.2} deg {f0:>6.2} mm"
        );
    }
}
