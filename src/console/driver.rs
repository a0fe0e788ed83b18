//! The cell's thread: it opens the cell, owns its session, and runs what the page asks for,
//! one thing at a time: refresh the frames (laser on or off), or run a [`Stage`] through the
//! maneuver's own steps ([`advance_maneuver`]). Progress goes to the pages as events; the
//! record is put back after each stage, also when it fails, so nothing measured is lost.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::Duration;

use serde_json::{Value, json};

use crate::cell::{Active, Cell, CellSession, Frame};
use crate::maneuver::ideal::NoTruth;
use crate::maneuver::{ManeuverObserver, ManeuverReport, ManeuverSettings, Step, advance_maneuver};

use super::state::{Preview, Shared};
use super::{ConsoleError, Stage};

/// What the page asks the cell's thread for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// New frames of every camera, the laser on or off.
    Refresh { laser: bool },
    /// Run a stage.
    Run(Stage),
}

/// The cell-specific parts the console cannot know: the twin's figures and log. A real cell
/// has neither.
#[allow(clippy::type_complexity)]
pub struct CellHooks<B> {
    /// The figures of an executed maneuver (the twin: the evaluation against its truth).
    pub measure:
        Option<Box<dyn Fn(&B, &ManeuverSettings, &ManeuverReport) -> Result<Value, String>>>,
    /// The cell's log (the twin: motions admitted and outputs written).
    pub log: Option<Box<dyn Fn(&B) -> Value>>,
    /// The torch's digital output, switched off (with the laser) when a stage fails.
    pub process_dout: Option<u32>,
}

impl<B> Default for CellHooks<B> {
    fn default() -> Self {
        Self {
            measure: None,
            log: None,
            process_dout: None,
        }
    }
}

/// Start the cell's thread: `open` opens and activates the cell there (a cell need not be
/// `Send`), `hooks` are built with it. Returns the channel that takes [`Command`]s. The cell's
/// frame sizes are in the shared state once it is open; an error opening it is kept there.
pub fn spawn_driver<B, F>(shared: Arc<Shared>, open: F) -> Sender<Command>
where
    B: Cell + 'static,
    F: FnOnce() -> Result<(CellSession<B, Active>, CellHooks<B>), String> + Send + 'static,
{
    let (sender, receiver) = channel();
    std::thread::spawn(move || match open() {
        Ok((session, hooks)) => drive(&shared, session, &hooks, &receiver),
        Err(error) => {
            shared.lock().cell_error = Some(error.clone());
            shared.publish(json!({ "kind": "cell", "error": error }));
        }
    });
    sender
}

fn drive<B: Cell>(
    shared: &Shared,
    mut session: CellSession<B, Active>,
    hooks: &CellHooks<B>,
    commands: &Receiver<Command>,
) {
    {
        let mut console = shared.lock();
        let description = session.describe();
        console.camera_sizes_px = description.camera_sizes_px;
        console.cell_name = description.name;
    }
    refresh(shared, &mut session, hooks, false);
    shared.publish(json!({ "kind": "cell", "ready": true }));
    while let Ok(command) = commands.recv() {
        match command {
            Command::Refresh { laser } => refresh(shared, &mut session, hooks, laser),
            Command::Run(stage) => {
                run_stage(shared, &mut session, hooks, stage);
                let laser = shared.lock().previews.first().is_some_and(|p| p.laser);
                refresh(shared, &mut session, hooks, laser);
            }
        }
        shared.lock().busy = None;
        shared.publish(json!({ "kind": "idle" }));
    }
}

/// New preview frames of every camera; on a failed capture the old frames stay and the
/// error is told.
fn refresh<B: Cell>(
    shared: &Shared,
    session: &mut CellSession<B, Active>,
    hooks: &CellHooks<B>,
    laser: bool,
) {
    let result = capture_all(session, laser);
    let mut console = shared.lock();
    if let Some(log) = &hooks.log {
        console.cell_log = log(session.backend());
    }
    match result {
        Ok(previews) => {
            console.previews = previews;
            console.frames_version += 1;
            let version = console.frames_version;
            drop(console);
            shared.publish(json!({ "kind": "frames", "version": version }));
        }
        Err(error) => {
            drop(console);
            shared.publish(json!({ "kind": "message", "error": format!("frames: {error}") }));
        }
    }
}

fn capture_all<B: Cell>(
    session: &mut CellSession<B, Active>,
    laser: bool,
) -> Result<Vec<Preview>, String> {
    let cameras = session.describe().camera_sizes_px.len();
    if laser {
        session.set_laser(true).map_err(|e| e.to_string())?;
    }
    let frames: Result<Vec<Frame>, _> = (0..cameras)
        .map(|camera| session.capture_preview(camera))
        .collect();
    if laser {
        session.set_laser(false).map_err(|e| e.to_string())?;
    }
    frames
        .map_err(|e| e.to_string())?
        .iter()
        .map(|frame| {
            let mut png = Vec::new();
            frame
                .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|e| format!("PNG: {e}"))?;
            Ok(Preview { png, laser })
        })
        .collect()
}

/// Progress of the maneuver's steps, as events.
struct Events<'a> {
    shared: &'a Shared,
    stage: Stage,
}

impl ManeuverObserver for Events<'_> {
    fn step_started(&mut self, step: Step) {
        self.shared.publish(json!({
            "kind": "step", "stage": self.stage.name(), "step": step.name(), "state": "started",
        }));
    }
    fn step_finished(&mut self, step: Step, elapsed: Duration) {
        self.shared.publish(json!({
            "kind": "step", "stage": self.stage.name(), "step": step.name(), "state": "finished",
            "wall_ms": elapsed.as_secs_f64() * 1e3,
        }));
    }
    fn progress(&mut self, step: Step, done: usize, total: usize) {
        self.shared.publish(json!({
            "kind": "progress", "stage": self.stage.name(), "step": step.name(),
            "done": done, "total": total,
        }));
    }
}

fn run_stage<B: Cell>(
    shared: &Shared,
    session: &mut CellSession<B, Active>,
    hooks: &CellHooks<B>,
    stage: Stage,
) {
    shared.publish(json!({ "kind": "stage", "stage": stage.name(), "state": "started" }));
    let (settings, mut record) = {
        let mut console = shared.lock();
        match console.settings() {
            Ok(settings) => (settings, std::mem::take(&mut console.record)),
            Err(error) => {
                console.last_stage = Some((stage, Some(error.to_string())));
                drop(console);
                finished(shared, stage, Some(error.to_string()));
                return;
            }
        }
    };
    let mut events = Events { shared, stage };
    let result = advance_maneuver(
        session,
        &settings,
        stage.last_step(),
        &mut events,
        &mut record,
        &NoTruth,
    );
    if result.is_err() {
        // The torch and the laser off; the arm is at home or stopped where the cell stopped it.
        if let Some(dout) = hooks.process_dout {
            let _ = session.write_output(dout, false);
        }
        let _ = session.set_laser(false);
    }
    let metrics = match (&result, stage, &hooks.measure) {
        (Ok(()), Stage::Execute, Some(measure)) => Some(
            record
                .report(&settings, crate::maneuver::IdealStages::NONE)
                .map_err(|e| e.to_string())
                .and_then(|report| measure(session.backend(), &settings, &report)),
        ),
        _ => None,
    };
    let error = match (&result, &metrics) {
        (Err(error), _) => Some(match record.failed_step {
            Some(step) => format!("{}: {error}", step.name()),
            None => error.to_string(),
        }),
        (_, Some(Err(error))) => Some(format!("evaluation: {error}")),
        _ => None,
    };
    {
        let mut console = shared.lock();
        console.record = record;
        if let Some(Ok(metrics)) = metrics {
            console.metrics = Some(metrics);
        }
        console.last_stage = Some((stage, error.clone()));
    }
    finished(shared, stage, error);
}

fn finished(shared: &Shared, stage: Stage, error: Option<String>) {
    shared.publish(json!({
        "kind": "stage", "stage": stage.name(), "state": "finished",
        "ok": error.is_none(), "error": error,
    }));
}

/// Hand a command to the cell's thread after checking that the cell is there and idle; the
/// stage is marked busy before the thread takes it, so that edits are refused from now on.
pub fn submit(
    shared: &Shared,
    commands: &Sender<Command>,
    command: Command,
) -> Result<(), ConsoleError> {
    let mut console = shared.lock();
    if let Some(error) = &console.cell_error {
        return Err(ConsoleError::CellGone(error.clone()));
    }
    if console.camera_sizes_px.is_empty() {
        return Err(ConsoleError::CellGone("the cell is still opening".into()));
    }
    console.check_idle()?;
    if let Command::Run(stage) = command {
        console.busy = Some(stage);
    }
    commands
        .send(command)
        .map_err(|_| ConsoleError::CellGone("the cell's thread stopped".into()))
}
