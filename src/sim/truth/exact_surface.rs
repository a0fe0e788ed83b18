//! The twin's analytic workpieces as exact surface models z = f(x, y) (eq 5's jets, no fit),
//! placed in the robot base frame from the *true* workpiece pose: the ideal path of the trace
//! error is mapped on them.
//!
//! - sphere: [`SphereCap`] with its apex at the top of the sphere (workpiece +z);
//! - plates ([`BentPlate`]): in the workpiece frame of [`crate::sim::world::shape`], the top
//!   surface of a plate bent with radius Rx along x (axis parallel to y through (0, 0, -Rx))
//!   and, for dome and saddle plates, Ry along y (a torus patch; spine radius A = Rx - Ry).
//!   With g(y) = A + sgn(Ry) sqrt(Ry^2 - y^2) (g = Rx for the cylinder) and
//!   W = sqrt(g^2 - x^2): z = -Rx + sgn(Rx) W, so
//!   p = -sgn(Rx) x / W, q = sgn(Rx) g g' / W, r = -sgn(Rx) g^2 / W^3,
//!   s = sgn(Rx) x g g' / W^3, t = sgn(Rx) ((g'^2 + g g'') / W - (g g')^2 / W^3),
//!   with g' = -sgn(Ry) y / V, g'' = -sgn(Ry) Ry^2 / V^3, V = sqrt(Ry^2 - y^2).

use nalgebra::{Isometry3, Translation3};

use crate::scene::{Scene, WorkpieceShape};
use crate::surface::{SphereCap, SurfaceError, SurfaceJet, SurfaceModel};

/// Fraction of a radius the plate model accepts as |x| or |y| (the graph steepens beyond).
const MAX_RADIUS_FRACTION: f64 = 0.9;

/// The top surface of a bent plate: cylinder (one radius) or torus patch (two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BentPlate {
    radius_x_mm: f64,
    radius_y_mm: Option<f64>,
    base_from_local: Isometry3<f64>,
}

impl BentPlate {
    /// A plate bent with `radius_x_mm` along x and, when given, `radius_y_mm` along y (signed:
    /// positive bulges up). Radii must be finite and non-zero.
    pub fn new(radius_x_mm: f64, radius_y_mm: Option<f64>) -> Result<BentPlate, SurfaceError> {
        for (name, value) in [
            ("radius_x_mm", Some(radius_x_mm)),
            ("radius_y_mm", radius_y_mm),
        ] {
            if let Some(value) = value
                && !(value.is_finite() && value != 0.0)
            {
                return Err(SurfaceError::InvalidParameter {
                    name: name.into(),
                    value,
                    accepted: "a finite, non-zero radius (mm, signed)".into(),
                });
            }
        }
        Ok(BentPlate {
            radius_x_mm,
            radius_y_mm,
            base_from_local: Isometry3::identity(),
        })
    }

    /// The same plate placed in the base frame.
    pub fn placed(mut self, base_from_local: Isometry3<f64>) -> Self {
        self.base_from_local = base_from_local;
        self
    }

    fn outside(&self, x_mm: f64, y_mm: f64) -> SurfaceError {
        SurfaceError::OutsideSupport {
            x_mm,
            y_mm,
            support: format!(
                "bent plate (Rx {} mm, Ry {:?} mm): |x|, |y| below {MAX_RADIUS_FRACTION} of the radii",
                self.radius_x_mm, self.radius_y_mm
            ),
        }
    }
}

impl SurfaceModel for BentPlate {
    fn base_from_local(&self) -> Isometry3<f64> {
        self.base_from_local
    }

    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        let rx = self.radius_x_mm;
        let sx = rx.signum();
        let (g, g1, g2) = match self.radius_y_mm {
            None => (rx, 0.0, 0.0),
            Some(ry) => {
                if y_mm.is_nan() || y_mm.abs() > MAX_RADIUS_FRACTION * ry.abs() {
                    return Err(self.outside(x_mm, y_mm));
                }
                let sy = ry.signum();
                let v = (ry * ry - y_mm * y_mm).sqrt();
                (
                    rx - ry + sy * v,
                    -sy * y_mm / v,
                    -sy * ry * ry / (v * v * v),
                )
            }
        };
        if x_mm.is_nan() || g.is_nan() || x_mm.abs() > MAX_RADIUS_FRACTION * g.abs() {
            return Err(self.outside(x_mm, y_mm));
        }
        let w = (g * g - x_mm * x_mm).sqrt();
        let w3 = w * w * w;
        Ok(SurfaceJet {
            z_mm: -rx + sx * w,
            p: -sx * x_mm / w,
            q: sx * g * g1 / w,
            r: -sx * g * g / w3,
            s: sx * x_mm * g * g1 / w3,
            t: sx * ((g1 * g1 + g * g2) / w - (g * g1) * (g * g1) / w3),
        })
    }
}

/// The exact surface of the scene's workpiece in the robot base frame; `None` for a mesh file
/// (no analytic truth).
pub fn exact_surface_in_base(scene: &Scene) -> Result<Option<Box<dyn SurfaceModel>>, SurfaceError> {
    let base_from_workpiece =
        scene.robot.world_from_base.inverse() * scene.workpiece.world_from_workpiece;
    Ok(match scene.workpiece.shape {
        WorkpieceShape::Sphere { radius_mm } => Some(Box::new(
            SphereCap::new(radius_mm)?
                .placed(base_from_workpiece * Translation3::new(0.0, 0.0, radius_mm)),
        )),
        WorkpieceShape::CylinderPlate { bend_radius_mm, .. } => Some(Box::new(
            BentPlate::new(bend_radius_mm, None)?.placed(base_from_workpiece),
        )),
        WorkpieceShape::DoublePlate {
            radius_x_mm,
            radius_y_mm,
            ..
        } => Some(Box::new(
            BentPlate::new(radius_x_mm, Some(radius_y_mm))?.placed(base_from_workpiece),
        )),
        WorkpieceShape::Mesh { .. } => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::AnalyticSurface;

    /// Heights and normals against the twin's own parametrisation, and second derivatives
    /// against central differences of the first.
    fn check(plate: &BentPlate, truth: &AnalyticSurface) {
        for (s, t) in [(0.0, 0.0), (20.0, -15.0), (-45.0, 30.0), (60.0, 50.0)] {
            let (point, normal) = truth.point_at(s, t);
            let jet = plate.jet(point.x, point.y).unwrap();
            assert!(
                (jet.z_mm - point.z).abs() < 1e-9,
                "{s} {t}: {} vs {}",
                jet.z_mm,
                point.z
            );
            let n = jet.normal_in_local();
            assert!(
                (n.into_inner() - normal).norm() < 1e-9,
                "{s} {t}: {n:?} {normal:?}"
            );
            let h = 1e-4;
            let jx = |dx: f64, dy: f64| plate.jet(point.x + dx, point.y + dy).unwrap();
            let r = (jx(h, 0.0).p - jx(-h, 0.0).p) / (2.0 * h);
            let sxy = (jx(0.0, h).p - jx(0.0, -h).p) / (2.0 * h);
            let tt = (jx(0.0, h).q - jx(0.0, -h).q) / (2.0 * h);
            assert!((r - jet.r).abs() < 1e-7, "r {r} {}", jet.r);
            assert!((sxy - jet.s).abs() < 1e-7, "s {sxy} {}", jet.s);
            assert!((tt - jet.t).abs() < 1e-7, "t {tt} {}", jet.t);
        }
    }

    #[test]
    fn plates_match_the_twins_parametrisation() {
        check(
            &BentPlate::new(400.0, Some(300.0)).unwrap(),
            &AnalyticSurface::Torus {
                radius_x_mm: 400.0,
                radius_y_mm: 300.0,
            },
        );
        check(
            &BentPlate::new(400.0, Some(-300.0)).unwrap(),
            &AnalyticSurface::Torus {
                radius_x_mm: 400.0,
                radius_y_mm: -300.0,
            },
        );
        check(
            &BentPlate::new(300.0, None).unwrap(),
            &AnalyticSurface::Cylinder {
                bend_radius_mm: 300.0,
            },
        );
        check(
            &BentPlate::new(-250.0, None).unwrap(),
            &AnalyticSurface::Cylinder {
                bend_radius_mm: -250.0,
            },
        );
    }

    #[test]
    fn curvatures_at_the_centre_are_the_inverse_radii() {
        let jet = BentPlate::new(400.0, Some(-300.0))
            .unwrap()
            .jet(0.0, 0.0)
            .unwrap();
        assert!((jet.r + 1.0 / 400.0).abs() < 1e-15);
        assert!((jet.t - 1.0 / 300.0).abs() < 1e-15);
    }

    #[test]
    fn a_zero_radius_is_refused_by_name() {
        let error = BentPlate::new(0.0, None).unwrap_err();
        assert_eq!(
            error.to_string(),
            "invalid surface parameter radius_x_mm = 0: a finite, non-zero radius (mm, signed)"
        );
    }
}
