//! Shooting: the geodesic from a start point to a target point of the surface as a boundary
//! value problem (the paper's "shooting method", ref. [11]).
//!
//! Unknowns: the initial direction angle phi in the tangent plane (about the guess direction)
//! and the length L. Residual: the local (x, y) of the end minus the target's. The Jacobian's
//! L column is the end direction (x', y') exactly; its phi column is a forward difference.
//! Damped Newton steps (halved until the miss shrinks, also when a trial leaves the model's
//! support) converge to the tolerance, measured as the 3D distance from the target.

use nalgebra::{Matrix2, Vector2, Vector3};

use super::equations::tangent_from_jet;
use super::{GeodesicError, GeodesicState, Integrator, state_from_direction, trace};
use crate::surface::SurfaceModel;

/// Settings of the shooting iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShootingSettings {
    /// Largest accepted 3D distance between the end and the target, mm.
    pub tolerance_mm: f64,
    /// Newton iterations before giving up.
    pub max_iterations: usize,
}

impl Default for ShootingSettings {
    /// Tolerance 1e-7 mm (ten times tighter than the 1e-6 mm the planner promises), 40 iterations.
    fn default() -> Self {
        ShootingSettings {
            tolerance_mm: 1e-7,
            max_iterations: 40,
        }
    }
}

/// A first guess for the shot: initial direction (local frame, projected onto the tangent
/// plane) and length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShotGuess {
    pub direction_in_local: Vector3<f64>,
    pub length_mm: f64,
}

/// A solved shot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    /// The start with the solved unit direction.
    pub start: GeodesicState,
    /// The solved geodesic length, mm.
    pub length_mm: f64,
    /// The state where the geodesic ends (on the target).
    pub end: GeodesicState,
    /// 3D distance between the end and the target, mm.
    pub miss_mm: f64,
    pub iterations: usize,
}

struct Problem<'a, S: ?Sized> {
    surface: &'a S,
    from_xy: Vector2<f64>,
    target_xy: Vector2<f64>,
    target_z: f64,
    basis: (Vector3<f64>, Vector3<f64>),
    integrator: &'a Integrator,
}

struct Evaluation {
    start: GeodesicState,
    end: GeodesicState,
    residual: Vector2<f64>,
    miss_mm: f64,
}

impl<S: SurfaceModel + ?Sized> Problem<'_, S> {
    fn evaluate(&self, phi: f64, length_mm: f64) -> Result<Evaluation, GeodesicError> {
        let (e1, e2) = self.basis;
        let tangent = e1 * phi.cos() + e2 * phi.sin();
        let start = GeodesicState {
            x_mm: self.from_xy.x,
            y_mm: self.from_xy.y,
            dx_ds: tangent.x,
            dy_ds: tangent.y,
        };
        let end = trace(self.surface, start, length_mm, self.integrator, None)?.end;
        let end_z = self.surface.jet(end.x_mm, end.y_mm)?.z_mm;
        let residual = Vector2::new(end.x_mm, end.y_mm) - self.target_xy;
        let miss_mm = Vector3::new(residual.x, residual.y, end_z - self.target_z).norm();
        Ok(Evaluation {
            start,
            end,
            residual,
            miss_mm,
        })
    }
}

/// Shoot the geodesic from local (x, y) `from_xy_mm` to the surface point above `target_xy_mm`.
/// Without a guess the first direction is the chord to the target projected onto the tangent
/// plane and the first length the chord length.
pub fn shoot(
    surface: &(impl SurfaceModel + ?Sized),
    from_xy_mm: [f64; 2],
    target_xy_mm: [f64; 2],
    guess: Option<ShotGuess>,
    integrator: &Integrator,
    settings: &ShootingSettings,
) -> Result<Shot, GeodesicError> {
    integrator.validate()?;
    if !(settings.tolerance_mm.is_finite() && settings.tolerance_mm > 0.0) {
        return Err(GeodesicError::InvalidSetting {
            name: "tolerance_mm".into(),
            value: settings.tolerance_mm,
            accepted: "a finite tolerance > 0 mm".into(),
        });
    }
    let from_jet = surface.jet(from_xy_mm[0], from_xy_mm[1])?;
    let target_jet = surface.jet(target_xy_mm[0], target_xy_mm[1])?;
    let chord = Vector3::new(
        target_xy_mm[0] - from_xy_mm[0],
        target_xy_mm[1] - from_xy_mm[1],
        target_jet.z_mm - from_jet.z_mm,
    );
    if chord.norm() <= settings.tolerance_mm {
        return Err(GeodesicError::TargetAtStart {
            x_mm: target_xy_mm[0],
            y_mm: target_xy_mm[1],
            tolerance_mm: settings.tolerance_mm,
        });
    }
    let guess = guess.unwrap_or(ShotGuess {
        direction_in_local: chord,
        length_mm: chord.norm(),
    });
    if !(guess.length_mm.is_finite() && guess.length_mm > 0.0) {
        return Err(GeodesicError::InvalidLength {
            length_mm: guess.length_mm,
        });
    }
    let first = state_from_direction(
        surface,
        from_xy_mm[0],
        from_xy_mm[1],
        &guess.direction_in_local,
    )?;
    let e1 = tangent_from_jet(&from_jet, first.dx_ds, first.dy_ds);
    let e2 = from_jet.normal_in_local().into_inner().cross(&e1);
    let problem = Problem {
        surface,
        from_xy: Vector2::new(from_xy_mm[0], from_xy_mm[1]),
        target_xy: Vector2::new(target_xy_mm[0], target_xy_mm[1]),
        target_z: target_jet.z_mm,
        basis: (e1, e2),
        integrator,
    };
    let (mut phi, mut length_mm) = (0.0, guess.length_mm);
    let mut current = problem.evaluate(phi, length_mm)?;
    let d_phi = 1e-6;
    let mut iterations = 0;
    for iteration in 0..=settings.max_iterations {
        iterations = iteration;
        if current.miss_mm <= settings.tolerance_mm {
            return Ok(Shot {
                start: current.start,
                length_mm,
                end: current.end,
                miss_mm: current.miss_mm,
                iterations: iteration,
            });
        }
        if iteration == settings.max_iterations {
            break;
        }
        let nudged = problem.evaluate(phi + d_phi, length_mm)?;
        let jacobian = Matrix2::from_columns(&[
            (nudged.residual - current.residual) / d_phi,
            Vector2::new(current.end.dx_ds, current.end.dy_ds),
        ]);
        let Some(step) = jacobian.lu().solve(&(-current.residual)) else {
            break;
        };
        // Keep phi steps below 0.5 rad and the length above half its value.
        let mut scale = 1.0_f64
            .min(0.5 / step.x.abs().max(1e-300))
            .min(0.5 * length_mm / (-step.y).max(1e-300));
        let mut improved = None;
        for _ in 0..30 {
            let trial_phi = phi + scale * step.x;
            let trial_length = length_mm + scale * step.y;
            if let Ok(trial) = problem.evaluate(trial_phi, trial_length)
                && trial.miss_mm < current.miss_mm
            {
                improved = Some((trial_phi, trial_length, trial));
                break;
            }
            scale *= 0.5;
        }
        let Some((next_phi, next_length, next)) = improved else {
            break;
        };
        (phi, length_mm, current) = (next_phi, next_length, next);
    }
    Err(GeodesicError::ShootingDidNotConverge {
        target_x_mm: target_xy_mm[0],
        target_y_mm: target_xy_mm[1],
        miss_mm: current.miss_mm,
        iterations,
        tolerance_mm: settings.tolerance_mm,
    })
}
