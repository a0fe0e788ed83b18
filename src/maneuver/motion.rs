//! Tool poses to joint motion (DESIGN section 1, step 7): inverse kinematics on the *nominal*
//! arm and tool, each solution nearest the previous one, and a [`JointTrajectory`] whose
//! durations follow each segment's speed and whose process flags follow each segment's flag.
//! Around the path: a joint move from home to an approach point above the start, a slow
//! descent along the start normal, the path, a slow climb above the end, and a joint move home.
//! Every pose is solved before anything is returned: an unreachable one is an error naming it.

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::cell::{JointTrajectory, JointWaypoint, JointsRad};
use crate::plan::ToolPose;
use crate::robot::{ArmGeometry, JointLimits, Tool, XyzWpr};

use super::settings::ManeuverSettings;
use super::{ManeuverError, MotionSettings};

/// Spacing of the points of the approach and retreat lines, mm.
const LINE_STEP_MM: f64 = 5.0;

/// What a waypoint of the planned trajectory is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaypointRole {
    /// A free move (home to approach, retreat to home, calibration poses).
    Free,
    /// The descent from the approach point to the start.
    Approach,
    /// A point of the path, on side `side` (from 0).
    Path { side: usize },
    /// The climb from the end to the retreat point.
    Retreat,
}

/// The joint trajectory and, for each waypoint, its nominal tool pose and role.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedMotion {
    pub trajectory: JointTrajectory,
    /// Nominal `base_from_tcp` of each waypoint (what the planner asked for).
    pub base_from_tcp: Vec<Isometry3<f64>>,
    pub roles: Vec<WaypointRole>,
}

impl PlannedMotion {
    /// Indices of the path waypoints, in order.
    pub fn path_indices(&self) -> Vec<usize> {
        self.roles
            .iter()
            .enumerate()
            .filter(|(_, role)| matches!(role, WaypointRole::Path { .. }))
            .map(|(index, _)| index)
            .collect()
    }

    /// Total planned duration, s.
    pub fn duration_s(&self) -> f64 {
        self.trajectory.waypoints.iter().map(|w| w.duration_s).sum()
    }
}

/// Time for a joint move at `fraction` of each joint's speed limit, at least `min_s`.
pub fn joint_move_duration_s(
    from: &JointsRad,
    to: &JointsRad,
    limits: &JointLimits,
    fraction: f64,
    min_s: f64,
) -> f64 {
    (0..6)
        .map(|i| (to[i] - from[i]).abs() / (limits.speed_rad_s[i] * fraction))
        .fold(min_s, f64::max)
}

/// IK of one tool pose on the nominal arm, nearest `previous`; the error names the pose.
pub fn solve_tool_pose(
    arm: &ArmGeometry,
    tool: &Tool,
    limits: &JointLimits,
    base_from_tcp: &Isometry3<f64>,
    previous: &JointsRad,
    what: impl FnOnce() -> String,
) -> Result<JointsRad, ManeuverError> {
    arm.inverse_tcp_nearest(base_from_tcp, tool, limits, previous)
        .map_err(|source| ManeuverError::Unreachable {
            what: what(),
            pose: XyzWpr::from_isometry(base_from_tcp),
            source,
        })
}

/// Builds a trajectory waypoint by waypoint.
struct Builder<'a> {
    settings: &'a ManeuverSettings,
    motion: PlannedMotion,
    joints: JointsRad,
    pose: Option<Isometry3<f64>>,
}

impl Builder<'_> {
    fn push(
        &mut self,
        base_from_tcp: Isometry3<f64>,
        role: WaypointRole,
        speed_mm_s: Option<f64>,
        process: bool,
        what: impl FnOnce() -> String,
    ) -> Result<(), ManeuverError> {
        let s = self.settings;
        let m: &MotionSettings = &s.motion;
        let joints = solve_tool_pose(
            &s.arm,
            &s.tool,
            &s.limits,
            &base_from_tcp,
            &self.joints,
            what,
        )?;
        let joint_s = joint_move_duration_s(
            &self.joints,
            &joints,
            &s.limits,
            m.joint_speed_fraction,
            m.min_duration_s,
        );
        let duration_s = match (speed_mm_s, self.pose) {
            (Some(speed), Some(previous)) => {
                let distance_mm =
                    (base_from_tcp.translation.vector - previous.translation.vector).norm();
                let angle_rad = previous.rotation.angle_to(&base_from_tcp.rotation);
                (distance_mm / speed)
                    .max(angle_rad / m.max_rotation_rad_s)
                    .max(joint_s)
            }
            _ => joint_s,
        };
        self.motion.trajectory.waypoints.push(JointWaypoint {
            joints_rad: joints,
            duration_s,
            process,
        });
        self.motion.base_from_tcp.push(base_from_tcp);
        self.motion.roles.push(role);
        self.joints = joints;
        self.pose = Some(base_from_tcp);
        Ok(())
    }

    /// A straight line of tool poses from the current pose to `target` (same orientation as
    /// the target), excluding the current pose.
    fn line(
        &mut self,
        target: Isometry3<f64>,
        role: WaypointRole,
        speed_mm_s: f64,
    ) -> Result<(), ManeuverError> {
        let from = self.pose.unwrap_or(target);
        let delta = target.translation.vector - from.translation.vector;
        let steps = ((delta.norm() / LINE_STEP_MM).ceil() as usize).max(1);
        for k in 1..=steps {
            let point = from.translation.vector + delta * (k as f64 / steps as f64);
            let pose = Isometry3::from_parts(Translation3::from(point), target.rotation);
            self.push(pose, role, Some(speed_mm_s), false, || {
                format!("{role:?} point {k} of {steps}")
            })?;
        }
        Ok(())
    }
}

/// The poses with the torch's rotation about its own axis held fixed: tool z kept (against the
/// surface normal), tool x along base +x projected onto the plane normal to it (base +y where
/// that degenerates). An axisymmetric torch does not care, and the arm keeps the wrist near the
/// configurations the view calibration sampled, where camera-space manipulation absorbs the
/// arm's errors (turning the torch 90 degrees at each corner moves its point by the flange's
/// offset errors).
pub fn with_fixed_yaw(tool_poses: &[ToolPose]) -> Vec<ToolPose> {
    tool_poses
        .iter()
        .map(|pose| {
            let z_axis = pose.base_from_tcp.rotation * Vector3::z();
            let reference = if z_axis.cross(&Vector3::x()).norm() > 0.1 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let x_axis = (reference - z_axis * z_axis.dot(&reference)).normalize();
            let y_axis = z_axis.cross(&x_axis);
            let rotation =
                nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                    x_axis, y_axis, z_axis,
                ]));
            ToolPose {
                base_from_tcp: Isometry3::from_parts(
                    pose.base_from_tcp.translation,
                    nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
                ),
                ..*pose
            }
        })
        .collect()
}

/// The pose `height_mm` above `pose` along its tool axis (tool z points into the surface).
fn raised(pose: &Isometry3<f64>, height_mm: f64) -> Isometry3<f64> {
    let up = pose.rotation * -Vector3::z();
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + up * height_mm),
        pose.rotation,
    )
}

/// Plan the path's motion: home, approach, the tool poses, retreat, home. Every pose is solved
/// first; an unreachable one is an error naming it (nothing is sent).
pub fn plan_path_motion(
    settings: &ManeuverSettings,
    home_rad: &JointsRad,
    tool_poses: &[ToolPose],
) -> Result<PlannedMotion, ManeuverError> {
    if tool_poses.is_empty() {
        return Err(ManeuverError::Plan {
            strategy: settings.strategy,
            source: crate::plan::PlanError::InvalidSetting {
                name: "tool poses".into(),
                value: 0.0,
                accepted: "a mapped path with at least one point".into(),
            },
        });
    }
    let m = &settings.motion;
    let fixed;
    let tool_poses = if m.fixed_tool_yaw {
        fixed = with_fixed_yaw(tool_poses);
        fixed.as_slice()
    } else {
        tool_poses
    };
    let (first, last) = (&tool_poses[0], &tool_poses[tool_poses.len() - 1]);
    let mut builder = Builder {
        settings,
        motion: PlannedMotion {
            trajectory: JointTrajectory::default(),
            base_from_tcp: Vec::new(),
            roles: Vec::new(),
        },
        joints: *home_rad,
        pose: None,
    };
    // The start first, from home: an unreachable start is named as such, not as the approach
    // point above it.
    solve_tool_pose(
        &settings.arm,
        &settings.tool,
        &settings.limits,
        &first.base_from_tcp,
        home_rad,
        || format!("the path's start (path point 0, side {})", first.side + 1),
    )?;
    let approach = raised(&first.base_from_tcp, m.approach_height_mm);
    builder.push(approach, WaypointRole::Free, None, false, || {
        "the approach point above the start".into()
    })?;
    builder.line(
        first.base_from_tcp,
        WaypointRole::Approach,
        m.approach_speed_mm_s,
    )?;
    for (index, pose) in tool_poses.iter().enumerate().skip(1) {
        let previous = &tool_poses[index - 1];
        let moved_mm = (pose.base_from_tcp.translation.vector
            - previous.base_from_tcp.translation.vector)
            .norm();
        let turned_rad = previous
            .base_from_tcp
            .rotation
            .angle_to(&pose.base_from_tcp.rotation);
        if moved_mm < 1e-9 && turned_rad < 1e-9 {
            continue;
        }
        builder.push(
            pose.base_from_tcp,
            WaypointRole::Path { side: pose.side },
            Some(pose.speed_mm_s),
            pose.process,
            || {
                format!(
                    "path point {index} (side {}, {:.1} mm along it)",
                    pose.side + 1,
                    pose.s_mm
                )
            },
        )?;
    }
    // The first path waypoint is the start itself (the end of the approach line).
    if let Some(start) = builder
        .motion
        .roles
        .iter()
        .rposition(|r| *r == WaypointRole::Approach)
    {
        builder.motion.roles[start] = WaypointRole::Path { side: first.side };
    }
    builder.line(
        raised(&last.base_from_tcp, m.approach_height_mm),
        WaypointRole::Retreat,
        m.approach_speed_mm_s,
    )?;
    let duration_s = joint_move_duration_s(
        &builder.joints,
        home_rad,
        &settings.limits,
        m.joint_speed_fraction,
        m.min_duration_s,
    );
    builder.motion.trajectory.waypoints.push(JointWaypoint {
        joints_rad: *home_rad,
        duration_s,
        process: false,
    });
    let home_pose = settings.arm.base_from_tcp(home_rad, &settings.tool);
    builder.motion.base_from_tcp.push(home_pose);
    builder.motion.roles.push(WaypointRole::Free);
    Ok(builder.motion)
}
