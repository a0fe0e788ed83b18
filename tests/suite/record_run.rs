//! `geoloop run --record FILE.rrd` (a recording opens):
//! the whole maneuver on `sphere_square30` recorded, the `.rrd` read back with rerun's own
//! decoder, and every entity of the documented layout found with its archetype, timelines and
//! the number of rows the scene implies (12 calibration poses + 1 laser frame per camera, one
//! row per camera pose, six joints over the simulated time).
//!
//! Without the `record` feature, `--record` is refused before anything runs.

use std::path::PathBuf;

use geoloop::cli::run::run;
use geoloop::cli::run_args::RunArgs;

#[cfg(not(feature = "record"))]
#[test]
fn without_the_feature_record_is_refused_before_the_maneuver_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    let args = RunArgs {
        // A scene that does not exist: the refusal must come before the scene is read.
        scene: Some(PathBuf::from("no/such/scene.toml")),
        record: Some(file.clone()),
        json: true,
        ..RunArgs::default()
    };
    let error = run(&args).unwrap_err();
    assert_eq!(
        format!("{error:#}"),
        format!(
            "--record {}: geoloop was built without the `record` feature: rebuild with default features (or `--features record`) to write or read .rrd recordings",
            file.display()
        )
    );
    assert!(!file.exists());
}

#[cfg(feature = "record")]
#[test]
fn a_recorded_run_of_sphere_square30_holds_every_entity() {
    use geoloop::record::*;
    use geoloop::scene::Scene;

    let scene_file = "scenes/sphere_square30.toml";
    let scene = Scene::load(scene_file).unwrap();
    let poses = scene.job.calibration.as_ref().unwrap().poses;
    let cameras = scene.cameras.len();
    assert_eq!((poses, cameras), (12, 2), "the scene this test counts on");

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sphere_square30.rrd");
    let args = RunArgs {
        scene: Some(PathBuf::from(scene_file)),
        strategy: Some(geoloop::plan::Strategy::Paper),
        record: Some(file.clone()),
        json: true,
        ..RunArgs::default()
    };
    run(&args).unwrap();

    let summary = read_recording(&file).unwrap();
    eprintln!(
        "{}: {} bytes",
        file.display(),
        std::fs::metadata(&file).unwrap().len()
    );
    for (path, found) in &summary.entities {
        eprintln!(
            "  /{path}: {:?} on {:?}, {} rows",
            found.archetypes, found.timelines, found.rows
        );
    }
    assert_eq!(summary.application_id.as_deref(), Some("geoloop"));
    let entity = |path: &str| {
        summary.entities.get(path).unwrap_or_else(|| {
            panic!(
                "no entity `{path}` in the recording; it has {:?}",
                summary.entities.keys().collect::<Vec<_>>()
            )
        })
    };
    let has = |path: &str, archetype: &str, timelines: &[&str]| {
        let found = entity(path);
        assert!(
            found.archetypes.contains(archetype),
            "`{path}` holds {:?}, not {archetype}",
            found.archetypes
        );
        let expected: std::collections::BTreeSet<String> =
            timelines.iter().map(|t| t.to_string()).collect();
        assert_eq!(found.timelines, expected, "timelines of `{path}`");
        found.rows
    };
    let step = &[TIMELINE_STEP][..];
    let step_time = &[TIMELINE_STEP, TIMELINE_TIME][..];

    // The cell and the ground truth, from the twin.
    assert_eq!(has(WORLD_WORKPIECE, "Mesh3D", step), 1);
    assert_eq!(has(WORLD_TABLE, "Mesh3D", step), 1);
    assert_eq!(has(BASE, "Transform3D", step), 1);
    for camera in 0..cameras {
        let truth = truth_camera_entity(&camera_name(camera));
        // One row for the pose, one for the lens.
        assert_eq!(has(&truth, "Pinhole", step), 2);
        assert_eq!(has(&truth, "Transform3D", step), 2);
    }

    // Every frame with its blobs: 12 calibration frames and 1 laser frame per camera.
    for camera in 0..cameras {
        let name = camera_name(camera);
        assert_eq!(has(&frame_entity(&name), "Image", step), poses + 1);
        assert_eq!(has(&blobs_entity(&name), "Points2D", step), poses + 1);
        assert_eq!(has(&in_region_entity(&name), "Points2D", step), 1);
    }

    // The planner's results.
    assert_eq!(has(BASE_SPOTS, "Points3D", step), 1);
    assert_eq!(has(BASE_SURFACE, "Mesh3D", step), 1);
    assert_eq!(has(BASE_START, "Points3D", step), 1);
    for path in [
        PATH_FORWARD,
        PATH_REVERSE,
        PATH_INTERPOLATED,
        PATH_FINAL,
        BASE_PLANNED,
    ] {
        assert_eq!(has(path, "LineStrips3D", step), 1, "{path}");
    }

    // The execution over simulated time, from the twin, and the executed path.
    assert_eq!(has(BASE_EXECUTED, "LineStrips3D", step), 1);
    // Each sample: one row for the pose, one for its axes.
    let tool_rows = has(BASE_TOOL, "Transform3D", step_time);
    assert_eq!(has(BASE_TOOL, "TransformAxes3D", step_time), tool_rows);
    assert_eq!(tool_rows % 2, 0);
    let samples = tool_rows / 2;
    assert!(
        samples > 10,
        "{samples} tool poses over the path's execution"
    );
    for joint in 0..6 {
        assert_eq!(
            has(&joint_entity(joint), "Scalars", step_time),
            samples,
            "one joint reading per tool pose"
        );
    }

    // The metrics.
    assert_eq!(has(METRICS, "TextDocument", step), 1);
    for metric in [
        "closure_gap_mm",
        "trace_error_mm",
        "start_error_mm",
        "max_orientation_error_deg",
        "max_height_error_mm",
        "spots_used",
        "fit_rms_mm",
        "side_errors_mm/1",
        "turn_errors_deg/4",
        "view_rms_px/cam1",
    ] {
        assert_eq!(has(&metric_entity(metric), "Scalars", step), 1, "{metric}");
    }
}
