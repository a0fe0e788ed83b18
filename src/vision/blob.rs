//! Blob detection in 8-bit grayscale frames: laser spots and tool markers.
//!
//! The paper finds the centres of its laser spots with "simple image-analysis algorithms"
//! (its references \[7\], \[8\]); this is ours, in four steps:
//!
//! 1. **Background.** The frame is cut into square tiles; each tile's median gray level (from
//!    its histogram, interpolated within the bin) is the local background at the tile centre,
//!    and the background at any pixel is the bilinear interpolation of the tile medians. This
//!    follows shading and vignetting while small bright spots barely move a tile's median. The
//!    noise sigma is the median over the tiles of each tile's interquartile range / 1.349.
//! 2. **Threshold.** [`Threshold::Auto`]: a pixel is foreground when it exceeds the local
//!    background by `max(k_sigma * noise sigma, min_contrast_gray)`;
//!    [`Threshold::Fixed`]: when it exceeds a fixed gray level.
//! 3. **Connected components** of the foreground, 8-connected, by an explicit-stack flood fill.
//! 4. **Measurement and rejection.** Each component's area, peak, bounding box and
//!    intensity-weighted second moments (background subtracted) are measured. Components that
//!    touch the border, are too small, too large, or too elongated (two merged spots: the
//!    square root of the ratio of the second-moment eigenvalues) are rejected and counted by
//!    reason. The subpixel centroid is the background-subtracted intensity-weighted mean over a
//!    disk around the component (radius = equivalent radius + a margin, re-centred three
//!    times), so that the faint tails cut off by the threshold still count and the pixel
//!    noise of a large window does not.
//!
//! Pixel coordinates: u right (column), v down (row); pixel (i, j) covers [i, i+1) x [j, j+1),
//! so the centre of the top-left pixel is (0.5, 0.5), as in the twin's cameras. Output blobs are sorted by v, then u.
//!
//! | file | what it holds |
//! |---|---|
//! | this file | the settings, the results, the errors and [`BlobDetector::detect`], which runs the steps |
//! | `blob/background.rs` | step 1: the tiled background and the noise sigma |
//! | `blob/foreground.rs` | steps 2 and 3: the foreground mask and its connected components |
//! | `blob/measure.rs` | step 4: a component's moments, its rejection and its subpixel centre |

use image::GrayImage;
use nalgebra::Point2;

mod background;
mod foreground;
mod measure;

use background::Background;
use foreground::flood_fill;

/// How the foreground threshold is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// A pixel is foreground when it exceeds the local background by
    /// `max(k_sigma * noise_sigma, min_contrast_gray)`, the noise sigma estimated from the
    /// frame itself.
    Auto {
        /// Multiple of the estimated noise sigma (gray levels); typically 5 to 8.
        k_sigma: f64,
        /// Floor on the contrast above the background, gray levels (guards against a noise
        /// estimate of zero on a clean synthetic frame).
        min_contrast_gray: f64,
    },
    /// A pixel is foreground when its gray level is above `level_gray`.
    Fixed {
        /// Gray level, 0..=254 (255 would leave nothing above it).
        level_gray: u8,
    },
}

/// Settings of a [`BlobDetector`]; check them with [`BlobDetector::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorSettings {
    /// Foreground threshold.
    pub threshold: Threshold,
    /// Side of the square tiles of the background estimate, pixels (at least 8). It should be
    /// several times the diameter of the largest blob, so that a blob covers well under half
    /// of a tile.
    pub background_tile_px: u32,
    /// Smallest accepted blob, pixels above the threshold (at least 1).
    pub min_area_px: u32,
    /// Largest accepted blob, pixels above the threshold (at least `min_area_px`).
    pub max_area_px: u32,
    /// Largest accepted elongation: square root of the ratio of the larger to the smaller
    /// eigenvalue of the blob's intensity-weighted second moments (1 for a round spot; two
    /// equal Gaussian spots of sigma s, d apart, give sqrt(1 + d^2 / (4 s^2))). At least 1.
    pub max_elongation: f64,
    /// A blob with a pixel closer than this to the frame edge is rejected (at least 1: a blob
    /// touching the outermost row or column is always rejected, its centroid would be cut).
    pub border_margin_px: u32,
    /// Margin added to the blob's equivalent radius for the centroid disk, pixels (0..=10).
    pub centroid_margin_px: f64,
    /// The centroid's weights: `None`, each pixel's gray level above the tile background
    /// (spots: a Gaussian's tails carry its centre); `Some(d)`, above the blob's peak minus
    /// `d` gray levels, 0 below (self-lit markers: a saturated disk over whatever lies behind
    /// it, whose brightness differs from side to side, the torch on one and a lit part on the
    /// other; weighting it pulled the centroids 0.1 to 0.3 px towards the brighter side).
    /// Finite, 1 to 255.
    pub centroid_below_peak_gray: Option<f64>,
    /// How the subpixel centre is found once the moments have placed the blob.
    pub centroid_method: CentroidMethod,
}

/// How a blob's subpixel centre is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CentroidMethod {
    /// The intensity-weighted mean over the centroid disk (see the module's notes): right for
    /// blobs several pixels across (markers).
    Moments,
    /// An elliptical Gaussian fitted to the disk's unclipped pixels, started from the moments
    /// ([`super::spot_fit`]); the moments' centre where the fit is refused. Right for laser
    /// spots a pixel or two across, whose moments lock to the pixel grid and whose cores
    /// saturate.
    GaussianFit,
}

impl Default for DetectorSettings {
    /// [`DetectorSettings::for_laser_spots`].
    fn default() -> Self {
        Self::for_laser_spots()
    }
}

impl DetectorSettings {
    /// Settings for the laser spots of the 7x7 grid: small round spots a few pixels across
    /// (5..=400 pixels above the threshold, elongation at most 1.3).
    pub fn for_laser_spots() -> Self {
        Self {
            threshold: Threshold::Auto {
                k_sigma: 6.0,
                min_contrast_gray: 8.0,
            },
            background_tile_px: 32,
            min_area_px: 5,
            max_area_px: 400,
            max_elongation: 1.3,
            border_margin_px: 2,
            centroid_margin_px: 1.5,
            centroid_below_peak_gray: None,
            centroid_method: CentroidMethod::GaussianFit,
        }
    }

    /// Settings for tool markers: larger round disks (20..=5000 pixels, a radius up to about
    /// 40 px), background tiles of 128 px so that a marker stays well under half a tile, and
    /// elongation up to 1.5 (a disk seen obliquely is an ellipse).
    pub fn for_markers() -> Self {
        Self {
            background_tile_px: 128,
            min_area_px: 20,
            max_area_px: 5000,
            max_elongation: 1.5,
            centroid_method: CentroidMethod::Moments,
            ..Self::for_laser_spots()
        }
    }
}

/// One accepted blob.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Subpixel centroid, pixels (u right, v down, the top-left pixel's centre at (0.5, 0.5)).
    pub centroid_px: Point2<f64>,
    /// Number of pixels above the threshold.
    pub area_px: u32,
    /// Brightest gray level in the blob.
    pub peak: u8,
    /// Brightest pixel minus the local background there, gray levels.
    pub peak_above_background_gray: f64,
    /// Sum of gray level minus background over the centroid disk (the blob's brightness).
    pub signal_gray: f64,
    /// Whether `centroid_px` is the Gaussian fit's ([`CentroidMethod::GaussianFit`]; false:
    /// the moments', as asked or because the fit was refused).
    pub fitted: bool,
    /// Square root of the ratio of the second-moment eigenvalues (1 = round).
    pub elongation: f64,
    /// Inclusive bounding box of the thresholded pixels.
    pub bounding_box: PixelBox,
}

/// An inclusive box of pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    /// Leftmost column.
    pub u_min: u32,
    /// Topmost row.
    pub v_min: u32,
    /// Rightmost column.
    pub u_max: u32,
    /// Bottom row.
    pub v_max: u32,
}

/// Why a connected component was not accepted as a blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum RejectReason {
    /// A pixel within `border_margin_px` of the frame edge.
    TouchesBorder,
    /// Fewer than `min_area_px` pixels.
    TooSmall,
    /// More than `max_area_px` pixels.
    TooLarge,
    /// Elongation above `max_elongation`: most likely two spots merged into one component.
    Elongated,
    /// No signal above the local background (only possible with a fixed threshold below it).
    NoContrast,
}

/// A rejected component, for diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RejectedBlob {
    /// Why it was rejected (the first reason that applies, in the order of [`RejectReason`]).
    pub reason: RejectReason,
    /// Mean pixel position of the thresholded pixels.
    pub mean_px: Point2<f64>,
    /// Number of pixels above the threshold.
    pub area_px: u32,
}

/// Rejected components counted by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RejectionCounts {
    /// Components within `border_margin_px` of the frame edge.
    pub touches_border: usize,
    /// Components smaller than `min_area_px`.
    pub too_small: usize,
    /// Components larger than `max_area_px`.
    pub too_large: usize,
    /// Components more elongated than `max_elongation` (merged spots).
    pub elongated: usize,
    /// Components with no signal above the background.
    pub no_contrast: usize,
}

impl RejectionCounts {
    /// All rejected components.
    pub fn total(&self) -> usize {
        self.touches_border + self.too_small + self.too_large + self.elongated + self.no_contrast
    }

    fn count(&mut self, reason: RejectReason) {
        match reason {
            RejectReason::TouchesBorder => self.touches_border += 1,
            RejectReason::TooSmall => self.too_small += 1,
            RejectReason::TooLarge => self.too_large += 1,
            RejectReason::Elongated => self.elongated += 1,
            RejectReason::NoContrast => self.no_contrast += 1,
        }
    }
}

/// The result of [`BlobDetector::detect`] on one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Accepted blobs, sorted by centroid v, then u.
    pub blobs: Vec<Blob>,
    /// Rejected components, in the order they were found (raster order of their first pixel).
    pub rejected: Vec<RejectedBlob>,
    /// Rejected components counted by reason.
    pub rejection_counts: RejectionCounts,
    /// Median over the frame of the tile backgrounds, gray levels.
    pub background_median_gray: f64,
    /// Estimated pixel noise sigma, gray levels.
    pub noise_sigma_gray: f64,
}

/// What can go wrong when a detector is configured or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BlobError {
    /// Use a finite `k_sigma` above zero (typically 5 to 8).
    #[error("auto threshold k_sigma = {k_sigma} is not accepted: it must be finite and > 0")]
    InvalidKSigma {
        /// The value given.
        k_sigma: f64,
    },
    /// Use a finite, non-negative `min_contrast_gray` below 255.
    #[error(
        "auto threshold min_contrast_gray = {min_contrast_gray} is not accepted: it must be finite, >= 0 and < 255"
    )]
    InvalidMinContrast {
        /// The value given.
        min_contrast_gray: f64,
    },
    /// A fixed threshold of 255 leaves no pixel above it: use 0..=254.
    #[error(
        "fixed threshold level_gray = 255 is not accepted: no pixel can be above it; use 0..=254"
    )]
    FixedLevelTooHigh,
    /// Use tiles of at least 8 pixels (several blob diameters).
    #[error("background_tile_px = {tile_px} is not accepted: it must be at least 8")]
    TileTooSmall {
        /// The value given.
        tile_px: u32,
    },
    /// Use `1 <= min_area_px <= max_area_px`.
    #[error(
        "blob area range min_area_px = {min_area_px}, max_area_px = {max_area_px} is not accepted: it needs 1 <= min_area_px <= max_area_px"
    )]
    InvalidAreaRange {
        /// The minimum given.
        min_area_px: u32,
        /// The maximum given.
        max_area_px: u32,
    },
    /// Use a finite `max_elongation` of at least 1 (1.3 suits round laser spots).
    #[error("max_elongation = {max_elongation} is not accepted: it must be finite and >= 1")]
    InvalidElongation {
        /// The value given.
        max_elongation: f64,
    },
    /// Use a border margin of at least 1 pixel.
    #[error(
        "border_margin_px = 0 is not accepted: it must be at least 1 (blobs cut by the frame edge must be rejected)"
    )]
    ZeroBorderMargin,
    /// Use a finite centroid margin in 0..=10 pixels.
    #[error("centroid_margin_px = {margin_px} is not accepted: it must be finite and in 0..=10")]
    InvalidCentroidMargin {
        /// The value given.
        margin_px: f64,
    },
    /// Use a finite centroid floor of 1 to 255 gray levels below the peak, or none.
    #[error(
        "centroid_below_peak_gray = {below_gray} is not accepted: it must be finite and in 1..=255"
    )]
    InvalidCentroidFloor { below_gray: f64 },
    /// The frame must be larger than twice the border margin in both directions.
    #[error(
        "frame of {width_px}x{height_px} pixels is too small: with border_margin_px = {border_margin_px} it needs more than {min_px} pixels in each direction"
    )]
    FrameTooSmall {
        /// Frame width.
        width_px: u32,
        /// Frame height.
        height_px: u32,
        /// The detector's border margin.
        border_margin_px: u32,
        /// Twice the border margin.
        min_px: u32,
    },
    /// Pixel indices are 32-bit: split the frame.
    #[error(
        "frame of {width_px}x{height_px} pixels is too large: at most {} pixels are accepted",
        u32::MAX
    )]
    FrameTooLarge {
        /// Frame width.
        width_px: u32,
        /// Frame height.
        height_px: u32,
    },
}

/// A validated blob detector.
#[derive(Debug, Clone, PartialEq)]
pub struct BlobDetector {
    settings: DetectorSettings,
}

impl BlobDetector {
    /// Checks the settings.
    pub fn new(settings: DetectorSettings) -> Result<Self, BlobError> {
        match settings.threshold {
            Threshold::Auto {
                k_sigma,
                min_contrast_gray,
            } => {
                if !(k_sigma.is_finite() && k_sigma > 0.0) {
                    return Err(BlobError::InvalidKSigma { k_sigma });
                }
                if !(min_contrast_gray.is_finite() && (0.0..255.0).contains(&min_contrast_gray)) {
                    return Err(BlobError::InvalidMinContrast { min_contrast_gray });
                }
            }
            Threshold::Fixed { level_gray } => {
                if level_gray == u8::MAX {
                    return Err(BlobError::FixedLevelTooHigh);
                }
            }
        }
        if settings.background_tile_px < 8 {
            return Err(BlobError::TileTooSmall {
                tile_px: settings.background_tile_px,
            });
        }
        if settings.min_area_px < 1 || settings.min_area_px > settings.max_area_px {
            return Err(BlobError::InvalidAreaRange {
                min_area_px: settings.min_area_px,
                max_area_px: settings.max_area_px,
            });
        }
        if !(settings.max_elongation.is_finite() && settings.max_elongation >= 1.0) {
            return Err(BlobError::InvalidElongation {
                max_elongation: settings.max_elongation,
            });
        }
        if settings.border_margin_px == 0 {
            return Err(BlobError::ZeroBorderMargin);
        }
        if !(settings.centroid_margin_px.is_finite()
            && (0.0..=10.0).contains(&settings.centroid_margin_px))
        {
            return Err(BlobError::InvalidCentroidMargin {
                margin_px: settings.centroid_margin_px,
            });
        }
        if let Some(below_gray) = settings.centroid_below_peak_gray
            && !(below_gray.is_finite() && (1.0..=255.0).contains(&below_gray))
        {
            return Err(BlobError::InvalidCentroidFloor { below_gray });
        }
        Ok(Self { settings })
    }

    /// The checked settings.
    pub fn settings(&self) -> &DetectorSettings {
        &self.settings
    }

    /// Detects the blobs of one frame (a pixel at 255 is clipped: the Gaussian fit leaves it
    /// out).
    pub fn detect(&self, frame: &GrayImage) -> Result<Detection, BlobError> {
        self.detect_clipped(frame, None)
    }

    /// [`Self::detect`] on a frame derived from a sensor's frame (laser on minus laser off):
    /// a pixel is also clipped where `sensor_frame`, of the same size, reads 255 (a frame of
    /// another size is not used).
    pub fn detect_clipped(
        &self,
        frame: &GrayImage,
        sensor_frame: Option<&GrayImage>,
    ) -> Result<Detection, BlobError> {
        let sensor = sensor_frame
            .filter(|f| f.dimensions() == frame.dimensions())
            .map(|f| f.as_raw().as_slice());
        let s = &self.settings;
        let (width, height) = frame.dimensions();
        let min_px = 2 * s.border_margin_px;
        if width <= min_px || height <= min_px {
            return Err(BlobError::FrameTooSmall {
                width_px: width,
                height_px: height,
                border_margin_px: s.border_margin_px,
                min_px,
            });
        }
        if u64::from(width) * u64::from(height) > u64::from(u32::MAX) {
            return Err(BlobError::FrameTooLarge {
                width_px: width,
                height_px: height,
            });
        }
        let pixels: &[u8] = frame.as_raw();
        let background = Background::estimate(pixels, width, height, s.background_tile_px);
        let (mut mask, seeds) = self.foreground_mask(pixels, width, height, &background);

        let mut blobs = Vec::new();
        let mut rejected = Vec::new();
        let mut rejection_counts = RejectionCounts::default();
        let mut component: Vec<u32> = Vec::new();
        let mut stack: Vec<u32> = Vec::new();
        let w = width as usize;
        for &start in &seeds {
            if mask[start as usize] == 0 {
                continue;
            }
            flood_fill(&mut mask, width, height, start, &mut stack, &mut component);
            match self.measure(pixels, sensor, width, height, &background, &component) {
                Ok(blob) => blobs.push(blob),
                Err(reason) => {
                    rejection_counts.count(reason);
                    let n = component.len() as f64;
                    let (su, sv) = component.iter().fold((0.0, 0.0), |(su, sv), &i| {
                        (su + (i as usize % w) as f64, sv + (i as usize / w) as f64)
                    });
                    rejected.push(RejectedBlob {
                        reason,
                        mean_px: Point2::new(su / n + 0.5, sv / n + 0.5),
                        area_px: component.len() as u32,
                    });
                }
            }
        }
        blobs.sort_by(|a, b| {
            a.centroid_px
                .y
                .total_cmp(&b.centroid_px.y)
                .then(a.centroid_px.x.total_cmp(&b.centroid_px.x))
        });
        Ok(Detection {
            blobs,
            rejected,
            rejection_counts,
            background_median_gray: background.median_of_tiles(),
            noise_sigma_gray: background.noise_sigma_gray,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::synthetic::{Disk, Shading, Spot, grid_spots, render};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn detector() -> BlobDetector {
        BlobDetector::new(DetectorSettings::default()).unwrap()
    }

    /// RMS of the 2D centroid error (each true spot matched to the nearest blob within 1 px;
    /// every spot must be found and every blob must be a spot).
    fn centroid_rms_px(truth: &[Spot], blobs: &[Blob]) -> f64 {
        assert_eq!(blobs.len(), truth.len(), "one blob per spot");
        let mut sum = 0.0;
        for s in truth {
            let e2 = blobs
                .iter()
                .map(|b| (b.centroid_px.x - s.u_px).powi(2) + (b.centroid_px.y - s.v_px).powi(2))
                .fold(f64::INFINITY, f64::min);
            assert!(e2 < 1.0, "spot at ({}, {}) not found", s.u_px, s.v_px);
            sum += e2;
        }
        (sum / truth.len() as f64).sqrt()
    }

    /// 192 spots (16 x 12 grid cells) of sigma 1.5 px in a 1280x960 frame, noise sigma 2.
    fn rms_on(shading: Shading, amplitude_gray: std::ops::Range<f64>, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (w, h) = (1280, 960);
        let spots = grid_spots(w, h, 16, 12, 1.5, amplitude_gray, &mut rng);
        let frame = render(w, h, shading, &spots, &[], 2.0, &mut rng);
        let detection = detector().detect(&frame).unwrap();
        assert_eq!(detection.rejection_counts.total(), 0);
        let sigma = detection.noise_sigma_gray;
        assert!((sigma - 2.0).abs() < 0.25, "noise sigma estimate {sigma}");
        centroid_rms_px(&spots, &detection.blobs)
    }

    /// A saturated disk of radius 9 px centred at (`cu`, `cv`) (edges antialiased by 8x8
    /// supersampling) over a background of 200 gray left of u = 100 and 60 right of it: a lit
    /// part on one side of an LED marker, the dark torch on the other.
    fn marker_over_a_split_background(cu: f64, cv: f64) -> GrayImage {
        GrayImage::from_fn(200, 160, |u, v| {
            let background: f64 = if u < 100 { 200.0 } else { 60.0 };
            let mut covered: f64 = 0.0;
            for i in 0..8 {
                for j in 0..8 {
                    let x = f64::from(u) + (f64::from(i) + 0.5) / 8.0;
                    let y = f64::from(v) + (f64::from(j) + 0.5) / 8.0;
                    if (x - cu).powi(2) + (y - cv).powi(2) <= 81.0 {
                        covered += 1.0 / 64.0;
                    }
                }
            }
            image::Luma([(background + (255.0 - background) * covered).round() as u8])
        })
    }

    #[test]
    fn a_marker_weighted_above_a_fixed_floor_ignores_what_lies_behind_it() {
        let markers = |floor: Option<f64>| {
            BlobDetector::new(DetectorSettings {
                threshold: Threshold::Fixed { level_gray: 235 },
                centroid_below_peak_gray: floor,
                ..DetectorSettings::for_markers()
            })
            .unwrap()
        };
        let (cu, cv) = (100.3, 80.6);
        let frame = marker_over_a_split_background(cu, cv);
        let error = |detector: &BlobDetector| {
            let detection = detector.detect(&frame).unwrap();
            assert_eq!(detection.blobs.len(), 1, "{detection:?}");
            (detection.blobs[0].centroid_px - Point2::new(cu, cv)).norm()
        };
        let refused = BlobDetector::new(DetectorSettings {
            centroid_below_peak_gray: Some(f64::NAN),
            ..DetectorSettings::for_markers()
        })
        .unwrap_err();
        assert!(refused.to_string().contains("1..=255"), "{refused}");
        let floored = error(&markers(Some(10.0)));
        let background = error(&markers(None));
        println!("centroid error: floor {floored:.4} px, tile background {background:.4} px");
        assert!(floored < 0.08, "{floored}");
        assert!(background > 5.0 * floored, "{background} vs {floored}");
    }

    #[test]
    fn gaussian_spots_on_flat_background_centroid_rms_below_0_05_px() {
        let rms = rms_on(Shading::Flat(40.0), 100.0..160.0, 1);
        println!(
            "flat background, amplitude 100..160: RMS centroid error {rms:.4} px over 192 spots"
        );
        assert!(rms < 0.05, "RMS {rms}");
    }

    #[test]
    fn gaussian_spots_on_shaded_background_centroid_rms_below_0_05_px() {
        let rms = rms_on(Shading::Shaded, 100.0..160.0, 2);
        println!(
            "shaded background, amplitude 100..160: RMS centroid error {rms:.4} px over 192 spots"
        );
        assert!(rms < 0.05, "RMS {rms}");
    }

    #[test]
    fn dim_spots_centroid_error_follows_the_signal_to_noise_ratio() {
        // The noise-limited centroid error scales as noise / amplitude: spots of 50..70 gray
        // levels (SNR ~30 instead of ~65) land near twice the bright spots' error.
        let rms = rms_on(Shading::Shaded, 50.0..70.0, 3);
        println!(
            "shaded background, amplitude 50..70: RMS centroid error {rms:.4} px over 192 spots"
        );
        assert!(rms < 0.1, "RMS {rms}");
    }

    #[test]
    fn shaded_background_needs_the_local_background() {
        // A fixed threshold just above the darkest background finds the bright side of the
        // shading as one huge component: the local (auto) threshold is what makes it work.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let spots = grid_spots(640, 480, 5, 4, 1.5, 100.0..160.0, &mut rng);
        let frame = render(640, 480, Shading::Shaded, &spots, &[], 2.0, &mut rng);
        let fixed = BlobDetector::new(DetectorSettings {
            threshold: Threshold::Fixed { level_gray: 45 },
            ..DetectorSettings::default()
        })
        .unwrap();
        let d = fixed.detect(&frame).unwrap();
        assert!(d.blobs.len() < spots.len(), "{} blobs", d.blobs.len());
        assert!(d.rejection_counts.touches_border >= 1);
        let auto = detector().detect(&frame).unwrap();
        assert_eq!(auto.blobs.len(), spots.len());
    }

    #[test]
    fn fixed_threshold_on_flat_background_gives_accurate_centroids() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let spots = grid_spots(640, 480, 6, 5, 1.5, 100.0..160.0, &mut rng);
        let frame = render(640, 480, Shading::Flat(40.0), &spots, &[], 2.0, &mut rng);
        let fixed = BlobDetector::new(DetectorSettings {
            threshold: Threshold::Fixed { level_gray: 55 },
            ..DetectorSettings::default()
        })
        .unwrap();
        let d = fixed.detect(&frame).unwrap();
        let rms = centroid_rms_px(&spots, &d.blobs);
        assert!(rms < 0.05, "RMS {rms}");
    }

    #[test]
    fn area_and_peak_match_the_rendered_disk() {
        // A flat disk of radius 6 px, 100 gray levels above a background of 40, no noise:
        // area = pi r^2 = 113 px (within the antialiased edge), peak 140.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let disk = Disk {
            u_px: 100.3,
            v_px: 80.6,
            radius_px: 6.0,
            amplitude_gray: 100.0,
        };
        let frame = render(200, 160, Shading::Flat(40.0), &[], &[disk], 0.0, &mut rng);
        // A flat disk is a marker's shape: its centre is the moments' (a Gaussian fits it
        // loosely).
        let moments = BlobDetector::new(DetectorSettings {
            centroid_method: CentroidMethod::Moments,
            ..DetectorSettings::default()
        })
        .unwrap();
        let d = moments.detect(&frame).unwrap();
        assert_eq!(d.blobs.len(), 1);
        let b = d.blobs[0];
        assert!(!b.fitted);
        assert_eq!(b.peak, 140);
        // The histogram median spreads the tied gray level 40 over its bin: within 0.5.
        assert!((b.peak_above_background_gray - 100.0).abs() < 0.5);
        // Noise-free, so the threshold is min_contrast_gray = 8: the antialiased edge keeps
        // pixels with coverage above 0.08, out to r = 6 + 0.5 - 0.08.
        let thresholded = std::f64::consts::PI * (6.42f64).powi(2);
        assert!(
            (f64::from(b.area_px) - thresholded).abs() < 6.0,
            "area {}",
            b.area_px
        );
        let area = std::f64::consts::PI * 36.0;
        assert!((b.signal_gray - 100.0 * area).abs() < 0.02 * 100.0 * area);
        assert!(
            // The synthetic disk's linear edge coverage is itself off by about 0.01 px.
            (b.centroid_px.x - 100.3).abs() < 0.02 && (b.centroid_px.y - 80.6).abs() < 0.02,
            "{:?}",
            b.centroid_px
        );
        assert!(b.elongation < 1.05);
        assert!(b.bounding_box.u_min >= 94 && b.bounding_box.u_max <= 107);
    }

    #[test]
    fn rejects_border_small_large_and_merged_blobs_and_counts_each() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let good = Spot {
            u_px: 150.2,
            v_px: 120.7,
            sigma_px: 1.5,
            amplitude_gray: 150.0,
        };
        let spots = [
            good,
            // Cut by the left edge.
            Spot {
                u_px: 1.0,
                v_px: 60.0,
                ..good
            },
            // Too small: a sharp spot of a couple of pixels.
            Spot {
                u_px: 60.0,
                v_px: 200.0,
                sigma_px: 0.45,
                amplitude_gray: 60.0,
            },
            // Two spots 3.5 px apart merge into one elongated component.
            Spot {
                u_px: 250.0,
                v_px: 60.0,
                ..good
            },
            Spot {
                u_px: 252.5,
                v_px: 62.5,
                ..good
            },
        ];
        let too_large = Disk {
            u_px: 250.0,
            v_px: 200.0,
            radius_px: 15.0,
            amplitude_gray: 120.0,
        };
        let frame = render(
            320,
            260,
            Shading::Flat(40.0),
            &spots,
            &[too_large],
            2.0,
            &mut rng,
        );
        let d = detector().detect(&frame).unwrap();
        assert_eq!(d.blobs.len(), 1, "{:?}", d.rejected);
        assert!((d.blobs[0].centroid_px - Point2::new(good.u_px, good.v_px)).norm() < 0.1);
        assert_eq!(
            d.rejection_counts,
            RejectionCounts {
                touches_border: 1,
                too_small: 1,
                too_large: 1,
                elongated: 1,
                no_contrast: 0,
            }
        );
        let merged = d
            .rejected
            .iter()
            .find(|r| r.reason == RejectReason::Elongated)
            .unwrap();
        assert!((merged.mean_px - Point2::new(251.25, 61.25)).norm() < 0.5);
    }

    #[test]
    fn single_spots_stay_round_and_merged_pairs_do_not() {
        // Elongation of two equal Gaussians d apart: sqrt(1 + d^2 / (4 sigma^2)) for the full
        // profile; the threshold cuts the tails, so measure against a looser bound.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let spots = grid_spots(640, 480, 6, 5, 1.5, 100.0..160.0, &mut rng);
        let frame = render(640, 480, Shading::Shaded, &spots, &[], 2.0, &mut rng);
        let d = detector().detect(&frame).unwrap();
        let worst = d.blobs.iter().map(|b| b.elongation).fold(0.0, f64::max);
        println!("largest elongation of a single spot: {worst:.3}");
        assert!(worst < 1.15, "{worst}");
        for d_px in [3.0, 4.0, 5.0] {
            let pair = [
                Spot {
                    u_px: 100.0,
                    v_px: 100.0,
                    sigma_px: 1.5,
                    amplitude_gray: 140.0,
                },
                Spot {
                    u_px: 100.0 + d_px,
                    v_px: 100.0,
                    sigma_px: 1.5,
                    amplitude_gray: 140.0,
                },
            ];
            let frame = render(200, 200, Shading::Flat(40.0), &pair, &[], 2.0, &mut rng);
            let det = detector().detect(&frame).unwrap();
            assert!(det.blobs.is_empty(), "pair {d_px} px apart accepted");
            assert_eq!(det.rejection_counts.elongated, 1);
        }
    }

    #[test]
    fn output_is_sorted_and_deterministic() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let spots = grid_spots(640, 480, 7, 7, 1.5, 100.0..160.0, &mut rng);
        let frame = render(640, 480, Shading::Shaded, &spots, &[], 2.0, &mut rng);
        let a = detector().detect(&frame).unwrap();
        let b = detector().detect(&frame).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.blobs.len(), 49);
        for pair in a.blobs.windows(2) {
            let (p, q) = (pair[0].centroid_px, pair[1].centroid_px);
            assert!(p.y < q.y || (p.y == q.y && p.x <= q.x));
        }
    }

    #[test]
    fn blank_and_saturated_frames_give_no_blobs() {
        let blank = GrayImage::from_pixel(64, 48, image::Luma([40]));
        let d = detector().detect(&blank).unwrap();
        assert!(d.blobs.is_empty() && d.rejected.is_empty());
        let white = GrayImage::from_pixel(64, 48, image::Luma([255]));
        assert!(detector().detect(&white).unwrap().blobs.is_empty());
        let fixed = BlobDetector::new(DetectorSettings {
            threshold: Threshold::Fixed { level_gray: 100 },
            ..DetectorSettings::default()
        })
        .unwrap();
        let d = fixed.detect(&white).unwrap();
        assert_eq!(d.rejection_counts.touches_border, 1);
    }

    #[test]
    fn fixed_threshold_below_the_background_has_no_contrast() {
        // A lone pixel above a fixed level that lies below the local background median.
        let mut frame = GrayImage::from_pixel(64, 64, image::Luma([100]));
        for (u, v) in [(30, 30), (31, 30), (30, 31), (31, 31), (32, 31), (31, 32)] {
            frame.put_pixel(u, v, image::Luma([90]));
        }
        let fixed = BlobDetector::new(DetectorSettings {
            threshold: Threshold::Fixed { level_gray: 80 },
            min_area_px: 1,
            max_area_px: 10_000,
            ..DetectorSettings::default()
        })
        .unwrap();
        // The whole frame is one component touching the border.
        assert_eq!(
            fixed
                .detect(&frame)
                .unwrap()
                .rejection_counts
                .touches_border,
            1
        );
        let mut frame = GrayImage::from_pixel(64, 64, image::Luma([200]));
        for v in 0..64u32 {
            for u in 0..64u32 {
                let level = if (28..34).contains(&u) && (28..34).contains(&v) {
                    90 // the square: above the fixed level, below the background
                } else if ((26..36).contains(&u) && (26..36).contains(&v))
                    || (u % 2 == 0 && v % 2 == 0)
                {
                    60 // a moat below the fixed level isolates it; a sparse dark grid
                } else {
                    200 // three pixels in four: the tile medians are 200
                };
                frame.put_pixel(u, v, image::Luma([level]));
            }
        }
        let fixed = BlobDetector::new(DetectorSettings {
            threshold: Threshold::Fixed { level_gray: 80 },
            min_area_px: 1,
            max_area_px: 10_000,
            max_elongation: 100.0,
            ..DetectorSettings::default()
        })
        .unwrap();
        let d = fixed.detect(&frame).unwrap();
        assert!(d.blobs.is_empty());
        assert_eq!(
            d.rejection_counts.no_contrast, 1,
            "{:?}",
            d.rejection_counts
        );
        assert_eq!(
            d.rejection_counts.touches_border, 1,
            "{:?}",
            d.rejection_counts
        );
    }

    fn settings_error(settings: DetectorSettings) -> String {
        BlobDetector::new(settings).unwrap_err().to_string()
    }

    #[test]
    fn each_settings_error_names_the_value_and_the_accepted_range() {
        let d = DetectorSettings::default;
        assert_eq!(
            settings_error(DetectorSettings {
                threshold: Threshold::Auto {
                    k_sigma: -1.0,
                    min_contrast_gray: 8.0
                },
                ..d()
            }),
            "auto threshold k_sigma = -1 is not accepted: it must be finite and > 0"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                threshold: Threshold::Auto {
                    k_sigma: 6.0,
                    min_contrast_gray: f64::NAN
                },
                ..d()
            }),
            "auto threshold min_contrast_gray = NaN is not accepted: it must be finite, >= 0 and < 255"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                threshold: Threshold::Fixed { level_gray: 255 },
                ..d()
            }),
            "fixed threshold level_gray = 255 is not accepted: no pixel can be above it; use 0..=254"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                background_tile_px: 4,
                ..d()
            }),
            "background_tile_px = 4 is not accepted: it must be at least 8"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                min_area_px: 50,
                max_area_px: 10,
                ..d()
            }),
            "blob area range min_area_px = 50, max_area_px = 10 is not accepted: it needs 1 <= min_area_px <= max_area_px"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                max_elongation: 0.5,
                ..d()
            }),
            "max_elongation = 0.5 is not accepted: it must be finite and >= 1"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                border_margin_px: 0,
                ..d()
            }),
            "border_margin_px = 0 is not accepted: it must be at least 1 (blobs cut by the frame edge must be rejected)"
        );
        assert_eq!(
            settings_error(DetectorSettings {
                centroid_margin_px: 11.0,
                ..d()
            }),
            "centroid_margin_px = 11 is not accepted: it must be finite and in 0..=10"
        );
    }

    #[test]
    fn frame_too_small_error_names_its_size() {
        let frame = GrayImage::new(4, 100);
        assert_eq!(
            detector().detect(&frame).unwrap_err().to_string(),
            "frame of 4x100 pixels is too small: with border_margin_px = 2 it needs more than 4 pixels in each direction"
        );
        // Too large, checked before any pixel is read (an empty buffer would be refused by
        // the image crate, so test through the error's text).
        let e = BlobError::FrameTooLarge {
            width_px: 70_000,
            height_px: 70_000,
        };
        assert_eq!(
            e.to_string(),
            "frame of 70000x70000 pixels is too large: at most 4294967295 pixels are accepted"
        );
        // Just above the limit works.
        assert!(detector().detect(&GrayImage::new(5, 5)).is_ok());
    }

    #[test]
    fn unequal_merged_pair_is_rejected_and_close_pair_elongation_is_analytic() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let spot = |u_px: f64, amplitude_gray: f64| Spot {
            u_px,
            v_px: 100.0,
            sigma_px: 1.5,
            amplitude_gray,
        };
        // A bright spot with a faint neighbour 4 px away.
        let frame = render(
            200,
            200,
            Shading::Flat(40.0),
            &[spot(100.0, 140.0), spot(104.0, 60.0)],
            &[],
            2.0,
            &mut rng,
        );
        let d = detector().detect(&frame).unwrap();
        assert!(d.blobs.is_empty());
        assert_eq!(d.rejection_counts.elongated, 1);
        // Two equal spots 2 px apart are below the resolution of the test: the sum of two
        // Gaussians d apart has second moments sigma^2 + d^2/4 and sigma^2, elongation
        // sqrt(1 + d^2 / (4 sigma^2)) = 1.202, under the default 1.3.
        let frame = render(
            200,
            200,
            Shading::Flat(40.0),
            &[spot(100.0, 140.0), spot(102.0, 140.0)],
            &[],
            2.0,
            &mut rng,
        );
        let d = detector().detect(&frame).unwrap();
        assert_eq!(d.blobs.len(), 1);
        let expect = (1.0f64 + 4.0 / (4.0 * 2.25)).sqrt();
        assert!(
            (d.blobs[0].elongation - expect).abs() < 0.05,
            "{}",
            d.blobs[0].elongation
        );
        assert!((d.blobs[0].centroid_px.x - 101.0).abs() < 0.1);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Any frame and any accepted settings: no panic, and every blob obeys the settings.
        #[test]
        fn detect_never_panics_and_obeys_its_settings(
            width in 1u32..48,
            height in 1u32..48,
            seed in 0u64..1000,
            fixed in proptest::option::of(0u8..255),
            k_sigma in 0.5f64..10.0,
            tile in 8u32..40,
            min_area in 1u32..20,
            extra_area in 0u32..200,
            max_elongation in 1.0f64..3.0,
            border in 1u32..5,
            margin in 0.0f64..10.0,
            gaussian in proptest::bool::ANY,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let raw: Vec<u8> = (0..width * height).map(|_| rng.random::<u8>() / 4 * (rng.random::<u8>() % 5)).collect();
            let frame = GrayImage::from_raw(width, height, raw).unwrap();
            let threshold = match fixed {
                Some(level_gray) => Threshold::Fixed { level_gray },
                None => Threshold::Auto { k_sigma, min_contrast_gray: 0.0 },
            };
            let settings = DetectorSettings {
                threshold,
                background_tile_px: tile,
                min_area_px: min_area,
                max_area_px: min_area + extra_area,
                max_elongation,
                border_margin_px: border,
                centroid_margin_px: margin,
                centroid_below_peak_gray: None,
                centroid_method: if gaussian { CentroidMethod::GaussianFit } else { CentroidMethod::Moments },
            };
            let detector = BlobDetector::new(settings.clone()).unwrap();
            match detector.detect(&frame) {
                Err(BlobError::FrameTooSmall { .. }) => {
                    proptest::prop_assert!(width <= 2 * border || height <= 2 * border);
                }
                Err(e) => proptest::prop_assert!(false, "{e}"),
                Ok(d) => {
                    for b in &d.blobs {
                        proptest::prop_assert!(b.area_px >= settings.min_area_px);
                        proptest::prop_assert!(b.area_px <= settings.max_area_px);
                        proptest::prop_assert!(b.elongation <= settings.max_elongation);
                        proptest::prop_assert!(b.bounding_box.u_min >= border);
                        proptest::prop_assert!(b.bounding_box.u_max < width - border);
                        proptest::prop_assert!(b.centroid_px.x.is_finite() && b.centroid_px.y.is_finite());
                    }
                    proptest::prop_assert_eq!(d.rejection_counts.total(), d.rejected.len());
                }
            }
        }
    }
}
