//! The whole maneuver on the twin (SimCell through its RMI server), evaluated against ground
//! truth (issue 6 acceptance). Prints every figure it measures.

use geoloop::cell::{CellSession, SimCell};
use geoloop::maneuver::{ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::sim::truth::evaluate::{evaluate_on_twin, executed_path_from_waypoints};

fn run(scene_file: &str, strategy: Strategy) -> geoloop::sim::truth::evaluate::Evaluation {
    let cell = SimCell::load(scene_file).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, strategy).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let truth = session.backend().truth();
    let executed =
        executed_path_from_waypoints(truth.true_geometry, &settings.tool, &report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "{scene_file} {strategy}: views rms {:?} px, spots {}, fit {} rms {:.4} mm, gap {:.4} mm, trace {:?} mm, start {:?} mm, orientation {:.3} deg, height {:.4} mm, sides {:?} mm, turns {:?} deg, timings {:?}",
        report.view_rms_px(),
        report.spots_used(),
        report.fit.surface.kind(),
        report.fit.rms_mm,
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.start_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
        evaluation.side_errors_mm,
        evaluation.turn_errors_deg,
        report.timings,
    );
    evaluation
}

#[test]
fn sphere_square30_paper_closes_on_the_twin() {
    let evaluation = run("scenes/sphere_square30.toml", Strategy::Paper);
    assert!(
        evaluation.closure_gap_mm < 0.1,
        "{}",
        evaluation.closure_gap_mm
    );
    assert!(evaluation.trace_error_mm.unwrap() < 0.5);
    assert!(evaluation.max_orientation_error_deg < 1.0);
    assert!(evaluation.max_height_error_mm < 0.5);
}
