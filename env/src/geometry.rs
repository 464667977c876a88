//! Planar geometry in f64: poses, closed outlines (polygons), and the queries the world,
//! the sensors and the push primitive need (area moments, containment, closest point, ray and
//! disc casts, curvature).

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use wide::f64x4;

/// 2-D vector in metres (nalgebra, f64).
pub type V2 = nalgebra::Vector2<f64>;

/// Shorthand constructor.
#[inline]
pub fn v2(x: f64, y: f64) -> V2 {
    V2::new(x, y)
}

/// z-component of the cross product.
#[inline]
pub fn cross(a: V2, b: V2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `a` rotated by +90°.
#[inline]
pub fn perp(a: V2) -> V2 {
    v2(-a.y, a.x)
}

/// Rotate `v` by the rotation whose cosine and sine are `c`, `s`.
#[inline]
pub fn rotate(c: f64, s: f64, v: V2) -> V2 {
    v2(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Wrap an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % TAU;
    if a > std::f64::consts::PI {
        a -= TAU;
    } else if a <= -std::f64::consts::PI {
        a += TAU;
    }
    a
}

/// A planar pose: position (m) and orientation (rad, counter-clockwise) of a frame in the table
/// frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Orientation, radians.
    pub theta: f64,
}

impl Pose {
    /// New pose.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }
    /// Translation part.
    pub fn pos(&self) -> V2 {
        v2(self.x, self.y)
    }
    /// Map a point of this frame into the parent frame.
    pub fn apply(&self, p: V2) -> V2 {
        let (s, c) = self.theta.sin_cos();
        rotate(c, s, p) + self.pos()
    }
    /// Map a vector of this frame into the parent frame.
    pub fn apply_vec(&self, v: V2) -> V2 {
        let (s, c) = self.theta.sin_cos();
        rotate(c, s, v)
    }
    /// Map a parent-frame point into this frame.
    pub fn inverse_apply(&self, p: V2) -> V2 {
        let (s, c) = self.theta.sin_cos();
        rotate(c, -s, p - self.pos())
    }
    /// `self ∘ other` (other expressed in self).
    pub fn compose(&self, other: &Pose) -> Pose {
        let p = self.apply(other.pos());
        Pose::new(p.x, p.y, self.theta + other.theta)
    }
    /// Inverse transform.
    pub fn inverse(&self) -> Pose {
        let p = self.inverse_apply(V2::zeros());
        Pose::new(p.x, p.y, -self.theta)
    }
    /// True if all components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// Area moments of a uniform lamina.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AreaMoments {
    /// Area, m².
    pub area: f64,
    /// Centroid.
    pub centroid: V2,
    /// Polar second moment of area about the centroid, m⁴ (times density gives the inertia).
    pub polar_moment: f64,
}

/// A closed polygon, counter-clockwise, the closing edge implicit (last → first).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    /// Vertices.
    pub pts: Vec<V2>,
}

/// A hit of a ray or a swept disc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) direction, metres.
    pub t: f64,
    /// Outward unit normal of the outline at the hit.
    pub normal: V2,
    /// Index of the edge hit (edge i runs from vertex i to vertex i+1).
    pub edge: usize,
}

impl Polygon {
    /// Build from vertices; orients them counter-clockwise.
    pub fn new(mut pts: Vec<V2>) -> Self {
        if signed_area(&pts) < 0.0 {
            pts.reverse();
        }
        Polygon { pts }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.pts.len()
    }

    /// True if there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    /// Edge `i` as (start, end).
    #[inline]
    pub fn edge(&self, i: usize) -> (V2, V2) {
        let n = self.pts.len();
        (self.pts[i], self.pts[next(i, n)])
    }

    /// Perimeter, metres.
    pub fn perimeter(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                let (a, b) = self.edge(i);
                (b - a).norm()
            })
            .sum()
    }

    /// Area, centroid and polar second moment (uniform lamina).
    pub fn moments(&self) -> AreaMoments {
        let (mut a2, mut cx, mut cy, mut j) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..self.len() {
            let (p, q) = self.edge(i);
            let c = cross(p, q);
            a2 += c;
            cx += (p.x + q.x) * c;
            cy += (p.y + q.y) * c;
            j += c * (p.x * p.x + p.x * q.x + q.x * q.x + p.y * p.y + p.y * q.y + q.y * q.y);
        }
        let area = a2 / 2.0;
        let centroid = v2(cx / (6.0 * area), cy / (6.0 * area));
        // j/12 is the polar moment about the origin; shift to the centroid.
        let polar_origin = j / 12.0;
        AreaMoments {
            area,
            centroid,
            polar_moment: polar_origin - area * centroid.norm_squared(),
        }
    }

    /// The same polygon translated by `d`.
    pub fn translated(&self, d: V2) -> Polygon {
        Polygon {
            pts: self.pts.iter().map(|p| p + d).collect(),
        }
    }

    /// The polygon placed at `pose` (vertices mapped from the pose's frame to its parent).
    pub fn transformed(&self, pose: &Pose) -> Polygon {
        let (s, c) = pose.theta.sin_cos();
        self.transformed_cs(pose.pos(), c, s)
    }

    /// The polygon rotated by (c, s) then translated by `t`.
    pub fn transformed_cs(&self, t: V2, c: f64, s: f64) -> Polygon {
        Polygon {
            pts: self.pts.iter().map(|p| rotate(c, s, *p) + t).collect(),
        }
    }

    /// Point-in-polygon (even-odd rule; boundary points may go either way).
    pub fn contains(&self, p: V2) -> bool {
        let mut inside = false;
        for i in 0..self.len() {
            let (a, b) = self.edge(i);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Where the edges cross the horizontal line at `y`, for
    /// [`contains_on_row`](Self::contains_on_row): one pass over the edges serves every point
    /// of the row.
    pub fn row_crossings(&self, y: f64) -> Vec<f64> {
        (0..self.len())
            .filter_map(|i| {
                let (a, b) = self.edge(i);
                ((a.y > y) != (b.y > y)).then(|| a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x))
            })
            .collect()
    }

    /// [`contains`](Self::contains) for a point on the row whose
    /// [`row_crossings`](Self::row_crossings) are `crossings`, with the same arithmetic: the
    /// same answer, bit for bit.
    pub fn contains_on_row(crossings: &[f64], x: f64) -> bool {
        crossings.iter().filter(|&&c| x < c).count() % 2 == 1
    }

    /// Closest point of the outline to `p`: (point, distance, edge index, parameter on edge).
    pub fn closest_point(&self, p: V2) -> (V2, f64, usize, f64) {
        let (i, t, q, d2) = closest_on_closed(&self.pts, p);
        (q, d2.sqrt(), i, t)
    }

    /// Outward unit normal of edge `i`.
    pub fn edge_normal(&self, i: usize) -> V2 {
        let (a, b) = self.edge(i);
        let t = (b - a).normalize();
        v2(t.y, -t.x)
    }

    /// First intersection of the ray `o + t d` (d unit) with the outline, for t in [0, max_t].
    pub fn ray_cast(&self, o: V2, d: V2, max_t: f64) -> Option<Hit> {
        self.ray_cast_edges(0..self.len(), o, d, max_t)
    }

    /// [`ray_cast`](Self::ray_cast) over the edges `edges` only (in increasing order). With
    /// every edge that can be hit within `max_t` among them (e.g. those of
    /// [`SegmentCircles::on_ray`]), the answer is the full cast's, bit for bit.
    pub fn ray_cast_edges(
        &self,
        edges: impl IntoIterator<Item = usize>,
        o: V2,
        d: V2,
        max_t: f64,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for i in edges {
            let (a, b) = self.edge(i);
            let e = b - a;
            let den = cross(d, e);
            if den.abs() < 1e-300 {
                continue;
            }
            let ao = a - o;
            let t = cross(ao, e) / den;
            let u = cross(ao, d) / den;
            if (0.0..=1.0).contains(&u) && t >= 0.0 && t <= max_t && best.is_none_or(|h| t < h.t) {
                best = Some(Hit {
                    t,
                    normal: self.edge_normal(i),
                    edge: i,
                });
            }
        }
        best
    }

    /// First contact of a disc of radius `r` whose centre moves from `o` along unit `d`, for
    /// travel in [0, max_t]. The disc must start clear of the outline. Returns the travel at
    /// first touch and the contact normal (outward of the outline, towards the disc centre).
    pub fn disc_cast(&self, o: V2, d: V2, r: f64, max_t: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut consider = |t: f64, normal: V2, edge: usize| {
            if t >= 0.0 && t <= max_t && best.is_none_or(|h| t < h.t) {
                best = Some(Hit { t, normal, edge });
            }
        };
        for i in 0..self.len() {
            let (a, b) = self.edge(i);
            let e = b - a;
            let len = e.norm();
            if len == 0.0 {
                continue;
            }
            let tu = e / len;
            let nrm = v2(tu.y, -tu.x);
            // Faces of the capsule: the segment offset by ±r along its normal.
            for side in [1.0, -1.0] {
                let nn = nrm * side;
                let dn = d.dot(&nn);
                if dn >= 0.0 {
                    continue; // moving away from (or parallel to) this face
                }
                // distance of centre to the line along nn, minus r, divided by approach rate
                let dist = (o - a).dot(&nn) - r;
                let t = dist / -dn;
                let c = o + d * t - nn * r;
                let s = (c - a).dot(&tu);
                if (0.0..=len).contains(&s) {
                    consider(t, nn, i);
                }
            }
            // End cap at vertex a (vertex b is the next edge's a).
            let oa = o - a;
            let bq = oa.dot(&d);
            let cq = oa.norm_squared() - r * r;
            let disc = bq * bq - cq;
            if disc >= 0.0 {
                let t = -bq - disc.sqrt();
                let c = o + d * t;
                let n = (c - a) / r;
                consider(t, n, i);
            }
        }
        best
    }

    /// Resample the closed outline at (nearly) uniform arc-length spacing ≤ `spacing`.
    pub fn resampled(&self, spacing: f64) -> Polygon {
        let per = self.perimeter();
        let n = ((per / spacing).ceil() as usize).max(3);
        let step = per / n as f64;
        let mut out = Vec::with_capacity(n);
        let mut edge = 0;
        let mut acc = 0.0; // arc length at the start of `edge`
        for k in 0..n {
            let s = k as f64 * step;
            loop {
                let (a, b) = self.edge(edge);
                let l = (b - a).norm();
                if s <= acc + l || edge + 1 == self.len() {
                    let t = if l > 0.0 {
                        ((s - acc) / l).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    out.push(a + (b - a) * t);
                    break;
                }
                acc += l;
                edge += 1;
            }
        }
        Polygon { pts: out }
    }

    /// Smallest radius of curvature, estimated on a resampling at `spacing` from the circle
    /// through each vertex and its neighbours `k` samples away on both sides (chord ≈ 2 mm):
    /// returns (radius, location). Straight runs give infinity.
    pub fn min_curvature_radius(&self, spacing: f64, k: usize) -> (f64, V2) {
        let r = self.resampled(spacing);
        let n = r.len();
        let mut best = (f64::INFINITY, r.pts[0]);
        for i in 0..n {
            let a = r.pts[(i + n - k) % n];
            let b = r.pts[i];
            let c = r.pts[(i + k) % n];
            let area2 = cross(b - a, c - a).abs();
            if area2 < 1e-18 {
                continue;
            }
            let rad = (b - a).norm() * (c - b).norm() * (a - c).norm() / (2.0 * area2);
            if rad < best.0 {
                best = (rad, b);
            }
        }
        best
    }

    /// Radius of curvature at each vertex: the circle through the vertices two places either
    /// side (2 mm on a 1 mm outline); infinity where they are collinear.
    pub fn vertex_radii(&self) -> Vec<f64> {
        let n = self.len();
        (0..n)
            .map(|i| {
                let (a, b, c) = (
                    self.pts[(i + n - 2) % n],
                    self.pts[i],
                    self.pts[(i + 2) % n],
                );
                let area2 = cross(b - a, c - a).abs();
                if area2 < 1e-18 {
                    f64::INFINITY
                } else {
                    (b - a).norm() * (c - b).norm() * (a - c).norm() / (2.0 * area2)
                }
            })
            .collect()
    }

    /// Does a disc of radius `d` outside the outline touch it in one place only, wherever it
    /// touches? Checked at every vertex: the point `d` out along the vertex normal must be at
    /// least 0.99 `d` from the whole outline. That fails where a concave pocket's radius of
    /// curvature is under `d` (the disc would rest on its two sides) or where two parts of the
    /// outline come within 2 `d` of each other outside (a narrow gap). The 1 % allows the
    /// chords of a dense outline: on a concave arc of radius R with a turn α per vertex, the
    /// chords' midpoints lie R·α²/8 nearer the arc's centre than its vertices (0.35 % of R at
    /// R = 6 mm and 1 mm chords). Checking vertices only is enough for an outline as dense as
    /// the object's (1 mm against a disc of several millimetres).
    pub fn touched_once_by_disc(&self, d: f64) -> bool {
        let n = self.len();
        let circles = SegmentCircles::new(&self.pts);
        (0..n).all(|i| {
            let t = self.pts[next(i, n)] - self.pts[(i + n - 1) % n];
            let l = t.norm();
            // counter-clockwise: the outward normal is the tangent turned by −90°
            let c = self.pts[i] + v2(t.y, -t.x) * (d / l);
            l > 0.0 && closest_on_closed_pruned(&self.pts, &circles, c, i).3 >= (0.99 * d).powi(2)
        })
    }

    /// First pair of non-adjacent edges that cross, if any (O(n²); for validation).
    pub fn self_intersection(&self) -> Option<(usize, usize)> {
        let n = self.len();
        for i in 0..n {
            let (a, b) = self.edge(i);
            for j in (i + 2)..n {
                if i == 0 && j == n - 1 {
                    continue;
                }
                let (c, d) = self.edge(j);
                if segments_cross(a, b, c, d) {
                    return Some((i, j));
                }
            }
        }
        None
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (V2, V2) {
        let mut lo = v2(f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for p in &self.pts {
            lo = v2(lo.x.min(p.x), lo.y.min(p.y));
            hi = v2(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    }
}

/// Closest point to `p` on the closed polyline through `pts` (the paper's O(n) scan over the
/// segments): (segment index, parameter t ∈ [0, 1], point, squared distance).
pub fn closest_on_closed(pts: &[V2], p: V2) -> (usize, f64, V2, f64) {
    let mut best = (0, 0.0, pts[0], f64::INFINITY);
    for i in 0..pts.len() {
        let (t, q, d2) = closest_on_segment(pts, i, p);
        if d2 < best.3 {
            best = (i, t, q, d2);
        }
    }
    best
}

/// The vertex after `i < n` on a closed polyline of `n` (without an integer division: this is
/// in the inner loops of the closest-point searches and ray casts).
#[inline]
fn next(i: usize, n: usize) -> usize {
    if i + 1 == n {
        0
    } else {
        i + 1
    }
}

/// Closest point to `p` on segment `i` of the closed polyline `pts`: (parameter t ∈ [0, 1],
/// point, squared distance). The one place this arithmetic lives, so the full and the pruned
/// scans agree bit for bit.
#[inline]
fn closest_on_segment(pts: &[V2], i: usize, p: V2) -> (f64, V2, f64) {
    let a = pts[i];
    let ab = pts[next(i, pts.len())] - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = a + ab * t;
    (t, q, (p - q).norm_squared())
}

/// [`closest_on_closed`] with a pruned search: the same answer bit for bit (index, parameter,
/// point, squared distance), found faster. Segment `hint` (e.g. the answer to a nearby query)
/// bounds the distance; a segment whose bounding circle (see [`SegmentCircles`]) lies entirely
/// beyond that bound cannot hold the closest point and is not evaluated
/// ([`SegmentCircles::each_near`]); every other segment is evaluated with the full scan's
/// arithmetic, in the same order, so the first minimum wins as in the full scan.
pub fn closest_on_closed_pruned(
    pts: &[V2],
    circles: &SegmentCircles,
    p: V2,
    hint: usize,
) -> (usize, f64, V2, f64) {
    let n = pts.len();
    debug_assert_eq!(circles.n, n);
    let seg = |i: usize| closest_on_segment(pts, i, p);
    let r = seg(hint % n).2.sqrt();
    let mut best = (0, 0.0, pts[0], f64::INFINITY);
    circles.each_near(p, r, |i| {
        let (t, q, d2) = seg(i);
        if d2 < best.3 {
            best = (i, t, q, d2);
        }
    });
    best
}

/// For each segment of a closed polyline, the segments (itself included, in increasing order)
/// whose bounding circles come within `radius` of its own ([`SegmentCircles::each_near`]).
/// A closest-point query whose hinted segment lies within `radius / 2` of the point then needs
/// only the hint's list: every segment at least as close to the point as the hint has its
/// circle within that distance of the point, and so within `radius` of the hint's circle.
#[derive(Debug, Clone)]
pub struct SegmentNeighbours {
    radius: f64,
    start: Vec<usize>,
    list: Vec<usize>,
}

impl SegmentNeighbours {
    /// The lists of the closed polyline `pts`, whose circles are `circles`.
    pub fn new(pts: &[V2], circles: &SegmentCircles, radius: f64) -> SegmentNeighbours {
        let n = pts.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut list = Vec::with_capacity(6 * n);
        start.push(0);
        for h in 0..n {
            let (a, b) = (pts[h], pts[next(h, n)]);
            circles.each_near((a + b) * 0.5, radius + (b - a).norm() * 0.5, |j| {
                list.push(j)
            });
            start.push(list.len());
        }
        SegmentNeighbours {
            radius,
            start,
            list,
        }
    }

    /// [`closest_on_closed_pruned`]'s answer (the full scan's, bit for bit): over the hint's
    /// list when the hint is within `radius / 2` of `p` (with margins far above rounding),
    /// else by the pruned search.
    pub fn closest(
        &self,
        pts: &[V2],
        circles: &SegmentCircles,
        p: V2,
        hint: usize,
    ) -> (usize, f64, V2, f64) {
        let h = hint % pts.len();
        let d = closest_on_segment(pts, h, p).2.sqrt();
        let within = 2.0 * d * (1.0 + 1e-9) + 1e-12 <= self.radius;
        // (false for NaN: the pruned search)
        if !within {
            return closest_on_closed_pruned(pts, circles, p, hint);
        }
        let mut best = (0, 0.0, pts[0], f64::INFINITY);
        for &i in &self.list[self.start[h]..self.start[h + 1]] {
            let (t, q, d2) = closest_on_segment(pts, i, p);
            if d2 < best.3 {
                best = (i, t, q, d2);
            }
        }
        best
    }
}

/// Bounding circles (midpoint, half length) of the segments of a closed polyline, four
/// segments per lane group, for [`closest_on_closed_pruned`].
#[derive(Debug, Clone)]
pub struct SegmentCircles {
    n: usize,
    mx: Vec<f64x4>,
    my: Vec<f64x4>,
    half: Vec<f64x4>,
}

impl SegmentCircles {
    /// The circles of the closed polyline through `pts`.
    pub fn new(pts: &[V2]) -> SegmentCircles {
        let (mids, halves) = segment_circles(pts);
        let (mx, my): (Vec<f64>, Vec<f64>) = mids.iter().map(|m| (m.x, m.y)).unzip();
        // padding lanes sit at infinity with no length: never near (and past the last index)
        SegmentCircles {
            n: pts.len(),
            mx: lanes(&mx, f64::INFINITY),
            my: lanes(&my, f64::INFINITY),
            half: lanes(&halves, 0.0),
        }
    }

    /// Call `f` with each segment (in increasing order) whose bounding circle comes within `r`
    /// of `p`: conservatively (margins far above rounding, relative and 1 pm absolute), so
    /// that every point of every segment within `r` of `p` is on a segment passed to `f`.
    /// Four circles are tested at a time.
    #[inline]
    pub fn each_near(&self, p: V2, r: f64, mut f: impl FnMut(usize)) {
        let at = (f64x4::splat(p.x), f64x4::splat(p.y), f64x4::splat(r));
        for g in 0..self.mx.len() {
            let mut near = self.near_lanes(g, at);
            while near != 0 {
                let i = 4 * g + near.trailing_zeros() as usize;
                near &= near - 1;
                if i >= self.n {
                    return;
                }
                f(i);
            }
        }
    }

    /// The lane groups (in increasing order) holding a segment that comes within `reach` of
    /// `o` (see [`each_near`](Self::each_near)): every edge a ray from `o` can hit within
    /// `reach` is in one of them.
    pub fn groups_within(&self, o: V2, reach: f64, out: &mut Vec<usize>) {
        out.clear();
        // each_near's test a group at a time (padding lanes are never near)
        let at = (f64x4::splat(o.x), f64x4::splat(o.y), f64x4::splat(reach));
        for g in 0..self.mx.len() {
            if self.near_lanes(g, at) != 0 {
                out.push(g);
            }
        }
    }

    /// The lanes of group `g` whose circles come within `r` of `(px, py)` (all three splat),
    /// as a 4-bit mask; conservative as [`each_near`](Self::each_near) says.
    #[inline]
    fn near_lanes(&self, g: usize, (px, py, r): (f64x4, f64x4, f64x4)) -> u32 {
        let (dx, dy) = (px - self.mx[g], py - self.my[g]);
        let reach = r + self.half[g] + f64x4::splat(1e-12);
        let beyond = (dx * dx + dy * dy).simd_gt(reach * reach * f64x4::splat(1.0 + 1e-9));
        !beyond.to_bitmask() & 0b1111
    }

    /// The segments (in increasing order) of the lane groups `groups` (increasing) whose
    /// bounding circle meets the ray from `o` along unit `d` up to travel `t_max`,
    /// conservatively (margins as in [`each_near`](Self::each_near)): every segment of those
    /// groups that the ray crosses within `t_max` is among them. Four circles at a time.
    pub fn on_ray(&self, groups: &[usize], o: V2, d: V2, t_max: f64, out: &mut Vec<usize>) {
        out.clear();
        let (ox, oy) = (f64x4::splat(o.x), f64x4::splat(o.y));
        let (dx, dy) = (f64x4::splat(d.x), f64x4::splat(d.y));
        let (zero, tm) = (f64x4::splat(0.0), f64x4::splat(t_max));
        for &g in groups {
            let (wx, wy) = (self.mx[g] - ox, self.my[g] - oy);
            // the point of the ray segment nearest the circle's centre
            let s = (wx * dx + wy * dy).max(zero).min(tm);
            let (qx, qy) = (wx - s * dx, wy - s * dy);
            let reach = self.half[g] + f64x4::splat(1e-12);
            // padding lanes (at infinity) give inf or NaN here: never near
            let near = (qx * qx + qy * qy).simd_le(reach * reach * f64x4::splat(1.0 + 1e-9));
            let mut bits = near.to_bitmask() & 0b1111;
            while bits != 0 {
                let i = 4 * g + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if i < self.n {
                    out.push(i);
                }
            }
        }
    }
}

/// `v` in groups of four lanes, the last padded with `pad`.
pub(crate) fn lanes(v: &[f64], pad: f64) -> Vec<f64x4> {
    v.chunks(4)
        .map(|c| f64x4::new(std::array::from_fn(|k| c.get(k).copied().unwrap_or(pad))))
        .collect()
}

/// Midpoints and half lengths of the segments of a closed polyline.
fn segment_circles(pts: &[V2]) -> (Vec<V2>, Vec<f64>) {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            ((a + b) * 0.5, (b - a).norm() * 0.5)
        })
        .unzip()
}

fn segments_cross(a: V2, b: V2, c: V2, d: V2) -> bool {
    let d1 = cross(b - a, c - a);
    let d2 = cross(b - a, d - a);
    let d3 = cross(d - c, a - c);
    let d4 = cross(d - c, b - c);
    (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d2 != 0.0
}

/// Signed area (positive for counter-clockwise).
pub fn signed_area(pts: &[V2]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| cross(pts[i], pts[(i + 1) % n])).sum::<f64>() / 2.0
}

/// A circular arc: centre, radius, start angle and signed sweep (positive = counter-clockwise).
#[derive(Debug, Clone, Copy)]
pub struct Arc {
    /// Centre.
    pub c: V2,
    /// Radius.
    pub r: f64,
    /// Start angle, rad.
    pub a0: f64,
    /// Signed sweep, rad.
    pub sweep: f64,
}

impl Arc {
    /// Arc from `a0` to `a1` around `c`, going counter-clockwise if `ccw`.
    pub fn between(c: V2, r: f64, a0: f64, a1: f64, ccw: bool) -> Arc {
        let mut d = (a1 - a0).rem_euclid(TAU);
        if ccw {
            if d == 0.0 {
                d = TAU;
            }
        } else {
            d = -(TAU - d).rem_euclid(TAU);
            if d == 0.0 {
                d = -TAU;
            }
        }
        Arc { c, r, a0, sweep: d }
    }
}

/// Sample a tangent-continuous chain of arcs into a polygon with spacing ≤ `spacing`
/// (each arc's end point is the next arc's start and is emitted once).
pub fn sample_arcs(arcs: &[Arc], spacing: f64) -> Polygon {
    let mut pts = Vec::new();
    for arc in arcs {
        let len = arc.r * arc.sweep.abs();
        let n = ((len / spacing).ceil() as usize).max(1);
        for k in 0..n {
            let a = arc.a0 + arc.sweep * (k as f64 / n as f64);
            let (s, c) = a.sin_cos();
            pts.push(arc.c + v2(c, s) * arc.r);
        }
    }
    Polygon::new(pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A concave, uneven closed polyline of `n` vertices: a peanut-like outline (waist depth
    /// `waist`, 40 mm across) with radial jitter up to `jitter` m.
    fn jittered_peanut(s: &mut crate::rng::Stream, n: usize, waist: f64, jitter: f64) -> Vec<V2> {
        (0..n)
            .map(|k| {
                let a = TAU * k as f64 / n as f64;
                let r = 0.04 * (1.0 - waist * (2.0 * a).cos().powi(2)) + jitter * s.uniform();
                v2(r * a.cos(), 0.6 * r * a.sin())
            })
            .collect()
    }

    #[test]
    fn a_disc_touches_once_unless_a_pocket_or_a_gap_is_tighter_than_it() {
        // a disc of radius 30 mm with a smooth concave bite of radius 8 mm (joined by 4 mm
        // convex fillets): a 6 mm disc fits the bite, a 10 mm one rests on both its sides
        let (big, bite, fillet) = (0.03, 0.008, 0.004);
        // fillet centres: at distance big − fillet from the origin, bite + fillet from the
        // bite's centre (at (0, big + 0.002))
        let cb = v2(0.0, big + 0.002);
        let (r1, r2) = (big - fillet, bite + fillet);
        let y = (r1 * r1 - r2 * r2 + cb.y * cb.y) / (2.0 * cb.y);
        let x = (r1 * r1 - y * y).sqrt();
        let (fl, fr) = (v2(-x, y), v2(x, y));
        let ang = |v: V2| v.y.atan2(v.x);
        // counter-clockwise: the big circle from the left fillet round to the right one, the
        // right fillet, the bite (clockwise about its centre: concave), the left fillet
        let arcs = [
            Arc::between(v2(0.0, 0.0), big, ang(fl), ang(fr), true),
            Arc::between(fr, fillet, ang(fr), ang(cb - fr), true),
            Arc::between(cb, bite, ang(fr - cb), ang(fl - cb), false),
            Arc::between(fl, fillet, ang(cb - fl), ang(fl), true),
        ];
        let poly = sample_arcs(&arcs, 0.001);
        assert!(signed_area(&poly.pts) > 0.0 && poly.self_intersection().is_none());
        assert!(poly.touched_once_by_disc(0.006));
        assert!(poly.touched_once_by_disc(0.0079));
        assert!(!poly.touched_once_by_disc(0.0081));
        assert!(!poly.touched_once_by_disc(0.010));
        // convex outlines admit any disc
        let circle = sample_arcs(&[Arc::between(v2(0.0, 0.0), 0.02, 0.0, 0.0, true)], 0.001);
        assert!(circle.touched_once_by_disc(0.05));
        // a narrow gap: a thick ring (30 / 15 mm) cut open by a slot about 11.8 mm wide, which
        // a 2 mm disc passes and a 6 mm one bridges
        let mut c: Vec<V2> = (0..=300)
            .map(|k| {
                let a = 0.2 + (TAU - 0.4) * k as f64 / 300.0;
                v2(a.cos(), a.sin()) * 0.03
            })
            .collect();
        c.extend((0..=200).rev().map(|k| {
            let a = 0.4 + (TAU - 0.8) * k as f64 / 200.0;
            v2(a.cos(), a.sin()) * 0.015
        }));
        let ring = Polygon::new(c);
        assert!(ring.touched_once_by_disc(0.002));
        assert!(!ring.touched_once_by_disc(0.006));
    }

    #[test]
    fn pruned_and_listed_closest_points_are_the_full_scan_bit_for_bit() {
        // a concave, uneven closed polyline (a peanut-like outline with jitter)
        let mut s = crate::rng::Stream::new(5, crate::rng::Purpose::Sensors);
        let pts = jittered_peanut(&mut s, 37, 0.35, 0.002);
        let circles = SegmentCircles::new(&pts);
        // lists reaching 8 mm, so that the queries near the outline (within 4 mm of their
        // hint) use them and the others fall back
        let neighbours = SegmentNeighbours::new(&pts, &circles, 0.008);
        let far_pts: Vec<V2> = pts.iter().map(|p| p + v2(1.0, 0.0)).collect();
        let far = SegmentCircles::new(&far_pts);
        let mut listed_used = 0;
        for k in 0..4000 {
            let p = v2(s.range(-0.08, 0.08), s.range(-0.06, 0.06));
            // on-vertex and on-segment queries too (ties between neighbouring segments), and
            // queries within a few millimetres of a vertex (as cloud points are)
            let near = v2(s.range(-0.004, 0.004), s.range(-0.004, 0.004));
            let p = match k % 4 {
                0 => pts[k % pts.len()],
                1 => (pts[k % pts.len()] + pts[(k + 1) % pts.len()]) * 0.5,
                2 => pts[k % pts.len()] + near,
                _ => p,
            };
            let full = closest_on_closed(&pts, p);
            for hint in [0, k % pts.len(), full.0, (full.0 + 18) % pts.len()] {
                let pruned = closest_on_closed_pruned(&pts, &circles, p, hint);
                let listed = neighbours.closest(&pts, &circles, p, hint);
                let mut answers = vec![pruned, listed];
                // where the hint is within 4 mm, the list alone must give the answer: with the
                // circles of a polyline 1 m away the pruned search would find nothing
                if closest_on_segment(&pts, hint, p).2.sqrt() < 0.0039 {
                    answers.push(neighbours.closest(&pts, &far, p, hint));
                    listed_used += 1;
                }
                for pr in answers {
                    assert_eq!(pr.0, full.0);
                    assert_eq!(pr.1.to_bits(), full.1.to_bits());
                    assert_eq!(
                        (pr.2.x.to_bits(), pr.2.y.to_bits()),
                        (full.2.x.to_bits(), full.2.y.to_bits())
                    );
                    assert_eq!(pr.3.to_bits(), full.3.to_bits());
                }
            }
        }
        assert!(
            listed_used > 1000,
            "{listed_used} queries within 4 mm of their hint"
        );
    }

    #[test]
    fn pruned_ray_casts_are_the_full_cast_bit_for_bit() {
        // the peanut-like outline at 1 mm (as the sensor sees it), rays from around it of the
        // sensor's reach, some aimed at vertices (ties between neighbouring edges) and some
        // along an edge
        let mut s = crate::rng::Stream::new(6, crate::rng::Purpose::Sensors);
        let outline = Polygon::new(jittered_peanut(&mut s, 37, 0.35, 0.002)).resampled(0.001);
        let (n, reach) = (outline.len(), 0.046);
        let circles = SegmentCircles::new(&outline.pts);
        let (mut groups, mut cand) = (vec![], vec![]);
        let (mut hits, mut tested) = (0, 0);
        for k in 0..6000 {
            let o = v2(s.range(-0.09, 0.09), s.range(-0.07, 0.07));
            let target = match k % 3 {
                0 => outline.pts[k % n],
                1 => outline.pts[k % n] * 2.0 - outline.pts[(k + 1) % n],
                _ => v2(s.range(-0.05, 0.05), s.range(-0.04, 0.04)),
            };
            let o = if k % 7 == 0 { outline.pts[k % n] } else { o };
            let d = (target - o).normalize();
            if !d.x.is_finite() {
                continue;
            }
            let full = outline.ray_cast(o, d, reach);
            circles.groups_within(o, reach, &mut groups);
            circles.on_ray(&groups, o, d, reach, &mut cand);
            let pruned = outline.ray_cast_edges(cand.iter().copied(), o, d, reach);
            let bits = |h: Option<Hit>| h.map(|h| (h.edge, h.t.to_bits()));
            assert_eq!(bits(pruned), bits(full), "ray {k} from {o:?} along {d:?}");
            hits += full.is_some() as u32;
            tested += cand.len();
        }
        assert!(hits > 2000, "{hits} hits");
        // and the pruning prunes: a few edges per ray out of the ~90 in reach
        assert!(tested < 8 * 6000, "{tested} edges cast");
    }

    #[test]
    fn row_containment_is_contains_bit_for_bit() {
        // a concave outline at 1 mm; rows through vertices (y equal to a vertex's) included
        let mut s = crate::rng::Stream::new(7, crate::rng::Purpose::Sensors);
        let outline = Polygon::new(jittered_peanut(&mut s, 29, 0.4, 0.003)).resampled(0.001);
        let (mut inside, mut total) = (0, 0);
        for k in 0..400 {
            let y = if k % 4 == 0 {
                outline.pts[k % outline.len()].y
            } else {
                s.range(-0.03, 0.03)
            };
            let row = outline.row_crossings(y);
            for m in 0..60 {
                let x = if m % 5 == 0 {
                    row.get(m % row.len().max(1)).copied().unwrap_or(0.0)
                } else {
                    s.range(-0.05, 0.05)
                };
                let p = v2(x, y);
                assert_eq!(
                    Polygon::contains_on_row(&row, x),
                    outline.contains(p),
                    "{p:?}"
                );
                inside += outline.contains(p) as u32;
                total += 1;
            }
        }
        assert!(
            inside > total / 5 && inside < total * 4 / 5,
            "{inside} of {total}"
        );
    }

    fn circle(r: f64, n: usize) -> Polygon {
        Polygon::new(
            (0..n)
                .map(|k| {
                    let a = TAU * k as f64 / n as f64;
                    v2(r * a.cos(), r * a.sin())
                })
                .collect(),
        )
    }

    #[test]
    fn moments_of_a_square_and_a_circle() {
        let sq = Polygon::new(vec![v2(0., 0.), v2(2., 0.), v2(2., 1.), v2(0., 1.)]);
        let m = sq.moments();
        assert!((m.area - 2.0).abs() < 1e-12);
        assert!((m.centroid - v2(1.0, 0.5)).norm() < 1e-12);
        // polar moment of a b×h rectangle: b h (b² + h²) / 12
        assert!((m.polar_moment - 2.0 * 5.0 / 12.0).abs() < 1e-12);
        let c = circle(0.05, 4000);
        let m = c.moments();
        let exact = std::f64::consts::PI * 0.05f64.powi(4) / 2.0;
        assert!((m.polar_moment - exact).abs() / exact < 1e-5);
    }

    #[test]
    fn ray_and_disc_casts_on_a_square() {
        let sq = Polygon::new(vec![v2(0., 0.), v2(1., 0.), v2(1., 1.), v2(0., 1.)]);
        let h = sq.ray_cast(v2(-1.0, 0.5), v2(1.0, 0.0), 10.0).unwrap();
        assert!((h.t - 1.0).abs() < 1e-12);
        assert!((h.normal - v2(-1.0, 0.0)).norm() < 1e-12);
        let h = sq
            .disc_cast(v2(-1.0, 0.5), v2(1.0, 0.0), 0.25, 10.0)
            .unwrap();
        assert!((h.t - 0.75).abs() < 1e-12);
        // a disc grazing the corner at (0, 0) from below-left hits the vertex cap
        let h = sq
            .disc_cast(v2(-1.0, -0.2), v2(1.0, 0.0), 0.25, 10.0)
            .unwrap();
        let expect = 1.0 - (0.25f64 * 0.25 - 0.04).sqrt();
        assert!((h.t - expect).abs() < 1e-12, "{}", h.t);
        assert!(sq
            .disc_cast(v2(-1.0, -0.3), v2(1.0, 0.0), 0.25, 10.0)
            .is_none());
    }

    #[test]
    fn curvature_radius_of_circle_and_square() {
        let (r, _) = circle(0.03, 2000).min_curvature_radius(0.001, 2);
        assert!((r - 0.03).abs() < 1e-4, "{r}");
        let sq = Polygon::new(vec![v2(0., 0.), v2(0.05, 0.), v2(0.05, 0.05), v2(0., 0.05)]);
        let (r, _) = sq.min_curvature_radius(0.001, 2);
        assert!(r < 0.003, "corner radius {r}");
    }

    #[test]
    fn arcs_close_a_stadium() {
        let arcs = [
            Arc::between(v2(1.0, 0.0), 0.5, -TAU / 4.0, TAU / 4.0, true),
            Arc::between(v2(-1.0, 0.0), 0.5, TAU / 4.0, 3.0 * TAU / 4.0, true),
        ];
        let p = sample_arcs(&arcs, 0.01);
        let m = p.moments();
        // the straight sides are the closing chords between the arcs
        let exact = std::f64::consts::PI * 0.25 + 2.0;
        assert!((m.area - exact).abs() < 1e-3, "{}", m.area);
        assert!(p.self_intersection().is_none());
    }
}
