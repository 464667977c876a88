//! The support-friction model (`docs/design.md`, support friction): a stick test by a backward-Euler friction step,
//! otherwise the explicit regularised Coulomb wrench over the support cells.

use crate::geometry::lanes;
use nalgebra::{Matrix3, Vector3};
use wide::f64x4;

/// What the model decided for one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionAction {
    /// The body sticks: zero its velocity, apply no friction force.
    Stick,
    /// Apply this force (N) and torque (N·m) about the centre of mass during the step.
    Slide {
        /// Force, table frame.
        fx: f64,
        /// Force, table frame.
        fy: f64,
        /// Torque about the centre of mass.
        tau: f64,
    },
}

/// The support cells' friction data, ready for the per-step loop. The per-cell loops run four
/// cells at a time (`f64x4`; padding cells have F = 0 and contribute exact zeros) and sum the
/// four lanes in a fixed order, so the results do not depend on the machine's vector width.
#[derive(Debug, Clone)]
pub struct SupportFriction {
    /// Body-frame cell positions.
    rx: Vec<f64>,
    ry: Vec<f64>,
    /// Friction force magnitude F_i = mu_i p_i at sliding, N.
    f: Vec<f64>,
    /// The same, four cells per lane group, zero-padded.
    rx4: Vec<f64x4>,
    ry4: Vec<f64x4>,
    f4: Vec<f64x4>,
    /// Σ F_i and Σ F_i |r_i|.
    sum_f: f64,
    sum_fr: f64,
    mass: f64,
    inertia: f64,
    eps: f64,
    // Scratch: world-frame cell offsets (lane groups), for the rotation (bits of cos, sin) in
    // `rot`.
    wx: Vec<f64x4>,
    wy: Vec<f64x4>,
    rot: Option<(u64, u64)>,
}

/// (l0 + l1) + (l2 + l3): one summation order everywhere (`reduce_add` differs with AVX).
#[inline]
fn total(v: f64x4) -> f64 {
    let a = v.to_array();
    (a[0] + a[1]) + (a[2] + a[3])
}

impl SupportFriction {
    /// New model: body-frame cells, per-cell F_i = mu_i p_i, body mass and inertia, and the
    /// regularisation speed ε (m/s).
    pub fn new(rx: Vec<f64>, ry: Vec<f64>, f: Vec<f64>, mass: f64, inertia: f64, eps: f64) -> Self {
        let groups = rx.len().div_ceil(4);
        let mut s = SupportFriction {
            rx4: lanes(&rx, 0.0),
            ry4: lanes(&ry, 0.0),
            f4: vec![],
            rx,
            ry,
            f: vec![],
            sum_f: 0.0,
            sum_fr: 0.0,
            mass,
            inertia,
            eps,
            wx: vec![f64x4::ZERO; groups],
            wy: vec![f64x4::ZERO; groups],
            rot: None,
        };
        s.set_forces(f);
        s
    }

    /// Replace the per-cell sliding forces F_i (e.g. after drawing a per-push variation).
    pub fn set_forces(&mut self, f: Vec<f64>) {
        self.sum_f = f.iter().sum();
        self.sum_fr = f
            .iter()
            .zip(self.rx.iter().zip(&self.ry))
            .map(|(fi, (x, y))| fi * x.hypot(*y))
            .sum();
        self.f4 = lanes(&f, 0.0);
        self.f = f;
    }

    /// Per-cell sliding forces F_i, N.
    pub fn forces(&self) -> &[f64] {
        &self.f
    }

    /// Decide the friction for a step of length `h` for a body of rotation (c, s) moving with
    /// twist `u0` = (vx, vy, ω) at its centre of mass.
    pub fn step(&mut self, c: f64, s: f64, u0: [f64; 3], h: f64) -> FrictionAction {
        let u0v = Vector3::new(u0[0], u0[1], u0[2]);
        let may_stick = self.may_stick(u0, h);
        let e0 = 0.5 * self.kinetic(&u0v);
        if may_stick && e0 == 0.0 {
            return FrictionAction::Stick;
        }
        // the cells' world offsets, unless the body has not turned since the last call
        let rot = (c.to_bits(), s.to_bits());
        if self.rot != Some(rot) {
            let (c4, s4) = (f64x4::splat(c), f64x4::splat(s));
            for (g, (x, y)) in self.rx4.iter().zip(&self.ry4).enumerate() {
                self.wx[g] = c4 * *x - s4 * *y;
                self.wy[g] = s4 * *x + c4 * *y;
            }
            self.rot = Some(rot);
        }
        if may_stick {
            // None: an iterate already beat e0, so the minimiser does too (see implicit_step)
            if let Some(us) = self.implicit_step(&u0v, h, e0) {
                let d = us - u0v;
                let e_star = 0.5 * self.kinetic(&d) + h * self.dissipation(&us, 0.0);
                if e0 <= e_star {
                    return FrictionAction::Stick;
                }
            }
        }
        let (fx, fy, tau) = self.wrench(u0);
        FrictionAction::Slide { fx, fy, tau }
    }

    /// Necessary condition for sticking: the momentum must be absorbable in one step of `h`.
    fn may_stick(&self, u0: [f64; 3], h: f64) -> bool {
        let p_lin = self.mass * u0[0].hypot(u0[1]);
        let p_ang = self.inertia * u0[2].abs();
        p_lin <= h * self.sum_f && p_ang <= h * self.sum_fr
    }

    fn kinetic(&self, u: &Vector3<f64>) -> f64 {
        self.mass * (u[0] * u[0] + u[1] * u[1]) + self.inertia * u[2] * u[2]
    }

    /// Σ F_i sqrt(|v_i(u)|² + eps²).
    fn dissipation(&self, u: &Vector3<f64>, eps: f64) -> f64 {
        let e2 = f64x4::splat(eps * eps);
        let (ux, uy, w) = (f64x4::splat(u[0]), f64x4::splat(u[1]), f64x4::splat(u[2]));
        let mut acc = f64x4::ZERO;
        for g in 0..self.f4.len() {
            let vx = ux - w * self.wy[g];
            let vy = uy + w * self.wx[g];
            acc += self.f4[g] * (vx * vx + vy * vy + e2).sqrt();
        }
        total(acc)
    }

    /// The regularised Coulomb wrench at twist `u` (force x, y and torque about the COM), using
    /// the world offsets of the last [`Self::step`] call.
    fn wrench(&self, u: [f64; 3]) -> (f64, f64, f64) {
        let e2 = f64x4::splat(self.eps * self.eps);
        let (ux, uy, w) = (f64x4::splat(u[0]), f64x4::splat(u[1]), f64x4::splat(u[2]));
        let (mut fx, mut fy, mut tz) = (f64x4::ZERO, f64x4::ZERO, f64x4::ZERO);
        for g in 0..self.f4.len() {
            let (wx, wy) = (self.wx[g], self.wy[g]);
            let vx = ux - w * wy;
            let vy = uy + w * wx;
            let k = -self.f4[g] / (vx * vx + vy * vy + e2).sqrt();
            let (gx, gy) = (k * vx, k * vy);
            fx += gx;
            fy += gy;
            tz += wx * gy - wy * gx;
        }
        (total(fx), total(fy), total(tz))
    }

    /// u* = argmin ½|u − u0|²_M + h Σ F_i sqrt(|v_i(u)|² + ε²) by damped Newton, or None as
    /// soon as an iterate's objective falls below `stop` (by more than a relative 1e-12). The
    /// stick test needs only whether e* = ½|u* − u0|²_M + h Σ F_i |v_i(u*)| reaches e0; the
    /// line search only accepts descent, and the ε term makes the objective at least e* at u*,
    /// so an iterate below e0 means e* < e0 (the body slides) and the remaining iterations
    /// cannot change that. The margin covers the two kinetic-energy expressions rounding
    /// differently (a few ulps), which would matter only at ties much smaller than the ε term.
    fn implicit_step(&self, u0: &Vector3<f64>, h: f64, stop: f64) -> Option<Vector3<f64>> {
        let m = Matrix3::from_diagonal(&Vector3::new(self.mass, self.mass, self.inertia));
        let e2 = self.eps * self.eps;
        let obj = |u: &Vector3<f64>| {
            let d = u - u0;
            0.5 * (d.transpose() * m * d)[0] + h * self.dissipation(u, self.eps)
        };
        let stop = stop * (1.0 - 1e-12);
        let mut u = *u0 * 0.5;
        let mut fu = obj(&u);
        if fu < stop {
            return None;
        }
        for _ in 0..40 {
            let mut g = m * (u - u0);
            let mut hm = m;
            // per-lane sums of the gradient and the (symmetric) Hessian terms
            let h4 = f64x4::splat(h);
            let (ux, uy, w) = (f64x4::splat(u[0]), f64x4::splat(u[1]), f64x4::splat(u[2]));
            let one = f64x4::ONE;
            let mut acc = [f64x4::ZERO; 9];
            for gi in 0..self.f4.len() {
                let (wx, wy) = (self.wx[gi], self.wy[gi]);
                let vx = ux - w * wy;
                let vy = uy + w * wx;
                let s2 = vx * vx + vy * vy + e2;
                let k = h4 * self.f4[gi] / s2.sqrt();
                // J_i = [[1, 0, -wy], [0, 1, wx]]
                acc[0] += k * vx;
                acc[1] += k * vy;
                acc[2] += k * (-wy * vx + wx * vy);
                // (I - v vᵀ / s²) k, mapped through J_i
                let a = k * (one - vx * vx / s2);
                let b = -k * vx * vy / s2;
                let d = k * (one - vy * vy / s2);
                let j0 = -wy * a + wx * b; // row for ω coupling with x
                let j1 = -wy * b + wx * d;
                acc[3] += a;
                acc[4] += b;
                acc[5] += d;
                acc[6] += j0;
                acc[7] += j1;
                acc[8] += -wy * j0 + wx * j1;
            }
            let t = acc.map(total);
            g[0] += t[0];
            g[1] += t[1];
            g[2] += t[2];
            hm[(0, 0)] += t[3];
            hm[(0, 1)] += t[4];
            hm[(1, 0)] += t[4];
            hm[(1, 1)] += t[5];
            hm[(0, 2)] += t[6];
            hm[(2, 0)] += t[6];
            hm[(1, 2)] += t[7];
            hm[(2, 1)] += t[7];
            hm[(2, 2)] += t[8];
            let Some(step) = hm.cholesky().map(|c| c.solve(&(-g))) else {
                break;
            };
            let mut t = 1.0;
            let mut improved = false;
            for _ in 0..30 {
                let cand = u + step * t;
                let fc = obj(&cand);
                if fc <= fu {
                    u = cand;
                    fu = fc;
                    improved = true;
                    break;
                }
                t *= 0.5;
            }
            if fu < stop {
                return None;
            }
            if !improved || (step * t).abs().max() < 1e-12 {
                break;
            }
        }
        Some(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> SupportFriction {
        // 4 cells on a square, 1 kg, F_i = 1 N each.
        let rx = vec![0.01, -0.01, -0.01, 0.01];
        let ry = vec![0.01, 0.01, -0.01, -0.01];
        SupportFriction::new(rx, ry, vec![1.0; 4], 1.0, 2e-4, 1e-5)
    }

    #[test]
    fn slow_body_sticks_fast_body_slides_with_coulomb_force() {
        let mut f = ring();
        // momentum 1e-4 kg m/s < h ΣF = 4e-3 → sticks
        assert_eq!(
            f.step(1.0, 0.0, [1e-4, 0.0, 0.0], 1e-3),
            FrictionAction::Stick
        );
        // pure translation at 1 m/s: force is −ΣF along the motion, no torque
        match f.step(1.0, 0.0, [1.0, 0.0, 0.0], 1e-3) {
            FrictionAction::Slide { fx, fy, tau } => {
                assert!((fx + 4.0).abs() < 1e-9 && fy.abs() < 1e-12 && tau.abs() < 1e-12);
            }
            a => panic!("{a:?}"),
        }
    }

    #[test]
    fn lane_sums_match_a_scalar_reference_with_padded_cells() {
        // 7 cells: one lane group padded with a zero cell; a rotated body sliding and spinning
        let mut s = crate::rng::Stream::new(9, crate::rng::Purpose::Task);
        let rx: Vec<f64> = (0..7).map(|_| s.range(-0.03, 0.03)).collect();
        let ry: Vec<f64> = (0..7).map(|_| s.range(-0.03, 0.03)).collect();
        let fs: Vec<f64> = (0..7).map(|_| s.range(0.1, 1.0)).collect();
        let mut f = SupportFriction::new(rx.clone(), ry.clone(), fs.clone(), 0.5, 1e-4, 1e-5);
        let (th, u) = (0.7f64, [0.02, -0.01, 0.8]);
        let (c, sn) = (th.cos(), th.sin());
        let (mut ex, mut ey, mut et) = (0.0, 0.0, 0.0);
        for i in 0..7 {
            let (wx, wy) = (c * rx[i] - sn * ry[i], sn * rx[i] + c * ry[i]);
            let (vx, vy) = (u[0] - u[2] * wy, u[1] + u[2] * wx);
            let k = -fs[i] / (vx * vx + vy * vy + 1e-10).sqrt();
            ex += k * vx;
            ey += k * vy;
            et += wx * k * vy - wy * k * vx;
        }
        match f.step(c, sn, u, 1e-3) {
            FrictionAction::Slide { fx, fy, tau } => {
                for (a, b) in [(fx, ex), (fy, ey), (tau, et)] {
                    assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-3), "{a} vs {b}");
                }
            }
            a => panic!("{a:?}"),
        }
    }

    #[test]
    fn pure_spin_gives_opposing_torque() {
        let mut f = ring();
        match f.step(1.0, 0.0, [0.0, 0.0, 10.0], 1e-3) {
            FrictionAction::Slide { fx, fy, tau } => {
                let r = 0.01f64 * 2f64.sqrt();
                assert!(fx.abs() < 1e-12 && fy.abs() < 1e-12);
                assert!((tau + 4.0 * r).abs() < 1e-9, "{tau}");
            }
            a => panic!("{a:?}"),
        }
    }

    #[test]
    fn near_threshold_momentum_is_decided_by_the_implicit_step() {
        let mut f = ring();
        // momentum just below h ΣF: the backward-Euler step ends at rest → stick
        assert_eq!(
            f.step(1.0, 0.0, [3.9e-3, 0.0, 0.0], 1e-3),
            FrictionAction::Stick
        );
        // above: slides
        assert!(matches!(
            f.step(1.0, 0.0, [4.1e-3, 0.0, 0.0], 1e-3),
            FrictionAction::Slide { .. }
        ));
    }

    #[test]
    fn early_exit_of_the_stick_test_never_changes_the_decision() {
        // Random bodies (uneven cells, turned) and momenta around the stick threshold: the
        // decision with the early exit equals the one from the full Newton solve.
        let mut s = crate::rng::Stream::new(21, crate::rng::Purpose::Task);
        let (mut exits, mut sticks, mut n) = (0, 0, 0);
        for _ in 0..300 {
            let k = 5 + (s.uniform() * 40.0) as usize;
            let rx: Vec<f64> = (0..k).map(|_| s.range(-0.04, 0.04)).collect();
            let ry: Vec<f64> = (0..k).map(|_| s.range(-0.02, 0.02)).collect();
            let fs: Vec<f64> = (0..k).map(|_| s.range(0.005, 0.05)).collect();
            let mut f = SupportFriction::new(rx, ry, fs, 0.15, 1e-4, 1e-5);
            let (th, h) = (s.range(-3.0, 3.0), 0.0025);
            let (c, sn) = (th.cos(), th.sin());
            let scale = s.range(0.2, 1.5) * h * f.sum_f / f.mass;
            let u0 = [
                s.range(-1.0, 1.0) * scale,
                s.range(-1.0, 1.0) * scale,
                s.range(-1.0, 1.0) * scale / 0.03,
            ];
            let got = f.step(c, sn, u0, h);
            let u0v = Vector3::new(u0[0], u0[1], u0[2]);
            if !f.may_stick(u0, h) {
                continue;
            }
            n += 1;
            let e0 = 0.5 * f.kinetic(&u0v);
            let full = f.implicit_step(&u0v, h, f64::NEG_INFINITY).unwrap();
            let d = full - u0v;
            let e_star = 0.5 * f.kinetic(&d) + h * f.dissipation(&full, 0.0);
            let want_stick = e0 <= e_star;
            exits += f.implicit_step(&u0v, h, e0).is_none() as usize;
            sticks += want_stick as usize;
            assert_eq!(got == FrictionAction::Stick, want_stick, "u0 {u0:?}");
        }
        // both outcomes and the early exit were exercised
        assert!(
            n > 100 && sticks > 10 && n - sticks > 10 && exits > 10,
            "{n} {sticks} {exits}"
        );
    }
}
