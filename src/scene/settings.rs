//! The maneuver's settings built from a job ([`crate::maneuver::ManeuverSettings`]): only what
//! the user of a real cell knows (DESIGN sections 1 and 9). The settings' types live with the
//! maneuver, which reads nothing else; their construction lives here, with the job it reads,
//! so that the maneuver knows nothing of the job's files or of the twin's scene.

// The maneuver's error carries the failing pose by value; it is made once per run.
#![allow(clippy::result_large_err)]

use crate::cad::CadPath;
use crate::maneuver::ManeuverError;
use crate::maneuver::settings::*;
use crate::plan::{PlanSettings, Strategy};

use crate::vision::{
    CameraRegion, DetectorSettings, FlatteningOptions, IdentificationSettings, Intrinsics,
    MarkerLayout, MatchOptions, Threshold,
};
use nalgebra::Point2;

use super::{Job, Scene};

impl ManeuverSettings {
    /// Settings from a scene's job, loading its CAD path file.
    pub fn from_scene(scene: &Scene, strategy: Strategy) -> Result<Self, ManeuverError> {
        let cad = scene.job.load_path()?;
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
        let cad = job.load_path()?;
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
        let marker_layout = marker_layout(job)?;
        let regions = regions(job)?;
        let intrinsics = intrinsics(job);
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
            local_correction: Some(crate::maneuver::refine::LocalCorrection::default()),
            min_spots: MIN_SPOTS,
            laser_frames: job.laser_frames,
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
                centroid_method: crate::vision::blob::CentroidMethod::GaussianFit,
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
            scan: job.scan,
        })
    }
}

/// The job's tool markers as the vision side's layout.
fn marker_layout(job: &Job) -> Result<MarkerLayout, ManeuverError> {
    MarkerLayout::new(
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
    .map_err(|source| ManeuverError::MarkerLayout { source })
}

/// Per camera, the job's camera-space region (`None` where it draws none).
fn regions(job: &Job) -> Result<Vec<Option<CameraRegion>>, ManeuverError> {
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
    Ok(regions)
}

/// Per camera, the rough lens figures the user knows: the focal length, the principal point at
/// the image centre, no distortion (the views estimate its radial term).
fn intrinsics(job: &Job) -> Vec<Intrinsics> {
    job.cameras
        .iter()
        .map(|camera| Intrinsics {
            principal_point_px: Point2::new(
                f64::from(camera.width_px) / 2.0,
                f64::from(camera.height_px) / 2.0,
            ),
            focal_length_px: camera.focal_px,
            radial_k1: 0.0,
        })
        .collect()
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
