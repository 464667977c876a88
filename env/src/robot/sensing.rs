//! The proximity sensor on the fingertip: beam rays cast against the outline at its current
//! pose, with noise, dropouts and the corner and grazing rules. It knows nothing of the robot
//! or the task; the procedures that move the sensor ([`crate::sim::acquisition`]) own it.

use crate::geometry::{v2, Polygon, V2};
use crate::rng::Stream;
use crate::scenario::SensorConfig;
use serde::Serialize;

/// Why a proximity reading gave no distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dropout {
    /// Nothing within range in the beam.
    OutOfRange,
    /// Surfaces in the beam were met at grazing incidence.
    Grazing,
    /// Surfaces in the beam were too sharply curved (corners).
    Corner,
    /// The sensor dropped the reading (random).
    Random,
}

/// One proximity reading: the distance from the tip surface along the sensor axis, or why none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Reading {
    /// Distance, m.
    Hit(f64),
    /// No reading.
    Dropout(Dropout),
}

/// The proximity sensor on the fingertip: the distance along its axis plus truncated-normal
/// noise centred on the true distance. No reading out of range, at grazing incidence, or when
/// a corner (radius below `corner_radius`) lies anywhere in the beam (5 rays across
/// ±`proximity_beam`); random dropouts at `dropout_rate`.
pub struct Proximity<'a> {
    /// Settings.
    pub cfg: &'a SensorConfig,
    /// Outline at its current pose.
    pub outline: &'a Polygon,
    /// Radius of curvature at each outline vertex.
    pub vertex_radius: &'a [f64],
    /// Tip radius (the sensor sits at the tip centre and reports from the tip surface).
    pub tip_radius: f64,
    bounds: (V2, V2),
    /// Bounding circles of the outline's edges, in lane groups of four.
    circles: crate::geometry::SegmentCircles,
    /// Made in `read`, reused between readings.
    near: std::cell::RefCell<Near>,
    /// Per edge: does a hit on it spoil the reading (a vertex radius below `corner_radius`)?
    corner: Vec<bool>,
    /// Cosine and sine of the four off-axis rays' angles.
    beam: [(f64, f64); 4],
}

/// The lane groups of edges within `reach + NEAR_MARGIN` of the point where the list was
/// made (reused while the sensor stays within `NEAR_MARGIN` of it: a superset of the edges in
/// reach, in increasing order, gives the same casts), those within `INNER * reach +
/// NEAR_MARGIN`, whether any of the first is a corner edge, and the edges whose bounding
/// circles a ray meets (a buffer).
#[derive(Default)]
struct Near {
    at: Option<V2>,
    groups: Vec<usize>,
    inner: Vec<usize>,
    corner: bool,
    on_ray: Vec<usize>,
}

/// The inner list's radius as a fraction of the reach: a hit within it is nearer than any
/// edge outside it, so the outer list is only searched when the inner one has no such hit.
/// While tracing, hits come at about the tip radius plus the 10 mm stand-off: well inside.
const INNER: f64 = 0.5;

/// How far the sensor may move before its list of nearby edges is made again, m. 10 mm: a
/// smaller margin remakes the lists on many readings, a larger one makes them longer and the
/// ray casts pay for it; 10 mm is the cheaper of 5, 10 and 20 mm for a whole env step
/// (docs/performance.md#a-step). Any margin gives the same readings.
const NEAR_MARGIN: f64 = 0.01;

impl<'a> Proximity<'a> {
    /// A sensor looking at `outline`.
    pub fn new(
        cfg: &'a SensorConfig,
        outline: &'a Polygon,
        vertex_radius: &'a [f64],
        tip_radius: f64,
    ) -> Self {
        let bounds = outline.bounds();
        let n = outline.len();
        let corner = (0..n)
            .map(|e| vertex_radius[e].min(vertex_radius[(e + 1) % n]) < cfg.corner_radius)
            .collect();
        let beam = [-2i32, -1, 1, 2].map(|k| {
            let (s, c) = (cfg.proximity_beam * k as f64 / 2.0).sin_cos();
            (c, s)
        });
        Proximity {
            cfg,
            outline,
            vertex_radius,
            tip_radius,
            bounds,
            circles: crate::geometry::SegmentCircles::new(&outline.pts),
            near: std::cell::RefCell::new(Near::default()),
            corner,
            beam,
        }
    }

    /// Read from a sensor at `origin` looking along unit `axis`.
    pub fn read(&self, origin: V2, axis: V2, rng: &mut Stream) -> Reading {
        let reach = self.tip_radius + self.cfg.proximity_range;
        // cheap rejection: the outline's box must be within reach of the beam
        let (lo, hi) = self.bounds;
        let nearest = v2(origin.x.clamp(lo.x, hi.x), origin.y.clamp(lo.y, hi.y));
        if (nearest - origin).norm() > reach {
            return Reading::Dropout(Dropout::OutOfRange);
        }
        // The distance is taken along the axis (the centre of the spot, so the noise stays
        // centred on the outline); the rest of the beam only spoils a reading when a corner
        // lies in it.
        // every ray of the beam starts at `origin` and ends within `reach`: only the edges in
        // reach can be hit (the casts over them, or over any superset, equal the full casts)
        let mut near = self.near.borrow_mut();
        let near = &mut *near;
        if near.at.is_none_or(|c| {
            let d = (origin - c).norm();
            d.is_nan() || d > NEAR_MARGIN * (1.0 - 1e-9)
        }) {
            self.circles
                .groups_within(origin, reach + NEAR_MARGIN, &mut near.groups);
            self.circles
                .groups_within(origin, INNER * reach + NEAR_MARGIN, &mut near.inner);
            let n = self.corner.len();
            near.corner = near
                .groups
                .iter()
                .any(|&g| (4 * g..(4 * g + 4).min(n)).any(|e| self.corner[e]));
            near.at = Some(origin);
        }
        // only the edges whose bounding circles the ray meets can be hit: casting over them
        // (in increasing order) is the full cast, bit for bit. First over the inner list up to
        // its radius: a hit there is nearer than any hit on an edge outside it (every point of
        // those is further away), and every edge with a hit as near is in the inner list.
        let mut cast = |dir: V2| {
            let inner = INNER * reach;
            self.circles
                .on_ray(&near.inner, origin, dir, inner, &mut near.on_ray);
            let hit = self
                .outline
                .ray_cast_edges(near.on_ray.iter().copied(), origin, dir, inner);
            if hit.is_some() {
                return hit;
            }
            self.circles
                .on_ray(&near.groups, origin, dir, reach, &mut near.on_ray);
            self.outline
                .ray_cast_edges(near.on_ray.iter().copied(), origin, dir, reach)
        };
        let Some(hit) = cast(axis) else {
            return Reading::Dropout(Dropout::OutOfRange);
        };
        if axis.dot(&hit.normal).abs() < self.cfg.grazing_angle.cos() {
            return Reading::Dropout(Dropout::Grazing);
        }
        // the off-axis rays can only find a corner if one is in reach
        if self.corner[hit.edge] {
            return Reading::Dropout(Dropout::Corner);
        }
        if near.corner {
            for (c, s) in self.beam {
                let dir = v2(c * axis.x - s * axis.y, s * axis.x + c * axis.y);
                if cast(dir).is_some_and(|h| self.corner[h.edge]) {
                    return Reading::Dropout(Dropout::Corner);
                }
            }
        }
        let t = hit.t;
        if rng.uniform() < self.cfg.dropout_rate {
            return Reading::Dropout(Dropout::Random);
        }
        let sd = self.cfg.proximity_noise;
        let bound = self.cfg.proximity_noise_bound;
        let mut noise = 0.0;
        if sd > 0.0 {
            // truncated normal by rejection (bounded: at most ±bound)
            for _ in 0..64 {
                noise = sd * rng.normal();
                if noise.abs() <= bound {
                    break;
                }
                noise = 0.0;
            }
        }
        Reading::Hit((t - self.tip_radius + noise).max(0.0))
    }
}
