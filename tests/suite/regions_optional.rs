//! Camera-space regions are optional. Every shipped scene with a fixed laser head (fifteen, with
//! lrmate_dome and the six CAD outlines) with its regions removed still runs, and its figures stay within 0.05 mm of the run with regions: the planner finds
//! the laser grid in laser on minus laser off, and the cameras agree on which blobs are spots
//! (eq 3 and the grid's lattice), so a region only saves work.

use geoloop::maneuver::NoObserver;
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sweep::run_trial;

#[test]
fn every_shipped_scene_runs_without_its_regions_and_gives_the_same_figures() {
    let mut scenes: Vec<_> = std::fs::read_dir("scenes")
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .collect();
    scenes.sort();
    assert_eq!(scenes.len(), 19, "{scenes:?}");
    let mut report = Vec::new();
    for file in &scenes {
        let with = Scene::load(file).unwrap();
        // A carried or pan-tilt head's patches are each their own laser on and off: the scan reads no
        // region (tests/suite/scan_patches.rs runs those scenes).
        if with.job.scan != geoloop::maneuver::scan::ScanSpec::Fixed {
            continue;
        }
        assert!(
            !with.job.regions.is_empty(),
            "{} has no regions",
            file.display()
        );
        let mut without = with.clone();
        without.job.regions.clear();
        let cad = geoloop::cad::CadPath::load(&with.job.path_file).unwrap();
        let run = |scene: &Scene| {
            run_trial(scene, cad.clone(), Strategy::Paper, &mut NoObserver, None)
                .unwrap_or_else(|e| panic!("{}: {e}", file.display()))
                .evaluation
        };
        let (a, b) = (run(&with), run(&without));
        let figures = |e: &geoloop::sim::truth::evaluate::Evaluation| {
            [
                e.closure_gap_mm,
                e.trace_error_mm.unwrap_or(f64::NAN),
                e.max_height_error_mm,
            ]
        };
        let (fa, fb) = (figures(&a), figures(&b));
        report.push(format!(
            "{}: with regions (gap, trace, height) {fa:.4?} mm, without {fb:.4?} mm",
            file.display()
        ));
        for (x, y) in fa.iter().zip(&fb) {
            assert!((x - y).abs() <= 0.05, "{}", report.join("\n"));
        }
    }
    println!("{}", report.join("\n"));
}
