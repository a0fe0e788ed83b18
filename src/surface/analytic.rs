//! Analytic surface models for tests and what-if planning: the quadratic of eq 6 with given
//! coefficients, a sphere cap and a cylinder. Each has its local frame at the origin of
//! `base_from_local` (identity unless placed) and a stated support region; queries outside it
//! return [`SurfaceError::OutsideSupport`].

use nalgebra::Isometry3;

use super::{SurfaceError, SurfaceJet, SurfaceModel};

/// The largest polar angle (from the apex, degrees) the sphere cap and the cylinder accept:
/// beyond it the graph z = f(x, y) becomes too steep for the local frame.
pub const MAX_POLAR_ANGLE_DEG: f64 = 75.0;

fn check_radius(name: &str, radius_mm: f64) -> Result<(), SurfaceError> {
    if radius_mm.is_finite() && radius_mm > 0.0 {
        Ok(())
    } else {
        Err(SurfaceError::InvalidParameter {
            name: name.into(),
            value: radius_mm,
            accepted: "a finite radius > 0 mm".into(),
        })
    }
}

/// The quadratic of eq 6 with given coefficients:
/// z = a0 + a1 x + a2 y + a3 x^2 + a4 x y + a5 y^2 (local frame, mm), supported on the disc of
/// `support_radius_mm` about the local origin.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticQuadratic {
    coefficients: [f64; 6],
    support_radius_mm: f64,
    base_from_local: Isometry3<f64>,
}

impl AnalyticQuadratic {
    /// The default support radius, mm.
    pub const DEFAULT_SUPPORT_RADIUS_MM: f64 = 1000.0;

    /// A quadratic with coefficients a0 .. a5 of eq 6, supported on a disc of
    /// [`Self::DEFAULT_SUPPORT_RADIUS_MM`].
    pub fn new(coefficients: [f64; 6]) -> Result<AnalyticQuadratic, SurfaceError> {
        for (index, value) in coefficients.iter().enumerate() {
            if !value.is_finite() {
                return Err(SurfaceError::InvalidParameter {
                    name: format!("a{index}"),
                    value: *value,
                    accepted: "a finite coefficient".into(),
                });
            }
        }
        Ok(AnalyticQuadratic {
            coefficients,
            support_radius_mm: Self::DEFAULT_SUPPORT_RADIUS_MM,
            base_from_local: Isometry3::identity(),
        })
    }

    /// The same quadratic supported on a disc of `support_radius_mm` about the local origin.
    pub fn with_support_radius(mut self, support_radius_mm: f64) -> Result<Self, SurfaceError> {
        check_radius("support_radius_mm", support_radius_mm)?;
        self.support_radius_mm = support_radius_mm;
        Ok(self)
    }

    /// The same quadratic placed in the base frame.
    pub fn placed(mut self, base_from_local: Isometry3<f64>) -> Self {
        self.base_from_local = base_from_local;
        self
    }

    /// The coefficients a0 .. a5.
    pub fn coefficients(&self) -> [f64; 6] {
        self.coefficients
    }
}

impl SurfaceModel for AnalyticQuadratic {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let distance_mm = x_mm.hypot(y_mm);
        if distance_mm.is_nan() || distance_mm > self.support_radius_mm {
            return Err(SurfaceError::OutsideSupport {
                x_mm,
                y_mm,
                support: format!(
                    "disc of radius {:.1} mm about the local origin",
                    self.support_radius_mm
                ),
            });
        }
        let [a0, a1, a2, a3, a4, a5] = self.coefficients;
        Ok(SurfaceJet {
            z_mm: a0
                + a1 * x_mm
                + a2 * y_mm
                + a3 * x_mm * x_mm
                + a4 * x_mm * y_mm
                + a5 * y_mm * y_mm,
            p: a1 + 2.0 * a3 * x_mm + a4 * y_mm,
            q: a2 + a4 * x_mm + 2.0 * a5 * y_mm,
            r: 2.0 * a3,
            s: a4,
            t: 2.0 * a5,
        })
    }
}

/// A sphere cap of radius R: z = sqrt(R^2 - x^2 - y^2) - R, apex at the local origin, outward
/// normal +z there. Supported where the polar angle from the apex is at most
/// [`MAX_POLAR_ANGLE_DEG`] (x^2 + y^2 <= (R sin 75 deg)^2).
#[derive(Debug, Clone, PartialEq)]
pub struct SphereCap {
    radius_mm: f64,
    support_radius_mm: f64,
    base_from_local: Isometry3<f64>,
}

impl SphereCap {
    /// A cap of `radius_mm` (> 0).
    pub fn new(radius_mm: f64) -> Result<SphereCap, SurfaceError> {
        check_radius("sphere_radius_mm", radius_mm)?;
        Ok(SphereCap {
            radius_mm,
            support_radius_mm: radius_mm * MAX_POLAR_ANGLE_DEG.to_radians().sin(),
            base_from_local: Isometry3::identity(),
        })
    }

    /// The same cap placed in the base frame.
    pub fn placed(mut self, base_from_local: Isometry3<f64>) -> Self {
        self.base_from_local = base_from_local;
        self
    }

    /// The sphere radius, mm.
    pub fn radius_mm(&self) -> f64 {
        self.radius_mm
    }
}

impl SurfaceModel for SphereCap {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let rho_squared = x_mm * x_mm + y_mm * y_mm;
        if rho_squared.is_nan() || rho_squared.sqrt() > self.support_radius_mm {
            return Err(SurfaceError::OutsideSupport {
                x_mm,
                y_mm,
                support: format!(
                    "sphere cap of radius {:.1} mm: x^2 + y^2 <= ({:.1} mm)^2, polar angle <= {MAX_POLAR_ANGLE_DEG} deg",
                    self.radius_mm, self.support_radius_mm
                ),
            });
        }
        let radius_squared = self.radius_mm * self.radius_mm;
        let w = (radius_squared - rho_squared).sqrt();
        let w3 = w * w * w;
        Ok(SurfaceJet {
            z_mm: w - self.radius_mm,
            p: -x_mm / w,
            q: -y_mm / w,
            r: -(radius_squared - y_mm * y_mm) / w3,
            s: -x_mm * y_mm / w3,
            t: -(radius_squared - x_mm * x_mm) / w3,
        })
    }
}

/// A cylinder of radius R with its axis along the local y axis and its top line through the
/// local origin: z = sqrt(R^2 - x^2) - R. Supported where the polar angle about the axis is at
/// most [`MAX_POLAR_ANGLE_DEG`] (|x| <= R sin 75 deg), |y| <= `half_length_mm`.
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    radius_mm: f64,
    support_half_width_mm: f64,
    half_length_mm: f64,
    base_from_local: Isometry3<f64>,
}

impl Cylinder {
    /// The default half length along the axis, mm.
    pub const DEFAULT_HALF_LENGTH_MM: f64 = 1000.0;

    /// A cylinder of `radius_mm` (> 0).
    pub fn new(radius_mm: f64) -> Result<Cylinder, SurfaceError> {
        check_radius("cylinder_radius_mm", radius_mm)?;
        Ok(Cylinder {
            radius_mm,
            support_half_width_mm: radius_mm * MAX_POLAR_ANGLE_DEG.to_radians().sin(),
            half_length_mm: Self::DEFAULT_HALF_LENGTH_MM,
            base_from_local: Isometry3::identity(),
        })
    }

    /// The same cylinder placed in the base frame.
    pub fn placed(mut self, base_from_local: Isometry3<f64>) -> Self {
        self.base_from_local = base_from_local;
        self
    }

    /// The cylinder radius, mm.
    pub fn radius_mm(&self) -> f64 {
        self.radius_mm
    }
}

impl SurfaceModel for Cylinder {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        if !(x_mm.abs() <= self.support_half_width_mm && y_mm.abs() <= self.half_length_mm) {
            return Err(SurfaceError::OutsideSupport {
                x_mm,
                y_mm,
                support: format!(
                    "cylinder of radius {:.1} mm about the y axis: |x| <= {:.1} mm (polar angle <= {MAX_POLAR_ANGLE_DEG} deg), |y| <= {:.1} mm",
                    self.radius_mm, self.support_half_width_mm, self.half_length_mm
                ),
            });
        }
        let radius_squared = self.radius_mm * self.radius_mm;
        let w = (radius_squared - x_mm * x_mm).sqrt();
        Ok(SurfaceJet {
            z_mm: w - self.radius_mm,
            p: -x_mm / w,
            q: 0.0,
            r: -radius_squared / (w * w * w),
            s: 0.0,
            t: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the height against the analytic p, q and of p, q against r, s, t.
    fn check_jet(surface: &dyn SurfaceModel, x: f64, y: f64) {
        let h = 1e-4;
        let jet = surface.jet(x, y).unwrap();
        let at = |dx: f64, dy: f64| surface.jet(x + dx, y + dy).unwrap();
        let p = (at(h, 0.0).z_mm - at(-h, 0.0).z_mm) / (2.0 * h);
        let q = (at(0.0, h).z_mm - at(0.0, -h).z_mm) / (2.0 * h);
        let r = (at(h, 0.0).p - at(-h, 0.0).p) / (2.0 * h);
        let s = (at(0.0, h).p - at(0.0, -h).p) / (2.0 * h);
        let t = (at(0.0, h).q - at(0.0, -h).q) / (2.0 * h);
        for (analytic, numeric) in [(jet.p, p), (jet.q, q), (jet.r, r), (jet.s, s), (jet.t, t)] {
            assert!((analytic - numeric).abs() < 1e-7, "{analytic} vs {numeric}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let quadratic = AnalyticQuadratic::new([1.0, 0.1, -0.2, 0.003, -0.002, 0.004]).unwrap();
        let sphere = SphereCap::new(120.0).unwrap();
        let cylinder = Cylinder::new(120.0).unwrap();
        for (x, y) in [(0.0, 0.0), (17.0, -23.0), (-40.0, 31.0)] {
            check_jet(&quadratic, x, y);
            check_jet(&sphere, x, y);
            check_jet(&cylinder, x, y);
        }
    }

    #[test]
    fn sphere_points_lie_on_the_sphere() {
        let sphere = SphereCap::new(120.0).unwrap();
        let centre = nalgebra::Point3::new(0.0, 0.0, -120.0);
        for (x, y) in [(0.0, 0.0), (50.0, -60.0), (-90.0, 10.0)] {
            let point = sphere.point_in_local(x, y).unwrap();
            assert!(((point - centre).norm() - 120.0).abs() < 1e-9);
            let normal = sphere.normal_in_local(x, y).unwrap();
            assert!((normal.into_inner() - (point - centre) / 120.0).norm() < 1e-12);
        }
    }

    #[test]
    fn outside_support_is_an_error_with_the_region() {
        let sphere = SphereCap::new(120.0).unwrap();
        let message = sphere.jet(120.0, 0.0).unwrap_err().to_string();
        assert_eq!(
            message,
            "point (120.000, 0.000) mm of the local frame lies outside the surface model's support (sphere cap of radius 120.0 mm: x^2 + y^2 <= (115.9 mm)^2, polar angle <= 75 deg)"
        );
        let cylinder = Cylinder::new(120.0).unwrap();
        assert!(matches!(
            cylinder.jet(-117.0, 0.0),
            Err(SurfaceError::OutsideSupport { .. })
        ));
        let quadratic = AnalyticQuadratic::new([0.0; 6])
            .unwrap()
            .with_support_radius(10.0)
            .unwrap();
        assert!(
            quadratic
                .jet(8.0, 8.0)
                .unwrap_err()
                .to_string()
                .contains("disc of radius 10.0 mm about the local origin")
        );
        assert!(sphere.jet(f64::NAN, 0.0).is_err());
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert_eq!(
            SphereCap::new(-5.0).unwrap_err().to_string(),
            "invalid surface parameter sphere_radius_mm = -5: a finite radius > 0 mm"
        );
        assert_eq!(
            Cylinder::new(f64::INFINITY).unwrap_err().to_string(),
            "invalid surface parameter cylinder_radius_mm = inf: a finite radius > 0 mm"
        );
        assert_eq!(
            AnalyticQuadratic::new([0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
                .unwrap_err()
                .to_string(),
            "invalid surface parameter a2 = NaN: a finite coefficient"
        );
    }
}
