//! Bad input end to end on the twin: a CAD path that does not close, a
//! region with fewer than 6 laser spots, an unreachable start, and a controller that refuses
//! (a non-zero ErrorID, a dropped connection). Each gives an error that names what was wrong
//! and what is accepted, and the arm does not move on it.
//!
//! "Does not move" is read from the twin's controller logs (every motion instruction it
//! admitted, with its completion time; every digital output written) and from the rapier
//! arm's true joints:
//! - failures before the view calibration: no motion instruction admitted at all, the arm's
//!   true joints unchanged;
//! - failures after it (unreachable start, a refused or dropped path): the calibration's moves
//!   (one per sample pose and the return home) are the only instructions ever admitted, all
//!   completed before the failure; the torch output is never written, and the arm rests at home.
//!
//! Scene variants are sphere_square30 with edits, written to a temporary folder.

use geoloop::cell::{CellError, CellSession, JointsRad};
use geoloop::maneuver::{ManeuverError, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::scene::Scene;
use geoloop::sim::SimCell;
use geoloop::sim::controller::{FaultAction, InjectedFault};

const SCENE: &str = "scenes/sphere_square30.toml";
const PATH: &str = "scenes/paths/square30.toml";
const JOB: &str = "scenes/jobs/sphere_square30.toml";

/// Calibration sample poses of sphere_square30.
const CALIBRATION_POSES: usize = 12;

/// sphere_square30 with `scene_edits` and `path_edits` (pairs of text to replace), written with
/// its CAD path to a temporary folder.
fn scene_variant(
    scene_edits: &[(&str, &str)],
    path_edits: &[(&str, &str)],
) -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().unwrap();
    let mut path = std::fs::read_to_string(PATH).unwrap();
    for (from, to) in path_edits {
        assert!(path.contains(from), "the path text has no {from:?}");
        path = path.replacen(from, to, 1);
    }
    // The scene names its job (scenes/jobs/sphere_square30.toml): an edit goes to whichever
    // of the two holds its text.
    let mut scene = std::fs::read_to_string(SCENE).unwrap();
    let mut job = std::fs::read_to_string(JOB).unwrap();
    for (from, to) in scene_edits {
        if scene.contains(from) {
            scene = scene.replacen(from, to, 1);
        } else {
            assert!(job.contains(from), "the scene text has no {from:?}");
            job = job.replacen(from, to, 1);
        }
    }
    for folder in ["paths", "jobs"] {
        std::fs::create_dir(dir.path().join(folder)).unwrap();
    }
    std::fs::write(dir.path().join("paths/square30.toml"), path).unwrap();
    std::fs::write(dir.path().join("jobs/sphere_square30.toml"), job).unwrap();
    let file = dir.path().join("scene.toml");
    std::fs::write(&file, scene).unwrap();
    let scene = Scene::load(&file).unwrap();
    (dir, scene)
}

fn max_joint_change_rad(a: &JointsRad, b: &JointsRad) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Asserts that the twin never admitted a motion instruction and the arm is where it was.
fn assert_never_moved(cell: &SimCell, home: &JointsRad) {
    let admitted = cell.admitted_instructions();
    assert!(admitted.is_empty(), "instructions admitted: {admitted:?}");
    let moved = max_joint_change_rad(&cell.true_joints(), home);
    assert!(moved < 1e-9, "the arm moved {moved} rad");
}

/// Asserts that only the calibration moved the arm (one move per pose and the return home, all
/// completed), the torch was never switched, and the arm rests at home.
fn assert_only_calibration_moved(cell: &SimCell, home: &JointsRad) {
    let admitted = cell.admitted_instructions();
    assert_eq!(
        admitted.len(),
        CALIBRATION_POSES + 1,
        "instructions admitted: {admitted:?}"
    );
    assert!(
        admitted
            .iter()
            .all(|i| i.name == "FRC_JointMotionJRep" && i.completed_s.is_some())
    );
    let torch = cell.process_dout();
    assert!(cell.output_writes().iter().all(|w| w.port != torch));
    // FINE settles every joint within 1e-5 rad.
    let moved = max_joint_change_rad(&cell.true_joints(), home);
    assert!(moved < 2e-5, "the arm is {moved} rad from home");
}

fn active(cell: SimCell) -> CellSession<SimCell, geoloop::cell::Active> {
    CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap()
}

#[test]
fn a_path_that_does_not_close_is_refused_before_the_cell_is_touched() {
    // The last side 25 mm instead of 30: the square's end lies 5 mm from its start.
    let (_dir, scene) = scene_variant(
        &[],
        &[(
            "[[segment]]\nlength_mm = 30.0\nturn_deg = 90.0\n\n[[segment]]\nlength_mm = 30.0\nturn_deg = 90.0\n\n[[segment]]\nlength_mm = 30.0\nturn_deg = 90.0",
            "[[segment]]\nlength_mm = 30.0\nturn_deg = 90.0\n\n[[segment]]\nlength_mm = 30.0\nturn_deg = 90.0\n\n[[segment]]\nlength_mm = 25.0\nturn_deg = 90.0",
        )],
    );
    let cell = SimCell::new(scene.clone(), Default::default()).unwrap();
    let home = cell.true_joints();
    for strategy in [Strategy::Paper, Strategy::Balanced] {
        let error = ManeuverSettings::from_scene(&scene, strategy).unwrap_err();
        assert!(matches!(error, ManeuverError::Cad(_)));
        assert_eq!(
            error.to_string(),
            "CAD path: the CAD path does not close in the plane: its end lies 5.000e0 mm from its start; accepted: at most 1e-6 mm"
        );
    }
    // The naive strategy traces it as it is (it does not promise to close).
    assert!(ManeuverSettings::from_scene(&scene, Strategy::Naive).is_ok());
    assert_never_moved(&cell, &home);
    assert!(cell.output_writes().is_empty());
}

#[test]
fn a_region_with_fewer_than_12_spots_is_refused_before_the_arm_moves() {
    // Camera 0's region shrunk to a 16 px square at the grid's centre (spots about 20 px apart).
    let (_dir, scene) = scene_variant(
        &[(
            "polygon_px = [[243.0, 191.0], [395.0, 191.0], [395.0, 311.0], [243.0, 311.0]]",
            "polygon_px = [[311.0, 243.0], [327.0, 243.0], [327.0, 259.0], [311.0, 259.0]]",
        )],
        &[],
    );
    let cell = SimCell::new(scene.clone(), Default::default()).unwrap();
    let home = cell.true_joints();
    let laser = scene.laser.dout;
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    println!("{text}");
    let ManeuverError::TooFewSpots { found, needed, .. } = error else {
        panic!("{text}");
    };
    assert!(found < 12 && needed == 12, "{text}");
    assert!(
        text.starts_with(&format!(
            "characterization (spots inside the camera-space regions): {found} spots, camera 0: {found} in its region of "
        )) && text.ends_with("at least 12 are needed"),
        "{text}"
    );
    let cell = session.backend();
    assert_never_moved(cell, &home);
    // The laser went on for the frames and off again; nothing else was switched.
    let writes: Vec<(u32, bool)> = cell
        .output_writes()
        .iter()
        .map(|w| (w.port, w.on))
        .collect();
    assert_eq!(writes, vec![(laser, true), (laser, false)]);
    assert!(!cell.laser_on());
}

#[test]
fn an_unreachable_start_is_refused_before_the_trace() {
    // The tool 1.5 m above the surface along the whole path: the start is out of reach.
    let (_dir, scene) = scene_variant(&[], &[("height_mm = 3.0", "height_mm = 1500.0")]);
    let cell = SimCell::new(scene.clone(), Default::default()).unwrap();
    let home = cell.true_joints();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    println!("{text}");
    assert!(matches!(error, ManeuverError::Unreachable { .. }), "{text}");
    assert!(
        text.starts_with("the path's start (path point 0, side 1) at ")
            && text.contains(" cannot be reached: pose ")
            && text.contains(" is out of reach: its wrist centre is ")
            && text.contains(" mm from the shoulder, the arm reaches "),
        "{text}"
    );
    assert_only_calibration_moved(session.backend(), &home);
}

#[test]
fn a_controller_that_refuses_to_activate_leaves_the_arm_alone() {
    let cell = SimCell::load(SCENE).unwrap();
    let home = cell.true_joints();
    cell.inject_fault(InjectedFault {
        packet: "FRC_Initialize".into(),
        skip: 0,
        action: FaultAction::Refuse {
            error_id: 7015,
            text: "SYST-011 Failed to run task: TP is enabled".into(),
        },
    });
    let (connected, error) = CellSession::connect(cell).unwrap().activate().unwrap_err();
    assert!(matches!(error, CellError::Stopped { .. }), "{error}");
    assert_eq!(
        error.to_string(),
        "activate refused, the arm is stopped: the controller refused FRC_Initialize with ErrorID 7015: SYST-011 Failed to run task: TP is enabled"
    );
    assert_never_moved(connected.backend(), &home);
}

#[test]
fn a_controller_that_refuses_the_laser_stops_the_maneuver_before_any_motion() {
    let cell = SimCell::load(SCENE).unwrap();
    let home = cell.true_joints();
    let settings = ManeuverSettings::from_scene(cell.scene(), Strategy::Paper).unwrap();
    let mut session = active(cell);
    session.backend().inject_fault(InjectedFault {
        packet: "FRC_WriteDOUT".into(),
        skip: 0,
        action: FaultAction::Refuse {
            error_id: 4021,
            text: "PRIO-021 DOUT[1] is simulated by the teach pendant".into(),
        },
    });
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    assert_eq!(
        error.to_string(),
        "characterization: laser on: write_output refused, the arm is stopped: the controller refused FRC_WriteDOUT with ErrorID 4021: PRIO-021 DOUT[1] is simulated by the teach pendant"
    );
    let cell = session.backend();
    assert_never_moved(cell, &home);
    assert!(!cell.laser_on());
}

/// Runs the maneuver with the path trajectory's first motion instruction (the one after the
/// calibration's) caught by `action`.
fn run_with_the_path_caught(
    action: FaultAction,
) -> (
    ManeuverError,
    CellSession<SimCell, geoloop::cell::Active>,
    JointsRad,
) {
    let cell = SimCell::load(SCENE).unwrap();
    let home = cell.true_joints();
    let mut settings = ManeuverSettings::from_scene(cell.scene(), Strategy::Paper).unwrap();
    // Without the local correction's visits, the path's first motion follows the calibration's
    // directly (with them, a refusal there is caught the same way, by the correction's move).
    settings.local_correction = None;
    cell.inject_fault(InjectedFault {
        packet: "FRC_JointMotionJRep".into(),
        skip: CALIBRATION_POSES + 1,
        action,
    });
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    (error, session, home)
}

#[test]
fn a_controller_that_refuses_the_path_stops_it_before_it_moves() {
    let (error, session, home) = run_with_the_path_caught(FaultAction::Refuse {
        error_id: 2556,
        text: "MOTN-017 Limit error (G:1^A:2 hex)".into(),
    });
    let text = error.to_string();
    println!("{text}");
    // SequenceIDs run on from the calibration's 13 moves; no waypoint of the path was reached.
    let expected = format!(
        "execute the path: execute refused, the arm is stopped: instruction FRC_JointMotionJRep (SequenceID {}) failed with ErrorID 2556: MOTN-017 Limit error (G:1^A:2 hex) (after 0 of ",
        CALIBRATION_POSES + 2
    );
    assert!(text.starts_with(&expected), "{text}");
    assert!(
        text.ends_with(" waypoints: waypoint 1 was not reached)"),
        "{text}"
    );
    // The instructions streamed behind the refused one were refused too (out of sequence),
    // none admitted.
    assert_only_calibration_moved(session.backend(), &home);
}

#[test]
fn a_connection_dropped_at_the_path_loses_the_cell_and_the_arm_stays_home() {
    let (error, session, home) = run_with_the_path_caught(FaultAction::DropConnection);
    let text = error.to_string();
    println!("{text}");
    let ManeuverError::Cell { source, .. } = &error else {
        panic!("{text}");
    };
    assert!(matches!(source, CellError::Lost { .. }), "{text}");
    // The client notices on its next read (closed) or write (broken pipe), whichever comes
    // first.
    assert!(
        text.starts_with("execute the path: execute failed, the cell is lost: ")
            && (text.contains("the controller closed the connection while ")
                || text.contains("socket error while sending FRC_JointMotionJRep")),
        "{text}"
    );
    assert_only_calibration_moved(session.backend(), &home);
}
