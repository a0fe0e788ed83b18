//! Surface characterization (paper section III): laser on through the cell's digital output,
//! one frame per camera, laser off, one more frame per camera; spots detected in the
//! difference (laser on minus laser off, over a pedestal), so that nothing but the laser's
//! light remains: not the tool's markers, not the part's silhouette against a dark background
//! (where a background estimate over tiles fails); restricted to the camera's region (Fig. 5)
//! where the job gives one; then, once the views are known, spots matched across cameras (the
//! blobs that the cameras agree on by eq 3 and the grid's lattice order) and each located in
//! the base frame by the linear least squares of eq 3 (matched and located on flattened pixels
//! for flattened views).

use nalgebra::{Point2, Point3};

use crate::cell::{Active, Cell, CellSession, Frame};
use crate::surface::SurfaceModel;
use crate::surface::quadratic_fit::{QuadraticFitOptions, fit_quadratic, quadratic_jet};
use crate::vision::{
    Blob, BlobDetector, CameraRegion, Detection, FlattenedView, locate_flattened, match_spots,
    match_spots_flattened,
};

use super::calibrate::CameraView;
use super::settings::ManeuverSettings;
use super::{ManeuverError, ManeuverObserver, Step};

/// Largest eq 3 residual of a located spot, px (a mismatched pair fits far worse).
pub const MAX_SPOT_RESIDUAL_PX: f64 = 1.5;

/// How many standard deviations of a normal variable the outlier test's quantile lies above
/// the mean: 3.09, the 0.999 quantile (one true spot in a thousand is dropped).
pub const OUTLIER_QUANTILE_Z: f64 = 3.09;

/// Residuals below this never count as outliers, px (centroid noise).
pub const OUTLIER_FLOOR_PX: f64 = 0.25;

/// The `z` quantile of a chi-square variable of `dof` degrees of freedom, by Wilson and
/// Hilferty's cube-root normal approximation (within 3 % of the exact 0.999 quantile from one
/// degree of freedom up; `z = 0` gives the median).
fn chi_square_quantile(dof: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * dof);
    dof * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Drops the spots whose eq 3 misfit stands far above the others'. A spot seen by `n`
/// cameras has `phi = n r^2` (its residual `r`, px) of `2n - 3` degrees of freedom: with
/// centroids of one noise sigma, `phi / sigma^2` is chi-square. Sigma^2 is the median over
/// the spots of `phi` over its chi-square median; a spot whose `phi` exceeds sigma^2 times
/// its chi-square's [`OUTLIER_QUANTILE_Z`] quantile is not one spot's true images: a pair of
/// blobs matched wrongly (a lattice coordinate walked wrong at the grid's edge; one such
/// spot, 0.62 px against a median of 0.04 px, put 5.5 mm of error into the fit), or a spot
/// whose images were cut in some cameras (the arm's torch over part of it, seen from the
/// robot's side: on the pan-tilt panel, spots at 0.75 to 1.08 px against a median of 0.22 px
/// with four cameras lay 0.3 to 0.7 mm off the part). The test scales with the cameras: with
/// two, one spot's misfit has one degree of freedom and varies widely; with four, five, and
/// a residual twice the typical one is already far out.
fn drop_residual_outliers(spots: &mut Vec<LocatedSpot>) {
    if spots.len() < 4 {
        return;
    }
    let dof = |spot: &LocatedSpot| (2 * spot.pixels.iter().flatten().count()) as f64 - 3.0;
    let misfit =
        |spot: &LocatedSpot| spot.pixels.iter().flatten().count() as f64 * spot.residual_px.powi(2);
    let mut scaled: Vec<f64> = spots
        .iter()
        .filter(|spot| dof(spot) >= 1.0)
        .map(|spot| misfit(spot) / chi_square_quantile(dof(spot), 0.0))
        .collect();
    if scaled.len() < 4 {
        return;
    }
    scaled.sort_by(f64::total_cmp);
    let sigma2_px2 = scaled[scaled.len() / 2];
    spots.retain(|spot| {
        spot.residual_px <= OUTLIER_FLOOR_PX
            || dof(spot) < 1.0
            || misfit(spot) <= sigma2_px2 * chi_square_quantile(dof(spot), OUTLIER_QUANTILE_Z)
    });
}

/// Gray level added to laser on minus laser off, so that the difference keeps the sensor
/// noise's two sides and the detector's background and noise estimates stay unbiased.
pub const DIFFERENCE_PEDESTAL_GRAY: i16 = 16;

/// Laser on minus laser off, plus [`DIFFERENCE_PEDESTAL_GRAY`], clamped to 0..=255. Frames of
/// different sizes give the laser-on frame unchanged (the cell returned something odd; the
/// detector then sees what it always saw).
pub fn laser_difference(on: &Frame, off: &Frame) -> Frame {
    if on.dimensions() != off.dimensions() {
        return on.clone();
    }
    let mut out = on.clone();
    for (pixel, dark) in out.pixels_mut().zip(off.pixels()) {
        let value = i16::from(pixel.0[0]) - i16::from(dark.0[0]) + DIFFERENCE_PEDESTAL_GRAY;
        pixel.0[0] = value.clamp(0, 255) as u8;
    }
    out
}

/// A located spot more than this many robust standard deviations (1.4826 times the median
/// absolute height) off one quadratic through all the spots, and more than
/// [`OFF_SURFACE_FLOOR_MM`], is dropped as a mismatch.
pub const OFF_SURFACE_FACTOR: f64 = 6.0;

/// Heights off the quadratic below this never count as mismatches, mm: a single quadratic's
/// own misfit over the grid (1.8 mm at most on the shipped scenes, the ridged panel's); a more
/// curved part raises the robust deviation, and with it the limit, by itself (a torus flank of
/// 80 mm radius: 0.7 mm, so 4.1 mm, which drops its two mismatches 4.4 and 4.6 mm off).
pub const OFF_SURFACE_FLOOR_MM: f64 = 3.0;

/// Two located spots closer than this fraction of the grid's spacing (the median distance to
/// the nearest spot, across the surface) cannot both be laser spots. The beams fan out from
/// the laser head, so across the surface (seen from above) neighbouring hits lie one spacing
/// apart to within the part's relief over the head's distance: a few per cent on the shipped
/// cells, 10 % for a flank 40 mm high under a head 400 mm above it. A pair of blobs that are
/// not one spot (a spot of one camera paired with its neighbour's in another) lands between
/// the two true spots, half a spacing or a little more from one of them (a torus flank seen by
/// three cameras: 0.57 of the spacing, and 4.5 mm above the flank).
pub const CROWDED_FRACTION: f64 = 0.7;

/// Keeps one spot of every crowd: located spots closer together across the surface than
/// [`CROWDED_FRACTION`] of the grid's spacing are one spot located once right and again from a
/// mismatched pair (a corner blob of one camera paired with its neighbour's in the other).
/// The one kept is the one whose height lies nearest the surface the spots around the crowd
/// describe (within two spacings, the crowd left out): the least squares plane through them,
/// at its own place, where at least three of them span one; else their median height. (A
/// median height alone is the surface's height at the crowd only where the part is level:
/// on a flank it favours whichever spot lies nearer the middle of the spots' heights.)
fn drop_crowded_spots(spots: &mut Vec<LocatedSpot>) {
    let points: Vec<Point3<f64>> = spots.iter().map(|s| s.point_in_base).collect();
    if points.len() < 4 {
        return;
    }
    // Across the surface = in the base x-y plane: the cameras and the laser see the part from
    // above (the fit's own assumption, [`QuadraticFitOptions::up_in_base`]); a plane through
    // all the spots would tilt towards the mismatched ones.
    let local = points;
    let across = |a: usize, b: usize| (local[a].xy() - local[b].xy()).norm();
    let (_, spacing) = nearest_across_mm(&local);
    let crowded = CROWDED_FRACTION * spacing;
    let mut dropped = vec![false; local.len()];
    for a in 0..local.len() {
        let crowd: Vec<usize> = (0..local.len())
            .filter(|&b| !dropped[b] && (b == a || across(a, b) < crowded))
            .collect();
        if crowd.len() < 2 || dropped[a] {
            continue;
        }
        let around: Vec<Point3<f64>> = (0..local.len())
            .filter(|b| !crowd.contains(b) && !dropped[*b] && across(a, *b) < 2.0 * spacing)
            .map(|b| local[b])
            .collect();
        let Some(reference) = surface_around(&around) else {
            continue;
        };
        let off = |x: usize| (local[x].z - reference(&local[x])).abs();
        let keep = crowd
            .iter()
            .copied()
            .min_by(|&x, &y| off(x).total_cmp(&off(y)))
            .unwrap_or(a);
        for &b in &crowd {
            if b != keep {
                dropped[b] = true;
            }
        }
    }
    let mut index = 0;
    spots.retain(|_| {
        let keep = !dropped[index];
        index += 1;
        keep
    });
}

/// A located spot whose nearest neighbour across the surface lies farther than this many
/// times the grid's spacing (the median distance to the nearest spot) is not one of the grid's
/// hits: the grid's hits are neighbours, and a spot whose neighbours were all lost (hidden
/// from a camera, or dropped) still has a diagonal one within 1.5 spacings, or, at a corner,
/// one within 2.3.
pub const ISOLATED_FACTOR: f64 = 2.5;

/// Drops the spots far from every other: a pair of blobs that are not one spot, in cameras
/// whose epipolar lines happen to agree, can land anywhere (the torus quarter of the new-scene
/// test: one 100 mm beyond the grid, 0.01 px of eq 3 residual, which a consensus quadratic
/// through the flank can pass through as well as through the grid).
fn drop_isolated_spots(spots: &mut Vec<LocatedSpot>) {
    let points: Vec<Point3<f64>> = spots.iter().map(|s| s.point_in_base).collect();
    if points.len() < 4 {
        return;
    }
    let (nearest, spacing) = nearest_across_mm(&points);
    let limit = ISOLATED_FACTOR * spacing;
    let mut index = 0;
    spots.retain(|_| {
        let keep = nearest[index] <= limit;
        index += 1;
        keep
    });
}

/// Each point's distance to its nearest neighbour across the surface (in the base x-y plane,
/// as [`drop_crowded_spots`] explains), and the grid's spacing: their median. At least two
/// points.
pub(super) fn nearest_across_mm(points: &[Point3<f64>]) -> (Vec<f64>, f64) {
    let nearest: Vec<f64> = (0..points.len())
        .map(|a| {
            (0..points.len())
                .filter(|&b| b != a)
                .map(|b| (points[a].xy() - points[b].xy()).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut sorted = nearest.clone();
    sorted.sort_by(f64::total_cmp);
    let spacing = sorted[sorted.len() / 2];
    (nearest, spacing)
}

/// The height of the surface `around` describes, as a function of a point across it: the least
/// squares plane z = a + b x + c y through them where at least three span one, else their
/// median height; `None` without any.
fn surface_around(around: &[Point3<f64>]) -> Option<impl Fn(&Point3<f64>) -> f64> {
    if around.is_empty() {
        return None;
    }
    let mut heights: Vec<f64> = around.iter().map(|p| p.z).collect();
    heights.sort_by(f64::total_cmp);
    let median = heights[heights.len() / 2];
    let n = around.len() as f64;
    let centre = around
        .iter()
        .fold(nalgebra::Vector3::zeros(), |sum, p| sum + p.coords)
        / n;
    let mut normal = nalgebra::Matrix3::zeros();
    let mut rhs = nalgebra::Vector3::zeros();
    for p in around {
        let row = nalgebra::Vector3::new(1.0, p.x - centre.x, p.y - centre.y);
        normal += row * row.transpose();
        rhs += row * (p.z - centre.z);
    }
    // Three spots in a line leave the plane's tilt across them free.
    let plane = (around.len() >= 3)
        .then(|| normal.cholesky())
        .flatten()
        .filter(|c| c.l().diagonal().min() > 1e-3 * c.l().diagonal().max())
        .map(|c| c.solve(&rhs));
    Some(move |p: &Point3<f64>| match plane {
        Some(k) => centre.z + k[0] + k[1] * (p.x - centre.x) + k[2] * (p.y - centre.y),
        None => median,
    })
}

/// Spots per candidate quadratic of the consensus search.
const CONSENSUS_SAMPLE: usize = 10;

/// Candidate quadratics tried (random samples from a fixed seed: the same spots give the same
/// result).
const CONSENSUS_TRIALS: usize = 200;

/// Drops the spots that lie far off the surface the others describe: two cameras at the same
/// elevation share their epipolar planes with whole rows of the grid, and a row paired with
/// its neighbour's blobs passes eq 3 with residuals like the true pairs' while landing tens of
/// millimetres under the part (cameras at azimuths -90 and 0 degrees, 40 degrees
/// up, six such spots 25 to 75 mm deep among 40). A least squares quadratic through all the
/// spots bends towards such spots (at the grid's corners it fits them exactly), so the
/// reference is found by consensus: quadratics (eq 6) through random samples of
/// [`CONSENSUS_SAMPLE`] spots, the one with the most spots within [`OFF_SURFACE_FLOOR_MM`]
/// wins, refitted to those; every spot is then judged by its height off that fit against
/// [`OFF_SURFACE_FACTOR`] robust standard deviations (and the floor).
fn drop_off_surface_spots(spots: &mut Vec<LocatedSpot>) {
    use rand::SeedableRng;
    use rand::seq::index::sample;
    let points: Vec<Point3<f64>> = spots.iter().map(|s| s.point_in_base).collect();
    if points.len() <= CONSENSUS_SAMPLE {
        return;
    }
    let heights_under = |subset: &[Point3<f64>]| -> Option<Vec<f64>> {
        let fit = fit_quadratic(subset, &QuadraticFitOptions::default()).ok()?;
        Some(
            points
                .iter()
                .map(|p| {
                    let local = fit.local_from_base_point(p);
                    // The fit's own polynomial, without its support check (a spot being
                    // judged may lie outside the sample's hull).
                    (local.z - quadratic_jet(&fit.coefficients(), local.x, local.y).z_mm).abs()
                })
                .collect(),
        )
    };
    let inliers = |heights: &[f64]| -> Vec<Point3<f64>> {
        heights
            .iter()
            .zip(&points)
            .filter(|(h, _)| **h <= OFF_SURFACE_FLOOR_MM)
            .map(|(_, p)| *p)
            .collect()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_5907);
    let mut best: Option<Vec<f64>> = heights_under(&points);
    let mut best_count = best.as_deref().map_or(0, |h| inliers(h).len());
    for _ in 0..CONSENSUS_TRIALS {
        if best_count == points.len() {
            break;
        }
        let subset: Vec<Point3<f64>> = sample(&mut rng, points.len(), CONSENSUS_SAMPLE)
            .iter()
            .map(|i| points[i])
            .collect();
        if let Some(heights) = heights_under(&subset) {
            let count = inliers(&heights).len();
            if count > best_count {
                best_count = count;
                best = Some(heights);
            }
        }
    }
    let Some(best) = best else {
        return;
    };
    let Some(heights) = heights_under(&inliers(&best)) else {
        return;
    };
    let mut sorted = heights.clone();
    sorted.sort_by(f64::total_cmp);
    let sigma = 1.4826 * sorted[sorted.len() / 2];
    let limit = (OFF_SURFACE_FACTOR * sigma).max(OFF_SURFACE_FLOOR_MM);
    let mut index = 0;
    spots.retain(|_| {
        let keep = heights[index] <= limit;
        index += 1;
        keep
    });
}

/// The laser frames and what was detected in them.
#[derive(Debug, Clone)]
pub struct SpotFrames {
    /// Laser on, per camera.
    pub frames: Vec<Frame>,
    /// Laser off, per camera (captured right after).
    pub dark_frames: Vec<Frame>,
    /// Per camera, the blobs of the difference.
    pub detections: Vec<Detection>,
    /// Per camera, the blobs inside its region (all blobs where it has none).
    pub in_region: Vec<Vec<Blob>>,
    /// Per camera, the exposure its laser frames were taken at, relative to the cell's own (1:
    /// not shortened).
    pub exposure_scales: Vec<f64>,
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

/// A camera whose laser-off frame reads within [`SPOT_HEADROOM_GRAY`] of full scale over more
/// than this share of its region (its whole frame where it has none) gets a shorter exposure
/// for the laser capture: a spot adds nothing to a saturated background, and too little to a
/// nearly saturated one, and is lost there.
pub const SATURATED_SHARE_SHORTENED: f64 = 0.01;

/// The room a spot needs above its background, gray levels: the spot detector's threshold on
/// the laser-on minus laser-off difference (6 / sqrt 2 times the difference's noise, 12 to 17
/// gray at the twin's read noise of 2 to 3) and a level or two of profile. A plate under a
/// workshop lamp at 1.4 of its exposure read 235 to 254 over half its region but 255 over 0.1 %
/// of it, and its camera found 11 of the 49 spots; the shipped scenes at their exposure read
/// below 235 everywhere.
pub const SPOT_HEADROOM_GRAY: u8 = 20;

/// Refused when, at the shortest exposure the cell gives, more than this share is still
/// saturated: a quarter of the region, about a dozen of a 7x7 grid's spots, shows none (below
/// it the run goes on with the spots it sees).
pub const SATURATED_SHARE_REFUSED: f64 = 0.25;

/// Each shortening multiplies the camera's exposure by this.
pub const EXPOSURE_STEP: f64 = 0.6;

/// At most this many shortenings (0.6^4: 0.13 of the exposure; the spots, at a few times full
/// scale at the nominal exposure, stay above the noise).
pub const MAX_SHORTENINGS: usize = 4;

/// The share of `frame`'s pixels inside `region` (the whole frame without one) that read 255.
pub fn saturated_share(frame: &Frame, region: Option<&CameraRegion>) -> f64 {
    share_at_or_above(frame, region, u8::MAX)
}

/// The share of `frame`'s pixels inside `region` (the whole frame without one) that read
/// `level_gray` or more.
pub fn share_at_or_above(frame: &Frame, region: Option<&CameraRegion>, level_gray: u8) -> f64 {
    let (width, height) = frame.dimensions();
    let (mut x0, mut y0, mut x1, mut y1) = (0u32, 0u32, width, height);
    if let Some(region) = region {
        let clamp = |v: f64, hi: u32| v.clamp(0.0, f64::from(hi)) as u32;
        let xs = region.vertices_px().iter().map(|p| p.x);
        let ys = region.vertices_px().iter().map(|p| p.y);
        x0 = clamp(xs.clone().fold(f64::INFINITY, f64::min).floor(), width);
        x1 = clamp(xs.fold(f64::NEG_INFINITY, f64::max).ceil(), width);
        y0 = clamp(ys.clone().fold(f64::INFINITY, f64::min).floor(), height);
        y1 = clamp(ys.fold(f64::NEG_INFINITY, f64::max).ceil(), height);
    }
    let (mut inside, mut saturated) = (0usize, 0usize);
    for y in y0..y1 {
        for x in x0..x1 {
            let centre = Point2::new(f64::from(x) + 0.5, f64::from(y) + 0.5);
            if region.is_none_or(|r| r.contains(&centre)) {
                inside += 1;
                saturated += usize::from(frame.get_pixel(x, y)[0] >= level_gray);
            }
        }
    }
    if inside == 0 {
        0.0
    } else {
        saturated as f64 / inside as f64
    }
}

/// Laser on, capture every camera `frames` times, laser off (also when a capture fails),
/// capture every camera `frames` times again; each camera's frames averaged
/// ([`mean_frame`]).
fn capture_laser_pair<B: Cell>(
    session: &mut CellSession<B, Active>,
    cameras: usize,
    frames: usize,
    observer: &mut dyn ManeuverObserver,
) -> Result<(Vec<Frame>, Vec<Frame>), ManeuverError> {
    let frames = frames.max(1);
    session
        .set_laser(true)
        .map_err(ManeuverError::cell("characterization: laser on"))?;
    let captured = capture_averaged(session, cameras, frames, &mut |camera| {
        observer.progress(Step::CaptureSpots, camera + 1, cameras);
    });
    let off = session.set_laser(false);
    let lit = captured.map_err(ManeuverError::cell("characterization: capture"))?;
    off.map_err(ManeuverError::cell("characterization: laser off"))?;
    let dark = capture_averaged(session, cameras, frames, &mut |_| {}).map_err(
        ManeuverError::cell("characterization: capture with the laser off"),
    )?;
    Ok((lit, dark))
}

/// Every camera captured `frames` times in turn, each camera's frames averaged.
fn capture_averaged<B: Cell>(
    session: &mut CellSession<B, Active>,
    cameras: usize,
    frames: usize,
    done: &mut dyn FnMut(usize),
) -> Result<Vec<Frame>, crate::cell::CellError> {
    let mut taken: Vec<Vec<Frame>> = vec![Vec::with_capacity(frames); cameras];
    for _ in 0..frames {
        for (camera, list) in taken.iter_mut().enumerate() {
            list.push(session.capture(camera)?);
        }
    }
    Ok(taken
        .into_iter()
        .enumerate()
        .map(|(camera, list)| {
            done(camera);
            mean_frame(&list)
        })
        .collect())
}

/// The pixel-wise mean of frames of one camera, rounded to the nearest gray level (one frame:
/// itself). A still scene's frames differ by their sensor noise alone, which the mean of `k`
/// divides by sqrt(k); a laser spot's speckle is the same in every frame and stays. Frames of
/// another size than the first are left out.
pub fn mean_frame(frames: &[Frame]) -> Frame {
    let Some(first) = frames.first() else {
        return Frame::new(0, 0);
    };
    let same: Vec<&Frame> = frames
        .iter()
        .filter(|f| f.dimensions() == first.dimensions())
        .collect();
    if same.len() == 1 {
        return first.clone();
    }
    let count = same.len() as u32;
    let mut out = first.clone();
    for (i, pixel) in out.pixels_mut().enumerate() {
        let sum: u32 = same.iter().map(|f| u32::from(f.as_raw()[i])).sum();
        pixel.0[0] = ((sum + count / 2) / count).min(255) as u8;
    }
    out
}

/// The laser frames (on, off), each camera's exposure shortened (through the cell, where it
/// can) while its laser-off frame saturates over its region. `scales` holds what each camera
/// was set to, which is what its returned frames were taken at, and what the caller restores
/// whatever happens.
fn capture_unsaturated<B: Cell>(
    session: &mut CellSession<B, Active>,
    settings: &ManeuverSettings,
    observer: &mut dyn ManeuverObserver,
    scales: &mut [f64],
) -> Result<(Vec<Frame>, Vec<Frame>), ManeuverError> {
    let cameras = scales.len();
    let mut adjustable = vec![true; cameras];
    let mut shortenings = 0;
    loop {
        let (frames, dark_frames) =
            capture_laser_pair(session, cameras, settings.laser_frames, observer)?;
        let shares: Vec<f64> = dark_frames
            .iter()
            .enumerate()
            .map(|(camera, dark)| {
                let region = settings.regions.get(camera).and_then(Option::as_ref);
                share_at_or_above(dark, region, u8::MAX - SPOT_HEADROOM_GRAY)
            })
            .collect();
        let mut shortened = false;
        if shortenings < MAX_SHORTENINGS {
            for camera in 0..cameras {
                if shares[camera] > SATURATED_SHARE_SHORTENED && adjustable[camera] {
                    let next = scales[camera] * EXPOSURE_STEP;
                    adjustable[camera] = session
                        .set_exposure_scale(camera, next)
                        .map_err(ManeuverError::cell("characterization: exposure"))?;
                    if adjustable[camera] {
                        scales[camera] = next;
                        shortened = true;
                    }
                }
            }
        }
        if shortened {
            shortenings += 1;
            continue;
        }
        if let Some((camera, &share)) = shares
            .iter()
            .enumerate()
            .find(|(_, share)| **share > SATURATED_SHARE_REFUSED)
        {
            return Err(ManeuverError::Saturated {
                camera,
                saturated_percent: 100.0 * share,
                accepted_percent: 100.0 * SATURATED_SHARE_REFUSED,
                exposure_scale: scales[camera],
                adjustable: adjustable[camera],
            });
        }
        return Ok((frames, dark_frames));
    }
}

/// Laser on, capture every camera, laser off (also when a capture fails), capture every
/// camera again, detect in the difference, restrict to the regions. A camera whose laser-off
/// frame saturates over its region is captured again at a shorter exposure (up to
/// [`MAX_SHORTENINGS`] times [`EXPOSURE_STEP`]), and every camera's exposure is restored after.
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
    let mut scales = vec![1.0; cameras];
    let captured = capture_unsaturated(session, settings, observer, &mut scales);
    // Restore every shortened exposure, whatever the capture did (the markers are seen at the
    // exposure the cell was set up with).
    let mut restored = Ok(());
    for (camera, scale) in scales.iter().enumerate() {
        if *scale != 1.0 {
            let result = session.set_exposure_scale(camera, 1.0).map(|_| ());
            restored = restored.and(result);
        }
    }
    let (frames, dark_frames) = captured?;
    restored.map_err(ManeuverError::cell("characterization: exposure restored"))?;
    let mut detections = Vec::with_capacity(cameras);
    for (camera, (frame, dark)) in frames.iter().zip(&dark_frames).enumerate() {
        let detection = detector
            .detect_clipped(&laser_difference(frame, dark), Some(frame))
            .map_err(|source| ManeuverError::Detection {
                step: "characterization",
                camera,
                source,
            })?;
        detections.push(detection);
    }
    let mut spot_frames = SpotFrames {
        frames,
        dark_frames,
        detections,
        in_region: Vec::new(),
        exposure_scales: scales,
    };
    spot_frames.restrict(&settings.regions);
    for (camera, (frame, (detection, kept))) in spot_frames
        .frames
        .iter()
        .zip(spot_frames.detections.iter().zip(&spot_frames.in_region))
        .enumerate()
    {
        observer.spot_frame(camera, frame, detection, kept);
    }
    Ok(spot_frames)
}

impl SpotFrames {
    /// Keep, per camera, the detected blobs inside its region of `regions` (all of them where
    /// it has none): at the capture, and again when the operator redraws a region after it.
    pub fn restrict(&mut self, regions: &[Option<CameraRegion>]) {
        self.in_region = self
            .detections
            .iter()
            .enumerate()
            .map(
                |(camera, detection)| match regions.get(camera).and_then(Option::as_ref) {
                    Some(region) => region.filter_blobs(&detection.blobs).0,
                    None => detection.blobs.clone(),
                },
            )
            .collect();
    }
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
    drop_isolated_spots(&mut spots);
    drop_crowded_spots(&mut spots);
    drop_off_surface_spots(&mut spots);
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

#[cfg(test)]
mod tests {
    use image::Luma;

    use super::*;

    #[test]
    fn the_mean_of_k_frames_divides_their_noise_by_the_root_of_k() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        // A flat 100-gray scene under 6 gray of sensor noise, 4 and 16 frames.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 6.0).unwrap();
        let mut frame = || {
            let mut f = Frame::new(200, 100);
            for p in f.pixels_mut() {
                p.0[0] = (100.0_f64 + noise.sample(&mut rng))
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
            f
        };
        let std_of = |f: &Frame| {
            let values: Vec<f64> = f.pixels().map(|p| f64::from(p.0[0])).collect();
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
        };
        for k in [4usize, 16] {
            let frames: Vec<Frame> = (0..k).map(|_| frame()).collect();
            let single = std_of(&frames[0]);
            let mean = std_of(&mean_frame(&frames));
            // The mean's own rounding adds 1/sqrt(12) gray in quadrature.
            let expected = ((single / (k as f64).sqrt()).powi(2) + 1.0 / 12.0).sqrt();
            assert!(
                (mean / expected - 1.0).abs() < 0.05,
                "{k} frames: {mean:.3} gray against {expected:.3}"
            );
        }
        // One frame is itself; a frame of another size is left out.
        let one = frame();
        assert_eq!(mean_frame(std::slice::from_ref(&one)), one);
        assert_eq!(mean_frame(&[one.clone(), Frame::new(3, 3)]), one);
    }

    /// The 7x7 grid's spots on the R120 sphere's top (centre at base z 70): 11.7 mm apart.
    fn sphere_grid() -> Vec<Point3<f64>> {
        let mut out = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (11.7 * f64::from(i), 11.7 * f64::from(j));
                out.push(Point3::new(
                    850.0 + x,
                    y,
                    70.0 + (120.0_f64.powi(2) - x * x - y * y).sqrt(),
                ));
            }
        }
        out
    }

    fn spots(points: &[Point3<f64>]) -> Vec<LocatedSpot> {
        points
            .iter()
            .map(|p| LocatedSpot {
                point_in_base: *p,
                residual_px: 0.1,
                pixels: vec![None, None],
            })
            .collect()
    }

    /// Spots at a fixed point seen by `cameras` cameras with these residuals.
    fn seen_with(cameras: usize, residuals_px: &[f64]) -> Vec<LocatedSpot> {
        residuals_px
            .iter()
            .map(|&residual_px| LocatedSpot {
                point_in_base: Point3::origin(),
                residual_px,
                pixels: vec![Some(Point2::origin()); cameras],
            })
            .collect()
    }

    #[test]
    fn the_chi_square_quantiles_are_the_tables() {
        // Exact values from the chi-square tables: the 0.999 quantile of 1, 5 and 13 degrees
        // of freedom (two, four and eight cameras), and the median of 1 and 5.
        for (dof, z, exact) in [
            (1.0, OUTLIER_QUANTILE_Z, 10.828),
            (5.0, OUTLIER_QUANTILE_Z, 20.515),
            (13.0, OUTLIER_QUANTILE_Z, 34.528),
            (1.0, 0.0, 0.4549),
            (5.0, 0.0, 4.3515),
        ] {
            let approx = chi_square_quantile(dof, z);
            assert!(
                (approx / exact - 1.0).abs() < 0.035,
                "dof {dof}, z {z}: {approx} against {exact}"
            );
        }
    }

    #[test]
    fn a_spot_cut_in_some_of_four_cameras_is_dropped_by_its_misfit() {
        // Four cameras: true spots at 0.15 to 0.30 px; one at 0.9 px (its images cut by the
        // torch in two cameras). Five times the median residual (1.1 px) kept it.
        let mut residuals: Vec<f64> = (0..48).map(|k| 0.15 + 0.15 * k as f64 / 47.0).collect();
        residuals.push(0.9);
        let mut spots = seen_with(4, &residuals);
        drop_residual_outliers(&mut spots);
        assert_eq!(spots.len(), 48);
        assert!(spots.iter().all(|s| s.residual_px <= 0.3));
    }

    #[test]
    fn with_two_cameras_the_wide_tail_of_one_degree_of_freedom_is_kept() {
        // Two cameras: residuals 0.02 to 0.2 px (median 0.11). One degree of freedom: 0.45 px
        // lies within the 0.999 quantile (0.54 px here), 0.6 px beyond it.
        let mut residuals: Vec<f64> = (0..47).map(|k| 0.02 + 0.18 * k as f64 / 46.0).collect();
        residuals.extend([0.45, 0.6]);
        let mut spots = seen_with(2, &residuals);
        drop_residual_outliers(&mut spots);
        assert_eq!(spots.len(), 48);
        assert!(spots.iter().any(|s| s.residual_px == 0.45));
        assert!(spots.iter().all(|s| s.residual_px < 0.6));
    }

    #[test]
    fn the_difference_keeps_the_laser_and_drops_what_both_frames_show() {
        let mut off = Frame::from_pixel(8, 4, Luma([60]));
        off.put_pixel(1, 1, Luma([255])); // a marker, in both frames
        let mut on = off.clone();
        on.put_pixel(5, 2, Luma([250])); // a spot
        let difference = laser_difference(&on, &off);
        assert_eq!(
            difference.get_pixel(1, 1).0[0] as i16,
            DIFFERENCE_PEDESTAL_GRAY
        );
        assert_eq!(
            difference.get_pixel(0, 0).0[0] as i16,
            DIFFERENCE_PEDESTAL_GRAY
        );
        assert_eq!(
            difference.get_pixel(5, 2).0[0] as i16,
            250 - 60 + DIFFERENCE_PEDESTAL_GRAY
        );
        // Darker with the laser on (sensor noise) stays above zero by the pedestal.
        on.put_pixel(3, 3, Luma([55]));
        assert_eq!(
            laser_difference(&on, &off).get_pixel(3, 3).0[0] as i16,
            DIFFERENCE_PEDESTAL_GRAY - 5
        );
    }

    #[test]
    fn a_true_grid_keeps_every_spot() {
        let mut located = spots(&sphere_grid());
        drop_isolated_spots(&mut located);
        drop_crowded_spots(&mut located);
        drop_off_surface_spots(&mut located);
        assert_eq!(located.len(), 49);
    }

    #[test]
    fn mismatched_pairs_on_a_flank_are_dropped_and_their_true_neighbours_kept() {
        // The spots of the torus quarter of the new-scene test (R 250, r 80 mm, its flank 30
        // degrees from level, three cameras), in the fit's frame, as located: a 5 x 7 grid
        // 11 to 14 mm apart and three spots at x = 30.3 mm, 0.57 of the spacing beyond the
        // last column and 4.5 mm above the flank (one camera's blob paired with its
        // neighbour's in another). The consensus quadratic misfits the flank by 1.7 mm, so
        // the three pass its 6 robust sigmas.
        let located_mm: [[f64; 3]; 38] = [
            [-3.55, 35.07, 1.407],
            [9.53, 35.59, 0.240],
            [-15.60, 34.79, 0.573],
            [-26.97, 34.67, -1.923],
            [24.26, 36.45, -3.827],
            [-3.68, 23.31, 1.862],
            [9.26, 23.69, 0.942],
            [-15.62, 23.13, 0.846],
            [-26.91, 23.07, -1.801],
            [23.79, 24.21, -2.785],
            [-3.74, 11.65, 2.137],
            [30.26, 11.68, 2.221],
            [9.14, 11.82, 1.300],
            [-15.64, 11.56, 1.015],
            [-26.89, 11.52, -1.714],
            [23.51, 12.08, -2.184],
            [30.36, 0.00, 2.428],
            [-3.73, -0.02, 2.214],
            [9.10, 0.02, 1.428],
            [-15.61, -0.02, 1.038],
            [-26.86, -0.01, -1.702],
            [23.44, 0.06, -1.987],
            [30.33, -12.06, 2.256],
            [-3.70, -11.64, 2.104],
            [9.16, -11.76, 1.319],
            [-15.61, -11.55, 1.018],
            [-26.84, -11.53, -1.737],
            [23.52, -12.02, -2.182],
            [-3.61, -23.29, 1.856],
            [-15.58, -23.14, 0.854],
            [9.33, -23.59, 0.918],
            [-26.85, -23.09, -1.801],
            [23.87, -24.15, -2.775],
            [-3.45, -35.05, 1.393],
            [-15.52, -34.80, 0.558],
            [9.64, -35.54, 0.226],
            [-26.88, -34.69, -1.922],
            [24.34, -36.40, -3.810],
        ];
        let mut points: Vec<Point3<f64>> = located_mm
            .iter()
            .map(|p| Point3::new(850.0 + p[0], p[1], 500.0 + p[2]))
            .collect();
        let grid_and_crowds = points.clone();
        // And the same run's spot 100 mm beyond the grid, with an eq 3 residual of 0.01 px.
        points.push(Point3::new(850.0 + 123.2, 0.1, 500.0 - 30.8));
        let mut located = spots(&points);
        drop_isolated_spots(&mut located);
        drop_crowded_spots(&mut located);
        drop_off_surface_spots(&mut located);
        let kept: Vec<Point3<f64>> = located.iter().map(|s| s.point_in_base).collect();
        let expected: Vec<Point3<f64>> = grid_and_crowds
            .iter()
            .copied()
            .filter(|p| p.x < 850.0 + 30.0)
            .collect();
        assert_eq!(kept, expected);
    }

    #[test]
    fn mismatched_spots_under_the_part_are_dropped() {
        // A failure seen on a camera layout: six spots of a row paired with the wrong blobs, 25 to 75 mm
        // under the part, and two phantoms a few mm from a corner spot (the corner's mismatch
        // in the other camera), 50 and 65 mm deep.
        let grid = sphere_grid();
        let mut points = grid.clone();
        for (k, depth) in [25.0, 35.0, 45.0, 55.0, 65.0, 75.0].iter().enumerate() {
            let p = grid[7 + k];
            points.push(Point3::new(p.x + 3.0, p.y + 1.0, p.z - depth));
        }
        let corner = grid[0];
        points.push(Point3::new(corner.x - 3.9, corner.y - 3.6, corner.z - 65.0));
        points.push(Point3::new(corner.x - 2.8, corner.y - 2.5, corner.z - 50.0));
        let mut located = spots(&points);
        drop_isolated_spots(&mut located);
        drop_crowded_spots(&mut located);
        drop_off_surface_spots(&mut located);
        let kept: Vec<Point3<f64>> = located.iter().map(|s| s.point_in_base).collect();
        assert_eq!(kept, grid);
    }
}
