//! The twin controller's setpoint generator: the commanded joint trajectory, sampled at the
//! physics rate and limited in velocity and acceleration per joint. It knows no physics; the
//! servo in [`super::dynamics`] tracks what it emits.
//!
//! Two layers:
//! 1. A reference built from a queue of segments, run back to back:
//!    - [`Timing::SpeedFraction`] (Fanuc FINE): rest to rest, all joints synchronized on one
//!      time-optimal trapezoidal profile whose speeds are the joint limits times the fraction;
//!    - [`Timing::Duration`] (streaming, Fanuc CNT-like): constant joint velocity over the
//!      duration (stretched if a joint would exceed its speed limit), no stop between
//!      consecutive streamed waypoints; the arm comes to rest after the last one.
//! 2. A limiter that follows the reference (deadbeat near it, a square-root braking law far
//!    from it: v = sqrt(2 a (|e| - a h^2 / 2)) towards the reference) and clamps each joint's
//!    velocity and acceleration: the setpoints never exceed the limits, whatever is queued.
//!
//! A feasible reference (every trapezoid, and streamed waypoints whose velocity changes need
//! less than the acceleration limit) is followed exactly at the sampling instants.
//! [`SetpointGenerator::stop`] drops the queue and brings every joint to rest along the current
//! direction of motion, the joints decelerating together, as fast as the acceleration limits
//! allow: from full speed in `speed / accel` (70 ms for the ArcMate model).

// Joint-indexed math reads best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;

use super::ArmError;
use super::model::{ArmModel, check_joints_within};

/// How a queued waypoint is timed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Timing {
    /// Reach the waypoint in this many seconds at constant joint velocity, streaming on to the
    /// next waypoint without stopping (stretched if a joint would exceed its speed limit).
    Duration(f64),
    /// Stop at the waypoint (Fanuc FINE), moving with joint speeds limited to this fraction
    /// (0 < f <= 1) of the speed limits.
    SpeedFraction(f64),
}

/// One commanded sample: joint angles and velocities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// Commanded joint angles, rad.
    pub q_rad: [f64; 6],
    /// Commanded joint velocities, rad/s (the last step's displacement over the step).
    pub qd_rad_s: [f64; 6],
}

/// A queued waypoint, not started yet.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Waypoint {
    id: u64,
    target_rad: [f64; 6],
    timing: Timing,
}

/// Normalized path parameter s in [0, 1] over time.
#[derive(Clone, Copy, Debug)]
enum Profile {
    /// s = t / duration.
    Linear,
    /// Accelerate at `accel` for `ramp_s`, cruise at `peak`, decelerate symmetrically.
    Trapezoid { ramp_s: f64, peak: f64, accel: f64 },
}

/// The segment being run.
#[derive(Clone, Copy, Debug)]
struct Active {
    id: u64,
    start_rad: [f64; 6],
    end_rad: [f64; 6],
    start_s: f64,
    duration_s: f64,
    profile: Profile,
}

impl Active {
    /// Reference angles and velocities at time `t_s`, inside the segment.
    fn sample(&self, t_s: f64) -> ([f64; 6], [f64; 6]) {
        let t = (t_s - self.start_s).clamp(0.0, self.duration_s);
        let (s, sd) = match self.profile {
            Profile::Linear => (t / self.duration_s, 1.0 / self.duration_s),
            Profile::Trapezoid {
                ramp_s,
                peak,
                accel,
            } => {
                if t < ramp_s {
                    (0.5 * accel * t * t, accel * t)
                } else if t <= self.duration_s - ramp_s {
                    (0.5 * accel * ramp_s * ramp_s + peak * (t - ramp_s), peak)
                } else {
                    let left = self.duration_s - t;
                    (1.0 - 0.5 * accel * left * left, accel * left)
                }
            }
        };
        let mut r = [0.0; 6];
        let mut rd = [0.0; 6];
        for j in 0..6 {
            let delta = self.end_rad[j] - self.start_rad[j];
            r[j] = self.start_rad[j] + s * delta;
            rd[j] = sd * delta;
        }
        (r, rd)
    }
}

/// The commanded joint trajectory, sampled every `step_s`, within the joint limits.
#[derive(Clone, Debug)]
pub struct SetpointGenerator {
    joint_min_rad: [f64; 6],
    joint_max_rad: [f64; 6],
    speed_rad_s: [f64; 6],
    accel_rad_s2: [f64; 6],
    step_s: f64,
    steps: u64,
    q_rad: [f64; 6],
    qd_rad_s: [f64; 6],
    /// Where the reference rests when no segment runs.
    hold_rad: [f64; 6],
    /// When the last segment ended (the next one starts then, or now if later).
    free_since_s: f64,
    active: Option<Active>,
    queue: VecDeque<Waypoint>,
    /// Per-joint deceleration while stopping, rad/s^2.
    stopping: Option<[f64; 6]>,
    /// The id the next queued waypoint gets.
    next_id: u64,
    /// The id of the last waypoint whose segment ran to its end (0: none yet).
    completed_id: u64,
}

/// Segment ends this close to a sampling instant count as reached, s.
const TIME_SLACK_S: f64 = 1e-9;

/// Below this distance to a resting reference the setpoint snaps onto it, rad.
const SNAP_RAD: f64 = 1e-12;

impl SetpointGenerator {
    /// A generator at rest at `start_rad`, sampling every `step_s` seconds, with the limits of
    /// `model`. `start_rad` is not checked against the limits (the arm may start anywhere).
    pub fn new(
        model: &ArmModel,
        start_rad: [f64; 6],
        step_s: f64,
    ) -> Result<SetpointGenerator, ArmError> {
        model.validate()?;
        if !(step_s.is_finite() && step_s > 0.0 && step_s <= 0.004) {
            return Err(ArmError::InvalidStep {
                value_s: step_s,
                accepted: "a physics step > 0 and <= 0.004 s (250 Hz or faster)",
            });
        }
        if let Some(joint) = start_rad.iter().position(|q| !q.is_finite()) {
            return Err(ArmError::NonFiniteJoint { joint: joint + 1 });
        }
        Ok(SetpointGenerator {
            joint_min_rad: model.joint_min_rad,
            joint_max_rad: model.joint_max_rad,
            speed_rad_s: model.speed_limits_rad_s,
            accel_rad_s2: model.accel_limits_rad_s2,
            step_s,
            steps: 0,
            q_rad: start_rad,
            qd_rad_s: [0.0; 6],
            hold_rad: start_rad,
            free_since_s: 0.0,
            active: None,
            queue: VecDeque::new(),
            stopping: None,
            next_id: 1,
            completed_id: 0,
        })
    }

    /// The sampling step, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Time of the current setpoint, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.step_s
    }

    /// The current setpoint.
    pub fn setpoint(&self) -> Setpoint {
        Setpoint {
            q_rad: self.q_rad,
            qd_rad_s: self.qd_rad_s,
        }
    }

    /// Where the commanded motion ends once everything queued has run.
    pub fn final_target_rad(&self) -> [f64; 6] {
        if self.stopping.is_some() && self.queue.is_empty() {
            return self.q_rad;
        }
        self.queue
            .back()
            .map(|w| w.target_rad)
            .or(self.active.map(|a| a.end_rad))
            .unwrap_or(self.hold_rad)
    }

    /// True when nothing is queued or running and the setpoint rests on its target.
    pub fn is_idle(&self) -> bool {
        self.stopping.is_none()
            && self.active.is_none()
            && self.queue.is_empty()
            && self.qd_rad_s.iter().all(|v| *v == 0.0)
            && self.q_rad == self.hold_rad
    }

    /// Number of waypoints queued and not started yet.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// The id of the last waypoint reached by the setpoint (its segment ran to the end; for a
    /// streamed waypoint the setpoint then moves on), 0 if none. Ids count up from 1 in the
    /// order waypoints are queued; waypoints dropped by a stop or a new target never complete.
    pub fn last_completed_waypoint(&self) -> u64 {
        self.completed_id
    }

    fn queue_waypoint(&mut self, target_rad: [f64; 6], timing: Timing) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.queue.push_back(Waypoint {
            id,
            target_rad,
            timing,
        });
        id
    }

    fn check_target(&self, target_rad: &[f64; 6]) -> Result<(), ArmError> {
        check_joints_within(target_rad, &self.joint_min_rad, &self.joint_max_rad)
    }

    fn check_timing(timing: Timing) -> Result<(), ArmError> {
        match timing {
            Timing::Duration(d) if !(d.is_finite() && d >= 0.0) => {
                Err(ArmError::InvalidDuration { value_s: d })
            }
            Timing::SpeedFraction(f) if !(f.is_finite() && f > 0.0 && f <= 1.0) => {
                Err(ArmError::InvalidSpeedFraction { value: f })
            }
            _ => Ok(()),
        }
    }

    /// Queues a waypoint after everything already queued and returns its id (see
    /// [`Self::last_completed_waypoint`]). A bad target or timing is refused and nothing
    /// changes. Waypoints queued during a stop start once the arm is at rest.
    pub fn push_waypoint(&mut self, target_rad: [f64; 6], timing: Timing) -> Result<u64, ArmError> {
        self.check_target(&target_rad)?;
        Self::check_timing(timing)?;
        Ok(self.queue_waypoint(target_rad, timing))
    }

    /// Replaces whatever is queued or running by one rest-to-rest move to `target_rad` at
    /// `speed_fraction` of the speed limits, starting from the current setpoint (the limiter
    /// blends out of any motion in progress). Asking again for the move already last in the
    /// queue changes nothing (and returns the id it had), so a controller may repeat it every
    /// cycle. Returns the move's waypoint id.
    pub fn set_target(
        &mut self,
        target_rad: [f64; 6],
        speed_fraction: f64,
    ) -> Result<u64, ArmError> {
        self.check_target(&target_rad)?;
        let timing = Timing::SpeedFraction(speed_fraction);
        Self::check_timing(timing)?;
        let already = match (self.queue.back(), self.active) {
            (Some(last), None) if self.queue.len() == 1 => {
                (last.target_rad == target_rad && last.timing == timing).then_some(last.id)
            }
            (None, Some(active)) => (active.end_rad == target_rad
                && matches!(active.profile, Profile::Trapezoid { .. }))
            .then_some(active.id),
            (None, None) if self.stopping.is_none() && self.hold_rad == target_rad => {
                Some(self.completed_id)
            }
            _ => None,
        };
        if let Some(id) = already {
            return Ok(id);
        }
        self.queue.clear();
        if self.active.take().is_some() {
            self.hold_rad = self.q_rad;
            self.free_since_s = self.time_s();
        }
        Ok(self.queue_waypoint(target_rad, timing))
    }

    /// Drops everything queued and brings the setpoint to rest as fast as the acceleration
    /// limits allow, all joints decelerating together along the current direction of motion.
    pub fn stop(&mut self) {
        self.queue.clear();
        self.active = None;
        let stop_s = (0..6)
            .map(|j| self.qd_rad_s[j].abs() / self.accel_rad_s2[j])
            .fold(0.0, f64::max);
        if stop_s > 0.0 {
            self.stopping = Some(std::array::from_fn(|j| self.qd_rad_s[j].abs() / stop_s));
        } else {
            self.stopping = None;
            self.hold_rad = self.q_rad;
            self.free_since_s = self.time_s();
        }
    }

    /// Starts the next queued waypoint, if any, from the resting reference.
    fn activate_next(&mut self, now_s: f64) -> bool {
        let Some(waypoint) = self.queue.pop_front() else {
            return false;
        };
        let start = self.hold_rad;
        let end = waypoint.target_rad;
        let lengths: [f64; 6] = std::array::from_fn(|j| (end[j] - start[j]).abs());
        let start_s = self.free_since_s.max(now_s);
        let (duration_s, profile) = match waypoint.timing {
            Timing::Duration(d) => {
                let fastest = (0..6)
                    .map(|j| lengths[j] / self.speed_rad_s[j])
                    .fold(0.0, f64::max);
                (d.max(fastest), Profile::Linear)
            }
            Timing::SpeedFraction(f) => {
                let mut speed = f64::INFINITY;
                let mut accel = f64::INFINITY;
                for j in 0..6 {
                    if lengths[j] > 0.0 {
                        speed = speed.min(self.speed_rad_s[j] * f / lengths[j]);
                        accel = accel.min(self.accel_rad_s2[j] / lengths[j]);
                    }
                }
                if speed.is_finite() && accel.is_finite() {
                    if speed * speed / accel >= 1.0 {
                        let ramp_s = (1.0 / accel).sqrt();
                        (
                            2.0 * ramp_s,
                            Profile::Trapezoid {
                                ramp_s,
                                peak: accel * ramp_s,
                                accel,
                            },
                        )
                    } else {
                        let ramp_s = speed / accel;
                        (
                            1.0 / speed + ramp_s,
                            Profile::Trapezoid {
                                ramp_s,
                                peak: speed,
                                accel,
                            },
                        )
                    }
                } else {
                    (0.0, Profile::Linear)
                }
            }
        };
        self.active = Some(Active {
            id: waypoint.id,
            start_rad: start,
            end_rad: end,
            start_s,
            duration_s,
            profile,
        });
        true
    }

    /// The reference at time `t_s`, running and retiring segments as time passes.
    fn reference(&mut self, t_s: f64, now_s: f64) -> ([f64; 6], [f64; 6]) {
        loop {
            if self.active.is_none() && !self.activate_next(now_s) {
                return (self.hold_rad, [0.0; 6]);
            }
            let Some(active) = self.active else {
                return (self.hold_rad, [0.0; 6]);
            };
            let end_s = active.start_s + active.duration_s;
            // A nanosecond of slack absorbs the rounding of summed durations.
            if t_s < end_s - TIME_SLACK_S {
                return active.sample(t_s);
            }
            self.hold_rad = active.end_rad;
            self.free_since_s = end_s;
            self.completed_id = active.id;
            self.active = None;
        }
    }

    /// Moves the setpoint one step on and returns it.
    pub fn advance(&mut self) -> Setpoint {
        let h = self.step_s;
        let now_s = self.time_s();
        let t_s = (self.steps + 1) as f64 * h;
        let mut q = self.q_rad;
        let mut v = self.qd_rad_s;
        if let Some(decel) = self.stopping {
            for j in 0..6 {
                let slower = v[j].abs() - decel[j] * h;
                // (The slack keeps rounding from adding a last step of 1e-16 rad/s.)
                v[j] = if slower > 1e-9 * decel[j] * h {
                    slower.copysign(v[j])
                } else {
                    0.0
                };
                q[j] += v[j] * h;
            }
            if v.iter().all(|vj| *vj == 0.0) {
                self.stopping = None;
                self.hold_rad = q;
                self.free_since_s = t_s;
            }
        } else {
            let (r, rd) = self.reference(t_s, now_s);
            let resting = self.active.is_none() && self.queue.is_empty();
            for j in 0..6 {
                let a_max = self.accel_rad_s2[j];
                let v_max = self.speed_rad_s[j];
                let e = r[j] - (q[j] + h * rd[j]);
                let correction = if e.abs() <= a_max * h * h {
                    e / h
                } else {
                    (2.0 * a_max * (e.abs() - 0.5 * a_max * h * h))
                        .sqrt()
                        .copysign(e)
                };
                let v_wanted = (rd[j] + correction).clamp(-v_max, v_max);
                let a = ((v_wanted - v[j]) / h).clamp(-a_max, a_max);
                v[j] = (v[j] + a * h).clamp(-v_max, v_max);
                q[j] += v[j] * h;
            }
            if resting
                && (0..6).all(|j| (q[j] - r[j]).abs() <= SNAP_RAD && v[j].abs() * h <= SNAP_RAD)
            {
                q = r;
                v = [0.0; 6];
            }
        }
        self.steps += 1;
        self.q_rad = q;
        self.qd_rad_s = v;
        self.setpoint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::arm::model::FULL_SPEED_RAMP_S;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const H: f64 = 0.002;

    fn generator(start: [f64; 6]) -> SetpointGenerator {
        SetpointGenerator::new(&ArmModel::arc_mate_100ib(), start, H).unwrap()
    }

    /// Runs until idle (or `max_steps`), returning every setpoint, the start included.
    fn run(g: &mut SetpointGenerator, max_steps: usize) -> Vec<[f64; 6]> {
        let mut out = vec![g.setpoint().q_rad];
        for _ in 0..max_steps {
            out.push(g.advance().q_rad);
            if g.is_idle() {
                break;
            }
        }
        out
    }

    /// Largest |velocity| / limit and |acceleration| / limit over the samples, from finite
    /// differences of the commanded angles alone.
    fn limit_ratios(samples: &[[f64; 6]], model: &ArmModel) -> (f64, f64) {
        let mut v_ratio: f64 = 0.0;
        let mut a_ratio: f64 = 0.0;
        for w in samples.windows(3) {
            for j in 0..6 {
                let v1 = (w[1][j] - w[0][j]) / H;
                let v2 = (w[2][j] - w[1][j]) / H;
                v_ratio = v_ratio.max(v2.abs() / model.speed_limits_rad_s[j]);
                a_ratio = a_ratio.max(((v2 - v1) / H).abs() / model.accel_limits_rad_s2[j]);
            }
        }
        (v_ratio, a_ratio)
    }

    #[test]
    fn trapezoid_reaches_the_target_in_the_time_optimal_duration() {
        // J1 alone, 1 rad at full speed: ramp 0.08 s, cruise, ramp: 1/v + v/a = 0.3820 + 0.08 s.
        let model = ArmModel::arc_mate_100ib();
        let mut g = generator([0.0; 6]);
        g.set_target([1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0).unwrap();
        let samples = run(&mut g, 10_000);
        let v = model.speed_limits_rad_s[0];
        let expected_s = 1.0 / v + FULL_SPEED_RAMP_S;
        let took_s = (samples.len() - 1) as f64 * H;
        assert!(
            (took_s - expected_s).abs() <= 2.0 * H,
            "took {took_s} s, expected {expected_s} s"
        );
        assert_eq!(g.setpoint().q_rad, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let (v_ratio, a_ratio) = limit_ratios(&samples, &model);
        assert!(
            v_ratio > 0.999 && v_ratio <= 1.0 + 1e-9,
            "v ratio {v_ratio}"
        );
        assert!(a_ratio > 0.99 && a_ratio <= 1.0 + 1e-6, "a ratio {a_ratio}");
    }

    #[test]
    fn point_to_point_moves_stay_on_the_joint_space_line() {
        let mut g = generator([0.0; 6]);
        let target = [0.5, -0.3, 0.8, 1.5, -1.0, 2.5];
        g.set_target(target, 0.7).unwrap();
        for q in run(&mut g, 10_000) {
            // Every sample is start + s * (target - start) for one s.
            let s = q[5] / target[5];
            for j in 0..6 {
                assert!(
                    (q[j] - s * target[j]).abs() < 1e-9,
                    "joint {j} off the line: {q:?}"
                );
            }
        }
    }

    #[test]
    fn seeded_random_commands_never_exceed_the_limits() {
        let model = ArmModel::arc_mate_100ib();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut g = generator([0.0; 6]);
        let mut samples = vec![g.setpoint().q_rad];
        for round in 0..40 {
            let target: [f64; 6] = std::array::from_fn(|j| {
                rng.random_range(model.joint_min_rad[j]..model.joint_max_rad[j])
            });
            match round % 4 {
                0 => {
                    g.set_target(target, rng.random_range(0.05..=1.0)).unwrap();
                }
                1 => {
                    let duration = Timing::Duration(rng.random_range(0.0..0.5));
                    g.push_waypoint(target, duration).unwrap();
                }
                2 => {
                    g.push_waypoint(target, Timing::SpeedFraction(1.0)).unwrap();
                }
                _ => g.stop(),
            }
            for _ in 0..rng.random_range(1..200) {
                samples.push(g.advance().q_rad);
            }
        }
        let (v_ratio, a_ratio) = limit_ratios(&samples, &model);
        assert!(v_ratio <= 1.0 + 1e-9, "velocity limit exceeded: {v_ratio}");
        assert!(
            a_ratio <= 1.0 + 1e-6,
            "acceleration limit exceeded: {a_ratio}"
        );
        assert!(
            v_ratio > 0.9 && a_ratio > 0.9,
            "the test did not push the limits"
        );
    }

    #[test]
    fn streamed_waypoints_are_followed_exactly_when_feasible() {
        // J2 and J3 speed up by 0.01 rad/s per 0.1 s waypoint to 0.1 rad/s: each velocity
        // step needs 0.01 / 0.002 = 5 rad/s^2, within the limits (about 35 rad/s^2), so the
        // setpoint passes every waypoint on time. The stream then ends at speed: the limiter
        // brakes, overshoots a little and settles on the last waypoint.
        let mut g = generator([0.0; 6]);
        let mut targets = Vec::new();
        let mut q = 0.0;
        for k in 1..=40 {
            let speed = 0.1 * (k.min(10) as f64) / 10.0;
            q += speed * 0.1;
            targets.push([0.0, q, -q, 0.0, 0.0, 0.0]);
        }
        for t in &targets {
            g.push_waypoint(*t, Timing::Duration(0.1)).unwrap();
        }
        // At each waypoint's time the setpoint sits on it (but the last: it cannot stop there
        // from 0.1 rad/s in one step, so it brakes ahead of it).
        for (k, t) in targets[..targets.len() - 1].iter().enumerate() {
            for _ in 0..50 {
                g.advance();
            }
            let q = g.setpoint().q_rad;
            assert!(
                (q[1] - t[1]).abs() < 1e-12,
                "waypoint {k}: {} vs {}",
                q[1],
                t[1]
            );
        }
        run(&mut g, 1000);
        assert!(g.is_idle());
        assert_eq!(g.setpoint().q_rad, *targets.last().unwrap());
    }

    #[test]
    fn stop_from_full_speed_rests_within_80_ms() {
        let model = ArmModel::arc_mate_100ib();
        // Every joint at its own full speed at once: distances proportional to the speeds.
        let start: [f64; 6] = std::array::from_fn(|j| -0.25 * model.speed_limits_rad_s[j]);
        let target: [f64; 6] = std::array::from_fn(|j| 0.25 * model.speed_limits_rad_s[j]);
        let mut g = generator(start);
        g.set_target(target, 1.0).unwrap();
        for _ in 0..150 {
            g.advance();
        }
        let v = g.setpoint().qd_rad_s;
        for j in 0..6 {
            assert!(
                (v[j] / model.speed_limits_rad_s[j] - 1.0).abs() < 1e-9,
                "J{} not at full speed",
                j + 1
            );
        }
        g.stop();
        let mut samples = vec![g.setpoint().q_rad];
        let mut steps = 0;
        while g.setpoint().qd_rad_s.iter().any(|v| *v != 0.0) {
            samples.push(g.advance().q_rad);
            steps += 1;
            assert!(steps < 1000);
        }
        let stop_s = steps as f64 * H;
        assert!(
            stop_s <= FULL_SPEED_RAMP_S + H + 1e-12,
            "stopped in {stop_s} s"
        );
        assert!(stop_s >= FULL_SPEED_RAMP_S - H, "stopped in {stop_s} s");
        let (_, a_ratio) = limit_ratios(&samples, &model);
        assert!(a_ratio <= 1.0 + 1e-6, "decelerated too hard: {a_ratio}");
        // The arm then holds still, and a new command moves it again.
        let rest = g.setpoint().q_rad;
        for _ in 0..10 {
            assert_eq!(g.advance().q_rad, rest);
        }
        g.set_target([0.0; 6], 1.0).unwrap();
        run(&mut g, 10_000);
        assert_eq!(g.setpoint().q_rad, [0.0; 6]);
    }

    #[test]
    fn waypoints_complete_in_order_when_the_setpoint_reaches_them() {
        let mut g = generator([0.0; 6]);
        let ids: Vec<u64> = (1..=3)
            .map(|k| {
                let target = [0.0, 0.01 * k as f64, 0.0, 0.0, 0.0, 0.0];
                g.push_waypoint(target, Timing::Duration(0.1)).unwrap()
            })
            .collect();
        assert_eq!(ids, vec![1, 2, 3]);
        assert_eq!(g.last_completed_waypoint(), 0);
        for k in 1..=3u64 {
            for _ in 0..49 {
                g.advance();
            }
            assert_eq!(g.last_completed_waypoint(), k - 1);
            g.advance();
            assert_eq!(g.last_completed_waypoint(), k, "at {} s", g.time_s());
        }
        // A stop drops what is queued: those ids never complete.
        let dropped = g
            .push_waypoint([0.5; 6], Timing::SpeedFraction(1.0))
            .unwrap();
        assert_eq!(dropped, 4);
        g.advance();
        g.stop();
        run(&mut g, 1000);
        assert_eq!(g.last_completed_waypoint(), 3);
        assert_eq!(g.set_target([0.0; 6], 1.0).unwrap(), 5);
    }

    #[test]
    fn repeating_the_running_target_does_not_restart_it() {
        let mut once = generator([0.0; 6]);
        let mut repeated = generator([0.0; 6]);
        let target = [0.3, 0.2, 0.1, 0.0, 0.0, 0.0];
        once.set_target(target, 0.5).unwrap();
        for _ in 0..300 {
            assert_eq!(repeated.set_target(target, 0.5).unwrap(), 1);
            assert_eq!(once.advance(), repeated.advance());
        }
    }

    #[test]
    fn bad_commands_are_refused_and_change_nothing() {
        let mut g = generator([0.0; 6]);
        let err = g
            .set_target([0.0, 0.0, 0.0, 0.0, 0.0, 7.0], 1.0)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "joint J6 target 401.070 deg is outside its limits -360.000..360.000 deg"
        );
        let err = g.set_target([0.1; 6], 1.5).unwrap_err();
        assert_eq!(
            err.to_string(),
            "speed fraction 1.5 is not accepted: use 0 < fraction <= 1"
        );
        let err = g
            .push_waypoint([0.1; 6], Timing::Duration(-1.0))
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "waypoint duration -1 s is not accepted: use a finite duration >= 0 s"
        );
        let err = g
            .push_waypoint([f64::NAN; 6], Timing::Duration(1.0))
            .unwrap_err();
        assert_eq!(err.to_string(), "joint J1 target is not a finite number");
        assert_eq!(g.queued(), 0);
        for _ in 0..10 {
            assert_eq!(g.advance().q_rad, [0.0; 6]);
        }
        let err = SetpointGenerator::new(&ArmModel::arc_mate_100ib(), [0.0; 6], 0.01).unwrap_err();
        assert_eq!(
            err.to_string(),
            "physics step 0.01 s is not accepted: a physics step > 0 and <= 0.004 s (250 Hz or faster)"
        );
    }
}
