//! View calibration (camera-space manipulation; paper eq 1, 2 and its ref. [6]): the arm moves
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
    estimate_view_flattened, identify_markers,
};

use super::motion::{joint_move_duration_s, solve_tool_pose};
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
    /// Poses where a camera could not identify the markers: (pose, camera, why).
    pub skipped: Vec<(usize, usize, String)>,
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
/// return the arm to `home_rad`. Every pose is solved before the arm moves.
pub fn calibrate<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    home_rad: &JointsRad,
    observer: &mut dyn ManeuverObserver,
) -> Result<Calibration, ManeuverError> {
    let region = &settings.calibration;
    let poses = calibration_poses(region);
    let mut targets = Vec::with_capacity(poses.len());
    let mut previous = *home_rad;
    for (index, pose) in poses.iter().enumerate() {
        let joints = solve_tool_pose(
            &settings.arm,
            &settings.tool,
            &settings.limits,
            pose,
            &previous,
            || format!("calibration pose {} of {}", index + 1, poses.len()),
        )?;
        targets.push(joints);
        previous = joints;
    }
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
    for (index, target) in targets.iter().enumerate() {
        move_to(session, settings, &current, target, "calibration: move")?;
        current = session
            .read_joints()
            .map_err(ManeuverError::cell("calibration: read joints"))?;
        let base_from_flange = settings.arm.base_from_flange(&current);
        let tcp_in_base = Point3::from(
            (base_from_flange * settings.tool.flange_from_tcp)
                .translation
                .vector,
        );
        let mut visit = Visit {
            base_from_flange,
            weight: weight(region, &tcp_in_base),
            blobs: Vec::with_capacity(cameras),
            pixels: Vec::with_capacity(cameras),
        };
        for camera in 0..cameras {
            let frame = session
                .capture(camera)
                .map_err(ManeuverError::cell("calibration: capture"))?;
            let detection = detector
                .detect(&frame)
                .map_err(|source| ManeuverError::Detection {
                    step: "calibration",
                    camera,
                    source,
                })?;
            observer.calibration_frame(index, camera, &current, &frame, &detection);
            let identified = match identify_markers(
                &settings.marker_layout,
                &detection.blobs,
                &settings.identification,
            ) {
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
                .push(detection.blobs.iter().map(|b| b.centroid_px).collect());
            visit.pixels.push(identified);
        }
        visits.push(visit);
        observer.progress(Step::Calibrate, index + 1, targets.len());
    }
    move_to(
        session,
        settings,
        &current,
        home_rad,
        "calibration: return home",
    )?;
    let markers: Vec<Point3<f64>> = settings
        .marker_layout
        .markers()
        .iter()
        .map(|m| m.position_in_flange)
        .collect();
    let mut samples: Vec<Vec<ViewSample>> = vec![Vec::new(); cameras];
    let mut weights: Vec<Vec<f64>> = vec![Vec::new(); cameras];
    for camera in 0..cameras {
        collect_samples(&visits, camera, &mut samples[camera], &mut weights[camera]);
        // Every pose reassigned: markers to the blobs nearest the pixels a first view, fitted
        // to the identified poses, predicts (fixes ambiguous or wrong identifications, and
        // keeps the poses where the torch hides one marker).
        if samples[camera].len() >= 2 * crate::vision::MIN_VIEW_SAMPLES
            && let Ok(first) = estimate_view(
                &samples[camera],
                Some(&weights[camera]),
                &settings.flattening.view,
            )
        {
            for visit in visits.iter_mut() {
                visit.pixels[camera] = assign_by_prediction(&first.params, visit, camera, &markers);
            }
            collect_samples(&visits, camera, &mut samples[camera], &mut weights[camera]);
        }
        if samples[camera].len() < MIN_CALIBRATION_SAMPLES {
            let detail = skipped
                .iter()
                .find(|(_, c, _)| *c == camera)
                .map(|(pose, _, why)| format!("; pose {}: {why}", pose + 1))
                .unwrap_or_default();
            return Err(ManeuverError::TooFewViewSamples {
                camera,
                poses_seen: visits.iter().filter(|v| v.pixels[camera].is_some()).count(),
                poses: targets.len(),
                samples: samples[camera].len(),
                needed: MIN_CALIBRATION_SAMPLES,
                detail,
            });
        }
    }
    let views = estimate_views(&samples, &weights, settings)?;
    Ok(Calibration {
        views,
        samples,
        poses: targets.len(),
        skipped,
    })
}

/// The identified markers of one camera at one pose: (marker in flange, pixel).
pub(super) type MarkerPixels = Vec<(Point3<f64>, Point2<f64>)>;

/// What one sample pose gave.
struct Visit {
    /// Nominal FK of the joints read back.
    base_from_flange: Isometry3<f64>,
    weight: f64,
    /// Blob centroids per camera.
    blobs: Vec<Vec<Point2<f64>>>,
    /// Per camera, (marker in flange, pixel) of the identified markers.
    pixels: Vec<Option<MarkerPixels>>,
}

/// The samples and weights of one camera over all visits.
fn collect_samples(
    visits: &[Visit],
    camera: usize,
    samples: &mut Vec<ViewSample>,
    weights: &mut Vec<f64>,
) {
    samples.clear();
    weights.clear();
    for visit in visits {
        for (marker, pixel) in visit.pixels[camera].iter().flatten() {
            samples.push(ViewSample {
                point_in_base: visit.base_from_flange * marker,
                pixel: *pixel,
            });
            weights.push(visit.weight);
        }
    }
}

/// Largest distance between a predicted marker pixel and its blob, as a fraction of the
/// smallest predicted distance between two markers.
const PREDICTION_TOLERANCE: f64 = 0.3;

/// Fewest markers a pose must show to give samples once a first view predicts the pixels
/// (the torch hides one marker from one camera in some poses).
pub const MIN_MARKERS_PER_POSE: usize = 3;

/// Each marker assigned to the blob nearest its predicted pixel, if it lies within the
/// tolerance (under half the smallest predicted spacing, so no blob can serve two markers). A
/// marker with no blob within the tolerance is hidden (by the torch or the part) and gives no
/// sample. `None` if fewer than [`MIN_MARKERS_PER_POSE`] markers were assigned.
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
    let mut spacing = f64::INFINITY;
    for (i, a) in predicted.iter().enumerate() {
        for b in &predicted[i + 1..] {
            spacing = spacing.min((a - b).norm());
        }
    }
    let out: MarkerPixels = markers
        .iter()
        .zip(&predicted)
        .filter_map(|(marker, pixel)| {
            blobs
                .iter()
                .map(|b| (b, (b - pixel).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|(_, distance)| *distance <= PREDICTION_TOLERANCE * spacing)
                .map(|(blob, _)| (*marker, *blob))
        })
        .collect();
    (out.len() >= MIN_MARKERS_PER_POSE).then_some(out)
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
