//! The operator's console (`geoloop console`): a local web page, served by geoloop itself,
//! where the cell's operator sees every camera, clicks the start and the direction on camera 0
//! (the paper's Fig. 6), draws the camera-space regions (Fig. 5), picks the CAD path and the
//! strategy, runs Calibrate, Characterize, Plan, Dry run and Execute one at a time, and reads the
//! report. It works the same on the twin and on a real cell: the page talks to this module, this
//! module to a [`Cell`](crate::cell::Cell) through the maneuver's own steps
//! ([`advance_maneuver`](crate::maneuver::advance_maneuver)).
//!
//! | file | part |
//! |---|---|
//! | [`workspace`] | the job's folder: every file read or written stays inside it |
//! | [`state`] | what the operator set (clicks, regions, path, strategy), checked like any input; the page's state with its overlays |
//! | [`driver`] | the thread that owns the cell session and runs the stages |
//! | [`server`] | HTTP (tiny_http): the page, the JSON requests, the event stream, who commands |
//! | `page/` | plain HTML, CSS and JavaScript, shipped in the binary |
//!
//! Safety: a request is refused, with a message the page shows, before anything moves; only
//! one browser commands at a time (the others watch); Execute on a real cell needs the page's
//! confirmation, which shows the speed override.

pub mod driver;
pub mod server;
pub mod state;
pub mod workspace;

use std::path::PathBuf;

use crate::maneuver::{ManeuverError, Step};

pub use driver::{CellHooks, spawn_driver};
pub use server::{ConsoleServer, serve};
pub use state::{Console, ConsoleCell, Shared};

/// The page's stage buttons, in order. Each runs the maneuver's steps up to its last one
/// (the steps before it that have not run yet run first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// The laser frames (with the arm at home, out of view) and the view calibration.
    Calibrate,
    /// The spots located (eq 3) and the surface fitted (eq 6).
    Characterize,
    /// The start lifted onto the fit and the CAD path mapped.
    Plan,
    /// The correction visits (torch off) and the joint trajectory: nothing is traced.
    DryRun,
    /// The path traced with the process on.
    Execute,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 5] = [
        Stage::Calibrate,
        Stage::Characterize,
        Stage::Plan,
        Stage::DryRun,
        Stage::Execute,
    ];

    /// The name the page sends.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Calibrate => "calibrate",
            Stage::Characterize => "characterize",
            Stage::Plan => "plan",
            Stage::DryRun => "dry_run",
            Stage::Execute => "execute",
        }
    }

    /// The stage of a name, or an error naming those accepted.
    pub fn parse(name: &str) -> Result<Stage, ConsoleError> {
        Stage::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| ConsoleError::UnknownStage { name: name.into() })
    }

    /// The maneuver step this stage ends with.
    pub fn last_step(self) -> Step {
        match self {
            Stage::Calibrate => Step::Calibrate,
            Stage::Characterize => Step::Fit,
            Stage::Plan => Step::Map,
            Stage::DryRun => Step::Check,
            Stage::Execute => Step::Execute,
        }
    }
}

/// A request the console refuses, with what was wrong and what is accepted. Nothing moves on
/// any of them.
#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    /// Another browser holds the command.
    #[error(
        "another browser commands this cell: this page watches (take command when that one releases it or has been silent for {idle_s} s)"
    )]
    NotCommander { idle_s: u64 },
    /// A stage runs; the cell is busy.
    #[error("{stage} is running: wait until it ends")]
    Busy { stage: &'static str },
    /// A click outside the camera's image.
    #[error(
        "the click at ({x:.2}, {y:.2}) px is outside camera {camera}'s image: accepted 0 <= x < {width_px}, 0 <= y < {height_px}"
    )]
    ClickOutside {
        camera: usize,
        x: f64,
        y: f64,
        width_px: u32,
        height_px: u32,
    },
    /// The start and the direction are clicked on camera 0 (Fig. 6).
    #[error("the {what} is clicked on camera 0, not camera {camera}")]
    ClickCamera { what: &'static str, camera: usize },
    /// A camera the cell does not have.
    #[error("camera {camera} does not exist: the cell has cameras 0..{cameras}")]
    NoSuchCamera { camera: usize, cameras: usize },
    /// A region polygon with fewer than 3 points.
    #[error("a region of camera {camera} needs at least 3 points, got {points}")]
    RegionTooFewPoints { camera: usize, points: usize },
    /// A region polygon the region check refuses (self-intersecting, degenerate).
    #[error("region of camera {camera}: {detail}")]
    Region { camera: usize, detail: String },
    /// A file outside the job's folder (or a name that could reach outside it).
    #[error(
        "{file}: outside the job's folder {folder}: accepted a relative path inside it, without '..'"
    )]
    OutsideFolder { file: String, folder: PathBuf },
    /// A file that cannot be read or written.
    #[error("{file}: {detail}")]
    File { file: String, detail: String },
    /// The CAD path, the job or the settings refused (a path that does not close, a speed over
    /// the cap).
    #[error("{0}")]
    Settings(String),
    /// A stage name the page does not have.
    #[error("unknown stage {name:?}: accepted calibrate, characterize, plan, dry_run, execute")]
    UnknownStage { name: String },
    /// Execute on a real robot without the page's confirmation.
    #[error(
        "execute on the real robot needs the operator's confirmation (speed override {speed}): nothing moved"
    )]
    NeedsConfirmation { speed: String },
    /// A malformed request: what was wrong and what is accepted.
    #[error("{0}")]
    BadRequest(String),
    /// The cell's thread is gone (the cell could not be opened, or it stopped).
    #[error("the cell is not available: {0}")]
    CellGone(String),
}

impl ConsoleError {
    /// The HTTP status the server answers with.
    pub fn status(&self) -> u16 {
        match self {
            ConsoleError::NotCommander { .. } => 403,
            ConsoleError::Busy { .. } => 409,
            ConsoleError::CellGone(_) => 503,
            _ => 400,
        }
    }
}

impl From<ManeuverError> for ConsoleError {
    fn from(error: ManeuverError) -> Self {
        ConsoleError::Settings(error.to_string())
    }
}
