//! The Cell trait (DESIGN section 7): everything the planner may ask of a robot cell, real or
//! simulated, and nothing more.
//!
//! The shape follows ros2_control's hardware interface: a backend implements [`Cell`], a small
//! set of plain calls (describe, capture, laser, joints, execute, stop), and the planner reaches
//! it only through [`CellSession`], whose type-level lifecycle makes "commanded before
//! activated" impossible to write:
//!
//! ```text
//! CellSession::connect(backend)  -> CellSession<B, Connected>  states readable, commands refused
//!     .activate()                -> CellSession<B, Active>     commands accepted
//!     .deactivate()              -> CellSession<B, Connected>
//!     .disconnect()              -> B
//! ```
//!
//! Errors are a small enum, [`CellError`], that tells the caller what it may do next: retry,
//! the cell stopped itself safely, or the cell is lost.
//!
//! Implementations: the real `FanucCell` (RMI plus real cameras) here, and the twin's
//! `crate::sim::SimCell`, which implements the trait from the simulator (this module knows
//! nothing of the twin).
//! Nothing here knows which one it talks to.

pub mod camera_uri;
pub mod fanuc;
#[cfg(feature = "genicam")]
pub mod genicam;
pub mod genicam_pixels;
pub mod genicam_uri;
pub mod http_camera;
pub mod rmi_link;
#[cfg(target_os = "linux")]
pub mod v4l2;

pub use fanuc::{CameraError, CameraSource, FanucCell, ImageFolderSource};
#[cfg(feature = "genicam")]
pub use genicam::{GenicamDeviceInfo, GenicamSource, list_genicam_cameras};
pub use http_camera::HttpCameraSource;
#[cfg(target_os = "linux")]
pub use v4l2::V4l2Source;

use std::marker::PhantomData;

/// Joint angles of the six-axis arm, radians, in the planner's (ROS-Industrial) convention.
pub type JointsRad = [f64; 6];

/// One 8-bit grayscale camera frame, pixels u right, v down.
pub type Frame = image::GrayImage;

/// What a cell says about itself when asked: the facts a planner may use.
#[derive(Debug, Clone, PartialEq)]
pub struct CellDescription {
    /// A short human-readable name ("twin: scenes/sphere_square30.toml", "fanuc 192.0.2.7").
    pub name: String,
    /// Frame sizes, one per camera, in pixels (width, height).
    pub camera_sizes_px: Vec<(u32, u32)>,
    /// The digital output that switches the laser head.
    pub laser_dout: u32,
}

/// A point of a joint trajectory: where the arm must be and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointWaypoint {
    /// Target joints, radians.
    pub joints_rad: JointsRad,
    /// Time allowed to reach this waypoint from the previous one, seconds (> 0).
    pub duration_s: f64,
    /// Whether the process (cut, weld) is on while moving to this waypoint.
    pub process: bool,
}

/// A joint trajectory to execute, streamed to the controller point by point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointTrajectory {
    pub waypoints: Vec<JointWaypoint>,
}

/// What execution reports when it finishes.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutionReport {
    /// Waypoints the controller confirmed as reached.
    pub waypoints_done: usize,
    /// Joints read back after the last waypoint, radians.
    pub final_joints_rad: JointsRad,
}

/// How a cell call failed, phrased as what the caller may do next.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CellError {
    /// A transient failure (a timeout, a busy controller, a dropped frame): the same call may
    /// succeed if tried again.
    #[error("{operation} failed, retry may help: {detail}")]
    Retry { operation: String, detail: String },
    /// The request was refused or failed and the cell brought the arm to rest by itself: it is
    /// safe, and usable after the cause is fixed (often a reset).
    #[error("{operation} refused, the arm is stopped: {detail}")]
    Stopped { operation: String, detail: String },
    /// The cell is gone (connection lost, controller fault): reconnect before anything else.
    #[error("{operation} failed, the cell is lost: {detail}")]
    Lost { operation: String, detail: String },
    /// The request itself was malformed (unknown camera, bad trajectory): fix the caller.
    #[error("invalid request to {operation}: {detail}")]
    InvalidRequest { operation: String, detail: String },
}

impl CellError {
    /// Whether repeating the same call may succeed.
    pub fn is_retryable(&self) -> bool {
        matches!(self, CellError::Retry { .. })
    }
}

/// A robot cell backend. Implement this; call it through [`CellSession`].
///
/// The lifecycle calls (`connect`, `activate`, `deactivate`, `disconnect`) are made by
/// [`CellSession`] in order; a backend may assume it.
pub trait Cell {
    /// Open connections; afterwards states (frames, joints) are readable.
    fn connect(&mut self) -> Result<(), CellError>;
    /// Enable motion and outputs (for a Fanuc controller: reset and initialize).
    fn activate(&mut self) -> Result<(), CellError>;
    /// Disable motion and outputs; the arm is brought to rest.
    fn deactivate(&mut self) -> Result<(), CellError>;
    /// Close connections.
    fn disconnect(&mut self) -> Result<(), CellError>;

    /// The facts about the cell a planner may use.
    fn describe(&self) -> CellDescription;
    /// Capture one frame from camera `camera` (0-based).
    fn capture(&mut self, camera: usize) -> Result<Frame, CellError>;
    /// Read the arm's joint angles, radians.
    fn read_joints(&mut self) -> Result<JointsRad, CellError>;
    /// Switch a digital output (the laser hangs on one).
    fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError>;
    /// Execute a joint trajectory, blocking until it completes, fails or is stopped.
    fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError>;
    /// Stop any motion now.
    fn stop(&mut self) -> Result<(), CellError>;

    /// Set group output `port` (GO: several signals as one unsigned integer) to `value`: a
    /// peripheral's set-point, the pan-tilt laser head's axes. The default: refused, a cell
    /// without group outputs.
    fn write_group_output(&mut self, port: u32, value: u32) -> Result<(), CellError> {
        Err(CellError::InvalidRequest {
            operation: "write_group_output".into(),
            detail: format!("this cell has no group outputs (GO[{port}] = {value} asked)"),
        })
    }

    /// Read group input `port` (GI): a peripheral's feedback. The default: refused, a cell
    /// without group inputs.
    fn read_group_input(&mut self, port: u32) -> Result<u32, CellError> {
        Err(CellError::InvalidRequest {
            operation: "read_group_input".into(),
            detail: format!("this cell has no group inputs (GI[{port}] asked)"),
        })
    }

    /// The cell's robot clock, s, where it keeps one: the twin's simulated controller time.
    /// `None` (the default, a real cell): robot time is wall time.
    fn robot_time_s(&self) -> Option<f64> {
        None
    }

    /// Set camera `camera`'s exposure (integration time times gain) to `scale` times the one
    /// it was set up with (1 restores it) for the frames captured after. Returns whether the
    /// cell applied it: `false` (the default) for a cell whose cameras take no exposure
    /// setting. The maneuver shortens the exposure of a camera whose laser-off frame
    /// saturates over the laser's region, where the spots would be lost.
    fn set_exposure_scale(&mut self, camera: usize, scale: f64) -> Result<bool, CellError> {
        let _ = (camera, scale);
        Ok(false)
    }

    /// A frame for a person to look at (the operator's console), not for the maneuver. A
    /// real camera gives its next frame ([`Cell::capture`], the default); the twin draws its
    /// sensor noise from a stream of its own, so that looking at the cell changes nothing the
    /// maneuver measures afterwards (the same scene gives the same figures however often the
    /// page was refreshed).
    fn capture_preview(&mut self, camera: usize) -> Result<Frame, CellError> {
        self.capture(camera)
    }
}

/// The largest exposure scale [`CellSession::set_exposure_scale`] accepts.
pub const MAX_EXPOSURE_GAIN: f64 = 4.0;

/// Lifecycle state: connected, states readable, commands refused (by the type system).
#[derive(Debug)]
pub struct Connected;
/// Lifecycle state: active, commands accepted.
#[derive(Debug)]
pub struct Active;

/// A cell in a lifecycle state `S`: the only way the planner talks to a cell.
#[derive(Debug)]
pub struct CellSession<B: Cell, S> {
    backend: B,
    state: PhantomData<S>,
}

impl<B: Cell> CellSession<B, Connected> {
    /// Connect the backend.
    pub fn connect(mut backend: B) -> Result<Self, CellError> {
        backend.connect()?;
        Ok(CellSession {
            backend,
            state: PhantomData,
        })
    }

    /// Enable commands.
    pub fn activate(mut self) -> Result<CellSession<B, Active>, (Self, CellError)> {
        match self.backend.activate() {
            Ok(()) => Ok(CellSession {
                backend: self.backend,
                state: PhantomData,
            }),
            Err(error) => Err((self, error)),
        }
    }

    /// Close the connection and hand the backend back.
    pub fn disconnect(mut self) -> Result<B, CellError> {
        self.backend.disconnect()?;
        Ok(self.backend)
    }
}

impl<B: Cell> CellSession<B, Active> {
    /// Switch a digital output.
    pub fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        self.backend.write_output(dout, on)
    }

    /// Set a group output ([`Cell::write_group_output`]).
    pub fn write_group_output(&mut self, port: u32, value: u32) -> Result<(), CellError> {
        self.backend.write_group_output(port, value)
    }

    /// Read a group input ([`Cell::read_group_input`]).
    pub fn read_group_input(&mut self, port: u32) -> Result<u32, CellError> {
        self.backend.read_group_input(port)
    }

    /// Switch the laser head through the output [`CellDescription::laser_dout`] names.
    pub fn set_laser(&mut self, on: bool) -> Result<(), CellError> {
        let dout = self.backend.describe().laser_dout;
        self.backend.write_output(dout, on)
    }

    /// Execute a trajectory. An empty trajectory, a non-finite joint or a non-positive
    /// duration is refused before anything is sent.
    pub fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        validate_trajectory(trajectory)?;
        self.backend.execute(trajectory)
    }

    /// Stop any motion now.
    pub fn stop(&mut self) -> Result<(), CellError> {
        self.backend.stop()
    }

    /// Disable commands (the arm is brought to rest).
    pub fn deactivate(mut self) -> Result<CellSession<B, Connected>, CellError> {
        self.backend.deactivate()?;
        Ok(CellSession {
            backend: self.backend,
            state: PhantomData,
        })
    }
}

impl<B: Cell, S> CellSession<B, S> {
    /// The facts about the cell.
    pub fn describe(&self) -> CellDescription {
        self.backend.describe()
    }

    /// Capture one frame.
    pub fn capture(&mut self, camera: usize) -> Result<Frame, CellError> {
        self.check_camera(camera)?;
        self.backend.capture(camera)
    }

    /// Capture one frame for a person to look at ([`Cell::capture_preview`]).
    pub fn capture_preview(&mut self, camera: usize) -> Result<Frame, CellError> {
        self.check_camera(camera)?;
        self.backend.capture_preview(camera)
    }

    /// Set a camera's exposure relative to its own ([`Cell::set_exposure_scale`]); a scale
    /// outside (0, 1] times [`MAX_EXPOSURE_GAIN`] is refused before the backend sees it.
    pub fn set_exposure_scale(&mut self, camera: usize, scale: f64) -> Result<bool, CellError> {
        self.check_camera(camera)?;
        if !(scale.is_finite() && scale > 0.0 && scale <= MAX_EXPOSURE_GAIN) {
            return Err(CellError::InvalidRequest {
                operation: "set exposure".into(),
                detail: format!(
                    "scale {scale} of camera {camera}'s exposure: accepted a finite scale in \
                     (0, {MAX_EXPOSURE_GAIN}]"
                ),
            });
        }
        self.backend.set_exposure_scale(camera, scale)
    }

    /// Refuse a camera the cell does not have.
    fn check_camera(&self, camera: usize) -> Result<(), CellError> {
        let count = self.backend.describe().camera_sizes_px.len();
        if camera >= count {
            return Err(CellError::InvalidRequest {
                operation: "capture".into(),
                detail: format!("camera {camera} does not exist: the cell has cameras 0..{count}"),
            });
        }
        Ok(())
    }

    /// Read the joints, radians.
    pub fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        self.backend.read_joints()
    }

    /// The cell's robot clock, s (see [`Cell::robot_time_s`]).
    pub fn robot_time_s(&self) -> Option<f64> {
        self.backend.robot_time_s()
    }

    /// The backend, for what only it offers (the twin's ground truth, in tests and the evaluator).
    pub fn backend(&self) -> &B {
        &self.backend
    }
}

/// Refuse a trajectory that no cell should be sent.
fn validate_trajectory(trajectory: &JointTrajectory) -> Result<(), CellError> {
    let invalid = |detail: String| CellError::InvalidRequest {
        operation: "execute".into(),
        detail,
    };
    if trajectory.waypoints.is_empty() {
        return Err(invalid(
            "the trajectory has no waypoints: at least one is needed".into(),
        ));
    }
    for (index, waypoint) in trajectory.waypoints.iter().enumerate() {
        if let Some(joint) = waypoint.joints_rad.iter().position(|q| !q.is_finite()) {
            return Err(invalid(format!(
                "waypoint {index}: joint J{} is {}: joints must be finite",
                joint + 1,
                waypoint.joints_rad[joint]
            )));
        }
        if !(waypoint.duration_s.is_finite() && waypoint.duration_s > 0.0) {
            return Err(invalid(format!(
                "waypoint {index}: duration_s = {}: must be finite and > 0",
                waypoint.duration_s
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mock backend that mirrors commands into states, as ros2_control's mock components do.
    #[derive(Debug, Default)]
    struct MirrorCell {
        joints_rad: JointsRad,
        outputs: Vec<(u32, bool)>,
        log: Vec<&'static str>,
    }

    impl Cell for MirrorCell {
        fn connect(&mut self) -> Result<(), CellError> {
            self.log.push("connect");
            Ok(())
        }
        fn activate(&mut self) -> Result<(), CellError> {
            self.log.push("activate");
            Ok(())
        }
        fn deactivate(&mut self) -> Result<(), CellError> {
            self.log.push("deactivate");
            Ok(())
        }
        fn disconnect(&mut self) -> Result<(), CellError> {
            self.log.push("disconnect");
            Ok(())
        }
        fn describe(&self) -> CellDescription {
            CellDescription {
                name: "mirror".into(),
                camera_sizes_px: vec![(8, 6)],
                laser_dout: 7,
            }
        }
        fn capture(&mut self, _camera: usize) -> Result<Frame, CellError> {
            Ok(Frame::new(8, 6))
        }
        fn read_joints(&mut self) -> Result<JointsRad, CellError> {
            Ok(self.joints_rad)
        }
        fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
            self.outputs.push((dout, on));
            Ok(())
        }
        fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
            self.log.push("execute");
            if let Some(last) = trajectory.waypoints.last() {
                self.joints_rad = last.joints_rad;
            }
            Ok(ExecutionReport {
                waypoints_done: trajectory.waypoints.len(),
                final_joints_rad: self.joints_rad,
            })
        }
        fn stop(&mut self) -> Result<(), CellError> {
            self.log.push("stop");
            Ok(())
        }
    }

    fn waypoint(joints_rad: JointsRad, duration_s: f64) -> JointWaypoint {
        JointWaypoint {
            joints_rad,
            duration_s,
            process: false,
        }
    }

    #[test]
    fn lifecycle_runs_in_order_and_commands_reach_the_backend() {
        let connected = CellSession::connect(MirrorCell::default()).unwrap();
        let mut active = connected.activate().map_err(|(_, e)| e).unwrap();
        active.set_laser(true).unwrap();
        let target = [0.1, -0.2, 0.3, 0.0, 0.5, -0.6];
        let trajectory = JointTrajectory {
            waypoints: vec![waypoint(target, 0.5)],
        };
        let report = active.execute(&trajectory).unwrap();
        assert_eq!(report.waypoints_done, 1);
        assert_eq!(active.read_joints().unwrap(), target);
        let backend = active.deactivate().unwrap().disconnect().unwrap();
        assert_eq!(backend.outputs, vec![(7, true)]);
        assert_eq!(
            backend.log,
            vec!["connect", "activate", "execute", "deactivate", "disconnect"]
        );
    }

    #[test]
    fn bad_trajectories_are_refused_before_the_backend_sees_them() {
        let mut active = CellSession::connect(MirrorCell::default())
            .unwrap()
            .activate()
            .map_err(|(_, e)| e)
            .unwrap();
        let empty = active.execute(&JointTrajectory::default()).unwrap_err();
        assert!(empty.to_string().contains("no waypoints"), "{empty}");
        let nan = JointTrajectory {
            waypoints: vec![waypoint([0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], 1.0)],
        };
        let error = active.execute(&nan).unwrap_err();
        assert!(error.to_string().contains("joint J2 is NaN"), "{error}");
        let zero = JointTrajectory {
            waypoints: vec![waypoint([0.0; 6], 0.0)],
        };
        let error = active.execute(&zero).unwrap_err();
        assert!(error.to_string().contains("duration_s = 0"), "{error}");
        assert!(!active.backend().log.contains(&"execute"));
    }

    #[test]
    fn capture_from_a_missing_camera_names_the_cameras_there_are() {
        let mut connected = CellSession::connect(MirrorCell::default()).unwrap();
        let error = connected.capture(3).unwrap_err();
        assert_eq!(
            error.to_string(),
            "invalid request to capture: camera 3 does not exist: the cell has cameras 0..1"
        );
        assert!(!error.is_retryable());
    }
}
