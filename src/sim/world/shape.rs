//! Analytic workpiece surfaces in the workpiece frame (mm): the ground truth the twin's
//! evaluator measures against, and the parametrisations the tessellator samples exactly.
//!
//! - Sphere of radius R centred on the origin: height = |p| - R, normal = p / |p|.
//! - Cylinder plate, bend radius R (signed, + bulges up): the top surface passes through the
//!   origin with normal +z; its axis is parallel to y through (0, 0, -R). A point at arc length
//!   s along x and t along y: (R sin(s/R), t, R cos(s/R) - R).
//! - Torus plate (dome: radii of equal sign, saddle: opposite), radii Rx along x and Ry along y:
//!   spine circle of radius A = Rx - Ry about the y-parallel axis through c = (0, 0, -Rx), tube
//!   radius Ry: P(a, b) = c + (A + Ry cos b) e_r(a) + Ry sin b y_hat with
//!   e_r(a) = (sin a, 0, cos a), a = s/Rx, b = t/Ry; normal n = cos b e_r(a) + sin b y_hat.
//!   Its normal curvatures at the origin are 1/Rx along x and 1/Ry along y.
//!
//! Heights are signed along the outward (top) normal: positive above the surface.

use nalgebra::{Point3, Unit, Vector3};

/// The closest point of a surface to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// The foot of the perpendicular on the surface.
    pub foot: Point3<f64>,
    /// Unit outward (top) normal at the foot.
    pub normal: Unit<Vector3<f64>>,
    /// Signed distance of the query point along the normal (+ above / outside).
    pub height_mm: f64,
}

/// An analytic surface in its workpiece frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnalyticSurface {
    Sphere { radius_mm: f64 },
    Cylinder { bend_radius_mm: f64 },
    Torus { radius_x_mm: f64, radius_y_mm: f64 },
}

fn e_r(a: f64) -> Vector3<f64> {
    Vector3::new(a.sin(), 0.0, a.cos())
}

impl AnalyticSurface {
    /// The top-surface point and unit normal at arc-length coordinates (s along x, t along y)
    /// for the plates; for the sphere, (s, t) are arc lengths of latitude and longitude from
    /// the +z pole (s towards +x, t towards +y).
    pub fn point_at(&self, s_mm: f64, t_mm: f64) -> (Point3<f64>, Vector3<f64>) {
        match *self {
            AnalyticSurface::Sphere { radius_mm: r } => {
                let (a, b) = (s_mm / r, t_mm / r);
                let n = Vector3::new(a.sin() * b.cos(), b.sin(), a.cos() * b.cos());
                (Point3::from(n * r), n)
            }
            AnalyticSurface::Cylinder { bend_radius_mm: r } => {
                let n = e_r(s_mm / r);
                (Point3::new(0.0, t_mm, -r) + n * r, n)
            }
            AnalyticSurface::Torus {
                radius_x_mm: rx,
                radius_y_mm: ry,
            } => {
                let (a, b) = (s_mm / rx, t_mm / ry);
                let spine = rx - ry;
                let n = e_r(a) * b.cos() + Vector3::y() * b.sin();
                let p = Point3::new(0.0, 0.0, -rx)
                    + e_r(a) * (spine + ry * b.cos())
                    + Vector3::y() * (ry * b.sin());
                (p, n)
            }
        }
    }

    /// Closest point, normal and signed height of `p` (workpiece frame). For the plates this is
    /// the extended surface (beyond the plate's edges too); exact for points nearer to the top
    /// surface than its radii.
    pub fn project(&self, p: &Point3<f64>) -> SurfacePoint {
        match *self {
            AnalyticSurface::Sphere { radius_mm: r } => {
                let n = Unit::try_new(p.coords, 1e-12).unwrap_or(Vector3::z_axis());
                SurfacePoint {
                    foot: Point3::from(n.into_inner() * r),
                    normal: n,
                    height_mm: p.coords.norm() - r,
                }
            }
            AnalyticSurface::Cylinder { bend_radius_mm: r } => {
                let c = Point3::new(0.0, p.y, -r);
                let q = p - c;
                let sg = r.signum();
                let dir = Unit::try_new(sg * Vector3::new(q.x, 0.0, q.z), 1e-12)
                    .unwrap_or(Vector3::z_axis());
                let foot = c + dir.into_inner() * r;
                let height_mm = sg * (Vector3::new(q.x, 0.0, q.z).norm() - r.abs());
                SurfacePoint {
                    foot,
                    normal: dir,
                    height_mm,
                }
            }
            AnalyticSurface::Torus {
                radius_x_mm: rx,
                radius_y_mm: ry,
            } => {
                let c = Point3::new(0.0, 0.0, -rx);
                let q = p - c;
                let sx = rx.signum();
                let a = (sx * q.x).atan2(sx * q.z);
                let rho = sx * (q.x * q.x + q.z * q.z).sqrt();
                let spine = rx - ry;
                // In the half-plane spanned by e_r(a) and y: tube centre (spine, 0), radius |ry|.
                let d = Vector3::new(rho - spine, q.y, 0.0);
                let dn = d.norm();
                let sy = ry.signum();
                let (u, w) = if dn > 1e-12 {
                    (d.x / dn, d.y / dn)
                } else {
                    (sy, 0.0)
                };
                let normal = Unit::new_normalize((e_r(a) * u + Vector3::y() * w) * sy);
                let foot = c + e_r(a) * (spine + ry.abs() * u) + Vector3::y() * (ry.abs() * w);
                SurfacePoint {
                    foot,
                    normal,
                    height_mm: sy * (dn - ry.abs()),
                }
            }
        }
    }
}
