//! Integrators for the arc-length geodesic equations: classic RK4 with a fixed step (the
//! paper's choice, ref. [11]) and the embedded Dormand-Prince 5(4) pair with step-size control
//! (the default), and [`trace`], which follows a geodesic for a given length
//! ([`trace_curve`]: a curve of constant geodesic curvature, a CAD arc).

use nalgebra::Vector4;

use super::equations::curve_rhs;
use super::{GeodesicError, GeodesicState};
use crate::surface::SurfaceModel;

/// How geodesics are integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// Classic fourth-order Runge-Kutta with equal steps of at most `step_mm`.
    Rk4 { step_mm: f64 },
    /// Dormand-Prince 5(4): local error per step at most `tolerance` (mm for the position,
    /// dimensionless for the direction), steps at most `max_step_mm`.
    DormandPrince { tolerance: f64, max_step_mm: f64 },
}

impl Default for Integrator {
    /// Dormand-Prince with tolerance 1e-10 and steps of at most 10 mm.
    fn default() -> Self {
        Integrator::DormandPrince {
            tolerance: 1e-10,
            max_step_mm: 10.0,
        }
    }
}

impl Integrator {
    /// Check the settings: every step and tolerance finite and > 0.
    pub fn validate(&self) -> Result<(), GeodesicError> {
        let (name, value) = match *self {
            Integrator::Rk4 { step_mm } => ("step_mm", step_mm),
            Integrator::DormandPrince {
                tolerance,
                max_step_mm,
            } => {
                if !(tolerance.is_finite() && tolerance > 0.0) {
                    return Err(GeodesicError::InvalidSetting {
                        name: "tolerance".into(),
                        value: tolerance,
                        accepted: "a finite tolerance > 0".into(),
                    });
                }
                ("max_step_mm", max_step_mm)
            }
        };
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(GeodesicError::InvalidSetting {
                name: name.into(),
                value,
                accepted: "a finite step > 0 mm".into(),
            })
        }
    }
}

/// One recorded point of a traced geodesic (a surface model's [`GeodesicState`], or another
/// walker's state: `super::SurfaceWalker`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeodesicSample<S = GeodesicState> {
    /// Arc length from the start of the trace, mm.
    pub s_mm: f64,
    pub state: S,
}

/// A traced geodesic.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace<S = GeodesicState> {
    /// The state after the traced length.
    pub end: S,
    /// The recorded points, start and end included (empty unless asked for).
    pub samples: Vec<GeodesicSample<S>>,
    /// How many times the surface was queried (model evaluations; faces crossed on a mesh).
    pub evaluations: usize,
}

struct Tracer<'a, S: ?Sized> {
    surface: &'a S,
    /// Signed geodesic curvature, 1/mm (0: a geodesic).
    curvature_per_mm: f64,
    evaluations: usize,
}

impl<S: SurfaceModel + ?Sized> Tracer<'_, S> {
    fn rhs(&mut self, y: &Vector4<f64>) -> Result<Vector4<f64>, GeodesicError> {
        self.evaluations += 1;
        let jet = self.surface.jet(y[0], y[1])?;
        Ok(curve_rhs(&jet, y[2], y[3], self.curvature_per_mm))
    }

    fn rk4_step(&mut self, y: &Vector4<f64>, h: f64) -> Result<Vector4<f64>, GeodesicError> {
        let k1 = self.rhs(y)?;
        let k2 = self.rhs(&(y + k1 * (h / 2.0)))?;
        let k3 = self.rhs(&(y + k2 * (h / 2.0)))?;
        let k4 = self.rhs(&(y + k3 * h))?;
        Ok(y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0))
    }
}

// Dormand-Prince 5(4) coefficients (Dormand and Prince 1980; Hairer, Norsett, Wanner, table 5.2).
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Fifth-order weights minus the embedded fourth-order ones.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Follow the geodesic from `start` for `length_mm` of arc length. With `sample_spacing_mm`,
/// the trace records points at most that far apart (start and end included).
pub fn trace(
    surface: &(impl SurfaceModel + ?Sized),
    start: GeodesicState,
    length_mm: f64,
    integrator: &Integrator,
    sample_spacing_mm: Option<f64>,
) -> Result<Trace, GeodesicError> {
    trace_curve(
        surface,
        start,
        length_mm,
        0.0,
        integrator,
        sample_spacing_mm,
    )
}

/// Follow the curve of constant geodesic curvature `curvature_per_mm` (1/R of an arc,
/// positive turning counter-clockwise seen from outside; 0: [`trace`]'s geodesic) from `start`
/// for `length_mm` of arc length, as [`trace`] does.
pub fn trace_curve(
    surface: &(impl SurfaceModel + ?Sized),
    start: GeodesicState,
    length_mm: f64,
    curvature_per_mm: f64,
    integrator: &Integrator,
    sample_spacing_mm: Option<f64>,
) -> Result<Trace, GeodesicError> {
    integrator.validate()?;
    if !curvature_per_mm.is_finite() {
        return Err(GeodesicError::InvalidSetting {
            name: "curvature_per_mm".into(),
            value: curvature_per_mm,
            accepted: "a finite geodesic curvature".into(),
        });
    }
    if !(length_mm.is_finite() && length_mm >= 0.0) {
        return Err(GeodesicError::InvalidLength { length_mm });
    }
    if let Some(spacing) = sample_spacing_mm
        && !(spacing.is_finite() && spacing > 0.0)
    {
        return Err(GeodesicError::InvalidSetting {
            name: "sample_spacing_mm".into(),
            value: spacing,
            accepted: "a finite spacing > 0 mm".into(),
        });
    }
    let mut tracer = Tracer {
        surface,
        curvature_per_mm,
        evaluations: 0,
    };
    let mut samples = Vec::new();
    let recording = sample_spacing_mm.is_some();
    if recording {
        samples.push(GeodesicSample {
            s_mm: 0.0,
            state: start,
        });
    }
    let mut y = start.to_vector();
    match *integrator {
        Integrator::Rk4 { step_mm } => {
            let max_step = sample_spacing_mm.map_or(step_mm, |spacing| spacing.min(step_mm));
            let steps = (length_mm / max_step).ceil().max(1.0) as usize;
            let h = length_mm / steps as f64;
            for step in 1..=steps {
                y = tracer.rk4_step(&y, h)?;
                if recording {
                    samples.push(GeodesicSample {
                        s_mm: h * step as f64,
                        state: GeodesicState::from_vector(&y),
                    });
                }
            }
        }
        Integrator::DormandPrince {
            tolerance,
            max_step_mm,
        } => {
            let max_step =
                sample_spacing_mm.map_or(max_step_mm, |spacing| spacing.min(max_step_mm));
            let mut s = 0.0;
            let mut h = max_step.min(length_mm);
            let mut k1 = tracer.rhs(&y)?;
            while s < length_mm {
                let remaining = length_mm - s;
                let last = h >= remaining * (1.0 - 1e-12);
                if last {
                    h = remaining;
                }
                let k2 = tracer.rhs(&(y + k1 * (A21 * h)))?;
                let k3 = tracer.rhs(&(y + (k1 * A31 + k2 * A32) * h))?;
                let k4 = tracer.rhs(&(y + (k1 * A41 + k2 * A42 + k3 * A43) * h))?;
                let k5 = tracer.rhs(&(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h))?;
                let k6 = tracer
                    .rhs(&(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h))?;
                let y_next = y + (k1 * B1 + k3 * B3 + k4 * B4 + k5 * B5 + k6 * B6) * h;
                let k7 = tracer.rhs(&y_next)?;
                let error =
                    ((k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h).amax();
                if error <= tolerance {
                    s = if last { length_mm } else { s + h };
                    y = y_next;
                    k1 = k7;
                    if recording {
                        samples.push(GeodesicSample {
                            s_mm: s,
                            state: GeodesicState::from_vector(&y),
                        });
                    }
                }
                let factor = if !error.is_finite() {
                    0.2
                } else if error > 0.0 {
                    (0.9 * (tolerance / error).powf(0.2)).clamp(0.2, 5.0)
                } else {
                    5.0
                };
                h = (h * factor).min(max_step);
                if h < 1e-9 * (1.0 + length_mm) && s < length_mm {
                    return Err(GeodesicError::StepSizeUnderflow {
                        s_mm: s,
                        step_mm: h,
                        tolerance,
                    });
                }
            }
        }
    }
    Ok(Trace {
        end: GeodesicState::from_vector(&y),
        samples,
        evaluations: tracer.evaluations,
    })
}
