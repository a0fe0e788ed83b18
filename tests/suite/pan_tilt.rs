//! A laser head on a pan-tilt unit (`[laser] mount = "pan_tilt"`, the job's `[scan] mount =
//! "pan_tilt"`): the validation of its keys, the twin's head turned by the controller's group
//! outputs and read back on its group inputs, a whole scan of the large panel with the arm at
//! home, and a head whose drive does not answer on the job's ports.
//!
//! Figures come from outside the code under test: the beams' directions from the scene's
//! pivot to the analytic point aimed at, the paper's cutting figures halved for the run.

use std::path::Path;

use geoloop::cell::{Cell, CellSession};
use geoloop::maneuver::scan::ScanSpec;
use geoloop::maneuver::{ManeuverError, ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::robot::pan_tilt::{PanTiltDeg, PanTiltHead};
use geoloop::scene::{Job, LaserMount, Scene, SceneError};
use geoloop::sim::truth::evaluate::evaluate_on_twin;
use geoloop::sim::{SimCell, SimCellConfig};
use nalgebra::{Point3, Vector3};

const SCENE_FILE: &str = "scenes/panel_pan_tilt.toml";
const SCENE: &str = include_str!("../../scenes/panel_pan_tilt.toml");
const JOB: &str = include_str!("../../scenes/jobs/panel_pan_tilt.toml");

fn job(text: &str) -> Result<Job, SceneError> {
    Job::parse(text, Path::new("scenes/jobs/x.toml"))
}

fn scene(text: &str) -> Result<Scene, SceneError> {
    Scene::parse(text, Path::new(SCENE_FILE))
}

fn message<T: std::fmt::Debug>(result: Result<T, SceneError>) -> String {
    result.expect_err("accepted").to_string()
}

fn assert_names(message: &str, words: &[&str]) {
    for word in words {
        assert!(message.contains(word), "{word:?} not in: {message}");
    }
}

#[test]
fn the_pan_tilt_keys_are_validated_and_the_mounts_must_agree() {
    let shipped = scene(SCENE).unwrap();
    let LaserMount::PanTilt { head } = shipped.laser.mount else {
        panic!("the shipped scene's head: {:?}", shipped.laser.mount);
    };
    assert_eq!(head.pivot_mm, Point3::new(850.0, 0.0, 1148.0));
    assert_eq!((head.pan_port, head.tilt_port), (1, 2));
    let ScanSpec::PanTilt(scan) = shipped.job.scan else {
        panic!("the shipped job's scan: {:?}", shipped.job.scan);
    };
    // The job's pivot is in the base frame, 450 mm below the world's.
    assert_eq!(scan.head.pivot_mm, Point3::new(850.0, 0.0, 698.0));

    let e = message(job(&JOB.replace("tilt_port = 2", "tilt_port = 1")));
    assert_names(&e, &["scan.tilt_port", "must differ from pan_port"]);
    let e = message(job(&JOB.replace("pan_port = 1", "pan_port = 0")));
    assert_names(&e, &["scan.pan_port", "1 to 100"]);
    let e = message(job(&JOB.replace("zero_count = 32768", "zero_count = 70000")));
    assert_names(&e, &["scan.zero_count", "65535"]);
    let e = message(job(&JOB.replace(
        "pivot_in_base_mm = [850.0, 0.0, 698.0]",
        "standoff_mm = 300.0",
    )));
    assert_names(&e, &["scan.standoff_mm", "only mount = \"tool\""]);
    let e = message(job(&JOB.replace(
        "max_patches = 64",
        "max_patches = 64\ntilt_limits_deg = [10.0, -10.0]",
    )));
    assert_names(&e, &["scan.tilt_limits_deg", "lowest below highest"]);
    let no_pivot: String = JOB
        .lines()
        .filter(|l| !l.starts_with("pivot_in_base_mm"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_names(
        &message(job(&no_pivot)),
        &["scan.pivot_in_base_mm", "missing", "base frame"],
    );

    // A pan-tilt scene with a job that carries the head on the tool, and a fixed head's aim on
    // a pan-tilt head.
    let tool_job = job(&JOB
        .replace(
            "mount = \"pan_tilt\"\npivot_in_base_mm = [850.0, 0.0, 698.0]",
            "mount = \"tool\"\nlaser_in_flange_mm = [90.0, 0.0, 60.0]",
        )
        .replace("pan_port = 1", "")
        .replace("tilt_port = 2", "")
        .replace("counts_per_deg = 100.0", "")
        .replace("zero_count = 32768", ""))
    .unwrap();
    let e = message(Scene::parse_with_job(
        SCENE,
        Path::new(SCENE_FILE),
        tool_job,
    ));
    assert_names(&e, &["laser.mount", "pan_tilt", "says tool"]);
    let e = message(scene(&SCENE.replace(
        "mount = \"pan_tilt\"",
        "mount = \"pan_tilt\"\nlook_at_mm = [850.0, 0.0, 448.0]",
    )));
    assert_names(&e, &["laser.look_at_mm", "pivot"]);
    let e = message(scene(
        &SCENE.replace("mount = \"pan_tilt\"", "mount = \"fixed\""),
    ));
    assert_names(&e, &["laser.pan_port", "only a pan-tilt head"]);
}

#[test]
fn the_twin_turns_its_head_by_the_group_outputs_and_reports_it_on_the_group_inputs() {
    let scene = Scene::load(SCENE_FILE).unwrap();
    let LaserMount::PanTilt { head } = scene.laser.mount else {
        panic!("a pan-tilt head");
    };
    let mut cell = SimCell::new(scene.clone(), SimCellConfig::default()).unwrap();
    cell.connect().unwrap();
    cell.activate().unwrap();
    // Aim at points of the table top (z 400, 600 x 600 mm about (850, 0)) beside the part
    // (which spans y +-175 mm): the grid's central beam on the table.
    for target in [
        Point3::new(850.0, 236.0, 400.0),
        Point3::new(700.0, -236.0, 400.0),
    ] {
        let aim = head.aim_at(&target).unwrap();
        let (pan, tilt) = head.counts(aim).unwrap();
        cell.write_group_output(head.pan_port, pan).unwrap();
        cell.write_group_output(head.tilt_port, tilt).unwrap();
        assert_eq!(cell.read_group_input(head.pan_port).unwrap(), pan);
        assert_eq!(cell.read_group_input(head.tilt_port).unwrap(), tilt);
        cell.write_output(scene.laser.dout, true).unwrap();
        let spots = cell.laser_spots_now().unwrap();
        cell.write_output(scene.laser.dout, false).unwrap();
        assert!(spots.len() >= 40, "{} of 49 beams hit", spots.len());
        // The central beam's spot lies on the line from the pivot through the target: the
        // counts' hundredth of a degree over 800 mm is 0.14 mm.
        let centre = spots
            .iter()
            .map(|s| s.centre_in_world_mm)
            .min_by(|a, b| {
                distance_to_line(a, &head.pivot_mm, &target).total_cmp(&distance_to_line(
                    b,
                    &head.pivot_mm,
                    &target,
                ))
            })
            .unwrap();
        assert!(
            (centre - target).norm() < 0.3,
            "the central spot at {centre} for {target}"
        );
    }
    // The group output's range: a count beyond 16 bits is refused by the controller, named.
    let refused = cell.write_group_output(head.pan_port, 70_000).unwrap_err();
    assert!(refused.to_string().contains("0..65535"), "{refused}");
}

fn distance_to_line(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let d = (b - a).normalize();
    let v = p - a;
    (v - d * v.dot(&d)).norm()
}

#[test]
fn a_pan_tilt_head_scans_the_large_panel_with_the_arm_at_home_within_half_the_paper_figures() {
    let scene = Scene::load(SCENE_FILE).unwrap();
    assert!(
        scene.laser.spot_intensity_spread > 0.0 && scene.laser.spot_halo_fraction > 0.0,
        "the scene keeps the diffraction head's unequal, haloed spots"
    );
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let twin = session.backend();
    let executed = twin.truth().executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    let scan = report.scan.as_ref().expect("a pan-tilt head's scan");
    eprintln!(
        "panel_pan_tilt: {} patches, gap {:.4} mm, trace {:?} mm, placement {:?} mm, heading {:?} deg, orientation {:.3} deg, height {:.4} mm",
        scan.patches.len(),
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.placement_error_mm,
        evaluation.heading_error_deg,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
    );
    assert!(scan.patches.len() >= 4, "{} patches", scan.patches.len());
    assert!(scan.patches.iter().all(|p| p.spots >= 40));
    // The head moved, not the arm: the scan costs no robot time.
    let scan_s = report
        .cycle_s
        .iter()
        .find(|(step, _)| *step == geoloop::maneuver::Step::Scan)
        .map(|(_, s)| *s)
        .unwrap();
    assert!(
        scan_s < 1e-6,
        "the arm moved while the head scanned: {scan_s} s"
    );
    assert!(evaluation.closure_gap_mm < 0.1);
    let trace = evaluation.trace_error_mm.unwrap();
    assert!(trace < 0.5, "trace {trace}");
    assert!(evaluation.max_orientation_error_deg < 1.0);
    assert!(evaluation.max_height_error_mm < 0.5);
    // The figures a user measures on the part, with the diffraction head's unequal, haloed
    // spots (the scene keeps the defaults): the targets of every shipped scene.
    let placement = evaluation.placement_error_mm.unwrap();
    let heading = evaluation.heading_error_deg.unwrap();
    assert!(placement < 0.5, "placement {placement} mm");
    assert!(heading.abs() < 0.5, "heading {heading} deg");
}

/// A draw of the arm and the noise whose `paper` forward trace overshot the last corner by
/// its closure error: 3 mm past the patches the scan had taken (its coverage was checked on
/// its own level frame's blend and on the blended path only), so the map step, on the fit
/// step's blend, stopped outside the support. The scan now maps as the map step does.
#[test]
fn the_scan_covers_every_trace_the_map_step_runs_on_a_drawn_arm() {
    let scene = Scene::load(SCENE_FILE).unwrap();
    let cad = geoloop::cad::CadPath::load(&scene.job.path_file).unwrap();
    let drawn = geoloop::sweep::Perturbation::draw(
        12773366489153039575,
        &geoloop::sweep::VarySet::parse("arm,noise").unwrap(),
        scene.cameras.len(),
        &geoloop::sweep::PerturbationRanges::default(),
    )
    .apply(&scene)
    .unwrap();
    let trial = geoloop::sweep::run_trial(&drawn, cad, Strategy::Paper, &mut NoObserver, None)
        .unwrap_or_else(|e| panic!("the drawn run failed: {e}"));
    let m = trial.metrics();
    eprintln!(
        "panel_pan_tilt draw: trace {:?} mm, placement {:?} mm, heading {:?} deg",
        m.trace_error_mm, m.placement_error_mm, m.heading_error_deg
    );
    assert!(m.trace_error_mm.unwrap() < 0.3);
    assert!(m.placement_error_mm.unwrap() < 0.6);
}

#[test]
fn a_head_that_does_not_report_on_the_jobs_ports_stops_the_scan_with_the_ports_named() {
    let scene = Scene::load(SCENE_FILE).unwrap();
    let cell = SimCell::new(scene, SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let mut settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
    // The job names ports the head's drive is not wired to.
    let ScanSpec::PanTilt(scan) = &mut settings.scan else {
        panic!("a pan-tilt scan");
    };
    scan.head.pan_port = 3;
    scan.head.tilt_port = 4;
    let process_dout = cell.process_dout();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    assert!(
        matches!(&error, ManeuverError::ScanPatch { source, .. } if matches!(**source, ManeuverError::PanTiltSettle { .. })),
        "{text}"
    );
    assert_names(&text, &["GO[3]", "GI[4] = 0", "pan_port and tilt_port"]);
    assert!(
        session
            .backend()
            .output_writes()
            .iter()
            .all(|w| w.port != process_dout || !w.on),
        "the process output was switched on"
    );
}

#[test]
fn the_head_model_aims_any_point_below_it() {
    // Independent of the scene: a level unit 700 mm above a plane, aimed at a grid of points.
    let head = PanTiltHead::at(Point3::new(0.0, 0.0, 700.0));
    for x in [-300.0, -50.0, 0.0, 120.0, 300.0] {
        for y in [-300.0, 0.0, 80.0, 300.0] {
            let target = Point3::new(x, y, 0.0);
            let aim = head.aim_at(&target).unwrap();
            let beam = head.frame_from_head(aim).rotation * Vector3::z();
            let expected = (target - head.pivot_mm).normalize();
            assert!((beam - expected).norm() < 1e-12);
            // The tilt is the angle from the vertical, by the right triangle.
            let tilt = x.hypot(y).atan2(700.0).to_degrees();
            assert!((aim.tilt_deg.abs() - tilt).abs() < 1e-9);
        }
    }
    // Zero looks straight down.
    let zero = head.frame_from_head(PanTiltDeg {
        pan_deg: 0.0,
        tilt_deg: 0.0,
    });
    assert!((zero.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
}
