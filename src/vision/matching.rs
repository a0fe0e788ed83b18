//! Matching laser spots across cameras: which blob in each camera is the same spot.
//!
//! Two cues, both from the paper's setting:
//! 1. **Eq 3 residual.** Two blobs seen by two cameras belong to one spot only if eq 3 locates
//!    them with a small residual (for orthographic cameras the residual measures the distance
//!    from the epipolar constraint). The pairing of smallest total residual is an assignment
//!    problem, solved exactly by the Hungarian method ([`hungarian`]), padded so that a blob
//!    may stay unmatched at the cost of the residual gate (missing and spurious blobs).
//!    A pair is *confident* when no change that moves either of its blobs (to a free blob, or a
//!    swap of partners with another pair) raises the summed squared residuals by less than
//!    `ambiguity_margin_px`².
//! 2. **The 7x7 lattice order.** Spots that differ by a displacement in the cameras' epipolar
//!    plane have the same residual in every pairing, which eq 3 cannot tell apart. The laser's
//!    grid is a lattice in every camera: integer lattice coordinates are assigned to the blobs
//!    of each camera ([`lattice_coordinates`]: basis from nearest-neighbour steps, then a walk
//!    from the central blob), and the integer map between the two cameras' coordinates
//!    (a matrix of determinant +1 with entries in {-1, 0, 1} plus an offset) is chosen as the one under
//!    which most blobs find a partner within the residual gate. The grid's finite extent makes
//!    the true map the unique best one even when whole rows are epipolar-ambiguous.
//!
//! The decision per blob of the reference camera (camera 0): the lattice partner when the map is
//! unique and the partner passes the gate; otherwise the confident assignment; a confident
//! assignment that contradicts the lattice, or an ambiguous one the lattice cannot settle, is
//! dropped and counted. With more than two cameras every other camera is matched against
//! camera 0 and each spot is located from all cameras that matched it, with outlier rejection;
//! spots that camera 0 does not see are not reported.
//!
//! | file | what it holds |
//! |---|---|
//! | this file | the options, the report, the errors and the entry points ([`match_spots`], [`match_spots_flattened`]) |
//! | `matching/assignment.rs` | [`hungarian`] and the gated assignment with its confidence |
//! | `matching/lattice.rs` | [`lattice_coordinates`] and the integer map between two cameras' lattices |
//! | `matching/pair.rs` | camera 0 matched against one other camera: eq 3 residuals, then the lattice |

use nalgebra::{Point2, Point3};

use super::camera_model::ViewParams;
use super::flattening::{
    FlattenedView, FlatteningError, FlatteningOptions, locate_flattened, locate_flattened_with,
};
use super::location::{
    Location, LocationError, LocationOptions, Triangulator, locate_rejecting_outliers,
};

mod assignment;
mod lattice;
mod pair;

pub use assignment::hungarian;
pub use lattice::lattice_coordinates;
use pair::match_pair;

/// Settings of [`match_spots`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchOptions {
    /// Largest eq 3 residual (`residual_px` of [`super::Location`]) of a matched pair.
    pub max_residual_px: f64,
    /// A pair is ambiguous when moving either of its blobs to another partner (a free blob, or
    /// swapping partners with another pair) raises the summed squared residuals by less than
    /// this squared, px.
    pub ambiguity_margin_px: f64,
    /// Use the 7x7 lattice order.
    pub use_lattice: bool,
    /// Largest distance of a neighbour step from an integer lattice step, in lattice units.
    pub lattice_tolerance: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        Self {
            max_residual_px: 1.0,
            ambiguity_margin_px: 0.5,
            use_lattice: true,
            lattice_tolerance: 0.35,
        }
    }
}

/// One laser spot seen in two or more cameras.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedSpot {
    /// Located by eq 3, base frame, mm.
    pub point_in_base: Point3<f64>,
    /// Eq 3 residual, px (see [`super::Location`]).
    pub residual_px: f64,
    /// For each camera, the index of this spot's blob in that camera's list (`None`: not seen).
    pub blob_in_camera: Vec<Option<usize>>,
    /// Lattice coordinate in the reference camera, where one was assigned.
    pub lattice: Option<[i32; 2]>,
}

/// Matched spots and what was left over.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchReport {
    /// Spots, in the order of their blob in camera 0.
    pub spots: Vec<MatchedSpot>,
    /// Blobs of camera 0 that had candidate partners but no unambiguous one: dropped.
    pub ambiguous_dropped: usize,
    /// Matches decided by the lattice where eq 3 alone was ambiguous.
    pub resolved_by_lattice: usize,
    /// Spots dropped because eq 3 rejected their location (more than two cameras).
    pub rejected_by_location: usize,
    /// For each camera, the blobs that are in no spot (spurious, or their spot is unmatched).
    pub unmatched_blobs: Vec<Vec<usize>>,
}

/// What can go wrong in matching.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchingError {
    /// Matching needs at least two cameras.
    #[error("matching: {got} camera(s) given, at least 2 are needed")]
    TooFewCameras { got: usize },
    /// One view model per camera's blob list is needed.
    #[error("matching: {views} view models for {cameras} blob lists (one per camera)")]
    CountMismatch { views: usize, cameras: usize },
    /// A blob centroid is NaN or infinite. Drop it.
    #[error("matching: blob {blob} of camera {camera} has a non-finite centroid")]
    NonFiniteBlob { camera: usize, blob: usize },
    /// An option is out of range.
    #[error("matching: option {name} = {value} is invalid, it must be finite and > 0")]
    InvalidOption { name: &'static str, value: f64 },
    /// An assignment cost is NaN or infinite.
    #[error("assignment: cost ({row}, {col}) is not finite")]
    NonFiniteCost { row: usize, col: usize },
    /// The cameras cannot locate points together (see [`LocationError`]).
    #[error("matching: {0}")]
    Location(#[from] LocationError),
}

/// Check the shared inputs of the matching entry points.
fn check_inputs(
    blobs_px: &[&[Point2<f64>]],
    views: usize,
    options: &MatchOptions,
) -> Result<(), MatchingError> {
    if blobs_px.len() < 2 {
        return Err(MatchingError::TooFewCameras {
            got: blobs_px.len(),
        });
    }
    if views != blobs_px.len() {
        return Err(MatchingError::CountMismatch {
            views,
            cameras: blobs_px.len(),
        });
    }
    for (name, value) in [
        ("max_residual_px", options.max_residual_px),
        ("ambiguity_margin_px", options.ambiguity_margin_px),
        ("lattice_tolerance", options.lattice_tolerance),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(MatchingError::InvalidOption { name, value });
        }
    }
    for (camera, blobs) in blobs_px.iter().enumerate() {
        if let Some(blob) = blobs
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(MatchingError::NonFiniteBlob { camera, blob });
        }
    }
    Ok(())
}

/// Match blobs across cameras and locate each matched spot by eq 3.
///
/// `blobs_px[j]` holds camera j's blob centroids in pixels, `views[j]` its view model. Camera 0
/// is the reference.
pub fn match_spots(
    blobs_px: &[&[Point2<f64>]],
    views: &[ViewParams],
    options: &MatchOptions,
) -> Result<MatchReport, MatchingError> {
    check_inputs(blobs_px, views.len(), options)?;
    let triangulators = (1..views.len())
        .map(|k| Triangulator::new(&[views[0], views[k]]))
        .collect::<Result<Vec<_>, _>>()?;
    let location_options = LocationOptions {
        max_residual_px: options.max_residual_px,
    };
    match_with(
        blobs_px,
        options,
        |k, a, b| {
            let (_, phi) = triangulators[k - 1].solve(&[*a, *b]);
            (phi / 2.0).sqrt()
        },
        |cameras, pixels| {
            let located = if cameras.len() == 2 {
                triangulators[cameras[1] - 1].locate(pixels)
            } else {
                let used: Vec<ViewParams> = cameras.iter().map(|&k| views[k]).collect();
                locate_rejecting_outliers(&used, pixels, &location_options)
            };
            match located {
                Ok(location) if location.residual_px <= options.max_residual_px => {
                    Ok(Some(location))
                }
                Ok(_) | Err(LocationError::ResidualTooLarge { .. }) => Ok(None),
                Err(other) => Err(other.into()),
            }
        },
    )
}

/// [`match_spots`] for perspective cameras through flattening: every pairing is located by
/// [`locate_flattened`] (eq 3 on pixels flattened at the located point's depth), so the
/// residual gate applies to the flattened model. Pairings that flattening cannot locate (a
/// depth at or behind the camera) are no candidates.
pub fn match_spots_flattened(
    blobs_px: &[&[Point2<f64>]],
    views: &[FlattenedView],
    options: &MatchOptions,
    flattening: &FlatteningOptions,
) -> Result<MatchReport, MatchingError> {
    check_inputs(blobs_px, views.len(), options)?;
    let models: Vec<ViewParams> = views.iter().map(|v| *v.view()).collect();
    let triangulators = (1..views.len())
        .map(|k| Triangulator::new(&[models[0], models[k]]))
        .collect::<Result<Vec<_>, _>>()?;
    match_with(
        blobs_px,
        options,
        |k, a, b| {
            locate_flattened_with(
                &triangulators[k - 1],
                &[views[0], views[k]],
                &[*a, *b],
                flattening,
            )
            .map_or(f64::INFINITY, |l| l.residual_px)
        },
        |cameras, pixels| {
            let used: Vec<FlattenedView> = cameras.iter().map(|&k| views[k]).collect();
            match locate_flattened(&used, pixels, flattening) {
                Ok(location) if location.residual_px <= options.max_residual_px => {
                    Ok(Some(location))
                }
                Ok(_) => Ok(None),
                Err(FlatteningError::Location(LocationError::Singular { ratio, min })) => {
                    Err(LocationError::Singular { ratio, min }.into())
                }
                Err(_) => Ok(None),
            }
        },
    )
}

/// The matching pipeline over any camera model: `pair_residual(k, a, b)` is the eq 3 residual
/// (px) of blob pixel `a` of camera 0 with `b` of camera k; `locate(cameras, pixels)` locates a
/// spot from the listed cameras (`Ok(None)`: rejected).
fn match_with(
    blobs_px: &[&[Point2<f64>]],
    options: &MatchOptions,
    pair_residual: impl Fn(usize, &Point2<f64>, &Point2<f64>) -> f64,
    locate: impl Fn(&[usize], &[Point2<f64>]) -> Result<Option<Location>, MatchingError>,
) -> Result<MatchReport, MatchingError> {
    let cameras = blobs_px.len();
    let reference = blobs_px[0];
    let mut partners: Vec<Vec<Option<usize>>> = Vec::with_capacity(cameras - 1);
    let mut ambiguous_dropped = 0;
    let mut resolved_by_lattice = 0;
    let mut lattice_reference = vec![None; reference.len()];
    for (k, blobs) in blobs_px.iter().enumerate().skip(1) {
        let pair = match_pair(|a, b| pair_residual(k, a, b), reference, blobs, options)?;
        ambiguous_dropped += pair.ambiguous_dropped;
        resolved_by_lattice += pair.resolved_by_lattice;
        if k == 1 {
            lattice_reference = pair.lattice_a;
        }
        partners.push(pair.partner);
    }
    let mut spots = Vec::new();
    let mut rejected_by_location = 0;
    for i in 0..reference.len() {
        let mut blob_in_camera = vec![None; cameras];
        blob_in_camera[0] = Some(i);
        for k in 1..cameras {
            blob_in_camera[k] = partners[k - 1][i];
        }
        let seen: Vec<usize> = (0..cameras)
            .filter(|&k| blob_in_camera[k].is_some())
            .collect();
        if seen.len() < 2 {
            continue;
        }
        let pixels: Vec<Point2<f64>> = seen
            .iter()
            .map(|&k| blobs_px[k][blob_in_camera[k].unwrap_or(0)])
            .collect();
        match locate(&seen, &pixels)? {
            Some(location) => {
                for &rejected in &location.cameras_rejected {
                    if let Some(&camera) = seen.get(rejected) {
                        blob_in_camera[camera] = None;
                    }
                }
                spots.push(MatchedSpot {
                    point_in_base: location.point_in_base,
                    residual_px: location.residual_px,
                    blob_in_camera,
                    lattice: lattice_reference[i],
                });
            }
            None => rejected_by_location += 1,
        }
    }
    let unmatched_blobs = (0..cameras)
        .map(|k| {
            let mut used = vec![false; blobs_px[k].len()];
            for spot in &spots {
                if let Some(b) = spot.blob_in_camera[k] {
                    used[b] = true;
                }
            }
            (0..used.len()).filter(|&b| !used[b]).collect()
        })
        .collect();
    Ok(MatchReport {
        spots,
        ambiguous_dropped,
        resolved_by_lattice,
        rejected_by_location,
        unmatched_blobs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation2, Vector2, Vector3};
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A 7x7 spot grid on a sphere of radius 120 mm (top at z = 50), rotated by `turn_rad`.
    fn sphere_grid(turn_rad: f64, spacing_mm: f64) -> Vec<Point3<f64>> {
        let centre = Point3::new(900.0, 0.0, 50.0 - 120.0);
        let rotation = Rotation2::new(turn_rad);
        let mut spots = Vec::new();
        for a in -3..=3 {
            for b in -3..=3 {
                let xy = rotation * Vector2::new(a as f64, b as f64) * spacing_mm;
                let z = (120.0f64.powi(2) - xy.norm_squared()).sqrt();
                spots.push(centre + Vector3::new(xy.x, xy.y, z));
            }
        }
        spots
    }

    struct Scene {
        blobs: [Vec<Point2<f64>>; 2],
        /// For each camera and blob: the spot it shows (None: spurious).
        identity: [Vec<Option<usize>>; 2],
    }

    fn observe(
        spots: &[Point3<f64>],
        views: &[ViewParams; 2],
        missing_in_b: Option<usize>,
        spurious_in_a: bool,
        rng: &mut ChaCha8Rng,
    ) -> Scene {
        let a = |p: &Point3<f64>| views[0].project(p);
        let b = |p: &Point3<f64>| views[1].project(p);
        observe_with(spots, [&a, &b], missing_in_b, spurious_in_a, rng)
    }

    type Projection<'a> = &'a dyn Fn(&Point3<f64>) -> Point2<f64>;

    fn observe_with(
        spots: &[Point3<f64>],
        views: [Projection<'_>; 2],
        missing_in_b: Option<usize>,
        spurious_in_a: bool,
        rng: &mut ChaCha8Rng,
    ) -> Scene {
        let noise = Normal::new(0.0, 0.2).unwrap();
        let mut blobs: [Vec<Point2<f64>>; 2] = [Vec::new(), Vec::new()];
        let mut identity: [Vec<Option<usize>>; 2] = [Vec::new(), Vec::new()];
        for camera in 0..2 {
            let mut entries: Vec<(Point2<f64>, Option<usize>)> = spots
                .iter()
                .enumerate()
                .filter(|(s, _)| !(camera == 1 && Some(*s) == missing_in_b))
                .map(|(s, p)| {
                    let pixel =
                        views[camera](p) + Vector2::new(noise.sample(rng), noise.sample(rng));
                    (pixel, Some(s))
                })
                .collect();
            if camera == 0 && spurious_in_a {
                let (min, max) = entries.iter().fold(
                    (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN)),
                    |(lo, hi), (p, _)| (lo.inf(&p.coords), hi.sup(&p.coords)),
                );
                let spurious = Point2::new(
                    rng.random_range(min.x..max.x),
                    rng.random_range(min.y..max.y),
                );
                entries.push((spurious, None));
            }
            entries.shuffle(rng);
            blobs[camera] = entries.iter().map(|e| e.0).collect();
            identity[camera] = entries.iter().map(|e| e.1).collect();
        }
        Scene { blobs, identity }
    }

    fn count_matches(report: &MatchReport, scene: &Scene) -> (usize, usize) {
        let mut right = 0;
        let mut wrong = 0;
        for spot in &report.spots {
            let a = scene.identity[0][spot.blob_in_camera[0].unwrap()];
            let b = scene.identity[1][spot.blob_in_camera[1].unwrap()];
            if a.is_some() && a == b {
                right += 1;
            } else {
                wrong += 1;
            }
        }
        (right, wrong)
    }

    #[test]
    fn missing_and_spurious_blobs_leave_every_other_spot_matched() {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let mut total_ambiguous = 0;
        let mut total_resolved = 0;
        let mut plain_matched = 0;
        let mut sum_squares = 0.0;
        let mut located = 0;
        for trial in 0..12 {
            let turn = rng.random_range(0.0..1.5);
            let spots = sphere_grid(turn, 9.0);
            let target = Point3::new(900.0, 0.0, 40.0);
            let azimuth = rng.random_range(-1.0..1.0);
            let views = [
                crate::vision::location::camera_looking_at(target, azimuth, 2.9),
                crate::vision::location::camera_looking_at(
                    target,
                    azimuth + rng.random_range(0.6..1.6),
                    2.7,
                ),
            ];
            let missing = rng.random_range(0..49);
            let scene = observe(&spots, &views, Some(missing), true, &mut rng);
            let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
            let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
            let (right, wrong) = count_matches(&report, &scene);
            let without = MatchOptions {
                use_lattice: false,
                ..Default::default()
            };
            let plain = match_spots(&blobs, &views, &without).unwrap();
            let (plain_right, plain_wrong) = count_matches(&plain, &scene);
            assert_eq!(
                plain_wrong, 0,
                "trial {trial}: eq 3 alone made wrong matches"
            );
            plain_matched += plain_right;
            assert_eq!(wrong, 0, "trial {trial}: {wrong} wrong matches");
            assert_eq!(
                right, 48,
                "trial {trial}: {right} of 48 matched, report {report:?}"
            );
            total_ambiguous += report.ambiguous_dropped;
            total_resolved += report.resolved_by_lattice;
            for spot in &report.spots {
                let s = scene.identity[0][spot.blob_in_camera[0].unwrap()].unwrap();
                sum_squares += (spot.point_in_base - spots[s]).norm_squared();
                located += 1;
            }
        }
        println!(
            "12 trials, 49 spots, one missing in camera 1 and one spurious in camera 0: all 48 matched, 0 wrong; eq 3 ambiguities settled by the lattice {total_resolved}, dropped {total_ambiguous}; eq 3 alone (no lattice) matched {plain_matched} of {} with 0 wrong; location RMS {:.4} mm at sigma 0.2 px",
            12 * 48,
            (sum_squares / located as f64).sqrt()
        );
    }

    #[test]
    fn robustness_over_1000_random_scenes() {
        // Same scenes as above, 1000 seeds: a spurious blob within a few pixels of a real spot
        // (and within the ambiguity margin of eq 3) makes that spot ambiguous: it is dropped,
        // never mismatched.
        let mut rng = ChaCha8Rng::seed_from_u64(12345);
        let (mut complete, mut dropped_spots, mut wrong_total) = (0, 0, 0);
        let trials = 1000;
        for _ in 0..trials {
            let turn = rng.random_range(0.0..1.5);
            let spots = sphere_grid(turn, 9.0);
            let target = Point3::new(900.0, 0.0, 40.0);
            let azimuth = rng.random_range(-1.0..1.0);
            let views = [
                crate::vision::location::camera_looking_at(target, azimuth, 2.9),
                crate::vision::location::camera_looking_at(
                    target,
                    azimuth + rng.random_range(0.6..1.6),
                    2.7,
                ),
            ];
            let missing = rng.random_range(0..49);
            let scene = observe(&spots, &views, Some(missing), true, &mut rng);
            let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
            let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
            let (right, wrong) = count_matches(&report, &scene);
            wrong_total += wrong;
            dropped_spots += 48 - right;
            if right == 48 {
                complete += 1;
            }
        }
        println!(
            "{trials} random scenes (one missing, one spurious): {complete} with all 48 spots matched, {dropped_spots} spots dropped as ambiguous in total, {wrong_total} wrong matches"
        );
        assert_eq!(wrong_total, 0);
        assert!(complete >= 970, "{complete}");
    }

    #[test]
    fn the_lattice_settles_rows_that_eq3_cannot_tell_apart() {
        // Flat grid whose rows lie in the cameras' epipolar plane: every spot of a row has the
        // same eq 3 residual with every other spot of the row.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.2, 2.9),
            crate::vision::location::camera_looking_at(target, 1.3, 2.9),
        ];
        let (ka, kb) = (
            views[0].view_direction_in_base().unwrap(),
            views[1].view_direction_in_base().unwrap(),
        );
        let row = (ka.into_inner() - kb.into_inner()).normalize();
        let column = Vector3::z().cross(&row);
        let spots: Vec<Point3<f64>> = (0..49)
            .map(|k| {
                target + row * ((k % 7) as f64 - 3.0) * 9.0 + column * ((k / 7) as f64 - 3.0) * 9.0
            })
            .collect();
        let scene = observe(&spots, &views, Some(10), false, &mut rng);
        let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
        let without = MatchOptions {
            use_lattice: false,
            ..Default::default()
        };
        let plain = match_spots(&blobs, &views, &without).unwrap();
        let (plain_right, plain_wrong) = count_matches(&plain, &scene);
        let report = match_spots(&blobs, &views, &MatchOptions::default()).unwrap();
        let (right, wrong) = count_matches(&report, &scene);
        println!(
            "epipolar-aligned rows: eq 3 alone {plain_right} right, {plain_wrong} wrong, {} dropped; with the lattice {right} right, {wrong} wrong",
            plain.ambiguous_dropped
        );
        assert_eq!(plain_wrong, 0);
        assert!(plain.ambiguous_dropped > 20);
        assert_eq!((right, wrong), (48, 0));
    }

    #[test]
    fn three_cameras_match_every_spot_in_every_camera() {
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let spots = sphere_grid(0.4, 9.0);
        let target = Point3::new(900.0, 0.0, 40.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.1, 2.9),
            crate::vision::location::camera_looking_at(target, 1.2, 2.8),
            crate::vision::location::camera_looking_at(target, 2.3, 3.0),
        ];
        let noise = Normal::new(0.0, 0.2).unwrap();
        let mut blobs: Vec<Vec<Point2<f64>>> = Vec::new();
        let mut identity: Vec<Vec<usize>> = Vec::new();
        for view in &views {
            let mut order: Vec<usize> = (0..spots.len()).collect();
            order.shuffle(&mut rng);
            blobs.push(
                order
                    .iter()
                    .map(|&s| {
                        view.project(&spots[s])
                            + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
                    })
                    .collect(),
            );
            identity.push(order);
        }
        let lists: Vec<&[Point2<f64>]> = blobs.iter().map(|b| b.as_slice()).collect();
        let report = match_spots(&lists, &views, &MatchOptions::default()).unwrap();
        assert_eq!(report.spots.len(), 49);
        for spot in &report.spots {
            let truth = identity[0][spot.blob_in_camera[0].unwrap()];
            for camera in 1..3 {
                assert_eq!(
                    identity[camera][spot.blob_in_camera[camera].unwrap()],
                    truth
                );
            }
            assert!((spot.point_in_base - spots[truth]).norm() < 0.5);
        }
        assert!(report.unmatched_blobs.iter().all(|u| u.is_empty()));
    }

    #[test]
    fn perspective_cameras_match_through_flattening() {
        use crate::vision::flattening::tests::{Pinhole, cube};
        use crate::vision::{ViewSample, estimate_view, estimate_view_flattened};
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let target = Point3::new(900.0, 0.0, 40.0);
        let cameras = [
            Pinhole::looking_at(&target, 0.3, 1000.0),
            Pinhole::looking_at(&target, 1.3, 1000.0),
        ];
        let noise = Normal::new(0.0, 0.2).unwrap();
        let sample_points = cube(&mut rng, &target, 150.0, 40);
        let mut flattened = Vec::new();
        let mut orthographic = Vec::new();
        for camera in &cameras {
            let samples: Vec<ViewSample> = sample_points
                .iter()
                .map(|p| ViewSample {
                    point_in_base: *p,
                    pixel: camera.project(p)
                        + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                })
                .collect();
            orthographic.push(
                estimate_view(&samples, None, &Default::default())
                    .unwrap()
                    .params,
            );
            flattened.push(
                estimate_view_flattened(&samples, None, &camera.intrinsics, &Default::default())
                    .unwrap(),
            );
        }
        let spots = sphere_grid(0.5, 9.0);
        let a = |p: &Point3<f64>| cameras[0].project(p);
        let b = |p: &Point3<f64>| cameras[1].project(p);
        let scene = observe_with(&spots, [&a, &b], Some(20), true, &mut rng);
        let blobs: [&[Point2<f64>]; 2] = [&scene.blobs[0], &scene.blobs[1]];
        let report =
            match_spots_flattened(&blobs, &flattened, &Default::default(), &Default::default())
                .unwrap();
        let (right, wrong) = count_matches(&report, &scene);
        let orthographic_views = [orthographic[0], orthographic[1]];
        let plain = match_spots(&blobs, &orthographic_views, &Default::default()).unwrap();
        let (plain_right, plain_wrong) = count_matches(&plain, &scene);
        let rms = |report: &MatchReport| {
            (report
                .spots
                .iter()
                .map(|spot| {
                    let s = scene.identity[0][spot.blob_in_camera[0].unwrap()].unwrap();
                    (spot.point_in_base - spots[s]).norm_squared()
                })
                .sum::<f64>()
                / report.spots.len() as f64)
                .sqrt()
        };
        let rms_mm = rms(&report);
        println!(
            "pinhole cameras at 1 m: flattened matching {right} right, {wrong} wrong (location RMS {rms_mm:.3} mm); orthographic matching {plain_right} right, {plain_wrong} wrong (location RMS {:.3} mm)",
            rms(&plain)
        );
        assert_eq!((right, wrong), (48, 0));
        assert!(rms_mm < 0.3);
    }

    #[test]
    fn empty_and_tiny_blob_lists_match_nothing_without_failing() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            crate::vision::location::camera_looking_at(target, 0.2, 2.9),
            crate::vision::location::camera_looking_at(target, 1.3, 2.9),
        ];
        let empty: [Point2<f64>; 0] = [];
        let one = [Point2::new(640.0, 480.0)];
        for lists in [
            [&empty[..], &empty[..]],
            [&one[..], &empty[..]],
            [&empty[..], &one[..]],
        ] {
            let report = match_spots(&lists, &views, &Default::default()).unwrap();
            assert!(report.spots.is_empty());
        }
        assert!(lattice_coordinates(&one, 0.35).iter().all(|c| c.is_none()));
    }

    #[test]
    fn matching_errors_name_the_problem() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let view = crate::vision::location::camera_looking_at(target, 0.2, 2.9);
        let blobs = [Point2::new(1.0, 2.0)];
        let one: [&[Point2<f64>]; 1] = [&blobs];
        assert_eq!(
            match_spots(&one, &[view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: 1 camera(s) given, at least 2 are needed"
        );
        let two: [&[Point2<f64>]; 2] = [&blobs, &blobs];
        assert_eq!(
            match_spots(&two, &[view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: 1 view models for 2 blob lists (one per camera)"
        );
        let bad = [Point2::new(1.0, 2.0), Point2::new(f64::INFINITY, 0.0)];
        let two_bad: [&[Point2<f64>]; 2] = [&blobs, &bad];
        assert_eq!(
            match_spots(&two_bad, &[view, view], &Default::default())
                .unwrap_err()
                .to_string(),
            "matching: blob 1 of camera 1 has a non-finite centroid"
        );
        let options = MatchOptions {
            max_residual_px: -1.0,
            ..Default::default()
        };
        assert_eq!(
            match_spots(&two, &[view, view], &options)
                .unwrap_err()
                .to_string(),
            "matching: option max_residual_px = -1 is invalid, it must be finite and > 0"
        );
        let message = match_spots(&two, &[view, view], &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            message
                .starts_with("matching: location (eq 3): the cameras do not determine the point"),
            "{message}"
        );
    }
}
