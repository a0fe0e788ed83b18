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
//!    An outline larger than [`LARGE_OUTLINE_RADIUS_MM`] (its largest distance from its
//!    centre) gets cameras fitted to it: [`LARGE_CAMERA`] sensors, each camera at its
//!    placement's azimuth and elevation and the nearest distance, from the placement's own in
//!    [`CAMERA_DISTANCE_STEP_MM`] steps, at which the whole outline laid on the part stays
//!    [`OUTLINE_FRAME_MARGIN`] of the frame inside it and the calibration box (with the markers
//!    above it) in it; a camera that then does not see the whole outline (a stretch facing
//!    away from it, or hidden by the part or the table) is refused, naming where.
//! 3. **Laser head.** Fixed ([`HeadMount::Fixed`], the default):
//!    [`LASER_ABOVE_WORK_POINT_MM`] above the work point looking down, its pitch chosen so that
//!    the 7x7 grid covers the path with margin: 2.5 of its 3 edge pitches at the head's distance
//!    span at least 1.15 times the path's largest distance from its centre plus 5 mm (and the
//!    direction point plus 5 mm), never below [`MIN_PITCH_DEG`]; the half pitch to spare keeps
//!    the path inside the fit when a camera loses the outermost row at grazing. Past
//!    [`FIXED_PITCH_NOTE_DEG`] the spots stand far apart and the command suggests a tool mount;
//!    past the head's [`MAX_PITCH_DEG`] the path is refused. Carried by the arm
//!    ([`HeadMount::Tool`]): at [`TOOL_LASER_IN_FLANGE_MM`] in the flange frame beside the torch,
//!    beam along [`TOOL_LASER_DIRECTION_IN_FLANGE`], the job's `[scan]` with the same nominal
//!    mounting and the standoff (default [`TOOL_STANDOFF_MM`]), its pitch such that one patch
//!    (6 pitches) is [`TOOL_PATCH_WIDTH_MM`] wide at the standoff.
//! 4. **Path and clicks.** The path is centred on the work point: its start is the work point
//!    plus the start's offset from the centroid of the path's corners (traced in the plane with
//!    the reference direction at `heading_deg` from the part's +x), laid in the tangent plane at
//!    the work point and dropped onto the part along -z; the direction point lies
//!    [`DIRECTION_AHEAD_MM`] further along the reference direction. The start and direction
//!    pixels are those true points projected into camera 0 (the twin plays the operator who
//!    clicks); every corner of the path must fall on the part.
//!    The whole outline is laid so too (points [`OUTLINE_SPACING_MM`] apart along it, the
//!    surface normal and the direction of travel at each) for the checks below.
//! 5. **Regions**: a fixed head's, the laser spots each camera sees, with a margin
//!    ([`operator`]); a tool-mounted head's, the outline with half a patch either side as each
//!    camera sees it, with the same margin (the scan's patches fall along it).
//! 6. **Calibration box**: [`CALIBRATION_SIZE_MM`] centred above the work point, its centre
//!    [`CALIBRATION_ABOVE_PART_MM`] above the highest point of the part under it, in the robot's
//!    base frame, with [`CALIBRATION_POSES`] poses; a large outline's box covers the outline's
//!    extent plus [`CALIBRATION_MARGIN_MM`] on every side, deeper and with more poses (up to
//!    [`MAX_CALIBRATION_POSES`]), its floor as far above the part.
//! 7. **Reach**: every calibration pose (torch down), the tool on the work point and on every
//!    point of the outline (along the normal, travelling along the outline), and for a
//!    tool-mounted head the scan pose over every point of the outline
//!    ([`crate::maneuver::scan::scan_pose`]) must have an inverse-kinematics solution inside the
//!    arm model's joint limits. Where the arm cannot reach them with the part on the table's
//!    centre, the part is moved along x (nearer the robot first) in
//!    [`REACH_SHIFT_STEP_MM`] steps, as far as the table allows, to the first place where it
//!    can; where it can nowhere, the refusal names the outline's unreachable stretch.
//!
//! The tool and its markers, the camera sensors (but a large outline's) and the true arm's
//! errors are those of every shipped scene. Both files start with the command that asked for
//! them when the options carry it ([`AuthorOptions::command`]: the command line sets it). Any arm [`crate::robot::RobotModel::load`] reads is accepted (a built-in name
//! or a URDF file): the twin simulates the arm the job names.

mod error;
pub mod operator;
mod options;
mod place;
mod text;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector2, Vector3};

pub use error::AuthorError;
use options::check_options;
pub use options::{
    AuthorOptions, CameraLayout, CameraPlacement, CameraSensor, HeadMount, PartSource,
    default_job_file,
};
pub use place::relative_path;
pub use text::{job_text, scene_text};

use crate::cad::CadPath;
use crate::robot::{BUILTIN_ROBOTS, RobotModel};
use crate::scene::Scene;
use crate::scene::job::{JobFile, LensFile, OutputsFile};
use crate::scene::schema::{
    CylinderPlateFile, DoublePlateFile, MeshFile, SceneFile, SphereFile, StartFile, WorkpieceFile,
};
use crate::sim::world::World;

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
/// A large outline's calibration box reaches this far past the outline's extent on every side,
/// mm.
pub const CALIBRATION_MARGIN_MM: f64 = 25.0;
/// The most sample poses a large box gets (a 500 mm box).
pub const MAX_CALIBRATION_POSES: usize = 40;
/// An outline farther than this from its centre (mm) is large: cameras and calibration box
/// fitted to it. Every shipped path lies within it (the 60 mm square: 42.4 mm), and gets the
/// shipped scenes' cameras and box.
pub const LARGE_OUTLINE_RADIUS_MM: f64 = 45.0;
/// The cameras fitted to a large outline: a 1.3 megapixel sensor and a wider lens.
pub const LARGE_CAMERA: CameraSensor = CameraSensor {
    width_px: 1280,
    height_px: 1024,
    fov_deg: 40.0,
};
/// What a fitted camera leaves free around the outline on each side, as a share of its
/// frame's width and height.
pub const OUTLINE_FRAME_MARGIN: f64 = 0.1;
/// A fitted camera's distance grows from its placement's in these steps, mm.
pub const CAMERA_DISTANCE_STEP_MM: f64 = 25.0;
/// How far apart the outline's points are for the reach and view checks, mm.
pub const OUTLINE_SPACING_MM: f64 = 2.0;
/// A fixed head's pitch past which the spots stand so far apart that a tool mount is
/// suggested, degrees (a 60 mm square needs 3.1).
pub const FIXED_PITCH_NOTE_DEG: f64 = 3.5;
/// The head's largest pitch (the scene's rule for `laser.pitch_deg`), degrees.
pub const MAX_PITCH_DEG: f64 = 10.0;
/// A tool-mounted head in the flange frame, mm: beside the torch (whose tool point is 220 mm
/// along the flange's +z), 90 mm off its axis, 60 mm out from the flange.
pub const TOOL_LASER_IN_FLANGE_MM: [f64; 3] = [90.0, 0.0, 60.0];
/// A tool-mounted head's central beam in the flange frame: parallel to the torch.
pub const TOOL_LASER_DIRECTION_IN_FLANGE: [f64; 3] = [0.0, 0.0, 1.0];
/// A tool-mounted head's default distance to the part along its beam at each patch, mm.
pub const TOOL_STANDOFF_MM: f64 = 350.0;
/// The width of one patch (6 pitches) at the standoff a tool-mounted head's pitch is chosen
/// for, mm.
pub const TOOL_PATCH_WIDTH_MM: f64 = 90.0;
/// The part is moved along x in these steps when the arm cannot reach the outline, mm.
pub const REACH_SHIFT_STEP_MM: f64 = 10.0;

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
    /// How far the part was moved along world x for the arm to reach the whole outline, mm
    /// (negative: nearer the robot; 0 where it reached it from the first place).
    pub reach_shift_mm: f64,
    /// The outline laid on the part: its points checked for reach and view, and its extent
    /// seen from above (world x, y), mm.
    pub outline_points: usize,
    pub outline_extent_mm: Vector2<f64>,
    /// Whether the outline is large ([`LARGE_OUTLINE_RADIUS_MM`]): cameras and calibration box
    /// fitted to it.
    pub large_outline: bool,
    /// The fitted cameras' sensor (`None`: the shipped scenes' cameras).
    pub fitted_sensor: Option<CameraSensor>,
    /// The laser head on the arm (`None`: fixed in the cell).
    pub tool_head: Option<ToolHeadNotes>,
    /// What the user may want to change, one sentence each (the command prints them).
    pub advice: Vec<String>,
    /// The command that asked for the scene, as its files record it.
    pub command: Option<String>,
}

/// A tool-mounted laser head as composed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolHeadNotes {
    pub standoff_mm: f64,
    /// One patch's width (6 pitches) at the standoff, mm.
    pub patch_width_mm: f64,
    /// The most patches the job allows.
    pub max_patches: usize,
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
        let head = match &n.tool_head {
            Some(t) => format!(
                " (on the arm: patches {:.0} mm wide from {} mm)",
                t.patch_width_mm, t.standoff_mm
            ),
            None => String::new(),
        };
        let fitted = match &n.fitted_sensor {
            Some(sensor) => format!(
                " ({} x {} px, fov {} deg, fitted to the outline)",
                sensor.width_px, sensor.height_px, sensor.fov_deg
            ),
            None => String::new(),
        };
        format!(
            "{} with its work point ({}, {}) mm at world ({:.1}, {:.1}, {:.1}) mm ({:.1} deg from level); {} camera(s), layout {}{fitted}; laser pitch {} deg{head}; calibration box at base {:?} mm",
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
        capture: file.capture.take(),
        scan: file.scan.take(),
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

/// What every place on the table the part is tried at shares.
struct Setup<'a> {
    options: &'a AuthorOptions,
    model: RobotModel,
    cad: CadPath,
    files: place::Files,
    table: crate::scene::schema::TableFile,
    path: place::PathLayout,
    head: place::Head,
    /// Whether the outline is large ([`LARGE_OUTLINE_RADIUS_MM`]).
    large: bool,
}

/// The scene laid out around the part at one place on the table (steps 2 to 6 of the module
/// doc), the inline job's `[scan]` and regions included.
struct Arrangement {
    file: SceneFile,
    scene: Scene,
    on_table: place::OnTable,
    placements: Vec<CameraPlacement>,
    work_point: Point3<f64>,
    normal: Vector3<f64>,
    clicks: place::Clicks,
    spots_on_part: usize,
    spots_seen: Vec<usize>,
    calibration_floor_z_mm: f64,
    outline: Vec<place::OutlinePoint>,
}

/// Lay the scene out around the part placed `on_table`.
fn arrange(setup: &Setup, on_table: place::OnTable) -> Result<Arrangement, AuthorError> {
    let (options, files) = (setup.options, &setup.files);
    // 2, 3. The cameras around the work point, the laser head above it (a head on the arm:
    // its patch at the work point).
    let mut placements = options.layout.placements();
    let workpiece = options.part.workpiece(
        &files.mesh_absolute,
        on_table.position_mm,
        place::round_to(options.part_yaw_deg, 6),
    );
    let mut file = place::draft(
        &files.arm_absolute,
        &files.path_absolute,
        workpiece,
        Some(setup.table),
        setup.model.base_above_plate_mm(),
        place::cameras(&placements, &on_table.work_point, &place::SHIPPED_CAMERA),
        setup.head.draft_laser(&on_table.work_point),
    );
    let mut scene = place::validated(&file, &files.scene_file).map_err(AuthorError::Composed)?;
    let world = World::from_scene(&scene)?;
    let part = place::FromAbove::new(&world);
    let aim = on_table.work_point;
    let (work_point, normal) = part.surface(aim.x, aim.y).ok_or(AuthorError::PathOffPart {
        corner: 0,
        x_mm: aim.x,
        y_mm: aim.y,
    })?;
    // 4. The whole outline on the part; 6. the calibration box above it.
    let outline = place::lay_outline(&part, &setup.path, &work_point, &normal);
    let (calibration, calibration_floor_z_mm) = place::calibration_box(
        &part,
        &work_point,
        &scene.robot.world_from_base,
        setup.large.then_some(outline.as_slice()),
    );
    // A large outline: the cameras fitted to it.
    if setup.large {
        let points: Vec<Point3<f64>> = outline.iter().map(|p| p.point_in_world).collect();
        let lens = scene.cameras[0].lens;
        placements = place::fit_cameras(
            &placements,
            &on_table.work_point,
            lens,
            &points,
            &place::calibration_points(&calibration, &scene.robot.world_from_base),
        )?;
        file.cameras = place::cameras(&placements, &on_table.work_point, &LARGE_CAMERA);
        scene = place::validated(&file, &files.scene_file).map_err(AuthorError::Composed)?;
    }
    place::check_cameras_see(&world, &scene, &placements, &work_point, &normal)?;
    if setup.large {
        place::check_cameras_see_outline(
            &world,
            &scene,
            &placements,
            &outline,
            setup.cad.total_length_mm(),
        )?;
    }

    // 4. The operator's clicks in camera 0.
    let clicks = place::clicks(
        &part,
        &world,
        &scene,
        &placements[0],
        &setup.path,
        &work_point,
        &normal,
    )?;
    file.start = Some(clicks.start);

    // 5. The regions around the spots each camera sees (a head on the arm: around the
    // outline).
    let regions = place::regions(&world, &scene, &placements)?;
    file.regions = match setup.head {
        place::Head::Fixed { .. } => regions.files,
        place::Head::Tool { .. } => place::outline_regions(
            &part,
            &scene,
            &placements,
            &setup.path,
            &work_point,
            &normal,
            setup.head.half_span_mm(),
        )?,
    };
    file.calibration = Some(calibration);
    setup.head.mount_on(&mut file);
    let scene = place::validated(&file, &files.scene_file).map_err(AuthorError::Composed)?;
    Ok(Arrangement {
        file,
        scene,
        on_table,
        placements,
        work_point,
        normal,
        clicks,
        spots_on_part: regions.spots_on_part,
        spots_seen: regions.spots_seen,
        calibration_floor_z_mm,
        outline,
    })
}

/// Step 7: the arm reaches every pose of `arranged`; where it does not, the part is tried
/// elsewhere along x (nearer the robot first) and arranged again there.
fn reach_or_move(setup: &Setup, arranged: Arrangement) -> Result<Arrangement, AuthorError> {
    let Err(refusal) = check_reach(setup, &arranged, 0.0) else {
        return Ok(arranged);
    };
    if !matches!(
        refusal,
        AuthorError::Unreachable { .. } | AuthorError::OutlineUnreachable { .. }
    ) {
        return Err(refusal);
    }
    let (shifts, room) = place::reach_shifts(&arranged.on_table, &setup.table);
    let Some(shift_x_mm) = shifts
        .into_iter()
        .find(|dx| check_reach(setup, &arranged, *dx).is_ok())
    else {
        return Err(place::tried_elsewhere(refusal, room));
    };
    let moved = arrange(setup, arranged.on_table.moved(shift_x_mm))?;
    check_reach(setup, &moved, 0.0)?;
    Ok(moved)
}

/// Refuse an arrangement the arm cannot reach with the part moved `shift_x_mm` along x.
fn check_reach(setup: &Setup, arranged: &Arrangement, shift_x_mm: f64) -> Result<(), AuthorError> {
    place::Reach::new(
        &arranged.scene,
        &setup.cad,
        &arranged.work_point,
        &arranged.normal,
        &arranged.outline,
        setup.head.tool_scan().as_ref(),
    )?
    .check(&setup.model, shift_x_mm)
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
    let heading_rad = (options.part_yaw_deg + options.heading_deg).to_radians();
    let path = place::PathLayout::new(&cad, heading_rad);
    let (head, advice) = place::Head::new(options, &path, &cad)?;
    let setup = Setup {
        options,
        large: path.radius_mm > LARGE_OUTLINE_RADIUS_MM,
        model,
        cad,
        files,
        table,
        path,
        head,
    };
    let arranged = reach_or_move(&setup, arrange(&setup, on_table)?)?;

    let (sin, cos) = (-heading_rad).sin_cos();
    let start = setup.path.corners_mm[0];
    let extent = arranged.outline.iter().fold(
        (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
        |(low, high), p| {
            let xy = p.point_in_world.xy().coords;
            (low.inf(&xy), high.sup(&xy))
        },
    );
    let tool_head = match setup.head {
        place::Head::Fixed { .. } => None,
        place::Head::Tool {
            standoff_mm,
            patch_width_mm,
            max_patches,
            ..
        } => Some(ToolHeadNotes {
            standoff_mm,
            patch_width_mm,
            max_patches,
        }),
    };
    let notes = AuthorNotes {
        part: options.part.describe(),
        part_origin: options.part.origin_in_words().to_string(),
        layout: options.layout.name().to_string(),
        robot: setup.model.name.clone(),
        work_point_in_part_mm: probe.work_point_in_part_mm,
        work_point_given: options.work_point_in_part_mm.is_some(),
        work_point_source: match (&options.work_point_in_part_mm, &options.part) {
            (Some(_), _) => "given",
            (None, PartSource::Mesh { .. }) => "its highest point",
            (None, _) => "its top centre",
        }
        .to_string(),
        work_point_in_world: arranged.work_point,
        tilt_deg: place::tilt_deg(&arranged.normal),
        lowest_below_origin_mm: -probe.lowest_z_mm,
        table_shift_mm: arranged.on_table.table_shift_mm,
        part_yaw_deg: options.part_yaw_deg,
        heading_deg: options.heading_deg,
        placements: arranged.placements.clone(),
        path: setup.files.path_written.clone(),
        segments: setup.cad.len(),
        path_length_mm: setup.cad.total_length_mm(),
        path_radius_mm: setup.path.radius_mm,
        start_from_centre_mm: Vector2::new(
            cos * start.x - sin * start.y,
            sin * start.x + cos * start.y,
        ),
        grid_half_span_mm: setup.head.half_span_mm(),
        start_in_world: arranged.clicks.start_in_world,
        direction_in_world: arranged.clicks.direction_in_world,
        spots_on_part: arranged.spots_on_part,
        spots_seen: arranged.spots_seen.clone(),
        calibration_floor_z_mm: arranged.calibration_floor_z_mm,
        reach_shift_mm: arranged.on_table.reach_shift_mm,
        outline_points: arranged.outline.len(),
        outline_extent_mm: extent.1 - extent.0,
        large_outline: setup.large,
        fitted_sensor: setup.large.then_some(LARGE_CAMERA),
        tool_head,
        advice,
        command: options.command.clone(),
    };
    let mut file = arranged.file;
    let job = split_job(&mut file, setup.files, arranged.clicks.start);
    Ok(AuthoredScene {
        file,
        job,
        job_file: options.job_file.clone(),
        scene: arranged.scene,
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
        let error = CameraLayout::preset("ring5").unwrap_err().to_string();
        assert!(error.contains("paper, front-side, ring3, ring4"), "{error}");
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
