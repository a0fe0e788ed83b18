//! A `geoloop serve` child process for the two-process tests: started on free ports, its
//! addresses read from what it prints, its stdout kept as the twin's log, killed when dropped.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The server process, killed when dropped.
pub struct Served {
    child: Child,
    lines: Receiver<String>,
    /// Everything the server wrote to stderr so far.
    pub stderr: Arc<Mutex<String>>,
    /// The RMI startup address.
    pub rmi: SocketAddr,
    /// The camera URLs, in order.
    pub cameras: Vec<String>,
    /// Every stdout line read so far (the twin's log).
    pub log: Vec<String>,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Served {
    /// `geoloop serve SCENE --port 0 --http-port 0 --report REPORT` with `extra` arguments,
    /// once it has printed its addresses and `serve: ready`.
    pub fn start(scene: &str, report: &Path, extra: &[&str]) -> Served {
        let mut child = Command::new(env!("CARGO_BIN_EXE_geoloop"))
            .args([
                "serve",
                scene,
                "--port",
                "0",
                "--http-port",
                "0",
                "--report",
            ])
            .arg(report)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Both pipes drained on threads of their own, so the server never blocks on them.
        let (sender, lines) = channel();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        std::thread::spawn(move || {
            for line in stdout.lines().map_while(Result::ok) {
                if sender.send(line).is_err() {
                    break;
                }
            }
        });
        let stderr = Arc::new(Mutex::new(String::new()));
        let sink = Arc::clone(&stderr);
        let mut pipe = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            let mut chunk = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&chunk[..n]));
            }
        });
        let mut served = Served {
            child,
            lines,
            stderr,
            rmi: "127.0.0.1:1".parse().unwrap(),
            cameras: Vec::new(),
            log: Vec::new(),
        };
        let first = served.wait_for("serve: RMI controller on ");
        served.rmi = first
            .split("controller on ")
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .unwrap()
            .parse()
            .unwrap();
        loop {
            let line = served.next_line();
            if line == "serve: ready" {
                break;
            }
            if line.starts_with("serve: camera ")
                && let Some(url) = line.rsplit(": ").next()
            {
                served.cameras.push(url.to_string());
            }
        }
        served
    }

    /// The next stdout line (kept in [`Served::log`]).
    pub fn next_line(&mut self) -> String {
        match self.lines.recv_timeout(Duration::from_secs(300)) {
            Ok(line) => {
                self.log.push(line.clone());
                line
            }
            Err(e) => panic!(
                "serve printed nothing more ({e}); stderr:\n{}",
                self.stderr.lock().unwrap()
            ),
        }
    }

    /// Whether serve's stderr holds `needle` within `timeout` (its reader thread may lag
    /// behind the stdout lines serve printed after it, on a loaded machine).
    pub fn stderr_shows(&self, needle: &str, timeout: Duration) -> bool {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let shown = self
                .stderr
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .contains(needle);
            if shown || std::time::Instant::now() > deadline {
                return shown;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The next stdout line that starts with `prefix` (the lines before it are skipped).
    pub fn wait_for(&mut self, prefix: &str) -> String {
        loop {
            let line = self.next_line();
            if line.starts_with(prefix) {
                return line;
            }
        }
    }

    /// The cameras' HTTP address (host:port).
    pub fn http_addr(&self) -> String {
        self.cameras[0]
            .trim_start_matches("http://")
            .split('/')
            .next()
            .unwrap()
            .to_string()
    }
}
