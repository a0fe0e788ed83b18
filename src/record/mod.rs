//! Rerun recordings of a maneuver: one `.rrd` file holding the cell, the ground truth, every
//! camera frame, the located spots, the fitted surface (eq 5, 6), the mapped paths (eq 7 to 9),
//! the joint trajectory and the metrics, on two timelines.
//!
//! [`Recorder`] is the only entry point. Its calls take plain data (nalgebra, `image` and
//! arrays): no rerun type appears in the public API, and nothing outside `src/record/` imports
//! rerun. The writer lives behind the cargo feature `record` (on by default); built without it,
//! [`Recorder::create`] returns [`RecordError::NotBuilt`] and nothing else changes.
//! [`read_recording`] decodes a written file with rerun's own decoder and lists its entities.
//!
//! ## Recording layout
//!
//! Units: millimetres in the `world` and `base` frames, pixels in camera frames, degrees for
//! joint angles (radians in the API). The viewer's root space is the twin's `world` frame
//! (Z up); the `base` entity carries `world_from_base`, so every `base/...` entity is drawn
//! in the robot's base (Fanuc world) frame.
//!
//! | entity path | rerun archetype | what | timelines |
//! |---|---|---|---|
//! | `/` | ViewCoordinates | right-handed, Z up (static) | none |
//! | `world/workpiece`, `world/table` | Mesh3D | the cell's meshes, world frame (twin truth) | step |
//! | `base` | Transform3D | `world_from_base` (twin truth) | step |
//! | `truth/cameras/cam<i>` | Transform3D + Pinhole | true `world_from_camera` (OpenCV: +z forward, x right, y down), intrinsics (twin only) | step |
//! | `cameras/cam<i>/frame` | Image (L8) | each captured grey frame: one per calibration pose, then the laser frame | step |
//! | `cameras/cam<i>/blobs` | Points2D | the blobs detected in that frame, px | step |
//! | `cameras/cam<i>/in_region` | Points2D | the laser blobs kept inside the camera-space region (Fig. 5) | step |
//! | `base/spots` | Points3D | located laser spots (eq 3) | step |
//! | `base/surface` | Mesh3D | the fitted surface model (eq 6), tessellated over the spots' footprint + 10 mm | step |
//! | `base/start`, `base/start/direction` | Points3D, LineStrips3D | the start point and reference direction on the fit | step |
//! | `base/paths/forward`, `.../reverse`, `.../interpolated` | LineStrips3D | the `paper` strategy's vertex polygons (eq 7, 8, 9) | step |
//! | `base/paths/final` | LineStrips3D | the final mapped path, dense points on the fit | step |
//! | `base/planned` | LineStrips3D | the nominal tool points of the planned path waypoints | step |
//! | `base/executed` | LineStrips3D | the executed tool path (true arm geometry, twin truth) | step |
//! | `base/tool` | Transform3D + TransformAxes3D | true `base_from_tcp` during the path's execution, 50 Hz | step, time |
//! | `arm/joints/J1` .. `arm/joints/J6` | Scalars | true joint readings during the path's execution, deg, 50 Hz | step, time |
//! | `scalars/<name>` | Scalars | planner figures: `view_rms_px/cam<i>`, `fit_rms_mm`, `planned_closure_gap_mm`, `waypoints_done` | step |
//! | `metrics` | TextDocument (markdown) | the evaluation's table | step |
//! | `metrics/<name>` | Scalars | one figure each: `closure_gap_mm`, `trace_error_mm`, `start_error_mm`, `placement_error_mm`, `heading_error_deg`, `max_orientation_error_deg`, `max_height_error_mm`, `spots_used`, `fit_rms_mm`, `view_rms_px/cam<i>`, `side_errors_mm/<side>`, `turn_errors_deg/<corner>` | step |
//!
//! [`RecordingObserver`] writes the planner's entities as the maneuver runs;
//! [`record_twin_cell`], [`record_twin_execution`] and [`record_metrics`] write the twin's
//! ground truth and evaluation from [`crate::sim::SimTruth`], never through the planner.
//!
//! Timelines: `step`, a sequence the caller advances with [`Recorder::set_step`] (one value per
//! maneuver step or capture); `time`, simulated seconds since the start of execution, set by
//! the time-series calls ([`Recorder::log_joints`], [`Recorder::log_tool_pose`],
//! [`Recorder::log_scalar_at`]). Every call stamps its data with the current step; only the
//! time-series calls add `time`.
//!
//! `.rrd` bytes are not reproducible (ids, timestamps): test recordings by reading them back,
//! never by comparing bytes.

#[cfg(feature = "record")]
#[path = "backend_rerun.rs"]
mod backend;
#[cfg(not(feature = "record"))]
#[path = "backend_none.rs"]
mod backend;
mod maneuver;
mod recorder;
mod tessellate;

#[cfg(test)]
mod tests;

pub use maneuver::{
    BASE_PLANNED, BASE_START, BASE_START_DIRECTION, IN_REGION, RecordingObserver,
    SURFACE_MARGIN_MM, SURFACE_SAMPLES_PER_SIDE, TIME_SERIES_PERIOD_S, camera_name,
    in_region_entity, record_metrics, record_twin_cell, record_twin_execution,
};
pub use recorder::{
    CAMERA_PLANE_DISTANCE_MM, EntitySummary, Recorder, RecordingSummary, TOOL_AXIS_LENGTH_MM,
    path_color, read_recording,
};
pub use tessellate::{SurfaceMesh, tessellate_surface};

use std::path::PathBuf;

/// The twin's workpiece mesh, world frame.
pub const WORLD_WORKPIECE: &str = "world/workpiece";
/// The table mesh, world frame.
pub const WORLD_TABLE: &str = "world/table";
/// The robot base frame: carries `world_from_base`.
pub const BASE: &str = "base";
/// Located laser spots, base frame.
pub const BASE_SPOTS: &str = "base/spots";
/// The fitted surface as a mesh, base frame.
pub const BASE_SURFACE: &str = "base/surface";
/// The forward-mapped path.
pub const PATH_FORWARD: &str = "base/paths/forward";
/// The reverse-mapped path.
pub const PATH_REVERSE: &str = "base/paths/reverse";
/// The interpolated path (eq 8, 9).
pub const PATH_INTERPOLATED: &str = "base/paths/interpolated";
/// The final path handed to the arm.
pub const PATH_FINAL: &str = "base/paths/final";
/// The executed tool path.
pub const BASE_EXECUTED: &str = "base/executed";
/// The tool pose `base_from_tcp` over time.
pub const BASE_TOOL: &str = "base/tool";
/// Joint angle series live under this prefix, one child per joint (`J1` .. `J6`).
pub const ARM_JOINTS: &str = "arm/joints";
/// Free scalar series live under this prefix.
pub const SCALARS: &str = "scalars";
/// The metrics report (markdown); single metrics are its children.
pub const METRICS: &str = "metrics";
/// The ground-truth cameras live under this prefix.
pub const TRUTH_CAMERAS: &str = "truth/cameras";
/// The cameras' frames and blobs live under this prefix.
pub const CAMERAS: &str = "cameras";
/// The step timeline (a sequence).
pub const TIMELINE_STEP: &str = "step";
/// The simulated time timeline (seconds).
pub const TIMELINE_TIME: &str = "time";

/// `truth/cameras/<camera>`: a camera's true pose and intrinsics.
pub fn truth_camera_entity(camera: &str) -> String {
    format!("{TRUTH_CAMERAS}/{camera}")
}

/// `cameras/<camera>/frame`: a camera's captured frames.
pub fn frame_entity(camera: &str) -> String {
    format!("{CAMERAS}/{camera}/frame")
}

/// `cameras/<camera>/blobs`: the blobs detected in a camera's frames.
pub fn blobs_entity(camera: &str) -> String {
    format!("{CAMERAS}/{camera}/blobs")
}

/// `arm/joints/J<n>` for joint index 0..=5 (J1..J6).
pub fn joint_entity(joint_index: usize) -> String {
    format!("{ARM_JOINTS}/J{}", joint_index + 1)
}

/// `metrics/<name>`: one metric as a scalar.
pub fn metric_entity(name: &str) -> String {
    format!("{METRICS}/{name}")
}

/// `scalars/<name>`: a free scalar series.
pub fn scalar_entity(name: &str) -> String {
    format!("{SCALARS}/{name}")
}

/// What can go wrong while recording or reading a recording back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordError {
    /// The crate was built without the `record` feature. Rebuild with default features (or
    /// `--features record`), or run without `--record`.
    #[error(
        "geoloop was built without the `record` feature: rebuild with default features (or `--features record`) to write or read .rrd recordings"
    )]
    NotBuilt,
    /// The recording file could not be created. Pass a path in an existing, writable folder.
    #[error(
        "cannot create recording file {path}: {reason}; pass a path in an existing, writable folder"
    )]
    Create { path: PathBuf, reason: String },
    /// The application id is not accepted by rerun (e.g. empty). Use a short name such as
    /// `geoloop`.
    #[error(
        "invalid recording application id {application_id:?}: {reason}; use a short name such as `geoloop`"
    )]
    InvalidApplicationId {
        application_id: String,
        reason: String,
    },
    /// Data could not be logged (serialization failed). Check the values passed.
    #[error("cannot log entity `{entity}`: {reason}")]
    Log { entity: String, reason: String },
    /// The recording could not be flushed to disk. Check free space and the file's folder.
    #[error("cannot finish recording file {path}: {reason}")]
    Flush { path: PathBuf, reason: String },
    /// An entity path is empty or malformed. Use `/`-separated names such as `base/spots`.
    #[error(
        "invalid entity path `{entity}`: {reason}; use `/`-separated names such as `base/spots`"
    )]
    InvalidEntity { entity: String, reason: String },
    /// Mesh data is inconsistent. Indices must come in triangles and point at given vertices;
    /// normals, if any, must match the vertices one to one.
    #[error("invalid mesh for `{entity}`: {reason}")]
    InvalidMesh { entity: String, reason: String },
    /// A number is out of range (non-finite coordinates, a non-positive size or radius).
    #[error("invalid value for `{entity}`: {name} = {value}; accepted: {accepted}")]
    InvalidValue {
        entity: String,
        name: String,
        value: f64,
        accepted: String,
    },
    /// A surface could not be tessellated. Give a rectangle inside the model's support, with
    /// at least 2 samples along each side.
    #[error("cannot tessellate surface: {reason}")]
    Tessellate { reason: String },
    /// A recording could not be read back. Check that the file is a complete `.rrd` file.
    #[error("cannot read recording {path}: {reason}")]
    Read { path: PathBuf, reason: String },
}
