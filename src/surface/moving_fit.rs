//! A moving local fit of eq 6: at every query point (x, y) the quadratic is refitted to the
//! points with Gaussian distance weights w = exp(-d² / (2 h²)), d the distance in the local x-y
//! plane from the query and h the stated bandwidth (default 15 mm, about one and a half spot
//! spacings of a 7x7 grid over 60 mm).
//!
//! The local frame and the support are those of the global fit ([`super::quadratic_fit`]):
//! same origin, axes, footprint and margin, so the two models are interchangeable.
//! The jet at the query is that of the local weighted quadratic at its centre: z = c0,
//! p = c1, q = c2, r = 2 c3, s = c4, t = 2 c5. Every coefficient is a smooth (C-infinity)
//! function of the query because the weights are, so geodesic integration sees smooth jets;
//! p and q are the moving least squares "diffuse" derivatives, which equal the derivatives of z
//! exactly on quadratic data and to the fit's accuracy elsewhere.

use nalgebra::{Isometry3, Point2, Point3};

use super::quadratic_fit::{
    QuadraticFit, QuadraticFitOptions, check_points, fit_quadratic, quadratic_jet,
    quadratic_least_squares,
};
use super::{SurfaceError, SurfaceJet, SurfaceModel};

/// Settings of [`fit_moving_quadratic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingFitOptions {
    /// Gaussian bandwidth h of the distance weights, mm.
    pub bandwidth_mm: f64,
    /// Frame, support and conditioning settings shared with the global fit.
    pub global: QuadraticFitOptions,
}

impl Default for MovingFitOptions {
    fn default() -> Self {
        Self {
            bandwidth_mm: 15.0,
            global: QuadraticFitOptions::default(),
        }
    }
}

/// Eq 6 refitted around every query point.
#[derive(Debug, Clone, PartialEq)]
pub struct MovingQuadraticFit {
    global: QuadraticFit,
    bandwidth_mm: f64,
    max_condition: f64,
}

/// Build a moving fit: the global fit fixes the frame and the support.
pub fn fit_moving_quadratic(
    points_in_base: &[Point3<f64>],
    options: &MovingFitOptions,
) -> Result<MovingQuadraticFit, SurfaceError> {
    check_points(points_in_base, "moving quadratic fit")?;
    if !(options.bandwidth_mm.is_finite() && options.bandwidth_mm > 0.0) {
        return Err(SurfaceError::InvalidParameter {
            name: "bandwidth_mm".to_string(),
            value: options.bandwidth_mm,
            accepted: "finite and > 0".to_string(),
        });
    }
    let global = fit_quadratic(points_in_base, &options.global)?;
    Ok(MovingQuadraticFit {
        global,
        bandwidth_mm: options.bandwidth_mm,
        max_condition: options.global.max_condition,
    })
}

impl MovingQuadraticFit {
    /// The global fit that fixes frame and support.
    pub fn global(&self) -> &QuadraticFit {
        &self.global
    }

    /// The Gaussian bandwidth, mm.
    pub fn bandwidth_mm(&self) -> f64 {
        self.bandwidth_mm
    }

    /// RMS of the height residuals of the points, each against the fit centred on it, mm.
    pub fn rms_mm(&self) -> Result<f64, SurfaceError> {
        let points = self.global.points_in_local();
        let mut sum = 0.0;
        for p in points {
            let jet = self.jet(p.x, p.y)?;
            sum += (p.z - jet.z_mm).powi(2);
        }
        Ok((sum / points.len() as f64).sqrt())
    }

    /// The local weighted quadratic about (x, y): c0..c5 in mm about the query.
    pub fn local_coefficients(&self, x_mm: f64, y_mm: f64) -> Result<[f64; 6], SurfaceError> {
        let footprint = self.global.footprint();
        if !footprint.contains(&Point2::new(x_mm, y_mm)) {
            return Err(footprint.outside_error(x_mm, y_mm));
        }
        let points = self.global.points_in_local();
        let h2 = 2.0 * self.bandwidth_mm * self.bandwidth_mm;
        let weights: Vec<f64> = points
            .iter()
            .map(|p| (-((p.x - x_mm).powi(2) + (p.y - y_mm).powi(2)) / h2).exp())
            .collect();
        quadratic_least_squares(
            points,
            Some(&weights),
            &Point2::new(x_mm, y_mm),
            self.bandwidth_mm,
            self.max_condition,
            "moving quadratic fit",
        )
    }
}

impl SurfaceModel for MovingQuadraticFit {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.global.base_from_local()
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let c = self.local_coefficients(x_mm, y_mm)?;
        Ok(quadratic_jet(&c, 0.0, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::quadratic_fit::test_points::sphere_grid;

    #[test]
    fn exact_quadratic_points_give_the_exact_jet() {
        let a = [2.0, 0.0, 0.0, 0.003, 0.002, -0.004];
        let mut points = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (i as f64 * 10.0, j as f64 * 10.0);
                points.push(Point3::new(
                    x,
                    y,
                    a[0] + a[3] * x * x + a[4] * x * y + a[5] * y * y,
                ));
            }
        }
        let moving = fit_moving_quadratic(&points, &Default::default()).unwrap();
        let global = moving.global();
        for (x, y) in [(0.0, 0.0), (13.0, -21.0), (-28.0, 4.0)] {
            let expected = global.jet(x, y).unwrap();
            let jet = moving.jet(x, y).unwrap();
            for (got, want) in [
                (jet.z_mm, expected.z_mm),
                (jet.p, expected.p),
                (jet.q, expected.q),
                (jet.r, expected.r),
                (jet.s, expected.s),
                (jet.t, expected.t),
            ] {
                assert!((got - want).abs() < 1e-9, "{got} vs {want} at ({x}, {y})");
            }
        }
    }

    /// Height error of a model against the true sphere: distance of the model point from the
    /// centre minus the radius, over a fine grid of the 60 mm patch.
    fn sphere_errors(
        model: &dyn SurfaceModel,
        centre: &Point3<f64>,
        radius: f64,
    ) -> (f64, f64, f64) {
        let mut max: f64 = 0.0;
        let mut max_normal_deg: f64 = 0.0;
        let mut sum = 0.0;
        let mut count = 0;
        for i in -30..=30 {
            for j in -30..=30 {
                let point = model.point_in_base(i as f64, j as f64).unwrap();
                let error = (point - centre).norm() - radius;
                max = max.max(error.abs());
                let normal = model.normal_in_base(i as f64, j as f64).unwrap();
                let radial = (point - centre).normalize();
                max_normal_deg =
                    max_normal_deg.max(normal.dot(&radial).clamp(-1.0, 1.0).acos().to_degrees());
                sum += error * error;
                count += 1;
            }
        }
        (max, (sum / count as f64).sqrt(), max_normal_deg)
    }

    #[test]
    fn sphere_patch_single_fit_against_moving_fit() {
        let centre = Point3::new(900.0, 0.0, -70.0);
        let radius = 120.0;
        let points = sphere_grid(&centre, radius, 10.0);
        let moving = fit_moving_quadratic(&points, &Default::default()).unwrap();
        let single = moving.global();
        let (single_max, single_rms, single_normal) = sphere_errors(single, &centre, radius);
        let (moving_max, moving_rms, moving_normal) = sphere_errors(&moving, &centre, radius);
        println!(
            "sphere R=120, 7x7 points over 60 mm: single fit RMS {:.4} mm, height error max {single_max:.4} / RMS {single_rms:.4} mm, normal error max {single_normal:.3} deg; moving fit (h = 15 mm) RMS {:.4} mm, height error max {moving_max:.4} / RMS {moving_rms:.4} mm, normal error max {moving_normal:.3} deg",
            single.rms_mm(),
            moving.rms_mm().unwrap()
        );
        for bandwidth_mm in [8.0, 10.0, 20.0] {
            let options = MovingFitOptions {
                bandwidth_mm,
                ..Default::default()
            };
            let other = fit_moving_quadratic(&points, &options).unwrap();
            let (max, rms, normal) = sphere_errors(&other, &centre, radius);
            println!(
                "  moving fit h = {bandwidth_mm} mm: height error max {max:.4} / RMS {rms:.4} mm, normal error max {normal:.3} deg"
            );
        }
        // The same with located spots: 0.15 mm of noise along the normal (seeded).
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let noise = Normal::new(0.0, 0.15).unwrap();
        let noisy: Vec<Point3<f64>> = points
            .iter()
            .map(|p| p + (p - centre).normalize() * noise.sample(&mut rng))
            .collect();
        let noisy_single =
            crate::surface::quadratic_fit::fit_quadratic(&noisy, &Default::default()).unwrap();
        let (max, rms, normal) = sphere_errors(&noisy_single, &centre, radius);
        println!(
            "  with 0.15 mm noise: single fit height error max {max:.4} / RMS {rms:.4} mm, normal error max {normal:.3} deg"
        );
        for bandwidth_mm in [10.0, 15.0, 20.0] {
            let options = MovingFitOptions {
                bandwidth_mm,
                ..Default::default()
            };
            let other = fit_moving_quadratic(&noisy, &options).unwrap();
            let (max, rms, normal) = sphere_errors(&other, &centre, radius);
            println!(
                "  with 0.15 mm noise: moving fit h = {bandwidth_mm} mm: height error max {max:.4} / RMS {rms:.4} mm, normal error max {normal:.3} deg"
            );
        }
        assert!(moving_max < single_max);
        assert!(moving_rms < single_rms);
    }

    #[test]
    fn moving_fit_errors() {
        let centre = Point3::new(900.0, 0.0, -70.0);
        let points = sphere_grid(&centre, 120.0, 10.0);
        assert_eq!(
            fit_moving_quadratic(&points[..4], &Default::default())
                .unwrap_err()
                .to_string(),
            "moving quadratic fit: 4 points given, at least 6 are needed"
        );
        let options = MovingFitOptions {
            bandwidth_mm: 0.0,
            ..Default::default()
        };
        assert_eq!(
            fit_moving_quadratic(&points, &options)
                .unwrap_err()
                .to_string(),
            "invalid surface parameter bandwidth_mm = 0: finite and > 0"
        );
        let narrow = MovingFitOptions {
            bandwidth_mm: 1.0,
            ..Default::default()
        };
        let moving = fit_moving_quadratic(&points, &narrow).unwrap();
        let message = moving.jet(5.0, 5.0).unwrap_err().to_string();
        assert!(
            message.starts_with(
                "moving quadratic fit: the point layout is ill-conditioned (condition number "
            ),
            "{message}"
        );
        let moving = fit_moving_quadratic(&points, &Default::default()).unwrap();
        assert_eq!(
            moving.jet(0.0, 40.0).unwrap_err().to_string(),
            "point (0.000, 40.000) mm of the local frame lies outside the surface model's support (convex hull of the 49 fitted points plus a 5.0 mm margin)"
        );
    }
}
