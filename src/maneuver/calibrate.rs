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
    BlobDetector, FlattenedView, ViewEstimate, ViewParams, ViewSample, estimate_view,
    estimate_view_flattened,
};

use super::exposure::restore_exposures;
use super::ideal::StageTruth;
use super::motion::{joint_move_duration_s, solve_tool_pose};
use super::settings::{CalibrationRegion, ManeuverSettings, ViewModel};
use super::{ManeuverError, ManeuverObserver, Step};

mod samples;
pub mod strain;
mod visits;

pub use samples::MIN_MARKERS_PER_POSE;
pub(super) use samples::{MarkerPixels, assign_by_prediction_with};
use samples::{camera_samples, collect_samples};
use visits::{PoseVisitor, Visit};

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
    /// The strain of the nominal kinematics the markers showed ([`strain`]); the samples, the
    /// marker poses and the views are in its true millimetres, and the maneuver's later steps
    /// correct the arm by it (`None`: the cameras did not determine it).
    pub flange_correction: Option<crate::robot::FlangeCorrection>,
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
    let nominal_poses: Vec<MarkerPose> = visits
        .iter()
        .map(|visit| marker_pose(visit, cameras, &markers, truth))
        .collect();
    // The nominal kinematics' strain from the markers (`strain`): the poses, the samples and
    // the views in true millimetres, and every later step with the arm so corrected.
    let flange_correction = strain::estimate_flange_correction(
        &nominal_poses,
        &views,
        &markers,
        settings.calibration.centre_in_base,
    );
    let (views, marker_poses) = match &flange_correction {
        Some(correction) => {
            for visit in &mut visits {
                visit.base_from_flange = correction.corrected(&visit.base_from_flange);
            }
            for camera in 0..cameras {
                collect_samples(
                    &visits,
                    camera,
                    &mut samples[camera],
                    &mut weights[camera],
                    truth,
                );
            }
            let views = estimate_views(&samples, &weights, settings)?;
            let poses = visits
                .iter()
                .map(|visit| marker_pose(visit, cameras, &markers, truth))
                .collect();
            (views, poses)
        }
        None => (views, nominal_poses),
    };
    Ok(Calibration {
        views,
        flange_correction,
        samples,
        poses: visits.len(),
        replacement_poses,
        skipped,
        marker_poses,
        marker_exposure_scales: Vec::new(),
    })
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
}
