//! The maneuver on a toy cell: the twin's world and cameras (ground truth from a scene), the
//! true arm with the scene's seeded errors, frames drawn directly (marker disks, Gaussian laser
//! spots, seeded noise), motion that reaches each waypoint at once. No renderer, no dynamics:
//! fast enough for unit tests, honest enough to test the whole pipe and the bad inputs.

use nalgebra::{Isometry3, Point3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::*;
use crate::cell::{CellDescription, JointTrajectory};
use crate::robot::ArmGeometry;
use crate::scene::Scene;
use crate::sim::truth::evaluate::{evaluate_on_twin, executed_path_from_waypoints};
use crate::sim::world::World;

struct ToyCell {
    scene: Scene,
    world: World,
    arm: ArmGeometry,
    joints_rad: JointsRad,
    laser_on: bool,
    refuse_execute: bool,
    executed: Vec<JointTrajectory>,
    rng: ChaCha8Rng,
}

impl ToyCell {
    fn new(scene_file: &str) -> ToyCell {
        let scene = Scene::load(scene_file).unwrap();
        let world = World::from_scene(&scene).unwrap();
        let arm = ArmGeometry::with_errors(
            scene.robot.error_seed,
            scene.robot.link_error_mm,
            scene.robot.zero_offset_rad.to_degrees(),
        );
        ToyCell {
            scene,
            world,
            arm,
            joints_rad: [std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, -1.2, 0.0],
            laser_on: false,
            refuse_execute: false,
            executed: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(5),
        }
    }

    fn world_from_flange(&self) -> Isometry3<f64> {
        self.scene.robot.world_from_base * self.arm.base_from_flange(&self.joints_rad)
    }
}

fn draw(frame: &mut Frame, u: f64, v: f64, radius_px: f64, sigma_px: f64, gray: f64) {
    let reach = (radius_px + 4.0 * sigma_px).ceil() as i64;
    for dv in -reach..=reach {
        for du in -reach..=reach {
            let (x, y) = (u.floor() as i64 + du, v.floor() as i64 + dv);
            if x < 0 || y < 0 || x >= frame.width() as i64 || y >= frame.height() as i64 {
                continue;
            }
            let d = ((x as f64 + 0.5 - u).powi(2) + (y as f64 + 0.5 - v).powi(2)).sqrt();
            let value = if radius_px > 0.0 {
                gray * (0.5 - (d - radius_px) / (2.0 * sigma_px)).clamp(0.0, 1.0)
            } else {
                gray * (-(d * d) / (2.0 * sigma_px * sigma_px)).exp()
            };
            let pixel = frame.get_pixel_mut(x as u32, y as u32);
            pixel.0[0] = (f64::from(pixel.0[0]) + value).min(255.0) as u8;
        }
    }
}

impl Cell for ToyCell {
    fn connect(&mut self) -> Result<(), CellError> {
        Ok(())
    }
    fn activate(&mut self) -> Result<(), CellError> {
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), CellError> {
        Ok(())
    }
    fn disconnect(&mut self) -> Result<(), CellError> {
        Ok(())
    }
    fn describe(&self) -> CellDescription {
        CellDescription {
            name: "toy".into(),
            camera_sizes_px: self
                .world
                .cameras
                .iter()
                .map(|c| (c.width_px, c.height_px))
                .collect(),
            laser_dout: self.scene.laser.dout,
        }
    }
    fn capture(&mut self, camera: usize) -> Result<Frame, CellError> {
        let cam = self.world.cameras[camera].clone();
        let mut frame = Frame::from_pixel(cam.width_px, cam.height_px, image::Luma([40]));
        if self.laser_on {
            for spot in self.world.laser_spots(1.0) {
                if let Some(uv) = cam.project(&spot.centre_in_world_mm) {
                    draw(&mut frame, uv.x, uv.y, 0.0, 1.3, 180.0);
                }
            }
        }
        let world_from_flange = self.world_from_flange();
        for (_, centre, radius_mm) in self.world.markers_in_world(&world_from_flange) {
            if let Some(uv) = cam.project(&centre) {
                let depth = cam.world_from_camera.inverse_transform_point(&centre).z;
                draw(
                    &mut frame,
                    uv.x,
                    uv.y,
                    cam.focal_px * radius_mm / depth,
                    0.7,
                    200.0,
                );
            }
        }
        let noise = Normal::new(0.0, 2.0).unwrap();
        for pixel in frame.pixels_mut() {
            let value = f64::from(pixel.0[0]) + noise.sample(&mut self.rng);
            pixel.0[0] = value.clamp(0.0, 255.0) as u8;
        }
        Ok(frame)
    }
    fn read_joints(&mut self) -> Result<JointsRad, CellError> {
        Ok(self.joints_rad)
    }
    fn write_output(&mut self, dout: u32, on: bool) -> Result<(), CellError> {
        if dout == self.scene.laser.dout {
            self.laser_on = on;
        }
        Ok(())
    }
    fn execute(&mut self, trajectory: &JointTrajectory) -> Result<ExecutionReport, CellError> {
        if self.refuse_execute {
            return Err(CellError::Stopped {
                operation: "execute".into(),
                detail: "the controller refused the motion (toy)".into(),
            });
        }
        self.executed.push(trajectory.clone());
        if let Some(last) = trajectory.waypoints.last() {
            self.joints_rad = last.joints_rad;
        }
        Ok(ExecutionReport {
            waypoints_done: trajectory.waypoints.len(),
            final_joints_rad: self.joints_rad,
        })
    }
    fn stop(&mut self) -> Result<(), CellError> {
        Ok(())
    }
}

fn active(cell: ToyCell) -> CellSession<ToyCell, Active> {
    CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap()
}

#[test]
fn paper_strategy_closes_the_square_on_the_toy_sphere() {
    let cell = ToyCell::new("scenes/sphere_square30.toml");
    let scene = cell.scene.clone();
    let arm = cell.arm.clone();
    let settings = ManeuverSettings::from_scene(&scene, crate::plan::Strategy::Paper).unwrap();
    let mut session = active(cell);
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let executed = executed_path_from_waypoints(&arm, &settings.tool, &report.motion);
    let evaluation = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    eprintln!(
        "toy sphere_square30 paper: views rms {:?} px, spots {}, fit {} rms {:.4} mm (loo q {:?} m {:?}), gap {:.4} mm, trace {:?} mm, start {:?} mm, orientation {:.3} deg, height {:.4} mm, sides {:?}, turns {:?}",
        report.view_rms_px(),
        report.spots_used(),
        report.fit.surface.kind(),
        report.fit.rms_mm,
        report.fit.loo_quadratic_mm,
        report.fit.loo_moving_mm,
        evaluation.closure_gap_mm,
        evaluation.trace_error_mm,
        evaluation.start_error_mm,
        evaluation.max_orientation_error_deg,
        evaluation.max_height_error_mm,
        evaluation.side_errors_mm,
        evaluation.turn_errors_deg,
    );
    assert!(report.spots_used() >= 40, "{}", report.spots_used());
    assert!(evaluation.closure_gap_mm < 0.1, "{evaluation:?}");
    assert!(evaluation.trace_error_mm.unwrap() < 0.5, "{evaluation:?}");
    assert!(evaluation.max_orientation_error_deg < 1.0);
    assert!(evaluation.max_height_error_mm < 0.5);
    // Every path waypoint's process flag is the segment's (square30: on).
    let path = report.motion.path_indices();
    assert!(path.len() > 100);
    assert!(
        path.iter()
            .skip(1)
            .all(|&i| report.motion.trajectory.waypoints[i].process)
    );
    // The arm ends at home.
    assert_eq!(session.backend().joints_rad, report.home_rad);
}

#[test]
fn a_region_with_too_few_spots_is_refused_before_the_arm_moves() {
    let cell = ToyCell::new("scenes/sphere_square30.toml");
    let mut settings =
        ManeuverSettings::from_scene(&cell.scene, crate::plan::Strategy::Paper).unwrap();
    settings.regions[0] = Some(
        crate::vision::CameraRegion::from_pixels(&[
            [300.0, 230.0],
            [312.0, 230.0],
            [312.0, 242.0],
            [300.0, 242.0],
        ])
        .unwrap(),
    );
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    assert!(
        text.starts_with("characterization (spots inside the camera-space regions): ")
            && text.contains("at least 12 are needed")
            && text.contains("camera 0: "),
        "{text}"
    );
    assert!(session.backend().executed.is_empty());
    assert!(!session.backend().laser_on);
}

#[test]
fn a_refusing_controller_stops_the_maneuver_with_its_reason() {
    let mut cell = ToyCell::new("scenes/sphere_square30.toml");
    cell.refuse_execute = true;
    let home = cell.joints_rad;
    let settings = ManeuverSettings::from_scene(&cell.scene, crate::plan::Strategy::Paper).unwrap();
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    assert_eq!(
        error.to_string(),
        "calibration: move: execute refused, the arm is stopped: the controller refused the motion (toy)"
    );
    assert_eq!(session.backend().joints_rad, home);
}

#[test]
fn an_unreachable_approach_is_refused_before_the_path_is_sent() {
    let cell = ToyCell::new("scenes/sphere_square30.toml");
    let mut settings =
        ManeuverSettings::from_scene(&cell.scene, crate::plan::Strategy::Paper).unwrap();
    settings.motion.approach_height_mm = 3000.0;
    let mut session = active(cell);
    let error = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap_err();
    let text = error.to_string();
    assert!(
        text.starts_with("the approach point above the start at ") && text.contains("out of reach"),
        "{text}"
    );
    // Only the calibration moves (one per pose and the return home) were sent.
    assert_eq!(
        session.backend().executed.len(),
        settings.calibration.poses + 1
    );
    assert!(
        session
            .backend()
            .executed
            .iter()
            .all(|t| t.waypoints.len() == 1)
    );
}

#[test]
fn a_path_that_does_not_close_is_refused_by_the_closing_strategies() {
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let mut cad = scene.job.load_path().unwrap();
    cad.segments.pop();
    let error =
        ManeuverSettings::from_scene_with_cad(&scene, cad.clone(), crate::plan::Strategy::Paper)
            .unwrap_err();
    assert!(
        error.to_string().starts_with("CAD path: ") && error.to_string().contains("close"),
        "{error}"
    );
    assert!(
        ManeuverSettings::from_scene_with_cad(&scene, cad, crate::plan::Strategy::Naive).is_ok()
    );
}

#[test]
fn a_scene_without_calibration_region_is_refused_by_name() {
    let mut scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    scene.job.calibration = None;
    let error = ManeuverSettings::from_scene(&scene, crate::plan::Strategy::Paper).unwrap_err();
    assert!(
        error
            .to_string()
            .ends_with("no [calibration] table: the maneuver needs the work region the view calibration samples (centre_in_base_mm, size_mm, poses)"),
        "{error}"
    );
}

#[test]
fn calibration_poses_stay_in_their_box_and_point_down() {
    let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
    let settings = ManeuverSettings::from_scene(&scene, crate::plan::Strategy::Paper).unwrap();
    let region = settings.calibration;
    let poses = calibration_poses(&region);
    assert_eq!(poses.len(), region.poses);
    for pose in &poses {
        let offset = Point3::from(pose.translation.vector) - region.centre_in_base;
        for k in 0..3 {
            assert!(offset[k].abs() <= region.size_mm[k] / 2.0 + 1e-9);
        }
        let axis = pose.rotation * nalgebra::Vector3::z();
        assert!(axis.z < -(region.max_tilt_rad * 1.5).cos(), "{axis:?}");
    }
}

#[test]
fn a_run_beyond_its_tolerance_stops_before_the_torch_and_force_traces_it() {
    // The toy sphere traces within a few tenths (the test above); a tolerance of 0.05 mm
    // and 0.05 degrees is beyond what any prediction of it can hold.
    let tight = Tolerance {
        position_mm: 0.05,
        orientation_deg: 0.05,
    };
    let cell = ToyCell::new("scenes/sphere_square30.toml");
    let scene = cell.scene.clone();
    let mut settings = ManeuverSettings::from_scene(&scene, crate::plan::Strategy::Paper).unwrap();
    settings.tolerance = tight;
    let mut session = active(cell);
    let mut record = ManeuverRecord::default();
    let error = run_maneuver_recorded(
        &mut session,
        &settings,
        RunMode::Execute,
        &mut NoObserver,
        &mut record,
    )
    .unwrap_err();
    let ManeuverError::BeyondTolerance(refusal) = &error else {
        panic!("{error}");
    };
    assert!(!refusal.prediction.within(&tight));
    let message = error.to_string();
    for needed in [
        "exceeds the job's tolerance",
        "Cause (",
        "--force",
        "torch stayed off",
    ] {
        assert!(message.contains(needed), "{needed}: {message}");
    }
    // Nothing was sent with the torch on (the calibration and correction moves only); the
    // record keeps every measured step and the prediction.
    let torch_moves = |cell: &ToyCell| {
        cell.executed
            .iter()
            .filter(|t| t.waypoints.iter().any(|w| w.process))
            .count()
    };
    assert_eq!(torch_moves(session.backend()), 0);
    assert_eq!(record.failed_step, Some(Step::Check));
    assert!(record.motion.is_some() && record.prediction.is_some());
    assert!(record.execution.is_none());
    // Within the default tolerance the same run traces, not forced; forced, it traces and
    // says so.
    settings.force = true;
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    assert!(report.forced);
    assert_eq!(torch_moves(session.backend()), 1);
    settings.force = false;
    settings.tolerance = Tolerance::default();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    assert!(!report.forced && report.prediction.within(&settings.tolerance));
}
