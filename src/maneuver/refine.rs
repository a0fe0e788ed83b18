//! Local correction of the path (camera-space manipulation's "skewing" towards the maneuver's
//! own configurations; the paper's eq 1, 2 views, its ref. \[6\]). One set of views per camera
//! absorbs one average map between the nominal kinematics and camera space, but the arm's
//! geometric errors move the tool point by amounts that change with the wrist's configuration
//! along the path (on the twin, 0.35 mm over the 30 mm square with the errors doubled). So,
//! after the mapping, the arm visits poses of the mapped path lifted a few mm off the surface,
//! process off; the cameras see the markers; each marker is located by eq 3 with the calibrated
//! views, and its offset from the nominal forward kinematics of the joints read back is the
//! local error the views did not absorb. The markers' offsets are carried to the tool point
//! by the linear map their spread shows (`tool_offset`). Every path pose is shifted by the
//! negative of the offset interpolated along the path (arc length, nominal only), so that the
//! tool point lands where camera space puts the path. Only images and the nominal kinematics
//! are used.

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Translation3, Vector3};

use crate::cell::{Active, Cell, CellSession, JointsRad};
use crate::plan::ToolPose;
use crate::vision::{Blob, BlobDetector, ViewParams, identify_markers, locate, locate_flattened};

use super::calibrate::{CameraView, MarkerPose, assign_by_prediction_with, move_to};
use super::exposure::{ExpectedMarkers, MARKER_RING_BRIGHT_SHARE, bright_around_markers};
use super::ideal::StageTruth;
use super::motion::{solve_tool_pose, with_fixed_yaw};
use super::settings::ManeuverSettings;
use super::{ManeuverError, ManeuverObserver, Step};

/// Largest elongation of a marker blob used (a whole one is round: 1.0 to 1.1 on the twin; a
/// cut one 1.15 and more).
pub const MAX_MARKER_ELONGATION: f64 = 1.12;

/// Smallest area of a marker blob used, as a fraction of that marker's largest blob in that
/// camera over the visits.
pub const MIN_MARKER_AREA_FRACTION: f64 = 0.7;

/// One visit: the path index, the nominal flange pose of the joints read back, and per camera
/// the blob of each marker (None: not found there).
/// A correction visit: the path index, the joints read back, the nominal flange pose, per camera
/// the blob of each marker (None: not found there) and the exposure scale it was taken at.
type Observed = (
    usize,
    JointsRad,
    Isometry3<f64>,
    Vec<Vec<Option<Blob>>>,
    Vec<f64>,
);

/// How the path is corrected locally.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalCorrection {
    /// Arc length between the visited path poses, mm (the first and last are always visited).
    pub spacing_mm: f64,
    /// Height of the visited poses above the path, along the tool axis, mm.
    pub lift_mm: f64,
}

impl Default for LocalCorrection {
    fn default() -> Self {
        Self {
            spacing_mm: 5.0,
            lift_mm: 3.0,
        }
    }
}

/// Gaussian width of the smoothing of the visits' offsets along the path, as a multiple of
/// the visits' spacing. The arm's errors change smoothly with its pose along the path, while
/// each visit's offset carries the markers' location noise (on sphere_square60, 0.15 mm of
/// trace error with a perfect arm and only the views measured): a locally weighted line
/// through the neighbouring visits keeps the first and averages the second.
pub const CORRECTION_SMOOTHING: f64 = 1.5;

/// A path whose last pose lies this close to its first is closed, mm.
pub const CLOSED_PATH_MM: f64 = 0.5;

/// The offsets measured at the visited poses.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCorrection {
    /// Arc length of each visited pose along the path, mm.
    pub visited_s_mm: Vec<f64>,
    /// The tool point's offset (camera space minus nominal FK), base frame, mm, per visit:
    /// the markers' offset, smoothed, plus `tool_offset_in_base`.
    pub offsets_in_base: Vec<Vector3<f64>>,
    /// Each visit's offset as measured, before the smoothing along the path (plus
    /// `tool_offset_in_base`), base frame, mm: its scatter about `offsets_in_base` is the
    /// markers' location noise at the path's poses.
    pub measured_offsets_in_base: Vec<Vector3<f64>>,
    /// A closed path's two end visits' offsets apart, mm (0 for an open one): what the
    /// correction spreads along the path.
    pub closure_mismatch_mm: f64,
    /// The poses visited, and those of them dropped because fewer than two markers were
    /// located there (the offsets are interpolated across them).
    pub visits: usize,
    pub visits_dropped: usize,
    /// Per camera, the exposure the last visit's marker frames were taken at, relative to the
    /// cell's own (below the calibration's where the part around the markers shone as bright
    /// as they do).
    pub marker_exposure_scales: Vec<f64>,
    /// What the markers' layout adds at the tool point (`tool_offset`), base frame, mm.
    pub tool_offset_in_base: Vector3<f64>,
    /// The corrected tool poses (same order as the input).
    pub tool_poses: Vec<ToolPose>,
}

/// The pose `height_mm` above `pose` along its tool axis (tool z points into the surface).
fn raised(pose: &Isometry3<f64>, height_mm: f64) -> Isometry3<f64> {
    let up = pose.rotation * -Vector3::z();
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + up * height_mm),
        pose.rotation,
    )
}

/// Offset at arc length `s_mm`, linear between the visits (held beyond the ends).
fn interpolate(visited_s_mm: &[f64], offsets: &[Vector3<f64>], s_mm: f64) -> Vector3<f64> {
    match visited_s_mm.iter().position(|&v| v >= s_mm) {
        None => offsets.last().copied().unwrap_or_else(Vector3::zeros),
        Some(0) => offsets[0],
        Some(k) => {
            let (s0, s1) = (visited_s_mm[k - 1], visited_s_mm[k]);
            let t = if s1 > s0 {
                (s_mm - s0) / (s1 - s0)
            } else {
                1.0
            };
            offsets[k - 1] * (1.0 - t) + offsets[k] * t
        }
    }
}

/// What the correction sees the markers with: the calibrated views, and the truth that
/// replaces the marker pixels when the error budget makes the views ideal ([`NoTruth`]:
/// none).
///
/// [`NoTruth`]: super::ideal::NoTruth
#[derive(Clone, Copy)]
pub struct Sight<'a> {
    pub views: &'a [CameraView],
    /// The calibration's poses and what they showed of the markers.
    pub marker_poses: &'a [MarkerPose],
    /// Per camera, the exposure the calibration's marker frames were taken at (the visits start
    /// there and shorten further where a frame still saturates).
    pub marker_exposure_scales: &'a [f64],
    pub truth: &'a dyn StageTruth,
}

/// A calibration pose joins the visits in the estimate of the markers' pattern when its flange
/// is turned less than this from the first visit's (the pattern turns with the flange; the
/// turned poses of a camera short of samples do not join).
pub const POOLED_POSE_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// Visit poses of the path, measure the markers' local offsets, return home, and shift every
/// tool pose by the negative interpolated offset. Poses where fewer than two markers are
/// located give no offset; with none at all the path is returned unchanged.
pub fn correct_path<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    correction: &LocalCorrection,
    sight: Sight<'_>,
    home_rad: &JointsRad,
    tool_poses: &[ToolPose],
    observer: &mut dyn ManeuverObserver,
) -> Result<PathCorrection, ManeuverError> {
    let Sight {
        views,
        marker_poses,
        marker_exposure_scales,
        truth,
    } = sight;
    let mut scales: Vec<f64> = (0..views.len())
        .map(|camera| marker_exposure_scales.get(camera).copied().unwrap_or(1.0))
        .collect();
    for (camera, &scale) in scales.iter().enumerate() {
        if scale != 1.0 {
            session
                .set_exposure_scale(camera, scale)
                .map_err(ManeuverError::cell("local correction: exposure"))?;
        }
    }
    let visited = visit_and_correct(
        session,
        settings,
        correction,
        (views, marker_poses, truth),
        home_rad,
        tool_poses,
        observer,
        &mut scales,
    );
    let restored =
        super::exposure::restore_exposures(session, &scales, "local correction: exposure");
    let mut corrected = visited?;
    restored?;
    corrected.marker_exposure_scales = scales;
    Ok(corrected)
}

/// The views, the calibration's marker poses and the truth the correction sees with.
type SightParts<'a> = (&'a [CameraView], &'a [MarkerPose], &'a dyn StageTruth);

/// [`correct_path`] with each camera's marker exposure in `scales` (set on the cell): the
/// visits chosen along the path and solved, visited and seen, their markers' offsets measured,
/// and the path shifted by them.
#[allow(clippy::too_many_arguments)]
fn visit_and_correct<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    correction: &LocalCorrection,
    (views, marker_poses, truth): SightParts<'_>,
    home_rad: &JointsRad,
    tool_poses: &[ToolPose],
    observer: &mut dyn ManeuverObserver,
    scales: &mut [f64],
) -> Result<PathCorrection, ManeuverError> {
    let s_mm = arc_lengths_mm(tool_poses);
    let spacing = correction.spacing_mm.max(0.1);
    let chosen = visit_indices(&s_mm, spacing);
    let targets = visit_targets(settings, correction, tool_poses, &chosen, home_rad)?;
    let markers: Vec<Point3<f64>> = settings.marker_layout.positions_in_flange();
    let observed = observe_visits(
        session,
        settings,
        views,
        (&targets, &chosen),
        home_rad,
        observer,
        scales,
    )?;
    let measured = measure_offsets(&observed, views, settings, &markers, truth, &s_mm);
    Ok(corrected_path(
        measured,
        pooled_rows(&observed, marker_poses, views, settings, &markers),
        settings,
        &markers,
        tool_poses,
        (&s_mm, spacing),
        observed.len(),
    ))
}

/// Each tool pose's arc length along the path from the first, mm.
fn arc_lengths_mm(tool_poses: &[ToolPose]) -> Vec<f64> {
    let mut s_mm = Vec::with_capacity(tool_poses.len());
    let mut total = 0.0;
    for (index, pose) in tool_poses.iter().enumerate() {
        if index > 0 {
            total += (pose.base_from_tcp.translation.vector
                - tool_poses[index - 1].base_from_tcp.translation.vector)
                .norm();
        }
        s_mm.push(total);
    }
    s_mm
}

/// The poses visited: the first, each one at least `spacing_mm` of arc past the one before,
/// and the last.
fn visit_indices(s_mm: &[f64], spacing_mm: f64) -> Vec<usize> {
    let mut chosen: Vec<usize> = Vec::new();
    for (index, &s) in s_mm.iter().enumerate() {
        let next = chosen.last().map_or(0.0, |&k| s_mm[k] + spacing_mm);
        if chosen.is_empty() || s >= next {
            chosen.push(index);
        }
    }
    if let Some(&last) = chosen.last()
        && last + 1 < s_mm.len()
    {
        chosen.push(s_mm.len() - 1);
    }
    chosen
}

/// The joints of every visit, the poses as the path will be executed (fixed yaw) and lifted,
/// each solved from the one before (the first from home): all solved before the arm moves.
fn visit_targets(
    settings: &ManeuverSettings,
    correction: &LocalCorrection,
    tool_poses: &[ToolPose],
    chosen: &[usize],
    home_rad: &JointsRad,
) -> Result<Vec<JointsRad>, ManeuverError> {
    let executed = if settings.motion.fixed_tool_yaw {
        with_fixed_yaw(tool_poses)
    } else {
        tool_poses.to_vec()
    };
    let mut targets = Vec::with_capacity(chosen.len());
    let mut previous = *home_rad;
    for (n, &index) in chosen.iter().enumerate() {
        let pose = raised(&executed[index].base_from_tcp, correction.lift_mm);
        let joints = solve_tool_pose(
            &settings.arm,
            &settings.tool,
            &settings.limits,
            &pose,
            &previous,
            || format!("local correction pose {} of {}", n + 1, chosen.len()),
        )?;
        targets.push(joints);
        previous = joints;
    }
    Ok(targets)
}

/// The arm at every visit, each camera's blob of each marker there, and back home.
fn observe_visits<B: Cell>(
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

/// What the visits measured: the arc length of each visit that located two markers or more,
/// its markers' offsets (located minus nominal, mm; None where not located), and the count of
/// the others.
struct Measured {
    visited_s_mm: Vec<f64>,
    marker_offsets: Vec<Vec<Option<Vector3<f64>>>>,
    visits_dropped: usize,
}

/// The markers' offsets at every visit, from their whole blobs. A marker partly hidden (by the
/// torch or the part) gives a cut, elongated, smaller blob whose centroid is off: only whole
/// blobs are used, whole against the largest blob of the marker in the camera at the same
/// exposure (a shorter one images a smaller disk).
fn measure_offsets(
    observed: &[Observed],
    views: &[CameraView],
    settings: &ManeuverSettings,
    markers: &[Point3<f64>],
    truth: &dyn StageTruth,
    s_mm: &[f64],
) -> Measured {
    let mut largest_px: std::collections::BTreeMap<(usize, usize, u64), u32> = Default::default();
    for (_, _, _, blobs, exposures) in observed {
        for (camera, per_marker) in blobs.iter().enumerate() {
            for (k, blob) in per_marker.iter().enumerate() {
                if let Some(blob) = blob {
                    let largest = largest_px
                        .entry((camera, k, exposures[camera].to_bits()))
                        .or_default();
                    *largest = (*largest).max(blob.area_px);
                }
            }
        }
    }
    let whole = |camera: usize, k: usize, exposure: f64, blob: &Blob| {
        let largest = largest_px
            .get(&(camera, k, exposure.to_bits()))
            .copied()
            .unwrap_or(0);
        blob.elongation <= MAX_MARKER_ELONGATION
            && f64::from(blob.area_px) >= MIN_MARKER_AREA_FRACTION * f64::from(largest)
    };
    let mut measured = Measured {
        visited_s_mm: Vec::new(),
        marker_offsets: Vec::new(),
        visits_dropped: 0,
    };
    for (index, joints_rad, base_from_flange, blobs, exposures) in observed {
        let per_marker = offsets_row(views, settings, markers, base_from_flange, |camera, k| {
            blobs[camera][k]
                .filter(|blob| whole(camera, k, exposures[camera], blob))
                .map(|blob| {
                    truth
                        .marker_pixel(camera, joints_rad, &markers[k])
                        .unwrap_or(blob.centroid_px)
                })
        });
        let per_marker = without_outliers(per_marker);
        if per_marker.iter().flatten().count() >= 2 {
            measured.visited_s_mm.push(s_mm[*index]);
            measured.marker_offsets.push(per_marker);
        } else {
            measured.visits_dropped += 1;
        }
    }
    measured
}

/// The calibration's poses near the path's orientation measure the same pattern of the
/// markers' offsets (their biases): with them the biases carry about half the noise. Their
/// rows of marker offsets, as [`measure_offsets`] gives the visits'.
fn pooled_rows(
    observed: &[Observed],
    marker_poses: &[MarkerPose],
    views: &[CameraView],
    settings: &ManeuverSettings,
    markers: &[Point3<f64>],
) -> Vec<Vec<Option<Vector3<f64>>>> {
    let Some((_, _, reference, _, _)) = observed.first() else {
        return Vec::new();
    };
    marker_poses
        .iter()
        .filter(|pose| {
            pose.base_from_flange.rotation.angle_to(&reference.rotation) <= POOLED_POSE_TURN_RAD
        })
        .map(|pose| {
            offsets_row(
                views,
                settings,
                markers,
                &pose.base_from_flange,
                |camera, k| pose.pixels.get(camera)?.get(k).copied().flatten(),
            )
        })
        .filter(|row| row.iter().flatten().count() >= 2)
        .collect()
}

/// The tool poses shifted by the offsets the visits measured: each visit's offset (its
/// markers' common part), carried to the tool point, smoothed along the path, interpolated
/// between visits, and made one at a closed path's start and end.
fn corrected_path(
    measured: Measured,
    pooled: Vec<Vec<Option<Vector3<f64>>>>,
    settings: &ManeuverSettings,
    markers: &[Point3<f64>],
    tool_poses: &[ToolPose],
    (s_mm, spacing): (&[f64], f64),
    visits: usize,
) -> PathCorrection {
    let Measured {
        visited_s_mm,
        mut marker_offsets,
        visits_dropped,
    } = measured;
    let total = s_mm.last().copied().unwrap_or(0.0);
    let path_rows = marker_offsets.len();
    marker_offsets.extend(pooled);
    let (mut per_visit, biases) = visit_offsets(&marker_offsets, markers.len());
    // The visits' offsets hold at the markers' centroid; the tool point lies tens of mm
    // beyond it along the torch, where the views' frame is carried by their linear part.
    let tool_offset_in_base = tool_offset(
        &marker_offsets,
        &per_visit,
        &biases,
        markers,
        &Point3::from(settings.tool.flange_from_tcp.translation.vector),
    );
    per_visit.truncate(path_rows);
    let mut offsets = smooth_offsets(&visited_s_mm, &per_visit, CORRECTION_SMOOTHING * spacing);
    for offset in &mut offsets {
        *offset += tool_offset_in_base;
    }
    // A closed path starts and ends on one point, so it gets one offset there: the mean of the
    // two ends' offsets, the difference spread linearly along the path. (The two visits see
    // the torch turned differently, and their offsets differ by the location's own error: up
    // to 0.9 mm of closure gap with two cameras 70 degrees up, 60 degrees apart.)
    let closes = match (tool_poses.first(), tool_poses.last()) {
        (Some(first), Some(last)) => {
            (last.base_from_tcp.translation.vector - first.base_from_tcp.translation.vector).norm()
                <= CLOSED_PATH_MM
        }
        _ => false,
    };
    let (start_fix, end_fix, closure_mismatch_mm) = if closes && !offsets.is_empty() {
        let at_start = interpolate(&visited_s_mm, &offsets, 0.0);
        let at_end = interpolate(&visited_s_mm, &offsets, total);
        let mean = 0.5 * (at_start + at_end);
        (mean - at_start, mean - at_end, (at_end - at_start).norm())
    } else {
        (Vector3::zeros(), Vector3::zeros(), 0.0)
    };
    let measured_offsets_in_base = per_visit.iter().map(|o| o + tool_offset_in_base).collect();
    let corrected = tool_poses
        .iter()
        .zip(s_mm)
        .map(|(pose, &s)| {
            if offsets.is_empty() {
                return *pose;
            }
            let along = if total > 0.0 { s / total } else { 0.0 };
            let offset = interpolate(&visited_s_mm, &offsets, s)
                + start_fix * (1.0 - along)
                + end_fix * along;
            let mut out = *pose;
            out.base_from_tcp.translation.vector -= offset;
            out
        })
        .collect();
    PathCorrection {
        visited_s_mm,
        offsets_in_base: offsets,
        measured_offsets_in_base,
        closure_mismatch_mm,
        visits,
        visits_dropped,
        marker_exposure_scales: Vec::new(),
        tool_offset_in_base,
        tool_poses: corrected,
    }
}

/// One camera's look at the markers in a correction visit: its blobs, and the markers assigned
/// to them by the pixels the view predicts (or identified from the blobs alone). Where the rings
/// around the expected markers reach the markers' gray level (the part behind them shines as
/// bright as they do: a marker seen over it is lost in it or its centroid pulled towards it),
/// the frame is taken again at a shorter exposure ([`super::exposure::shorten_exposure`];
/// `scale` keeps it for the next visit).
fn find_markers<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    detector: &BlobDetector,
    (camera, view): (usize, &CameraView),
    scale: &mut f64,
    base_from_flange: &Isometry3<f64>,
    markers: &[Point3<f64>],
) -> Result<(crate::vision::Detection, super::calibrate::MarkerPixels), ManeuverError> {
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
            super::exposure::marker_level_gray(settings),
        );
        if ring > MARKER_RING_BRIGHT_SHARE
            && super::exposure::shorten_exposure(session, camera, scale, STEP)?
        {
            continue;
        }
        return Ok((detection, assigned));
    }
}

/// The offsets smoothed along the path: at each visit, the value at its arc length of a line
/// fitted by least squares to every visit's offset, weighted by a Gaussian of width
/// `sigma_mm` in arc length (a line, so that the first and last visits are not pulled
/// inward). With `sigma_mm` at 0 or fewer than three visits the offsets are returned as they
/// are.
fn smooth_offsets(s_mm: &[f64], offsets: &[Vector3<f64>], sigma_mm: f64) -> Vec<Vector3<f64>> {
    if sigma_mm <= 0.0 || offsets.len() < 3 {
        return offsets.to_vec();
    }
    s_mm.iter()
        .enumerate()
        .map(|(i, &at)| {
            let (mut sw, mut sx, mut sxx) = (0.0, 0.0, 0.0);
            let (mut sy, mut sxy) = (Vector3::zeros(), Vector3::zeros());
            for (&s, offset) in s_mm.iter().zip(offsets) {
                let x = s - at;
                let w = (-0.5 * (x / sigma_mm).powi(2)).exp();
                sw += w;
                sx += w * x;
                sxx += w * x * x;
                sy += offset * w;
                sxy += offset * (w * x);
            }
            let det = sw * sxx - sx * sx;
            if det.abs() < 1e-12 * sw * sw.max(1.0) {
                return offsets[i];
            }
            // The line's value at x = 0.
            (sy * sxx - sxy * sx) / det
        })
        .collect()
}

/// Each visit's offset from its markers' offsets `d[v][k] = b[k] + c[v]`: `b` a bias of each
/// marker (the views' own error at that marker, the same at every visit, mean zero over the
/// markers) and `c` the visit's offset, by alternating least squares. Separating the biases
/// keeps a visit that sees a different subset of markers (one hidden by the torch) from
/// jumping by the difference of their biases.
fn visit_offsets(
    offsets: &[Vec<Option<Vector3<f64>>>],
    markers: usize,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut bias = vec![Vector3::zeros(); markers];
    let mut visit = vec![Vector3::zeros(); offsets.len()];
    for _ in 0..50 {
        for (c, row) in visit.iter_mut().zip(offsets) {
            let (sum, n) = row
                .iter()
                .zip(&bias)
                .filter_map(|(d, b)| d.map(|d| d - b))
                .fold((Vector3::zeros(), 0usize), |(s, n), d| (s + d, n + 1));
            *c = sum / n.max(1) as f64;
        }
        for (k, b) in bias.iter_mut().enumerate() {
            let (sum, n) = offsets
                .iter()
                .zip(&visit)
                .filter_map(|(row, c)| row[k].map(|d| d - c))
                .fold((Vector3::zeros(), 0usize), |(s, n), d| (s + d, n + 1));
            *b = sum / n.max(1) as f64;
        }
        let seen: Vec<usize> = (0..markers)
            .filter(|&k| offsets.iter().any(|row| row[k].is_some()))
            .collect();
        let mean = seen.iter().map(|&k| bias[k]).sum::<Vector3<f64>>() / seen.len().max(1) as f64;
        for &k in &seen {
            bias[k] -= mean;
        }
        for c in visit.iter_mut() {
            *c += mean;
        }
    }
    (visit, bias)
}

/// The offset at the tool point beyond what the visits measured at the markers' centroid: each
/// marker's bias `b_k` (its offset minus its visit's, the same at every visit) read as a
/// linear map of the layout about the centroid `m`, `L (m_k - m) = b_k` by least squares,
/// carried to the tool point: `L (tcp - m) = sum_k w_k b_k` ([`lever_weights`]); then each
/// component shrunk by its own noise (below).
///
/// Why: the views absorb the arm's errors over the calibration poses as one average map, whose
/// linear part is not the identity (the errors change with the pose); a point located with the
/// views, a laser spot, lies in that map's frame, and so must the tool point. The visits put
/// the markers where the views say; the tool point, 60 mm and more beyond them along the torch,
/// is carried there by the nominal layout, not by the map: a linear part of 0.3 % makes 0.2 mm
/// at the tool point (the pipe elbow's tool ran 0.22 mm low along its whole path). The
/// markers' spread shows the linear part: this is it, extrapolated.
///
/// The extrapolation multiplies the biases' noise (the weights' norm is 2.4 for the shipped
/// layout; a marker's depth from two cameras carries about 0.1 mm of noise per visit): each
/// component `x` with variance `v` (the residuals' variance over the rows, through the
/// weights) becomes `x max(0, 1 - v / x^2)`, so that an offset not above its noise is not
/// applied, and a clear one nearly whole. `rows[r][k]` is marker k's offset in row r,
/// `visits[r]` the row's offset. Zero with fewer than four markers seen or a flat layout.
fn tool_offset(
    rows: &[Vec<Option<Vector3<f64>>>],
    visits: &[Vector3<f64>],
    biases: &[Vector3<f64>],
    markers_in_flange: &[Point3<f64>],
    tcp_in_flange: &Point3<f64>,
) -> Vector3<f64> {
    let seen_count: Vec<usize> = (0..markers_in_flange.len())
        .map(|k| rows.iter().filter(|row| row[k].is_some()).count())
        .collect();
    let seen: Vec<usize> = (0..markers_in_flange.len())
        .filter(|&k| seen_count[k] > 0)
        .collect();
    let layout: Vec<Point3<f64>> = seen.iter().map(|&k| markers_in_flange[k]).collect();
    let Some(weights) = lever_weights(&layout, tcp_in_flange) else {
        return Vector3::zeros();
    };
    let lever: Vector3<f64> = seen
        .iter()
        .zip(&weights)
        .map(|(&k, w)| biases[k] * *w)
        .sum();
    // The residuals' variance per component, with the degrees of freedom the fit used.
    let (mut squares, mut observations) = (Vector3::zeros(), 0usize);
    for (row, visit) in rows.iter().zip(visits) {
        for (offset, bias) in row.iter().zip(biases) {
            if let Some(offset) = offset {
                squares += (offset - visit - bias).component_mul(&(offset - visit - bias));
                observations += 1;
            }
        }
    }
    let freedom = observations.saturating_sub(rows.len() + seen.len().saturating_sub(1));
    if freedom == 0 {
        return lever;
    }
    let residual_variance = squares / freedom as f64;
    let spread: f64 = seen
        .iter()
        .zip(&weights)
        .map(|(&k, w)| w * w / seen_count[k] as f64)
        .sum();
    lever.zip_map(&(residual_variance * spread), |x, variance| {
        if x == 0.0 {
            0.0
        } else {
            x * (1.0 - variance / (x * x)).max(0.0)
        }
    })
}

/// The weights that carry the markers' biases to the tool point:
/// `w_k = (m_k - m)^T S^-1 (tcp - m)`, `S = sum_k (m_k - m)(m_k - m)^T`, so that `sum_k w_k b_k = L (tcp - m)` for the
/// least-squares `L` of `L (m_k - m) = b_k`. `None` with fewer than four markers or a flat
/// layout (the smallest spread under 1 % of the largest: nothing is known along its normal).
fn lever_weights(
    markers_in_flange: &[Point3<f64>],
    tcp_in_flange: &Point3<f64>,
) -> Option<Vec<f64>> {
    if markers_in_flange.len() < 4 {
        return None;
    }
    let centroid = markers_in_flange
        .iter()
        .map(|m| m.coords)
        .sum::<Vector3<f64>>()
        / markers_in_flange.len() as f64;
    let spread: Matrix3<f64> = markers_in_flange
        .iter()
        .map(|m| (m.coords - centroid) * (m.coords - centroid).transpose())
        .sum();
    let eigen = spread.symmetric_eigenvalues();
    if eigen.min() < 1e-2 * eigen.max() {
        return None;
    }
    let towards_tcp = spread.try_inverse()? * (tcp_in_flange.coords - centroid);
    Some(
        markers_in_flange
            .iter()
            .map(|m| (m.coords - centroid).dot(&towards_tcp))
            .collect(),
    )
}

/// A marker's offset farther than this from its visit's median (per component) is taken for a
/// marker confused with another blob (a highlight, another marker): the markers of one visit
/// share one offset, give or take their biases and noise (a tenth of a millimetre or two).
pub const MARKER_OFFSET_OUTLIER_MM: f64 = 1.0;

/// One visit's marker offsets without those farther than [`MARKER_OFFSET_OUTLIER_MM`] from the
/// componentwise median (of two, both go when they disagree).
fn without_outliers(offsets: Vec<Option<Vector3<f64>>>) -> Vec<Option<Vector3<f64>>> {
    let found: Vec<Vector3<f64>> = offsets.iter().flatten().copied().collect();
    if found.len() < 2 {
        return offsets;
    }
    let median = Vector3::from_fn(|axis, _| {
        let mut values: Vec<f64> = found.iter().map(|o| o[axis]).collect();
        values.sort_by(f64::total_cmp);
        let n = values.len();
        if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        }
    });
    offsets
        .into_iter()
        .map(|o| o.filter(|o| (o - median).amax() <= MARKER_OFFSET_OUTLIER_MM))
        .collect()
}

/// Each marker's offset at one pose (located by eq 3 from `pixel(camera, marker)` in the
/// cameras that have it, minus the nominal FK of `base_from_flange`); `None` where fewer than two
/// cameras have its pixel or eq 3 fails.
fn offsets_row(
    views: &[CameraView],
    settings: &ManeuverSettings,
    markers_in_flange: &[Point3<f64>],
    base_from_flange: &Isometry3<f64>,
    pixel: impl Fn(usize, usize) -> Option<Point2<f64>>,
) -> Vec<Option<Vector3<f64>>> {
    markers_in_flange
        .iter()
        .enumerate()
        .map(|(k, marker)| {
            // Located by the cameras that see it (two at least): with three cameras and more,
            // the torch hides the markers from one of them on some stretch of most paths.
            let (seen_by, pixels): (Vec<CameraView>, Vec<Point2<f64>>) = views
                .iter()
                .enumerate()
                .filter_map(|(camera, view)| Some((view.clone(), pixel(camera, k)?)))
                .unzip();
            if seen_by.len() < 2 {
                return None;
            }
            let located = locate_marker(&seen_by, &pixels, settings)?;
            Some(located - (base_from_flange * marker).coords)
        })
        .collect()
}

/// A marker located by eq 3 from its pixel in every camera (`None`: eq 3 failed).
fn locate_marker(
    views: &[CameraView],
    pixels: &[Point2<f64>],
    settings: &ManeuverSettings,
) -> Option<Vector3<f64>> {
    let flattened: Option<Vec<_>> = views
        .iter()
        .map(|view| match view {
            CameraView::Flattened(view) => Some(*view),
            CameraView::Orthographic(_) => None,
        })
        .collect();
    let point = match flattened {
        Some(flat) => {
            locate_flattened(&flat, pixels, &settings.flattening)
                .ok()?
                .point_in_base
        }
        None => {
            let params: Vec<ViewParams> = views.iter().map(|v| *v.params()).collect();
            locate(&params, pixels).ok()?.point_in_base
        }
    };
    Some(point.coords)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_a_line_and_averages_alternating_noise() {
        let s: Vec<f64> = (0..20).map(|k| 5.0 * f64::from(k)).collect();
        let line: Vec<Vector3<f64>> = s
            .iter()
            .map(|&x| Vector3::new(0.01 * x, -0.3 + 0.002 * x, 0.1))
            .collect();
        for (a, b) in smooth_offsets(&s, &line, 7.5).iter().zip(&line) {
            assert!((a - b).norm() < 1e-9, "{a} {b}");
        }
        let noisy: Vec<Vector3<f64>> = (0..20)
            .map(|k| Vector3::new(if k % 2 == 0 { 0.1 } else { -0.1 }, 0.0, 0.0))
            .collect();
        let smoothed = smooth_offsets(&s, &noisy, 7.5);
        for value in &smoothed[2..18] {
            assert!(value.x.abs() < 0.02, "{value}");
        }
        assert_eq!(smooth_offsets(&s, &noisy, 0.0), noisy);
    }

    /// The shipped scenes' marker layout (flange frame, mm) and tool point.
    fn layout() -> (Vec<Point3<f64>>, Point3<f64>) {
        (
            vec![
                Point3::new(50.0, 0.0, 160.0),
                Point3::new(0.0, 50.0, 190.0),
                Point3::new(-40.0, 0.0, 130.0),
                Point3::new(0.0, -50.0, 150.0),
            ],
            Point3::new(0.0, 0.0, 220.0),
        )
    }

    #[test]
    fn a_linear_map_of_the_markers_is_carried_to_the_tool_point() {
        let (markers, tcp) = layout();
        // A 0.3 % stretch along the torch with a small shear and turn.
        let map = Matrix3::new(
            0.001, -0.0005, 0.0002, 0.0004, -0.0008, 0.0011, 0.0003, 0.0002, 0.003,
        );
        let centroid = Point3::new(2.5, 0.0, 157.5);
        // Visits at three offsets, each marker offset by the map about the centroid; the
        // second visit does not see marker 3.
        let visits = [
            Vector3::new(0.4, -1.2, 0.9),
            Vector3::new(0.5, -1.1, 0.8),
            Vector3::new(0.3, -1.3, 1.0),
        ];
        let rows: Vec<Vec<Option<Vector3<f64>>>> = visits
            .iter()
            .enumerate()
            .map(|(v, c)| {
                markers
                    .iter()
                    .enumerate()
                    .map(|(k, m)| (v != 1 || k != 3).then(|| c + map * (m - centroid)))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&rows, markers.len());
        for (got, want) in per_visit.iter().zip(&visits) {
            assert!((got - want).norm() < 1e-9, "{got} {want}");
        }
        // No residuals: nothing to shrink, the map's value at the tool point.
        let want = map * (tcp - centroid);
        let got = tool_offset(&rows, &per_visit, &biases, &markers, &tcp);
        assert!((got - want).norm() < 1e-9, "{got} {want}");
        // 0.3 % of the 62.5 mm from the centroid to the tool point, along the torch.
        assert!((want.z - (0.003 * 62.5 + 0.0003 * -2.5)).abs() < 1e-12);
        // Three markers, or four in one plane, say nothing beyond their plane.
        assert_eq!(lever_weights(&markers[..3], &tcp), None);
        let flat: Vec<_> = markers
            .iter()
            .map(|m| Point3::new(m.x, m.y, 160.0))
            .collect();
        assert_eq!(lever_weights(&flat, &tcp), None);
    }

    #[test]
    fn an_offset_within_the_markers_noise_is_not_carried_to_the_tool_point() {
        let (markers, tcp) = layout();
        // 24 visits, each marker's offset the visit's plus 0.1 mm of noise in depth, no
        // pattern: the biases are noise, and so is their extrapolation.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let rows: Vec<Vec<Option<Vector3<f64>>>> = (0..24)
            .map(|_| {
                (0..markers.len())
                    .map(|_| Some(Vector3::new(0.2, -0.4, 0.3 + noise.sample(&mut rng))))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&rows, markers.len());
        let weights = lever_weights(&markers, &tcp).unwrap();
        let raw: f64 = weights.iter().zip(&biases).map(|(w, b)| w * b.z).sum();
        let shrunk = tool_offset(&rows, &per_visit, &biases, &markers, &tcp);
        assert!(shrunk.z.abs() < raw.abs(), "{shrunk} against {raw}");
        // A clear pattern (0.2 mm at the tool point, over the same noise) is kept nearly whole.
        let map = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2 / 62.5);
        let centroid = Point3::new(2.5, 0.0, 157.5);
        let patterned: Vec<Vec<Option<Vector3<f64>>>> = rows
            .iter()
            .map(|row| {
                row.iter()
                    .zip(&markers)
                    .map(|(d, m)| d.map(|d| d + map * (m - centroid)))
                    .collect()
            })
            .collect();
        let (per_visit, biases) = visit_offsets(&patterned, markers.len());
        let raw: f64 = weights.iter().zip(&biases).map(|(w, b)| w * b.z).sum();
        let kept = tool_offset(&patterned, &per_visit, &biases, &markers, &tcp);
        assert!(kept.z > 0.85 * raw && kept.z <= raw, "{kept} of {raw}");
        assert!(kept.z > 0.15, "{kept}");
    }

    #[test]
    fn interpolation_is_linear_between_visits_and_held_beyond() {
        let s = [0.0, 10.0, 20.0];
        let o = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 2.0, 0.0),
        ];
        assert!((interpolate(&s, &o, 5.0) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
        assert!((interpolate(&s, &o, 15.0) - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((interpolate(&s, &o, 30.0) - o[2]).norm() < 1e-12);
        assert!((interpolate(&s, &o, -1.0) - o[0]).norm() < 1e-12);
    }

    #[test]
    fn a_marker_far_from_its_visits_median_is_dropped() {
        let offset = |x: f64, y: f64, z: f64| Some(Vector3::new(x, y, z));
        // Four markers, one confused with a highlight 33 mm away (a case seen on a 3-camera
        // what-if scene): it goes, the others stay.
        let row = vec![
            offset(0.9, 1.3, -0.9),
            offset(0.95, 1.25, -0.85),
            offset(33.2, 45.0, -32.8),
            offset(0.92, 1.33, -0.88),
        ];
        let kept = without_outliers(row.clone());
        assert_eq!(kept[2], None);
        assert_eq!(kept[0], row[0]);
        assert_eq!(kept[1], row[1]);
        assert_eq!(kept[3], row[3]);
        // Two that disagree by more than the limit: neither can be trusted.
        let two = vec![offset(0.0, 0.0, 0.0), None, offset(2.5, 0.0, 0.0), None];
        assert!(without_outliers(two).iter().all(Option::is_none));
        // Within the limit nothing goes.
        let close = vec![offset(0.0, 0.0, 0.0), offset(0.4, -0.3, 0.2), None, None];
        assert_eq!(without_outliers(close.clone()), close);
    }
}
