//! The twin's arm: joint dynamics of the arm a job names (the ArcMate 100iB / M-6iB by
//! default, the LR Mate 200iD/7L or any arm of the family from its URDF) as a rapier multibody
//! with motorized revolute joints, driven by a velocity- and acceleration-limited setpoint
//! generator, with the tool point's true path recorded for evaluation.
//!
//! Map of the module:
//! - [`model`]: [`ArmModel`], the plain-data geometry, limits and inertias, and the forward
//!   kinematics that composes the joint transforms (the independent check of the multibody);
//!   [`size_scale`] and [`mass_scale`], an arm's size and weight against the ArcMate's;
//! - [`setpoint`]: [`SetpointGenerator`], the commanded joint trajectory (queued waypoints,
//!   [`Timing`]) sampled at the physics rate within the limits, and the stop;
//! - [`dynamics`]: [`SimArm`], the multibody stepped at 500 Hz, its servo, the recording of
//!   [`TcpSample`]s;
//! - [`imperfection`]: [`Imperfection`], the arm as a real one: servo lag, backlash,
//!   compliance under the tool's weight, repeatability, thermal drift (the scene's
//!   [`crate::scene::arm_motion::ArmMotionSpec`]);
//! - [`drive`]: [`SimArm`] as the RMI controller's [`crate::sim::controller::ArmDrive`] (also
//!   shared behind a mutex, so the twin reads its true pose while the controller drives it),
//!   and the conversion from the true [`crate::robot::ArmGeometry`]: [`ArmModel::for_arm`] (the
//!   job's arm: its limits, speeds and size-scaled inertias), [`ArmModel::from_geometry`] (the
//!   ArcMate's).
//!
//! Joint angles are radians in the ROS-Industrial convention (J3 independent of J2); the
//! Fanuc J2/J3 coupling and degrees belong to the RMI wire, not here.

pub mod drive;
pub mod dynamics;
pub mod imperfection;
pub mod model;
pub mod setpoint;

pub use drive::{SETTLED_TOLERANCE_RAD, SharedSimArm};
pub use dynamics::{ServoGains, SimArm, SimArmConfig, TcpSample};
pub use imperfection::Imperfection;
pub use model::{
    ArmModel, BASE_ABOVE_PLATE_MM, FULL_SPEED_RAMP_S, LinkInertia, mass_scale, size_scale,
};
pub use setpoint::{Setpoint, SetpointGenerator, Timing};

/// Errors of the twin's arm. Each variant's doc says how to fix it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmError {
    /// A number in the [`ArmModel`] is unusable: give the field a value in the accepted range.
    #[error("arm model field {field} is {value}, accepted: {accepted}")]
    InvalidModel {
        /// The field, with the joint it belongs to.
        field: String,
        /// The value found.
        value: f64,
        /// What would be accepted.
        accepted: &'static str,
    },
    /// A number in the [`SimArmConfig`] is unusable: give the field a value in the accepted range.
    #[error("arm config field {field} is {value}, accepted: {accepted}")]
    InvalidConfig {
        /// The field.
        field: String,
        /// The value found.
        value: f64,
        /// What would be accepted.
        accepted: &'static str,
    },
    /// A joint target is outside the joint limits: command an angle within them.
    #[error(
        "joint J{joint} target {value_deg:.3} deg is outside its limits {min_deg:.3}..{max_deg:.3} deg"
    )]
    JointOutOfRange {
        /// Joint number, 1 to 6.
        joint: usize,
        /// The target, degrees.
        value_deg: f64,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
    /// A joint angle is NaN or infinite: command finite angles.
    #[error("joint J{joint} target is not a finite number")]
    NonFiniteJoint {
        /// Joint number, 1 to 6.
        joint: usize,
    },
    /// A speed fraction outside (0, 1]: scale the speed into 0 < fraction <= 1.
    #[error("speed fraction {value} is not accepted: use 0 < fraction <= 1")]
    InvalidSpeedFraction {
        /// The fraction given.
        value: f64,
    },
    /// A waypoint duration that is negative or not finite: give a finite duration >= 0 s.
    #[error("waypoint duration {value_s} s is not accepted: use a finite duration >= 0 s")]
    InvalidDuration {
        /// The duration given, s.
        value_s: f64,
    },
    /// The physics step is too long or not positive: use 0.004 s (250 Hz) or shorter.
    #[error("physics step {value_s} s is not accepted: {accepted}")]
    InvalidStep {
        /// The step given, s.
        value_s: f64,
        /// What would be accepted.
        accepted: &'static str,
    },
    /// A time advance that is negative, not finite or longer than a minute: advance in steps
    /// of at most 60 s.
    #[error("time advance {value_s} s is not accepted: use a finite advance from 0 to 60 s")]
    InvalidAdvance {
        /// The advance asked for, s.
        value_s: f64,
    },
    /// rapier refused to join two links (a bug in building the chain): report it.
    #[error("rapier refused the multibody joint J{joint}")]
    MultibodyRefused {
        /// Joint number, 1 to 6.
        joint: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multibody_refusal_names_the_joint() {
        // Not reachable from input (the chain is built by `SimArm::new`): its message only.
        assert_eq!(
            ArmError::MultibodyRefused { joint: 3 }.to_string(),
            "rapier refused the multibody joint J3"
        );
    }
}
