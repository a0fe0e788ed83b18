//! The twin's arm as plain data: joint origins and axes (the ROS-Industrial table of the
//! ArcMate 100iB / M-6iB, or of any arm a job names), joint zero offsets, joint limits and link
//! inertias, plus the forward kinematics that composes the joint transforms with nalgebra. This
//! forward kinematics is the independent reference the rapier multibody is checked against; it
//! is not the planner's kinematics (that lives in `robot`, which never sees the twin).
//!
//! Other arms than the ArcMate (`ArmModel::for_arm`, in `drive.rs`): the joint table, limits and rated
//! speeds come from the job's [`crate::robot::RobotModel`]; the link masses, centres of mass and inertias are
//! the ArcMate's scaled by the arm's size ([`size_scale`], [`mass_scale`]).
//!
//! Conventions (all joint frames unrotated at zero, as in the ROS-Industrial table):
//! - `joint_origins_mm[0]` is J1's origin in `base` (the Fanuc world frame, on the J1 axis at
//!   J2's height, [`ArmModel::base_above_plate_mm`] above the base plate: 450 mm on the
//!   ArcMate, so it is zero); `joint_origins_mm[i]` is joint i's origin in joint frame i-1.
//! - joint i rotates its frame about `joint_axes[i]` by `q_i + joint_zero_offsets_rad[i]`, where
//!   `q_i` is the joint reading (ROS-Industrial convention: J3 independent of J2; the Fanuc
//!   J2/J3 coupling belongs to the wire).
//! - `flange` = J6 frame moved by `flange_offset_mm` and turned by `flange_rotation`: the
//!   ROS-Industrial `tool0` convention, z out of the faceplate, x up at zero joints.

// Joint-indexed math reads best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::ArmError;
use crate::robot::ArmGeometry;

/// Height of `base` (the Fanuc world frame) above the base plate, mm.
pub const BASE_ABOVE_PLATE_MM: f64 = 450.0;

/// Time to reach full joint speed at the acceleration limit of [`ArmModel::arc_mate_100ib`], s.
/// Our choice (no datasheet value): it makes a stop from full speed take 70 ms, leaving the
/// servo 30 ms to settle within the 100 ms a stop may take.
pub const FULL_SPEED_RAMP_S: f64 = 0.07;

/// The arm's size against the ArcMate 100iB's: the reach of its nominal joint table
/// ([`ArmGeometry::reach_mm`]: 911 mm for the LR Mate 200iD/7L, as its data sheet gives) over
/// the ArcMate's (1373 mm, the M-6iB's data sheet). Exactly 1 for the ArcMate's own table.
pub fn size_scale(nominal: &ArmGeometry) -> f64 {
    nominal.reach_mm() / ArmGeometry::arcmate_100ib().reach_mm()
}

/// How much heavier than the ArcMate 100iB an arm of this size is: [`size_scale`] to the fourth
/// power. The data sheets: the LR Mate 200iD/7L weighs about 27 kg at 911 mm reach, the M-6iB
/// 135 kg at 1373 mm: 27 / 135 = 0.200, (911 / 1373)^4 = 0.194 (the cube, geometric
/// similarity, would give 0.292: small arms are built lighter than scaled-down large ones).
/// Exactly 1 for the ArcMate's own table.
pub fn mass_scale(nominal: &ArmGeometry) -> f64 {
    size_scale(nominal).powi(4)
}

/// Mass properties of one link, in its joint frame (the frame of the joint that moves it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkInertia {
    /// Link mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the link's joint frame, mm.
    pub com_mm: Vector3<f64>,
    /// Principal moments of inertia about the centre of mass, along the joint frame's axes, kg mm^2.
    pub principal_inertia_kg_mm2: Vector3<f64>,
}

/// The arm's geometry, limits and inertias: what the twin's multibody is built from.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    /// Each joint's origin in the previous joint frame (J1's in `base`), mm.
    pub joint_origins_mm: [Vector3<f64>; 6],
    /// Each joint's axis in its own (and, at zero, the previous) frame.
    pub joint_axes: [Unit<Vector3<f64>>; 6],
    /// Faceplate origin in the J6 frame, mm (zero for this arm: J6's origin is the faceplate).
    pub flange_offset_mm: Vector3<f64>,
    /// `j6_from_flange` rotation (ROS-Industrial `tool0`: z out of the faceplate).
    pub flange_rotation: UnitQuaternion<f64>,
    /// Added to each joint reading to get the physical joint rotation, rad.
    pub joint_zero_offsets_rad: [f64; 6],
    /// Lower joint limits, rad.
    pub joint_min_rad: [f64; 6],
    /// Upper joint limits, rad.
    pub joint_max_rad: [f64; 6],
    /// Joint speed limits, rad/s.
    pub speed_limits_rad_s: [f64; 6],
    /// Joint acceleration limits, rad/s^2.
    pub accel_limits_rad_s2: [f64; 6],
    /// Link inertias, J1's link (turret) first.
    pub links: [LinkInertia; 6],
    /// Height of `base` above the base plate (the multibody's fixed root), mm.
    pub base_above_plate_mm: f64,
}

fn link(mass_kg: f64, com_mm: [f64; 3], inertia_kg_mm2: [f64; 3]) -> LinkInertia {
    LinkInertia {
        mass_kg,
        com_mm: Vector3::from(com_mm),
        principal_inertia_kg_mm2: Vector3::from(inertia_kg_mm2),
    }
}

impl ArmModel {
    /// The nominal ArcMate 100iB / M-6iB: geometry, limits and speeds from the ROS-Industrial
    /// support package (see `shared/DEPENDENCIES.md`); accelerations reach full speed in
    /// [`FULL_SPEED_RAMP_S`]; link masses (about 90 kg moving, torch included) and inertias are
    /// plausible estimates, not datasheet values.
    pub fn arc_mate_100ib() -> ArmModel {
        let x = Vector3::x_axis();
        let y = Vector3::y_axis();
        let z = Vector3::z_axis();
        let speeds_deg_s = [150.0, 160.0, 170.0, 400.0, 400.0, 520.0_f64];
        let speed_limits_rad_s = speeds_deg_s.map(f64::to_radians);
        ArmModel {
            joint_origins_mm: [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(150.0, 0.0, 0.0),
                Vector3::new(0.0, 0.0, 600.0),
                Vector3::new(0.0, 0.0, 100.0),
                Vector3::new(615.0, 0.0, 0.0),
                Vector3::new(100.0, 0.0, 0.0),
            ],
            joint_axes: [z, y, -y, -x, -y, -x],
            flange_offset_mm: Vector3::zeros(),
            flange_rotation: UnitQuaternion::from_axis_angle(&y, -std::f64::consts::FRAC_PI_2)
                * UnitQuaternion::from_axis_angle(&x, std::f64::consts::PI),
            joint_zero_offsets_rad: [0.0; 6],
            joint_min_rad: [-170.0, -90.0, -170.0, -190.0, -140.0, -360.0_f64].map(f64::to_radians),
            joint_max_rad: [170.0, 160.0, 170.0, 190.0, 140.0, 360.0_f64].map(f64::to_radians),
            speed_limits_rad_s,
            accel_limits_rad_s2: speed_limits_rad_s.map(|v| v / FULL_SPEED_RAMP_S),
            links: [
                link(40.0, [60.0, 0.0, -120.0], [9.0e5, 1.0e6, 7.0e5]),
                link(20.0, [0.0, 0.0, 300.0], [6.5e5, 6.5e5, 6.0e4]),
                link(15.0, [40.0, 0.0, 60.0], [1.5e5, 2.0e5, 1.5e5]),
                link(8.0, [300.0, 0.0, 0.0], [2.0e4, 2.6e5, 2.6e5]),
                link(3.0, [50.0, 0.0, 0.0], [4.0e3, 6.0e3, 6.0e3]),
                link(3.0, [80.0, 0.0, 0.0], [4.0e3, 1.2e4, 1.2e4]),
            ],
            base_above_plate_mm: BASE_ABOVE_PLATE_MM,
        }
    }

    /// Checks that every number is usable: finite, limits ordered, speeds, accelerations,
    /// masses and inertias positive.
    pub fn validate(&self) -> Result<(), ArmError> {
        let bad = |field: String, value: f64, accepted: &'static str| ArmError::InvalidModel {
            field,
            value,
            accepted,
        };
        for i in 0..6 {
            let j = i + 1;
            for (k, c) in self.joint_origins_mm[i].iter().enumerate() {
                if !c.is_finite() {
                    return Err(bad(
                        format!("joint_origins_mm[J{j}][{k}]"),
                        *c,
                        "a finite value",
                    ));
                }
            }
            for (k, c) in self.joint_axes[i].iter().enumerate() {
                if !c.is_finite() {
                    return Err(bad(format!("joint_axes[J{j}][{k}]"), *c, "a finite value"));
                }
            }
            let offset = self.joint_zero_offsets_rad[i];
            if !offset.is_finite() {
                return Err(bad(
                    format!("joint_zero_offsets_rad[J{j}]"),
                    offset,
                    "a finite value",
                ));
            }
            let (lo, hi) = (self.joint_min_rad[i], self.joint_max_rad[i]);
            if !lo.is_finite() {
                return Err(bad(format!("joint_min_rad[J{j}]"), lo, "a finite value"));
            }
            if !(hi.is_finite() && hi > lo) {
                return Err(bad(
                    format!("joint_max_rad[J{j}]"),
                    hi,
                    "a finite value above joint_min_rad",
                ));
            }
            for (field, value) in [
                ("speed_limits_rad_s", self.speed_limits_rad_s[i]),
                ("accel_limits_rad_s2", self.accel_limits_rad_s2[i]),
                ("links.mass_kg", self.links[i].mass_kg),
                (
                    "links.principal_inertia_kg_mm2.x",
                    self.links[i].principal_inertia_kg_mm2.x,
                ),
                (
                    "links.principal_inertia_kg_mm2.y",
                    self.links[i].principal_inertia_kg_mm2.y,
                ),
                (
                    "links.principal_inertia_kg_mm2.z",
                    self.links[i].principal_inertia_kg_mm2.z,
                ),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(bad(format!("{field}[J{j}]"), value, "a finite value > 0"));
                }
            }
            for (k, c) in self.links[i].com_mm.iter().enumerate() {
                if !c.is_finite() {
                    return Err(bad(
                        format!("links.com_mm[J{j}][{k}]"),
                        *c,
                        "a finite value",
                    ));
                }
            }
        }
        if !self.base_above_plate_mm.is_finite() {
            return Err(bad(
                "base_above_plate_mm".to_string(),
                self.base_above_plate_mm,
                "a finite value",
            ));
        }
        for (k, c) in self.flange_offset_mm.iter().enumerate() {
            if !c.is_finite() {
                return Err(bad(format!("flange_offset_mm[{k}]"), *c, "a finite value"));
            }
        }
        for (k, c) in self.flange_rotation.coords.iter().enumerate() {
            if !c.is_finite() {
                return Err(bad(format!("flange_rotation[{k}]"), *c, "a finite value"));
            }
        }
        Ok(())
    }

    /// `joint_i_from_joint_i+1` ... as `previous_from_joint`: joint `i`'s frame in the previous
    /// one (in `base` for J1) at reading `q_rad`.
    pub fn previous_from_joint(&self, i: usize, q_rad: f64) -> Isometry3<f64> {
        let angle = q_rad + self.joint_zero_offsets_rad[i];
        Isometry3::from_parts(
            Translation3::from(self.joint_origins_mm[i]),
            UnitQuaternion::from_axis_angle(&self.joint_axes[i], angle),
        )
    }

    /// `base_from_joint` for each of the six joint frames (the frames the links are rigid in).
    pub fn base_from_joints(&self, joints_rad: &[f64; 6]) -> [Isometry3<f64>; 6] {
        let mut frames = [Isometry3::identity(); 6];
        let mut base_from_previous = Isometry3::identity();
        for (i, frame) in frames.iter_mut().enumerate() {
            base_from_previous *= self.previous_from_joint(i, joints_rad[i]);
            *frame = base_from_previous;
        }
        frames
    }

    /// `j6_from_flange`: the faceplate frame in the J6 frame.
    pub fn j6_from_flange(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.flange_offset_mm),
            self.flange_rotation,
        )
    }

    /// `base_from_flange` at the given joint readings.
    pub fn base_from_flange(&self, joints_rad: &[f64; 6]) -> Isometry3<f64> {
        self.base_from_joints(joints_rad)[5] * self.j6_from_flange()
    }

    /// The tool point in `base` for a tool point given in `flange`, mm.
    pub fn tcp_in_base(&self, joints_rad: &[f64; 6], tcp_in_flange: &Point3<f64>) -> Point3<f64> {
        self.base_from_flange(joints_rad) * tcp_in_flange
    }

    /// Checks a joint target: finite and within the joint limits.
    pub fn check_joints(&self, joints_rad: &[f64; 6]) -> Result<(), ArmError> {
        check_joints_within(joints_rad, &self.joint_min_rad, &self.joint_max_rad)
    }
}

/// Checks joint angles: finite and within `[min, max]` joint by joint.
pub fn check_joints_within(
    joints_rad: &[f64; 6],
    joint_min_rad: &[f64; 6],
    joint_max_rad: &[f64; 6],
) -> Result<(), ArmError> {
    for (i, q) in joints_rad.iter().enumerate() {
        if !q.is_finite() {
            return Err(ArmError::NonFiniteJoint { joint: i + 1 });
        }
        if *q < joint_min_rad[i] || *q > joint_max_rad[i] {
            return Err(ArmError::JointOutOfRange {
                joint: i + 1,
                value_deg: q.to_degrees(),
                min_deg: joint_min_rad[i].to_degrees(),
                max_deg: joint_max_rad[i].to_degrees(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_near(a: Vector3<f64>, b: Vector3<f64>, eps: f64) {
        assert!((a - b).amax() <= eps, "{a} is not within {eps} of {b}");
    }

    #[test]
    fn faceplate_at_zero_is_865_0_700_in_base() {
        let arm = ArmModel::arc_mate_100ib();
        let flange = arm.base_from_flange(&[0.0; 6]);
        assert_near(
            flange.translation.vector,
            Vector3::new(865.0, 0.0, 700.0),
            1e-12,
        );
        // tool0 convention: z out of the faceplate (base +x), x up (base +z) at zero.
        assert_near(flange * Vector3::z(), Vector3::x(), 1e-12);
        assert_near(flange * Vector3::x(), Vector3::z(), 1e-12);
        // 1150 mm above the base plate.
        assert!((flange.translation.z + BASE_ABOVE_PLATE_MM - 1150.0).abs() < 1e-12);
    }

    #[test]
    fn joint_rotations_follow_the_table_axes() {
        // J2 +90 deg about +y tips the arm forward: the upper arm (600 mm up) now points +x,
        // so J3's origin goes from (150, 0, 600) to (750, 0, 0).
        let arm = ArmModel::arc_mate_100ib();
        let frames = arm.base_from_joints(&[0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        assert_near(
            frames[2].translation.vector,
            Vector3::new(750.0, 0.0, 0.0),
            1e-9,
        );
        // J1 +90 deg about z swings the faceplate to +y.
        let flange = arm.base_from_flange(&[std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_near(
            flange.translation.vector,
            Vector3::new(0.0, 865.0, 700.0),
            1e-9,
        );
        // J3 +90 deg about -y lifts the forearm: the wrist (715 mm along x from J3 at zero,
        // 100 mm up) turns to point up: faceplate at (150 - 100, 0, 600 + 715).
        let flange = arm.base_from_flange(&[0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0]);
        assert_near(
            flange.translation.vector,
            Vector3::new(50.0, 0.0, 1315.0),
            1e-9,
        );
    }

    #[test]
    fn zero_offsets_rotate_like_joint_readings() {
        let mut arm = ArmModel::arc_mate_100ib();
        arm.joint_zero_offsets_rad[0] = 0.1;
        let nominal = ArmModel::arc_mate_100ib();
        let a = arm.base_from_flange(&[0.2, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let b = nominal.base_from_flange(&[0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_near(a.translation.vector, b.translation.vector, 1e-9);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let mut arm = ArmModel::arc_mate_100ib();
        assert!(arm.validate().is_ok());
        arm.speed_limits_rad_s[3] = 0.0;
        assert_eq!(
            arm.validate().unwrap_err().to_string(),
            "arm model field speed_limits_rad_s[J4] is 0, accepted: a finite value > 0"
        );
        let mut arm = ArmModel::arc_mate_100ib();
        arm.joint_max_rad[1] = arm.joint_min_rad[1];
        assert!(
            arm.validate()
                .unwrap_err()
                .to_string()
                .contains("joint_max_rad[J2]")
        );
    }

    #[test]
    fn check_joints_refuses_out_of_range_and_nan() {
        let arm = ArmModel::arc_mate_100ib();
        assert!(arm.check_joints(&[0.0; 6]).is_ok());
        let err = arm
            .check_joints(&[0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "joint J2 target 171.887 deg is outside its limits -90.000..160.000 deg"
        );
        let err = arm
            .check_joints(&[0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0])
            .unwrap_err();
        assert_eq!(err.to_string(), "joint J4 target is not a finite number");
    }
}
