//! The true arm as imperfect as a real one: what [`SimArm`](super::SimArm) adds to
//! its rigid multibody from the scene's [`ArmMotionSpec`]. The encoders read the motor side;
//! the tool goes where the link side and the arm's structure take it, so the planner (which
//! reads only the encoders) never sees any of these:
//!
//! - servo lag: the commanded joints pass a first-order lag, q_f' = (q_cmd - q_f) / T with
//!   T = 1 / (2 pi f_bw), discretized exactly (q_f += (1 - e^(-h/T)) (q_cmd - q_f)): at a
//!   constant speed the arm trails its command by T, and it rounds corners;
//! - backlash: per joint, the link follows the motor through a play of width b (the play
//!   operator: the link moves only once the motor has pushed it to either side of the gap),
//!   so a reversal leaves the link b behind where the same motor angle put it before;
//! - compliance: per joint, the link twists by tau / k under the tool's weight, tau the
//!   torque about the joint axis of the weight m g hung at the TCP (pose dependent);
//! - repeatability: each rest-to-rest move draws a fresh TCP error, isotropic Gaussian with
//!   sigma = RP / 3.616 (for it, ISO 9283's RP = mean + 3 std of the distances is
//!   (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi)) sigma), no larger than RP, reached as the move
//!   progresses and held through the streamed path that follows;
//! - thermal drift: the TCP moves along a seeded direction at the stated rate per minute of
//!   motion (while any commanded joint moves).
//!
//! Everything is seeded by the spec's seed: the same scene gives the same motion.

// Joint-indexed math reads best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::ArmError;
use super::setpoint::Setpoint;
use crate::scene::arm_motion::ArmMotionSpec;

/// ISO 9283 RP over sigma for an isotropic 3D Gaussian error: the mean of the Maxwell
/// distribution, 2 sqrt(2/pi), plus three of its standard deviations, 3 sqrt(3 - 8/pi).
pub fn iso_rp_per_sigma() -> f64 {
    let pi = std::f64::consts::PI;
    2.0 * (2.0 / pi).sqrt() + 3.0 * (3.0 - 8.0 / pi).sqrt()
}

/// A commanded joint speed above this counts as motion (thermal drift), rad/s.
const MOVING_RAD_S: f64 = 1e-6;

/// Standard gravity, m/s^2 (the torques are in N m).
const GRAVITY_M_S2: f64 = 9.81;

/// The first-order lag's state.
#[derive(Debug, Clone, Copy)]
struct Lag {
    /// 1 - e^(-h/T).
    alpha: f64,
    q_rad: [f64; 6],
    qd_rad_s: [f64; 6],
}

/// The repeatability error of the current move, base frame, mm.
#[derive(Debug, Clone, Copy)]
struct RepeatMove {
    from_mm: Vector3<f64>,
    to_mm: Vector3<f64>,
    start_rad: [f64; 6],
    target_rad: [f64; 6],
    /// 0 at the move's start, 1 at its end (and through what streams after it).
    weight: f64,
}

/// The arm's imperfections and their state.
#[derive(Debug, Clone)]
pub struct Imperfection {
    spec: ArmMotionSpec,
    rng: ChaCha8Rng,
    lag: Option<Lag>,
    /// The link side of each joint's play, in motor angles, rad.
    link_play_rad: [f64; 6],
    /// Link minus motor, rad: backlash plus compliance.
    delta_rad: [f64; 6],
    repeat: RepeatMove,
    drift_direction: Unit<Vector3<f64>>,
    motion_s: f64,
}

impl Imperfection {
    /// The imperfections of `spec` for an arm at rest at `joints_rad`, stepped every `step_s`.
    pub fn new(
        spec: ArmMotionSpec,
        joints_rad: [f64; 6],
        step_s: f64,
    ) -> Result<Imperfection, ArmError> {
        check_spec(&spec)?;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let drift_direction = loop {
            let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            if let Some(unit) = Unit::try_new(v, 1e-3).filter(|_| v.norm() <= 1.0) {
                break unit;
            }
        };
        let lag = spec.servo_bandwidth_hz.map(|hz| Lag {
            alpha: 1.0 - (-step_s * 2.0 * std::f64::consts::PI * hz).exp(),
            q_rad: joints_rad,
            qd_rad_s: [0.0; 6],
        });
        Ok(Imperfection {
            spec,
            rng,
            lag,
            link_play_rad: joints_rad,
            delta_rad: [0.0; 6],
            repeat: RepeatMove {
                from_mm: Vector3::zeros(),
                to_mm: Vector3::zeros(),
                start_rad: joints_rad,
                target_rad: joints_rad,
                weight: 1.0,
            },
            drift_direction,
            motion_s: 0.0,
        })
    }

    /// The spec this arm runs with.
    pub fn spec(&self) -> &ArmMotionSpec {
        &self.spec
    }

    /// The commanded setpoints of one physics step, `before` and `after`, through the servo's
    /// lag (unchanged without one). `step_s`: the physics step.
    pub fn lagged(
        &mut self,
        before: Setpoint,
        after: Setpoint,
        step_s: f64,
    ) -> (Setpoint, Setpoint) {
        let Some(lag) = &mut self.lag else {
            return (before, after);
        };
        let lagged_before = Setpoint {
            q_rad: lag.q_rad,
            qd_rad_s: lag.qd_rad_s,
        };
        let mut next = lag.q_rad;
        for i in 0..6 {
            next[i] += lag.alpha * (after.q_rad[i] - lag.q_rad[i]);
            lag.qd_rad_s[i] = (next[i] - lag.q_rad[i]) / step_s;
        }
        lag.q_rad = next;
        (
            lagged_before,
            Setpoint {
                q_rad: next,
                qd_rad_s: lag.qd_rad_s,
            },
        )
    }

    /// Link minus motor per joint now, rad (backlash and compliance).
    pub fn delta_rad(&self) -> [f64; 6] {
        self.delta_rad
    }

    /// Updates the transmission for the motor angles `motor_rad` at the pose of the links
    /// `base_from_joints` (joint frames, their axes `joint_axes`) with the TCP at
    /// `tcp_in_base_mm` and gravity along `down_in_base`; returns link minus motor, rad.
    pub fn transmission_rad(
        &mut self,
        motor_rad: &[f64; 6],
        base_from_joints: &[Isometry3<f64>; 6],
        joint_axes: &[Unit<Vector3<f64>>; 6],
        tcp_in_base_mm: &Point3<f64>,
        down_in_base: &Unit<Vector3<f64>>,
    ) -> [f64; 6] {
        let weight_n = down_in_base.into_inner() * (self.spec.tool_mass_kg * GRAVITY_M_S2);
        for i in 0..6 {
            // The play operator: the link side stays put until the motor reaches a side.
            let half = 0.5 * self.spec.backlash_rad[i];
            let m = motor_rad[i];
            self.link_play_rad[i] = self.link_play_rad[i].clamp(m - half, m + half);
            let deflection_rad = match self.spec.joint_stiffness_nm_per_rad {
                Some(stiffness) => {
                    let axis = base_from_joints[i].rotation * joint_axes[i];
                    let lever_m = (tcp_in_base_mm
                        - Point3::from(base_from_joints[i].translation.vector))
                        * 1e-3;
                    axis.dot(&lever_m.cross(&weight_n)) / stiffness[i]
                }
                None => 0.0,
            };
            self.delta_rad[i] = (self.link_play_rad[i] - m) + deflection_rad;
        }
        self.delta_rad
    }

    /// A rest-to-rest move from `start_rad` to `target_rad` begins: a fresh repeatability
    /// error is drawn, reached as the move progresses.
    pub fn begin_move(&mut self, start_rad: [f64; 6], target_rad: [f64; 6]) {
        let now = self.repeat_offset_mm();
        let to = self.draw_repeat_error_mm();
        self.repeat = RepeatMove {
            from_mm: now,
            to_mm: to,
            start_rad,
            target_rad,
            weight: 0.0,
        };
    }

    /// Streamed motion follows: the error reached so far is held.
    pub fn hold_error(&mut self) {
        let now = self.repeat_offset_mm();
        self.repeat.from_mm = now;
        self.repeat.to_mm = now;
        self.repeat.weight = 1.0;
    }

    /// After a physics step of `step_s` with the commanded setpoint `commanded`: the move's
    /// progress and the time in motion.
    pub fn advance(&mut self, commanded: &Setpoint, step_s: f64) {
        if commanded.qd_rad_s.iter().any(|v| v.abs() > MOVING_RAD_S) {
            self.motion_s += step_s;
        }
        let r = &mut self.repeat;
        let span = (0..6)
            .map(|i| (r.target_rad[i] - r.start_rad[i]).abs())
            .fold(0.0, f64::max);
        let left = (0..6)
            .map(|i| (r.target_rad[i] - commanded.q_rad[i]).abs())
            .fold(0.0, f64::max);
        let progress = if span > 0.0 { 1.0 - left / span } else { 1.0 };
        // Never back: a move's error is reached once.
        r.weight = r.weight.max(progress.clamp(0.0, 1.0));
    }

    /// The repeatability error now, base frame, mm.
    pub fn repeat_offset_mm(&self) -> Vector3<f64> {
        let r = &self.repeat;
        r.from_mm + (r.to_mm - r.from_mm) * r.weight
    }

    /// The thermal drift now, base frame, mm.
    pub fn drift_mm(&self) -> Vector3<f64> {
        self.drift_direction.into_inner()
            * (self.spec.thermal_drift_mm_per_min * self.motion_s / 60.0)
    }

    /// The whole arm's translation now (repeatability and drift), base frame, mm.
    pub fn tcp_offset_in_base_mm(&self) -> Vector3<f64> {
        self.repeat_offset_mm() + self.drift_mm()
    }

    /// Time spent in motion so far, s.
    pub fn motion_s(&self) -> f64 {
        self.motion_s
    }

    /// A fresh error: isotropic Gaussian of sigma RP / 3.616, redrawn beyond RP.
    fn draw_repeat_error_mm(&mut self) -> Vector3<f64> {
        let rp = self.spec.repeatability_mm;
        if rp <= 0.0 {
            return Vector3::zeros();
        }
        let sigma = rp / iso_rp_per_sigma();
        loop {
            let v: Vector3<f64> =
                Vector3::from_fn(|_, _| StandardNormal.sample(&mut self.rng)) * sigma;
            if v.norm() <= rp {
                return v;
            }
        }
    }
}

/// Every number of the spec finite and in range (the scene's validation names its keys; this
/// guards an [`ArmMotionSpec`] built in code).
fn check_spec(spec: &ArmMotionSpec) -> Result<(), ArmError> {
    let bad = |field: &str, value: f64, accepted: &'static str| ArmError::InvalidConfig {
        field: format!("motion.{field}"),
        value,
        accepted,
    };
    let non_negative = |field: &str, value: f64| {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(bad(field, value, "a finite value >= 0"))
        }
    };
    non_negative("repeatability_mm", spec.repeatability_mm)?;
    non_negative("tool_mass_kg", spec.tool_mass_kg)?;
    non_negative("thermal_drift_mm_per_min", spec.thermal_drift_mm_per_min)?;
    for (j, b) in spec.backlash_rad.iter().enumerate() {
        non_negative(&format!("backlash_rad[{j}]"), *b)?;
    }
    if let Some(stiffness) = spec.joint_stiffness_nm_per_rad {
        for (j, k) in stiffness.iter().enumerate() {
            if !(k.is_finite() && *k > 0.0) {
                return Err(bad(
                    &format!("joint_stiffness_nm_per_rad[{j}]"),
                    *k,
                    "a finite stiffness > 0 N m/rad",
                ));
            }
        }
    }
    if let Some(hz) = spec.servo_bandwidth_hz
        && !(hz.is_finite() && hz > 0.0)
    {
        return Err(bad("servo_bandwidth_hz", hz, "a finite bandwidth > 0 Hz"));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
