use pmet_env::*;
fn main() {
    let name = std::env::args().nth(1).unwrap_or("disc".into());
    let len: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0.005);
    let sc = Scenario::load(&name).unwrap();
    let mut sim = Sim::new(sc, 0).unwrap();
    let (p, n) = sim.surface_point(0.0).unwrap();
    let r = sim.push(&PushRequest { point: p, direction: n, length: len, trace: true }).unwrap();
    let tr = r.trace.as_ref().unwrap();
    for i in 0..tr.t.len() {
        if i < 130 || i % 20 == 0 || tr.phase[i] == 2 && i % 5 == 0 {
            println!("{:4} ph{} t={:.4} tip=({:.5},{:.5}) enc=({:.5}) obj=({:.5},{:.5},{:.4}) fe=({:.3},{:.3}) fc=({:.3},{:.3}) acc=({:.2},{:.2}) c={} s={}", i, tr.phase[i], tr.t[i], tr.tip[i][0], tr.tip[i][1], tr.tip_enc[i][0], tr.object[i][0], tr.object[i][1], tr.object[i][2].to_degrees(), tr.force_est[i][0], tr.force_est[i][1], tr.contact_force[i][0], tr.contact_force[i][1], tr.accel[i][0], tr.accel[i][1], tr.contact[i] as u8, tr.stuck[i] as u8);
        }
    }
    println!("{:?}", (r.status, r.object_travel, r.measured_length, r.max_travel, r.start_point, r.ticks));
}
