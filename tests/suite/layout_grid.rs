//! Any sensible camera layout. The R120 sphere with the 30 mm square seen by camera
//! pairs all around it (`geoloop::sweep::layout`), no camera-space regions (the planner finds
//! the laser grid in laser on minus laser off), the operator's clicks redone by the twin for
//! each layout. A pair either runs with closure gap < 0.1 mm and trace error < 0.5 mm for
//! `paper` and `balanced`, or fails before any trace with an error that names the camera.
//!
//! In CI: four pairs of the grid that once failed, one per defect found:
//! - 40 degrees up, azimuths 0 and 90: the torch hides one marker of four from the camera at 90
//!   in most calibration poses (identification from three markers, the torch turned all
//!   around), two markers nearly behind one another shrank every marker's tolerance, and whole
//!   rows of spots were matched with their neighbours' blobs (consensus and crowding checks);
//! - 40 degrees up, azimuths -30 and 30: the grid's far rows lie on the sphere's silhouette,
//!   where a background estimated over tiles hid them (the laser-off difference);
//! - 40 degrees up, azimuths -90 and 0: six spots of a row located 25 to 75 mm under the part;
//! - 70 degrees up, azimuths -150 and -90: the local correction's two visits of the closed
//!   path's start and end disagreed by 0.75 mm (one offset at the closing point).
//!
//! The whole grid (72 pairs, 144 runs) is `the_whole_layout_grid`, ignored here (about 2
//! minutes on 2 cores); `cargo run --release --example layout_grid` prints it as a table.

use geoloop::cad::CadPath;
use geoloop::maneuver::NoObserver;
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sweep::layout::{LayoutPair, layout_grid, scene_with_cameras};
use geoloop::sweep::{TrialError, run_trial};
use nalgebra::Point3;

const SCENE: &str = "scenes/sphere_square30.toml";

/// The sphere's top, world frame (its centre at z 520, radius 120).
fn work_point() -> Point3<f64> {
    Point3::new(850.0, 0.0, 640.0)
}

/// One run's closure gap and trace error, mm, or its error's message.
type Outcome = Result<(f64, f64), String>;

/// What one pair gave per strategy.
fn run_pair(pair: &LayoutPair) -> Vec<(Strategy, Outcome)> {
    let mut scene = Scene::load(SCENE).unwrap();
    scene.job.regions.clear();
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let moved = scene_with_cameras(&scene, &work_point(), &pair.placements(1000.0)).unwrap();
    [Strategy::Paper, Strategy::Balanced]
        .into_iter()
        .map(|strategy| {
            let outcome = run_trial(&moved, cad.clone(), strategy, &mut NoObserver, None)
                .map(|trial| {
                    (
                        trial.evaluation.closure_gap_mm,
                        trial.evaluation.trace_error_mm.unwrap_or(f64::INFINITY),
                    )
                })
                .map_err(|error: TrialError| error.to_string());
            (strategy, outcome)
        })
        .collect()
}

fn passes(outcome: &Outcome) -> bool {
    matches!(outcome, Ok((gap, trace)) if *gap < 0.1 && *trace < 0.5)
}

#[test]
fn four_layouts_that_failed_before_close_and_trace_within_the_paper() {
    let pairs = [
        (40.0, 0.0, 90.0),
        (40.0, -30.0, 30.0),
        (40.0, -90.0, 0.0),
        (70.0, -150.0, -90.0),
    ];
    let mut report = Vec::new();
    for (elevation_deg, first, second) in pairs {
        let pair = LayoutPair {
            first_azimuth_deg: first,
            second_azimuth_deg: second,
            elevation_deg,
        };
        for (strategy, outcome) in run_pair(&pair) {
            report.push(format!(
                "{elevation_deg} deg up, azimuths {first} / {second}, {strategy:?}: {outcome:?}"
            ));
            assert!(passes(&outcome), "{}", report.join("\n"));
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn a_camera_turned_away_from_the_work_is_named_before_any_motion() {
    // Camera 1 turned away from the work region, towards +y.
    let text = std::fs::read_to_string(SCENE).unwrap().replacen(
        "position_mm = [1100.0, 650.0, 1350.0]\nlook_at_mm = [850.0, 0.0, 640.0]",
        "position_mm = [1100.0, 650.0, 1350.0]\nlook_at_mm = [1100.0, 2000.0, 1350.0]",
        1,
    );
    assert!(text.contains("look_at_mm = [1100.0, 2000.0, 1350.0]"));
    let mut scene = Scene::parse(&text, std::path::Path::new(SCENE)).unwrap();
    scene.job.regions.retain(|r| r.camera == 0);
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let error = run_trial(&scene, cad, Strategy::Paper, &mut NoObserver, None)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    // Checked on the laser frames, before the calibration moves the arm.
    assert!(
        error.starts_with("capture_spots: characterization")
            && error.contains("camera 1: 0 in its region of 0 detected"),
        "{error}"
    );
}

#[test]
#[ignore = "the whole grid: 144 runs, about 2 minutes on 2 cores"]
fn the_whole_layout_grid() {
    let grid = layout_grid();
    let mut passed = 0;
    let mut lines = Vec::new();
    for pair in &grid {
        let outcomes = run_pair(pair);
        let ok = outcomes.iter().all(|(_, o)| passes(o));
        // A failure must come before the trace and name a camera or what hid what.
        for (_, outcome) in &outcomes {
            if let Err(message) = outcome {
                assert!(
                    message.contains("camera") && !message.starts_with("execute"),
                    "{message}"
                );
            }
        }
        passed += usize::from(ok);
        lines.push(format!(
            "{} deg, azimuths {} / {}: {}",
            pair.elevation_deg,
            pair.first_azimuth_deg,
            pair.second_azimuth_deg,
            if ok { "pass" } else { "FAIL" }
        ));
    }
    println!(
        "{}\n{passed} of {} pairs pass",
        lines.join("\n"),
        grid.len()
    );
    assert!(
        passed as f64 >= 0.9 * grid.len() as f64,
        "{passed} of {} pairs",
        grid.len()
    );
}
