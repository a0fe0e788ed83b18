//! Why `geoloop new-scene` could not compose or write a scene: [`AuthorError`], each variant
//! saying what was wrong and what would be accepted.

use std::path::PathBuf;

use crate::cad::CadError;
use crate::maneuver::ManeuverError;
use crate::robot::{KinematicsError, RobotDescriptionError};
use crate::scene::SceneError;
use crate::sim::world::WorldError;

/// Why a scene could not be composed or written. Each variant says what was wrong and what is
/// accepted.
#[derive(Debug, thiserror::Error)]
pub enum AuthorError {
    /// A number of the options is NaN or infinite, or out of its range. Fix: give what the
    /// message accepts.
    #[error("{option} = {value}: {accepted}")]
    BadOption {
        option: String,
        value: String,
        accepted: String,
    },
    /// The layout name is not a preset. Fix: use one of the accepted names.
    #[error("unknown camera layout `{name}`: accepted layouts are {accepted}")]
    UnknownLayout { name: String, accepted: String },
    /// The CAD path file could not be read or is not a valid path.
    #[error("--path: {0}")]
    Path(#[from] CadError),
    /// The arm model is unknown (or its URDF unreadable). Fix: a built-in name or a URDF file.
    #[error("--robot: {0}")]
    Robot(#[from] RobotDescriptionError),
    /// The job file would be the scene file itself. Fix: name another job file (`--job`).
    #[error("--job {file}: the job must be a file of its own, not the scene file")]
    JobIsScene { file: PathBuf },
    /// The part's dimensions are out of range (the scene's rules for its shape table).
    #[error("the part is not valid: {0}")]
    BadPart(#[source] SceneError),
    /// The part's mesh file could not be read or is broken.
    #[error("the part: {0}")]
    World(#[from] WorldError),
    /// The part's footprint is larger than the table. Fix: a smaller part, or turn it
    /// (`--yaw`) so it fits.
    #[error(
        "the part is too big for the table: its footprint is {footprint_x_mm:.1} x {footprint_y_mm:.1} mm, the table's top {table_x_mm} x {table_y_mm} mm"
    )]
    TooBig {
        footprint_x_mm: f64,
        footprint_y_mm: f64,
        table_x_mm: f64,
        table_y_mm: f64,
    },
    /// No part lies under the work point. Fix: give `--at` inside the part's footprint.
    #[error(
        "--at {x_mm}, {y_mm}: no part under this point of the part's frame; accepted: a point inside its footprint, x {min_x_mm:.1} .. {max_x_mm:.1}, y {min_y_mm:.1} .. {max_y_mm:.1} mm"
    )]
    NotOnPart {
        x_mm: f64,
        y_mm: f64,
        min_x_mm: f64,
        max_x_mm: f64,
        min_y_mm: f64,
        max_y_mm: f64,
    },
    /// The part's surface at the work point is too steep for the laser from above. Fix: choose
    /// a flatter work point with `--at`.
    #[error(
        "no upward-facing area under the laser: the surface at the work point ({x_mm:.1}, {y_mm:.1}) mm of the part is {tilt_deg:.1} deg from horizontal, at most {max_deg} deg accepted"
    )]
    Steep {
        x_mm: f64,
        y_mm: f64,
        tilt_deg: f64,
        max_deg: f64,
    },
    /// Too few laser spots land on the part. Fix: a larger part, or a flatter work point.
    #[error(
        "no upward-facing area under the laser: only {on_part} of the grid's {beams} spots land on the part, at least {needed} needed"
    )]
    TooFewSpots {
        on_part: usize,
        beams: usize,
        needed: usize,
    },
    /// A corner of the path, centred on the work point, falls off the part. Fix: a smaller
    /// path, or a work point farther from the part's edge (`--at`).
    #[error(
        "the path does not fit on the part: its corner {corner} falls off it at world ({x_mm:.1}, {y_mm:.1}) mm; move the work point away from the edge (--at) or use a smaller path"
    )]
    PathOffPart { corner: usize, x_mm: f64, y_mm: f64 },
    /// A camera cannot see the work point or the start (outside its picture, on the part's far
    /// side, or hidden). Fix: another layout, or another work point.
    #[error(
        "camera {camera} (azimuth {azimuth_deg:.1} deg, elevation {elevation_deg:.1} deg) does not see the {what}: {why}"
    )]
    CameraCannotSee {
        camera: usize,
        azimuth_deg: f64,
        elevation_deg: f64,
        what: &'static str,
        why: String,
    },
    /// The arm cannot reach a pose of the maneuver. Fix: a lower part, or a work point nearer
    /// the table's centre.
    #[error("out of reach for {robot}: {what}: {source}")]
    Unreachable {
        robot: String,
        what: String,
        #[source]
        source: Box<KinematicsError>,
    },
    /// Part of the outline, laid on the part, is beyond the arm: the tool on it along the
    /// surface normal, or (a tool-mounted laser) the head above it for the scan, has no
    /// inverse-kinematics solution inside the joint limits, wherever on the table the part
    /// was tried. Fix: a smaller outline, a lower or nearer part (`--at`, a smaller part), or
    /// a shorter standoff (`--standoff`).
    #[error(
        "out of reach for {robot}: the outline from {stretches} mm of its {length_mm:.0} mm lies beyond the arm's reach {pose}{tried}"
    )]
    OutlineUnreachable {
        robot: String,
        /// The unreachable stretches by arc length from the start ("230 to 410", ...).
        stretches: String,
        length_mm: f64,
        /// How the arm was to hold the tool there, in words.
        pose: String,
        /// Where else the part was tried, in words (empty when nowhere).
        tried: String,
    },
    /// The path is too large for one patch of a fixed laser head: covering it would take a
    /// pitch beyond the head's. Fix: carry the head on the arm (`--laser-mount tool`), which
    /// takes patches along the outline.
    #[error(
        "the path is too large for a fixed laser head: its largest distance from its centre is {radius_mm:.1} mm, and one patch from {above_mm} mm would need a pitch of {pitch_deg:.2} deg (at most {max_deg} deg); use --laser-mount tool, which takes patches along the outline"
    )]
    TooLargeForFixedHead {
        radius_mm: f64,
        above_mm: f64,
        pitch_deg: f64,
        max_deg: f64,
    },
    /// The composed scene does not make maneuver settings (should not happen: a bug here).
    #[error("the composed scene does not make maneuver settings: {0}")]
    Settings(#[source] Box<ManeuverError>),
    /// The composed scene does not validate (should not happen: a bug here).
    #[error("the composed scene does not validate: {0}")]
    Composed(#[source] SceneError),
    /// The scene or job file could not be written. Fix: check the folder and its permissions.
    #[error("{file}: cannot write it: {source}")]
    Write {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
