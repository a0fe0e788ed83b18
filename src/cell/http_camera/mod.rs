//! `HttpCameraSource`: a camera reached by its snapshot URL, `http://host[:port]/path`, the
//! snapshot interface of IP cameras (and of `geoloop serve`): one GET answers one frame, PNG or JPEG.
//!
//! The HTTP/1.1 client is written here on `std::net::TcpStream` (one request per connection,
//! `Connection: close`): a request line and a `Host` header out; a status line, headers and a
//! body in, the body by `Content-Length`, `Transfer-Encoding: chunked` or read to the end.
//! No TLS: an `https://` URL is refused (put a local proxy in front of such a camera).
//!
//! Opening probes the camera with HEAD, which takes no frame (a twin's sensor-noise seeds stay
//! where an in-process run has them). A camera that does not answer HEAD with 2xx (405 or 501
//! refuse it; some cameras route GET alone and answer 404) is probed with one GET, and so is
//! one whose frame size the caller does not give (the frame tells it). Frames must keep the
//! size the camera opened with.
//!
//! | file | what |
//! |---|---|
//! | `url.rs` | [`SnapshotUrl`]: `http://host[:port]/path` parsed, https and the rest refused |
//! | `response.rs` | [`read_response`]: status line, headers, body (length, chunked, to the end) |
//! | `mod.rs` | [`HttpCameraSource`]: the requests (HEAD, GET) with their deadline, decoding |

mod response;
mod url;

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use image::GrayImage;

use super::fanuc::{CameraError, CameraSource};

pub use response::{HttpResponse, read_response};
pub use url::SnapshotUrl;

/// The frame formats decoded, whatever else the `image` crate was built with (other crates in
/// the tree may switch more of its decoders on): PNG and JPEG, the snapshot formats of IP
/// cameras. Cargo.toml enables both of `image`'s features.
pub const ACCEPTED: [image::ImageFormat; 2] = [image::ImageFormat::Png, image::ImageFormat::Jpeg];

/// [`ACCEPTED`] for error messages.
pub const ACCEPTED_FORMATS: &str = "PNG, JPEG";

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
            // HEAD refused (405, 501), or a camera that routes GET alone (404, 400): a GET
            // tells, with a frame or with the camera's own words.
            _ => Some(source.fetch_frame()?),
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
        let Ok(format) = image::guess_format(body) else {
            let shown: String = String::from_utf8_lossy(&body[..body.len().min(40)])
                .chars()
                .filter(|c| !c.is_control())
                .collect();
            return Err(self.http(format!(
                "the answer ({} bytes, starting {shown:?}) is not an image; accepted: {ACCEPTED_FORMATS}",
                body.len()
            )));
        };
        if !ACCEPTED.contains(&format) {
            return Err(CameraError::UnsupportedFormat {
                device: self.url.clone(),
                format: format!("{format:?}"),
                accepted: ACCEPTED_FORMATS.into(),
            });
        }
        image::load_from_memory_with_format(body, format)
            .map(|frame| frame.to_luma8())
            .map_err(|error| {
                self.http(format!(
                    "the {format:?} frame ({} bytes) is not readable: {error}",
                    body.len()
                ))
            })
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
mod tests;
