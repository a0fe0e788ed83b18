//! The session's byte pipe behind [`super::RmiClient`]: lines out, lines in. A real controller
//! (and `geoloop serve`) is reached over TCP ([`TcpTransport`]); the in-process twin answers
//! through a transport of its own that steps its controller on simulated time in lock-step
//! with the client (`sim::controller::LockstepController`), so the same client code, and the
//! same packets, drive both.

use std::net::TcpStream;
use std::time::Duration;

use super::framing::{FramingError, LineReader};

/// One open RMI session: send a packet line, read the next reply line.
pub trait RmiTransport: Send + std::fmt::Debug {
    /// Send one line (a JSON packet ended by CRLF).
    fn send_line(&mut self, line: &[u8]) -> std::io::Result<()>;

    /// The next line from the controller, without its line end, waiting at most `timeout`
    /// (wall time over TCP; simulated controller time in lock-step); `Ok(None)` when the
    /// controller closed the session between lines.
    fn read_line(&mut self, timeout: Duration) -> Result<Option<String>, FramingError>;
}

/// A session over TCP.
#[derive(Debug)]
pub struct TcpTransport {
    writer: TcpStream,
    reader: LineReader<TcpStream>,
}

impl TcpTransport {
    /// Wraps a connected stream (the read half is a clone of it).
    pub fn new(stream: TcpStream) -> std::io::Result<Self> {
        let reader = LineReader::new(stream.try_clone()?);
        Ok(Self {
            writer: stream,
            reader,
        })
    }
}

impl RmiTransport for TcpTransport {
    fn send_line(&mut self, line: &[u8]) -> std::io::Result<()> {
        use std::io::Write;
        self.writer.write_all(line)?;
        self.writer.flush()
    }

    fn read_line(&mut self, timeout: Duration) -> Result<Option<String>, FramingError> {
        self.reader
            .get_ref()
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))
            .map_err(|e| FramingError::Io {
                message: format!("setting the read timeout: {e}"),
            })?;
        self.reader.read_line()
    }
}

/// How a link opens its session: a controller's startup address over TCP, or the in-process
/// twin's lock-step controller.
pub trait RmiConnector: Send + std::fmt::Debug {
    /// Opens a session and returns a client on it.
    fn open(&mut self, config: &super::ClientConfig) -> Result<super::RmiClient, super::RmiError>;

    /// What the link talks to, for messages ("127.0.0.1:16001", "the in-process twin").
    fn describe(&self) -> String;
}

impl RmiConnector for std::net::SocketAddr {
    fn open(&mut self, config: &super::ClientConfig) -> Result<super::RmiClient, super::RmiError> {
        super::RmiClient::connect(*self, *config)
    }

    fn describe(&self) -> String {
        self.to_string()
    }
}
