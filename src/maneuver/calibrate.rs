//! View calibration (camera-space manipulation; paper eq 1, 2 and its ref. \[6\]): the arm moves
//! the tool through sample poses over the work region, torch pointing down; every camera
//! captures; the markers are detected and identified; each sample pairs a marker's point in
//! the base frame, from the *nominal* forward kinematics of the joints read back, with its
//! pixel; the six view parameters of each camera are estimated by nonlinear least squares,
//! samples weighted towards the centre of the work region. Once a first view is estimated
//! from the poses where all markers were identified, every pose is reassigned by the pixels it
//! predicts, so that a pose where the torch hides one marker still gives the others' samples.
//! No camera pose is ever used.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

use crate::cell::{Active, Cell, CellSession, JointTrajectory, JointWaypoint, JointsRad};
use crate::vision::{
    BlobDetector, FlattenedView, ScaledOrthographicFit, ViewEstimate, ViewParams, ViewSample,
    estimate_view, estimate_view_flattened, fit_scaled_orthographic, identify_markers,
};

use super::exposure::{
    MARKER_BRIGHT_SHARE, marker_level_gray, restore_exposures, shorten_exposure,
};
use super::ideal::StageTruth;
use super::motion::{joint_move_duration_s, solve_tool_pose};
use super::refine::MAX_MARKER_ELONGATION;
use super::settings::{CalibrationRegion, ManeuverSettings, ViewModel};
use super::{ManeuverError, ManeuverObserver, Step};

/// Fewest marker samples per camera the calibration accepts (three poses of four markers).
pub const MIN_CALIBRATION_SAMPLES: usize = 12;

/// One camera's calibrated view.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraView {
    /// The orthographic model of eq 1, 2 on raw pixels.
    Orthographic(ViewEstimate),
    /// The orthographic model on flattened pixels.
    Flattened(FlattenedView),
}

impl CameraView {
    /// C1..C6.
    pub fn params(&self) -> &ViewParams {
        &self.estimate().params
    }

    /// The fit and its residuals (flattened pixels for a flattened view).
    pub fn estimate(&self) -> &ViewEstimate {
        match self {
            CameraView::Orthographic(estimate) => estimate,
            CameraView::Flattened(view) => &view.estimate,
        }
    }

    /// The raw pixel where the model predicts a base-frame point.
    pub fn project(&self, point_in_base: &Point3<f64>) -> Point2<f64> {
        match self {
            CameraView::Orthographic(estimate) => estimate.params.project(point_in_base),
            CameraView::Flattened(view) => view.project(point_in_base),
        }
    }

    /// The orthographic-equivalent pixel of a raw pixel of a point near `point_in_base`.
    pub fn flatten(&self, pixel: &Point2<f64>, point_in_base: &Point3<f64>) -> Point2<f64> {
        match self {
            CameraView::Orthographic(_) => *pixel,
            CameraView::Flattened(view) => view.flatten(pixel, point_in_base),
        }
    }
}

/// The calibration's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// One view per camera.
    pub views: Vec<CameraView>,
    /// Samples per camera (the points are nominal FK, base frame).
    pub samples: Vec<Vec<ViewSample>>,
    /// Poses visited.
    pub poses: usize,
    /// Of them, poses visited to replace ones where a camera saw too few markers (raised or
    /// pulled into the box).
    pub replacement_poses: usize,
    /// Poses where a camera could not identify the markers: (pose, camera, why).
    pub skipped: Vec<(usize, usize, String)>,
    /// Per camera, the exposure its marker frames were taken at, relative to the cell's own
    /// (below 1 where the part saturated its frames around the markers).
    pub marker_exposure_scales: Vec<f64>,
    /// What each pose showed of each marker, for the local correction's tool point
    /// ([`super::refine`]): the markers' pattern of offsets is the same at these poses as along
    /// the path.
    pub marker_poses: Vec<MarkerPose>,
}

/// One pose's marker pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerPose {
    /// The joints read back.
    pub joints_rad: JointsRad,
    /// Nominal FK of the joints read back.
    pub base_from_flange: Isometry3<f64>,
    /// Per camera, per marker of the layout (in its order), the pixel (`None`: not identified).
    pub pixels: Vec<Vec<Option<Point2<f64>>>>,
}

/// Halton radical inverse of `index` in `base`.
fn halton(mut index: usize, base: usize) -> f64 {
    let mut fraction = 1.0;
    let mut out = 0.0;
    while index > 0 {
        fraction /= base as f64;
        out += fraction * (index % base) as f64;
        index /= base;
    }
    out
}

/// The sample poses (`base_from_tcp`): a Halton sequence over the box, the first at its
/// centre; the torch points down (tool z along base -z), yawed and tilted by varying amounts.
pub fn calibration_poses(region: &CalibrationRegion) -> Vec<Isometry3<f64>> {
    (0..region.poses)
        .map(|k| {
            let unit = if k == 0 {
                Vector3::zeros()
            } else {
                Vector3::new(halton(k, 2), halton(k, 3), halton(k, 5)).add_scalar(-0.5)
            };
            let position = region.centre_in_base + region.size_mm.component_mul(&unit);
            let yaw = if k == 0 {
                0.0
            } else {
                region.max_yaw_rad * (2.0 * halton(k, 7) - 1.0)
            };
            let tilt_x = region.max_tilt_rad * (2.0 * halton(k + 1, 11) - 1.0);
            let tilt_y = region.max_tilt_rad * (2.0 * halton(k + 1, 13) - 1.0);
            let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_euler_angles(tilt_x, tilt_y, 0.0)
                * down;
            Isometry3::from_parts(Translation3::from(position.coords), rotation)
        })
        .collect()
}

/// Sample weight: 1 at the region centre, falling off as 1 / (1 + (d / L)^2), L the box's
/// half diagonal.
fn weight(region: &CalibrationRegion, tcp_in_base: &Point3<f64>) -> f64 {
    let half_diagonal = (region.size_mm.norm() / 2.0).max(1.0);
    let d = (tcp_in_base - region.centre_in_base).norm() / half_diagonal;
    1.0 / (1.0 + d * d)
}

/// Estimate every camera's view from its samples and weights.
pub fn estimate_views(
    samples: &[Vec<ViewSample>],
    weights: &[Vec<f64>],
    settings: &ManeuverSettings,
) -> Result<Vec<CameraView>, ManeuverError> {
    samples
        .iter()
        .zip(weights)
        .enumerate()
        .map(|(camera, (samples, weights))| match settings.view_model {
            ViewModel::Orthographic => {
                estimate_view(samples, Some(weights), &settings.flattening.view)
                    .map(CameraView::Orthographic)
                    .map_err(|source| ManeuverError::View { camera, source })
            }
            ViewModel::Flattened => estimate_view_flattened(
                samples,
                Some(weights),
                &settings.intrinsics[camera],
                &settings.flattening,
            )
            .map(CameraView::Flattened)
            .map_err(|source| ManeuverError::Flattening { camera, source }),
        })
        .collect()
}

/// Visit the sample poses, collect marker samples in every camera, estimate the views, and
/// return the arm to `home_rad`. Every pose is solved before the arm moves. A camera that
/// still lacks samples after the poses (one that sees the torch from the side, where it hides
/// the same marker in every pose) gets [`TURNED_POSES`] more, the torch turned 60 to 150
/// degrees either way about its axis so that every marker faces it in some of them; the
/// other cameras' views come from the first poses only (the arm's wrist errors turn with J6,
/// and no view absorbs them: view RMS 0.15 px on sphere_square30 with the torch turned up to
/// 30 degrees, 0.2 px up to 90).
///
/// A camera whose marker frames saturate is shortened for them (`shorten_exposure`); every
/// camera's exposure is restored after, whatever happened, and the scales are kept in
/// [`Calibration::marker_exposure_scales`].
pub fn calibrate<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    home_rad: &JointsRad,
    observer: &mut dyn ManeuverObserver,
    truth: &dyn StageTruth,
) -> Result<Calibration, ManeuverError> {
    let cameras = session.describe().camera_sizes_px.len();
    let mut scales = vec![1.0; cameras];
    let result = calibrate_at(session, settings, home_rad, observer, truth, &mut scales);
    let restored = restore_exposures(session, &scales, "calibration: exposure");
    let mut calibration = result?;
    restored?;
    calibration.marker_exposure_scales = scales;
    Ok(calibration)
}

/// [`calibrate`], the marker frames' exposures kept in `exposure_scales`.
fn calibrate_at<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    home_rad: &JointsRad,
    observer: &mut dyn ManeuverObserver,
    truth: &dyn StageTruth,
    exposure_scales: &mut [f64],
) -> Result<Calibration, ManeuverError> {
    let region = &settings.calibration;
    let targets = solve_poses(settings, &calibration_poses(region), home_rad, 0)?;
    let cameras = session.describe().camera_sizes_px.len();
    let detector = BlobDetector::new(settings.marker_detector.clone()).map_err(|source| {
        ManeuverError::Detection {
            step: "calibration",
            camera: 0,
            source,
        }
    })?;
    // Per pose: nominal flange pose, sample weight, and each camera's blobs and identification.
    let mut visits: Vec<Visit> = Vec::with_capacity(targets.len());
    let mut skipped = Vec::new();
    let mut current = session
        .read_joints()
        .map_err(ManeuverError::cell("calibration: read joints"))?;
    let mut pose = PoseVisitor {
        detector: &detector,
        cameras,
        exposure_scales,
        skipped: &mut skipped,
    };
    for (index, target) in targets.iter().enumerate() {
        visits.push(pose.visit(session, settings, index, target, &mut current, observer)?);
        observer.progress(Step::Calibrate, index + 1, targets.len());
    }
    let markers: Vec<Point3<f64>> = settings.marker_layout.positions_in_flange();
    let (mut samples, mut weights): (Vec<Vec<ViewSample>>, Vec<Vec<f64>>) = (0..cameras)
        .map(|camera| camera_samples(&mut visits, camera, &markers, settings, truth))
        .unzip();
    let short: Vec<usize> = (0..cameras)
        .filter(|&c| samples[c].len() < MIN_CALIBRATION_SAMPLES)
        .collect();
    if !short.is_empty() {
        let turned = solve_poses(settings, &turned_poses(region), &current, targets.len())?;
        let total = targets.len() + turned.len();
        for (k, target) in turned.iter().enumerate() {
            let index = targets.len() + k;
            visits.push(pose.visit(session, settings, index, target, &mut current, observer)?);
            observer.progress(Step::Calibrate, index + 1, total);
        }
        for &camera in &short {
            (samples[camera], weights[camera]) =
                camera_samples(&mut visits, camera, &markers, settings, truth);
        }
    }
    // A camera still short: each pose where it saw too few markers is replaced by one nearby
    // that it sees (raised above what hides them, pulled into the box), within the arm's
    // limits.
    let short: Vec<usize> = (0..cameras)
        .filter(|&c| samples[c].len() < MIN_CALIBRATION_SAMPLES)
        .collect();
    let mut replacement_poses = 0;
    if !short.is_empty() {
        replacement_poses = pose.replace_unseen(
            session,
            settings,
            &mut visits,
            &short,
            &mut current,
            observer,
        )?;
        for &camera in &short {
            (samples[camera], weights[camera]) =
                camera_samples(&mut visits, camera, &markers, settings, truth);
        }
    }
    move_to(
        session,
        settings,
        &current,
        home_rad,
        "calibration: return home",
    )?;
    let exposure_scales = pose.exposure_scales.to_vec();
    for (camera, found) in samples.iter().enumerate() {
        if found.len() < MIN_CALIBRATION_SAMPLES {
            return Err(too_few_samples(
                settings,
                &visits,
                &skipped,
                camera,
                found.len(),
                exposure_scales[camera],
            ));
        }
    }
    let views = estimate_views(&samples, &weights, settings)?;
    let marker_poses = visits
        .iter()
        .map(|visit| marker_pose(visit, cameras, &markers, truth))
        .collect();
    Ok(Calibration {
        views,
        samples,
        poses: visits.len(),
        replacement_poses,
        skipped,
        marker_poses,
        marker_exposure_scales: Vec::new(),
    })
}

/// How a replacement pose moves from the pose it replaces.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Nudge {
    /// Raised along base +z, mm (above the part or the arm that hides the markers).
    raise_mm: f64,
    /// The share of the way to the box's centre in x and y (back into a camera's frame).
    inward: f64,
}

impl Nudge {
    fn in_base_mm(&self, position: &Vector3<f64>, centre: &Point3<f64>) -> Vector3<f64> {
        let towards = centre.coords - position;
        Vector3::new(
            self.inward * towards.x,
            self.inward * towards.y,
            self.raise_mm,
        )
    }
}

/// The nudges tried in turn for a pose a camera does not see: raised by one and two steps
/// (half the box's height, 30 mm at least), pulled halfway in, both.
fn replacement_nudges(region: &CalibrationRegion) -> Vec<Nudge> {
    let step_mm = (region.size_mm.z / 2.0).max(30.0);
    vec![
        Nudge {
            raise_mm: step_mm,
            inward: 0.0,
        },
        Nudge {
            raise_mm: 0.0,
            inward: 0.5,
        },
        Nudge {
            raise_mm: step_mm,
            inward: 0.5,
        },
        Nudge {
            raise_mm: 2.0 * step_mm,
            inward: 0.5,
        },
    ]
}

/// A vector as `[x, y, z]`, whole millimetres.
fn mm3(v: &Vector3<f64>) -> String {
    format!("[{:.0}, {:.0}, {:.0}]", v.x, v.y, v.z)
}

/// The error for a camera left with too few samples: what it saw per pose, and the remedy
/// with numbers (where the poses it saw lie, to centre the box there; or, where it saw none,
/// the box, the camera and the exposure to check).
fn too_few_samples(
    settings: &ManeuverSettings,
    visits: &[Visit],
    skipped: &[(usize, usize, String)],
    camera: usize,
    samples: usize,
    exposure_scale: f64,
) -> ManeuverError {
    let region = &settings.calibration;
    let seen: Vec<String> = visits
        .iter()
        .enumerate()
        .map(|(pose, visit)| {
            format!(
                "{}: {}/{}",
                pose + 1,
                visit.blobs[camera].len(),
                visit.pixels[camera].as_ref().map_or(0, Vec::len)
            )
        })
        .collect();
    let why = skipped
        .iter()
        .find(|(_, c, _)| *c == camera)
        .map(|(pose, _, why)| format!("; pose {}: {why}", pose + 1))
        .unwrap_or_default();
    let tcp = |visit: &Visit| {
        (visit.base_from_flange * settings.tool.flange_from_tcp)
            .translation
            .vector
    };
    let good: Vec<Vector3<f64>> = visits
        .iter()
        .filter(|v| v.pixels[camera].is_some())
        .map(tcp)
        .collect();
    let c = region.centre_in_base;
    let remedy = if good.is_empty() {
        format!(
            "no pose showed it the tool's markers: the calibration box (centre_in_base_mm {}, size_mm {}, poses raised and pulled in tried too) is out of its view or hidden from it; move the box or the camera so that it sees the torch there, or, if its frames are bright, shorten its exposure (its marker frames were taken down to {exposure_scale:.2} of the cell's)",
            mm3(&c.coords),
            mm3(&region.size_mm)
        )
    } else {
        let mean = good.iter().sum::<Vector3<f64>>() / good.len() as f64;
        let (lo, hi) = good.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let span = (hi - lo).sup(&Vector3::repeat(20.0));
        let (centre, size) = (mm3(&mean), mm3(&span));
        format!(
            "it identified the markers in {} pose(s), around base {centre} mm over {size} mm, against the box's centre {} mm and size {} mm: move the box there ([calibration] centre_in_base_mm = {centre}, size_mm = {size}) or the camera towards the box",
            good.len(),
            mm3(&c.coords),
            mm3(&region.size_mm),
        )
    };
    ManeuverError::TooFewViewSamples {
        camera,
        poses_seen: visits.iter().filter(|v| v.pixels[camera].is_some()).count(),
        poses: visits.len(),
        samples,
        needed: MIN_CALIBRATION_SAMPLES,
        detail: format!(
            "; per pose, marker blobs seen / markers used: {}{why}; {remedy}",
            seen.join(", ")
        ),
    }
}

/// What a visit showed of each marker in each camera (the true pixel where the error budget
/// makes the views ideal), for the correction's pooled rows.
fn marker_pose(
    visit: &Visit,
    cameras: usize,
    markers: &[Point3<f64>],
    truth: &dyn StageTruth,
) -> MarkerPose {
    MarkerPose {
        joints_rad: visit.joints_rad,
        base_from_flange: visit.base_from_flange,
        pixels: (0..cameras)
            .map(|camera| {
                markers
                    .iter()
                    .map(|m| {
                        let (_, pixel) = visit.pixels[camera]
                            .iter()
                            .flatten()
                            .find(|(a, _)| (a - m).norm() < 1e-9)?;
                        Some(
                            truth
                                .marker_pixel(camera, &visit.joints_rad, m)
                                .unwrap_or(*pixel),
                        )
                    })
                    .collect()
            })
            .collect(),
    }
}

/// Extra sample poses for a camera the first ones left short: the first poses' positions,
/// the torch turned 60 to 150 degrees either way (alternating) about its axis.
pub const TURNED_POSES: usize = 8;

/// The [`TURNED_POSES`] poses (see [`calibrate`]).
pub fn turned_poses(region: &CalibrationRegion) -> Vec<Isometry3<f64>> {
    calibration_poses(region)
        .into_iter()
        .take(TURNED_POSES)
        .enumerate()
        .map(|(k, pose)| {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let yaw = side * (60.0 + 90.0 * halton(k + 1, 3)).to_radians();
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
            Isometry3::from_parts(pose.translation, turn * pose.rotation)
        })
        .collect()
}

/// Joints for every pose, each solved from the one before (the first from `from`); `first`
/// numbers the poses in errors.
fn solve_poses(
    settings: &ManeuverSettings,
    poses: &[Isometry3<f64>],
    from: &JointsRad,
    first: usize,
) -> Result<Vec<JointsRad>, ManeuverError> {
    let mut targets = Vec::with_capacity(poses.len());
    let mut previous = *from;
    for (index, pose) in poses.iter().enumerate() {
        let joints = solve_tool_pose(
            &settings.arm,
            &settings.tool,
            &settings.limits,
            pose,
            &previous,
            || format!("calibration pose {}", first + index + 1),
        )?;
        targets.push(joints);
        previous = joints;
    }
    Ok(targets)
}

/// Moves to sample poses and records what every camera saw there.
struct PoseVisitor<'a> {
    detector: &'a BlobDetector,
    cameras: usize,
    /// Per camera, the exposure its marker frames are taken at (sticky over the poses).
    exposure_scales: &'a mut [f64],
    /// (pose, camera, why) of every failed identification.
    skipped: &'a mut Vec<(usize, usize, String)>,
}

impl PoseVisitor<'_> {
    fn visit<B: Cell>(
        &mut self,
        session: &mut CellSession<B, Active>,
        settings: &ManeuverSettings,
        index: usize,
        target: &JointsRad,
        current: &mut JointsRad,
        observer: &mut dyn ManeuverObserver,
    ) -> Result<Visit, ManeuverError> {
        let (region, cameras, detector) = (&settings.calibration, self.cameras, self.detector);
        let skipped = &mut *self.skipped;
        move_to(session, settings, current, target, "calibration: move")?;
        *current = session
            .read_joints()
            .map_err(ManeuverError::cell("calibration: read joints"))?;
        let base_from_flange = settings.arm.base_from_flange(current);
        let tcp_in_base = Point3::from(
            (base_from_flange * settings.tool.flange_from_tcp)
                .translation
                .vector,
        );
        let mut visit = Visit {
            joints_rad: *current,
            base_from_flange,
            weight: weight(region, &tcp_in_base),
            blobs: Vec::with_capacity(cameras),
            pixels: Vec::with_capacity(cameras),
        };
        let level_gray = marker_level_gray(settings);
        let markers = settings.marker_layout.markers().len();
        for camera in 0..cameras {
            // Fewer whole blobs than markers in a frame bright at the markers' level: the part
            // swallows them; again at a shorter exposure (the LEDs stay, the part dims).
            let (frame, detection, whole) = loop {
                let frame = session
                    .capture(camera)
                    .map_err(ManeuverError::cell("calibration: capture"))?;
                let detection =
                    detector
                        .detect(&frame)
                        .map_err(|source| ManeuverError::Detection {
                            step: "calibration",
                            camera,
                            source,
                        })?;
                // A marker the torch or the arm cuts images as a clipped disk whose centroid
                // is off its centre: it is no sample (the markers are balls, round from any
                // side).
                let whole: Vec<crate::vision::Blob> = detection
                    .blobs
                    .iter()
                    .filter(|b| b.elongation <= MAX_MARKER_ELONGATION)
                    .copied()
                    .collect();
                if whole.len() < markers
                    && super::characterize::share_at_or_above(&frame, None, level_gray)
                        > MARKER_BRIGHT_SHARE
                    && shorten_exposure(
                        session,
                        camera,
                        &mut self.exposure_scales[camera],
                        "calibration: exposure",
                    )?
                {
                    continue;
                }
                break (frame, detection, whole);
            };
            observer.calibration_frame(index, camera, current, &frame, &detection);
            let identified =
                match identify_markers(&settings.marker_layout, &whole, &settings.identification) {
                    Ok(found) => Some(
                        found
                            .observations
                            .iter()
                            .map(|o| (o.marker_in_flange, o.pixel_px))
                            .collect(),
                    ),
                    Err(error) => {
                        skipped.push((index, camera, error.to_string()));
                        None
                    }
                };
            visit
                .blobs
                .push(whole.iter().map(|b| b.centroid_px).collect());
            visit.pixels.push(identified);
        }
        Ok(visit)
    }

    /// Each first pose where a camera of `short` saw fewer than [`MIN_MARKERS_PER_POSE`]
    /// markers replaced by one nearby that they all see: the [`replacement_nudges`] tried in
    /// turn (the one that worked first for the next pose), poses the arm cannot reach skipped,
    /// at most as many as the job's poses. The visits join `visits`; returns how many.
    fn replace_unseen<B: Cell>(
        &mut self,
        session: &mut CellSession<B, Active>,
        settings: &ManeuverSettings,
        visits: &mut Vec<Visit>,
        short: &[usize],
        current: &mut JointsRad,
        observer: &mut dyn ManeuverObserver,
    ) -> Result<usize, ManeuverError> {
        let region = &settings.calibration;
        let poses = calibration_poses(region);
        let unseen: Vec<usize> = (0..poses.len())
            .filter(|&k| {
                short
                    .iter()
                    .any(|&c| visits[k].blobs[c].len() < MIN_MARKERS_PER_POSE)
            })
            .collect();
        let mut nudges = replacement_nudges(region);
        let mut replacement_poses = 0;
        for k in unseen {
            for n in 0..nudges.len() {
                if replacement_poses >= region.poses {
                    return Ok(replacement_poses);
                }
                let mut moved = poses[k];
                moved.translation.vector +=
                    nudges[n].in_base_mm(&moved.translation.vector, &region.centre_in_base);
                let index = visits.len();
                let Ok(target) = solve_poses(settings, &[moved], current, index) else {
                    continue;
                };
                replacement_poses += 1;
                let visit = self.visit(session, settings, index, &target[0], current, observer)?;
                let seen = short
                    .iter()
                    .all(|&c| visit.blobs[c].len() >= MIN_MARKERS_PER_POSE);
                visits.push(visit);
                if seen {
                    let worked = nudges.remove(n);
                    nudges.insert(0, worked);
                    break;
                }
            }
        }
        Ok(replacement_poses)
    }
}

/// One camera's samples and weights over all visits: the identified poses, a bootstrap view
/// when they explain too few blobs, and every pose reassigned by the pixels a first view
/// predicts.
fn camera_samples(
    visits: &mut [Visit],
    camera: usize,
    markers: &[Point3<f64>],
    settings: &ManeuverSettings,
    truth: &dyn StageTruth,
) -> (Vec<ViewSample>, Vec<f64>) {
    let (mut samples_in, mut weights_in) = (Vec::new(), Vec::new());
    let (samples, weights) = (&mut samples_in, &mut weights_in);
    collect_samples(visits, camera, samples, weights, truth);
    // Too few poses showed every marker (the torch hides one from this camera in most
    // poses), or the view they give explains too few of the blobs (one pose identified
    // wrongly under a nearly symmetric view): a first view from two poses of three or more
    // markers each, their markers found by trying every assignment against one scaled
    // orthographic view, if it explains more.
    let identified_support = (samples.len() >= 2 * crate::vision::MIN_VIEW_SAMPLES)
        .then(|| estimate_view(samples, Some(weights), &settings.flattening.view).ok())
        .flatten()
        .map_or(0, |view| {
            support(
                &|p: &Point3<f64>| view.params.project(p),
                visits,
                camera,
                markers,
            )
        });
    let seen = visits
        .iter()
        .map(|v| v.blobs[camera].len().min(markers.len()))
        .filter(|&n| n >= MIN_MARKERS_PER_POSE)
        .sum::<usize>();
    if (identified_support as f64) < MIN_EXPLAINED_FRACTION * seen as f64
        && let Some((first, first_support)) = bootstrap_view(visits, camera, markers, settings)
        && first_support > identified_support
    {
        for visit in visits.iter_mut() {
            visit.pixels[camera] = assign_by_prediction_with(
                &|p: &Point3<f64>| first.project(p),
                &visit.base_from_flange,
                &visit.blobs[camera],
                markers,
            );
        }
        collect_samples(visits, camera, samples, weights, truth);
    }
    // Every pose reassigned: markers to the blobs nearest the pixels a first view, fitted
    // to the identified poses, predicts (fixes ambiguous or wrong identifications, and
    // keeps the poses where the torch hides one marker).
    if samples.len() >= 2 * crate::vision::MIN_VIEW_SAMPLES
        && let Ok(first) = estimate_view(samples, Some(weights), &settings.flattening.view)
    {
        for visit in visits.iter_mut() {
            visit.pixels[camera] = assign_by_prediction(&first.params, visit, camera, markers);
        }
        collect_samples(visits, camera, samples, weights, truth);
    }
    (samples_in, weights_in)
}

/// The identified markers of one camera at one pose: (marker in flange, pixel).
pub(super) type MarkerPixels = Vec<(Point3<f64>, Point2<f64>)>;

/// What one sample pose gave.
struct Visit {
    /// The joints read back.
    joints_rad: JointsRad,
    /// Nominal FK of the joints read back.
    base_from_flange: Isometry3<f64>,
    weight: f64,
    /// Blob centroids per camera.
    blobs: Vec<Vec<Point2<f64>>>,
    /// Per camera, (marker in flange, pixel) of the identified markers.
    pixels: Vec<Option<MarkerPixels>>,
}

/// The samples and weights of one camera over all visits (each identified marker's pixel
/// the true one where `truth` makes the views ideal).
fn collect_samples(
    visits: &[Visit],
    camera: usize,
    samples: &mut Vec<ViewSample>,
    weights: &mut Vec<f64>,
    truth: &dyn StageTruth,
) {
    samples.clear();
    weights.clear();
    for visit in visits {
        for (marker, pixel) in visit.pixels[camera].iter().flatten() {
            samples.push(ViewSample {
                point_in_base: visit.base_from_flange * marker,
                pixel: truth
                    .marker_pixel(camera, &visit.joints_rad, marker)
                    .unwrap_or(*pixel),
            });
            weights.push(visit.weight);
        }
    }
}

/// Largest distance between a predicted marker pixel and its blob, as a fraction of the
/// distance from that prediction to the nearest other marker's (so no blob can serve two
/// markers, and two markers seen nearly behind one another, a few pixels apart, do not shrink
/// the tolerance of the others).
const PREDICTION_TOLERANCE: f64 = 0.3;

/// Fewest markers a pose must show to give samples once a first view predicts the pixels
/// (the torch hides one marker from one camera in some poses).
pub const MIN_MARKERS_PER_POSE: usize = 3;

/// Each marker assigned to the blob nearest its predicted pixel, if it lies within the
/// tolerance (under half the distance to the nearest other prediction, so no blob can serve
/// two markers). A marker with no blob within the tolerance is hidden (by the torch or the
/// part) and gives no sample. `None` if fewer than [`MIN_MARKERS_PER_POSE`] markers were
/// assigned.
fn assign_by_prediction(
    view: &ViewParams,
    visit: &Visit,
    camera: usize,
    markers: &[Point3<f64>],
) -> Option<MarkerPixels> {
    assign_by_prediction_with(
        &|p: &Point3<f64>| view.project(p),
        &visit.base_from_flange,
        &visit.blobs[camera],
        markers,
    )
}

/// [`assign_by_prediction`] for any projection of base-frame points to raw pixels.
pub(super) fn assign_by_prediction_with(
    project: &dyn Fn(&Point3<f64>) -> Point2<f64>,
    base_from_flange: &Isometry3<f64>,
    blobs: &[Point2<f64>],
    markers: &[Point3<f64>],
) -> Option<MarkerPixels> {
    let predicted: Vec<Point2<f64>> = markers
        .iter()
        .map(|m| project(&(base_from_flange * m)))
        .collect();
    let nearest_other = |i: usize| {
        predicted
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, other)| (other - predicted[i]).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let out: MarkerPixels = markers
        .iter()
        .zip(&predicted)
        .enumerate()
        .filter_map(|(i, (marker, pixel))| {
            let tolerance = PREDICTION_TOLERANCE * nearest_other(i);
            blobs
                .iter()
                .map(|b| (b, (b - pixel).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|(_, distance)| *distance <= tolerance)
                .map(|(blob, _)| (*marker, *blob))
        })
        .collect();
    (out.len() >= MIN_MARKERS_PER_POSE).then_some(out)
}

/// A first view must assign at least this fraction of the markers the poses can show (per
/// pose, its blobs up to the marker count) or the bootstrap is tried.
const MIN_EXPLAINED_FRACTION: f64 = 0.8;

/// Markers assigned by prediction under `project`, over all poses of one camera.
fn support(
    project: &dyn Fn(&Point3<f64>) -> Point2<f64>,
    visits: &[Visit],
    camera: usize,
    markers: &[Point3<f64>],
) -> usize {
    visits
        .iter()
        .filter_map(|visit| {
            assign_by_prediction_with(
                project,
                &visit.base_from_flange,
                &visit.blobs[camera],
                markers,
            )
        })
        .map(|assigned| assigned.len())
        .sum()
}

/// Poses with more blobs than this are left out of the bootstrap (spurious blobs: the
/// assignments to try grow as blobs^markers).
const MAX_BOOTSTRAP_BLOBS: usize = 5;

/// Poses tried in pairs by the bootstrap (those with the most blobs, 3 to
/// [`MAX_BOOTSTRAP_BLOBS`]).
const BOOTSTRAP_POSES: usize = 5;

/// Every way to give `k` of the markers distinct blobs: (marker index, blob index) lists.
fn partial_assignments(markers: usize, blobs: usize, k: usize) -> Vec<Vec<(usize, usize)>> {
    fn extend(
        marker: usize,
        markers: usize,
        blobs: usize,
        k: usize,
        current: &mut Vec<(usize, usize)>,
        out: &mut Vec<Vec<(usize, usize)>>,
    ) {
        if current.len() == k {
            out.push(current.clone());
            return;
        }
        if markers - marker < k - current.len() {
            return;
        }
        // This marker hidden ...
        extend(marker + 1, markers, blobs, k, current, out);
        // ... or on any blob not taken.
        for blob in 0..blobs {
            if current.iter().all(|&(_, b)| b != blob) {
                current.push((marker, blob));
                extend(marker + 1, markers, blobs, k, current, out);
                current.pop();
            }
        }
    }
    let mut out = Vec::new();
    extend(0, markers, blobs, k, &mut Vec::with_capacity(k), &mut out);
    out
}

/// A first scaled orthographic view of one camera from the blobs alone, for a camera that
/// could not identify the markers pose by pose (three of four markers seen): for pairs of
/// poses, every assignment of three or more markers to blobs in each; the two poses' points
/// (nominal FK, base frame) are not coplanar, so one view must fit both poses' six or more
/// pixels, which wrong assignments do not. Among the assignments within the identification's
/// `max_residual_px`, the view under which most markers of all poses find a blob at their
/// predicted pixel wins (then the smaller residual). None when no pair gives a view that
/// explains at least [`MIN_CALIBRATION_SAMPLES`] markers. Returns the view and the markers it
/// explains.
fn bootstrap_view(
    visits: &[Visit],
    camera: usize,
    markers: &[Point3<f64>],
    settings: &ManeuverSettings,
) -> Option<(ScaledOrthographicFit, usize)> {
    let mut candidates: Vec<usize> = (0..visits.len())
        .filter(|&v| {
            let blobs = visits[v].blobs[camera].len();
            (MIN_MARKERS_PER_POSE..=MAX_BOOTSTRAP_BLOBS).contains(&blobs)
        })
        .collect();
    candidates
        .sort_by_key(|&v| std::cmp::Reverse(visits[v].blobs[camera].len().min(markers.len())));
    candidates.truncate(BOOTSTRAP_POSES);
    let hypotheses = |visit: &Visit| -> Vec<Vec<(Point3<f64>, Point2<f64>)>> {
        let blobs = &visit.blobs[camera];
        (MIN_MARKERS_PER_POSE..=markers.len().min(blobs.len()))
            .flat_map(|k| partial_assignments(markers.len(), blobs.len(), k))
            .map(|pairs| {
                pairs
                    .iter()
                    .map(|&(m, b)| (visit.base_from_flange * markers[m], blobs[b]))
                    .collect()
            })
            .collect()
    };
    let max_rms_px = settings.identification.max_residual_px;
    let mut best: Option<(usize, f64, ScaledOrthographicFit)> = None;
    let (mut points, mut pixels) = (Vec::new(), Vec::new());
    for (i, &a) in candidates.iter().enumerate() {
        let first = hypotheses(&visits[a]);
        for &b in &candidates[i + 1..] {
            let second = hypotheses(&visits[b]);
            for ha in &first {
                for hb in &second {
                    points.clear();
                    pixels.clear();
                    for (point, pixel) in ha.iter().chain(hb) {
                        points.push(*point);
                        pixels.push(*pixel);
                    }
                    let Some(fit) = fit_scaled_orthographic(&points, &pixels) else {
                        continue;
                    };
                    if fit.rms_px > max_rms_px {
                        continue;
                    }
                    let support =
                        support(&|p: &Point3<f64>| fit.project(p), visits, camera, markers);
                    let better = match &best {
                        None => true,
                        Some((s, rms, _)) => support > *s || (support == *s && fit.rms_px < *rms),
                    };
                    if better {
                        best = Some((support, fit.rms_px, fit));
                    }
                }
            }
        }
    }
    best.filter(|(support, _, _)| *support >= MIN_CALIBRATION_SAMPLES)
        .map(|(support, _, fit)| (fit, support))
}

/// One joint move, timed from the joint distance.
pub(super) fn move_to<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    from: &JointsRad,
    to: &JointsRad,
    step: &'static str,
) -> Result<(), ManeuverError> {
    let duration_s = joint_move_duration_s(
        from,
        to,
        &settings.limits,
        settings.motion.joint_speed_fraction,
        0.2,
    );
    session
        .execute(&JointTrajectory {
            waypoints: vec![JointWaypoint {
                joints_rad: *to,
                duration_s,
                process: false,
            }],
        })
        .map_err(ManeuverError::cell(step))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use image::{GrayImage, Luma};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    use super::*;
    use crate::maneuver::settings::CalibrationRegion;
    use crate::plan::Strategy;
    use crate::scene::Scene;
    use crate::vision::DetectorSettings;

    /// The shipped tool's markers (flange frame, mm).
    fn markers() -> Vec<Point3<f64>> {
        vec![
            Point3::new(50.0, 0.0, 160.0),
            Point3::new(0.0, 50.0, 190.0),
            Point3::new(-40.0, 0.0, 130.0),
            Point3::new(0.0, -50.0, 150.0),
        ]
    }

    /// A view of 1 px/mm looking down base -z: pixel = (x + 320, y + 240).
    fn view() -> ViewParams {
        ViewParams::new([1.0, 0.0, 0.0, 0.0, 320.0, 240.0])
    }

    fn visit(blobs: Vec<Point2<f64>>) -> Visit {
        Visit {
            joints_rad: [0.0; 6],
            base_from_flange: Isometry3::identity(),
            weight: 1.0,
            blobs: vec![blobs],
            pixels: vec![None],
        }
    }

    #[test]
    fn a_marker_hidden_by_the_torch_leaves_the_other_three_samples() {
        // Predicted pixels (370, 240), (320, 290), (280, 240), (320, 190); marker 1 hidden, the
        // others seen 2 px off, plus a spurious blob far from every prediction.
        let blobs = vec![
            Point2::new(282.0, 241.0),
            Point2::new(371.5, 238.0),
            Point2::new(318.0, 191.0),
            Point2::new(100.0, 100.0),
        ];
        let assigned = assign_by_prediction(&view(), &visit(blobs), 0, &markers()).unwrap();
        let expected = [
            (markers()[0], Point2::new(371.5, 238.0)),
            (markers()[2], Point2::new(282.0, 241.0)),
            (markers()[3], Point2::new(318.0, 191.0)),
        ];
        assert_eq!(assigned, expected);
    }

    #[test]
    fn a_pose_with_two_markers_seen_gives_no_samples() {
        // Within the tolerance (0.3 of the 64 px smallest spacing) of two predictions only.
        let blobs = vec![
            Point2::new(370.0, 240.0),
            Point2::new(280.0, 240.0),
            Point2::new(320.0, 290.0 + 20.0),
        ];
        assert_eq!(
            assign_by_prediction(&view(), &visit(blobs), 0, &markers()),
            None
        );
    }

    #[test]
    fn turned_poses_turn_the_torch_60_to_150_degrees_either_way_about_its_axis() {
        let region = CalibrationRegion {
            centre_in_base: Point3::new(850.0, 0.0, 230.0),
            size_mm: Vector3::new(120.0, 120.0, 60.0),
            poses: 12,
            max_yaw_rad: 30_f64.to_radians(),
            max_tilt_rad: 10_f64.to_radians(),
        };
        let first = calibration_poses(&region);
        let turned = turned_poses(&region);
        assert_eq!(turned.len(), TURNED_POSES);
        for (k, (a, b)) in first.iter().zip(&turned).enumerate() {
            assert_eq!(a.translation, b.translation);
            // The same torch axis, turned about the vertical.
            let (za, zb) = (a.rotation * Vector3::z(), b.rotation * Vector3::z());
            assert!((za.z - zb.z).abs() < 1e-12, "pose {k}");
            let (xa, xb) = (a.rotation * Vector3::x(), b.rotation * Vector3::x());
            let turn = (xa.x * xb.y - xa.y * xb.x)
                .atan2(xa.x * xb.x + xa.y * xb.y)
                .to_degrees();
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            assert!(
                (60.0..=150.0).contains(&(side * turn)),
                "pose {k}: {turn} deg"
            );
        }
    }

    #[test]
    fn partial_assignments_count_every_injective_choice() {
        // k of 4 markers on distinct blobs of b: C(4, k) * b! / (b - k)!.
        assert_eq!(partial_assignments(4, 3, 3).len(), 4 * 6);
        assert_eq!(partial_assignments(4, 4, 4).len(), 24);
        assert_eq!(partial_assignments(4, 5, 3).len(), 4 * 60);
        for pairs in partial_assignments(4, 3, 3) {
            let mut blobs: Vec<usize> = pairs.iter().map(|&(_, b)| b).collect();
            blobs.sort_unstable();
            blobs.dedup();
            assert_eq!(blobs.len(), 3);
        }
    }

    /// Twelve poses over a box like the scenes' (yawed all around, tilted), seen by a camera
    /// 40 degrees up from azimuth 90 degrees that never sees the marker the torch turns away
    /// from it: three blobs per pose, in shuffled order.
    fn three_of_four_visits(view: &ViewParams) -> Vec<Visit> {
        let region = CalibrationRegion {
            centre_in_base: Point3::new(850.0, 0.0, 230.0),
            size_mm: Vector3::new(120.0, 120.0, 60.0),
            poses: 12,
            max_yaw_rad: std::f64::consts::PI,
            max_tilt_rad: 10_f64.to_radians(),
        };
        let tcp_in_flange = Vector3::new(0.0, 0.0, 220.0);
        calibration_poses(&region)
            .iter()
            .enumerate()
            .map(|(k, base_from_tcp)| {
                let base_from_flange = base_from_tcp
                    * Isometry3::translation(-tcp_in_flange.x, -tcp_in_flange.y, -tcp_in_flange.z);
                let hidden = k % 4;
                let mut blobs: Vec<Point2<f64>> = markers()
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != hidden)
                    .map(|(_, m)| view.project(&(base_from_flange * m)))
                    .collect();
                blobs.rotate_left(k % 3);
                Visit {
                    joints_rad: [0.0; 6],
                    base_from_flange,
                    weight: 1.0,
                    blobs: vec![blobs],
                    pixels: vec![None],
                }
            })
            .collect()
    }

    #[test]
    fn a_camera_that_sees_three_of_four_markers_in_every_pose_gets_its_view() {
        let view = crate::vision::location::camera_looking_at(
            Point3::new(850.0, 0.0, 230.0),
            90_f64.to_radians(),
            1.2,
        );
        let visits = three_of_four_visits(&view);
        let scene = Scene::load("scenes/sphere_square30.toml").unwrap();
        let settings = ManeuverSettings::from_scene(&scene, Strategy::Paper).unwrap();
        // Pose by pose, three blobs cannot be identified.
        let blobs: Vec<crate::vision::Blob> = Vec::new();
        assert!(
            identify_markers(&settings.marker_layout, &blobs, &settings.identification).is_err()
        );
        let (fit, support) = bootstrap_view(&visits, 0, &markers(), &settings).unwrap();
        assert_eq!(support, 3 * visits.len());
        for visit in &visits {
            for marker in markers() {
                let point = visit.base_from_flange * marker;
                assert!((fit.project(&point) - view.project(&point)).norm() < 1e-6);
            }
            let assigned = assign_by_prediction_with(
                &|p: &Point3<f64>| fit.project(p),
                &visit.base_from_flange,
                &visit.blobs[0],
                &markers(),
            )
            .unwrap();
            for (marker, pixel) in assigned {
                assert!((view.project(&(visit.base_from_flange * marker)) - pixel).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn two_markers_nearly_behind_one_another_do_not_shrink_the_others_tolerance() {
        // Markers 1 and 3 predicted 4 px apart (marker 3 hidden behind 1); marker 0's blob 10 px
        // off its prediction, which a tolerance from the smallest spacing (4 px) would refuse
        // and one from its own nearest neighbour (about 50 px) accepts.
        let predicted = [
            Point2::new(370.0, 240.0),
            Point2::new(320.0, 238.0),
            Point2::new(280.0, 240.0),
            Point2::new(320.0, 242.0),
        ];
        let markers: Vec<Point3<f64>> = predicted
            .iter()
            .map(|p| Point3::new(p.x - 320.0, p.y - 240.0, 0.0))
            .collect();
        let blobs = vec![
            Point2::new(380.0, 240.0),
            Point2::new(280.5, 240.0),
            Point2::new(320.0, 238.2),
        ];
        let assigned =
            assign_by_prediction(&view(), &visit(blobs), 0, &markers).expect("three markers");
        assert_eq!(assigned.len(), 3);
        assert_eq!(assigned[0], (markers[0], Point2::new(380.0, 240.0)));
    }

    /// A disk of gray `level` and radius `radius_px` at (u, v).
    fn disk(frame: &mut GrayImage, u: f64, v: f64, radius_px: f64, level: u8) {
        for (x, y, pixel) in frame.enumerate_pixels_mut() {
            let d = ((f64::from(x) + 0.5 - u).powi(2) + (f64::from(y) + 0.5 - v).powi(2)).sqrt();
            if d <= radius_px {
                *pixel = Luma([level]);
            }
        }
    }

    #[test]
    fn markers_over_a_bright_plate_are_all_found() {
        // The plate scenes' frames: table at 68 gray, a plate at 120 covering much of a 128 px
        // background tile, four saturated markers, one of them over the plate, noise 2.
        let mut frame = GrayImage::from_pixel(640, 480, Luma([68]));
        for (x, y, pixel) in frame.enumerate_pixels_mut() {
            if (180..460).contains(&x) && (170..340).contains(&y) {
                *pixel = Luma([120]);
            }
        }
        let centres = [
            (336.0, 99.0),
            (262.5, 101.0),
            (373.5, 148.5),
            (292.0, 207.0),
        ];
        for (k, (u, v)) in centres.iter().enumerate() {
            disk(&mut frame, *u, *v, 5.0 + k as f64, 255);
        }
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for pixel in frame.pixels_mut() {
            let value = f64::from(pixel.0[0]) + noise.sample(&mut rng);
            pixel.0[0] = value.clamp(0.0, 255.0) as u8;
        }
        let scene = Scene::load("scenes/plate_cylinder.toml").unwrap();
        let settings = ManeuverSettings::from_scene(&scene, Strategy::Naive).unwrap();
        let found = BlobDetector::new(settings.marker_detector.clone())
            .unwrap()
            .detect(&frame)
            .unwrap();
        assert_eq!(found.blobs.len(), 4, "{:?}", found.blobs);
        for (u, v) in centres {
            assert!(
                found
                    .blobs
                    .iter()
                    .any(|b| (b.centroid_px - Point2::new(u, v)).norm() < 0.5),
                "marker at ({u}, {v}) not found"
            );
        }
        // The auto threshold takes the plate for foreground and loses the marker over it.
        let auto = BlobDetector::new(DetectorSettings::for_markers())
            .unwrap()
            .detect(&frame)
            .unwrap();
        assert_eq!(auto.blobs.len(), 3, "{:?}", auto.blobs);
    }

    #[test]
    fn replacement_nudges_raise_and_pull_in_by_the_box() {
        let region = CalibrationRegion {
            centre_in_base: Point3::new(850.0, 0.0, 230.0),
            size_mm: Vector3::new(100.0, 100.0, 100.0),
            poses: 12,
            max_yaw_rad: 0.0,
            max_tilt_rad: 0.0,
        };
        let nudges = replacement_nudges(&region);
        let corner = Vector3::new(900.0, 50.0, 200.0);
        let moved: Vec<Vector3<f64>> = nudges
            .iter()
            .map(|n| corner + n.in_base_mm(&corner, &region.centre_in_base))
            .collect();
        assert_eq!(moved[0], Vector3::new(900.0, 50.0, 250.0));
        assert_eq!(moved[1], Vector3::new(875.0, 25.0, 200.0));
        assert_eq!(moved[2], Vector3::new(875.0, 25.0, 250.0));
        assert_eq!(moved[3], Vector3::new(875.0, 25.0, 300.0));
    }
}
