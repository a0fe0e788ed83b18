//! `geoloop run [SCENE] [--strategy naive|paper|balanced] [--record FILE.rrd] [--json]
//! [--images DIR]`: the whole maneuver on the twin of a scene (issue 6 item 4), evaluated
//! against its ground truth; `--record` writes a rerun recording of it (item 5, `src/record/`).
//! Without SCENE the built-in `scenes/sphere_square30.toml` (and its CAD path) runs, so
//! `geoloop` alone works from any folder. Progress goes to stderr; with `--json` stdout holds
//! one JSON object.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use crate::cad::CadPath;
use crate::cell::{CellSession, ExecutionReport, Frame, JointsRad, SimCell, SimCellConfig};
use crate::maneuver::{
    Calibration, LocatedSpot, ManeuverObserver, ManeuverSettings, PlannedMotion, Step, SurfaceFit,
    run_maneuver,
};
use crate::plan::{MappedPath, Strategy};
use crate::record::{
    Recorder, RecordingObserver, record_metrics, record_twin_cell, record_twin_execution,
};
use crate::scene::Scene;
use crate::sim::truth::evaluate::evaluate_on_twin;
use crate::vision::{Blob, Detection, StartSelection};

/// The built-in default scene and its CAD path.
const DEFAULT_SCENE_FILE: &str = "scenes/sphere_square30.toml";
const DEFAULT_SCENE: &str = include_str!("../../scenes/sphere_square30.toml");
const DEFAULT_PATH: &str = include_str!("../../scenes/paths/square30.toml");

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
}

/// Passes every hook to two observers (the progress display and the recording).
struct Both<'a>(&'a mut dyn ManeuverObserver, &'a mut dyn ManeuverObserver);

impl ManeuverObserver for Both<'_> {
    fn step_started(&mut self, step: Step) {
        self.0.step_started(step);
        self.1.step_started(step);
    }
    fn step_finished(&mut self, step: Step, elapsed: Duration) {
        self.0.step_finished(step, elapsed);
        self.1.step_finished(step, elapsed);
    }
    fn progress(&mut self, step: Step, done: usize, total: usize) {
        self.0.progress(step, done, total);
        self.1.progress(step, done, total);
    }
    fn calibration_frame(
        &mut self,
        pose: usize,
        camera: usize,
        joints_rad: &JointsRad,
        frame: &Frame,
        detection: &Detection,
    ) {
        self.0
            .calibration_frame(pose, camera, joints_rad, frame, detection);
        self.1
            .calibration_frame(pose, camera, joints_rad, frame, detection);
    }
    fn views(&mut self, calibration: &Calibration) {
        self.0.views(calibration);
        self.1.views(calibration);
    }
    fn spot_frame(
        &mut self,
        camera: usize,
        frame: &Frame,
        detection: &Detection,
        in_region: &[Blob],
    ) {
        self.0.spot_frame(camera, frame, detection, in_region);
        self.1.spot_frame(camera, frame, detection, in_region);
    }
    fn located_spots(&mut self, spots: &[LocatedSpot]) {
        self.0.located_spots(spots);
        self.1.located_spots(spots);
    }
    fn surface(&mut self, fit: &SurfaceFit) {
        self.0.surface(fit);
        self.1.surface(fit);
    }
    fn start(&mut self, start: &StartSelection) {
        self.0.start(start);
        self.1.start(start);
    }
    fn mapped_path(&mut self, mapped: &MappedPath) {
        self.0.mapped_path(mapped);
        self.1.mapped_path(mapped);
    }
    fn trajectory(&mut self, motion: &PlannedMotion) {
        self.0.trajectory(motion);
        self.1.trajectory(motion);
    }
    fn execution(&mut self, report: &ExecutionReport) {
        self.0.execution(report);
        self.1.execution(report);
    }
}

/// Progress on stderr and optional PNG frames.
struct Progress {
    bar: indicatif::ProgressBar,
    images: Option<PathBuf>,
    error: Option<String>,
}

impl Progress {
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

/// Run `geoloop run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let strategy = args.strategy.unwrap_or(Strategy::Paper);
    // Opened first, so that a build without the `record` feature or a bad path is refused
    // before anything runs.
    let recorder = match &args.record {
        Some(file) => Some(
            Recorder::create(file, "geoloop")
                .with_context(|| format!("--record {}", file.display()))?,
        ),
        None => None,
    };
    let (scene, cad) = match &args.scene {
        Some(file) => {
            let scene = Scene::load(file)?;
            let cad = CadPath::load(&scene.path_file)?;
            (scene, cad)
        }
        None => (
            Scene::parse(DEFAULT_SCENE, Path::new(DEFAULT_SCENE_FILE))?,
            CadPath::from_toml_str(DEFAULT_PATH, "scenes/paths/square30.toml (built in)")?,
        ),
    };
    if let Some(folder) = &args.images {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot create the image folder {}", folder.display()))?;
    }
    let settings = ManeuverSettings::from_scene_with_cad(&scene, cad, strategy)?;
    let cell = SimCell::new(scene.clone(), SimCellConfig::default())?;
    let mut session = CellSession::connect(cell)?
        .activate()
        .map_err(|(_, error)| error)?;
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let mut progress = Progress {
        bar,
        images: args.images.clone(),
        error: None,
    };
    let result = match &recorder {
        Some(recorder) => {
            record_twin_cell(recorder, &session.backend().truth())?;
            let mut recording = RecordingObserver::new(recorder);
            let result = run_maneuver(
                &mut session,
                &settings,
                &mut Both(&mut progress, &mut recording),
            );
            recording.finish()?;
            result
        }
        None => run_maneuver(&mut session, &settings, &mut progress),
    };
    progress.bar.finish_and_clear();
    if let Some(error) = progress.error {
        anyhow::bail!("writing frames: {error}");
    }
    let report = result?;
    let truth = session.backend().truth();
    let executed = truth.executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed)?;
    if let Some(recorder) = recorder {
        record_twin_execution(&recorder, &truth, &executed)?;
        record_metrics(&recorder, &report, &evaluation)?;
        recorder.finish()?;
    }
    let timings_ms: serde_json::Map<String, serde_json::Value> = report
        .timings
        .iter()
        .map(|(step, d)| (step.name().to_string(), json!(d.as_secs_f64() * 1e3)))
        .collect();
    let object = json!({
        "scene": scene.file.display().to_string(),
        "strategy": strategy.name(),
        "closure_gap_mm": evaluation.closure_gap_mm,
        "trace_error_mm": evaluation.trace_error_mm,
        "side_errors_mm": evaluation.side_errors_mm,
        "turn_errors_deg": evaluation.turn_errors_deg,
        "max_orientation_error_deg": evaluation.max_orientation_error_deg,
        "max_height_error_mm": evaluation.max_height_error_mm,
        "start_error_mm": evaluation.start_error_mm,
        "spots_used": report.spots_used(),
        "view_rms_px": report.view_rms_px(),
        "fit": report.fit.surface.kind(),
        "fit_rms_mm": report.fit.rms_mm,
        "timings_ms": timings_ms,
    });
    if args.json {
        println!("{object}");
    } else {
        println!("geoloop run: {} ({strategy})", scene.file.display());
        println!();
        println!("step        time_ms");
        for (step, elapsed) in &report.timings {
            println!(
                "{:<11} {:>8.1}",
                format!("{step:?}"),
                elapsed.as_secs_f64() * 1e3
            );
        }
        println!();
        println!(
            "view rms:              {} px",
            list(&report.view_rms_px(), 3)
        );
        println!("spots used:            {}", report.spots_used());
        println!(
            "fit:                   {} (rms {:.4} mm)",
            report.fit.surface.kind(),
            report.fit.rms_mm
        );
        println!("closure gap:           {:.4} mm", evaluation.closure_gap_mm);
        println!(
            "trace error:           {}",
            optional_mm(evaluation.trace_error_mm)
        );
        println!(
            "start error:           {}",
            optional_mm(evaluation.start_error_mm)
        );
        println!(
            "side errors:           {} mm",
            list(&evaluation.side_errors_mm, 4)
        );
        println!(
            "turn errors:           {} deg",
            list(&evaluation.turn_errors_deg, 3)
        );
        println!(
            "max orientation error: {:.3} deg",
            evaluation.max_orientation_error_deg
        );
        println!(
            "max height error:      {:.4} mm",
            evaluation.max_height_error_mm
        );
    }
    Ok(())
}

/// Numbers as `[a, b, c]` with `decimals` places.
fn list(values: &[f64], decimals: usize) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:.decimals$}")).collect();
    format!("[{}]", items.join(", "))
}

/// A figure that only some workpieces have (analytic ground truth), in mm.
fn optional_mm(value: Option<f64>) -> String {
    match value {
        Some(mm) => format!("{mm:.4} mm"),
        None => "not available for this workpiece".into(),
    }
}
