//! Outlines larger than one laser patch: a fixed head refuses one before the arm moves along
//! it, naming how far it reaches beyond the characterized area; a head carried by the arm
//! takes patches along the outline (`geoloop::maneuver::scan`) and the outline closes and
//! traces on the blend of their fits.

use geoloop::cad::CadPath;
use geoloop::cell::CellSession;
use geoloop::maneuver::{ManeuverError, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::evaluate_on_twin;
use geoloop::sim::{SimCell, SimCellConfig};
use geoloop::sweep::{Perturbation, PerturbationRanges, RunMetrics, VarySet, run_trial};

#[test]
fn a_fixed_head_refuses_an_outline_beyond_its_patch_before_the_arm_moves_along_it() {
    // The paper's sphere and its fixed 7x7 head (a patch about 70 mm across), with the
    // 120 mm circle of the pipe flange instead of the 30 mm square.
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let mut settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    settings.cad = CadPath::load(std::path::Path::new("scenes/paths/circle120.toml")).unwrap();
    let process_dout = cell.process_dout();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let ManeuverError::BeyondPatch {
        outline_mm,
        beyond_mm,
        uncovered_mm,
        ..
    } = &error
    else {
        panic!("expected the refusal beyond the patch, got: {error}");
    };
    // The circle's length, 2 pi 60 mm, and how far it leaves the grid: the circle starts at
    // the square's corner, 21 mm from the sphere's top, and runs 120 mm across, so it
    // reaches some 100 mm from the top while the grid's spots end about 35 mm from it
    // (along the surface; a little less across the base plane).
    assert!((outline_mm - 2.0 * std::f64::consts::PI * 60.0).abs() < 1e-6);
    assert!(
        (40.0..80.0).contains(beyond_mm),
        "beyond {beyond_mm} mm: {error}"
    );
    assert!(*uncovered_mm > 100.0, "{error}");
    let message = error.to_string();
    for words in [
        "mm beyond",
        "mount = \"tool\"",
        "nothing moved along the path",
    ] {
        assert!(message.contains(words), "{message}");
    }
    // The torch never switched on, and the arm is back home after the calibration.
    let twin = session.backend();
    assert!(
        twin.output_writes()
            .iter()
            .all(|w| w.port != process_dout || !w.on),
        "the process output was switched on"
    );
}

/// The pipe flange: a Ø 120 mm hole across the crown of a pipe of radius 160 mm, four 1280 x
/// 1024 cameras around it, the laser head beside the torch (`scenes/pipe_flange.toml`).
#[test]
fn a_carried_head_scans_the_pipe_flange_and_the_hole_closes_and_traces_within_half_the_paper_figures()
 {
    let scene = Scene::load("scenes/pipe_flange.toml").unwrap();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let laser_dout = scene.laser.dout;
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let twin = session.backend();
    let executed = twin.truth().executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    let scan = report.scan.as_ref().expect("a tool-carried head's scan");
    eprintln!(
        "pipe_flange: {} patches, gap {:.4} mm, trace {:?} mm, orientation {:.3} deg, height {:.4} mm, overlaps apart by {:.3} mm",
        scan.patches.len(),
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
        scan.overlap_max_mm()
    );
    // The 377 mm outline needs several patches of about 90 mm, each seen whole.
    assert!(scan.patches.len() >= 4, "{} patches", scan.patches.len());
    assert!(scan.patches.iter().all(|p| p.spots >= 40));
    assert!(!scan.overlaps.is_empty());
    assert!(scan.overlap_max_mm() < 0.1, "{}", scan.overlap_max_mm());
    // The laser on and off once per patch: no frame holds two patches' spots.
    let laser: Vec<bool> = twin
        .output_writes()
        .iter()
        .filter(|w| w.port == laser_dout)
        .map(|w| w.on)
        .collect();
    assert_eq!(
        laser.iter().filter(|on| **on).count(),
        scan.patches.len(),
        "{laser:?}"
    );
    assert!(laser.windows(2).all(|w| w[0] != w[1]), "{laser:?}");
    // Half the paper's cutting figures (1 mm, 1 degree), and closed.
    assert!(evaluation.closure_gap_mm < 0.1);
    let trace = evaluation.trace_error_mm.unwrap();
    assert!(trace < 0.5, "trace {trace}");
    assert!(evaluation.max_orientation_error_deg < 1.0);
    assert!(evaluation.max_height_error_mm < 0.5);
    // The scan costs robot time: a move per patch.
    let scan_s = report
        .cycle_s
        .iter()
        .find(|(step, _)| *step == geoloop::maneuver::Step::Scan)
        .map(|(_, s)| *s)
        .unwrap();
    assert!(scan_s > 0.0);
}

/// One run of a shipped scene with `strategy`, as shipped or perturbed by the draws of
/// `seed` (the arm's errors and the cameras' noise).
fn perturbed_run(scene: &str, strategy: Strategy, seed: Option<u64>) -> RunMetrics {
    let scene = Scene::load(format!("scenes/{scene}.toml")).unwrap();
    let cad = CadPath::load(&scene.job.path_file).unwrap();
    let twin = match seed {
        Some(seed) => Perturbation::draw(
            seed,
            &VarySet::parse("arm,noise").unwrap(),
            scene.cameras.len(),
            &PerturbationRanges::default(),
        )
        .apply(&scene)
        .unwrap(),
        None => scene.clone(),
    };
    run_trial(&twin, cad, strategy, &mut NoObserver, None)
        .unwrap_or_else(|e| panic!("{} {strategy} {seed:?}: {e}", scene.file.display()))
        .metrics()
}

/// The 95th percentile of `values` (nearest rank).
fn p95(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let rank = (0.95 * values.len() as f64).ceil() as usize;
    values[rank.clamp(1, values.len()) - 1]
}

#[test]
fn the_man_hole_and_the_large_panel_close_and_trace_within_half_the_paper_figures() {
    // The 420 mm man-hole on a tank shell of radius 700 mm (1.32 m of outline), and a
    // 240 x 140 mm rounded rectangle (a DXF drawing) on a doubly curved 500 x 350 mm panel.
    for scene in ["vessel_manhole", "panel_large"] {
        let m = perturbed_run(scene, Strategy::Paper, None);
        eprintln!(
            "{scene}: gap {:.4} mm, trace {:?} mm, orientation {:.3} deg, height {:.4} mm",
            m.closure_gap_mm, m.trace_error_mm, m.max_orientation_error_deg, m.max_height_error_mm
        );
        assert!(m.closure_gap_mm < 0.1, "{scene}: gap {}", m.closure_gap_mm);
        let trace = m.trace_error_mm.unwrap();
        assert!(trace < 0.5, "{scene}: trace {trace}");
        assert!(m.max_orientation_error_deg < 1.0, "{scene}");
        assert!(m.max_height_error_mm < 0.5, "{scene}");
    }
}

/// The statistical check: 12 draws of the arm's errors and the cameras' noise on each large
/// scene; the 95th percentile of the trace and height errors below 1 mm and of the orientation
/// error below 1 degree (the paper's cutting figures), every run closed within 0.1 mm. `paper`
/// on all three; `balanced` on the pipe flange (on a lone circle it is `paper`'s closure by
/// length, so the man-hole's runs would be the same runs again; on the panel the twin's ideal
/// `balanced` path on its mesh, the truth it is measured against, does not converge for every
/// draw). 48 runs, about 20 minutes on 2 cores: `-- --ignored`.
#[test]
#[ignore]
fn over_twelve_seeds_the_large_parts_hold_the_paper_figures_at_the_95th_percentile() {
    let runs = [
        ("pipe_flange", Strategy::Paper),
        ("pipe_flange", Strategy::Balanced),
        ("vessel_manhole", Strategy::Paper),
        ("panel_large", Strategy::Paper),
    ];
    for (scene, strategy) in runs {
        let runs: Vec<RunMetrics> = (1..=12)
            .map(|seed| perturbed_run(scene, strategy, Some(seed)))
            .collect();
        let trace = p95(runs.iter().map(|m| m.trace_error_mm.unwrap()).collect());
        let height = p95(runs.iter().map(|m| m.max_height_error_mm).collect());
        let tilt = p95(runs.iter().map(|m| m.max_orientation_error_deg).collect());
        let gap = runs.iter().map(|m| m.closure_gap_mm).fold(0.0, f64::max);
        eprintln!(
            "{scene} {strategy}: p95 trace {trace:.3} mm, height {height:.3} mm, orientation {tilt:.3} deg, largest gap {gap:.4} mm"
        );
        assert!(trace < 1.0 && height < 1.0 && tilt < 1.0 && gap < 0.1);
    }
}
