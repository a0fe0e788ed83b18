//! `geoloop run [SCENE] [--strategy naive|paper|balanced] [--json] [--images DIR]`: the whole
//! maneuver on the twin of a scene (issue 6 item 4), evaluated against its ground truth.
//! Without SCENE the built-in `scenes/sphere_square30.toml` (and its CAD path) runs, so
//! `geoloop` alone works from any folder. Progress goes to stderr; with `--json` stdout holds
//! one JSON object.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use crate::cad::CadPath;
use crate::cell::{CellSession, Frame, SimCell, SimCellConfig};
use crate::maneuver::{ManeuverObserver, ManeuverSettings, Step, run_maneuver};
use crate::plan::Strategy;
use crate::scene::Scene;
use crate::sim::truth::evaluate::{evaluate_on_twin, executed_path_from_waypoints};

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
        _joints_rad: &crate::cell::JointsRad,
        frame: &Frame,
        _detection: &crate::vision::Detection,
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
        _detection: &crate::vision::Detection,
        _in_region: &[crate::vision::Blob],
    ) {
        self.save(format!("spots_camera{camera}.png"), frame);
    }
}

/// Run `geoloop run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let strategy = args.strategy.unwrap_or(Strategy::Paper);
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
    let result = run_maneuver(&mut session, &settings, &mut progress);
    progress.bar.finish_and_clear();
    if let Some(error) = progress.error {
        anyhow::bail!("writing frames: {error}");
    }
    let report = result?;
    let truth = session.backend().truth();
    let executed =
        executed_path_from_waypoints(truth.true_geometry, &settings.tool, &report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed)?;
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
