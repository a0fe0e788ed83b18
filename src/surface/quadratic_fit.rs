//! The quadratic surface of eq 6, z = a0 + a1 x + a2 y + a3 x² + a4 x y + a5 y², fitted by
//! least squares to points located in the base frame (the laser spots of eq 3).
//!
//! The local frame is chosen from the points ([`local_frame_from_points`]): origin at their
//! centroid, z along the normal of their least-squares plane (smallest principal axis, from the
//! eigen decomposition of the scatter matrix, i.e. the SVD of the centred points), oriented to
//! the side of a given "up" direction (base +z by default); x along base x projected onto the
//! plane (base y where x is nearly normal to it); y = z × x.
//!
//! The model supports the points' footprint: their convex hull in the local x-y plane grown by a
//! stated margin ([`Footprint`]). Queries beyond it are [`SurfaceError::OutsideSupport`].
//! The least squares run in coordinates centred on the fit centre and scaled by the footprint
//! size; a normal matrix whose condition number exceeds the accepted bound (collinear points,
//! points on a conic, too few distinct points) is [`SurfaceError::IllConditioned`].

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector3, Vector6,
};

use super::{SurfaceError, SurfaceJet, SurfaceModel};

/// Fewest points a quadratic (eq 6) accepts.
pub const MIN_FIT_POINTS: usize = 6;

/// Settings of [`fit_quadratic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadraticFitOptions {
    /// Margin around the convex hull of the points within which queries are accepted, mm.
    pub support_margin_mm: f64,
    /// The side the local +z (the surface normal) points to, base frame (towards the cameras
    /// and the tool). Default base +z.
    pub up_in_base: Vector3<f64>,
    /// Largest accepted condition number of the scaled least-squares design matrix.
    pub max_condition: f64,
}

impl Default for QuadraticFitOptions {
    fn default() -> Self {
        Self {
            support_margin_mm: 5.0,
            up_in_base: Vector3::z(),
            max_condition: 1e6,
        }
    }
}

/// The region a fit supports: convex hull of the points in the local x-y plane plus a margin.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    /// Hull vertices, counter-clockwise, local frame, mm.
    pub hull: Vec<Point2<f64>>,
    /// Accepted distance outside the hull, mm.
    pub margin_mm: f64,
    /// Number of points the hull was made from.
    pub point_count: usize,
}

impl Footprint {
    /// The convex hull (monotone chain) of the points, with a margin.
    pub fn new(points: &[Point2<f64>], margin_mm: f64) -> Self {
        let mut sorted: Vec<Point2<f64>> = points.to_vec();
        sorted.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        sorted.dedup();
        let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
            (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
        };
        let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * sorted.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
                Box::new(sorted.iter())
            } else {
                Box::new(sorted.iter().rev())
            };
            for p in iter {
                while hull.len() >= start + 2
                    && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
                {
                    hull.pop();
                }
                hull.push(*p);
            }
            hull.pop();
        }
        Self {
            hull,
            margin_mm,
            point_count: points.len(),
        }
    }

    /// Distance of a local x-y point outside the hull (0 inside), mm.
    pub fn distance_outside_mm(&self, point: &Point2<f64>) -> f64 {
        let n = self.hull.len();
        if n == 0 {
            return f64::INFINITY;
        }
        if n == 1 {
            return (point - self.hull[0]).norm();
        }
        let mut inside = n >= 3;
        let mut nearest = f64::INFINITY;
        for k in 0..n {
            let a = self.hull[k];
            let b = self.hull[(k + 1) % n];
            let edge = b - a;
            let to_point = point - a;
            if edge.x * to_point.y - edge.y * to_point.x < 0.0 {
                inside = false;
            }
            let t =
                (to_point.dot(&edge) / edge.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            nearest = nearest.min((to_point - edge * t).norm());
        }
        if inside { 0.0 } else { nearest }
    }

    /// Whether a local x-y point lies within the hull plus margin.
    pub fn contains(&self, point: &Point2<f64>) -> bool {
        self.distance_outside_mm(point) <= self.margin_mm
    }

    /// Error for a query outside the footprint.
    pub fn outside_error(&self, x_mm: f64, y_mm: f64) -> SurfaceError {
        SurfaceError::OutsideSupport {
            x_mm,
            y_mm,
            support: format!(
                "convex hull of the {} fitted points plus a {:.1} mm margin",
                self.point_count, self.margin_mm
            ),
        }
    }

    /// Radius of the smallest origin-centred disc holding the hull, mm.
    pub fn radius_mm(&self) -> f64 {
        self.hull
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, f64::max)
    }
}

/// The local frame of a fit: origin at the centroid, z along the plane-fit normal (towards
/// `up_in_base`), x along base x projected onto the plane.
pub fn local_frame_from_points(
    points_in_base: &[Point3<f64>],
    up_in_base: &Vector3<f64>,
    what: &str,
) -> Result<Isometry3<f64>, SurfaceError> {
    if points_in_base.len() < 3 {
        return Err(SurfaceError::TooFewPoints {
            what: what.to_string(),
            got: points_in_base.len(),
            needed: MIN_FIT_POINTS,
        });
    }
    if points_in_base
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(SurfaceError::IllConditioned {
            what: what.to_string(),
            detail: "a point has a non-finite coordinate".to_string(),
        });
    }
    let count = points_in_base.len() as f64;
    let centroid = points_in_base
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords)
        / count;
    let mut scatter = Matrix3::zeros();
    for p in points_in_base {
        let d = p.coords - centroid;
        scatter += d * d.transpose();
    }
    let eigen = scatter.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let widest = eigen.eigenvalues[order[0]].max(0.0);
    let second = eigen.eigenvalues[order[1]].max(0.0);
    if second.is_nan() || second <= 1e-8 * widest || widest <= 0.0 {
        return Err(SurfaceError::IllConditioned {
            what: what.to_string(),
            detail: format!(
                "the points are collinear (spread ratio {:.2e})",
                if widest > 0.0 {
                    (second / widest).sqrt()
                } else {
                    0.0
                }
            ),
        });
    }
    let mut normal: Vector3<f64> = eigen.eigenvectors.column(order[2]).into_owned();
    if normal.dot(up_in_base) < 0.0 {
        normal = -normal;
    }
    let mut x_axis = Vector3::x() - normal * normal.x;
    if x_axis.norm() < 0.1 {
        x_axis = Vector3::y() - normal * normal.y;
    }
    let x_axis = x_axis.normalize();
    let y_axis = normal.cross(&x_axis);
    let rotation =
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[x_axis, y_axis, normal]),
        ));
    Ok(Isometry3::from_parts(
        Translation3::from(centroid),
        rotation,
    ))
}

/// Weighted least squares of eq 6 about `centre` (local x-y, mm), coordinates scaled by
/// `scale_mm`. Returns the coefficients in mm about the centre:
/// z = c0 + c1 dx + c2 dy + c3 dx² + c4 dx dy + c5 dy².
pub(crate) fn quadratic_least_squares(
    points_in_local: &[Point3<f64>],
    weights: Option<&[f64]>,
    centre: &Point2<f64>,
    scale_mm: f64,
    max_condition: f64,
    what: &str,
) -> Result<[f64; 6], SurfaceError> {
    let mut normal = Matrix6::zeros();
    let mut rhs = Vector6::zeros();
    for (k, p) in points_in_local.iter().enumerate() {
        let w = weights.map_or(1.0, |w| w[k]);
        let x = (p.x - centre.x) / scale_mm;
        let y = (p.y - centre.y) / scale_mm;
        let row = Vector6::new(1.0, x, y, x * x, x * y, y * y);
        normal += row * row.transpose() * w;
        rhs += row * (w * p.z);
    }
    let eigen = normal.symmetric_eigenvalues();
    let (largest, smallest) = (eigen.max(), eigen.min());
    let condition = if smallest > 0.0 {
        (largest / smallest).sqrt()
    } else {
        f64::INFINITY
    };
    if condition.is_nan() || condition > max_condition {
        return Err(SurfaceError::IllConditioned {
            what: what.to_string(),
            detail: format!(
                "condition number {condition:.2e} of the eq 6 least squares exceeds {max_condition:.0e}"
            ),
        });
    }
    let Some(cholesky) = normal.cholesky() else {
        return Err(SurfaceError::IllConditioned {
            what: what.to_string(),
            detail: "the eq 6 normal matrix is not positive definite".to_string(),
        });
    };
    let c = cholesky.solve(&rhs);
    let s2 = scale_mm * scale_mm;
    Ok([
        c[0],
        c[1] / scale_mm,
        c[2] / scale_mm,
        c[3] / s2,
        c[4] / s2,
        c[5] / s2,
    ])
}

/// The jet of z = c0 + c1 dx + c2 dy + c3 dx² + c4 dx dy + c5 dy² at offset (dx, dy).
pub(crate) fn quadratic_jet(c: &[f64; 6], dx: f64, dy: f64) -> SurfaceJet {
    SurfaceJet {
        z_mm: c[0] + c[1] * dx + c[2] * dy + c[3] * dx * dx + c[4] * dx * dy + c[5] * dy * dy,
        p: c[1] + 2.0 * c[3] * dx + c[4] * dy,
        q: c[2] + c[4] * dx + 2.0 * c[5] * dy,
        r: 2.0 * c[3],
        s: c[4],
        t: 2.0 * c[5],
    }
}

/// Eq 6 fitted to points: one patch for the whole footprint.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticFit {
    base_from_local: Isometry3<f64>,
    coefficients: [f64; 6],
    points_in_local: Vec<Point3<f64>>,
    footprint: Footprint,
    rms_mm: f64,
    max_residual_mm: f64,
}

impl QuadraticFit {
    /// Eq 6 fitted in a given local frame.
    pub fn in_frame(
        points_in_base: &[Point3<f64>],
        base_from_local: Isometry3<f64>,
        options: &QuadraticFitOptions,
    ) -> Result<Self, SurfaceError> {
        let what = "quadratic fit (eq 6)";
        check_points(points_in_base, what)?;
        if !(options.support_margin_mm.is_finite() && options.support_margin_mm >= 0.0) {
            return Err(SurfaceError::InvalidParameter {
                name: "support_margin_mm".to_string(),
                value: options.support_margin_mm,
                accepted: "finite and >= 0".to_string(),
            });
        }
        let points_in_local: Vec<Point3<f64>> = points_in_base
            .iter()
            .map(|p| base_from_local.inverse_transform_point(p))
            .collect();
        let flat: Vec<Point2<f64>> = points_in_local.iter().map(|p| p.xy()).collect();
        let footprint = Footprint::new(&flat, options.support_margin_mm);
        let scale = footprint.radius_mm().max(1e-9);
        let coefficients = quadratic_least_squares(
            &points_in_local,
            None,
            &Point2::origin(),
            scale,
            options.max_condition,
            what,
        )?;
        let residuals: Vec<f64> = points_in_local
            .iter()
            .map(|p| p.z - quadratic_jet(&coefficients, p.x, p.y).z_mm)
            .collect();
        let rms_mm = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
        let max_residual_mm = residuals.iter().map(|r| r.abs()).fold(0.0, f64::max);
        Ok(Self {
            base_from_local,
            coefficients,
            points_in_local,
            footprint,
            rms_mm,
            max_residual_mm,
        })
    }

    /// a0..a5 of eq 6 in the local frame (mm, 1, 1, 1/mm, 1/mm, 1/mm).
    pub fn coefficients(&self) -> [f64; 6] {
        self.coefficients
    }

    /// RMS of the height residuals of the fitted points, mm.
    pub fn rms_mm(&self) -> f64 {
        self.rms_mm
    }

    /// Largest height residual of a fitted point, mm.
    pub fn max_residual_mm(&self) -> f64 {
        self.max_residual_mm
    }

    /// The region the fit supports.
    pub fn footprint(&self) -> &Footprint {
        &self.footprint
    }

    /// The fitted points in the local frame.
    pub fn points_in_local(&self) -> &[Point3<f64>] {
        &self.points_in_local
    }
}

/// Fewer than six points, or non-finite ones, are refused.
pub(crate) fn check_points(points_in_base: &[Point3<f64>], what: &str) -> Result<(), SurfaceError> {
    if points_in_base.len() < MIN_FIT_POINTS {
        return Err(SurfaceError::TooFewPoints {
            what: what.to_string(),
            got: points_in_base.len(),
            needed: MIN_FIT_POINTS,
        });
    }
    if points_in_base
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(SurfaceError::IllConditioned {
            what: what.to_string(),
            detail: "a point has a non-finite coordinate".to_string(),
        });
    }
    Ok(())
}

/// Eq 6 fitted to points in the base frame, in a local frame chosen from the points.
pub fn fit_quadratic(
    points_in_base: &[Point3<f64>],
    options: &QuadraticFitOptions,
) -> Result<QuadraticFit, SurfaceError> {
    let what = "quadratic fit (eq 6)";
    check_points(points_in_base, what)?;
    let base_from_local = local_frame_from_points(points_in_base, &options.up_in_base, what)?;
    QuadraticFit::in_frame(points_in_base, base_from_local, options)
}

impl SurfaceModel for QuadraticFit {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        if !self.footprint.contains(&Point2::new(x_mm, y_mm)) {
            return Err(self.footprint.outside_error(x_mm, y_mm));
        }
        Ok(quadratic_jet(&self.coefficients, x_mm, y_mm))
    }
}

/// Test scenes shared with the moving fit.
#[cfg(test)]
pub(crate) mod test_points {
    use nalgebra::{Point3, Vector3};

    /// A 7x7 grid of `step_mm` on the sphere of radius `radius_mm` about `centre`, top side.
    pub fn sphere_grid(centre: &Point3<f64>, radius_mm: f64, step_mm: f64) -> Vec<Point3<f64>> {
        let mut points = Vec::new();
        for a in -3..=3 {
            for b in -3..=3 {
                let (x, y) = (a as f64 * step_mm, b as f64 * step_mm);
                let z = (radius_mm * radius_mm - x * x - y * y).sqrt();
                points.push(centre + Vector3::new(x, y, z));
            }
        }
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn tilted_frame() -> Isometry3<f64> {
        Isometry3::new(
            Vector3::new(850.0, -20.0, 40.0),
            Vector3::new(0.2, -0.15, 0.4),
        )
    }

    /// Points of z = f(x, y) on a symmetric grid of a generating frame: their plane fit normal is
    /// that frame's z, so the chosen local frame is the generating one shifted along z.
    fn quadratic_points(a: &[f64; 6], frame: &Isometry3<f64>) -> Vec<Point3<f64>> {
        let mut points = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (x, y) = (i as f64 * 9.0, j as f64 * 9.0);
                let z = a[0] + a[3] * x * x + a[4] * x * y + a[5] * y * y;
                points.push(frame * Point3::new(x, y, z));
            }
        }
        points
    }

    #[test]
    fn an_exact_quadratic_is_recovered_from_exact_points() {
        let a = [3.0, 0.0, 0.0, 0.004, -0.0025, 0.0061];
        let frame = tilted_frame();
        let points = quadratic_points(&a, &frame);
        let fit = fit_quadratic(&points, &QuadraticFitOptions::default()).unwrap();
        let c = fit.coefficients();
        assert!(fit.rms_mm() < 1e-10, "{}", fit.rms_mm());
        // Local z is the generating z (up to the offset a0 - mean height).
        let local_z = fit.base_from_local().rotation * Vector3::z();
        assert!((local_z - frame.rotation * Vector3::z()).norm() < 1e-10);
        // The in-plane axes may be rotated: compare the Hessian's invariants, not a3..a5.
        assert!((c[3] + c[5] - (a[3] + a[5])).abs() < 1e-12, "trace");
        assert!(
            ((4.0 * c[3] * c[5] - c[4] * c[4]) - (4.0 * a[3] * a[5] - a[4] * a[4])).abs() < 1e-12,
            "determinant"
        );
        assert!(c[1].abs() < 1e-12 && c[2].abs() < 1e-12);
        // And every model point lies on the generating surface.
        for (x, y) in [(0.0, 0.0), (12.5, -7.0), (-25.0, 20.0)] {
            let in_generating = frame.inverse_transform_point(&fit.point_in_base(x, y).unwrap());
            let (gx, gy) = (in_generating.x, in_generating.y);
            let expected = a[0] + a[3] * gx * gx + a[4] * gx * gy + a[5] * gy * gy;
            assert!((in_generating.z - expected).abs() < 1e-9);
        }
        // In the generating frame itself the coefficients are a exactly.
        let generating = QuadraticFit::in_frame(&points, frame, &Default::default()).unwrap();
        for (k, (got, want)) in generating.coefficients().iter().zip(&a).enumerate() {
            assert!((got - want).abs() < 1e-12, "a{k}");
        }
    }

    #[test]
    fn queries_outside_the_footprint_are_refused() {
        let frame = Isometry3::identity();
        let points = quadratic_points(&[0.0, 0.0, 0.0, 0.01, 0.0, 0.01], &frame);
        let fit = QuadraticFit::in_frame(&points, frame, &Default::default()).unwrap();
        // Grid spans +-27 mm; margin 5 mm.
        assert!(fit.jet(31.9, 0.0).is_ok());
        assert!(fit.jet(31.0, 31.0).is_err());
        assert_eq!(
            fit.jet(32.5, 0.0).unwrap_err().to_string(),
            "point (32.500, 0.000) mm of the local frame lies outside the surface model's support (convex hull of the 49 fitted points plus a 5.0 mm margin)"
        );
    }

    #[test]
    fn errors_too_few_points_and_ill_conditioned() {
        let frame = Isometry3::identity();
        let points = quadratic_points(&[0.0, 0.0, 0.0, 0.01, 0.0, 0.01], &frame);
        assert_eq!(
            fit_quadratic(&points[..5], &Default::default())
                .unwrap_err()
                .to_string(),
            "quadratic fit (eq 6): 5 points given, at least 6 are needed"
        );
        let line: Vec<Point3<f64>> = (0..10)
            .map(|k| Point3::new(k as f64, 2.0 * k as f64, 0.0))
            .collect();
        let message = fit_quadratic(&line, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with("quadratic fit (eq 6): the point layout is ill-conditioned (the points are collinear"),
            "{message}"
        );
        let options = QuadraticFitOptions {
            support_margin_mm: -1.0,
            ..Default::default()
        };
        assert_eq!(
            fit_quadratic(&points, &options).unwrap_err().to_string(),
            "invalid surface parameter support_margin_mm = -1: finite and >= 0"
        );
        // Points on a circle: 1, x² and y² are dependent.
        let circle: Vec<Point3<f64>> = (0..12)
            .map(|k| {
                let angle = k as f64 * std::f64::consts::FRAC_PI_6;
                Point3::new(
                    20.0 * angle.cos(),
                    20.0 * angle.sin(),
                    1.0 + 0.01 * angle.cos(),
                )
            })
            .collect();
        let message = fit_quadratic(&circle, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with(
                "quadratic fit (eq 6): the point layout is ill-conditioned (condition number "
            ),
            "{message}"
        );
    }

    #[test]
    fn sphere_fit_rms_is_small_and_reported() {
        let centre = Point3::new(900.0, 0.0, -70.0);
        let points = test_points::sphere_grid(&centre, 120.0, 10.0);
        let fit = fit_quadratic(&points, &Default::default()).unwrap();
        // A sphere's quartic term over +-30 mm: x^4 / (8 R^3) = 0.059 mm at the corner.
        assert!(
            fit.rms_mm() > 1e-4 && fit.rms_mm() < 0.059,
            "{}",
            fit.rms_mm()
        );
    }
}
