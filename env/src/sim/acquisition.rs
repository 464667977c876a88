//! Shape acquisition and localization: the side-to-side scan that finds the object, contour
//! following that builds the proximity cloud, and the fits of [`crate::perception`] on it.
//!
//! The object is still while it is scanned or traced, so none of this needs physics ticks: the
//! sensor's beam rays are cast against the outline at its current pose, and the robot clock is
//! advanced by the path length over the tracing speed. The robot knows where its sensor is only
//! through the encoders, so every cloud point carries the kinematic (quantisation) error too.

use super::Sim;
use crate::error::{PmetError, Result};
use crate::geometry::{perp, v2, Polygon, Pose, V2};
use crate::perception::{fit_shape, localize, PoseEstimate, ShapeModel};
use crate::robot::sensing::{Dropout, Proximity, Reading};
use crate::scenario::SensorConfig;
use serde::Serialize;
use std::collections::VecDeque;

/// The unit eigenvector of the larger eigenvalue of the symmetric 2 × 2 matrix
/// [[xx, xy], [xy, yy]] (its sign arbitrary), in closed form; None where every direction is
/// one (a multiple of the identity) or the entries are not finite.
fn principal_axis(xx: f64, xy: f64, yy: f64) -> Option<V2> {
    let h = 0.5 * (xx - yy);
    let l = 0.5 * (xx + yy) + h.hypot(xy);
    // (xy, l − xx) and (l − yy, xy) both solve (M − l I) v = 0: take the longer, the better
    // conditioned
    let (u, w) = (v2(xy, l - xx), v2(l - yy, xy));
    let v = if u.norm_squared() >= w.norm_squared() {
        u
    } else {
        w
    };
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

/// A proximity cloud and how it was taken.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// Cloud points in trace order (table frame, from the encoder-estimated sensor pose), m.
    pub cloud: Vec<[f64; 2]>,
    /// Where the sensor was (encoder estimate) for each point, m.
    pub sensor: Vec<[f64; 2]>,
    /// Readings taken.
    pub readings: usize,
    /// Readings that dropped out.
    pub dropouts: usize,
    /// Sensor path length, m.
    pub path_length: f64,
    /// Robot time spent, s.
    pub robot_time: f64,
}

/// The result of the initial shape acquisition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Acquisition {
    /// The cloud of the first trace.
    pub trace: Trace,
    /// The fitted model (model frame M) and where M was.
    pub model: ShapeModel,
    /// Robot time of the scan that found the object, s.
    pub scan_time: f64,
}

/// The result of a localization.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Localization {
    /// The retrace.
    pub trace: Trace,
    /// The pose estimate of M.
    pub estimate: PoseEstimate,
}

fn cp(v: &[[f64; 2]]) -> Vec<V2> {
    v.iter().map(|p| v2(p[0], p[1])).collect()
}

impl Sim {
    /// What the proximity sensor looks at now: the outline at its pose, the sensor settings
    /// and the outline's vertex radii (owned, so the sensor can borrow them while `self` moves).
    fn sensor_view(&self) -> (Polygon, SensorConfig, Vec<f64>) {
        (
            self.world().outline_world(),
            self.scenario().sensors.clone(),
            self.model().vertex_radius.clone(),
        )
    }

    /// Encoder estimate of a sensor position (FK of the quantised joint angles).
    fn encoder_position(&self, s: V2) -> V2 {
        let w = self.world();
        w.arm
            .ik_unchecked(s)
            .map(|q| w.arm.fk(w.enc.read(q)))
            .unwrap_or(s)
    }

    /// Side-to-side scan of the workspace with the sensor looking away from the robot (+y)
    /// until it sees the object. Returns the sensor position, its axis and the reading.
    pub fn scan(&mut self) -> Result<(V2, V2, f64)> {
        let t = std::time::Instant::now();
        let r = self.scan_inner();
        self.prof.sensing_ns += crate::profile::ns(t);
        r
    }

    fn scan_inner(&mut self) -> Result<(V2, V2, f64)> {
        let (outline, scfg, vr) = self.sensor_view();
        let pc = self.scenario().perception.clone();
        let t = self.scenario().table.clone();
        let r_tip = self.world().tip_radius();
        let sensor = Proximity::new(&scfg, &outline, &vr, r_tip);
        let axis = v2(0.0, 1.0);
        let (x0, x1) = (t.workspace_min[0] + r_tip, t.workspace_max[0] - r_tip);
        let mut y = t.workspace_min[1] + r_tip;
        let mut path = 0.0;
        let mut row = 0;
        let mut rng = self.sensor_stream();
        while y <= t.workspace_max[1] - r_tip {
            let n = ((x1 - x0) / pc.reading_spacing) as usize;
            for k in 0..=n {
                let f = k as f64 / n as f64;
                let x = if row % 2 == 0 {
                    x0 + (x1 - x0) * f
                } else {
                    x1 - (x1 - x0) * f
                };
                let s = v2(x, y);
                if let Reading::Hit(r) = sensor.read(s, axis, &mut rng) {
                    self.set_sensor_stream(rng);
                    self.add_robot_time(path / pc.scan_speed);
                    return Ok((s, axis, r));
                }
                path += pc.reading_spacing;
            }
            y += pc.scan_row_spacing;
            path += pc.scan_row_spacing;
            row += 1;
        }
        self.set_sensor_stream(rng);
        self.add_robot_time(path / pc.scan_speed);
        Err(PmetError::Perception(
            "the workspace scan found no object".into(),
        ))
    }

    /// Follow the contour counter-clockwise at the stand-off distance, starting with the sensor
    /// at `s0` looking along `a0` (towards the object), for one loop plus the overlap.
    /// A loop shorter than `min_path` (m) is not accepted as closed (a sensor that lost the
    /// surface and circled back).
    pub fn trace_contour(&mut self, s0: V2, a0: V2, min_path: f64) -> Result<Trace> {
        let t = std::time::Instant::now();
        let r = self.trace_contour_inner(s0, a0, min_path);
        self.prof.sensing_ns += crate::profile::ns(t);
        r
    }

    fn trace_contour_inner(&mut self, s0: V2, a0: V2, min_path: f64) -> Result<Trace> {
        let (outline, scfg, vr) = self.sensor_view();
        let pc = self.scenario().perception.clone();
        let r_tip = self.world().tip_radius();
        let sensor = Proximity::new(&scfg, &outline, &vr, r_tip);
        let mut rng = self.sensor_stream();
        let step = pc.reading_spacing;
        let (mut s, mut a) = (s0, a0.normalize());
        // about one reading per `step` over the loop and a bit
        let expected = ((min_path.max(0.3) * 1.3) / step) as usize;
        let mut tr = Trace {
            cloud: Vec::with_capacity(expected),
            sensor: Vec::with_capacity(expected),
            readings: 0,
            dropouts: 0,
            path_length: 0.0,
            robot_time: 0.0,
        };
        let mut window: VecDeque<V2> = VecDeque::new();
        let mut turned = 0.0;
        let mut lost = 0;
        let mut last_hit: Option<V2> = None;
        let mut closed = false;
        let mut start: Option<(V2, V2)> = None; // position and direction of travel
        let max_steps = (4.0 / step) as usize;
        for _ in 0..max_steps {
            tr.readings += 1;
            // the first stretch only aligns the sensor with the surface: not recorded
            let recording = tr.path_length >= pc.trace_lead_in;
            if recording && start.is_none() {
                start = Some((s, v2(a.y, -a.x)));
                turned = 0.0;
            }
            match sensor.read(s, a, &mut rng) {
                Reading::Hit(r) => {
                    let s_enc = self.encoder_position(s);
                    let z = s_enc + a * (r_tip + r);
                    if recording {
                        tr.cloud.push([z.x, z.y]);
                        tr.sensor.push([s_enc.x, s_enc.y]);
                    }
                    window.push_back(z);
                    last_hit = Some(z);
                    if window.len() > 15 {
                        window.pop_front();
                    }
                    s += a * ((r - pc.standoff).clamp(-0.003, 0.003) * 0.5);
                    lost = 0;
                }
                Reading::Dropout(d) => {
                    tr.dropouts += 1;
                    if d == Dropout::OutOfRange {
                        lost += 1;
                        if lost > 80 {
                            self.set_sensor_stream(rng);
                            return Err(PmetError::Perception(
                                "contour following lost the object".into(),
                            ));
                        }
                    }
                }
            }
            // heading: the normal of the line through the recent points, or, when the object
            // has gone out of view, look back at the last point seen (the sensor then pivots
            // around it: round a convex end, or back from a heading that overshot). The points
            // are where the encoders put them, so the sensor's position is taken from the
            // encoders too.
            let a_new = if lost > 0 {
                let s_enc = self.encoder_position(s);
                look_back(a, last_hit.map(|z| z - s_enc))
            } else {
                follow_surface(a, &window)
            };
            turned += (a.x * a_new.y - a.y * a_new.x).atan2(a.dot(&a_new));
            a = a_new;
            // closed: most of a turn of the heading since recording began, and back across the
            // start (one loop, no point taken twice)
            if let Some((p0, m0)) = start {
                if turned >= 1.5 * std::f64::consts::PI
                    && tr.path_length >= min_path
                    && (s - p0).norm() < 0.015
                    && (s - p0).dot(&m0) >= 0.0
                {
                    closed = true;
                    break;
                }
            }
            s += v2(a.y, -a.x) * step;
            tr.path_length += step;
        }
        self.set_sensor_stream(rng);
        if !closed {
            return Err(PmetError::Perception(format!(
                "contour following did not close the loop (turned {turned:.2} rad in {:.0} mm)",
                tr.path_length * 1e3
            )));
        }
        tr.robot_time = tr.path_length / pc.trace_speed;
        self.add_robot_time(tr.robot_time);
        self.park_finger(s);
        Ok(tr)
    }

    /// Find the object, trace it and fit the shape model (paper section II-A). Records the
    /// body → model transform (for scoring only) and returns the model.
    pub fn acquire(&mut self) -> Result<Acquisition> {
        let t0 = self.robot_time();
        let (s, a, r) = self.scan()?;
        let scan_time = self.robot_time() - t0;
        let standoff = self.scenario().perception.standoff;
        let start = s + a * (r - standoff);
        let mut trace = self.trace_contour(start, a, 0.0)?;
        for _ in 1..self.scenario().perception.acquisition_loops.max(1) {
            // carry on from where the last loop ended (the finger is parked there)
            let s = self.world().tip_position();
            let last = trace.cloud.len() - 1;
            let axis = (v2(trace.cloud[last][0], trace.cloud[last][1])
                - v2(trace.sensor[last][0], trace.sensor[last][1]))
            .normalize();
            let more = self.trace_contour(s, axis, 0.8 * trace.path_length)?;
            trace.cloud.extend(more.cloud);
            trace.sensor.extend(more.sensor);
            trace.readings += more.readings;
            trace.dropouts += more.dropouts;
            trace.path_length += more.path_length;
            trace.robot_time += more.robot_time;
        }
        let t = std::time::Instant::now();
        let model = fit_shape(&cp(&trace.cloud), &self.scenario().perception);
        self.prof.fit_ns += crate::profile::ns(t);
        let model = model?;
        self.set_model_frame(model.acquisition_pose);
        Ok(Acquisition {
            trace,
            model,
            scan_time,
        })
    }

    /// Retrace the contour starting near the estimated outline and fit the pose of the model
    /// frame, warm-started from `estimate` (paper section II-B).
    pub fn localize(&mut self, model: &ShapeModel, estimate: Pose) -> Result<Localization> {
        if !estimate.is_finite() {
            return Err(PmetError::arg("estimate", estimate, "must be finite"));
        }
        let ctrl = cp(&model.control_points);
        let placed: Vec<V2> = ctrl.iter().map(|p| estimate.apply(*p)).collect();
        let pc = self.scenario().perception.clone();
        let r_tip = self.world().tip_radius();
        let perimeter: f64 = (0..placed.len())
            .map(|i| (placed[(i + 1) % placed.len()] - placed[i]).norm())
            .sum();
        let min_path = 0.8 * (perimeter + std::f64::consts::TAU * (pc.standoff + r_tip));
        // Start below the estimated outline looking up; if that trace fails (the sensor lost
        // the surface), start from the left, the top, the right; finally scan for the object.
        let mut last_err = None;
        for axis in [v2(0.0, 1.0), v2(1.0, 0.0), v2(0.0, -1.0), v2(-1.0, 0.0)] {
            let extreme = placed.iter().cloned().fold(placed[0], |b, p| {
                if p.dot(&axis) < b.dot(&axis) {
                    p
                } else {
                    b
                }
            });
            let Some(start) = self.approach(extreme - axis * (pc.standoff + r_tip), axis) else {
                continue;
            };
            match self.trace_contour(start, axis, min_path) {
                Ok(trace) => {
                    let t = std::time::Instant::now();
                    let estimate = localize(&ctrl, &cp(&trace.cloud), &estimate, &pc);
                    self.prof.fit_ns += crate::profile::ns(t);
                    let estimate = estimate?;
                    return Ok(Localization { trace, estimate });
                }
                Err(e) => last_err = Some(e),
            }
        }
        let (s, a, r) = self.scan().map_err(|e| last_err.unwrap_or(e))?;
        let trace = self.trace_contour(s + a * (r - pc.standoff), a, min_path)?;
        let t = std::time::Instant::now();
        let estimate = localize(&ctrl, &cp(&trace.cloud), &estimate, &pc);
        self.prof.fit_ns += crate::profile::ns(t);
        let estimate = estimate?;
        Ok(Localization { trace, estimate })
    }

    /// Move the sensor from `s` along `axis` (up to 40 mm) until it reads the object; the start
    /// of a trace at the stand-off distance, or None.
    fn approach(&mut self, s: V2, axis: V2) -> Option<V2> {
        let t = std::time::Instant::now();
        let r = self.approach_inner(s, axis);
        self.prof.sensing_ns += crate::profile::ns(t);
        r
    }

    fn approach_inner(&mut self, mut s: V2, axis: V2) -> Option<V2> {
        let pc = self.scenario().perception.clone();
        let r_tip = self.world().tip_radius();
        let (outline, scfg, vr) = self.sensor_view();
        let sensor = Proximity::new(&scfg, &outline, &vr, r_tip);
        let mut rng = self.sensor_stream();
        let mut found = None;
        let blocked = |p: V2| outline.contains(p) || outline.closest_point(p).1 < r_tip + 0.002;
        for _ in 0..40 {
            // the finger stops before it would touch
            if blocked(s) {
                break;
            }
            if let Reading::Hit(r) = sensor.read(s, axis, &mut rng) {
                found = Some(s + axis * (r - pc.standoff));
                break;
            }
            s += axis * 0.001;
        }
        self.set_sensor_stream(rng);
        found
    }
}

/// The sensor's next heading when the object has gone out of view: towards the last point seen
/// (`back`, from the sensor's encoder position), so that it pivots around it (round a convex
/// end, or back from a heading that overshot); without one, 0.04 rad further round.
fn look_back(a: V2, back: Option<V2>) -> V2 {
    match back.filter(|v| v.norm() > 1e-6) {
        Some(back) => back.normalize(),
        None => {
            let (sn, c) = (0.04f64).sin_cos();
            v2(c * a.x - sn * a.y, sn * a.x + c * a.y)
        }
    }
}

/// The sensor's next heading while it sees the surface: 30 % of the way from `a` towards the
/// normal of the line through the recent points `window` (its principal axis, oriented along
/// the direction of travel), once there are 5 of them; `a` before.
fn follow_surface(a: V2, window: &VecDeque<V2>) -> V2 {
    if window.len() < 5 {
        return a;
    }
    let fwd = v2(a.y, -a.x);
    let m = window.iter().sum::<V2>() / window.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in window {
        let d = p - m;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let mut tau = principal_axis(sxx, sxy, syy).unwrap_or(fwd);
    if tau.dot(&fwd) < 0.0 {
        tau = -tau;
    }
    (a + (perp(tau) - a) * 0.3).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_that_finds_nothing_is_a_perception_error() {
        // rows 200 mm apart: the first passes below the object out of range, the second above
        let mut sc = crate::Scenario::load("peanut").unwrap();
        sc.perception.scan_row_spacing = 0.2;
        let mut sim = Sim::new(sc.clone(), 0).unwrap();
        let e = sim.acquire().unwrap_err();
        assert!(
            matches!(&e, PmetError::Perception(m) if m.contains("found no object")),
            "{e}"
        );
        // the task redraws the table on a perception failure, then reports the last one
        let mut task = crate::task::PushTask::new(sc, Default::default()).unwrap();
        let e = task.reset(Some(0), &Default::default()).unwrap_err();
        assert!(matches!(e, PmetError::Perception(_)), "{e}");
    }

    #[test]
    fn the_principal_axis_is_nalgebras_eigenvector() {
        let mut s = crate::rng::Stream::new(9, crate::rng::Purpose::Sensors);
        for k in 0..2000 {
            // covariances of elongated windows at every angle, and near-isotropic ones
            let (ang, major) = (s.range(0.0, 3.2), s.range(1e-6, 1e-4));
            let minor = major
                * if k % 10 == 0 {
                    s.range(0.9, 0.999)
                } else {
                    s.range(0.0, 0.3)
                };
            let (sn, c) = ang.sin_cos();
            let m = nalgebra::Matrix2::new(
                major * c * c + minor * sn * sn,
                (major - minor) * c * sn,
                (major - minor) * c * sn,
                major * sn * sn + minor * c * c,
            );
            let v = principal_axis(m[(0, 0)], m[(0, 1)], m[(1, 1)]).unwrap();
            let eig = m.symmetric_eigen();
            let i = (eig.eigenvalues[1] > eig.eigenvalues[0]) as usize;
            let e = v2(eig.eigenvectors[(0, i)], eig.eigenvectors[(1, i)]);
            assert!((v.norm() - 1.0).abs() < 1e-12);
            // the same axis up to sign; how well it is defined depends on the eigengap
            let tol = 1e-9 * major / (major - minor);
            assert!(v.perp(&e).abs() < tol, "{k}: {v:?} vs {e:?}");
            assert!(
                (v.perp(&v2(c, sn))).abs() < tol,
                "{k}: {v:?} vs angle {ang}"
            );
        }
        assert_eq!(principal_axis(2.0, 0.0, 2.0), None);
        assert_eq!(principal_axis(f64::NAN, 0.0, 1.0), None);
        let v = principal_axis(1.0, 0.0, 3.0).unwrap();
        assert_eq!((v.x.abs(), v.y.abs()), (0.0, 1.0));
    }
}
