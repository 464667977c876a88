//! Times 20 mm pushes on a scenario: `cargo run --release --example bench_push -- peanut 200`.
//! `PRED=0.0001` overrides the speculative contact distance (`physics.contact_prediction`, m).
use pmet_env::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).cloned().unwrap_or("peanut".into());
    let n: usize = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(100);
    let mut sc = Scenario::load(&name).unwrap();
    if let Ok(v) = std::env::var("PRED") {
        sc.physics.contact_prediction = v.parse().expect("PRED: a distance in m");
    }
    let mut sim = Sim::new(sc, 0).unwrap();
    let start = sim.object_pose();
    let (mut ticks, t0) = (0, std::time::Instant::now());
    for k in 0..n {
        sim.set_object_pose(start).unwrap();
        let (p, d) = sim.surface_point((0.1 + 0.37 * k as f64) % 1.0).unwrap();
        ticks += sim
            .push(&PushRequest {
                point: p,
                direction: d,
                length: 0.02,
                trace: false,
            })
            .unwrap()
            .ticks;
    }
    let el = t0.elapsed().as_secs_f64();
    println!(
        "{name}: {n} pushes of 20 mm, {:.2} ms each, {} ticks each, {:.2} us per tick",
        el / n as f64 * 1e3,
        ticks / n as u64,
        el / ticks as f64 * 1e6
    );
}
