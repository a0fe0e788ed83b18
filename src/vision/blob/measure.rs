//! Step 4 of the blob detector: a component's extent, its intensity-weighted moments, the
//! rejections they decide, and its subpixel centre (the disk centroid, or the Gaussian fit).

use nalgebra::{Matrix2, Point2, Vector2};

use super::background::Background;
use super::{Blob, BlobDetector, CentroidMethod, PixelBox, RejectReason};
use crate::vision::spot_fit::{SpotSample, fit_gaussian_spot};

impl BlobDetector {
    /// Measures one connected component (pixel indices) or says why it is rejected.
    pub(super) fn measure(
        &self,
        pixels: &[u8],
        sensor: Option<&[u8]>,
        width: u32,
        height: u32,
        background: &Background,
        component: &[u32],
    ) -> Result<Blob, RejectReason> {
        let s = &self.settings;
        let area = component.len();
        let bbox = self.checked_extent(width, height, component)?;
        let moments = Moments::of(pixels, width, background, component, &bbox)?;
        if moments.elongation > s.max_elongation {
            return Err(RejectReason::Elongated);
        }

        let radius_px = (area as f64 / std::f64::consts::PI).sqrt() + s.centroid_margin_px;
        let (centroid_index_px, signal_gray) = disk_centroid(
            pixels,
            width,
            height,
            match s.centroid_below_peak_gray {
                Some(below) => Floor::Level(f64::from(moments.peak) - below),
                None => Floor::Background(background),
            },
            moments.start,
            radius_px,
        );
        let fit = match s.centroid_method {
            CentroidMethod::Moments => None,
            CentroidMethod::GaussianFit => {
                let clipped =
                    |i: usize| pixels[i] == u8::MAX || sensor.is_some_and(|f| f[i] == u8::MAX);
                let samples = disk_samples(
                    pixels,
                    width,
                    height,
                    background,
                    centroid_index_px,
                    radius_px,
                    clipped,
                );
                fit_gaussian_spot(
                    &samples,
                    centroid_index_px,
                    &Matrix2::new(moments.cuu, moments.cuv, moments.cuv, moments.cvv),
                    moments.peak_above,
                )
            }
        };
        let fitted = fit.is_some();
        let centre_index_px = fit.map_or(centroid_index_px, |f| f.centre_px);
        // Pixel (i, j) covers [i, i+1) x [j, j+1): its centre is (i + 0.5, j + 0.5), the
        // convention of the twin's cameras and renderer.
        let centroid_px = centre_index_px + Vector2::new(0.5, 0.5);
        Ok(Blob {
            centroid_px,
            fitted,
            area_px: area as u32,
            peak: moments.peak,
            peak_above_background_gray: moments.peak_above,
            signal_gray,
            elongation: moments.elongation,
            bounding_box: bbox,
        })
    }

    /// The component's bounding box, or why its extent rejects it: a pixel within the border
    /// margin, too few pixels or too many.
    fn checked_extent(
        &self,
        width: u32,
        height: u32,
        component: &[u32],
    ) -> Result<PixelBox, RejectReason> {
        let s = &self.settings;
        let area = component.len();
        let margin = s.border_margin_px;
        let mut bbox = PixelBox {
            u_min: u32::MAX,
            v_min: u32::MAX,
            u_max: 0,
            v_max: 0,
        };
        for &i in component {
            let (u, v) = (i % width, i / width);
            bbox.u_min = bbox.u_min.min(u);
            bbox.u_max = bbox.u_max.max(u);
            bbox.v_min = bbox.v_min.min(v);
            bbox.v_max = bbox.v_max.max(v);
        }
        if bbox.u_min < margin
            || bbox.v_min < margin
            || bbox.u_max >= width - margin
            || bbox.v_max >= height - margin
        {
            return Err(RejectReason::TouchesBorder);
        }
        if area < s.min_area_px as usize {
            return Err(RejectReason::TooSmall);
        }
        if area > s.max_area_px as usize {
            return Err(RejectReason::TooLarge);
        }
        Ok(bbox)
    }
}

/// A component's intensity-weighted moments (weights: gray level above the background, 0
/// below), with its peak.
struct Moments {
    /// Brightest gray level.
    peak: u8,
    /// Brightest pixel minus the background there, gray levels.
    peak_above: f64,
    /// The weighted mean, pixel index coordinates.
    start: Point2<f64>,
    /// Covariance along u, px^2 (each pixel's 1/12 px^2 footprint included).
    cuu: f64,
    /// Covariance along v, px^2 (the footprint included).
    cvv: f64,
    /// Covariance of u and v, px^2.
    cuv: f64,
    /// Square root of the ratio of the covariance's eigenvalues.
    elongation: f64,
}

impl Moments {
    /// The moments of the `component`'s pixels, or [`RejectReason::NoContrast`] when none is
    /// above the background.
    fn of(
        pixels: &[u8],
        width: u32,
        background: &Background,
        component: &[u32],
        bbox: &PixelBox,
    ) -> Result<Self, RejectReason> {
        let w = width as usize;
        // Intensity-weighted moments of the thresholded pixels, relative to the box corner.
        let (u0, v0) = (f64::from(bbox.u_min), f64::from(bbox.v_min));
        let mut peak = 0u8;
        let mut peak_above = f64::NEG_INFINITY;
        let (mut sw, mut su, mut sv, mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for &i in component {
            let (u, v) = ((i as usize % w), (i as usize / w));
            let g = pixels[i as usize];
            let above = f64::from(g) - background.at(u, v);
            peak = peak.max(g);
            peak_above = peak_above.max(above);
            let weight = above.max(0.0);
            let (du, dv) = (u as f64 - u0, v as f64 - v0);
            sw += weight;
            su += weight * du;
            sv += weight * dv;
            suu += weight * du * du;
            svv += weight * dv * dv;
            suv += weight * du * dv;
        }
        if sw <= 0.0 {
            return Err(RejectReason::NoContrast);
        }
        let (mu, mv) = (su / sw, sv / sw);
        // Covariance, plus the 1/12 px^2 footprint of a pixel (so a single pixel is round).
        let cuu = suu / sw - mu * mu + 1.0 / 12.0;
        let cvv = svv / sw - mv * mv + 1.0 / 12.0;
        let cuv = suv / sw - mu * mv;
        let half_trace = 0.5 * (cuu + cvv);
        let spread = (0.25 * (cuu - cvv).powi(2) + cuv * cuv).sqrt();
        let lambda_max = half_trace + spread;
        let lambda_min = (half_trace - spread).max(1e-12);
        let elongation = (lambda_max / lambda_min).sqrt();
        Ok(Self {
            peak,
            peak_above,
            start: Point2::new(u0 + mu, v0 + mv),
            cuu,
            cvv,
            cuv,
            elongation,
        })
    }
}

/// The pixels of the disk of `radius_px` about `centre` (pixel index coordinates: pixel (i, j)
/// at (i, j)), each with its gray level above the background, the `clipped` ones left out.
fn disk_samples(
    pixels: &[u8],
    width: u32,
    height: u32,
    background: &Background,
    centre: Point2<f64>,
    radius_px: f64,
    clipped: impl Fn(usize) -> bool,
) -> Vec<SpotSample> {
    let w = width as usize;
    let r2 = radius_px * radius_px;
    let u_lo = (centre.x - radius_px).ceil().max(0.0) as usize;
    let u_hi = ((centre.x + radius_px).floor().max(0.0) as usize).min(w - 1);
    let v_lo = (centre.y - radius_px).ceil().max(0.0) as usize;
    let v_hi = ((centre.y + radius_px).floor().max(0.0) as usize).min(height as usize - 1);
    let mut samples = Vec::new();
    for v in v_lo..=v_hi {
        for u in u_lo..=u_hi {
            let (du, dv) = (u as f64 - centre.x, v as f64 - centre.y);
            let i = v * w + u;
            if du * du + dv * dv > r2 || clipped(i) {
                continue;
            }
            samples.push(SpotSample {
                centre_px: Point2::new(u as f64, v as f64),
                gray: f64::from(pixels[i]) - background.at(u, v),
            });
        }
    }
    samples
}

/// What a centroid's weights are measured from.
enum Floor<'a> {
    /// The tile background (weights may be negative: noise averages out).
    Background(&'a Background),
    /// A fixed gray level, weights clamped at 0.
    Level(f64),
}

/// Intensity-weighted centroid over a disk of `radius_px` about `start`, each pixel weighted
/// by its gray level above the `floor`, re-centred up to three times. Returns the centroid and
/// the signal in the disk.
fn disk_centroid(
    pixels: &[u8],
    width: u32,
    height: u32,
    floor: Floor<'_>,
    start: Point2<f64>,
    radius_px: f64,
) -> (Point2<f64>, f64) {
    let w = width as usize;
    let mut centre = start;
    let mut signal = 0.0;
    let r2 = radius_px * radius_px;
    for _ in 0..3 {
        let u_lo = (centre.x - radius_px).ceil().max(0.0) as usize;
        let u_hi = ((centre.x + radius_px).floor() as usize).min(width as usize - 1);
        let v_lo = (centre.y - radius_px).ceil().max(0.0) as usize;
        let v_hi = ((centre.y + radius_px).floor() as usize).min(height as usize - 1);
        let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
        for v in v_lo..=v_hi {
            let dv = v as f64 - centre.y;
            for u in u_lo..=u_hi {
                let du = u as f64 - centre.x;
                if du * du + dv * dv > r2 {
                    continue;
                }
                let gray = f64::from(pixels[v * w + u]);
                let weight = match floor {
                    Floor::Background(background) => gray - background.at(u, v),
                    Floor::Level(level) => (gray - level).max(0.0),
                };
                sw += weight;
                su += weight * du;
                sv += weight * dv;
            }
        }
        if sw <= 0.0 {
            break;
        }
        signal = sw;
        let shift = nalgebra::Vector2::new(su / sw, sv / sw);
        centre += shift;
        if shift.norm() < 1e-4 {
            break;
        }
    }
    (centre, signal)
}
