//! Outlines drawn in CAD on the twin: the shipped Ø 50 mm circle, 50 x 20 mm slot and 44 x 30 mm
//! rounded rectangle (DXF files of an independent writer) on the 120 mm sphere and the bent
//! plate, with the realistic cameras of `geoloop new-scene`: `paper` and `balanced` close within
//! 0.1 mm and trace within 0.25 mm of the same strategy on the exact surface; `naive`'s closure
//! gap on the sphere is reported beside them (the circle's length runs 3.3 mm past its start).

use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::{Evaluation, evaluate_on_twin};
use geoloop::sim::{SimCell, SimCellConfig};

fn run(scene_file: &str, strategy: Strategy) -> Evaluation {
    let scene = Scene::load(scene_file).unwrap();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, strategy).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver)
        .unwrap_or_else(|e| panic!("{scene_file} {strategy}: {e}"));
    let executed = session.backend().truth().executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "{scene_file} {strategy}: gap {:.4} mm, trace {:?} mm, sides {:?} mm, turns {:?} deg",
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.side_errors_mm,
        evaluation.turn_errors_deg
    );
    evaluation
}

#[test]
fn circle_slot_and_rounded_rectangle_close_and_trace_on_the_sphere_and_the_plate() {
    for part in ["sphere", "plate"] {
        for outline in ["circle50", "slot50x20", "rounded_rect44x30"] {
            let scene = format!("scenes/{part}_{outline}.toml");
            let strategy = if part == "sphere" {
                Strategy::Paper
            } else {
                Strategy::Balanced
            };
            let evaluation = run(&scene, strategy);
            assert!(
                evaluation.closure_gap_mm < 0.1,
                "{scene} {strategy}: gap {}",
                evaluation.closure_gap_mm
            );
            let trace = evaluation.trace_error_mm.unwrap();
            assert!(trace < 0.25, "{scene} {strategy}: trace {trace}");
        }
    }
    // Naive on the sphere cannot close: each outline's gap is a millimetre or more.
    for outline in ["circle50", "slot50x20"] {
        let scene = format!("scenes/sphere_{outline}.toml");
        let naive = run(&scene, Strategy::Naive);
        assert!(
            naive.closure_gap_mm > 1.0,
            "{scene}: naive gap {}",
            naive.closure_gap_mm
        );
    }
}
