//! A blocking RMI client (the real cell's link, and the test driver of the twin): FRC_Connect
//! on the startup port, reconnect to the session port, FRC_Initialize, instructions streamed
//! with up to [`MAX_IN_FLIGHT`] in flight under consecutive SequenceIDs, commands answered at once.

use std::collections::VecDeque;
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use serde_json::json;

use super::error::RmiError;
use super::framing::{FramingError, write_packet};
use super::packets::{
    Command, Communication, Configuration, Instruction, JointAngle, OnOff, Position, Reply,
    SpeedType, Status, TermType,
};
use super::transport::{RmiTransport, TcpTransport};
use crate::robot::{Joints, XyzWpr};

/// Most instructions a controller holds at once.
pub const MAX_IN_FLIGHT: usize = 8;

/// Timeouts of the client.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClientConfig {
    /// TCP connect timeout.
    pub connect_timeout: Duration,
    /// Longest wait for a command's reply.
    pub reply_timeout: Duration,
    /// Longest wait for one instruction to complete.
    pub motion_timeout: Duration,
}

impl Default for ClientConfig {
    fn default() -> Self {
        Self {
            connect_timeout: Duration::from_secs(3),
            reply_timeout: Duration::from_secs(3),
            motion_timeout: Duration::from_secs(120),
        }
    }
}

/// How a motion ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Term {
    /// Stop at the target.
    Fine,
    /// Blend; 0..100.
    Cnt(u32),
}

impl Term {
    fn wire(self) -> (TermType, u32) {
        match self {
            Term::Fine => (TermType::Fine, 0),
            Term::Cnt(v) => (TermType::Cnt, v.min(100)),
        }
    }
}

/// A session with an RMI controller.
#[derive(Debug)]
pub struct RmiClient {
    transport: Box<dyn RmiTransport>,
    config: ClientConfig,
    session_addr: Option<SocketAddr>,
    next_sequence_id: u32,
    in_flight: VecDeque<u32>,
    /// Instructions of ours the controller confirmed completed (ErrorID 0), since connecting.
    completed: usize,
    failures: VecDeque<RmiError>,
}

fn io_error(during: &str, e: std::io::Error) -> RmiError {
    RmiError::Io {
        during: during.to_string(),
        message: e.to_string(),
    }
}

fn open(addr: SocketAddr, config: &ClientConfig) -> Result<TcpStream, RmiError> {
    let stream = TcpStream::connect_timeout(&addr, config.connect_timeout).map_err(|e| {
        RmiError::Connect {
            addr,
            message: e.to_string(),
        }
    })?;
    stream
        .set_nodelay(true)
        .map_err(|e| io_error("setting TCP_NODELAY", e))?;
    Ok(stream)
}

fn read_reply(
    transport: &mut dyn RmiTransport,
    timeout: Duration,
    waiting_for: &str,
) -> Result<Reply, RmiError> {
    match transport.read_line(timeout) {
        Ok(Some(line)) => Reply::parse(&line).ok_or_else(|| RmiError::Unexpected {
            expected: waiting_for.to_string(),
            got: line.chars().take(200).collect(),
        }),
        Ok(None) => Err(RmiError::Closed {
            during: format!("waiting for {waiting_for}"),
        }),
        Err(FramingError::Timeout) => Err(RmiError::Timeout {
            waiting_for: waiting_for.to_string(),
            timeout_ms: timeout.as_millis(),
        }),
        Err(e) => Err(RmiError::Framing(e)),
    }
}

/// A packet as one CRLF-ended JSON line.
fn packet_line<T: serde::Serialize>(packet: &T) -> Vec<u8> {
    let mut line = Vec::new();
    // Writing into a Vec cannot fail; serializing our own packet types cannot either.
    let _ = write_packet(&mut line, packet);
    line
}

impl RmiClient {
    /// Connect: FRC_Connect on the startup port, then open the session port it names (on the
    /// same host).
    pub fn connect(startup: SocketAddr, config: ClientConfig) -> Result<Self, RmiError> {
        let stream = open(startup, &config)?;
        let mut startup_link =
            TcpTransport::new(stream).map_err(|e| io_error("cloning the socket", e))?;
        startup_link
            .send_line(&packet_line(&Communication::Connect))
            .map_err(|e| io_error("sending FRC_Connect", e))?;
        let reply = read_reply(&mut startup_link, config.reply_timeout, "FRC_Connect")?;
        if reply.error_id != 0 {
            return Err(RmiError::Refused {
                packet: "FRC_Connect".into(),
                error_id: reply.error_id,
                text: reply.error_text,
            });
        }
        let port: u16 = reply
            .field("PortNumber")
            .ok_or_else(|| RmiError::Unexpected {
                expected: "FRC_Connect with a PortNumber".into(),
                got: format!("{:?}", reply.body),
            })?;
        drop(startup_link);
        let session_addr = SocketAddr::new(startup.ip(), port);
        let session = TcpTransport::new(open(session_addr, &config)?)
            .map_err(|e| io_error("cloning the socket", e))?;
        let mut client = Self::over(Box::new(session), config);
        client.session_addr = Some(session_addr);
        Ok(client)
    }

    /// A client on an already open session (the in-process twin's lock-step transport).
    pub fn over(transport: Box<dyn RmiTransport>, config: ClientConfig) -> Self {
        Self {
            transport,
            config,
            session_addr: None,
            next_sequence_id: 1,
            in_flight: VecDeque::new(),
            completed: 0,
            failures: VecDeque::new(),
        }
    }

    /// The session's address (the port FRC_Connect named); `None` for a session that is not
    /// over TCP.
    pub fn session_addr(&self) -> Option<SocketAddr> {
        self.session_addr
    }

    /// Instructions sent and not yet answered.
    pub fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    /// Instructions the controller has confirmed completed since connecting; replies that
    /// arrive while a command is awaited (an abort's, say) are counted too.
    pub fn completed(&self) -> usize {
        self.completed
    }

    /// The SequenceID the next instruction gets.
    pub fn next_sequence_id(&self) -> u32 {
        self.next_sequence_id
    }

    fn note_instruction_reply(&mut self, reply: &Reply) {
        if let Some(id) = reply.sequence_id
            && let Some(at) = self.in_flight.iter().position(|&s| s == id)
        {
            self.in_flight.remove(at);
            if reply.error_id == 0 {
                self.completed += 1;
            }
        }
        if reply.error_id != 0 {
            self.failures.push_back(RmiError::InstructionFailed {
                instruction: reply.name.clone(),
                sequence_id: reply.sequence_id.unwrap_or(0),
                error_id: reply.error_id,
                text: reply.error_text.clone(),
            });
        }
    }

    /// Send any packet and return the reply of the same family and name (instruction
    /// completions that arrive meanwhile are noted).
    fn exchange<T: serde::Serialize>(
        &mut self,
        packet: &T,
        family: &str,
        name: &str,
    ) -> Result<Reply, RmiError> {
        self.transport
            .send_line(&packet_line(packet))
            .map_err(|e| io_error(&format!("sending {name}"), e))?;
        self.await_reply(family, name)
    }

    fn await_reply(&mut self, family: &str, name: &str) -> Result<Reply, RmiError> {
        loop {
            let reply = read_reply(self.transport.as_mut(), self.config.reply_timeout, name)?;
            if reply.family == "Instruction" && !(family == "Instruction" && reply.name == name) {
                self.note_instruction_reply(&reply);
                continue;
            }
            if reply.error_id != 0 {
                return Err(RmiError::Refused {
                    packet: reply.name,
                    error_id: reply.error_id,
                    text: reply.error_text,
                });
            }
            if reply.family != family || reply.name != name {
                return Err(RmiError::Unexpected {
                    expected: name.to_string(),
                    got: format!("{:?}", reply.body),
                });
            }
            return Ok(reply);
        }
    }

    fn command(&mut self, command: &Command, name: &str) -> Result<Reply, RmiError> {
        self.exchange(command, "Command", name)
    }

    /// Send a raw line (tests of refusals): returns the next reply that is not an instruction
    /// completion of ours, whatever its ErrorID.
    pub fn send_raw_line(&mut self, line: &str) -> Result<Reply, RmiError> {
        let mut bytes = line.as_bytes().to_vec();
        bytes.extend_from_slice(b"\r\n");
        self.transport
            .send_line(&bytes)
            .map_err(|e| io_error("sending a raw line", e))?;
        loop {
            let reply = read_reply(
                self.transport.as_mut(),
                self.config.reply_timeout,
                "a reply to a raw line",
            )?;
            let ours = reply.family == "Instruction"
                && reply.error_id == 0
                && reply
                    .sequence_id
                    .is_some_and(|s| self.in_flight.contains(&s));
            if ours {
                self.note_instruction_reply(&reply);
                continue;
            }
            return Ok(reply);
        }
    }

    /// FRC_Initialize: instructions are accepted from SequenceID 1.
    pub fn initialize(&mut self) -> Result<(), RmiError> {
        self.command(&Command::Initialize { group_mask: 1 }, "FRC_Initialize")?;
        self.next_sequence_id = 1;
        self.in_flight.clear();
        self.failures.clear();
        Ok(())
    }

    /// FRC_Abort: stop and drop every queued instruction; call [`Self::initialize`] before
    /// the next instruction.
    pub fn abort(&mut self) -> Result<(), RmiError> {
        self.command(&Command::Abort, "FRC_Abort")?;
        self.in_flight.clear();
        Ok(())
    }

    /// FRC_Reset: clear the controller's errors.
    pub fn reset(&mut self) -> Result<(), RmiError> {
        self.command(&Command::Reset, "FRC_Reset").map(|_| ())
    }

    /// FRC_Pause: hold the motion.
    pub fn pause(&mut self) -> Result<(), RmiError> {
        self.command(&Command::Pause, "FRC_Pause").map(|_| ())
    }

    /// FRC_Continue: resume after a pause.
    pub fn resume(&mut self) -> Result<(), RmiError> {
        self.command(&Command::Continue, "FRC_Continue").map(|_| ())
    }

    /// FRC_GetStatus.
    pub fn status(&mut self) -> Result<Status, RmiError> {
        let reply = self.command(&Command::GetStatus, "FRC_GetStatus")?;
        reply.typed().ok_or_else(|| RmiError::Unexpected {
            expected: "FRC_GetStatus fields".into(),
            got: format!("{:?}", reply.body),
        })
    }

    /// FRC_ReadJointAngles, converted to our joints (radians, ROS-Industrial).
    pub fn read_joints(&mut self) -> Result<Joints, RmiError> {
        let reply = self.command(
            &Command::ReadJointAngles { group: 1 },
            "FRC_ReadJointAngles",
        )?;
        let angles: JointAngle = reply
            .field("JointAngle")
            .ok_or_else(|| RmiError::Unexpected {
                expected: "FRC_ReadJointAngles with JointAngle".into(),
                got: format!("{:?}", reply.body),
            })?;
        Ok(angles.to_joints())
    }

    /// FRC_ReadCartesianPosition: the tool point pose in the user frame, as the controller
    /// computes it from its own kinematic model.
    pub fn read_cartesian(&mut self) -> Result<XyzWpr, RmiError> {
        let reply = self.command(
            &Command::ReadCartesianPosition { group: 1 },
            "FRC_ReadCartesianPosition",
        )?;
        let position: Position = reply
            .field("Position")
            .ok_or_else(|| RmiError::Unexpected {
                expected: "FRC_ReadCartesianPosition with Position".into(),
                got: format!("{:?}", reply.body),
            })?;
        Ok(position.to_xyzwpr())
    }

    /// FRC_SetOverRide, percent 1..100.
    pub fn set_override(&mut self, percent: u32) -> Result<(), RmiError> {
        self.command(&Command::SetOverRide { value: percent }, "FRC_SetOverRide")
            .map(|_| ())
    }

    /// FRC_WriteDOUT.
    pub fn write_dout(&mut self, port: u32, on: bool) -> Result<(), RmiError> {
        self.command(
            &Command::WriteDout {
                port_number: port,
                port_value: OnOff::from(on),
            },
            "FRC_WriteDOUT",
        )
        .map(|_| ())
    }

    /// FRC_ReadDIN.
    pub fn read_din(&mut self, port: u32) -> Result<bool, RmiError> {
        let reply = self.command(&Command::ReadDin { port_number: port }, "FRC_ReadDIN")?;
        Ok(reply.field::<OnOff>("PortValue") == Some(OnOff::On))
    }

    /// FRC_SetUFrameUTool.
    pub fn set_uframe_utool(&mut self, uframe: u32, utool: u32) -> Result<(), RmiError> {
        self.command(
            &Command::SetUFrameUTool {
                uframe_number: uframe,
                utool_number: utool,
                group: 1,
            },
            "FRC_SetUFrameUTool",
        )
        .map(|_| ())
    }

    fn take_failure(&mut self) -> Result<(), RmiError> {
        match self.failures.pop_front() {
            Some(failure) => Err(failure),
            None => Ok(()),
        }
    }

    fn wait_one(&mut self) -> Result<(), RmiError> {
        let reply = read_reply(
            self.transport.as_mut(),
            self.config.motion_timeout,
            "an instruction to complete",
        )?;
        if reply.family == "Instruction" {
            self.note_instruction_reply(&reply);
            return self.take_failure();
        }
        Err(RmiError::Unexpected {
            expected: "an instruction reply".into(),
            got: format!("{:?}", reply.body),
        })
    }

    /// Queue an instruction built for the next SequenceID, first waiting until fewer than
    /// [`MAX_IN_FLIGHT`] are in flight. Returns its SequenceID. A refusal of an earlier
    /// instruction surfaces here as [`RmiError::InstructionFailed`].
    pub fn send_instruction(
        &mut self,
        build: impl FnOnce(u32) -> Instruction,
    ) -> Result<u32, RmiError> {
        self.take_failure()?;
        while self.in_flight.len() >= MAX_IN_FLIGHT {
            self.wait_one()?;
        }
        let sequence_id = self.next_sequence_id;
        let instruction = build(sequence_id);
        self.transport
            .send_line(&packet_line(&instruction))
            .map_err(|e| io_error(&format!("sending {}", instruction.name()), e))?;
        self.in_flight.push_back(sequence_id);
        self.next_sequence_id = self.next_sequence_id.wrapping_add(1).max(1);
        Ok(sequence_id)
    }

    /// Wait until every instruction in flight has completed.
    pub fn wait_all(&mut self) -> Result<(), RmiError> {
        self.take_failure()?;
        while !self.in_flight.is_empty() {
            self.wait_one()?;
        }
        Ok(())
    }

    /// FRC_JointMotionJRep to `target` (radians, ROS-Industrial) at `speed_percent` (0 < s <= 100).
    pub fn joint_motion(
        &mut self,
        target: &Joints,
        speed_percent: f64,
        term: Term,
    ) -> Result<u32, RmiError> {
        if !target.iter().all(|v| v.is_finite()) {
            return Err(RmiError::BadArgument {
                what: format!("joint target {target:?} is not finite"),
            });
        }
        check_percent(speed_percent)?;
        let (term_type, term_value) = term.wire();
        let joint_angle = JointAngle::from_joints(target);
        self.send_instruction(|sequence_id| Instruction::JointMotionJRep {
            sequence_id,
            joint_angle,
            speed_type: SpeedType::Percent,
            speed: speed_percent,
            term_type,
            term_value,
        })
    }

    /// FRC_JointMotion: joint-interpolated motion to a Cartesian tool point pose.
    pub fn joint_motion_to_pose(
        &mut self,
        pose: &XyzWpr,
        speed_percent: f64,
        term: Term,
    ) -> Result<u32, RmiError> {
        check_pose(pose)?;
        check_percent(speed_percent)?;
        let (term_type, term_value) = term.wire();
        let position = Position::from_xyzwpr(pose);
        self.send_instruction(|sequence_id| Instruction::JointMotion {
            sequence_id,
            configuration: Configuration::default(),
            position,
            speed_type: SpeedType::Percent,
            speed: speed_percent,
            term_type,
            term_value,
        })
    }

    /// FRC_LinearMotion: straight-line tool point motion at `speed_mm_s`.
    pub fn linear_motion(
        &mut self,
        pose: &XyzWpr,
        speed_mm_s: f64,
        term: Term,
    ) -> Result<u32, RmiError> {
        check_pose(pose)?;
        if !(speed_mm_s.is_finite() && speed_mm_s > 0.0) {
            return Err(RmiError::BadArgument {
                what: format!("linear speed {speed_mm_s} mm/s; expected > 0"),
            });
        }
        let (term_type, term_value) = term.wire();
        let position = Position::from_xyzwpr(pose);
        self.send_instruction(|sequence_id| Instruction::LinearMotion {
            sequence_id,
            configuration: Configuration::default(),
            position,
            speed_type: SpeedType::MmSec,
            speed: speed_mm_s,
            term_type,
            term_value,
        })
    }

    /// FRC_WaitTime, seconds.
    pub fn wait_time(&mut self, seconds: f64) -> Result<u32, RmiError> {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(RmiError::BadArgument {
                what: format!("wait of {seconds} s; expected >= 0"),
            });
        }
        self.send_instruction(|sequence_id| Instruction::WaitTime {
            sequence_id,
            time: seconds,
        })
    }

    /// Stream a joint trajectory (FRC_JointMotionJRep per point, `term` between points, FINE at
    /// the last), keeping up to [`MAX_IN_FLIGHT`] in flight, and wait until the last completes.
    pub fn stream_joint_trajectory(
        &mut self,
        points: &[Joints],
        speed_percent: f64,
        term: Term,
    ) -> Result<(), RmiError> {
        for (i, point) in points.iter().enumerate() {
            let last = i + 1 == points.len();
            self.joint_motion(point, speed_percent, if last { Term::Fine } else { term })?;
        }
        self.wait_all()
    }

    /// FRC_Disconnect and close the socket.
    pub fn disconnect(mut self) -> Result<(), RmiError> {
        let packet = json!({"Communication": "FRC_Disconnect"});
        self.exchange(&packet, "Communication", "FRC_Disconnect")
            .map(|_| ())
    }
}

fn check_percent(speed_percent: f64) -> Result<(), RmiError> {
    if speed_percent.is_finite() && speed_percent > 0.0 && speed_percent <= 100.0 {
        Ok(())
    } else {
        Err(RmiError::BadArgument {
            what: format!("speed {speed_percent} percent; expected 0 < speed <= 100"),
        })
    }
}

fn check_pose(pose: &XyzWpr) -> Result<(), RmiError> {
    if pose.is_finite() {
        Ok(())
    } else {
        Err(RmiError::BadArgument {
            what: format!("pose {pose} is not finite"),
        })
    }
}
