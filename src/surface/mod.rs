//! Surface models z = f(x, y) in a local frame (eq 5, 6).
//!
//! Every model gives, at a point (x, y) of its local frame, the height and the derivatives
//! p, q, r, s, t of eq 5 (a [`SurfaceJet`]), and maps local points and normals to the robot
//! base frame. Implementations: the quadratic of eq 6 fitted to located spots, a moving fit,
//! and analytic models (given quadratic, sphere cap, cylinder) for tests and what-if planning.
//!
//! Queries outside the region a model supports return [`SurfaceError::OutsideSupport`]: never
//! silent extrapolation.

pub mod analytic;
pub mod blend;
pub mod moving_fit;
pub mod quadratic_fit;
pub mod spline_fit;

pub use analytic::{AnalyticQuadratic, Cylinder, SphereCap};

use nalgebra::{Isometry3, Point3, Unit, Vector3};

/// Height and the derivatives of eq 5 at one point of the local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceJet {
    /// z = f(x, y), mm.
    pub z_mm: f64,
    /// dz/dx.
    pub p: f64,
    /// dz/dy.
    pub q: f64,
    /// d2z/dx2, 1/mm.
    pub r: f64,
    /// d2z/dxdy, 1/mm (the paper's s; `s_` in DESIGN section 5).
    pub s: f64,
    /// d2z/dy2, 1/mm.
    pub t: f64,
}

impl SurfaceJet {
    /// Unit normal in the local frame, on the +z side: (-p, -q, 1) / sqrt(1 + p^2 + q^2).
    pub fn normal_in_local(&self) -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::new(-self.p, -self.q, 1.0))
    }
}

/// What can go wrong when a surface model is built or queried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    /// The query lies beyond the region the model supports. Keep the path inside the region
    /// covered by the laser spots (or enlarge the camera-space region).
    #[error(
        "point ({x_mm:.3}, {y_mm:.3}) mm of the local frame lies outside the surface model's support ({support})"
    )]
    OutsideSupport {
        x_mm: f64,
        y_mm: f64,
        /// A description of the accepted region, e.g. "radius 45.0 mm about the fit centre".
        support: String,
    },
    /// Too few points for a fit. A quadratic (eq 6) needs at least 6.
    #[error("{what}: {got} points given, at least {needed} are needed")]
    TooFewPoints {
        what: String,
        got: usize,
        needed: usize,
    },
    /// The points do not determine the model (collinear, clustered, ...).
    #[error("{what}: the point layout is ill-conditioned ({detail})")]
    IllConditioned { what: String, detail: String },
    /// A parameter of an analytic model is out of range.
    #[error("invalid surface parameter {name} = {value}: {accepted}")]
    InvalidParameter {
        name: String,
        value: f64,
        accepted: String,
    },
}

/// A surface z = f(x, y) in its local frame, placed in the robot base frame.
///
/// Implementors provide [`SurfaceModel::base_from_local`] and [`SurfaceModel::jet`]; every
/// other method is derived from those two.
pub trait SurfaceModel {
    /// The local frame of the model: `point_in_base = base_from_local * point_in_local`.
    fn base_from_local(&self) -> Isometry3<f64>;

    /// Height and eq 5 derivatives at (x, y) of the local frame.
    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError>;

    /// The surface point above (x, y), in the local frame.
    fn point_in_local(&self, x_mm: f64, y_mm: f64) -> Result<Point3<f64>, SurfaceError> {
        let jet = self.jet(x_mm, y_mm)?;
        Ok(Point3::new(x_mm, y_mm, jet.z_mm))
    }

    /// The unit normal at (x, y), in the local frame (+z side).
    fn normal_in_local(&self, x_mm: f64, y_mm: f64) -> Result<Unit<Vector3<f64>>, SurfaceError> {
        Ok(self.jet(x_mm, y_mm)?.normal_in_local())
    }

    /// The surface point above (x, y), in the base frame.
    fn point_in_base(&self, x_mm: f64, y_mm: f64) -> Result<Point3<f64>, SurfaceError> {
        Ok(self.base_from_local() * self.point_in_local(x_mm, y_mm)?)
    }

    /// The unit normal at (x, y), in the base frame.
    fn normal_in_base(&self, x_mm: f64, y_mm: f64) -> Result<Unit<Vector3<f64>>, SurfaceError> {
        let normal_in_local = self.normal_in_local(x_mm, y_mm)?;
        Ok(self.base_from_local().rotation * normal_in_local)
    }

    /// A base-frame point expressed in the local frame (no projection onto the surface).
    fn local_from_base_point(&self, point_in_base: &Point3<f64>) -> Point3<f64> {
        self.base_from_local()
            .inverse_transform_point(point_in_base)
    }
}

impl<S: SurfaceModel + ?Sized> SurfaceModel for &S {
    fn base_from_local(&self) -> Isometry3<f64> {
        (**self).base_from_local()
    }
    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        (**self).jet(x_mm, y_mm)
    }
}

impl<S: SurfaceModel + ?Sized> SurfaceModel for Box<S> {
    fn base_from_local(&self) -> Isometry3<f64> {
        (**self).base_from_local()
    }
    fn jet(&self, x_mm: f64, y_mm: f64) -> Result<SurfaceJet, SurfaceError> {
        (**self).jet(x_mm, y_mm)
    }
}
