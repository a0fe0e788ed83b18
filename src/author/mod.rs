//! `geoloop new-scene`: a complete, commented scene for a
//! part the user brings and an arm the user names, so that a what-if run on a new part or arm
//! is one command.
//!
//! [`compose`] builds the cell around the part the way the shipped scenes are built
//! (`scenes/sphere_square30.toml` is the reference), and writes it as two TOML files
//! (DESIGN section 9) with a comment above each table saying where its numbers came from: the
//! job ([`job_text`]: the arm, the CAD path, the tool, the clicks, the regions, the calibration
//! box, the lenses and outputs: all the planner may read) and the scene ([`scene_text`]: the
//! twin's truth, naming its job with `job = "jobs/x.toml"`). [`default_job_file`]: the job of
//! `scenes/x.toml` is `scenes/jobs/x.toml` unless the options name another.
//!
//! 1. **Part.** The part ([`PartSource`]) is turned by its yaw about the vertical and rests on
//!    the table placed for the arm (for the ArcMate 100iB 600 x 600 mm, top at z 400, centred
//!    850 mm in front of the robot; for another arm those distances and the top's size scaled
//!    by its reach over the ArcMate's, the top as far below its J2 axis in proportion): its lowest
//!    point on the table top (the sphere's bottom; the plates' lowest edge or corner, the ends of
//!    their bent axis; a mesh's lowest vertex). It is moved so that the work point (given in the
//!    part's own frame, or by default its highest point: the top centre of the analytic shapes,
//!    the middle of a mesh's highest plateau or crest seen from above) lies above the table's
//!    centre, or as near to it as keeps the footprint on the table. Refused: a footprint larger than the table, a work point without
//!    part under it, or with a surface normal more than [`MAX_WORK_POINT_TILT_DEG`] from vertical.
//! 2. **Cameras** at [`CameraPlacement`]s around the work point, looking at it, image up
//!    towards +z; the layouts ([`CameraLayout`]) are presets of placements.
//! 3. **Laser head** [`LASER_ABOVE_WORK_POINT_MM`] above the work point looking down, its pitch
//!    chosen so that the 7x7 grid covers the path with margin: 2.5 of its 3 edge pitches at the
//!    head's distance span at least 1.15 times the path's largest distance from its centre plus
//!    5 mm (and the direction point plus 5 mm), never below [`MIN_PITCH_DEG`]; the half pitch to
//!    spare keeps the path inside the fit when a camera loses the outermost row at grazing.
//! 4. **Path and clicks.** The path is centred on the work point: its start is the work point
//!    plus the start's offset from the centroid of the path's corners (traced in the plane with
//!    the reference direction at `heading_deg` from the part's +x), laid in the tangent plane at
//!    the work point and dropped onto the part along -z; the direction point lies
//!    [`DIRECTION_AHEAD_MM`] further along the reference direction. The start and direction
//!    pixels are those true points projected into camera 0 (the twin plays the operator who
//!    clicks); every corner of the path must fall on the part.
//! 5. **Regions**: the laser spots each camera sees, with a margin ([`operator`]).
//! 6. **Calibration box**: [`CALIBRATION_SIZE_MM`] centred above the work point, its centre
//!    [`CALIBRATION_ABOVE_PART_MM`] above the highest point of the part under it, in the robot's
//!    base frame.
//! 7. **Reach**: every calibration pose (torch down) and the tool on the work point (along the
//!    normal) must have an inverse-kinematics solution inside the arm model's joint limits.
//!
//! The tool and its markers, the camera sensors and the true arm's errors are those of every
//! shipped scene. Any arm [`crate::robot::RobotModel::load`] reads is accepted (a built-in name
//! or a URDF file): the twin simulates the arm the job names.

pub mod operator;
mod place;
mod text;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector2, Vector3};

pub use place::relative_path;
pub use text::{job_text, scene_text};

use crate::cad::{CadError, CadPath};
use crate::maneuver::ManeuverError;
use crate::robot::{BUILTIN_ROBOTS, KinematicsError, RobotDescriptionError, RobotModel};
use crate::scene::job::{JobFile, LensFile, OutputsFile};
use crate::scene::schema::{
    CylinderPlateFile, DoublePlateFile, MeshFile, SceneFile, SphereFile, StartFile, WorkpieceFile,
};
use crate::scene::{Scene, SceneError};
use crate::sim::world::{World, WorldError};

/// The table's top face centre, world frame, mm (every shipped scene's table, for the ArcMate
/// 100iB; other arms get it scaled to their reach).
pub const TABLE_TOP_CENTRE_MM: [f64; 3] = [850.0, 0.0, 400.0];
/// The table's size: x, y and thickness, mm (for the ArcMate 100iB).
pub const TABLE_SIZE_MM: [f64; 3] = [600.0, 600.0, 40.0];
/// How far the table's top lies below the arm's J2 axis, mm (for the ArcMate 100iB: J2 450 mm
/// above the floor, the top at 400).
pub const TABLE_BELOW_J2_MM: f64 = 50.0;
/// The laser head's height above the work point, mm.
pub const LASER_ABOVE_WORK_POINT_MM: f64 = 400.0;
/// The steepest accepted surface at the work point: the angle of its normal from vertical, deg.
pub const MAX_WORK_POINT_TILT_DEG: f64 = 45.0;
/// How far along the reference direction the direction point lies from the start, mm.
pub const DIRECTION_AHEAD_MM: f64 = 20.0;
/// The smallest laser pitch written, degrees (the shipped mesh scenes' finest grid).
pub const MIN_PITCH_DEG: f64 = 1.2;
/// The calibration box's centre above the highest part point under it, mm.
pub const CALIBRATION_ABOVE_PART_MM: f64 = 40.0;
/// The calibration box's size along base x, y, z, mm.
pub const CALIBRATION_SIZE_MM: [f64; 3] = [120.0, 120.0, 60.0];
/// The calibration's sample poses.
pub const CALIBRATION_POSES: usize = 12;

/// The part the user brings, in its own frame, mm.
#[derive(Debug, Clone, PartialEq)]
pub enum PartSource {
    /// A sphere centred on its frame's origin.
    Sphere { radius_mm: f64 },
    /// A plate bent to a cylinder, its top centre at the origin (the scene's `cylinder_plate`).
    CylinderPlate(CylinderPlateFile),
    /// A plate bent to a dome (the scene's `dome_plate`).
    DomePlate(DoublePlateFile),
    /// A plate bent to a saddle (the scene's `saddle_plate`).
    SaddlePlate(DoublePlateFile),
    /// An STL or OBJ file, mm, z up.
    Mesh { file: PathBuf },
}

impl PartSource {
    /// The part in words, for the scene's comments.
    pub fn describe(&self) -> String {
        match self {
            PartSource::Sphere { radius_mm } => format!("a sphere of radius {radius_mm} mm"),
            PartSource::CylinderPlate(p) => format!(
                "a {} x {} x {} mm plate bent to a cylinder of radius {} mm",
                p.length_mm, p.width_mm, p.thickness_mm, p.bend_radius_mm
            ),
            PartSource::DomePlate(p) => format!(
                "a {} x {} x {} mm plate bent to a dome (radius {} mm along x, {} mm along y)",
                p.length_mm, p.width_mm, p.thickness_mm, p.radius_x_mm, p.radius_y_mm
            ),
            PartSource::SaddlePlate(p) => format!(
                "a {} x {} x {} mm plate bent to a saddle (radius {} mm along x, {} mm along y)",
                p.length_mm, p.width_mm, p.thickness_mm, p.radius_x_mm, p.radius_y_mm
            ),
            PartSource::Mesh { file } => format!(
                "the mesh {}",
                file.file_name()
                    .unwrap_or(file.as_os_str())
                    .to_string_lossy()
            ),
        }
    }

    /// Where its frame's origin is, in words.
    fn origin_in_words(&self) -> &'static str {
        match self {
            PartSource::Sphere { .. } => "the centre",
            PartSource::Mesh { .. } => "the file's origin",
            _ => "the top centre",
        }
    }

    /// Its material: clay for the sphere (as the paper's), matte metal for the rest.
    fn material(&self) -> &'static str {
        match self {
            PartSource::Sphere { .. } => "clay",
            _ => "matte_metal",
        }
    }

    /// The scene's workpiece table with this shape at `pose`; `mesh_file` is what the file
    /// says for a mesh.
    fn workpiece(&self, mesh_file: &str, position_mm: [f64; 3], yaw_deg: f64) -> WorkpieceFile {
        let mut w = WorkpieceFile {
            position_mm: Some(position_mm),
            rpy_deg: Some([0.0, 0.0, yaw_deg]),
            material: Some(self.material().to_string()),
            ..WorkpieceFile::default()
        };
        match self {
            PartSource::Sphere { radius_mm } => {
                w.sphere = Some(SphereFile {
                    radius_mm: *radius_mm,
                })
            }
            PartSource::CylinderPlate(p) => w.cylinder_plate = Some(*p),
            PartSource::DomePlate(p) => w.dome_plate = Some(*p),
            PartSource::SaddlePlate(p) => w.saddle_plate = Some(*p),
            PartSource::Mesh { .. } => {
                w.mesh = Some(MeshFile {
                    file: mesh_file.to_string(),
                })
            }
        }
        w
    }
}

/// Where one camera stands, seen from the work point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPlacement {
    /// Around the vertical through the work point, degrees: 0 on the side of the part facing
    /// away from the robot (world +x from the part), positive towards world +y.
    pub azimuth_deg: f64,
    /// Above the horizontal, degrees (0 < elevation < 90).
    pub elevation_deg: f64,
    /// From the work point, mm.
    pub distance_mm: f64,
}

impl CameraPlacement {
    /// The placement of a camera at `offset_mm` from the work point (world axes).
    pub fn towards(offset_mm: Vector3<f64>) -> Self {
        let horizontal_mm = offset_mm.x.hypot(offset_mm.y);
        Self {
            azimuth_deg: offset_mm.y.atan2(offset_mm.x).to_degrees(),
            elevation_deg: offset_mm.z.atan2(horizontal_mm).to_degrees(),
            distance_mm: offset_mm.norm(),
        }
    }

    /// The camera's eye, world frame, mm.
    pub fn eye(&self, work_point_in_world: &Point3<f64>) -> Point3<f64> {
        let (azimuth, elevation) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        work_point_in_world
            + self.distance_mm
                * Vector3::new(
                    elevation.cos() * azimuth.cos(),
                    elevation.cos() * azimuth.sin(),
                    elevation.sin(),
                )
    }
}

/// Where the cameras stand: a preset, or any list of placements (camera 0 first: the start
/// pixels are in its picture).
#[derive(Debug, Clone, PartialEq)]
pub enum CameraLayout {
    /// The shipped scenes' two cameras, either side of the part: at (250, -+650, 710) mm from
    /// the work point, azimuth -+69 deg, elevation 45.6 deg, 995 mm away.
    Paper,
    /// Two cameras 90 degrees apart: in front of the part (azimuth 0) and at its side
    /// (azimuth 90), elevation 55 deg, 1 m away.
    FrontSide,
    /// Three cameras around the part, at azimuths -110, 0 and 110 deg, elevation 50 deg, 1 m
    /// away.
    Ring3,
    /// Any placements.
    Custom(Vec<CameraPlacement>),
}

impl CameraLayout {
    /// The names of the presets, as the command line takes them.
    pub const PRESETS: [&'static str; 3] = ["paper", "front-side", "ring3"];

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, AuthorError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "paper" => Ok(CameraLayout::Paper),
            "front-side" => Ok(CameraLayout::FrontSide),
            "ring3" => Ok(CameraLayout::Ring3),
            _ => Err(AuthorError::UnknownLayout {
                name: name.to_string(),
                accepted: Self::PRESETS.join(", "),
            }),
        }
    }

    /// Its name in the scene's comments.
    pub fn name(&self) -> &'static str {
        match self {
            CameraLayout::Paper => "paper",
            CameraLayout::FrontSide => "front-side",
            CameraLayout::Ring3 => "ring3",
            CameraLayout::Custom(_) => "custom",
        }
    }

    /// The placements, camera 0 first.
    pub fn placements(&self) -> Vec<CameraPlacement> {
        let around = |azimuth_deg: f64, elevation_deg: f64| CameraPlacement {
            azimuth_deg,
            elevation_deg,
            distance_mm: 1000.0,
        };
        match self {
            CameraLayout::Paper => [-650.0, 650.0]
                .map(|y| CameraPlacement::towards(Vector3::new(250.0, y, 710.0)))
                .to_vec(),
            CameraLayout::FrontSide => vec![around(0.0, 55.0), around(90.0, 55.0)],
            CameraLayout::Ring3 => {
                vec![around(-110.0, 50.0), around(0.0, 50.0), around(110.0, 50.0)]
            }
            CameraLayout::Custom(placements) => placements.clone(),
        }
    }
}

/// What `geoloop new-scene` is asked.
#[derive(Debug, Clone, PartialEq)]
pub struct AuthorOptions {
    pub part: PartSource,
    /// The CAD path file.
    pub path_file: PathBuf,
    /// Where the scene will be written: the job and the part's mesh file are written relative
    /// to its folder.
    pub scene_file: PathBuf,
    /// Where the job will be written (default [`default_job_file`]): the CAD path and a URDF
    /// arm are written relative to its folder.
    pub job_file: PathBuf,
    pub layout: CameraLayout,
    /// The arm model: a built-in name or a URDF file ([`crate::robot::RobotModel::load`]).
    pub robot: String,
    /// The work point (x, y) in the part's own frame, mm; `None`: its highest point.
    pub work_point_in_part_mm: Option<[f64; 2]>,
    /// The path's reference direction, degrees from the part's +x, counter-clockwise seen from
    /// above.
    pub heading_deg: f64,
    /// The part's turn about the vertical on the table, degrees.
    pub part_yaw_deg: f64,
}

impl AuthorOptions {
    /// The options with the defaults: the job beside the scene ([`default_job_file`]), paper
    /// layout, the ArcMate 100iB, the highest point, no heading, no yaw.
    pub fn new(
        part: PartSource,
        path_file: impl Into<PathBuf>,
        scene_file: impl Into<PathBuf>,
    ) -> Self {
        let scene_file = scene_file.into();
        Self {
            part,
            path_file: path_file.into(),
            job_file: default_job_file(&scene_file),
            scene_file,
            layout: CameraLayout::Paper,
            robot: BUILTIN_ROBOTS[0].to_string(),
            work_point_in_part_mm: None,
            heading_deg: 0.0,
            part_yaw_deg: 0.0,
        }
    }
}

/// The job file of a scene file when none is named: `jobs/` beside it, the same file name
/// (`scenes/x.toml` -> `scenes/jobs/x.toml`).
pub fn default_job_file(scene_file: &Path) -> PathBuf {
    let folder = scene_file.parent().unwrap_or(Path::new(""));
    let name = scene_file
        .file_name()
        .map_or_else(|| "job.toml".into(), |n| n.to_os_string());
    folder.join("jobs").join(name)
}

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

/// What the composition found, for the scene's comments and the command's report.
#[derive(Debug, Clone, PartialEq)]
pub struct AuthorNotes {
    pub part: String,
    /// What the part's frame origin is, in words ("the centre", "the top centre", ...).
    pub part_origin: String,
    pub layout: String,
    pub robot: String,
    /// The work point in the part's own frame, mm, and whether the user gave it.
    pub work_point_in_part_mm: [f64; 2],
    pub work_point_given: bool,
    /// Where the work point came from, in words ("given", "its highest point", ...).
    pub work_point_source: String,
    /// The work point on the placed part, world frame.
    pub work_point_in_world: Point3<f64>,
    /// Its surface normal's angle from vertical, degrees.
    pub tilt_deg: f64,
    /// How far the part's lowest point lies below its frame's origin, mm.
    pub lowest_below_origin_mm: f64,
    /// How far the part was moved off the table's centre to keep it on the table, mm.
    pub table_shift_mm: Vector2<f64>,
    pub part_yaw_deg: f64,
    pub heading_deg: f64,
    pub placements: Vec<CameraPlacement>,
    /// The path: its file as written, segment count, total length, and its largest distance from
    /// its centre, mm.
    pub path: String,
    pub segments: usize,
    pub path_length_mm: f64,
    pub path_radius_mm: f64,
    /// The start's offset from the path's centre in the reference frame (reference direction
    /// along +x), mm.
    pub start_from_centre_mm: Vector2<f64>,
    /// Half the laser grid's span at the work point (3 pitches), mm.
    pub grid_half_span_mm: f64,
    pub start_in_world: Point3<f64>,
    pub direction_in_world: Point3<f64>,
    /// Laser spots on the part, and how many each camera sees.
    pub spots_on_part: usize,
    pub spots_seen: Vec<usize>,
    /// The highest point of the part under the calibration box, world z, mm.
    pub calibration_floor_z_mm: f64,
}

/// A composed scene: the scene and job files as they will be written (paths relative to
/// their folders), the validated scene (paths resolved) and the notes their comments are made
/// of.
#[derive(Debug, Clone)]
pub struct AuthoredScene {
    /// The scene file: the twin's truth and `job = ...`, no job keys.
    pub file: SceneFile,
    /// The job file.
    pub job: JobFile,
    /// Where the job goes (as the options name it).
    pub job_file: PathBuf,
    /// The scene, validated with its job inline (what [`Scene::load`] of the written pair
    /// gives, but for the files it names).
    pub scene: Scene,
    pub notes: AuthorNotes,
}

impl AuthoredScene {
    /// One line on what was placed.
    pub fn summary(&self) -> String {
        let n = &self.notes;
        let w = n.work_point_in_world;
        format!(
            "{} with its work point ({}, {}) mm at world ({:.1}, {:.1}, {:.1}) mm ({:.1} deg from level); {} camera(s), layout {}; laser pitch {} deg; calibration box at base {:?} mm",
            n.part,
            n.work_point_in_part_mm[0],
            n.work_point_in_part_mm[1],
            w.x,
            w.y,
            w.z,
            n.tilt_deg,
            n.placements.len(),
            n.layout,
            self.file.laser.pitch_deg,
            self.job
                .calibration
                .map(|c| c.centre_in_base_mm)
                .unwrap_or_default(),
        )
    }
}

fn check_finite(option: &str, value: f64, accepted: &str) -> Result<(), AuthorError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(AuthorError::BadOption {
            option: option.to_string(),
            value: value.to_string(),
            accepted: accepted.to_string(),
        })
    }
}

fn check_options(options: &AuthorOptions) -> Result<(), AuthorError> {
    check_finite(
        "--heading",
        options.heading_deg,
        "a finite angle in degrees",
    )?;
    check_finite("--yaw", options.part_yaw_deg, "a finite angle in degrees")?;
    if let Some([x, y]) = options.work_point_in_part_mm {
        check_finite("--at x", x, "a finite coordinate in mm")?;
        check_finite("--at y", y, "a finite coordinate in mm")?;
    }
    let placements = options.layout.placements();
    if placements.is_empty() {
        return Err(AuthorError::BadOption {
            option: "layout".into(),
            value: "no cameras".into(),
            accepted: "at least one camera placement".into(),
        });
    }
    for (i, p) in placements.iter().enumerate() {
        let ok = p.azimuth_deg.is_finite()
            && p.elevation_deg > 0.0
            && p.elevation_deg < 90.0
            && p.distance_mm.is_finite()
            && (100.0..=10_000.0).contains(&p.distance_mm);
        if !ok {
            return Err(AuthorError::BadOption {
                option: format!("camera {i} placement"),
                value: format!("{p:?}"),
                accepted: "a finite azimuth, an elevation between 0 and 90 deg (both excluded) and a distance of 100 to 10000 mm".into(),
            });
        }
    }
    Ok(())
}

/// The job split off the scene file: what the planner may read, paths relative to its folder;
/// the scene keeps the twin's truth and names the job.
fn split_job(file: &mut SceneFile, files: place::Files, start: StartFile) -> JobFile {
    let job = JobFile {
        arm: Some(files.arm_written.clone()),
        path: files.path_written.clone(),
        drawing: None,
        strategy: None,
        tool: file.tool.take().unwrap_or_else(place::shipped_tool),
        start,
        regions: std::mem::take(&mut file.regions),
        calibration: file.calibration.take(),
        cameras: file
            .cameras
            .iter()
            .map(|camera| LensFile {
                width_px: camera.width_px,
                height_px: camera.height_px,
                focal_px: camera.focal_px,
                fov_deg: camera.fov_deg,
            })
            .collect(),
        outputs: OutputsFile {
            laser_dout: file.laser.dout,
            process_dout: None,
        },
        speeds: None,
        surface: None,
        tolerance: None,
        scan: None,
    };
    file.job = Some(files.job_written);
    file.arm = None;
    file.path = None;
    file.start = None;
    if let Some(mesh) = &mut file.workpiece.mesh {
        mesh.file = files.mesh_written;
    }
    job
}

/// Compose the scene of `options` (nothing is written: see [`write_scene`]).
pub fn compose(options: &AuthorOptions) -> Result<AuthoredScene, AuthorError> {
    check_options(options)?;
    let model = RobotModel::load(&options.robot)?;
    let cad = CadPath::load(&options.path_file)?;
    let files = place::Files::new(options, &model);
    if files.job_file == files.scene_file {
        return Err(AuthorError::JobIsScene {
            file: options.job_file.clone(),
        });
    }

    // 1. The part on the table placed for the arm, its work point above the table's centre.
    let probe = place::probe(options, &files)?;
    let table = place::table_file(&model);
    let on_table = place::on_table(&probe, &table)?;

    // 2, 3. The cameras around the work point, the laser head above it.
    let placements = options.layout.placements();
    let heading_rad = (options.part_yaw_deg + options.heading_deg).to_radians();
    let path = place::PathLayout::new(&cad, heading_rad);
    let pitch_deg = path.pitch_deg();
    let workpiece = options.part.workpiece(
        &files.mesh_absolute,
        on_table.position_mm,
        place::round_to(options.part_yaw_deg, 6),
    );
    let mut file = place::draft(
        &files.arm_absolute,
        &files.path_absolute,
        workpiece,
        Some(table),
        model.base_above_plate_mm(),
        place::cameras(&placements, &on_table.work_point),
        place::laser_file(&on_table.work_point, pitch_deg),
    );
    let scene = place::validated(&file, &files.scene_file).map_err(AuthorError::Composed)?;
    let world = World::from_scene(&scene)?;
    let part = place::FromAbove::new(&world);
    let aim = on_table.work_point;
    let (work_point, normal) = part.surface(aim.x, aim.y).ok_or(AuthorError::PathOffPart {
        corner: 0,
        x_mm: aim.x,
        y_mm: aim.y,
    })?;
    place::check_cameras_see(&world, &scene, &placements, &work_point, &normal)?;

    // 4. The path laid on the part around the work point; the operator's clicks in camera 0.
    let clicks = place::clicks(
        &part,
        &world,
        &scene,
        &placements[0],
        &path,
        &work_point,
        &normal,
    )?;
    file.start = Some(clicks.start);

    // 5. The regions around the spots each camera sees.
    let regions = place::regions(&world, &scene, &placements)?;
    file.regions = regions.files;

    // 6. The calibration box above the work point.
    let (calibration, calibration_floor_z_mm) =
        place::calibration_box(&part, &work_point, &scene.robot.world_from_base);
    file.calibration = Some(calibration);
    let scene = place::validated(&file, &files.scene_file).map_err(AuthorError::Composed)?;

    // 7. The arm reaches the calibration poses and the work point.
    place::check_reach(&model, &scene, &cad, &work_point, &normal)?;

    let (sin, cos) = (-heading_rad).sin_cos();
    let start = path.corners_mm[0];
    let notes = AuthorNotes {
        part: options.part.describe(),
        part_origin: options.part.origin_in_words().to_string(),
        layout: options.layout.name().to_string(),
        robot: model.name.clone(),
        work_point_in_part_mm: probe.work_point_in_part_mm,
        work_point_given: options.work_point_in_part_mm.is_some(),
        work_point_source: match (&options.work_point_in_part_mm, &options.part) {
            (Some(_), _) => "given",
            (None, PartSource::Mesh { .. }) => "its highest point",
            (None, _) => "its top centre",
        }
        .to_string(),
        work_point_in_world: work_point,
        tilt_deg: place::tilt_deg(&normal),
        lowest_below_origin_mm: -probe.lowest_z_mm,
        table_shift_mm: on_table.table_shift_mm,
        part_yaw_deg: options.part_yaw_deg,
        heading_deg: options.heading_deg,
        placements,
        path: files.path_written.clone(),
        segments: cad.len(),
        path_length_mm: cad.total_length_mm(),
        path_radius_mm: path.radius_mm,
        start_from_centre_mm: Vector2::new(
            cos * start.x - sin * start.y,
            sin * start.x + cos * start.y,
        ),
        grid_half_span_mm: place::grid_half_span_mm(pitch_deg),
        start_in_world: clicks.start_in_world,
        direction_in_world: clicks.direction_in_world,
        spots_on_part: regions.spots_on_part,
        spots_seen: regions.spots_seen,
        calibration_floor_z_mm,
    };
    let job = split_job(&mut file, files, clicks.start);
    Ok(AuthoredScene {
        file,
        job,
        job_file: options.job_file.clone(),
        scene,
        notes,
    })
}

/// Compose the scene of `options` and write its job to `options.job_file` and the scene to
/// `options.scene_file` (their folders are made if needed).
pub fn write_scene(options: &AuthorOptions) -> Result<AuthoredScene, AuthorError> {
    let authored = compose(options)?;
    for (file, text) in [
        (&options.job_file, job_text(&authored)),
        (&options.scene_file, scene_text(&authored)),
    ] {
        let write_error = |source| AuthorError::Write {
            file: file.clone(),
            source,
        };
        if let Some(folder) = file.parent().filter(|f| !f.as_os_str().is_empty()) {
            std::fs::create_dir_all(folder).map_err(write_error)?;
        }
        std::fs::write(file, text).map_err(write_error)?;
    }
    Ok(authored)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_layout_is_the_shipped_cameras() {
        let work = Point3::new(850.0, 0.0, 640.0);
        let placements = CameraLayout::Paper.placements();
        let eyes: Vec<Point3<f64>> = placements.iter().map(|p| p.eye(&work)).collect();
        assert!((eyes[0] - Point3::new(1100.0, -650.0, 1350.0)).norm() < 1e-9);
        assert!((eyes[1] - Point3::new(1100.0, 650.0, 1350.0)).norm() < 1e-9);
        let p = placements[0];
        assert!((p.azimuth_deg + 68.96).abs() < 0.01, "{p:?}");
        assert!((p.elevation_deg - 45.55).abs() < 0.01, "{p:?}");
        assert!((p.distance_mm - 994.53).abs() < 0.01, "{p:?}");
    }

    #[test]
    fn layouts_are_named_as_the_command_line_takes_them() {
        for name in CameraLayout::PRESETS {
            assert_eq!(CameraLayout::preset(name).unwrap().name(), name);
        }
        let error = CameraLayout::preset("ring4").unwrap_err().to_string();
        assert!(error.contains("paper, front-side, ring3"), "{error}");
    }

    #[test]
    fn the_job_of_a_scene_goes_to_jobs_beside_it() {
        assert_eq!(
            default_job_file(Path::new("scenes/lrmate.toml")),
            Path::new("scenes/jobs/lrmate.toml")
        );
        assert_eq!(
            default_job_file(Path::new("x.toml")),
            Path::new("jobs/x.toml")
        );
    }
}
