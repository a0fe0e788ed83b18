//! The maneuver's settings, built from a [`Job`] alone: only what the user of a real cell knows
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
use crate::scene::{Job, Scene};
use crate::vision::{
    CameraRegion, DetectorSettings, FlatteningOptions, IdentificationSettings, Intrinsics,
    MarkerLayout, MatchOptions, Threshold,
};

/// Gray level above which a pixel belongs to a marker: between the brightest lit part and
/// the saturated, self-lit markers (255). A matte metal part's highlight under a lit
/// workshop reaches about 190 to 205 at the nominal exposure (issue 14: at 200 its pixels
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

use super::ManeuverError;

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
    /// overdetermined enough to tell a surface from noise and mismatched spots (issue 11: a
    /// sweep run fitted 7 spots and traced 6 mm off and 22 mm high, silently).
    pub min_spots: usize,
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
}

impl ManeuverSettings {
    /// Settings from a scene's job, loading its CAD path file.
    pub fn from_scene(scene: &Scene, strategy: Strategy) -> Result<Self, ManeuverError> {
        let cad = CadPath::load(&scene.job.path_file)?;
        Self::from_scene_with_cad(scene, cad, strategy)
    }

    /// Settings from a scene's job and an already loaded CAD path (for built-in scenes).
    pub fn from_scene_with_cad(
        scene: &Scene,
        cad: CadPath,
        strategy: Strategy,
    ) -> Result<Self, ManeuverError> {
        let mut settings = Self::from_job_with_cad(&scene.job, cad, strategy)?;
        settings.name = scene.file.display().to_string();
        Ok(settings)
    }

    /// Settings from a job, loading its CAD path file.
    pub fn from_job(job: &Job, strategy: Strategy) -> Result<Self, ManeuverError> {
        let cad = CadPath::load(&job.path_file)?;
        Self::from_job_with_cad(job, cad, strategy)
    }

    /// Settings from a job and an already loaded CAD path. A strategy that closes the path
    /// (`paper`, `balanced`) refuses a path that does not close in the plane, and a path or an
    /// approach faster than the job's `max_tcp_speed_mm_s` is refused, here, before the cell
    /// is touched.
    pub fn from_job_with_cad(
        job: &Job,
        cad: CadPath,
        strategy: Strategy,
    ) -> Result<Self, ManeuverError> {
        let name = job.file.display().to_string();
        cad.validate(&job.path_file.display().to_string())?;
        if strategy != Strategy::Naive {
            cad.check_closed()?;
        }
        let Some(cal) = &job.calibration else {
            return Err(ManeuverError::NoCalibrationRegion { scene: name });
        };
        check_speeds(job, &cad)?;
        let tool = job.tool.tool();
        let marker_layout = MarkerLayout::new(
            job.tool
                .markers
                .iter()
                .map(|m| crate::vision::Marker {
                    id: m.id,
                    position_in_flange: m.position_in_flange,
                    radius_mm: m.radius_mm,
                })
                .collect(),
        )
        .map_err(|source| ManeuverError::MarkerLayout { source })?;
        let mut regions: Vec<Option<CameraRegion>> = vec![None; job.cameras.len()];
        for (index, region) in job.regions.iter().enumerate() {
            let built = CameraRegion::new(region.polygon_px.clone()).map_err(|source| {
                ManeuverError::Region {
                    index,
                    camera: region.camera,
                    source,
                }
            })?;
            if let Some(slot) = regions.get_mut(region.camera) {
                *slot = Some(built);
            }
        }
        let intrinsics = job
            .cameras
            .iter()
            .map(|camera| Intrinsics {
                principal_point_px: Point2::new(
                    f64::from(camera.width_px) / 2.0,
                    f64::from(camera.height_px) / 2.0,
                ),
                focal_length_px: camera.focal_px,
                radial_k1: 0.0,
            })
            .collect();
        Ok(Self {
            name,
            arm: job.arm.geometry.clone(),
            limits: job.arm.limits.clone(),
            tool,
            marker_layout,
            cad,
            start_pixel: job.start.pixel,
            direction_pixel: job.start.direction_pixel,
            regions,
            intrinsics,
            view_model: ViewModel::Flattened,
            calibration: CalibrationRegion {
                centre_in_base: cal.centre_in_base,
                size_mm: cal.size_mm,
                poses: cal.poses,
                // The torch turned up to 30 degrees either way: the arm's wrist errors turn
                // with J6 and no view absorbs them (view RMS 0.15 px on sphere_square30 at 30
                // degrees, 0.2 at 90, 0.45 at 180). A camera left short of samples gets more
                // poses, turned 60 to 150 degrees ([`super::calibrate::turned_poses`]).
                max_yaw_rad: 30_f64.to_radians(),
                max_tilt_rad: 10_f64.to_radians(),
            },
            strategy,
            plan: PlanSettings::default(),
            // The job's `[surface]` model; by default the spline, not the leave-one-out race of
            // every model (auto): the race compares heights at the spots, and a narrow moving
            // fit wins it with a slope worse than the spline's (docs/accuracy.md, change 8).
            fit: job.surface,
            motion: MotionSettings {
                approach_speed_mm_s: job.speeds.approach_speed_mm_s,
                joint_speed_fraction: job.speeds.joint_speed_fraction,
                ..MotionSettings::default()
            },
            local_correction: Some(super::refine::LocalCorrection::default()),
            min_spots: MIN_SPOTS,
            // A round spot seen at `g` degrees from the surface images as an ellipse of
            // elongation 1 / sin(g): 1.6 at the shipped scenes' 40 to 50 degrees, and 2.6 at
            // the far rows of the grid on the R120 sphere seen from 40 degrees up (17 degrees
            // of surface tilt away from the camera): accepted up to 4 (14 degrees), where the
            // spot's minor axis is still a pixel or more across (3 px of area at least).
            // The spots are found in laser on minus laser off, whose noise is sqrt(2) times
            // one frame's: 6 / sqrt(2) of its sigma is the gray level 6 sigma of one frame
            // gave (a grazing spot's dim peak, at 15 to 20 gray, is kept as before).
            spot_detector: DetectorSettings {
                threshold: Threshold::Auto {
                    k_sigma: 6.0 / std::f64::consts::SQRT_2,
                    min_contrast_gray: 8.0,
                },
                max_elongation: MAX_SPOT_ELONGATION,
                min_area_px: 3,
                ..DetectorSettings::for_laser_spots()
            },
            // The markers are self-lit (LEDs): they saturate the sensor, while the parts are
            // diffuse and stay well below (the twin's brightest part, the sphere of albedo 0.7,
            // images at about 170 gray). A fixed level between the two finds every marker over
            // any part; the auto threshold, on 128 px background tiles, takes a bright plate
            // over the dark table for one large blob and loses the markers seen over it.
            marker_detector: DetectorSettings {
                threshold: Threshold::Fixed {
                    level_gray: MARKER_LEVEL_GRAY,
                },
                centroid_below_peak_gray: Some(MARKER_CENTROID_BELOW_PEAK_GRAY),
                ..DetectorSettings::for_markers()
            },
            // A near tie between two assignments is accepted here: the calibration reassigns
            // every pose by the pixels a first view predicts.
            identification: IdentificationSettings {
                ambiguity_ratio: 1.1,
                ..IdentificationSettings::default()
            },
            matching: MatchOptions {
                max_residual_px: 4.0,
                ..MatchOptions::default()
            },
            flattening: FlatteningOptions {
                radial_distortion: cal.estimate_distortion,
                ..FlatteningOptions::default()
            },
            tolerance: job.tolerance,
            force: false,
        })
    }
}

/// Refuses a CAD segment or an approach faster than the job's `max_tcp_speed_mm_s`.
fn check_speeds(job: &Job, cad: &CadPath) -> Result<(), ManeuverError> {
    let cap = job.speeds.max_tcp_speed_mm_s;
    let too_fast = |what: String, speed_mm_s: f64| ManeuverError::TooFast {
        what,
        speed_mm_s,
        cap_mm_s: cap,
    };
    if job.speeds.approach_speed_mm_s > cap {
        return Err(too_fast(
            "the approach".into(),
            job.speeds.approach_speed_mm_s,
        ));
    }
    if let Some((i, segment)) = cad
        .segments
        .iter()
        .enumerate()
        .find(|(_, segment)| segment.speed_mm_s > cap)
    {
        return Err(too_fast(
            format!("segment {} of {}", i + 1, job.path_file.display()),
            segment.speed_mm_s,
        ));
    }
    Ok(())
}
