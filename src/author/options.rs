//! What `geoloop new-scene` is asked: the part, the cameras, the laser head's mount, the arm,
//! the work point and the files; and the checks of those options before anything is composed.

use super::*;

/// A camera's sensor and lens as the scene writes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSensor {
    pub width_px: u32,
    pub height_px: u32,
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
}

/// Where the laser head is: in the cell or on the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeadMount {
    /// Fixed in the cell above the work point: one patch covers the path (the paper's).
    #[default]
    Fixed,
    /// Carried by the arm beside the torch: the maneuver takes patches along the outline.
    Tool,
}

impl HeadMount {
    /// The names the command line takes.
    pub const NAMES: [&'static str; 2] = ["fixed", "tool"];

    /// A mount by name.
    pub fn named(name: &str) -> Result<Self, AuthorError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "fixed" => Ok(HeadMount::Fixed),
            "tool" => Ok(HeadMount::Tool),
            _ => Err(AuthorError::BadOption {
                option: "--laser-mount".into(),
                value: name.to_string(),
                accepted: format!("one of {}", Self::NAMES.join(", ")),
            }),
        }
    }

    /// Its name, as the scene file writes it.
    pub fn name(self) -> &'static str {
        match self {
            HeadMount::Fixed => "fixed",
            HeadMount::Tool => "tool",
        }
    }
}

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
    pub(super) fn origin_in_words(&self) -> &'static str {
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
    pub(super) fn workpiece(
        &self,
        mesh_file: &str,
        position_mm: [f64; 3],
        yaw_deg: f64,
    ) -> WorkpieceFile {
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
    /// Four cameras around the part, at azimuths 45, 135, 225 and 315 deg, elevation 55 deg,
    /// 1 m away: every side of a large outline seen from above by two of them.
    Ring4,
    /// Any placements.
    Custom(Vec<CameraPlacement>),
}

impl CameraLayout {
    /// The names of the presets, as the command line takes them.
    pub const PRESETS: [&'static str; 4] = ["paper", "front-side", "ring3", "ring4"];

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, AuthorError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "paper" => Ok(CameraLayout::Paper),
            "front-side" => Ok(CameraLayout::FrontSide),
            "ring3" => Ok(CameraLayout::Ring3),
            "ring4" => Ok(CameraLayout::Ring4),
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
            CameraLayout::Ring4 => "ring4",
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
            CameraLayout::Ring4 => [45.0, 135.0, 225.0, 315.0]
                .map(|azimuth_deg| around(azimuth_deg, 55.0))
                .to_vec(),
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
    /// Where the laser head is.
    pub laser_mount: HeadMount,
    /// A tool-mounted head's distance to the part along its beam at each patch, mm.
    pub standoff_mm: f64,
    /// The command that asked for the scene, written at the top of both files (`None`: no
    /// such line).
    pub command: Option<String>,
}

impl AuthorOptions {
    /// The options with the defaults: the job beside the scene ([`default_job_file`]), paper
    /// layout, the ArcMate 100iB, the highest point, no heading, no yaw, a fixed laser head
    /// (a tool-mounted one would stand [`TOOL_STANDOFF_MM`] off), no command line.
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
            laser_mount: HeadMount::Fixed,
            standoff_mm: TOOL_STANDOFF_MM,
            command: None,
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

pub(super) fn check_options(options: &AuthorOptions) -> Result<(), AuthorError> {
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
    if options.laser_mount == HeadMount::Tool
        && !(options.standoff_mm.is_finite() && (100.0..=1500.0).contains(&options.standoff_mm))
    {
        return Err(AuthorError::BadOption {
            option: "--standoff".into(),
            value: options.standoff_mm.to_string(),
            accepted: "a distance of 100 to 1500 mm from the laser head to the part".into(),
        });
    }
    Ok(())
}
