//! The sweep's bookkeeping, with a stand-in for the twin's maneuver so
//! that many runs cost nothing: the perturbations, shards, resume, failed runs and refusals are
//! the real ones; only the measuring is replaced by a function of the perturbed scene.

use std::path::Path;

use geoloop::cad::CadPath;
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sweep::{
    Measure, PerturbationRanges, RunFailure, RunMetrics, RunStatus, Shard, SweepLine, SweepPlan,
    VarySet, read_results, run_sweep_measured,
};

/// Figures that follow from the perturbed scene alone (so a wrong seed, draw or perturbation
/// shows up), and a failure for one seeded case.
fn stand_in(
    scene: &Scene,
    cad: &CadPath,
    strategy: Strategy,
) -> Result<(RunMetrics, f64), RunFailure> {
    let camera = scene.cameras[0].world_from_camera.translation.vector;
    let part = scene.workpiece.world_from_workpiece.translation.vector;
    let gap = (camera.x - 1100.0).abs() + (part.y).abs() * 1e-3 + strategy.name().len() as f64;
    if scene.robot.error_seed.is_multiple_of(7) {
        return Err(RunFailure {
            step: Some("calibrate".into()),
            message: format!("stand-in failure for arm seed {}", scene.robot.error_seed),
        });
    }
    Ok((
        RunMetrics {
            closure_gap_mm: gap,
            trace_error_mm: Some(scene.job.start.pixel.x * 1e-3),
            trace_heading_fit_deg: None,
            side_errors_mm: vec![0.0; cad.segments.len()],
            turn_errors_deg: vec![0.0; cad.segments.len()],
            max_orientation_error_deg: scene.laser.world_from_head.translation.vector.z * 1e-3,
            max_height_error_mm: scene.cameras[1].noise_sigma,
            start_error_mm: None,
            placement_error_mm: None,
            placement_rms_mm: None,
            heading_error_deg: None,
            spots_used: 49,
            view_rms_px: vec![0.1, 0.2],
            lens_k1: Vec::new(),
            arm_strain_ppm: None,
            fit: "stand-in".into(),
            fit_rms_mm: 0.0,
            fit_bandwidth_mm: None,
            predicted: None,
            forced: false,
            exposure_scales: Vec::new(),
            marker_exposure_scales: Vec::new(),
            correction_visits: None,
            correction_visits_dropped: None,
            correction_exposure_scales: None,
            calibration_poses: 12,
            calibration_replacement_poses: 0,
        },
        12.5,
    ))
}

fn plan(runs: usize, shard: Shard) -> SweepPlan {
    SweepPlan {
        scene_files: vec!["scenes/sphere_square30.toml".into()],
        runs,
        seed: 9,
        vary: VarySet::all(),
        strategies: vec![Strategy::Paper, Strategy::Balanced],
        ranges: PerturbationRanges::default(),
        shard,
        force: false,
    }
}

fn sweep(plan: &SweepPlan, out: &Path, jobs: usize, measure: &Measure) -> Vec<SweepLine> {
    run_sweep_measured(plan, out, jobs, measure, &|_, _| {}, &|_| {}).unwrap();
    read_results(out).unwrap().0
}

fn sorted_text(mut lines: Vec<SweepLine>) -> Vec<String> {
    lines.sort_by_key(|l| l.index);
    lines
        .iter()
        .map(|l| serde_json::to_string(l).unwrap())
        .collect()
}

#[test]
fn four_shards_of_a_16_run_sweep_equal_the_unsharded_sweep_line_for_line() {
    let dir = tempfile::tempdir().unwrap();
    let whole = sweep(
        &plan(8, Shard::whole()),
        &dir.path().join("whole.jsonl"),
        2,
        &stand_in,
    );
    assert_eq!(whole.len(), 16);
    let mut shards = Vec::new();
    for k in 0..4 {
        let out = dir.path().join(format!("shard{k}.jsonl"));
        let lines = sweep(&plan(8, Shard { index: k, count: 4 }), &out, 1, &stand_in);
        assert_eq!(lines.len(), 4);
        assert!(lines.iter().all(|l| l.index % 4 == k));
        shards.extend(lines);
    }
    assert_eq!(sorted_text(shards), sorted_text(whole.clone()));
    // One worker or three: the same lines.
    let three = sweep(
        &plan(8, Shard::whole()),
        &dir.path().join("three.jsonl"),
        3,
        &stand_in,
    );
    assert_eq!(sorted_text(three), sorted_text(whole.clone()));
    // Draws differ from one another, strategies of one draw share them.
    // (By index: the lines come in the order the workers finish them.)
    let by_index = |i: usize| whole.iter().find(|l| l.index == i).unwrap();
    assert_ne!(by_index(0).perturbation, by_index(2).perturbation);
    assert_eq!(by_index(0).perturbation, by_index(1).perturbation);
    assert_eq!(by_index(0).seed, by_index(1).seed);
}

#[test]
fn a_sweep_cut_halfway_resumes_with_every_run_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let reference = sweep(
        &plan(6, Shard::whole()),
        &dir.path().join("ref.jsonl"),
        1,
        &stand_in,
    );
    let out = dir.path().join("cut.jsonl");
    // What a kill leaves: the first lines whole, the next one cut in the middle of its write.
    let text = std::fs::read_to_string(dir.path().join("ref.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut cut = lines[..5].join("\n");
    cut.push('\n');
    cut.push_str(&lines[5][..lines[5].len() / 2]);
    std::fs::write(&out, cut).unwrap();
    let resumed = sweep(&plan(6, Shard::whole()), &out, 2, &stand_in);
    assert_eq!(resumed.len(), 12);
    let mut keys: Vec<_> = resumed.iter().map(|l| l.run_key()).collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), 12, "a run twice or missing");
    assert_eq!(sorted_text(resumed), sorted_text(reference));
    // Done already: nothing more runs, the file is unchanged.
    let before = std::fs::read_to_string(&out).unwrap();
    let again = sweep(&plan(6, Shard::whole()), &out, 2, &stand_in);
    assert_eq!(again.len(), 12);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), before);
}

#[test]
fn failed_and_panicking_runs_are_lines_never_lost_runs() {
    let dir = tempfile::tempdir().unwrap();
    let panicky = |scene: &Scene, cad: &CadPath, strategy: Strategy| {
        if strategy == Strategy::Balanced && scene.robot.error_seed.is_multiple_of(3) {
            panic!("stand-in panic");
        }
        stand_in(scene, cad, strategy)
    };
    let lines = sweep(
        &plan(30, Shard::whole()),
        &dir.path().join("f.jsonl"),
        2,
        &panicky,
    );
    assert_eq!(lines.len(), 60);
    let failed: Vec<&SweepLine> = lines
        .iter()
        .filter(|l| l.status == RunStatus::Failed)
        .collect();
    assert!(!failed.is_empty());
    for line in &failed {
        let error = line.error.as_ref().unwrap();
        assert!(line.metrics.is_none());
        assert!(
            error.message.contains("stand-in failure") || error.message.contains("stand-in panic"),
            "{error:?}"
        );
    }
    assert!(
        failed
            .iter()
            .any(|l| l.error.as_ref().unwrap().message.contains("panicked"))
    );
    assert!(
        lines
            .iter()
            .any(|l| l.status == RunStatus::Ok && l.cycle_s == Some(12.5))
    );
}

#[test]
fn resuming_into_another_sweeps_file_or_a_corrupt_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.jsonl");
    sweep(&plan(2, Shard::whole()), &out, 1, &stand_in);
    let mut other = plan(2, Shard::whole());
    other.seed = 10;
    let error = run_sweep_measured(&other, &out, 1, &stand_in, &|_, _| {}, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("belongs to another sweep (seed 9"),
        "{error}"
    );
    let mut more_scenes = plan(2, Shard::whole());
    more_scenes
        .scene_files
        .push("scenes/plate_saddle.toml".into());
    assert!(
        run_sweep_measured(&more_scenes, &out, 1, &stand_in, &|_, _| {}, &|_| {})
            .unwrap_err()
            .to_string()
            .contains("another sweep")
    );
    let mut text = std::fs::read_to_string(&out).unwrap();
    text.insert_str(0, "{\"not\": \"a sweep line\"}\n");
    std::fs::write(&out, text).unwrap();
    let error = run_sweep_measured(
        &plan(2, Shard::whole()),
        &out,
        1,
        &stand_in,
        &|_, _| {},
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("r.jsonl:1: not a sweep result line"),
        "{error}"
    );
}

#[test]
fn the_sweep_command_refuses_bad_keys_and_shards_before_running() {
    let exe = env!("CARGO_BIN_EXE_geoloop");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.jsonl");
    let run = |args: &[&str]| {
        let output = std::process::Command::new(exe)
            .arg("sweep")
            .arg("scenes/sphere_square30.toml")
            .args(["--runs", "2", "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        assert!(!output.status.success());
        String::from_utf8_lossy(&output.stderr).to_string()
    };
    let error = run(&["--vary", "arm,lenses"]);
    assert!(
        error.contains("--vary \"lenses\": unknown perturbation; accepted: arm, noise"),
        "{error}"
    );
    let error = run(&["--shard", "5/4"]);
    assert!(
        error.contains("--shard \"5/4\": K = 5 is not below N = 4"),
        "{error}"
    );
    let error = run(&["--strategies", "paper,zigzag"]);
    assert!(error.contains("zigzag"), "{error}");
    assert!(!out.exists(), "nothing may be written on bad input");
}
