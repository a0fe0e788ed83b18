//! Snapshot URLs, `http://host[:port][/path][?query]`: what [`super::HttpCameraSource`] opens.

use super::CameraError;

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
    pub(super) fn host_header(&self) -> String {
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
