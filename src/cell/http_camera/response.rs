//! The answer side of the hand-written HTTP/1.1 client: a status line, headers, and a body by
//! `Transfer-Encoding: chunked`, `Content-Length`, or read to the end of the stream.

use std::io::{BufRead, BufReader, ErrorKind, Read};

/// Longest status line plus headers accepted, bytes.
const MAX_HEAD_BYTES: usize = 64 * 1024;

/// Largest frame accepted, bytes (a 4096 x 4096 RGBA PNG at worst).
const MAX_BODY_BYTES: usize = 64 * 1024 * 1024;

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
    pub(super) fn body_text(&self) -> String {
        String::from_utf8_lossy(&self.body)
            .lines()
            .next()
            .unwrap_or("")
            .chars()
            .take(200)
            .collect()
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
