//! Location of a spot in the robot base frame from two or more cameras (eq 3).
//!
//! Eq 3 is linear in the point: each camera j contributes the two rows of eq 1,
//! `[b1 b2 b3; b5 b6 b7]_j X = (u - b4, v - b8)_j`, and the point minimises the sum of squares.
//! For a fixed set of cameras the normal matrix does not depend on the pixels, so a
//! [`Triangulator`] factors it once and locates any number of spots cheaply (matching uses it
//! for every candidate pairing).
//!
//! The residual is reported in pixels as `residual_px = sqrt(phi / n_c)`: the RMS over the
//! cameras of the reprojection distance. [`locate_rejecting_outliers`] drops, while more than
//! two cameras remain and the residual exceeds the accepted bound, the camera whose own
//! reprojection distance is largest, and reports which cameras it dropped.

use nalgebra::{Matrix3, Point2, Point3, Vector3};

use super::camera_model::ViewParams;

/// A spot located by eq 3.
#[derive(Debug, Clone, PartialEq)]
pub struct Location {
    /// The least-squares point of eq 3, base frame, mm.
    pub point_in_base: Point3<f64>,
    /// sqrt(phi / n_c): RMS over the used cameras of the reprojection distance, px.
    pub residual_px: f64,
    /// Indices (into the given cameras) of the cameras used.
    pub cameras_used: Vec<usize>,
    /// Indices of the cameras dropped as outliers, in the order they were dropped.
    pub cameras_rejected: Vec<usize>,
}

/// Settings of [`locate_rejecting_outliers`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocationOptions {
    /// Largest accepted `residual_px`.
    pub max_residual_px: f64,
}

impl Default for LocationOptions {
    fn default() -> Self {
        Self {
            max_residual_px: 1.0,
        }
    }
}

/// What can go wrong in location.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocationError {
    /// Fewer than two cameras. Eq 3 needs the spot in at least two cameras.
    #[error("location (eq 3): {got} camera(s) given, at least 2 are needed")]
    TooFewCameras { got: usize },
    /// One pixel per camera is needed.
    #[error("location (eq 3): {views} view models but {pixels} pixels (one pixel per camera)")]
    CountMismatch { views: usize, pixels: usize },
    /// A pixel or view parameter is NaN or infinite.
    #[error("location (eq 3): camera {camera} has a non-finite pixel or view parameter")]
    NonFinite { camera: usize },
    /// The cameras' lines of sight are (nearly) parallel or a model has zero scale: the depth
    /// is not determined. Place the cameras so they view the work from different directions.
    #[error(
        "location (eq 3): the cameras do not determine the point (normal matrix eigenvalue ratio {ratio:.2e}, at least {min:.0e} needed); view the work from different directions"
    )]
    Singular { ratio: f64, min: f64 },
    /// The residual stays above the bound with two cameras left: the pixels do not belong to
    /// one spot (wrong match) or a model is wrong.
    #[error(
        "location (eq 3): residual {residual_px:.3} px exceeds the accepted {max_px:.3} px with cameras {cameras:?}"
    )]
    ResidualTooLarge {
        residual_px: f64,
        max_px: f64,
        cameras: Vec<usize>,
    },
}

/// Smallest accepted ratio of the normal matrix's eigenvalues.
const MIN_EIGEN_RATIO: f64 = 1e-8;

/// Eq 3 for a fixed set of cameras, with the normal matrix factored once.
#[derive(Debug, Clone)]
pub struct Triangulator {
    views: Vec<ViewParams>,
    /// (sum_j P_j^T P_j)^-1.
    normal_inverse: Matrix3<f64>,
}

impl Triangulator {
    /// Prepare eq 3 for these cameras (at least two, lines of sight not parallel).
    pub fn new(views: &[ViewParams]) -> Result<Self, LocationError> {
        if views.len() < 2 {
            return Err(LocationError::TooFewCameras { got: views.len() });
        }
        if let Some(camera) = views.iter().position(|v| !v.is_finite()) {
            return Err(LocationError::NonFinite { camera });
        }
        let mut normal = Matrix3::zeros();
        for view in views {
            let linear = view.jacobian_wrt_point();
            normal += linear.transpose() * linear;
        }
        let eigen = normal.symmetric_eigenvalues();
        let ratio = if eigen.max() > 0.0 {
            eigen.min() / eigen.max()
        } else {
            0.0
        };
        let singular = LocationError::Singular {
            ratio,
            min: MIN_EIGEN_RATIO,
        };
        if ratio.is_nan() || ratio < MIN_EIGEN_RATIO {
            return Err(singular);
        }
        let normal_inverse = normal.try_inverse().ok_or(singular)?;
        Ok(Self {
            views: views.to_vec(),
            normal_inverse,
        })
    }

    /// The cameras, in the order given.
    pub fn views(&self) -> &[ViewParams] {
        &self.views
    }

    /// Covariance of the located point, mm², for independent pixel noise of `sigma_px` on each
    /// coordinate: sigma² (sum_j P_j^T P_j)^-1.
    pub fn covariance_mm2(&self, sigma_px: f64) -> Matrix3<f64> {
        self.normal_inverse * (sigma_px * sigma_px)
    }

    /// Eq 3: the point and phi (the minimised sum of squares, px²). `pixels` holds one pixel per
    /// camera, in the cameras' order; non-finite pixels give non-finite results.
    pub fn solve(&self, pixels: &[Point2<f64>]) -> (Point3<f64>, f64) {
        let mut rhs = Vector3::zeros();
        for (view, pixel) in self.views.iter().zip(pixels) {
            let linear = view.jacobian_wrt_point();
            rhs += linear.transpose() * (pixel.coords - view.offset_px());
        }
        let point = Point3::from(self.normal_inverse * rhs);
        let phi = self
            .views
            .iter()
            .zip(pixels)
            .map(|(view, pixel)| (view.project(&point) - pixel).norm_squared())
            .sum();
        (point, phi)
    }

    /// Eq 3 with the checks of [`locate`]; `residual_px = sqrt(phi / n_c)`.
    pub fn locate(&self, pixels: &[Point2<f64>]) -> Result<Location, LocationError> {
        if pixels.len() != self.views.len() {
            return Err(LocationError::CountMismatch {
                views: self.views.len(),
                pixels: pixels.len(),
            });
        }
        if let Some(camera) = pixels
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(LocationError::NonFinite { camera });
        }
        let (point_in_base, phi) = self.solve(pixels);
        Ok(Location {
            point_in_base,
            residual_px: (phi / pixels.len() as f64).sqrt(),
            cameras_used: (0..pixels.len()).collect(),
            cameras_rejected: Vec::new(),
        })
    }
}

/// Eq 3 over all given cameras (one pixel per view model), no rejection.
pub fn locate(views: &[ViewParams], pixels: &[Point2<f64>]) -> Result<Location, LocationError> {
    if views.len() != pixels.len() {
        return Err(LocationError::CountMismatch {
            views: views.len(),
            pixels: pixels.len(),
        });
    }
    Triangulator::new(views)?.locate(pixels)
}

/// Eq 3 with outlier rejection: while the residual exceeds `options.max_residual_px` and more
/// than two cameras remain, drop the camera with the largest reprojection distance and solve
/// again. With two cameras left and the residual still too large: [`LocationError::ResidualTooLarge`].
pub fn locate_rejecting_outliers(
    views: &[ViewParams],
    pixels: &[Point2<f64>],
    options: &LocationOptions,
) -> Result<Location, LocationError> {
    if views.len() != pixels.len() {
        return Err(LocationError::CountMismatch {
            views: views.len(),
            pixels: pixels.len(),
        });
    }
    let mut used: Vec<usize> = (0..views.len()).collect();
    let mut rejected = Vec::new();
    loop {
        let used_views: Vec<ViewParams> = used.iter().map(|&j| views[j]).collect();
        let used_pixels: Vec<Point2<f64>> = used.iter().map(|&j| pixels[j]).collect();
        let location = Triangulator::new(&used_views)?.locate(&used_pixels)?;
        if location.residual_px <= options.max_residual_px {
            return Ok(Location {
                cameras_used: used,
                cameras_rejected: rejected,
                ..location
            });
        }
        if used.len() <= 2 {
            return Err(LocationError::ResidualTooLarge {
                residual_px: location.residual_px,
                max_px: options.max_residual_px,
                cameras: used,
            });
        }
        let worst = (0..used.len())
            .max_by(|&a, &b| {
                let distance = |k: usize| {
                    (used_views[k].project(&location.point_in_base) - used_pixels[k]).norm()
                };
                distance(a).total_cmp(&distance(b))
            })
            .unwrap_or(0);
        rejected.push(used.remove(worst));
    }
}

#[cfg(test)]
/// Test helper: a camera looking at `target` from azimuth `azimuth_rad`, 45 degrees down.
pub(crate) fn camera_looking_at(target: Point3<f64>, azimuth_rad: f64, scale: f64) -> ViewParams {
    let direction = Vector3::new(-azimuth_rad.cos(), -azimuth_rad.sin(), -1.0);
    ViewParams::looking_at(&target, &direction, scale, &Point2::new(640.0, 480.0)).unwrap()
}

#[cfg(test)]
mod tests {
    use super::camera_looking_at;
    use super::*;
    use crate::vision::view_estimation::random_view;
    use nalgebra::Vector2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn exact_pixels_locate_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let views = [
            random_view(&mut rng),
            random_view(&mut rng),
            random_view(&mut rng),
        ];
        let point = Point3::new(903.0, -41.0, 120.5);
        let pixels: Vec<Point2<f64>> = views.iter().map(|v| v.project(&point)).collect();
        let location = locate(&views, &pixels).unwrap();
        assert!((location.point_in_base - point).norm() < 1e-9);
        assert!(location.residual_px < 1e-9);
    }

    #[test]
    fn two_cameras_with_0_2_px_noise_match_the_predicted_covariance() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            camera_looking_at(target, 0.3, 2.9),
            camera_looking_at(target, 1.4, 2.9),
        ];
        let triangulator = Triangulator::new(&views).unwrap();
        let noise = Normal::new(0.0, 0.2).unwrap();
        let count = 4000;
        let mut sum_squares = 0.0;
        for _ in 0..count {
            let point = target
                + Vector3::new(
                    rng.random_range(-60.0..60.0),
                    rng.random_range(-60.0..60.0),
                    rng.random_range(-20.0..20.0),
                );
            let pixels: Vec<Point2<f64>> = views
                .iter()
                .map(|v| {
                    v.project(&point) + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
                })
                .collect();
            let location = triangulator.locate(&pixels).unwrap();
            sum_squares += (location.point_in_base - point).norm_squared();
        }
        let rms_mm = (sum_squares / count as f64).sqrt();
        let predicted_mm = triangulator.covariance_mm2(0.2).trace().sqrt();
        println!(
            "two cameras 64 deg apart, 2.9 px/mm, sigma 0.2 px: 3D RMS location error {rms_mm:.4} mm (predicted sigma sqrt(trace((A^T A)^-1)) = {predicted_mm:.4} mm)"
        );
        assert!((rms_mm / predicted_mm - 1.0).abs() < 0.05);
    }

    #[test]
    fn an_outlier_camera_is_rejected_and_reported() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let views = [
            camera_looking_at(target, 0.0, 2.9),
            camera_looking_at(target, 1.0, 2.9),
            camera_looking_at(target, 2.0, 2.9),
            camera_looking_at(target, 3.0, 2.9),
        ];
        let point = Point3::new(910.0, 12.0, 40.0);
        let mut pixels: Vec<Point2<f64>> = views.iter().map(|v| v.project(&point)).collect();
        pixels[2].x += 25.0;
        let location =
            locate_rejecting_outliers(&views, &pixels, &LocationOptions::default()).unwrap();
        assert_eq!(location.cameras_rejected, vec![2]);
        assert_eq!(location.cameras_used, vec![0, 1, 3]);
        assert!((location.point_in_base - point).norm() < 1e-9);
    }

    #[test]
    fn errors_name_the_problem() {
        let target = Point3::new(900.0, 0.0, 50.0);
        let a = camera_looking_at(target, 0.0, 2.9);
        let b = camera_looking_at(target, 1.0, 2.9);
        let pixel = Point2::new(600.0, 400.0);
        assert_eq!(
            locate(&[a], &[pixel]).unwrap_err().to_string(),
            "location (eq 3): 1 camera(s) given, at least 2 are needed"
        );
        assert_eq!(
            locate(&[a, b], &[pixel]).unwrap_err().to_string(),
            "location (eq 3): 2 view models but 1 pixels (one pixel per camera)"
        );
        assert_eq!(
            locate(&[a, b], &[pixel, Point2::new(f64::NAN, 1.0)])
                .unwrap_err()
                .to_string(),
            "location (eq 3): camera 1 has a non-finite pixel or view parameter"
        );
        let message = locate(&[a, a], &[pixel, pixel]).unwrap_err().to_string();
        assert!(
            message.starts_with("location (eq 3): the cameras do not determine the point (normal matrix eigenvalue ratio "),
            "{message}"
        );
        let far = Point2::new(pixel.x + 50.0, pixel.y);
        let message =
            locate_rejecting_outliers(&[a, b], &[pixel, far], &LocationOptions::default())
                .unwrap_err()
                .to_string();
        assert!(
            message.starts_with("location (eq 3): residual ")
                && message.ends_with(" px exceeds the accepted 1.000 px with cameras [0, 1]"),
            "{message}"
        );
    }
}
