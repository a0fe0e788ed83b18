//! The twin's controller in lock-step with its client: the in-process twin (`SimCell`) talks to
//! its [`ControllerCore`] through an [`RmiTransport`] that hands each packet line straight to
//! the core and advances simulated time only while the client waits for a reply. Nothing runs
//! on a thread of its own and nothing reads the wall clock, so the same scene and seeds give
//! the same motion, samples and figures whatever the machine's load (DESIGN section 9).
//! `geoloop serve` bridges a TCP session to the same transport (`sim::cell_server`), so a
//! client in another process drives the twin in the same lock-step; the threaded TCP server
//! ([`super::RmiServer`], real time or faster) stays for tests of RMI clients.
//!
//! Time: a read that finds no reply queued ticks the core (250 Hz) until an instruction
//! completes, the controller has nothing left to do (the read times out at once), or the
//! client's timeout has passed in simulated time. While the client captures frames or plans,
//! the arm is frozen where it is. When the session ends (FRC_Disconnect, a dropped connection,
//! the client dropped, the controller shut down) the arm is stepped until it is at rest, as a
//! real arm brakes to a stop on its own.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use super::core::{
    AdmittedInstruction, ControllerConfig, ControllerCore, ControllerEvent, InjectedFault,
    OutputWrite, ReplyObject,
};
use super::drive::{ArmDrive, TICK_S};
use super::server::DEFAULT_STARTUP_PORT;
use crate::rmi::{FramingError, MAX_LINE_BYTES, RmiTransport};

/// Longest the arm is stepped to come to rest after its session ends, simulated seconds.
pub const SETTLE_LIMIT_S: f64 = 10.0;

#[derive(Debug)]
struct Shared {
    core: Mutex<ControllerCore>,
    /// The controller was shut down (a simulated controller fault): nothing answers.
    down: AtomicBool,
    /// A client holds the session.
    session_open: AtomicBool,
}

fn lock(shared: &Shared) -> MutexGuard<'_, ControllerCore> {
    shared
        .core
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Steps the arm until it is at rest and nothing is queued (bounded by [`SETTLE_LIMIT_S`]).
fn settle(core: &mut ControllerCore) {
    let limit = (SETTLE_LIMIT_S / TICK_S).ceil() as usize;
    for _ in 0..limit {
        if !core.is_busy() {
            return;
        }
        core.tick();
    }
}

/// The twin's controller without sockets or threads.
#[derive(Debug, Clone)]
pub struct LockstepController {
    shared: Arc<Shared>,
}

/// Why a lock-step session could not open.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LockstepError {
    /// The controller was shut down: build a new twin.
    #[error("the twin's controller is down")]
    Down,
    /// Another client holds the session: disconnect it first.
    #[error("another client holds the twin controller's session")]
    Busy,
}

impl LockstepController {
    /// A controller driving `drive`, at simulated time 0, with no session open.
    pub fn new(config: ControllerConfig, drive: Box<dyn ArmDrive>) -> Self {
        Self {
            shared: Arc::new(Shared {
                core: Mutex::new(ControllerCore::new(config, drive)),
                down: AtomicBool::new(false),
                session_open: AtomicBool::new(false),
            }),
        }
    }

    /// Opens the session (what FRC_Connect on the startup port does over TCP).
    pub fn open_session(&self) -> Result<LockstepTransport, LockstepError> {
        if self.shared.down.load(Ordering::SeqCst) {
            return Err(LockstepError::Down);
        }
        if self.shared.session_open.swap(true, Ordering::SeqCst) {
            return Err(LockstepError::Busy);
        }
        lock(&self.shared).session_opened();
        Ok(LockstepTransport {
            shared: Arc::clone(&self.shared),
            replies: VecDeque::new(),
            closed: false,
        })
    }

    /// Whether the controller was shut down.
    pub fn is_down(&self) -> bool {
        self.shared.down.load(Ordering::SeqCst)
    }

    /// Simulates a controller fault: the open session is closed (the arm stops and comes to
    /// rest) and nothing answers any more.
    pub fn shut_down(&self) {
        if !self.shared.down.swap(true, Ordering::SeqCst) {
            let mut core = lock(&self.shared);
            if self.shared.session_open.load(Ordering::SeqCst) {
                core.client_lost();
            }
            settle(&mut core);
        }
    }

    /// Digital output `port`.
    pub fn dout(&self, port: u32) -> bool {
        lock(&self.shared).dout(port)
    }

    /// Simulated time, seconds.
    pub fn sim_time_s(&self) -> f64 {
        lock(&self.shared).sim_time_s()
    }

    /// Events so far, with simulated times.
    pub fn events(&self) -> Vec<(f64, ControllerEvent)> {
        lock(&self.shared).events().to_vec()
    }

    /// Every digital output written, oldest first, with simulated times.
    pub fn output_writes(&self) -> Vec<OutputWrite> {
        lock(&self.shared).output_writes().to_vec()
    }

    /// Every instruction admitted into the queue, oldest first, with simulated times.
    pub fn admitted_instructions(&self) -> Vec<AdmittedInstruction> {
        lock(&self.shared).admitted_instructions().to_vec()
    }

    /// Arm a one-shot fault on the controller.
    pub fn inject_fault(&self, fault: InjectedFault) {
        lock(&self.shared).inject_fault(fault);
    }

    /// Run `f` on the controller.
    pub fn with_core<R>(&self, f: impl FnOnce(&mut ControllerCore) -> R) -> R {
        f(&mut lock(&self.shared))
    }
}

/// The client's end of a lock-step session.
#[derive(Debug)]
pub struct LockstepTransport {
    shared: Arc<Shared>,
    replies: VecDeque<String>,
    closed: bool,
}

impl LockstepTransport {
    fn queue(&mut self, reply: &ReplyObject) {
        // A map of JSON values always serializes.
        if let Ok(line) = serde_json::to_string(reply) {
            self.replies.push_back(line);
        }
    }

    /// The session ended: the arm is brought to rest and the session freed.
    fn close(&mut self, core: &mut ControllerCore, lost: bool) {
        if !self.closed {
            self.closed = true;
            if lost {
                core.client_lost();
            }
            settle(core);
            self.shared.session_open.store(false, Ordering::SeqCst);
        }
    }

    fn down(&self) -> bool {
        self.shared.down.load(Ordering::SeqCst)
    }

    /// The next reply already queued (or a packet the controller sent on its own since),
    /// without ticking the core (time does not advance): what a bridge to a socket writes out
    /// before it decides whether the client is waiting.
    pub fn ready_line(&mut self) -> Option<String> {
        if self.replies.is_empty() && !self.closed {
            let shared = Arc::clone(&self.shared);
            for packet in lock(&shared).take_unsolicited() {
                self.queue(&packet);
            }
        }
        self.replies.pop_front()
    }

    /// Whether the session is still open (not ended by FRC_Disconnect, nor the controller
    /// shut down).
    pub fn is_open(&self) -> bool {
        !self.closed && !self.down()
    }
}

impl RmiTransport for LockstepTransport {
    fn send_line(&mut self, line: &[u8]) -> std::io::Result<()> {
        if self.closed || self.down() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::BrokenPipe,
                "the twin controller's session is closed",
            ));
        }
        let shared = Arc::clone(&self.shared);
        let mut core = lock(&shared);
        for raw in line.split(|&b| b == b'\n') {
            let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
            if raw.is_empty() {
                continue;
            }
            let text = if raw.len() > MAX_LINE_BYTES {
                Err(FramingError::TooLong {
                    max_bytes: MAX_LINE_BYTES,
                })
            } else {
                std::str::from_utf8(raw).map_err(|_| FramingError::NotUtf8 { bytes: raw.len() })
            };
            match text {
                Ok(text) => {
                    // What the controller sent on its own comes before the line's reply.
                    for packet in core.take_unsolicited() {
                        self.queue(&packet);
                    }
                    let (reply, disconnect) = core.handle_line(text, DEFAULT_STARTUP_PORT + 1);
                    if let Some(reply) = reply {
                        self.queue(&reply);
                    }
                    for packet in core.take_unsolicited() {
                        self.queue(&packet);
                    }
                    if disconnect {
                        // The controller already stopped the arm (FRC_Disconnect or a dropped
                        // connection).
                        self.close(&mut core, false);
                        break;
                    }
                }
                Err(error) => {
                    let reply = core.framing_refusal(&error);
                    self.queue(&reply);
                }
            }
        }
        Ok(())
    }

    fn read_line(&mut self, timeout: Duration) -> Result<Option<String>, FramingError> {
        if let Some(line) = self.replies.pop_front() {
            return Ok(Some(line));
        }
        if self.closed || self.down() {
            return Ok(None);
        }
        let shared = Arc::clone(&self.shared);
        let mut core = lock(&shared);
        for packet in core.take_unsolicited() {
            self.queue(&packet);
        }
        if let Some(line) = self.replies.pop_front() {
            return Ok(Some(line));
        }
        let ticks = (timeout.as_secs_f64() / TICK_S).ceil().max(1.0) as u64;
        for _ in 0..ticks {
            if !core.is_busy() {
                break;
            }
            let replies = core.tick();
            if !replies.is_empty() {
                for reply in &replies {
                    self.queue(reply);
                }
                break;
            }
        }
        match self.replies.pop_front() {
            Some(line) => Ok(Some(line)),
            None => Err(FramingError::Timeout),
        }
    }
}

impl Drop for LockstepTransport {
    fn drop(&mut self) {
        if !self.closed && !self.down() {
            let shared = Arc::clone(&self.shared);
            let mut core = lock(&shared);
            self.close(&mut core, true);
        }
    }
}

impl crate::rmi::RmiConnector for LockstepController {
    fn open(
        &mut self,
        config: &crate::rmi::ClientConfig,
    ) -> Result<crate::rmi::RmiClient, crate::rmi::RmiError> {
        match self.open_session() {
            Ok(transport) => Ok(crate::rmi::RmiClient::over(Box::new(transport), *config)),
            Err(LockstepError::Down) => Err(crate::rmi::RmiError::Closed {
                during: "opening the session: the twin's controller is down".into(),
            }),
            Err(LockstepError::Busy) => Err(crate::rmi::RmiError::Refused {
                packet: "FRC_Connect".into(),
                error_id: crate::rmi::error_id::BUSY,
                text: "another client holds the session; try again later".into(),
            }),
        }
    }

    fn describe(&self) -> String {
        "the in-process twin's controller".into()
    }
}
