//! The geodesic equations by arc length (DESIGN section 5, eq 4 rewritten by arc length) in a
//! surface model's local frame, and the unit 3D tangent that goes with a state.
//!
//! State (x, y, x', y'), primes d/ds: x'' = -p Q / W2, y'' = -q Q / W2 with
//! Q = r x'^2 + 2 s x' y' + t y'^2 and W2 = 1 + p^2 + q^2 (p, q, r, s, t of eq 5). The unit 3D
//! tangent is (x', y', p x' + q y'); its length stays 1 along an exact solution.
//!
//! A curve of constant geodesic curvature k (a CAD arc on the surface) has X'' = k_n N +
//! k (N x T) instead of X'' = k_n N: the tangent also turns by k ds about the unit normal N.
//! With (a, b, c) = k (N x T), a tangent vector (so c = p a + q b), the same elimination gives
//! x'' = -p Q / W2 + a, y'' = -q Q / W2 + b ([`curve_rhs`]); k = 0 is the geodesic.

use nalgebra::{Vector3, Vector4};

use super::GeodesicError;
use crate::surface::{SurfaceJet, SurfaceModel};

/// A point of a geodesic and its direction, in the surface model's local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeodesicState {
    pub x_mm: f64,
    pub y_mm: f64,
    /// dx/ds.
    pub dx_ds: f64,
    /// dy/ds.
    pub dy_ds: f64,
}

impl GeodesicState {
    pub(crate) fn to_vector(self) -> Vector4<f64> {
        Vector4::new(self.x_mm, self.y_mm, self.dx_ds, self.dy_ds)
    }

    pub(crate) fn from_vector(vector: &Vector4<f64>) -> GeodesicState {
        GeodesicState {
            x_mm: vector[0],
            y_mm: vector[1],
            dx_ds: vector[2],
            dy_ds: vector[3],
        }
    }
}

/// d/ds of (x, y, x', y'): DESIGN section 5.
pub fn arc_length_rhs(jet: &SurfaceJet, dx_ds: f64, dy_ds: f64) -> Vector4<f64> {
    let quadratic = jet.r * dx_ds * dx_ds + 2.0 * jet.s * dx_ds * dy_ds + jet.t * dy_ds * dy_ds;
    let w2 = 1.0 + jet.p * jet.p + jet.q * jet.q;
    let scale = quadratic / w2;
    Vector4::new(dx_ds, dy_ds, -jet.p * scale, -jet.q * scale)
}

/// d/ds of (x, y, x', y') along the curve of constant geodesic curvature `curvature_per_mm`
/// (positive: the tangent turns counter-clockwise seen from outside), module doc.
pub fn curve_rhs(jet: &SurfaceJet, dx_ds: f64, dy_ds: f64, curvature_per_mm: f64) -> Vector4<f64> {
    let geodesic = arc_length_rhs(jet, dx_ds, dy_ds);
    if curvature_per_mm == 0.0 {
        return geodesic;
    }
    let normal = jet.normal_in_local().into_inner();
    let bend = normal.cross(&tangent_from_jet(jet, dx_ds, dy_ds)) * curvature_per_mm;
    geodesic + Vector4::new(0.0, 0.0, bend.x, bend.y)
}

/// The 3D tangent (x', y', p x' + q y') of a state, local frame (unit along a geodesic).
pub fn tangent_in_local(
    surface: &(impl SurfaceModel + ?Sized),
    state: &GeodesicState,
) -> Result<Vector3<f64>, GeodesicError> {
    let jet = surface.jet(state.x_mm, state.y_mm)?;
    Ok(tangent_from_jet(&jet, state.dx_ds, state.dy_ds))
}

pub(crate) fn tangent_from_jet(jet: &SurfaceJet, dx_ds: f64, dy_ds: f64) -> Vector3<f64> {
    Vector3::new(dx_ds, dy_ds, jet.p * dx_ds + jet.q * dy_ds)
}

/// The state at (x, y) heading along `direction_in_local` projected onto the tangent plane and
/// made unit.
pub fn state_from_direction(
    surface: &(impl SurfaceModel + ?Sized),
    x_mm: f64,
    y_mm: f64,
    direction_in_local: &Vector3<f64>,
) -> Result<GeodesicState, GeodesicError> {
    let normal = surface.jet(x_mm, y_mm)?.normal_in_local().into_inner();
    let in_plane = direction_in_local - normal * normal.dot(direction_in_local);
    let norm = in_plane.norm();
    if !(norm.is_finite() && norm > 1e-9 * direction_in_local.norm()) {
        return Err(GeodesicError::DirectionAlongNormal {
            x_mm,
            y_mm,
            x: direction_in_local.x,
            y: direction_in_local.y,
            z: direction_in_local.z,
        });
    }
    let tangent = in_plane / norm;
    Ok(GeodesicState {
        x_mm,
        y_mm,
        dx_ds: tangent.x,
        dy_ds: tangent.y,
    })
}

/// The state turned by `angle_rad` about the unit normal: counter-clockwise seen from the +normal
/// side (outside). The 3D tangent rotates as t' = cos a t + sin a (n x t); it stays unit and
/// tangent, so its x and y components are the new (x', y').
pub fn rotate_about_normal(
    surface: &(impl SurfaceModel + ?Sized),
    state: &GeodesicState,
    angle_rad: f64,
) -> Result<GeodesicState, GeodesicError> {
    let jet = surface.jet(state.x_mm, state.y_mm)?;
    let normal = jet.normal_in_local().into_inner();
    let tangent = tangent_from_jet(&jet, state.dx_ds, state.dy_ds);
    let rotated = tangent * angle_rad.cos() + normal.cross(&tangent) * angle_rad.sin();
    Ok(GeodesicState {
        dx_ds: rotated.x,
        dy_ds: rotated.y,
        ..*state
    })
}

/// The signed angle from tangent `from` to tangent `to` about `normal`, in (-pi, pi]:
/// positive counter-clockwise seen from the +normal side. Both are first projected onto the
/// plane normal to `normal`.
pub fn signed_turn_rad(from: &Vector3<f64>, to: &Vector3<f64>, normal: &Vector3<f64>) -> f64 {
    let n = normal.normalize();
    let a = from - n * n.dot(from);
    let b = to - n * n.dot(to);
    n.dot(&a.cross(&b)).atan2(a.dot(&b))
}
