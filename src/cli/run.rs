//! `geoloop run [SCENE] [--strategy naive|paper|balanced] [--record FILE.rrd] [--json]
//! [--images DIR] [--seed S [--vary KEYS]] [--effects E] [--ideal STAGES] [--timings]`: the whole maneuver on the twin of a
//! scene; with `--job JOB --robot HOST[:PORT] --camera URI ...` on a real cell instead
//! ([`super::cell_run`]). On the twin: the whole maneuver, evaluated against its ground truth; `--record` writes a rerun
//! recording of it (item 5, `src/record/`); `--seed` perturbs the twin as a sweep's run of that
//! seed does (`src/sweep/`). The same scene and seed give the same JSON, byte for byte
//! (wall timings only with `--timings`).
//! Without SCENE the built-in `scenes/sphere_square30.toml` (and its CAD path) runs, so
//! `geoloop` alone works from any folder. Progress goes to stderr; with `--json` stdout holds
//! one JSON object.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use crate::cad::CadPath;
use crate::cell::{Frame, JointsRad};
use crate::maneuver::IdealStages;
use crate::maneuver::{ManeuverObserver, ManeuverReport, Step};
use crate::plan::Strategy;
use crate::record::Recorder;
use crate::scene::realism::Effects;
use crate::scene::{Job, Scene};
use crate::sim::SimCellConfig;
use crate::sweep::{Perturbation, PerturbationRanges, TrialSetup, VarySet, run_trial_ideal};
use crate::vision::{Blob, Detection};

/// The built-in default scene and its CAD path.
const DEFAULT_SCENE_FILE: &str = "scenes/sphere_square30.toml";
const DEFAULT_SCENE: &str = include_str!("../../scenes/sphere_square30.toml");
const DEFAULT_JOB_FILE: &str = "scenes/jobs/sphere_square30.toml";
const DEFAULT_JOB: &str = include_str!("../../scenes/jobs/sphere_square30.toml");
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
    /// Real cell: the job file (TOML: arm, tool, path, clicks, regions, calibration region,
    /// lenses, outputs, speeds); needs --robot and --camera.
    #[arg(long, value_name = "JOB.toml")]
    pub job: Option<PathBuf>,
    /// Real cell: the controller's RMI address (HOST or HOST:PORT, port default 16001).
    #[arg(long, value_name = "HOST[:PORT]")]
    pub robot: Option<String>,
    /// Real cell: one camera source per camera of the job, in order: v4l2:/dev/video0[?size=WxH],
    /// folder:DIR (replayed PNG frames) or http://host[:port]/path (one PNG frame per GET).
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
pub(super) struct Progress {
    bar: indicatif::ProgressBar,
    images: Option<PathBuf>,
    error: Option<String>,
}

impl Progress {
    /// A progress line on `bar`, frames written into `images` when given.
    pub(super) fn new(bar: indicatif::ProgressBar, images: Option<PathBuf>) -> Self {
        Self {
            bar,
            images,
            error: None,
        }
    }

    /// Clears the progress line.
    pub(super) fn finish(&self) {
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

/// Run `geoloop run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    if args.robot.is_some() || args.job.is_some() || !args.cameras.is_empty() {
        return super::cell_run::run(args);
    }
    if args.execute || args.speed_override.is_some() || args.report.is_some() {
        anyhow::bail!(
            "--execute, --speed-override and --report are for a real cell (--job, --robot, --camera); the twin always executes"
        );
    }
    let strategy = args.strategy.unwrap_or(Strategy::Paper);
    let ideal = match &args.ideal {
        Some(list) => IdealStages::parse(list).context("--ideal")?,
        None => IdealStages::NONE,
    };
    let vary = match &args.vary {
        Some(keys) => VarySet::parse(keys)?,
        None if args.seed.is_some() => VarySet::all(),
        None => VarySet::none(),
    };
    // Opened first, so that a build without the `record` feature or a bad path is refused
    // before anything runs.
    let recorder = match &args.record {
        Some(file) => Some(
            Recorder::create(file, "geoloop")
                .with_context(|| format!("--record {}", file.display()))?,
        ),
        None => None,
    };
    let effects_name = args.effects.as_deref().unwrap_or("all");
    let effects = Effects::parse(effects_name).ok_or_else(|| {
        anyhow::anyhow!(
            "--effects {effects_name:?}: unknown; accepted: {}",
            Effects::NAMES
        )
    })?;
    let (mut scene, cad) = match &args.scene {
        Some(file) => {
            let scene = Scene::load(file)?;
            let cad = CadPath::load(&scene.job.path_file)?;
            (scene, cad)
        }
        None => (
            Scene::parse_with_job(
                DEFAULT_SCENE,
                Path::new(DEFAULT_SCENE_FILE),
                Job::parse(DEFAULT_JOB, Path::new(DEFAULT_JOB_FILE))?,
            )?,
            CadPath::from_toml_str(DEFAULT_PATH, "scenes/paths/square30.toml (built in)")?,
        ),
    };
    effects.restrict(&mut scene);
    let perturbation = Perturbation::draw(
        args.seed.unwrap_or(0),
        &vary,
        scene.cameras.len(),
        &PerturbationRanges::default(),
    );
    let twin_scene = perturbation.apply(&scene)?;
    if let Some(folder) = &args.images {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot create the image folder {}", folder.display()))?;
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(Duration::from_millis(120));
    let mut progress = Progress {
        bar,
        images: args.images.clone(),
        error: None,
    };
    let result = run_trial_ideal(
        &twin_scene,
        cad,
        strategy,
        TrialSetup {
            config: SimCellConfig::default(),
            ideal,
            force: args.force,
        },
        &mut progress,
        recorder.as_ref(),
    );
    progress.bar.finish_and_clear();
    if let Some(error) = progress.error {
        anyhow::bail!("writing frames: {error}");
    }
    let trial = result?;
    if let Some(recorder) = recorder {
        recorder.finish()?;
    }
    let report = &trial.report;
    let evaluation = &trial.evaluation;
    if args.json {
        let mut object = json!({
            "scene": scene.file.display().to_string(),
            "strategy": strategy.name(),
            "seed": args.seed,
            "vary": vary.names(),
            "perturbation": perturbation.values(),
            "effects": effects_name,
            "ideal": ideal.names(),
            "adapter": trial.adapter,
        });
        if let (Some(map), Ok(serde_json::Value::Object(metrics))) = (
            object.as_object_mut(),
            serde_json::to_value(trial.metrics()),
        ) {
            map.extend(metrics);
            map.insert("cycle_s".into(), cycle_json(report));
            if args.timings {
                map.insert("timings_ms".into(), timings_json(report));
            }
        }
        println!("{object}");
    } else {
        println!("geoloop run: {} ({strategy})", scene.file.display());
        if !vary.is_empty() {
            println!(
                "perturbed:   {} (seed {})",
                vary.names().join(","),
                args.seed.unwrap_or(0)
            );
        }
        println!("render:      {}", trial.adapter);
        if !ideal.is_empty() {
            println!("ideal:       {ideal} (the twin's truth replaced these stages)");
        }
        println!();
        println!("step        time_ms   robot_s");
        for ((step, elapsed), (_, robot_s)) in report.timings.iter().zip(&report.cycle_s) {
            println!(
                "{:<11} {:>8.1} {:>8.2}",
                format!("{step:?}"),
                elapsed.as_secs_f64() * 1e3,
                robot_s
            );
        }
        println!("cycle time:            {:.2} s", report.cycle_total_s());
        println!();
        println!(
            "view rms:              {} px",
            list(&report.view_rms_px(), 3)
        );
        println!("spots used:            {}", report.spots_used());
        if report.exposure_scales.iter().any(|s| *s != 1.0) {
            println!(
                "laser exposure:        {:?} of each camera's own (shortened: its laser-off frame saturated)",
                report.exposure_scales
            );
        }
        println!(
            "fit:                   {} (rms {:.4} mm)",
            report.fit.surface.kind(),
            report.fit.rms_mm
        );
        println!(
            "calibration poses:     {} ({} replacing poses a camera did not see)",
            report.calibration.poses, report.calibration.replacement_poses
        );
        if let Some(correction) = &report.correction {
            println!(
                "correction visits:     {} ({} dropped: fewer than two markers located), marker exposure {:?}",
                correction.visits, correction.visits_dropped, correction.marker_exposure_scales
            );
        }
        if report
            .calibration
            .marker_exposure_scales
            .iter()
            .any(|s| *s != 1.0)
        {
            println!(
                "marker exposure:       {:?} of each camera's own (shortened: the part shone as bright as the markers)",
                report.calibration.marker_exposure_scales
            );
        }
        println!(
            "predicted:             {}{}",
            report.prediction.summary(&report.tolerance),
            if report.forced {
                " (traced with --force)"
            } else {
                ""
            }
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

/// The robot time of each step and in total, s (deterministic: the twin's simulated clock).
fn cycle_json(report: &ManeuverReport) -> serde_json::Value {
    let mut steps: serde_json::Map<String, serde_json::Value> = report
        .cycle_s
        .iter()
        .map(|(step, s)| (step.name().to_string(), json!(s)))
        .collect();
    steps.insert("total".into(), json!(report.cycle_total_s()));
    serde_json::Value::Object(steps)
}

/// The wall time of each step, ms (varies from run to run).
fn timings_json(report: &ManeuverReport) -> serde_json::Value {
    serde_json::Value::Object(
        report
            .timings
            .iter()
            .map(|(step, d)| (step.name().to_string(), json!(d.as_secs_f64() * 1e3)))
            .collect(),
    )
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
