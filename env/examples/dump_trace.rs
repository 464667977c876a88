use pmet_env::*;
fn main() {
    let mut sim = Sim::new(Scenario::load("peanut").unwrap(), 1).unwrap();
    let (s, a, r) = sim.scan().unwrap();
    let tr = sim.trace_contour(s + a * (r - 0.01), a).unwrap();
    let c = &tr.cloud;
    let mut acc = 0.0;
    let mut trav = 0.0;
    for i in 1..c.len() {
        let l = ((c[i][0] - c[i - 1][0]).powi(2) + (c[i][1] - c[i - 1][1]).powi(2)).sqrt();
        acc += l;
        trav += l;
        let d0 = ((c[i][0] - c[0][0]).powi(2) + (c[i][1] - c[0][1]).powi(2)).sqrt();
        if i % 15 == 0 || d0 < 0.01 {
            println!(
                "{i} z=({:.4},{:.4}) trav {:.1}mm d0 {:.1}mm",
                c[i][0],
                c[i][1],
                trav * 1e3,
                d0 * 1e3
            );
        }
        let _ = acc;
    }
    println!(
        "readings {} dropouts {} path {}",
        tr.readings, tr.dropouts, tr.path_length
    );
}
