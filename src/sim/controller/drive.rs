//! The arm the twin's controller drives, behind the [`ArmDrive`] trait, and [`KinematicArm`],
//! a joint-space implementation (per-joint trapezoidal velocity profiles within speed and
//! acceleration limits, synchronized by the controller's choice of per-joint speeds), stepped
//! at [`TICK_S`] (250 Hz) in simulated time. The rapier multibody arm (`sim::arm::SimArm`)
//! implements the same trait, in `sim/arm/drive.rs`: this is the only arm interface.

use crate::robot::{JointLimits, Joints};

/// The controller's step, seconds (250 Hz).
pub const TICK_S: f64 = 1.0 / 250.0;

/// An arm the controller can command. Angles in radians, ROS-Industrial convention; time is
/// simulated time advanced only by [`ArmDrive::step`].
pub trait ArmDrive: Send {
    /// Measured joint angles (what the encoders read; the controller reports these).
    fn joints(&self) -> Joints;
    /// Measured joint speeds, rad/s.
    fn velocities(&self) -> Joints;
    /// Move towards `target`, each joint at most at `speed_rad_s[i]` (> 0) and accelerating at
    /// most at its limit scaled by `speed_rad_s[i] / limit`, so that joints given speeds in
    /// proportion to their distance arrive together. Replaces any earlier target; may be
    /// called every step with a moving target (path tracking).
    fn command(&mut self, target: &Joints, speed_rad_s: &Joints);
    /// Servo setpoint for path motion: be at `position` moving at `velocity` (rad/s) now; called
    /// every step with a setpoint that moves within the speed limits (the velocity is the
    /// feed-forward term). A real servo (or the rapier arm) lags; the kinematic arm does not.
    fn track(&mut self, position: &Joints, velocity: &Joints);
    /// Advance the simulation by `dt_s` seconds.
    fn step(&mut self, dt_s: f64);
    /// Decelerate every joint to rest as fast as the stop limits allow, and hold there.
    fn stop(&mut self);
    /// At rest: on the last target (after a command) or wherever the stop ended.
    fn is_settled(&self) -> bool;
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Tracking,
    Stopping,
}

/// A massless arm that follows commands exactly within its limits.
#[derive(Debug, Clone)]
pub struct KinematicArm {
    limits: JointLimits,
    q: Joints,
    v: Joints,
    target: Joints,
    speed_rad_s: Joints,
    accel_rad_s2: Joints,
    mode: Mode,
    /// Set by track(): the next step keeps the setpoint instead of integrating.
    holding: bool,
}

impl KinematicArm {
    /// An arm at rest at `joints`.
    pub fn new(limits: JointLimits, joints: Joints) -> Self {
        Self {
            speed_rad_s: limits.speed_rad_s,
            accel_rad_s2: limits.accel_rad_s2,
            limits,
            q: joints,
            v: [0.0; 6],
            target: joints,
            mode: Mode::Tracking,
            holding: false,
        }
    }
}

impl ArmDrive for KinematicArm {
    fn joints(&self) -> Joints {
        self.q
    }

    fn velocities(&self) -> Joints {
        self.v
    }

    fn command(&mut self, target: &Joints, speed_rad_s: &Joints) {
        for i in 0..6 {
            let limit = self.limits.speed_rad_s[i];
            let speed = if speed_rad_s[i].is_finite() {
                speed_rad_s[i].clamp(0.0, limit)
            } else {
                0.0
            };
            self.speed_rad_s[i] = speed;
            self.accel_rad_s2[i] = self.limits.accel_rad_s2[i] * (speed / limit);
            self.target[i] = if target[i].is_finite() {
                target[i].clamp(self.limits.min_rad[i], self.limits.max_rad[i])
            } else {
                self.q[i]
            };
        }
        self.mode = Mode::Tracking;
        self.holding = false;
    }

    fn track(&mut self, position: &Joints, velocity: &Joints) {
        for i in 0..6 {
            if position[i].is_finite() && velocity[i].is_finite() {
                let limit = self.limits.speed_rad_s[i];
                self.q[i] = position[i].clamp(self.limits.min_rad[i], self.limits.max_rad[i]);
                self.v[i] = velocity[i].clamp(-limit, limit);
            }
            self.target[i] = self.q[i];
            self.speed_rad_s[i] = self.limits.speed_rad_s[i];
            self.accel_rad_s2[i] = self.limits.accel_rad_s2[i];
        }
        self.mode = Mode::Tracking;
        self.holding = true;
    }

    fn step(&mut self, dt_s: f64) {
        if self.holding {
            // Setpoint streaming: the next call to track() moves the arm.
            self.holding = false;
            return;
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        for i in 0..6 {
            match self.mode {
                Mode::Stopping => {
                    let dv = self.limits.stop_decel_rad_s2[i] * dt_s;
                    let v = self.v[i];
                    let v_new = if v.abs() <= dv {
                        0.0
                    } else {
                        v - dv * v.signum()
                    };
                    self.q[i] += 0.5 * (v + v_new) * dt_s;
                    self.v[i] = v_new;
                    self.target[i] = self.q[i];
                }
                Mode::Tracking => {
                    let error = self.target[i] - self.q[i];
                    let accel = self.accel_rad_s2[i];
                    let full_accel = self.limits.accel_rad_s2[i];
                    if accel <= 0.0 || self.speed_rad_s[i] <= 0.0 {
                        // No speed allowed: brake to rest.
                        let dv = full_accel * dt_s;
                        let v = self.v[i];
                        self.v[i] = if v.abs() <= dv {
                            0.0
                        } else {
                            v - dv * v.signum()
                        };
                        self.q[i] += self.v[i] * dt_s;
                        continue;
                    }
                    // Fastest speed from which braking at `accel` in steps of dt (position
                    // advanced with the new speed) still stops on the target.
                    let h = accel * dt_s;
                    let brake_speed = h * ((0.25 + 2.0 * error.abs() / (h * dt_s)).sqrt() - 0.5);
                    let wanted = error.signum() * self.speed_rad_s[i].min(brake_speed);
                    let v = self.v[i];
                    // Speed up at the scaled acceleration, brake at the full one.
                    let braking = wanted.abs() < v.abs() || wanted * v < 0.0;
                    let dv_max = if braking {
                        full_accel.max(accel)
                    } else {
                        accel
                    } * dt_s;
                    let v_new = v + (wanted - v).clamp(-dv_max, dv_max);
                    let step = v_new * dt_s;
                    if step.abs() >= error.abs() && v_new.abs() <= full_accel * dt_s * 2.0 {
                        self.q[i] = self.target[i];
                        self.v[i] = 0.0;
                    } else {
                        self.q[i] += step;
                        self.v[i] = v_new;
                    }
                }
            }
        }
    }

    fn stop(&mut self) {
        self.mode = Mode::Stopping;
        self.holding = false;
    }

    fn is_settled(&self) -> bool {
        self.v.iter().all(|v| *v == 0.0) && (self.mode == Mode::Stopping || self.q == self.target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_until_settled(arm: &mut KinematicArm, max_s: f64) -> f64 {
        let mut t = 0.0;
        while !arm.is_settled() && t < max_s {
            arm.step(TICK_S);
            t += TICK_S;
        }
        t
    }

    #[test]
    fn reaches_target_in_trapezoid_time() {
        let limits = JointLimits::arcmate_100ib();
        let mut arm = KinematicArm::new(limits.clone(), [0.0; 6]);
        // J1 by 90 deg at full speed 150 deg/s, accel 600 deg/s^2: 90/150 + 0.25 = 0.85 s.
        let target = [90f64.to_radians(), 0.0, 0.0, 0.0, 0.0, 0.0];
        arm.command(&target, &limits.speed_rad_s);
        let t = run_until_settled(&mut arm, 5.0);
        assert_eq!(arm.joints(), target);
        assert!((t - 0.85).abs() < 0.03, "{t}");
    }

    #[test]
    fn never_exceeds_speed_and_stops_within_80_ms() {
        let limits = JointLimits::arcmate_100ib();
        let mut arm = KinematicArm::new(limits.clone(), [0.0; 6]);
        arm.command(&[2.0, 1.0, -1.0, 3.0, 2.0, 6.0], &limits.speed_rad_s);
        for _ in 0..100 {
            arm.step(TICK_S);
            for i in 0..6 {
                assert!(arm.velocities()[i].abs() <= limits.speed_rad_s[i] + 1e-12);
            }
        }
        arm.stop();
        let t = run_until_settled(&mut arm, 1.0);
        assert!(t <= 0.08 + TICK_S + 1e-9, "{t}");
        assert!(arm.velocities().iter().all(|v| *v == 0.0));
    }
}
