//! The maneuver's settings, built from a job alone (`crate::scene::settings`, with the job
//! types): only what the user of a real cell knows
//! (DESIGN sections 1 and 9), so that the planner's blindness to the twin's truth is a fact of
//! the types. The nominal arm, the tool and its marker layout, the CAD path, the start
//! and direction pixels of camera 0 (the paper's GUI click, Fig. 6), the camera-space regions
//! (Fig. 5), the rough lens figures of each camera (focal length and image centre, for the
//! flattening correction of the orthographic model of eq 1, 2), the calibration work region and
//! the strategy. Never the workpiece pose, the camera poses or the true arm.

use nalgebra::{Point2, Point3, Vector3};

use crate::cad::CadPath;
use crate::plan::{PlanSettings, Strategy};
use crate::robot::{ArmGeometry, JointLimits, Tool};
use crate::vision::{
    CameraRegion, DetectorSettings, FlatteningOptions, IdentificationSettings, Intrinsics,
    MarkerLayout, MatchOptions,
};

/// Gray level above which a pixel belongs to a marker: between the brightest lit part and
/// the saturated, self-lit markers (255). A matte metal part's highlight under a lit
/// workshop reaches about 190 to 205 at the nominal exposure (at a level of 200 its pixels
/// merged with the markers seen over it, and a sphere's correction visits put the torch 3 mm
/// off); LED markers saturate at any exposure set for the part.
pub const MARKER_LEVEL_GRAY: u8 = 235;

/// A marker's centroid is weighted above its peak minus this many gray levels (245 for a
/// saturated LED): above the brightest lit part (190 to 205; the marker level is 235) and close
/// to the plateau, so that only the disk and its outermost edge weigh, not what lies behind it
/// (an edge pixel clears a floor f when the disk covers (f - b) / (255 - b) of it over a
/// background b: the closer f to the plateau, the less b moves the edge). Relative to the peak,
/// so that a marker that does not saturate (a dim LED, a short exposure) keeps its disk.
pub const MARKER_CENTROID_BELOW_PEAK_GRAY: f64 = 10.0;

/// Where the view calibration samples: the tool point visits `poses` poses in a box of the
/// base frame, torch pointing down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationRegion {
    pub centre_in_base: Point3<f64>,
    /// Box extent along base x, y, z, mm.
    pub size_mm: Vector3<f64>,
    /// Number of sample poses.
    pub poses: usize,
    /// Largest yaw of the torch about its axis across the poses, radians (the markers turn
    /// with it, so the samples span more of each image).
    pub max_yaw_rad: f64,
    /// Largest tilt of the torch from vertical, radians.
    pub max_tilt_rad: f64,
}

/// How the camera model is used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViewModel {
    /// The paper's orthographic model (eq 1, 2) on the raw pixels.
    Orthographic,
    /// The orthographic model on flattened pixels (perspective correction from the lens
    /// figures; [`crate::vision::flattening`]).
    Flattened,
}

/// Which surface model of eq 6 the maneuver fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FitChoice {
    /// One quadratic patch (the paper).
    Quadratic,
    /// A moving local quadratic with this Gaussian bandwidth, mm.
    Moving { bandwidth_mm: f64 },
    /// The single quadratic, the moving fit at the bandwidths
    /// [`super::fit::AUTO_BANDWIDTH_FACTORS`] makes of this one, and the spline: the smallest
    /// leave-one-out height error on the spots wins ([`super::fit::fit_surface`]). Heights only:
    /// the race cannot see what a model's slope costs the trace.
    Auto { bandwidth_mm: f64 },
    /// Eq 6 plus a penalised correction, its smoothing chosen by the spots' exact
    /// leave-one-out error and the one-standard-error rule ([`crate::surface::spline_fit`]):
    /// one family from the paper's single quadratic (strongest smoothing) to an interpolant.
    /// The default.
    Spline,
}

impl FitChoice {
    /// The name a job's `[surface] model` gives it.
    pub fn name(self) -> &'static str {
        match self {
            FitChoice::Spline => "spline",
            FitChoice::Quadratic => "quadratic",
            FitChoice::Moving { .. } => "moving",
            FitChoice::Auto { .. } => "auto",
        }
    }

    /// The bandwidth it carries, if any, mm.
    pub fn bandwidth_mm(self) -> Option<f64> {
        match self {
            FitChoice::Moving { bandwidth_mm } | FitChoice::Auto { bandwidth_mm } => {
                Some(bandwidth_mm)
            }
            FitChoice::Spline | FitChoice::Quadratic => None,
        }
    }
}

/// Moves outside the path: approach, retreat, calibration, return home.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSettings {
    /// Height of the approach and retreat points above the path's start and end, along the
    /// surface normal, mm.
    pub approach_height_mm: f64,
    /// Tool speed from the approach point down to the start and back up, mm/s.
    pub approach_speed_mm_s: f64,
    /// Fraction of each joint's speed limit used for free (joint) moves, 0..1.
    pub joint_speed_fraction: f64,
    /// Largest tool rotation rate along the path, rad/s (turns at corners).
    pub max_rotation_rad_s: f64,
    /// Shortest waypoint duration, s.
    pub min_duration_s: f64,
    /// Hold the torch's rotation about its axis fixed along the path (an axisymmetric torch)
    /// instead of turning its x axis with the direction of travel.
    pub fixed_tool_yaw: bool,
}

impl Default for MotionSettings {
    fn default() -> Self {
        Self {
            approach_height_mm: 40.0,
            approach_speed_mm_s: 40.0,
            joint_speed_fraction: 0.3,
            max_rotation_rad_s: 60_f64.to_radians(),
            min_duration_s: 0.01,
            fixed_tool_yaw: true,
        }
    }
}

/// Largest accepted elongation of a laser spot's blob (see the spot detector's settings).
pub const MAX_SPOT_ELONGATION: f64 = 4.0;

/// The laser frames averaged by default ([`ManeuverSettings::laser_frames`]).
pub const DEFAULT_LASER_FRAMES: usize = 4;

/// The default fewest located spots ([`ManeuverSettings::min_spots`]).
pub const MIN_SPOTS: usize = 12;

/// Everything the maneuver needs, and nothing a real cell's user would not know.
#[derive(Debug, Clone)]
pub struct ManeuverSettings {
    /// A short name for reports (the scene file).
    pub name: String,
    /// The arm's nominal geometry (the planner never sees the true one).
    pub arm: ArmGeometry,
    pub limits: JointLimits,
    /// The nominal tool: tool point frame (z along the torch) and markers.
    pub tool: Tool,
    pub marker_layout: MarkerLayout,
    pub cad: CadPath,
    /// Start and direction pixels in camera 0.
    pub start_pixel: Point2<f64>,
    pub direction_pixel: Point2<f64>,
    /// One optional camera-space region per camera (spots outside are ignored).
    pub regions: Vec<Option<CameraRegion>>,
    /// Rough lens figures per camera (flattening).
    pub intrinsics: Vec<Intrinsics>,
    pub view_model: ViewModel,
    pub calibration: CalibrationRegion,
    pub strategy: Strategy,
    pub plan: PlanSettings,
    pub fit: FitChoice,
    pub motion: MotionSettings,
    /// Local correction of the mapped path from marker views at its own poses (`None`: off).
    pub local_correction: Option<super::refine::LocalCorrection>,
    /// Fewest located spots accepted: twice the six coefficients of eq 6, so that the fit is
    /// overdetermined enough to tell a surface from noise and mismatched spots (a
    /// sweep run fitted 7 spots and traced 6 mm off and 22 mm high, silently).
    pub min_spots: usize,
    /// Frames taken per camera with the laser on, and as many with it off, averaged before the
    /// spots are found (the job's `[capture] laser_frames`): the sensor's noise on the spots'
    /// centres falls by the square root of their number.
    pub laser_frames: usize,
    pub spot_detector: DetectorSettings,
    pub marker_detector: DetectorSettings,
    pub identification: IdentificationSettings,
    pub matching: MatchOptions,
    pub flattening: FlatteningOptions,
    /// What the run must hold (the job's `[tolerance]`): beyond it the run stops before the
    /// torch ([`super::assess`]).
    pub tolerance: super::assess::Tolerance,
    /// Trace even when the prediction exceeds the tolerance (`--force`; the report says so).
    pub force: bool,
    /// Where the laser head sits (the job's `[scan]`): a fixed head gives one patch, a
    /// tool-mounted one patches along the outline ([`super::scan`]).
    pub scan: super::scan::ScanSpec,
}
