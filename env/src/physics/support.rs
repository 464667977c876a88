//! The object model and its support cells: body-frame outline, mass properties, and the grid of
//! support cells with their normal loads and friction coefficients.

use crate::error::{PmetError, Result};
use crate::geometry::{v2, Polygon, V2};
use crate::rng::{Purpose, Stream};
use crate::scenario::{MuField, PressureModel, RegionShape, Scenario};

/// The rigid object in its body frame (origin at the centre of mass).
#[derive(Debug, Clone)]
pub struct ObjectModel {
    /// Dense outline (1 mm), body frame, counter-clockwise.
    pub outline: Polygon,
    /// Centre of mass in the scenario's outline frame (body = outline − com).
    pub com_in_outline: V2,
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia about the centre of mass, kg·m² (uniform lamina).
    pub inertia: f64,
    /// Support cells.
    pub cells: SupportCells,
    /// Radius of curvature of the outline at each vertex (circle through the vertices 2 mm
    /// either side), m.
    pub vertex_radius: Vec<f64>,
}

impl ObjectModel {
    /// Build from a validated scenario and its seed-free support cells (as
    /// [`SupportCells::grid`] makes them, which validation keeps); `seed` draws the surface
    /// imperfection.
    pub fn build(sc: &Scenario, cells: &SupportCells, seed: u64) -> Result<ObjectModel> {
        let poly = sc.outline_polygon()?;
        let m = poly.moments();
        let outline = poly.translated(-m.centroid);
        let mass = sc.object.mass;
        let vertex_radius = outline.vertex_radii();
        Ok(ObjectModel {
            outline,
            com_in_outline: m.centroid,
            mass,
            inertia: mass * m.polar_moment / m.area,
            cells: cells.with_imperfection(sc, seed),
            vertex_radius,
        })
    }
}

/// The frame note of the support-region errors.
const REGION_FRAME: &str = "regions are given in the outline frame (that of `object.outline`), \
     while `support_cells()` reports the body frame (origin at the centre of mass)";

/// Does a support region share area with the outline (both in the outline frame)? A footprint
/// always does; a circle does if its centre is inside or the outline comes within its radius;
/// a rectangle does if an outline edge meets it or it lies inside the outline.
fn region_meets_outline(shape: &RegionShape, poly: &Polygon) -> bool {
    match shape {
        RegionShape::Footprint => true,
        RegionShape::Circle { center, radius } => {
            let c = v2(center[0], center[1]);
            poly.contains(c) || poly.closest_point(c).1 <= *radius
        }
        RegionShape::Rectangle { min, max } => {
            let (lo, hi) = (v2(min[0], min[1]), v2(max[0], max[1]));
            poly.contains(lo)
                || (0..poly.len()).any(|i| {
                    let (a, b) = poly.edge(i);
                    segment_meets_box(a, b, lo, hi)
                })
        }
    }
}

/// Does the segment `a`–`b` meet the closed axis-aligned box `lo`–`hi`? (Liang–Barsky
/// clipping of the segment's parameter range to each slab.)
fn segment_meets_box(a: V2, b: V2, lo: V2, hi: V2) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q, l, h) in [(a.x, d.x, lo.x, hi.x), (a.y, d.y, lo.y, hi.y)] {
        if q == 0.0 {
            if p < l || p > h {
                return false;
            }
        } else {
            let (u, v) = ((l - p) / q, (h - p) / q);
            let (u, v) = if u <= v { (u, v) } else { (v, u) };
            t0 = t0.max(u);
            t1 = t1.min(v);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Support cells in the body frame. Structure of arrays for the friction loop.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportCells {
    /// Cell x, body frame, m.
    pub x: Vec<f64>,
    /// Cell y, body frame, m.
    pub y: Vec<f64>,
    /// Normal load on the cell, N (sums to m·g).
    pub load: Vec<f64>,
    /// Friction coefficient of the cell (region value × imperfection), dimensionless.
    pub mu: Vec<f64>,
    /// Index of the region that set the cell's coefficient.
    pub region: Vec<u16>,
    /// Grid pitch, m.
    pub pitch: f64,
}

/// The support cells of `sc`'s regions on a grid of its pitch aligned on the centre of mass
/// `com` (so symmetric objects get symmetric cells), without loads, and each cell's area
/// fraction of its grid square. Each grid square is sampled 4×4; a cell is made for every
/// region owning part of the square, at the centroid of its part, weighted by the part's area
/// fraction. Cells thus follow region boundaries closely and results converge with the pitch.
/// An error if a region other than the footprint extends outside the outline.
fn grid_cells(sc: &Scenario, poly: &Polygon, com: V2) -> Result<(SupportCells, Vec<f64>)> {
    let sup = &sc.object.support;
    let h = sup.cell_pitch;
    let (lo, hi) = poly.bounds();
    let i0 = ((lo.x - com.x) / h).floor() as i64;
    let i1 = ((hi.x - com.x) / h).ceil() as i64;
    let j0 = ((lo.y - com.y) / h).floor() as i64;
    let j1 = ((hi.y - com.y) / h).ceil() as i64;
    let mut cells = SupportCells {
        x: vec![],
        y: vec![],
        load: vec![],
        mu: vec![],
        region: vec![],
        pitch: h,
    };
    const SUB: usize = 4;
    let inside_region = |k: usize, p: V2| match &sup.regions[k].shape {
        RegionShape::Footprint => true,
        RegionShape::Circle { center, radius } => (p - v2(center[0], center[1])).norm() <= *radius,
        RegionShape::Rectangle { min, max } => {
            p.x >= min[0] && p.x <= max[0] && p.y >= min[1] && p.y <= max[1]
        }
    };
    let mut area = vec![];
    let offset = |k: usize| (k as f64 + 0.5) / SUB as f64 - 0.5;
    for j in j0..=j1 {
        // the sample rows of this grid row: every square's samples lie on them
        let rows: Vec<Vec<f64>> = (0..SUB)
            .map(|sj| poly.row_crossings(com.y + j as f64 * h + offset(sj) * h))
            .collect();
        for i in i0..=i1 {
            let centre = com + v2(i as f64 * h, j as f64 * h);
            let mut parts: Vec<(usize, V2, usize)> = vec![]; // (region, sum of points, count)
            for (sj, row) in rows.iter().enumerate() {
                for si in 0..SUB {
                    let off = v2(offset(si), offset(sj)) * h;
                    let p = centre + off;
                    let Some(k) = (0..sup.regions.len()).rev().find(|&k| inside_region(k, p))
                    else {
                        continue;
                    };
                    if !Polygon::contains_on_row(row, p.x) {
                        if matches!(sup.regions[k].shape, RegionShape::Footprint) {
                            continue;
                        }
                        return Err(scenario_error(
                                sc,
                            &format!("object.support.regions[{k}].shape"),
                            format!("region extends outside the outline (point ({:.4}, {:.4}) of the outline frame); {REGION_FRAME}", p.x, p.y),
                        ));
                    }
                    match parts.iter_mut().find(|e| e.0 == k) {
                        Some(e) => {
                            e.1 += p;
                            e.2 += 1;
                        }
                        None => parts.push((k, p, 1)),
                    }
                }
            }
            for (k, sum, cnt) in parts {
                let b = sum / cnt as f64 - com;
                cells.x.push(b.x);
                cells.y.push(b.y);
                cells.mu.push(sup.regions[k].mu);
                cells.region.push(k as u16);
                area.push(cnt as f64 / (SUB * SUB) as f64);
            }
        }
    }
    Ok((cells, area))
}

/// An error in scenario `sc`'s field `field`.
fn scenario_error(sc: &Scenario, field: &str, message: String) -> PmetError {
    PmetError::Scenario {
        scenario: sc.name.clone(),
        field: field.to_string(),
        message,
    }
}

impl SupportCells {
    /// Grid the support regions at the scenario's pitch, spread the weight by its pressure
    /// model, and apply the seeded imperfection field ([`SupportCells::grid`], then
    /// [`SupportCells::with_imperfection`]).
    pub fn build(sc: &Scenario, seed: u64) -> Result<SupportCells> {
        Ok(SupportCells::grid(sc)?.with_imperfection(sc, seed))
    }

    /// `self` (cells as [`SupportCells::grid`] makes them) with the imperfection field of
    /// `seed` applied to the coefficients: the cells of one table of `sc`.
    pub fn with_imperfection(&self, sc: &Scenario, seed: u64) -> SupportCells {
        let mut cells = self.clone();
        let imperfection = &sc.object.support.imperfection;
        if imperfection.amplitude > 0.0 {
            let f = field_factors(
                imperfection,
                &mut Stream::new(seed, Purpose::Imperfection),
                &cells.x,
                &cells.y,
            );
            for (mu, k) in cells.mu.iter_mut().zip(f) {
                *mu *= k;
            }
        }
        cells
    }

    /// Grid the support regions at the scenario's pitch and spread the weight by its pressure
    /// model, without the imperfection: the seed-free part of a table's cells, which
    /// validation builds (and checks: every region inside the outline, at least 3 and at most
    /// 20 000 cells, the pressure feasible).
    pub fn grid(sc: &Scenario) -> Result<SupportCells> {
        let err = |field: &str, message: String| PmetError::Scenario {
            scenario: sc.name.clone(),
            field: field.to_string(),
            message,
        };
        let poly = sc.outline_polygon()?;
        let com = poly.moments().centroid;
        let sup = &sc.object.support;
        // A region that misses the outline would cover no cell and so silently do nothing
        // (a sticky foot placed in the body frame instead of the outline frame, say).
        for (k, r) in sup.regions.iter().enumerate() {
            if !region_meets_outline(&r.shape, &poly) {
                return Err(err(
                    &format!("object.support.regions[{k}].shape"),
                    format!("region lies wholly outside the outline, so it would cover no support cell; {REGION_FRAME}"),
                ));
            }
        }
        let h = sup.cell_pitch;
        let (mut cells, area) = grid_cells(sc, &poly, com)?;
        let n = cells.x.len();
        if n < 3 {
            return Err(err(
                "object.support.regions",
                format!("support covers only {n} cells at pitch {h} m; at least 3 are needed (regions empty or smaller than the pitch)"),
            ));
        }
        if n > 20_000 {
            return Err(err(
                "object.support.cell_pitch",
                format!("{n} support cells at pitch {h} m is too many (limit 20000)"),
            ));
        }
        let weight = sc.object.mass * sc.physics.gravity;
        cells.load = match sup.pressure {
            PressureModel::Uniform => {
                let total: f64 = area.iter().sum();
                area.iter().map(|a| weight * a / total).collect()
            }
            PressureModel::Balanced => balanced_loads(&cells.x, &cells.y, &area, weight).map_err(|(x, y, p)| {
                err(
                    "object.support.pressure",
                    format!("`balanced` pressure cannot put the centre of pressure under the centre of mass: cell at body ({x:.4}, {y:.4}) would carry {p:.3e} N (negative); move the support under the centre of mass or use `uniform`"),
                )
            })?,
        };
        Ok(cells)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True if there are no cells.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Load-weighted mean coefficient.
    pub fn mean_mu(&self) -> f64 {
        let w: f64 = self.load.iter().sum();
        self.mu
            .iter()
            .zip(&self.load)
            .map(|(m, p)| m * p)
            .sum::<f64>()
            / w
    }

    /// Centre of pressure (load-weighted cell centroid), body frame.
    pub fn centre_of_pressure(&self) -> V2 {
        let w: f64 = self.load.iter().sum();
        v2(
            self.x
                .iter()
                .zip(&self.load)
                .map(|(x, p)| x * p)
                .sum::<f64>()
                / w,
            self.y
                .iter()
                .zip(&self.load)
                .map(|(y, p)| y * p)
                .sum::<f64>()
                / w,
        )
    }
}

/// Loads p_i = A_i (a + b·x_i + c·y_i) for cell areas A_i, with Σp = W and Σp·r = 0.
/// Err((x, y, p)) names a cell that would need negative pressure.
fn balanced_loads(
    x: &[f64],
    y: &[f64],
    area: &[f64],
    weight: f64,
) -> std::result::Result<Vec<f64>, (f64, f64, f64)> {
    let mut m = nalgebra::Matrix3::zeros();
    for i in 0..x.len() {
        let r = nalgebra::Vector3::new(1.0, x[i], y[i]);
        m += r * r.transpose() * area[i];
    }
    let rhs = nalgebra::Vector3::new(weight, 0.0, 0.0);
    let abc = m.lu().solve(&rhs).ok_or((0.0, 0.0, f64::NAN))?;
    let loads: Vec<f64> = (0..x.len())
        .map(|i| area[i] * (abc[0] + abc[1] * x[i] + abc[2] * y[i]))
        .collect();
    if let Some(i) = loads.iter().position(|p| *p <= 0.0) {
        return Err((x[i], y[i], loads[i]));
    }
    Ok(loads)
}

/// Multipliers `max(0.05, 1 + A·n(r))` of a random unit-variance plane-wave field at the cells.
pub fn field_factors(f: &MuField, rng: &mut Stream, x: &[f64], y: &[f64]) -> Vec<f64> {
    let k = f.modes as usize;
    let kn = std::f64::consts::TAU / f.wavelength;
    let waves: Vec<(f64, f64, f64)> = (0..k)
        .map(|_| {
            let a = rng.range(0.0, std::f64::consts::TAU);
            let ph = rng.range(0.0, std::f64::consts::TAU);
            (kn * a.cos(), kn * a.sin(), ph)
        })
        .collect();
    let norm = (2.0 / k as f64).sqrt();
    x.iter()
        .zip(y)
        .map(|(xi, yi)| {
            let n: f64 = waves
                .iter()
                .map(|(kx, ky, ph)| (kx * xi + ky * yi + ph).cos())
                .sum::<f64>()
                * norm;
            (1.0 + f.amplitude * n).max(0.05)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// `peanut-sticky-small` with its sticky foot (region 2) given another shape.
    fn sticky_with(shape: RegionShape) -> Result<SupportCells> {
        let mut sc = Scenario::load("peanut-sticky-small").unwrap();
        sc.object.support.regions[2].shape = shape;
        SupportCells::build(&sc, 0)
    }

    #[test]
    fn a_region_wholly_outside_the_outline_is_rejected() {
        for shape in [
            RegionShape::Circle {
                center: [0.2, 0.0],
                radius: 0.01,
            },
            // within the outline's bounds, below the waist: misses it, covers no sample point
            RegionShape::Circle {
                center: [0.0, -0.0235],
                radius: 0.0005,
            },
            RegionShape::Rectangle {
                min: [0.1, 0.1],
                max: [0.12, 0.11],
            },
        ] {
            let e = sticky_with(shape.clone()).unwrap_err().to_string();
            assert!(
                e.contains("`object.support.regions[2].shape`")
                    && e.contains("wholly outside")
                    && e.contains("outline frame")
                    && e.contains("body frame"),
                "{shape:?}: {e}"
            );
        }
    }

    #[test]
    fn a_region_partly_outside_is_rejected_and_one_inside_accepted() {
        let e = sticky_with(RegionShape::Circle {
            center: [-0.025, 0.0],
            radius: 0.03,
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`object.support.regions[2].shape`")
                && e.contains("extends outside")
                && e.contains("outline frame"),
            "{e}"
        );
        // inside: a rectangle on the small lobe, a circle of the foot's size off-centre
        for shape in [
            RegionShape::Rectangle {
                min: [-0.03, -0.005],
                max: [-0.02, 0.005],
            },
            RegionShape::Circle {
                center: [0.02, 0.002],
                radius: 0.008,
            },
        ] {
            let cells = sticky_with(shape.clone()).unwrap();
            assert!(cells.region.contains(&2), "{shape:?}");
        }
    }

    #[test]
    fn segments_meet_boxes() {
        let (lo, hi) = (v2(0.0, 0.0), v2(1.0, 1.0));
        let meets =
            |a: (f64, f64), b: (f64, f64)| segment_meets_box(v2(a.0, a.1), v2(b.0, b.1), lo, hi);
        assert!(meets((-1.0, 0.5), (2.0, 0.5))); // across
        assert!(meets((0.2, 0.2), (0.3, 0.3))); // inside
        assert!(meets((-1.0, 0.5), (0.0, 0.5))); // touching an edge
        assert!(meets((0.5, -1.0), (0.5, 0.1))); // vertical, ending inside
        assert!(!meets((-1.0, 1.5), (2.0, 1.5))); // above
        assert!(!meets((-1.0, 0.5), (-0.1, 3.0))); // beside
        assert!(!meets((1.2, -1.0), (2.5, 0.4))); // past a corner
        assert!(!meets((0.5, 1.1), (0.5, 2.0))); // vertical, above
    }
}
