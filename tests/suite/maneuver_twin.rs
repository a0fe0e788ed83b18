//! The whole maneuver on the twin (SimCell through its RMI server), evaluated against ground
//! truth. Prints every figure it measures.

use geoloop::cell::CellSession;
use geoloop::maneuver::{
    Calibration, LocatedSpot, ManeuverObserver, ManeuverSettings, run_maneuver,
};
use geoloop::sim::{SimCell, SimCellConfig};

/// Prints what each step found (diagnosis when a step fails).
struct Print;
impl ManeuverObserver for Print {
    fn spot_frame(
        &mut self,
        camera: usize,
        _frame: &geoloop::cell::Frame,
        detection: &geoloop::vision::Detection,
        in_region: &[geoloop::vision::Blob],
    ) {
        eprintln!(
            "camera {camera}: {} spots detected, {} in region",
            detection.blobs.len(),
            in_region.len()
        );
    }
    fn views(&mut self, calibration: &Calibration) {
        for (camera, view) in calibration.views.iter().enumerate() {
            eprintln!(
                "camera {camera}: view rms {:.3} px max {:.3} px from {} samples",
                view.estimate().rms_residual_px,
                view.estimate().max_residual_px,
                calibration.samples[camera].len()
            );
        }
    }
    fn located_spots(&mut self, spots: &[LocatedSpot]) {
        eprintln!("{} spots located", spots.len());
    }
}
use geoloop::plan::Strategy;
use geoloop::robot::ArmGeometry;
use geoloop::scene::Scene;
use geoloop::sim::truth::evaluate::evaluate_on_twin;

fn run(scene_file: &str, strategy: Strategy) -> geoloop::sim::truth::evaluate::Evaluation {
    run_scene(Scene::load(scene_file).unwrap(), strategy)
}

fn run_scene(scene: Scene, strategy: Strategy) -> geoloop::sim::truth::evaluate::Evaluation {
    let scene_file = scene.file.display().to_string();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, strategy).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut Print).unwrap();
    let truth = session.backend().truth();
    let executed = truth.executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "{scene_file} {strategy}: views rms {:?} px, spots {}, fit {} rms {:.4} mm, gap {:.4} mm, trace {:?} mm, placement {:?} mm (rms {:?}), heading {:?} deg, start {:?} mm, orientation {:.3} deg, height {:.4} mm, sides {:?} mm, turns {:?} deg, timings {:?}",
        report.view_rms_px(),
        report.spots_used(),
        report.fit.surface.kind(),
        report.fit.rms_mm,
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.placement_error_mm,
        evaluation.placement_rms_mm,
        evaluation.heading_error_deg,
        evaluation.start_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
        evaluation.side_errors_mm,
        evaluation.turn_errors_deg,
        report.timings,
    );
    evaluation
}

/// The closed strategies' acceptance on the twin: gap < 0.1 mm, trace error < 0.5 mm,
/// placement error < 0.5 mm, heading error < 0.5 degree, orientation < 1 degree, height
/// < 0.5 mm.
fn assert_closes_and_traces(evaluation: &geoloop::sim::truth::evaluate::Evaluation) {
    assert!(
        evaluation.closure_gap_mm < 0.1,
        "gap {} mm",
        evaluation.closure_gap_mm
    );
    let trace_mm = evaluation.trace_error_mm.unwrap();
    assert!(trace_mm < 0.5, "trace error {trace_mm} mm");
    // Issue 34's targets for what a user measures on the part.
    let placement_mm = evaluation.placement_error_mm.unwrap();
    assert!(placement_mm < 0.5, "placement error {placement_mm} mm");
    let heading_deg = evaluation.heading_error_deg.unwrap();
    assert!(heading_deg.abs() < 0.5, "heading error {heading_deg} deg");
    assert!(evaluation.max_orientation_error_deg < 1.0);
    assert!(evaluation.max_height_error_mm < 0.5);
}

#[test]
fn sphere_square30_naive_gap_is_the_spheres() {
    // Exact spherical geometry gives 1.305 mm (DESIGN section 5); within 15 %.
    let evaluation = run("scenes/sphere_square30.toml", Strategy::Naive);
    let gap_mm = evaluation.closure_gap_mm;
    assert!(
        (gap_mm - 1.305).abs() < 0.15 * 1.305,
        "naive gap {gap_mm} mm"
    );
}

#[test]
fn sphere_square30_balanced_closes_on_the_twin() {
    assert_closes_and_traces(&run("scenes/sphere_square30.toml", Strategy::Balanced));
}

#[test]
fn sphere_square60_naive_gap_is_the_spheres() {
    // Exact spherical geometry gives 9.960 mm (DESIGN section 5); within 10 %.
    let evaluation = run("scenes/sphere_square60.toml", Strategy::Naive);
    let gap_mm = evaluation.closure_gap_mm;
    assert!(
        (gap_mm - 9.960).abs() < 0.10 * 9.960,
        "naive gap {gap_mm} mm"
    );
}

#[test]
fn sphere_square60_paper_closes_on_the_twin() {
    // Without the local correction of the path (maneuver::refine): trace 0.69 mm, height
    // 0.58 mm, from the arm's geometric errors the views do not absorb along the path.
    assert_closes_and_traces(&run("scenes/sphere_square60.toml", Strategy::Paper));
}

#[test]
fn sphere_square60_balanced_closes_on_the_twin() {
    assert_closes_and_traces(&run("scenes/sphere_square60.toml", Strategy::Balanced));
}

#[test]
fn plate_cylinder_naive_closes_on_a_developable_surface() {
    let evaluation = run("scenes/plate_cylinder.toml", Strategy::Naive);
    let gap_mm = evaluation.closure_gap_mm;
    assert!(gap_mm < 0.3, "naive gap {gap_mm} mm");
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

#[test]
fn plate_dome_paper_closes_on_the_twin() {
    assert_closes_and_traces(&run("scenes/plate_dome.toml", Strategy::Paper));
}

#[test]
fn plate_saddle_balanced_closes_on_the_twin() {
    assert_closes_and_traces(&run("scenes/plate_saddle.toml", Strategy::Balanced));
}

/// Largest deviation of any joint origin component from the nominal arm, mm, and of any joint
/// zero, degrees.
fn arm_errors(geometry: &ArmGeometry) -> (f64, f64) {
    let nominal = ArmGeometry::arcmate_100ib();
    geometry.joints.iter().zip(&nominal.joints).fold(
        (0.0_f64, 0.0_f64),
        |(link, zero), (true_joint, nominal_joint)| {
            let origin = (0..3)
                .map(|k| (true_joint.origin_mm[k] - nominal_joint.origin_mm[k]).abs())
                .fold(0.0_f64, f64::max);
            let offset = (true_joint.zero_offset_rad - nominal_joint.zero_offset_rad).abs();
            (link.max(origin), zero.max(offset.to_degrees()))
        },
    )
}

#[test]
fn sphere_square30_paper_traces_with_the_arm_errors_doubled() {
    // Camera-space manipulation absorbs the arm's geometric errors: with every link and zero
    // error of the seeded true arm twice as large, the traced shape still holds.
    // Without the local correction of the path (maneuver::refine) the trace error is 0.69 mm:
    // the tool point's error changes with the wrist's configuration along the path by 0.35 mm,
    // which one set of views cannot absorb.
    let mut scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let default_errors = arm_errors(&geoloop::sim::cell::true_geometry(&scene));
    scene.robot.link_error_mm *= 2.0;
    scene.robot.zero_offset_rad *= 2.0;
    let doubled_errors = arm_errors(&geoloop::sim::cell::true_geometry(&scene));
    eprintln!(
        "largest link / zero error: default {:.3} mm / {:.4} deg, doubled {:.3} mm / {:.4} deg",
        default_errors.0, default_errors.1, doubled_errors.0, doubled_errors.1
    );
    assert!((doubled_errors.0 - 2.0 * default_errors.0).abs() < 1e-9);
    assert!((doubled_errors.1 - 2.0 * default_errors.1).abs() < 1e-9);
    let evaluation = run_scene(scene, Strategy::Paper);
    let trace_mm = evaluation.trace_error_mm.unwrap();
    assert!(trace_mm < 0.5, "trace error {trace_mm} mm");
}
