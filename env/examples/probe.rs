use pmet_env::geometry::v2;
use pmet_env::*;
fn main() {
    let name = std::env::args().nth(1).unwrap_or("disc".into());
    let sc = Scenario::load(&name).unwrap();
    let mut sim = Sim::new(sc, 0).unwrap();
    let m = sim.model();
    println!(
        "cells {} mass {} I {:.3e} cop {:?} mean_mu {:.3}",
        m.cells.len(),
        m.mass,
        m.inertia,
        m.cells.centre_of_pressure(),
        m.cells.mean_mu()
    );
    for (u, len) in [
        (0.0, 0.02),
        (0.1, 0.02),
        (0.25, 0.002),
        (0.25, 0.001),
        (0.5, 0.005),
    ] {
        let (p, n) = sim.surface_point(u).unwrap();
        let t = std::time::Instant::now();
        let r = sim
            .push(&PushRequest {
                point: p,
                direction: n,
                length: len,
                trace: false,
            })
            .unwrap();
        let el = t.elapsed();
        println!("u={u} len={:.1}mm status={:?} travel obj {:.3}mm meas {:.3} max {:.3} dth {:.3}deg dbody {:?} ticks {} steps {} robot {:.3}s wall {:?} F {:?}",
            len*1e3, r.status, r.object_travel*1e3, r.measured_length*1e3, r.max_travel*1e3, r.delta_table[2].to_degrees(), r.delta_body.map(|x| (x*1e5).round()/1e2), r.ticks, r.physics_steps, r.robot_time, el, r.force_est);
        let _ = v2(0.0, 0.0);
    }
    println!("pose {:?}", sim.object_pose());
}
