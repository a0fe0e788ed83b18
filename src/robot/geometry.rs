//! The arm's kinematic structure as data: the ArcMate 100iB / M-6iB joint-origin table (from the
//! ROS-Industrial support package, in millimetres), joint limits, and the seeded geometric errors
//! that make the twin's *true* arm differ from the *nominal* one the planner knows (DESIGN 6).
//!
//! Joint convention: ROS-Industrial, independent joints, radians ([`Joints`]). Each joint `i` is
//! a pure translation `origin_mm[i]` (expressed in the previous link's frame, no rotation) followed
//! by a rotation of `q[i] + zero_offset_rad[i]` about the unit `axis[i]`. After joint 6,
//! `link6_from_flange` turns the last link's frame into the Fanuc faceplate frame (z out of the
//! faceplate, x up at zero: W, P, R = 180, -90, 0 degrees).
//!
//! The `base` frame is the Fanuc world frame: on the J1 axis at J2's height, which is
//! [`BASE_ABOVE_PLATE_MM`] above the base plate on the ArcMate 100iB; so J1's origin is at
//! z = 0 here. Other arms come from URDF descriptions (`urdf.rs`, `model.rs`) into this same
//! table; their plate-to-base height is `RobotModel::plate_from_base`.

use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Six joint angles in radians, ROS-Industrial convention (J3 independent of J2).
pub type Joints = [f64; 6];

/// Height of the `base` frame (J2's axis) above the ArcMate 100iB's base plate, mm (other arms:
/// `RobotModel::base_above_plate_mm`).
pub const BASE_ABOVE_PLATE_MM: f64 = 450.0;

/// Default bound of the twin's link-length errors (uniform in +-this), mm.
pub const DEFAULT_LINK_ERROR_MM: f64 = 0.5;

/// Default bound of the twin's joint zero-offset errors (uniform in +-this), degrees.
pub const DEFAULT_ZERO_OFFSET_DEG: f64 = 0.05;

/// Time to reach full joint speed at [`JointLimits::accel_rad_s2`] when a description gives no
/// acceleration (the ArcMate 100iB's rule, used for every arm), s.
pub const ACCEL_TO_FULL_SPEED_S: f64 = 0.25;

/// Time to stop from full joint speed at [`JointLimits::stop_decel_rad_s2`] (the ArcMate
/// 100iB's rule, used for every arm), s.
pub const STOP_FROM_FULL_SPEED_S: f64 = 0.08;

/// Position and speed limits per joint, ROS-Industrial convention.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Lowest allowed angle per joint, rad.
    pub min_rad: Joints,
    /// Highest allowed angle per joint, rad.
    pub max_rad: Joints,
    /// Highest joint speed, rad/s.
    pub speed_rad_s: Joints,
    /// Acceleration used for normal motion, rad/s^2 (full speed in 0.25 s by default).
    pub accel_rad_s2: Joints,
    /// Deceleration used to stop (client lost, abort), rad/s^2 (full speed to rest in 0.08 s).
    pub stop_decel_rad_s2: Joints,
}

impl JointLimits {
    /// The ArcMate 100iB / M-6iB limits: J1 +-170, J2 -90..160, J3 +-170, J4 +-190, J5 +-140,
    /// J6 +-360 degrees; speeds 150, 160, 170, 400, 400, 520 deg/s.
    pub fn arcmate_100ib() -> Self {
        let min_deg = [-170.0, -90.0, -170.0, -190.0, -140.0, -360.0];
        let max_deg = [170.0, 160.0, 170.0, 190.0, 140.0, 360.0];
        let speed_deg_s = [150.0, 160.0, 170.0, 400.0, 400.0, 520.0];
        Self::from_positions_and_speeds(
            min_deg.map(f64::to_radians),
            max_deg.map(f64::to_radians),
            speed_deg_s.map(f64::to_radians),
        )
    }

    /// Limits from position ranges and rated speeds alone (what a URDF holds): the
    /// acceleration reaches full speed in [`ACCEL_TO_FULL_SPEED_S`], the stop comes to rest
    /// from full speed in [`STOP_FROM_FULL_SPEED_S`].
    pub fn from_positions_and_speeds(
        min_rad: Joints,
        max_rad: Joints,
        speed_rad_s: Joints,
    ) -> Self {
        Self {
            min_rad,
            max_rad,
            speed_rad_s,
            accel_rad_s2: speed_rad_s.map(|v| v / ACCEL_TO_FULL_SPEED_S),
            stop_decel_rad_s2: speed_rad_s.map(|v| v / STOP_FROM_FULL_SPEED_S),
        }
    }

    /// The first joint (0-based index) outside its position limits, if any.
    pub fn first_violation(&self, joints: &Joints) -> Option<usize> {
        (0..6).find(|&i| {
            !(joints[i].is_finite() && joints[i] >= self.min_rad[i] && joints[i] <= self.max_rad[i])
        })
    }

    /// Whether every joint is finite and inside its position limits.
    pub fn contains(&self, joints: &Joints) -> bool {
        self.first_violation(joints).is_none()
    }
}

/// One joint of the table: where its origin sits in the previous link's frame and its axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointOrigin {
    /// Origin of this joint in the previous link's frame, mm (no rotation).
    pub origin_mm: Vector3<f64>,
    /// Rotation axis in this joint's frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Offset added to the commanded angle (the joint's true zero), rad. Zero when nominal.
    pub zero_offset_rad: f64,
}

/// The arm's kinematic structure: six joints and the faceplate frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmGeometry {
    /// J1..J6, base to wrist.
    pub joints: [JointOrigin; 6],
    /// The faceplate frame in link 6's frame (rotation only when nominal).
    pub link6_from_flange: nalgebra::Isometry3<f64>,
    /// The faceplate's position carried into true millimetres (a planner's estimate of the
    /// strain of its nominal kinematics; `None`: as the joints and links say). Forward
    /// kinematics applies it and inverse kinematics undoes it first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flange_correction: Option<super::FlangeCorrection>,
}

impl Default for ArmGeometry {
    fn default() -> Self {
        Self::arcmate_100ib()
    }
}

impl ArmGeometry {
    /// The nominal ArcMate 100iB / M-6iB: J1 about z at the base origin (450 mm above the plate);
    /// J2 at x 150 about y; J3 at z 600 about -y; J4 at z 100 about -x; J5 at x 615 about -y;
    /// J6 at x 100 about -x.
    pub fn arcmate_100ib() -> Self {
        let joint = |x: f64, z: f64, axis: Vector3<f64>| JointOrigin {
            origin_mm: Vector3::new(x, 0.0, z),
            axis: Unit::new_normalize(axis),
            zero_offset_rad: 0.0,
        };
        let x = Vector3::x();
        let y = Vector3::y();
        let z = Vector3::z();
        Self {
            joints: [
                joint(0.0, 0.0, z),
                joint(150.0, 0.0, y),
                joint(0.0, 600.0, -y),
                joint(0.0, 100.0, -x),
                joint(615.0, 0.0, -y),
                joint(100.0, 0.0, -x),
            ],
            link6_from_flange: nalgebra::Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_euler_angles(
                    std::f64::consts::PI,
                    -std::f64::consts::FRAC_PI_2,
                    0.0,
                ),
            ),
            flange_correction: None,
        }
    }

    /// The arm's reach, mm: from J1's axis to the wrist centre with the arm stretched out, the
    /// shoulder offset (J2's origin) plus the upper arm (J3's) plus the forearm (J4's and J5's
    /// origins together). The data sheets' figure: 1373 mm for the ArcMate 100iB / M-6iB
    /// (150 + 600 + 623), 911 mm for the LR Mate 200iD/7L (50 + 440 + 421).
    pub fn reach_mm(&self) -> f64 {
        let [_, shoulder, upper_arm, elbow, forearm, _] = &self.joints;
        shoulder.origin_mm.norm()
            + upper_arm.origin_mm.norm()
            + (elbow.origin_mm + forearm.origin_mm).norm()
    }

    /// The twin's true arm: the nominal ArcMate 100iB with seeded errors (see
    /// [`Self::perturbed`]); the defaults are [`DEFAULT_LINK_ERROR_MM`] and
    /// [`DEFAULT_ZERO_OFFSET_DEG`].
    pub fn with_errors(seed: u64, link_error_mm: f64, zero_offset_deg: f64) -> Self {
        Self::arcmate_100ib().perturbed(seed, link_error_mm, zero_offset_deg)
    }

    /// This geometry with seeded errors, as the twin's true arm: every component of every joint
    /// origin (and of the faceplate offset) moves by a uniform amount in +-`link_error_mm`, and
    /// every joint zero by a uniform amount in +-`zero_offset_deg`. The same seed gives the same
    /// arm. Non-finite or negative bounds are taken as zero.
    pub fn perturbed(&self, seed: u64, link_error_mm: f64, zero_offset_deg: f64) -> Self {
        let link = if link_error_mm.is_finite() {
            link_error_mm.abs()
        } else {
            0.0
        };
        let zero_rad = if zero_offset_deg.is_finite() {
            zero_offset_deg.abs().to_radians()
        } else {
            0.0
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut uniform = |bound: f64| -> f64 {
            if bound > 0.0 {
                rng.random_range(-bound..=bound)
            } else {
                0.0
            }
        };
        let mut out = self.clone();
        for joint in &mut out.joints {
            for k in 0..3 {
                joint.origin_mm[k] += uniform(link);
            }
            joint.zero_offset_rad += uniform(zero_rad);
        }
        let shift = Vector3::new(uniform(link), uniform(link), uniform(link));
        out.link6_from_flange.translation.vector += shift;
        out
    }
}
