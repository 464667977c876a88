use pmet_env::geometry::v2;
use pmet_env::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).cloned().unwrap_or("disc".into());
    let len: f64 = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.005);
    let u: f64 = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let tilt: f64 = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let every: usize = a.get(5).map(|s| s.parse().unwrap()).unwrap_or(1);
    let sc = Scenario::load(&name).unwrap();
    let mut sim = Sim::new(sc, 11).unwrap();
    let (p, n) = sim.surface_point(u).unwrap();
    let (s, c) = f64::sin_cos(tilt);
    let d = v2(c * n.x - s * n.y, s * n.x + c * n.y);
    let r = sim
        .push(&PushRequest {
            point: p,
            direction: d,
            length: len,
            trace: true,
        })
        .unwrap();
    let tr = r.trace.as_ref().unwrap();
    for i in (0..tr.t.len()).step_by(every) {
        println!("{:4} ph{} t={:.4} tip=({:.5},{:.5}) obj=({:.5},{:.5},{:.4}) fe=({:.3},{:.3}) fc=({:.3},{:.3}) acc=({:.2},{:.2}) c={} s={}", i, tr.phase[i], tr.t[i], tr.tip[i][0], tr.tip[i][1], tr.object[i][0], tr.object[i][1], tr.object[i][2].to_degrees(), tr.force_est[i][0], tr.force_est[i][1], tr.contact_force[i][0], tr.contact_force[i][1], tr.accel[i][0], tr.accel[i][1], tr.contact[i] as u8, tr.stuck[i] as u8);
    }
    println!(
        "{:?} {}",
        (
            r.status,
            r.object_travel,
            r.measured_length,
            r.max_travel,
            r.start_point,
            r.ticks
        ),
        r.detail
    );
}
