//! The twin's RMI server: TCP on 127.0.0.1, a startup port that answers FRC_Connect with the
//! session port, one session at a time, and a simulation thread that steps the
//! [`ControllerCore`] at 250 Hz of simulated time, `speedup` times faster than real time.
//! A client that disconnects mid-motion stops the arm; the next client is then accepted.

use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::json;

use super::core::{
    AdmittedInstruction, ControllerConfig, ControllerCore, ControllerEvent, InjectedFault,
    OutputWrite, ReplyObject,
};
use super::drive::{ArmDrive, TICK_S};
use crate::rmi::{
    Communication, FramingError, LineReader, Request, error_id, parse_request, reply_object,
    write_packet,
};
use crate::robot::Joints;

pub use crate::rmi::DEFAULT_STARTUP_PORT;

/// Settings of the server.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Startup port on 127.0.0.1 (0: any free port, for tests).
    pub startup_port: u16,
    /// Session port named in the FRC_Connect reply (0: any free port).
    pub session_port: u16,
    /// Simulated seconds per wall-clock second while the arm moves (1: real time;
    /// `f64::INFINITY`: as fast as the machine goes).
    pub speedup: f64,
    /// The controller itself.
    pub controller: ControllerConfig,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            startup_port: DEFAULT_STARTUP_PORT,
            session_port: DEFAULT_STARTUP_PORT + 1,
            speedup: 1.0,
            controller: ControllerConfig::default(),
        }
    }
}

impl ServerConfig {
    /// Ephemeral ports and the given speedup: for tests.
    pub fn ephemeral(speedup: f64) -> Self {
        Self {
            startup_port: 0,
            session_port: 0,
            speedup,
            controller: ControllerConfig::default(),
        }
    }
}

/// Why the server could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServerError {
    /// A port is taken. Fix: choose another with `--port`, or stop the other server.
    #[error("cannot listen on {addr}: {message}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The operating system's message.
        message: String,
    },
    /// The speedup is not a positive number. Fix: pass a number > 0 (or infinity).
    #[error("speedup {speedup} is not > 0")]
    BadSpeedup {
        /// The value given.
        speedup: f64,
    },
    /// A thread could not be started.
    #[error("cannot start the server's {which} thread: {message}")]
    Thread {
        /// Which thread.
        which: &'static str,
        /// The operating system's message.
        message: String,
    },
}

struct Shared {
    core: Mutex<ControllerCore>,
    writer: Mutex<Option<(u64, TcpStream)>>,
    generation: Mutex<u64>,
    session_active: AtomicBool,
    shutdown: AtomicBool,
}

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Shared {
    fn write(&self, generation: u64, reply: &ReplyObject) {
        let mut writer = lock(&self.writer);
        if let Some((current, stream)) = writer.as_mut()
            && *current == generation
        {
            // A failed write means the client is gone; the reader notices and stops the arm.
            let _ = write_packet(stream, reply);
        }
    }
}

/// A running twin controller. Dropping it stops its threads.
pub struct RmiServer {
    shared: Arc<Shared>,
    startup_addr: SocketAddr,
    session_addr: SocketAddr,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for RmiServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RmiServer")
            .field("startup_addr", &self.startup_addr)
            .field("session_addr", &self.session_addr)
            .finish_non_exhaustive()
    }
}

fn bind(port: u16) -> Result<TcpListener, ServerError> {
    let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    let listener = TcpListener::bind(addr).map_err(|e| ServerError::Bind {
        addr,
        message: e.to_string(),
    })?;
    listener
        .set_nonblocking(true)
        .map_err(|e| ServerError::Bind {
            addr,
            message: e.to_string(),
        })?;
    Ok(listener)
}

fn local_addr(listener: &TcpListener, port: u16) -> Result<SocketAddr, ServerError> {
    listener.local_addr().map_err(|e| ServerError::Bind {
        addr: SocketAddr::from((Ipv4Addr::LOCALHOST, port)),
        message: e.to_string(),
    })
}

impl RmiServer {
    /// Bind the ports and start the startup, session and simulation threads.
    pub fn start(config: ServerConfig, drive: Box<dyn ArmDrive>) -> Result<Self, ServerError> {
        if config.speedup.is_nan() || config.speedup <= 0.0 {
            return Err(ServerError::BadSpeedup {
                speedup: config.speedup,
            });
        }
        let startup = bind(config.startup_port)?;
        let session = bind(config.session_port)?;
        let startup_addr = local_addr(&startup, config.startup_port)?;
        let session_addr = local_addr(&session, config.session_port)?;
        let shared = Arc::new(Shared {
            core: Mutex::new(ControllerCore::new(config.controller.clone(), drive)),
            writer: Mutex::new(None),
            generation: Mutex::new(0),
            session_active: AtomicBool::new(false),
            shutdown: AtomicBool::new(false),
        });
        let spawn = |which: &'static str, body: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(format!("rmi-{which}"))
                .spawn(body)
                .map_err(|e| ServerError::Thread {
                    which,
                    message: e.to_string(),
                })
        };
        let mut threads = Vec::new();
        let s = Arc::clone(&shared);
        let session_port = session_addr.port();
        threads.push(spawn(
            "startup",
            Box::new(move || startup_loop(&s, &startup, session_port)),
        )?);
        let s = Arc::clone(&shared);
        threads.push(spawn(
            "session",
            Box::new(move || session_loop(&s, &session, session_port)),
        )?);
        let s = Arc::clone(&shared);
        let speedup = config.speedup;
        threads.push(spawn("sim", Box::new(move || sim_loop(&s, speedup)))?);
        Ok(Self {
            shared,
            startup_addr,
            session_addr,
            threads,
        })
    }

    /// The startup port's address (where clients send FRC_Connect).
    pub fn startup_addr(&self) -> SocketAddr {
        self.startup_addr
    }

    /// The session port's address.
    pub fn session_addr(&self) -> SocketAddr {
        self.session_addr
    }

    /// Measured joints, rad.
    pub fn joints(&self) -> Joints {
        lock(&self.shared.core).joints()
    }

    /// Measured joint speeds, rad/s.
    pub fn velocities(&self) -> Joints {
        lock(&self.shared.core).velocities()
    }

    /// Digital output `port` (the laser hangs on one).
    pub fn dout(&self, port: u32) -> bool {
        lock(&self.shared.core).dout(port)
    }

    /// Set digital input `port`.
    pub fn set_din(&self, port: u32, on: bool) {
        lock(&self.shared.core).set_din(port, on);
    }

    /// Simulated time, seconds.
    pub fn sim_time_s(&self) -> f64 {
        lock(&self.shared.core).sim_time_s()
    }

    /// Events so far, with simulated times.
    pub fn events(&self) -> Vec<(f64, ControllerEvent)> {
        lock(&self.shared.core).events().to_vec()
    }

    /// Every digital output written, oldest first, with simulated times.
    pub fn output_writes(&self) -> Vec<OutputWrite> {
        lock(&self.shared.core).output_writes().to_vec()
    }

    /// Every instruction admitted into the queue, oldest first, with simulated times.
    pub fn admitted_instructions(&self) -> Vec<AdmittedInstruction> {
        lock(&self.shared.core).admitted_instructions().to_vec()
    }

    /// Arm a one-shot fault on the controller (tests of a refusing controller).
    pub fn inject_fault(&self, fault: InjectedFault) {
        lock(&self.shared.core).inject_fault(fault);
    }

    /// Whether a client holds the session.
    pub fn session_active(&self) -> bool {
        self.shared.session_active.load(Ordering::SeqCst)
    }

    /// Run `f` on the controller while the simulation waits (the twin's own readings).
    pub fn with_core<R>(&self, f: impl FnOnce(&mut ControllerCore) -> R) -> R {
        f(&mut lock(&self.shared.core))
    }

    /// Stop the threads and close the ports.
    pub fn shutdown(mut self) {
        self.stop_threads();
    }

    fn stop_threads(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

impl Drop for RmiServer {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

fn prepare(stream: &TcpStream, read_timeout: Duration) -> bool {
    stream.set_nonblocking(false).is_ok()
        && stream.set_nodelay(true).is_ok()
        && stream.set_read_timeout(Some(read_timeout)).is_ok()
}

fn startup_loop(shared: &Shared, listener: &TcpListener, session_port: u16) {
    while !shared.shutdown.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => answer_startup(shared, stream, session_port),
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

fn answer_startup(shared: &Shared, mut stream: TcpStream, session_port: u16) {
    if !prepare(&stream, Duration::from_secs(2)) {
        return;
    }
    let Ok(read_half) = stream.try_clone() else {
        return;
    };
    let mut reader = LineReader::new(read_half);
    let reply = match reader.read_line() {
        Ok(Some(line)) => {
            let busy = shared.session_active.load(Ordering::SeqCst);
            startup_reply(&mut lock(&shared.core), &line, busy, session_port)
        }
        Ok(None) => return,
        Err(error) => Some(lock(&shared.core).framing_refusal(&error)),
    };
    match reply {
        Some(reply) => {
            let _ = write_packet(&mut stream, &reply);
        }
        // Accepted and never answered (`SecondConnect::Silent`): held open until the client
        // gives up, the session frees or the server stops.
        None => {
            while !shared.shutdown.load(Ordering::SeqCst)
                && shared.session_active.load(Ordering::SeqCst)
            {
                match reader.read_line() {
                    Ok(Some(_)) | Err(FramingError::Timeout) => {}
                    Ok(None) | Err(_) => return,
                }
            }
        }
    }
}

/// The startup port's answer to one line: FRC_Connect is answered with the session port;
/// while `session_busy` it is refused with BUSY or, as a real controller may do, never
/// answered (`None`), as the controller's [`SecondConnect`](super::SecondConnect) says; any
/// other packet is refused (the core logs every refusal). Shared by this server and
/// `geoloop serve`'s twin cell.
pub fn startup_reply(
    core: &mut ControllerCore,
    line: &str,
    session_busy: bool,
    session_port: u16,
) -> Option<ReplyObject> {
    let silent = core.behaviour().second_connect == super::SecondConnect::Silent;
    if session_busy
        && silent
        && matches!(
            parse_request(line),
            Ok(Request::Communication(Communication::Connect))
        )
    {
        return None;
    }
    let mut refuse = |code: u32, text: String| {
        core.refuse_line("Communication", "FRC_Connect", code, text, line)
            .0
    };
    Some(match parse_request(line) {
        Ok(Request::Communication(Communication::Connect)) if session_busy => refuse(
            error_id::BUSY,
            "another client holds the session; try again later".into(),
        ),
        Ok(Request::Communication(Communication::Connect)) => reply_object(
            "Communication",
            "FRC_Connect",
            0,
            json!({"PortNumber": session_port, "MajorVersion": 1, "MinorVersion": 0}),
        ),
        Ok(_) => refuse(
            error_id::UNKNOWN_PACKET,
            "the startup port only answers FRC_Connect".into(),
        ),
        Err(error) => refuse(error.error_id(), error.to_string()),
    })
}

fn session_loop(shared: &Shared, listener: &TcpListener, session_port: u16) {
    while !shared.shutdown.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => serve_session(shared, stream, session_port),
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

fn serve_session(shared: &Shared, stream: TcpStream, session_port: u16) {
    if !prepare(&stream, Duration::from_millis(20)) {
        return;
    }
    let (Ok(write_half), Ok(read_half)) = (stream.try_clone(), stream.try_clone()) else {
        return;
    };
    let generation = {
        let mut generation = lock(&shared.generation);
        *generation += 1;
        *generation
    };
    *lock(&shared.writer) = Some((generation, write_half));
    shared.session_active.store(true, Ordering::SeqCst);
    lock(&shared.core).session_opened();
    let mut reader = LineReader::new(read_half);
    loop {
        match reader.read_line() {
            Ok(Some(line)) => {
                let (reply, disconnect, unsolicited) = {
                    let mut core = lock(&shared.core);
                    let (reply, disconnect) = core.handle_line(&line, session_port);
                    (reply, disconnect, core.take_unsolicited())
                };
                for packet in &unsolicited {
                    shared.write(generation, packet);
                }
                if disconnect {
                    // The session is free before FRC_Disconnect's reply goes out: a client that
                    // connects again on that reply must not find it held.
                    shared.session_active.store(false, Ordering::SeqCst);
                }
                if let Some(reply) = reply {
                    shared.write(generation, &reply);
                }
                if disconnect {
                    break;
                }
            }
            Ok(None) => {
                lock(&shared.core).client_lost();
                break;
            }
            Err(FramingError::Timeout) => {
                if shared.shutdown.load(Ordering::SeqCst) {
                    break;
                }
            }
            Err(error @ (FramingError::TooLong { .. } | FramingError::NotUtf8 { .. })) => {
                let reply = lock(&shared.core).framing_refusal(&error);
                shared.write(generation, &reply);
            }
            Err(FramingError::ClosedMidLine { .. } | FramingError::Io { .. }) => {
                lock(&shared.core).client_lost();
                break;
            }
        }
    }
    *lock(&shared.writer) = None;
    let _ = stream.shutdown(std::net::Shutdown::Both);
    shared.session_active.store(false, Ordering::SeqCst);
}

fn sim_loop(shared: &Shared, speedup: f64) {
    let mut next_wall = Instant::now();
    while !shared.shutdown.load(Ordering::SeqCst) {
        let (replies, busy) = {
            let mut core = lock(&shared.core);
            let replies = core.tick();
            (replies, core.is_busy())
        };
        if !replies.is_empty() {
            let generation = *lock(&shared.generation);
            for reply in &replies {
                shared.write(generation, reply);
            }
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(1));
            next_wall = Instant::now();
            continue;
        }
        if speedup.is_finite() {
            next_wall +=
                Duration::try_from_secs_f64(TICK_S / speedup).unwrap_or(Duration::from_secs(1));
            let now = Instant::now();
            if next_wall > now {
                std::thread::sleep(next_wall - now);
            } else if now - next_wall > Duration::from_millis(100) {
                next_wall = now;
            }
        }
    }
}
