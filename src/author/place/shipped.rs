//! The tables every shipped scene shares (the tool and its markers, the cameras' sensors, the
//! laser head, the table placed for the arm) and the draft scene composed from them.

use std::path::Path;

use nalgebra::{Point3, Vector3};

use super::{LASER_GRID, round3};
use crate::author::{
    CameraPlacement, CameraSensor, TABLE_BELOW_J2_MM, TABLE_SIZE_MM, TABLE_TOP_CENTRE_MM,
};
use crate::robot::RobotModel;
use crate::scene::schema::{
    CameraFile, LaserFile, MarkerFile, PoseFile, RobotFile, SceneFile, StartFile, TableFile,
    ToolFile, WorkpieceFile,
};
use crate::scene::{Scene, SceneError, validate};
use crate::sim::arm::model::size_scale;

/// The camera sensors and lenses of the shipped scenes.
pub(in crate::author) const SHIPPED_CAMERA: CameraSensor = CameraSensor {
    width_px: 640,
    height_px: 480,
    fov_deg: 30.0,
};
const CAMERA_NOISE_SIGMA: f64 = 2.0;
/// The seed of camera 0's noise; each further camera's is the next.
pub(super) const FIRST_CAMERA_SEED: u64 = 101;

/// The tool and its four markers of every shipped scene.
pub(in crate::author) fn shipped_tool() -> ToolFile {
    let marker = |id: u32, position_in_flange_mm: [f64; 3], radius_mm: f64| MarkerFile {
        id,
        position_in_flange_mm,
        radius_mm,
    };
    ToolFile {
        tcp_in_flange_mm: [0.0, 0.0, 220.0],
        body_radius_mm: Some(15.0),
        markers: vec![
            marker(0, [50.0, 0.0, 160.0], 5.0),
            marker(1, [0.0, 50.0, 190.0], 7.0),
            marker(2, [-40.0, 0.0, 130.0], 3.5),
            marker(3, [0.0, -50.0, 150.0], 5.5),
        ],
    }
}

/// The shipped scenes' camera at `eye` looking at `look_at`, image up towards +z.
pub(super) fn camera_file(eye: [f64; 3], look_at: [f64; 3], seed: u64) -> CameraFile {
    sensor_camera_file(eye, look_at, seed, &SHIPPED_CAMERA)
}

/// A camera of `sensor` at `eye` looking at `look_at`, image up towards +z, with the shipped
/// scenes' noise and realistic lens.
fn sensor_camera_file(
    eye: [f64; 3],
    look_at: [f64; 3],
    seed: u64,
    sensor: &CameraSensor,
) -> CameraFile {
    CameraFile {
        position_mm: eye,
        look_at_mm: look_at,
        up: [0.0, 0.0, 1.0],
        width_px: sensor.width_px,
        height_px: sensor.height_px,
        fov_deg: Some(sensor.fov_deg),
        focal_px: None,
        noise_sigma: CAMERA_NOISE_SIGMA,
        seed,
        ideal: false,
        lens: None,
        sensor: None,
        bump: None,
        drift: None,
        principal_point_offset_px: None,
    }
}

/// One camera of `sensor` per placement around `work_point`, seeds from 101 up.
pub(in crate::author) fn cameras(
    placements: &[CameraPlacement],
    work_point: &Point3<f64>,
    sensor: &CameraSensor,
) -> Vec<CameraFile> {
    let look_at = round3(work_point.coords, 2);
    placements
        .iter()
        .zip(FIRST_CAMERA_SEED..)
        .map(|(p, seed)| {
            sensor_camera_file(round3(p.eye(work_point).coords, 2), look_at, seed, sensor)
        })
        .collect()
}

/// The 7x7 head fixed `above_mm` above `work_point`, looking straight down.
pub(in crate::author) fn laser_file(
    work_point: &Point3<f64>,
    above_mm: f64,
    pitch_deg: f64,
) -> LaserFile {
    LaserFile {
        mount: None,
        position_mm: Some(round3(work_point.coords + Vector3::z() * above_mm, 2)),
        position_in_flange_mm: None,
        direction_in_flange: None,
        look_at_mm: Some(round3(work_point.coords, 2)),
        rpy_deg: None,
        up: None,
        pan_port: None,
        tilt_port: None,
        counts_per_deg: None,
        zero_count: None,
        grid: LASER_GRID,
        pitch_deg,
        spot_radius_mm: 1.5,
        spot_peak: None,
        spot_intensity_spread: None,
        spot_profile: None,
        spot_halo_fraction: None,
        spot_halo_sigma_ratio: None,
        speckle_contrast: None,
        seed: None,
        dout: 1,
    }
}

/// The shipped scenes' table, placed for `model` standing on the floor at the world origin:
/// for the ArcMate 100iB its top's centre [`TABLE_TOP_CENTRE_MM`] (850 mm in front of J1's
/// axis, [`TABLE_BELOW_J2_MM`] below J2's) and its size [`TABLE_SIZE_MM`]; for another arm the
/// distance in front, the depth below J2 and the top's size times the arm's size
/// ([`size_scale`]: its reach over the ArcMate's), to whole millimetres, so that the part lies
/// as far inside the arm's reach as it does for the ArcMate. The LR Mate 200iD/7L (911 mm
/// reach, base 330 mm above its plate): a 398 x 398 mm top centred 564 mm in front, at z 297.
pub(in crate::author) fn table_file(model: &RobotModel) -> TableFile {
    let scale = size_scale(&model.geometry);
    let base_z_mm = model.base_above_plate_mm();
    TableFile {
        top_center_mm: [
            (TABLE_TOP_CENTRE_MM[0] * scale).round(),
            (TABLE_TOP_CENTRE_MM[1] * scale).round(),
            (base_z_mm - TABLE_BELOW_J2_MM * scale).round(),
        ],
        size_mm: [
            (TABLE_SIZE_MM[0] * scale).round(),
            (TABLE_SIZE_MM[1] * scale).round(),
            TABLE_SIZE_MM[2],
        ],
        albedo: Some(0.35),
    }
}

/// A scene with its job inline: the arm, the shipped robot errors, tool and seed around
/// `workpiece`, the start pixels in the middle of camera 0 and no regions nor calibration box
/// yet.
pub(in crate::author) fn draft(
    arm: &str,
    path: &str,
    workpiece: WorkpieceFile,
    table: Option<TableFile>,
    base_above_floor_mm: f64,
    cameras: Vec<CameraFile>,
    laser: LaserFile,
) -> SceneFile {
    let motion = crate::scene::arm_motion::ArmMotionSpec::rated_for(arm, 0);
    SceneFile {
        seed: 1,
        job: None,
        arm: Some(arm.to_string()),
        path: Some(path.to_string()),
        strategy: None,
        workpiece,
        table,
        robot: RobotFile {
            world_from_base: PoseFile {
                position_mm: [0.0, 0.0, base_above_floor_mm],
                rpy_deg: [0.0; 3],
            },
            error_seed: 11,
            link_error_mm: 0.5,
            zero_offset_deg: 0.05,
            home_joints_deg: None,
            // The arm's rated motion errors, written out so that the file shows them.
            repeatability_mm: Some(motion.repeatability_mm),
            backlash_deg: Some(motion.backlash_rad.map(f64::to_degrees)),
            joint_stiffness_nm_per_rad: motion.joint_stiffness_nm_per_rad,
            tool_mass_kg: Some(motion.tool_mass_kg),
            thermal_drift_mm_per_min: Some(motion.thermal_drift_mm_per_min),
            servo_bandwidth_hz: motion.servo_bandwidth_hz,
        },
        cameras,
        laser,
        lighting: None,
        controller: None,
        tool: Some(shipped_tool()),
        start: Some(StartFile {
            pixel: [320.0, 240.0],
            direction_pixel: [340.0, 240.0],
        }),
        regions: Vec::new(),
        calibration: None,
        outputs: None,
        speeds: None,
        surface: None,
        tolerance: None,
        capture: None,
        scan: None,
    }
}

/// Validate a composed file as if it were at `scene_file`.
pub(in crate::author) fn validated(
    file: &SceneFile,
    scene_file: &Path,
) -> Result<Scene, SceneError> {
    validate::validate(file, scene_file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_shipped_one_for_the_arcmate_and_scaled_for_the_lr_mate() {
        let arcmate = table_file(&RobotModel::arcmate_100ib());
        assert_eq!(arcmate.top_center_mm, TABLE_TOP_CENTRE_MM);
        assert_eq!(arcmate.size_mm, TABLE_SIZE_MM);
        // The M-6iB URDF is the ArcMate's table to a micrometre: the same table.
        let m6ib = table_file(&RobotModel::builtin("m6ib").unwrap());
        assert_eq!(m6ib.top_center_mm, TABLE_TOP_CENTRE_MM);
        // The LR Mate 200iD/7L: 911.46 / 1373.08 of the ArcMate's distances (the data sheets'
        // reaches), its J2 330 mm above the floor (the URDF's base_link to base).
        let scale = (50.0 + 440.0 + 420.0f64.hypot(35.0)) / (150.0 + 600.0 + 615.0f64.hypot(100.0));
        let lrmate = table_file(&RobotModel::builtin("lrmate200id7l").unwrap());
        assert_eq!(
            lrmate.top_center_mm,
            [(850.0 * scale).round(), 0.0, (330.0 - 50.0 * scale).round()]
        );
        assert_eq!(lrmate.top_center_mm, [564.0, 0.0, 297.0]);
        assert_eq!(lrmate.size_mm, [398.0, 398.0, 40.0]);
    }
}
