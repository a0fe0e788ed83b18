//! Faults the twin cell raises in the middle of a run (`geoloop serve --fault KIND`), so that a
//! client's failure path (torch off, arm at rest, a partial report) can be tested against the
//! whole cell in another process:
//!
//! | `--fault` | what the cell does |
//! |---|---|
//! | `drop-in-trace[:N]` | at the N-th motion instruction (default [`DEFAULT_TRACE_MOTION`]) that comes in while the process output (the torch) is on, the server drops the RMI connection without answering it: the arm stops and comes to rest, the outputs keep their values, as when a cable is pulled |
//! | `alarm-in-trace[:N]` | a motion alarm ([`ALARM_TEXT`]) as a real controller raises it: the motion stops, the queue is dropped unanswered, an unsolicited `FRC_SystemFault` names the instruction that ran, and RMI is held until FRC_Reset (that instruction and any later one are refused with RMIT-024); FRC_ReadError names the alarm; the session stays open |
//! | `estop-in-trace[:N]` | the operator presses the emergency stop there: the servos go off and the arm brakes to rest where it is; the controller reports [`crate::sim::controller::EMERGENCY_STOP_ALARM`] as the manual has it: an unsolicited `FRC_SystemFault`, FRC_GetStatus with `ServoReady` 0, FRC_ReadError's text; the instruction that came in and any later one are refused with RMIT-007 (servos off), FRC_Reset with RMIT-007 too. The operator releases the E-stop when the session it was pressed in ends (the failed run has disconnected): RMI stays held (ServoReady 0) until the next client's FRC_Reset |
//! | `override-in-trace:N:PCT` | the operator turns the speed override to PCT percent (1..100) on the pendant there, as FRC_SetOverRide would: the motion from that moment on runs at PCT percent of its speed (each streamed point takes 100 / PCT times its time), along the same path; FRC_GetStatus reports the new override |
//! | `slow-abort[:S]` | every FRC_Abort's reply comes S seconds of simulated time after the packet (default [`DEFAULT_SLOW_ABORT_S`], where the scene's `[controller] abort_reply_s` says 5.5 s unless set; a real controller's was measured beyond 5 s); the arm stops at once, and packets sent meanwhile are refused with RMIT-027 |
//! | `silent-second-connect` | an FRC_Connect that comes while a session is open is accepted and never answered, as a real R-30iB may do (whatever the scene's `[controller] second_connect` says): the second client waits out its timeout, the session is unaffected |
//! | `camera-down-after:N` | after N frames served in all (every camera), the cameras' port closes: a connection is refused at once, as from an IP camera whose web server died (one that lost power makes its client wait out its timeout instead) |
//! | `wrong-size-after:N` | after N frames, every frame comes at half the width and half the height, as from a camera that fell back to a lower resolution |
//! | `camera-bump:C[:N]` | camera C is knocked on its mount once N frames were served in all: from the next frame on it stands shifted by [`BUMP_SHIFT_MM`] (2 mm) and turned by [`BUMP_TURN_DEG`] degrees about its centre, as the scene's `[camera.bump]` places it. N defaults to the frames of the view calibration: the job's `[capture] laser_frames` twice per camera for the laser spots (on and off) and one per camera at each of the job's `[calibration] poses`, so that the bump comes right after the calibration's last frame (a spot capture taken again at a shorter exposure shifts it: give N) |
//!
//! The trace faults (`*-in-trace`) count motion instructions (every instruction but
//! FRC_WaitTime) as they arrive, across sessions, while the process output reads on, and hit
//! once; the camera faults count frames answered with a picture (GET, status 200) and take
//! effect once; `slow-abort` and `silent-second-connect` hold for every abort and every second
//! connect.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;

use crate::rmi::{Instruction, Request, parse_request};
use crate::scene::CameraBump;

/// The motion instruction with the torch on that a trace fault hits when `:N` is not given.
pub const DEFAULT_TRACE_MOTION: usize = 20;

/// MOTN-017 in the controller's alarm encoding (facility 15, MOTN, times 1000, plus the alarm
/// number 17).
pub const ALARM_ERROR_ID: u32 = 15017;

/// `alarm-in-trace`'s alarm, as the teach pendant (and FRC_ReadError) shows it.
pub const ALARM_TEXT: &str = "MOTN-017 Limit error (G:1^2, A:5^3 Hex)";

/// `slow-abort`'s delay of FRC_Abort's reply when `:S` is not given, simulated seconds (RMI
/// facts row 4: a real abort's reply was measured beyond 5 s).
pub const DEFAULT_SLOW_ABORT_S: f64 = 6.5;

/// The longest `slow-abort` delay accepted, seconds.
pub const MAX_SLOW_ABORT_S: f64 = 60.0;

/// `camera-bump`'s shift of the camera's centre, mm ...
pub const BUMP_SHIFT_MM: f64 = 2.0;

/// ... along this direction (world frame, not normalized).
pub const BUMP_SHIFT_DIRECTION: [f64; 3] = [1.2, -1.0, 1.2];

/// `camera-bump`'s turn about the camera's centre, degrees ...
pub const BUMP_TURN_DEG: f64 = 0.2;

/// ... about this axis (world frame, not normalized).
pub const BUMP_TURN_AXIS: [f64; 3] = [0.1, 0.15, -0.08];

/// `camera-bump`'s knock from the controller's time `after_s` on: [`BUMP_SHIFT_MM`] along
/// [`BUMP_SHIFT_DIRECTION`], [`BUMP_TURN_DEG`] about [`BUMP_TURN_AXIS`].
pub fn camera_bump_at(after_s: f64) -> CameraBump {
    CameraBump {
        after_s,
        shift_mm: Vector3::from(BUMP_SHIFT_DIRECTION).normalize() * BUMP_SHIFT_MM,
        rotation_rad: Vector3::from(BUMP_TURN_AXIS).normalize() * BUMP_TURN_DEG.to_radians(),
    }
}

/// The forms `--fault` accepts, for help and error messages.
pub const FAULT_FORMS: &str = "drop-in-trace[:N], alarm-in-trace[:N], estop-in-trace[:N], override-in-trace:N:PCT, slow-abort[:S], silent-second-connect, camera-down-after:N, wrong-size-after:N or camera-bump:CAMERA[:N]";

/// One fault the cell raises in the middle of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellFault {
    /// Drop the RMI connection at the `motion`-th motion instruction with the torch on.
    DropInTrace { motion: usize },
    /// Raise a motion alarm (FRC_SystemFault, HOLD) at the `motion`-th motion instruction with
    /// the torch on.
    AlarmInTrace { motion: usize },
    /// The operator presses the emergency stop at the `motion`-th motion instruction with the
    /// torch on (released when that session ends).
    EstopInTrace { motion: usize },
    /// The operator sets the speed override to `percent` at the `motion`-th motion instruction
    /// with the torch on.
    OverrideInTrace { motion: usize, percent: u32 },
    /// Every FRC_Abort is answered `reply_ms` of simulated time after it came.
    SlowAbort { reply_ms: u64 },
    /// A second FRC_Connect while a session is open is never answered.
    SilentSecondConnect,
    /// Stop answering camera requests once `frames` frames were served.
    CameraDownAfter { frames: usize },
    /// Serve frames of another size once `frames` frames were served.
    WrongSizeAfter { frames: usize },
    /// Knock camera `camera` on its mount once `frames` frames were served (`None`: the view
    /// calibration's frames, [`calibration_frames`]).
    CameraBump {
        camera: usize,
        frames: Option<usize>,
    },
}

impl CellFault {
    /// The fault's name without its counts (`drop-in-trace`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            CellFault::DropInTrace { .. } => "drop-in-trace",
            CellFault::AlarmInTrace { .. } => "alarm-in-trace",
            CellFault::EstopInTrace { .. } => "estop-in-trace",
            CellFault::OverrideInTrace { .. } => "override-in-trace",
            CellFault::SlowAbort { .. } => "slow-abort",
            CellFault::SilentSecondConnect => "silent-second-connect",
            CellFault::CameraDownAfter { .. } => "camera-down-after",
            CellFault::WrongSizeAfter { .. } => "wrong-size-after",
            CellFault::CameraBump { .. } => "camera-bump",
        }
    }

    /// The motion instruction with the torch on that a trace fault hits; `None` for the
    /// others.
    pub fn trace_motion(&self) -> Option<usize> {
        match *self {
            CellFault::DropInTrace { motion }
            | CellFault::AlarmInTrace { motion }
            | CellFault::EstopInTrace { motion }
            | CellFault::OverrideInTrace { motion, .. } => Some(motion),
            CellFault::SlowAbort { .. }
            | CellFault::SilentSecondConnect
            | CellFault::CameraDownAfter { .. }
            | CellFault::WrongSizeAfter { .. }
            | CellFault::CameraBump { .. } => None,
        }
    }

    /// `slow-abort`'s delay, seconds.
    pub fn slow_abort_s(&self) -> Option<f64> {
        match *self {
            CellFault::SlowAbort { reply_ms } => Some(reply_ms as f64 / 1000.0),
            _ => None,
        }
    }
}

impl fmt::Display for CellFault {
    /// The `--fault` spelling, with its counts.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = self.kind();
        match *self {
            CellFault::DropInTrace { motion }
            | CellFault::AlarmInTrace { motion }
            | CellFault::EstopInTrace { motion } => write!(f, "{kind}:{motion}"),
            CellFault::OverrideInTrace { motion, percent } => {
                write!(f, "{kind}:{motion}:{percent}")
            }
            CellFault::SlowAbort { reply_ms } => write!(f, "{kind}:{}", reply_ms as f64 / 1000.0),
            CellFault::SilentSecondConnect => write!(f, "{kind}"),
            CellFault::CameraDownAfter { frames } | CellFault::WrongSizeAfter { frames } => {
                write!(f, "{kind}:{frames}")
            }
            CellFault::CameraBump {
                camera,
                frames: None,
            } => write!(f, "{kind}:{camera}"),
            CellFault::CameraBump {
                camera,
                frames: Some(frames),
            } => write!(f, "{kind}:{camera}:{frames}"),
        }
    }
}

/// A `--fault` value that is not one of [`FAULT_FORMS`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{detail}; accepted: {FAULT_FORMS}")]
pub struct FaultParseError {
    /// The value given.
    pub given: String,
    detail: String,
}

impl FromStr for CellFault {
    type Err = FaultParseError;

    fn from_str(given: &str) -> Result<Self, Self::Err> {
        let error = |detail: String| FaultParseError {
            given: given.to_string(),
            detail,
        };
        let mut parts = given.split(':');
        let kind = parts.next().unwrap_or_default();
        let values: Vec<&str> = parts.collect();
        let whole = |text: &str, least: usize, what: &str| match text.parse::<usize>() {
            Ok(n) if n >= least => Ok(n),
            _ => Err(error(format!(
                "the {what} \"{text}\" of \"{given}\" is not a whole number >= {least}"
            ))),
        };
        // How many values after the kind it takes, at least and at most.
        let arity = |least: usize, most: usize, form: &str| {
            if (least..=most).contains(&values.len()) {
                Ok(())
            } else {
                Err(error(format!(
                    "\"{given}\" has {} value(s) after \"{kind}\": the form is {form}",
                    values.len()
                )))
            }
        };
        let count = |form: &str| -> Result<Option<usize>, FaultParseError> {
            arity(0, 1, form)?;
            values
                .first()
                .map(|text| whole(text, 1, "count"))
                .transpose()
        };
        let needs_count = |form: &str| -> Result<usize, FaultParseError> {
            count(form)?.ok_or_else(|| error(format!("{kind} needs a frame count, e.g. {kind}:30")))
        };
        let motion = |form: &str| Ok(count(form)?.unwrap_or(DEFAULT_TRACE_MOTION));
        match kind {
            "drop-in-trace" => Ok(CellFault::DropInTrace {
                motion: motion("drop-in-trace[:N]")?,
            }),
            "alarm-in-trace" => Ok(CellFault::AlarmInTrace {
                motion: motion("alarm-in-trace[:N]")?,
            }),
            "estop-in-trace" => Ok(CellFault::EstopInTrace {
                motion: motion("estop-in-trace[:N]")?,
            }),
            "override-in-trace" => {
                let form = "override-in-trace:N:PCT, e.g. override-in-trace:20:50";
                arity(2, 2, form)?;
                let motion = whole(values[0], 1, "count")?;
                let percent = match values[1].parse::<u32>() {
                    Ok(p) if (1..=100).contains(&p) => p,
                    _ => {
                        return Err(error(format!(
                            "the override \"{}\" of \"{given}\" is not a whole percent from 1 to 100",
                            values[1]
                        )));
                    }
                };
                Ok(CellFault::OverrideInTrace { motion, percent })
            }
            "slow-abort" => {
                arity(0, 1, "slow-abort[:S], S in seconds, e.g. slow-abort:6.5")?;
                let reply_s = match values.first() {
                    None => DEFAULT_SLOW_ABORT_S,
                    Some(text) => match text.parse::<f64>() {
                        Ok(s) if s.is_finite() && s > 0.0 && s <= MAX_SLOW_ABORT_S => s,
                        _ => {
                            return Err(error(format!(
                                "the delay \"{text}\" of \"{given}\" is not a number of seconds > 0 and <= {MAX_SLOW_ABORT_S}"
                            )));
                        }
                    },
                };
                Ok(CellFault::SlowAbort {
                    reply_ms: (reply_s * 1000.0).round() as u64,
                })
            }
            "silent-second-connect" => {
                arity(0, 0, "silent-second-connect")?;
                Ok(CellFault::SilentSecondConnect)
            }
            "camera-down-after" => Ok(CellFault::CameraDownAfter {
                frames: needs_count("camera-down-after:N")?,
            }),
            "wrong-size-after" => Ok(CellFault::WrongSizeAfter {
                frames: needs_count("wrong-size-after:N")?,
            }),
            "camera-bump" => {
                arity(1, 2, "camera-bump:CAMERA[:N], e.g. camera-bump:1")?;
                Ok(CellFault::CameraBump {
                    camera: whole(values[0], 0, "camera")?,
                    frames: values
                        .get(1)
                        .map(|text| whole(text, 1, "frame count"))
                        .transpose()?,
                })
            }
            other => Err(error(format!("unknown fault \"{other}\""))),
        }
    }
}

/// Refuses a kind of fault given twice (each is one shot, with one count), and two trace
/// faults on the same instruction: the message names both.
pub fn check_faults(faults: &[CellFault]) -> Result<(), String> {
    for (i, fault) in faults.iter().enumerate() {
        if let Some(other) = faults[..i].iter().find(|f| f.kind() == fault.kind()) {
            return Err(format!(
                "--fault {other} and --fault {fault}: each kind of fault may be given once"
            ));
        }
        if let Some(other) = faults[..i]
            .iter()
            .find(|f| f.trace_motion().is_some() && f.trace_motion() == fault.trace_motion())
        {
            return Err(format!(
                "--fault {other} and --fault {fault} hit the same instruction: give them different counts"
            ));
        }
    }
    Ok(())
}

/// The frames of a view calibration on a cell of `cameras` cameras with `poses` calibration
/// poses, `laser_frames` averaged per camera: the laser spots with the laser on and off, then
/// one frame per pose, every camera.
pub fn calibration_frames(cameras: usize, poses: usize, laser_frames: usize) -> usize {
    cameras * (2 * laser_frames + poses)
}

/// A fault that took effect, and what the cell did (the server's log says it).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultHit {
    pub fault: CellFault,
    pub detail: String,
}

/// A trace fault that hit a session line.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TraceHit {
    pub fault: CellFault,
    /// The instruction hit (wire name) and its SequenceID.
    pub packet: &'static str,
    pub sequence_id: u32,
}

impl TraceHit {
    /// Where it hit, for the server's log; `in_flight`: the instructions the controller held
    /// when the line came in (admitted, not yet completed).
    pub(super) fn at(&self, in_flight: usize) -> String {
        format!(
            "at {} SequenceID {} (motion instruction {} with the torch on, {in_flight} instructions in flight)",
            self.packet,
            self.sequence_id,
            self.fault.trace_motion().unwrap_or_default()
        )
    }
}

/// The torch-triggered faults: counts motion instructions that come in with the torch on.
#[derive(Debug, Default)]
pub(super) struct TraceFaults {
    armed: Vec<CellFault>,
    motions_with_torch_on: usize,
}

impl TraceFaults {
    pub(super) fn new(faults: &[CellFault]) -> Self {
        Self {
            armed: faults
                .iter()
                .copied()
                .filter(|f| f.trace_motion().is_some())
                .collect(),
            motions_with_torch_on: 0,
        }
    }

    /// Counts `line` if it is a motion instruction and the torch is on; the fault it fires,
    /// if one does (disarmed from then on).
    pub(super) fn on_line(&mut self, line: &str, torch_on: bool) -> Option<TraceHit> {
        if self.armed.is_empty() || !torch_on {
            return None;
        }
        let Ok(Request::Instruction(instruction)) = parse_request(line) else {
            return None;
        };
        if matches!(instruction, Instruction::WaitTime { .. }) {
            return None;
        }
        self.motions_with_torch_on += 1;
        let count = self.motions_with_torch_on;
        let at = self
            .armed
            .iter()
            .position(|f| f.trace_motion() == Some(count))?;
        Some(TraceHit {
            fault: self.armed.remove(at),
            packet: instruction.name(),
            sequence_id: instruction.sequence_id(),
        })
    }
}

/// The frame-counting faults.
#[derive(Debug, Default)]
pub(super) struct FrameFaults {
    down_after: Option<usize>,
    wrong_size_after: Option<usize>,
    /// The camera knocked and after how many frames.
    bump_after: Option<(usize, usize)>,
    served: usize,
}

impl FrameFaults {
    /// The frame faults among `faults`; `calibration_frames`: the frames of the view
    /// calibration, after which `camera-bump` without a count knocks its camera.
    pub(super) fn new(faults: &[CellFault], calibration_frames: usize) -> Self {
        let mut frames = Self::default();
        for fault in faults {
            match *fault {
                CellFault::CameraDownAfter { frames: n } => frames.down_after = Some(n),
                CellFault::WrongSizeAfter { frames: n } => frames.wrong_size_after = Some(n),
                CellFault::CameraBump { camera, frames: n } => {
                    frames.bump_after = Some((camera, n.unwrap_or(calibration_frames)));
                }
                CellFault::DropInTrace { .. }
                | CellFault::AlarmInTrace { .. }
                | CellFault::EstopInTrace { .. }
                | CellFault::OverrideInTrace { .. }
                | CellFault::SlowAbort { .. }
                | CellFault::SilentSecondConnect => {}
            }
        }
        frames
    }

    /// Whether the next frame comes at the wrong size.
    pub(super) fn wrong_size(&self) -> bool {
        self.wrong_size_after.is_some_and(|n| self.served >= n)
    }

    /// Whether the cameras are down.
    pub(super) fn down(&self) -> bool {
        self.down_after.is_some_and(|n| self.served >= n)
    }

    /// Counts one frame served (`size_px`: its size); the faults that take effect from the
    /// next frame on (a `camera-bump` hit names the camera to knock).
    pub(super) fn served(&mut self, size_px: (u32, u32)) -> Vec<FaultHit> {
        self.served += 1;
        let served = self.served;
        let mut hits = Vec::new();
        if self.down_after == Some(served) {
            hits.push(FaultHit {
                fault: CellFault::CameraDownAfter { frames: served },
                detail: format!("{served} frames served: the cameras' port closes"),
            });
        }
        if self.wrong_size_after == Some(served) {
            let (width, height) = size_px;
            let (half_w, half_h) = half_size(size_px);
            hits.push(FaultHit {
                fault: CellFault::WrongSizeAfter { frames: served },
                detail: format!(
                    "{served} frames served: frames come at {half_w}x{half_h} px from now on, not {width}x{height}"
                ),
            });
        }
        if let Some((camera, after)) = self.bump_after
            && after == served
        {
            hits.push(FaultHit {
                fault: CellFault::CameraBump {
                    camera,
                    frames: Some(served),
                },
                detail: format!(
                    "{served} frames served: camera {camera} is knocked on its mount ({BUMP_SHIFT_MM} mm, {BUMP_TURN_DEG} degree) and stands moved from the next frame on"
                ),
            });
        }
        hits
    }
}

/// The size `wrong-size-after` serves instead of `size_px`: half of each side.
pub(super) fn half_size(size_px: (u32, u32)) -> (u32, u32) {
    ((size_px.0 / 2).max(1), (size_px.1 / 2).max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_with_their_counts_and_defaults() {
        let parsed = |s: &str| s.parse::<CellFault>();
        assert_eq!(
            parsed("drop-in-trace"),
            Ok(CellFault::DropInTrace { motion: 20 })
        );
        assert_eq!(
            parsed("alarm-in-trace:7"),
            Ok(CellFault::AlarmInTrace { motion: 7 })
        );
        assert_eq!(
            parsed("camera-down-after:30"),
            Ok(CellFault::CameraDownAfter { frames: 30 })
        );
        assert_eq!(
            parsed("wrong-size-after:4").map(|f| f.to_string()),
            Ok("wrong-size-after:4".to_string())
        );
        let error = parsed("camera-down-after").unwrap_err().to_string();
        assert_eq!(
            error,
            format!(
                "camera-down-after needs a frame count, e.g. camera-down-after:30; accepted: {FAULT_FORMS}"
            )
        );
        assert!(FAULT_FORMS.contains("override-in-trace:N:PCT"));
        assert!(
            parsed("drop-in-trace:0")
                .unwrap_err()
                .to_string()
                .starts_with("the count \"0\" of \"drop-in-trace:0\" is not a whole number >= 1")
        );
        assert!(
            parsed("unplug")
                .unwrap_err()
                .to_string()
                .contains("unknown fault \"unplug\"")
        );
        // The new kinds, with their defaults, and their spelling back.
        for (text, fault, shown) in [
            (
                "estop-in-trace",
                CellFault::EstopInTrace { motion: 20 },
                "estop-in-trace:20",
            ),
            (
                "override-in-trace:12:50",
                CellFault::OverrideInTrace {
                    motion: 12,
                    percent: 50,
                },
                "override-in-trace:12:50",
            ),
            (
                "slow-abort",
                CellFault::SlowAbort { reply_ms: 6500 },
                "slow-abort:6.5",
            ),
            (
                "slow-abort:8",
                CellFault::SlowAbort { reply_ms: 8000 },
                "slow-abort:8",
            ),
            (
                "silent-second-connect",
                CellFault::SilentSecondConnect,
                "silent-second-connect",
            ),
            (
                "camera-bump:0",
                CellFault::CameraBump {
                    camera: 0,
                    frames: None,
                },
                "camera-bump:0",
            ),
            (
                "camera-bump:2:40",
                CellFault::CameraBump {
                    camera: 2,
                    frames: Some(40),
                },
                "camera-bump:2:40",
            ),
        ] {
            assert_eq!(parsed(text), Ok(fault), "{text}");
            assert_eq!(fault.to_string(), shown);
        }
        assert_eq!(
            CellFault::SlowAbort { reply_ms: 6500 }.slow_abort_s(),
            Some(DEFAULT_SLOW_ABORT_S)
        );
        for (text, says) in [
            ("override-in-trace:20", "has 1 value(s)"),
            (
                "override-in-trace:20:0",
                "not a whole percent from 1 to 100",
            ),
            (
                "override-in-trace:20:101",
                "not a whole percent from 1 to 100",
            ),
            ("slow-abort:0", "not a number of seconds > 0 and <= 60"),
            ("slow-abort:61", "not a number of seconds > 0 and <= 60"),
            ("slow-abort:nan", "not a number of seconds"),
            ("silent-second-connect:1", "has 1 value(s)"),
            ("camera-bump", "has 0 value(s)"),
            ("camera-bump:x", "the camera \"x\""),
            ("camera-bump:1:0", "the frame count \"0\""),
            ("estop-in-trace:3:4", "has 2 value(s)"),
        ] {
            let error = parsed(text).unwrap_err().to_string();
            assert!(
                error.contains(says) && error.contains(text),
                "{text}: {error}"
            );
        }
        let twice = [
            CellFault::DropInTrace { motion: 3 },
            CellFault::DropInTrace { motion: 5 },
        ];
        assert!(check_faults(&twice).unwrap_err().contains("once"));
        let same = [
            CellFault::DropInTrace { motion: 5 },
            CellFault::AlarmInTrace { motion: 5 },
        ];
        assert!(
            check_faults(&same)
                .unwrap_err()
                .contains("same instruction")
        );
        let estop_and_override = [
            CellFault::EstopInTrace { motion: 9 },
            CellFault::OverrideInTrace {
                motion: 9,
                percent: 50,
            },
        ];
        assert!(
            check_faults(&estop_and_override)
                .unwrap_err()
                .contains("same instruction")
        );
        let apart = [
            CellFault::DropInTrace { motion: 5 },
            CellFault::AlarmInTrace { motion: 6 },
            CellFault::CameraDownAfter { frames: 5 },
            CellFault::SlowAbort { reply_ms: 5 },
            CellFault::CameraBump {
                camera: 5,
                frames: Some(5),
            },
        ];
        assert_eq!(check_faults(&apart), Ok(()));
    }

    fn motion(sequence_id: u32) -> String {
        format!(
            r#"{{"Instruction": "FRC_JointMotionJRep", "SequenceID": {sequence_id}, "JointAngle": {{"J1": 0.0, "J2": 0.0, "J3": 0.0, "J4": 0.0, "J5": 0.0, "J6": 0.0}}, "SpeedType": "mSec", "Speed": 100, "TermType": "CNT", "TermValue": 1}}"#
        )
    }

    #[test]
    fn a_trace_fault_counts_motion_with_the_torch_on_only() {
        let mut faults = TraceFaults::new(&[
            CellFault::AlarmInTrace { motion: 3 },
            CellFault::WrongSizeAfter { frames: 1 },
        ]);
        // Torch off: not counted.
        for id in 1..=5 {
            assert_eq!(faults.on_line(&motion(id), false), None);
        }
        let wait = r#"{"Instruction": "FRC_WaitTime", "SequenceID": 6, "Time": 0.5}"#;
        let command = r#"{"Command": "FRC_ReadJointAngles"}"#;
        assert_eq!(faults.on_line(&motion(6), true), None);
        assert_eq!(faults.on_line(wait, true), None);
        assert_eq!(faults.on_line(command, true), None);
        assert_eq!(faults.on_line(&motion(8), true), None);
        let hit = faults.on_line(&motion(9), true).unwrap();
        assert_eq!(hit.fault, CellFault::AlarmInTrace { motion: 3 });
        assert_eq!((hit.packet, hit.sequence_id), ("FRC_JointMotionJRep", 9));
        // One shot.
        for id in 10..20 {
            assert_eq!(faults.on_line(&motion(id), true), None);
        }
    }

    #[test]
    fn frame_faults_take_effect_after_their_count() {
        let mut frames = FrameFaults::new(&[CellFault::WrongSizeAfter { frames: 2 }], 28);
        assert!(!frames.wrong_size());
        assert_eq!(frames.served((640, 480)), []);
        let hit = frames.served((640, 480)).remove(0);
        assert_eq!(
            hit.detail,
            "2 frames served: frames come at 320x240 px from now on, not 640x480"
        );
        assert!(frames.wrong_size() && !frames.down());
        let mut down = FrameFaults::new(&[CellFault::CameraDownAfter { frames: 1 }], 28);
        assert!(!down.served((8, 8)).is_empty() && down.down());
        // Without a count, the bump comes after the calibration's frames: 2 cameras, 12
        // poses, one laser frame on and one off: 2 x (2 + 12) = 28 (four of each: 40).
        assert_eq!(calibration_frames(2, 12, 1), 28);
        assert_eq!(calibration_frames(2, 12, 4), 40);
        let bump = CellFault::CameraBump {
            camera: 1,
            frames: None,
        };
        let mut knocked = FrameFaults::new(&[bump], calibration_frames(2, 12, 1));
        for _ in 0..27 {
            assert_eq!(knocked.served((8, 8)), []);
        }
        let hit = knocked.served((8, 8)).remove(0);
        assert_eq!(
            hit.fault,
            CellFault::CameraBump {
                camera: 1,
                frames: Some(28)
            }
        );
        assert!(knocked.served((8, 8)).is_empty(), "one shot");
        let knock = camera_bump_at(3.0);
        assert!((knock.shift_mm.norm() - 2.0).abs() < 1e-12);
        assert!((knock.rotation_rad.norm().to_degrees() - 0.2).abs() < 1e-12);
    }
}
