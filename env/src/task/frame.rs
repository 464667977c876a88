//! The object frame C: a frame fixed to the object, derived from the acquired model's own
//! geometry, so that what learners see and do means the same thing in every trial.
//!
//! The model frame M of the acquisition keeps the table's axes at the moment of acquisition,
//! and its push points are numbered from wherever the contour trace happened to start, so in M
//! neither "action 0" nor "the goal is 2 cm ahead" names the same part of the object twice.
//! C fixes both:
//!
//! - **origin**: the area centroid of the model's control-point polygon;
//! - **x axis**: the principal axis of the polygon's second moment of area along which the
//!   area spreads most (the major axis);
//! - **sign**: of the two principal axes, the one with the larger normalised third moment of
//!   area (skewness) points towards its positive skew, and the frame is completed right-handed.
//!   Moments of the enclosed area are used, not of the boundary points, because the boundary
//!   points' skewness depends on where the trace put them. On `peanut` the major axis is
//!   skewed (the lobes differ in size) and decides; on `kidney` the minor axis is (the concave
//!   side), so the two lobes and the concave side are told apart.
//! - **start**: outline positions are arc-length fractions `u ∈ [0, 1)` counter-clockwise from
//!   where the positive x axis of C leaves the outline.
//!
//! A shape symmetric under a half turn (an ellipse) has no skew to tell its ends apart, and C
//! is then defined only up to a half turn; a shape without a major axis (a disc: principal
//! second moments within [`ISOTROPY`] of each other) keeps M's axes.

use crate::geometry::{cross, v2, Pose, V2};

/// Relative difference of the principal second moments, `(λ₁ − λ₂)/(λ₁ + λ₂)`, below which a
/// shape is taken to have no major axis and C keeps the axes of M. Default 0.02: a 2 % longer
/// axis (an ellipse of 1.02:1) is well above the moment noise of an acquired disc.
pub const ISOTROPY: f64 = 0.02;

/// The object frame C of one acquired model and the outline positions of its push points.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectFrame {
    /// Pose of C in the model frame M.
    pub in_model: Pose,
    /// Perimeter of the push-point polygon, m.
    pub perimeter: f64,
    /// Outline position of each push point (in the model's push-point order): the arc-length
    /// fraction from C's start, counter-clockwise, in [0, 1).
    pub positions: Vec<f64>,
    /// The push-point polygon in C, for resampling the shape.
    points_c: Vec<V2>,
    /// Arc length from C's start of each vertex of `points_c`, m.
    arc: Vec<f64>,
}

/// Area, centroid and the second and third moments of a polygon about its centroid along the
/// direction `phi` and its normal: `(area, centroid, [Ixx, Iyy, Ixy], [m30, m03])` (the third
/// moments only when `phi` is given).
fn moments(poly: &[V2], phi: Option<f64>) -> (f64, V2, [f64; 3], [f64; 2]) {
    let n = poly.len();
    let mut a = 0.0;
    let mut s = V2::zeros();
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        let t = cross(p, q) / 2.0;
        a += t;
        s += (p + q) * (t / 3.0);
    }
    let c = s / a;
    let (sn, cs) = phi.unwrap_or(0.0).sin_cos();
    let local = |p: V2| {
        let d = p - c;
        v2(cs * d.x + sn * d.y, -sn * d.x + cs * d.y)
    };
    let (mut ixx, mut iyy, mut ixy, mut m30, mut m03) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        // the triangle (centroid, p, q); exact integrals of monomials over it
        let (p, q) = (local(poly[i]), local(poly[(i + 1) % n]));
        let t = cross(p, q) / 2.0;
        ixx += t / 6.0 * (p.x * p.x + p.x * q.x + q.x * q.x);
        iyy += t / 6.0 * (p.y * p.y + p.y * q.y + q.y * q.y);
        ixy += t / 12.0 * (2.0 * p.x * p.y + p.x * q.y + q.x * p.y + 2.0 * q.x * q.y);
        m30 += t / 10.0 * (p.x.powi(3) + p.x * p.x * q.x + p.x * q.x * q.x + q.x.powi(3));
        m03 += t / 10.0 * (p.y.powi(3) + p.y * p.y * q.y + p.y * q.y * q.y + q.y.powi(3));
    }
    (a, c, [ixx, iyy, ixy], [m30, m03])
}

/// The orientation of C in M for a counter-clockwise polygon (the model's control points):
/// the major principal axis, signed by the more skewed principal axis. Returns `(origin, φ)`.
pub fn principal_frame(poly: &[V2]) -> (V2, f64) {
    let (_, c, [ixx, iyy, ixy], _) = moments(poly, None);
    let tr = ixx + iyy;
    let diff = ((ixx - iyy).powi(2) + 4.0 * ixy * ixy).sqrt();
    if tr.is_nan() || tr <= 0.0 || diff / tr < ISOTROPY {
        return (c, 0.0);
    }
    let mut phi = 0.5 * (2.0 * ixy).atan2(ixx - iyy);
    let (area, _, [l1, l2, _], [m30, m03]) = moments(poly, Some(phi));
    // skewness: the third moment over the variance to the power 3/2 (dimensionless)
    let skew = |m3: f64, l: f64| m3 / area / (l / area).powf(1.5);
    let (s1, s2) = (skew(m30, l1), skew(m03, l2));
    let dominant = if s1.abs() >= s2.abs() { s1 } else { s2 };
    if dominant < 0.0 {
        phi += std::f64::consts::PI;
    }
    (c, crate::geometry::wrap_angle(phi))
}

impl ObjectFrame {
    /// The frame of a model from its control points (counter-clockwise, frame M) and its push
    /// points (frame M, counter-clockwise along the outline).
    pub fn new(control_points: &[[f64; 2]], push_points: &[[f64; 2]]) -> ObjectFrame {
        let poly: Vec<V2> = control_points.iter().map(|p| v2(p[0], p[1])).collect();
        let (origin, phi) = principal_frame(&poly);
        let in_model = Pose::new(origin.x, origin.y, phi);
        let pc: Vec<V2> = push_points
            .iter()
            .map(|p| in_model.inverse_apply(v2(p[0], p[1])))
            .collect();
        let n = pc.len();
        // where the +x axis of C leaves the outline: the crossing of y = 0 from below with the
        // largest x
        let mut start = (0usize, 0.0f64, f64::NEG_INFINITY); // (segment, t, x)
        for i in 0..n {
            let (a, b) = (pc[i], pc[(i + 1) % n]);
            if a.y < 0.0 && b.y >= 0.0 {
                let t = -a.y / (b.y - a.y);
                let x = a.x + t * (b.x - a.x);
                if x > start.2 {
                    start = (i, t, x);
                }
            }
        }
        let seg = |i: usize| (pc[(i + 1) % n] - pc[i]).norm();
        let perimeter: f64 = (0..n).map(seg).sum();
        // arc length of each push point measured from the start point, in [0, perimeter)
        let (s0, t0, _) = start;
        let mut arc = vec![0.0; n];
        let mut acc = (1.0 - t0) * seg(s0);
        for j in 1..=n {
            let k = (s0 + j) % n;
            arc[k] = if j == n { acc.min(perimeter) } else { acc };
            acc += seg(k);
        }
        if t0 == 0.0 {
            arc[s0] = 0.0; // the start lies on a push point
        }
        let positions = arc
            .iter()
            .map(|s| {
                let u = s / perimeter;
                if u >= 1.0 {
                    0.0
                } else {
                    u
                }
            })
            .collect();
        ObjectFrame {
            in_model,
            perimeter,
            positions,
            points_c: pc,
            arc,
        }
    }

    /// The push point nearest (along the outline, wrapping round) to the outline position `u`
    /// (any real; taken modulo 1). Ties go to the lower index.
    pub fn nearest_push_point(&self, u: f64) -> usize {
        let u = u.rem_euclid(1.0);
        let mut best = (0usize, f64::INFINITY);
        for (k, &p) in self.positions.iter().enumerate() {
            let d = (p - u).abs();
            let d = d.min(1.0 - d);
            if d < best.1 {
                best = (k, d);
            }
        }
        best.0
    }

    /// A pose of M expressed as the pose of C (`pose_m ∘ C`).
    pub fn to_c(&self, pose_m: &Pose) -> Pose {
        pose_m.compose(&self.in_model)
    }

    /// A pose of C expressed as the pose of M.
    pub fn to_m(&self, pose_c: &Pose) -> Pose {
        pose_c.compose(&self.in_model.inverse())
    }

    /// `n` points of the outline (the push-point polygon) in C at outline positions `j / n`,
    /// `j = 0..n`, from C's start, counter-clockwise.
    pub fn resample(&self, n: usize) -> Vec<V2> {
        let m = self.points_c.len();
        // vertices in arc order from the start
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&a, &b| self.arc[a].total_cmp(&self.arc[b]));
        let (first, last) = (order[0], order[m - 1]);
        // the start point itself lies on the segment from the last vertex back to the first
        let gap = self.perimeter - self.arc[last] + self.arc[first];
        let start = if gap > 0.0 {
            let t = (self.perimeter - self.arc[last]) / gap;
            self.points_c[last] + (self.points_c[first] - self.points_c[last]) * t
        } else {
            self.points_c[first]
        };
        let mut verts: Vec<(f64, V2)> = vec![(0.0, start)];
        verts.extend(order.iter().map(|&k| (self.arc[k], self.points_c[k])));
        verts.push((self.perimeter, start));
        let mut out = Vec::with_capacity(n);
        let mut i = 0;
        for j in 0..n {
            let s = j as f64 / n as f64 * self.perimeter;
            while i + 2 < verts.len() && verts[i + 1].0 <= s {
                i += 1;
            }
            let (sa, a) = verts[i];
            let (sb, b) = verts[i + 1];
            let t = if sb > sa { (s - sa) / (sb - sa) } else { 0.0 };
            out.push(a + (b - a) * t);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn ellipse(a: f64, b: f64, n: usize, rot: f64, off: V2, start: usize) -> Vec<V2> {
        let (s, c) = rot.sin_cos();
        (0..n)
            .map(|i| {
                let t = 2.0 * PI * ((i + start) % n) as f64 / n as f64;
                let p = v2(a * t.cos(), b * t.sin());
                v2(c * p.x - s * p.y, s * p.x + c * p.y) + off
            })
            .collect()
    }

    #[test]
    fn moments_of_a_rectangle_are_analytic() {
        // 0.04 × 0.02 rectangle centred at (0.01, -0.02): area 8e-4, Ixx = b h³/12 …
        let (w, h) = (0.04, 0.02);
        let c = v2(0.01, -0.02);
        let r = vec![
            c + v2(-w / 2.0, -h / 2.0),
            c + v2(w / 2.0, -h / 2.0),
            c + v2(w / 2.0, h / 2.0),
            c + v2(-w / 2.0, h / 2.0),
        ];
        let (a, cc, [ixx, iyy, ixy], [m30, m03]) = moments(&r, Some(0.0));
        assert!((a - w * h).abs() < 1e-15);
        assert!((cc - c).norm() < 1e-15);
        assert!((ixx - h * w.powi(3) / 12.0).abs() < 1e-18);
        assert!((iyy - w * h.powi(3) / 12.0).abs() < 1e-18);
        assert!(ixy.abs() < 1e-18 && m30.abs() < 1e-20 && m03.abs() < 1e-20);
    }

    #[test]
    fn third_moment_of_a_triangle_is_analytic() {
        // right triangle (0,0), (L,0), (0,H): about its centroid x̄ = L/3, ∫(x − x̄)³ dA =
        // H L⁴ / 270 (the density of x along the base is H(1 − x/L)).
        let (l, h) = (0.06, 0.03);
        let t = vec![v2(0.0, 0.0), v2(l, 0.0), v2(0.0, h)];
        let (_, c, _, [m30, _]) = moments(&t, Some(0.0));
        assert!((c - v2(l / 3.0, h / 3.0)).norm() < 1e-15);
        let exact = h * l.powi(4) / 270.0;
        assert!(
            (m30 - exact).abs() < 1e-12 * exact.abs().max(1e-30),
            "{m30} vs {exact}"
        );
    }

    #[test]
    fn the_frame_follows_the_object_not_the_trace() {
        // An egg (skewed along its major axis) placed at two rotations with the trace starting
        // at different vertices: C turns with the object and its start lands on the same place.
        let egg = |rot: f64, start: usize| -> Vec<V2> {
            let (s, c) = rot.sin_cos();
            (0..120)
                .map(|i| {
                    let t = 2.0 * PI * ((i + start) % 120) as f64 / 120.0;
                    let r = if t.cos() > 0.0 { 0.03 } else { 0.045 }; // the blunt end towards −x
                    let p = v2(r * t.cos(), 0.02 * t.sin());
                    v2(c * p.x - s * p.y, s * p.x + c * p.y)
                })
                .collect()
        };
        let pts = |v: &[V2]| v.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
        let f0 = ObjectFrame::new(&pts(&egg(0.0, 0)), &pts(&egg(0.0, 0)));
        for (rot, start) in [(0.3, 17), (-0.25, 60), (2.0, 99)] {
            let e = egg(rot, start);
            let f = ObjectFrame::new(&pts(&e), &pts(&e));
            assert!(
                crate::geometry::wrap_angle(f.in_model.theta - f0.in_model.theta - rot).abs()
                    < 1e-9
            );
            // the same outline position names the same physical vertex
            for u in [0.0, 0.1, 0.37, 0.8] {
                let k0 = f0.nearest_push_point(u);
                let k = f.nearest_push_point(u);
                assert_eq!((k0 + 120 - start) % 120, k % 120, "u {u}, rot {rot}");
            }
        }
        // the long half (−x of the egg) is the positive skew: C's +x points along it, and the
        // start (u = 0) lies on its tip, 45 mm less the centroid's shift of 6.37 mm from the
        // egg's origin (two half-ellipses of semi-axes a₁ = 30, a₂ = 45 mm: x̄ = 4(a₁ − a₂)/3π)
        assert!(
            (f0.in_model.theta.abs() - PI).abs() < 1e-9,
            "{}",
            f0.in_model.theta
        );
        let xbar = 4.0 * (0.03 - 0.045) / (3.0 * PI);
        let s = f0.resample(4);
        assert!(
            (s[0] - v2(0.045 + xbar, 0.0)).norm() < 2e-4,
            "{:?} {xbar}",
            s[0]
        );
    }

    #[test]
    fn positions_round_trip_and_poses_convert() {
        let e = ellipse(0.05, 0.03, 90, 0.4, v2(0.002, -0.001), 13);
        let pts: Vec<[f64; 2]> = e.iter().map(|p| [p.x, p.y]).collect();
        let f = ObjectFrame::new(&pts, &pts);
        assert!((f.in_model.theta.rem_euclid(PI) - 0.4).abs() < 1e-9);
        for (k, &u) in f.positions.iter().enumerate() {
            assert!((0.0..1.0).contains(&u));
            assert_eq!(f.nearest_push_point(u), k);
            assert_eq!(f.nearest_push_point(u + 1.0), k);
        }
        let p = Pose::new(0.1, -0.05, 0.7);
        let back = f.to_m(&f.to_c(&p));
        assert!((back.pos() - p.pos()).norm() < 1e-15);
        assert!((back.theta - p.theta).abs() < 1e-15);
        // resampled points lie on the outline and go counter-clockwise from the +x axis
        let r = f.resample(40);
        assert_eq!(r.len(), 40);
        assert!(r[0].y.abs() < 1e-12 && r[0].x > 0.0);
        assert!(r[10].y > 0.0);
        let perim: f64 = (0..40).map(|i| (r[(i + 1) % 40] - r[i]).norm()).sum();
        assert!((perim - f.perimeter).abs() < 0.01 * f.perimeter);
    }

    #[test]
    fn a_disc_keeps_the_axes_of_m() {
        let d = ellipse(0.04, 0.04, 100, 0.0, V2::zeros(), 31);
        let pts: Vec<[f64; 2]> = d.iter().map(|p| [p.x, p.y]).collect();
        let f = ObjectFrame::new(&pts, &pts);
        assert_eq!(f.in_model.theta, 0.0);
    }
}
