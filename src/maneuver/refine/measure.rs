//! The markers' offsets at each visit (located by eq 3 from their whole blobs, minus the
//! nominal forward kinematics), the outliers dropped; and the same rows from the calibration's
//! poses near the path's orientation.

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::maneuver::calibrate::{CameraView, MarkerPose};
use crate::maneuver::ideal::StageTruth;
use crate::maneuver::settings::ManeuverSettings;
use crate::vision::{Blob, ViewParams, locate, locate_flattened};

use super::observe::Observed;
use super::{MAX_MARKER_ELONGATION, MIN_MARKER_AREA_FRACTION, POOLED_POSE_TURN_RAD};

/// What the visits measured: the arc length of each visit that located two markers or more,
/// its markers' offsets (located minus nominal, mm; None where not located), and the count of
/// the others.
pub(super) struct Measured {
    pub(super) visited_s_mm: Vec<f64>,
    pub(super) marker_offsets: Vec<Vec<Option<Vector3<f64>>>>,
    pub(super) visits_dropped: usize,
}

/// The markers' offsets at every visit, from their whole blobs. A marker partly hidden (by the
/// torch or the part) gives a cut, elongated, smaller blob whose centroid is off: only whole
/// blobs are used, whole against the largest blob of the marker in the camera at the same
/// exposure (a shorter one images a smaller disk).
pub(super) fn measure_offsets(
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
pub(super) fn pooled_rows(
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
pub(super) fn locate_marker(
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
