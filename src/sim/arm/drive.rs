//! The rapier arm behind the twin's RMI controller: [`SimArm`] implements the controller's
//! [`ArmDrive`] (the one interface the controller drives), directly or shared behind a mutex
//! ([`SharedSimArm`]) so that the twin reads the arm's true pose and its recorded tool path
//! while the controller's thread drives it. Also the one conversion from the arm's true
//! geometry as `robot` describes it ([`ArmGeometry`], seeded errors included) to the
//! multibody's [`ArmModel`], so that the rapier arm and the controller's Cartesian readout use
//! the same true geometry: [`ArmModel::from_geometry`] with the ArcMate's limits and inertias,
//! [`ArmModel::for_arm`] with those of the arm a job names.
//!
//! Mapping of the controller's calls onto the arm's setpoint generator:
//! - `command(target, speeds)`: one synchronized rest-to-rest move whose speed fraction is the
//!   largest of the commanded joint speeds over the joint speed limits (the controller gives
//!   speeds in proportion to each joint's distance, so the limiting joint sets the fraction);
//! - `track(position, velocity)`: a streamed waypoint reached one controller tick
//!   ([`TICK_S`]) later; the generator derives the velocity from consecutive waypoints;
//! - `is_settled()`: no motion queued, every joint within [`SETTLED_TOLERANCE_RAD`] of the
//!   final target and slower than that per 10 ms.

use std::sync::{Arc, Mutex, MutexGuard};

use super::model::{FULL_SPEED_RAMP_S, mass_scale, size_scale};
use super::{ArmModel, SimArm, Timing};
use crate::robot::{ArmGeometry, Joints, RobotModel};
use crate::sim::controller::{ArmDrive, TICK_S};

/// How close to its target (rad, every joint) the rapier arm must be, and how still, to count
/// as settled: 2e-6 rad is 2 micrometres at a metre's reach, well inside the controller's FINE
/// in-position band.
pub const SETTLED_TOLERANCE_RAD: f64 = 2e-6;

impl ArmModel {
    /// The multibody model of an arm geometry: joint origins, axes, zero offsets and the
    /// faceplate frame from `geometry` (the twin's true arm: `ArmGeometry::with_errors`),
    /// joint limits, speeds, accelerations and inertias of [`ArmModel::arc_mate_100ib`]. The
    /// two forward kinematics agree (tested).
    pub fn from_geometry(geometry: &ArmGeometry) -> ArmModel {
        let mut model = ArmModel::arc_mate_100ib();
        for (i, joint) in geometry.joints.iter().enumerate() {
            model.joint_origins_mm[i] = joint.origin_mm;
            model.joint_axes[i] = joint.axis;
            model.joint_zero_offsets_rad[i] = joint.zero_offset_rad;
        }
        model.flange_offset_mm = geometry.link6_from_flange.translation.vector;
        model.flange_rotation = geometry.link6_from_flange.rotation;
        model
    }

    /// The multibody model of the arm a job names, as the twin's true arm: the joint table of
    /// `true_geometry` (the nominal one of `arm` with the scene's seeded errors), the joint
    /// limits and rated speeds of `arm`, accelerations that reach full speed in
    /// [`FULL_SPEED_RAMP_S`] (the ArcMate's rule), the base `arm.base_above_plate_mm()` above
    /// its plate, and the ArcMate's link inertias scaled to the arm's size: centres of mass by
    /// [`size_scale`], masses by [`mass_scale`], moments by the mass scale times the size scale
    /// squared. For the ArcMate 100iB both scales are exactly 1, so its figures are unchanged.
    pub fn for_arm(arm: &RobotModel, true_geometry: &ArmGeometry) -> ArmModel {
        let mut model = ArmModel::from_geometry(true_geometry);
        let limits = &arm.limits;
        model.joint_min_rad = limits.min_rad;
        model.joint_max_rad = limits.max_rad;
        model.speed_limits_rad_s = limits.speed_rad_s;
        model.accel_limits_rad_s2 = limits.speed_rad_s.map(|v| v / FULL_SPEED_RAMP_S);
        model.base_above_plate_mm = arm.base_above_plate_mm();
        let length = size_scale(&arm.geometry);
        let mass = mass_scale(&arm.geometry);
        for link in &mut model.links {
            link.mass_kg *= mass;
            link.com_mm *= length;
            link.principal_inertia_kg_mm2 *= mass * length * length;
        }
        model
    }
}

/// The speed fraction of a synchronized move: the largest commanded speed over its limit, in
/// (0, 1]; 1 when no joint has a usable speed (nothing to move, or nonsense speeds).
fn speed_fraction(speed_rad_s: &Joints, limits_rad_s: &Joints) -> f64 {
    let fraction = speed_rad_s
        .iter()
        .zip(limits_rad_s)
        .map(|(speed, limit)| speed / limit)
        .filter(|f| f.is_finite() && *f > 0.0)
        .fold(0.0, f64::max);
    if fraction > 0.0 {
        fraction.min(1.0)
    } else {
        1.0
    }
}

impl ArmDrive for SimArm {
    fn joints(&self) -> Joints {
        self.joints_rad()
    }

    fn velocities(&self) -> Joints {
        self.joint_velocities_rad_s()
    }

    fn command(&mut self, target: &Joints, speed_rad_s: &Joints) {
        let fraction = speed_fraction(speed_rad_s, &self.model().speed_limits_rad_s);
        // A target out of the limits is refused by the arm and kept as its last error; the
        // controller checks every target before it commands it.
        self.set_target(*target, fraction);
    }

    fn track(&mut self, position: &Joints, _velocity: &Joints) {
        // Refused only for a position out of the limits, which the controller never streams
        // (it checks every path point on admission); the arm then holds where it is.
        let _ = self.push_waypoint(*position, Timing::Duration(TICK_S));
    }

    fn step(&mut self, dt_s: f64) {
        SimArm::step(self, dt_s);
    }

    fn stop(&mut self) {
        SimArm::stop(self);
    }

    fn is_settled(&self) -> bool {
        self.is_settled_within(SETTLED_TOLERANCE_RAD)
    }
}

/// A [`SimArm`] shared between the controller (which drives it through [`ArmDrive`]) and the
/// twin (which reads its true link poses and recorded samples). Clones share the arm.
#[derive(Clone)]
pub struct SharedSimArm(Arc<Mutex<SimArm>>);

impl std::fmt::Debug for SharedSimArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedSimArm").finish_non_exhaustive()
    }
}

impl SharedSimArm {
    /// Shares `arm`.
    pub fn new(arm: SimArm) -> Self {
        Self(Arc::new(Mutex::new(arm)))
    }

    /// The arm, locked (a panic elsewhere while holding it does not make it unreadable).
    pub fn lock(&self) -> MutexGuard<'_, SimArm> {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

impl ArmDrive for SharedSimArm {
    fn joints(&self) -> Joints {
        ArmDrive::joints(&*self.lock())
    }

    fn velocities(&self) -> Joints {
        ArmDrive::velocities(&*self.lock())
    }

    fn command(&mut self, target: &Joints, speed_rad_s: &Joints) {
        ArmDrive::command(&mut *self.lock(), target, speed_rad_s);
    }

    fn track(&mut self, position: &Joints, velocity: &Joints) {
        ArmDrive::track(&mut *self.lock(), position, velocity);
    }

    fn step(&mut self, dt_s: f64) {
        ArmDrive::step(&mut *self.lock(), dt_s);
    }

    fn stop(&mut self) {
        ArmDrive::stop(&mut *self.lock());
    }

    fn is_settled(&self) -> bool {
        ArmDrive::is_settled(&*self.lock())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Tool;
    use crate::sim::arm::SimArmConfig;
    use crate::sim::controller::{ControllerConfig, ControllerCore};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn model_from_true_geometry_has_the_same_forward_kinematics() {
        // The planner-side kinematics (robot) and the multibody's composed transforms (sim)
        // are independent implementations: on the seeded true arm they must agree.
        let geometry = ArmGeometry::with_errors(11, 0.5, 0.05);
        let model = ArmModel::from_geometry(&geometry);
        let nominal = ArmModel::arc_mate_100ib();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut worst_mm: f64 = 0.0;
        let mut off_nominal_mm: f64 = 0.0;
        for _ in 0..200 {
            let q: Joints = std::array::from_fn(|j| {
                rng.random_range(model.joint_min_rad[j]..model.joint_max_rad[j])
            });
            let robot = geometry.base_from_flange(&q);
            let sim = model.base_from_flange(&q);
            for p in [
                nalgebra::Point3::origin(),
                nalgebra::Point3::new(0.0, 0.0, 220.0),
                nalgebra::Point3::new(100.0, 0.0, 0.0),
            ] {
                worst_mm = worst_mm.max((robot * p - sim * p).norm());
            }
            off_nominal_mm = off_nominal_mm.max(
                (nominal.base_from_flange(&q) * nalgebra::Point3::origin()
                    - sim * nalgebra::Point3::origin())
                .norm(),
            );
        }
        assert!(worst_mm < 1e-9, "robot and sim FK differ by {worst_mm} mm");
        // The seeded errors are really there (0.5 mm links, 0.05 deg zeros: about a mm).
        assert!(off_nominal_mm > 0.2, "{off_nominal_mm}");
        assert!(model.validate().is_ok());
    }

    #[test]
    fn speed_fraction_is_the_limiting_joint_over_its_limit() {
        let limits = [2.0; 6];
        assert_eq!(
            speed_fraction(&[0.5, 1.0, 0.2, 0.0, 0.0, 0.0], &limits),
            0.5
        );
        assert_eq!(
            speed_fraction(&[4.0, 0.0, 0.0, 0.0, 0.0, 0.0], &limits),
            1.0
        );
        assert_eq!(speed_fraction(&[0.0; 6], &limits), 1.0);
        assert_eq!(speed_fraction(&[f64::NAN; 6], &limits), 1.0);
    }

    /// The controller's FINE joint move of (20, 10, -5, 30, -20, 45) Fanuc degrees, ticked at
    /// 250 Hz, on the rapier arm `model` read back through `geometry` and checked against
    /// `limits`: the joints reached (ours: J3 + J2) and the time it took, s.
    fn drive_onto_joint_target(
        model: ArmModel,
        geometry: ArmGeometry,
        limits: crate::robot::JointLimits,
    ) -> (Joints, f64) {
        let arm = SimArm::new(SimArmConfig {
            model,
            ..SimArmConfig::arc_mate_100ib()
        })
        .unwrap();
        let shared = SharedSimArm::new(arm);
        let config = ControllerConfig {
            reading_model: geometry,
            limits,
            tool: Tool::default(),
            ..ControllerConfig::default()
        };
        let mut core = ControllerCore::new(config, Box::new(shared.clone()));
        // FRC_Initialize answers after the controller's reply delay, in simulated time.
        let (reply, _) = core.handle_line(r#"{"Command":"FRC_Initialize","GroupMask":1}"#, 0);
        let reply = reply.or_else(|| (0..10_000).find_map(|_| core.tick().into_iter().next()));
        assert_eq!(reply.unwrap()["ErrorID"], 0);
        let line = r#"{"Instruction":"FRC_JointMotionJRep","SequenceID":1,"JointAngle":{"J1":20.0,"J2":10.0,"J3":-5.0,"J4":30.0,"J5":-20.0,"J6":45.0},"SpeedType":"Percent","Speed":50,"TermType":"FINE","TermValue":0}"#;
        let (reply, _) = core.handle_line(line, 0);
        assert!(reply.is_none(), "{reply:?}");
        let mut done_s = None;
        for tick in 0..2000 {
            let replies = core.tick();
            if let Some(reply) = replies.first() {
                assert_eq!(reply["ErrorID"], 0, "{reply:?}");
                done_s = Some(tick as f64 * TICK_S);
                break;
            }
        }
        let done_s = done_s.expect("the move never completed");
        assert!(!core.is_busy());
        let joints = shared.lock().joints_rad();
        (joints, done_s)
    }

    /// Fanuc (20, 10, -5, 30, -20, 45) degrees in our convention (J3 + J2), rad.
    const TARGET_DEG: [f64; 6] = [20.0, 10.0, 5.0, 30.0, -20.0, 45.0];

    #[test]
    fn the_controller_drives_the_rapier_arm_onto_a_joint_target() {
        // The controller's FINE joint move ends settled on the target within 0.001 degrees
        // (the read-back figure), in about the trapezoid's time.
        let geometry = ArmGeometry::with_errors(11, 0.5, 0.05);
        let (joints, done_s) = drive_onto_joint_target(
            ArmModel::from_geometry(&geometry),
            geometry,
            crate::robot::JointLimits::arcmate_100ib(),
        );
        for j in 0..6 {
            let error_deg = (joints[j] - TARGET_DEG[j].to_radians()).abs().to_degrees();
            assert!(error_deg < 0.001, "J{} off by {error_deg} deg", j + 1);
        }
        // J6 moves 45 deg, the limiting joint at half speed: about 0.3 s plus ramps.
        assert!(done_s < 1.5, "took {done_s} s");
    }

    /// The data sheets' reaches, mm: J1's axis to the wrist centre stretched out.
    fn reach_ratio_lr_mate_over_arcmate() -> f64 {
        (50.0 + 440.0 + 420.0f64.hypot(35.0)) / (150.0 + 600.0 + 615.0f64.hypot(100.0))
    }

    #[test]
    fn the_arcmate_for_its_own_job_is_the_arcmate_bit_for_bit() {
        // The shipped scenes' results must not move: the ArcMate named by a job gives exactly
        // the model of its own table (both scales exactly 1).
        let geometry = ArmGeometry::with_errors(11, 0.5, 0.05);
        let for_job = ArmModel::for_arm(&RobotModel::arcmate_100ib(), &geometry);
        assert_eq!(for_job, ArmModel::from_geometry(&geometry));
        assert_eq!(size_scale(&ArmGeometry::arcmate_100ib()), 1.0);
        assert_eq!(mass_scale(&ArmGeometry::arcmate_100ib()), 1.0);
    }

    #[test]
    fn the_lr_mate_model_has_its_urdf_limits_and_links_scaled_to_its_size() {
        let lr_mate = RobotModel::builtin("lrmate200id7l").unwrap();
        let geometry = lr_mate.geometry.perturbed(11, 0.5, 0.05);
        let model = ArmModel::for_arm(&lr_mate, &geometry);
        assert!(model.validate().is_ok());
        // Limits and rated speeds from the URDF (J3 -70 .. 213 deg, J6 1000 deg/s), the base
        // 330 mm above its plate.
        assert_eq!(model.joint_min_rad, lr_mate.limits.min_rad);
        assert_eq!(model.joint_max_rad, lr_mate.limits.max_rad);
        assert!((model.joint_max_rad[2].to_degrees() - 213.0).abs() < 1e-9);
        assert!((model.speed_limits_rad_s[5].to_degrees() - 1000.0).abs() < 1e-9);
        assert!((model.base_above_plate_mm - 330.0).abs() < 1e-12);
        // Masses: the ArcMate's 89 kg of moving links times (911 / 1373)^4 = 0.194, near the
        // data sheets' 27 / 135 kg = 0.2; moments by mass times length squared.
        let scale = reach_ratio_lr_mate_over_arcmate();
        let arcmate = ArmModel::arc_mate_100ib();
        let mass = |m: &ArmModel| m.links.iter().map(|l| l.mass_kg).sum::<f64>();
        let ratio = mass(&model) / mass(&arcmate);
        assert!((ratio - scale.powi(4)).abs() < 1e-6, "{ratio}");
        assert!((ratio - 27.0 / 135.0).abs() < 0.02, "{ratio}");
        let moment_ratio =
            model.links[1].principal_inertia_kg_mm2.x / arcmate.links[1].principal_inertia_kg_mm2.x;
        assert!(
            (moment_ratio - scale.powi(6)).abs() < 1e-6,
            "{moment_ratio}"
        );
        // The multibody's forward kinematics is the perturbed URDF table's.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100 {
            let q: Joints = std::array::from_fn(|j| {
                rng.random_range(model.joint_min_rad[j]..model.joint_max_rad[j])
            });
            let p = nalgebra::Point3::new(0.0, 0.0, 220.0);
            let error_mm =
                (geometry.base_from_flange(&q) * p - model.base_from_flange(&q) * p).norm();
            assert!(error_mm < 1e-9, "{error_mm} mm");
        }
    }

    #[test]
    fn the_controller_drives_the_light_lr_mate_onto_a_joint_target() {
        // One fifth of the ArcMate's mass and the same servo gains (rapier's motors set
        // accelerations): the same 0.001 degree settling.
        let lr_mate = RobotModel::builtin("lrmate200id7l").unwrap();
        let geometry = lr_mate.geometry.perturbed(11, 0.5, 0.05);
        let (joints, done_s) = drive_onto_joint_target(
            ArmModel::for_arm(&lr_mate, &geometry),
            geometry,
            lr_mate.limits.clone(),
        );
        for j in 0..6 {
            let error_deg = (joints[j] - TARGET_DEG[j].to_radians()).abs().to_degrees();
            assert!(error_deg < 0.001, "J{} off by {error_deg} deg", j + 1);
        }
        assert!(done_s < 1.5, "took {done_s} s");
    }
}
