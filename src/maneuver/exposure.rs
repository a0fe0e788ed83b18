//! The marker frames' exposure: where the part shines as bright as the LED markers, a frame is
//! taken again at a shorter exposure (the markers stay, the part dims), in calibration (judged
//! over the whole frame, before any view) and in the correction visits (judged in rings
//! around the markers' predicted pixels). The laser frames' own shortening is in
//! [`super::characterize`]; both restore the cell's exposure after.

use nalgebra::{Isometry3, Point2};

use crate::cell::{Active, Cell, CellSession};

use super::ManeuverError;
use super::calibrate::CameraView;
use super::settings::ManeuverSettings;

/// A marker frame with more than this share of its pixels at the markers' gray level (the
/// detector's, `marker_level_gray`) and fewer markers found than the tool has is taken again at
/// a shorter exposure: the LED markers (a few times full scale, and some 0.2 % of a frame)
/// survive it, the part that shines as bright as they do around them does not (a cylinder
/// plate seen from 65 degrees up at 1.55 of its exposure reads above the level over 6.5 % of
/// its calibration frames but 255 over 0.3 %, and its camera found no marker in 20 poses).
pub const MARKER_BRIGHT_SHARE: f64 = 0.01;

/// The gray level at which the marker detector takes a pixel for a marker: its fixed level, or
/// full scale under the auto threshold.
pub(crate) fn marker_level_gray(settings: &ManeuverSettings) -> u8 {
    match settings.marker_detector.threshold {
        crate::vision::Threshold::Fixed { level_gray } => level_gray,
        crate::vision::Threshold::Auto { .. } => u8::MAX,
    }
}

/// `camera`'s exposure shortened by [`super::characterize::EXPOSURE_STEP`] from `scale`
/// (updated); false where the cell takes no exposure setting or the shortest
/// ([`super::characterize::EXPOSURE_STEP`] to the power
/// [`super::characterize::MAX_SHORTENINGS`]) is reached.
pub(crate) fn shorten_exposure<B: Cell>(
    session: &mut CellSession<B, Active>,
    camera: usize,
    scale: &mut f64,
    step: &'static str,
) -> Result<bool, ManeuverError> {
    use super::characterize::{EXPOSURE_STEP, MAX_SHORTENINGS};
    let next = *scale * EXPOSURE_STEP;
    let shortest = EXPOSURE_STEP.powi(MAX_SHORTENINGS as i32);
    if next < shortest * (1.0 - 1e-9) {
        return Ok(false);
    }
    if !session
        .set_exposure_scale(camera, next)
        .map_err(ManeuverError::cell(step))?
    {
        return Ok(false);
    }
    *scale = next;
    Ok(true)
}

/// Where a camera should see the tool's markers: each one's pixel and radius in pixels, from
/// the nominal kinematics through the camera's current view.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedMarkers {
    pub centres_px: Vec<Point2<f64>>,
    pub radii_px: Vec<f64>,
}

impl ExpectedMarkers {
    /// The markers of `layout` on the flange at `base_from_flange`, seen through `view`.
    pub fn new(
        view: &CameraView,
        layout: &crate::vision::MarkerLayout,
        base_from_flange: &Isometry3<f64>,
    ) -> Self {
        let scale_px_per_mm = view.params().scale_px_per_mm();
        let (centres_px, radii_px) = layout
            .markers()
            .iter()
            .map(|m| {
                (
                    view.project(&(base_from_flange * m.position_in_flange)),
                    m.radius_mm * scale_px_per_mm,
                )
            })
            .unzip();
        Self {
            centres_px,
            radii_px,
        }
    }
}

/// The ring around an expected marker whose saturation is measured: from
/// `RING_INNER_RADII` radii plus [`RING_MARGIN_PX`] (the marker's own disk and the views'
/// error kept out) to `RING_OUTER_RADII` radii plus twice that.
const RING_INNER_RADII: f64 = 1.5;
const RING_OUTER_RADII: f64 = 4.0;
const RING_MARGIN_PX: f64 = 4.0;

/// A marker frame whose rings around the expected markers reach the markers' gray level over
/// more than this share is taken again at a shorter exposure when a marker is missing: the
/// part behind the markers is as bright as they are and swallows their blobs.
pub const MARKER_RING_BRIGHT_SHARE: f64 = 0.03;

/// The share of pixels at `level_gray` or above (what the marker detector takes for a marker)
/// in the rings around the expected markers (0 when no ring lies in the frame), the accepted
/// `blobs` (the markers found, whatever their size) left out with a margin.
pub fn bright_around_markers(
    frame: &crate::cell::Frame,
    expected: &ExpectedMarkers,
    blobs: &[crate::vision::Blob],
    level_gray: u8,
) -> f64 {
    let found: Vec<(Point2<f64>, f64)> = blobs
        .iter()
        .map(|b| {
            let radius_px = (f64::from(b.area_px) / std::f64::consts::PI).sqrt();
            (b.centroid_px, radius_px + RING_MARGIN_PX)
        })
        .collect();
    let (width, height) = frame.dimensions();
    let (mut inside, mut bright) = (0usize, 0usize);
    for (centre, &radius_px) in expected.centres_px.iter().zip(&expected.radii_px) {
        let inner = RING_INNER_RADII * radius_px + RING_MARGIN_PX;
        let outer = RING_OUTER_RADII * radius_px + 2.0 * RING_MARGIN_PX;
        let clamp = |v: f64, hi: u32| v.clamp(0.0, f64::from(hi)) as u32;
        let (x0, x1) = (
            clamp((centre.x - outer).floor(), width),
            clamp((centre.x + outer).ceil(), width),
        );
        let (y0, y1) = (
            clamp((centre.y - outer).floor(), height),
            clamp((centre.y + outer).ceil(), height),
        );
        for y in y0..y1 {
            for x in x0..x1 {
                let pixel = Point2::new(f64::from(x) + 0.5, f64::from(y) + 0.5);
                let distance = (pixel - centre).norm();
                if (inner..=outer).contains(&distance)
                    && found.iter().all(|(c, r)| (pixel - c).norm() > *r)
                {
                    inside += 1;
                    bright += usize::from(frame.get_pixel(x, y)[0] >= level_gray);
                }
            }
        }
    }
    if inside == 0 {
        0.0
    } else {
        bright as f64 / inside as f64
    }
}

/// Every camera back at the cell's own exposure where a marker frame shortened it.
pub(crate) fn restore_exposures<B: Cell>(
    session: &mut CellSession<B, Active>,
    scales: &[f64],
    step: &'static str,
) -> Result<(), ManeuverError> {
    for (camera, &scale) in scales.iter().enumerate() {
        if scale != 1.0 {
            session
                .set_exposure_scale(camera, 1.0)
                .map_err(ManeuverError::cell(step))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use image::{GrayImage, Luma};

    use super::*;
    use crate::plan::Strategy;
    use crate::scene::Scene;
    use crate::vision::BlobDetector;

    fn disk(frame: &mut GrayImage, u: f64, v: f64, radius_px: f64, level: u8) {
        for (x, y, pixel) in frame.enumerate_pixels_mut() {
            let d = ((f64::from(x) + 0.5 - u).powi(2) + (f64::from(y) + 0.5 - v).powi(2)).sqrt();
            if d <= radius_px {
                *pixel = Luma([level]);
            }
        }
    }

    /// Four markers of radius 6 px over a dark part, then over one at the markers' level: the
    /// rings read 0 (the markers' own disks, found as blobs, left out, and their halos within
    /// the margin) and then nearly 1; the same frame over a part at 230 reads 0.
    #[test]
    fn the_rings_around_the_markers_read_the_part_behind_them() {
        let centres = [
            (300.0, 200.0),
            (360.0, 210.0),
            (320.0, 260.0),
            (280.0, 240.0),
        ];
        let expected = ExpectedMarkers {
            centres_px: centres.iter().map(|&(u, v)| Point2::new(u, v)).collect(),
            radii_px: vec![6.0; 4],
        };
        let scene = Scene::load("scenes/plate_cylinder.toml").unwrap();
        let settings = ManeuverSettings::from_scene(&scene, Strategy::Naive).unwrap();
        let level = marker_level_gray(&settings);
        let detector = BlobDetector::new(settings.marker_detector.clone()).unwrap();
        let share = |part: u8| {
            let mut frame = GrayImage::from_pixel(640, 480, Luma([60]));
            for (x, y, pixel) in frame.enumerate_pixels_mut() {
                if (200..460).contains(&x) && (150..330).contains(&y) {
                    *pixel = Luma([part]);
                }
            }
            for (u, v) in centres {
                // Each marker 1.5 px off its prediction, as a view's error puts it.
                disk(&mut frame, u + 1.5, v, 6.0, 255);
            }
            let found = detector.detect(&frame).unwrap();
            bright_around_markers(&frame, &expected, &found.blobs, level)
        };
        assert_eq!(share(120), 0.0);
        assert_eq!(share(230), 0.0);
        assert!(share(level) > 0.9, "{}", share(level));
        assert!(share(level) > MARKER_RING_BRIGHT_SHARE);
    }
}
