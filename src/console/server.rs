//! The console's HTTP side (tiny_http: blocking, no async runtime). Each request is handled
//! on a thread of its own, so that the event stream, which stays open, blocks nobody.
//!
//! | request | answer |
//! |---|---|
//! | `GET /`, `/app.js`, `/style.css` | the page (shipped in the binary) |
//! | `GET /api/state` | the state as JSON ([`super::state::Console::state_json`]) |
//! | `GET /api/frame/<camera>.png` | the camera's current frame |
//! | `GET /api/events` | server-sent events: steps, progress, frames, stage results |
//! | `POST /api/claim`, `/api/release` | take and give back command |
//! | `POST /api/click` `{"what": "start"\|"direction", "camera": 0, "x", "y"}` | the start or direction pixel |
//! | `POST /api/region` `{"camera", "polygon": [[x, y], ...] \| null}` | set or delete a region |
//! | `POST /api/path` `{"file"}`, `/api/strategy` `{"name"}` | the CAD path, the strategy |
//! | `POST /api/frames` `{"laser": bool}` | new frames |
//! | `POST /api/stage` `{"stage", "confirm": bool}` | run a stage |
//! | `POST /api/job/save` `{"file"}`, `/api/job/load` `{"file"}` | write or read a job |
//!
//! Every POST needs the header `X-Console-Token` of the commanding browser (the page makes
//! one up and claims command with it); a refused request answers `{"error": "..."}` with a
//! 4xx status, and the page shows the message.

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use nalgebra::Point2;
use serde::Deserialize;
use serde_json::{Value, json};
use tiny_http::{Header, Method, Request, Response};

use super::driver::{Command, submit};
use super::state::Shared;
use super::{ConsoleError, Stage};

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// The largest request body accepted, bytes.
const MAX_BODY_BYTES: u64 = 64 * 1024;

/// A running console server.
pub struct ConsoleServer {
    http: Arc<tiny_http::Server>,
    address: SocketAddr,
}

impl ConsoleServer {
    /// The address it listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Serve requests until the process ends.
    pub fn run(&self, shared: &Arc<Shared>, commands: &Sender<Command>) {
        loop {
            let Ok(request) = self.http.recv() else {
                // A failed accept: try again shortly rather than spin.
                std::thread::sleep(Duration::from_millis(50));
                continue;
            };
            let shared = Arc::clone(shared);
            let commands = commands.clone();
            std::thread::spawn(move || handle(&shared, &commands, request));
        }
    }
}

/// Listen on `address` (port 0: any free port).
pub fn serve(address: SocketAddr) -> Result<ConsoleServer, ConsoleError> {
    let http = tiny_http::Server::http(address).map_err(|e| ConsoleError::File {
        file: address.to_string(),
        detail: format!("cannot listen there: {e}"),
    })?;
    let address = http
        .server_addr()
        .to_ip()
        .ok_or_else(|| ConsoleError::File {
            file: address.to_string(),
            detail: "not an IP address".into(),
        })?;
    Ok(ConsoleServer {
        http: Arc::new(http),
        address,
    })
}

/// `response` with the headers `headers` (name, value); all are plain ASCII.
fn with_headers<R: Read>(mut response: Response<R>, headers: &[(&str, &str)]) -> Response<R> {
    for (name, value) in headers {
        if let Ok(header) = Header::from_bytes(name.as_bytes(), value.as_bytes()) {
            response = response.with_header(header);
        }
    }
    response
}

fn respond_json(request: Request, status: u16, body: &Value) {
    let response = with_headers(
        Response::from_string(body.to_string()).with_status_code(status),
        &[
            ("Content-Type", "application/json"),
            ("Cache-Control", "no-store"),
        ],
    );
    let _ = request.respond(response);
}

fn respond_error(request: Request, error: &ConsoleError) {
    respond_json(
        request,
        error.status(),
        &json!({ "error": error.to_string() }),
    );
}

fn respond_bytes(request: Request, content_type: &str, bytes: Vec<u8>) {
    let response = with_headers(
        Response::from_data(bytes),
        &[
            ("Content-Type", content_type),
            ("Cache-Control", "no-store"),
        ],
    );
    let _ = request.respond(response);
}

fn token_of(request: &Request) -> Option<String> {
    request
        .headers()
        .iter()
        .find(|h| h.field.equiv("X-Console-Token"))
        .map(|h| h.value.as_str().to_owned())
}

fn handle(shared: &Shared, commands: &Sender<Command>, mut request: Request) {
    let url = request.url().split('?').next().unwrap_or("").to_owned();
    let token = token_of(&request);
    let now = Instant::now();
    let is_commander = shared.lock().touch(token.as_deref(), now);
    let method = request.method().clone();
    match (&method, url.as_str()) {
        (Method::Get, "/" | "/index.html") => {
            respond_bytes(request, "text/html; charset=utf-8", INDEX_HTML.into())
        }
        (Method::Get, "/app.js") => {
            respond_bytes(request, "text/javascript; charset=utf-8", APP_JS.into())
        }
        (Method::Get, "/style.css") => {
            respond_bytes(request, "text/css; charset=utf-8", STYLE_CSS.into())
        }
        (Method::Get, "/api/state") => {
            let state = shared.lock().state_json(token.as_deref());
            respond_json(request, 200, &state);
        }
        (Method::Get, "/api/events") => stream_events(shared, request),
        (Method::Get, frame) if frame.starts_with("/api/frame/") => {
            let camera = frame
                .trim_start_matches("/api/frame/")
                .trim_end_matches(".png")
                .parse::<usize>();
            let png = camera
                .ok()
                .and_then(|c| shared.lock().previews.get(c).map(|p| p.png.clone()));
            match png {
                Some(png) => respond_bytes(request, "image/png", png),
                None => respond_error(
                    request,
                    &ConsoleError::BadRequest(format!(
                        "{frame}: no such frame: accepted /api/frame/<camera>.png for the cell's cameras"
                    )),
                ),
            }
        }
        (Method::Post, path) => {
            let body = match read_body(&mut request) {
                Ok(body) => body,
                Err(error) => return respond_error(request, &error),
            };
            let result = match (path, token.as_deref()) {
                ("/api/claim", Some(token)) => shared.lock().claim(token, now).map(|()| json!({})),
                ("/api/claim", None) => Err(ConsoleError::BadRequest(
                    "claiming command needs the header X-Console-Token".into(),
                )),
                (_, _) if !is_commander => Err(ConsoleError::NotCommander {
                    idle_s: super::state::COMMAND_IDLE_S,
                }),
                ("/api/release", Some(token)) => {
                    shared.lock().release(token);
                    Ok(json!({}))
                }
                _ => command(shared, commands, path, &body),
            };
            match result {
                Ok(answer) => respond_json(request, 200, &answer),
                Err(error) => {
                    shared.publish(
                        json!({ "kind": "refused", "request": path, "error": error.to_string() }),
                    );
                    respond_error(request, &error)
                }
            }
        }
        (method, path) => respond_error(
            request,
            &ConsoleError::BadRequest(format!(
                "{method} {path}: not a request the console answers (see the page's requests in `geoloop console --help`)"
            )),
        ),
    }
}

fn read_body(request: &mut Request) -> Result<Value, ConsoleError> {
    let mut text = String::new();
    request
        .as_reader()
        .take(MAX_BODY_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| ConsoleError::BadRequest(format!("the request body: {e}")))?;
    if text.len() as u64 > MAX_BODY_BYTES {
        return Err(ConsoleError::BadRequest(format!(
            "the request body is over {MAX_BODY_BYTES} bytes"
        )));
    }
    if text.trim().is_empty() {
        return Ok(json!({}));
    }
    serde_json::from_str(&text)
        .map_err(|e| ConsoleError::BadRequest(format!("the request body is not JSON: {e}")))
}

fn parse<T: for<'de> Deserialize<'de>>(body: &Value, accepted: &str) -> Result<T, ConsoleError> {
    T::deserialize(body).map_err(|e| ConsoleError::BadRequest(format!("{e}: accepted {accepted}")))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Click {
    what: String,
    camera: usize,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RegionRequest {
    camera: usize,
    polygon: Option<Vec<[f64; 2]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRequest {
    file: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NameRequest {
    name: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FramesRequest {
    laser: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StageRequest {
    stage: String,
    #[serde(default)]
    confirm: bool,
}

fn command(
    shared: &Shared,
    commands: &Sender<Command>,
    path: &str,
    body: &Value,
) -> Result<Value, ConsoleError> {
    match path {
        "/api/click" => {
            let click: Click = parse(
                body,
                r#"{"what": "start" or "direction", "camera": 0, "x": px, "y": px}"#,
            )?;
            let direction = match click.what.as_str() {
                "start" => false,
                "direction" => true,
                other => {
                    return Err(ConsoleError::BadRequest(format!(
                        "what = {other:?}: accepted \"start\" or \"direction\""
                    )));
                }
            };
            shared
                .lock()
                .set_click(direction, click.camera, Point2::new(click.x, click.y))?;
            Ok(json!({}))
        }
        "/api/region" => {
            let region: RegionRequest = parse(
                body,
                r#"{"camera": index, "polygon": [[x, y], ...] or null}"#,
            )?;
            shared.lock().set_region(region.camera, region.polygon)?;
            Ok(json!({}))
        }
        "/api/path" => {
            let file: FileRequest =
                parse(body, r#"{"file": "a path file inside the job's folder"}"#)?;
            shared.lock().set_path(&file.file)?;
            Ok(json!({}))
        }
        "/api/strategy" => {
            let name: NameRequest = parse(body, r#"{"name": "naive", "paper" or "balanced"}"#)?;
            shared.lock().set_strategy(&name.name)?;
            Ok(json!({}))
        }
        "/api/frames" => {
            let frames: FramesRequest = parse(body, r#"{"laser": true or false}"#)?;
            submit(
                shared,
                commands,
                Command::Refresh {
                    laser: frames.laser,
                },
            )?;
            Ok(json!({}))
        }
        "/api/stage" => {
            let request: StageRequest = parse(
                body,
                r#"{"stage": "calibrate", "characterize", "plan", "dry_run" or "execute", "confirm": bool}"#,
            )?;
            let stage = Stage::parse(&request.stage)?;
            shared.lock().check_confirmed(stage, request.confirm)?;
            submit(shared, commands, Command::Run(stage))?;
            Ok(json!({ "stage": stage.name() }))
        }
        "/api/job/save" => {
            let file: FileRequest =
                parse(body, r#"{"file": "a .toml name inside the job's folder"}"#)?;
            let written = shared.lock().save_job(&file.file)?;
            Ok(json!({ "written": written }))
        }
        "/api/job/load" => {
            let file: FileRequest =
                parse(body, r#"{"file": "a job file inside the job's folder"}"#)?;
            shared.lock().load_job(&file.file)?;
            Ok(json!({}))
        }
        other => Err(ConsoleError::BadRequest(format!(
            "POST {other}: not a request the console answers"
        ))),
    }
}

/// Server-sent events: every event from now on, a comment every 15 s to keep the line open.
/// Written on the raw connection (tiny_http would buffer a streamed body).
fn stream_events(shared: &Shared, request: Request) {
    let mut writer = request.into_writer();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    if writer
        .write_all(head.as_bytes())
        .and_then(|()| writer.flush())
        .is_err()
    {
        return;
    }
    let mut next = shared.event_count();
    loop {
        let (events, after) = shared.events_since(next, Duration::from_secs(15));
        next = after;
        let text: String = match events.is_empty() {
            true => ": still here\n\n".into(),
            false => events.iter().map(|e| format!("data: {e}\n\n")).collect(),
        };
        if writer
            .write_all(text.as_bytes())
            .and_then(|()| writer.flush())
            .is_err()
        {
            return;
        }
    }
}
