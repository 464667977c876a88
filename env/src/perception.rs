//! Shape acquisition and localization from the proximity cloud (paper section II).
//!
//! - [`fit_shape`]: a closed first-degree spline (polyline) whose initial control points sample
//!   the cloud every 1 cm, refined by Levenberg–Marquardt on f = f_m + f_p (eqs. 1–3): the
//!   squared distances of the cloud to the spline plus λ·Σ|x_{i−1} − 2x_i + x_{i+1}|², indices
//!   wrapping around.
//! - [`localize`]: the pose (p, θ) of the model frame minimising eq. 4,
//!   Σ |z_j − g(R(θ)x + p, z_j)|², warm-started from a previous estimate.
//!
//! Both use the `levenberg-marquardt` crate (MINPACK's algorithm on nalgebra). The closest point
//! g is found by the paper's O(n) scan over the spline's segments.

use crate::error::{PmetError, Result};
use crate::geometry::{perp, rotate, signed_area, v2, Pose, V2};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// Settings of the shape fit and the localization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// Stand-off of the proximity sensor (tip surface) from the outline while tracing, m.
    /// Default 0.010.
    pub standoff: f64,
    /// Sensor path travel between proximity readings while tracing and scanning, m.
    /// Default 0.001.
    pub reading_spacing: f64,
    /// Tracing speed (robot time only; tracing needs no physics), m/s. Default 0.04.
    pub trace_speed: f64,
    /// Spacing of the rows of the side-to-side workspace scan, m. Default 0.03.
    pub scan_row_spacing: f64,
    /// Scanning speed (robot time), m/s. Default 0.08.
    pub scan_speed: f64,
    /// Sensor travel at the start of a trace used to align with the surface before readings
    /// are recorded, m. Default 0.015.
    pub trace_lead_in: f64,
    /// Loops traced for the initial acquisition (their clouds are fitted together; more loops
    /// average down the noise that fixes the model frame). Default 2.
    pub acquisition_loops: u32,
    /// Spacing of the initial control points along the cloud, m. Default 0.01 (the paper's).
    pub control_spacing: f64,
    /// Curvature weight λ of eq. 3 (dimensionless). Default 0.05.
    pub curvature_weight: f64,
    /// Spacing of the push points along the spline, m. Default 0.003.
    pub push_point_spacing: f64,
    /// A localization whose RMS residual exceeds this is reported as failed, m. Default 0.0025.
    pub max_residual: f64,
    /// Maximum LM residual evaluations. Default 400.
    pub max_evaluations: usize,
}

impl PerceptionConfig {
    /// Check every value against its range; `prefix` names the fields (e.g. `perception.`).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for (f, v, lo, hi) in [
            ("standoff", self.standoff, 0.002, 0.05),
            ("reading_spacing", self.reading_spacing, 0.0002, 0.01),
            ("trace_speed", self.trace_speed, 1e-3, 10.0),
            ("scan_row_spacing", self.scan_row_spacing, 0.002, 0.2),
            ("scan_speed", self.scan_speed, 1e-3, 10.0),
            ("trace_lead_in", self.trace_lead_in, 0.0, 0.1),
            ("control_spacing", self.control_spacing, 0.002, 0.05),
            ("curvature_weight", self.curvature_weight, 0.0, 1e3),
            ("push_point_spacing", self.push_point_spacing, 0.0005, 0.05),
            ("max_residual", self.max_residual, 1e-5, 0.05),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(PmetError::arg(
                    &format!("{prefix}{f}"),
                    v,
                    format!("must be within [{lo}, {hi}]"),
                ));
            }
        }
        if !(1..=5).contains(&self.acquisition_loops) {
            return Err(PmetError::arg(
                &format!("{prefix}acquisition_loops"),
                self.acquisition_loops,
                "must be within 1..=5",
            ));
        }
        if !(10..=100_000).contains(&self.max_evaluations) {
            return Err(PmetError::arg(
                &format!("{prefix}max_evaluations"),
                self.max_evaluations,
                "must be within 10..=100000",
            ));
        }
        Ok(())
    }
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            standoff: 0.010,
            reading_spacing: 0.001,
            trace_speed: 0.04,
            scan_row_spacing: 0.03,
            scan_speed: 0.08,
            trace_lead_in: 0.015,
            acquisition_loops: 2,
            control_spacing: 0.01,
            curvature_weight: 0.05,
            push_point_spacing: 0.003,
            max_residual: 0.0025,
            max_evaluations: 400,
        }
    }
}

/// The fitted object model, in the model frame M (origin at the centroid of the control
/// points, axes parallel to the table at acquisition).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeModel {
    /// Control points, counter-clockwise, model frame, m.
    pub control_points: Vec<[f64; 2]>,
    /// Push points (≈3 mm subdivision of the spline), model frame, m.
    pub push_points: Vec<[f64; 2]>,
    /// Inward unit normals at the push points, model frame.
    pub push_normals: Vec<[f64; 2]>,
    /// Where M was in the table at acquisition (origin; θ = 0).
    pub acquisition_pose: Pose,
    /// RMS distance of the cloud to the fitted spline, m.
    pub residual_rms: f64,
    /// LM residual evaluations used.
    pub evaluations: usize,
}

/// A pose estimate of the model frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseEstimate {
    /// Estimated pose of M in the table frame.
    pub pose: Pose,
    /// RMS distance of the cloud to the placed model, m.
    pub residual_rms: f64,
    /// LM residual evaluations used.
    pub evaluations: usize,
}

fn lm_failed(t: &TerminationReason) -> bool {
    matches!(
        t,
        TerminationReason::Numerical(_)
            | TerminationReason::User(_)
            | TerminationReason::WrongDimensions(_)
            | TerminationReason::NoParameters
            | TerminationReason::NoResiduals
    )
}

/// Closest point of the closed polyline `x` to `z`: (segment index, parameter t ∈ [0, 1]).
/// Closest points of a fixed cloud on a changing closed polyline, for the LM problems: the
/// search starts from each point's segment of the last call and looks only at the segments
/// near it ([`crate::geometry::SegmentNeighbours`], bit-identical to the full scan), and a query
/// for the same polyline as the last one (LM asks for the residuals and then the Jacobian at one
/// point) is answered from the cache.
struct Nearest {
    hints: RefCell<Vec<usize>>,
    /// The last polyline and its answers.
    last: RefCell<(Vec<V2>, Vec<Closest>)>,
}

/// Segment index, parameter along it, and the closest point.
type Closest = (usize, f64, V2);

/// Reach of [`Nearest`]'s neighbour lists ([`crate::geometry::SegmentNeighbours`]), m: a cloud
/// point within 4 mm of its last segment (the noise is bounded at 3 mm) is answered from that
/// segment's list, 3–5 segments of a model's 34, instead of a pass over all of them.
const NEAREST_LISTS: f64 = 0.008;

impl Nearest {
    fn new(points: usize) -> Nearest {
        Nearest {
            hints: RefCell::new(vec![0; points]),
            last: RefCell::new((Vec::new(), Vec::new())),
        }
    }

    /// (segment, parameter, point) of each of `z` on `poly`.
    fn query(&self, poly: &[V2], z: &[V2]) -> std::cell::Ref<'_, Vec<Closest>> {
        let same = same_bits(&self.last.borrow().0, poly);
        if !same {
            let circles = crate::geometry::SegmentCircles::new(poly);
            let lists = crate::geometry::SegmentNeighbours::new(poly, &circles, NEAREST_LISTS);
            let mut hints = self.hints.borrow_mut();
            let mut last = self.last.borrow_mut();
            let (last_poly, out) = &mut *last;
            // the first query has no answers to start from: each point starts from the one
            // before it (clouds come in trace order)
            let first = last_poly.is_empty();
            let mut prev = 0;
            out.clear();
            out.extend(z.iter().zip(hints.iter_mut()).map(|(p, h)| {
                let (i, t, q, _) = lists.closest(poly, &circles, *p, if first { prev } else { *h });
                *h = i;
                prev = i;
                (i, t, q)
            }));
            last_poly.clear();
            last_poly.extend_from_slice(poly);
        }
        std::cell::Ref::map(self.last.borrow(), |l| &l.1)
    }
}

/// The closest point on the closed polyline `x` to each of `z` (the full scan's answers, by
/// the pruned search seeded with the previous point's segment: clouds come in trace order).
fn closest_all(x: &[V2], z: &[V2]) -> Vec<V2> {
    let circles = crate::geometry::SegmentCircles::new(x);
    let mut hint = 0;
    z.iter()
        .map(|p| {
            let (i, _, q, _) = crate::geometry::closest_on_closed_pruned(x, &circles, *p, hint);
            hint = i;
            q
        })
        .collect()
}

/// Are the two polylines the same, bit for bit?
fn same_bits(a: &[V2], b: &[V2]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(a, b)| a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits())
}

/// Validate a cloud: enough finite points, not collinear.
pub fn check_cloud(cloud: &[V2]) -> Result<()> {
    if cloud.len() < 12 {
        return Err(PmetError::arg(
            "cloud",
            cloud.len(),
            "needs at least 12 points",
        ));
    }
    if let Some((i, p)) = cloud
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(PmetError::arg(
            &format!("cloud[{i}]"),
            [p.x, p.y],
            "must be finite",
        ));
    }
    let m = cloud.iter().sum::<V2>() / cloud.len() as f64;
    let mut c = nalgebra::Matrix2::zeros();
    for p in cloud {
        let d = p - m;
        c += d * d.transpose();
    }
    c /= cloud.len() as f64;
    let eig = c.symmetric_eigenvalues();
    let minor = eig.min().max(0.0).sqrt();
    if minor < 0.002 {
        return Err(PmetError::arg("cloud", format!("{} points", cloud.len()), format!("is (nearly) collinear: spread across its main axis is {:.2} mm, need at least 2 mm", minor * 1e3)));
    }
    Ok(())
}

/// A compressed shape problem: the control points it was built at, r' and J'.
type Compressed = (Vec<V2>, DVector<f64>, DMatrix<f64>);

struct ShapeProblem<'a> {
    z: &'a [V2],
    x: Vec<V2>,
    sqrt_lambda: f64,
    near: Nearest,
    /// Hand LM the compressed problem (see [`ShapeProblem::compressed`]) instead of the full one.
    compress: bool,
    /// The compressed problem at the last control points.
    last: RefCell<Option<Compressed>>,
}

impl ShapeProblem<'_> {
    /// The full residuals of eqs. 1–3 at the current control points: the two components of
    /// z_j − g for each cloud point, then √λ times each second difference.
    fn full_residuals(&self) -> DVector<f64> {
        let (m, n) = (self.z.len(), self.x.len());
        let mut r = DVector::zeros(2 * m + 2 * n);
        let near = self.near.query(&self.x, self.z);
        for (j, z) in self.z.iter().enumerate() {
            let (_, _, q) = near[j];
            r[2 * j] = z.x - q.x;
            r[2 * j + 1] = z.y - q.y;
        }
        for i in 0..n {
            let d = self.x[(i + n - 1) % n] - self.x[i] * 2.0 + self.x[(i + 1) % n];
            r[2 * m + 2 * i] = self.sqrt_lambda * d.x;
            r[2 * m + 2 * i + 1] = self.sqrt_lambda * d.y;
        }
        r
    }

    /// The full Jacobian (2m + 2n) × 2n: r = z − ((1−t) x_a + t x_b) with t stationary at the
    /// closest point, and the second differences.
    fn full_jacobian(&self) -> DMatrix<f64> {
        let (m, n) = (self.z.len(), self.x.len());
        let mut jm = DMatrix::zeros(2 * m + 2 * n, 2 * n);
        self.jacobian_rows(|row, w| {
            for &(k, wk) in w {
                jm[(2 * row, 2 * k)] += wk;
                jm[(2 * row + 1, 2 * k + 1)] += wk;
            }
        });
        jm
    }

    /// The Jacobian's sparse rows, the same for x and y: `f(row, weights)` for each pair of
    /// rows `2 row` (x) and `2 row + 1` (y), whose entries are `w` at the columns `2 k` and
    /// `2 k + 1` of each (control point `k`, weight `w`): −(1−t) and −t at the ends of each
    /// cloud point's segment, then √λ·(1, −2, 1) for each second difference.
    fn jacobian_rows(&self, mut f: impl FnMut(usize, &[(usize, f64)])) {
        let (m, n) = (self.z.len(), self.x.len());
        let near = self.near.query(&self.x, self.z);
        for (j, &(a, t, _)) in near.iter().enumerate() {
            f(j, &[(a, -(1.0 - t)), ((a + 1) % n, -t)]);
        }
        let sl = self.sqrt_lambda;
        for i in 0..n {
            f(
                m + i,
                &[((i + n - 1) % n, sl), (i, -2.0 * sl), ((i + 1) % n, sl)],
            );
        }
    }

    /// The same least-squares problem in 2n + 1 rows instead of 2m + 2n: J' = [Lᵀ; 0] and
    /// r' = [L⁻¹Jᵀr; √(|r|² − |L⁻¹Jᵀr|²)] with L Lᵀ = JᵀJ, so that J'ᵀJ' = JᵀJ, J'ᵀr' = Jᵀr
    /// and |r'| = |r|: everything LM computes (its steps, scaling, pivoting and tests) is the
    /// same up to rounding, but its dense QR costs O(n³) instead of O(m n²). JᵀJ is built from
    /// the sparse rows in O(m); x and y share it (their rows have the same weights). None
    /// where JᵀJ is not positive definite or too ill-conditioned for |r'| = |r|.
    fn compressed(&self) -> Option<(DVector<f64>, DMatrix<f64>)> {
        if let Some((x, r, j)) = self.last.borrow().as_ref() {
            if same_bits(x, &self.x) {
                return Some((r.clone(), j.clone()));
            }
        }
        let n = self.x.len();
        let r = self.full_residuals();
        let mut ata = DMatrix::<f64>::zeros(n, n);
        let (mut gx, mut gy) = (DVector::<f64>::zeros(n), DVector::<f64>::zeros(n));
        self.jacobian_rows(|row, w| {
            for &(k, wk) in w {
                for &(l, wl) in w {
                    ata[(k, l)] += wk * wl;
                }
                gx[k] += wk * r[2 * row];
                gy[k] += wk * r[2 * row + 1];
            }
        });
        let l = ata.cholesky()?.unpack();
        let cx = l.solve_lower_triangular(&gx)?;
        let cy = l.solve_lower_triangular(&gy)?;
        let mut rc = DVector::zeros(2 * n + 1);
        let mut jc = DMatrix::zeros(2 * n + 1, 2 * n);
        for p in 0..n {
            rc[2 * p] = cx[p];
            rc[2 * p + 1] = cy[p];
            for k in 0..n {
                jc[(2 * p, 2 * k)] = l[(k, p)];
                jc[(2 * p + 1, 2 * k + 1)] = l[(k, p)];
            }
        }
        rc[2 * n] = compressed_tail(r.norm_squared(), cx.norm_squared() + cy.norm_squared())?;
        *self.last.borrow_mut() = Some((self.x.clone(), rc.clone(), jc.clone()));
        Some((rc, jc))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for ShapeProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        for (i, x) in self.x.iter_mut().enumerate() {
            *x = v2(p[2 * i], p[2 * i + 1]);
        }
    }

    fn params(&self) -> DVector<f64> {
        DVector::from_iterator(2 * self.x.len(), self.x.iter().flat_map(|p| [p.x, p.y]))
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        if self.compress {
            self.compressed().map(|c| c.0)
        } else {
            Some(self.full_residuals())
        }
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        if self.compress {
            self.compressed().map(|c| c.1)
        } else {
            Some(self.full_jacobian())
        }
    }
}

/// The unit vector from the closest point `q` (on segment `a`–`b`) to `z`, the direction in
/// which |z − q| grows; on the segment itself, its normal.
fn unit_from(q: V2, z: V2, a: V2, b: V2) -> V2 {
    let d = z - q;
    let dn = d.norm();
    let e = b - a;
    if dn > 0.0 {
        d / dn
    } else if e.norm() > 0.0 {
        perp(e) / e.norm()
    } else {
        V2::zeros() // on a zero-length segment with no direction: no first-order change
    }
}

/// Initial control points: the cloud (in trace order) sampled every `spacing` of arc length
/// over its first loop. Arc length is measured on the cloud smoothed by a ±3-point moving
/// average, so that the sensor noise does not stretch it.
fn initial_control_points(cloud: &[V2], spacing: f64) -> Vec<V2> {
    let n = cloud.len();
    let smooth: Vec<V2> = (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(3), (i + 3).min(n - 1));
            cloud[lo..=hi].iter().sum::<V2>() / (hi - lo + 1) as f64
        })
        .collect();
    let mut pts = vec![smooth[0]];
    let mut acc = 0.0;
    let mut travelled = 0.0;
    for w in smooth.windows(2) {
        let l = (w[1] - w[0]).norm();
        acc += l;
        travelled += l;
        if acc >= spacing {
            // the loop closes when we are back within a spacing of the start
            if travelled > 4.0 * spacing && (w[1] - smooth[0]).norm() < 0.75 * spacing {
                break;
            }
            pts.push(w[1]);
            acc = 0.0;
        }
    }
    pts
}

/// LM on eqs. 1–3 from the control points `x0`, on the full or the compressed problem.
fn solve_shape(
    cloud: &[V2],
    x0: &[V2],
    cfg: &PerceptionConfig,
    compress: bool,
) -> (Vec<V2>, levenberg_marquardt::MinimizationReport<f64>) {
    let problem = ShapeProblem {
        z: cloud,
        x: x0.to_vec(),
        sqrt_lambda: cfg.curvature_weight.max(0.0).sqrt(),
        near: Nearest::new(cloud.len()),
        compress,
        last: RefCell::new(None),
    };
    // ftol 1e-3: the control points keep sliding along the outline (a nearly free direction
    // of eqs. 1-3) long after the shape has settled; 1e-3 stops far sooner than tighter
    // tolerances, with the same outline error (docs/perception.md#how-the-fits-stay-cheap).
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(1e-3)
        .with_xtol(1e-3)
        .with_patience(cfg.max_evaluations / (2 * x0.len() + 1) + 1)
        .minimize(problem);
    (problem.x, report)
}

/// Fit the shape model to a cloud given in trace order around the object (table frame).
pub fn fit_shape(cloud: &[V2], cfg: &PerceptionConfig) -> Result<ShapeModel> {
    cfg.validate("")?;
    check_cloud(cloud)?;
    if !(cfg.control_spacing.is_finite() && cfg.control_spacing > 0.0) {
        return Err(PmetError::arg(
            "control_spacing",
            cfg.control_spacing,
            "must be positive",
        ));
    }
    let mut x0 = initial_control_points(cloud, cfg.control_spacing);
    if x0.len() < 4 {
        return Err(PmetError::arg(
            "cloud",
            format!("{} points", cloud.len()),
            format!(
                "spans only {} control points at {} m spacing; at least 4 are needed",
                x0.len(),
                cfg.control_spacing
            ),
        ));
    }
    if signed_area(&x0) < 0.0 {
        x0.reverse();
    }
    // The compressed problem (the same steps, far cheaper; see docs/perception.md, "How the
    // fits stay cheap"); the full one if JᵀJ ever fails to be positive definite on the way.
    let (x, report) = match solve_shape(cloud, &x0, cfg, true) {
        (_, r) if matches!(r.termination, TerminationReason::User(_)) => {
            solve_shape(cloud, &x0, cfg, false)
        }
        done => done,
    };
    if lm_failed(&report.termination) {
        return Err(PmetError::Perception(format!(
            "shape fit did not converge: {:?}",
            report.termination
        )));
    }
    if x.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return Err(PmetError::Perception(
            "shape fit produced non-finite control points".into(),
        ));
    }
    let centroid = x.iter().sum::<V2>() / x.len() as f64;
    let control: Vec<V2> = x.iter().map(|p| p - centroid).collect();
    let rms = rms_of(&squared_distances(
        &control,
        cloud,
        &Pose::new(centroid.x, centroid.y, 0.0),
    ));
    let (pp, pn) = push_points(&control, cfg.push_point_spacing);
    Ok(ShapeModel {
        control_points: control.iter().map(|p| [p.x, p.y]).collect(),
        push_points: pp.iter().map(|p| [p.x, p.y]).collect(),
        push_normals: pn.iter().map(|p| [p.x, p.y]).collect(),
        acquisition_pose: Pose::new(centroid.x, centroid.y, 0.0),
        residual_rms: rms,
        evaluations: report.number_of_evaluations,
    })
}

/// Push points: each spline segment divided into pieces of about `spacing`; normals inward
/// (the segment's, averaged with the neighbour's at control points).
pub fn push_points(control: &[V2], spacing: f64) -> (Vec<V2>, Vec<V2>) {
    let n = control.len();
    let seg_normal = |i: usize| perp((control[(i + 1) % n] - control[i]).normalize()); // CCW → inward
    let mut pts = vec![];
    let mut nrm = vec![];
    for i in 0..n {
        let a = control[i];
        let b = control[(i + 1) % n];
        let k = (((b - a).norm() / spacing).round() as usize).max(1);
        for s in 0..k {
            let t = s as f64 / k as f64;
            pts.push(a + (b - a) * t);
            nrm.push(if s == 0 {
                (seg_normal((i + n - 1) % n) + seg_normal(i)).normalize()
            } else {
                seg_normal(i)
            });
        }
    }
    (pts, nrm)
}

/// Squared distance of each cloud point to the model placed at `pose`.
fn squared_distances(model: &[V2], cloud: &[V2], pose: &Pose) -> Vec<f64> {
    let placed = place(model, pose);
    cloud
        .iter()
        .zip(closest_all(&placed, cloud))
        .map(|(z, q)| (z - q).norm_squared())
        .collect()
}

/// RMS of the distances whose squares are `d2`.
fn rms_of(d2: &[f64]) -> f64 {
    (d2.iter().sum::<f64>() / d2.len() as f64).sqrt()
}

/// The last entry of a compressed residual, √(|r|² − |L⁻¹Jᵀr|²) from `rr` = |r|² and `cc` =
/// |L⁻¹Jᵀr|²; None where an ill-conditioned JᵀJ broke |L⁻¹Jᵀr| ≤ |r| in rounding (then the
/// full problem is solved rather than a different one).
fn compressed_tail(rr: f64, cc: f64) -> Option<f64> {
    (cc <= rr * (1.0 + 1e-8)).then(|| (rr - cc).max(0.0).sqrt())
}

fn place(model: &[V2], pose: &Pose) -> Vec<V2> {
    let (s, c) = pose.theta.sin_cos();
    model
        .iter()
        .map(|p| rotate(c, s, *p) + pose.pos())
        .collect()
}

/// A compressed pose problem: the pose it was built at, r', J', and each cloud point's squared
/// distance to the placed model there.
type CompressedPose = ([f64; 3], DVector<f64>, DMatrix<f64>, Vec<f64>);

struct PoseProblem<'a> {
    z: &'a [V2],
    model: &'a [V2],
    p: [f64; 3],
    near: Nearest,
    /// Hand LM the compressed problem (see [`PoseProblem::compressed`]) instead of the full one.
    compress: bool,
    /// The compressed problem at the last two poses (LM's last trial pose and the one it
    /// returns to when it rejects that trial).
    last: RefCell<Vec<CompressedPose>>,
}

impl PoseProblem<'_> {
    /// `f(residual, jacobian row)` for each cloud point at the current pose.
    ///
    /// One residual per point: its distance to the placed model, |z_j − g(R(θ)x + p, z_j)|.
    /// The sum of squares is eq. 4 itself. With the distance as the residual (point-to-line)
    /// the Jacobian is the distance's exact derivative; with the two components of z_j − g and
    /// g held at a fixed spline parameter (point-to-point, as ICP) Gauss–Newton crawls along the
    /// outline: point-to-line needs several times fewer evaluations for the same accuracy
    /// (docs/perception.md#how-the-fits-stay-cheap).
    /// `f` gets the squared distance too (the residual is its square root).
    fn rows(&self, mut f: impl FnMut(f64, f64, [f64; 3])) {
        let pose = Pose::new(self.p[0], self.p[1], self.p[2]);
        let placed = place(self.model, &pose);
        let near = self.near.query(&placed, self.z);
        let n = placed.len();
        for (z, &(i, _, q)) in self.z.iter().zip(near.iter()) {
            // d|z − q|/dq = −u with u the unit vector from q to z (on the outline, the
            // segment's normal); q moves with the pose: dq/dp = I, dq/dθ = perp(q − p).
            let u = unit_from(q, *z, placed[i], placed[(i + 1) % n]);
            let d2 = (z - q).norm_squared();
            f(d2.sqrt(), d2, [-u.x, -u.y, -u.dot(&perp(q - pose.pos()))]);
        }
    }

    /// The same least-squares problem in 4 rows instead of one per cloud point (as
    /// [`ShapeProblem::compressed`]): J' = [Lᵀ; 0], r' = [L⁻¹Jᵀr; √(|r|² − |L⁻¹Jᵀr|²)] with
    /// L Lᵀ = JᵀJ, so J'ᵀJ' = JᵀJ, J'ᵀr' = Jᵀr and |r'| = |r|: LM takes the same steps, with
    /// a 4 × 3 QR instead of an m × 3 one. None where JᵀJ is not positive definite or too
    /// ill-conditioned for |r'| = |r|.
    fn compressed(&self) -> Option<(DVector<f64>, DMatrix<f64>)> {
        if let Some(c) = self.cached() {
            return Some((c.1.clone(), c.2.clone()));
        }
        let (mut ata, mut g, mut rr) =
            (nalgebra::Matrix3::zeros(), nalgebra::Vector3::zeros(), 0.0);
        let mut d2s = Vec::with_capacity(self.z.len());
        self.rows(|r, d2, row| {
            d2s.push(d2);
            let row = nalgebra::Vector3::from(row);
            ata += row * row.transpose();
            g += row * r;
            rr += r * r;
        });
        let l = ata.cholesky()?.unpack();
        let c = l.solve_lower_triangular(&g)?;
        let tail = compressed_tail(rr, c.norm_squared())?;
        let mut jc = DMatrix::zeros(4, 3);
        jc.view_mut((0, 0), (3, 3)).copy_from(&l.transpose());
        let rc = DVector::from_row_slice(&[c[0], c[1], c[2], tail]);
        let mut last = self.last.borrow_mut();
        if last.len() == 2 {
            last.remove(0);
        }
        last.push((self.p, rc.clone(), jc.clone(), d2s));
        Some((rc, jc))
    }

    /// The compressed problem at the current pose, if it was built.
    fn cached(&self) -> Option<std::cell::Ref<'_, CompressedPose>> {
        let last = self.last.borrow();
        let same = |c: &CompressedPose| {
            c.0.iter()
                .zip(&self.p)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        let k = last.iter().position(same)?;
        Some(std::cell::Ref::map(last, |l| &l[k]))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for PoseProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p = [p[0], p[1], p[2]];
    }

    fn params(&self) -> DVector<f64> {
        DVector::from_row_slice(&self.p)
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        if self.compress {
            return self.compressed().map(|c| c.0);
        }
        let mut r = Vec::with_capacity(self.z.len());
        self.rows(|d, _, _| r.push(d));
        Some(DVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        if self.compress {
            return self.compressed().map(|c| c.1);
        }
        let mut jm = DMatrix::zeros(self.z.len(), 3);
        let mut j = 0;
        self.rows(|_, _, row| {
            for (k, v) in row.into_iter().enumerate() {
                jm[(j, k)] = v;
            }
            j += 1;
        });
        Some(jm)
    }
}

/// LM on eq. 4 from the pose `start`, on the full or the compressed problem.
/// Also returns each point's squared distance to the model placed at the result, where the
/// compressed problem was built there (as it is unless LM's last trial was rejected).
fn solve_pose(
    z: &[V2],
    model: &[V2],
    start: &Pose,
    cfg: &PerceptionConfig,
    compress: bool,
) -> (
    [f64; 3],
    levenberg_marquardt::MinimizationReport<f64>,
    Option<Vec<f64>>,
) {
    let problem = PoseProblem {
        z,
        model,
        p: [start.x, start.y, start.theta],
        near: Nearest::new(z.len()),
        compress,
        last: RefCell::new(Vec::new()),
    };
    // tolerances 1e-6: well under a micrometre and a microradian, far below the error the
    // cloud's noise leaves; tighter ones only add evaluations
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(1e-6)
        .with_xtol(1e-6)
        .with_patience(cfg.max_evaluations / 4 + 1)
        .minimize(problem);
    let d2 = problem.cached().map(|c| c.3.clone());
    (problem.p, report, d2)
}

/// Localize the model frame from a fresh cloud, starting from `init`. A fit that does not
/// converge or leaves an RMS residual above `max_residual` is an error.
pub fn localize(
    control_points: &[V2],
    cloud: &[V2],
    init: &Pose,
    cfg: &PerceptionConfig,
) -> Result<PoseEstimate> {
    cfg.validate("")?;
    check_cloud(cloud)?;
    if control_points.len() < 3 {
        return Err(PmetError::arg(
            "control_points",
            control_points.len(),
            "needs at least 3 points",
        ));
    }
    if !init.is_finite() {
        return Err(PmetError::arg("init", init, "must be finite"));
    }
    let solve = |z: &[V2], start: &Pose| -> Result<(Pose, usize, Option<Vec<f64>>)> {
        // the compressed problem; the full one if JᵀJ ever fails to be positive definite
        let (p, report, d2) = match solve_pose(z, control_points, start, cfg, true) {
            (_, r, _) if matches!(r.termination, TerminationReason::User(_)) => {
                solve_pose(z, control_points, start, cfg, false)
            }
            done => done,
        };
        let pose = Pose::new(p[0], p[1], p[2]);
        if lm_failed(&report.termination) || !pose.is_finite() {
            return Err(PmetError::Perception(format!(
                "localization did not converge: {:?}",
                report.termination
            )));
        }
        Ok((pose, report.number_of_evaluations, d2))
    };
    // squared distances of the cloud to the model placed at a pose: from LM's last
    // evaluation where it was at that pose (the same closest points: the searches are exact)
    let d2_at = |pose: &Pose, known: Option<Vec<f64>>| {
        known.unwrap_or_else(|| squared_distances(control_points, cloud, pose))
    };
    let (first, n1, d2) = solve(cloud, init)?;
    let d2 = d2_at(&first, d2);
    // Robust second pass: drop points further than 3.5 robust sigmas (1.4826 × the median
    // distance) from the placed model -- sensor glitches rather than noise -- and refit.
    let dist: Vec<f64> = d2.iter().map(|d| d.sqrt()).collect();
    let mut sorted = dist.clone();
    sorted.sort_by(f64::total_cmp);
    let cut = 3.5 * 1.4826 * sorted[sorted.len() / 2];
    let kept: Vec<V2> = cloud
        .iter()
        .zip(&dist)
        .filter(|(_, d)| **d <= cut)
        .map(|(z, _)| *z)
        .collect();
    let (pose, evaluations, d2) = if kept.len() < cloud.len() && kept.len() >= 12 {
        let (p, n2, _) = solve(&kept, &first)?;
        (p, n1 + n2, d2_at(&p, None))
    } else {
        (first, n1, d2)
    };
    let rms = rms_of(&d2);
    if rms > cfg.max_residual {
        return Err(PmetError::Perception(format!(
            "localization explains the cloud badly: RMS residual {:.2} mm exceeds {:.2} mm (object moved too far from the estimate, or lost)",
            rms * 1e3,
            cfg.max_residual * 1e3
        )));
    }
    Ok(PoseEstimate {
        pose,
        residual_rms: rms,
        evaluations,
    })
}

/// Distances from the points of `truth` to the closed polyline `fit`: (mean, max).
pub fn outline_error(truth: &[V2], fit: &[V2]) -> (f64, f64) {
    let d: Vec<f64> = truth
        .iter()
        .zip(closest_all(fit, truth))
        .map(|(p, q)| (p - q).norm())
        .collect();
    (
        d.iter().sum::<f64>() / d.len() as f64,
        d.iter().cloned().fold(0.0, f64::max),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle_cloud(r: f64, n: usize, noise: f64) -> Vec<V2> {
        let mut s = crate::rng::Stream::new(1, crate::rng::Purpose::Sensors);
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                let rr = r + noise * s.normal();
                v2(0.01 + rr * a.cos(), -0.02 + rr * a.sin())
            })
            .collect()
    }

    #[test]
    fn the_compressed_pose_problem_takes_the_same_steps_as_the_full_one() {
        // a peanut-like model, its noisy cloud at a pose 4 mm and 3° from the start
        let model: Vec<V2> = (0..32)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 32.0;
                let r = 0.04 * (1.0 - 0.3 * (2.0 * a).cos().powi(2));
                v2(r * a.cos(), 0.7 * r * a.sin())
            })
            .collect();
        let truth = Pose::new(0.1, -0.05, 0.4);
        let mut s = crate::rng::Stream::new(2, crate::rng::Purpose::Sensors);
        let outline = crate::geometry::Polygon::new(model.clone()).resampled(0.001);
        let cloud: Vec<V2> = outline
            .pts
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let e = outline.pts[(i + 1) % outline.len()] - *p;
                truth.apply(*p + perp(e).normalize() * 0.0008 * s.normal())
            })
            .collect();
        let start = Pose::new(0.103, -0.053, 0.35);
        let cfg = PerceptionConfig::default();
        let (full, rf, _) = solve_pose(&cloud, &model, &start, &cfg, false);
        let (comp, rc, d2) = solve_pose(&cloud, &model, &start, &cfg, true);
        // the distances it hands back are those at the pose it returns, bit for bit
        let placed = place(&model, &Pose::new(comp[0], comp[1], comp[2]));
        let direct: Vec<u64> = cloud
            .iter()
            .zip(closest_all(&placed, &cloud))
            .map(|(z, q)| (z - q).norm_squared().to_bits())
            .collect();
        let d2: Vec<u64> = d2
            .expect("built at the result")
            .iter()
            .map(|d| d.to_bits())
            .collect();
        assert_eq!(d2, direct);
        assert!(!lm_failed(&rf.termination) && !lm_failed(&rc.termination));
        assert_eq!(rf.number_of_evaluations, rc.number_of_evaluations);
        assert!(
            (rf.objective_function - rc.objective_function).abs() < 1e-12 * rf.objective_function
        );
        for k in 0..3 {
            assert!((full[k] - comp[k]).abs() < 1e-12, "{full:?} vs {comp:?}");
        }
        // and it found the pose (to the noise)
        assert!(
            (comp[0] - truth.x).hypot(comp[1] - truth.y) < 2e-4
                && (comp[2] - truth.theta).abs() < 0.01
        );
    }

    #[test]
    fn the_compressed_shape_problem_takes_the_same_steps_as_the_full_one() {
        // an ellipse-like cloud, two noisy loops, as an acquisition traces it
        let mut cloud = circle_cloud(0.04, 300, 0.0008);
        cloud.extend(circle_cloud(0.04, 290, 0.0008));
        for p in &mut cloud {
            p.y = -0.02 + (p.y + 0.02) * 0.6;
        }
        let cfg = PerceptionConfig::default();
        let x0 = initial_control_points(&cloud, cfg.control_spacing);
        let (full, rf) = solve_shape(&cloud, &x0, &cfg, false);
        let (comp, rc) = solve_shape(&cloud, &x0, &cfg, true);
        assert!(!lm_failed(&rf.termination) && !lm_failed(&rc.termination));
        assert_eq!(rf.number_of_evaluations, rc.number_of_evaluations);
        let worst = full
            .iter()
            .zip(&comp)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        // rounding only: far below the 0.1 mm the fit is good to
        assert!(worst < 1e-9, "control points differ by {worst:e} m");
        let moved = full
            .iter()
            .zip(&x0)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            moved > 1e-4,
            "the fit should move the control points ({moved:e} m)"
        );
    }

    #[test]
    fn fits_a_circle_and_localizes_it() {
        let cloud = circle_cloud(0.04, 300, 0.0005);
        let m = fit_shape(&cloud, &PerceptionConfig::default()).unwrap();
        let c = m.acquisition_pose;
        assert!(
            (c.x - 0.01).abs() < 3e-4 && (c.y + 0.02).abs() < 3e-4,
            "{c:?}"
        );
        let cp: Vec<V2> = m.control_points.iter().map(|p| v2(p[0], p[1])).collect();
        // vertices of the fitted polygon lie near the circle (slightly outside: chord balance)
        for p in &cp {
            assert!((p.norm() - 0.04).abs() < 8e-4, "{}", p.norm());
        }
        assert!(m.push_points.len() > 70 && m.push_points.len() == m.push_normals.len());
        // inward normals point to the centre
        for (p, n) in m.push_points.iter().zip(&m.push_normals) {
            assert!(v2(p[0], p[1]).normalize().dot(&v2(n[0], n[1])) < -0.95);
        }
        // shift the cloud and localize from the old pose
        let moved: Vec<V2> = cloud.iter().map(|p| p + v2(0.003, -0.002)).collect();
        let e = localize(&cp, &moved, &c, &PerceptionConfig::default()).unwrap();
        assert!(
            (e.pose.x - c.x - 0.003).abs() < 1e-4 && (e.pose.y - c.y + 0.002).abs() < 1e-4,
            "{:?}",
            e.pose
        );
        assert!(e.residual_rms < 1e-3);
    }

    #[test]
    fn bad_clouds_are_errors() {
        assert!(fit_shape(&[], &PerceptionConfig::default()).is_err());
        let line: Vec<V2> = (0..50).map(|k| v2(k as f64 * 1e-3, 0.0)).collect();
        let e = fit_shape(&line, &PerceptionConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("collinear"), "{e}");
        let mut cloud = circle_cloud(0.04, 100, 0.0);
        cloud[7].x = f64::NAN;
        let e = fit_shape(&cloud, &PerceptionConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("cloud[7]"), "{e}");
        let cp = vec![v2(0.0, 0.0), v2(0.01, 0.0), v2(0.0, 0.01)];
        assert!(localize(
            &cp,
            &circle_cloud(0.04, 100, 0.0),
            &Pose::new(f64::NAN, 0.0, 0.0),
            &PerceptionConfig::default()
        )
        .is_err());
    }
}
