//! The scene file as written (TOML, serde): millimetres and degrees, every table closed to
//! unknown keys. [`super::Scene::parse`] turns this raw form into the validated [`super::Scene`].
//!
//! Layout of a scene file (see `scenes/sphere_square30.toml` for a complete one):
//!
//! ```toml
//! seed = 1
//! path = "paths/square30.toml"    # or job = "jobs/x.toml" instead of the job's keys
//! [workpiece]                 # one shape table, and either a pose or a placement
//! sphere = { radius_mm = 120.0 }
//! position_mm = [850.0, 0.0, 520.0]
//! rpy_deg = [0.0, 0.0, 0.0]
//! [table]
//! top_center_mm = [850.0, 0.0, 400.0]
//! size_mm = [600.0, 600.0, 40.0]
//! [robot]
//! world_from_base = { position_mm = [0.0, 0.0, 450.0], rpy_deg = [0.0, 0.0, 0.0] }
//! error_seed = 11
//! [[camera]]
//! position_mm = [1100.0, -650.0, 1350.0]
//! look_at_mm = [850.0, 0.0, 640.0]
//! width_px = 640
//! height_px = 480
//! fov_deg = 30.0
//! [laser]
//! position_mm = [850.0, 0.0, 1040.0]
//! look_at_mm = [850.0, 0.0, 640.0]
//! pitch_deg = 1.67
//! spot_radius_mm = 1.0
//! spot_intensity_spread = 0.3 # optional: the defaults of a real diffraction head
//! spot_profile = "core_halo"  # with spot_halo_fraction = 0.15, spot_halo_sigma_ratio = 3.0
//! speckle_contrast = 0.1
//! dout = 1
//! [tool]
//! tcp_in_flange_mm = [0.0, 0.0, 200.0]
//! [[tool.marker]]
//! id = 0
//! position_in_flange_mm = [40.0, 0.0, 80.0]
//! radius_mm = 4.0
//! [start]
//! pixel = [320.0, 240.0]
//! direction_pixel = [340.0, 240.0]
//! [[region]]
//! camera = 0
//! polygon_px = [[200.0, 150.0], [440.0, 150.0], [440.0, 330.0], [200.0, 330.0]]
//! [calibration]               # optional here, needed by the maneuver
//! centre_in_base_mm = [850.0, 0.0, 230.0]
//! size_mm = [120.0, 120.0, 60.0]
//! poses = 12
//! ```
//!
//! rpy_deg is roll about x, pitch about y, yaw about z, applied in that order about the fixed
//! axes: R = Rz(yaw) Ry(pitch) Rx(roll).

use serde::{Deserialize, Serialize};

/// The whole scene file: the twin's truth, and the job (what the cell's user knows) either
/// named by `job` or inline in the keys `arm`, `path`, `strategy`, `[tool]`, `[start]`,
/// `[[region]]`, `[calibration]`, `[outputs]`, `[speeds]`, `[surface]` (see [`super::job`]). An inline job
/// takes its cameras' lens figures from the scene's `[[camera]]` tables and its laser output
/// from `[laser] dout`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Master seed for the twin's other random draws (dynamics noise, ...).
    #[serde(default)]
    pub seed: u64,
    /// The job file, relative to the scene file (e.g. "jobs/sphere_square30.toml"); absent:
    /// the job's tables are inline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job: Option<String>,
    /// Inline job: the arm (a built-in name or a URDF file; default arcmate_100ib).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    /// Inline job: the CAD path file, relative to the scene file (e.g. "paths/square30.toml").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// Inline job: naive, paper or balanced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strategy: Option<String>,
    pub workpiece: WorkpieceFile,
    /// The table the workpiece rests on; none when absent.
    #[serde(default)]
    pub table: Option<TableFile>,
    pub robot: RobotFile,
    /// At least one camera; camera 0 is the one the start pixels refer to.
    #[serde(rename = "camera")]
    pub cameras: Vec<CameraFile>,
    pub laser: LaserFile,
    /// The workshop's light beside the lamp (default: a lit workshop).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lighting: Option<LightingFile>,
    /// The twin's RMI controller: reply delays and the switches where sources differ
    /// (default: the manual's controller).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerFile>,
    /// Inline job: the tool and its markers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<ToolFile>,
    /// Inline job: the start and direction pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<StartFile>,
    /// Inline job: camera-space regions (paper Fig. 5): spots outside them are ignored.
    #[serde(default, rename = "region", skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<RegionFile>,
    /// Inline job: the work region the view calibration samples (what the user knows of where
    /// the part lies, in the robot's base frame); the maneuver needs it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationFile>,
    /// Inline job: the digital outputs (default: the laser's `[laser] dout`, the torch the next).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<super::job::OutputsFile>,
    /// Inline job: speeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speeds: Option<super::job::SpeedsFile>,
    /// Inline job: the surface model fitted to the spots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<super::job::SurfaceFile>,
    /// Inline job: what the run must hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<super::job::ToleranceFile>,
    /// Inline job: how the laser frames are taken (`[capture]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture: Option<super::job::CaptureFile>,
    /// Inline job: how the laser head is mounted (`[scan]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<super::job::ScanFile>,
}

/// A rigid pose: position and roll, pitch, yaw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    pub position_mm: [f64; 3],
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// The workpiece: exactly one shape table, and either `position_mm` (with optional
/// `rpy_deg`) or `placement`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkpieceFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sphere: Option<SphereFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cylinder_plate: Option<CylinderPlateFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dome_plate: Option<DoublePlateFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saddle_plate: Option<DoublePlateFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<MeshFile>,
    /// World position of the workpiece frame origin (sphere: its centre; plates: the centre of
    /// the top surface; mesh: the file's origin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_mm: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy_deg: Option<[f64; 3]>,
    /// Seeded random placement instead of a pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementFile>,
    /// The part's surface: clay, matte_metal (default) or polished_metal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    /// Diffuse reflectance of the part, 0..1 (default: the material's; clay 0.7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<f64>,
    /// Specular reflectance 0..1 (Blinn-Phong; default: the material's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specular: Option<f64>,
    /// Blinn-Phong exponent 1..=1000 (default: the material's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shininess: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereFile {
    pub radius_mm: f64,
}

/// A plate bent about one axis: the top surface is a cylinder of `bend_radius_mm` (positive:
/// bulging up, negative: hollow), `length_mm` along x (the curved direction, as arc length),
/// `width_mm` along y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderPlateFile {
    pub width_mm: f64,
    pub length_mm: f64,
    pub thickness_mm: f64,
    pub bend_radius_mm: f64,
}

/// A plate bent in two directions (a torus patch): radius `radius_x_mm` along x and
/// `radius_y_mm` along y at the centre; same signs: dome, opposite signs: saddle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoublePlateFile {
    pub width_mm: f64,
    pub length_mm: f64,
    pub thickness_mm: f64,
    pub radius_x_mm: f64,
    pub radius_y_mm: f64,
}

/// A triangle mesh file (STL binary or ASCII, or OBJ), in mm, relative to the scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    pub file: String,
}

/// Seeded random placement: position uniform in the box, yaw uniform in [0, 360) degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementFile {
    pub seed: u64,
    pub reach_box_min_mm: [f64; 3],
    pub reach_box_max_mm: [f64; 3],
}

/// A box table: its top face centre and its size (x, y, thickness).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableFile {
    pub top_center_mm: [f64; 3],
    pub size_mm: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<f64>,
}

fn default_link_error_mm() -> f64 {
    0.5
}
fn default_zero_offset_deg() -> f64 {
    0.05
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    pub world_from_base: PoseFile,
    pub error_seed: u64,
    /// Standard deviation of the true link lengths and offsets around nominal, mm.
    #[serde(default = "default_link_error_mm")]
    pub link_error_mm: f64,
    /// Standard deviation of the true joint zero offsets, degrees.
    #[serde(default = "default_zero_offset_deg")]
    pub zero_offset_deg: f64,
    /// Where the twin's arm rests at power-on, J1..J6 in degrees (ROS-Industrial convention,
    /// J3 independent of J2); absent: the twin picks a pose with the torch beside the part.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub home_joints_deg: Option<[f64; 6]>,
    /// The true arm's motion errors (`scene::arm_motion`; absent: the rated defaults of the
    /// job's arm). ISO 9283 pose repeatability, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeatability_mm: Option<f64>,
    /// Lost motion per joint, J1..J6, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backlash_deg: Option<[f64; 6]>,
    /// Joint stiffness per joint, J1..J6, N m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_stiffness_nm_per_rad: Option<[f64; 6]>,
    /// The tool's weight at the TCP, kg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool_mass_kg: Option<f64>,
    /// TCP drift, mm per minute of motion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal_drift_mm_per_min: Option<f64>,
    /// Position loop bandwidth, Hz (0: no lag).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_bandwidth_hz: Option<f64>,
}

fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    /// World direction that appears up in the image (default +z).
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    pub width_px: u32,
    pub height_px: u32,
    /// Horizontal field of view; give this or `focal_px`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_px: Option<f64>,
    /// Sensor noise, standard deviation in gray levels (0..255 scale): the read noise.
    #[serde(default)]
    pub noise_sigma: f64,
    #[serde(default)]
    pub seed: u64,
    /// Today's ideal camera: a pinhole with read noise only, no lens or sensor effects
    /// (default false: the realistic defaults of `scene::realism`, with `[camera.lens]` and
    /// `[camera.sensor]` overriding them).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ideal: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens: Option<CameraLensFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorFile>,
    /// The camera knocked on its mount at a moment of the run (the twin's truth: the planner
    /// is not told).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bump: Option<CameraBumpFile>,
    /// The camera's mount creeping at a steady rate (the twin's truth: the planner is not
    /// told).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift: Option<CameraDriftFile>,
    /// The principal point's offset from the image centre, px (u right, v down; default
    /// [0, 0]): a real camera's lens axis misses its sensor's centre by a few to tens of
    /// pixels. The twin's truth: the job's figures keep the centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal_point_offset_px: Option<[f64; 2]>,
}

/// `[camera.bump]`: from `after_s` of the controller's time on, the camera stands shifted by
/// `shift_mm` (world frame) and turned by `rotation_deg` (a rotation vector, world frame,
/// about its own centre).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraBumpFile {
    pub after_s: f64,
    #[serde(default)]
    pub shift_mm: [f64; 3],
    #[serde(default)]
    pub rotation_deg: [f64; 3],
}

/// `[camera.drift]`: from `after_s` (default 0) of the controller's time on, the camera's
/// centre moves by `shift_mm_per_min` (world frame) and it turns by `rotation_deg_per_min` (a
/// rotation vector, world frame, about its own centre) per minute.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDriftFile {
    #[serde(default)]
    pub after_s: f64,
    #[serde(default)]
    pub shift_mm_per_min: [f64; 3],
    #[serde(default)]
    pub rotation_deg_per_min: [f64; 3],
}

/// A camera's lens: Brown-Conrady coefficients as OpenCV writes them (normalized image
/// coordinates) and the cos^n vignetting exponent; each absent key takes the default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraLensFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k3: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vignetting_exponent: Option<f64>,
}

/// A camera's sensor; each absent key takes the default (the read noise is `noise_sigma`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFile {
    /// Relative to the scene's nominal exposure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<f64>,
    /// Electrons of a full well (0: no shot noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_well_e: Option<f64>,
    /// Share of the charge above a full well that spills into the neighbours.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bloom_fraction: Option<f64>,
    /// Reach of the spill, Gaussian sigma, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bloom_sigma_px: Option<f64>,
}

/// `[controller]`: how the twin's RMI controller behaves where a real one takes time or where
/// the manual and public clients differ (every key optional; see `docs/commands.md`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// FRC_Abort's reply delay, simulated seconds (default 5.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abort_reply_s: Option<f64>,
    /// FRC_Initialize's reply delay, simulated seconds (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initialize_reply_s: Option<f64>,
    /// FRC_Reset's reply delay, simulated seconds (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reset_reply_s: Option<f64>,
    /// The shortest motion, ms (default 12; 24 on larger models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_motion_ms: Option<f64>,
    /// A final CNT / WaitTime waits for the next instruction (default true, the manual).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_final_instruction: Option<bool>,
    /// Speed must be a whole number (default true, the manual).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub whole_speeds: Option<bool>,
    /// A second client's FRC_Connect: "silent" (default, a real R-30iB) or "refuse".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_connect: Option<String>,
}

/// The light beside the cell's lamp.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingFile {
    /// Ambient light of the workshop, in units of the lamp's direct light (default 0.12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workshop_ambient: Option<f64>,
    /// Brightness of the tool's LED markers, units of full scale at exposure 1 (default 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker_peak: Option<f64>,
}

fn default_grid() -> u32 {
    7
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserFile {
    /// fixed (default: the head stands in the cell at `position_mm`), tool (the arm carries
    /// it at `position_in_flange_mm`) or pan_tilt (on two axes at `position_mm`, driven by the
    /// controller's group outputs `pan_port` and `tilt_port`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount: Option<String>,
    /// fixed: the head's position in the world, mm; pan_tilt: its pivot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_mm: Option<[f64; 3]>,
    /// tool: the head's origin in the flange frame, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_in_flange_mm: Option<[f64; 3]>,
    /// tool: the central beam's direction in the flange frame (default +z, along the torch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction_in_flange: Option<[f64; 3]>,
    /// pan_tilt: the group output (and input) number of the pan axis (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pan_port: Option<u32>,
    /// pan_tilt: the group output (and input) number of the tilt axis (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_port: Option<u32>,
    /// pan_tilt: the drive's counts per degree (default 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_per_deg: Option<f64>,
    /// pan_tilt: the drive's count at an axis's zero (default 32768).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_count: Option<u32>,
    /// The grid's central ray points here; give this or `rpy_deg` (head +z is the central ray).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_at_mm: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy_deg: Option<[f64; 3]>,
    /// With `look_at_mm`: the world direction of the head's -y axis (default +z, or +x when
    /// the head looks along z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f64; 3]>,
    /// Spots per side (odd); 7 for the paper's 7x7 head.
    #[serde(default = "default_grid")]
    pub grid: u32,
    /// Angle between neighbouring beams.
    pub pitch_deg: f64,
    pub spot_radius_mm: f64,
    /// Peak brightness of a spot, units of full scale at exposure 1 (default 3: the cores
    /// saturate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_peak: Option<f64>,
    /// Relative standard deviation of the spots' powers across the grid, a fixed pattern of
    /// the head: brighter in the centre, dimmer at the corners, plus a seeded random part
    /// (default 0.3; 0: all equal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_intensity_spread: Option<f64>,
    /// The spots' profile: "core_halo" (default: a Gaussian core and a wider Gaussian halo,
    /// `spot_halo_fraction` of the power at `spot_halo_sigma_ratio` times the core's sigma) or
    /// "gaussian" (the core alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_profile: Option<String>,
    /// core_halo: the halo's share of a spot's power (default 0.15; 0: the Gaussian).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_halo_fraction: Option<f64>,
    /// core_halo: the halo's sigma over the core's (default 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot_halo_sigma_ratio: Option<f64>,
    /// Std / mean of the speckle on the spots' light in each camera's image, seeded per camera
    /// and spot (default 0.1; rough metal shows 0.2 to 0.5; 0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speckle_contrast: Option<f64>,
    /// Seeds the spots' powers and their speckle (default: the scene's `seed`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The digital output (DOUT) index that switches the laser.
    pub dout: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolFile {
    pub tcp_in_flange_mm: [f64; 3],
    /// Torch body radius for the occluder and the picture (default 15 mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_radius_mm: Option<f64>,
    #[serde(default, rename = "marker")]
    pub markers: Vec<MarkerFile>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerFile {
    pub id: u32,
    pub position_in_flange_mm: [f64; 3],
    pub radius_mm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartFile {
    /// The start point as seen in camera 0, pixels (u right, v down).
    pub pixel: [f64; 2],
    /// A pixel in camera 0 a little way along the reference direction.
    pub direction_pixel: [f64; 2],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionFile {
    pub camera: usize,
    pub polygon_px: Vec<[f64; 2]>,
}

fn default_calibration_poses() -> usize {
    12
}

/// The view-calibration work region (camera-space manipulation, paper ref. \[6\]): the tool
/// point visits `poses` poses inside the box of `size_mm` centred on `centre_in_base_mm`
/// (robot base frame), torch pointing down. Put the box just above the part, where the tool
/// will work.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    pub centre_in_base_mm: [f64; 3],
    pub size_mm: [f64; 3],
    #[serde(default = "default_calibration_poses")]
    pub poses: usize,
    /// Estimate each lens's radial distortion with its view (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate_distortion: Option<bool>,
}
