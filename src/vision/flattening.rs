//! Flattening: camera-space manipulation's correction that lets the orthographic model of
//! eq 1, 2 serve perspective cameras.
//!
//! A pinhole camera sees a point at u - u0 = f x_c / z_c (u0 the principal point, f the focal
//! length in px, z_c the point's depth). Scaling the offset from the principal point by
//! z_c / Z0, with Z0 the depth of a reference point, gives u0 + f x_c / Z0: exactly orthographic
//! (eq 1) in the base-frame point. The depths come from the current model itself: the line of
//! sight k ([`ViewParams::view_direction_in_base`]) and Z0 = f / s (s the model's scale in
//! px/mm), z_c = Z0 + k · (X - X_ref), X_ref the (weighted) centroid of the samples.
//! Estimation alternates flattening the samples with fitting the model until the flattened
//! pixels settle; location alternates eq 3 with flattening the spot's pixels at the located
//! point's depth in each camera.
//!
//! Flattening needs two rough lens figures per camera ([`Intrinsics`]): the principal point
//! (the image centre will do) and the focal length in pixels (lens focal length over pixel
//! pitch). Neither the camera pose nor a calibration is needed.
//!
//! Lens distortion: a real lens bends the image away from the pinhole's (barrel distortion of
//! about 1 % at the corners of a 12 mm lens), which no orthographic view absorbs (it is not a
//! similarity). Like the camera-space manipulation literature's added terms, the view fit
//! estimates one radial term k1 with the six view parameters from the same marker samples
//! ([`FlatteningOptions::radial_distortion`]): pixels are undistorted by k1 about the
//! principal point before flattening (x_d = x (1 + k1 r^2), r in units of the focal length),
//! and k1 is the value whose fit predicts the raw pixels best (a golden-section search; each
//! step a full flatten-and-fit). No lens is calibrated: k1 is whatever makes the samples'
//! own view consistent.

use nalgebra::{Point2, Point3};

use super::camera_model::ViewParams;
use super::location::{Location, LocationError, Triangulator};
use super::view_estimation::{
    ViewEstimate, ViewEstimationError, ViewEstimationOptions, ViewSample, estimate_view,
    refine_view,
};

/// The two lens figures flattening needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Principal point, px (the image centre is a good value).
    pub principal_point_px: Point2<f64>,
    /// Focal length, px (lens focal length / pixel pitch).
    pub focal_length_px: f64,
    /// First radial distortion term about the principal point (x_d = x (1 + k1 r^2), r in
    /// units of the focal length); 0 for none. Estimated with the view, not given.
    pub radial_k1: f64,
}

impl Intrinsics {
    /// The rough figures of a `width_px` x `height_px` camera with focal length
    /// `focal_length_px`: the principal point at the image centre, no distortion yet.
    pub fn centred(width_px: u32, height_px: u32, focal_length_px: f64) -> Self {
        Self {
            principal_point_px: Point2::new(f64::from(width_px) / 2.0, f64::from(height_px) / 2.0),
            focal_length_px,
            radial_k1: 0.0,
        }
    }

    /// The pixel a distortion-free lens would have shown for the observed `pixel`.
    pub fn undistort(&self, pixel: &Point2<f64>) -> Point2<f64> {
        if self.radial_k1 == 0.0 {
            return *pixel;
        }
        let offset = (pixel - self.principal_point_px) / self.focal_length_px;
        let r_distorted = offset.norm();
        if r_distorted == 0.0 {
            return *pixel;
        }
        // r (1 + k1 r^2) = r_distorted, Newton from r_distorted.
        let mut r = r_distorted;
        for _ in 0..12 {
            let slope = 1.0 + 3.0 * self.radial_k1 * r * r;
            if slope <= 0.0 {
                break;
            }
            r -= (r * (1.0 + self.radial_k1 * r * r) - r_distorted) / slope;
        }
        self.principal_point_px + offset * (r / r_distorted) * self.focal_length_px
    }

    /// Where the lens shows a point a distortion-free lens shows at `ideal_pixel`.
    pub fn distort(&self, ideal_pixel: &Point2<f64>) -> Point2<f64> {
        if self.radial_k1 == 0.0 {
            return *ideal_pixel;
        }
        let offset = ideal_pixel - self.principal_point_px;
        let r2 = offset.norm_squared() / (self.focal_length_px * self.focal_length_px);
        self.principal_point_px + offset * (1.0 + self.radial_k1 * r2)
    }
}

/// Settings of flattening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatteningOptions {
    /// Most flatten-and-fit rounds.
    pub max_iterations: usize,
    /// Done when no flattened pixel moves more than this between rounds, px.
    pub tolerance_px: f64,
    /// Settings of each view fit.
    pub view: ViewEstimationOptions,
    /// Estimate the lens's radial term k1 with the view ([`Intrinsics::radial_k1`]).
    pub radial_distortion: bool,
    /// The range k1 is searched in (normalized units: -0.5 is a strong barrel, a fisheye's
    /// start).
    pub radial_k1_range: (f64, f64),
}

impl Default for FlatteningOptions {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            tolerance_px: 1e-7,
            view: ViewEstimationOptions::default(),
            radial_distortion: true,
            radial_k1_range: (-0.5, 0.3),
        }
    }
}

/// What can go wrong in flattening.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlatteningError {
    /// Focal length or principal point out of range.
    #[error(
        "flattening: focal length {focal_length_px} px or principal point is invalid (focal length finite and > 0, principal point finite)"
    )]
    InvalidIntrinsics { focal_length_px: f64 },
    /// A point lies at or behind the camera's depth origin: the depth ratio is meaningless.
    /// Check the focal length (too small puts the camera inside the work).
    #[error(
        "flattening: a point's estimated depth {depth_mm:.1} mm is not positive (reference depth {reference_depth_mm:.1} mm)"
    )]
    NonPositiveDepth {
        depth_mm: f64,
        reference_depth_mm: f64,
    },
    /// The flatten-and-fit rounds did not settle. Raise `max_iterations` or check the
    /// intrinsics.
    #[error(
        "flattening did not settle in {iterations} rounds (last change {change_px:.2e} px, tolerance {tolerance_px:.0e} px)"
    )]
    NoConvergence {
        iterations: usize,
        change_px: f64,
        tolerance_px: f64,
    },
    /// The view fit failed.
    #[error("flattening: {0}")]
    View(#[from] ViewEstimationError),
    /// Location failed.
    #[error("flattening: {0}")]
    Location(#[from] LocationError),
}

/// A view model fitted to flattened samples, with what is needed to flatten new pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlattenedView {
    /// The orthographic model of the flattened camera space.
    pub estimate: ViewEstimate,
    /// The lens figures used.
    pub intrinsics: Intrinsics,
    /// The reference point, base frame, mm (weighted centroid of the samples).
    pub reference_in_base: Point3<f64>,
    /// Rounds used.
    pub iterations: usize,
}

impl FlattenedView {
    /// The orthographic model.
    pub fn view(&self) -> &ViewParams {
        &self.estimate.params
    }

    /// Z0 = f / s, mm.
    pub fn reference_depth_mm(&self) -> f64 {
        self.intrinsics.focal_length_px / self.estimate.params.scale_px_per_mm()
    }

    /// The estimated depth of a base-frame point, mm.
    pub fn depth_mm(&self, point_in_base: &Point3<f64>) -> f64 {
        depth_mm(
            &self.estimate.params,
            &self.intrinsics,
            &self.reference_in_base,
            point_in_base,
        )
    }

    /// The flattened (orthographic-equivalent) pixel of an observed pixel of a point: the
    /// lens's distortion undone, then the perspective.
    pub fn flatten(&self, pixel: &Point2<f64>, point_in_base: &Point3<f64>) -> Point2<f64> {
        let ratio = self.depth_mm(point_in_base) / self.reference_depth_mm();
        let centre = self.intrinsics.principal_point_px;
        centre + (self.intrinsics.undistort(pixel) - centre) * ratio
    }

    /// The observed pixel the model predicts for a base-frame point (flattening and the
    /// undistortion inverted).
    pub fn project(&self, point_in_base: &Point3<f64>) -> Point2<f64> {
        let ratio = self.reference_depth_mm() / self.depth_mm(point_in_base);
        let centre = self.intrinsics.principal_point_px;
        self.intrinsics
            .distort(&(centre + (self.estimate.params.project(point_in_base) - centre) * ratio))
    }

    /// Weighted RMS distance of the observed pixels from the model's prediction, px.
    pub fn observed_rms_px(&self, samples: &[ViewSample], weights: Option<&[f64]>) -> f64 {
        let (mut sum, mut total) = (0.0, 0.0);
        for (k, sample) in samples.iter().enumerate() {
            let w = weights.map_or(1.0, |w| w[k]);
            sum += w * (self.project(&sample.point_in_base) - sample.pixel).norm_squared();
            total += w;
        }
        (sum / total.max(f64::MIN_POSITIVE)).sqrt()
    }
}

fn depth_mm(
    view: &ViewParams,
    intrinsics: &Intrinsics,
    reference_in_base: &Point3<f64>,
    point_in_base: &Point3<f64>,
) -> f64 {
    let reference_depth = intrinsics.focal_length_px / view.scale_px_per_mm();
    let direction = view
        .view_direction_in_base()
        .map_or(nalgebra::Vector3::zeros(), |d| d.into_inner());
    reference_depth + direction.dot(&(point_in_base - reference_in_base))
}

fn check_intrinsics(intrinsics: &Intrinsics) -> Result<(), FlatteningError> {
    let f = intrinsics.focal_length_px;
    let centre = intrinsics.principal_point_px;
    if !(f.is_finite() && f > 0.0 && centre.x.is_finite() && centre.y.is_finite()) {
        return Err(FlatteningError::InvalidIntrinsics { focal_length_px: f });
    }
    Ok(())
}

/// Fewest samples for which the radial term is estimated (below, k1 stays as given).
pub const MIN_RADIAL_SAMPLES: usize = 12;

/// Golden-section steps of the k1 search (the bracket shrinks to 0.618^n: 1e-4 of a 0.8 wide
/// range after 20).
const RADIAL_SEARCH_STEPS: usize = 22;

/// Estimate the view parameters of a perspective camera through flattening, and the lens's
/// radial term with them when [`FlatteningOptions::radial_distortion`] asks (see the module
/// doc); `intrinsics.radial_k1` is the starting value otherwise kept.
pub fn estimate_view_flattened(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    intrinsics: &Intrinsics,
    options: &FlatteningOptions,
) -> Result<FlattenedView, FlatteningError> {
    check_intrinsics(intrinsics)?;
    if !options.radial_distortion || samples.len() < MIN_RADIAL_SAMPLES {
        return fit_flattened(samples, weights, intrinsics, options);
    }
    let with_k1 = |radial_k1: f64| Intrinsics {
        radial_k1,
        ..*intrinsics
    };
    let cost = |radial_k1: f64| {
        fit_flattened(samples, weights, &with_k1(radial_k1), options)
            .map_or(f64::INFINITY, |view| view.observed_rms_px(samples, weights))
    };
    let (mut low, mut high) = options.radial_k1_range;
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let mut a = high - ratio * (high - low);
    let mut b = low + ratio * (high - low);
    let (mut cost_a, mut cost_b) = (cost(a), cost(b));
    for _ in 0..RADIAL_SEARCH_STEPS {
        if cost_a <= cost_b {
            high = b;
            b = a;
            cost_b = cost_a;
            a = high - ratio * (high - low);
            cost_a = cost(a);
        } else {
            low = a;
            a = b;
            cost_a = cost_b;
            b = low + ratio * (high - low);
            cost_b = cost(b);
        }
    }
    let best = if cost_a <= cost_b { a } else { b };
    // The search's best, unless the given value fits better (a flat cost far from the bracket).
    let given = cost(intrinsics.radial_k1);
    let k1 = if given <= cost_a.min(cost_b) {
        intrinsics.radial_k1
    } else {
        best
    };
    fit_flattened(samples, weights, &with_k1(k1), options)
}

/// The flatten-and-fit rounds with the lens's radial term fixed at `intrinsics.radial_k1`.
fn fit_flattened(
    samples: &[ViewSample],
    weights: Option<&[f64]>,
    intrinsics: &Intrinsics,
    options: &FlatteningOptions,
) -> Result<FlattenedView, FlatteningError> {
    // The pixels a distortion-free lens would have shown.
    let undistorted: Vec<ViewSample> = samples
        .iter()
        .map(|s| ViewSample {
            pixel: intrinsics.undistort(&s.pixel),
            ..*s
        })
        .collect();
    let samples = &undistorted[..];
    let mut estimate = estimate_view(samples, weights, &options.view)?;
    let total_weight: f64 = weights.map_or(samples.len() as f64, |w| w.iter().sum());
    let reference_in_base = Point3::from(
        samples
            .iter()
            .enumerate()
            .fold(nalgebra::Vector3::zeros(), |acc, (k, s)| {
                acc + s.point_in_base.coords * weights.map_or(1.0, |w| w[k])
            })
            / total_weight,
    );
    let mut flattened: Vec<ViewSample> = samples.to_vec();
    let mut change_px = f64::INFINITY;
    for round in 1..=options.max_iterations {
        let reference_depth = intrinsics.focal_length_px / estimate.params.scale_px_per_mm();
        change_px = 0.0;
        for (flat, raw) in flattened.iter_mut().zip(samples) {
            let depth = depth_mm(
                &estimate.params,
                intrinsics,
                &reference_in_base,
                &raw.point_in_base,
            );
            if depth.is_nan() || depth <= 0.0 {
                return Err(FlatteningError::NonPositiveDepth {
                    depth_mm: depth,
                    reference_depth_mm: reference_depth,
                });
            }
            let centre = intrinsics.principal_point_px;
            let pixel = centre + (raw.pixel - centre) * (depth / reference_depth);
            change_px = f64::max(change_px, (pixel - flat.pixel).norm());
            flat.pixel = pixel;
        }
        estimate = refine_view(&flattened, weights, estimate.params, &options.view)?;
        if change_px <= options.tolerance_px {
            return Ok(FlattenedView {
                estimate,
                intrinsics: *intrinsics,
                reference_in_base,
                iterations: round,
            });
        }
    }
    Err(FlatteningError::NoConvergence {
        iterations: options.max_iterations,
        change_px,
        tolerance_px: options.tolerance_px,
    })
}

/// Locate a spot seen by perspective cameras with flattened view models: eq 3 on the raw
/// pixels, then on pixels flattened at the located point's depth, until the point settles.
pub fn locate_flattened(
    views: &[FlattenedView],
    pixels: &[Point2<f64>],
    options: &FlatteningOptions,
) -> Result<Location, FlatteningError> {
    let models: Vec<ViewParams> = views.iter().map(|v| v.estimate.params).collect();
    let triangulator = Triangulator::new(&models)?;
    locate_flattened_with(&triangulator, views, pixels, options)
}

/// [`locate_flattened`] with the eq 3 normal matrix of the views' models already factored
/// (`triangulator` must be built from `views`' models, in the same order).
pub fn locate_flattened_with(
    triangulator: &Triangulator,
    views: &[FlattenedView],
    pixels: &[Point2<f64>],
    options: &FlatteningOptions,
) -> Result<Location, FlatteningError> {
    let mut location = triangulator.locate(pixels)?;
    let mut flattened = pixels.to_vec();
    for _ in 0..options.max_iterations {
        for ((flat, raw), view) in flattened.iter_mut().zip(pixels).zip(views) {
            let depth = view.depth_mm(&location.point_in_base);
            if depth.is_nan() || depth <= 0.0 {
                return Err(FlatteningError::NonPositiveDepth {
                    depth_mm: depth,
                    reference_depth_mm: view.reference_depth_mm(),
                });
            }
            *flat = view.flatten(raw, &location.point_in_base);
        }
        let next = triangulator.locate(&flattened)?;
        let moved_mm = (next.point_in_base - location.point_in_base).norm();
        location = next;
        if moved_mm < 1e-9 {
            return Ok(location);
        }
    }
    Err(FlatteningError::NoConvergence {
        iterations: options.max_iterations,
        change_px: f64::NAN,
        tolerance_px: options.tolerance_px,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A pinhole camera (x right, y down, z forward) 1 m from the target.
    pub(crate) struct Pinhole {
        camera_from_base: Rotation3<f64>,
        position_in_base: Point3<f64>,
        pub(crate) intrinsics: Intrinsics,
    }

    impl Pinhole {
        pub(crate) fn looking_at(target: &Point3<f64>, azimuth_rad: f64, distance_mm: f64) -> Self {
            let back = Vector3::new(azimuth_rad.cos(), azimuth_rad.sin(), 1.0).normalize();
            let z_axis = -back;
            let x_axis = Vector3::z().cross(&z_axis).normalize();
            let y_axis = z_axis.cross(&x_axis);
            // 25 deg horizontal field of view on 1280 px.
            let focal_length_px = 640.0 / (12.5f64).to_radians().tan();
            Self {
                camera_from_base: Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
                    x_axis.transpose(),
                    y_axis.transpose(),
                    z_axis.transpose(),
                ])),
                position_in_base: target + back * distance_mm,
                intrinsics: Intrinsics {
                    principal_point_px: Point2::new(640.0, 480.0),
                    focal_length_px,
                    radial_k1: 0.0,
                },
            }
        }

        pub(crate) fn project(&self, point_in_base: &Point3<f64>) -> Point2<f64> {
            let p = self.camera_from_base * (point_in_base - self.position_in_base);
            let f = self.intrinsics.focal_length_px;
            self.intrinsics.principal_point_px + nalgebra::Vector2::new(p.x, p.y) * (f / p.z)
        }
    }

    pub(crate) fn cube(
        rng: &mut ChaCha8Rng,
        target: &Point3<f64>,
        side_mm: f64,
        count: usize,
    ) -> Vec<Point3<f64>> {
        let h = side_mm / 2.0;
        (0..count)
            .map(|_| {
                target
                    + Vector3::new(
                        rng.random_range(-h..h),
                        rng.random_range(-h..h),
                        rng.random_range(-h..h),
                    )
            })
            .collect()
    }

    struct Figures {
        /// sigma sqrt(trace((A^T A)^-1)) of the flattened models: the noise floor of eq 3.
        noise_floor_mm: f64,
        orthographic_rms_mm: f64,
        orthographic_max_mm: f64,
        flattened_rms_mm: f64,
        flattened_max_mm: f64,
    }

    fn study(sigma_px: f64, focal_error: f64, seed: u64) -> Figures {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma_px.max(1e-300)).unwrap();
        let jitter = |rng: &mut ChaCha8Rng| {
            if sigma_px > 0.0 {
                nalgebra::Vector2::new(noise.sample(rng), noise.sample(rng))
            } else {
                nalgebra::Vector2::zeros()
            }
        };
        let target = Point3::new(900.0, 0.0, 50.0);
        let cameras = [
            Pinhole::looking_at(&target, 0.3, 1000.0),
            Pinhole::looking_at(&target, 1.5, 1000.0),
        ];
        let sample_points = cube(&mut rng, &target, 150.0, 40);
        let mut orthographic = Vec::new();
        let mut flattened = Vec::new();
        for camera in &cameras {
            let samples: Vec<ViewSample> = sample_points
                .iter()
                .map(|p| ViewSample {
                    point_in_base: *p,
                    pixel: camera.project(p) + jitter(&mut rng),
                })
                .collect();
            orthographic.push(
                estimate_view(&samples, None, &Default::default())
                    .unwrap()
                    .params,
            );
            let intrinsics = Intrinsics {
                focal_length_px: camera.intrinsics.focal_length_px * (1.0 + focal_error),
                ..camera.intrinsics
            };
            flattened.push(
                estimate_view_flattened(&samples, None, &intrinsics, &Default::default()).unwrap(),
            );
        }
        let test_points = cube(&mut rng, &target, 150.0, 300);
        let (mut o_sum, mut o_max, mut f_sum, mut f_max) = (0.0, 0.0f64, 0.0, 0.0f64);
        for point in &test_points {
            let pixels: Vec<Point2<f64>> = cameras
                .iter()
                .map(|c| c.project(point) + jitter(&mut rng))
                .collect();
            let o = (crate::vision::locate(&orthographic, &pixels)
                .unwrap()
                .point_in_base
                - point)
                .norm();
            let f = (locate_flattened(&flattened, &pixels, &Default::default())
                .unwrap()
                .point_in_base
                - point)
                .norm();
            o_sum += o * o;
            f_sum += f * f;
            o_max = o_max.max(o);
            f_max = f_max.max(f);
        }
        let n = test_points.len() as f64;
        let models: Vec<ViewParams> = flattened.iter().map(|v| v.estimate.params).collect();
        let floor = Triangulator::new(&models)
            .unwrap()
            .covariance_mm2(sigma_px)
            .trace()
            .sqrt();
        Figures {
            noise_floor_mm: floor,
            orthographic_rms_mm: (o_sum / n).sqrt(),
            orthographic_max_mm: o_max,
            flattened_rms_mm: (f_sum / n).sqrt(),
            flattened_max_mm: f_max,
        }
    }

    #[test]
    fn flattening_study_perspective_cameras_at_1_m_with_25_deg_fov() {
        let exact = study(0.0, 0.0, 12);
        println!(
            "pinhole cameras at 1 m, 25 deg FOV, 150 mm region, noiseless: orthographic model location error RMS {:.3} mm (max {:.3} mm); flattened RMS {:.2e} mm (max {:.2e} mm)",
            exact.orthographic_rms_mm,
            exact.orthographic_max_mm,
            exact.flattened_rms_mm,
            exact.flattened_max_mm
        );
        let noisy = study(0.2, 0.0, 13);
        println!(
            "  sigma 0.2 px: orthographic RMS {:.3} mm (max {:.3}); flattened RMS {:.3} mm (max {:.3}); eq 3 noise floor {:.3} mm",
            noisy.orthographic_rms_mm,
            noisy.orthographic_max_mm,
            noisy.flattened_rms_mm,
            noisy.flattened_max_mm,
            noisy.noise_floor_mm
        );
        let off = study(0.0, 0.05, 14);
        println!(
            "  focal length 5 % off, noiseless: flattened RMS {:.3} mm (max {:.3})",
            off.flattened_rms_mm, off.flattened_max_mm
        );
        assert!(exact.orthographic_rms_mm > 0.1);
        assert!(exact.flattened_max_mm < 1e-6);
        // With noise, flattening leaves only the noise floor of eq 3 (plus the fit's own noise).
        assert!(noisy.flattened_rms_mm < 1.5 * noisy.noise_floor_mm);
    }

    #[test]
    fn the_radial_term_is_found_from_the_samples_and_removes_the_lens_error() {
        // A pinhole behind a barrel lens of k1 = -0.12 (1.7 px at the edge of a 300 mm cube
        // at 1 m): the fit finds k1 and its prediction of the observed pixels drops to the
        // noise, while the view without the term leaves the lens's curvature.
        let target = Point3::new(800.0, 0.0, 100.0);
        let camera = Pinhole::looking_at(&target, 0.4, 1000.0);
        let lens = Intrinsics {
            radial_k1: -0.12,
            ..camera.intrinsics
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.05).unwrap();
        let samples: Vec<ViewSample> = cube(&mut rng, &target, 300.0, 120)
            .into_iter()
            .map(|p| {
                let pixel = lens.distort(&camera.project(&p));
                ViewSample {
                    point_in_base: p,
                    pixel: pixel + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                }
            })
            .collect();
        let plain = FlatteningOptions {
            radial_distortion: false,
            ..FlatteningOptions::default()
        };
        let without = estimate_view_flattened(&samples, None, &camera.intrinsics, &plain).unwrap();
        let with = estimate_view_flattened(
            &samples,
            None,
            &camera.intrinsics,
            &FlatteningOptions::default(),
        )
        .unwrap();
        let (rms_without, rms_with) = (
            without.observed_rms_px(&samples, None),
            with.observed_rms_px(&samples, None),
        );
        assert!(
            (with.intrinsics.radial_k1 + 0.12).abs() < 0.01,
            "k1 {}",
            with.intrinsics.radial_k1
        );
        assert!(rms_with < 0.08, "rms with k1 {rms_with}");
        assert!(rms_without > 4.0 * rms_with, "{rms_without} vs {rms_with}");
        // Undistort inverts distort.
        let pixel = Point2::new(1100.0, 130.0);
        assert!((lens.undistort(&lens.distort(&pixel)) - pixel).norm() < 1e-9);
    }

    #[test]
    fn flattening_errors() {
        let samples: Vec<ViewSample> = (0..10)
            .map(|k| ViewSample {
                point_in_base: Point3::new(k as f64, (k * k % 7) as f64, (k * k * k % 5) as f64),
                pixel: Point2::new(k as f64, 2.0 * k as f64),
            })
            .collect();
        let bad = Intrinsics {
            principal_point_px: Point2::new(640.0, 480.0),
            focal_length_px: -1.0,
            radial_k1: 0.0,
        };
        assert_eq!(
            estimate_view_flattened(&samples, None, &bad, &Default::default())
                .unwrap_err()
                .to_string(),
            "flattening: focal length -1 px or principal point is invalid (focal length finite and > 0, principal point finite)"
        );
        let good = Intrinsics {
            focal_length_px: 2886.0,
            ..bad
        };
        assert_eq!(
            estimate_view_flattened(&samples[..2], None, &good, &Default::default())
                .unwrap_err()
                .to_string(),
            "flattening: view estimation: 2 samples given, at least 4 are needed"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let target = Point3::new(900.0, 0.0, 50.0);
        let camera = Pinhole::looking_at(&target, 0.3, 1000.0);
        let perspective: Vec<ViewSample> = cube(&mut rng, &target, 150.0, 30)
            .iter()
            .map(|p| ViewSample {
                point_in_base: *p,
                pixel: camera.project(p),
            })
            .collect();
        let once = FlatteningOptions {
            max_iterations: 1,
            ..Default::default()
        };
        let message = estimate_view_flattened(&perspective, None, &camera.intrinsics, &once)
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with("flattening did not settle in 1 rounds (last change "),
            "{message}"
        );
        let view =
            estimate_view_flattened(&perspective, None, &camera.intrinsics, &Default::default())
                .unwrap();
        assert_eq!(
            locate_flattened(&[view], &[Point2::new(600.0, 400.0)], &Default::default())
                .unwrap_err()
                .to_string(),
            "flattening: location (eq 3): 1 camera(s) given, at least 2 are needed"
        );
        let tiny = Intrinsics {
            focal_length_px: 100.0,
            ..camera.intrinsics
        };
        let message = estimate_view_flattened(&perspective, None, &tiny, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with("flattening: a point's estimated depth "),
            "{message}"
        );
    }
}
