//! `FanucCell` against the twin's RMI server (the `geoloop serve` machinery, in-process, with
//! the kinematic arm) and an image folder: the lifecycle, frames replayed in name order,
//! motion and outputs over RMI, and the camera sources' errors.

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
