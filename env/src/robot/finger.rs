//! The 2-link finger: kinematics, joint limits, encoders, and the Cartesian impedance servo
//! whose motor torques (τ = Jᵀ F) drive the fingertip and give the force estimate.

use crate::geometry::{v2, V2};
use crate::scenario::FingerConfig;
use nalgebra::Matrix2;

/// Planar 2-link arm, elbow-right (negative elbow angle).
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// Shoulder position, table frame.
    pub base: V2,
    /// Upper link length, m.
    pub l1: f64,
    /// Forearm length, m.
    pub l2: f64,
    /// Shoulder range, rad.
    pub q1_lim: [f64; 2],
    /// Elbow range, rad.
    pub q2_lim: [f64; 2],
}

impl Arm {
    /// From the scenario's finger settings.
    pub fn new(f: &FingerConfig) -> Arm {
        Arm {
            base: v2(f.base[0], f.base[1]),
            l1: f.link_lengths[0],
            l2: f.link_lengths[1],
            q1_lim: f.shoulder_limits,
            q2_lim: f.elbow_limits,
        }
    }

    /// Tip position for joint angles q.
    pub fn fk(&self, q: [f64; 2]) -> V2 {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        self.base + v2(self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12)
    }

    /// Joint angles reaching `p` (elbow-right), ignoring limits; None if out of reach.
    pub fn ik_unchecked(&self, p: V2) -> Option<[f64; 2]> {
        let d = p - self.base;
        let r2 = d.norm_squared();
        let c2 = (r2 - self.l1 * self.l1 - self.l2 * self.l2) / (2.0 * self.l1 * self.l2);
        if !(-1.0..=1.0).contains(&c2) {
            return None;
        }
        let q2 = -c2.acos();
        let q1 = d.y.atan2(d.x) - (self.l2 * q2.sin()).atan2(self.l1 + self.l2 * q2.cos());
        Some([q1, q2])
    }

    /// Joint angles reaching `p` within the joint limits.
    pub fn ik(&self, p: V2) -> Option<[f64; 2]> {
        self.ik_unchecked(p).filter(|q| self.within_limits(*q))
    }

    /// True if q is inside both joint ranges.
    pub fn within_limits(&self, q: [f64; 2]) -> bool {
        (self.q1_lim[0]..=self.q1_lim[1]).contains(&q[0])
            && (self.q2_lim[0]..=self.q2_lim[1]).contains(&q[1])
    }

    /// Jacobian dp/dq.
    pub fn jacobian(&self, q: [f64; 2]) -> Matrix2<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Matrix2::new(
            -self.l1 * s1 - self.l2 * s12,
            -self.l2 * s12,
            self.l1 * c1 + self.l2 * c12,
            self.l2 * c12,
        )
    }
}

/// Joint encoders: angles quantised to `counts` per revolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoders {
    /// Radians per count.
    pub resolution: f64,
}

impl Encoders {
    /// Quantise (round to the nearest count).
    pub fn read(&self, q: [f64; 2]) -> [f64; 2] {
        [
            (q[0] / self.resolution).round() * self.resolution,
            (q[1] / self.resolution).round() * self.resolution,
        ]
    }
}

/// Cartesian impedance servo with motor torque limits: F = K (x_ref − x) + D (v_ref − v),
/// τ = Jᵀ F clamped, where x and v come from the encoders (v differenced and low-pass filtered).
#[derive(Debug, Clone, PartialEq)]
pub struct Servo {
    k: f64,
    c: f64,
    tau_max: [f64; 2],
    alpha: f64,
    dt: f64,
    x_prev: V2,
    v_est: V2,
}

/// One servo update's outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoOutput {
    /// Motor torques after the limits, N·m.
    pub tau: [f64; 2],
    /// True if a torque limit was hit.
    pub saturated: bool,
    /// Tip force the motors exert (J(q_enc)^-T τ), table frame, N. This is also the robot's
    /// force estimate from motor torques.
    pub force: V2,
}

impl Servo {
    /// New servo for a control tick `dt`.
    pub fn new(f: &FingerConfig, dt: f64) -> Servo {
        Servo {
            k: f.stiffness,
            c: f.damping,
            tau_max: f.torque_limits,
            alpha: 1.0 - (-std::f64::consts::TAU * f.velocity_filter_hz * dt).exp(),
            dt,
            x_prev: V2::zeros(),
            v_est: V2::zeros(),
        }
    }

    /// Reset as if the tip had been moving steadily with velocity `v` and its encoder position
    /// one tick ago was `x_prev`.
    pub fn reset(&mut self, x_prev: V2, v: V2) {
        self.x_prev = x_prev;
        self.v_est = v;
    }

    /// One control tick from the encoder angles and the reference position and velocity.
    pub fn update(&mut self, arm: &Arm, q_enc: [f64; 2], x_ref: V2, v_ref: V2) -> ServoOutput {
        let x = arm.fk(q_enc);
        let raw = (x - self.x_prev) / self.dt;
        self.v_est += (raw - self.v_est) * self.alpha;
        self.x_prev = x;
        let f_cmd = (x_ref - x) * self.k + (v_ref - self.v_est) * self.c;
        let j = arm.jacobian(q_enc);
        let t = j.transpose() * nalgebra::Vector2::new(f_cmd.x, f_cmd.y);
        let mut tau = [t[0], t[1]];
        let mut saturated = false;
        for (tj, lim) in tau.iter_mut().zip(self.tau_max) {
            if tj.abs() > lim {
                saturated = true;
                *tj = tj.clamp(-lim, lim);
            }
        }
        let force = if saturated {
            j.transpose()
                .lu()
                .solve(&nalgebra::Vector2::new(tau[0], tau[1]))
                .map(|f| v2(f[0], f[1]))
                .unwrap_or_else(V2::zeros)
        } else {
            f_cmd
        };
        ServoOutput {
            tau,
            saturated,
            force,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_inverts_fk_and_jacobian_matches_finite_differences() {
        let arm = Arm::new(&FingerConfig::default());
        for p in [v2(0.0, 0.0), v2(0.12, -0.1), v2(-0.14, 0.14)] {
            let q = arm.ik(p).expect("reachable");
            assert!((arm.fk(q) - p).norm() < 1e-12);
            let j = arm.jacobian(q);
            let h = 1e-7;
            for k in 0..2 {
                let mut qp = q;
                qp[k] += h;
                let fd = (arm.fk(qp) - arm.fk(q)) / h;
                assert!((fd.x - j[(0, k)]).abs() < 1e-6 && (fd.y - j[(1, k)]).abs() < 1e-6);
            }
        }
        assert!(arm.ik(v2(0.0, 0.5)).is_none(), "beyond reach");
    }

    #[test]
    fn servo_static_force_is_isotropic_stiffness_times_error() {
        let f = FingerConfig::default();
        let arm = Arm::new(&f);
        let mut s = Servo::new(&f, 1e-3);
        let q = arm.ik(v2(0.0, 0.0)).unwrap();
        let x = arm.fk(q);
        s.reset(x, V2::zeros());
        let e = v2(1e-4, -2e-4);
        let out = s.update(&arm, q, x + e, V2::zeros());
        assert!((out.force - e * f.stiffness).norm() < 1e-12);
        let tau = arm.jacobian(q).transpose() * nalgebra::Vector2::new(out.force.x, out.force.y);
        assert!((tau[0] - out.tau[0]).abs() < 1e-12 && (tau[1] - out.tau[1]).abs() < 1e-12);
        // a large error saturates the motors and the force is what the clamped torques give
        let out = s.update(&arm, q, x + v2(0.05, 0.0), V2::zeros());
        assert!(
            out.saturated
                && out
                    .tau
                    .iter()
                    .zip(f.torque_limits)
                    .all(|(t, l)| t.abs() <= l)
        );
        let tau = arm.jacobian(q).transpose() * nalgebra::Vector2::new(out.force.x, out.force.y);
        assert!((tau[0] - out.tau[0]).abs() < 1e-9 && (tau[1] - out.tau[1]).abs() < 1e-9);
    }
}
