//! Outline geometry: each [`Outline`] form sampled into the dense outline polygon (arcs and
//! resampled polygons at [`OUTLINE_SPACING`]), with the checks that make it a valid outline.

use super::{Outline, Scenario};
use crate::error::Result;
use crate::geometry::{sample_arcs, v2, Arc, Polygon, V2};
use std::f64::consts::{FRAC_PI_2, PI};

/// Spacing of the dense outline polygon used for collision and sensing: 1 mm.
pub const OUTLINE_SPACING: f64 = 0.001;
/// Smallest radius of curvature allowed on an outline: 10 mm (the proximity sensor cannot read
/// sharper corners).
pub const MIN_CURVATURE_RADIUS: f64 = 0.010;

/// Field path of the outline, for the errors about the outline as a whole.
const FIELD: &str = "object.outline";

impl Scenario {
    /// The dense outline (1 mm spacing) in the outline frame, validated: closed, simple,
    /// radii of curvature ≥ 10 mm, plausible size.
    pub fn outline_polygon(&self) -> Result<Polygon> {
        let poly = match &self.object.outline {
            Outline::Circle { radius } => self.circle_outline(*radius)?,
            Outline::Ellipse { semi_axes: [a, b] } => self.ellipse_outline(*a, *b)?,
            Outline::Peanut {
                left_radius,
                right_radius,
                distance,
                waist_radius,
            } => self.peanut_outline(*left_radius, *right_radius, *distance, *waist_radius)?,
            Outline::Kidney {
                spine_radius,
                end_radius,
                half_angle,
            } => self.kidney_outline(*spine_radius, *end_radius, *half_angle)?,
            Outline::Polygon { points } => self.polygon_outline(points)?,
        };
        self.check_outline(poly)
    }

    /// The circle of `radius` (m) about the origin.
    fn circle_outline(&self, radius: f64) -> Result<Polygon> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(self.err(
                "object.outline.circle.radius",
                format!("must be positive, got {radius}"),
            ));
        }
        Ok(sample_arcs(
            &[Arc {
                c: V2::zeros(),
                r: radius,
                a0: 0.0,
                sweep: 2.0 * PI,
            }],
            OUTLINE_SPACING,
        ))
    }

    /// The ellipse of semi-axes `a` along x and `b` along y (m) about the origin.
    fn ellipse_outline(&self, a: f64, b: f64) -> Result<Polygon> {
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0) {
            return Err(self.err(
                "object.outline.ellipse.semi_axes",
                format!("must be positive, got [{a}, {b}]"),
            ));
        }
        let n = 4000;
        Ok(Polygon::new(
            (0..n)
                .map(|k| {
                    let t = 2.0 * PI * k as f64 / n as f64;
                    v2(a * t.cos(), b * t.sin())
                })
                .collect(),
        )
        .resampled(OUTLINE_SPACING))
    }

    /// The peanut: lobes of radii `r1` (at −d/2) and `r2` (at +d/2) on the x axis joined by
    /// concave fillets of radius `rf` (all m).
    fn peanut_outline(&self, r1: f64, r2: f64, d: f64, rf: f64) -> Result<Polygon> {
        for (n, v) in [
            ("left_radius", r1),
            ("right_radius", r2),
            ("distance", d),
            ("waist_radius", rf),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(self.err(
                    &format!("object.outline.peanut.{n}"),
                    format!("must be positive, got {v}"),
                ));
            }
        }
        let c1 = v2(-d / 2.0, 0.0);
        let c2 = v2(d / 2.0, 0.0);
        let (a1, a2) = (r1 + rf, r2 + rf);
        let fx = (a1 * a1 - a2 * a2) / (2.0 * d);
        let fy2 = a1 * a1 - (fx + d / 2.0).powi(2);
        if fy2 <= rf * rf || d <= (r1 - r2).abs() {
            return Err(self.err(FIELD, format!("peanut lobes (radii {r1}, {r2} at distance {d}) and waist radius {rf} do not form a waist: the fillets would cross the axis or one lobe contains the other")));
        }
        let ft = v2(fx, fy2.sqrt());
        let fb = v2(fx, -fy2.sqrt());
        let ang = |p: V2, c: V2| (p.y - c.y).atan2(p.x - c.x);
        // tangent points (on the lobe, towards the fillet centre)
        let t1 = c1 + (ft - c1).normalize() * r1;
        let t2 = c2 + (ft - c2).normalize() * r2;
        let b1 = c1 + (fb - c1).normalize() * r1;
        let b2 = c2 + (fb - c2).normalize() * r2;
        Ok(sample_arcs(
            &[
                Arc::between(c2, r2, ang(b2, c2), ang(t2, c2), true),
                Arc::between(ft, rf, ang(t2, ft), ang(t1, ft), false),
                Arc::between(c1, r1, ang(t1, c1), ang(b1, c1), true),
                Arc::between(fb, rf, ang(b1, fb), ang(b2, fb), false),
            ],
            OUTLINE_SPACING,
        ))
    }

    /// The kidney: a band of half width `rc` bent along the circle of radius `rm` about the
    /// origin over ±`al` (rad) about +y, with round ends (lengths m).
    fn kidney_outline(&self, rm: f64, rc: f64, al: f64) -> Result<Polygon> {
        for (n, v) in [("spine_radius", rm), ("end_radius", rc), ("half_angle", al)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(self.err(
                    &format!("object.outline.kidney.{n}"),
                    format!("must be positive, got {v}"),
                ));
            }
        }
        if rc >= rm || al >= PI / 2.0 {
            return Err(self.err(FIELD, format!("kidney needs end_radius < spine_radius and half_angle < π/2, got end_radius {rc}, spine_radius {rm}, half_angle {al}")));
        }
        let o = V2::zeros();
        let (aright, aleft) = (FRAC_PI_2 - al, FRAC_PI_2 + al);
        let e1 = v2(rm * aleft.cos(), rm * aleft.sin());
        let e2 = v2(rm * aright.cos(), rm * aright.sin());
        Ok(sample_arcs(
            &[
                Arc::between(o, rm + rc, aright, aleft, true),
                Arc::between(e1, rc, aleft, aleft + PI, true),
                Arc::between(o, rm - rc, aleft, aright, false),
                Arc::between(e2, rc, aright + PI, aright + 2.0 * PI, true),
            ],
            OUTLINE_SPACING,
        ))
    }

    /// The explicit polygon of `points` ([x, y] in m, the last repeating the first), resampled.
    fn polygon_outline(&self, points: &[[f64; 2]]) -> Result<Polygon> {
        let field = "object.outline.polygon.points";
        if points.len() < 4 {
            return Err(self.err(field, format!("a closed outline needs at least 3 distinct points plus the closing point, got {} points", points.len())));
        }
        for (i, p) in points.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(self.err(
                    &format!("object.outline.polygon.points[{i}]"),
                    format!("must be finite, got {p:?}"),
                ));
            }
        }
        let (first, last) = (points[0], points[points.len() - 1]);
        if (first[0] - last[0]).hypot(first[1] - last[1]) > 1e-9 {
            return Err(self.err(
                field,
                format!("outline is open: the last point {last:?} must repeat the first {first:?}"),
            ));
        }
        let raw = Polygon::new(
            points[..points.len() - 1]
                .iter()
                .map(|p| v2(p[0], p[1]))
                .collect(),
        );
        if let Some((i, j)) = raw.self_intersection() {
            return Err(self.err(field, format!("outline crosses itself (edges {i} and {j})")));
        }
        Ok(raw.resampled(OUTLINE_SPACING))
    }

    /// `poly` if it is a valid outline: simple, no radius of curvature under
    /// [`MIN_CURVATURE_RADIUS`], and a size the table takes.
    fn check_outline(&self, poly: Polygon) -> Result<Polygon> {
        if let Some((i, j)) = poly.self_intersection() {
            return Err(self.err(FIELD, format!("outline crosses itself (edges {i} and {j})")));
        }
        let (rmin, at) = poly.min_curvature_radius(OUTLINE_SPACING, 2);
        if rmin < MIN_CURVATURE_RADIUS * 0.97 {
            return Err(self.err(FIELD, format!("radius of curvature {:.1} mm at ({:.4}, {:.4}) is below the 10 mm minimum (the proximity sensor cannot read sharper corners)", rmin * 1e3, at.x, at.y)));
        }
        let (lo, hi) = poly.bounds();
        let size = (hi - lo).max();
        if !(0.02..=0.25).contains(&size) {
            return Err(self.err(
                FIELD,
                format!(
                    "object size {:.1} mm is outside the table's 20–250 mm range",
                    size * 1e3
                ),
            ));
        }
        Ok(poly)
    }
}
