//! Faults the twin cell raises in the middle of a run (`geoloop serve --fault KIND`), each one
//! shot, so that a client's failure path (torch off, arm at rest, a partial report) can be
//! tested against the whole cell in another process:
//!
//! | `--fault` | what the cell does |
//! |---|---|
//! | `drop-in-trace[:N]` | at the N-th motion instruction (default [`DEFAULT_TRACE_MOTION`]) that comes in while the process output (the torch) is on, the server drops the RMI connection without answering it: the arm stops and comes to rest, the outputs keep their values, as when a cable is pulled |
//! | `alarm-in-trace[:N]` | a motion alarm ([`ALARM_TEXT`]) as a real controller raises it: the motion stops, the queue is dropped unanswered, an unsolicited `FRC_SystemFault` names the instruction that ran, and RMI is held until FRC_Reset (that instruction and any later one are refused with RMIT-024); FRC_ReadError names the alarm; the session stays open |
//! | `camera-down-after:N` | after N frames served in all (every camera), the cameras' port closes: a connection is refused at once, as from an IP camera whose web server died (one that lost power makes its client wait out its timeout instead) |
//! | `wrong-size-after:N` | after N frames, every frame comes at half the width and half the height, as from a camera that fell back to a lower resolution |
//!
//! The trace faults count motion instructions (every instruction but FRC_WaitTime) as they
//! arrive, across sessions, while the process output reads on; the camera faults count
//! frames answered with a picture (GET, status 200).

use std::fmt;
use std::str::FromStr;

use crate::rmi::{Instruction, Request, parse_request};

/// The motion instruction with the torch on that a trace fault hits when `:N` is not given.
pub const DEFAULT_TRACE_MOTION: usize = 20;

/// MOTN-017 in the controller's alarm encoding (facility 15, MOTN, times 1000, plus the alarm
/// number 17).
pub const ALARM_ERROR_ID: u32 = 15017;

/// `alarm-in-trace`'s alarm, as the teach pendant (and FRC_ReadError) shows it.
pub const ALARM_TEXT: &str = "MOTN-017 Limit error (G:1^2, A:5^3 Hex)";

/// The forms `--fault` accepts, for help and error messages.
pub const FAULT_FORMS: &str =
    "drop-in-trace[:N], alarm-in-trace[:N], camera-down-after:N or wrong-size-after:N";

/// One fault the cell raises once, in the middle of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellFault {
    /// Drop the RMI connection at the `motion`-th motion instruction with the torch on.
    DropInTrace { motion: usize },
    /// Raise a motion alarm (FRC_SystemFault, HOLD) at the `motion`-th motion instruction with
    /// the torch on.
    AlarmInTrace { motion: usize },
    /// Stop answering camera requests once `frames` frames were served.
    CameraDownAfter { frames: usize },
    /// Serve frames of another size once `frames` frames were served.
    WrongSizeAfter { frames: usize },
}

impl CellFault {
    /// The fault's name without its count (`drop-in-trace`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            CellFault::DropInTrace { .. } => "drop-in-trace",
            CellFault::AlarmInTrace { .. } => "alarm-in-trace",
            CellFault::CameraDownAfter { .. } => "camera-down-after",
            CellFault::WrongSizeAfter { .. } => "wrong-size-after",
        }
    }

    fn count(&self) -> usize {
        match *self {
            CellFault::DropInTrace { motion } | CellFault::AlarmInTrace { motion } => motion,
            CellFault::CameraDownAfter { frames } | CellFault::WrongSizeAfter { frames } => frames,
        }
    }
}

impl fmt::Display for CellFault {
    /// The `--fault` spelling, with its count.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.kind(), self.count())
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
        let (kind, count) = match given.split_once(':') {
            Some((kind, count)) => (kind, Some(count)),
            None => (given, None),
        };
        let count = match count {
            None => None,
            Some(text) => match text.parse::<usize>() {
                Ok(n) if n >= 1 => Some(n),
                _ => {
                    return Err(error(format!(
                        "the count \"{text}\" of \"{given}\" is not a whole number >= 1"
                    )));
                }
            },
        };
        let needs_count = |kind: &str| {
            count.ok_or_else(|| error(format!("{kind} needs a frame count, e.g. {kind}:30")))
        };
        match kind {
            "drop-in-trace" => Ok(CellFault::DropInTrace {
                motion: count.unwrap_or(DEFAULT_TRACE_MOTION),
            }),
            "alarm-in-trace" => Ok(CellFault::AlarmInTrace {
                motion: count.unwrap_or(DEFAULT_TRACE_MOTION),
            }),
            "camera-down-after" => Ok(CellFault::CameraDownAfter {
                frames: needs_count(kind)?,
            }),
            "wrong-size-after" => Ok(CellFault::WrongSizeAfter {
                frames: needs_count(kind)?,
            }),
            other => Err(error(format!("unknown fault \"{other}\""))),
        }
    }
}

/// Refuses a kind of fault given twice (each is one shot, with one count), and two trace
/// faults on the same instruction: the message names both.
pub fn check_faults(faults: &[CellFault]) -> Result<(), String> {
    let in_trace = |f: &CellFault| f.kind().ends_with("-in-trace");
    for (i, fault) in faults.iter().enumerate() {
        if let Some(other) = faults[..i].iter().find(|f| f.kind() == fault.kind()) {
            return Err(format!(
                "--fault {other} and --fault {fault}: each kind of fault may be given once"
            ));
        }
        if let Some(other) = faults[..i]
            .iter()
            .find(|f| in_trace(f) && in_trace(fault) && f.count() == fault.count())
        {
            return Err(format!(
                "--fault {other} and --fault {fault} hit the same instruction: give them different counts"
            ));
        }
    }
    Ok(())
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
            self.fault.count()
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
                .filter(|f| {
                    matches!(
                        f,
                        CellFault::DropInTrace { .. } | CellFault::AlarmInTrace { .. }
                    )
                })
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
        let at = self.armed.iter().position(|f| f.count() == count)?;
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
    served: usize,
}

impl FrameFaults {
    pub(super) fn new(faults: &[CellFault]) -> Self {
        let mut frames = Self::default();
        for fault in faults {
            match *fault {
                CellFault::CameraDownAfter { frames: n } => frames.down_after = Some(n),
                CellFault::WrongSizeAfter { frames: n } => frames.wrong_size_after = Some(n),
                CellFault::DropInTrace { .. } | CellFault::AlarmInTrace { .. } => {}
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

    /// Counts one frame served (`size_px`: its size); the fault that takes effect from the
    /// next frame on, if one does.
    pub(super) fn served(&mut self, size_px: (u32, u32)) -> Option<FaultHit> {
        self.served += 1;
        let served = self.served;
        if self.down_after == Some(served) {
            return Some(FaultHit {
                fault: CellFault::CameraDownAfter { frames: served },
                detail: format!("{served} frames served: the cameras' port closes"),
            });
        }
        if self.wrong_size_after == Some(served) {
            let (width, height) = size_px;
            let (half_w, half_h) = half_size(size_px);
            return Some(FaultHit {
                fault: CellFault::WrongSizeAfter { frames: served },
                detail: format!(
                    "{served} frames served: frames come at {half_w}x{half_h} px from now on, not {width}x{height}"
                ),
            });
        }
        None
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
            "camera-down-after needs a frame count, e.g. camera-down-after:30; accepted: drop-in-trace[:N], alarm-in-trace[:N], camera-down-after:N or wrong-size-after:N"
        );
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
        let apart = [
            CellFault::DropInTrace { motion: 5 },
            CellFault::AlarmInTrace { motion: 6 },
            CellFault::CameraDownAfter { frames: 5 },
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
        let mut frames = FrameFaults::new(&[CellFault::WrongSizeAfter { frames: 2 }]);
        assert!(!frames.wrong_size());
        assert_eq!(frames.served((640, 480)), None);
        let hit = frames.served((640, 480)).unwrap();
        assert_eq!(
            hit.detail,
            "2 frames served: frames come at 320x240 px from now on, not 640x480"
        );
        assert!(frames.wrong_size() && !frames.down());
        let mut down = FrameFaults::new(&[CellFault::CameraDownAfter { frames: 1 }]);
        assert!(down.served((8, 8)).is_some() && down.down());
    }
}
