//! Physics checks of the table: analytic expectations (symmetry, Mason's voting theorem,
//! Coulomb stopping), invariance to the numerical settings, and reproducibility.

use pmet_env::geometry::{cross, v2, V2};
use pmet_env::{Pose, PushRequest, PushResult, PushStatus, Scenario, Sim};
use serde_json::Value;

fn scenario_with(name: &str, edit: impl FnOnce(&mut Value)) -> Scenario {
    let sc = Scenario::load(name).unwrap();
    let mut v: Value = serde_json::from_str(&sc.to_json()).unwrap();
    edit(&mut v);
    Scenario::from_json(&v.to_string(), name).unwrap()
}

fn push_at(sim: &mut Sim, u: f64, tilt: f64, length: f64, trace: bool) -> PushResult {
    let (p, n) = sim.surface_point(u).unwrap();
    let (s, c) = tilt.sin_cos();
    let d = v2(c * n.x - s * n.y, s * n.x + c * n.y);
    sim.push(&PushRequest {
        point: p,
        direction: d,
        length,
        trace,
    })
    .unwrap()
}

#[test]
fn disc_pushed_through_its_centre_translates_straight() {
    let mut sim = Sim::new(Scenario::load("disc").unwrap(), 3).unwrap();
    for u in [0.0, 0.25, 0.5, 0.75] {
        sim.set_object_pose(Pose::new(0.0, 0.0, 0.0)).unwrap();
        let r = push_at(&mut sim, u, 0.0, 0.015, false);
        assert_eq!(r.status, PushStatus::Ok, "{}", r.detail);
        let d = v2(r.direction[0], r.direction[1]);
        let dp = v2(r.delta_table[0], r.delta_table[1]);
        let lateral = cross(d, dp);
        assert!(
            r.delta_table[2].abs().to_degrees() < 0.05,
            "u={u}: rotation {:.4} deg",
            r.delta_table[2].to_degrees()
        );
        assert!(
            lateral.abs() < 2e-5,
            "u={u}: lateral drift {:.4} mm",
            lateral * 1e3
        );
        // the disc moves (at least) the commanded length along the push
        assert!(
            dp.dot(&d) > 0.015 && dp.dot(&d) < 0.0155,
            "travel {}",
            dp.dot(&d)
        );
    }
}

/// Mason's voting theorem: the two edges of the friction cone and the push direction each
/// vote for a rotation sense by the side of the centre of friction they pass; when all three
/// agree, the object turns that way.
#[test]
fn rotation_sense_follows_masons_voting_theorem() {
    for name in ["disc", "ellipse", "peanut"] {
        let sc = Scenario::load(name).unwrap();
        let mu_c = sc.object.finger_friction;
        let mut sim = Sim::new(sc, 11).unwrap();
        let mut checked = 0;
        for k in 0..16 {
            for tilt in [-0.2f64, 0.0, 0.2] {
                sim.set_object_pose(Pose::new(0.0, 0.0, 0.0)).unwrap();
                let (p, n) = sim.surface_point(k as f64 / 16.0).unwrap();
                let (s, c) = tilt.sin_cos();
                let d = v2(c * n.x - s * n.y, s * n.x + c * n.y);
                let m = sim.model();
                let f = sim.friction_forces();
                let fs: f64 = f.iter().sum();
                let cof = v2(
                    m.cells.x.iter().zip(f).map(|(x, fi)| x * fi).sum::<f64>() / fs,
                    m.cells.y.iter().zip(f).map(|(y, fi)| y * fi).sum::<f64>() / fs,
                );
                // object at the identity pose: body frame = table frame
                let a = mu_c.atan();
                let vote = |e: V2| cross(p - cof, e);
                let rot = |v: V2, t: f64| {
                    v2(t.cos() * v.x - t.sin() * v.y, t.sin() * v.x + t.cos() * v.y)
                };
                let votes = [vote(d), vote(rot(n, a)), vote(rot(n, -a))];
                // majority of the three votes; only clear cases (every lever arm above 1 mm,
                // the deciding one above 3 mm)
                let sense: f64 = votes.iter().map(|v| v.signum()).sum::<f64>().signum();
                let deciding = votes
                    .iter()
                    .filter(|v| v.signum() == sense)
                    .map(|v| v.abs())
                    .fold(f64::INFINITY, f64::min);
                if votes.iter().any(|v| v.abs() < 0.001) || deciding < 0.003 {
                    continue;
                }
                let r = sim
                    .push(&PushRequest {
                        point: p,
                        direction: d,
                        length: 0.008,
                        trace: false,
                    })
                    .unwrap();
                assert_eq!(r.status, PushStatus::Ok, "{name} k={k}: {}", r.detail);
                assert_eq!(
                    r.delta_table[2].signum(),
                    sense,
                    "{name} k={k} tilt={tilt}: rotation {:.3} deg against the votes {votes:?}",
                    r.delta_table[2].to_degrees()
                );
                checked += 1;
            }
        }
        assert!(checked >= 6, "{name}: only {checked} clear cases");
    }
}

#[test]
fn object_stops_within_milliseconds_of_losing_contact_and_never_creeps() {
    for name in ["disc", "peanut", "kidney"] {
        let mut sim = Sim::new(Scenario::load(name).unwrap(), 5).unwrap();
        let r = push_at(&mut sim, 0.1, 0.0, 0.01, true);
        assert_eq!(r.status, PushStatus::Ok);
        let tr = r.trace.as_ref().unwrap();
        let last_contact = tr.contact.iter().rposition(|c| *c).unwrap();
        let rest = (last_contact..tr.t.len())
            .find(|&i| tr.stuck[i])
            .expect("object comes to rest");
        let ms = (tr.t[rest] - tr.t[last_contact]) * 1e3;
        // Coulomb deceleration from 20 mm/s at mu g ≈ 3 m/s² takes about 7 ms
        assert!(
            ms <= 15.0,
            "{name}: still sliding {ms:.1} ms after contact ended"
        );
        let before = sim.object_pose();
        sim.idle(1.0).unwrap();
        let after = sim.object_pose();
        assert_eq!(before, after, "{name}: the resting object crept");
    }
}

#[test]
fn cell_pitch_3mm_vs_5mm_changes_rotation_by_well_under_half_a_degree() {
    for name in ["peanut", "kidney", "ellipse"] {
        let mut worst: f64 = 0.0;
        for u in [0.05, 0.3, 0.55, 0.8] {
            let mut d = vec![];
            for pitch in [0.003, 0.005] {
                let sc = scenario_with(name, |v| {
                    v["object"]["support"]["cell_pitch"] = pitch.into()
                });
                let mut sim = Sim::new(sc, 2).unwrap();
                let r = push_at(&mut sim, u, 0.0, 0.01, false);
                assert_eq!(r.status, PushStatus::Ok);
                d.push(r.delta_table);
            }
            worst = worst.max((d[0][2] - d[1][2]).abs().to_degrees());
        }
        assert!(
            worst < 0.3,
            "{name}: pitch changes rotation by {worst:.3} deg"
        );
    }
}

#[test]
fn the_default_tick_agrees_with_a_four_times_finer_one() {
    let dt0 = Scenario::load("disc").unwrap().physics.control_dt;
    for name in ["disc", "peanut"] {
        for u in [0.1, 0.6] {
            let mut d = vec![];
            for dt in [dt0, dt0 / 4.0] {
                let sc = scenario_with(name, |v| v["physics"]["control_dt"] = dt.into());
                let mut sim = Sim::new(sc, 4).unwrap();
                let r = push_at(&mut sim, u, 0.0, 0.01, false);
                assert_eq!(r.status, PushStatus::Ok);
                d.push(r.delta_table);
            }
            let dpos = (d[0][0] - d[1][0]).hypot(d[0][1] - d[1][1]);
            let dth = (d[0][2] - d[1][2]).abs().to_degrees();
            assert!(
                dpos < 1e-4 && dth < 0.3,
                "{name} u={u}: {:.3} mm, {dth:.3} deg",
                dpos * 1e3
            );
        }
    }
}

#[test]
fn the_single_finger_contact_agrees_with_parrys_per_segment_contacts() {
    // the single closest-point contact (`physics.finger_contact = "single"`) against parry's
    // own ball-polyline manifolds (one per segment near the ball) on the same pushes, the
    // waist of the peanut and the concave side of the kidney included
    let (mut worst_pos, mut worst_deg) = (0.0f64, 0.0f64);
    for name in ["peanut", "kidney", "ellipse", "peanut-sticky-small"] {
        for (u, tilt) in [
            (0.1, 0.0),
            (0.25, 0.0),
            (0.45, 0.0),
            (0.6, 0.3),
            (0.75, -0.3),
        ] {
            let mut d = vec![];
            for contact in ["single", "per_segment"] {
                let sc = scenario_with(name, |v| v["physics"]["finger_contact"] = contact.into());
                let mut sim = Sim::new(sc, 4).unwrap();
                assert_eq!(sim.world().single_contact(), contact == "single", "{name}");
                let r = push_at(&mut sim, u, tilt, 0.01, false);
                assert_eq!(r.status, PushStatus::Ok, "{name} u={u} {contact}");
                d.push(r.delta_table);
            }
            worst_pos = worst_pos.max((d[0][0] - d[1][0]).hypot(d[0][1] - d[1][1]));
            worst_deg = worst_deg.max((d[0][2] - d[1][2]).abs().to_degrees());
        }
    }
    // each agrees with the quasi-static reference within 0.05 mm (tests/test_oracle.py); the
    // pushes turn the object by up to 12°, and the two differ by about 1 % of that at most;
    // they do differ (the single contact is in use: with parry's contacts in both runs the
    // outcomes would be the same bits)
    eprintln!(
        "single vs per-segment contact: {:.4} mm, {worst_deg:.4} deg",
        worst_pos * 1e3
    );
    assert!(worst_pos > 0.0 && worst_deg > 0.0);
    assert!(
        worst_pos < 1.5e-4 && worst_deg < 0.25,
        "{:.4} mm, {worst_deg:.4} deg",
        worst_pos * 1e3
    );
    // a fingertip of 30 mm radius, above the 25 mm radius of the peanut's concave waist, would
    // rest on both of its sides: such a table keeps the per-segment contacts
    let sc = scenario_with("peanut", |v| v["finger"]["tip_radius"] = 0.03.into());
    assert!(!Sim::new(sc, 4).unwrap().world().single_contact());
}

#[test]
fn sticky_foot_side_changes_the_rotation_of_the_same_push() {
    // push the waist from above, straight down through the middle of the peanut
    let mut rot = vec![];
    for name in ["peanut-sticky-small", "peanut-sticky-large"] {
        let mut sim = Sim::new(Scenario::load(name).unwrap(), 0).unwrap();
        let com = sim.model().com_in_outline;
        // the waist point at x = 0 of the outline frame, on top
        let top = sim
            .outline_world()
            .ray_cast(v2(-com.x, 0.1), v2(0.0, -1.0), 1.0)
            .unwrap();
        let p = v2(-com.x, 0.1 - top.t);
        let r = sim
            .push(&PushRequest {
                point: p,
                direction: v2(0.0, -1.0),
                length: 0.01,
                trace: false,
            })
            .unwrap();
        assert_eq!(r.status, PushStatus::Ok);
        rot.push(r.delta_table[2].to_degrees());
    }
    // the object pivots about the sticky lobe: opposite senses
    assert!(
        rot[0] * rot[1] < 0.0 && (rot[0] - rot[1]).abs() > 3.0,
        "rotations {rot:?} deg"
    );
}

#[test]
fn same_scenario_and_seed_give_bit_identical_pushes() {
    let run = |seed| {
        let mut sim = Sim::new(Scenario::load("peanut").unwrap(), seed).unwrap();
        (0..4)
            .map(|k| {
                serde_json::to_string(&push_at(&mut sim, 0.2 * k as f64, 0.0, 0.006, true)).unwrap()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(9), run(9));
    assert_ne!(
        run(9),
        run(10),
        "the seed must matter (imperfection and per-push variation)"
    );
}

#[test]
fn pushes_that_cannot_happen_report_why() {
    let mut sim = Sim::new(Scenario::load("disc").unwrap(), 0).unwrap();
    // a line that misses the object
    let r = sim
        .push(&PushRequest {
            point: v2(0.0, 0.08),
            direction: v2(1.0, 0.0),
            length: 0.01,
            trace: false,
        })
        .unwrap();
    assert_eq!(r.status, PushStatus::NoContact);
    assert!(!r.contact_found && r.ticks == 0);
    // a line starting beyond the workspace
    let r = sim
        .push(&PushRequest {
            point: v2(0.16, 0.0),
            direction: v2(-1.0, 0.0),
            length: 0.01,
            trace: false,
        })
        .unwrap();
    assert_eq!(r.status, PushStatus::OutOfWorkspace);
    assert_eq!(r.pose_after, r.pose_before);
    // bad arguments are errors naming the argument
    for (req, field) in [
        (
            PushRequest {
                point: v2(f64::NAN, 0.0),
                direction: v2(1.0, 0.0),
                length: 0.01,
                trace: false,
            },
            "point",
        ),
        (
            PushRequest {
                point: v2(0.0, 0.0),
                direction: v2(0.0, 0.0),
                length: 0.01,
                trace: false,
            },
            "direction",
        ),
        (
            PushRequest {
                point: v2(0.0, 0.0),
                direction: v2(1.0, 0.0),
                length: -1.0,
                trace: false,
            },
            "length",
        ),
    ] {
        let e = sim.push(&req).unwrap_err().to_string();
        assert!(e.contains(&format!("`{field}`")), "{e}");
    }
    // and the table still works
    assert_eq!(
        push_at(&mut sim, 0.0, 0.0, 0.005, false).status,
        PushStatus::Ok
    );
}

#[test]
fn bad_scenarios_name_the_field() {
    let base: Value = serde_json::from_str(&Scenario::load("peanut").unwrap().to_json()).unwrap();
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|v| v["object"]["colour"] = "red".into()),
            "object.colour",
        ),
        (
            Box::new(|v| v["object"]["mass"] = (-0.1).into()),
            "object.mass",
        ),
        (
            Box::new(|v| v["object"]["support"]["regions"] = Value::Array(vec![])),
            "object.support.regions",
        ),
        (
            Box::new(
                |v| v["object"]["outline"] = serde_json::json!({"polygon": {"points": [[0.0, 0.0], [0.05, 0.0], [0.05, 0.05]]}}),
            ),
            "object.outline.polygon.points",
        ),
        (
            Box::new(|v| v["physics"]["control_dt"] = 0.5.into()),
            "physics.control_dt",
        ),
        (
            Box::new(|v| v["physics"]["friction_epsilon"] = 1e-200.into()),
            "physics.friction_epsilon",
        ),
        (
            Box::new(|v| v["object"]["support"]["regions"][0]["mu"] = 0.0.into()),
            "object.support.regions[0].mu",
        ),
    ];
    for (edit, field) in cases {
        let mut v = base.clone();
        edit(&mut v);
        let e = Scenario::from_json(&v.to_string(), "edited")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("`{field}`")),
            "expected field {field} in: {e}"
        );
    }
    // an open polygon is named as such
    let mut v = base.clone();
    v["object"]["outline"] = serde_json::json!({"polygon": {"points": [[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]]}});
    let e = Scenario::from_json(&v.to_string(), "edited")
        .unwrap_err()
        .to_string();
    assert!(e.contains("open"), "{e}");
    // a square polygon (closed) is rejected for its corners
    v["object"]["outline"] = serde_json::json!({"polygon": {"points": [[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05], [0.0, 0.0]]}});
    let e = Scenario::from_json(&v.to_string(), "edited")
        .unwrap_err()
        .to_string();
    assert!(e.contains("curvature"), "{e}");
}

#[test]
fn shipped_scenarios_are_plausible() {
    for name in Scenario::shipped_names() {
        let sc = Scenario::load(name).unwrap();
        let sim = Sim::new(sc.clone(), 0).unwrap();
        let m = sim.model();
        let (lo, hi) = m.outline.bounds();
        let len = (hi - lo).max();
        assert!((0.07..=0.125).contains(&len), "{name}: length {len}");
        assert!((0.1..=0.3).contains(&m.mass), "{name}: mass {}", m.mass);
        assert!(
            (100..=600).contains(&m.cells.len()),
            "{name}: {} cells",
            m.cells.len()
        );
        let w: f64 = m.cells.load.iter().sum();
        assert!(
            (w - m.mass * sc.physics.gravity).abs() < 1e-9,
            "{name}: loads sum to the weight"
        );
        assert!(
            m.cells.centre_of_pressure().norm() < 1e-9,
            "{name}: centre of pressure under the COM"
        );
        assert!(
            (sc.task.goal_size - 0.04).abs() < 1e-12
                && (sc.task.goal_angle_range - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
    }
}
