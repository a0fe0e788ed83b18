//! Whether a camera moved after its view was estimated (knocked on its mount, or its mount
//! crept): at the correction visits, each marker is located by eq 3 from the other cameras
//! that see it and projected into this camera with its view; a camera that still stands where
//! its view says sees its markers within a pixel or two of those projections, whatever the
//! arm's own errors (the others locate the marker where it truly is, in their camera space).
//! A camera 0.2 degree off at a metre misplaces them by pixels. The median over
//! every marker of every visit decides, so that a marker confused with a highlight at one
//! visit does not.
//!
//! With two cameras there is no other pair to locate a marker with: both are projected from
//! the marker eq 3 locates with the two, and a disagreement names both.

use nalgebra::Point2;

use crate::maneuver::calibrate::CameraView;
use crate::maneuver::ideal::StageTruth;
use crate::maneuver::settings::ManeuverSettings;

use super::MAX_MARKER_ELONGATION;
use super::measure::locate_marker;
use super::observe::Observed;

/// A camera whose markers stand farther than this from where the other cameras put them (the
/// median over the visits), px, has moved since its view was estimated. Unmoved, the shipped
/// scenes' cameras stand within 0.04 px (two cameras: what eq 3 leaves of their disagreement)
/// and 0.11 to 0.17 px (four, each against the other three), the arm's own errors included:
/// the limit leaves a margin of nine on the four-camera scenes.
pub const CAMERA_MOVED_PX: f64 = 1.5;

/// The least markers a camera's median is taken over.
const MIN_MARKERS: usize = 6;

/// How far one camera's markers stand from where the others put them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSight {
    pub camera: usize,
    /// The median distance, px.
    pub median_px: f64,
    /// The markers it is the median of.
    pub markers: usize,
}

/// What the check sees with: the visits, the views, the settings, the truth, the markers.
pub(super) type Seen<'a> = (
    &'a [Observed],
    &'a [CameraView],
    &'a ManeuverSettings,
    &'a dyn StageTruth,
    &'a [nalgebra::Point3<f64>],
);

/// Each camera's distance from where the other cameras, but those `excluded`, put its markers
/// over the visits: located by two or more others where they see the marker, else by the pair
/// of it and one other (cameras with fewer than [`MIN_MARKERS`] markers seen along with
/// another camera are left out).
pub(super) fn camera_sight(
    (observed, views, settings, truth, markers): Seen<'_>,
    excluded: &[usize],
) -> Vec<CameraSight> {
    let mut distances: Vec<Vec<f64>> = vec![Vec::new(); views.len()];
    for (_, joints_rad, _, blobs, _) in observed {
        for (k, marker) in markers.iter().enumerate() {
            let seen: Vec<(usize, Point2<f64>)> = blobs
                .iter()
                .enumerate()
                .filter_map(|(camera, per_marker)| {
                    let blob = per_marker.get(k).copied().flatten()?;
                    (blob.elongation <= MAX_MARKER_ELONGATION).then(|| {
                        let pixel = truth
                            .marker_pixel(camera, joints_rad, marker)
                            .unwrap_or(blob.centroid_px);
                        (camera, pixel)
                    })
                })
                .collect();
            if seen.len() < 2 {
                continue;
            }
            for &(camera, pixel) in &seen {
                let trusted = |c: &usize| !excluded.contains(c);
                let others: Vec<&(usize, Point2<f64>)> = seen
                    .iter()
                    .filter(|(c, _)| *c != camera && trusted(c))
                    .collect();
                let others = if others.len() >= 2 {
                    others
                } else {
                    seen.iter()
                        .filter(|(c, _)| *c == camera || trusted(c))
                        .collect()
                };
                if others.len() < 2 {
                    continue;
                }
                let (with, pixels): (Vec<CameraView>, Vec<Point2<f64>>) =
                    others.iter().map(|(c, p)| (views[*c].clone(), *p)).unzip();
                let Some(located) = locate_marker(&with, &pixels, settings) else {
                    continue;
                };
                let projected = views[camera].project(&located.into());
                distances[camera].push((projected - pixel).norm());
            }
        }
    }
    distances
        .into_iter()
        .enumerate()
        .filter(|(_, d)| d.len() >= MIN_MARKERS)
        .map(|(camera, mut d)| {
            d.sort_by(f64::total_cmp);
            CameraSight {
                camera,
                median_px: d[d.len() / 2],
                markers: d.len(),
            }
        })
        .collect()
}

/// The cameras of `sight` beyond [`CAMERA_MOVED_PX`], but those `excluded`.
fn over_limit(sight: &[CameraSight], excluded: &[usize]) -> Vec<usize> {
    sight
        .iter()
        .filter(|s| s.median_px > CAMERA_MOVED_PX && !excluded.contains(&s.camera))
        .map(|s| s.camera)
        .collect()
}

/// The largest distance among the cameras of `sight` not `excluded` (0 for none).
fn worst_px(sight: &[CameraSight], excluded: &[usize]) -> f64 {
    sight
        .iter()
        .filter(|s| !excluded.contains(&s.camera))
        .map(|s| s.median_px)
        .fold(0.0, f64::max)
}

/// Each camera's sight with every camera trusted, and the cameras that moved: a moved camera
/// pulls the markers it helps to locate off, so the others' distances rise too; of the cameras
/// beyond the limit, the one whose exclusion leaves the rest most consistent has moved, and so
/// on while the rest still disagree. With two cameras left, which of them moved cannot be told:
/// both are named.
pub(super) fn moved_cameras(seen: Seen<'_>) -> (Vec<CameraSight>, Vec<usize>) {
    let cameras = seen.1.len();
    let all = camera_sight(seen, &[]);
    let mut excluded: Vec<usize> = Vec::new();
    let mut sight = all.clone();
    loop {
        let over = over_limit(&sight, &excluded);
        if over.is_empty() {
            break;
        }
        if cameras - excluded.len() <= 2 {
            excluded.extend(over);
            break;
        }
        let Some((camera, rest)) = over
            .iter()
            .map(|&camera| {
                let mut without = excluded.clone();
                without.push(camera);
                (camera, camera_sight(seen, &without))
            })
            .min_by(|(a, sa), (b, sb)| {
                let with_a: Vec<usize> = excluded.iter().copied().chain([*a]).collect();
                let with_b: Vec<usize> = excluded.iter().copied().chain([*b]).collect();
                worst_px(sa, &with_a).total_cmp(&worst_px(sb, &with_b))
            })
        else {
            break;
        };
        excluded.push(camera);
        sight = rest;
    }
    excluded.sort_unstable();
    (all, excluded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_cameras_beyond_the_limit_and_not_excluded_count() {
        let sight = |camera, median_px| CameraSight {
            camera,
            median_px,
            markers: 40,
        };
        let all = [sight(0, 0.8), sight(1, 12.0), sight(2, 2.0)];
        assert_eq!(over_limit(&all, &[]), vec![1, 2]);
        assert_eq!(over_limit(&all, &[1]), vec![2]);
        assert_eq!(worst_px(&all, &[1]), 2.0);
    }
}
