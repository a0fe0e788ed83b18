//! RMI framing: one JSON object per line, ended by CRLF (a bare LF is accepted on input), at most
//! [`MAX_LINE_BYTES`] bytes a line. Garbled input gives a [`FramingError`], never a panic; after
//! an over-long line the reader skips to the next line end and goes on.

use std::io::{ErrorKind, Read, Write};

/// Longest line accepted, bytes (without the CRLF). Real RMI packets are a few hundred bytes.
pub const MAX_LINE_BYTES: usize = 4096;

/// Why a line could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FramingError {
    /// A line longer than the limit. Fix: send one packet per line, each under the limit.
    #[error("line longer than {max_bytes} bytes without a CRLF; the rest of it is skipped")]
    TooLong {
        /// The limit.
        max_bytes: usize,
    },
    /// A line that is not UTF-8. Fix: send UTF-8 JSON.
    #[error("line of {bytes} bytes is not UTF-8 text")]
    NotUtf8 {
        /// Its length.
        bytes: usize,
    },
    /// Nothing arrived within the read timeout. Retrying may help.
    #[error("no complete line within the read timeout")]
    Timeout,
    /// The peer closed the connection in the middle of a line.
    #[error("connection closed after {bytes} bytes of an unterminated line")]
    ClosedMidLine {
        /// Bytes of the partial line.
        bytes: usize,
    },
    /// The socket failed.
    #[error("socket error while reading a line: {message}")]
    Io {
        /// The operating system's message.
        message: String,
    },
}

/// Reads CRLF-ended lines from a byte stream, with a length limit.
#[derive(Debug)]
pub struct LineReader<R> {
    inner: R,
    pending: Vec<u8>,
    skipping: bool,
    max_bytes: usize,
}

impl<R: Read> LineReader<R> {
    /// A reader with the default limit.
    pub fn new(inner: R) -> Self {
        Self::with_limit(inner, MAX_LINE_BYTES)
    }

    /// A reader with another line limit, bytes.
    pub fn with_limit(inner: R, max_bytes: usize) -> Self {
        Self {
            inner,
            pending: Vec::new(),
            skipping: false,
            max_bytes,
        }
    }

    /// The underlying stream.
    pub fn get_ref(&self) -> &R {
        &self.inner
    }

    /// The next line without its line end; `Ok(None)` when the peer closed between lines.
    pub fn read_line(&mut self) -> Result<Option<String>, FramingError> {
        loop {
            if let Some(end) = self.pending.iter().position(|&b| b == b'\n') {
                let mut line: Vec<u8> = self.pending.drain(..=end).collect();
                line.pop();
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                if self.skipping {
                    self.skipping = false;
                    continue;
                }
                if line.len() > self.max_bytes {
                    return Err(FramingError::TooLong {
                        max_bytes: self.max_bytes,
                    });
                }
                let bytes = line.len();
                return String::from_utf8(line)
                    .map(Some)
                    .map_err(|_| FramingError::NotUtf8 { bytes });
            }
            if self.pending.len() > self.max_bytes {
                self.pending.clear();
                if !self.skipping {
                    self.skipping = true;
                    return Err(FramingError::TooLong {
                        max_bytes: self.max_bytes,
                    });
                }
            }
            let mut chunk = [0u8; 4096];
            match self.inner.read(&mut chunk) {
                Ok(0) => {
                    let bytes = self.pending.len();
                    self.pending.clear();
                    return if bytes == 0 || self.skipping {
                        Ok(None)
                    } else {
                        Err(FramingError::ClosedMidLine { bytes })
                    };
                }
                Ok(n) => self.pending.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Err(FramingError::Timeout);
                }
                Err(e) => {
                    return Err(FramingError::Io {
                        message: e.to_string(),
                    });
                }
            }
        }
    }
}

/// Write one packet as a JSON line ended by CRLF.
pub fn write_packet<W: Write, T: serde::Serialize>(
    writer: &mut W,
    packet: &T,
) -> std::io::Result<()> {
    let mut line = serde_json::to_vec(packet).map_err(std::io::Error::other)?;
    line.extend_from_slice(b"\r\n");
    writer.write_all(&line)?;
    writer.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_crlf_and_lf_lines() {
        let data = b"{\"a\":1}\r\n{\"b\":2}\n".to_vec();
        let mut reader = LineReader::new(&data[..]);
        assert_eq!(reader.read_line().unwrap().as_deref(), Some("{\"a\":1}"));
        assert_eq!(reader.read_line().unwrap().as_deref(), Some("{\"b\":2}"));
        assert_eq!(reader.read_line().unwrap(), None);
    }

    #[test]
    fn too_long_line_is_refused_then_skipped() {
        let mut data = vec![b'x'; 100];
        data.extend_from_slice(b"\r\nok\r\n");
        let mut reader = LineReader::with_limit(&data[..], 10);
        let error = reader.read_line().unwrap_err();
        assert_eq!(
            error.to_string(),
            "line longer than 10 bytes without a CRLF; the rest of it is skipped"
        );
        assert_eq!(reader.read_line().unwrap().as_deref(), Some("ok"));
    }

    #[test]
    fn too_long_line_across_reads_is_skipped() {
        let mut data = vec![b'y'; 10_000];
        data.extend_from_slice(b"\r\nnext\r\n");
        let mut reader = LineReader::with_limit(&data[..], 4096);
        assert!(matches!(
            reader.read_line(),
            Err(FramingError::TooLong { max_bytes: 4096 })
        ));
        assert_eq!(reader.read_line().unwrap().as_deref(), Some("next"));
    }

    #[test]
    fn not_utf8_and_closed_mid_line() {
        let data = b"\xff\xfe\r\n{\"half\"".to_vec();
        let mut reader = LineReader::new(&data[..]);
        assert_eq!(
            reader.read_line().unwrap_err().to_string(),
            "line of 2 bytes is not UTF-8 text"
        );
        assert_eq!(
            reader.read_line().unwrap_err().to_string(),
            "connection closed after 7 bytes of an unterminated line"
        );
    }

    #[test]
    fn write_packet_ends_with_crlf() {
        let mut out = Vec::new();
        write_packet(&mut out, &serde_json::json!({"Command": "FRC_GetStatus"})).unwrap();
        assert_eq!(out, b"{\"Command\":\"FRC_GetStatus\"}\r\n");
    }
}
