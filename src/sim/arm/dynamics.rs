//! The twin's arm dynamics: the arm (the ArcMate, or the one a job names) as a rapier
//! multibody (fixed base plate, six motorized revolute joints), stepped at a fixed physics rate
//! (500 Hz by default), its joint servos fed each step by the [`SetpointGenerator`], and the
//! tool point's true path recorded from the multibody's own link poses.
//!
//! World and frames: `world` is Z up in mm, gravity -9810 mm/s^2 along -Z (set explicitly:
//! rapier's default is -Y in metres). The multibody root is the base plate, a fixed body at
//! `world_from_base * (0, 0, -h)`; `base` (the Fanuc world frame) is h above it
//! ([`ArmModel::base_above_plate_mm`]: 450 mm on the ArcMate, 330 on the LR Mate 200iD/7L), on
//! the J1 axis at J2's height. Each link body's frame is its joint frame (unrotated at zero
//! joints, as the ROS-Industrial table); each revolute joint's free axis (rapier `AngX`) is
//! mapped onto the joint axis. Masses in kg, inertias in kg mm^2, no colliders.
//!
//! Servo (PD with feed-forward per joint): each joint's rapier motor (acceleration based,
//! solved implicitly: the gains set the joint's acceleration whatever its inertia, so one set
//! of gains serves a heavy arm and a light one alike) gets, for the step from t to t + h, the position target q_cmd(t) and a
//! velocity target: the feed-forward v = (q_cmd(t + h) - q_cmd(t)) / h plus an acceleration
//! feed-forward c (v - v_prev), where c = 1 / (h^2 k + h d) is the motor's compliance (a soft
//! motor achieves 1 / (1 + c) of a velocity change per step). Stiffness k = w^2, damping
//! d = 2 w (critically damped, w = 2 pi 160 Hz by default). rapier runs one solver iteration
//! per step: with its default four, the motors trailed their targets by 0.4 v h at speed.
//! Gravity feed-forward: the controller's gravity model (exact by default,
//! [`ServoGains::gravity_compensation`]) holds each link's weight, applied as the equivalent
//! lift at the link's centre of mass (with the base fixed this is the same generalized force
//! as the joint torques). What is left is the arm's own dynamics: inertial coupling between
//! the joints (up to about 0.03 deg of lag at full acceleration) and the settling after a
//! stop. An optional integral term ([`ServoGains::integral_per_s`], off by default: it winds
//! up during hard stops and makes them ring) removes what a partial gravity model leaves.
//!
//! Determinism: no randomness and no threads in the step, so equal configurations give
//! bit-identical runs; the seeded part is the true geometry ([`crate::robot::ArmGeometry::with_errors`], converted by [`ArmModel::from_geometry`]).

// Joint-indexed math reads best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{
    JointAxis, MassProperties, MultibodyJointHandle, PhysicsWorld, Pose, RevoluteJointBuilder,
    RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};

use super::ArmError;
use super::imperfection::Imperfection;
use super::model::{ArmModel, BASE_ABOVE_PLATE_MM};
use super::setpoint::{Setpoint, SetpointGenerator, Timing};
use crate::scene::arm_motion::ArmMotionSpec;

/// Standard gravity, mm/s^2.
pub const GRAVITY_MM_S2: f64 = 9810.0;

/// The integral term's bound, rad.
pub const MAX_INTEGRAL_RAD: f64 = 0.01;

/// The longest time advance one [`SimArm::try_step`] accepts, s.
pub const MAX_ADVANCE_S: f64 = 60.0;

/// Joint servo gains (rapier's acceleration-based motor model: joint acceleration =
/// stiffness * angle error + damping * velocity error).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoGains {
    /// Position gain, 1/s^2.
    pub stiffness_per_s2: f64,
    /// Velocity gain, 1/s.
    pub damping_per_s: f64,
    /// Integral gain on the angle error, 1/s (0: none). At most 0.1 sqrt(stiffness): at the
    /// default gains and 500 Hz the loop was measured stable up to about 0.2 sqrt(stiffness).
    pub integral_per_s: f64,
    /// Fraction of each link's weight the servo's gravity feed-forward carries (1: the
    /// controller's gravity model is exact; 0: none).
    pub gravity_compensation: f64,
}

impl ServoGains {
    /// Critically damped PD gains for a natural frequency in Hz, exact gravity feed-forward,
    /// no integral term.
    pub fn critically_damped(frequency_hz: f64) -> ServoGains {
        let w = 2.0 * std::f64::consts::PI * frequency_hz;
        ServoGains {
            stiffness_per_s2: w * w,
            damping_per_s: 2.0 * w,
            integral_per_s: 0.0,
            gravity_compensation: 1.0,
        }
    }
}

impl Default for ServoGains {
    fn default() -> Self {
        ServoGains::critically_damped(160.0)
    }
}

/// Everything a [`SimArm`] is built from.
#[derive(Clone, Debug, PartialEq)]
pub struct SimArmConfig {
    /// The twin's (true) arm.
    pub model: ArmModel,
    /// Where the Fanuc world frame sits in the twin's world. Default: base plate on the floor
    /// at the world origin, so `base` is at (0, 0, 450) mm.
    pub world_from_base: Isometry3<f64>,
    /// Physics step, s (at most 0.004 s, 250 Hz). Default 0.002 s (500 Hz).
    pub physics_step_s: f64,
    /// Joint servo gains.
    pub servo: ServoGains,
    /// Joint readings at the start, rad.
    pub initial_joints_rad: [f64; 6],
    /// The tool point whose path is recorded, in `flange`, mm.
    pub tcp_in_flange_mm: Point3<f64>,
    /// Record a [`TcpSample`] every this many physics steps (0: record nothing).
    pub record_every_steps: u32,
    /// How the arm moves unlike its rigid kinematics (servo lag, backlash, compliance,
    /// repeatability, thermal drift: [`super::imperfection`]). Default: none.
    pub motion: ArmMotionSpec,
}

impl SimArmConfig {
    /// The nominal ArcMate at zero joints, base plate on the world floor, 500 Hz, recording
    /// the faceplate centre every step.
    pub fn arc_mate_100ib() -> SimArmConfig {
        SimArmConfig {
            model: ArmModel::arc_mate_100ib(),
            world_from_base: Isometry3::translation(0.0, 0.0, BASE_ABOVE_PLATE_MM),
            physics_step_s: 0.002,
            servo: ServoGains::default(),
            initial_joints_rad: [0.0; 6],
            tcp_in_flange_mm: Point3::origin(),
            record_every_steps: 1,
            motion: ArmMotionSpec::IDEAL,
        }
    }
}

/// One recorded sample of the true motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TcpSample {
    /// Simulated time, s.
    pub time_s: f64,
    /// Joint readings (true encoders), rad.
    pub joints_rad: [f64; 6],
    /// Commanded joint angles at that time, rad.
    pub commanded_rad: [f64; 6],
    /// The tool point in `base`, from the multibody's link poses, mm.
    pub tcp_in_base_mm: Point3<f64>,
    /// `base_from_flange` from the multibody's link poses (the tool's true orientation).
    pub base_from_flange: Isometry3<f64>,
}

/// The simulated arm: rapier multibody, servos, setpoint generator, recording.
pub struct SimArm {
    world: PhysicsWorld,
    joints: [MultibodyJointHandle; 6],
    links: [RigidBodyHandle; 6],
    model: ArmModel,
    base_from_world: Isometry3<f64>,
    servo: ServoGains,
    generator: SetpointGenerator,
    tcp_in_flange_mm: Point3<f64>,
    record_every_steps: u32,
    samples: Vec<TcpSample>,
    carried_s: f64,
    integral_rad: [f64; 6],
    joints_rad: [f64; 6],
    velocities_rad_s: [f64; 6],
    compliance: f64,
    imperfection: Imperfection,
    last_error: Option<ArmError>,
}

fn pose_from_isometry(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn isometry_from_pose(pose: &Pose) -> Isometry3<f64> {
    let t = pose.translation;
    let r = pose.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn check_finite(field: &str, values: &[f64]) -> Result<(), ArmError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(ArmError::InvalidConfig {
            field: field.to_string(),
            value: *v,
            accepted: "finite values",
        }),
        None => Ok(()),
    }
}

impl SimArm {
    /// Builds the multibody at `config.initial_joints_rad`, at rest.
    pub fn new(config: SimArmConfig) -> Result<SimArm, ArmError> {
        let SimArmConfig {
            model,
            world_from_base,
            physics_step_s,
            servo,
            initial_joints_rad,
            tcp_in_flange_mm,
            record_every_steps,
            motion,
        } = config;
        model.validate()?;
        let imperfection = Imperfection::new(motion, initial_joints_rad, physics_step_s)?;
        let generator = SetpointGenerator::new(&model, initial_joints_rad, physics_step_s)?;
        check_placement_and_servo(&tcp_in_flange_mm, &world_from_base, &servo)?;
        let mut world = physics_world(physics_step_s);
        let (joints, links) = insert_arm(
            &mut world,
            &model,
            world_from_base,
            &servo,
            initial_joints_rad,
        )?;
        assemble_at(&mut world, &joints, &model, initial_joints_rad)?;

        Ok(SimArm {
            world,
            joints,
            links,
            base_from_world: world_from_base.inverse(),
            servo,
            generator,
            tcp_in_flange_mm,
            record_every_steps,
            samples: Vec::new(),
            carried_s: 0.0,
            integral_rad: [0.0; 6],
            joints_rad: initial_joints_rad,
            velocities_rad_s: [0.0; 6],
            compliance: 1.0
                / (physics_step_s * physics_step_s * servo.stiffness_per_s2
                    + physics_step_s * servo.damping_per_s),
            imperfection,
            last_error: None,
            model,
        })
    }

    /// The twin's arm model.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// The physics step, s.
    pub fn physics_step_s(&self) -> f64 {
        self.generator.step_s()
    }

    /// The current commanded setpoint.
    pub fn commanded(&self) -> Setpoint {
        self.generator.setpoint()
    }

    /// Where the commanded motion ends once everything queued has run, rad.
    pub fn final_target_rad(&self) -> [f64; 6] {
        self.generator.final_target_rad()
    }

    /// Number of waypoints queued and not started yet.
    pub fn queued(&self) -> usize {
        self.generator.queued()
    }

    /// The last command or step refused ([`Self::set_target`], [`Self::step`]), if any.
    pub fn last_error(&self) -> Option<&ArmError> {
        self.last_error.as_ref()
    }

    /// Replaces queued motion by one rest-to-rest move (see [`Self::set_target`]) and
    /// returns its waypoint id.
    pub fn try_set_target(
        &mut self,
        target_rad: [f64; 6],
        speed_fraction: f64,
    ) -> Result<u64, ArmError> {
        let running = self.generator.final_target_rad();
        let id = self.generator.set_target(target_rad, speed_fraction)?;
        if running != target_rad {
            let from = self.generator.setpoint().q_rad;
            self.imperfection.begin_move(from, target_rad);
        }
        Ok(id)
    }

    /// Queues a waypoint after everything queued and returns its id: [`Timing::Duration`]
    /// streams through it at constant joint velocity, [`Timing::SpeedFraction`] stops on it.
    /// A bad waypoint is refused and nothing changes.
    pub fn push_waypoint(&mut self, target_rad: [f64; 6], timing: Timing) -> Result<u64, ArmError> {
        let id = self.generator.push_waypoint(target_rad, timing)?;
        self.imperfection.hold_error();
        Ok(id)
    }

    /// The id of the last waypoint the setpoint reached (0: none): see
    /// [`SetpointGenerator::last_completed_waypoint`].
    pub fn last_completed_waypoint(&self) -> u64 {
        self.generator.last_completed_waypoint()
    }

    /// Changes the recorded tool point (in `flange`, mm).
    pub fn set_tcp_in_flange(&mut self, tcp_in_flange_mm: Point3<f64>) -> Result<(), ArmError> {
        check_finite("tcp_in_flange_mm", tcp_in_flange_mm.coords.as_slice())?;
        self.tcp_in_flange_mm = tcp_in_flange_mm;
        Ok(())
    }

    /// The recorded samples, oldest first.
    pub fn samples(&self) -> &[TcpSample] {
        &self.samples
    }

    /// Hands over the recorded samples and starts a new recording.
    pub fn take_samples(&mut self) -> Vec<TcpSample> {
        std::mem::take(&mut self.samples)
    }

    /// Joint velocities now, rad/s: the last step's change of the readings over the step (what
    /// the encoders tell; rapier's own generalized velocity leaves out its position correction).
    pub fn joint_velocities_rad_s(&self) -> [f64; 6] {
        self.velocities_rad_s
    }

    /// The joint readings from the multibody's generalized coordinates, rad.
    fn read_joints_rad(&self) -> [f64; 6] {
        let mut q = self.joints_rad;
        for (i, qi) in q.iter_mut().enumerate() {
            if let Some((multibody, link_id)) = self.world.multibody_joints.get(self.joints[i])
                && let Some(link) = multibody.link(link_id)
            {
                // The encoders read the motor side: the link minus the transmission's play
                // and twist.
                *qi = link.joint().coords()[3]
                    - self.model.joint_zero_offsets_rad[i]
                    - self.imperfection.delta_rad()[i];
            }
        }
        q
    }

    /// `base_from_joint` of each link, read from the multibody's rigid bodies, moved by the
    /// arm's repeatability error and thermal drift ([`super::imperfection`]).
    pub fn base_from_links(&self) -> [Isometry3<f64>; 6] {
        let offset = Translation3::from(self.imperfection.tcp_offset_in_base_mm());
        std::array::from_fn(|i| {
            offset
                * self.base_from_world
                * isometry_from_pose(self.world.bodies[self.links[i]].position())
        })
    }

    /// The arm's imperfections and their state now.
    pub fn imperfection(&self) -> &Imperfection {
        &self.imperfection
    }

    /// `base_from_flange` now, from the multibody.
    pub fn base_from_flange(&self) -> Isometry3<f64> {
        self.base_from_links()[5] * self.model.j6_from_flange()
    }

    /// The recorded tool point in `base` now, from the multibody, mm.
    pub fn tcp_in_base_mm(&self) -> Point3<f64> {
        self.base_from_flange() * self.tcp_in_flange_mm
    }

    /// Advances simulated time by `dt_s`, in whole physics steps; the remainder is carried.
    pub fn try_step(&mut self, dt_s: f64) -> Result<(), ArmError> {
        if !(dt_s.is_finite() && (0.0..=MAX_ADVANCE_S).contains(&dt_s)) {
            return Err(ArmError::InvalidAdvance { value_s: dt_s });
        }
        let h = self.generator.step_s();
        let due_s = self.carried_s + dt_s;
        // A hair of tolerance so that 0.002 + 0.002 + ... steps land on whole steps.
        let steps = ((due_s / h) + 1e-9).floor().max(0.0);
        self.carried_s = (due_s - steps * h).max(0.0);
        for _ in 0..steps as u64 {
            self.physics_step();
        }
        Ok(())
    }

    /// The transmission's link minus motor for the motor angles `motor_rad` at the pose now
    /// (backlash and the twist under the tool's weight), rad.
    fn transmission_rad(&mut self, motor_rad: &[f64; 6]) -> [f64; 6] {
        let base_from_links = self.base_from_links();
        let tcp_in_base_mm =
            base_from_links[5] * self.model.j6_from_flange() * self.tcp_in_flange_mm;
        let down_in_base = Unit::new_normalize(self.base_from_world.rotation * -Vector3::z());
        self.imperfection.transmission_rad(
            motor_rad,
            &base_from_links,
            &self.model.joint_axes,
            &tcp_in_base_mm,
            &down_in_base,
        )
    }

    /// One physics step: new setpoint, motor targets, rapier step, recording.
    fn physics_step(&mut self) {
        let before_cmd = self.generator.setpoint();
        let after_cmd = self.generator.advance();
        let h = self.generator.step_s();
        let (before, after) = self.imperfection.lagged(before_cmd, after_cmd, h);
        let delta_rad = self.transmission_rad(&before.q_rad);
        let joints_rad = self.joints_rad();
        for i in 0..6 {
            let error_rad = before.q_rad[i] - joints_rad[i];
            self.integral_rad[i] = (self.integral_rad[i]
                + self.servo.integral_per_s * error_rad * h)
                .clamp(-MAX_INTEGRAL_RAD, MAX_INTEGRAL_RAD);
            let target_rad = before.q_rad[i]
                + self.model.joint_zero_offsets_rad[i]
                + delta_rad[i]
                + self.integral_rad[i];
            let next_rad_s = (after.q_rad[i] - before.q_rad[i]) / h;
            // Acceleration feed-forward: the soft motor achieves 1 / (1 + compliance) of a
            // velocity change per step; asking for that much more makes it achieve all of it.
            let feed_forward_rad_s =
                next_rad_s + self.compliance * (next_rad_s - before.qd_rad_s[i]);
            if let Some((multibody, link_id)) = self.world.multibody_joints.get_mut(self.joints[i])
                && let Some(link) = multibody.link_mut(link_id)
            {
                link.joint.data.set_motor(
                    JointAxis::AngX,
                    target_rad,
                    feed_forward_rad_s,
                    self.servo.stiffness_per_s2,
                    self.servo.damping_per_s,
                );
            }
        }
        self.world.step();
        self.imperfection.advance(&after_cmd, h);
        let now_rad = self.read_joints_rad();
        for i in 0..6 {
            self.velocities_rad_s[i] = (now_rad[i] - self.joints_rad[i]) / h;
        }
        self.joints_rad = now_rad;
        if self.record_every_steps > 0 {
            let n = (self.generator.time_s() / h).round() as u64;
            if n.is_multiple_of(u64::from(self.record_every_steps)) {
                let base_from_flange = self.base_from_flange();
                self.samples.push(TcpSample {
                    time_s: self.generator.time_s(),
                    joints_rad: self.joints_rad(),
                    commanded_rad: after_cmd.q_rad,
                    tcp_in_base_mm: base_from_flange * self.tcp_in_flange_mm,
                    base_from_flange,
                });
            }
        }
    }
}

/// The arm's own commands (the controller's [`crate::sim::controller::ArmDrive`] is built on
/// them, in `super::drive`). All angles in radians, ROS-Industrial convention; times simulated.
impl SimArm {
    /// The joint readings now (the true encoders: physical rotation minus zero offset), rad.
    pub fn joints_rad(&self) -> [f64; 6] {
        self.joints_rad
    }

    /// Replaces whatever is queued or running by a rest-to-rest move to `target_rad` with
    /// joint speeds at `speed_fraction` (0 < f <= 1) of the limits. A target out of the
    /// limits, not finite, or a bad fraction is ignored (the arm does not move towards it) and
    /// kept as the last error. Repeating the running target changes nothing.
    pub fn set_target(&mut self, target_rad: [f64; 6], speed_fraction: f64) {
        if let Err(e) = self.try_set_target(target_rad, speed_fraction) {
            self.last_error = Some(e);
        }
    }

    /// Advances simulated time by `dt_s` (in whole physics steps; the remainder is carried to
    /// the next call). A negative, non-finite or too long step is ignored and kept as the last
    /// error.
    pub fn step(&mut self, dt_s: f64) {
        if let Err(e) = self.try_step(dt_s) {
            self.last_error = Some(e);
        }
    }

    /// Drops every queued motion and brings the arm to rest as fast as the acceleration limits
    /// allow (from full speed: 80 ms for the ArcMate model).
    pub fn stop(&mut self) {
        self.generator.stop();
    }

    /// True when no motion is queued or running, every joint is within `tol_rad` of the final
    /// target and moving slower than `tol_rad` per 10 ms.
    pub fn is_settled_within(&self, tol_rad: f64) -> bool {
        if !self.generator.is_idle() {
            return false;
        }
        let target = self.generator.final_target_rad();
        let q = self.joints_rad();
        let v = self.joint_velocities_rad_s();
        (0..6).all(|i| (q[i] - target[i]).abs() <= tol_rad && v[i].abs() * 0.01 <= tol_rad)
    }

    /// Simulated time since the arm was built, s.
    pub fn time_s(&self) -> f64 {
        self.generator.time_s()
    }
}

/// Refuses a tool point or a base placement that is not finite, and servo gains out of range
/// (stiffness and damping > 0, gravity compensation 0..2, the integral term 0 to
/// 0.1 sqrt(stiffness)).
fn check_placement_and_servo(
    tcp_in_flange_mm: &Point3<f64>,
    world_from_base: &Isometry3<f64>,
    servo: &ServoGains,
) -> Result<(), ArmError> {
    check_finite("tcp_in_flange_mm", tcp_in_flange_mm.coords.as_slice())?;
    check_finite(
        "world_from_base.translation",
        world_from_base.translation.vector.as_slice(),
    )?;
    check_finite(
        "world_from_base.rotation",
        world_from_base.rotation.coords.as_slice(),
    )?;
    for (field, value) in [
        ("servo.stiffness_per_s2", servo.stiffness_per_s2),
        ("servo.damping_per_s", servo.damping_per_s),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(ArmError::InvalidConfig {
                field: field.to_string(),
                value,
                accepted: "a finite value > 0",
            });
        }
    }
    let g = servo.gravity_compensation;
    if !(g.is_finite() && (0.0..=2.0).contains(&g)) {
        return Err(ArmError::InvalidConfig {
            field: "servo.gravity_compensation".to_string(),
            value: g,
            accepted: "a fraction from 0 to 2",
        });
    }
    let ki = servo.integral_per_s;
    if !(ki.is_finite() && ki >= 0.0 && ki <= 0.1 * servo.stiffness_per_s2.sqrt()) {
        return Err(ArmError::InvalidConfig {
            field: "servo.integral_per_s".to_string(),
            value: ki,
            accepted: "a value from 0 to 0.1 sqrt(servo.stiffness_per_s2)",
        });
    }
    Ok(())
}

/// An empty rapier world: gravity along -Z in mm/s^2, the physics step, one solver pass.
fn physics_world(physics_step_s: f64) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -GRAVITY_MM_S2),
        ..PhysicsWorld::default()
    };
    world.integration_parameters.dt = physics_step_s;
    world.integration_parameters.length_unit = 1000.0;
    // One solver pass per step: the multibody's reduced coordinates keep the joints exact
    // without substeps, and with substeps rapier's motors lag by 0.4 v h at speed v.
    world.integration_parameters.num_solver_iterations = 1;
    world
}

/// Inserts the base plate (fixed) and the six links, each on a motorized revolute joint at
/// `initial_joints_rad` with the servo's gravity feed-forward: the joints' and links' handles.
fn insert_arm(
    world: &mut PhysicsWorld,
    model: &ArmModel,
    world_from_base: Isometry3<f64>,
    servo: &ServoGains,
    initial_joints_rad: [f64; 6],
) -> Result<([MultibodyJointHandle; 6], [RigidBodyHandle; 6]), ArmError> {
    let base_from_plate = Isometry3::translation(0.0, 0.0, -model.base_above_plate_mm);
    let plate = world.insert_body(
        RigidBodyBuilder::fixed().pose(pose_from_isometry(&(world_from_base * base_from_plate))),
    );
    let base_from_joints = model.base_from_joints(&initial_joints_rad);
    let mut parent = plate;
    let mut joints = Vec::with_capacity(6);
    let mut links = Vec::with_capacity(6);
    for i in 0..6 {
        let inertia = &model.links[i];
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose_from_isometry(&(world_from_base * base_from_joints[i])))
                .additional_mass_properties(MassProperties::new(
                    vector(&inertia.com_mm),
                    inertia.mass_kg,
                    vector(&inertia.principal_inertia_kg_mm2),
                ))
                .can_sleep(false),
        );
        // Gravity feed-forward: the joint torques that hold the links' weight, applied as
        // the equivalent lift at each link's centre of mass (the base is fixed).
        world.bodies[body].add_force(
            Vector::new(
                0.0,
                0.0,
                servo.gravity_compensation * inertia.mass_kg * GRAVITY_MM_S2,
            ),
            false,
        );
        let anchor_in_parent = if i == 0 {
            base_from_plate.inverse() * Point3::from(model.joint_origins_mm[0])
        } else {
            Point3::from(model.joint_origins_mm[i])
        };
        let physical_rad = initial_joints_rad[i] + model.joint_zero_offsets_rad[i];
        let joint = RevoluteJointBuilder::new(vector(&model.joint_axes[i]))
            .local_anchor1(vector(&anchor_in_parent.coords))
            .local_anchor2(Vector::ZERO)
            .contacts_enabled(false)
            .motor(
                physical_rad,
                0.0,
                servo.stiffness_per_s2,
                servo.damping_per_s,
            );
        let handle = world
            .insert_multibody_joint(parent, body, joint)
            .ok_or(ArmError::MultibodyRefused { joint: i + 1 })?;
        joints.push(handle);
        links.push(body);
        parent = body;
    }
    let joints: [MultibodyJointHandle; 6] = std::array::from_fn(|i| joints[i]);
    let links: [RigidBodyHandle; 6] = std::array::from_fn(|i| links[i]);
    Ok((joints, links))
}

/// Puts the multibody's generalized coordinates at the initial joints (they start at 0).
fn assemble_at(
    world: &mut PhysicsWorld,
    joints: &[MultibodyJointHandle; 6],
    model: &ArmModel,
    initial_joints_rad: [f64; 6],
) -> Result<(), ArmError> {
    let mut assembly_ids = [0usize; 6];
    for i in 0..6 {
        let (multibody, link_id) = world
            .multibody_joints
            .get_mut(joints[i])
            .ok_or(ArmError::MultibodyRefused { joint: i + 1 })?;
        if i == 0 {
            // Settles the fixed root (no degrees of freedom) before the ids are read.
            multibody.forward_kinematics(&world.bodies, true);
        }
        let link = multibody
            .link(link_id)
            .ok_or(ArmError::MultibodyRefused { joint: i + 1 })?;
        assembly_ids[i] = link.assembly_id();
    }
    let (multibody, _) = world
        .multibody_joints
        .get_mut(joints[0])
        .ok_or(ArmError::MultibodyRefused { joint: 1 })?;
    let mut displacement = vec![0.0; multibody.ndofs()];
    for i in 0..6 {
        if let Some(d) = displacement.get_mut(assembly_ids[i]) {
            *d = initial_joints_rad[i] + model.joint_zero_offsets_rad[i];
        }
    }
    multibody.apply_displacements(&displacement);
    multibody.forward_kinematics(&world.bodies, true);
    multibody.update_rigid_bodies(&mut world.bodies, true);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::arm::FULL_SPEED_RAMP_S;
    use nalgebra::{DMatrix, DVector, Matrix3, Rotation3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn config_at(joints_rad: [f64; 6]) -> SimArmConfig {
        SimArmConfig {
            initial_joints_rad: joints_rad,
            ..SimArmConfig::arc_mate_100ib()
        }
    }

    fn true_model() -> ArmModel {
        ArmModel::from_geometry(
            &crate::robot::ArmGeometry::arcmate_100ib().perturbed(11, 0.5, 0.05),
        )
    }

    /// Largest distance between the multibody's link origins and the composed joint
    /// transforms at the multibody's own joint readings, mm.
    fn multibody_vs_fk_mm(arm: &SimArm) -> f64 {
        let fk = arm.model().base_from_joints(&arm.joints_rad());
        let rapier = arm.base_from_links();
        let mut worst: f64 = 0.0;
        for i in 0..6 {
            // Compare points 1 m out along each axis too, so rotations count.
            for p in [
                Point3::origin(),
                Point3::new(1000.0, 0.0, 0.0),
                Point3::new(0.0, 0.0, 1000.0),
            ] {
                worst = worst.max((fk[i] * p - rapier[i] * p).norm());
            }
        }
        worst
    }

    #[test]
    fn the_arm_can_move_to_the_controller_thread() {
        fn send<T: Send + 'static>() {}
        send::<SimArm>();
    }

    #[test]
    fn multibody_matches_composed_joint_transforms() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let model = true_model();
        let mut worst_mm: f64 = 0.0;
        for _ in 0..5 {
            let q: [f64; 6] = std::array::from_fn(|j| {
                0.8 * rng.random_range(model.joint_min_rad[j]..model.joint_max_rad[j])
            });
            let world_from_base = Isometry3::new(
                Vector3::new(rng.random_range(-500.0..500.0), 300.0, 450.0),
                Vector3::new(0.0, 0.0, rng.random_range(-3.0..3.0)),
            );
            let mut arm = SimArm::new(SimArmConfig {
                model: model.clone(),
                world_from_base,
                ..config_at(q)
            })
            .unwrap();
            // As built: the readings are the initial joints, and the links sit where FK says.
            for j in 0..6 {
                assert!((arm.joints_rad()[j] - q[j]).abs() < 1e-12);
            }
            let at_build = multibody_vs_fk_mm(&arm);
            assert!(at_build < 1e-6, "{at_build} mm off as built at {q:?}");
            // Holding against gravity for 0.2 s: still kinematically the same chain.
            arm.step(0.2);
            let held = multibody_vs_fk_mm(&arm);
            assert!(held < 1e-6, "{held} mm off after holding at {q:?}");
            let tcp = model.tcp_in_base(&arm.joints_rad(), &Point3::origin());
            assert!((tcp - arm.tcp_in_base_mm()).norm() < 1e-6);
            worst_mm = worst_mm.max(at_build).max(held);
        }
        eprintln!("multibody vs composed joint transforms: worst {worst_mm:.2e} mm");
    }

    #[test]
    fn faceplate_at_zero_is_865_0_700_from_the_multibody() {
        let mut arm = SimArm::new(SimArmConfig::arc_mate_100ib()).unwrap();
        let expected = Point3::new(865.0, 0.0, 700.0);
        assert!((arm.tcp_in_base_mm() - expected).norm() < 1e-9);
        // Where the base plate sits: 1150 mm above it, so 1150 mm above the world floor.
        let flange_in_world = SimArmConfig::arc_mate_100ib().world_from_base * arm.tcp_in_base_mm();
        assert!((flange_in_world.z - 1150.0).abs() < 1e-9);
        // Held against gravity by the gravity feed-forward: the faceplate stays put.
        arm.step(0.5);
        let sag_mm = (arm.tcp_in_base_mm() - expected).norm();
        assert!(sag_mm < 1e-6, "faceplate sags {sag_mm} mm under gravity");
        assert!(arm.is_settled_within(0.001_f64.to_radians()));
    }

    #[test]
    fn gravity_pulls_and_the_integral_term_holds_against_it() {
        // Without gravity feed-forward the stretched-out arm sags (J2 and J3 carry about
        // 100 N m of weight against the stiffness).
        let sag_after = |servo: ServoGains| {
            let mut arm = SimArm::new(SimArmConfig {
                servo,
                ..SimArmConfig::arc_mate_100ib()
            })
            .unwrap();
            arm.step(1.0);
            (arm.tcp_in_base_mm() - Point3::new(865.0, 0.0, 700.0)).norm()
        };
        let no_model = ServoGains {
            gravity_compensation: 0.0,
            ..ServoGains::default()
        };
        let sag_mm = sag_after(no_model);
        assert!(sag_mm > 0.01, "sag {sag_mm} mm: is gravity on?");
        let with_integral = ServoGains {
            integral_per_s: 0.1 * no_model.stiffness_per_s2.sqrt(),
            ..no_model
        };
        let held_mm = sag_after(with_integral);
        assert!(held_mm < 1e-4, "the integral term left {held_mm} mm");
    }

    /// The pose error of `base_from_flange` against a target: position (mm) and rotation
    /// vector scaled by 1000 mm/rad.
    fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> [f64; 6] {
        let dp = target.translation.vector - current.translation.vector;
        let dr = (target.rotation * current.rotation.inverse()).scaled_axis() * 1000.0;
        [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z]
    }

    /// Damped-least-squares inverse kinematics on the model's own forward kinematics, with a
    /// central-difference Jacobian. Independent of the planner's analytic IK.
    fn ik(model: &ArmModel, target: &Isometry3<f64>, seed: [f64; 6]) -> [f64; 6] {
        let mut q = seed;
        for _ in 0..100 {
            let e = pose_error(&model.base_from_flange(&q), target);
            if e.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-11 {
                return q;
            }
            let mut jac = DMatrix::zeros(6, 6);
            for j in 0..6 {
                let mut plus = q;
                let mut minus = q;
                plus[j] += 1e-6;
                minus[j] -= 1e-6;
                let ep = pose_error(&model.base_from_flange(&plus), target);
                let em = pose_error(&model.base_from_flange(&minus), target);
                for r in 0..6 {
                    jac[(r, j)] = (em[r] - ep[r]) / 2e-6;
                }
            }
            let e = DVector::from_row_slice(&e);
            let damped = &jac * jac.transpose() + DMatrix::identity(6, 6) * 1e-8;
            let step = jac.transpose() * damped.lu().solve(&e).unwrap();
            for j in 0..6 {
                q[j] += step[j];
            }
        }
        panic!("IK did not converge for {target}");
    }

    /// Torch pointing down (flange z along -Z of base), flange x along +X of base.
    fn torch_down_flange(tcp_in_base: Point3<f64>, tcp_in_flange: &Point3<f64>) -> Isometry3<f64> {
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]),
        ));
        let flange_origin = tcp_in_base - rotation * tcp_in_flange.coords;
        Isometry3::from_parts(Translation3::from(flange_origin.coords), rotation)
    }

    struct WeldRun {
        tracking_max_mm: f64,
        path_max_mm: f64,
        samples: Vec<TcpSample>,
    }

    /// A 50 mm straight weld along +Y through (900, 0, 300) mm at 10 mm/s, torch down with its
    /// tip 200 mm out of the flange, streamed as 1 mm waypoints of 0.1 s.
    fn weld_run() -> WeldRun {
        let model = true_model();
        let tcp_in_flange = Point3::new(0.0, 0.0, 200.0);
        let start = Point3::new(900.0, -25.0, 300.0);
        let mut q = ik(
            &model,
            &torch_down_flange(start, &tcp_in_flange),
            [0.0, 0.3, 0.0, 0.0, -1.3, 0.0],
        );
        let q_start = q;
        let mut arm = SimArm::new(SimArmConfig {
            model: model.clone(),
            tcp_in_flange_mm: tcp_in_flange,
            ..config_at(q_start)
        })
        .unwrap();
        arm.step(0.5);
        arm.take_samples();
        for k in 1..=50 {
            let point = start + Vector3::y() * k as f64;
            q = ik(&model, &torch_down_flange(point, &tcp_in_flange), q);
            arm.push_waypoint(q, Timing::Duration(0.1)).unwrap();
        }
        arm.step(5.5);
        let samples = arm.take_samples();
        let mut tracking_max_mm: f64 = 0.0;
        let mut path_max_mm: f64 = 0.0;
        for s in &samples {
            let commanded = model.tcp_in_base(&s.commanded_rad, &tcp_in_flange);
            tracking_max_mm = tracking_max_mm.max((commanded - s.tcp_in_base_mm).norm());
            let off_line = s.tcp_in_base_mm - start;
            let along = off_line.y.clamp(0.0, 50.0);
            path_max_mm = path_max_mm.max((off_line - Vector3::y() * along).norm());
        }
        WeldRun {
            tracking_max_mm,
            path_max_mm,
            samples,
        }
    }

    #[test]
    fn weld_speed_tracking_error_stays_below_half_a_millimetre() {
        let run = weld_run();
        eprintln!(
            "10 mm/s weld: tracking error max {:.6} mm, distance to the line max {:.6} mm",
            run.tracking_max_mm, run.path_max_mm
        );
        assert!(
            run.tracking_max_mm < 0.5,
            "tracking error {} mm",
            run.tracking_max_mm
        );
        assert!(
            run.path_max_mm < 0.5,
            "off the line by {} mm",
            run.path_max_mm
        );
        // The tool point really went along the line at 10 mm/s: 25 mm after 2.5 s.
        let at = run
            .samples
            .iter()
            .find(|s| s.time_s >= 0.5 + 2.5 - 1e-9)
            .unwrap();
        assert!(
            (at.tcp_in_base_mm.y - 0.0).abs() < 0.5,
            "at 2.5 s: {}",
            at.tcp_in_base_mm
        );
        let last = run.samples.last().unwrap();
        assert!((last.tcp_in_base_mm - Point3::new(900.0, 25.0, 300.0)).norm() < 1e-3);
    }

    #[test]
    fn two_runs_give_identical_samples() {
        let a = weld_run();
        let b = weld_run();
        assert_eq!(a.samples.len(), 2750);
        assert_eq!(a.samples, b.samples);
    }

    /// Every joint at its own full speed at once (distances proportional to the speeds).
    fn full_speed_move(model: &ArmModel) -> ([f64; 6], [f64; 6]) {
        let start = std::array::from_fn(|j| -0.25 * model.speed_limits_rad_s[j]);
        let target = std::array::from_fn(|j| 0.25 * model.speed_limits_rad_s[j]);
        (start, target)
    }

    #[test]
    fn stop_from_full_speed_rests_within_100_ms() {
        let model = true_model();
        let (start, target) = full_speed_move(&model);
        let mut arm = SimArm::new(SimArmConfig {
            model: model.clone(),
            ..config_at(start)
        })
        .unwrap();
        arm.step(0.1);
        arm.set_target(target, 1.0);
        arm.step(0.3);
        let v = arm.joint_velocities_rad_s();
        for j in 0..6 {
            let ratio = v[j] / model.speed_limits_rad_s[j];
            assert!(
                (ratio - 1.0).abs() < 0.01,
                "J{} at {ratio} of full speed",
                j + 1
            );
        }
        let stop_at_s = arm.time_s();
        arm.stop();
        let mut commanded_rest_s = None;
        let mut actual_rest_s = None;
        while arm.time_s() < stop_at_s + 0.3 {
            arm.step(0.002);
            let t = arm.time_s() - stop_at_s;
            if commanded_rest_s.is_none() && arm.commanded().qd_rad_s == [0.0; 6] {
                commanded_rest_s = Some(t);
            }
            // At rest: slower than 0.1 deg/s on every joint, and staying so.
            let moving = arm
                .joint_velocities_rad_s()
                .iter()
                .any(|v| v.abs() > 0.1_f64.to_radians());
            match (moving, actual_rest_s) {
                (false, None) => actual_rest_s = Some(t),
                (true, Some(_)) => actual_rest_s = None,
                _ => {}
            }
        }
        let commanded_rest_s = commanded_rest_s.unwrap();
        let actual_rest_s = actual_rest_s.unwrap();
        eprintln!(
            "stop from full speed: setpoint at rest after {:.1} ms, arm after {:.1} ms",
            commanded_rest_s * 1e3,
            actual_rest_s * 1e3
        );
        assert!(
            commanded_rest_s <= FULL_SPEED_RAMP_S + 1e-9,
            "setpoint stopped after {commanded_rest_s} s"
        );
        assert!(actual_rest_s <= 0.1, "arm stopped after {actual_rest_s} s");
        // The recorded setpoints kept within the limits, the stop included.
        let h = arm.physics_step_s();
        let samples = arm.samples();
        for w in samples.windows(3) {
            for j in 0..6 {
                let v1 = (w[1].commanded_rad[j] - w[0].commanded_rad[j]) / h;
                let v2 = (w[2].commanded_rad[j] - w[1].commanded_rad[j]) / h;
                assert!(v2.abs() <= model.speed_limits_rad_s[j] * (1.0 + 1e-9));
                assert!(((v2 - v1) / h).abs() <= model.accel_limits_rad_s2[j] * (1.0 + 1e-6));
            }
        }
        // After the stop the arm takes a new command.
        arm.set_target([0.0; 6], 1.0);
        arm.step(2.0);
        assert!(arm.is_settled_within(0.001_f64.to_radians()));
    }

    #[test]
    fn a_move_settles_on_its_target_within_a_thousandth_of_a_degree() {
        let mut arm = SimArm::new(SimArmConfig {
            model: true_model(),
            ..SimArmConfig::arc_mate_100ib()
        })
        .unwrap();
        let target = [0.4, 0.3, -0.2, 1.0, -0.8, 2.0];
        arm.set_target(target, 0.5);
        let tol_rad = 0.001_f64.to_radians();
        arm.step(0.2);
        assert!(!arm.is_settled_within(tol_rad));
        let mut settled_s = None;
        while arm.time_s() < 4.0 {
            arm.step(0.01);
            if arm.is_settled_within(tol_rad) {
                settled_s = Some(arm.time_s());
                break;
            }
        }
        let settled_s = settled_s.expect("never settled");
        for j in 0..6 {
            assert!((arm.joints_rad()[j] - target[j]).abs() <= tol_rad);
        }
        // The trapezoid of the slowest joint at half speed: J6 2 rad at 4.54 rad/s, plus ramps.
        assert!(settled_s < 1.0, "settled after {settled_s} s");
    }

    #[test]
    fn bad_commands_do_not_move_the_arm() {
        let mut commanded = SimArm::new(SimArmConfig::arc_mate_100ib()).unwrap();
        let mut untouched = SimArm::new(SimArmConfig::arc_mate_100ib()).unwrap();
        commanded.set_target([0.0, 3.0, 0.0, 0.0, 0.0, 0.0], 1.0);
        assert_eq!(
            commanded.last_error().unwrap().to_string(),
            "joint J2 target 171.887 deg is outside its limits -90.000..160.000 deg"
        );
        commanded.set_target([0.1; 6], 0.0);
        assert_eq!(
            commanded.last_error().unwrap().to_string(),
            "speed fraction 0 is not accepted: use 0 < fraction <= 1"
        );
        commanded.set_target([f64::INFINITY; 6], 0.5);
        commanded.step(-1.0);
        assert_eq!(
            commanded.last_error().unwrap().to_string(),
            "time advance -1 s is not accepted: use a finite advance from 0 to 60 s"
        );
        commanded.step(f64::NAN);
        commanded.step(0.2);
        untouched.step(0.2);
        assert_eq!(commanded.samples(), untouched.samples());
        assert_eq!(commanded.samples().len(), 100);
    }

    #[test]
    fn time_advances_in_whole_steps_carrying_the_remainder() {
        let mut arm = SimArm::new(SimArmConfig::arc_mate_100ib()).unwrap();
        arm.step(0.003);
        assert_eq!(arm.samples().len(), 1);
        arm.step(0.003);
        assert_eq!(arm.samples().len(), 3);
        for _ in 0..1000 {
            arm.step(0.001);
        }
        assert_eq!(arm.samples().len(), 503);
        assert!((arm.time_s() - 1.006).abs() < 1e-12);
    }

    #[test]
    fn bad_configs_are_refused_by_name() {
        let mut config = SimArmConfig::arc_mate_100ib();
        config.physics_step_s = 0.005;
        assert_eq!(
            SimArm::new(config).err().unwrap().to_string(),
            "physics step 0.005 s is not accepted: a physics step > 0 and <= 0.004 s (250 Hz or faster)"
        );
        let mut config = SimArmConfig::arc_mate_100ib();
        config.servo.integral_per_s = 1e6;
        assert_eq!(
            SimArm::new(config).err().unwrap().to_string(),
            "arm config field servo.integral_per_s is 1000000, accepted: a value from 0 to 0.1 sqrt(servo.stiffness_per_s2)"
        );
        let mut config = SimArmConfig::arc_mate_100ib();
        config.tcp_in_flange_mm.z = f64::NAN;
        assert_eq!(
            SimArm::new(config).err().unwrap().to_string(),
            "arm config field tcp_in_flange_mm is NaN, accepted: finite values"
        );
        let mut config = SimArmConfig::arc_mate_100ib();
        config.model.links[2].mass_kg = -1.0;
        assert_eq!(
            SimArm::new(config).err().unwrap().to_string(),
            "arm model field links.mass_kg[J3] is -1, accepted: a finite value > 0"
        );
    }

    #[test]
    fn seeded_random_commands_keep_the_arm_on_its_setpoint() {
        let model = true_model();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut arm = SimArm::new(SimArmConfig {
            model: model.clone(),
            ..SimArmConfig::arc_mate_100ib()
        })
        .unwrap();
        let mut worst_rad: f64 = 0.0;
        for round in 0..30 {
            let target: [f64; 6] = std::array::from_fn(|j| {
                0.9 * rng.random_range(model.joint_min_rad[j]..model.joint_max_rad[j])
            });
            match round % 3 {
                0 => arm.set_target(target, rng.random_range(0.1..=1.0)),
                1 => {
                    arm.push_waypoint(target, Timing::Duration(0.2)).unwrap();
                }
                _ => arm.stop(),
            }
            for _ in 0..rng.random_range(10..100) {
                arm.step(0.002);
                let q = arm.joints_rad();
                let c = arm.commanded().q_rad;
                for j in 0..6 {
                    assert!(q[j].is_finite());
                    worst_rad = worst_rad.max((q[j] - c[j]).abs());
                }
            }
        }
        // Servo lag at full acceleration is about accel / w^2 plus the one-step offset
        // of the feed-forward: well under a degree.
        assert!(
            worst_rad < 1.0_f64.to_radians(),
            "lagged {} deg",
            worst_rad.to_degrees()
        );
        eprintln!(
            "random commands: worst servo lag {:.4} deg",
            worst_rad.to_degrees()
        );
    }

    #[test]
    fn rapier_substeps_made_the_motors_lag_at_speed() {
        // With rapier's default 4 solver iterations per step the motors trailed their target
        // by 0.4 v h at cruise (2e-3 rad on J1, 7e-3 rad on J6); one iteration per step and
        // the acceleration feed-forward keep a single-joint move within 1e-5 rad of it.
        for joint in [0usize, 5] {
            let mut arm = SimArm::new(SimArmConfig::arc_mate_100ib()).unwrap();
            let mut target = [0.0; 6];
            target[joint] = 2.5;
            arm.set_target(target, 1.0);
            let mut worst_rad: f64 = 0.0;
            for _ in 0..100 {
                arm.step(0.002);
                let lag = arm.commanded().q_rad[joint] - arm.joints_rad()[joint];
                worst_rad = worst_rad.max(lag.abs());
            }
            let v = arm.joint_velocities_rad_s()[joint];
            assert!(
                (v - arm.model().speed_limits_rad_s[joint]).abs() < 1e-6,
                "not cruising"
            );
            assert!(worst_rad < 1e-4, "J{} lagged {worst_rad} rad", joint + 1);
        }
    }
}
