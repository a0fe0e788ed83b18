//! The shipped what-if scene on another arm: `scenes/lrmate_dome.toml`, whose
//! job names the LR Mate 200iD/7L, a 100 x 120 mm plate bent to a dome of radius 200 mm within
//! its reach, the 30 mm square. The twin simulates the arm the job names:
//!
//! - the whole maneuver on the twin closes and traces within the paper's tolerance with the
//!   paper and balanced strategies (gap < 0.1 mm, trace < 0.5 mm, orientation < 1 degree,
//!   height < 0.5 mm), as the ArcMate's scenes must;
//! - the true arm is the LR Mate's URDF table with the scene's seeded errors (not the
//!   ArcMate's), the home pose is solved with it, and the twin refuses what the LR Mate's
//!   joint limits refuse (J5 at 130 degrees: the LR Mate stops at 125, the ArcMate at 140).

use geoloop::cell::{Cell, CellError, CellSession, JointTrajectory, JointWaypoint};
use geoloop::maneuver::{ManeuverSettings, NoObserver, run_maneuver};
use geoloop::plan::Strategy;
use geoloop::robot::{ArmGeometry, RobotModel};
use geoloop::scene::Scene;
use geoloop::sim::cell::{
    HOME_HEIGHT_ABOVE_PART_MM, HOME_SETBACK_MM, default_home_joints, tool_from_scene, true_geometry,
};
use geoloop::sim::truth::evaluate::{Evaluation, evaluate_on_twin};
use geoloop::sim::world::{BodyKind, World};
use geoloop::sim::{SimCell, SimCellConfig};
use nalgebra::{Point3, Vector3};

const SCENE: &str = "scenes/lrmate_dome.toml";

fn run(strategy: Strategy) -> Evaluation {
    let cell = SimCell::new(Scene::load(SCENE).unwrap(), SimCellConfig::default()).unwrap();
    let scene = cell.scene().clone();
    let settings = ManeuverSettings::from_scene(&scene, strategy).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let executed = session.backend().truth().executed_path(&report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "{SCENE} {strategy}: views rms {:?} px, spots {}, fit rms {:.4} mm, gap {:.4} mm, trace {:?} mm, orientation {:.3} deg, height {:.4} mm",
        report.view_rms_px(),
        report.spots_used(),
        report.fit.rms_mm,
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
    );
    evaluation
}

/// The closed strategies' targets: gap < 0.1 mm, trace error < 0.5 mm, orientation < 1 degree, height
/// < 0.5 mm.
fn assert_closes_and_traces(evaluation: &Evaluation) {
    assert!(
        evaluation.closure_gap_mm < 0.1,
        "gap {} mm",
        evaluation.closure_gap_mm
    );
    let trace_mm = evaluation.trace_error_mm.unwrap();
    assert!(trace_mm < 0.5, "trace error {trace_mm} mm");
    assert!(
        evaluation.max_orientation_error_deg < 1.0,
        "orientation {} deg",
        evaluation.max_orientation_error_deg
    );
    assert!(
        evaluation.max_height_error_mm < 0.5,
        "height {} mm",
        evaluation.max_height_error_mm
    );
}

#[test]
fn lrmate_dome_paper_closes_on_the_twin() {
    assert_closes_and_traces(&run(Strategy::Paper));
}

#[test]
fn lrmate_dome_balanced_closes_on_the_twin() {
    assert_closes_and_traces(&run(Strategy::Balanced));
}

#[test]
fn the_twin_simulates_the_lr_mate_the_job_names() {
    let scene = Scene::load(SCENE).unwrap();
    let lr_mate = RobotModel::builtin("lrmate200id7l").unwrap();
    assert_eq!(scene.job.arm, lr_mate);
    // The true arm: the LR Mate's table moved by the seeded errors (0.5 mm links, 0.05 degree
    // zeros: about a millimetre at the faceplate), nowhere near the ArcMate's (its faceplate
    // at zero joints lies 865 mm out, the LR Mate's 550 mm).
    let truth = true_geometry(&scene);
    let zero = [0.0; 6];
    let faceplate = |g: &ArmGeometry| Point3::from(g.base_from_flange(&zero).translation.vector);
    let off_nominal_mm = (faceplate(&truth) - faceplate(&lr_mate.geometry)).norm();
    assert!(
        off_nominal_mm > 0.05 && off_nominal_mm < 3.0,
        "{off_nominal_mm}"
    );
    assert!((faceplate(&lr_mate.geometry) - Point3::new(550.0, 0.0, 475.0)).norm() < 1e-6);
    assert!((faceplate(&truth) - faceplate(&ArmGeometry::arcmate_100ib())).norm() > 300.0);

    // The home pose, solved with the LR Mate: the torch tip HOME_HEIGHT_ABOVE_PART_MM above
    // the dome's top, HOME_SETBACK_MM back towards the robot, the torch straight down.
    let world = World::from_scene(&scene).unwrap();
    let home = default_home_joints(&scene, &world);
    let base_from_tcp = truth.base_from_tcp(&home, &tool_from_scene(&scene));
    let tip_in_world = scene.robot.world_from_base * Point3::from(base_from_tcp.translation.vector);
    let axis_in_world = scene.robot.world_from_base * (base_from_tcp * Vector3::z());
    // The dome's top centre lies above the table's centre (564, 0), the table's top at z 297.
    let top_z_mm = world
        .bodies
        .iter()
        .filter(|b| b.kind == BodyKind::Workpiece)
        .filter_map(|b| b.mesh_in_world.bounding_box())
        .map(|(_, max)| max.z)
        .fold(f64::MIN, f64::max);
    assert!(
        top_z_mm > 297.0 + 3.0 && top_z_mm < 297.0 + 30.0,
        "{top_z_mm}"
    );
    let expected = Point3::new(
        564.0 - HOME_SETBACK_MM,
        0.0,
        top_z_mm + HOME_HEIGHT_ABOVE_PART_MM,
    );
    println!(
        "home {:?} deg, tip {tip_in_world}",
        home.map(f64::to_degrees)
    );
    assert!((tip_in_world - expected).norm() < 3.0, "{tip_in_world}");
    assert!(
        (axis_in_world + Vector3::z()).norm() < 0.005,
        "{axis_in_world}"
    );
    assert!(lr_mate.limits.contains(&home));
}

#[test]
fn the_lr_mate_twin_refuses_a_j5_its_limits_refuse() {
    // J5 at -130 degrees: inside the ArcMate's +-140, outside the LR Mate's +-125.
    let lr_mate = RobotModel::builtin("lrmate200id7l").unwrap();
    let j5_rad = -130f64.to_radians();
    assert!(RobotModel::arcmate_100ib().limits.min_rad[4] < j5_rad);
    assert!(lr_mate.limits.min_rad[4] > j5_rad);
    let mut cell = SimCell::new(Scene::load(SCENE).unwrap(), SimCellConfig::default()).unwrap();
    let before = cell.true_joints();
    let trajectory = JointTrajectory {
        waypoints: vec![JointWaypoint {
            joints_rad: [0.0, 0.0, 0.0, 0.0, j5_rad, 0.0],
            duration_s: 1.0,
            process: false,
        }],
    };
    match cell.execute(&trajectory) {
        Err(CellError::InvalidRequest { detail, .. }) => {
            assert!(
                detail.contains("J5") && detail.contains("-125.0"),
                "{detail}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(cell.true_joints(), before, "nothing moved");
}
