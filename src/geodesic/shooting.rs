//! Shooting: the geodesic from a start point to a target point of the surface as a boundary
//! value problem (the paper's "shooting method", ref. [11]).
//!
//! Unknowns: the initial direction angle phi in the tangent plane (about the guess direction)
//! and the length L. Residual: the local (x, y) of the end minus the target's. The Jacobian's
//! L column is the end direction (x', y') exactly; its phi column is a forward difference.
//! Damped Newton steps (halved until the miss shrinks, also when a trial leaves the model's
//! support) converge to the tolerance, measured as the 3D distance from the target.
//!
//! Written once over [`SurfaceWalker`] ([`shoot_between`]): on a surface model the residual is
//! the local (x, y) of the end minus the target's ([`shoot`]); on another walker it is the
//! walker's own two coordinates about the target.

use nalgebra::{Matrix2, Point2, Point3, Vector2, Vector3};

use super::{ChartWalker, GeodesicError, GeodesicState, Integrator, SurfaceWalker};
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
pub struct Shot<S = GeodesicState> {
    /// The start with the solved unit direction.
    pub start: S,
    /// The solved geodesic length, mm.
    pub length_mm: f64,
    /// The state where the geodesic ends (on the target).
    pub end: S,
    /// 3D distance between the end and the target, mm.
    pub miss_mm: f64,
    pub iterations: usize,
}

struct Problem<'a, W: SurfaceWalker + ?Sized> {
    walker: &'a W,
    /// The start state heading along the guess (phi = 0).
    first: W::State,
    target: W::Point,
    target_in_local: Point3<f64>,
}

struct Evaluation<S> {
    start: S,
    end: S,
    residual: Vector2<f64>,
    /// d residual / d length: the end direction in the residual's coordinates.
    rate: Vector2<f64>,
    miss_mm: f64,
}

impl<W: SurfaceWalker + ?Sized> Problem<'_, W> {
    fn evaluate(&self, phi: f64, length_mm: f64) -> Result<Evaluation<W::State>, GeodesicError> {
        let start = self.walker.rotate_about_normal(&self.first, phi)?;
        let end = self.walker.trace(&start, length_mm, None)?.end;
        let end_in_local = self.walker.position_in_local(&self.walker.point_of(&end))?;
        let (residual, rate) = self.walker.offset(&self.target, &end);
        let miss_mm = (end_in_local - self.target_in_local).norm();
        Ok(Evaluation {
            start,
            end,
            residual,
            rate,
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
    shoot_between(
        &ChartWalker::new(surface, *integrator),
        &Point2::from(from_xy_mm),
        &Point2::from(target_xy_mm),
        guess,
        settings,
    )
}

/// Shoot the geodesic of `walker` from `from` to `target` (module doc). Without a guess the
/// first direction is the chord to the target projected onto the tangent plane and the first
/// length the chord length. Where the tolerance cannot be reached, a miss within the walker's
/// [`SurfaceWalker::resolution_mm`] is accepted.
pub fn shoot_between<W: SurfaceWalker + ?Sized>(
    walker: &W,
    from: &W::Point,
    target: &W::Point,
    guess: Option<ShotGuess>,
    settings: &ShootingSettings,
) -> Result<Shot<W::State>, GeodesicError> {
    if !(settings.tolerance_mm.is_finite() && settings.tolerance_mm > 0.0) {
        return Err(GeodesicError::InvalidSetting {
            name: "tolerance_mm".into(),
            value: settings.tolerance_mm,
            accepted: "a finite tolerance > 0 mm".into(),
        });
    }
    let from_in_local = walker.position_in_local(from)?;
    let target_in_local = walker.position_in_local(target)?;
    let chord = target_in_local - from_in_local;
    if chord.norm() <= settings.tolerance_mm {
        return Err(GeodesicError::TargetAtStart {
            x_mm: target_in_local.x,
            y_mm: target_in_local.y,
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
    let problem = Problem {
        walker,
        first: walker.state_from_direction(from, &guess.direction_in_local)?,
        target: *target,
        target_in_local,
    };
    let (mut phi, mut length_mm) = (0.0, guess.length_mm);
    let mut current = problem.evaluate(phi, length_mm)?;
    let d_phi = 1e-6;
    let mut iterations = 0;
    let solved = |current: &Evaluation<W::State>, length_mm: f64, iterations: usize| Shot {
        start: current.start,
        length_mm,
        end: current.end,
        miss_mm: current.miss_mm,
        iterations,
    };
    for iteration in 0..=settings.max_iterations {
        iterations = iteration;
        if current.miss_mm <= settings.tolerance_mm {
            return Ok(solved(&current, length_mm, iteration));
        }
        if iteration == settings.max_iterations {
            break;
        }
        let nudged = problem.evaluate(phi + d_phi, length_mm)?;
        let jacobian =
            Matrix2::from_columns(&[(nudged.residual - current.residual) / d_phi, current.rate]);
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
    if current.miss_mm <= walker.resolution_mm() {
        return Ok(solved(&current, length_mm, iterations));
    }
    Err(GeodesicError::ShootingDidNotConverge {
        target_x_mm: target_in_local.x,
        target_y_mm: target_in_local.y,
        miss_mm: current.miss_mm,
        iterations,
        tolerance_mm: settings.tolerance_mm,
    })
}
