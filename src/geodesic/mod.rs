//! Geodesics on a [`crate::surface::SurfaceModel`]: the arc-length equations of DESIGN
//! section 5, eq 4 in the paper's dy/dx form, integrators, and shooting.
//!
//! Map of the module:
//! - `equations`: the state (x, y, x', y') by arc length in the model's local frame, the
//!   right-hand side x'' = -p Q / W2, y'' = -q Q / W2 with Q = r x'^2 + 2 s x' y' + t y'^2 and
//!   W2 = 1 + p^2 + q^2 (eq 4 by arc length), unit 3D tangents and turns about the normal;
//! - `integrate`: classic RK4 with a fixed step (the paper's integrator) and the embedded
//!   Dormand-Prince 5(4) method with step-size control (the default), tracing a geodesic of a
//!   given length, or a curve of constant geodesic curvature (a CAD arc: the same equations
//!   with the tangent turning by ds / R about the normal);
//! - `eq4`: eq 4 as the paper writes it, y(x) with d2y/dx2, for checks where dy/dx is bounded;
//! - `shooting`: the boundary value problem from a point to a target point, solved for the
//!   initial direction and the length by damped Newton iterations, once for every walker;
//! - `walker`: [`SurfaceWalker`], what the mapping strategies need from a surface (trace, turn,
//!   measure), with [`ChartWalker`] for surface models; the twin's mesh tracer is another.
//!
//! Every query of the surface may fail with [`SurfaceError::OutsideSupport`] (fitted models
//! are only defined near the laser spots); it is returned as [`GeodesicError::Surface`].

mod eq4;
mod equations;
mod integrate;
mod shooting;
mod walker;

pub use eq4::{Eq4End, slope_dy_dx, trace_eq4};
pub use equations::{
    GeodesicState, arc_length_rhs, curve_rhs, rotate_about_normal, signed_turn_rad,
    state_from_direction, tangent_in_local,
};
pub use integrate::{GeodesicSample, Integrator, Trace, trace, trace_curve};
pub use shooting::{
    Freedom, ShootingSettings, Shot, ShotGuess, shoot, shoot_between, shoot_curve_between,
};
pub use walker::{CHORD_STEP_MM, CHORD_STEP_RAD, ChartWalker, StateFrame, SurfaceWalker};

use crate::surface::SurfaceError;

/// What can go wrong when a geodesic is traced or shot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesicError {
    /// The surface model refused a query, usually because the geodesic left its support. Keep
    /// the path inside the region the model supports (shorter path, other start point).
    #[error("surface model: {0}")]
    Surface(#[from] SurfaceError),
    /// A length to trace is negative or not finite. Give a finite length >= 0 mm.
    #[error("invalid geodesic length {length_mm} mm; accepted: a finite length >= 0 mm")]
    InvalidLength { length_mm: f64 },
    /// An integrator setting is out of range. Use the accepted values.
    #[error("invalid integrator setting {name} = {value}; accepted: {accepted}")]
    InvalidSetting {
        name: String,
        value: f64,
        accepted: String,
    },
    /// A start direction has no component in the tangent plane (or is not finite). Give a
    /// direction that is not parallel to the surface normal.
    #[error(
        "start direction ({x:.3}, {y:.3}, {z:.3}) at ({x_mm:.3}, {y_mm:.3}) mm has no component in the tangent plane; accepted: a finite direction not parallel to the surface normal"
    )]
    DirectionAlongNormal {
        x_mm: f64,
        y_mm: f64,
        x: f64,
        y: f64,
        z: f64,
    },
    /// The adaptive integrator could not meet its tolerance with a reasonable step. Relax the
    /// tolerance or check the surface model for a singularity.
    #[error(
        "adaptive integration stalled at s = {s_mm:.6} mm: step {step_mm:.3e} mm is too small for tolerance {tolerance:.1e}"
    )]
    StepSizeUnderflow {
        s_mm: f64,
        step_mm: f64,
        tolerance: f64,
    },
    /// eq 4 (dy/dx form) is undefined: the geodesic runs along y (dx/ds = 0) or dy/dx grew
    /// beyond the accepted bound. Use the arc-length form, which holds in every direction.
    #[error(
        "eq 4 (dy/dx form) undefined at x = {x_mm:.3} mm: dy/dx = {slope:.3e}; accepted: |dy/dx| <= {max_slope:.0e}"
    )]
    Eq4Undefined {
        x_mm: f64,
        slope: f64,
        max_slope: f64,
    },
    /// A walker other than a surface model (the twin's polyhedral tracer on a mesh) refused a
    /// step; its message names the cause and the fix (for a mesh: keep the path on the part).
    #[error("{message}")]
    Walker { message: String },
    /// The target coincides with the start, so no direction is defined. Give distinct points.
    #[error(
        "shooting target ({x_mm:.6}, {y_mm:.6}) mm coincides with the start; accepted: a target at least {tolerance_mm:.0e} mm away"
    )]
    TargetAtStart {
        x_mm: f64,
        y_mm: f64,
        tolerance_mm: f64,
    },
    /// Shooting did not reach the target within the tolerance. The target may be beyond a
    /// conjugate point or outside the model's support; move it closer or relax the tolerance.
    #[error(
        "shooting to ({target_x_mm:.3}, {target_y_mm:.3}) mm did not converge: missed by {miss_mm:.3e} mm after {iterations} iterations; accepted: a miss <= {tolerance_mm:.0e} mm"
    )]
    ShootingDidNotConverge {
        target_x_mm: f64,
        target_y_mm: f64,
        miss_mm: f64,
        iterations: usize,
        tolerance_mm: f64,
    },
}
