//! The whole twin cell in a process of its own (`geoloop serve SCENE`, DESIGN section 9): one
//! [`SimCell`] (world, wgpu renderer, rapier arm, its lock-step controller) reachable only
//! through the protocols a real cell offers, so that a planner in another process
//! (`FanucCell` with `HttpCameraSource`s) gets the figures the in-process run gets.
//!
//! | file | what |
//! |---|---|
//! | `rmi_bridge.rs` | the RMI startup and session ports, bridged to the controller's lock-step session |
//! | `cameras.rs` | `GET` / `HEAD /camera/<i>.png` with `tiny_http` |
//! | `faults.rs` | [`CellFault`]: faults in the middle of a run (`--fault`: a dropped connection, a motion alarm, an E-stop or a speed override change with the torch on, a slow abort, a second connect never answered, cameras that go down, change size or are knocked on their mounts) |
//! | `crate::sim::truth::tracker` | the report: the run judged from the arm's true motion and the torch alone |
//!
//! Everything runs on the caller's thread, in one loop ([`CellServer::serve`]): accept and
//! answer the RMI ports, hand the session's lines to the controller and write every reply
//! that is ready, answer the camera requests waiting, and only then, when the client waits,
//! advance time.
//!
//! Time: as in-process, simulated time advances only while the client waits for a motion
//! reply. The controller is ticked (250 Hz, the rapier arm stepped with it) only when
//! instructions are in flight and either the client has sent nothing for [`DEFAULT_QUIET`] of
//! wall time (a client sends the instructions of a phase, or its next one after a reply,
//! within microseconds, so it keeps its 8 in flight as it does in-process) or 8 are in flight
//! (the controller takes no more, so the client can only wait); and then only until an
//! instruction completes. While the client captures frames, plans or sleeps, the arm is frozen where it
//! is; the wall clock never enters the simulation, so a run gives the figures of the same run
//! in-process whatever the machines' load.
//!
//! A dropped client connection stops the arm and brings it to rest, as the lock-step
//! transport's drop does. When a session ends (FRC_Disconnect or dropped), the report (if
//! asked for) is written: [`crate::sim::truth::tracker`] on the torch-on samples of the
//! session.
//!
//! Faults ([`CellServerConfig::faults`]) take effect where a real cell's would: the RMI
//! session's lines (the trace faults and the slow abort, in `rmi_bridge.rs`), the startup
//! port (the silent second connect), the controller's settings (both of these set on bind)
//! and the camera requests (the frame faults, in `cameras.rs`); each time one takes effect it
//! is told to the caller as a [`ServerEvent::Fault`].

mod cameras;
mod faults;
mod rmi_bridge;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::plan::Strategy;
use crate::sim::SimCell;
use crate::sim::controller::{DEFAULT_STARTUP_PORT, SecondConnect};
use crate::sim::truth::tracker::{TorchTracker, judge, report_json, write_json_atomically};

pub use cameras::{camera_of_path, camera_path};
pub use faults::{
    ALARM_ERROR_ID, ALARM_TEXT, BUMP_SHIFT_DIRECTION, BUMP_SHIFT_MM, BUMP_TURN_AXIS, BUMP_TURN_DEG,
    CellFault, DEFAULT_SLOW_ABORT_S, DEFAULT_TRACE_MOTION, FAULT_FORMS, FaultHit, FaultParseError,
    calibration_frames, camera_bump_at, check_faults,
};
pub use rmi_bridge::SessionEnd;

/// How long the client must have sent nothing, with instructions in flight, before time
/// advances (wall time).
pub const DEFAULT_QUIET: Duration = Duration::from_millis(30);

/// Simulated time one advance may run without an instruction completing, before the loop
/// looks at its sockets again.
const ADVANCE_CHUNK: Duration = Duration::from_millis(250);

/// How often [`CellServer::serve`] hands its caller a [`ServerEvent::Poll`] (wall time).
const POLL_EVENT_EVERY: Duration = Duration::from_millis(10);

/// Settings of the server beyond the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellServerConfig {
    /// RMI startup port on 127.0.0.1; the session port is the next one. 0: free ports.
    pub rmi_port: u16,
    /// The cameras' HTTP port on 127.0.0.1 (0: a free one).
    pub http_port: u16,
    /// Where to write the report when a session ends (`None`: no report).
    pub report: Option<PathBuf>,
    /// The strategy the report's ideal path is mapped with.
    pub strategy: Strategy,
    /// See [`DEFAULT_QUIET`].
    pub quiet: Duration,
    /// Faults to raise in the middle of a run, each once (at most one of each kind).
    pub faults: Vec<CellFault>,
}

impl Default for CellServerConfig {
    fn default() -> Self {
        Self {
            rmi_port: DEFAULT_STARTUP_PORT,
            http_port: 8080,
            report: None,
            strategy: Strategy::Paper,
            quiet: DEFAULT_QUIET,
            faults: Vec::new(),
        }
    }
}

/// Why the server could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CellServerError {
    /// A port is taken (or not allowed): choose another (`--port`, `--http-port`; 0 picks a
    /// free one) or stop the other server.
    #[error("cannot listen for {what} on {addr}: {message}")]
    Bind {
        what: &'static str,
        addr: SocketAddr,
        message: String,
    },
    /// The startup port is the last one, so there is no session port after it: choose a
    /// lower one.
    #[error("RMI startup port {port}: the session port {port} + 1 does not exist")]
    NoSessionPort { port: u16 },
    /// A kind of fault was given twice (give each kind once, with one count), or a fault
    /// names a camera the scene does not have.
    #[error("{detail}")]
    Faults { detail: String },
}

/// The report written at the end of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOutcome {
    pub file: PathBuf,
    /// "ok: closure gap ..., trace error ..." or "failed: why".
    pub summary: String,
    /// Whether the file was written (the operating system's message if not).
    pub written: Result<(), String>,
}

/// What the server tells its caller.
#[derive(Debug, Clone, PartialEq)]
pub enum ServerEvent {
    /// About every 10 ms of wall time: the caller may look at the cell (logs) or stop.
    Poll,
    /// A client opened the RMI session.
    SessionOpened { peer: SocketAddr },
    /// The controller handled one line of the session: its logs (events, output writes,
    /// admitted instructions) may have grown, and a caller that follows them after each such
    /// event prints them in the order they happened.
    LineHandled,
    /// The session ended; the report, when one is written.
    SessionEnded {
        end: SessionEnd,
        report: Option<ReportOutcome>,
    },
    /// A camera answered a GET with a frame: the frame's index (its sensor-noise seed) and
    /// the size sent.
    FrameServed {
        camera: usize,
        frame_index: u64,
        size_px: (u32, u32),
    },
    /// A fault of [`CellServerConfig::faults`] takes effect: a trace fault is told before
    /// the line it hits is handled (and before the session's end it causes), a frame fault
    /// after the frame it counted last.
    Fault(FaultHit),
}

/// A twin cell serving RMI and HTTP cameras on loopback.
pub struct CellServer {
    cell: SimCell,
    config: CellServerConfig,
    rmi: rmi_bridge::RmiBridge,
    cameras: cameras::CameraServer,
    tracker: TorchTracker,
}

impl std::fmt::Debug for CellServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CellServer")
            .field("cell", &self.cell)
            .field("rmi", &self.rmi.startup_addr())
            .field("http", &self.cameras.addr())
            .finish_non_exhaustive()
    }
}

impl CellServer {
    /// Binds the ports (the cell must not be connected: its controller's session is the
    /// server's to open).
    pub fn bind(cell: SimCell, config: CellServerConfig) -> Result<Self, CellServerError> {
        check_faults(&config.faults).map_err(|detail| CellServerError::Faults { detail })?;
        let scene = cell.scene();
        let camera_count = scene.cameras.len();
        for fault in &config.faults {
            if let CellFault::CameraBump { camera, .. } = *fault
                && camera >= camera_count
            {
                return Err(CellServerError::Faults {
                    detail: format!(
                        "--fault {fault}: camera {camera} does not exist in {}: it has cameras 0..{camera_count}",
                        scene.file.display()
                    ),
                });
            }
        }
        let poses = scene.job.calibration.as_ref().map_or(0, |c| c.poses);
        let calibration_frames = calibration_frames(camera_count, poses, scene.job.laser_frames);
        cell.controller().with_core(|core| {
            let mut behaviour = *core.behaviour();
            for fault in &config.faults {
                if let Some(reply_s) = fault.slow_abort_s() {
                    behaviour.abort_reply_s = reply_s;
                }
                if *fault == CellFault::SilentSecondConnect {
                    behaviour.second_connect = SecondConnect::Silent;
                }
            }
            core.set_behaviour(behaviour);
        });
        let rmi =
            rmi_bridge::RmiBridge::bind(config.rmi_port, cell.process_dout(), &config.faults)?;
        let cameras =
            cameras::CameraServer::bind(config.http_port, &config.faults, calibration_frames)?;
        let tracker = TorchTracker::new(cell.process_dout(), cell.truth().tool.flange_from_tcp);
        Ok(Self {
            cell,
            config,
            rmi,
            cameras,
            tracker,
        })
    }

    /// The RMI startup port's address (where clients send FRC_Connect).
    pub fn rmi_addr(&self) -> SocketAddr {
        self.rmi.startup_addr()
    }

    /// The RMI session port's address.
    pub fn session_addr(&self) -> SocketAddr {
        self.rmi.session_addr()
    }

    /// One snapshot URL per camera, in order.
    pub fn camera_urls(&self) -> Vec<String> {
        let count = self.cell.scene().cameras.len();
        (0..count)
            .map(|i| format!("http://{}{}", self.cameras.addr(), camera_path(i)))
            .collect()
    }

    /// The cell (its controller's logs, its ground truth).
    pub fn cell(&self) -> &SimCell {
        &self.cell
    }

    /// Serves until `on_event` returns false (it sees every event, and a
    /// [`ServerEvent::Poll`] about every 10 ms).
    pub fn serve(&mut self, mut on_event: impl FnMut(&SimCell, &ServerEvent) -> bool) {
        let mut last_poll = Instant::now();
        loop {
            let mut go_on = true;
            let (busy, events) = self.step(&mut |cell, event| go_on &= on_event(cell, event));
            if !go_on {
                return;
            }
            for event in &events {
                if !on_event(&self.cell, event) {
                    return;
                }
            }
            if last_poll.elapsed() >= POLL_EVENT_EVERY {
                last_poll = Instant::now();
                if !on_event(&self.cell, &ServerEvent::Poll) {
                    return;
                }
            }
            if !busy {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    /// One round of the loop: whether anything happened, and the events left to tell (those
    /// that must be told as they happen go to `now`).
    fn step(&mut self, now: &mut dyn FnMut(&SimCell, &ServerEvent)) -> (bool, Vec<ServerEvent>) {
        let controller = self.cell.controller().clone();
        let cell = &self.cell;
        let mut activity = self.rmi.poll(&controller, &mut |note| match note {
            rmi_bridge::Note::Opened(peer) => now(cell, &ServerEvent::SessionOpened { peer }),
            rmi_bridge::Note::Line => now(cell, &ServerEvent::LineHandled),
            rmi_bridge::Note::Fault(hit) => now(cell, &ServerEvent::Fault(hit)),
        });
        if activity.opened.is_some() {
            // A fresh recording of the true motion for this session.
            drop(self.cell.take_arm_samples());
            self.tracker.clear();
        }
        let answered = self.cameras.poll(&mut self.cell);
        if answered == 0 && self.rmi.client_waits(&controller, self.config.quiet) {
            activity.merge(self.rmi.advance(&controller, ADVANCE_CHUNK));
            self.absorb();
        }
        let mut events = self.cameras.take_events();
        if let Some(end) = activity.ended {
            self.absorb();
            let report = self.write_report();
            events.push(ServerEvent::SessionEnded { end, report });
        }
        (activity.busy || answered > 0, events)
    }

    /// Takes the arm's samples since the last call into the tracker.
    fn absorb(&mut self) {
        let samples = self.cell.take_arm_samples();
        if !samples.is_empty() {
            self.tracker.absorb(&samples, &self.cell.output_writes());
        }
    }

    fn write_report(&self) -> Option<ReportOutcome> {
        let file = self.config.report.clone()?;
        let scene = self.cell.scene();
        let judged = judge(scene, self.config.strategy, &self.tracker);
        let summary = match &judged {
            Ok(e) => format!(
                "ok: closure gap {:.4} mm, trace error {} over {} torch-on samples",
                e.closure_gap_mm,
                e.trace_error_mm
                    .map_or("n/a".to_string(), |t| format!("{t:.4} mm")),
                self.tracker.trace().len()
            ),
            Err(error) => format!("failed: {error}"),
        };
        let value = report_json(
            scene,
            self.config.strategy,
            self.tracker.trace().len(),
            &judged,
        );
        let written = write_json_atomically(&file, &value)
            .map_err(|e| format!("cannot write {}: {e}", file.display()));
        Some(ReportOutcome {
            file,
            summary,
            written,
        })
    }
}
