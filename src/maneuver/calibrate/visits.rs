//! The sample poses visited: the arm moved to each, every camera's frame taken (at a shorter
//! exposure where the part swallows the markers) and its markers identified; and the poses
//! that replace those a camera does not see, nudged up or into the box.

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::cell::{Active, Cell, CellSession, JointsRad};
use crate::vision::{BlobDetector, identify_markers};

use super::{MIN_MARKERS_PER_POSE, MarkerPixels, calibration_poses, move_to, solve_poses};
use crate::maneuver::exposure::{MARKER_BRIGHT_SHARE, marker_level_gray, shorten_exposure};
use crate::maneuver::refine::MAX_MARKER_ELONGATION;
use crate::maneuver::settings::{CalibrationRegion, ManeuverSettings};
use crate::maneuver::{ManeuverError, ManeuverObserver};

/// What one sample pose gave.
pub(super) struct Visit {
    /// The joints read back.
    pub(super) joints_rad: JointsRad,
    /// Nominal FK of the joints read back.
    pub(super) base_from_flange: Isometry3<f64>,
    pub(super) weight: f64,
    /// Blob centroids per camera.
    pub(super) blobs: Vec<Vec<Point2<f64>>>,
    /// Per camera, (marker in flange, pixel) of the identified markers.
    pub(super) pixels: Vec<Option<MarkerPixels>>,
}

/// Sample weight: 1 at the region centre, falling off as 1 / (1 + (d / L)^2), L the box's
/// half diagonal.
fn weight(region: &CalibrationRegion, tcp_in_base: &Point3<f64>) -> f64 {
    let half_diagonal = (region.size_mm.norm() / 2.0).max(1.0);
    let d = (tcp_in_base - region.centre_in_base).norm() / half_diagonal;
    1.0 / (1.0 + d * d)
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

/// Moves to sample poses and records what every camera saw there.
pub(super) struct PoseVisitor<'a> {
    pub(super) detector: &'a BlobDetector,
    pub(super) cameras: usize,
    /// Per camera, the exposure its marker frames are taken at (sticky over the poses).
    pub(super) exposure_scales: &'a mut [f64],
    /// (pose, camera, why) of every failed identification.
    pub(super) skipped: &'a mut Vec<(usize, usize, String)>,
}

impl PoseVisitor<'_> {
    pub(super) fn visit<B: Cell>(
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
                    && crate::maneuver::characterize::share_at_or_above(&frame, None, level_gray)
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
    pub(super) fn replace_unseen<B: Cell>(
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

#[cfg(test)]
mod tests {
    use super::*;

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
