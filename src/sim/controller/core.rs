//! The twin controller's state machine, free of sockets: it takes request lines, answers them,
//! queues instructions (consecutive SequenceIDs, at most [`MAX_IN_FLIGHT`]) and, stepped at
//! [`TICK_S`] in simulated time, drives an [`ArmDrive`] and answers each instruction when it
//! completes. Every refusal has a non-zero ErrorID, an `ErrorText`, and moves nothing.
//!
//! Cartesian targets and readings use the controller's own kinematic model (`model`, nominal
//! for the twin, as a real controller knows only its nominal model) with the tool frame; the
//! Front/Up/Flip/Turn flags are not read: the IK solution nearest the previous target is taken.
//! User frames are the base frame (UFrame/UTool numbers are stored and reported, not applied).

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Isometry3, Translation3};
use serde_json::{Map, Value, json};

use super::drive::{ArmDrive, TICK_S};
use crate::rmi::{
    Command, Communication, Configuration, FramingError, Instruction, JointAngle, MAX_IN_FLIGHT,
    OnOff, Position, Request, SpeedType, Status, TermType, error_id, parse_request, reply_object,
};
use crate::robot::{ArmGeometry, JointLimits, Joints, Tool, XyzWpr};

/// Time a path takes to come to a hold after FRC_Pause (and back to speed), seconds.
const FEED_RAMP_S: f64 = 0.1;

/// Longest acceleration ramp at either end of a path, seconds.
const PATH_RAMP_S: f64 = 0.1;

/// FINE in-position band, rad (every joint): a FINE motion completes once the arm has settled
/// this close to its target. 1e-5 rad (0.0006 degrees) keeps read-backs within the
/// 0.001 degrees; the kinematic arm lands exactly, the rapier arm within its settling band.
pub const FINE_IN_POSITION_RAD: f64 = 1e-5;

/// Called with one line per refused packet.
pub type RefusalLog = Box<dyn FnMut(&str) + Send>;

/// A reply object, ready to be written as one line.
pub type ReplyObject = Map<String, Value>;

/// Settings of the twin's controller.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// The controller's kinematic model (the nominal geometry: it must have the nominal
    /// structure for closed-form IK): IK of Cartesian targets.
    pub model: ArmGeometry,
    /// The geometry FRC_ReadCartesianPosition computes with. Nominal by default, as a real
    /// controller reports its own model; set it to the true geometry for a twin that reports
    /// the truth (any perturbed geometry works: it only runs forward kinematics).
    pub reading_model: ArmGeometry,
    /// Joint limits; targets outside are refused.
    pub limits: JointLimits,
    /// The tool frame (UTool) for Cartesian targets and readings.
    pub tool: Tool,
    /// Digital outputs accepted: 1..=dout_count.
    pub dout_count: u32,
    /// Digital inputs readable: 1..=din_count.
    pub din_count: u32,
    /// Joints at power-on, rad.
    pub initial_joints: Joints,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            model: ArmGeometry::arcmate_100ib(),
            reading_model: ArmGeometry::arcmate_100ib(),
            limits: JointLimits::arcmate_100ib(),
            tool: Tool::default(),
            dout_count: 512,
            din_count: 512,
            initial_joints: [0.0; 6],
        }
    }
}

/// Things the controller did, with the simulated time they happened at (tests, logs).
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerEvent {
    /// A client opened the session port.
    SessionOpened,
    /// The client closed the session with FRC_Disconnect.
    SessionClosed,
    /// The client's connection ended without FRC_Disconnect (or failed): the arm stops.
    ClientLost,
    /// FRC_Abort.
    Aborted,
    /// The arm came to rest after a stop.
    ArmAtRest,
    /// A packet was refused: ErrorID and text.
    Refused(u32, String),
}

/// A digital output the client wrote, with the simulated time it happened at (the twin's DOUT
/// log: the laser, the process).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputWrite {
    /// Simulated time, s.
    pub time_s: f64,
    /// DOUT number.
    pub port: u32,
    /// The value written.
    pub on: bool,
}

/// An instruction the controller accepted into its queue (the twin's motion log).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmittedInstruction {
    /// Simulated time of admission, s.
    pub time_s: f64,
    /// Wire name (`FRC_JointMotionJRep`, ...).
    pub name: &'static str,
    /// Its SequenceID.
    pub sequence_id: u32,
    /// Simulated time it completed (was answered), s; `None`: not (yet), or dropped by an
    /// abort.
    pub completed_s: Option<f64>,
}

/// What an injected fault does to the packet it catches (tests of a refusing controller).
#[derive(Debug, Clone, PartialEq)]
pub enum FaultAction {
    /// Answer the packet with this non-zero ErrorID and text; nothing moves.
    Refuse { error_id: u32, text: String },
    /// Close the session without answering, as a controller that faults or a cable that is
    /// pulled: the arm stops.
    DropConnection,
}

/// A one-shot fault: the packet named `packet` (`FRC_WriteDOUT`, `FRC_JointMotionJRep`, ...)
/// gets `action` after `skip` of them have been served normally.
#[derive(Debug, Clone, PartialEq)]
pub struct InjectedFault {
    pub packet: String,
    pub skip: usize,
    pub action: FaultAction,
}

#[derive(Debug, Clone, Copy)]
enum JointSpeed {
    Fraction(f64),
    Duration(f64),
    TcpMmS(f64),
}

#[derive(Debug, Clone)]
enum Plan {
    Joint {
        target: Joints,
        speed: JointSpeed,
    },
    Path {
        waypoints: Vec<Joints>,
        duration_s: f64,
    },
    Wait {
        seconds: f64,
    },
}

#[derive(Debug, Clone)]
struct Queued {
    name: &'static str,
    sequence_id: u32,
    plan: Plan,
    term_type: TermType,
    term_value: u32,
}

#[derive(Debug, Clone)]
struct Running {
    started: bool,
    elapsed_s: f64,
    /// For a timed segment (see [`ControllerCore::timed_segment`]): where it starts and how
    /// long it lasts, seconds (the requested time, stretched to the joint speed limits).
    segment: Option<(Joints, f64)>,
}

struct Refusal {
    code: u32,
    text: String,
}

fn refuse(code: u32, text: impl Into<String>) -> Refusal {
    Refusal {
        code,
        text: text.into(),
    }
}

/// The twin's controller, without sockets.
pub struct ControllerCore {
    config: ControllerConfig,
    drive: Box<dyn ArmDrive>,
    initialized: bool,
    next_sequence_id: u32,
    queue: VecDeque<Queued>,
    running: Option<Running>,
    planned_end: Joints,
    paused: bool,
    feed: f64,
    override_percent: u32,
    douts: BTreeMap<u32, bool>,
    dins: BTreeMap<u32, bool>,
    uframe: u32,
    utool: u32,
    errors: VecDeque<String>,
    sim_time_s: f64,
    stopping: bool,
    events: Vec<(f64, ControllerEvent)>,
    on_refusal: Option<RefusalLog>,
    output_writes: Vec<OutputWrite>,
    admitted: Vec<AdmittedInstruction>,
    fault: Option<InjectedFault>,
    /// Where the next timed segment of a CNT stream starts: the target of the timed CNT
    /// segment that just completed; `None` when the arm is not streaming.
    stream_from: Option<Joints>,
}

impl std::fmt::Debug for ControllerCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerCore")
            .field("initialized", &self.initialized)
            .field("next_sequence_id", &self.next_sequence_id)
            .field("queued", &self.queue.len())
            .field("sim_time_s", &self.sim_time_s)
            .finish_non_exhaustive()
    }
}

fn max_abs_diff(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

impl ControllerCore {
    /// A controller driving `drive`, arm at rest, not initialized.
    pub fn new(config: ControllerConfig, drive: Box<dyn ArmDrive>) -> Self {
        let planned_end = drive.joints();
        Self {
            config,
            drive,
            initialized: false,
            next_sequence_id: 1,
            queue: VecDeque::new(),
            running: None,
            planned_end,
            paused: false,
            feed: 1.0,
            override_percent: 100,
            douts: BTreeMap::new(),
            dins: BTreeMap::new(),
            uframe: 0,
            utool: 1,
            errors: VecDeque::new(),
            sim_time_s: 0.0,
            stopping: false,
            events: Vec::new(),
            on_refusal: None,
            output_writes: Vec::new(),
            admitted: Vec::new(),
            fault: None,
            stream_from: None,
        }
    }

    /// Call `log` with a line for every refused packet (what came in and why it was refused).
    pub fn set_refusal_log(&mut self, log: RefusalLog) {
        self.on_refusal = Some(log);
    }

    /// Simulated time, seconds.
    pub fn sim_time_s(&self) -> f64 {
        self.sim_time_s
    }

    /// Measured joints, rad.
    pub fn joints(&self) -> Joints {
        self.drive.joints()
    }

    /// Measured joint speeds, rad/s.
    pub fn velocities(&self) -> Joints {
        self.drive.velocities()
    }

    /// Digital output `port` (false if never written).
    pub fn dout(&self, port: u32) -> bool {
        self.douts.get(&port).copied().unwrap_or(false)
    }

    /// Set a digital input (the twin's sensors).
    pub fn set_din(&mut self, port: u32, on: bool) {
        self.dins.insert(port, on);
    }

    /// Events so far, with their simulated times.
    pub fn events(&self) -> &[(f64, ControllerEvent)] {
        &self.events
    }

    /// Every digital output written, oldest first (the twin's DOUT log).
    pub fn output_writes(&self) -> &[OutputWrite] {
        &self.output_writes
    }

    /// Every instruction admitted into the queue, oldest first (the twin's motion log: an arm
    /// moves only on an admitted motion instruction).
    pub fn admitted_instructions(&self) -> &[AdmittedInstruction] {
        &self.admitted
    }

    /// Arm a one-shot fault (tests): see [`InjectedFault`]. Replaces one not yet fired.
    pub fn inject_fault(&mut self, fault: InjectedFault) {
        self.fault = Some(fault);
    }

    /// Whether the injected fault catches this line now (and disarms it if so).
    fn take_fault(&mut self, line: &str) -> Option<FaultAction> {
        let fault = self.fault.as_mut()?;
        if !line.contains(&format!("\"{}\"", fault.packet)) {
            return None;
        }
        if fault.skip > 0 {
            fault.skip -= 1;
            return None;
        }
        self.fault.take().map(|f| f.action)
    }

    /// Whether an instruction is queued or running.
    pub fn is_busy(&self) -> bool {
        !self.queue.is_empty() || !self.drive.is_settled()
    }

    /// Instructions queued or running.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }

    fn event(&mut self, event: ControllerEvent) {
        self.events.push((self.sim_time_s, event));
    }

    /// Stop the arm and drop the queue (client lost, FRC_Abort, FRC_Disconnect).
    fn halt(&mut self, event: ControllerEvent) {
        self.drive.stop();
        self.queue.clear();
        self.running = None;
        self.stream_from = None;
        self.initialized = false;
        self.paused = false;
        self.stopping = true;
        self.planned_end = self.drive.joints();
        self.event(event);
    }

    /// The session's connection ended without FRC_Disconnect: stop the arm.
    pub fn client_lost(&mut self) {
        self.halt(ControllerEvent::ClientLost);
    }

    /// A client opened the session port.
    pub fn session_opened(&mut self) {
        self.event(ControllerEvent::SessionOpened);
    }

    fn refused(
        &mut self,
        family: &str,
        name: &str,
        sequence_id: Option<u32>,
        refusal: Refusal,
        line: &str,
    ) -> ReplyObject {
        let mut extra = json!({ "ErrorText": refusal.text });
        if let (Some(id), Value::Object(fields)) = (sequence_id, &mut extra) {
            fields.insert("SequenceID".into(), Value::from(id));
        }
        let shown: String = line.chars().take(200).collect();
        let log = format!(
            "refused {family}:{name} (ErrorID {}): {} <- {shown}",
            refusal.code, refusal.text
        );
        if let Some(callback) = self.on_refusal.as_mut() {
            callback(&log);
        }
        self.errors.push_front(refusal.text.clone());
        self.errors.truncate(32);
        self.event(ControllerEvent::Refused(refusal.code, refusal.text));
        reply_object(family, name, refusal.code, extra)
    }

    /// Refuse a line with a given code and text (the startup port's refusals): the reply, and
    /// `false` (no disconnect).
    pub fn refuse_line(
        &mut self,
        family: &str,
        name: &str,
        code: u32,
        text: String,
        line: &str,
    ) -> (ReplyObject, bool) {
        (
            self.refused(family, name, None, refuse(code, text), line),
            false,
        )
    }

    /// The arm the controller drives.
    pub fn drive(&self) -> &dyn ArmDrive {
        self.drive.as_ref()
    }

    /// The arm the controller drives, mutable (the twin's own stepping hooks).
    pub fn drive_mut(&mut self) -> &mut dyn ArmDrive {
        self.drive.as_mut()
    }

    /// A line the framing refused (too long, not UTF-8): the refusal reply.
    pub fn framing_refusal(&mut self, error: &FramingError) -> ReplyObject {
        let refusal = refuse(error_id::GARBLED, error.to_string());
        self.refused("Communication", "FRC_Unknown", None, refusal, "")
    }

    /// Answer one request line. Returns the immediate reply (instructions are answered later
    /// by [`Self::tick`] unless refused) and whether the client asked to disconnect.
    pub fn handle_line(&mut self, line: &str, session_port: u16) -> (Option<ReplyObject>, bool) {
        let request = match parse_request(line) {
            Ok(request) => request,
            Err(error) => {
                let code = error.error_id();
                let (family, name, sequence_id) = match &error {
                    crate::rmi::ParseError::Garbled { .. } => {
                        ("Communication".to_string(), "FRC_Unknown".to_string(), None)
                    }
                    crate::rmi::ParseError::UnknownPacket { family, name } => {
                        if family == "none" {
                            ("Communication".to_string(), "FRC_Unknown".to_string(), None)
                        } else {
                            (family.clone(), name.clone(), None)
                        }
                    }
                    crate::rmi::ParseError::BadField {
                        family,
                        name,
                        sequence_id,
                        ..
                    } => (family.clone(), name.clone(), *sequence_id),
                };
                let reply = self.refused(
                    &family,
                    &name,
                    sequence_id,
                    refuse(code, error.to_string()),
                    line,
                );
                return (Some(reply), false);
            }
        };
        if let Some(action) = self.take_fault(line) {
            let (family, name, sequence_id) = match &request {
                Request::Communication(_) => ("Communication", "FRC_Unknown", None),
                Request::Command(_) => ("Command", "FRC_Unknown", None),
                Request::Instruction(i) => ("Instruction", i.name(), Some(i.sequence_id())),
            };
            let name = self.fault_name(line).unwrap_or_else(|| name.to_string());
            return match action {
                FaultAction::Refuse { error_id, text } => (
                    Some(self.refused(family, &name, sequence_id, refuse(error_id, text), line)),
                    false,
                ),
                FaultAction::DropConnection => {
                    self.halt(ControllerEvent::ClientLost);
                    (None, true)
                }
            };
        }
        match request {
            Request::Communication(Communication::Connect) => (
                Some(reply_object(
                    "Communication",
                    "FRC_Connect",
                    0,
                    json!({"PortNumber": session_port, "MajorVersion": 1, "MinorVersion": 0}),
                )),
                false,
            ),
            Request::Communication(Communication::Disconnect) => {
                self.halt(ControllerEvent::SessionClosed);
                (
                    Some(reply_object(
                        "Communication",
                        "FRC_Disconnect",
                        0,
                        json!({}),
                    )),
                    true,
                )
            }
            Request::Command(command) => (Some(self.command(command, line)), false),
            Request::Instruction(instruction) => {
                let name = instruction.name();
                let sequence_id = instruction.sequence_id();
                match self.admit(instruction) {
                    Ok(()) => (None, false),
                    Err(refusal) => (
                        Some(self.refused("Instruction", name, Some(sequence_id), refusal, line)),
                        false,
                    ),
                }
            }
        }
    }

    /// The packet name of a line (the value of its family key).
    fn fault_name(&self, line: &str) -> Option<String> {
        let value: Value = serde_json::from_str(line).ok()?;
        crate::rmi::FAMILIES
            .iter()
            .find_map(|family| value.get(family)?.as_str().map(str::to_string))
    }

    fn command(&mut self, command: Command, line: &str) -> ReplyObject {
        let ok = |name: &str, extra: Value| reply_object("Command", name, 0, extra);
        match command {
            Command::Initialize { group_mask } => {
                if !self.queue.is_empty() {
                    let refusal = refuse(
                        error_id::BAD_VALUE,
                        format!(
                            "{} instructions still in flight; send FRC_Abort before FRC_Initialize",
                            self.queue.len()
                        ),
                    );
                    return self.refused("Command", "FRC_Initialize", None, refusal, line);
                }
                self.initialized = true;
                self.next_sequence_id = 1;
                self.stopping = false;
                self.planned_end = self.drive.joints();
                ok("FRC_Initialize", json!({"GroupMask": group_mask}))
            }
            Command::Abort => {
                self.halt(ControllerEvent::Aborted);
                ok("FRC_Abort", json!({}))
            }
            Command::Reset => {
                self.errors.clear();
                ok("FRC_Reset", json!({}))
            }
            Command::Pause => {
                if !self.paused {
                    self.paused = true;
                    // A path slows to a hold along itself (feed ramps to 0); other motion stops.
                    let along_itself = match self.queue.front() {
                        Some(front) => {
                            matches!(front.plan, Plan::Path { .. })
                                || self.timed_segment(front).is_some()
                        }
                        None => false,
                    };
                    if !along_itself {
                        self.drive.stop();
                    }
                }
                ok("FRC_Pause", json!({}))
            }
            Command::Continue => {
                if self.paused {
                    self.paused = false;
                    if let Some(running) = self.running.as_mut() {
                        running.started = false;
                    }
                }
                ok("FRC_Continue", json!({}))
            }
            Command::GetStatus => {
                let status = Status {
                    servo_ready: 1,
                    tp_mode: 0,
                    rmi_motion_status: u32::from(!self.queue.is_empty()),
                    program_status: u32::from(self.initialized),
                    single_step_mode: 0,
                    number_utool: self.utool,
                    number_uframe: self.uframe,
                    next_sequence_id: self.next_sequence_id,
                    override_percent: self.override_percent,
                };
                let mut reply = ok("FRC_GetStatus", json!({}));
                if let Ok(Value::Object(fields)) = serde_json::to_value(status) {
                    reply.extend(fields);
                }
                reply
            }
            Command::ReadError { count } => {
                let data: Vec<String> = self
                    .errors
                    .iter()
                    .take(count.max(1) as usize)
                    .cloned()
                    .collect();
                ok(
                    "FRC_ReadError",
                    json!({"Count": data.len(), "ErrorData": data.join("; ")}),
                )
            }
            Command::ReadJointAngles { group } => {
                let angles = JointAngle::from_joints(&self.drive.joints());
                ok(
                    "FRC_ReadJointAngles",
                    json!({"TimeTag": (self.sim_time_s * 1000.0).round() as u64, "JointAngle": angles, "Group": group}),
                )
            }
            Command::ReadCartesianPosition { group } => {
                let pose = XyzWpr::from_isometry(
                    &self
                        .config
                        .reading_model
                        .base_from_tcp(&self.drive.joints(), &self.config.tool),
                );
                let configuration = Configuration {
                    utool_number: self.utool,
                    uframe_number: self.uframe,
                    ..Default::default()
                };
                ok(
                    "FRC_ReadCartesianPosition",
                    json!({
                        "TimeTag": (self.sim_time_s * 1000.0).round() as u64,
                        "Configuration": configuration,
                        "Position": Position::from_xyzwpr(&pose),
                        "Group": group,
                    }),
                )
            }
            Command::SetOverRide { value } => {
                if !(1..=100).contains(&value) {
                    let refusal = refuse(
                        error_id::BAD_VALUE,
                        format!("override {value} percent; accepted 1..100"),
                    );
                    return self.refused("Command", "FRC_SetOverRide", None, refusal, line);
                }
                self.override_percent = value;
                ok("FRC_SetOverRide", json!({}))
            }
            Command::WriteDout {
                port_number,
                port_value,
            } => {
                if !(1..=self.config.dout_count).contains(&port_number) {
                    let refusal = refuse(
                        error_id::BAD_VALUE,
                        format!(
                            "DOUT[{port_number}] does not exist; accepted 1..{}",
                            self.config.dout_count
                        ),
                    );
                    return self.refused("Command", "FRC_WriteDOUT", None, refusal, line);
                }
                let on = port_value == OnOff::On;
                self.douts.insert(port_number, on);
                self.output_writes.push(OutputWrite {
                    time_s: self.sim_time_s,
                    port: port_number,
                    on,
                });
                ok("FRC_WriteDOUT", json!({}))
            }
            Command::ReadDin { port_number } => {
                if !(1..=self.config.din_count).contains(&port_number) {
                    let refusal = refuse(
                        error_id::BAD_VALUE,
                        format!(
                            "DIN[{port_number}] does not exist; accepted 1..{}",
                            self.config.din_count
                        ),
                    );
                    return self.refused("Command", "FRC_ReadDIN", None, refusal, line);
                }
                let value = OnOff::from(self.dins.get(&port_number).copied().unwrap_or(false));
                ok(
                    "FRC_ReadDIN",
                    json!({"PortNumber": port_number, "PortValue": value}),
                )
            }
            Command::GetUFrameUTool { group } => ok(
                "FRC_GetUFrameUTool",
                json!({"UFrameNumber": self.uframe, "UToolNumber": self.utool, "Group": group}),
            ),
            Command::SetUFrameUTool {
                uframe_number,
                utool_number,
                ..
            } => {
                if uframe_number > 9 || !(1..=10).contains(&utool_number) {
                    let refusal = refuse(
                        error_id::BAD_VALUE,
                        format!(
                            "UFrame {uframe_number}, UTool {utool_number}; accepted UFrame 0..9, UTool 1..10"
                        ),
                    );
                    return self.refused("Command", "FRC_SetUFrameUTool", None, refusal, line);
                }
                self.uframe = uframe_number;
                self.utool = utool_number;
                ok("FRC_SetUFrameUTool", json!({}))
            }
        }
    }

    fn check_joints(&self, joints: &Joints) -> Result<(), Refusal> {
        let limits = &self.config.limits;
        if let Some(i) = limits.first_violation(joints) {
            return Err(refuse(
                error_id::JOINT_OUT_OF_RANGE,
                format!(
                    "J{} target {:.4} deg (ROS-Industrial convention) is outside its limits {:.1}..{:.1} deg",
                    i + 1,
                    joints[i].to_degrees(),
                    limits.min_rad[i].to_degrees(),
                    limits.max_rad[i].to_degrees()
                ),
            ));
        }
        Ok(())
    }

    fn solve(&self, base_from_tcp: &Isometry3<f64>, near: &Joints) -> Result<Joints, Refusal> {
        self.config
            .model
            .inverse_tcp_nearest(base_from_tcp, &self.config.tool, &self.config.limits, near)
            .map_err(|e| refuse(error_id::UNREACHABLE, e.to_string()))
    }

    fn joint_speed(speed_type: SpeedType, speed: f64) -> Result<JointSpeed, Refusal> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(refuse(
                error_id::BAD_VALUE,
                format!("Speed {speed}; accepted a finite number > 0"),
            ));
        }
        match speed_type {
            SpeedType::Percent if speed <= 100.0 => Ok(JointSpeed::Fraction(speed / 100.0)),
            SpeedType::Percent => Err(refuse(
                error_id::BAD_VALUE,
                format!("Speed {speed} percent; accepted 0 < Speed <= 100"),
            )),
            SpeedType::MSec => Ok(JointSpeed::Duration(speed / 1000.0)),
            SpeedType::MmSec => Ok(JointSpeed::TcpMmS(speed)),
        }
    }

    fn path(
        &self,
        target: &Isometry3<f64>,
        speed_type: SpeedType,
        speed: f64,
    ) -> Result<Plan, Refusal> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(refuse(
                error_id::BAD_VALUE,
                format!("Speed {speed}; accepted a finite number > 0"),
            ));
        }
        let start = self
            .config
            .model
            .base_from_tcp(&self.planned_end, &self.config.tool);
        let length_mm = (target.translation.vector - start.translation.vector).norm();
        let angle_rad = start.rotation.angle_to(&target.rotation);
        let steps =
            ((length_mm / 1.0).max(angle_rad.to_degrees() / 0.5).ceil() as usize).clamp(1, 20_000);
        let mut waypoints = Vec::with_capacity(steps + 1);
        waypoints.push(self.planned_end);
        let mut previous = self.planned_end;
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let position = start.translation.vector.lerp(&target.translation.vector, s);
            let rotation = start.rotation.slerp(&target.rotation, s);
            let pose = Isometry3::from_parts(Translation3::from(position), rotation);
            let joints = self.solve(&pose, &previous)?;
            if max_abs_diff(&joints, &previous) > 10f64.to_radians() {
                return Err(refuse(
                    error_id::UNREACHABLE,
                    format!(
                        "the straight line to {} passes a singularity (a joint jumps by more than 10 deg)",
                        XyzWpr::from_isometry(target)
                    ),
                ));
            }
            waypoints.push(joints);
            previous = joints;
        }
        let requested_s = match speed_type {
            SpeedType::MmSec => (length_mm / speed).max(angle_rad.to_degrees() / 90.0),
            SpeedType::MSec => speed / 1000.0,
            SpeedType::Percent => {
                return Err(refuse(
                    error_id::BAD_VALUE,
                    "SpeedType Percent for linear motion; accepted mmSec or mSec",
                ));
            }
        };
        // Slow down where a joint would exceed its speed limit.
        let limits = &self.config.limits;
        let mut feasible_s = 0.0_f64;
        for pair in waypoints.windows(2) {
            for ((b, a), speed) in pair[1].iter().zip(&pair[0]).zip(&limits.speed_rad_s) {
                feasible_s = feasible_s.max((b - a).abs() / speed);
            }
        }
        let duration_s = requested_s.max(feasible_s * steps as f64).max(TICK_S);
        Ok(Plan::Path {
            waypoints,
            duration_s,
        })
    }

    fn admit(&mut self, instruction: Instruction) -> Result<(), Refusal> {
        if !self.initialized {
            return Err(refuse(
                error_id::NOT_INITIALIZED,
                "instruction before FRC_Initialize; send FRC_Initialize first",
            ));
        }
        if self.queue.len() >= MAX_IN_FLIGHT {
            return Err(refuse(
                error_id::QUEUE_FULL,
                format!("{MAX_IN_FLIGHT} instructions already in flight; wait for one to complete"),
            ));
        }
        let sequence_id = instruction.sequence_id();
        if sequence_id != self.next_sequence_id {
            return Err(refuse(
                error_id::SEQUENCE_GAP,
                format!(
                    "SequenceID {sequence_id} out of order; expected {}",
                    self.next_sequence_id
                ),
            ));
        }
        let name = instruction.name();
        let (plan, term_type, term_value) = match instruction {
            Instruction::JointMotionJRep {
                joint_angle,
                speed_type,
                speed,
                term_type,
                term_value,
                ..
            } => {
                if !joint_angle.is_finite() {
                    return Err(refuse(
                        error_id::BAD_VALUE,
                        "JointAngle holds a non-finite number",
                    ));
                }
                let target = joint_angle.to_joints();
                self.check_joints(&target)?;
                (
                    Plan::Joint {
                        target,
                        speed: Self::joint_speed(speed_type, speed)?,
                    },
                    term_type,
                    term_value,
                )
            }
            Instruction::JointMotion {
                position,
                speed_type,
                speed,
                term_type,
                term_value,
                ..
            } => {
                let pose = position.to_xyzwpr();
                if !pose.is_finite() {
                    return Err(refuse(
                        error_id::BAD_VALUE,
                        "Position holds a non-finite number",
                    ));
                }
                let target = self.solve(&pose.to_isometry(), &self.planned_end)?;
                (
                    Plan::Joint {
                        target,
                        speed: Self::joint_speed(speed_type, speed)?,
                    },
                    term_type,
                    term_value,
                )
            }
            Instruction::LinearMotion {
                position,
                speed_type,
                speed,
                term_type,
                term_value,
                ..
            } => {
                let pose = position.to_xyzwpr();
                if !pose.is_finite() {
                    return Err(refuse(
                        error_id::BAD_VALUE,
                        "Position holds a non-finite number",
                    ));
                }
                (
                    self.path(&pose.to_isometry(), speed_type, speed)?,
                    term_type,
                    term_value,
                )
            }
            Instruction::LinearRelative {
                position,
                speed_type,
                speed,
                term_type,
                term_value,
                ..
            } => {
                let delta = position.to_xyzwpr();
                if !delta.is_finite() {
                    return Err(refuse(
                        error_id::BAD_VALUE,
                        "Position holds a non-finite number",
                    ));
                }
                let start = self
                    .config
                    .model
                    .base_from_tcp(&self.planned_end, &self.config.tool);
                let delta = delta.to_isometry();
                let target = Isometry3::from_parts(
                    Translation3::from(start.translation.vector + delta.translation.vector),
                    delta.rotation * start.rotation,
                );
                (
                    self.path(&target, speed_type, speed)?,
                    term_type,
                    term_value,
                )
            }
            Instruction::WaitTime { time, .. } => {
                if !(time.is_finite() && (0.0..=3600.0).contains(&time)) {
                    return Err(refuse(
                        error_id::BAD_VALUE,
                        format!("Time {time} s; accepted 0..3600"),
                    ));
                }
                (Plan::Wait { seconds: time }, TermType::Fine, 0)
            }
        };
        match &plan {
            Plan::Joint { target, .. } => self.planned_end = *target,
            Plan::Path { waypoints, .. } => {
                if let Some(last) = waypoints.last() {
                    self.planned_end = *last;
                }
            }
            Plan::Wait { .. } => {}
        }
        self.admitted.push(AdmittedInstruction {
            time_s: self.sim_time_s,
            name,
            sequence_id,
            completed_s: None,
        });
        self.queue.push_back(Queued {
            name,
            sequence_id,
            plan,
            term_type,
            term_value,
        });
        self.next_sequence_id = self.next_sequence_id.wrapping_add(1);
        Ok(())
    }

    /// Command the arm for the instruction at the front of the queue.
    fn drive_front(&mut self, dt: f64) {
        let feed_target = if self.paused { 0.0 } else { 1.0 };
        let feed_step = dt / FEED_RAMP_S;
        self.feed =
            (self.feed + (feed_target - self.feed).clamp(-feed_step, feed_step)).clamp(0.0, 1.0);
        let Some(front) = self.queue.front() else {
            return;
        };
        let timed = self.timed_segment(front);
        let on_path = matches!(front.plan, Plan::Path { .. }) || timed.is_some();
        if self.paused && !(on_path && self.feed > 0.0) {
            return;
        }
        let current = self.drive.joints();
        let override_scale = f64::from(self.override_percent) / 100.0;
        let segment = timed.map(|(from, requested_s)| {
            (
                from,
                stretched_duration_s(&self.config, &from, front, requested_s),
            )
        });
        let running = self.running.get_or_insert(Running {
            started: false,
            elapsed_s: 0.0,
            segment,
        });
        match (&front.plan, running.segment) {
            (Plan::Joint { target, .. }, Some((from, duration_s))) => {
                let u = (running.elapsed_s / duration_s).clamp(0.0, 1.0);
                let rate = override_scale * self.feed;
                let position = [0, 1, 2, 3, 4, 5].map(|k| from[k] + (target[k] - from[k]) * u);
                let velocity = if u < 1.0 {
                    [0, 1, 2, 3, 4, 5].map(|k| (target[k] - from[k]) / duration_s * rate)
                } else {
                    [0.0; 6]
                };
                self.drive.track(&position, &velocity);
                running.elapsed_s += dt * rate;
            }
            (Plan::Joint { target, speed }, None) => {
                if !running.started {
                    let speeds =
                        synchronized_speeds(&self.config, override_scale, &current, target, *speed);
                    self.drive.command(target, &speeds);
                }
            }
            (
                Plan::Path {
                    waypoints,
                    duration_s,
                },
                _,
            ) => {
                let (position, velocity) = path_setpoint(waypoints, *duration_s, running.elapsed_s);
                let rate = override_scale * self.feed;
                self.drive.track(&position, &velocity.map(|v| v * rate));
                running.elapsed_s += dt * rate;
            }
            (Plan::Wait { .. }, _) => running.elapsed_s += dt,
        }
        running.started = true;
    }

    /// Advance simulated time by one tick: run the queue, step the arm, and return the replies
    /// of the instructions that completed.
    pub fn tick(&mut self) -> Vec<ReplyObject> {
        let mut replies = Vec::new();
        let dt = TICK_S;
        self.drive_front(dt);
        self.drive.step(dt);
        self.sim_time_s += dt;
        if !self.paused
            && let Some(front) = self.queue.front()
        {
            let complete = match &front.plan {
                Plan::Wait { seconds } => self
                    .running
                    .as_ref()
                    .is_some_and(|r| r.elapsed_s >= seconds - 1e-12),
                Plan::Joint { target, .. } => {
                    match self
                        .running
                        .as_ref()
                        .and_then(|r| r.segment.map(|s| (r, s)))
                    {
                        // A timed segment is done when its time is up; a FINE one also waits
                        // to be settled in position.
                        Some((running, (_, duration_s))) => {
                            running.elapsed_s >= duration_s - 1e-12
                                && (front.term_type == TermType::Cnt
                                    || self.motion_complete(front, target))
                        }
                        None => self.motion_complete(front, target),
                    }
                }
                Plan::Path {
                    waypoints,
                    duration_s,
                } => {
                    let elapsed_ok = self
                        .running
                        .as_ref()
                        .is_some_and(|r| r.elapsed_s >= path_ramp_s(*duration_s) + *duration_s);
                    let end = waypoints
                        .last()
                        .copied()
                        .unwrap_or_else(|| self.drive.joints());
                    elapsed_ok && self.motion_complete(front, &end)
                }
            };
            if complete {
                let reply = reply_object(
                    "Instruction",
                    front.name,
                    0,
                    json!({"SequenceID": front.sequence_id}),
                );
                let sequence_id = front.sequence_id;
                self.stream_from = match (&front.plan, front.term_type) {
                    (Plan::Joint { target, .. }, TermType::Cnt)
                        if self.running.as_ref().is_some_and(|r| r.segment.is_some()) =>
                    {
                        Some(*target)
                    }
                    _ => None,
                };
                if let Some(record) = self
                    .admitted
                    .iter_mut()
                    .rev()
                    .find(|r| r.sequence_id == sequence_id && r.completed_s.is_none())
                {
                    record.completed_s = Some(self.sim_time_s);
                }
                self.queue.pop_front();
                self.running = None;
                replies.push(reply);
            }
        }
        if self.stopping && self.drive.is_settled() {
            self.stopping = false;
            self.event(ControllerEvent::ArmAtRest);
        }
        replies
    }

    /// A joint instruction given a duration (SpeedType mSec) runs as a timed segment when it
    /// blends (CNT) or ends a CNT stream: the setpoint moves at constant joint velocity from
    /// the previous segment's target to this one in the requested time, as a Fanuc controller
    /// honours each streamed point's time; a motion from rest stays a synchronized joint move.
    /// Returns where the segment starts and its requested duration, seconds.
    fn timed_segment(&self, front: &Queued) -> Option<(Joints, f64)> {
        let Plan::Joint {
            speed: JointSpeed::Duration(requested_s),
            ..
        } = front.plan
        else {
            return None;
        };
        match (front.term_type, self.stream_from) {
            (_, Some(from)) => Some((from, requested_s)),
            (TermType::Cnt, None) => Some((self.drive.joints(), requested_s)),
            (TermType::Fine, None) => None,
        }
    }

    fn motion_complete(&self, front: &Queued, target: &Joints) -> bool {
        match front.term_type {
            TermType::Fine => {
                self.drive.is_settled()
                    && max_abs_diff(&self.drive.joints(), target) <= FINE_IN_POSITION_RAD
            }
            TermType::Cnt => {
                let tolerance_rad = (f64::from(front.term_value.min(100)) / 100.0).to_radians();
                max_abs_diff(&self.drive.joints(), target) <= tolerance_rad.max(1e-9)
            }
        }
    }
}

/// A timed segment's duration: the requested time, or longer where a joint would exceed its
/// speed limit, and at least one tick.
fn stretched_duration_s(
    config: &ControllerConfig,
    from: &Joints,
    front: &Queued,
    requested_s: f64,
) -> f64 {
    let Plan::Joint { target, .. } = &front.plan else {
        return requested_s.max(TICK_S);
    };
    let feasible_s = (0..6)
        .map(|k| (target[k] - from[k]).abs() / config.limits.speed_rad_s[k])
        .fold(0.0, f64::max);
    requested_s.max(feasible_s).max(TICK_S)
}

/// Per-joint speeds for a synchronized joint move from `from` to `to`: every joint gets a speed
/// in proportion to its distance (so all arrive together), the slowest-to-arrive joint at its
/// limit times the speed fraction and the override.
fn synchronized_speeds(
    config: &ControllerConfig,
    override_scale: f64,
    from: &Joints,
    to: &Joints,
    speed: JointSpeed,
) -> Joints {
    let limits = &config.limits;
    let distance: Joints = [0, 1, 2, 3, 4, 5].map(|i| (to[i] - from[i]).abs());
    // Largest common rate k (1/s) such that speed_i = k * distance_i stays within limits.
    let mut k_max = f64::INFINITY;
    for (d, speed) in distance.iter().zip(&limits.speed_rad_s) {
        if *d > 0.0 {
            k_max = k_max.min(speed / d);
        }
    }
    if !k_max.is_finite() {
        return limits.speed_rad_s.map(|v| v * override_scale);
    }
    // Trapezoid with accel = speed / ramp: duration = 1 / k + ramp.
    let ramp_s = limits.speed_rad_s[0] / limits.accel_rad_s2[0];
    let k = match speed {
        JointSpeed::Fraction(f) => k_max * f,
        JointSpeed::Duration(t) => (1.0 / (t - ramp_s).max(1e-3)).min(k_max),
        JointSpeed::TcpMmS(v) => {
            let a = config.model.base_from_tcp(from, &config.tool);
            let b = config.model.base_from_tcp(to, &config.tool);
            let t = (b.translation.vector - a.translation.vector).norm() / v;
            (1.0 / (t - ramp_s).max(1e-3)).min(k_max)
        }
    } * override_scale;
    distance.map(|d| (k * d).max(1e-9))
}

fn path_ramp_s(cruise_s: f64) -> f64 {
    PATH_RAMP_S.min(cruise_s)
}

/// Progress `u` (0..1) along a path and its rate (1/s) at path time `t_s`: a trapezoid with
/// constant rate `1 / cruise_s` between ramps of [`path_ramp_s`]; it lasts `cruise_s + ramp`.
fn path_progress(cruise_s: f64, t_s: f64) -> (f64, f64) {
    let rate = 1.0 / cruise_s;
    let ramp = path_ramp_s(cruise_s);
    if t_s <= 0.0 {
        (0.0, 0.0)
    } else if t_s < ramp {
        (0.5 * rate * t_s * t_s / ramp, rate * t_s / ramp)
    } else if t_s < cruise_s {
        (rate * (t_s - 0.5 * ramp), rate)
    } else if t_s < cruise_s + ramp {
        let left = cruise_s + ramp - t_s;
        (1.0 - 0.5 * rate * left * left / ramp, rate * left / ramp)
    } else {
        (1.0, 0.0)
    }
}

/// Joint setpoint and joint velocity (rad, rad/s) at path time `t_s` along `waypoints`
/// (equally spaced in path progress), linear between waypoints.
fn path_setpoint(waypoints: &[Joints], cruise_s: f64, t_s: f64) -> (Joints, Joints) {
    let Some(first) = waypoints.first().copied() else {
        return ([0.0; 6], [0.0; 6]);
    };
    let segments = waypoints.len().saturating_sub(1);
    if segments == 0 {
        return (first, [0.0; 6]);
    }
    let (u, rate) = path_progress(cruise_s, t_s);
    let s = u * segments as f64;
    let i = (s.floor() as usize).min(segments - 1);
    let frac = s - i as f64;
    let (a, b) = (waypoints[i], waypoints[i + 1]);
    let position = if u >= 1.0 {
        b
    } else {
        [0, 1, 2, 3, 4, 5].map(|k| a[k] + (b[k] - a[k]) * frac)
    };
    let velocity = [0, 1, 2, 3, 4, 5].map(|k| (b[k] - a[k]) * segments as f64 * rate);
    (position, velocity)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::controller::KinematicArm;

    fn core() -> ControllerCore {
        let config = ControllerConfig::default();
        let drive = KinematicArm::new(config.limits.clone(), [0.0; 6]);
        let mut core = ControllerCore::new(config, Box::new(drive));
        let (reply, _) = core.handle_line(r#"{"Command":"FRC_Initialize"}"#, 0);
        assert_eq!(
            reply.and_then(|r| r.get("ErrorID").cloned()),
            Some(Value::from(0))
        );
        core
    }

    fn jrep(sequence_id: u32, j1_deg: f64, term: &str, term_value: u32) -> String {
        json!({
            "Instruction": "FRC_JointMotionJRep", "SequenceID": sequence_id,
            "JointAngle": {"J1": j1_deg, "J2": 0.0, "J3": 0.0, "J4": 0.0, "J5": 0.0, "J6": 0.0},
            "SpeedType": "Percent", "Speed": 100, "TermType": term, "TermValue": term_value
        })
        .to_string()
    }

    /// Run until `count` instructions completed; return the times at which J1 stood still
    /// strictly between the first motion and the last completion.
    fn run(core: &mut ControllerCore, count: usize) -> (Vec<f64>, f64) {
        let mut done = 0;
        let mut standstills = Vec::new();
        let mut moved = false;
        while done < count {
            done += core.tick().len();
            let v = core.velocities()[0];
            moved |= v != 0.0;
            if moved && v == 0.0 && done < count {
                standstills.push(core.sim_time_s());
            }
            assert!(core.sim_time_s() < 20.0, "stuck");
        }
        (standstills, core.sim_time_s())
    }

    #[test]
    fn cnt_blends_through_points_and_fine_stops_at_each() {
        let mut blended = core();
        for (k, j1) in [(1, 20.0), (2, 40.0), (3, 60.0)] {
            let term = if k == 3 { "FINE" } else { "CNT" };
            assert_eq!(blended.handle_line(&jrep(k, j1, term, 100), 0).0, None);
        }
        let (standstills, blended_s) = run(&mut blended, 3);
        assert!(standstills.is_empty(), "stood still at {standstills:?}");
        assert!((blended.joints()[0] - 60f64.to_radians()).abs() < 1e-12);

        let mut stopping = core();
        for (k, j1) in [(1, 20.0), (2, 40.0), (3, 60.0)] {
            assert_eq!(stopping.handle_line(&jrep(k, j1, "FINE", 0), 0).0, None);
        }
        let (standstills, fine_s) = run(&mut stopping, 3);
        assert!(!standstills.is_empty(), "FINE must stop at each point");
        assert!(fine_s > blended_s, "FINE {fine_s} s vs CNT {blended_s} s");
    }

    #[test]
    fn speed_percent_sets_the_duration() {
        // 60 deg of J1, accel = speed / 0.25 s: at 100 % (150 deg/s) 60/150 + 0.25 = 0.65 s,
        // at 50 % (75 deg/s) 60/75 + 0.25 = 1.05 s.
        let mut full = core();
        assert_eq!(full.handle_line(&jrep(1, 60.0, "FINE", 0), 0).0, None);
        let mut half = core();
        let line = jrep(1, 60.0, "FINE", 0).replace("\"Speed\":100", "\"Speed\":50");
        assert!(line.contains("\"Speed\":50"), "{line}");
        assert_eq!(half.handle_line(&line, 0).0, None);
        let (_, full_s) = run(&mut full, 1);
        let (_, half_s) = run(&mut half, 1);
        assert!((full_s - 0.65).abs() < 0.02, "{full_s}");
        assert!((half_s - 1.05).abs() < 0.02, "{half_s}");
    }

    /// A JRep with SpeedType mSec: 0.05 deg of J1 per point (a weld path's 0.5 mm step at
    /// 10 mm/s is of this size).
    fn jrep_ms(sequence_id: u32, j1_deg: f64, term: &str, duration_ms: f64) -> String {
        jrep(
            sequence_id,
            j1_deg,
            term,
            if term == "CNT" { 100 } else { 0 },
        )
        .replace("\"SpeedType\":\"Percent\"", "\"SpeedType\":\"mSec\"")
        .replace("\"Speed\":100", &format!("\"Speed\":{duration_ms}"))
    }

    #[test]
    fn a_stream_of_timed_points_takes_the_sum_of_their_times_at_constant_speed() {
        // 40 points of 0.05 deg, 50 ms each, the last FINE: 2.0 s at 1 deg/s, where the arm's
        // limit is 150 deg/s (a controller that ignored the times would take ~0.27 s).
        let mut core = core();
        let points = 40;
        for k in 1..=points {
            let term = if k == points { "FINE" } else { "CNT" };
            let line = jrep_ms(k, 0.05 * f64::from(k), term, 50.0);
            assert!(line.contains("\"SpeedType\":\"mSec\""), "{line}");
            let (reply, _) = core.handle_line(&line, 0);
            assert_eq!(reply, None, "{line}");
            // The client streams at most 8 in flight; let the queue drain a little.
            if core.queue.len() >= 8 {
                while core.tick().is_empty() {}
            }
        }
        let mut speeds_deg_s = Vec::new();
        let before_s = core.sim_time_s();
        while !core.queue.is_empty() {
            core.tick();
            speeds_deg_s.push(core.velocities()[0].to_degrees());
            assert!(core.sim_time_s() < 20.0, "stuck");
        }
        let total_s = core.sim_time_s();
        // The points' 2.0 s, then the FINE end settles (the drive stops within 80 ms).
        assert!(
            (2.0..2.1).contains(&total_s),
            "stream took {total_s} s, planned 2.0 s"
        );
        assert!((core.joints()[0].to_degrees() - 2.0).abs() < 1e-9);
        // Constant speed through the streamed points (the last one's settling aside).
        let cruise: Vec<f64> = speeds_deg_s[..speeds_deg_s.len() / 2].to_vec();
        assert!(before_s > 0.0);
        for v in cruise {
            assert!((v - 1.0).abs() < 1e-6, "J1 at {v} deg/s, planned 1 deg/s");
        }
    }

    #[test]
    fn a_timed_point_faster_than_the_joint_limits_is_stretched_to_them() {
        // 30 deg in 10 ms (3000 deg/s) against 150 deg/s: 0.2 s at the limit.
        let mut core = core();
        assert_eq!(core.handle_line(&jrep_ms(1, 30.0, "CNT", 10.0), 0).0, None);
        let (_, cnt_s) = run(&mut core, 1);
        assert!((cnt_s - 0.2).abs() < 0.01, "{cnt_s}");
    }

    #[test]
    fn abort_stops_drops_the_queue_and_requires_initialize() {
        let mut core = core();
        assert_eq!(core.handle_line(&jrep(1, 90.0, "FINE", 0), 0).0, None);
        for _ in 0..100 {
            core.tick();
        }
        let (reply, _) = core.handle_line(r#"{"Command":"FRC_Abort"}"#, 0);
        assert!(reply.is_some());
        for _ in 0..50 {
            assert!(
                core.tick().is_empty(),
                "an aborted instruction is not answered"
            );
        }
        assert!(core.velocities().iter().all(|v| *v == 0.0));
        assert!(core.joints()[0] < 90f64.to_radians());
        let (reply, _) = core.handle_line(&jrep(1, 10.0, "FINE", 0), 0);
        let error = reply.and_then(|r| r.get("ErrorID").cloned());
        assert_eq!(error, Some(Value::from(error_id::NOT_INITIALIZED)));
    }
}
