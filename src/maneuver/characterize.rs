//! Surface characterization (paper section III): laser on through the cell's digital output,
//! one frame per camera, laser off; spots detected in every frame and restricted to the
//! camera's region (Fig. 5); then, once the views are known, spots matched across cameras and
//! each located in the base frame by the linear least squares of eq 3 (matched and located on
//! flattened pixels for flattened views).

use nalgebra::{Point2, Point3};

use crate::cell::{Active, Cell, CellSession, Frame};
use crate::vision::{
    Blob, BlobDetector, Detection, FlattenedView, locate_flattened, match_spots,
    match_spots_flattened,
};

use super::calibrate::CameraView;
use super::settings::ManeuverSettings;
use super::{ManeuverError, ManeuverObserver, Step};

/// Largest eq 3 residual of a located spot, px (a mismatched pair fits far worse).
pub const MAX_SPOT_RESIDUAL_PX: f64 = 1.5;

/// A located spot whose eq 3 residual exceeds this many times the median of all spots'
/// residuals (and [`OUTLIER_FLOOR_PX`]) is dropped as a mismatch.
pub const OUTLIER_RESIDUAL_FACTOR: f64 = 5.0;

/// Residuals below this never count as outliers, px (centroid noise).
pub const OUTLIER_FLOOR_PX: f64 = 0.25;

/// Drops the spots whose residual stands far above the others': a pair of blobs that are not
/// one spot (a lattice coordinate walked wrong at the grid's edge) can pass the matching gate
/// with a residual ten times the true pairs' and lands millimetres off the surface (issue 11:
/// one such spot, 0.62 px against a median of 0.04 px, put 5.5 mm of error into the fit and
/// 1.5 mm of height error into the trace).
fn drop_residual_outliers(spots: &mut Vec<LocatedSpot>) {
    let mut residuals: Vec<f64> = spots.iter().map(|s| s.residual_px).collect();
    if residuals.len() < 4 {
        return;
    }
    residuals.sort_by(f64::total_cmp);
    let median = residuals[residuals.len() / 2];
    let limit = (OUTLIER_RESIDUAL_FACTOR * median).max(OUTLIER_FLOOR_PX);
    spots.retain(|s| s.residual_px <= limit);
}

/// The laser frames and what was detected in them.
#[derive(Debug, Clone)]
pub struct SpotFrames {
    pub frames: Vec<Frame>,
    pub detections: Vec<Detection>,
    /// Per camera, the blobs inside its region (all blobs where it has none).
    pub in_region: Vec<Vec<Blob>>,
}

/// One located laser spot.
#[derive(Debug, Clone, PartialEq)]
pub struct LocatedSpot {
    /// Eq 3, base frame, mm.
    pub point_in_base: Point3<f64>,
    /// Eq 3 residual, px.
    pub residual_px: f64,
    /// Its raw pixel in each camera (`None`: not matched there).
    pub pixels: Vec<Option<Point2<f64>>>,
}

/// Laser on, capture every camera, laser off (also when a capture fails), detect, restrict.
pub fn capture_spots<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    observer: &mut dyn ManeuverObserver,
) -> Result<SpotFrames, ManeuverError> {
    let cameras = session.describe().camera_sizes_px.len();
    let detector = BlobDetector::new(settings.spot_detector.clone()).map_err(|source| {
        ManeuverError::Detection {
            step: "characterization",
            camera: 0,
            source,
        }
    })?;
    session
        .set_laser(true)
        .map_err(ManeuverError::cell("characterization: laser on"))?;
    let captured: Result<Vec<Frame>, _> = (0..cameras)
        .map(|camera| {
            let frame = session.capture(camera);
            observer.progress(Step::CaptureSpots, camera + 1, cameras);
            frame
        })
        .collect();
    let off = session.set_laser(false);
    let frames = captured.map_err(ManeuverError::cell("characterization: capture"))?;
    off.map_err(ManeuverError::cell("characterization: laser off"))?;
    let mut detections = Vec::with_capacity(cameras);
    let mut in_region = Vec::with_capacity(cameras);
    for (camera, frame) in frames.iter().enumerate() {
        let detection = detector
            .detect(frame)
            .map_err(|source| ManeuverError::Detection {
                step: "characterization",
                camera,
                source,
            })?;
        let kept = match settings.regions.get(camera).and_then(Option::as_ref) {
            Some(region) => region.filter_blobs(&detection.blobs).0,
            None => detection.blobs.clone(),
        };
        observer.spot_frame(camera, frame, &detection, &kept);
        detections.push(detection);
        in_region.push(kept);
    }
    Ok(SpotFrames {
        frames,
        detections,
        in_region,
    })
}

fn per_camera_counts(frames: &SpotFrames) -> String {
    frames
        .in_region
        .iter()
        .zip(&frames.detections)
        .enumerate()
        .map(|(camera, (kept, all))| {
            format!(
                ", camera {camera}: {} in its region of {} detected",
                kept.len(),
                all.blobs.len()
            )
        })
        .collect()
}

/// Refuse, before any motion, a region that holds fewer than `needed` spots in some camera.
pub fn check_region_counts(frames: &SpotFrames, needed: usize) -> Result<(), ManeuverError> {
    let fewest = frames.in_region.iter().map(Vec::len).min().unwrap_or(0);
    if fewest < needed {
        return Err(ManeuverError::TooFewSpots {
            stage: "characterization (spots inside the camera-space regions)",
            found: fewest,
            needed,
            per_camera: per_camera_counts(frames),
        });
    }
    Ok(())
}

/// Match the in-region spots across cameras and locate each one (eq 3).
pub fn locate_spots(
    frames: &SpotFrames,
    views: &[CameraView],
    settings: &ManeuverSettings,
) -> Result<Vec<LocatedSpot>, ManeuverError> {
    let pixels: Vec<Vec<Point2<f64>>> = frames
        .in_region
        .iter()
        .map(|blobs| blobs.iter().map(|b| b.centroid_px).collect())
        .collect();
    let slices: Vec<&[Point2<f64>]> = pixels.iter().map(Vec::as_slice).collect();
    // Flattened views are matched on flattened pixels (each pairing flattened at its located
    // point's depth): their C1..C6 describe flattened, not raw, pixels.
    let flattened: Option<Vec<FlattenedView>> = views
        .iter()
        .map(|view| match view {
            CameraView::Flattened(view) => Some(*view),
            CameraView::Orthographic(_) => None,
        })
        .collect();
    let report = match &flattened {
        Some(flattened) => {
            match_spots_flattened(&slices, flattened, &settings.matching, &settings.flattening)?
        }
        None => {
            let params: Vec<_> = views.iter().map(|v| *v.params()).collect();
            match_spots(&slices, &params, &settings.matching)?
        }
    };
    let mut spots = Vec::with_capacity(report.spots.len());
    for matched in &report.spots {
        let seen: Vec<(usize, Point2<f64>)> = matched
            .blob_in_camera
            .iter()
            .enumerate()
            .filter_map(|(camera, blob)| blob.map(|b| (camera, pixels[camera][b])))
            .collect();
        let located = match views.first() {
            Some(CameraView::Flattened(_)) => {
                let flat: Vec<_> = seen
                    .iter()
                    .filter_map(|(camera, _)| match &views[*camera] {
                        CameraView::Flattened(view) => Some(*view),
                        CameraView::Orthographic(_) => None,
                    })
                    .collect();
                let raw: Vec<Point2<f64>> = seen.iter().map(|(_, p)| *p).collect();
                match locate_flattened(&flat, &raw, &settings.flattening) {
                    Ok(location) => (location.point_in_base, location.residual_px),
                    Err(_) => continue,
                }
            }
            _ => (matched.point_in_base, matched.residual_px),
        };
        if located.1.is_nan() || located.1 > MAX_SPOT_RESIDUAL_PX {
            continue;
        }
        let mut spot_pixels = vec![None; views.len()];
        for (camera, pixel) in &seen {
            spot_pixels[*camera] = Some(*pixel);
        }
        spots.push(LocatedSpot {
            point_in_base: located.0,
            residual_px: located.1,
            pixels: spot_pixels,
        });
    }
    drop_residual_outliers(&mut spots);
    if spots.len() < settings.min_spots {
        return Err(ManeuverError::TooFewSpots {
            stage: "characterization (spots matched across cameras and located)",
            found: spots.len(),
            needed: settings.min_spots,
            per_camera: per_camera_counts(frames),
        });
    }
    Ok(spots)
}
