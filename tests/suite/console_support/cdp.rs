//! A minimal Chrome DevTools Protocol client (std + `serde_json` only) that drives a headless
//! `Chromium` over `--remote-debugging-pipe`: the browser reads NUL-terminated JSON messages on
//! its fd 3 and writes them on its fd 4. A `/bin/sh` trampoline moves the child's piped stdin
//! and stdout onto those descriptors, so no `unsafe` or libc is needed.
#![allow(dead_code)]

use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long one command may wait for its reply.
pub const CALL_TIMEOUT: Duration = Duration::from_secs(30);
/// How long `navigate` waits for the new document to finish loading.
pub const LOAD_TIMEOUT: Duration = Duration::from_secs(30);

/// An error of the browser, of the pipe, or of a page script, as a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdpError(pub String);

impl std::fmt::Display for CdpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CdpError {}

fn err<T>(message: impl Into<String>) -> Result<T, CdpError> {
    Err(CdpError(message.into()))
}

/// The browser to drive: `$GEOLOOP_CHROMIUM` if set, else the first of
/// `chromium-headless-shell`, `chromium`, `chromium-browser`, `google-chrome` on `PATH`.
pub fn find_browser() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("GEOLOOP_CHROMIUM").filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH")?;
    [
        "chromium-headless-shell",
        "chromium",
        "chromium-browser",
        "google-chrome",
    ]
    .iter()
    .find_map(|name| {
        std::env::split_paths(&path)
            .map(|dir| dir.join(name))
            .find(|candidate| is_executable(candidate))
    })
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// The pipe to the browser: the writer and the reader thread's messages, one caller at a time.
struct Conn {
    writer: ChildStdin,
    messages: Receiver<Value>,
    next_id: u64,
}

impl Conn {
    /// Sends one command (on `session` if given) and waits for the reply with its id, dropping
    /// the events that arrive meanwhile; returns the reply's `result`.
    fn call(
        &mut self,
        session: Option<&str>,
        method: &str,
        params: &Value,
        timeout: Duration,
    ) -> Result<Value, CdpError> {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(session) = session {
            message["sessionId"] = json!(session);
        }
        let mut bytes = message.to_string().into_bytes();
        bytes.push(0);
        self.writer
            .write_all(&bytes)
            .and_then(|()| self.writer.flush())
            .map_err(|e| CdpError(format!("{method}: cannot write to the browser: {e}")))?;
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let reply = match self.messages.recv_timeout(left) {
                Ok(reply) => reply,
                Err(RecvTimeoutError::Timeout) => {
                    return err(format!("{method}: no reply in {timeout:?}"));
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return err(format!("{method}: the browser closed its pipe"));
                }
            };
            if reply.get("id").and_then(Value::as_u64) != Some(id) {
                continue;
            }
            if let Some(error) = reply.get("error") {
                let text = error
                    .get("message")
                    .and_then(Value::as_str)
                    .unwrap_or("unknown error");
                return err(format!("{method}: {text} ({error})"));
            }
            return Ok(reply.get("result").cloned().unwrap_or(Value::Null));
        }
    }
}

fn lock(conn: &Mutex<Conn>) -> std::sync::MutexGuard<'_, Conn> {
    conn.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A headless browser started by `launch`; dropping it closes the browser and kills what is left
/// of its process group.
pub struct Browser {
    child: Child,
    conn: Arc<Mutex<Conn>>,
    /// What `Browser.getVersion` answered, e.g. `HeadlessChrome/156.0.8078.149`.
    pub product: String,
}

impl Browser {
    /// Starts the browser found by `find_browser` with its profile in `user_data_dir` (its
    /// stderr goes to `user_data_dir/chromium-stderr.log`) and waits until it answers.
    pub fn launch(user_data_dir: &Path) -> Result<Browser, CdpError> {
        let Some(browser) = find_browser() else {
            return err("no browser: set GEOLOOP_CHROMIUM or put chromium-headless-shell on PATH");
        };
        std::fs::create_dir_all(user_data_dir)
            .map_err(|e| CdpError(format!("cannot create {}: {e}", user_data_dir.display())))?;
        let log_path = user_data_dir.join("chromium-stderr.log");
        let log = std::fs::File::create(&log_path)
            .map_err(|e| CdpError(format!("cannot create {}: {e}", log_path.display())))?;
        let mut child = Command::new("/bin/sh")
            .arg("-c")
            .arg(r#"exec "$0" "$@" 3<&0 4>&1 0</dev/null 1>&2"#)
            .arg(&browser)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--remote-debugging-pipe",
            ])
            .arg(format!("--user-data-dir={}", user_data_dir.display()))
            .args(["--window-size=1400,1000", "--no-first-run", "about:blank"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log)
            // Its own process group, so `Drop` can kill the renderers (and the browser behind a
            // wrapper script such as Debian's) together.
            .process_group(0)
            .spawn()
            .map_err(|e| CdpError(format!("cannot start {}: {e}", browser.display())))?;
        let (Some(writer), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return err("the browser's pipes are missing");
        };
        let (sender, messages) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut buffer = Vec::new();
            while reader.read_until(0, &mut buffer).is_ok_and(|n| n > 0) {
                if buffer.last() == Some(&0) {
                    buffer.pop();
                }
                if let Ok(message) = serde_json::from_slice::<Value>(&buffer)
                    && sender.send(message).is_err()
                {
                    break;
                }
                buffer.clear();
            }
        });
        let conn = Arc::new(Mutex::new(Conn {
            writer,
            messages,
            next_id: 0,
        }));
        let mut browser = Browser {
            child,
            conn,
            product: String::new(),
        };
        match browser.call("Browser.getVersion", json!({})) {
            Ok(version) => {
                browser.product = version["product"].as_str().unwrap_or_default().to_owned();
                Ok(browser)
            }
            Err(e) => {
                let log = std::fs::read_to_string(&log_path).unwrap_or_default();
                let lines: Vec<&str> = log.lines().collect();
                let tail = lines[lines.len().saturating_sub(20)..].join("\n");
                err(format!(
                    "the browser did not start ({e}); its stderr ends with:\n{tail}"
                ))
            }
        }
    }

    /// Sends a browser-level command (no session) and returns its `result`.
    pub fn call(&self, method: &str, params: Value) -> Result<Value, CdpError> {
        lock(&self.conn).call(None, method, &params, CALL_TIMEOUT)
    }

    /// Opens a new tab, attaches to it as a flat session, enables its `Page` and `Runtime`
    /// domains and navigates it to `url` (see `Page::navigate`).
    pub fn new_page(&self, url: &str) -> Result<Page, CdpError> {
        let target = self.call("Target.createTarget", json!({ "url": "about:blank" }))?;
        let Some(target_id) = target["targetId"].as_str() else {
            return err(format!("Target.createTarget: no targetId in {target}"));
        };
        let attached = self.call(
            "Target.attachToTarget",
            json!({ "targetId": target_id, "flatten": true }),
        )?;
        let Some(session_id) = attached["sessionId"].as_str() else {
            return err(format!("Target.attachToTarget: no sessionId in {attached}"));
        };
        let page = Page {
            conn: Arc::clone(&self.conn),
            session_id: session_id.to_owned(),
        };
        page.call("Runtime.enable", json!({}))?;
        page.navigate(url)?;
        Ok(page)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = lock(&self.conn).call(None, "Browser.close", &json!({}), Duration::from_secs(2));
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline && matches!(self.child.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(50));
        }
        // Whatever is left of the group (renderers, or all of it if it did not close).
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.child.id())])
            .stderr(Stdio::null())
            .status();
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One tab, driven through its flat session.
pub struct Page {
    conn: Arc<Mutex<Conn>>,
    session_id: String,
}

impl Page {
    /// Sends a command on this page's session and returns its `result`, or the error's message.
    pub fn call(&self, method: &str, params: Value) -> Result<Value, CdpError> {
        lock(&self.conn).call(Some(&self.session_id), method, &params, CALL_TIMEOUT)
    }

    /// Navigates to `url` and waits until the new document's `readyState` is `complete`.
    pub fn navigate(&self, url: &str) -> Result<(), CdpError> {
        self.call("Page.enable", json!({}))?;
        // A mark on the old window tells it apart from the new document's.
        self.evaluate("window.__cdpOldDocument = true")?;
        let reply = self.call("Page.navigate", json!({ "url": url }))?;
        if let Some(text) = reply["errorText"].as_str() {
            return err(format!("Page.navigate {url}: {text}"));
        }
        let predicate = if reply.get("loaderId").is_some() {
            "document.readyState === 'complete' && !window.__cdpOldDocument"
        } else {
            "document.readyState === 'complete'" // a same-document navigation
        };
        self.wait_for(predicate, LOAD_TIMEOUT).map(|_| ())
    }

    /// Evaluates `expression` in the page (awaiting a promise) and returns its value by value
    /// (`null` for `undefined`); a thrown exception becomes an error with its text.
    pub fn evaluate(&self, expression: &str) -> Result<Value, CdpError> {
        let params =
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true });
        let reply = self.call("Runtime.evaluate", params)?;
        if let Some(details) = reply.get("exceptionDetails") {
            let text = details["text"].as_str().unwrap_or("exception");
            let description = details["exception"]["description"]
                .as_str()
                .unwrap_or_default();
            return err(format!("evaluate `{expression}`: {text} {description}"));
        }
        Ok(reply["result"].get("value").cloned().unwrap_or(Value::Null))
    }

    /// Evaluates `predicate` every 100 ms until its value is truthy (not null, false, 0 or "")
    /// and returns it; errors after `timeout`, or at once if the script throws.
    pub fn wait_for(&self, predicate: &str, timeout: Duration) -> Result<Value, CdpError> {
        let deadline = Instant::now() + timeout;
        loop {
            let value = self.evaluate(predicate)?;
            if is_truthy(&value) {
                return Ok(value);
            }
            if Instant::now() >= deadline {
                return err(format!(
                    "wait_for `{predicate}`: still {value} after {timeout:?}"
                ));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Clicks the left button at viewport CSS pixel (`x`, `y`): a move, a press and a release.
    pub fn click_at(&self, x: f64, y: f64) -> Result<(), CdpError> {
        self.call(
            "Input.dispatchMouseEvent",
            json!({ "type": "mouseMoved", "x": x, "y": y }),
        )?;
        for kind in ["mousePressed", "mouseReleased"] {
            let params = json!({ "type": kind, "x": x, "y": y, "button": "left", "clickCount": 1 });
            self.call("Input.dispatchMouseEvent", params)?;
        }
        Ok(())
    }

    /// Captures the whole page (beyond the viewport) as a PNG and writes it to `path`.
    pub fn screenshot_png(&self, path: &Path) -> Result<(), CdpError> {
        let params = json!({ "format": "png", "captureBeyondViewport": true });
        let reply = self.call("Page.captureScreenshot", params)?;
        let Some(data) = reply["data"].as_str() else {
            return err("Page.captureScreenshot: no data");
        };
        let bytes = decode_base64(data)?;
        std::fs::write(path, bytes)
            .map_err(|e| CdpError(format!("cannot write {}: {e}", path.display())))
    }
}

/// JavaScript truthiness of a JSON value.
pub fn is_truthy(value: &Value) -> bool {
    match value {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Number(n) => n.as_f64().is_some_and(|f| f != 0.0 && !f.is_nan()),
        Value::String(s) => !s.is_empty(),
        Value::Array(_) | Value::Object(_) => true,
    }
}

/// The viewport CSS pixel centre of the first element matching `css_selector`.
pub fn element_center(page: &Page, css_selector: &str) -> Result<(f64, f64), CdpError> {
    let selector = json!(css_selector);
    let script = format!(
        "(() => {{ const e = document.querySelector({selector}); if (!e) return null; \
         const r = e.getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; }})()"
    );
    let xy = page.evaluate(&script)?;
    match (xy[0].as_f64(), xy[1].as_f64()) {
        (Some(x), Some(y)) => Ok((x, y)),
        _ if xy.is_null() => err(format!("element_center: nothing matches {css_selector}")),
        _ => err(format!("element_center {css_selector}: bad rectangle {xy}")),
    }
}

/// Decodes standard base64 (with or without `=` padding; whitespace ignored).
pub fn decode_base64(text: &str) -> Result<Vec<u8>, CdpError> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    let (mut bits, mut count) = (0u32, 0u32);
    for c in text
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
    {
        let sextet = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return err(format!("base64: bad character {:?}", char::from(c))),
        };
        bits = (bits << 6) | u32::from(sextet);
        count += 6;
        if count >= 8 {
            count -= 8;
            out.push((bits >> count) as u8);
            bits &= (1 << count) - 1;
        }
    }
    Ok(out)
}
