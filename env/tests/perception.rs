//! Perception checks: the proximity sensor against geometry, shape acquisition and localization
//! accuracy against the true outline, determinism and error reporting.

use pmet_env::geometry::{v2, Polygon, Pose, V2};
use pmet_env::perception::{localize, outline_error, PerceptionConfig};
use pmet_env::rng::{Purpose, Stream};
use pmet_env::robot::sensing::{Dropout, Proximity, Reading};
use pmet_env::scenario::SensorConfig;
use pmet_env::{Scenario, Sim};

fn noiseless() -> SensorConfig {
    SensorConfig {
        proximity_noise: 0.0,
        dropout_rate: 0.0,
        ..SensorConfig::default()
    }
}

#[test]
fn proximity_reads_the_distance_and_drops_out_where_it_should() {
    // a 100 mm square outline at 1 mm: flat faces, 90° corners
    let sq =
        Polygon::new(vec![v2(0.0, 0.0), v2(0.1, 0.0), v2(0.1, 0.1), v2(0.0, 0.1)]).resampled(0.001);
    let radius = sq.vertex_radii();
    let cfg = noiseless();
    let mut rng = Stream::new(0, Purpose::Sensors);
    let r_tip = 0.006;
    // facing the middle of the bottom face from 16 mm below the surface: 10 mm from the tip
    let p = Proximity::new(&cfg, &sq, &radius, r_tip);
    match p.read(v2(0.05, -0.016), v2(0.0, 1.0), &mut rng) {
        Reading::Hit(d) => assert!((d - 0.010).abs() < 1e-12, "{d}"),
        r => panic!("{r:?}"),
    }
    // out of range
    assert_eq!(
        p.read(v2(0.05, -0.2), v2(0.0, 1.0), &mut rng),
        Reading::Dropout(Dropout::OutOfRange)
    );
    // grazing: axis 80° from the face normal
    let a = 80f64.to_radians();
    assert_eq!(
        p.read(v2(0.05, -0.002), v2(a.sin(), a.cos()), &mut rng),
        Reading::Dropout(Dropout::Grazing)
    );
    // a corner in the beam spoils the reading; 10 mm further along the face it reads again
    assert_eq!(
        p.read(v2(0.003, -0.02), v2(0.0, 1.0), &mut rng),
        Reading::Dropout(Dropout::Corner)
    );
    assert!(matches!(
        p.read(v2(0.013, -0.016), v2(0.0, 1.0), &mut rng),
        Reading::Hit(_)
    ));
    let flat_radius = vec![1.0; sq.len()];
    // noise is bounded and centred
    let cfg = SensorConfig {
        dropout_rate: 0.0,
        ..SensorConfig::default()
    };
    let p = Proximity::new(&cfg, &sq, &flat_radius, r_tip);
    let d: Vec<f64> = (0..4000)
        .map(|_| match p.read(v2(0.05, -0.016), v2(0.0, 1.0), &mut rng) {
            Reading::Hit(d) => d - 0.010,
            r => panic!("{r:?}"),
        })
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    assert!(mean.abs() < 5e-5, "noise mean {mean}");
    assert!(d
        .iter()
        .all(|e| e.abs() <= cfg.proximity_noise_bound + 1e-12));
}

#[test]
fn a_sensor_reused_along_a_path_reads_what_a_fresh_one_reads() {
    // The reused sensor keeps its list of nearby edges while it moves less than 5 mm; a fresh
    // sensor per reading builds it each time: the readings (and the noise draws) must agree.
    // A 100 mm square at 1 mm: faces and corners, circled 1 mm per reading at up to the
    // sensor's range from the surface (where an edge list kept too long would miss edges).
    let sq =
        Polygon::new(vec![v2(0.0, 0.0), v2(0.1, 0.0), v2(0.1, 0.1), v2(0.0, 0.1)]).resampled(0.001);
    let radius = sq.vertex_radii();
    let cfg = SensorConfig::default();
    let r_tip = 0.006;
    let reused = Proximity::new(&cfg, &sq, &radius, r_tip);
    let (mut ra, mut rb) = (
        Stream::new(3, Purpose::Sensors),
        Stream::new(3, Purpose::Sensors),
    );
    let mut path = Stream::new(4, Purpose::Task);
    let centre = v2(0.05, 0.05);
    let (mut hits, mut corners) = (0, 0);
    let (mut ang, mut dist) = (0.0f64, 0.08f64);
    for k in 0..4000 {
        // move about 1 mm around the square, with a jump now and then, looking roughly at the
        // centre
        ang += if k % 397 == 0 {
            path.range(-1.0, 1.0)
        } else {
            0.001 / dist
        };
        dist = (dist + path.range(-0.001, 0.001)).clamp(0.06, 0.095);
        let s = centre + v2(ang.cos(), ang.sin()) * dist;
        let a = ang + std::f64::consts::PI + path.range(-0.3, 0.3);
        let axis = v2(a.cos(), a.sin());
        let fresh = Proximity::new(&cfg, &sq, &radius, r_tip);
        let (x, y) = (reused.read(s, axis, &mut ra), fresh.read(s, axis, &mut rb));
        assert_eq!(x, y, "reading {k} at {s:?}");
        hits += matches!(x, Reading::Hit(_)) as u32;
        corners += (x == Reading::Dropout(Dropout::Corner)) as u32;
    }
    assert!(
        hits > 1000 && corners > 100,
        "{hits} hits, {corners} corner dropouts"
    );
}

#[test]
fn proximity_readings_are_the_full_ray_cast_bit_for_bit() {
    // The sensor searches a few nearby edges (near the sensor first, then the rest of its
    // reach); the reference casts the axis ray over every edge of the outline. Noiseless:
    // a hit must read the reference distance exactly, out of range exactly where the
    // reference misses. Sensor positions from touching the surface to beyond the range.
    let mut s = Stream::new(8, Purpose::Task);
    let outline = Polygon::new(
        (0..41)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 41.0;
                let r = 0.05 * (1.0 - 0.35 * (2.0 * a).cos().powi(2));
                v2(r * a.cos(), 0.6 * r * a.sin())
            })
            .collect(),
    )
    .resampled(0.001);
    let radius = vec![1.0; outline.len()]; // no corners: every non-grazing hit reads
    let cfg = SensorConfig {
        grazing_angle: std::f64::consts::FRAC_PI_2,
        ..noiseless()
    };
    let r_tip = 0.006;
    let reach = r_tip + cfg.proximity_range;
    let sensor = Proximity::new(&cfg, &outline, &radius, r_tip);
    let mut rng = Stream::new(8, Purpose::Sensors);
    let (mut near, mut far, mut misses) = (0, 0, 0);
    for k in 0..6000 {
        let u = s.range(0.0, std::f64::consts::TAU);
        let at = v2(0.05 * u.cos(), 0.03 * u.sin());
        let out = s.range(-0.005, 0.07);
        let o = at * (1.0 + out / at.norm());
        // look roughly back at the object, sometimes well off
        let spread = if k % 3 == 0 { 1.2 } else { 0.3 };
        let a = (at - o).y.atan2((at - o).x) + s.range(-spread, spread);
        let axis = v2(a.cos(), a.sin());
        let full = outline.ray_cast(o, axis, reach);
        match (sensor.read(o, axis, &mut rng), full) {
            (Reading::Hit(d), Some(h)) => {
                assert_eq!(d.to_bits(), (h.t - r_tip).max(0.0).to_bits(), "{k}");
                if h.t > 0.5 * reach {
                    far += 1;
                } else {
                    near += 1;
                }
            }
            (Reading::Dropout(Dropout::OutOfRange), None) => misses += 1,
            (r, h) => panic!("{k}: read {r:?}, full cast {h:?}"),
        }
    }
    assert!(
        near > 1000 && far > 500 && misses > 500,
        "{near} near, {far} far, {misses} misses"
    );
}

fn model_points(m: &pmet_env::perception::ShapeModel) -> Vec<V2> {
    m.control_points.iter().map(|p| v2(p[0], p[1])).collect()
}

#[test]
fn acquired_shapes_match_the_true_outlines() {
    for name in Scenario::shipped_names() {
        for seed in 0..2 {
            let mut sim = Sim::new(Scenario::load(name).unwrap(), seed).unwrap();
            let acq = sim.acquire().unwrap();
            let m = &acq.model;
            let fit: Vec<V2> = model_points(m)
                .iter()
                .map(|p| m.acquisition_pose.apply(*p))
                .collect();
            let (mean, max) = outline_error(&sim.outline_world().pts, &fit);
            assert!(
                mean < 0.0006 && max < 0.002,
                "{name} seed {seed}: mean {:.3} mm, max {:.3} mm",
                mean * 1e3,
                max * 1e3
            );
            assert_eq!(m.push_points.len(), m.push_normals.len());
            // push points about 3 mm apart around the whole outline
            let per = fit
                .iter()
                .zip(fit.iter().cycle().skip(1))
                .map(|(a, b)| (b - a).norm())
                .sum::<f64>();
            let spacing = per / m.push_points.len() as f64;
            assert!(
                (0.0025..0.0035).contains(&spacing),
                "{name}: push point spacing {spacing}"
            );
            // the model frame is where the acquisition put it
            assert_eq!(sim.true_model_pose().unwrap(), m.acquisition_pose);
        }
    }
}

#[test]
fn acquisitions_from_random_start_poses_trace_the_whole_outline() {
    // Start poses drawn as the task draws them. The contour follower used to turn the wrong
    // way when it lost the surface after its heading overshot at a lobe's end: it then
    // traced part of the outline backwards (or from inside), and the fitted model cut across
    // the waist (1.5 % of `peanut` starts, e.g. table seeds 223 and 285 here, with model
    // perimeters of 370 and 446 mm against 259; `--example bench_acquire` counts them on every
    // shipped scenario over 1000 starts).
    for (name, starts) in [("peanut", 300), ("kidney", 300), ("ellipse", 50)] {
        let sc = Scenario::load(name).unwrap();
        let mut rng = Stream::new(0, Purpose::Task);
        for seed in 0..starts {
            let start = sc.task.draw_start(&mut rng);
            let mut sim = Sim::new(sc.clone(), seed).unwrap();
            sim.set_object_pose(start).unwrap();
            let m = sim.acquire().unwrap().model;
            let fit: Vec<V2> = model_points(&m)
                .iter()
                .map(|p| m.acquisition_pose.apply(*p))
                .collect();
            let truth = sim.outline_world();
            let (mean, max) = outline_error(&truth.pts, &fit);
            let per = Polygon::new(fit).perimeter();
            assert!(
                mean < 0.0006 && max < 0.003 && (per / truth.perimeter() - 1.0).abs() < 0.06,
                "{name} seed {seed}: mean {:.3} mm, max {:.3} mm, perimeter {:.1} mm of {:.1}",
                mean * 1e3,
                max * 1e3,
                per * 1e3,
                truth.perimeter() * 1e3
            );
        }
    }
}

#[test]
fn localization_is_accurate_over_random_goal_poses() {
    for name in ["peanut", "kidney", "ellipse"] {
        let mut sim = Sim::new(Scenario::load(name).unwrap(), 1).unwrap();
        let acq = sim.acquire().unwrap();
        let mut rng = Stream::new(5, Purpose::Task);
        let (mut sp, mut st) = (0.0, 0.0);
        let n = 25;
        for _ in 0..n {
            let pose = Pose::new(
                rng.range(-0.02, 0.02),
                rng.range(-0.02, 0.02),
                rng.range(-0.78, 0.78),
            );
            sim.set_object_pose(pose).unwrap();
            let truth = sim.true_model_pose().unwrap();
            let init = Pose::new(
                truth.x + rng.range(-0.005, 0.005),
                truth.y + rng.range(-0.005, 0.005),
                truth.theta + rng.range(-0.08, 0.08),
            );
            let est = sim.localize(&acq.model, init).unwrap().estimate;
            sp += (est.pose.x - truth.x).powi(2) + (est.pose.y - truth.y).powi(2);
            st += (est.pose.theta - truth.theta).powi(2);
        }
        let (rms_p, rms_t) = ((sp / n as f64).sqrt(), (st / n as f64).sqrt().to_degrees());
        assert!(
            rms_p < 0.0003 && rms_t < 0.3,
            "{name}: RMS {:.3} mm, {rms_t:.3} deg",
            rms_p * 1e3
        );
    }
}

#[test]
fn acquisition_is_deterministic_per_seed() {
    let run = |seed| {
        let mut sim = Sim::new(Scenario::load("kidney").unwrap(), seed).unwrap();
        serde_json::to_string(&sim.acquire().unwrap()).unwrap()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn a_wrong_model_is_reported_not_accepted() {
    let mut sim = Sim::new(Scenario::load("peanut").unwrap(), 0).unwrap();
    let acq = sim.acquire().unwrap();
    let cloud: Vec<V2> = acq.trace.cloud.iter().map(|p| v2(p[0], p[1])).collect();
    // a 30 mm circle where the 99 mm peanut is
    let circle: Vec<V2> = (0..30)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 30.0;
            v2(0.03 * a.cos(), 0.03 * a.sin())
        })
        .collect();
    let e = localize(
        &circle,
        &cloud,
        &acq.model.acquisition_pose,
        &PerceptionConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("explains the cloud badly"), "{e}");
    // and a far-off estimate of the right model gets the object back (retrace finds it)
    let est = sim
        .localize(
            &acq.model,
            Pose::new(
                acq.model.acquisition_pose.x + 0.01,
                acq.model.acquisition_pose.y,
                0.1,
            ),
        )
        .unwrap();
    let truth = sim.true_model_pose().unwrap();
    assert!(
        (est.estimate.pose.x - truth.x).abs() < 5e-4
            && (est.estimate.pose.theta - truth.theta).abs() < 0.01
    );
}
