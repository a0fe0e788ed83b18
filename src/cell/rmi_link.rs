//! The RMI side of a cell, shared by the twin ([`crate::sim::SimCell`], in the twin) and the real cell
//! ([`super::FanucCell`]): one [`RmiClient`] session through the lifecycle, joint trajectories
//! streamed as FRC_JointMotionJRep instructions (speed given as the waypoint's duration, up to
//! 8 in flight, blended between waypoints, FINE at the last; cut into phases where the
//! process flag changes, the process output switched between them), and the mapping of
//! [`RmiError`]s onto what the caller may do next ([`CellError`]).

use std::net::SocketAddr;

use super::{CellError, ExecutionReport, JointTrajectory, JointsRad};
use crate::rmi::{
    ClientConfig, Instruction, JointAngle, RmiClient, RmiConnector, RmiError, SpeedType, Term,
    TermType,
};
use crate::robot::JointLimits;

/// Blending between streamed waypoints: CNT 1, so the controller moves on to the next waypoint
/// once every joint is within 0.01 degrees of the current one (a corner cut of about 0.1 mm
/// at the tool point); the last waypoint is FINE.
pub const DEFAULT_BLEND: Term = Term::Cnt(1);

/// What an RMI failure means for the caller: timeouts and refused connections may pass
/// (retry), refusals leave the arm stopped, a bad argument is the caller's, and a broken or
/// garbled connection means the cell is lost.
pub fn cell_error(operation: &str, error: RmiError) -> CellError {
    let operation = operation.to_string();
    let detail = error.to_string();
    match error {
        RmiError::Timeout { .. } | RmiError::Connect { .. } => {
            CellError::Retry { operation, detail }
        }
        RmiError::Refused { .. }
        | RmiError::InstructionFailed { .. }
        | RmiError::SystemFault { .. } => CellError::Stopped { operation, detail },
        RmiError::BadArgument { .. } => CellError::InvalidRequest { operation, detail },
        RmiError::Io { .. }
        | RmiError::Closed { .. }
        | RmiError::Framing(_)
        | RmiError::Unexpected { .. } => CellError::Lost { operation, detail },
    }
}

/// Refuses a trajectory with a waypoint outside the joint limits, before anything is sent:
/// the error names the waypoint, the joint, its angle and the limits, in degrees.
pub fn check_joint_limits(
    trajectory: &JointTrajectory,
    limits: &JointLimits,
) -> Result<(), CellError> {
    for (index, waypoint) in trajectory.waypoints.iter().enumerate() {
        if let Some(j) = limits.first_violation(&waypoint.joints_rad) {
            return Err(CellError::InvalidRequest {
                operation: "execute".into(),
                detail: format!(
                    "waypoint {index}: joint J{} = {:.3} deg is outside its limits {:.1}..{:.1} deg; nothing was sent",
                    j + 1,
                    waypoint.joints_rad[j].to_degrees(),
                    limits.min_rad[j].to_degrees(),
                    limits.max_rad[j].to_degrees()
                ),
            });
        }
    }
    Ok(())
}

/// One RMI session through the cell lifecycle.
#[derive(Debug)]
pub struct RmiLink {
    connector: Box<dyn RmiConnector>,
    config: ClientConfig,
    client: Option<RmiClient>,
    /// Blending between streamed waypoints (the last is always FINE).
    pub blend: Term,
    /// The digital output that follows each waypoint's process flag (torch, laser cutter);
    /// `None`: the flags are not switched and the trajectory streams in one piece.
    pub process_dout: Option<u32>,
    /// Waypoints confirmed in the last trajectory executed (also when it failed).
    waypoints_done: usize,
}

impl RmiLink {
    /// A link to the controller whose startup port is `startup_addr`; nothing is opened yet.
    pub fn new(startup_addr: SocketAddr, config: ClientConfig) -> Self {
        Self::with_connector(Box::new(startup_addr), config)
    }

    /// A link that opens its session through `connector` (the in-process twin's lock-step
    /// controller, or a controller's TCP address); nothing is opened yet.
    pub fn with_connector(connector: Box<dyn RmiConnector>, config: ClientConfig) -> Self {
        Self {
            connector,
            config,
            client: None,
            blend: DEFAULT_BLEND,
            process_dout: None,
            waypoints_done: 0,
        }
    }

    /// What the link talks to (the controller's startup address, or the in-process twin).
    pub fn controller(&self) -> String {
        self.connector.describe()
    }

    fn client(&mut self, operation: &str) -> Result<&mut RmiClient, CellError> {
        self.client.as_mut().ok_or_else(|| CellError::Lost {
            operation: operation.into(),
            detail: format!(
                "no RMI session with {}: connect the cell first",
                self.connector.describe()
            ),
        })
    }

    /// FRC_Connect and open the session (a second call keeps the open session).
    pub fn connect(&mut self) -> Result<(), CellError> {
        if self.client.is_none() {
            let client = self
                .connector
                .open(&self.config)
                .map_err(|e| cell_error("connect", e))?;
            self.client = Some(client);
        }
        Ok(())
    }

    /// The robust start ([`RmiClient::start`]: FRC_GetStatus, FRC_Abort if RMI_MOVE still
    /// runs, FRC_Reset, FRC_Initialize): instructions are accepted. After an alarm this is
    /// the recovery (the reset ends the HOLD).
    pub fn activate(&mut self) -> Result<(), CellError> {
        let client = self.client("activate")?;
        client.start().map_err(|e| cell_error("activate", e))
    }

    /// FRC_SetOverRide: the controller's speed override, percent (1 ..= 100).
    pub fn set_speed_override(&mut self, percent: u32) -> Result<(), CellError> {
        if !(1..=100).contains(&percent) {
            return Err(CellError::InvalidRequest {
                operation: "set the speed override".into(),
                detail: format!("{percent} %: accepted 1 ..= 100"),
            });
        }
        self.client("set the speed override")?
            .set_override(percent)
            .map_err(|e| cell_error("set the speed override", e))
    }

    /// Waypoints the controller confirmed in the last trajectory executed, also when it failed.
    pub fn last_waypoints_done(&self) -> usize {
        self.waypoints_done
    }

    /// FRC_Abort: the arm comes to rest, queued instructions are dropped.
    pub fn deactivate(&mut self) -> Result<(), CellError> {
        let client = self.client("deactivate")?;
        client.abort().map_err(|e| cell_error("deactivate", e))
    }

    /// FRC_Disconnect and close the session (nothing to do when none is open).
    pub fn disconnect(&mut self) -> Result<(), CellError> {
        match self.client.take() {
            Some(client) => client.disconnect().map_err(|e| cell_error("disconnect", e)),
            None => Ok(()),
        }
    }

    /// FRC_ReadJointAngles, radians.
    pub fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        self.client("read_joints")?
            .read_joints()
            .map_err(|e| cell_error("read_joints", e))
    }

    /// FRC_WriteDOUT.
    pub fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        self.client("write_output")?
            .write_dout(dout, on)
            .map_err(|e| cell_error("write_output", e))
    }

    /// FRC_WriteGOUT.
    pub fn write_group_output(&mut self, port: u32, value: u32) -> Result<(), CellError> {
        self.client("write_group_output")?
            .write_gout(port, value)
            .map_err(|e| cell_error("write_group_output", e))
    }

    /// FRC_ReadGIN.
    pub fn read_group_input(&mut self, port: u32) -> Result<u32, CellError> {
        self.client("read_group_input")?
            .read_gin(port)
            .map_err(|e| cell_error("read_group_input", e))
    }

    /// FRC_Abort then FRC_Initialize: motion stops, and the next trajectory is accepted.
    pub fn stop(&mut self) -> Result<(), CellError> {
        let client = self.client("stop")?;
        client.abort().map_err(|e| cell_error("stop", e))?;
        client.initialize().map_err(|e| cell_error("stop", e))
    }

    /// Streams the trajectory (FRC_JointMotionJRep per waypoint, its duration as the speed in
    /// milliseconds, [`Self::blend`] between waypoints, FINE at the last; at most 8 in flight),
    /// waits until the last completes and reads the joints back.
    ///
    /// With a [`Self::process_dout`], the trajectory runs in phases of equal process flags: the
    /// arm stops (FINE) at the last waypoint of a phase, the output is switched
    /// (FRC_WriteDOUT) to the next phase's flag, and the next phase streams; the output is off
    /// at the end. On a refusal or failure the stream is aborted (the arm stops), the process
    /// output switched off and the controller re-initialized where the connection allows.
    pub fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        let blend = self.blend;
        let process_dout = self.process_dout;
        let client = self.client("execute")?;
        let min_motion_ms = client.config().min_motion_ms;
        let phases = process_phases(trajectory, process_dout.is_some());
        let mut process_on = false;
        let completed_before = client.completed();
        let streamed = (|| -> Result<(), RmiError> {
            for phase in &phases {
                if let Some(dout) = process_dout
                    && phase.process != process_on
                {
                    client.write_dout(dout, phase.process)?;
                    process_on = phase.process;
                }
                let waypoints = &trajectory.waypoints[phase.range.clone()];
                let mut durations = WholeMilliseconds::new(min_motion_ms);
                for (i, waypoint) in waypoints.iter().enumerate() {
                    let (term_type, term_value) = match (i + 1 == waypoints.len(), blend) {
                        (true, _) | (false, Term::Fine) => (TermType::Fine, 0),
                        (false, Term::Cnt(value)) => (TermType::Cnt, value.min(100)),
                    };
                    let joint_angle = JointAngle::from_joints(&waypoint.joints_rad);
                    let speed_ms = durations.next(waypoint.duration_s);
                    client.send_instruction(|sequence_id| Instruction::JointMotionJRep {
                        sequence_id,
                        joint_angle,
                        speed_type: SpeedType::MSec,
                        speed: speed_ms,
                        term_type,
                        term_value,
                    })?;
                }
                client.wait_all()?;
            }
            if let Some(dout) = process_dout
                && process_on
            {
                client.write_dout(dout, false)?;
                process_on = false;
            }
            Ok(())
        })();
        let total = trajectory.waypoints.len();
        if let Err(error) = streamed {
            let alarm = matches!(error, RmiError::SystemFault { .. });
            let mut cell = cell_error("execute", error);
            if alarm {
                // The controller stopped the arm and holds RMI: the process goes off, and the
                // HOLD stays for the operator (the next activate resets it).
                if let Some(dout) = process_dout
                    && process_on
                {
                    let _ = client.write_dout(dout, false);
                }
            } else if !matches!(cell, CellError::Lost { .. }) {
                // Leave the controller stopped, the process off, and ready for the next
                // trajectory. The abort's reply comes after the completions of moves that
                // finished before it, so the count below is the controller's.
                let _ = client.abort();
                if let Some(dout) = process_dout
                    && process_on
                {
                    let _ = client.write_dout(dout, false);
                }
            }
            let done = client.completed() - completed_before;
            if !alarm && !matches!(cell, CellError::Lost { .. }) {
                let _ = client.initialize();
            }
            let at = format!(
                " (after {done} of {total} waypoints: waypoint {} was not reached)",
                done + 1
            );
            match &mut cell {
                CellError::Retry { detail, .. }
                | CellError::Stopped { detail, .. }
                | CellError::Lost { detail, .. }
                | CellError::InvalidRequest { detail, .. } => detail.push_str(&at),
            }
            self.waypoints_done = done;
            return Err(cell);
        }
        let final_joints_rad = client.read_joints().map_err(|e| cell_error("execute", e));
        self.waypoints_done = total;
        let final_joints_rad = final_joints_rad?;
        Ok(ExecutionReport {
            waypoints_done: total,
            final_joints_rad,
        })
    }
}

/// Waypoint durations as the controller takes them: whole milliseconds (the manual's Speed is
/// a short integer), never below the controller's shortest motion. The rounding is carried
/// over to the next waypoint, so that a phase's total time stays within a millisecond of
/// the trajectory's.
#[derive(Debug, Clone, Copy)]
struct WholeMilliseconds {
    min_ms: f64,
    carry_ms: f64,
}

impl WholeMilliseconds {
    fn new(min_ms: u32) -> Self {
        Self {
            min_ms: f64::from(min_ms.max(1)),
            carry_ms: 0.0,
        }
    }

    fn next(&mut self, duration_s: f64) -> f64 {
        let wanted_ms = duration_s * 1000.0 + self.carry_ms;
        let rounded_ms = wanted_ms.round();
        let sent_ms = rounded_ms.max(self.min_ms);
        // A waypoint slowed to the minimum takes longer; only the rounding is carried.
        self.carry_ms = if sent_ms > rounded_ms {
            0.0
        } else {
            wanted_ms - sent_ms
        };
        sent_ms
    }
}

/// A run of consecutive waypoints with one process flag.
#[derive(Debug, Clone, PartialEq)]
struct ProcessPhase {
    range: std::ops::Range<usize>,
    process: bool,
}

/// The trajectory cut where the process flag changes (one phase, flag off, when `split` is
/// false or the trajectory is empty).
fn process_phases(trajectory: &JointTrajectory, split: bool) -> Vec<ProcessPhase> {
    let count = trajectory.waypoints.len();
    if !split || count == 0 {
        return vec![ProcessPhase {
            range: 0..count,
            process: false,
        }];
    }
    let mut phases: Vec<ProcessPhase> = Vec::new();
    for (index, waypoint) in trajectory.waypoints.iter().enumerate() {
        match phases.last_mut() {
            Some(phase) if phase.process == waypoint.process => phase.range.end = index + 1,
            _ => phases.push(ProcessPhase {
                range: index..index + 1,
                process: waypoint.process,
            }),
        }
    }
    phases
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::JointWaypoint;

    #[test]
    fn rmi_errors_map_onto_what_the_caller_may_do() {
        let timeout = RmiError::Timeout {
            waiting_for: "FRC_ReadJointAngles".into(),
            timeout_ms: 3000,
        };
        assert!(cell_error("read_joints", timeout).is_retryable());
        let closed = RmiError::Closed {
            during: "waiting for FRC_ReadJointAngles".into(),
        };
        assert_eq!(
            cell_error("read_joints", closed).to_string(),
            "read_joints failed, the cell is lost: the controller closed the connection while waiting for FRC_ReadJointAngles"
        );
        let refused = RmiError::InstructionFailed {
            instruction: "FRC_JointMotionJRep".into(),
            sequence_id: 3,
            error_id: 2556,
            text: "J2 out of range".into(),
        };
        assert!(matches!(
            cell_error("execute", refused),
            CellError::Stopped { .. }
        ));
    }

    #[test]
    fn phases_cut_where_the_process_flag_changes() {
        let flags = [false, false, true, true, true, false, true, false];
        let trajectory = JointTrajectory {
            waypoints: flags
                .iter()
                .map(|&process| JointWaypoint {
                    joints_rad: [0.0; 6],
                    duration_s: 1.0,
                    process,
                })
                .collect(),
        };
        let phases = process_phases(&trajectory, true);
        let expected = [
            (0..2, false),
            (2..5, true),
            (5..6, false),
            (6..7, true),
            (7..8, false),
        ];
        assert_eq!(phases.len(), expected.len());
        for (phase, (range, process)) in phases.iter().zip(expected) {
            assert_eq!((phase.range.clone(), phase.process), (range, process));
        }
        let one = process_phases(&trajectory, false);
        assert_eq!(
            one,
            vec![ProcessPhase {
                range: 0..8,
                process: false
            }]
        );
    }

    #[test]
    fn a_waypoint_out_of_the_limits_is_named() {
        let limits = JointLimits::arcmate_100ib();
        let ok = JointWaypoint {
            joints_rad: [0.0; 6],
            duration_s: 1.0,
            process: false,
        };
        let mut bad = ok;
        bad.joints_rad[1] = 170f64.to_radians();
        let trajectory = JointTrajectory {
            waypoints: vec![ok, bad],
        };
        assert_eq!(
            check_joint_limits(&trajectory, &limits)
                .unwrap_err()
                .to_string(),
            "invalid request to execute: waypoint 1: joint J2 = 170.000 deg is outside its limits -90.0..160.0 deg; nothing was sent"
        );
        assert!(
            check_joint_limits(
                &JointTrajectory {
                    waypoints: vec![ok]
                },
                &limits
            )
            .is_ok()
        );
    }
}
