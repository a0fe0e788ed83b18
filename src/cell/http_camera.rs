//! `HttpCameraSource`: a camera reached by its snapshot URL, `http://host[:port]/path`, the
//! snapshot interface of IP cameras (and of `geoloop serve`): one GET answers one frame, PNG.
//!
//! The HTTP/1.1 client is written here on `std::net::TcpStream` (one request per connection,
//! `Connection: close`): a request line and a `Host` header out; a status line, headers and a
//! body in, the body by `Content-Length`, `Transfer-Encoding: chunked` or read to the end.
//! No TLS: an `https://` URL is refused (put a local proxy in front of such a camera).
//!
//! Opening probes the camera with HEAD, which takes no frame (a twin's sensor-noise seeds stay
//! where an in-process run has them). A camera that refuses HEAD (405, 501) is probed with one
//! GET; so is one whose frame size the caller does not give (the frame tells it). Frames must
//! keep the size the camera opened with.

use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use image::GrayImage;

use super::fanuc::{CameraError, CameraSource};

/// The frame formats this build decodes (the `image` crate's features in Cargo.toml: JPEG
/// needs its `jpeg` feature).
pub const ACCEPTED_FORMATS: &str = "PNG";

/// Longest status line plus headers accepted, bytes.
const MAX_HEAD_BYTES: usize = 64 * 1024;

/// Largest frame accepted, bytes (a 4096 x 4096 RGBA PNG at worst).
const MAX_BODY_BYTES: usize = 64 * 1024 * 1024;

/// Where a snapshot URL points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SnapshotUrl {
    /// Host name or address (an IPv6 address without its brackets).
    pub host: String,
    /// TCP port (80 when the URL names none).
    pub port: u16,
    /// Path and query, from the first `/` (`/` when the URL has none).
    pub path: String,
}

impl SnapshotUrl {
    /// Parses `http://host[:port][/path][?query]` (a `#fragment` is dropped).
    pub fn parse(url: &str) -> Result<SnapshotUrl, CameraError> {
        let bad = |message: &str| CameraError::BadUrl {
            url: url.to_string(),
            message: message.to_string(),
        };
        let trimmed = url.trim();
        let Some((scheme, rest)) = trimmed.split_once("://") else {
            return Err(bad("no scheme"));
        };
        if scheme.eq_ignore_ascii_case("https") {
            return Err(bad(
                "https needs TLS, which geoloop does not speak: serve the snapshots over plain \
                 http (or through a local proxy)",
            ));
        }
        if !scheme.eq_ignore_ascii_case("http") {
            return Err(bad(&format!("scheme {scheme:?} is not http")));
        }
        let rest = rest.split('#').next().unwrap_or("");
        let (authority, path) = match rest.find(['/', '?']) {
            Some(at) if rest[at..].starts_with('?') => (&rest[..at], format!("/{}", &rest[at..])),
            Some(at) => (&rest[..at], rest[at..].to_string()),
            None => (rest, "/".to_string()),
        };
        if authority.contains('@') {
            return Err(bad("credentials in the URL (user@host) are not supported"));
        }
        let (host, port) = if let Some(inner) = authority.strip_prefix('[') {
            let Some((host, after)) = inner.split_once(']') else {
                return Err(bad("an IPv6 address needs its closing ]"));
            };
            match after.strip_prefix(':') {
                Some(port) => (host, Some(port)),
                None if after.is_empty() => (host, None),
                None => return Err(bad("unexpected text after the IPv6 address")),
            }
        } else {
            match authority.rsplit_once(':') {
                Some((host, port)) => (host, Some(port)),
                None => (authority, None),
            }
        };
        if host.is_empty() {
            return Err(bad("no host"));
        }
        let port = match port {
            None => 80,
            Some(text) => match text.parse::<u16>() {
                Ok(port) if port > 0 => port,
                _ => return Err(bad(&format!("port {text:?} is not a number 1..65535"))),
            },
        };
        if path
            .bytes()
            .any(|b| b.is_ascii_whitespace() || b.is_ascii_control())
        {
            return Err(bad(
                "the path holds spaces or control characters (percent-encode them)",
            ));
        }
        Ok(SnapshotUrl {
            host: host.to_string(),
            port,
            path,
        })
    }

    /// The `Host` header's value.
    fn host_header(&self) -> String {
        let host = if self.host.contains(':') {
            format!("[{}]", self.host)
        } else {
            self.host.clone()
        };
        if self.port == 80 {
            host
        } else {
            format!("{host}:{}", self.port)
        }
    }
}

/// One HTTP answer.
#[derive(Debug, Clone, PartialEq)]
pub struct HttpResponse {
    pub status: u16,
    pub reason: String,
    /// Header names lower-cased, in the order received.
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl HttpResponse {
    /// The first header of that (case-insensitive) name.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(key, _)| key.eq_ignore_ascii_case(name))
            .map(|(_, value)| value.as_str())
    }

    /// The body as text for messages: its first line, at most 200 characters.
    fn body_text(&self) -> String {
        String::from_utf8_lossy(&self.body)
            .lines()
            .next()
            .unwrap_or("")
            .chars()
            .take(200)
            .collect()
    }
}

/// A stream whose reads give up at a deadline.
struct DeadlineReader<'a> {
    stream: &'a TcpStream,
    deadline: Instant,
}

impl Read for DeadlineReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            let left = self.deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ErrorKind::TimedOut.into());
            }
            self.stream.set_read_timeout(Some(left))?;
            match (&mut &*self.stream).read(buf) {
                // The socket's timeout may fire a hair before the deadline: wait out the rest.
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                other => return other,
            }
        }
    }
}

fn io_message(error: &std::io::Error, timeout: Duration) -> String {
    match error.kind() {
        ErrorKind::TimedOut | ErrorKind::WouldBlock => {
            format!("no complete answer within {:.1} s", timeout.as_secs_f64())
        }
        _ => error.to_string(),
    }
}

/// Reads one HTTP/1.x answer: the head, then (unless `head_only`) the body by
/// `Transfer-Encoding: chunked`, `Content-Length`, or to the end of the stream.
pub fn read_response(reader: impl Read, head_only: bool) -> Result<HttpResponse, String> {
    let mut reader = BufReader::new(reader);
    let mut head_bytes = 0;
    let mut next_line = |reader: &mut BufReader<_>| -> Result<String, String> {
        let mut line = Vec::new();
        let read = reader
            .by_ref()
            .take((MAX_HEAD_BYTES - head_bytes.min(MAX_HEAD_BYTES)) as u64 + 1)
            .read_until(b'\n', &mut line)
            .map_err(|e| e.to_string())?;
        head_bytes += read;
        if read == 0 {
            return Err("the connection closed before the answer's head ended".into());
        }
        if head_bytes > MAX_HEAD_BYTES {
            return Err(format!(
                "the answer's head is longer than {MAX_HEAD_BYTES} bytes"
            ));
        }
        Ok(String::from_utf8_lossy(&line)
            .trim_end_matches(['\r', '\n'])
            .to_string())
    };
    let status_line = next_line(&mut reader)?;
    let mut parts = status_line.splitn(3, ' ');
    let (version, code) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let status = match code.parse::<u16>() {
        Ok(status) if version.starts_with("HTTP/1.") && (100..=599).contains(&status) => status,
        _ => {
            let shown: String = status_line.chars().take(60).collect();
            return Err(format!("not an HTTP/1.x answer: it starts {shown:?}"));
        }
    };
    let reason = parts.next().unwrap_or("").to_string();
    let mut headers = Vec::new();
    loop {
        let line = next_line(&mut reader)?;
        if line.is_empty() {
            break;
        }
        let Some((name, value)) = line.split_once(':') else {
            return Err(format!("header line {line:?} has no ':'"));
        };
        headers.push((name.trim().to_ascii_lowercase(), value.trim().to_string()));
    }
    let mut response = HttpResponse {
        status,
        reason,
        headers,
        body: Vec::new(),
    };
    if head_only || status < 200 || status == 204 || status == 304 {
        return Ok(response);
    }
    let chunked = response
        .header("transfer-encoding")
        .is_some_and(|te| te.to_ascii_lowercase().contains("chunked"));
    response.body = if chunked {
        read_chunked(&mut reader)?
    } else if let Some(length) = response.header("content-length") {
        let length: usize = length
            .parse()
            .map_err(|_| format!("Content-Length {length:?} is not a number"))?;
        if length > MAX_BODY_BYTES {
            return Err(format!(
                "Content-Length {length} is over the {MAX_BODY_BYTES} bytes accepted for a frame"
            ));
        }
        let mut body = vec![0; length];
        reader.read_exact(&mut body).map_err(|e| match e.kind() {
            ErrorKind::UnexpectedEof => {
                format!("the connection closed before the {length} bytes of Content-Length")
            }
            _ => e.to_string(),
        })?;
        body
    } else {
        let mut body = Vec::new();
        reader
            .take(MAX_BODY_BYTES as u64 + 1)
            .read_to_end(&mut body)
            .map_err(|e| e.to_string())?;
        if body.len() > MAX_BODY_BYTES {
            return Err(format!(
                "the body is over the {MAX_BODY_BYTES} bytes accepted for a frame"
            ));
        }
        body
    };
    Ok(response)
}

/// A `Transfer-Encoding: chunked` body (chunk extensions and trailers skipped).
fn read_chunked(reader: &mut impl BufRead) -> Result<Vec<u8>, String> {
    let mut body = Vec::new();
    loop {
        let mut line = String::new();
        reader.read_line(&mut line).map_err(|e| e.to_string())?;
        let size_text = line.trim().split(';').next().unwrap_or("").trim();
        let size = usize::from_str_radix(size_text, 16)
            .map_err(|_| format!("chunk size {:?} is not hexadecimal", line.trim()))?;
        if size == 0 {
            // Trailers, up to the empty line (or the end of the stream).
            loop {
                let mut trailer = String::new();
                let read = reader.read_line(&mut trailer).map_err(|e| e.to_string())?;
                if read == 0 || trailer.trim().is_empty() {
                    return Ok(body);
                }
            }
        }
        if body.len() + size > MAX_BODY_BYTES {
            return Err(format!(
                "the body is over the {MAX_BODY_BYTES} bytes accepted for a frame"
            ));
        }
        let start = body.len();
        body.resize(start + size, 0);
        reader
            .read_exact(&mut body[start..])
            .map_err(|_| "the connection closed inside a chunk".to_string())?;
        let mut end = [0u8; 2];
        reader
            .read_exact(&mut end)
            .map_err(|_| "the connection closed after a chunk".to_string())?;
        if &end != b"\r\n" {
            return Err("a chunk is not followed by CRLF".into());
        }
    }
}

/// A camera's snapshot URL as a [`CameraSource`].
#[derive(Debug, Clone)]
pub struct HttpCameraSource {
    url: String,
    target: SnapshotUrl,
    timeout: Duration,
    size_px: (u32, u32),
}

impl HttpCameraSource {
    /// Opens the camera at `url`, probing it (HEAD, or one GET: see the module doc). Every
    /// request, connection included, must be answered within `timeout`. `size_px`: the frame
    /// size the caller expects (checked against a probe frame); `None`: the probe frame's.
    pub fn open(
        url: &str,
        size_px: Option<(u32, u32)>,
        timeout: Duration,
    ) -> Result<Self, CameraError> {
        let target = SnapshotUrl::parse(url)?;
        let mut source = Self {
            url: url.trim().to_string(),
            target,
            timeout,
            size_px: size_px.unwrap_or((0, 0)),
        };
        let head = source.request("HEAD")?;
        let frame = match head.status {
            200..=299 => {
                if let Some(kind) = head.header("content-type")
                    && !(kind.starts_with("image/") || kind.starts_with("application/octet"))
                {
                    return Err(source.http(format!(
                        "serves {kind}, not an image: a snapshot URL answers image/png"
                    )));
                }
                match size_px {
                    Some(_) => None,
                    None => Some(source.fetch_frame()?),
                }
            }
            405 | 501 => Some(source.fetch_frame()?),
            _ => return Err(source.status_error(&head)),
        };
        if let Some(frame) = frame {
            let got_px = frame.dimensions();
            match size_px {
                Some(expected_px) if expected_px != got_px => {
                    return Err(CameraError::SizeMismatch {
                        file: PathBuf::from(&source.url),
                        got_px,
                        expected_px,
                    });
                }
                _ => source.size_px = got_px,
            }
        }
        Ok(source)
    }

    /// The snapshot URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    fn http(&self, message: String) -> CameraError {
        CameraError::Http {
            url: self.url.clone(),
            message,
        }
    }

    fn status_error(&self, response: &HttpResponse) -> CameraError {
        CameraError::HttpStatus {
            url: self.url.clone(),
            status: response.status,
            reason: response.reason.clone(),
            body: response.body_text(),
        }
    }

    /// One request on a fresh connection, answered within the timeout.
    fn request(&self, method: &str) -> Result<HttpResponse, CameraError> {
        let deadline = Instant::now() + self.timeout;
        let endpoint = format!("{}:{}", self.target.host, self.target.port);
        let addrs: Vec<_> = (self.target.host.as_str(), self.target.port)
            .to_socket_addrs()
            .map_err(|e| self.http(format!("cannot resolve {}: {e}", self.target.host)))?
            .collect();
        let mut last_error = format!("{} resolves to no address", self.target.host);
        let mut stream = None;
        for addr in addrs {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            match TcpStream::connect_timeout(&addr, left) {
                Ok(connected) => {
                    stream = Some(connected);
                    break;
                }
                Err(e) => last_error = io_message(&e, self.timeout),
            }
        }
        let Some(stream) = stream else {
            return Err(self.http(format!("cannot connect to {endpoint}: {last_error}")));
        };
        let request = format!(
            "{method} {} HTTP/1.1\r\nHost: {}\r\nUser-Agent: geoloop/{}\r\nAccept: image/png\r\nConnection: close\r\n\r\n",
            self.target.path,
            self.target.host_header(),
            env!("CARGO_PKG_VERSION"),
        );
        let left = deadline.saturating_duration_since(Instant::now());
        let sent = stream
            .set_write_timeout(Some(left.max(Duration::from_millis(1))))
            .and_then(|()| (&stream).write_all(request.as_bytes()))
            .and_then(|()| (&stream).flush());
        if let Err(e) = sent {
            return Err(self.http(format!(
                "sending {method} to {endpoint}: {}",
                io_message(&e, self.timeout)
            )));
        }
        let reader = DeadlineReader {
            stream: &stream,
            deadline,
        };
        read_response(reader, method == "HEAD").map_err(|message| {
            let message = if Instant::now() >= deadline {
                format!(
                    "no complete answer within {:.1} s",
                    self.timeout.as_secs_f64()
                )
            } else {
                message
            };
            self.http(format!("{method}: {message}"))
        })
    }

    /// One GET, status 200, decoded to gray.
    fn fetch_frame(&self) -> Result<GrayImage, CameraError> {
        let response = self.request("GET")?;
        if response.status != 200 {
            return Err(self.status_error(&response));
        }
        self.decode(&response.body)
    }

    fn decode(&self, body: &[u8]) -> Result<GrayImage, CameraError> {
        let format = image::guess_format(body).ok();
        match image::load_from_memory(body) {
            Ok(frame) => Ok(frame.to_luma8()),
            Err(error) => match format {
                None => {
                    let shown: String = String::from_utf8_lossy(&body[..body.len().min(40)])
                        .chars()
                        .filter(|c| !c.is_control())
                        .collect();
                    Err(self.http(format!(
                        "the answer ({} bytes, starting {shown:?}) is not an image; accepted: {ACCEPTED_FORMATS}",
                        body.len()
                    )))
                }
                Some(format) if matches!(error, image::ImageError::Unsupported(_)) => {
                    Err(CameraError::UnsupportedFormat {
                        device: self.url.clone(),
                        format: format!("{format:?}"),
                        accepted: ACCEPTED_FORMATS.into(),
                    })
                }
                Some(format) => Err(self.http(format!(
                    "the {format:?} frame ({} bytes) is not readable: {error}",
                    body.len()
                ))),
            },
        }
    }
}

impl CameraSource for HttpCameraSource {
    fn capture(&mut self) -> Result<GrayImage, CameraError> {
        let frame = self.fetch_frame()?;
        if frame.dimensions() != self.size_px {
            return Err(CameraError::SizeMismatch {
                file: PathBuf::from(&self.url),
                got_px: frame.dimensions(),
                expected_px: self.size_px,
            });
        }
        Ok(frame)
    }

    fn size_px(&self) -> (u32, u32) {
        self.size_px
    }
}

#[cfg(test)]
#[path = "http_camera_tests.rs"]
mod tests;
