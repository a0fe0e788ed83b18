//! A camera whose laser-off frame saturates over the laser's region cannot see the spots
//! there (a spot adds nothing to a pixel at 255). The maneuver shortens that camera's exposure
//! through the cell for the laser capture and restores it after; a cell that takes no exposure
//! setting gets a refusal that names the camera and what is accepted, before the arm moves.
//!
//! The part: sphere_square30, its cameras' exposure 1.6 times the scene's. The sphere, of
//! albedo 0.7, images at about 170 gray at the nominal exposure, so at 1.6 it reads 255 over
//! the whole laser region (a sweep draws exposures of 0.6 to 1.6: before this, 45 of 100
//! draws of `geoloop sweep scenes/sphere_square30.toml --runs 100` failed on it).

use geoloop::cell::{
    Cell, CellDescription, CellError, CellSession, ExecutionReport, Frame, JointTrajectory,
    JointsRad,
};
use geoloop::maneuver::characterize::{
    SATURATED_SHARE_SHORTENED, saturated_share, share_at_or_above,
};
use geoloop::maneuver::exposure::MARKER_BRIGHT_SHARE;
use geoloop::maneuver::settings::MARKER_LEVEL_GRAY;
use geoloop::maneuver::{ManeuverError, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::SimCell;
use geoloop::sim::truth::evaluate::evaluate_on_twin;

/// sphere_square30 with every camera's exposure `factor` times the scene's.
fn exposed_scene(factor: f64) -> Scene {
    exposed("scenes/sphere_square30.toml", factor)
}

/// A shipped scene with every camera's exposure `factor` times the scene's.
fn exposed(file: &str, factor: f64) -> Scene {
    let mut scene = Scene::load(file).unwrap();
    for camera in &mut scene.cameras {
        camera.sensor.exposure *= factor;
    }
    scene
}

/// The marker frames too: at 1.6 of its exposure, one camera of `ridged_panel` reads 255 over
/// 11 % of its calibration frames (the part around the markers) and `sphere_square30`'s both
/// (and above the markers' level, 235, over more);
/// their views lost a third of their accuracy (trace 0.35 and 0.23 mm, against the shipped
/// scenes' target of 0.2). Calibration and the correction visits now shorten the marker frames
/// of a camera that finds too few markers in a frame that bright (the LED markers stay), restore it after, and trace within the
/// targets again.
#[test]
fn over_exposed_marker_frames_are_shortened_and_the_runs_trace_within_the_targets() {
    for file in ["scenes/ridged_panel.toml", "scenes/sphere_square30.toml"] {
        let scene = exposed(file, 1.6);
        let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
        let mut session = active(SimCell::new(scene.clone(), Default::default()).unwrap());
        let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
        let executed = session.backend().truth().executed_path(&report.motion);
        let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
        let trace_mm = evaluation.trace_error_mm.unwrap();
        let scales = &report.calibration.marker_exposure_scales;
        eprintln!(
            "{file} at 1.6: marker exposure scales {scales:?}, view rms {:?} px, trace {trace_mm:.3} mm, height {:.3} mm",
            report.view_rms_px(),
            evaluation.max_height_error_mm
        );
        assert!(scales.iter().any(|s| *s < 1.0), "{file}: {scales:?}");
        assert!(trace_mm < 0.2, "{file}: {evaluation:?}");
        assert!(
            evaluation.max_height_error_mm < 0.3,
            "{file}: {evaluation:?}"
        );
        // Restored after the correction visits: the shortened camera is bright again.
        let shortened = scales.iter().position(|s| *s < 1.0).unwrap();
        let after = session.capture(shortened).unwrap();
        let share = share_at_or_above(&after, None, MARKER_LEVEL_GRAY);
        assert!(share > MARKER_BRIGHT_SHARE, "{file}: {share}");
    }
    // At the scene's own exposure the marker frames are not shortened.
    let scene = Scene::load("scenes/ridged_panel.toml").unwrap();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = active(SimCell::new(scene, Default::default()).unwrap());
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    assert_eq!(report.calibration.marker_exposure_scales, [1.0, 1.0]);
}

fn active<B: Cell>(cell: B) -> CellSession<B, geoloop::cell::Active> {
    CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap()
}

#[test]
fn an_over_exposed_camera_is_shortened_for_the_laser_and_the_run_traces_within_the_paper() {
    let scene = exposed_scene(1.6);
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    // The precondition: at 1.6 the laser-off frame saturates over each camera's region.
    let mut probe = active(SimCell::new(scene.clone(), Default::default()).unwrap());
    for camera in 0..scene.cameras.len() {
        let dark = probe.capture(camera).unwrap();
        let region = settings.regions[camera].as_ref();
        let share = saturated_share(&dark, region);
        assert!(share > 0.2, "camera {camera}: {share}");
    }
    let mut session = active(SimCell::new(scene.clone(), Default::default()).unwrap());
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    eprintln!(
        "exposure scales {:?}, spots {}",
        report.exposure_scales,
        report.spots_used()
    );
    // Each camera was shortened, to where its region no longer saturates: 170 gray x 1.6 x
    // 0.6^k below 255 takes k >= 1.
    assert_eq!(report.exposure_scales.len(), 2);
    for scale in &report.exposure_scales {
        assert!((0.1..=0.6 + 1e-12).contains(scale), "{scale}");
    }
    assert!(report.spots_used() >= 40, "{}", report.spots_used());
    let executed = session.backend().truth().executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    let trace_mm = evaluation.trace_error_mm.unwrap();
    eprintln!(
        "trace {trace_mm:.3} mm, gap {:.4} mm",
        evaluation.closure_gap_mm
    );
    assert!(
        trace_mm < 0.5 && evaluation.closure_gap_mm < 0.1,
        "{evaluation:?}"
    );
    // Restored after the laser frames: a frame now is as bright as before the run.
    let after = session.capture(0).unwrap();
    let share = saturated_share(&after, settings.regions[0].as_ref());
    assert!(share > 0.2, "{share}");

    // At the scene's own exposure nothing is shortened.
    let scene = exposed_scene(1.0);
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = active(SimCell::new(scene.clone(), Default::default()).unwrap());
    let dark = session.capture(0).unwrap();
    assert!(saturated_share(&dark, settings.regions[0].as_ref()) <= SATURATED_SHARE_SHORTENED);
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    assert_eq!(report.exposure_scales, vec![1.0, 1.0]);
}

/// The twin, as a cell whose cameras take no exposure setting (the trait's default).
struct FixedExposure(SimCell);

impl Cell for FixedExposure {
    fn connect(&mut self) -> Result<(), CellError> {
        self.0.connect()
    }
    fn activate(&mut self) -> Result<(), CellError> {
        self.0.activate()
    }
    fn deactivate(&mut self) -> Result<(), CellError> {
        self.0.deactivate()
    }
    fn disconnect(&mut self) -> Result<(), CellError> {
        self.0.disconnect()
    }
    fn describe(&self) -> CellDescription {
        self.0.describe()
    }
    fn capture(&mut self, camera: usize) -> Result<Frame, CellError> {
        self.0.capture(camera)
    }
    fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        self.0.read_joints()
    }
    fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        self.0.write_output(dout, on)
    }
    fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        self.0.execute(trajectory)
    }
    fn stop(&mut self) -> Result<(), CellError> {
        self.0.stop()
    }
}

#[test]
fn a_cell_without_exposure_control_is_refused_with_the_camera_named_before_the_arm_moves() {
    let scene = exposed_scene(1.6);
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let cell = SimCell::new(scene, Default::default()).unwrap();
    let home = cell.true_joints();
    let mut session = active(FixedExposure(cell));
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    eprintln!("{text}");
    let ManeuverError::Saturated {
        camera,
        adjustable,
        exposure_scale,
        ..
    } = error
    else {
        panic!("{text}");
    };
    assert_eq!((camera, adjustable, exposure_scale), (0, false, 1.0));
    assert!(
        text.starts_with("characterization: camera 0: ")
            && text.contains(
                "% of its region reads 235 or more with the laser off (accepted: at most 25 %)"
            )
            && text.ends_with(
                "the cell takes no exposure setting: lower the camera's exposure or gain"
            ),
        "{text}"
    );
    let cell = &session.backend().0;
    assert!(cell.admitted_instructions().is_empty());
    let moved = cell
        .true_joints()
        .iter()
        .zip(&home)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-9, "the arm moved {moved} rad");
    assert!(!cell.laser_on());
}

#[test]
fn the_session_refuses_a_bad_exposure_scale_before_the_cell_sees_it() {
    let mut session = active(SimCell::new(exposed_scene(1.0), Default::default()).unwrap());
    for scale in [0.0, -1.0, f64::NAN, 5.0] {
        let error = session
            .set_exposure_scale(0, scale)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("accepted a finite scale in (0, 4]"),
            "{error}"
        );
    }
    let error = session.set_exposure_scale(2, 0.5).unwrap_err().to_string();
    assert!(error.contains("camera 2 does not exist"), "{error}");
    assert!(session.set_exposure_scale(1, 0.5).unwrap());
}
