//! Job files (TOML): everything the cell's user knows and the planner may read, and nothing
//! else (DESIGN section 9). A twin scene is a job plus the twin's truth: it names its job
//! (`job = "jobs/sphere_square30.toml"`) or holds the job's tables inline.
//!
//! Layout of a job file (see `scenes/jobs/sphere_square30.toml` for a complete one):
//!
//! ```toml
//! arm = "arcmate_100ib"        # a built-in name (m6ib, lrmate200id7l, m10ia, m20ia) or a URDF file
//! path = "../paths/square30.toml"
//! strategy = "paper"           # optional: naive, paper or balanced; --strategy overrides it
//! [tool]
//! tcp_in_flange_mm = [0.0, 0.0, 200.0]
//! [[tool.marker]]
//! id = 0
//! position_in_flange_mm = [40.0, 0.0, 80.0]
//! radius_mm = 4.0
//! [start]                      # camera 0 pixels: the operator's click (paper Fig. 6)
//! pixel = [320.0, 240.0]
//! direction_pixel = [340.0, 240.0]
//! [[region]]                   # optional, per camera (paper Fig. 5)
//! camera = 0
//! polygon_px = [[200.0, 150.0], [440.0, 150.0], [440.0, 330.0], [200.0, 330.0]]
//! [calibration]                # the work region the view calibration samples, robot base frame
//! centre_in_base_mm = [850.0, 0.0, 230.0]
//! size_mm = [120.0, 120.0, 60.0]
//! poses = 12
//! [[camera]]                   # per camera: the frame size and the lens's rough focal length
//! width_px = 640
//! height_px = 480
//! focal_px = 1194.4            # or fov_deg (horizontal)
//! [outputs]
//! laser_dout = 1               # the digital output that switches the laser head
//! process_dout = 2             # the torch (default: laser_dout + 1)
//! [speeds]                     # optional
//! approach_speed_mm_s = 40.0
//! joint_speed_fraction = 0.3
//! max_tcp_speed_mm_s = 100.0   # paths faster than this are refused before any motion
//! [surface]                    # optional: the surface model of eq 6 the spots are fitted with
//! model = "spline"             # spline (default), quadratic (the paper's), moving or auto
//! bandwidth_mm = 15.0          # moving: its Gaussian bandwidth; auto: the widest tried
//! [tolerance]                  # optional: what the run must hold, or it stops before the torch
//! position_mm = 1.0            # height, trace and start error (default 1 mm: the paper's cutting figure)
//! orientation_deg = 1.0        # the torch's tilt from the normal (default 1 degree)
//! [capture]                    # optional
//! laser_frames = 4             # frames per camera with the laser on, and as many off, averaged (1 to 64)
//! [scan]                       # optional: the laser head fixed (default) or carried by the arm
//! mount = "tool"               # fixed or tool: patches taken along the outline
//! laser_in_flange_mm = [90.0, 0.0, 60.0]   # the head's origin in the flange frame
//! standoff_mm = 350.0          # head to part along its beam at each patch (default 300)
//! ```
//!
//! Paths (the CAD path, a URDF file) are relative to the job file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::schema::{CalibrationFile, RegionFile, StartFile, ToolFile};
use super::validate::{Check, calibration, fmt2, regions, tool};
use super::{CalibrationSpec, RegionSpec, SceneError, StartSpec, ToolSpec};
use crate::cad::dxf::{DxfOptions, DxfUnits, OutlineChoice};
use crate::cad::{CadError, CadPath};
use crate::maneuver::scan::{
    DEFAULT_MAX_PATCHES, DEFAULT_STANDOFF_MM, PanTiltScan, ScanSpec, ScanSurface, ToolScan,
};
use crate::maneuver::{FitChoice, Tolerance};
use crate::plan::Strategy;
use crate::robot::RobotModel;

mod scan;
pub use scan::ScanFile;
use scan::{scan, scan_file};

/// The arm a job names when it names none.
pub const DEFAULT_ARM: &str = "arcmate_100ib";

/// The default largest tool speed along a path, mm/s.
pub const DEFAULT_MAX_TCP_SPEED_MM_S: f64 = 100.0;

/// The job file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobFile {
    /// A built-in arm name or a URDF file (relative to the job file); default arcmate_100ib.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    /// The CAD path file (TOML or a DXF drawing), relative to the job file.
    pub path: String,
    /// How a DXF drawing `path` is read (`[drawing]`: outline, layer, units, tolerances).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drawing: Option<DrawingFile>,
    /// naive, paper or balanced (default: the command line's, or paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strategy: Option<String>,
    pub tool: ToolFile,
    pub start: StartFile,
    #[serde(default, rename = "region", skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<RegionFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationFile>,
    /// One per camera, in the cell's camera order.
    #[serde(rename = "camera")]
    pub cameras: Vec<LensFile>,
    pub outputs: OutputsFile,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speeds: Option<SpeedsFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<SurfaceFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<ToleranceFile>,
    /// How the laser frames are taken (`[capture]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture: Option<CaptureFile>,
    /// How the laser head is mounted and how the outline is scanned (`[scan]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<ScanFile>,
}

/// How the job's DXF drawing is read, as written (`[drawing]`; every key optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawingFile {
    /// The outline by its number in `geoloop plan FILE.dxf --list`, from 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outline: Option<usize>,
    /// The layer whose only outline to use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
    /// mm, cm, m or inch, overriding the drawing's $INSUNITS.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub join_tolerance_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curve_tolerance_mm: Option<f64>,
    /// The outline's vertex the path starts at, from 1 (where its piece K starts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_vertex: Option<usize>,
}

/// The `[drawing]` table, validated into the options the path is read with.
fn drawing(c: &Check, raw: Option<&DrawingFile>) -> Result<DxfOptions, SceneError> {
    let default = DxfOptions::default();
    let Some(raw) = raw else {
        return Ok(default);
    };
    let outline = match (raw.outline, &raw.layer) {
        (Some(_), Some(_)) => {
            return Err(c.err(
                "drawing",
                "outline and layer",
                "name the outline by number or by layer, not both",
            ));
        }
        (Some(0), None) => {
            return Err(c.err("drawing.outline", 0, "must be 1 or more"));
        }
        (Some(number), None) => OutlineChoice::Number(number),
        (None, Some(layer)) => OutlineChoice::Layer(layer.clone()),
        (None, None) => OutlineChoice::Only,
    };
    let units = match &raw.units {
        None => None,
        Some(name) => Some(
            name.parse::<DxfUnits>()
                .map_err(|_| c.err("drawing.units", name, "must be mm, cm, m or inch"))?,
        ),
    };
    let tolerance = |field: &str, value: Option<f64>, fallback: f64| match value {
        None => Ok(fallback),
        Some(v) => c.range(field, v, 0.0, 1.0, true),
    };
    Ok(DxfOptions {
        units,
        outline,
        join_tolerance_mm: tolerance(
            "drawing.join_tolerance_mm",
            raw.join_tolerance_mm,
            default.join_tolerance_mm,
        )?,
        curve_tolerance_mm: tolerance(
            "drawing.curve_tolerance_mm",
            raw.curve_tolerance_mm,
            default.curve_tolerance_mm,
        )?,
        start_vertex: match raw.start_vertex {
            Some(0) => return Err(c.err("drawing.start_vertex", 0, "must be 1 or more")),
            other => other,
        },
        ..default
    })
}

/// The options as the job file writes them (`None` for the defaults).
fn drawing_file(options: &DxfOptions) -> Option<DrawingFile> {
    let default = DxfOptions::default();
    (*options != default).then(|| DrawingFile {
        outline: match options.outline {
            OutlineChoice::Number(number) => Some(number),
            _ => None,
        },
        layer: match &options.outline {
            OutlineChoice::Layer(layer) => Some(layer.clone()),
            _ => None,
        },
        units: options.units.map(|u| u.name().to_owned()),
        join_tolerance_mm: (options.join_tolerance_mm != default.join_tolerance_mm)
            .then_some(options.join_tolerance_mm),
        curve_tolerance_mm: (options.curve_tolerance_mm != default.curve_tolerance_mm)
            .then_some(options.curve_tolerance_mm),
        start_vertex: options.start_vertex,
    })
}

/// What the run must hold, as written (`[tolerance]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToleranceFile {
    /// The largest height, trace or start error accepted, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_mm: Option<f64>,
    /// The largest tilt of the tool from the surface normal accepted, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation_deg: Option<f64>,
}

/// The `[tolerance]` table, validated (defaults: [`Tolerance::default`]).
fn tolerance(c: &Check, raw: Option<&ToleranceFile>) -> Result<Tolerance, SceneError> {
    let default = Tolerance::default();
    let Some(raw) = raw else {
        return Ok(default);
    };
    Ok(Tolerance {
        position_mm: c.range(
            "tolerance.position_mm",
            raw.position_mm.unwrap_or(default.position_mm),
            0.0,
            100.0,
            true,
        )?,
        orientation_deg: c.range(
            "tolerance.orientation_deg",
            raw.orientation_deg.unwrap_or(default.orientation_deg),
            0.0,
            45.0,
            true,
        )?,
    })
}

/// How the laser frames are taken, as written (`[capture]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureFile {
    /// Frames per camera with the laser on, and as many with it off, averaged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser_frames: Option<usize>,
}

/// The most laser frames a job may average per camera.
pub const MAX_LASER_FRAMES: usize = 64;

/// The `[capture]` table's frame count, validated (default
/// [`crate::maneuver::settings::DEFAULT_LASER_FRAMES`]).
fn laser_frames(c: &Check, raw: Option<&CaptureFile>) -> Result<usize, SceneError> {
    match raw.and_then(|r| r.laser_frames) {
        None => Ok(crate::maneuver::settings::DEFAULT_LASER_FRAMES),
        Some(frames) if (1..=MAX_LASER_FRAMES).contains(&frames) => Ok(frames),
        Some(frames) => Err(c.err(
            "capture.laser_frames",
            frames,
            &format!("must be a whole number of frames from 1 to {MAX_LASER_FRAMES}"),
        )),
    }
}

/// The surface model the spots are fitted with, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceFile {
    /// spline, quadratic, moving or auto.
    pub model: String,
    /// The moving fit's bandwidth, or the widest that auto tries, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_mm: Option<f64>,
}

/// The moving fit's bandwidth when the job gives none, mm (about one and a half spot
/// spacings of a 7x7 grid over 60 mm).
pub const DEFAULT_MOVING_BANDWIDTH_MM: f64 = 15.0;

/// The widest bandwidth auto tries when the job gives none, mm.
pub const DEFAULT_AUTO_BANDWIDTH_MM: f64 = 25.0;

/// The `[surface]` table, validated.
fn surface(c: &Check, raw: Option<&SurfaceFile>) -> Result<FitChoice, SceneError> {
    let Some(raw) = raw else {
        return Ok(FitChoice::Spline);
    };
    let bandwidth = |default_mm: f64| {
        c.range(
            "surface.bandwidth_mm",
            raw.bandwidth_mm.unwrap_or(default_mm),
            1.0,
            500.0,
            false,
        )
    };
    let spec = match raw.model.as_str() {
        "spline" => FitChoice::Spline,
        "quadratic" => FitChoice::Quadratic,
        "moving" => FitChoice::Moving {
            bandwidth_mm: bandwidth(DEFAULT_MOVING_BANDWIDTH_MM)?,
        },
        "auto" => FitChoice::Auto {
            bandwidth_mm: bandwidth(DEFAULT_AUTO_BANDWIDTH_MM)?,
        },
        other => {
            return Err(c.err(
                "surface.model",
                format!("\"{other}\""),
                "must be spline, quadratic, moving or auto",
            ));
        }
    };
    if spec.bandwidth_mm().is_none()
        && let Some(given) = raw.bandwidth_mm
    {
        return Err(c.err(
            "surface.bandwidth_mm",
            given,
            &format!(
                "only a moving or auto model takes a bandwidth; {} has none",
                spec.name()
            ),
        ));
    }
    Ok(spec)
}

/// What the user knows of a camera: its frame size and its lens (from the data sheets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LensFile {
    pub width_px: u32,
    pub height_px: u32,
    /// The focal length in pixels (focal length / pixel pitch); give this or `fov_deg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_px: Option<f64>,
    /// The horizontal field of view, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
}

/// The controller's digital outputs the job uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsFile {
    pub laser_dout: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process_dout: Option<u32>,
}

/// Speeds outside the CAD path's own (each segment gives its speed).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedsFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach_speed_mm_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_speed_fraction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tcp_speed_mm_s: Option<f64>,
}

/// A camera as the job knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LensSpec {
    pub width_px: u32,
    pub height_px: u32,
    pub focal_px: f64,
}

/// Speeds, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedSpec {
    /// Tool speed from the approach point down to the start and back up, mm/s.
    pub approach_speed_mm_s: f64,
    /// Fraction of each joint's rated speed used for free (joint) moves, 0..1.
    pub joint_speed_fraction: f64,
    /// The largest tool speed accepted along the path and the approach, mm/s.
    pub max_tcp_speed_mm_s: f64,
}

/// The validated job: all the planner may read.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// The job file (or the scene file that holds the job inline).
    pub file: PathBuf,
    /// The arm as the job names it (a built-in name or a URDF path as written).
    pub arm_name: String,
    /// The nominal arm: kinematics, joint limits, base above its mounting plate.
    pub arm: RobotModel,
    /// The CAD path as written, and resolved against the job file's folder.
    pub path: String,
    pub path_file: PathBuf,
    /// How the path is read when it is a DXF drawing (`[drawing]`).
    pub drawing: DxfOptions,
    /// The job's strategy, when it names one.
    pub strategy: Option<Strategy>,
    pub tool: ToolSpec,
    pub start: StartSpec,
    pub regions: Vec<RegionSpec>,
    /// The view-calibration work region (the maneuver needs it).
    pub calibration: Option<CalibrationSpec>,
    pub cameras: Vec<LensSpec>,
    pub laser_dout: u32,
    pub process_dout: u32,
    pub speeds: SpeedSpec,
    /// The surface model the spots are fitted with.
    pub surface: FitChoice,
    /// What the run must hold: beyond it the run stops before the torch.
    pub tolerance: Tolerance,
    /// Laser frames averaged per camera, on and off each.
    pub laser_frames: usize,
    /// Where the laser head sits, and so how the outline is scanned.
    pub scan: ScanSpec,
}

impl Job {
    /// Read, parse and validate a job file.
    pub fn load(file: impl AsRef<Path>) -> Result<Job, SceneError> {
        let file = file.as_ref();
        let text = std::fs::read_to_string(file).map_err(|source| SceneError::Read {
            file: file.to_path_buf(),
            source,
        })?;
        Job::parse(&text, file)
    }

    /// Parse and validate job text; `file` names it in errors and anchors relative paths.
    pub fn parse(text: &str, file: &Path) -> Result<Job, SceneError> {
        let raw: JobFile = toml::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        validate_job(&raw, file)
    }

    /// The job's CAD path, a drawing read with its `[drawing]` options.
    pub fn load_path(&self) -> Result<CadPath, CadError> {
        CadPath::load_with(&self.path_file, &self.drawing)
    }

    /// The folder relative paths in the job are resolved against.
    pub fn folder(&self) -> &Path {
        self.file.parent().unwrap_or(Path::new(""))
    }
}

/// The raw job to the validated [`Job`]; `file` names it in errors.
pub fn validate_job(raw: &JobFile, file: &Path) -> Result<Job, SceneError> {
    let c = Check { file };
    let folder = file.parent().unwrap_or(Path::new(""));
    if raw.path.trim().is_empty() {
        return Err(c.err(
            "path",
            "\"\"",
            "must name a CAD path file, e.g. \"paths/square30.toml\"",
        ));
    }
    let (arm_name, arm) = job_arm(&c, raw, folder)?;
    let strategy = job_strategy(&c, raw)?;
    let cameras = lens_specs(&c, &raw.cameras)?;
    let tool = tool(&c, &raw.tool)?;
    let start = start_spec(&c, &raw.start, cameras[0])?;
    let regions = regions(&c, &raw.regions, cameras.len())?;
    let calibration = raw
        .calibration
        .as_ref()
        .map(|cal| calibration(&c, cal))
        .transpose()?;
    let (laser_dout, process_dout) = dout_numbers(&c, &raw.outputs)?;
    let speeds = speed_spec(&c, raw.speeds.unwrap_or_default())?;
    let surface = surface(&c, raw.surface.as_ref())?;
    let tolerance = tolerance(&c, raw.tolerance.as_ref())?;
    let laser_frames = laser_frames(&c, raw.capture.as_ref())?;
    let drawing = drawing(&c, raw.drawing.as_ref())?;
    let scan = scan(&c, raw.scan.as_ref())?;
    Ok(Job {
        file: file.to_path_buf(),
        arm_name,
        arm,
        path: raw.path.clone(),
        path_file: folder.join(&raw.path),
        drawing,
        strategy,
        tool,
        start,
        regions,
        calibration,
        cameras,
        laser_dout,
        process_dout,
        speeds,
        surface,
        tolerance,
        laser_frames,
        scan,
    })
}

/// The arm's name (the default where the job names none) and the arm it names.
fn job_arm(c: &Check, raw: &JobFile, folder: &Path) -> Result<(String, RobotModel), SceneError> {
    let arm_name = raw.arm.clone().unwrap_or_else(|| DEFAULT_ARM.to_owned());
    let arm = load_arm(&arm_name, folder).map_err(|error| {
        c.err(
            "arm",
            format!("\"{arm_name}\""),
            &format!(
                "{error}; accepted: a built-in name ({}) or a URDF file",
                crate::robot::BUILTIN_ROBOTS.join(", ")
            ),
        )
    })?;
    Ok((arm_name, arm))
}

/// The mapping strategy the job names, if any.
fn job_strategy(c: &Check, raw: &JobFile) -> Result<Option<Strategy>, SceneError> {
    let strategy = match &raw.strategy {
        None => None,
        Some(name) => Some(name.parse::<Strategy>().map_err(|_| {
            c.err(
                "strategy",
                format!("\"{name}\""),
                "must be naive, paper or balanced",
            )
        })?),
    };
    Ok(strategy)
}

/// The `[[camera]]` tables, at least one.
fn lens_specs(c: &Check, lenses: &[LensFile]) -> Result<Vec<LensSpec>, SceneError> {
    if lenses.is_empty() {
        return Err(c.err(
            "camera",
            format!("{} table(s)", lenses.len()),
            "at least one [[camera]] table (width_px, height_px, focal_px or fov_deg) is needed",
        ));
    }
    let cameras = lenses
        .iter()
        .enumerate()
        .map(|(i, lens)| lens_spec(c, i, lens))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(cameras)
}

/// The operator's click and direction, inside camera 0's frame (`cam0`) and apart.
fn start_spec(c: &Check, raw: &StartFile, cam0: LensSpec) -> Result<StartSpec, SceneError> {
    let in_frame = |field: &str, p: [f64; 2]| -> Result<nalgebra::Point2<f64>, SceneError> {
        let (w, h) = (f64::from(cam0.width_px), f64::from(cam0.height_px));
        if p[0].is_finite()
            && p[1].is_finite()
            && (0.0..w).contains(&p[0])
            && (0.0..h).contains(&p[1])
        {
            Ok(nalgebra::Point2::new(p[0], p[1]))
        } else {
            Err(c.err(
                field,
                fmt2(p),
                &format!("must lie inside camera 0's frame: u in [0, {w}), v in [0, {h})"),
            ))
        }
    };
    let start = StartSpec {
        pixel: in_frame("start.pixel", raw.pixel)?,
        direction_pixel: in_frame("start.direction_pixel", raw.direction_pixel)?,
    };
    if (start.direction_pixel - start.pixel).norm() < 1.0 {
        return Err(c.err(
            "start.direction_pixel",
            fmt2(raw.direction_pixel),
            "must lie at least 1 px away from start.pixel",
        ));
    }
    Ok(start)
}

/// (laser_dout, process_dout): two different DOUT numbers from 1, the torch's by default the
/// one after the laser's.
fn dout_numbers(c: &Check, outputs: &OutputsFile) -> Result<(u32, u32), SceneError> {
    let laser_dout = outputs.laser_dout;
    if laser_dout == 0 {
        return Err(c.err("outputs.laser_dout", 0, "must be a DOUT number from 1"));
    }
    let process_dout = outputs.process_dout.unwrap_or(laser_dout + 1);
    if process_dout == 0 || process_dout == laser_dout {
        return Err(c.err(
            "outputs.process_dout",
            process_dout,
            "must be a DOUT number from 1, other than laser_dout",
        ));
    }
    Ok((laser_dout, process_dout))
}

/// The speeds, each defaulted where the job leaves it out.
fn speed_spec(c: &Check, speeds: SpeedsFile) -> Result<SpeedSpec, SceneError> {
    Ok(SpeedSpec {
        approach_speed_mm_s: c.range(
            "speeds.approach_speed_mm_s",
            speeds.approach_speed_mm_s.unwrap_or(40.0),
            0.0,
            2000.0,
            true,
        )?,
        joint_speed_fraction: c.range(
            "speeds.joint_speed_fraction",
            speeds.joint_speed_fraction.unwrap_or(0.3),
            0.0,
            1.0,
            true,
        )?,
        max_tcp_speed_mm_s: c.range(
            "speeds.max_tcp_speed_mm_s",
            speeds
                .max_tcp_speed_mm_s
                .unwrap_or(DEFAULT_MAX_TCP_SPEED_MM_S),
            0.0,
            2000.0,
            true,
        )?,
    })
}

/// A built-in arm by name, else a URDF file relative to `folder`.
fn load_arm(
    name_or_path: &str,
    folder: &Path,
) -> Result<RobotModel, crate::robot::RobotDescriptionError> {
    if let Ok(model) = RobotModel::builtin(name_or_path) {
        return Ok(model);
    }
    let path = Path::new(name_or_path);
    let resolved = if path.is_absolute() {
        path.to_path_buf()
    } else {
        folder.join(path)
    };
    RobotModel::load(&resolved.display().to_string())
}

fn lens_spec(c: &Check, i: usize, lens: &LensFile) -> Result<LensSpec, SceneError> {
    let f = format!("camera[{i}]");
    for (name, v) in [("width_px", lens.width_px), ("height_px", lens.height_px)] {
        if !(16..=8192).contains(&v) {
            return Err(c.err(&format!("{f}.{name}"), v, "must be 16 ..= 8192"));
        }
    }
    let focal_px = match (lens.focal_px, lens.fov_deg) {
        (Some(fp), None) => c.range(&format!("{f}.focal_px"), fp, 1.0, 1e6, false)?,
        (None, Some(fov)) => {
            let fov = c.range(&format!("{f}.fov_deg"), fov, 1.0, 170.0, false)?;
            f64::from(lens.width_px) / 2.0 / (fov.to_radians() / 2.0).tan()
        }
        (Some(_), Some(fov)) => {
            return Err(c.err(
                &format!("{f}.fov_deg"),
                fov,
                "give either fov_deg or focal_px, not both",
            ));
        }
        (None, None) => {
            return Err(c.err(
                &format!("{f}.focal_px"),
                "missing",
                "give focal_px (the lens's focal length over the pixel pitch) or fov_deg",
            ));
        }
    };
    Ok(LensSpec {
        width_px: lens.width_px,
        height_px: lens.height_px,
        focal_px,
    })
}

/// The job file of a validated job, with the CAD path and a URDF arm written relative to
/// `job_file`'s folder (for `geoloop new-scene` and the console's Save job).
pub fn job_file_of(job: &Job, job_file: &Path) -> JobFile {
    let folder = job_file.parent().unwrap_or(Path::new(""));
    let relative = |target: &Path| relative_path(target, folder);
    let arm = if RobotModel::builtin(&job.arm_name).is_ok() {
        job.arm_name.clone()
    } else {
        relative(&job.folder().join(&job.arm_name))
    };
    JobFile {
        arm: Some(arm),
        path: relative(&job.path_file),
        drawing: drawing_file(&job.drawing),
        strategy: job.strategy.map(|s| s.name().to_owned()),
        tool: ToolFile {
            tcp_in_flange_mm: job.tool.tcp_in_flange.into(),
            body_radius_mm: Some(job.tool.body_radius_mm),
            markers: job
                .tool
                .markers
                .iter()
                .map(|m| super::schema::MarkerFile {
                    id: m.id,
                    position_in_flange_mm: m.position_in_flange.coords.into(),
                    radius_mm: m.radius_mm,
                })
                .collect(),
        },
        start: StartFile {
            pixel: [job.start.pixel.x, job.start.pixel.y],
            direction_pixel: [job.start.direction_pixel.x, job.start.direction_pixel.y],
        },
        regions: job
            .regions
            .iter()
            .map(|r| RegionFile {
                camera: r.camera,
                polygon_px: r.polygon_px.iter().map(|p| [p.x, p.y]).collect(),
            })
            .collect(),
        calibration: job.calibration.as_ref().map(|cal| CalibrationFile {
            centre_in_base_mm: cal.centre_in_base.coords.into(),
            size_mm: cal.size_mm.into(),
            poses: cal.poses,
            estimate_distortion: (!cal.estimate_distortion).then_some(false),
        }),
        cameras: job
            .cameras
            .iter()
            .map(|lens| LensFile {
                width_px: lens.width_px,
                height_px: lens.height_px,
                focal_px: Some(lens.focal_px),
                fov_deg: None,
            })
            .collect(),
        outputs: OutputsFile {
            laser_dout: job.laser_dout,
            process_dout: Some(job.process_dout),
        },
        speeds: Some(SpeedsFile {
            approach_speed_mm_s: Some(job.speeds.approach_speed_mm_s),
            joint_speed_fraction: Some(job.speeds.joint_speed_fraction),
            max_tcp_speed_mm_s: Some(job.speeds.max_tcp_speed_mm_s),
        }),
        // The default model is left unwritten, so that a saved job follows the default.
        surface: (job.surface != FitChoice::Spline).then(|| SurfaceFile {
            model: job.surface.name().to_owned(),
            bandwidth_mm: job.surface.bandwidth_mm(),
        }),
        tolerance: (job.tolerance != Tolerance::default()).then_some(ToleranceFile {
            position_mm: Some(job.tolerance.position_mm),
            orientation_deg: Some(job.tolerance.orientation_deg),
        }),
        capture: (job.laser_frames != crate::maneuver::settings::DEFAULT_LASER_FRAMES).then_some(
            CaptureFile {
                laser_frames: Some(job.laser_frames),
            },
        ),
        scan: scan_file(&job.scan),
    }
}

/// `target` relative to `folder` where both are relative or both absolute (`..` as needed);
/// else `target` as it is.
pub fn relative_path(target: &Path, folder: &Path) -> String {
    use std::path::Component;
    fn normal(p: &Path) -> Vec<Component<'_>> {
        p.components()
            .filter(|c| !matches!(c, Component::CurDir))
            .collect()
    }
    let (t, f) = (normal(target), normal(folder));
    if target.is_absolute() != folder.is_absolute() || f.contains(&Component::ParentDir) {
        return target.display().to_string();
    }
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c.as_os_str());
    }
    out.display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_job_folder() {
        assert_eq!(
            relative_path(
                Path::new("scenes/paths/square30.toml"),
                Path::new("scenes/jobs")
            ),
            "../paths/square30.toml"
        );
        assert_eq!(
            relative_path(Path::new("a/b.toml"), Path::new("a")),
            "b.toml"
        );
        assert_eq!(relative_path(Path::new("./x/y"), Path::new("")), "x/y");
    }
}
