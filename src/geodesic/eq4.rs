//! Eq 4, the geodesic equation in the paper's dy/dx form:
//! (1 + p^2 + q^2) y'' = p t y'^3 + (2 p s - q t) y'^2 + (p r - 2 q s) y' - q r, primes d/dx.
//!
//! It is integrated here with classic RK4 in x (the paper's method), carrying the arc length
//! ds/dx = sqrt(1 + y'^2 + (p + q y')^2) along. The form breaks where the geodesic runs along y
//! (dx/ds = 0); the planner uses the arc-length form, and tests check that both agree.

use nalgebra::Vector3;

use super::{GeodesicError, GeodesicState};
use crate::surface::SurfaceModel;

/// The largest |dy/dx| accepted along an eq 4 integration.
pub const MAX_SLOPE: f64 = 1e3;

/// The end of an eq 4 integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eq4End {
    pub y_mm: f64,
    /// dy/dx at the end.
    pub slope: f64,
    /// Arc length travelled, mm.
    pub length_mm: f64,
}

/// dy/dx of a state, or [`GeodesicError::Eq4Undefined`] where it runs (nearly) along y.
pub fn slope_dy_dx(state: &GeodesicState) -> Result<f64, GeodesicError> {
    let slope = state.dy_ds / state.dx_ds;
    if slope.is_finite() && slope.abs() <= MAX_SLOPE {
        Ok(slope)
    } else {
        Err(GeodesicError::Eq4Undefined {
            x_mm: state.x_mm,
            slope,
            max_slope: MAX_SLOPE,
        })
    }
}

fn rhs(
    surface: &(impl SurfaceModel + ?Sized),
    x_mm: f64,
    state: &Vector3<f64>,
) -> Result<Vector3<f64>, GeodesicError> {
    let (y_mm, slope) = (state[0], state[1]);
    if !(slope.is_finite() && slope.abs() <= MAX_SLOPE) {
        return Err(GeodesicError::Eq4Undefined {
            x_mm,
            slope,
            max_slope: MAX_SLOPE,
        });
    }
    let jet = surface.jet(x_mm, y_mm)?;
    let (p, q, r, s, t) = (jet.p, jet.q, jet.r, jet.s, jet.t);
    let curvature = (p * t * slope.powi(3)
        + (2.0 * p * s - q * t) * slope.powi(2)
        + (p * r - 2.0 * q * s) * slope
        - q * r)
        / (1.0 + p * p + q * q);
    let ds_dx = (1.0 + slope * slope + (p + q * slope).powi(2)).sqrt();
    Ok(Vector3::new(slope, curvature, ds_dx))
}

/// Integrate eq 4 from (x0, y0) with dy/dx = `slope` to `x_end_mm` in `steps` RK4 steps.
/// The arc length reported is measured along the way (positive also when x decreases).
pub fn trace_eq4(
    surface: &(impl SurfaceModel + ?Sized),
    x0_mm: f64,
    y0_mm: f64,
    slope: f64,
    x_end_mm: f64,
    steps: usize,
) -> Result<Eq4End, GeodesicError> {
    if steps == 0 {
        return Err(GeodesicError::InvalidSetting {
            name: "steps".into(),
            value: 0.0,
            accepted: "at least one step".into(),
        });
    }
    for (name, value) in [("x0_mm", x0_mm), ("y0_mm", y0_mm), ("x_end_mm", x_end_mm)] {
        if !value.is_finite() {
            return Err(GeodesicError::InvalidSetting {
                name: name.into(),
                value,
                accepted: "a finite coordinate".into(),
            });
        }
    }
    let h = (x_end_mm - x0_mm) / steps as f64;
    let mut state = Vector3::new(y0_mm, slope, 0.0);
    for step in 0..steps {
        let x = x0_mm + h * step as f64;
        let k1 = rhs(surface, x, &state)?;
        let k2 = rhs(surface, x + h / 2.0, &(state + k1 * (h / 2.0)))?;
        let k3 = rhs(surface, x + h / 2.0, &(state + k2 * (h / 2.0)))?;
        let k4 = rhs(surface, x + h, &(state + k3 * h))?;
        state += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    Ok(Eq4End {
        y_mm: state[0],
        slope: state[1],
        length_mm: state[2].abs(),
    })
}
