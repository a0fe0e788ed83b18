//! The controller's packets: a request line parsed (or refused with the ErrorID of what was
//! wrong), an injected fault applied, FRC_Connect and FRC_Disconnect answered, each command
//! answered at once, and each instruction admitted into the queue (answered when it completes)
//! or refused. A refusal is logged, kept for FRC_ReadError and answered with its ErrorText.

use serde_json::{Value, json};

use super::{
    ControllerCore, ControllerEvent, FaultAction, OutputWrite, Plan, Refusal, ReplyObject, refuse,
};
use crate::rmi::{
    Command, Communication, Configuration, FramingError, JointAngle, OnOff, ParseError, Position,
    Request, Status, error_id, parse_request, reply_object,
};
use crate::robot::XyzWpr;

/// A command's reply with ErrorID 0.
fn ok(name: &str, extra: Value) -> ReplyObject {
    reply_object("Command", name, 0, extra)
}

impl ControllerCore {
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

    /// Refuses a packet: the refusal logged (the refusal log, FRC_ReadError, the events) and
    /// answered with its ErrorID and ErrorText (and the SequenceID of an instruction).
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
            Err(error) => return (Some(self.parse_refusal(&error, line)), false),
        };
        if let Some(action) = self.take_fault(line) {
            return self.fault_reply(action, &request, line);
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

    /// The refusal of a line that does not parse, under the packet's name where it has one.
    fn parse_refusal(&mut self, error: &ParseError, line: &str) -> ReplyObject {
        let code = error.error_id();
        let (family, name, sequence_id) = match error {
            ParseError::Garbled { .. } => {
                ("Communication".to_string(), "FRC_Unknown".to_string(), None)
            }
            ParseError::UnknownPacket { family, name } => {
                if family == "none" {
                    ("Communication".to_string(), "FRC_Unknown".to_string(), None)
                } else {
                    (family.clone(), name.clone(), None)
                }
            }
            ParseError::BadField {
                family,
                name,
                sequence_id,
                ..
            } => (family.clone(), name.clone(), *sequence_id),
        };
        self.refused(
            &family,
            &name,
            sequence_id,
            refuse(code, error.to_string()),
            line,
        )
    }

    /// What an injected fault does to the packet it caught: a refusal, or the connection
    /// dropped.
    fn fault_reply(
        &mut self,
        action: FaultAction,
        request: &Request,
        line: &str,
    ) -> (Option<ReplyObject>, bool) {
        let (family, name, sequence_id) = match request {
            Request::Communication(_) => ("Communication", "FRC_Unknown", None),
            Request::Command(_) => ("Command", "FRC_Unknown", None),
            Request::Instruction(i) => ("Instruction", i.name(), Some(i.sequence_id())),
        };
        let name = self.fault_name(line).unwrap_or_else(|| name.to_string());
        match action {
            FaultAction::Refuse { error_id, text } => (
                Some(self.refused(family, &name, sequence_id, refuse(error_id, text), line)),
                false,
            ),
            FaultAction::DropConnection => {
                self.halt(ControllerEvent::ClientLost);
                (None, true)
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

    /// Answers a command at once.
    fn command(&mut self, command: Command, line: &str) -> ReplyObject {
        match command {
            Command::Initialize { group_mask } => self.initialize(group_mask, line),
            Command::Abort => {
                self.halt(ControllerEvent::Aborted);
                ok("FRC_Abort", json!({}))
            }
            Command::Reset => {
                self.errors.clear();
                ok("FRC_Reset", json!({}))
            }
            Command::Pause => self.pause(),
            Command::Continue => self.resume(),
            Command::GetStatus => self.status(),
            Command::ReadError { count } => self.read_error(count),
            Command::ReadJointAngles { group } => self.read_joint_angles(group),
            Command::ReadCartesianPosition { group } => self.read_cartesian_position(group),
            Command::SetOverRide { value } => self.set_override(value, line),
            Command::WriteDout {
                port_number,
                port_value,
            } => self.write_dout(port_number, port_value, line),
            Command::ReadDin { port_number } => self.read_din(port_number, line),
            Command::GetUFrameUTool { group } => ok(
                "FRC_GetUFrameUTool",
                json!({"UFrameNumber": self.uframe, "UToolNumber": self.utool, "Group": group}),
            ),
            Command::SetUFrameUTool {
                uframe_number,
                utool_number,
                ..
            } => self.set_uframe_utool(uframe_number, utool_number, line),
        }
    }

    /// FRC_Initialize: refused while instructions are in flight; the next SequenceID is 1.
    fn initialize(&mut self, group_mask: u32, line: &str) -> ReplyObject {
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

    /// FRC_Pause: a path slows to a hold along itself, other motion stops.
    fn pause(&mut self) -> ReplyObject {
        if !self.paused {
            self.paused = true;
            // A path slows to a hold along itself (feed ramps to 0); other motion stops.
            let along_itself = match self.queue.front() {
                Some(front) => {
                    matches!(front.plan, Plan::Path { .. }) || self.timed_segment(front).is_some()
                }
                None => false,
            };
            if !along_itself {
                self.drive.stop();
            }
        }
        ok("FRC_Pause", json!({}))
    }

    /// FRC_Continue: the held motion resumes.
    fn resume(&mut self) -> ReplyObject {
        if self.paused {
            self.paused = false;
            if let Some(running) = self.running.as_mut() {
                running.started = false;
            }
        }
        ok("FRC_Continue", json!({}))
    }

    /// FRC_GetStatus.
    fn status(&self) -> ReplyObject {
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

    /// FRC_ReadError: the last `count` refusals, newest first.
    fn read_error(&self, count: u32) -> ReplyObject {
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

    /// FRC_ReadJointAngles: the measured joints.
    fn read_joint_angles(&self, group: u32) -> ReplyObject {
        let angles = JointAngle::from_joints(&self.drive.joints());
        ok(
            "FRC_ReadJointAngles",
            json!({"TimeTag": (self.sim_time_s * 1000.0).round() as u64, "JointAngle": angles, "Group": group}),
        )
    }

    /// FRC_ReadCartesianPosition: the tool pose of the measured joints in the reading model.
    fn read_cartesian_position(&self, group: u32) -> ReplyObject {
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

    /// FRC_SetOverRide: the speed override, 1..100 percent.
    fn set_override(&mut self, value: u32, line: &str) -> ReplyObject {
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

    /// FRC_WriteDOUT: a digital output written (and logged).
    fn write_dout(&mut self, port_number: u32, port_value: OnOff, line: &str) -> ReplyObject {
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

    /// FRC_ReadDIN: a digital input.
    fn read_din(&mut self, port_number: u32, line: &str) -> ReplyObject {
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

    /// FRC_SetUFrameUTool: the frame numbers, stored and reported.
    fn set_uframe_utool(
        &mut self,
        uframe_number: u32,
        utool_number: u32,
        line: &str,
    ) -> ReplyObject {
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
