//! `geoloop run [SCENE] [--strategy naive|paper|balanced] [--record FILE.rrd] [--json]
//! [--images DIR] [--seed S [--vary KEYS]] [--effects E] [--ideal STAGES] [--timings]`: the whole maneuver on the twin of a
//! scene; with `--job JOB --robot HOST[:PORT] --camera URI ...` on a real cell instead
//! (`super::cell_run`, which `super` picks for them). On the twin: the whole maneuver, evaluated against its ground truth; `--record` writes a rerun
//! recording of it (item 5, `src/record/`); `--seed` perturbs the twin as a sweep's run of that
//! seed does (`src/sweep/`). The same scene and seed give the same JSON, byte for byte
//! (wall timings only with `--timings`).
//! Without SCENE the built-in `scenes/sphere_square30.toml` (and its CAD path) runs, so
//! `geoloop` alone works from any folder. Progress goes to stderr; with `--json` stdout holds
//! one JSON object.

use std::path::Path;
use std::time::Duration;

use anyhow::Context;
use serde_json::json;

use crate::cad::CadPath;
use crate::maneuver::IdealStages;
use crate::maneuver::ManeuverReport;
use crate::maneuver::scan::ScanFigures;
use crate::plan::Strategy;
use crate::record::Recorder;
use crate::scene::realism::Effects;
use crate::scene::{Job, Scene};
use crate::sim::SimCellConfig;
use crate::sweep::{Perturbation, PerturbationRanges, Trial, TrialSetup, VarySet, run_trial_ideal};

use super::run_args::{Progress, RunArgs};

/// The built-in default scene and its CAD path.
const DEFAULT_SCENE_FILE: &str = "scenes/sphere_square30.toml";
const DEFAULT_SCENE: &str = include_str!("../../scenes/sphere_square30.toml");
const DEFAULT_JOB_FILE: &str = "scenes/jobs/sphere_square30.toml";
const DEFAULT_JOB: &str = include_str!("../../scenes/jobs/sphere_square30.toml");
const DEFAULT_PATH: &str = include_str!("../../scenes/paths/square30.toml");

/// Run `geoloop run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    if args.execute || args.speed_override.is_some() || args.report.is_some() {
        anyhow::bail!(
            "--execute, --speed-override and --report are for a real cell (--job, --robot, --camera); the twin always executes"
        );
    }
    let chosen = Chosen::of(args)?;
    // Opened first, so that a build without the `record` feature or a bad path is refused
    // before anything runs.
    let recorder = match &args.record {
        Some(file) => Some(
            Recorder::create(file, "geoloop")
                .with_context(|| format!("--record {}", file.display()))?,
        ),
        None => None,
    };
    let (mut scene, cad) = load_scene(args)?;
    chosen.effects.restrict(&mut scene);
    let perturbation = Perturbation::draw(
        args.seed.unwrap_or(0),
        &chosen.vary,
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
        chosen.strategy,
        TrialSetup {
            config: SimCellConfig::default(),
            ideal: chosen.ideal,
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
    if args.json {
        print_json(args, &scene, &chosen, &perturbation, &trial);
    } else {
        print_text(args, &scene, &chosen, &trial);
    }
    Ok(())
}

/// What the options chose: the strategy, the ideal stages, the perturbations, the effects.
struct Chosen<'a> {
    strategy: Strategy,
    ideal: IdealStages,
    vary: VarySet,
    effects_name: &'a str,
    effects: Effects,
}

impl<'a> Chosen<'a> {
    /// The options parsed, or an error naming the option and what it accepts.
    fn of(args: &'a RunArgs) -> anyhow::Result<Self> {
        let ideal = match &args.ideal {
            Some(list) => IdealStages::parse(list).context("--ideal")?,
            None => IdealStages::NONE,
        };
        let vary = match &args.vary {
            Some(keys) => VarySet::parse(keys)?,
            None if args.seed.is_some() => VarySet::all(),
            None => VarySet::none(),
        };
        let effects_name = args.effects.as_deref().unwrap_or("all");
        let effects = Effects::parse(effects_name).ok_or_else(|| {
            anyhow::anyhow!(
                "--effects {effects_name:?}: unknown; accepted: {}",
                Effects::NAMES
            )
        })?;
        Ok(Self {
            strategy: args.strategy.unwrap_or(Strategy::Paper),
            ideal,
            vary,
            effects_name,
            effects,
        })
    }
}

/// The scene named, or the built-in default, and its CAD path.
fn load_scene(args: &RunArgs) -> anyhow::Result<(Scene, CadPath)> {
    let mut scene = match &args.scene {
        Some(file) => Scene::load(file)?,
        None => Scene::parse_with_job(
            DEFAULT_SCENE,
            Path::new(DEFAULT_SCENE_FILE),
            Job::parse(DEFAULT_JOB, Path::new(DEFAULT_JOB_FILE))?,
        )?,
    };
    if let Some(path) = &args.path {
        scene.job.path_file = path.clone();
    }
    let cad = if args.scene.is_none() && args.path.is_none() {
        CadPath::from_toml_str(DEFAULT_PATH, "scenes/paths/square30.toml (built in)")?
    } else {
        scene.job.load_path()?
    };
    Ok((scene, cad))
}

/// The run as one JSON object on stdout.
fn print_json(
    args: &RunArgs,
    scene: &Scene,
    chosen: &Chosen<'_>,
    perturbation: &Perturbation,
    trial: &Trial,
) {
    let (strategy, vary, ideal, effects_name) = (
        chosen.strategy,
        &chosen.vary,
        chosen.ideal,
        chosen.effects_name,
    );
    let report = &trial.report;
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
        if let Some(scan) = &report.scan {
            map.insert("scan".into(), scan_json(scan));
        }
        if args.timings {
            map.insert("timings_ms".into(), timings_json(report));
        }
    }
    println!("{object}");
}

/// The run as readable text on stdout.
fn print_text(args: &RunArgs, scene: &Scene, chosen: &Chosen<'_>, trial: &Trial) {
    let (strategy, vary, ideal) = (chosen.strategy, &chosen.vary, chosen.ideal);
    let (report, evaluation) = (&trial.report, &trial.evaluation);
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
    match &report.calibration.flange_correction {
        Some(correction) => println!(
            "arm strain:            {:.0} ppm (the nominal kinematics' millimetre against the markers'; corrected)",
            correction.largest_strain_ppm()
        ),
        None => println!(
            "arm strain:            not determined (the arm's nominal kinematics used as they are)"
        ),
    }
    println!("spots used:            {}", report.spots_used());
    if report.exposure_scales.iter().any(|s| *s != 1.0) {
        println!(
            "laser exposure:        {:?} of each camera's own (shortened: its laser-off frame saturated)",
            report.exposure_scales
        );
    }
    if let Some(scan) = &report.scan {
        print_scan(scan);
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
        let sight: Vec<String> = correction
            .camera_sight
            .iter()
            .map(|s| format!("{}: {:.2}", s.camera, s.median_px))
            .collect();
        println!(
            "camera sight:          [{}] px from where the other cameras put the markers (moved beyond {:.1})",
            sight.join(", "),
            crate::maneuver::refine::CAMERA_MOVED_PX
        );
        let revisit: Vec<String> = correction
            .camera_revisit
            .iter()
            .map(|s| format!("{}: {:.2}", s.camera, s.median_px))
            .collect();
        println!(
            "camera revisit:        [{}] px from where each camera saw the markers at a calibration pose (moved beyond {:.1})",
            revisit.join(", "),
            crate::maneuver::refine::CAMERA_REVISIT_MOVED_PX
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
        "placement error:       {} (rms {})",
        optional_mm(evaluation.placement_error_mm),
        optional_mm(evaluation.placement_rms_mm)
    );
    println!(
        "heading error:         {}",
        evaluation
            .heading_error_deg
            .map_or("n/a".to_string(), |deg| format!("{deg:.3} deg"))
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

/// A tool-carried laser's scan: its patches, their spots and fits, their overlaps.
fn print_scan(scan: &ScanFigures) {
    let spots: Vec<f64> = scan.patches.iter().map(|p| p.spots as f64).collect();
    let rms: Vec<f64> = scan.patches.iter().map(|p| p.rms_mm).collect();
    println!(
        "scan patches:          {} (grid spacing {:.1} mm)",
        scan.patches.len(),
        scan.spacing_mm
    );
    println!("spots per patch:       {}", list(&spots, 0));
    println!("patch rms:             {} mm", list(&rms, 3));
    println!(
        "overlaps:              {} (their two fits apart by at most {:.3} mm)",
        scan.overlaps.len(),
        scan.overlap_max_mm()
    );
}

/// The scan's figures as JSON.
fn scan_json(scan: &ScanFigures) -> serde_json::Value {
    json!({
        "patches": scan.patches.len(),
        "spacing_mm": scan.spacing_mm,
        "spots": scan.patches.iter().map(|p| p.spots).collect::<Vec<_>>(),
        "rms_mm": scan.patches.iter().map(|p| p.rms_mm).collect::<Vec<_>>(),
        "targets_in_base_mm": scan
            .patches
            .iter()
            .map(|p| [p.target_in_base.x, p.target_in_base.y, p.target_in_base.z])
            .collect::<Vec<_>>(),
        "overlaps": scan
            .overlaps
            .iter()
            .map(|o| json!({
                "patches": [o.patches.0, o.patches.1],
                "points": o.points,
                "rms_mm": o.rms_mm,
                "max_mm": o.max_mm,
            }))
            .collect::<Vec<_>>(),
        "overlap_max_mm": scan.overlap_max_mm(),
    })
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
