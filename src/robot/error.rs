//! Errors of the kinematics: each names the pose that failed and what would be accepted.

use super::fanuc::XyzWpr;

/// Why inverse kinematics found no usable joint angles.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The wrist centre is farther from (or nearer to) the shoulder than the arm can fold.
    /// Fix: move the target closer to the robot (or farther from J2's axis).
    #[error(
        "pose {pose} is out of reach: its wrist centre is {distance_mm:.3} mm from the shoulder, the arm reaches {min_mm:.3} to {max_mm:.3} mm"
    )]
    Unreachable {
        /// The flange pose asked for.
        pose: XyzWpr,
        /// Distance from J2's axis to the wrist centre, mm.
        distance_mm: f64,
        /// Nearest reachable distance, mm.
        min_mm: f64,
        /// Farthest reachable distance, mm.
        max_mm: f64,
    },
    /// Every solution breaks a joint limit. Fix: choose another tool orientation or position.
    #[error(
        "pose {pose} needs joint J{joint} at {value_deg:.3} deg, outside its limits {min_deg:.1}..{max_deg:.1} deg (nearest of {solutions} solutions)"
    )]
    OutsideLimits {
        /// The flange pose asked for.
        pose: XyzWpr,
        /// Solutions found ignoring limits.
        solutions: usize,
        /// 1-based joint of the nearest solution that breaks its limit.
        joint: usize,
        /// Its angle (ROS-Industrial convention), degrees.
        value_deg: f64,
        /// Its lower limit, degrees.
        min_deg: f64,
        /// Its upper limit, degrees.
        max_deg: f64,
    },
    /// J5 is (nearly) zero: J4 and J6 line up and their split is undefined.
    /// Fix: tilt the tool by more than the threshold relative to the forearm.
    #[error(
        "pose {pose} is at a wrist singularity: |sin J5| = {sin_j5:.3e} is below {threshold:.1e}; tilt the tool away from the forearm axis"
    )]
    WristSingular {
        /// The flange pose asked for.
        pose: XyzWpr,
        /// |sin J5| at the pose.
        sin_j5: f64,
        /// The threshold below which the wrist counts as singular.
        threshold: f64,
    },
    /// The wrist centre lies on J1's axis: J1 is undefined. Fix: move the target off the axis.
    #[error(
        "pose {pose} puts the wrist centre {radius_mm:.3e} mm from J1's axis (shoulder singularity); move it off the axis"
    )]
    ShoulderSingular {
        /// The flange pose asked for.
        pose: XyzWpr,
        /// Distance of the wrist centre from J1's axis, mm.
        radius_mm: f64,
    },
    /// The pose holds NaN or infinite numbers. Fix: pass finite numbers.
    #[error("pose {pose} is not finite")]
    NonFinite {
        /// The pose asked for.
        pose: XyzWpr,
    },
    /// Closed-form IK needs the nominal structure (ortho-parallel base, spherical wrist).
    /// Fix: run IK on the nominal geometry ([`super::ArmGeometry::arcmate_100ib`]).
    #[error("closed-form IK needs the nominal ortho-parallel structure: {reason}")]
    NotOrthoParallel {
        /// What in the geometry breaks the structure.
        reason: String,
    },
}
