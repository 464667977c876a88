use pmet_env::geometry::{v2, Polygon, V2};
use pmet_env::perception::outline_error;
use pmet_env::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a.get(1).cloned().unwrap_or("peanut".into());
    let seeds: u64 = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(3);
    for seed in 0..seeds {
        let mut v: serde_json::Value =
            serde_json::from_str(&Scenario::load(&name).unwrap().to_json()).unwrap();
        for kv in a.iter().skip(3) {
            let (k, val) = kv.split_once('=').unwrap();
            let (sec, f) = k.split_once('.').unwrap();
            v[sec][f] = serde_json::json!(val.parse::<f64>().unwrap());
        }
        let mut sim =
            Sim::new(Scenario::from_json(&v.to_string(), "probe").unwrap(), seed).unwrap();
        let t = std::time::Instant::now();
        let acq = match sim.acquire() {
            Ok(x) => x,
            Err(e) => {
                println!("seed {seed}: {e}");
                continue;
            }
        };
        let el = t.elapsed();
        let t1 = std::time::Instant::now();
        let _ = pmet_env::perception::fit_shape(
            &acq.trace
                .cloud
                .iter()
                .map(|p| v2(p[0], p[1]))
                .collect::<Vec<_>>(),
            &sim.scenario().perception,
        );
        let fit_t = t1.elapsed();
        let truth = sim.outline_world();
        let m = &acq.model;
        let fit: Vec<V2> = m
            .control_points
            .iter()
            .map(|p| m.acquisition_pose.apply(v2(p[0], p[1])))
            .collect();
        let (mean, max) = outline_error(&truth.pts, &fit);
        let chord = truth.resampled(0.01);
        let (cm, cx) = outline_error(&truth.pts, &chord.pts);
        let tm = sim.true_model_pose().unwrap();
        println!("seed {seed}: {} pts ({} dropouts), {} ctrl, fit mean {:.3} max {:.3} mm (chord {:.3}/{:.3}), resid {:.3} mm, M err ({:.3},{:.3}) mm, {:?}",
            acq.trace.cloud.len(), acq.trace.dropouts, m.control_points.len(), mean*1e3, max*1e3, cm*1e3, cx*1e3, m.residual_rms*1e3,
            (tm.x - m.acquisition_pose.x)*1e3, (tm.y-m.acquisition_pose.y)*1e3, (el, fit_t, m.evaluations));
        // localization at a few poses
        let ctrl_true = sim.true_model_pose().unwrap();
        let _ = ctrl_true;
        let mut errs = vec![];
        let t = std::time::Instant::now();
        for k in 0..10 {
            let f = k as f64 / 10.0;
            sim.set_object_pose(Pose::new(
                0.02 * (f * 7.0).sin(),
                0.02 * (f * 5.0).cos(),
                0.7 * (f * 3.0).sin(),
            ))
            .unwrap();
            let tp = sim.true_model_pose().unwrap();
            let init = Pose::new(tp.x + 0.003, tp.y - 0.002, tp.theta + 0.05);
            match sim.localize(m, init) {
                Ok(l) => errs.push((
                    (l.estimate.pose.x - tp.x).hypot(l.estimate.pose.y - tp.y) * 1e3,
                    (l.estimate.pose.theta - tp.theta).to_degrees(),
                    l.estimate.residual_rms * 1e3,
                )),
                Err(e) => println!("  loc {k}: {e}"),
            }
        }
        let el = t.elapsed() / 10;
        let _ = Polygon::new(vec![]);
        println!(
            "  loc errors (mm, deg, resid mm): {:?}  {:?}/loc",
            errs.iter()
                .map(|e| (
                    format!("{:.3}", e.0),
                    format!("{:.3}", e.1),
                    format!("{:.2}", e.2)
                ))
                .collect::<Vec<_>>(),
            el
        );
    }
}
