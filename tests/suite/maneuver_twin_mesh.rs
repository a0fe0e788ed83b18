//! The whole maneuver on the twin of the mesh scenes: the wavy plate, the
//! ridged panel and the pipe elbow, evaluated against their true meshes, the trace error
//! against the same strategy run on the true mesh (`sim::truth::mesh_walker`). Prints every
//! figure it measures.

use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::sim::SimCell;
use geoloop::sim::truth::evaluate::{Evaluation, evaluate_on_twin};

fn run(scene_file: &str, strategy: Strategy) -> Evaluation {
    let cell = SimCell::load(scene_file).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, strategy).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver)
        .unwrap_or_else(|e| panic!("{scene_file} {strategy}: {e}"));
    let truth = session.backend().truth();
    let executed = truth.executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "{scene_file} {strategy}: spots {}, fit rms {:.4} mm, gap {:.2e} mm, trace {:.4} mm, start {:?} mm, orientation {:.3} deg, height {:.4} mm, sides {:.4?} mm, turns {:.3?} deg",
        report.spots_used(),
        report.fit.rms_mm,
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm.unwrap_or(f64::NAN),
        evaluation.start_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
        evaluation.side_errors_mm,
        evaluation.turn_errors_deg,
    );
    evaluation
}

/// Closed within 0.1 mm, with a trace error against the ideal path on the true mesh. The
/// trace error bound is what these parts allow a quadratic moving fit of 49 spots (measured:
/// 0.12 mm on the wavy plate, 0.16 mm on the ridged panel, 0.56 mm on the pipe elbow).
fn assert_closes_and_traces(scene_file: &str, strategy: Strategy, trace_bound_mm: f64) {
    let evaluation = run(scene_file, strategy);
    assert!(
        evaluation.closure_gap_mm < 0.1,
        "{scene_file} {strategy}: gap {} mm",
        evaluation.closure_gap_mm
    );
    let trace_mm = evaluation
        .trace_error_mm
        .expect("a trace error on a mesh scene");
    assert!(
        trace_mm < trace_bound_mm,
        "{scene_file} {strategy}: trace error {trace_mm} mm"
    );
    let ideal = evaluation.ideal.expect("the ideal path on the true mesh");
    assert!(ideal.closure_gap_mm < 0.1, "{scene_file} {strategy}: ideal");
}

#[test]
fn wavy_plate_paper_and_balanced_close() {
    for strategy in [Strategy::Paper, Strategy::Balanced] {
        assert_closes_and_traces("scenes/wavy_plate.toml", strategy, 0.3);
    }
}

#[test]
fn ridged_panel_paper_and_balanced_close() {
    for strategy in [Strategy::Paper, Strategy::Balanced] {
        assert_closes_and_traces("scenes/ridged_panel.toml", strategy, 0.4);
    }
}

#[test]
fn pipe_elbow_paper_and_balanced_close() {
    for strategy in [Strategy::Paper, Strategy::Balanced] {
        assert_closes_and_traces("scenes/pipe_elbow.toml", strategy, 0.8);
    }
}
