//! `FanucCell` against the twin's RMI server (the `geoloop serve` machinery, in-process, with
//! the kinematic arm) and an image folder: the lifecycle, frames replayed in name order,
//! motion and outputs over RMI, and the camera sources' errors.

// Joint-indexed checks read best with one index running over several arrays.
#![allow(clippy::needless_range_loop)]

use geoloop::cell::{
    CameraError, CameraSource, CellError, CellSession, FanucCell, ImageFolderSource,
    JointTrajectory, JointWaypoint,
};
use geoloop::rmi::ClientConfig;
use geoloop::robot::JointLimits;
use geoloop::sim::controller::{KinematicArm, RmiServer, ServerConfig};
use image::{GrayImage, Luma};

fn folder_with_frames(values: &[u8]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    // Written out of order: replay follows the names.
    for (i, value) in values.iter().enumerate().rev() {
        GrayImage::from_pixel(32, 24, Luma([*value]))
            .save(dir.path().join(format!("frame_{i:03}.png")))
            .unwrap();
    }
    std::fs::write(dir.path().join("notes.txt"), "not a frame").unwrap();
    dir
}

#[test]
fn fanuc_cell_drives_the_twin_controller_and_replays_frames() {
    let server = RmiServer::start(
        ServerConfig::ephemeral(f64::INFINITY),
        Box::new(KinematicArm::new(JointLimits::arcmate_100ib(), [0.0; 6])),
    )
    .unwrap();
    let frames = folder_with_frames(&[10, 20, 30]);
    let source = ImageFolderSource::open(frames.path()).unwrap();
    assert_eq!(source.files().len(), 3);
    let cell = FanucCell::new(
        server.startup_addr(),
        vec![Box::new(source)],
        5,
        ClientConfig::default(),
    );
    let mut connected = CellSession::connect(cell).unwrap();
    assert_eq!(connected.describe().camera_sizes_px, vec![(32, 24)]);
    assert_eq!(connected.read_joints().unwrap(), [0.0; 6]);
    assert_eq!(connected.capture(0).unwrap().get_pixel(3, 3)[0], 10);
    let mut active = connected.activate().map_err(|(_, e)| e).unwrap();
    active.set_laser(true).unwrap();
    assert!(server.dout(5));
    let target = [0.2, 0.1, -0.1, 0.3, -0.4, 0.5];
    let trajectory = JointTrajectory {
        waypoints: (1..=10)
            .map(|k| JointWaypoint {
                joints_rad: target.map(|t| t * k as f64 / 10.0),
                duration_s: 0.05,
                process: true,
            })
            .collect(),
    };
    let report = active.execute(&trajectory).unwrap();
    assert_eq!(report.waypoints_done, 10);
    for j in 0..6 {
        assert!((report.final_joints_rad[j] - target[j]).abs().to_degrees() < 0.001);
        assert!((server.joints()[j] - target[j]).abs() < 1e-9);
    }
    assert_eq!(active.capture(0).unwrap().get_pixel(0, 0)[0], 20);
    assert_eq!(active.capture(0).unwrap().get_pixel(0, 0)[0], 30);
    let error = active.capture(0).unwrap_err();
    assert!(matches!(error, CellError::InvalidRequest { .. }));
    assert!(
        error
            .to_string()
            .contains("has no frame left: all 3 were replayed"),
        "{error}"
    );
    active.set_laser(false).unwrap();
    assert!(!server.dout(5));
    active.deactivate().unwrap().disconnect().unwrap();
}

#[test]
fn image_folder_errors_name_the_folder_or_the_file() {
    let empty = tempfile::tempdir().unwrap();
    let error = ImageFolderSource::open(empty.path()).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "the image folder {} holds no .png frames: at least one is needed",
            empty.path().display()
        )
    );
    let missing = empty.path().join("nope");
    assert!(matches!(
        ImageFolderSource::open(&missing).unwrap_err(),
        CameraError::Folder { .. }
    ));

    let dir = folder_with_frames(&[50]);
    let bad = dir.path().join("frame_001.png");
    std::fs::write(&bad, b"\x89PNG but not really").unwrap();
    GrayImage::new(8, 8)
        .save(dir.path().join("frame_002.png"))
        .unwrap();
    let mut source = ImageFolderSource::open(dir.path()).unwrap();
    assert_eq!(source.capture().unwrap().get_pixel(0, 0)[0], 50);
    let error = source.capture().unwrap_err();
    assert!(
        error
            .to_string()
            .starts_with(&format!("frame {} is not a readable PNG: ", bad.display())),
        "{error}"
    );
    // A bad frame is a dropped frame: the cell says retry, and the next one is tried.
    assert!(error.into_cell_error(0).is_retryable());
    let error = source.capture().unwrap_err();
    assert!(
        error
            .to_string()
            .ends_with("is (8, 8) pixels, the camera's frames are (32, 24)"),
        "{error}"
    );
}

/// The process flags switch their output between phases, the arm at rest: on after the move
/// into the trace's start completed and before the trace's first move was admitted, off after
/// its last completed and before the next move; and a refusal mid-trace leaves it off.
#[test]
fn process_flags_switch_their_output_between_phases_and_off_after_a_refusal() {
    use geoloop::sim::controller::{FaultAction, InjectedFault};
    let server = RmiServer::start(
        ServerConfig::ephemeral(f64::INFINITY),
        Box::new(KinematicArm::new(JointLimits::arcmate_100ib(), [0.0; 6])),
    )
    .unwrap();
    let mut cell = FanucCell::new(
        server.startup_addr(),
        Vec::new(),
        5,
        ClientConfig::default(),
    );
    const TORCH: u32 = 6;
    cell.set_process_dout(Some(TORCH));
    let mut active = CellSession::connect(cell)
        .unwrap()
        .activate()
        .map_err(|(_, e)| e)
        .unwrap();
    let flags = [false, false, true, true, true, false];
    let trajectory = JointTrajectory {
        waypoints: flags
            .iter()
            .enumerate()
            .map(|(k, &process)| JointWaypoint {
                joints_rad: [0.02 * (k + 1) as f64; 6],
                duration_s: 0.05,
                process,
            })
            .collect(),
    };
    active.execute(&trajectory).unwrap();
    let writes = server.output_writes();
    let torch: Vec<_> = writes.iter().filter(|w| w.port == TORCH).collect();
    assert_eq!(
        torch.iter().map(|w| w.on).collect::<Vec<_>>(),
        vec![true, false]
    );
    let moves = server.admitted_instructions();
    assert_eq!(moves.len(), 6);
    // Waypoint 2 is the first moved to with the torch on, waypoint 5 the first after it.
    assert!(moves[1].completed_s.unwrap() <= torch[0].time_s && torch[0].time_s <= moves[2].time_s);
    assert!(moves[4].completed_s.unwrap() <= torch[1].time_s && torch[1].time_s <= moves[5].time_s);
    assert!(!server.dout(TORCH));

    // Back along the same waypoints (flags off, on, on, on, off, off), refused on the trace's
    // second move (the third JRep from here): stopped, the torch off again.
    server.inject_fault(InjectedFault {
        packet: "FRC_JointMotionJRep".into(),
        skip: 2,
        action: FaultAction::Refuse {
            error_id: 2556,
            text: "MOTN-017 Limit error".into(),
        },
    });
    let back = JointTrajectory {
        waypoints: trajectory.waypoints.iter().rev().copied().collect(),
    };
    let error = active.execute(&back).unwrap_err();
    assert!(matches!(error, CellError::Stopped { .. }), "{error}");
    assert!(
        error
            .to_string()
            .contains("failed with ErrorID 2556: MOTN-017 Limit error"),
        "{error}"
    );
    // The error names how far the arm got, as the controller saw it: the moves of this
    // trajectory that completed. The first did before the torch went on; the second was under
    // way when the third was refused and the abort stopped it, unless the server's thread,
    // running ahead on a loaded machine, completed it first.
    let reached = server
        .admitted_instructions()
        .iter()
        .skip(6)
        .filter(|i| i.completed_s.is_some())
        .count();
    assert!((1..=2).contains(&reached), "{reached} moves completed");
    assert!(
        error.to_string().ends_with(&format!(
            "(after {reached} of 6 waypoints: waypoint {} was not reached)",
            reached + 1
        )),
        "{error}"
    );
    assert_eq!(active.backend().last_waypoints_done(), reached);
    let torch: Vec<bool> = server
        .output_writes()
        .iter()
        .filter(|w| w.port == TORCH)
        .map(|w| w.on)
        .collect();
    assert_eq!(torch, vec![true, false, true, false]);
    assert!(!server.dout(TORCH));
    active.deactivate().unwrap().disconnect().unwrap();
}
