//! The arm: the kinematics of the ArcMate 100iB / M-6iB family (forward, inverse, Jacobian),
//! joint limits, nominal and true geometry, arm models from URDF or a built-in name, the tool
//! and its markers, and the Fanuc wire conventions.
//!
//! | file | what |
//! |---|---|
//! | `geometry.rs` | [`ArmGeometry`] (the joint-origin table as data), [`JointLimits`], [`Joints`], seeded errors |
//! | `forward.rs` | forward kinematics to faceplate and tool point, geometric Jacobian |
//! | `inverse.rs` | closed-form IK: every solution, nearest to the current joints, limits; the family check |
//! | `configuration.rs` | [`ArmConfiguration`]: a solution's IK branch (Front, Up, Flip) and wrist turns, FANUC's flags |
//! | `urdf.rs` | a URDF description (`base` to `tool0`) into the joint table and limits |
//! | `model.rs` | [`RobotModel`]: an arm by built-in name or URDF file, in one call |
//! | `tool.rs` | [`Tool`], [`Marker`] |
//! | `pan_tilt.rs` | a laser head on two axes driven by group outputs: aim, frame, counts |
//! | `fanuc.rs` | degrees and the J2/J3 coupling, [`XyzWpr`] |
//! | `error.rs` | [`KinematicsError`], [`RobotDescriptionError`] |
//!
//! Joints are radians in the ROS-Industrial convention (independent J3); the base frame is the
//! Fanuc world frame (on J1's axis at J2's height). The planner uses the nominal geometry only.

mod configuration;
mod error;
mod fanuc;
mod forward;
mod geometry;
mod inverse;
mod model;
pub mod pan_tilt;
mod rigid;
mod strain;
mod tool;
mod urdf;

pub use configuration::{ArmConfiguration, turn_number};
pub use error::{KinematicsError, RobotDescriptionError};
pub use fanuc::{XyzWpr, fanuc_deg_from_joints, joints_from_fanuc_deg};
pub use geometry::{
    ACCEL_TO_FULL_SPEED_S, ArmGeometry, BASE_ABOVE_PLATE_MM, DEFAULT_LINK_ERROR_MM,
    DEFAULT_ZERO_OFFSET_DEG, JointLimits, JointOrigin, Joints, STOP_FROM_FULL_SPEED_S,
};
pub use inverse::{SHOULDER_SINGULAR_MM, WRIST_SINGULAR_SIN};
pub use model::{BUILTIN_ROBOTS, RobotModel};
pub use rigid::best_rigid_motion;
pub use strain::FlangeCorrection;
pub use tool::{Marker, Tool};

#[cfg(test)]
mod tests;
