//! The twin through the `CellSession` lifecycle, over RMI: frames and joints readable before
//! activation, a joint trajectory executed by the rapier arm and read back, the laser switched
//! by its digital output changing exactly the spot pixels, an out-of-limit waypoint refused
//! with the arm not moving, and a dropped controller reported as `CellError::Lost`.
//! Figures are checked against the robot module's forward kinematics of the true geometry
//! (independent of the rapier multibody) and the pinhole projection of the world's raycasts.

// Joint-indexed checks read best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use geoloop::cell::{CellError, CellSession, JointTrajectory, JointWaypoint};
use geoloop::sim::SimCell;
use geoloop::sim::world::Visibility;
use nalgebra::{Point2, Point3};

const SCENE: &str = "scenes/sphere_square30.toml";

/// Distance from `p` to the polyline through `points`, mm.
fn distance_to_polyline(p: &Point3<f64>, points: &[Point3<f64>]) -> f64 {
    points
        .windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let t = if d.norm_squared() > 0.0 {
                ((p - w[0]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (w[0] + d * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Largest gain of `on` over `off` in the 3x3 pixels around pixel position (u, v) (the
/// cameras' convention: pixel (i, j) covers [i, i+1) x [j, j+1)).
fn gain_near(on: &image::GrayImage, off: &image::GrayImage, uv: &Point2<f64>) -> i32 {
    let (i, j) = (uv.x.floor() as i64, uv.y.floor() as i64);
    let mut best = i32::MIN;
    for dj in -1..=1 {
        for di in -1..=1 {
            let (u, v) = ((i + di) as u32, (j + dj) as u32);
            best = best.max(i32::from(on.get_pixel(u, v)[0]) - i32::from(off.get_pixel(u, v)[0]));
        }
    }
    best
}

#[test]
fn the_twin_runs_the_lifecycle_over_rmi() {
    let cell = ideal_arm_cell();
    let home = cell.true_joints();

    // Connected: states readable, frames too.
    let mut connected = CellSession::connect(cell).unwrap();
    let description = connected.describe();
    assert_eq!(description.camera_sizes_px, vec![(640, 480), (640, 480)]);
    assert_eq!(description.laser_dout, 1);
    let joints = connected.read_joints().unwrap();
    for j in 0..6 {
        assert!((joints[j] - home[j]).abs() < 1e-6, "J{} {joints:?}", j + 1);
    }
    let off = connected.capture(0).unwrap();
    assert_eq!(off.dimensions(), (640, 480));

    // Active: the laser's output adds the spots, exactly where the true hits project.
    let mut active = connected.activate().map_err(|(_, e)| e).unwrap();
    active.set_laser(true).unwrap();
    let on = active.capture(0).unwrap();
    active.set_laser(false).unwrap();
    let off_again = active.capture(0).unwrap();
    let truth = active.backend().truth();
    let camera = &truth.cameras[0];
    let spots: Vec<Point2<f64>> = truth
        .world
        .laser_beams()
        .iter()
        .filter_map(|b| b.hit)
        .filter(|h| {
            truth
                .world
                .visibility(camera, &h.point_in_world, &h.normal_in_world)
                == Visibility::Visible
        })
        .map(|h| camera.project(&h.point_in_world).unwrap())
        .collect();
    assert!(spots.len() >= 40, "{} spots visible", spots.len());
    // Each spot lights a pixel by far more than the noise (sigma 2) could.
    let lit = spots
        .iter()
        .filter(|uv| gain_near(&on, &off, uv) > 40)
        .count();
    assert_eq!(lit, spots.len(), "{lit} of {} spots lit", spots.len());
    // Laser off again: no spot is lit (the frames differ only by noise).
    assert!(spots.iter().all(|uv| gain_near(&off_again, &off, uv) < 20));
    // Frames carry fresh noise each capture, seeded: not identical.
    assert_ne!(off, off_again);

    // A trajectory over RMI: 20 waypoints, J1 +6 deg, J2 +4 deg, J5 -5 deg over 1 s.
    let target = {
        let mut t = home;
        t[0] += 6f64.to_radians();
        t[1] += 4f64.to_radians();
        t[4] -= 5f64.to_radians();
        t
    };
    let n = 20;
    let waypoints: Vec<JointWaypoint> = (1..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            JointWaypoint {
                joints_rad: std::array::from_fn(|j| home[j] + s * (target[j] - home[j])),
                duration_s: 1.0 / n as f64,
                process: false,
            }
        })
        .collect();
    let trajectory = JointTrajectory {
        waypoints: waypoints.clone(),
    };
    let report = active.execute(&trajectory).unwrap();
    assert_eq!(report.waypoints_done, n);
    let back = active.read_joints().unwrap();
    for j in 0..6 {
        let error_deg = (back[j] - target[j]).abs().to_degrees();
        assert!(
            error_deg < 0.001,
            "J{} read back {error_deg} deg off",
            j + 1
        );
        assert!((report.final_joints_rad[j] - back[j]).abs() < 1e-9);
    }
    // The true tool path, from the multibody, against the robot module's FK of the true
    // geometry at the waypoints: it ends on the last one and never strays from the polyline.
    let truth = active.backend().truth();
    let fk = |q: &[f64; 6]| {
        truth
            .true_geometry
            .base_from_tcp(q, truth.tool)
            .transform_point(&Point3::origin())
    };
    let mut polyline = vec![fk(&home)];
    polyline.extend(waypoints.iter().map(|w| fk(&w.joints_rad)));
    let samples = truth.tool_samples;
    assert!(samples.len() > 50, "{} samples", samples.len());
    assert!(samples.windows(2).all(|w| w[1].time_s > w[0].time_s));
    let last = samples.last().unwrap();
    let end_error_mm = (last.tcp_in_base_mm() - fk(&target)).norm();
    let worst_mm = samples
        .iter()
        .map(|s| distance_to_polyline(&s.tcp_in_base_mm(), &polyline))
        .fold(0.0, f64::max);
    let travel_mm = (fk(&target) - fk(&home)).norm();
    println!(
        "executed {n} waypoints ({travel_mm:.1} mm of travel) in {:.3} s simulated: end {end_error_mm:.4} mm off, at most {worst_mm:.4} mm from the waypoint polyline",
        last.time_s - samples[0].time_s
    );
    assert!(end_error_mm < 0.01, "{end_error_mm} mm");
    assert!(worst_mm < 0.5, "{worst_mm} mm");

    // An out-of-limit waypoint: refused before anything is sent, the arm stays put.
    let before = active.backend().true_joints();
    let mut beyond = target;
    beyond[1] = 170f64.to_radians();
    let bad = JointTrajectory {
        waypoints: vec![
            waypoints[0],
            JointWaypoint {
                joints_rad: beyond,
                duration_s: 0.5,
                process: false,
            },
        ],
    };
    let error = active.execute(&bad).unwrap_err();
    assert_eq!(
        error.to_string(),
        "invalid request to execute: waypoint 1: joint J2 = 170.000 deg is outside its limits -90.0..160.0 deg; nothing was sent"
    );
    std::thread::sleep(std::time::Duration::from_millis(50));
    let after = active.backend().true_joints();
    for j in 0..6 {
        assert!(
            (after[j] - before[j]).abs() < geoloop::sim::arm::SETTLED_TOLERANCE_RAD,
            "J{} moved",
            j + 1
        );
    }
    let cell = active.deactivate().unwrap().disconnect().unwrap();
    assert!(!cell.laser_on());
}

#[test]
fn a_dropped_controller_is_reported_as_lost_and_frames_stay_readable() {
    let cell = SimCell::load(SCENE).unwrap();
    let mut active = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    active.read_joints().unwrap();
    // Reach into the twin (tests only) and kill its controller.
    let mut cell = active.deactivate().unwrap().disconnect().unwrap();
    use geoloop::cell::Cell;
    cell.connect().unwrap();
    cell.drop_controller();
    let error = cell.read_joints().unwrap_err();
    assert!(matches!(error, CellError::Lost { .. }), "{error}");
    assert!(
        error
            .to_string()
            .starts_with("read_joints failed, the cell is lost: "),
        "{error}"
    );
    assert!(!error.is_retryable());
    // The cameras do not need the controller.
    assert_eq!(cell.capture(1).unwrap().dimensions(), (640, 480));
    // The session is gone; a new one cannot be opened either.
    assert!(cell.disconnect().is_err());
    let error = cell.connect().unwrap_err();
    assert_eq!(
        error.to_string(),
        "connect failed, the cell is lost: the twin's controller is down (dropped): build a new SimCell"
    );
}

/// The process flags switch the torch output through FRC_WriteDOUT, and the
/// twin's DOUT log shows it on exactly while the arm traces the path. Also the executed path
/// from the rapier arm's true samples against the true FK of the commanded waypoints.
#[test]
fn the_torch_is_on_exactly_during_the_trace() {
    use geoloop::maneuver::{ManeuverSettings, NoObserver, WaypointRole, run_maneuver};
    use geoloop::sim::truth::evaluate::{evaluate_on_twin, executed_path_from_waypoints};

    let cell = ideal_arm_cell();
    let scene = cell.scene().clone();
    let torch = cell.process_dout();
    assert_eq!(torch, scene.laser.dout + 1);
    let settings = ManeuverSettings::from_scene(&scene, geoloop::plan::Strategy::Paper).unwrap();
    let mut session = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let report = run_maneuver(&mut session, &settings, &mut NoObserver).unwrap();
    let cell = session.backend();
    assert!(!cell.process_on());

    // The DOUT log: the torch switched on once and off once, both during the path's execution.
    let torch_writes: Vec<_> = cell
        .output_writes()
        .into_iter()
        .filter(|w| w.port == torch)
        .collect();
    assert_eq!(torch_writes.len(), 2, "{torch_writes:?}");
    assert!(torch_writes[0].on && !torch_writes[1].on);

    // The samples: the torch is on for one unbroken stretch, the arm at rest at each switch.
    let truth = cell.truth();
    let samples = truth.tool_samples;
    let on: Vec<usize> = (0..samples.len())
        .filter(|&i| samples[i].process_on)
        .collect();
    let (first_on, last_on) = (on[0], *on.last().unwrap());
    assert_eq!(
        on.len(),
        last_on - first_on + 1,
        "the torch went off mid-trace"
    );
    // The trace, found from the commanded joints alone (independent of the DOUT log): the
    // torch is on at every sample of it and off everywhere else, but for samples of the arm at
    // rest on the trace's start or end (within 0.05 mm: FINE settles every joint within
    // 1e-5 rad before the switch, about 0.01 mm at the tool per joint):
    // never on the approach or the retreat, never off while the tool moves along the path.
    let executed = truth.executed_path(&report.motion);
    let trace_first = samples
        .iter()
        .position(|s| s.base_from_tcp == executed.base_from_tcp[0])
        .unwrap();
    let trace_last = trace_first + executed.base_from_tcp.len() - 1;
    for (pose, sample) in executed
        .base_from_tcp
        .iter()
        .zip(&samples[trace_first..=trace_last])
    {
        assert_eq!(*pose, sample.base_from_tcp);
    }
    let (start, end) = (
        samples[trace_first].tcp_in_base_mm(),
        samples[trace_last].tcp_in_base_mm(),
    );
    let mut at_rest = 0;
    for (i, sample) in samples.iter().enumerate() {
        if sample.process_on != (trace_first..=trace_last).contains(&i) {
            let off_mm = (sample.tcp_in_base_mm() - start)
                .norm()
                .min((sample.tcp_in_base_mm() - end).norm());
            assert!(
                off_mm < 0.05,
                "sample {i}: torch {} {off_mm} mm off the trace's ends",
                sample.process_on
            );
            at_rest += 1;
        }
    }
    println!(
        "torch on {:.3} s .. {:.3} s ({} samples of {}); trace {} samples; {at_rest} samples at rest on its ends differ",
        samples[first_on].time_s,
        samples[last_on].time_s,
        on.len(),
        samples.len(),
        executed.base_from_tcp.len()
    );
    // Where it switches: on the start and end waypoints, as the true arm's FK of their joints
    // puts them (the arm settled on them, FINE).
    let path = report.motion.path_indices();
    let fk = |i: usize| {
        truth
            .true_geometry
            .base_from_tcp(
                &report.motion.trajectory.waypoints[i].joints_rad,
                truth.tool,
            )
            .transform_point(&Point3::origin())
    };
    let on_mm = (samples[first_on].tcp_in_base_mm() - fk(path[0])).norm();
    let off_mm = (samples[last_on].tcp_in_base_mm() - fk(*path.last().unwrap())).norm();
    println!("torch on {on_mm:.4} mm from the start waypoint, off {off_mm:.4} mm from the end's");
    assert!(on_mm < 0.05 && off_mm < 0.05);
    let roles = &report.motion.roles;
    assert!(matches!(roles[path[0] - 1], WaypointRole::Approach));
    assert!(
        report.motion.trajectory.waypoints[path[1]..=*path.last().unwrap()]
            .iter()
            .all(|w| w.process)
    );

    // The executed path from the rapier arm's samples against the true FK of the waypoints.
    let from_waypoints =
        executed_path_from_waypoints(truth.true_geometry, truth.tool, &report.motion);
    let sampled = evaluate_on_twin(&scene, &settings, &report, &executed).unwrap();
    let planned = evaluate_on_twin(&scene, &settings, &report, &from_waypoints).unwrap();
    for (name, e) in [("waypoints FK", &planned), ("rapier samples", &sampled)] {
        println!(
            "{name}: gap {:.4} mm, trace {:.4} mm, orientation {:.3} deg, height {:.4} mm, sides {:?} mm, turns {:?} deg",
            e.closure_gap_mm,
            e.trace_error_mm.unwrap(),
            e.max_orientation_error_deg,
            e.max_height_error_mm,
            e.side_errors_mm,
            e.turn_errors_deg
        );
    }
}

/// The twin of `SCENE` with the true arm's motion effects off (repeatability, backlash,
/// compliance, drift, lag): these tests measure how the controller tracks its waypoints.
fn ideal_arm_cell() -> SimCell {
    let mut scene = geoloop::scene::Scene::load(SCENE).unwrap();
    scene.robot.motion = geoloop::scene::arm_motion::ArmMotionSpec::IDEAL;
    SimCell::new(scene, Default::default()).unwrap()
}
