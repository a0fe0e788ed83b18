//! A camera's samples over the visits: each marker assigned to a blob, by the identification
//! pose by pose, by a bootstrap view from the blobs alone where that explains too few, and then
//! every pose again by the pixels a first view predicts.

use nalgebra::{Isometry3, Point2, Point3};

use crate::vision::{
    ScaledOrthographicFit, ViewParams, ViewSample, estimate_view, fit_scaled_orthographic,
};

use super::MIN_CALIBRATION_SAMPLES;
use super::visits::Visit;
use crate::maneuver::ideal::StageTruth;
use crate::maneuver::settings::ManeuverSettings;

/// The identified markers of one camera at one pose: (marker in flange, pixel).
pub(in crate::maneuver) type MarkerPixels = Vec<(Point3<f64>, Point2<f64>)>;

/// One camera's samples and weights over all visits: the identified poses, a bootstrap view
/// when they explain too few blobs, and every pose reassigned by the pixels a first view
/// predicts.
pub(super) fn camera_samples(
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

/// The samples and weights of one camera over all visits (each identified marker's pixel
/// the true one where `truth` makes the views ideal).
pub(super) fn collect_samples(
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
pub(in crate::maneuver) fn assign_by_prediction_with(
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

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::maneuver::calibrate::calibration_poses;
    use crate::maneuver::settings::CalibrationRegion;
    use crate::plan::Strategy;
    use crate::scene::Scene;
    use crate::vision::identify_markers;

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
}
