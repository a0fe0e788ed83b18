//! The correction's visits: the arm at each lifted pose of the path, and each camera's blob of
//! each marker there (the frame taken again at a shorter exposure where the part around the
//! markers shines as bright as they do).

use nalgebra::{Isometry3, Point2, Point3};

use crate::cell::{Active, Cell, CellSession, JointsRad};
use crate::maneuver::calibrate::{CameraView, MarkerPixels, assign_by_prediction_with, move_to};
use crate::maneuver::exposure::{
    ExpectedMarkers, MARKER_RING_BRIGHT_SHARE, bright_around_markers, marker_level_gray,
    shorten_exposure,
};
use crate::maneuver::settings::ManeuverSettings;
use crate::maneuver::{ManeuverError, ManeuverObserver, Step};
use crate::vision::{Blob, BlobDetector, Detection, identify_markers};

/// One visit: the path index, the nominal flange pose of the joints read back, and per camera
/// the blob of each marker (None: not found there).
/// A correction visit: the path index, the joints read back, the nominal flange pose, per camera
/// the blob of each marker (None: not found there) and the exposure scale it was taken at.
pub(super) type Observed = (
    usize,
    JointsRad,
    Isometry3<f64>,
    Vec<Vec<Option<Blob>>>,
    Vec<f64>,
);

/// The arm at every visit, each camera's blob of each marker there, and back home.
pub(super) fn observe_visits<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    views: &[CameraView],
    (targets, chosen): (&[JointsRad], &[usize]),
    home_rad: &JointsRad,
    observer: &mut dyn ManeuverObserver,
    scales: &mut [f64],
) -> Result<Vec<Observed>, ManeuverError> {
    let detector = BlobDetector::new(settings.marker_detector.clone()).map_err(|source| {
        ManeuverError::Detection {
            step: "local correction",
            camera: 0,
            source,
        }
    })?;
    let markers: Vec<Point3<f64>> = settings.marker_layout.positions_in_flange();
    let mut observed: Vec<Observed> = Vec::new();
    let mut current = session
        .read_joints()
        .map_err(ManeuverError::cell("local correction: read joints"))?;
    for (n, (target, &index)) in targets.iter().zip(chosen).enumerate() {
        move_to(
            session,
            settings,
            &current,
            target,
            "local correction: move",
        )?;
        current = session
            .read_joints()
            .map_err(ManeuverError::cell("local correction: read joints"))?;
        let base_from_flange = settings.arm.base_from_flange(&current);
        // Per camera, the blob of each marker (None: not found there).
        let mut marker_blobs: Vec<Vec<Option<Blob>>> = Vec::with_capacity(views.len());
        for (camera, view) in views.iter().enumerate() {
            let (detection, assigned) = find_markers(
                session,
                settings,
                &detector,
                (camera, view),
                &mut scales[camera],
                &base_from_flange,
                &markers,
            )?;
            marker_blobs.push(
                markers
                    .iter()
                    .map(|m| {
                        let (_, pixel) = assigned.iter().find(|(a, _)| (a - m).norm() < 1e-9)?;
                        detection
                            .blobs
                            .iter()
                            .find(|b| (b.centroid_px - pixel).norm() < 1e-9)
                            .copied()
                    })
                    .collect(),
            );
        }
        observed.push((
            index,
            current,
            base_from_flange,
            marker_blobs,
            scales.to_vec(),
        ));
        observer.progress(Step::Correct, n + 1, targets.len());
    }
    move_to(
        session,
        settings,
        &current,
        home_rad,
        "local correction: return home",
    )?;
    Ok(observed)
}

/// One camera's look at the markers in a correction visit: its blobs, and the markers assigned
/// to them by the pixels the view predicts (or identified from the blobs alone). Where the rings
/// around the expected markers reach the markers' gray level (the part behind them shines as
/// bright as they do: a marker seen over it is lost in it or its centroid pulled towards it),
/// the frame is taken again at a shorter exposure ([`shorten_exposure`]; `scale` keeps it for
/// the next visit).
fn find_markers<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    detector: &BlobDetector,
    (camera, view): (usize, &CameraView),
    scale: &mut f64,
    base_from_flange: &Isometry3<f64>,
    markers: &[Point3<f64>],
) -> Result<(Detection, MarkerPixels), ManeuverError> {
    const STEP: &str = "local correction: capture";
    let expected = ExpectedMarkers::new(view, &settings.marker_layout, base_from_flange);
    loop {
        let frame = session.capture(camera).map_err(ManeuverError::cell(STEP))?;
        let detection = detector
            .detect(&frame)
            .map_err(|source| ManeuverError::Detection {
                step: "local correction",
                camera,
                source,
            })?;
        let blobs: Vec<Point2<f64>> = detection.blobs.iter().map(|b| b.centroid_px).collect();
        let assigned = assign_by_prediction_with(
            &|p: &Point3<f64>| view.project(p),
            base_from_flange,
            &blobs,
            markers,
        )
        .or_else(|| {
            identify_markers(
                &settings.marker_layout,
                &detection.blobs,
                &settings.identification,
            )
            .ok()
            .map(|found| {
                found
                    .observations
                    .iter()
                    .map(|o| (o.marker_in_flange, o.pixel_px))
                    .collect()
            })
        })
        .unwrap_or_default();
        let ring = bright_around_markers(
            &frame,
            &expected,
            &detection.blobs,
            marker_level_gray(settings),
        );
        if ring > MARKER_RING_BRIGHT_SHARE && shorten_exposure(session, camera, scale, STEP)? {
            continue;
        }
        return Ok((detection, assigned));
    }
}
