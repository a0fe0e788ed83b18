//! What the twin's and the real cell's `geoloop run` share: the arguments and the progress
//! printer.

use std::path::PathBuf;
use std::time::Duration;

use crate::cell::{Frame, JointsRad};
use crate::maneuver::{ManeuverObserver, Step};
use crate::plan::Strategy;
use crate::vision::{Blob, Detection};

/// Arguments of `geoloop run`.
#[derive(Debug, Default, clap::Args)]
pub struct RunArgs {
    /// Scene file (TOML); default: the built-in scenes/sphere_square30.toml.
    pub scene: Option<PathBuf>,
    /// Mapping strategy: naive, paper or balanced (default paper).
    #[arg(long)]
    pub strategy: Option<Strategy>,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    pub json: bool,
    /// Write every camera frame the maneuver captures as PNG into this folder.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Write a rerun recording (.rrd) of the run: cell, ground truth, frames, spots, fit,
    /// paths, joints, metrics.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Perturb the twin with the draws of this run seed (a sweep line's `seed` reproduces
    /// that line); without --vary every perturbation is drawn.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The perturbations drawn from --seed: arm, noise, placement, cameras, laser, start, lens,
    /// exposure, ambient (comma-separated), all or none (default: none without --seed, all
    /// with it).
    #[arg(long, value_name = "KEYS")]
    pub vary: Option<String>,
    /// Which of the scene's camera and light effects the twin keeps: all (default), none
    /// (ideal pinholes, clay, no workshop light), distortion (lens distortion only) or
    /// photometry (all but distortion).
    #[arg(long, value_name = "NAME")]
    pub effects: Option<String>,
    /// Twin only: replace stages with the twin's truth (the error budget): arm, noise, views,
    /// spots, surface, start, all or none, comma separated (see `geoloop budget`).
    #[arg(long, value_name = "STAGES")]
    pub ideal: Option<String>,
    /// With --json, add the wall time of each step (`timings_ms`, which differs from run to
    /// run; everything else is the same for the same scene and seed).
    #[arg(long)]
    pub timings: bool,
    /// The CAD path to trace instead of the job's (TOML, or a DXF drawing with one outline).
    #[arg(long, value_name = "PATH.toml|PATH.dxf")]
    pub path: Option<PathBuf>,
    /// Real cell: the job file (TOML: arm, tool, path, clicks, regions, calibration region,
    /// lenses, outputs, speeds); needs --robot and --camera.
    #[arg(long, value_name = "JOB.toml")]
    pub job: Option<PathBuf>,
    /// Real cell: the controller's RMI address (HOST or HOST:PORT, port default 16001).
    #[arg(long, value_name = "HOST[:PORT]")]
    pub robot: Option<String>,
    /// Real cell: one camera source per camera of the job, in order: v4l2:/dev/video0[?size=WxH],
    /// folder:DIR (replayed PNG frames) or `http://host[:port]/path` (one PNG frame per GET).
    #[arg(long = "camera", value_name = "URI")]
    pub cameras: Vec<String>,
    /// Real cell: trace the path. Without it the run is a dry run: calibration poses and
    /// correction visits only (torch off), the planned path and joint trajectory printed.
    #[arg(long)]
    pub execute: bool,
    /// Trace even when the self-check predicts an error beyond the job's `[tolerance]` (the
    /// report says it was forced). Without it such a run stops after planning, the torch off.
    #[arg(long)]
    pub force: bool,
    /// Real cell: the controller's speed override, percent (FRC_SetOverRide), set before any
    /// motion.
    #[arg(long, value_name = "PCT")]
    pub speed_override: Option<u32>,
    /// Real cell: write the JSON report here too, also when the run fails midway.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
}

/// Progress on stderr and optional PNG frames.
pub(crate) struct Progress {
    pub(crate) bar: indicatif::ProgressBar,
    pub(crate) images: Option<PathBuf>,
    pub(crate) error: Option<String>,
}

impl Progress {
    /// A progress line on `bar`, frames written into `images` when given.
    pub(crate) fn new(bar: indicatif::ProgressBar, images: Option<PathBuf>) -> Self {
        Self {
            bar,
            images,
            error: None,
        }
    }

    /// Clears the progress line.
    pub(crate) fn finish(&self) {
        self.bar.finish_and_clear();
    }

    fn save(&mut self, name: String, frame: &Frame) {
        if let Some(folder) = &self.images
            && let Err(e) = frame.save(folder.join(&name))
        {
            self.error = Some(format!("{}: {e}", folder.join(name).display()));
        }
    }
}

impl ManeuverObserver for Progress {
    fn step_started(&mut self, step: Step) {
        self.bar.set_message(step.name());
    }
    fn step_finished(&mut self, step: Step, elapsed: Duration) {
        self.bar.println(format!(
            "{:<14} {:>9.1} ms",
            step.name(),
            elapsed.as_secs_f64() * 1e3
        ));
    }
    fn calibration_frame(
        &mut self,
        pose: usize,
        camera: usize,
        _joints_rad: &JointsRad,
        frame: &Frame,
        _detection: &Detection,
    ) {
        self.bar.tick();
        self.save(
            format!("calibration_pose{pose:02}_camera{camera}.png"),
            frame,
        );
    }
    fn spot_frame(
        &mut self,
        camera: usize,
        frame: &Frame,
        _detection: &Detection,
        _in_region: &[Blob],
    ) {
        self.save(format!("spots_camera{camera}.png"), frame);
    }
}
